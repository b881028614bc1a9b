#include "scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <exception>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "hc/app/scene_schema.hpp"
#include "hc/app/yaml.hpp"
#include "hc/control/joint_values.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/sim/integrator.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::scenario {
namespace {

namespace fs = std::filesystem;
namespace yaml = app::yaml;
using app::scene::jointValues;
using app::scene::position3;
using app::scene::vec3;
using yaml::At;
using yaml::boolean;
using yaml::choice;
using yaml::describe;
using yaml::entries;
using yaml::integerIn;
using yaml::items;
using yaml::joinNames;
using yaml::kNonNegative;
using yaml::kPositive;
using yaml::lineOf;
using yaml::MapView;
using yaml::nonEmptyText;
using yaml::num;
using yaml::number;
using yaml::numberIn;
using yaml::numbers;
using yaml::printable;
using yaml::Range;
using yaml::Reader;
using yaml::text;

static_assert(kMaxSceneDepth == yaml::kMaxDepth);
constexpr double kInf = std::numeric_limits<double>::infinity();
const yaml::DocumentKind kSceneDocument{"scene", 6};

/// A control point's or a wrench port's name (isSafeName).

Waypoint poseOf(const Reader& p, const MapView& m) {
  Waypoint w;
  w.position_m = position3(p, m.require("position"));
  if (auto r = m.get("rpy")) {
    w.has_rpy = true;
    w.rpy_rad = vec3(p, *r, "[roll, pitch, yaw] in rad");
  }
  return w;
}

TargetSpec target(const Reader& p, const At& at, double dt_s) {
  const MapView m(p, at, {"relative", "start", "hold", "pose", "waypoints", "sine"});
  TargetSpec t;
  if (auto a = m.get("relative")) t.relative = boolean(p, *a);
  if (auto a = m.get("start")) t.start_s = numberIn(p, *a, kNonNegative);

  std::optional<At> kind;
  std::string kind_name;
  for (const char* k : {"hold", "pose", "waypoints", "sine"}) {
    if (auto a = m.get(k)) {
      if (kind) {
        p.fail(*a, "a target is exactly one of hold, pose, waypoints, sine: '" + kind_name +
                       "' is already given");
      }
      kind = a;
      kind_name = k;
    }
  }
  if (!kind) p.fail(at, "give exactly one of hold, pose, waypoints, sine");

  if (kind_name == "hold") {
    if (!boolean(p, *kind)) {
      p.fail(*kind,
             "must be true (hold the frame's pose at t = 0); for another target give pose, "
             "waypoints or sine instead");
    }
    t.kind = TargetSpec::Kind::kHold;
  } else if (kind_name == "pose") {
    const MapView pm(p, *kind, {"position", "rpy"});
    t.kind = TargetSpec::Kind::kPose;
    (void)t.waypoints.push_back(poseOf(p, pm));  // the first of kMaxWaypoints
  } else if (kind_name == "waypoints") {
    t.kind = TargetSpec::Kind::kWaypoints;
    const std::vector<At> list = items(p, *kind);
    if (list.empty()) p.fail(*kind, "needs at least one waypoint");
    if (list.size() > control::kMaxWaypoints) {
      p.fail(*kind, "at most " + std::to_string(control::kMaxWaypoints) +
                        " waypoints (control::kMaxWaypoints), got " + std::to_string(list.size()));
    }
    for (const At& item : list) {
      const MapView wm(p, item, {"t", "position", "rpy"});
      const At t_at = wm.require("t");
      Waypoint w = poseOf(p, wm);
      w.t_s = numberIn(p, t_at, kNonNegative);
      if (!t.waypoints.empty() && !(w.t_s > t.waypoints.back().t_s)) {
        p.fail(t_at, "must be > the previous waypoint's t (" + num(t.waypoints.back().t_s) +
                         "), got " + t_at.node.Scalar());
      }
      (void)t.waypoints.push_back(w);  // within kMaxWaypoints: checked above
    }
  } else {
    const MapView sm(p, *kind, {"amplitude", "frequency_hz", "phase", "offset"});
    t.kind = TargetSpec::Kind::kSine;
    t.amplitude_m = position3(p, sm.require("amplitude"));
    // sampled once per step: above half the step rate the samples are another sine
    // (and at 1e308 Hz not a number at all)
    const At f_at = sm.require("frequency_hz");
    t.frequency_hz = numberIn(p, f_at, kPositive);
    const double nyquist_hz = 0.5 / dt_s;
    if (!(t.frequency_hz <= nyquist_hz)) {
      p.fail(f_at, "must be <= " + num(nyquist_hz) +
                       " Hz, half the step rate 1/controller.dt (dt = " + num(dt_s) + " s), got " +
                       f_at.node.Scalar());
    }
    if (auto a = sm.get("phase")) t.phase_rad = number(p, *a);
    if (auto a = sm.get("offset")) t.offset_m = position3(p, *a);
  }
  return t;
}

void internal(const Reader& p, const At& at, control::ControllerConfig& c) {
  const MapView m(
      p, at,
      {"rest_stiffness", "rest_posture", "alpha", "projection", "projector", "projection_damping",
       "safeguard", "self_projective_tolerance", "gate_hysteresis", "gate_rate", "tank"});
  control::InternalConfig& in = c.internal;
  in.enabled = true;
  if (auto a = m.get("rest_stiffness")) in.rest_stiffness = numberIn(p, *a, kNonNegative);
  if (auto a = m.get("rest_posture")) in.rest_posture = jointValues(p, *a);
  if (auto a = m.get("alpha")) in.alpha = numberIn(p, *a, kNonNegative);
  if (auto a = m.get("projection")) {
    if (a->node.IsSequence()) {
      std::vector<std::string> names;
      for (const control::ControlPointConfig& cp : c.points) names.push_back(cp.name);
      const std::vector<At> list = items(p, *a);
      if (list.empty()) {
        p.fail(*a, "an empty list projects on nothing: name control points, or use none or all");
      }
      for (const At& item : list) {
        const std::string n = nonEmptyText(p, item);
        if (std::find(names.begin(), names.end(), n) == names.end()) {
          p.fail(item, "'" + n + "' is not a control point of this scene (control points: " +
                           joinNames(names) + ")");
        }
        if (std::find(in.project_on.begin(), in.project_on.end(), n) != in.project_on.end()) {
          p.fail(item, "'" + n + "' is listed twice");
        }
        in.project_on.push_back(n);
      }
      in.projection = control::InternalProjection::kPorts;
    } else if (a->node.IsScalar()) {
      in.projection =
          choice<control::InternalProjection>(p, *a,
                                              {{"none", control::InternalProjection::kNone},
                                               {"all", control::InternalProjection::kAllPorts}});
    } else {
      p.fail(*a, "expected none, all or a list of control point names, got " + describe(a->node));
    }
  }
  if (auto a = m.get("projector")) {
    in.projector =
        choice<control::InternalProjector>(p, *a,
                                           {{"weighted", control::InternalProjector::kWeighted},
                                            {"euclidean", control::InternalProjector::kEuclidean}});
  }
  if (auto a = m.get("projection_damping")) in.projection_damping = numberIn(p, *a, kPositive);
  if (auto a = m.get("safeguard")) {
    in.safeguard = choice<control::InternalSafeguard>(
        p, *a,
        {{"none", control::InternalSafeguard::kNone},
         {"tank", control::InternalSafeguard::kTank},
         {"self_projective", control::InternalSafeguard::kSelfProjectiveOnly},
         {"self_projective_switch", control::InternalSafeguard::kSelfProjectiveSwitch}});
  }
  if (auto a = m.get("self_projective_tolerance")) {
    in.self_projective_tolerance = numberIn(p, *a, kPositive);
  }
  if (auto a = m.get("gate_hysteresis")) {
    in.gate_hysteresis =
        numberIn(p, *a, yaml::Range{1.0, false, std::numeric_limits<double>::infinity(), true});
  }
  if (auto a = m.get("gate_rate")) in.gate_rate_per_s = numberIn(p, *a, kPositive);
  if (auto a = m.get("tank")) {
    const MapView tm(p, *a, {"initial", "min", "max", "fill_fraction"});
    control::TankConfig& t = in.tank;
    const std::optional<At> ini = tm.get("initial");
    const std::optional<At> lo = tm.get("min");
    const std::optional<At> hi = tm.get("max");
    if (ini) t.initial_j = numberIn(p, *ini, kNonNegative);
    if (lo) t.min_j = numberIn(p, *lo, kNonNegative);
    if (hi) t.max_j = numberIn(p, *hi, kNonNegative);
    if (auto b = tm.get("fill_fraction")) {
      t.fill_fraction = numberIn(p, *b, Range{0.0, false, 1.0, false});
    }
    // 0 <= min <= initial <= max; blame a field that was written.
    const At& tank_at = tm.self();
    if (!(t.min_j <= t.initial_j)) {
      p.fail(lo ? *lo : (ini ? *ini : tank_at),
             "min <= initial is required, got min = " + num(t.min_j) +
                 " J, initial = " + num(t.initial_j) + " J");
    }
    if (!(t.initial_j <= t.max_j)) {
      p.fail(hi ? *hi : (ini ? *ini : tank_at),
             "initial <= max is required, got initial = " + num(t.initial_j) +
                 " J, max = " + num(t.max_j) + " J");
    }
  }
}

control::InfeasibilityConfig infeasibility(const Reader& p, const At& at) {
  const MapView m(p, at,
                  {"position_tolerance_m", "rotation_tolerance_rad", "stall_speed_m_s",
                   "stall_rate_rad_s", "persist_s", "energy_progress", "lag_time_factor"});
  control::InfeasibilityConfig c;
  const std::pair<const char*, double*> fields[] = {
      {"position_tolerance_m", &c.position_tolerance_m},
      {"rotation_tolerance_rad", &c.rotation_tolerance_rad},
      {"stall_speed_m_s", &c.stall_speed_m_s},
      {"stall_rate_rad_s", &c.stall_rate_rad_s},
      {"persist_s", &c.persist_s},
      {"energy_progress", &c.energy_progress},
      {"lag_time_factor", &c.lag_time_factor},
  };
  for (const auto& [key, field] : fields) {
    if (auto a = m.get(key)) *field = numberIn(p, *a, kPositive);
  }
  if (auto ok = control::validateInfeasibilityConfig(c); !ok) p.fail(at, ok.error().message);
  return c;
}
Scene parseScene(const Reader& p, const YAML::Node& root, const fs::path& base_dir,
                 const char* base_what) {
  if (!root.IsDefined() || root.IsNull()) {
    p.fail(At{root, "", 0}, "the scene is empty (it needs at least model and control_points)");
  }
  const MapView m(
      p, At{root, "", lineOf(root, 1)},
      {"name", "description", "duration", "model", "dynamics", "controller", "control_points",
       "wrench_ports", "internal", "infeasibility", "initial", "environment", "guides"});
  Scene s;
  s.source = p.source();
  if (auto a = m.get("name")) {
    s.name = nonEmptyText(p, *a);
  } else if (p.source() == "<string>") {
    s.name = "scene";
  } else {
    s.name = fs::path(p.source()).stem().string();
    if (s.name.empty()) s.name = "scene";
  }
  if (auto a = m.get("description")) s.description = text(p, *a);
  const std::optional<At> duration_at = m.get("duration");
  if (duration_at) {
    s.duration_s = numberIn(p, *duration_at, Range{0.0, true, kMaxSceneDurationS, false});
  }

  {
    const app::scene::ModelSpec ms = app::scene::model(p, m.require("model"), base_dir, base_what);
    s.model_file = ms.file;
    s.model_scale = ms.scale;
    s.free_floating = ms.free_floating;
  }
  if (auto a = m.get("dynamics")) s.dynamics = app::scene::dynamics(p, *a);
  const std::optional<At> controller_at = m.get("controller");
  if (controller_at) app::scene::controller(p, *controller_at, s.controller);
  // the run does the work it claims: at least one step, and not more than kMaxSteps
  if (auto n = runSteps(s.duration_s, s.controller.dt_s, "duration", "controller.dt"); !n) {
    p.fail(duration_at ? *duration_at : (controller_at ? *controller_at : m.self()),
           n.error().message);
  }
  const double dt_s = s.controller.dt_s;
  app::scene::controlPoints(
      p, m.require("control_points"), s.controller, {"target"},
      [&](const MapView& pm, const control::ControlPointConfig& cp, const At& k_at) {
        const double rate = app::scene::springRate(cp);
        if (!(rate * dt_s <= 1.0)) {
          p.fail(k_at, "with this damping the spring's time constant (the least B_c/K) is " +
                           num(1.0 / rate) +
                           " s, shorter than one step (controller.dt = " + num(dt_s) +
                           " s): the run would diverge; lower the stiffness, raise the damping "
                           "or shorten controller.dt");
        }
        TargetSpec t;
        if (auto a = pm.get("target")) t = target(p, *a, dt_s);
        s.targets.push_back(std::move(t));
      });
  if (auto a = m.get("wrench_ports")) app::scene::wrenchPorts(p, *a, s.controller);
  if (auto a = m.get("internal")) internal(p, *a, s.controller);
  if (auto a = m.get("infeasibility")) s.infeasibility = infeasibility(p, *a);
  if (auto a = m.get("initial")) s.initial_q = jointValues(p, *a);
  if (auto a = m.get("environment")) app::scene::environment(p, *a, s.controller.contacts);
  if (auto a = m.get("guides")) {
    std::vector<std::string> names;
    for (const control::ControlPointConfig& cp : s.controller.points) names.push_back(cp.name);
    s.guides = app::scene::guides(p, *a, names);
  }
  return s;
}

Expected<Scene> parse(std::string_view yaml, const std::string& source, const fs::path& base_dir,
                      const char* base_what, bool from_file) {
  Scene s;
  auto schema = [&](const Reader& r, const At& root) {
    s = parseScene(r, root.node, base_dir, base_what);
  };
  Expected<void> ok = from_file ? yaml::parseFile(source, kSceneDocument, schema)
                                : yaml::parseDocument(yaml, source, kSceneDocument, schema);
  if (!ok) return fail(ok.error());
  return s;
}

}  // namespace

Expected<std::int64_t> runSteps(double duration_s, double dt_s, const std::string& duration_what,
                                const std::string& dt_what) {
  const std::string both =
      duration_what + " = " + num(duration_s) + " s at " + dt_what + " = " + num(dt_s) + " s";
  if (!std::isfinite(duration_s) || !(duration_s > 0.0) || !std::isfinite(dt_s) || !(dt_s > 0.0)) {
    return fail(StatusCode::kInvalidArgument, both + ": both must be finite and > 0");
  }
  // in double first: duration / dt may be far beyond what an int64 holds
  const double n = std::round(duration_s / dt_s);
  if (!(n >= 1.0)) {
    return fail(StatusCode::kInvalidArgument,
                both + ": less than one step; a run needs at least one (" + duration_what +
                    " >= " + dt_what + ")");
  }
  if (!(n <= static_cast<double>(kMaxSteps))) {
    return fail(StatusCode::kInvalidArgument,
                both + " is " + num(n) + " steps, more than " + std::to_string(kMaxSteps) +
                    " (kMaxSteps): shorten the run or lengthen the step");
  }
  return static_cast<std::int64_t>(n);
}

Expected<Scene> loadSceneString(std::string_view yaml, const std::string& source) {
  return parse(yaml, source, fs::path(), "the current directory", false);
}

Expected<Scene> loadSceneFile(const std::string& path) {
  try {
    return parse({}, path, fs::path(path).parent_path(), "the scene's directory", true);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, path + ": " + e.what());
  }
}

Expected<sim::ConfigVector> initialConfiguration(const Scene& scene, const sim::Model& model) {
  try {
    return control::applyJointValues(model, scene.initial_q, model.neutral(),
                                     scene.source + ": initial");
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, scene.source + ": " + e.what());
  }
}

}  // namespace hc::scenario