#pragma once
/// The haptic coupling loop as library code. One cycle is a short driver that
/// only calls named phases, each timed by the deadline monitor:
///
///   read     the haptic device's joints (HapticDevice::read: on CAN, the TPDOs,
///            heartbeats, EMCYs and bus state of every bus; the device's own safe state)
///   targets  the exoskeleton's forward kinematics → the operator's hand → the
///            target of the manikin's hand control point (by displacement from
///            where both started), checked against a maximum operator speed;
///            with guides (CouplingConfig::guides), the guides' step between the
///            operator's targets and the control points (below); with the
///            virtual coupling (VirtualCouplingConfig), its wrench on the
///            manikin's hand port in place of the hand's target
///            with network targets (CouplingConfig::network_targets,
///            network_targets.hpp), then the network's samples checked by a
///            TargetGate and set on their points (the hand's too, in place of the
///            exoskeleton's, if hand_from_network), and the gate's liveness
///   world    the manikin's controller step (eq. 10, joint limits, contacts)
///   contact  the part of the world step that is its contact phase (collision
///            detection of the manikin's skin against the scene's environment and
///            itself, and the contact rows): the controller measures it
///            (ControllerData::contact_phase_ns) and the loop reports it as its own
///            phase with its own budget, carved out of the world phase's (see below)
///   haptic   the haptic port: the hand spring's force reflected to the
///            operator, τ = −g J_exoᵀ f (linear part; CouplingConfig::feedback
///            kWrench: the whole wrench, τ = −g J_exoᵀ W), J_exo's columns in
///            device order by name; with a guide on the hand, the guide's pull
///            (below). What the exo cannot render of it (the part in Ker(J_exoᵀ),
///            mapWrenchToJoints) is reported, and the gain's share of the
///            operator's energy booked (CouplingState::gain_hidden_j)
///   hook     the user's noexcept hook, between "state computed" and "command
///            written": it sees the state and may change the command
///   write    the safety gate, the device port's passivity controller, then
///            HapticDevice::write (limits, RPDOs, SYNC per bus)
///
/// The device port (control/device_port.hpp, CouplingConfig::device_port): after
/// a read with every joint valid, the observer books the interval since the last
/// one, E += −τ_heldᵀΔθ, τ_held the command the drives held over it (on the bus
/// the command of delay_cycles = 1 before the last: the drives sample at the
/// previous SYNC); checked against the simulated joints' own work
/// (DevicePortLoop.TheObserverIsTheMotorsWorkWithTheBusDelay). In the write
/// phase, after the hook and the gate: a zeroed command (safe state, warm-up) is
/// recorded as sent and nothing is added to it; any other is clipped to the
/// device's torque limits and filtered (the Hannaford–Ryu or tank damper at the
/// joints' velocity, if configured). After the write the record is replaced by
/// what the device applied (its rate limit, the RPDO's resolution:
/// DeviceJointState::sent_nm). A resume starts the port again at the next
/// reading. Its energy, minimum, bound, tank, dissipation and counters are in
/// CouplingState and LoopStatus beside the manikin's passivity observer.
///
/// Passive virtual guides (guides/guides.hpp): CouplingConfig::guides is set up
/// in create() on the controller's points (their K and B_c, the loop's period) and
/// initialized with the start targets. Each cycle the operator's targets are every
/// point's held start target and the hand's target from the exoskeleton (after the
/// speed check); guides::step (scene time: seconds since create) turns them into
/// the control points' targets, and the loop sets every guided point's and the
/// hand's. The guide's reaction is the operator's: with a guide on the hand,
///   f = (1 − w) f_cp + w F_op        (linear parts)
/// where f_cp is the hand spring's force on the manikin, F_op the guide's
/// operator spring on its mechanism (GuideState::operator_wrench, pulling it
/// towards the operator's target) and w its engagement: at w = 1 the operator
/// feels the guide's spring, which pulls his hand back onto the guide (off the
/// axis, F_op points along the offset and −g F_op against it), at w = 0 the hand
/// spring as without a guide. The passivity observer stays the operator's view:
/// a guided point's operator work is its guide's operator port
/// (GuideLedger::operator_port_j) in place of the controller's point port, and
/// the initial storage it is judged against includes the guides' tanks. A
/// refused guides::step is a fault (kGuideRefused), as a refused target is. Without
/// guides the cycle is the same as before they existed. The guides are not
/// re-initialized on a resume: the manikin's targets go on from where they were
/// (no jump) and the operator's from where the hand is re-anchored.
///
/// The safety gate: any fault seen in this cycle — a phase the monitor closed
/// with kSafeState (hard limit crossed, N overruns in a row), a target the loop
/// or the controller refused, a guides step that was not OK, a controller step that was not OK, a
/// non-finite command, the driver's own safe state — zeroes the command and puts the exoskeleton in
/// its safe state *before* this cycle's write: the RPDOs of the cycle that saw the fault carry
/// torque 0 + quick stop. A monitor request raised at endCycle (the N-th overrun) reaches the bus
/// in the next cycle's write. The loop's reason is latched (first cause, its time) and pushed to
/// the event ring; nothing leaves it but requestResume() after the cause is gone.
///
/// The contact phase happens inside the controller's step, so the loop cannot
/// open a span around it; the monitor's phases are disjoint shares of the cycle
/// (their budgets add up to at most the cycle budget), so the world phase's
/// figure is its span *minus* the contact phase's duration and the contact phase
/// is closed right after it with the controller's figure: world + contact = the
/// span of the step, each judged against its own budget (the contact budget,
/// CouplingConfig::contact_budget_fraction, is taken out of the world phase's).
/// The controller times its contact phase on the monotonic clock, the loop its
/// phases on the loop's clock: on the real clock (a deployment) they are the
/// same clock; under a VirtualClock or a replayed clock the other phases read the
/// simulated time (0 unless a test moves it) while the contact phase is still a
/// real measurement of this machine's work (the world phase's figure is then
/// clamped at 0). A contact overrun is a phase overrun like any other (counted,
/// an event on the first of a streak); it escalates only through the cycle time
/// (hard limit, N overruns in a row), as every phase does. Without contacts (no
/// environment, or a device loop) the contact phase records 0.
///
/// The device's joints are mapped to the exoskeleton model's joints by name
/// (HapticDevice::jointName = the URDF joint), never by position.
///
/// run() owns the timing: the periodic executor on the loop's clock (the real
/// one, a VirtualClock that jumps to each release, or a replayed one), the
/// real-time set-up of the calling thread, overrun accounting, the device's
/// poll() after each cycle (simulated drives), a status snapshot for a non-RT
/// reader, and a clean stop (the drives brought to their safe state before it
/// returns). When a fault is latched, the last kFaultLogCycles cycles' state and
/// command are frozen in faultLog() for whoever reports it.
///
/// CouplingLoop::create() and run()'s set-up are setup (allocate, validate, may
/// fail with a message); cycle(), requestSafeState() and requestResume() are
/// RT-safe: noexcept, no allocation, bounded by the models.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "hc/control/controller.hpp"
#include "hc/control/device_port.hpp"
#include "hc/coupling/network_targets.hpp"
#include "hc/coupling/target_gate.hpp"
#include "hc/guides/guides.hpp"
#include "hc/hal/haptic_device.hpp"
#include "hc/rt/deadline_monitor.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/executor.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/rt_setup.hpp"
#include "hc/rt/triple_buffer.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/model.hpp"

namespace hc::coupling {

class CouplingLoop;

/// The loop's phases, in cycle order (deadline-monitor phase indices).
enum LoopPhase : std::size_t {
  kPhaseRead = 0,
  kPhaseTargets = 1,
  kPhaseWorld = 2,
  kPhaseContact = 3,  ///< measured by the controller inside the world step (file comment)
  kPhaseHaptic = 4,
  kPhaseHook = 5,
  kPhaseWrite = 6,
  kPhaseCount = 7,
};
const char* loopPhaseName(std::size_t phase) noexcept;

/// Why the loop put the exoskeleton in its safe state (bits of CouplingState::faults).
enum class LoopFault : std::uint8_t {
  kNone = 0,
  kDeviceSafeState = 1,   ///< the device entered its own (HapticDevice::describeSafeState)
  kMonitor = 2,           ///< the deadline monitor asked (hard limit or N overruns in a row)
  kTargetTooFast = 3,     ///< the operator's hand moved faster than max_operator_speed
  kTargetRefused = 4,     ///< the controller refused the hand's target (its fault bits say why)
  kWorldStepFailed = 5,   ///< controllerStep returned non-OK (its fault bits say why)
  kNonFiniteCommand = 6,  ///< the torque command was NaN/Inf after the hook
  kRequested = 7,         ///< requestSafeState()
  kShutdown = 8,          ///< run() ended (duration, stop request): the drives brought to rest
  kGuideRefused = 9,      ///< guides::step refused its inputs (its message says which)
};
const char* loopFaultName(LoopFault f) noexcept;

/// What the haptic port feeds back of the hand spring's wrench (CouplingConfig::feedback).
enum class FeedbackMode : std::uint8_t {
  kForce,   ///< its force only: τ = −g J_linᵀ f (the linear rows of J_exo)
  kWrench,  ///< force and torque: τ = −g J_exoᵀ W
};
const char* feedbackModeName(FeedbackMode m) noexcept;

/// The damping of the split in mapWrenchToJoints: Jᵀ M⁻¹ J + λ² I [m²].
inline constexpr double kFeedbackDamping = 1e-8;

/// The haptic port's mapping: τ_i = −g (Jᵀ W)_{c_i} for device joint i, whose
/// column of J is columns[i] (J: the exo hand frame's 6 × nv Jacobian in sim's
/// convention, [linear; angular], world-aligned axes at the frame's origin; W
/// [N; N·m] in the same axes at the same point). With `unrendered`, also the
/// part of W the device cannot render, W_n ∈ Ker(Jᵀ): a wrench the joints
/// neither feel nor produce (with fewer than 6 joints the exo's structure takes
/// it, along the directions it does not let the hand move). Ker(Jᵀ) is fixed
/// by J, but the split W = W_r + W_n is not: it needs a metric on wrenches.
/// W_r is the smallest wrench that gives the same joint torques, |W_r|² =
/// |F|² + |T|²/L² (a torque counted as the force at the lever L = lever_m
/// [m]): W_r = M⁻¹ J x, (Jᵀ M⁻¹ J + λ² I) x = Jᵀ W, M⁻¹ = diag(I, L² I), λ² =
/// kFeedbackDamping (bounded near singularities). Jᵀ W_n = λ² x ≈ 0: W_n does
/// no work on any motion of the device. RT-safe (no allocation; n ≤ kMaxDrives).
void mapWrenchToJoints(const sim::Jacobian& J, std::span<const int> columns, const sim::Vec6& W,
                       double gain, std::span<double> torque_nm, sim::Vec6* unrendered,
                       double lever_m = 0.1) noexcept;

/// The state a cycle computed, as the hook sees it (valid during the hook only).
struct CycleView {
  std::uint64_t index = 0;  ///< cycles since create()
  std::int64_t wake_ns = 0;
  const hal::HapticDevice* device = nullptr;       ///< joint states (device order), safe state
  const sim::Se3* operator_hand = nullptr;         ///< exo hand pose (device frame = world) [m]
  const control::Target* hand_target = nullptr;    ///< what the manikin's hand was given
  const control::ControllerData* world = nullptr;  ///< the manikin's controller state
  bool safe = false;  ///< a fault is latched: the command will be zeroed anyway
};

/// The command the write phase sends; the hook may change it.
struct Command {
  std::array<double, kMaxDrives> torque_nm{};  ///< per device joint (device order) [N·m]
  std::size_t joints = 0;
};

/// The user's hook (RT context: noexcept, no allocation, bounded).
using CycleHook = void (*)(const CycleView& view, Command& command, void* user) noexcept;

/// The loop's clock: now() [ns] and sleepUntil(t) (absolute). Unset members mean
/// the real monotonic clock and clock_nanosleep(TIMER_ABSTIME). Every time the
/// loop and its devices read goes through it (recording and replay rely on that).
struct LoopClock {
  std::int64_t (*now_fn)(void* user) noexcept = nullptr;
  void (*sleep_fn)(void* user, std::int64_t t_ns) noexcept = nullptr;
  void* user = nullptr;
  std::int64_t operator()() const noexcept { return now(); }
  std::int64_t now() const noexcept;
  void sleepUntil(std::int64_t t_ns) const noexcept;
};

/// A simulated clock that jumps to each release: deterministic, never sleeps
/// (tests, --virtual-time). RT-safe.
class VirtualClock {
 public:
  explicit VirtualClock(std::int64_t start_ns = 1'000'000'000) noexcept : t_(start_ns) {}
  std::int64_t now() const noexcept { return t_; }
  void sleepUntil(std::int64_t t_ns) noexcept {
    if (t_ns > t_) t_ = t_ns;
  }
  void advance(std::int64_t dt_ns) noexcept { t_ += dt_ns > 0 ? dt_ns : 0; }
  /// A LoopClock reading this one (valid while it lives).
  LoopClock clock() noexcept;

 private:
  std::int64_t t_;
};

/// Colgate & Adams's virtual coupling between the device and the manikin: a
/// spring-damper between the operator's hand pose (the exo hand, mapped as the
/// hand target is) and the manikin's hand, whose wrench W acts on both ends —
/// on the manikin through a controller wrench port at the hand point's frame
/// (named "virtual_coupling"), on the device as −g J_exoᵀ W (the haptic port,
/// CouplingConfig::feedback).
///   W = K e + B (v_d − v),  e = [p_d − p; log(R_d Rᵀ)] (world-aligned)
/// K = diag(stiffness_n_m · I, stiffness_nm_rad · I), B likewise; v the
/// port's velocity of the last step. The hand control point is not driven by
/// the operator's target: each cycle its target is the manikin's hand itself
/// (its spring at rest) moving at the operator's velocity, so its damper B_c
/// (v_d − v) stays in eq. 10, implicit. A slack point (cleared target) leaves
/// only the joints' damping under the explicit coupling spring, which diverged
/// within a few steps on the shipped humanoid (VirtualCoupling test). The
/// haptic port feeds back W plus that damper's wrench. The coupling's stored
/// energy ½ eᵀ K e and what B dissipated, Σ (v_d − v)ᵀ B (v_d − v) T, are in
/// CouplingState. Not with guides (create() refuses both).
struct VirtualCouplingConfig {
  bool enabled = false;
  double stiffness_n_m = 300.0;   ///< K [N/m], > 0
  double stiffness_nm_rad = 3.0;  ///< K_rot [N·m/rad], > 0
  double damping_n_s_m = 20.0;    ///< B [N·s/m], >= 0
  double damping_nm_s_rad = 0.3;  ///< B_rot [N·m·s/rad], >= 0
};

struct CouplingConfig {
  double rate_hz = 1000.0;                  ///< the cycle rate [Hz], 100..10000
  std::string hand_point = "r_hand";        ///< the manikin's control point the hand drives
  std::string exo_hand_frame = "exo_hand";  ///< the exoskeleton's frame at the operator's hand
  double feedback_gain = 1.0;               ///< share of the hand force fed back, [0, 1]
  /// the hand spring's force only (as before) or its whole wrench (file comment)
  FeedbackMode feedback = FeedbackMode::kForce;
  /// The lever L [m] of the unrendered wrench's split (mapWrenchToJoints): a
  /// torque T weighs as the force T/L. The hand's scale: 0.1 m. [0.001, 10].
  double feedback_lever_m = 0.1;
  /// The fastest hand motion the loop accepts [m/s] and [rad/s]: faster is a
  /// sensor fault (a glitching encoder, a decoding error), not a person. Between
  /// two readings the hand may move v·(the longer of the time since the last
  /// accepted target and the previous cycle's length, plus one period): the
  /// drives sample at the previous cycle's SYNC. The controller's own jump
  /// bound is set to v·(hard limit) as a backstop.
  double max_operator_speed_m_s = 2.0;
  double max_operator_rate_rad_s = 20.0;
  /// The deadline monitor: cycle budget (share of the period), the hard limit
  /// [periods] and the overruns in a row that ask for the safe state.
  double cycle_budget_fraction = 0.8;
  double hard_limit_periods = 3.0;
  std::uint32_t max_consecutive_overruns = 5;
  /// The contact phase's budget, as a share of the period (dimensionless: 0.1 is
  /// 100 µs at 1 kHz), taken out of the world phase's budget (the world phase
  /// keeps the rest; file comment). In (0, half the world phase's share]: the
  /// world phase has 0.5 × cycle_budget_fraction of the period (0.4 at the
  /// default 0.8), so at most 0.2 by default.
  double contact_budget_fraction = 0.1;
  /// The first cycles after create() run every phase but write torque 0 and are
  /// not judged by the deadline monitor: a first execution is slow (cold caches
  /// and TLB, page faults on data first touched; under an emulator the code's
  /// translation: 100+ ms for the first cycle under qemu's TCG), and a cycle that
  /// commands no torque cannot hurt by being late. Every other fault latches in
  /// them as in any cycle. 0..100.
  std::uint32_t warmup_cycles = 1;
  CycleHook hook = nullptr;
  void* hook_user = nullptr;
  LoopClock clock;
  EventRing* events = nullptr;  ///< loop, monitor, controller and driver events
  /// Passive virtual guides between the operator's targets and the control points
  /// (file comment; guides::GuideModel::create checks them: a bad guide fails
  /// create() with its message). Empty: none. Setup data.
  std::vector<guides::GuideConfig> guides;
  /// Virtual coupling (VirtualCouplingConfig); off by default.
  VirtualCouplingConfig virtual_coupling;
  /// The device port's passivity observer and controller (control/device_port.hpp;
  /// file comment, the write phase). period_s is set from rate_hz; each joint's
  /// torque_limit_nm from the device (HapticDevice::torqueLimitNm) where it
  /// says, else as given here. Default: the observer only (kOff).
  control::DevicePortConfig device_port;
  /// Control-point targets from the network (network_targets.hpp): polled and
  /// checked by a TargetGate in the targets phase. Off without a source.
  NetworkTargetsConfig network_targets;
};

/// One cycle as the fault log keeps it.
struct CycleRecord {
  std::uint64_t cycle = 0;
  std::int64_t wake_ns = 0;
  std::array<double, kMaxDrives> position_rad{};  ///< device joints (device order)
  std::array<double, kMaxDrives> velocity_rad_s{};
  std::array<double, kMaxDrives> torque_nm{};  ///< the command written (after the gate)
  sim::Vec3 hand_target_m = sim::Vec3::Zero();
  sim::Vec3 force_n = sim::Vec3::Zero();
  LoopFault fault = LoopFault::kNone;  ///< the loop's latched cause after this cycle
};
inline constexpr std::size_t kFaultLogCycles = 64;

/// A snapshot of the loop for a non-RT reader (status line, telemetry).
struct LoopStatus {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;       ///< executor: cycles that ended after the next release
  std::uint64_t missed = 0;         ///< executor: releases skipped
  std::int64_t worst_wake_ns = 0;   ///< worst wake-up latency so far
  std::int64_t worst_cycle_ns = 0;  ///< worst cycle compute time so far
  std::int64_t now_ns = 0;
  double tracking_error_m = 0.0;
  double force_n = 0.0;
  /// energy in through the operator's ports: the control points', a guided
  /// point's through its guide (file comment) [J]
  double observer_j = 0.0;
  double observer_min_j = 0.0;  ///< its minimum (the passivity observer)
  /// what the exo cannot render of the wrench fed back (CouplingState)
  double unrendered_force_n = 0.0;
  double unrendered_torque_nm = 0.0;
  double gain_hidden_j = 0.0;  ///< CouplingState::gain_hidden_j [J]
  /// the device port (CouplingState's fields of the same names)
  double device_port_j = 0.0;
  double device_port_min_j = 0.0;
  double device_port_bound_j = 0.0;
  double device_port_tank_j = 0.0;
  double device_port_dissipated_j = 0.0;
  double device_port_damping = 0.0;
  std::uint64_t device_port_active = 0;
  std::uint64_t device_port_saturated = 0;
  std::uint64_t device_port_below_speed = 0;
  bool hand_guided = false;          ///< a guide is on the hand point
  double guide_w = 0.0;              ///< the hand guide's engagement [0, 1]
  double guide_force_n = 0.0;        ///< |F_op| linear of the hand guide [N]
  double guide_distance_m = 0.0;     ///< the manikin's hand from its guide's set [m]
  int contact_rows = 0;              ///< the last step's contact rows (0 without an environment)
  double max_penetration_m = 0.0;    ///< the last step's deepest penetration [m]
  double worst_penetration_m = 0.0;  ///< the deepest since create() [m]
  LoopFault fault = LoopFault::kNone;
  hal::SafeReason device_reason = hal::SafeReason::kNone;
  /// network targets (CouplingConfig::network_targets): the gate's verdicts
  /// summed over points (index: TargetVerdict), its silences, the controller's
  /// refusals of accepted ones, and the points silent now (bit = gate point)
  std::array<std::uint64_t, kTargetVerdictCount> net_verdicts{};
  std::uint64_t net_timeouts = 0;
  std::uint64_t net_setter_refused = 0;
  std::uint32_t net_silent_mask = 0;
};

/// What the loop latched and measured; all mutable state lives here.
struct CouplingState {
  std::uint64_t cycles = 0;
  std::uint64_t safe_cycles = 0;       ///< cycles that wrote the safe command
  LoopFault fault = LoopFault::kNone;  ///< the first cause since the last resume
  std::int64_t fault_ns = 0;           ///< when it was seen (the cycle's time)
  std::uint64_t fault_cycle = 0;       ///< in which cycle
  std::uint64_t fault_detail = 0;      ///< controller fault bits / monitor reason
  FaultLatch faults;                   ///< every cause, bit = LoopFault
  std::uint64_t refused_targets = 0;
  std::uint64_t monitor_requests = 0;
  std::uint64_t hook_calls = 0;
  std::uint64_t send_errors = 0;  ///< write phases whose frames were not all queued
  // the last cycle
  sim::Se3 operator_hand;                 ///< exo hand pose [m]
  control::Target hand_target;            ///< the target given to the manikin's hand
  Command command;                        ///< what the write phase sent (after the gate)
  sim::Vec3 force_n = sim::Vec3::Zero();  ///< the hand spring's force on the manikin [N]
  /// the hand spring's wrench on the manikin (cd.wrench of the hand) [N; N·m]
  sim::Vec6 hand_wrench = sim::Vec6::Zero();
  /// f of the haptic port [N]: force_n, or with a guide on the hand the blend
  /// (1 − w) force_n + w F_op (file comment); the operator's hand gets −g f
  sim::Vec3 haptic_force_n = sim::Vec3::Zero();
  /// W of the haptic port [N; N·m]: the hand spring's wrench (world-aligned, at
  /// the hand), or with a guide the blend (1 − w) W_cp + w F_op; in force mode
  /// its torque is 0 (not fed back). haptic_force_n is its linear part.
  sim::Vec6 haptic_wrench = sim::Vec6::Zero();
  /// |W_n| of haptic_wrench: the part in Ker(J_exoᵀ), which the exo cannot
  /// render (mapWrenchToJoints), force [N] and torque [N·m], and their largest
  /// since create(); 0 while nothing is fed back
  double unrendered_force_n = 0.0;
  double unrendered_torque_nm = 0.0;
  double worst_unrendered_force_n = 0.0;
  double worst_unrendered_torque_nm = 0.0;
  /// The feedback gain's share of the operator's energy [J]: Σ (1 − g)·ΔE_k over
  /// the cycles that fed back (g = 0 in the others: nothing went out), ΔE_k the
  /// passivity observer's increment (observer_j: the energy in through the
  /// operator's ports on the manikin's side). The manikin's ports booked ΔE_k;
  /// the device got g of the wrench, so the operator put in (about) g ΔE_k:
  /// the rest is energy the scaling hides from him (positive: the operator did
  /// less work than the virtual side booked). So device_port_j + gain_hidden_j
  /// tracks observer_j, up to the two observers' sampling (the device's is
  /// charged each interval's held command two cycles later; the manikin's is the
  /// rectangle rule with the drives' velocity) and what the device does not
  /// render (force mode's torque, W_n, its torque limits, the passivity damper).
  double gain_hidden_j = 0.0;
  /// the virtual coupling (VirtualCouplingConfig), if on: its wrench on the
  /// manikin [N; N·m], its stored energy [J] and what its damper dissipated [J]
  sim::Vec6 vc_wrench = sim::Vec6::Zero();
  double vc_stored_j = 0.0;
  double vc_dissipated_j = 0.0;
  /// the operator's target of the hand (from the exoskeleton, before its guide;
  /// hand_target without one): the speed check's reference
  control::Target operator_target;
  // the guide on the hand, if any (else w = 0, F_op = 0, distance 0)
  bool hand_guided = false;
  double guide_w = 0.0;                                 ///< its engagement [0, 1]
  sim::Vec6 guide_operator_wrench = sim::Vec6::Zero();  ///< F_op [N; N·m]
  /// the manikin's hand (at the world step's start) from its guide's set (axis:
  /// the line; guides::project) [m]
  double guide_distance_m = 0.0;
  const char* guide_refusal = "";  ///< guides::step's message when it refused (kGuideRefused)
  /// the passivity observer, the operator's view (file comment) [J], and its minimum
  double observer_j = 0.0;
  double observer_min_j = 0.0;
  /// Σ the guides' tank_initial_j: part of the initial storage the observer is judged against [J]
  double guide_tanks_initial_j = 0.0;
  /// the device port, beside the manikin's ports (control::DevicePortState,
  /// since create() or the last resume): the energy the operator put in
  /// through the device's joints, Σ −τᵀΔθ with each interval charged the
  /// command held over it [J]; its minimum; the bound it is judged against
  /// (passive while min >= bound) [J]; the controller's tank [J]; what its
  /// damper dissipated [J]; the last damping [N·m·s/rad]; filter() calls that
  /// added a damper, hit a limit, wanted to act below min_speed
  double device_port_j = 0.0;
  double device_port_min_j = 0.0;
  double device_port_bound_j = 0.0;
  double device_port_tank_j = 0.0;
  double device_port_dissipated_j = 0.0;
  double device_port_damping = 0.0;
  std::uint64_t device_port_active = 0;
  std::uint64_t device_port_saturated = 0;
  std::uint64_t device_port_below_speed = 0;
  double tracking_error_m = 0.0;  ///< |hand target − manikin hand| [m]
  int contact_rows = 0;           ///< contact rows of the last world step
  /// the deepest penetration of the last world step's contacts, before its
  /// solve (ControllerData::max_penetration_m) [m], and the deepest since create()
  double max_penetration_m = 0.0;
  double worst_penetration_m = 0.0;
  std::int64_t contact_phase_ns = 0;  ///< the last step's contact phase (monotonic clock) [ns]
  std::int64_t last_target_ns = 0;    ///< time of the last accepted hand target
  /// network targets: accepted targets the controller refused (setTarget), the
  /// points the gate reports silent (bit = gate point), releases done
  std::uint64_t net_setter_refused = 0;
  std::uint32_t net_silent_mask = 0;
  std::uint64_t net_released = 0;
  // the last kFaultLogCycles cycles (a ring), frozen at the first fault
  std::array<CycleRecord, kFaultLogCycles> ring{};
  std::size_t ring_next = 0;
  std::array<CycleRecord, kFaultLogCycles> fault_log{};
  std::size_t fault_log_size = 0;
  bool fault_log_frozen = false;
};

/// How run() runs the loop.
struct RunConfig {
  double duration_s = 0.0;                  ///< 0: until stop is set (or a safe state, see below)
  const std::atomic<bool>* stop = nullptr;  ///< set from any thread (a signal handler) to stop
  bool stop_on_safe_state = false;          ///< return soon after a fault (the safe state reached)
  /// The calling thread's real-time set-up (SCHED_FIFO, mlockall, ...); none when empty.
  std::optional<RtConfig> rt;
  /// After each cycle and the device's poll (RT context: noexcept, no allocation).
  void (*after_cycle)(const CycleInfo& info, const CouplingLoop& loop,
                      void* user) noexcept = nullptr;
  void* after_cycle_user = nullptr;
  /// Cycles run after the end (duration, stop request, fault) with the safe state
  /// requested, so the drives are commanded to quick stop then disable voltage
  /// before run() returns.
  std::uint32_t shutdown_cycles = 50;
};

struct RunReport {
  std::vector<RtItem> rt_items;  ///< what the RT set-up applied or not
  /// The loop's fault when the cycles ended, before the shutdown (kNone: none).
  LoopFault fault_at_end = LoopFault::kNone;
  std::string fault_description;  ///< describeSafeState() then, if any
  bool stopped_by_request = false;
  bool stopped_by_safe_state = false;
  std::uint64_t cycles = 0;  ///< cycles run before the shutdown
};

class CouplingLoop {
 public:
  /// Builds the loop over a booted haptic device. `manikin` / `dyn`, `exo_model`
  /// and `device` must outlive the loop; every 1-DOF joint of `exo_model` must be
  /// one of the device's joints (by name) and the other way round. The
  /// controller is created here from `controller` (its step is the loop's period,
  /// its jump bound derived from max_operator_speed; the hand point must exist),
  /// with its contacts as `controller.contacts` says (a scene's `environment:`).
  /// `q0` is the manikin's start configuration; the hand target starts where the
  /// manikin's hand is. Setup only.
  static Expected<std::unique_ptr<CouplingLoop>> create(
      const sim::Model& manikin, const sim::DynamicsModel& dyn,
      control::ControllerConfig controller, const sim::ConfigVector& q0,
      const sim::Model& exo_model, hal::HapticDevice& device, const CouplingConfig& config);

  /// A loop without a manikin: read → hook → write, under the same monitor, gate
  /// and run() (commissioning: the hook commands the torques, e.g. a test
  /// profile). `config.hook` is required; the hand and speed fields are unused. Setup only.
  static Expected<std::unique_ptr<CouplingLoop>> createDeviceLoop(hal::HapticDevice& device,
                                                                  const CouplingConfig& config);

  /// Runs cycles on the loop's clock until the duration, a stop request or (if
  /// asked) the safe state; then brings the drives to their safe state. Setup-side
  /// call (it applies the RT set-up); the cycles inside are RT. See RunConfig.
  Expected<RunReport> run(const RunConfig& config);
  /// The executor's statistics (wake-up latency, compute, overruns) of run().
  const ExecutorStats& executorStats() const noexcept { return exec_->stats(); }
  /// Time of the device's poll() after each cycle in run() (the simulated drives) [ns].
  const LatencyHistogram& pollHistogram() const noexcept { return *poll_hist_; }
  /// The latest status snapshot (one reader thread at a time). Non-RT side.
  LoopStatus readStatus() noexcept {
    (void)status_.update();  // false: nothing new since the last read, the last one stands
    return status_.read();
  }
  /// The cycles before and including the first fault, oldest first (empty
  /// without a fault).
  std::span<const CycleRecord> faultLog() const noexcept {
    return {state_.fault_log.data(), state_.fault_log_size};
  }

  /// One cycle released at wake_ns (see the file comment). Returns the loop's
  /// status: ok, or kUnavailable while in the safe state. RT-safe.
  Status cycle(std::int64_t wake_ns) noexcept;

  /// Safe state now (from the non-RT side's stop button, a watchdog, ...). RT-safe.
  void requestSafeState(std::int64_t now_ns) noexcept;
  /// Leaves the loop's safe state: refused while the device refuses to enable
  /// (its cause persists). Clears the monitor's request; the hand target
  /// restarts from the manikin's hand (no jump). RT-safe.
  Status requestResume(std::int64_t now_ns) noexcept;

  bool inSafeState() const noexcept { return state_.fault != LoopFault::kNone; }
  /// One of the first CouplingConfig::warmup_cycles cycles (torque 0, not judged
  /// by the deadline monitor).
  bool warmingUp() const noexcept { return state_.cycles < cfg_.warmup_cycles; }
  const CouplingState& state() const noexcept { return state_; }
  /// "world step failed (controller: solve) at cycle 1234 (t = 1.234 s)" etc. Setup side.
  std::string describeSafeState() const;

  /// The guides (empty without CouplingConfig::guides), and their state.
  bool hasGuides() const noexcept { return gm_ != nullptr; }
  const guides::GuideModel* guideModel() const noexcept { return gm_.get(); }
  const guides::GuideData* guideData() const noexcept { return gd_.get(); }
  /// The guide on the hand point (an index of guideModel()), or GuideModel::kNoPoint.
  std::size_t handGuide() const noexcept { return hand_guide_; }
  /// The manikin's controller (a coupling loop only; not a device loop).
  const control::ControllerModel& controllerModel() const noexcept { return *cm_; }
  const control::ControllerData& controller() const noexcept { return *cd_; }
  bool hasManikin() const noexcept { return world_; }
  /// The manikin's configuration (tests may corrupt it to inject a fault).
  sim::ConfigVector& manikinConfiguration() noexcept { return q_; }
  const sim::ConfigVector& manikinConfiguration() const noexcept { return q_; }
  /// Every control point's held start target, the operator's target of each
  /// point the exoskeleton does not drive (the guides' input; without guides the
  /// controller holds them itself). Tests may corrupt one to inject a fault.
  std::span<control::Target> heldTargets() noexcept { return start_targets_; }
  const DeadlineMonitorModel& monitorModel() const noexcept { return monitor_; }
  const DeadlineMonitorData& monitor() const noexcept { return *mdata_; }
  double periodS() const noexcept { return period_s_; }
  /// The device port (observer and passivity controller; CouplingConfig::device_port).
  const control::DevicePort& devicePort() const noexcept { return *port_; }
  /// The network targets' gate (null without CouplingConfig::network_targets.source).
  const TargetGate* targetGate() const noexcept { return gate_.get(); }
  /// The controller point of gate point i (network targets).
  std::size_t networkPoint(std::size_t i) const noexcept { return net_cp_[i]; }

 private:
  CouplingLoop(const sim::Model* manikin, const sim::DynamicsModel* dyn,
               const sim::Model* exo_model, hal::HapticDevice& device, const CouplingConfig& config,
               DeadlineMonitorModel monitor);
  Status finishSetup(std::int64_t period_ns);
  Expected<void> setupGuides();
  Expected<void> setupDevicePort();

  // the phases
  void readDevice() noexcept;
  void operatorTargets() noexcept;
  void guidedTargets(const control::Target& hand) noexcept;
  void networkTargets() noexcept;
  Expected<void> setupNetworkTargets();
  void virtualCoupling(const control::Target& operator_target) noexcept;
  void worldStep() noexcept;
  void hapticPort() noexcept;
  void userHook() noexcept;
  void writeDevice() noexcept;

  void fault(LoopFault f, std::uint64_t detail) noexcept;
  void bookDevicePort() noexcept;
  void recordCycle() noexcept;
  void publishStatus() noexcept;
  std::int64_t now() const noexcept { return cfg_.clock.now(); }
  struct ExecClock {  // the executor reads the loop's clock
    LoopClock c;
    std::int64_t now() const noexcept { return c.now(); }
    void sleepUntil(std::int64_t t) const noexcept { c.sleepUntil(t); }
  };
  friend class PhaseSpan;

  const sim::Model* m_;  // null in a device loop (no manikin)
  const sim::DynamicsModel* dyn_;
  const sim::Model* em_;
  hal::HapticDevice& device_;
  CouplingConfig cfg_;
  DeadlineMonitorModel monitor_;
  std::unique_ptr<DeadlineMonitorData> mdata_;
  std::unique_ptr<control::ControllerModel> cm_;
  std::unique_ptr<control::ControllerData> cd_;
  sim::ConfigVector q_;
  std::size_t hand_point_ = 0;
  std::size_t exo_hand_ = 0;
  std::size_t joints_ = 0;
  std::array<int, kMaxDrives> exo_index_{};  ///< device joint i → exo model velocity index
  double period_s_ = 1e-3;
  std::int64_t period_ns_ = 1'000'000;
  // exo kinematics workspace
  std::unique_ptr<sim::Data> ed_;
  sim::ConfigVector qe_;
  sim::TangentVector qde_;
  sim::Jacobian Je_;
  sim::Se3 exo_origin_;   ///< exo hand at the start (or the last resume)
  sim::Se3 hand_origin_;  ///< manikin hand at the start (or the last resume)
  // this cycle
  std::int64_t wake_ns_ = 0;
  bool cycle_fault_ = false;           ///< a fault was seen in this cycle
  std::int64_t last_wake_ns_ = 0;      ///< the previous cycle's wake
  std::int64_t prev_interval_ns_ = 0;  ///< the length of the cycle before the previous one
  bool anchored_ = false;              ///< the hand mapping has its origins (a first full reading)
  bool world_ = true;                  ///< a manikin is coupled (false: a device loop)
  CouplingState state_;
  std::unique_ptr<PeriodicExecutor<ExecClock>> exec_;
  TripleBuffer<LoopStatus> status_;
  std::unique_ptr<LatencyHistogram> poll_hist_ = std::make_unique<LatencyHistogram>();
  // the guides (null without): sized at create, used by the targets phase
  std::unique_ptr<guides::GuideModel> gm_;
  std::unique_ptr<guides::GuideData> gd_;
  std::vector<control::Target> start_targets_;  ///< every point's held start target
  std::vector<control::Target> op_targets_, cp_targets_;
  std::vector<sim::Vec6> cp_wrench_;
  std::array<bool, kMaxControlPoints> guided_{};           ///< point i has a guide
  std::size_t hand_guide_ = guides::GuideModel::kNoPoint;  ///< the hand's guide index, if any
  std::int64_t start_ns_ = 0;                              ///< create's start: scene time 0
  std::unique_ptr<control::DevicePort> port_;  ///< the device port (created in finishSetup)
  bool port_reset_ = false;                    ///< a resume: reset the port at the next reading
  std::size_t vc_port_ = 0;                    ///< the virtual coupling's wrench port
  bool fed_ = false;                           ///< this cycle's haptic port fed the wrench back
  double observer_delta_j_ = 0.0;  ///< this cycle's increment of the passivity observer [J]
  // network targets (null gate without a source)
  std::unique_ptr<TargetGate> gate_;
  std::array<std::size_t, kMaxControlPoints> net_cp_{};  ///< gate point → controller point
  bool net_hand_ = false;                                ///< the hand follows the network
};

}  // namespace hc::coupling
