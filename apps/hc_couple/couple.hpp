#pragma once
/// `hc-couple`: the haptic coupling loop (hc::coupling::CouplingLoop), end to
/// end, on the device of a device file (default: the shipped sim-exo4,
/// hal::SimulatedExo: 4 CiA 402 drives on an in-process CAN bus, their joints
/// moved by a scripted operator arm through an impedance; or CiA 402 drives on
/// SocketCAN through hal::CanExo) and the manikin of a coupling scene. At every period (1 kHz by
/// default, SCHED_FIFO where allowed) the loop runs its phases — read (the exo driver), targets
/// (exo4 kinematics → the target of the manikin's right hand, by displacement
/// from the start), world (the humanoid's controller, eq. 10 with joint
/// limits), haptic (τ = −g J_exoᵀ f), write (the safety gate, the RPDOs) —
/// under the deadline monitor; then the simulated drives answer (the plant, on
/// hardware the drives themselves). Any fault puts the exoskeleton in its safe
/// state in the cycle that saw it. Reports wake-up latency, per-phase and cycle
/// compute times, overruns, the manikin's tracking of the operator, the force
/// fed back and the controller's energy through its ports. A scene with an
/// `environment:` (objects the manikin touches, its self-collision) gives the
/// controller contacts: the report adds the contact phase (its own budget in the
/// deadline monitor), the contact rows and the deepest penetration. Setup only,
/// except the cycle body.

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "hc/coupling/loop.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/rt_setup.hpp"

namespace hc::couple {

struct CoupleOptions {
  double duration_s = 10.0;
  double rate_hz = 0.0;    ///< loop rate [Hz]; 0: the device file's rate_hz
  int prio = 0;            ///< SCHED_FIFO priority; 0: none
  std::optional<int> cpu;  ///< pin to this CPU
  std::optional<double>
      feedback_gain;  ///< g: share of the hand force fed back, [0, 1]; empty: the scene's
  double operator_amplitude = 1.0;  ///< scales the scripted operator motion, [0, 2]
  bool gravity = false;             ///< the manikin's weight
  bool virtual_time = false;        ///< a simulated clock (deterministic; no timing figures)
  std::string device_path;          ///< device file; empty: the shipped sim-exo4
  std::string scene_path;           ///< coupling scene; empty: the shipped couple.yaml
  std::string record_path;          ///< record the run's inputs here; empty: no recording
  std::string replay_path;          ///< replay a recording instead of running a device
  std::string
      candump_path;  ///< a candump log of the recording's bus traffic; needs --record or --replay
  double hard_limit_periods = 3.0;  ///< deadline monitor: one cycle longer → safe state
  std::uint32_t max_consecutive_overruns =
      5;  ///< deadline monitor: this many in a row → safe state
  /// deadline monitor: the contact phase's budget, a share of the period (taken
  /// out of the world phase's; CouplingConfig::contact_budget_fraction)
  double contact_budget_fraction = 0.1;
  std::string json_path;  ///< empty: no JSON file
  std::string csv_path;   ///< empty: no trace
  RtPolicy policy = RtPolicy::kBestEffort;
  bool quiet = false;                       ///< no status line on stderr
  const std::atomic<bool>* stop = nullptr;  ///< set by a signal handler: stop cleanly
  /// DDS (hc::dds, when built with Cyclone DDS): publish state and telemetry
  bool dds = false;
  std::uint32_t dds_domain = 0;      ///< --dds-domain; default ROS_DOMAIN_ID if set, else 0
  std::string dds_namespace = "hc";  ///< --dds-namespace: topics rt/<ns>/...
  /// --targets: who drives the scene's `targets:` points: the exoskeleton only
  /// (exo), DDS (dds: the hand too if listed), or both (the hand from the exo, the
  /// other listed points from DDS)
  enum class Targets : std::uint8_t { kExo, kDds, kBoth } targets = Targets::kExo;
};

struct Percentiles {
  double p50 = 0, p99 = 0, max = 0;
};

struct CoupleResult {
  std::uint64_t cycles = 0, overruns = 0, missed = 0;
  Percentiles wake_us, cycle_us, read_us, targets_us, world_us, haptic_us, write_us;
  /// the contact phase (collision detection + contact rows, inside the world step;
  /// the world figure excludes it), on the monotonic clock even under --virtual-time
  Percentiles contact_us;
  double contact_budget_us = 0.0;          ///< its deadline-monitor budget
  std::uint64_t contact_overruns = 0;      ///< its phase overruns
  std::size_t environment_objects = 0;     ///< the scene's environment (0: no contacts)
  bool contacts = false;                   ///< the controller has contacts (an environment:)
  int contact_rows_max = 0;                ///< the most contact rows of one step
  Percentiles penetration_mm;              ///< each step's deepest penetration [mm]
  std::uint64_t contact_rows_dropped = 0;  ///< contacts left out (more than max_rows)
  Percentiles plant_us;         ///< the simulated drives' answer, outside the loop's cycle
  Percentiles tracking_mm;      ///< |target − manikin hand| [mm]
  Percentiles force_n;          ///< |f| fed back [N]
  double hand_travel_mm = 0.0;  ///< how far the operator's hand went from its start (max) [mm]
  double external_min_j = 0.0;  ///< the passivity observer over the control points [J]
  double external_final_j = 0.0;
  double initial_storage_j = 0.0;
  double dissipated_j = 0.0;
  bool exo_safe = false;
  std::string exo_safe_reason;
  std::uint64_t missed_pdos = 0;
  std::uint64_t monitor_safe_requests = 0;
  bool loop_safe = false;  ///< the coupling loop's safe state (any cause)
  std::string loop_safe_reason;
  std::uint64_t safe_cycles = 0;      ///< cycles that sent the safe command
  std::uint64_t refused_targets = 0;  ///< operator targets refused (too fast, invalid)
  /// --targets dds|both: the network targets' gate (TargetVerdict order), its
  /// silences, the controller's refusals of accepted targets; --dds: what the
  /// bridge published and dropped
  bool net_targets = false;
  std::vector<std::pair<std::string, std::uint64_t>> net_verdicts;
  std::uint64_t net_timeouts = 0, net_setter_refused = 0;
  bool dds = false;
  std::uint64_t dds_published = 0, dds_dropped = 0, dds_targets_received = 0;
  bool stopped_by_request = false;               ///< a signal stopped the run
  std::vector<coupling::CycleRecord> fault_log;  ///< the cycles up to the first fault
  std::size_t joints = 0;                        ///< the device's joints
  double rate_hz = 0.0, duration_s = 0.0;        ///< what ran (a replay's from its recording)
  std::string device, scene;                     ///< their names
  std::uint64_t candump_frames_received = 0;     ///< --candump: frames written, received
  std::uint64_t candump_frames_sent = 0;         ///< ... and sent
  std::uint64_t recorded_records = 0;            ///< --record: records written
  bool replayed = false;                         ///< --replay: the run was a replay
  bool replay_exact = false;                     ///< ... that reproduced every frame
  std::uint64_t replay_divergences = 0;
  std::size_t replay_records = 0, replay_consumed = 0;
  std::string replay_first_divergence;
  std::vector<std::string> rt_notes;  ///< what the RT set-up could not apply
  double budget_us = 0.0;
  /// the scene's guides (CouplingConfig::guides): how many, and the one on the
  /// hand, if any: its name and type, its engagement at the end and at most,
  /// the manikin's hand and the operator's target from the guide's set
  /// (guides::project; the line of an axis) over the cycles it was engaged
  /// (w = 1) [mm], and |F_op|, the guide's spring the operator holds [N]
  std::size_t guides = 0;
  bool hand_guided = false;
  std::string hand_guide, hand_guide_type;
  double guide_w_final = 0.0, guide_w_max = 0.0;
  std::uint64_t guide_engaged_cycles = 0;
  Percentiles guide_hand_off_mm, guide_operator_off_mm, guide_force_n;
  double guide_tanks_initial_j = 0.0;  ///< Σ tank_initial_j: part of the observer's bound [J]
  /// the device port (CouplingState's device_port_*): the controller's mode
  /// (device_port.controller), delay_cycles, the observer's final and least
  /// energy and its bound [J], the tank [J], what the damper dissipated [J],
  /// and filter() calls that added a damper, hit a limit, wanted to act below
  /// min_speed
  /// the haptic port's feedback (force | wrench, the scene's coupling.feedback),
  /// |W_n| of the wrench fed back, the part the exo cannot render (the force
  /// [N] and torque [N·m] parts, each cycle that fed back), and the gain's
  /// share of the operator's energy (CouplingState::gain_hidden_j) [J]
  std::string feedback = "force";
  Percentiles unrendered_force_n, unrendered_torque_nm;
  double gain_hidden_j = 0.0;
  std::string device_port_controller = "off";
  std::uint32_t device_port_delay_cycles = 1;
  double device_port_final_j = 0.0, device_port_min_j = 0.0, device_port_bound_j = 0.0;
  double device_port_tank_j = 0.0, device_port_dissipated_j = 0.0;
  std::uint64_t device_port_active = 0, device_port_saturated = 0, device_port_below_speed = 0;
};

Expected<CoupleResult> runCouple(const CoupleOptions& o);
nlohmann::json toJson(const CoupleOptions& o, const CoupleResult& r);
std::string report(const CoupleOptions& o, const CoupleResult& r);
/// Met: no exoskeleton safe state, no monitor request, p99 cycle within the
/// budget, the manikin following (p99 tracking < 30 mm), the controller
/// passive seen from its ports (observer >= −S(0) − 0.1 % of the energy that
/// flowed, at least 1 mJ: the observer is a rectangle-rule sum); with the
/// device port's passivity controller on, its observer never below its bound.
bool goalMet(const CoupleResult& r, std::string* why = nullptr);
/// The one-line status printed on stderr while the loop runs.
std::string statusLine(const coupling::LoopStatus& s, double rate_hz);

Expected<CoupleOptions> parseCommandLine(const std::vector<std::string>& args, bool* help);
std::string usageText();

}  // namespace hc::couple
