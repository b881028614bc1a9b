#pragma once
/// A simulated CiA 402 servo drive (cyclic synchronous torque) with one joint's
/// physics behind it, independent of any transport: frames go in through
/// handle(), time advances through tick(), and whatever the drive sends is
/// appended to an outbox. DriveBus (drive_bus.hpp) puts several on a CanTransport;
/// tests call handle()/tick() directly.
///
/// What it does (facts: ../shared/notes/canopen.md):
///  - NMT: at power-on (the first handle()/tick()) it sends its boot-up frame and
///    enters pre-operational; start, stop, enter pre-operational, reset node
///    (every object back to its default, boot-up again), reset communication
///    (0x1000–0x1FFF back to defaults, boot-up again). SDO in pre-operational and
///    operational, PDOs in operational only, nothing but NMT when stopped.
///  - Heartbeat producer (0x1017, default 100 ms, 0 = off).
///  - Heartbeat consumer (0x1016, kConsumerEntries entries; CiA 301): an entry
///    watches a node (the NMT master) from the first heartbeat it receives (a
///    boot-up message does not start it); with none for longer than its time (in
///    every NMT state; in stopped without the EMCY): the heartbeat event, once per
///    loss: EMCY 0x8130, the abort connection option code (0x6007, CiA 402) in the
///    CiA 402 state machine, then the NMT consequence of the error behaviour
///    (0x1029:01, CiA 301 V4.2.0 §7.5.2.32: operational → pre-operational by
///    default). The next heartbeat of that node ends the error (EMCY 0x0000 when
///    no other error is present); the CiA 402 state stays where the reaction put it.
///  - SDO server: expedited and segmented download/upload with the toggle check,
///    the CiA 301 abort codes (see kAbort* below).
///  - PDOs: RPDO1/2 (0x1400/0x1401, 0x1600/0x1601) and TPDO1/2 (0x1800/0x1801,
///    0x1A00/0x1A01), remapped only by the CiA 301 procedure. Synchronous RPDO
///    data (transmission type 0–240) takes effect at the next SYNC; at a SYNC the
///    valid TPDOs are sent (type n: every n-th SYNC) with the actual values.
///  - CiA 402: the state machine (cia402::applyControlword), torque only in
///    operation enabled, quick stop (torque 0, then switch on disabled), faults
///    (EMCY, fault reaction, fault; reset by the rising edge of bit 7, EMCY 0x0000).
///    Leaving NMT operational (an NMT command or the heartbeat event) and a
///    heartbeat event apply 0x6007: 0 no action, 1 fault signal (fault reaction
///    active → fault, 0x603F = the cause), 2 disable voltage (switch on disabled),
///    3 quick stop (from operation enabled; switch on disabled from switched on
///    or ready to switch on). The controlword it holds does not undo a reaction
///    (quick stop active + enable operation would be transition 16): only a new
///    command moves the state machine again.
///  - Scaling objects: 0x6076 rated torque, 0x608F position encoder resolution,
///    0x6091 gear ratio (each optional), from the drive's scaling.
///  - Physics: I θ̈ = τ_motor + τ_operator − b θ̇ − τ_c sign(θ̇) (with a stiction
///    band), semi-implicit Euler at a fixed step; an operator arm model
///    τ_operator = K_op (θ_op(t) − θ) + B_op (θ̇_op(t) − θ̇), θ_op a sinusoid.
///  - Fault injection: heartbeats stop, an EMCY + fault, total silence, TPDO delay
///    (from a given time), a drop-out from operation enabled by the drive itself;
///    setFaults() replaces the schedule at run time (ending a fault: the cause gone).
///
/// RT-safe after construction: handle() and tick() are noexcept, never allocate,
/// and every loop is bounded by a constant.

#include <array>
#include <cstddef>
#include <cstdint>

#include "hc/hal/can.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/rt/fixed_vector.hpp"

namespace hc::hal {

/// What a drive appends its frames to (a FixedVector<CanFrame, N> of any N). A
/// full outbox drops the frame and counts it (VirtualDrive::Counters::outbox_full).
using DriveOutbox = FixedVectorBase<CanFrame>;

/// One joint's mechanics, SI units at the joint (after the gear).
struct JointPhysics {
  double inertia_kg_m2 = 0.05;        ///< I, rotor (reflected) + link [kg·m²]
  double viscous_nm_s_per_rad = 0.5;  ///< b [N·m·s/rad]
  double coulomb_nm = 0.2;            ///< τ_c, also the breakaway torque [N·m]
  double stiction_band_rad_s = 1e-3;  ///< |θ̇| below this counts as at rest [rad/s]
  double torque_limit_nm = 20.0;      ///< |τ_motor| at the joint [N·m]
  double step_s = 0.2e-3;             ///< integration step [s]
  double initial_position_rad = 0.0;  ///< θ at power-on [rad]
};

/// One step of the joint's mechanics under a torque `tau_nm` [N·m] (motor and
/// operator, without friction) held over dt [s]: I θ̈ = τ − b θ̇ − τ_c sign(θ̇),
/// static friction holding it at rest up to τ_c, friction never reversing it;
/// semi-implicit Euler. The simulated drive's physics, for whoever simulates a
/// joint without a drive (hc-scenario zwidth, tests). RT-safe.
void stepJointPhysics(const JointPhysics& ph, double tau_nm, double dt, double& pos_rad,
                      double& vel_rad_s) noexcept;

/// The person's arm on the joint: a spring-damper to a scripted motion
/// θ_op(t) = offset + amplitude · sin(2π f t + phase), t from power-on.
/// stiffness = damping = 0: no operator.
struct OperatorModel {
  double stiffness_nm_per_rad = 0.0;  ///< K_op [N·m/rad]
  double damping_nm_s_per_rad = 0.0;  ///< B_op [N·m·s/rad]
  double amplitude_rad = 0.0;         ///< [rad]
  double frequency_hz = 0.0;          ///< [Hz]
  double phase_rad = 0.0;             ///< [rad]
  double offset_rad = 0.0;            ///< [rad]
};

/// Faults to inject. Times are from power-on [ns]; 0 = never.
struct FaultInjection {
  std::int64_t stop_heartbeat_at_ns = 0;  ///< no heartbeat from then on
  std::int64_t emcy_at_ns = 0;            ///< EMCY + CiA 402 fault at that time (once)
  std::uint16_t emcy_code = 0x2310;       ///< its error code (0x2310: continuous overcurrent)
  std::int64_t silent_at_ns = 0;          ///< sends nothing and ignores everything from then on
  std::int64_t pdo_delay_ns = 0;          ///< every TPDO leaves this much later [ns]
  std::int64_t pdo_delay_at_ns = 0;       ///< … from then on (0: from power-on) [ns]
  /// The drive leaves operation enabled by itself (its own stop input, a quick
  /// stop, a disable) at that time, once: the first moment at or after it that it
  /// is in operation enabled. It goes to drop_out_to and does not act on the
  /// controlword it already holds: only a new command moves it (a real drive's
  /// state machine acts on commands; the held 0x000F would undo the drop at once).
  std::int64_t drop_out_at_ns = 0;
  /// Where it drops to: switch on disabled, quick stop active (then switch on
  /// disabled after quick_stop_ns), ready to switch on or switched on.
  cia402::State drop_out_to = cia402::State::kSwitchOnDisabled;
};

struct VirtualDriveConfig {
  std::uint8_t node_id = 1;  ///< 1..127
  /// The drive's own scaling: counts, gear, rated torque (0x6076), velocity unit,
  /// and how it is mounted on the joint (direction, zero offset): the physics is
  /// in the joint's angle, the drive reports counts of it by this scaling.
  cia402::Scaling scaling;
  /// 0x608F (position encoder resolution: sub 1 increments, sub 2 motor
  /// revolutions) and 0x6091 (gear ratio: sub 1 motor revolutions, sub 2 shaft
  /// revolutions), read-only: from `scaling` (cia402::toRatio) unless given here
  /// ({0, 0}: from scaling; anything else is reported as it is, a zero too: a
  /// broken drive); false: the drive has no such object (SDO abort 0x06020000),
  /// as many drives.
  bool encoder_resolution_object = true;
  bool gear_ratio_object = true;
  /// The drive has 0x6076 (rated torque); false: an SDO access aborts 0x06020000.
  bool rated_torque_object = true;
  std::array<std::uint32_t, 2> encoder_resolution{};  ///< {increments, motor revs}; {0, 0}: scaling
  std::array<std::uint32_t, 2> gear_ratio{};          ///< {motor revs, shaft revs}; {0, 0}: scaling
  JointPhysics physics;
  OperatorModel operator_arm;
  FaultInjection faults;
  std::uint16_t heartbeat_ms = 100;                           ///< 0x1017 default [ms]
  std::int8_t default_mode = canopen::kModeCyclicSyncTorque;  ///< 0x6060 at power-on
  std::int64_t fault_reaction_ns = 1'000'000;  ///< fault reaction active → fault [ns]
  std::int64_t quick_stop_ns = 20'000'000;     ///< quick stop active → switch on disabled [ns]
  std::uint32_t vendor_id = 0x000004C3;        ///< 0x1018:01
  std::uint32_t product_code = 0x00000402;     ///< 0x1018:02
  std::uint32_t revision = 0x00010000;         ///< 0x1018:03 (0x1018:04 serial = node id)
  /// The drive has the heartbeat consumer 0x1016 (every entry 0 at power-on);
  /// false: it has none (an SDO access aborts 0x06020000), as some drives.
  bool heartbeat_consumer = true;
  /// The drive has 0x6007; false: an SDO access aborts 0x06020000.
  bool abort_connection_object = true;
  /// 0x6007 after power-on or a reset of the application, 0..3. Drives ship with
  /// other defaults (CiA 402's is 1, fault signal): the master writes its own.
  std::int16_t abort_connection_option = 3;
  /// 0x1029:01 after power-on or a reset of communication, 0..2 (0: pre-operational).
  std::uint8_t error_behavior = 0;
};

/// Validates a configuration (setup): nullptr if fine, else what is wrong (static text).
const char* validateDriveConfig(const VirtualDriveConfig& c) noexcept;

class VirtualDrive {
 public:
  static constexpr std::int64_t kNever = 0;
  static constexpr std::size_t kMaxString = 48;   ///< 0x2000 capacity [bytes]
  static constexpr std::size_t kDelayQueue = 16;  ///< delayed TPDOs in flight
  static constexpr std::size_t kMaxStepsPerCall =
      20000;                                          ///< physics steps per tick (4 s at 0.2 ms)
  static constexpr std::size_t kConsumerEntries = 2;  ///< 0x1016:01..02

  // SDO abort codes the server uses (CiA 301)
  static constexpr std::uint32_t kAbortToggle = 0x05030000;
  static constexpr std::uint32_t kAbortCommand = 0x05040001;
  static constexpr std::uint32_t kAbortReadOnly = 0x06010002;
  static constexpr std::uint32_t kAbortNoObject = 0x06020000;
  static constexpr std::uint32_t kAbortNotMappable = 0x06040041;
  static constexpr std::uint32_t kAbortMapLength = 0x06040042;
  static constexpr std::uint32_t kAbortParamIncompatible = 0x06040043;
  static constexpr std::uint32_t kAbortLength = 0x06070010;
  static constexpr std::uint32_t kAbortTooLong = 0x06070012;
  static constexpr std::uint32_t kAbortNoSub = 0x06090011;
  static constexpr std::uint32_t kAbortInvalidValue = 0x06090030;
  static constexpr std::uint32_t kAbortValueTooHigh = 0x06090031;
  static constexpr std::uint32_t kAbortValueTooLow = 0x06090032;
  static constexpr std::uint32_t kAbortDeviceState = 0x08000022;

  /// Frames seen and sent, and what went wrong (monotonic since construction).
  struct Counters {
    std::uint64_t frames_in = 0;   ///< frames addressed to this drive (NMT, SYNC, RPDO, SDO)
    std::uint64_t frames_out = 0;  ///< frames appended to an outbox
    std::uint64_t syncs = 0;
    std::uint64_t rpdos = 0;
    std::uint64_t tpdos = 0;
    std::uint64_t sdo_requests = 0;
    std::uint64_t sdo_aborts = 0;  ///< aborts sent
    std::uint64_t heartbeats = 0;
    std::uint64_t emcys = 0;
    std::uint64_t rpdo_length_errors = 0;
    std::uint64_t outbox_full = 0;  ///< frames lost to a full outbox
    std::uint64_t delay_queue_full = 0;
    std::uint64_t physics_lag_skips = 0;    ///< ticks that jumped time (> kMaxStepsPerCall steps)
    std::uint64_t ignored_silent = 0;       ///< frames ignored after going silent
    std::uint64_t heartbeats_consumed = 0;  ///< heartbeats of a node an entry watches
    std::uint64_t heartbeat_events = 0;     ///< consumer timeouts (once per loss)
  };

  explicit VirtualDrive(const VirtualDriveConfig& config) noexcept;

  /// A frame from the bus (anything; the drive keeps what is addressed to it).
  void handle(const CanFrame& in, std::int64_t now_ns, DriveOutbox& out) noexcept;
  /// Advances time to now: physics, heartbeat, fault timers, delayed TPDOs.
  void tick(std::int64_t now_ns, DriveOutbox& out) noexcept;

  // ---- observers (tests, the program's summary) ----
  std::uint8_t nodeId() const noexcept { return cfg_.node_id; }
  const VirtualDriveConfig& config() const noexcept { return cfg_; }
  bool poweredOn() const noexcept { return powered_; }
  canopen::NmtState nmtState() const noexcept { return nmt_; }
  cia402::State driveState() const noexcept { return state_; }
  std::uint16_t statusword() const noexcept;
  bool silent() const noexcept { return silent_; }
  double positionRad() const noexcept { return pos_; }
  double velocityRadS() const noexcept { return vel_; }
  /// The motor torque at the joint from now on [N·m] (0 unless operation enabled).
  double motorTorqueNm() const noexcept { return commandedTorqueNm(); }
  double operatorTorqueNm() const noexcept { return tau_op_; }
  /// The motor's work on the joint since construction, Σ τ_motor·Δθ over the
  /// physics steps [J] (ground truth for the energy a port observer books).
  double motorWorkJ() const noexcept { return motor_work_j_; }
  /// θ_op at physics time t from power-on [s].
  double operatorTargetRad(double t_s) const noexcept;
  std::int64_t physicsTimeNs() const noexcept { return sim_ns_ - boot_ns_; }
  std::uint8_t errorRegister() const noexcept { return error_register_; }
  std::uint16_t errorCode() const noexcept { return error_code_; }
  const Counters& counters() const noexcept { return counters_; }
  const canopen::PdoMapping& rpdo(std::size_t i) const noexcept { return rpdo_[i].map; }
  const canopen::PdoMapping& tpdo(std::size_t i) const noexcept { return tpdo_[i].map; }
  bool rpdoValid(std::size_t i) const noexcept { return (rpdo_[i].cob_id & 0x80000000u) == 0; }
  bool tpdoValid(std::size_t i) const noexcept { return (tpdo_[i].cob_id & 0x80000000u) == 0; }

  /// Injects a fault now (as FaultInjection::emcy_at_ns does): EMCY `code`, fault reaction.
  void injectFault(std::uint16_t code, std::int64_t now_ns, DriveOutbox& out) noexcept;
  /// Replaces the fault schedule (times from power-on, as in the config). What the
  /// old one had started ends (heartbeats resume, the silence and the TPDO delay
  /// end: TPDOs already delayed still leave at their time) unless the new one has it
  /// due; its one-shot faults (EMCY, drop-out) are armed again. Unchecked: give it
  /// what validateDriveConfig accepts.
  void setFaults(const FaultInjection& faults) noexcept;
  /// When the drive powered on (the time its fault schedule counts from) [ns].
  std::int64_t powerOnNs() const noexcept { return boot_ns_; }

  // ---- the heartbeat consumer ----
  /// 0x1016:i+1 (i < kConsumerEntries).
  std::uint32_t consumerEntry(std::size_t i) const noexcept { return consumers_[i].entry; }
  /// 0x6007 now.
  std::int16_t abortConnectionOption() const noexcept { return abort_option_; }
  /// 0x1029:01 now.
  std::uint8_t errorBehavior() const noexcept { return error_behavior_; }
  /// A consumer's heartbeat event is present (EMCY 0x8130 sent, no heartbeat since).
  bool heartbeatErrorActive() const noexcept { return comm_error_; }
  /// When the latest heartbeat event happened (0: never) [ns, the caller's clock].
  std::int64_t lastHeartbeatEventNs() const noexcept { return hb_event_ns_; }
  /// When entry i last received its node's heartbeat (0: never since it was set) [ns].
  std::int64_t consumerLastHeardNs(std::size_t i) const noexcept { return consumers_[i].last_ns; }

 private:
  enum class Type : std::uint8_t { kU8, kU16, kU32, kI8, kI16, kI32, kString };
  struct Pdo {
    std::uint32_t cob_id = 0;                                      ///< bit 31 = invalid
    std::uint8_t transmission = 1;                                 ///< 0x14xx/0x18xx sub2
    std::uint8_t count = 0;                                        ///< mapping sub0
    std::array<std::uint32_t, canopen::kMaxPdoEntries> entries{};  ///< mapping sub1..8
    canopen::PdoMapping map;      ///< what count/entries/cob_id describe (rebuilt on change)
    std::uint8_t sync_count = 0;  ///< TPDO: SYNCs since the last transmission
    bool pending = false;         ///< RPDO: data received since the last SYNC
    CanFrame frame;               ///< RPDO: the last one received
  };
  enum class SdoState : std::uint8_t { kIdle, kDownload, kUpload };
  struct Delayed {
    std::int64_t due_ns = 0;
    CanFrame frame;
  };

  void powerOn(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void resetApplication() noexcept;
  void resetCommunication() noexcept;
  void bootUp(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void emit(const CanFrame& f, DriveOutbox& out) noexcept;
  void handleFrame(const CanFrame& in, std::int64_t now_ns, DriveOutbox& out) noexcept;
  void flushResetEmcy(DriveOutbox& out) noexcept;
  void handleNmt(const CanFrame& f, std::int64_t now_ns, DriveOutbox& out) noexcept;
  void handleSync(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void handleRpdo(std::size_t i, const CanFrame& f, std::int64_t now_ns, DriveOutbox& out) noexcept;
  void applyRpdo(std::size_t i) noexcept;
  void handleSdo(const CanFrame& f, DriveOutbox& out) noexcept;
  void sdoAbort(std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                DriveOutbox& out) noexcept;
  void sdoRespond(const std::array<std::uint8_t, 8>& d, DriveOutbox& out) noexcept;
  void sendTpdos(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void sendEmcy(std::uint16_t code, DriveOutbox& out) noexcept;
  void faultTimers(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void leaveOperational(canopen::NmtState to, std::int64_t now_ns) noexcept;
  void abortConnection(std::uint16_t cause, std::int64_t now_ns) noexcept;
  // heartbeat consumer
  bool consumeHeartbeat(const CanFrame& f, std::int64_t now_ns, DriveOutbox& out) noexcept;
  void consumerTimers(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void heartbeatEvent(std::int64_t now_ns, DriveOutbox& out) noexcept;
  void endCommError() noexcept;
  std::uint32_t writeConsumer(std::uint8_t sub, std::uint32_t v) noexcept;

  // object dictionary
  /// The type of (index, sub), or an abort code (0 = exists).
  std::uint32_t lookup(std::uint16_t index, std::uint8_t sub, Type& type,
                       bool& writable) const noexcept;
  static std::size_t typeSize(Type t) noexcept;
  /// Reads an object into buf (up to kMaxString bytes); returns an abort code or 0.
  std::uint32_t readObject(std::uint16_t index, std::uint8_t sub, std::uint8_t* buf,
                           std::size_t& len) const noexcept;
  /// Writes an object; returns an abort code or 0.
  std::uint32_t writeObject(std::uint16_t index, std::uint8_t sub, const std::uint8_t* buf,
                            std::size_t len) noexcept;
  std::uint32_t writePdoComm(Pdo& p, bool rx, std::uint8_t sub, std::uint32_t v) noexcept;
  std::uint32_t writePdoMapping(Pdo& p, bool rx, std::uint8_t sub, std::uint32_t v) noexcept;
  static bool mappable(bool rx, std::uint16_t index, std::uint8_t sub, std::uint8_t bits) noexcept;
  static void rebuild(Pdo& p) noexcept;

  // CiA 402 and physics
  void applyControlword(std::int64_t now_ns) noexcept;
  void setState(cia402::State s, std::int64_t now_ns) noexcept;
  void advance(std::int64_t now_ns) noexcept;
  void step(double dt, double t_s) noexcept;
  void updateImage() noexcept;
  double commandedTorqueNm() const noexcept;

  VirtualDriveConfig cfg_;
  bool powered_ = false;
  bool silent_ = false;
  bool heartbeat_stopped_ = false;
  bool emcy_injected_ = false;
  bool dropped_out_ = false;   ///< the drop-out of the schedule happened
  bool hold_cw_ = false;       ///< after a drop-out: wait for a new controlword
  std::uint16_t held_cw_ = 0;  ///< … other than this one
  std::int64_t boot_ns_ = 0;
  std::int64_t now_ns_ = 0;  ///< the time of the handle()/tick() in progress
  bool reset_emcy_pending_ = false;
  canopen::NmtState nmt_ = canopen::NmtState::kBootUp;
  std::uint16_t heartbeat_ms_ = 100;
  std::int64_t next_heartbeat_ns_ = 0;

  // CiA 402
  cia402::State state_ = cia402::State::kSwitchOnDisabled;
  std::int64_t state_since_ns_ = 0;
  std::uint16_t controlword_ = 0;
  std::uint16_t previous_cw_ = 0;
  std::int8_t mode_ = canopen::kModeCyclicSyncTorque;
  std::int16_t target_torque_ = 0;  ///< 0x6071 [per mille of rated]
  std::uint8_t error_register_ = 0;
  std::uint16_t error_code_ = 0;  ///< 0x603F

  // heartbeat consumer, communication errors
  struct Consumer {
    std::uint32_t entry = 0;   ///< 0x1016:i+1
    bool armed = false;        ///< a heartbeat (not a boot-up) came since it was set
    bool expired = false;      ///< its event happened, no heartbeat since
    std::int64_t last_ns = 0;  ///< when its node's last heartbeat came
  };
  std::array<Consumer, kConsumerEntries> consumers_{};
  std::int16_t abort_option_ = 3;    ///< 0x6007
  std::uint8_t error_behavior_ = 0;  ///< 0x1029:01
  bool comm_error_ = false;          ///< a heartbeat event is present
  std::int64_t hb_event_ns_ = 0;

  // PDOs, SDO
  std::array<Pdo, 2> rpdo_{};
  std::array<Pdo, 2> tpdo_{};
  canopen::ProcessImage image_;
  FixedVector<Delayed, kDelayQueue> delayed_;
  SdoState sdo_state_ = SdoState::kIdle;
  bool sdo_toggle_ = false;
  std::uint16_t sdo_index_ = 0;
  std::uint8_t sdo_sub_ = 0;
  std::size_t sdo_size_ = 0;  ///< download: indicated size (0 = not indicated); upload: total
  std::size_t sdo_offset_ = 0;
  std::array<std::uint8_t, kMaxString> sdo_buf_{};
  std::array<char, kMaxString> manufacturer_string_{};  ///< 0x2000
  std::size_t manufacturer_len_ = 0;

  // physics (SI at the joint)
  std::int64_t sim_ns_ = 0;  ///< physics integrated up to here [ns, the caller's clock]
  std::int64_t step_ns_ = 200'000;
  double pos_ = 0.0, vel_ = 0.0, tau_motor_ = 0.0, tau_op_ = 0.0;
  double motor_work_j_ = 0.0;  ///< Σ τ_motor·Δθ [J]

  Counters counters_;
};

}  // namespace hc::hal
