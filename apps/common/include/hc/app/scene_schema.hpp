#pragma once
/// The parts of a scene file that hc-scenario's scenes (apps/hc_scenario/SCENES.md)
/// and hc-couple's coupling scenes (apps/hc_couple/SCENE.md) share: the manikin
/// (`model`, `dynamics`), the controller's settings, control points with their
/// gains, wrench ports, joint values by name. Schema functions over the strict
/// reader (hc/app/yaml.hpp): call them from a yaml::parseDocument schema; their
/// errors name the file, the line and the field. Setup only.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/app/yaml.hpp"
#include "hc/control/controller.hpp"
#include "hc/guides/guide_config.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/lie.hpp"

namespace hc::app::scene {

// What a scene may ask for, checked when it loads.
inline constexpr double kMinStepS = 1e-5;  ///< `controller.dt` >= 10 µs
inline constexpr double kMaxStepS = 0.1;   ///< `controller.dt` <= 0.1 s
/// |stiffness| [N/m, N·m/rad], |damping| [N·s/m, N·m·s/rad]: beyond, the solve's
/// matrix B_a + Σ JᵀB_cJ is past what its LDLT resolves
inline constexpr double kMaxGain = 1e9;
inline constexpr double kMinJointDamping = 1e-6;  ///< `dynamics` values [N·m·s/rad, N·s/m]
inline constexpr double kMaxJointDamping = 1e9;
inline constexpr double kMaxPositionM = 1e3;         ///< |positions|, |amplitudes|, |offsets| [m]
inline constexpr std::int64_t kMaxLcpCap = 100'000;  ///< lcp.max_iterations, lcp.max_pivots
inline constexpr std::size_t kMaxNameLength = 64;    ///< control point and wrench port names

/// Whether `name` may name a control point or a wrench port: 1 to kMaxNameLength
/// letters, digits, '_', '-' or '.' (names end up in plots and reports).
bool isSafeName(std::string_view name) noexcept;
/// A name that isSafeName.
std::string safeName(const yaml::Reader& r, const yaml::At& at);

/// 3 numbers; `layout` says what they are ("[roll, pitch, yaw] in rad").
sim::Vec3 vec3(const yaml::Reader& r, const yaml::At& at, const char* layout);
/// 3 numbers in m, each within ±kMaxPositionM.
sim::Vec3 position3(const yaml::Reader& r, const yaml::At& at);
/// A joint value: one number, or a non-empty list (the count is checked against the
/// model later: control::applyJointValues, the controller).
std::vector<double> jointValue(const yaml::Reader& r, const yaml::At& at);
/// {joint: value | [values], ...}, in file order.
std::vector<control::NamedJointValue> jointValues(const yaml::Reader& r, const yaml::At& at);

/// Stiffness or damping: {linear, angular}, {diagonal: [6]} or a full 6 x 6
/// matrix, each value within kMaxGain; checked symmetric positive definite.
sim::Mat6 gains(const yaml::Reader& r, const yaml::At& at, const std::string& point,
                bool stiffness);
/// The fastest rate of a point's spring, λ_max of B_c⁻¹K [1/s] (infinite when the
/// pair is not definite). It bounds the rate of the whole system (B_a + ΣJᵀB_cJ
/// only adds damping: a Rayleigh quotient), so one step of dt stays far from the
/// explicit integrators' divergence when λ_max dt <= 1.
double springRate(const control::ControlPointConfig& point);

/// `dynamics:` (gravity, damping per joint type and per joint).
sim::DynamicsConfig dynamics(const yaml::Reader& r, const yaml::At& at);

/// Which `controller:` keys a file may give: a coupling scene's step and target
/// jump bound are the loop's (its period, the operator speed bound).
struct ControllerKeys {
  bool dt = true;                ///< `dt`
  bool max_target_jumps = true;  ///< `max_target_jump_m`, `max_target_jump_rad`
  const char* refused_why = "";  ///< appended to the error for a refused key
};
/// `controller:` (integrator, dt, joint_limits, limit_margin, target jumps, lcp).
void controller(const yaml::Reader& r, const yaml::At& at, control::ControllerConfig& c,
                const ControllerKeys& keys = {});

/// What a caller reads of one control point besides name, frame and gains (its
/// own keys, e.g. hc-scenario's `target`), with the point as read so far and the
/// stiffness' place (for rate checks).
using PointExtra = std::function<void(const yaml::MapView& m, const control::ControlPointConfig&,
                                      const yaml::At& stiffness_at)>;
/// `control_points:`: 1 to kMaxControlPoints maps {name, frame, stiffness,
/// damping, extra_keys...}, names unique; appended to c.points in file order.
void controlPoints(const yaml::Reader& r, const yaml::At& at, control::ControllerConfig& c,
                   const std::vector<const char*>& extra_keys = {}, const PointExtra& extra = {});

/// `wrench_ports:`: at most kMaxControlPoints maps {name, frame}, names unique.
void wrenchPorts(const yaml::Reader& r, const yaml::At& at, control::ControllerConfig& c);

/// `environment:` the objects the manikin's skin touches and how contacts are
/// handled (SCENES.md, "environment"): {objects: [{name, shape: {box: {size} |
/// sphere: {radius} | capsule: {radius, length} | cylinder: {radius, length} |
/// hull: {points}}, position, rpy, margin, kinematic, group, mask}], skin_margin,
/// self_collision, exclude_touching_at_neutral, excluded_pairs, max_rows,
/// bias_fraction}. Sets c.enabled; sizes in m, angles in rad.
void environment(const yaml::Reader& r, const yaml::At& at, control::ContactConfig& c);

/// `guides:` passive virtual guides (SCENES.md, "guides"): a list of at most
/// guides::kMaxGuides maps {name, type, point, origin, direction, tool_axis,
/// target_point, aim_at, aim_offset, path, cone_half_angle_deg, stiffness: {linear,
/// angular}, damping: {linear, angular}, mechanism_damping: {linear, angular},
/// engage_at_s, release_at_s, ramp_s, tank: {initial_j, max_j}}, each type with
/// the keys it needs and none of another type's; omitted keys keep GuideConfig's
/// defaults. `point` and `aim_at` must be among `point_names` (the scene's control
/// points), one guide per point. Names unique; `cone_half_angle_deg` is degrees in
/// the file, radians in the config; the rest in m, s, N, J as in GuideConfig. What
/// needs the model or the step (frames, whether a ramp of 0 s can be paid) is left
/// to guides::GuideModel::create.
std::vector<guides::GuideConfig> guides(const yaml::Reader& r, const yaml::At& at,
                                        const std::vector<std::string>& point_names);

/// `model:` {file, scale, free_floating}. `file` is resolved: absolute as it is;
/// else relative to `base_dir` (the file's directory, or the current one,
/// `base_what` in messages) if it exists there; else a shipped model
/// (sim::modelPath: "humanoid.urdf").
struct ModelSpec {
  std::string file;  ///< resolved
  double scale = 1.0;
  bool free_floating = true;
};
ModelSpec model(const yaml::Reader& r, const yaml::At& at, const std::filesystem::path& base_dir,
                const char* base_what);

}  // namespace hc::app::scene
