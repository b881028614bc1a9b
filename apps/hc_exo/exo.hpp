#pragma once
/// hc-exo's two commands on a CanTransport, and their reports.
///  - scan(): listens for heartbeats, then reads by SDO each drive's device type,
///    identity and statusword. Sends SDO requests only: no state changes.
///  - run(): ExoDriver boot, enable, a torque sinusoid per joint at the cycle rate,
///    then disable (also on a stop request and on any fault).
/// Setup and reporting allocate; run()'s cycle loop does not (the driver's cycle
/// is RT-safe; the loop sleeps on absolute times with clock_nanosleep).

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/hal/can.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/rt/expected.hpp"

namespace hc::exo {

// ---- scan ------------------------------------------------------------------------

struct ScanDrive {
  std::uint8_t node_id = 0;
  bool heard = false;           ///< a heartbeat while listening
  std::string nmt = "unknown";  ///< NMT state from its heartbeat
  std::uint32_t device_type = 0;
  bool cia402 = false;  ///< device type 0x1000 says CiA 402 servo drive
  std::uint32_t vendor = 0, product = 0, revision = 0, serial = 0;
  std::optional<std::uint16_t> statusword;
  std::string state = "unknown";  ///< CiA 402 state from the statusword
  std::string error;              ///< the first SDO failure ("" if none)
};

struct ScanReport {
  std::string iface;
  double listen_s = 0.0;
  std::vector<ScanDrive> drives;  ///< by node id
};

/// Listens o.listen_s for heartbeats, then reads each drive (o.node_ids if given,
/// else every node heard). Fails only if the bus cannot be used.
Expected<ScanReport> scan(const Options& o, hal::CanTransport& bus);
/// 0 if at least one drive was found and every drive answered, else 1.
int exitCode(const ScanReport& r);

// ---- run -------------------------------------------------------------------------

enum class RunEnd : std::uint8_t { kCompleted, kInterrupted, kFault, kBootFailed };
const char* runEndName(RunEnd e) noexcept;

struct RunDrive {
  std::uint8_t node_id = 0;
  std::string joint;
  std::string state = "unknown";  ///< CiA 402 state at the end
  std::string nmt = "unknown";    ///< NMT state at the end
  std::vector<std::string> faults;
  bool seen = false;  ///< at least one TPDO: the ranges below mean something
  double position_min_rad = 0.0, position_max_rad = 0.0;
  double velocity_min_rad_s = 0.0, velocity_max_rad_s = 0.0;
  double torque_max_nm = 0.0;  ///< largest |commanded torque|
  std::uint64_t tpdos = 0;
  std::uint64_t missed_pdos = 0;
  /// The oldest its feedback got while the loop ran (ExoDriver::feedbackAgeNs) [ms].
  double feedback_age_max_ms = 0.0;
  std::uint64_t emcys = 0;
  std::uint16_t last_emcy_code = 0;
  hal::DriveIdentity identity;
  std::string scaling;  ///< ExoDriver::describeScaling: the values in use and where from
};

struct RunReport {
  std::string iface;
  double rate_hz = 0.0;
  double duration_s = 0.0;  ///< asked for
  double torque_nm = 0.0;
  double frequency_hz = 0.0;
  double elapsed_s = 0.0;                      ///< of the torque profile (from all drives enabled)
  std::uint32_t max_feedback_age_periods = 0;  ///< the limit used [periods]
  /// The drives watch hc-exo's heartbeat (--master-heartbeat-ms > 0): they stop by
  /// themselves consumer_timeout_ms after it stops. False: they hold their last
  /// command if hc-exo dies.
  bool drives_watch_master = false;
  std::uint8_t master_node_id = 0;
  double master_heartbeat_ms = 0.0;     ///< [ms]
  double consumer_timeout_ms = 0.0;     ///< [ms]
  std::string comm_error_reaction;      ///< the drives' 0x6007, by name
  std::uint64_t master_heartbeats = 0;  ///< heartbeats hc-exo sent
  double max_feedback_age_ms = 0.0;     ///< … in time [ms]
  std::uint64_t cycles = 0;
  std::uint64_t late_cycles = 0;    ///< woke more than one period late
  std::uint64_t missed_cycles = 0;  ///< releases skipped after a stall
  std::int64_t enabled_after_cycles = -1;
  RunEnd ended = RunEnd::kCompleted;
  std::string reason;   ///< the safe state's reason (safeReasonName) when ended by a fault
  std::string message;  ///< what happened, for a person
  hal::CanStats bus;
  std::string bus_state = "error_active";
  std::vector<RunDrive> drives;
};

/// Boots, enables, runs the profile until o.duration_s, `stop` or a fault, then
/// disables the drives (a few cycles of torque 0 / quick stop or disable frames).
RunReport run(const Options& o, hal::CanTransport& bus, const std::atomic<bool>& stop);
/// 0 completed or interrupted, 1 fault or failed boot.
int exitCode(const RunReport& r);

/// The torque of joint i at t seconds into the profile: amplitude · sin(2π f t + i π/2).
double profileTorque(const Options& o, std::size_t i, double t_s) noexcept;

// ---- reports ---------------------------------------------------------------------

std::string reportText(const ScanReport& r);
std::string reportJson(const ScanReport& r);
std::string reportText(const RunReport& r);
std::string reportJson(const RunReport& r);

}  // namespace hc::exo
