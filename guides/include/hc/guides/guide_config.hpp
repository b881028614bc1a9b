#pragma once
/// What a passive virtual guide is, as configured at setup (paper, section III:
/// virtual guides as virtual mechanisms). A guide sits between the operator's
/// target for one control point and that control point: the operator's target
/// pulls the mechanism's end through a spring-damper, the mechanism moves with
/// first-order dynamics on its own few degrees of freedom, and its end is the
/// control point's target. Setup types only: validated by guides::GuideModel's
/// create() (guides.hpp), which may allocate and fail with a message naming the
/// guide and the field.
///
/// Units: [m], [rad], [s]; stiffness [N/m] and [N·m/rad]; damping [N·s/m] and
/// [N·m·s/rad]. Vectors and points are in the world frame; `tool_axis` is in
/// the control point's frame.

#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "hc/sim/lie.hpp"

namespace hc::guides {

using sim::Vec3;

enum class GuideType {
  kAxis,     ///< the drill: a prismatic joint along a line, the tool axis locked along it
             ///< (free: the translation along the line, the roll about it)
  kPlane,    ///< translations in a plane, the tool axis locked along its normal (free: the
             ///< two in-plane translations, the roll about the normal)
  kPointAt,  ///< the spotlight: the position free, the tool axis driven to point at
             ///< `target_point` (free: the 3 translations, the roll about the beam)
  kPath,     ///< a polyline through `path` with a phase variable, the orientation held
             ///< at the one the guide engaged with (free: the phase)
  kCone,     ///< the position free, the orientation free within `cone_half_angle_rad`
             ///< of `direction` (free: 6, with a unilateral limit on the angle)
};

struct GuideConfig {
  std::string name;  ///< unique among the scene's guides
  GuideType type = GuideType::kAxis;
  std::string point;  ///< the control point it guides (a name of the controller's config)

  /// axis: a point of the line; plane: a point of the plane [m, world]
  Vec3 origin = Vec3::Zero();
  /// axis: the line's direction; plane: its normal; cone: its axis (unit after
  /// setup; any non-zero length accepted) [world]
  Vec3 direction = Vec3::UnitZ();
  /// the tool's axis in the control point's frame (the drill bit, the beam)
  Vec3 tool_axis = Vec3::UnitZ();
  /// point_at: the point the tool axis aims at [m, world], unless `aim_at` names
  /// a control point: then that point's target this cycle (after its own guide,
  /// if it has one and comes earlier in the list; else its last cycle's), moved
  /// by `aim_offset` in that target's frame (the drill's tip from the hand) [m]
  Vec3 target_point = Vec3::Zero();
  std::string aim_at;
  Vec3 aim_offset = Vec3::Zero();
  /// path: the polyline's points, >= 2, consecutive ones distinct [m, world]
  std::vector<Vec3> path;
  /// cone: the largest angle between the tool axis and `direction`, in (0, π/2] [rad]
  double cone_half_angle_rad = 0.2;

  /// the operator-side spring-damper (operator target → the mechanism's end),
  /// isotropic: translation [N/m], [N·s/m]; rotation [N·m/rad], [N·m·s/rad]; > 0
  double stiffness_n_per_m = 600.0;
  double damping_n_s_per_m = 30.0;
  double stiffness_nm_per_rad = 15.0;
  double damping_nm_s_per_rad = 0.8;
  /// the mechanism's own damping B_v on each of its degrees of freedom (first
  /// order: B_v ṡ = J_vᵀ (F_op − F_cp)); translation [N·s/m], rotation [N·m·s/rad]; > 0
  double mechanism_damping_n_s_per_m = 20.0;
  double mechanism_damping_nm_s_per_rad = 0.5;

  /// when the guide engages and releases, scene time [s] (release > engage; +inf:
  /// never released), and how long the ramp of each takes [s] (>= 0; 0: a step,
  /// only allowed when the energy tank can pay for it)
  double engage_at_s = 0.0;
  double release_at_s = std::numeric_limits<double>::infinity();
  double ramp_s = 0.5;
  /// the energy tank that pays for what engaging creates (an increase of the
  /// coupling's stored energy that no port did work for) [J]: its initial level
  /// and its cap; the dampers' dissipation refills it up to the cap
  double tank_initial_j = 0.5;
  double tank_max_j = 2.0;
};

/// "axis", "plane", "point_at", "path", "cone"
const char* guideTypeName(GuideType t) noexcept;
/// The type of one of those names; false (t untouched) for any other string.
bool guideTypeFromName(std::string_view name, GuideType& t) noexcept;

}  // namespace hc::guides
