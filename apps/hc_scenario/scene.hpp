#pragma once
/// Scenes: one YAML file describing a manikin, its damping, its control points
/// with their gains and targets (static poses or trajectories), internal
/// potentials, the integrator and step, the solver caps, the environment and
/// the passive virtual guides. Loaded at setup
/// (allocates); every error names the file, the line and the field, e.g.
///   "scenes/reach.yaml:12: control_points[1].stiffness.linear: must be > 0, got -3".
/// The format is documented in apps/hc_scenario/SCENES.md.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "hc/app/scene_schema.hpp"
#include "hc/control/controller.hpp"
#include "hc/control/infeasibility.hpp"
#include "hc/control/trajectory.hpp"
#include "hc/guides/guide_config.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/dynamics.hpp"

namespace hc::scenario {

// What a scene may ask for (SCENES.md), checked when it loads, so that a run does
// the work it claims or does not start. The limits it shares with the coupling
// scenes are app::scene's (hc/app/scene_schema.hpp).
inline constexpr double kMaxSceneDurationS = 3600.0;   ///< `duration` and --duration [s]
inline constexpr std::int64_t kMaxSteps = 10'000'000;  ///< duration / dt, at most
inline constexpr int kMaxSceneDepth = 32;              ///< nested maps and lists
using app::scene::isSafeName;
using app::scene::kMaxGain;
using app::scene::kMaxJointDamping;
using app::scene::kMaxLcpCap;
using app::scene::kMaxNameLength;
using app::scene::kMaxPositionM;
using app::scene::kMaxStepS;
using app::scene::kMinJointDamping;
using app::scene::kMinStepS;

/// The steps of a run: duration_s / dt_s rounded, refused (kInvalidArgument, the
/// message naming `duration_what` and `dt_what`) unless both are finite and > 0 and
/// the count is in [1, kMaxSteps]. Setup only.
Expected<std::int64_t> runSteps(double duration_s, double dt_s, const std::string& duration_what,
                                const std::string& dt_what);

/// A control point's target over time (RT-safe evaluation: control/trajectory.hpp).
using Waypoint = control::Waypoint;
using TargetSpec = control::TargetTrajectory;

struct Scene {
  std::string source;  ///< the file it was read from ("<string>" for loadSceneString)
  std::string name;    ///< `name:` (defaults to the file's stem)
  std::string description;

  // model:
  std::string model_file;  ///< resolved: absolute, or relative to the scene's directory; a bare
                           ///< name not found there is looked up in hc::sim::modelsDir()
  double model_scale = 1.0;
  bool free_floating = true;

  sim::DynamicsConfig dynamics;          ///< dynamics:
  control::ControllerConfig controller;  ///< controller:, control_points:, wrench_ports:, internal:
  std::vector<TargetSpec> targets;       ///< one per controller.points, same order
  control::InfeasibilityConfig infeasibility;       ///< infeasibility:
  std::vector<control::NamedJointValue> initial_q;  ///< initial: {joint: value | [values]}
  double duration_s = 5.0;                          ///< duration:
  /// guides: in file order (app::scene::guides: names unique, points among
  /// control_points, one guide per point; the rest is guides::GuideModel::create's)
  std::vector<guides::GuideConfig> guides;
};

/// Reads a scene. Unknown keys are errors (so typos are caught), as are missing
/// required fields, wrong types, non-finite or out-of-range numbers. Setup only.
Expected<Scene> loadSceneFile(const std::string& path);
Expected<Scene> loadSceneString(std::string_view yaml, const std::string& source = "<string>");

/// The initial configuration: the model's neutral with `initial_q` applied
/// (control::applyJointValues); unknown joints or wrong value counts name the
/// field. Setup only.
Expected<sim::ConfigVector> initialConfiguration(const Scene& scene, const sim::Model& model);

}  // namespace hc::scenario
