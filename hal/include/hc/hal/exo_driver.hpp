#pragma once
/// The exoskeleton driver: up to kMaxDrives CiA 402 drives (cyclic synchronous
/// torque) on one CAN bus ↔ joint positions, velocities and torques in SI units.
///
/// Setup: ExoDriver::create() validates the configuration; boot() resets the
/// nodes' communication, waits for their boot-up, checks each is a CiA 402 servo
/// drive (0x1000), sets mode 10 (0x6060) and reads it back (0x6061), reads the
/// rated torque (0x6076), the position encoder resolution (0x608F) and the gear
/// ratio (0x6091) where the drive has them, checked against the configured
/// scaling (DriveConfig's sources: a mismatch refuses the boot), maps RPDO1 (controlword, target
/// torque) and TPDO1/2 (statusword, position; velocity, torque) by the CiA 301 procedure, sets the
/// heartbeat producer time (0x1017), makes each drive a heartbeat consumer of
/// the master (0x1016:01) with its reaction to losing it (0x6007), both read back,
/// and starts the nodes. The drives stay disabled until requestEnable().
///
/// The cycle (RT-safe: noexcept, no allocation, never blocks):
///   receive(now)          read every waiting frame: TPDOs, heartbeats, EMCYs, bus state
///   send(torques, now)    torque and torque-rate limits, RPDO1 per drive, then SYNC,
///                         and the master's heartbeat when it is due
/// A safe state is reached within the cycle its cause is seen: that cycle's
/// RPDOs carry torque 0 and quick stop (then disable voltage), on heartbeat loss,
/// an EMCY, bus-off, a NaN/Inf command, a drive in fault, a drive that leaves
/// operation enabled by itself, stale feedback (no TPDO within
/// max_feedback_age_periods), or requestSafeState() (e.g. the deadline monitor's
/// safe-state request). The reason is latched and reported; leaving it needs
/// requestEnable(), refused while the cause persists.
///
/// Feedback age: a TPDO is stamped with the `now_ns` of the receive() that reads
/// it (one clock, the caller's; not the frame's receive stamp). A drive's feedback
/// age is now_ns minus the older of its latest TPDO1 and TPDO2 stamps; the limit
/// applies from the first SYNC send() queues after boot (before that no TPDO is
/// due), with that SYNC's time as the reference until both TPDOs have come. So
/// boot and the first cycle never trip it, a drive that never answers trips it
/// max_feedback_age_periods + 1 cycles after the first SYNC, and a late cycle
/// alone does not (its receive() reads the TPDOs that waited). A TPDO carries no
/// time of its own: a constant latency shorter than the limit is not seen, only
/// the gap it opens when it starts. The loop above can refuse a reading:
/// JointState::fresh, feedbackAgeNs().
///
/// When the master itself dies (its process crashes or is killed, the host
/// freezes, its CAN controller goes bus-off, the cable is pulled) nothing above
/// can act: the drives must stop by themselves. send() produces the master's
/// heartbeat (CiA 301: COB-ID 0x700 + master_node_id, state operational 0x05)
/// every master_heartbeat_ms (on a grid: each interval is within one cycle
/// period of it, their average is it; the first with the first send() after
/// boot). Each drive watches it (0x1016:01 = master_node_id << 16 |
/// consumer_timeout_ms; CiA 301: the watch starts with the first heartbeat it
/// receives) and, consumer_timeout_ms after the last one it received, reports
/// EMCY 0x8130 and applies comm_error_reaction (0x6007, quick stop by default:
/// torque 0, then switch on disabled); by CiA 301 1029h it also leaves NMT
/// operational (pre-operational by default), so the master that comes back
/// finds it latched (kEmergency / kDriveFault) and must boot() again; enabling
/// needs requestEnable() as always (after requestFaultReset() if the reaction
/// was a fault signal). A master whose heartbeat alone stops trips the drives
/// too: the heartbeat is the liveness signal, SYNC and RPDOs are not.
/// master_heartbeat_ms = 0 turns this off (nothing is written to 0x1016/0x6007):
/// only for drives without a heartbeat consumer; the drives then hold their last
/// command if the master dies. Two watches, one each way: the master watches the
/// drives (their 0x1017 = heartbeat_producer_ms, lost after heartbeat_timeout_ms)
/// and the drives watch the master (master_heartbeat_ms, consumer_timeout_ms).
/// With the defaults a drive stops 50 ms (+ its own tick) after the last heartbeat
/// it received: 40..50 ms after the master died.

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "hc/hal/can.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

class SdoClient;

/// Where a drive's scaling value comes from at boot (DriveConfig).
enum class DriveValue : std::uint8_t {
  /// The configured value (a device file's). boot() reads the drive's object where
  /// the drive has it and refuses a mismatch (naming node, object, both values);
  /// a drive without the object (SDO abort 0x06020000 / 0x06090011) leaves the
  /// configured value in use, and describeScaling() says so.
  kConfigured,
  /// The drive's value; boot() fails when the drive does not have the object.
  kFromDrive,
};
const char* driveValueName(DriveValue v) noexcept;

struct DriveConfig {
  std::uint8_t node_id = 1;
  std::string joint;  ///< name, for reports
  /// Counts per motor revolution, gear, rated torque, velocity unit, direction,
  /// zero offset (cia402.hpp). Which of them the drive may contradict: the sources below.
  cia402::Scaling scaling;
  /// scaling.counts_per_rev against 0x608F (position encoder resolution:
  /// sub 1 encoder increments / sub 2 motor revolutions).
  DriveValue encoder_source = DriveValue::kConfigured;
  /// scaling.gear_ratio against 0x6091 (gear ratio: sub 1 motor revolutions /
  /// sub 2 shaft revolutions).
  DriveValue gear_source = DriveValue::kConfigured;
  /// scaling.rated_torque_mnm against 0x6076 (rated torque, mN·m); kConfigured
  /// accepts the drive's within 0.1 % (ExoDriverConfig::read_rated_torque = false:
  /// 0x6076 is not read at all).
  DriveValue rated_torque_source = DriveValue::kFromDrive;
  double torque_limit_nm = 10.0;     ///< |τ| at the joint [N·m]
  double torque_rate_nm_s = 2000.0;  ///< |dτ/dt| at the joint [N·m/s]
};

struct ExoDriverConfig {
  std::vector<DriveConfig> drives;           ///< 1..kMaxDrives
  double cycle_hz = 1000.0;                  ///< SYNC rate [Hz]
  std::uint16_t heartbeat_producer_ms = 50;  ///< written to each drive's 0x1017 [ms]
  double heartbeat_timeout_ms = 200.0;       ///< a drive silent this long is lost [ms]
  std::int64_t sdo_timeout_ns = 200'000'000;
  std::int64_t boot_timeout_ns = 2'000'000'000;  ///< for boot-up and operational heartbeats
  /// Read 0x6076 at boot (DriveConfig::rated_torque_source says what is done with
  /// it); false: not read, every drive's configured rated torque is used as it is.
  bool read_rated_torque = true;
  /// The CAN budget create() checks (hal/bus_load.hpp): this driver's frames per
  /// cycle (SYNC; per drive RPDO1 4 bytes, TPDO1 and TPDO2 6 bytes; classic CAN,
  /// 11-bit ids, worst-case stuffing), the drives' heartbeats and the master's own
  /// (one 1-byte frame every master_heartbeat_ms), at `bitrate`.
  std::uint32_t bitrate = 1'000'000;  ///< nominal bit rate [bit/s]
  double max_bus_load = 0.70;         ///< refused above this worst-case load, (0, 1]
  bool check_bus_load = true;  ///< false only for a bus without a bit rate (vcan, in-process)
  /// A drive whose feedback (TPDO1 and TPDO2) is older than this many cycle
  /// periods latches SafeReason::kStaleFeedback, 1..100000 [periods]. 3 at 1 kHz:
  /// three cycles in a row without a TPDO are tolerated, the fourth trips.
  std::uint32_t max_feedback_age_periods = 3;

  // ---- the drives watch the master (see the file comment) ----
  /// The master's NMT node id: its heartbeat is 0x700 + this. 1..127, no drive's.
  std::uint8_t master_node_id = 127;
  /// The master's heartbeat period [ms], at least one cycle period. 0: no
  /// heartbeat and no consumer configured in the drives: only for drives without
  /// a heartbeat consumer (0x1016): the drives then hold their last command if the
  /// master dies.
  std::uint16_t master_heartbeat_ms = 10;
  /// Written to each drive's 0x1016:01 [ms]: a drive that receives no heartbeat of
  /// the master for this long applies comm_error_reaction. At least 2 x
  /// master_heartbeat_ms and master_heartbeat_ms + 2 cycle periods (the heartbeat
  /// leaves with a cycle: a late cycle delays it). This is how long the drives keep
  /// the last torque after the master died (plus their reaction's own time).
  std::uint16_t consumer_timeout_ms = 50;
  /// Written to each drive's 0x6007 (CiA 402 abort connection option code).
  canopen::CommErrorReaction comm_error_reaction = canopen::CommErrorReaction::kQuickStop;
};

enum class SafeReason : std::uint8_t {
  kNone,
  kHeartbeatLost,
  kEmergency,
  kBusOff,
  kNonFiniteCommand,
  kDriveFault,
  kRequested,  ///< requestSafeState(), e.g. the deadline monitor
  kNotBooted,
  /// A drive that had reached operation enabled under goal "enabled" reported
  /// another CiA 402 state without being asked (its own stop input, a quick stop,
  /// a transition to switch on disabled).
  kDriveDroppedOut,
  kStaleFeedback,  ///< a drive's feedback is older than max_feedback_age_periods
};
const char* safeReasonName(SafeReason r) noexcept;

struct JointState {
  double position_rad = 0.0;
  double velocity_rad_s = 0.0;
  double torque_nm = 0.0;     ///< torque actual (0x6077) at the joint
  double commanded_nm = 0.0;  ///< what the last send() put in the RPDO
  /// commanded_nm at the RPDO's resolution (per mille of the rated torque):
  /// the torque the drive applies [N·m]
  double sent_nm = 0.0;
  cia402::State state = cia402::State::kUnknown;
  canopen::NmtState nmt = canopen::NmtState::kUnknown;
  std::int64_t last_heartbeat_ns = 0;
  std::int64_t last_tpdo_ns = 0;   ///< receive() time of the latest TPDO1 [ns]
  std::int64_t last_tpdo2_ns = 0;  ///< receive() time of the latest TPDO2 [ns]
  /// The latest receive() read this drive's TPDO1 and TPDO2: position, velocity
  /// and torque are this cycle's. False: they are older (feedback_age_ns).
  bool fresh = false;
  /// As of the latest receive(): its now_ns minus the older of last_tpdo_ns and
  /// last_tpdo2_ns; ExoDriver::kNoFeedback before both ever arrived [ns].
  std::int64_t feedback_age_ns = std::numeric_limits<std::int64_t>::max();
  std::uint64_t tpdos = 0;
  std::uint64_t missed_pdos = 0;  ///< cycles without a TPDO1 since the previous SYNC
  std::uint64_t emcys = 0;
  std::uint16_t last_emcy_code = 0;
};

/// What a drive said about one scaling value at boot.
struct DriveValueSeen {
  bool read = false;      ///< boot() asked the drive
  bool on_drive = false;  ///< the drive has the object (else: the configured value is used)
  std::uint32_t num = 0;  ///< sub 1 (0x608F increments, 0x6091 motor revs; 0x6076 the value)
  std::uint32_t den = 1;  ///< sub 2 (0x608F motor revs, 0x6091 shaft revs; 0x6076: 1)
  double value = 0.0;     ///< num / den
};

struct DriveIdentity {
  std::uint32_t device_type = 0, vendor = 0, product = 0, revision = 0, serial = 0;
  std::uint32_t rated_torque_mnm = 0;  ///< 0x6076 as read (0: not read or not on the drive)
  DriveValueSeen encoder;              ///< 0x608F
  DriveValueSeen gear;                 ///< 0x6091
  DriveValueSeen rated_torque;         ///< 0x6076 [mN·m]
};

/// Events go to the EventRing given to setEvents() (codes kHal*, source = drive index).

class ExoDriver {
 public:
  /// JointState::feedback_age_ns of a drive that has not sent both TPDOs yet.
  static constexpr std::int64_t kNoFeedback = std::numeric_limits<std::int64_t>::max();

  static Expected<ExoDriver> create(const ExoDriverConfig& config);

  /// Boots the drives on `bus` (setup: blocks up to the configured timeouts).
  /// `pump` runs on every poll (in-process tests step the simulated drives there);
  /// `now` is the clock [ns].
  Expected<void> boot(CanTransport& bus, std::function<void()> pump = {},
                      std::function<std::int64_t()> now = {});

  // ---- the cycle ----
  void receive(CanTransport& bus, std::int64_t now_ns) noexcept;
  /// One torque per drive [N·m, joint side]. Returns kInvalidArgument for a
  /// non-finite command (the safe state is entered the same call).
  Status send(CanTransport& bus, std::span<const double> torque_nm, std::int64_t now_ns) noexcept;
  /// Ask for operation enabled (the drives then step through the CiA 402 sequence
  /// over the next cycles). Refused (kUnavailable, nothing changes) while a cause
  /// persists, whether or not a safe state is latched: the bus is off (as the
  /// latest receive() saw it), a drive is silent (heartbeat timeout) or not
  /// NMT operational, a drive's feedback is stale, a drive is in fault (fault
  /// reaction active, fault: requestFaultReset() first) or its last EMCY had a
  /// non-zero error code (no EMCY 0x0000 "error reset" since: the fault may not
  /// show in its statusword yet), or a drive is still in quick stop active. Error passive is
  /// accepted: frames still flow, and what it costs (late or lost frames) is caught by the
  /// heartbeat and feedback-age limits.
  Status requestEnable(std::int64_t now_ns) noexcept;
  /// Why requestEnable(now_ns) would be refused now, or OK; changes nothing
  /// (a device of several buses asks every bus before enabling any). RT-safe.
  Status enableRefusal(std::int64_t now_ns) const noexcept;
  void requestDisable() noexcept;
  /// Enter the safe state now (the deadline monitor calls this). RT-safe.
  void requestSafeState(SafeReason reason, std::int64_t now_ns) noexcept;
  /// A fault reset edge on the next cycles for drives in fault (CiA 402 bit 7).
  void requestFaultReset() noexcept { fault_reset_ = true; }

  std::size_t driveCount() const noexcept { return n_; }
  const JointState& joint(std::size_t i) const noexcept { return joints_[i]; }
  /// joint(i).feedback_age_ns: how old drive i's position/velocity/torque are [ns].
  std::int64_t feedbackAgeNs(std::size_t i) const noexcept { return joints_[i].feedback_age_ns; }
  /// The configured limit, max_feedback_age_periods × the period [ns].
  std::int64_t maxFeedbackAgeNs() const noexcept { return max_age_ns_; }
  /// Every drive's joint(i).fresh.
  bool allFresh() const noexcept;
  /// The bus state the latest receive() (or boot()) saw.
  BusState busState() const noexcept { return bus_state_; }
  const DriveIdentity& identity(std::size_t i) const noexcept { return ids_[i]; }
  /// Drive i's configuration; after boot() its scaling is the one in use (values
  /// taken from the drive filled in).
  const DriveConfig& drive(std::size_t i) const noexcept { return cfg_.drives[i]; }
  /// Drive i's scaling in use and where each value came from, e.g. "node 2 (elbow):
  /// encoder 4096 counts/rev (0x608F agrees), gear 50 (0x6091 = 50/1 agrees), rated
  /// torque 250 mN·m (0x6076), direction -1, zero offset 0.1 rad"; a value the drive
  /// does not have reads "(configured; the drive has no 0x6091)". Allocates.
  std::string describeScaling(std::size_t i) const;
  bool inSafeState() const noexcept { return safe_ != SafeReason::kNone; }
  SafeReason safeReason() const noexcept { return safe_; }
  std::size_t safeDrive() const noexcept { return safe_drive_; }  ///< which drive caused it
  std::int64_t safeSinceNs() const noexcept { return safe_since_ns_; }
  /// "heartbeat lost: node 3 (elbow) silent for 212 ms" etc. Allocates: not from the cycle.
  std::string describeSafeState() const;
  bool allEnabled() const noexcept;
  std::uint64_t cycles() const noexcept { return cycles_; }
  /// The worst-case bus load create() computed (0 when not checked), the master's
  /// heartbeat included, [0, 1+].
  double busLoadWorst() const noexcept { return bus_load_worst_; }
  /// The part of busLoadWorst() that is the master's heartbeat, [0, 1].
  double masterHeartbeatLoad() const noexcept { return master_hb_load_; }
  /// Heartbeats of the master send() queued since create().
  std::uint64_t masterHeartbeats() const noexcept { return master_heartbeats_; }
  /// Whether the drives watch the master's heartbeat (master_heartbeat_ms > 0).
  bool drivesWatchMaster() const noexcept { return cfg_.master_heartbeat_ms > 0; }
  std::uint64_t sendFailures() const noexcept { return send_failures_; }
  void setEvents(EventRing* events) noexcept { events_ = events; }

 private:
  void enterSafe(SafeReason r, std::size_t drive, std::int64_t now_ns) noexcept;
  void setGoalDisabled() noexcept;
  void checkDrive(std::size_t i, std::int64_t now_ns) noexcept;
  Expected<void> watchMaster(SdoClient& sdo, const DriveConfig& dc);
  Expected<void> checkScaling(SdoClient& sdo, std::size_t i);

  ExoDriverConfig cfg_;
  std::size_t n_ = 0;
  std::int64_t period_ns_ = 1'000'000;
  std::int64_t hb_timeout_ns_ = 200'000'000;
  std::array<JointState, kMaxDrives> joints_{};
  std::array<DriveIdentity, kMaxDrives> ids_{};
  std::array<canopen::PdoMapping, kMaxDrives> rpdo_{}, tpdo1_{}, tpdo2_{};
  std::array<canopen::ProcessImage, kMaxDrives> image_{};
  std::array<std::uint16_t, kMaxDrives> cw_{};
  std::array<bool, kMaxDrives> tpdo_since_sync_{};
  std::array<bool, kMaxDrives> got_tpdo1_{}, got_tpdo2_{};    // in this receive()
  std::array<bool, kMaxDrives> have_tpdo1_{}, have_tpdo2_{};  // ever since boot
  // operation enabled was reached under the present goal "enabled": leaving it now
  // is a drop-out, not a step of the enable sequence
  std::array<bool, kMaxDrives> reached_enabled_{};
  std::int64_t max_age_ns_ = 3'000'000;
  bool sync_started_ = false;       // a SYNC was queued since boot
  std::int64_t sync_start_ns_ = 0;  // the first one's send() time
  BusState bus_state_ = BusState::kErrorActive;
  cia402::Goal goal_ = cia402::Goal::kDisabled;
  bool fault_reset_ = false;
  bool booted_ = false;
  bool synced_once_ = false;
  SafeReason safe_ = SafeReason::kNone;
  std::size_t safe_drive_ = 0;
  std::int64_t safe_since_ns_ = 0;
  std::uint16_t safe_emcy_code_ = 0;
  std::int64_t safe_silence_ns_ = 0;
  std::int64_t safe_age_ns_ = 0;   // kStaleFeedback: the age that tripped it
  bool safe_never_heard_ = false;  // kStaleFeedback: no TPDO pair since boot
  cia402::State safe_state_seen_ = cia402::State::kUnknown;  // kDriveDroppedOut
  std::uint64_t cycles_ = 0;
  std::uint64_t send_failures_ = 0;
  double bus_load_worst_ = 0.0;
  double master_hb_load_ = 0.0;
  std::int64_t master_hb_period_ns_ = 0;  // 0: no heartbeat
  bool master_hb_started_ = false;        // the grid below is set (the first send())
  std::int64_t master_hb_next_ns_ = 0;    // when the next one is due
  std::uint64_t master_heartbeats_ = 0;
  EventRing* events_ = nullptr;
};

}  // namespace hc::hal
