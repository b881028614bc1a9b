#pragma once
/// The scenarios of hc-scenario: the paper's section II reproduced on the
/// controller of control/. Each returns its figures and, when asked, a time
/// series (CSV columns) for --csv and --plot. Setup-side code: allocates, but the
/// controller cycle inside runs as it would on the RT thread (the step times
/// reported are of controllerStep alone).
///
///  reach      the humanoid reaches feasible targets with hands, feet, head
///  retarget   a dwarf (scale 0.7) given the targets recorded on a giant (1.3)
///             raising his hands: the hands are flagged infeasible, the feet not,
///             and the flags clear when the giant's hands come back down
///  table      the paper's Fig. 9: the hand's target goes below a table's
///             surface, the hand stops on it (contact rows of the LCP)
///  collision  the paper's Fig. 8: a hand pushed between two objects (a double
///             contact) and a hand driven into the torso (a self-collision)
///  passivity  the energy of section II: the non-prioritised controller is
///             passive; prioritised external tasks (eq. 3-8) are not; a static
///             internal potential is a bounded source unprojected (within αU(0))
///             and an unbounded one projected (eq. 13-15), and with the energy
///             tank the ports stay within −(S(0) + T(0))

#include <array>
#include <string>
#include <vector>

#include "hc/rt/expected.hpp"
#include "scene.hpp"

namespace hc::scenario {

/// A time series: one row per sample, `columns` names them (the first is t_s).
struct Series {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
};

struct StepTimes {
  double p50_us = 0.0, p99_us = 0.0, max_us = 0.0;
  std::uint64_t steps = 0;
};

/// One flag of the infeasibility monitor: a displaced point's flag whose pulling
/// point changes ends there and the next begins (the cause itself is kept).
struct FlagEvent {
  double since_s = 0.0;     ///< when the condition began (InfeasibilityData::since_ns)
  double raised_s = 0.0;    ///< when the flag (or this cause) was raised
  double cleared_s = -1.0;  ///< -1: still raised at the end
  std::string reason;       ///< stalled, energy_not_decreasing, limits_saturated
  bool displaced = false;   ///< false: its own target is out of reach (infeasible)
  std::string by;           ///< displaced: the point pulling it off ("" if not a point)
};

struct PointResult {
  std::string name;
  double pos_err_m = 0.0;    ///< |p_d − p| at the end
  double rot_err_rad = 0.0;  ///< |log(R_d Rᵀ)| at the end
  bool feasible = true;      ///< not flagged (infeasible or displaced) at the end
  /// where the point's frame ended [m, world] (with guides its target is the
  /// guide's, so the errors above are against the guide's end)
  std::array<double, 3> position_m{};
  std::vector<FlagEvent> flags;
  bool displaced = false;    ///< flagged displaced at the end (not infeasible)
  std::string displaced_by;  ///< ... by this point ("" if not a control point)
};

struct RunResult {
  std::string scene;
  double duration_s = 0.0;
  std::vector<PointResult> points;
  StepTimes step;
  std::uint64_t lcp_iteration_caps = 0;
  std::uint64_t refused_targets = 0;  ///< ControllerData::refused_targets at the end
  std::string first_refusal;          ///< the first refused target: point, time, why (empty: none)
  /// The controller's fault latch at the end (ControllerData::faults), and its bits
  /// said: "target_jump x12 (first at step 101), ..." (empty: none latched).
  std::uint64_t controller_fault_bits = 0;
  std::string controller_faults;
  double position_tolerance_m = 0.0;  ///< the infeasibility monitor's, for the verdicts
  double rotation_tolerance_rad = 0.0;
  double max_limit_violation_rad = 0.0;  ///< the worst any joint passed its limit [rad] or [m]
  Series series;  ///< t_s, then per point pos_err_m, rot_err_rad, flag (0 none, 1 infeasible, 2
                  ///< displaced)
};

/// Runs a scene for `duration_s` (< 0: the scene's own duration; > 0: hc-scenario's
/// --duration). A run that would have no step, or more than kMaxSteps, is refused
/// (kInvalidArgument naming the duration and controller.dt). Setup only.
Expected<RunResult> runScene(const Scene& scene, double duration_s);

/// `retarget`: the giant's recording played on the scene's manikin (scale from
/// the scene, 0.7 in the shipped retarget.yaml). The giant (scale `giant_scale`)
/// raises both arms overhead in 1.5 s, holds 1.5 s, lowers them in 1.5 s and holds.
/// Retargeting is by displacement: each point's target is its own pose at t = 0
/// moved as the giant's frame of the same name moved since t = 0.
Expected<RunResult> runRetarget(const Scene& scene, double duration_s, double giant_scale = 1.3);

/// `table` (a scene with a control point `r_hand` on a body with skin shapes and
/// an environment object `table`): the hand's lowest skin point against the
/// table's top, and where its target went.
struct TableResult {
  RunResult run;                     ///< the run's figures, as for any scene
  double table_height_m = 0.0;       ///< z of the table's top [m]
  double min_clearance_m = 0.0;      ///< least (hand's lowest point − table top) [m]
  double max_penetration_m = 0.0;    ///< max(0, −min_clearance_m) [m]
  double target_min_height_m = 0.0;  ///< the lowest the target took that point [m]
  int max_contact_rows = 0;          ///< most contact rows in one step
  std::uint64_t contact_rows_dropped = 0;
  Series series;  ///< t_s, hand_z_m, target_z_m, table_z_m, contact_rows, pull_n
};

/// Runs the `table` scene (hc-scenario table). Setup only.
Expected<TableResult> runTable(const Scene& scene, double duration_s);

struct CollisionCase {
  std::string name;                ///< double_contact, self_collision
  double max_penetration_m = 0.0;  ///< deepest any contact went, at a step's start [m]
  int max_contact_rows = 0;
  double mean_contact_rows = 0.0;
  /// the most distinct objects the hand touched in one step (2 for a double contact)
  int max_objects_touched = 0;
  std::vector<std::string> pairs_seen;  ///< "r_hand-post_left", ... (object names)
  int max_lcp_iterations = 0;           ///< PGS sweeps of the worst step
  std::uint64_t lcp_iteration_caps = 0;
  std::uint64_t lcp_fallbacks = 0;
  std::uint64_t lcp_failures = 0;
  StepTimes step;
};

struct CollisionResult {
  double duration_s = 0.0;
  std::vector<CollisionCase> cases;
  Series series;  ///< t_s, then per case contact_rows and penetration_m
};

/// `collision`: the two cases on the shipped humanoid (gravity off, dt = 1 ms);
/// `duration_s` <= 0: 3 s. Setup only.
Expected<CollisionResult> runCollision(double duration_s);

/// One case of `drill` (Fig. 7): errors over the measured window, the observer.
struct DrillError {
  double rms = 0.0, max = 0.0;
};
struct DrillCase {
  std::string name;          ///< free, guided
  DrillError angle_err_deg;  ///< the drill's tool axis against the wanted axis [deg]
  DrillError off_axis_mm;    ///< the drill hand's distance from the wanted axis [mm]
  DrillError spot_err_deg;   ///< the beam against the line to the drill's tip [deg]
  /// the passivity observer of the coupling seen from the operator: the work
  /// through the operator's ports (a guided point's: into its guide; an
  /// unguided one's: into the controller), its minimum, and the bound −S(0)
  /// (storage, and the guides' tanks, at the start) [J]
  double min_energy_j = 0.0;
  double bound_j = 0.0;
  double final_energy_j = 0.0;
  double engagement_j = 0.0;  ///< what the guides' ramps created, paid by their tanks [J]
  double kinematic_j = 0.0;   ///< the guides' end motion not their mechanism's [J]
  double min_tank_j = 0.0;    ///< the lowest any guide's tank went [J]
  StepTimes step;             ///< the guides' step and controllerStep together
  std::uint64_t refused_targets = 0;
  std::string first_refusal;  ///< the first target the controller refused, and why
  std::string controller_faults;
};
struct DrillResult {
  double duration_s = 0.0;
  double measure_from_s = 0.0;  ///< the errors are over [measure_from_s, duration_s]
  DrillCase free, guided;
  /// t_s, free/guided angle_deg, free/guided spot_deg, free/guided off_axis_mm
  Series series;
};

/// `drill`: the scene (scenes/drill.yaml) needs control points r_hand and
/// l_hand, an `axis` guide on r_hand and a `point_at` guide on l_hand aimed
/// at r_hand; the operator's hands are DrillMotion's (seeded). Runs the scene
/// without its guides and with them. Setup only.
Expected<DrillResult> runDrill(const Scene& scene, double duration_s, unsigned seed);

struct PassivityCase {
  std::string name;
  /// −β²: the least the port energy may reach to be passive [J]: −S(0) (or
  /// −S(t_a) for a check restarted at t_a), −(S(0) + αU(0)) with an internal
  /// potential, −(S(0) + T(0)) with the tank
  double bound_j = 0.0;
  double storage_j = 0.0;  ///< S(0), or S(t_a): the springs' energy [J]
  double alpha_u0_j = 0.0;  ///< αU(0): the internal potential's share of β² (not with the tank) [J]
  double tank0_j = 0.0;     ///< T(0): the tank's share of β² [J]
  double from_s = 0.0;      ///< t_a: where the energy is counted from [s]
  double min_energy_j = 0.0;    ///< min of the port energy, counted from from_s [J]
  double final_energy_j = 0.0;  ///< the port energy at the end, counted from from_s [J]
  bool passive = false;  ///< min_energy_j >= bound_j (within the tolerance): the external ports
  /// the internal cases: the internal task's work stayed within αU(0) (+ T(0) and
  /// the refill with the tank), as a gradient's must; true for the others
  bool internal_passive = true;
  double extracted_share = 0.0;  ///< non_prioritized: −min / S(t_a)
  double eq8_mismatch_w = 0.0;   ///< prioritized_tasks: max |P + 1 W| over the steps [W]
  double internal_work_j = 0.0;  ///< ∫ Γ_intᵀq̇ dt: what the internal task did [J]
  double tank_spent_j = 0.0;     ///< the tank case: paid out of the tank [J]
  double tank_filled_j = 0.0;    ///< the tank case: refilled (B_a's dissipation, absorbed work) [J]
  // the internal cases, over the last whole loop of port 1's target
  int loops = 0;                    ///< whole loops run
  double loop_port_work_j = 0.0;    ///< the ports' work over the loop [J]
  double loop_dissipation_j = 0.0;  ///< what the dampers dissipated over it [J]
  double loop_circulation_j = 0.0;  ///< α∮λᵀdx₁: the projected field's circulation [J]
  /// loops run when the ports' energy first fell below −(S(0) + αU(0)), −1 if never
  double crossed_after_loops = -1.0;
  std::string why;  ///< the verdict's reason, in words with the figures
};

struct PassivityResult {
  double duration_s = 0.0;
  /// non_prioritized, prioritized_tasks, unprojected_internal,
  /// projected_internal, projected_internal_tank
  std::vector<PassivityCase> cases;
  Series series;  ///< t_s, then the port energy of each case [J]
};

/// `passivity`: the five cases on the shipped humanoid (gravity off: the weight
/// is conservative and only shifts the storage), at dt = 1 ms; `duration_s` <= 0:
/// 10 s. Fewer than 10 steps, or more than kMaxSteps, are refused
/// (kInvalidArgument). Setup only.
Expected<PassivityResult> runPassivity(double duration_s, unsigned seed = 1);

}  // namespace hc::scenario
