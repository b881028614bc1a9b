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
/// reaction) and w ∈ [0, 1] the engagement. The control point's target is the
/// blend x_t = x_op ⊕ w · (x_v ⊖ x_op) (position and rotation separately, the
/// rotation along the geodesic), with twist (1 − w) v_op + w v_v: at w = 1 the
/// mechanism's end, at w = 0 the operator's target untouched.
///
/// Passive by construction at fixed w: the springs store, B_v and the dampers
/// dissipate, the ports are the operator's target (F_opᵀ v_op) and the control
/// point's target (booked by the controller's own ledger). Changing w moves the
/// control point's target by ẇ (x_v ⊖ x_op): that work on the control point's
/// spring is created by the guide, so it is paid from the guide's energy tank
/// (refilled by the guide's own dissipation, up to its cap); the ramp waits when
/// the tank cannot pay. Every term is in the ledger (GuideLedger).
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
#include "hc/guides/guide_config.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"

namespace hc::guides {

using sim::Se3;
using sim::Vec6;

inline constexpr std::size_t kMaxGuides = 8;
inline constexpr std::size_t kMaxPathPoints = 64;

/// The validated guides of a scene. Setup only.
class GuideModel {
 public:
  /// point_names: the controller's control point names, in its order (each
  /// guide's `point` must be one of them, at most one guide per point);
  /// dt_s: the cycle [s], > 0.
  static Expected<GuideModel> create(std::vector<GuideConfig> guides,
                                     std::span<const std::string> point_names, double dt_s);

  std::size_t size() const noexcept { return configs_.size(); }
  const GuideConfig& config(std::size_t g) const noexcept { return configs_[g]; }
  /// the control point index guide g drives
  std::size_t pointIndex(std::size_t g) const noexcept { return point_[g]; }
  /// k: the mechanism's degrees of freedom
  int dof(std::size_t g) const noexcept { return dof_[g]; }
  double dt() const noexcept { return dt_s_; }

 private:
  std::vector<GuideConfig> configs_;  // directions normalised, path lengths computed
  std::array<std::size_t, kMaxGuides> point_{};
  std::array<int, kMaxGuides> dof_{};
  std::array<std::array<double, kMaxPathPoints>, kMaxGuides> path_s_{};  // arc length at each point
  double dt_s_ = 1e-3;
  friend struct Access;
};

/// Energy of one guide, integrated since the start [J]; the balance
///   stored(now) − stored(0) = operator_port − out_port − dissipated + engagement
/// holds up to the integration's error (see the tests for its size).
struct GuideLedger {
  double stored_j = 0.0;        ///< ½ eᵀ K_op e now (the operator spring)
  double operator_port_j = 0.0; ///< ∫ F_opᵀ v_op dt: the operator's work on the guide
  double out_port_j = 0.0;      ///< ∫ w F_cpᵀ v_v dt: the guide's work on the control point's spring
  double dissipated_j = 0.0;    ///< ∫ (ṡᵀ B_v ṡ + slipᵀ D_op slip) dt
  double engagement_j = 0.0;    ///< ∫ F_cpᵀ ẇ (x_v ⊖ x_op) dt: created by the ramps, paid by the tank
  double tank_j = 0.0;          ///< the tank's level now
};

/// One guide's state in the cycle. RT-safe value.
struct GuideState {
  Vec6 s = Vec6::Zero();        ///< the mechanism's coordinates (first dof(g) used)
  Se3 end;                      ///< x_v [world]
  Vec6 end_twist = Vec6::Zero();///< v_v = J_v ṡ [m/s; rad/s], world-aligned
  double w = 0.0;               ///< engagement in [0, 1]
  bool engaged = false;         ///< past engage_at_s and before release_at_s
  bool waiting_for_tank = false;///< the ramp is held: the tank could not pay its step
  Vec6 operator_wrench = Vec6::Zero();  ///< F_op on the mechanism [N; N·m]
  GuideLedger ledger;
  /// the tool axis's angle to the guide's wanted axis at the end (axis, plane:
  /// to `direction`; point_at: to the line towards target_point; cone: to
  /// `direction`) [rad], and the end's distance from the guide's set (axis: from
  /// the line; plane: from the plane; path: from the polyline) [m]
  double axis_error_rad = 0.0;
  double set_distance_m = 0.0;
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
/// once before the first step (and to start again). RT-safe.
void initialize(const GuideModel& gm, GuideData& gd,
                std::span<const control::Target> operator_targets) noexcept;

/// One cycle at scene time t_s: the engagement ramps (tank-gated), each
/// mechanism's first-order step on its group, the ledgers, and the targets for
/// the controller: cp_targets[i] = operator_targets[i] for a point without a
/// guide, the blend above for a guided one. operator_targets and cp_targets are
/// indexed by control point (the controller's order, same size); cp_wrench[i]
/// is the controller's last ControllerData::wrench[i]. A non-finite input is
/// refused (the guide holds its state, the point's target is its last one) and
/// the Status says which. RT-safe.
Status step(const GuideModel& gm, GuideData& gd, double t_s,
            std::span<const control::Target> operator_targets, std::span<const Vec6> cp_wrench,
            std::span<control::Target> cp_targets) noexcept;

/// The guide's projection of a pose (its nearest pose on the guide's set, the
/// orientation constrained as the type says) and the mechanism's Jacobian
/// there: the functions the tests check against independent computations.
/// RT-safe.
Se3 project(const GuideModel& gm, std::size_t g, const Se3& x) noexcept;

}  // namespace hc::guides
