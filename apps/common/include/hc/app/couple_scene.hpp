#pragma once
/// The coupling scene: one YAML file that says what the coupling loop
/// (coupling::CouplingLoop::create) needs besides the device — the manikin (a
/// shipped model or a URDF, its scale, gravity and damping), its control points
/// with their gains, which of them the operator's hand drives, the start posture
/// by joint names, the controller's settings, and the loop's operator speed
/// bounds and feedback gain, and the passive virtual guides between the operator's
/// targets and the control points, the device port's passivity controller, and
/// the limits of targets from the network. Format:
/// apps/hc_couple/SCENE.md; the schema it shares with hc-scenario's scenes is
/// hc/app/scene_schema.hpp.
///
/// Reading checks every key, type, range and name (errors name the file, the line
/// and the field); what needs the model (frames, joints) is checked when it is
/// applied: ControllerModel::create, coupleStartConfiguration; what needs the
/// device (its rate) by checkCoupleSceneRate. Setup only.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/app/scene_schema.hpp"
#include "hc/control/controller.hpp"
#include "hc/control/device_port.hpp"
#include "hc/coupling/target_gate.hpp"
#include "hc/guides/guide_config.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/model.hpp"

namespace hc::app {

struct CoupleScene {
  std::string source;  ///< the file it was read from ("<string>" for a string)
  std::string name;    ///< `name:` (defaults to the file's stem)
  std::string description;

  scene::ModelSpec model;        ///< model: the manikin's URDF (resolved), scale, free_floating
  sim::DynamicsConfig dynamics;  ///< dynamics: gravity and damping
  /// controller: and control_points: (dt and the target jump bounds are the loop's:
  /// CouplingLoop::create sets them from the device's rate and the speed bounds)
  control::ControllerConfig controller;
  std::string hand_point;                           ///< hand: a control point's name
  std::vector<control::NamedJointValue> initial_q;  ///< initial: {joint: value | [values]}
  /// guides: in file order (scene::guides: names unique, points among control_points,
  /// one guide per point; the rest is guides::GuideModel::create's)
  std::vector<guides::GuideConfig> guides;

  // coupling: (CouplingConfig's fields of the same names)
  double feedback_gain = 1.0;  ///< share of the hand force fed back, [0, 1]
  /// feedback: force (the hand spring's force only) or wrench (force and torque)
  bool feedback_wrench = false;
  double max_operator_speed_m_s = 2.0;    ///< [0.001, 100] m/s
  double max_operator_rate_rad_s = 20.0;  ///< [0.001, 1000] rad/s

  /// device_port: the passivity observer and controller at the device's joints
  /// (CouplingConfig::device_port; period and torque limits are the loop's)
  control::DevicePortConfig device_port;
  /// targets: the limits of network targets (coupling::TargetGate), for the points
  /// that take them; none without the section (hc/app/targets_section.hpp)
  std::optional<coupling::TargetGateConfig> targets;

  /// Per control point, the line of its `stiffness` (checkCoupleSceneRate's errors).
  std::vector<int> stiffness_lines;
};

// The loop's ranges (coupling/src/loop.cpp checks the same at create).
inline constexpr double kMinOperatorSpeedMS = 1e-3;
inline constexpr double kMaxOperatorSpeedMS = 100.0;
inline constexpr double kMinOperatorRateRadS = 1e-3;
inline constexpr double kMaxOperatorRateRadS = 1000.0;

/// Reads a coupling scene; `model.file` is resolved against the file's directory,
/// then among the shipped models.
Expected<CoupleScene> loadCoupleSceneFile(const std::string& path);
/// The same from a string (`model.file` against the current directory).
Expected<CoupleScene> loadCoupleSceneString(std::string_view yaml,
                                            const std::string& source = "<string>");

/// Every control point's spring against the loop's period 1/rate_hz: its fastest
/// rate (scene::springRate) times the period must be <= 1, else the explicit
/// integrators diverge. The error names the file and the point's stiffness line.
Expected<void> checkCoupleSceneRate(const CoupleScene& scene, double rate_hz);

/// The manikin's start configuration: its neutral with `initial_q` applied
/// (control::applyJointValues: unknown joints, counts, quaternions named).
Expected<sim::ConfigVector> coupleStartConfiguration(const CoupleScene& scene,
                                                     const sim::Model& model);

}  // namespace hc::app
