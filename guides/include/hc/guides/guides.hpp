#pragma once
/// Passive virtual guides as virtual mechanisms (paper, section III and Fig. 7).
///
/// Each guide is a small mechanism with state s (k ≤ 6 coordinates; for the
/// types with a free orientation its end pose is integrated on SE(3)), end pose
/// x_v(s) and Jacobian J_v(s) (6 × k, world-aligned twists [linear; angular], as
/// in control/). It sits between the operator's target x_op of one control
/// point and that control point:
///   F_op = K_op e(x_v, x_op) + D_op (v_op − v_v)         (operator spring-damper)
///   B_v ṡ = J_vᵀ (F_op − w F_cp)                           (first order, like eq. 2)
/// where F_cp is the control point's spring wrench on the manikin (the
/// controller's ControllerData::wrench of that point: the mechanism feels its
/// reaction) and w ∈ [0, 1] the engagement. The step takes the damper at the
/// new velocity and the spring at the step's midpoint:
///   (B_v + J_vᵀ (D_op + ½ dt K_op) J_v) ṡ = J_vᵀ (K_op e + D_op v_op − w F_cp),
/// positions integrated additively, rotations by the SO(3) exponential. The control point's target
/// is the blend x_t = x_op ⊕ w · (x_v ⊖ x_op) (position and rotation separately, the rotation along
/// the geodesic), with twist (1 − w) v_op + w v_v: at w = 1 the mechanism's end, at w = 0 the
/// operator's target untouched.
///
/// Passive by construction at fixed w: the springs store, B_v and the dampers
/// dissipate, the ports are the operator's target (F_opᵀ v_op) and the control
/// point's target (booked by the controller's own ledger). Changing w moves the
/// control point's target by ẇ (x_v ⊖ x_op): that work on the control point's
/// spring is created by the guide, so it is paid from the guide's energy tank
/// (refilled by the guide's own dissipation, up to its cap); the ramp waits when
/// the tank cannot pay. Every term is in the ledger (GuideLedger). Not gated by
/// the tank: a point_at guide re-aimed at a moving aim point (the aim is an
/// input, like the operator's target), booked as GuideLedger::kinematic_j.
///
/// Setup (GuideModel::create) may allocate and fails with a message naming the
/// guide and the field; the cycle (step) is noexcept, allocation-free and
/// bounded.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "hc/control/control_point.hpp"
#include "hc/control/passivity.hpp"
#include "hc/guides/guide_config.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"

namespace hc::control {
class ControllerModel;
}

namespace hc::guides {

using sim::Mat6;
using sim::Se3;
using sim::Vec6;

inline constexpr std::size_t kMaxGuides = 8;
inline constexpr std::size_t kMaxPathPoints = 64;

/// The validated guides of a scene. Setup only.
class GuideModel {
 public:
  /// point_names: the controller's control point names, in its order (each
  /// guide's `point` must be one of them, at most one guide per point);
  /// dt_s: the cycle [s], > 0. cp_stiffness: the controller's K of each point
  /// (its order; empty: unknown), with which the engagement's work is booked to
  /// second order, F_cpᵀ Δw Δ + ½ Δw² Δᵀ K_cp Δ (Δ = x_v ⊖ x_op): exact for the
  /// spring against a still frame, where the first order alone misses ½ Δw² Δᵀ K_cp Δ
  /// (all of it for a step of w from F_cp = 0). cp_damping: the controller's B_c
  /// of each point (its order; empty: unknown). The control point's damper acts
  /// on the target's twist, which is the mechanism's own (w v_v): taken from the
  /// last step's wrench it is a one-step-delayed feedback of the mechanism's
  /// velocity, of gain w² B_c / (B_v + ...) per step, unstable above 1 (the
  /// drill's roll with B_c = 5 N·m·s/rad against B_v = 0.5 oscillated and grew
  /// ×1.7 a step). Given B_c, step() takes that damper out of cp_wrench (the part
  /// B_c · the last target twist) and treats it at the new velocity, implicitly.
  static Expected<GuideModel> create(std::vector<GuideConfig> guides,
                                     std::span<const std::string> point_names, double dt_s,
                                     std::span<const Mat6> cp_stiffness = {},
                                     std::span<const Mat6> cp_damping = {});
  /// create() on a controller: its control points' names, K and B_c in its
  /// order, and its dt (what a loop that runs the guides before the controller
  /// must pass).
  static Expected<GuideModel> createFor(std::vector<GuideConfig> guides,
                                        const control::ControllerModel& cm);
  /// the guides' tanks' initial energy, summed [J] (the observer's bound counts it)
  double tanksInitialJ() const noexcept;

  std::size_t size() const noexcept { return configs_.size(); }
  const GuideConfig& config(std::size_t g) const noexcept { return configs_[g]; }
  /// the control point index guide g drives
  std::size_t pointIndex(std::size_t g) const noexcept { return point_[g]; }
  /// k: the mechanism's degrees of freedom
  int dof(std::size_t g) const noexcept { return dof_[g]; }
  double dt() const noexcept { return dt_s_; }
  /// how many control points the spans of step() hold (the size of point_names)
  std::size_t pointCount() const noexcept { return point_count_; }
  /// point_at with `aim_at`: the control point it aims at; else kNoPoint
  static constexpr std::size_t kNoPoint = static_cast<std::size_t>(-1);
  std::size_t aimIndex(std::size_t g) const noexcept { return aim_[g]; }
  /// path: the arc length at point i of the polyline, and the whole length [m]
  double pathArcLength(std::size_t g, std::size_t i) const noexcept { return path_s_[g][i]; }
  double pathLength(std::size_t g) const noexcept {
    return path_s_[g][configs_[g].path.size() - 1];
  }
  /// plane: an orthonormal basis (e1, e2) of the plane, e1 × e2 = the normal [world]
  const Vec3& planeE1(std::size_t g) const noexcept { return e1_[g]; }
  const Vec3& planeE2(std::size_t g) const noexcept { return e2_[g]; }
  /// K_op and D_op (diagonal) and B_v (the first dof(g) entries), in their units
  const Vec6& operatorStiffness(std::size_t g) const noexcept { return k_op_[g]; }
  const Vec6& operatorDamping(std::size_t g) const noexcept { return d_op_[g]; }
  const Vec6& mechanismDamping(std::size_t g) const noexcept { return b_v_[g]; }
  /// the guided point's K_cp as given to create() (zero when not given)
  const Mat6& pointStiffness(std::size_t g) const noexcept { return k_cp_[g]; }
  /// the guided point's B_c as given to create() (zero when not given)
  const Mat6& pointDamping(std::size_t g) const noexcept { return d_cp_[g]; }

 private:
  std::vector<GuideConfig> configs_;  // directions normalised, path lengths computed
  std::array<std::size_t, kMaxGuides> point_{};
  std::array<std::size_t, kMaxGuides> aim_{};
  std::array<int, kMaxGuides> dof_{};
  std::array<std::array<double, kMaxPathPoints>, kMaxGuides> path_s_{};  // arc length at each point
  std::array<Vec3, kMaxGuides> e1_{}, e2_{};
  std::array<Vec6, kMaxGuides> k_op_{}, d_op_{}, b_v_{};
  std::array<Mat6, kMaxGuides> k_cp_{}, d_cp_{};
  std::size_t point_count_ = 0;
  double dt_s_ = 1e-3;
  friend struct Access;
};

/// Energy of one guide, integrated since initialize() [J]. The operator
/// spring's balance
///   stored(now) − stored(0) = operator_port − out_port − dissipated + kinematic
/// holds to rounding: each step books the exact change of ½eᵀK_op e, split
/// between the operator's end (operator_port) and the mechanism's end, whose
/// share is the work of the step's force on the mechanism (out_port and the
/// dampers) plus what the first-order step itself adds or loses (numerical_j,
/// included in dissipated_j, so its size is the integration's error). The
/// engagement's work goes into the control point's spring (the controller's
/// ledger), not into this one: it is the tank's balance,
///   tank(now) − tank(0) = (dissipated − numerical) − engagement − spilled.
struct GuideLedger {
  double stored_j = 0.0;         ///< ½ eᵀ K_op e now (the operator spring)
  double operator_port_j = 0.0;  ///< ∫ F_opᵀ v_op dt: the operator's work on the guide
  double out_port_j = 0.0;  ///< ∫ w F_cpᵀ J_v ṡ dt: the mechanism's work on the control point
  double dissipated_j = 0.0;  ///< ∫ (ṡᵀ B_v ṡ + slipᵀ D_op slip) dt, plus numerical_j
  double numerical_j = 0.0;   ///< the first-order step's own energy error (part of dissipated_j)
  /// the end's motion that is not the mechanism's: point_at re-aimed at a moving
  /// aim point, the cone's angle projected back onto its limit, the path's
  /// orientation following the operator's until it engages
  double kinematic_j = 0.0;
  /// Σ F_cpᵀ Δw (x_v ⊖ x_op) (+ ½ Δw² ΔᵀK_cpΔ, see create()): created by the ramps,
  /// paid by the tank
  double engagement_j = 0.0;
  double spilled_j = 0.0;  ///< refills and refunds the tank's cap turned away
  double tank_j = 0.0;     ///< the tank's level now
};

/// One guide's state in the cycle. RT-safe value.
struct GuideState {
  /// the mechanism's coordinates (first dof(g) used): axis (d [m], φ [rad]);
  /// plane (u, v [m], φ [rad]); point_at (p [m, world], φ [rad]); path (σ [m]);
  /// cone (p [m], θ [rad]: R = exp(θ̂) anchor_R). point_at and cone are
  /// re-anchored every step (φ, θ = 0, anchor_R the end's rotation).
  Vec6 s = Vec6::Zero();
  /// axis, plane: R₀ (the rotation at φ = 0); path: the held orientation;
  /// point_at, cone: the end's rotation at the chart's origin
  sim::Mat3 anchor_R = sim::Mat3::Identity();
  Vec3 aim = Vec3::Zero();  ///< point_at: the aim point the end pointed at last [m, world]
  Se3 end;                  ///< x_v [world]
  /// (x_v ⊖ x_v,last) / dt: the end's motion in the last step [m/s; rad/s], world-aligned
  Vec6 end_twist = Vec6::Zero();
  double w = 0.0;                       ///< engagement in [0, 1]
  bool engaged = false;                 ///< past engage_at_s and before release_at_s
  bool waiting_for_tank = false;        ///< the ramp is held: the tank could not pay its step
  Vec6 operator_wrench = Vec6::Zero();  ///< F_op on the mechanism [N; N·m]
  GuideLedger ledger;
  /// the tool axis's angle to the guide's wanted axis at the end (axis, plane:
  /// to `direction`; point_at: to the line towards target_point; cone: to
  /// `direction`) [rad], and the end's distance from the guide's set (axis: from
  /// the line; plane: from the plane; path: from the polyline) [m]
  double axis_error_rad = 0.0;
  double set_distance_m = 0.0;
  control::Target last_operator;  ///< the operator's target the ledger last booked
  control::Target last_target;    ///< the control point's target given last
};

/// The guides' data in the cycle (no allocation after construction).
struct GuideData {
  explicit GuideData(const GuideModel& gm);
  std::array<GuideState, kMaxGuides> state{};
  std::uint64_t steps = 0;
  bool initialized = false;
};

/// Places every mechanism at the projection of the operator's current target of
/// its point onto the guide (w = 0), and the tanks at their initial level. Call
/// once before the first step (and to start again). A non-finite target or a
/// span of the wrong size is refused (gd untouched, not initialized). RT-safe.
Status initialize(const GuideModel& gm, GuideData& gd,
                  std::span<const control::Target> operator_targets) noexcept;

/// One cycle at scene time t_s: the engagement ramps (tank-gated), each
/// mechanism's first-order step on its group, the ledgers, and the targets for
/// the controller: cp_targets[i] = operator_targets[i] for a point without a
/// guide, the blend above for a guided one. operator_targets and cp_targets are
/// indexed by control point (the controller's order, same size); cp_wrench[i]
/// is the controller's last ControllerData::wrench[i]. A non-finite input is
/// refused (the guide holds its state, the point's target is its last one) and
/// the Status says which (the first refusal; the other guides still step).
/// RT-safe.
Status step(const GuideModel& gm, GuideData& gd, double t_s,
            std::span<const control::Target> operator_targets, std::span<const Vec6> cp_wrench,
            std::span<control::Target> cp_targets) noexcept;

/// The guide's projection of a pose (its nearest pose on the guide's set, the
/// orientation constrained as the type says: axis, plane: the tool axis turned
/// minimally onto `direction`; point_at: onto the beam towards `aim` (nullptr:
/// target_point); path: the nearest point of the polyline, the orientation
/// kept; cone: the tool axis turned minimally back inside the cone). RT-safe.
Se3 project(const GuideModel& gm, std::size_t g, const Se3& x, const Vec3* aim = nullptr) noexcept;

/// The mechanism's end pose x_v(s) and Jacobian J_v(s) (6 × 6, the first dof(g)
/// columns used, world-aligned [linear; angular]) on the chart of `gs`
/// (anchor_R, aim): the functions the tests differentiate. For point_at the
/// Jacobian is the one at the chart's origin (s = gs.s, as step uses it). RT-safe.
Se3 endPose(const GuideModel& gm, std::size_t g, const GuideState& gs, const Vec6& s) noexcept;
Mat6 jacobian(const GuideModel& gm, std::size_t g, const GuideState& gs, const Vec6& s) noexcept;

/// The passivity observer seen from the operator [J]: the controller's external
/// ports (ledger.external), with each guided point's port replaced by its
/// guide's operator port (the operator drives the guide; the guide's mechanism
/// drives the point). RT-safe.
double operatorPortEnergy(const GuideModel& gm, const GuideData& gd,
                          const control::EnergyLedger& ledger) noexcept;

}  // namespace hc::guides
