#pragma once
/// hc-exo's two commands, and their reports.
///  - scan(): listens for heartbeats, then reads by SDO each drive's device type,
///    identity and statusword. Sends SDO requests only: no state changes.
///  - run(): the device (a device file's, or the one the bus options describe)
///    booted and enabled, then a torque sinusoid per joint as the noexcept hook of
///    a coupling loop without a manikin (coupling::CouplingLoop::createDeviceLoop):
///    the library times the cycles (periodic executor, deadline monitor, overruns),
///    puts every drive in its safe state in the cycle a fault is seen (EMCY, a
///    silent drive, stale feedback, heartbeat loss, bus-off, the monitor's), and
///    brings the drives to rest when the profile ends, on a stop request
///    (SIGINT/SIGTERM) and after a fault.
/// Setup and reporting allocate; the loop's cycles, the hook and the per-cycle
/// bookkeeping do not (sized at setup; tests/hal/hc_exo_test.cpp checks it).

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/app/device_open.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/hal/can.hpp"
#include "hc/hal/device_config.hpp"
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
  std::string joint;              ///< the device joint (the URDF joint of a device file)
  std::string bus;                ///< its bus, by name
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
  /// ExoDriver::describeScaling: the values in use and where from (a value the bus
  /// options left to the drive says so)
  std::string scaling;
};

/// One bus at the end of a run.
struct RunBus {
  std::string name;
  std::string iface;
  std::string state = "error_active";
  hal::CanStats stats;
};

/// [us]
struct Percentiles {
  double p50 = 0.0, p99 = 0.0, max = 0.0;
};

/// What the coupling loop measured and latched.
struct LoopFigures {
  std::uint64_t overruns = 0;          ///< cycles that ended after the next release
  std::uint64_t monitor_requests = 0;  ///< safe-state requests of the deadline monitor
  std::uint64_t safe_cycles = 0;       ///< cycles that wrote the safe command (the shutdown's too)
  double budget_us = 0.0;              ///< the monitor's cycle budget
  double hard_limit_us = 0.0;          ///< one cycle longer than this: safe state
  std::uint32_t max_consecutive_overruns = 0;  ///< this many overruns in a row: safe state
  Percentiles wake_us;                         ///< wake-up latency
  Percentiles cycle_us;                        ///< compute of a cycle (all phases)
  Percentiles read_us, hook_us, write_us;      ///< the phases a device loop has
  /// The loop's safe-state cause when the profile ended (loopFaultName; "none").
  std::string fault = "none";
  std::string fault_description;  ///< CouplingLoop::describeSafeState() then
  /// The cycles up to and including the first fault, oldest first (a fault only).
  std::vector<coupling::CycleRecord> fault_log;
};

struct RunReport {
  std::string iface;        ///< the interfaces, comma-separated
  std::string device;       ///< the device's name (--device: the file's name:)
  std::string device_file;  ///< --device; empty: the bus options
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
  std::uint64_t master_heartbeats = 0;  ///< heartbeats hc-exo sent (every bus)
  double max_feedback_age_ms = 0.0;     ///< … in time [ms]
  std::uint64_t cycles = 0;             ///< loop cycles, the shutdown's included
  std::uint64_t late_cycles = 0;        ///< woke more than one period late
  std::uint64_t missed_cycles = 0;      ///< releases skipped after a stall (the executor's)
  std::int64_t enabled_after_cycles = -1;
  RunEnd ended = RunEnd::kCompleted;
  /// Why it ended in a fault: the device's safe-state reason (safeReasonName:
  /// "emergency", "stale_feedback", ...), the loop's own (loopFaultName:
  /// "deadline_monitor", ...) or "enable_timeout".
  std::string reason;
  std::string message;                     ///< what happened, for a person
  hal::CanStats bus;                       ///< every bus's counters summed
  std::string bus_state = "error_active";  ///< the worst bus state
  std::vector<RunBus> buses;
  LoopFigures loop;
  std::vector<RunDrive> drives;  ///< per device joint
};

/// The device of a run without --device, as the bus options describe it: one bus
/// "bus" on --iface (bit rate --bitrate, or none with --no-bus-check), one joint
/// "joint<i>" per --node-ids entry with --gear-ratio / --encoder-counts (0 where
/// the option is not given: the drive's, readDriveScaling()), the watches of the
/// options. Setup only.
hal::DeviceConfig optionsDeviceConfig(const Options& o);

/// Fills every joint's gear ratio and encoder resolution the options left to the
/// drive (0 in `device`) from the drive's 0x6091 / 0x608F, read by SDO on `bus`
/// (`pump` / `now` as for the SDO client). Returns per joint what was read ("" for
/// a joint whose values were all given). A drive without the object fails, naming
/// node, object and the option to give. Setup only.
Expected<std::vector<std::string>> readDriveScaling(hal::DeviceConfig& device,
                                                    hal::CanTransport& bus,
                                                    std::int64_t sdo_timeout_ns,
                                                    std::function<void()> pump = {},
                                                    std::function<std::int64_t()> now = {});

/// The device a run drives: --device's file (its rate_hz replaced by --rate-hz if
/// given), else optionsDeviceConfig(); every joint's torque limit is the
/// profile's amplitude (the driver's limit as a second fence around the profile:
/// a --torque-nm above a file's torque_limit_nm is refused) and its torque rate at
/// most 20 N*m/s. Setup only.
Expected<hal::DeviceConfig> runDeviceConfig(const Options& o);

/// What run() needs besides the options: the device's configuration (valid, every
/// scaling value known) and, per joint, what readDriveScaling() read.
struct RunSetup {
  hal::DeviceConfig device;
  std::vector<std::string> scaling_notes;
};

/// Boots `device` (opened from setup.device), enables it and runs the profile as
/// the loop's hook on `clock` until o.duration_s of profile, `stop` or a fault,
/// then brings the drives to their safe state (quick stop, disable voltage).
RunReport run(const Options& o, const RunSetup& setup, app::OpenedDevice& device,
              const std::atomic<bool>& stop, const coupling::LoopClock& clock = {});

/// The whole command: runDeviceConfig(), the drives' own scaling where the bus
/// options leave it to them (on a socket of --iface), the device opened (SocketCAN,
/// or simulated drives for a device file with a simulation section), run().
RunReport runCommand(const Options& o, const std::atomic<bool>& stop);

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
