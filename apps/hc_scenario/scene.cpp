#include "scene.hpp"

#include <Eigen/Eigenvalues>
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
using yaml::At;
using yaml::boolean;
using yaml::choice;
using yaml::describe;
using yaml::entries;
using yaml::integerIn;
using yaml::items;
using yaml::joinNames;
using yaml::lineOf;
using yaml::kNonNegative;
using yaml::kPositive;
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
std::string safeName(const Reader& p, const At& at) {
  std::string s = nonEmptyText(p, at);
  if (s.size() > kMaxNameLength) {
    p.fail(at, "a name has at most " + std::to_string(kMaxNameLength) + " characters, got " +
                   std::to_string(s.size()));
  }
  if (!isSafeName(s)) {
    p.fail(at, "'" + printable(s) +
                   "' is not a name: use letters, digits, '_', '-' and '.' only (names go into "
                   "plots and reports)");
  }
  return s;
}

sim::Vec3 vec3(const Reader& p, const At& at, const char* layout) {
  if (!at.node.IsSequence()) {
    p.fail(at,
           std::string("expected a list of 3 numbers ") + layout + ", got " + describe(at.node));
  }
  if (at.node.size() != 3) {
    p.fail(at,
           std::string("expected 3 numbers ") + layout + ", got " + std::to_string(at.node.size()));
  }
  const std::vector<double> v = numbers(p, at);
  return {v[0], v[1], v[2]};
}

/// 3 numbers in m, each within ±kMaxPositionM (further than any manikin reaches; a
/// larger one overflows the springs' forces).
sim::Vec3 position3(const Reader& p, const At& at) {
  const sim::Vec3 v = vec3(p, at, "[x, y, z] in m");
  const std::vector<At> list = items(p, at);
  for (int k = 0; k < 3; ++k) {
    if (!(std::abs(v[k]) <= kMaxPositionM)) {
      p.fail(list[static_cast<std::size_t>(k)],
             "must be in [-" + num(kMaxPositionM) + ", " + num(kMaxPositionM) + "] m, got " +
                 list[static_cast<std::size_t>(k)].node.Scalar());
    }
  }
  return v;
}

/// A joint value: one number, or a list of numbers (the count is checked against
/// the model later, by initialConfiguration or the controller).
std::vector<double> jointValue(const Reader& p, const At& at) {
  if (at.node.IsSequence()) {
    if (at.node.size() == 0) p.fail(at, "expected at least one number, got an empty list");
    return numbers(p, at);
  }
  if (!at.node.IsScalar()) {
    p.fail(at, "expected a number or a list of numbers, got " + describe(at.node));
  }
  return {number(p, at)};
}

// ---- blocks ----

/// Stiffness or damping: {linear, angular}, {diagonal: [6]} or a full 6 x 6
/// matrix; checked symmetric positive definite.
sim::Mat6 gains(const Reader& p, const At& at, const std::string& point, bool stiffness) {
  // beyond kMaxGain the solve's matrix B_a + Σ JᵀB_cJ is past what its LDLT resolves
  constexpr Range kGain{0.0, true, kMaxGain, false};
  sim::Mat6 m = sim::Mat6::Zero();
  if (at.node.IsMap()) {
    const MapView g(p, at, {"linear", "angular", "diagonal"});
    if (auto d = g.get("diagonal")) {
      if (g.has("linear") || g.has("angular")) {
        p.fail(at, "give either linear and angular, or diagonal, not both");
      }
      if (!d->node.IsSequence() || d->node.size() != 6) {
        p.fail(*d, "expected a list of 6 numbers [x, y, z, rx, ry, rz], got " +
                       (d->node.IsSequence() ? std::to_string(d->node.size()) + " numbers"
                                             : describe(d->node)));
      }
      const std::vector<At> v = items(p, *d);
      for (int i = 0; i < 6; ++i) m(i, i) = numberIn(p, v[static_cast<std::size_t>(i)], kGain);
    } else {
      const double lin = numberIn(p, g.require("linear"), kGain);
      const double ang = numberIn(p, g.require("angular"), kGain);
      m.diagonal() << lin, lin, lin, ang, ang, ang;
    }
  } else if (at.node.IsSequence()) {
    if (at.node.size() != 6) {
      p.fail(at, "a full matrix needs 6 rows of 6 numbers, got " + std::to_string(at.node.size()) +
                     " rows");
    }
    const std::vector<At> rows = items(p, at);
    for (int r = 0; r < 6; ++r) {
      const At& row = rows[static_cast<std::size_t>(r)];
      if (!row.node.IsSequence() || row.node.size() != 6) {
        p.fail(row, "expected a row of 6 numbers, got " +
                        (row.node.IsSequence() ? std::to_string(row.node.size()) + " numbers"
                                               : describe(row.node)));
      }
      const std::vector<At> v = items(p, row);
      for (int c = 0; c < 6; ++c) {
        const At& e = v[static_cast<std::size_t>(c)];
        m(r, c) = number(p, e);
        if (!(std::abs(m(r, c)) <= kMaxGain)) {
          p.fail(e, "must be in [-" + num(kMaxGain) + ", " + num(kMaxGain) + "], got " +
                        e.node.Scalar());
        }
      }
    }
  } else {
    p.fail(at,
           "expected {linear: .., angular: ..}, {diagonal: [6 numbers]} or a 6 x 6 matrix "
           "(6 lists of 6 numbers), got " +
               describe(at.node));
  }
  control::ControlPointConfig probe;
  probe.name = point;
  probe.stiffness = stiffness ? m : sim::Mat6::Identity();
  probe.damping = stiffness ? sim::Mat6::Identity() : m;
  if (auto ok = control::validateGains(probe); !ok) p.fail(at, ok.error().message);
  return m;
}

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

sim::DynamicsConfig dynamics(const Reader& p, const At& at) {
  const MapView m(
      p, at,
      {"gravity", "revolute", "prismatic", "spherical", "free_linear", "free_angular", "joints"});
  sim::DynamicsConfig d;
  // the solve's matrix is B_a + Σ JᵀB_cJ: a damping near 0 leaves it singular, a huge
  // one beyond what its factorisation resolves
  constexpr Range kDamping{kMinJointDamping, false, kMaxJointDamping, false};
  if (auto a = m.get("gravity")) d.gravity = boolean(p, *a);
  if (auto a = m.get("revolute")) d.revolute_n_m_s_per_rad = numberIn(p, *a, kDamping);
  if (auto a = m.get("prismatic")) d.prismatic_n_s_per_m = numberIn(p, *a, kDamping);
  if (auto a = m.get("spherical")) d.spherical_n_m_s_per_rad = numberIn(p, *a, kDamping);
  if (auto a = m.get("free_linear")) d.free_linear_n_s_per_m = numberIn(p, *a, kDamping);
  if (auto a = m.get("free_angular")) d.free_angular_n_m_s_per_rad = numberIn(p, *a, kDamping);
  if (auto a = m.get("joints")) {
    for (const auto& [joint, value] : entries(p, *a)) {
      sim::JointDamping jd;
      jd.joint = joint;
      if (value.node.IsSequence()) {
        const std::size_t n = value.node.size();
        if (n != 1 && n != 9 && n != 36) {
          p.fail(value,
                 "expected 1, 9 or 36 numbers (the joint's nv x nv block, row-major: nv = 1 "
                 "revolute/prismatic, 3 spherical, 6 free), got " +
                     std::to_string(n));
        }
        for (const At& item : items(p, value)) {
          const double v = number(p, item);
          if (!(std::abs(v) <= kMaxJointDamping)) {
            p.fail(item, "must be in [-" + num(kMaxJointDamping) + ", " + num(kMaxJointDamping) +
                             "], got " + item.node.Scalar());
          }
          jd.block.push_back(v);
        }
      } else {
        jd.scalar = numberIn(p, value, kDamping);
      }
      d.overrides.push_back(std::move(jd));
    }
  }
  return d;
}

void controller(const Reader& p, const At& at, control::ControllerConfig& c) {
  const MapView m(p, at,
                  {"integrator", "dt", "joint_limits", "limit_margin", "max_target_jump_m",
                   "max_target_jump_rad", "lcp"});
  if (auto a = m.get("integrator")) {
    c.integrator = choice<sim::IntegratorKind>(p, *a,
                                               {{"lie_euler", sim::IntegratorKind::kLieEuler},
                                                {"rkmk2", sim::IntegratorKind::kRkmk2},
                                                {"rkmk4", sim::IntegratorKind::kRkmk4}});
  }
  if (auto a = m.get("dt")) c.dt_s = numberIn(p, *a, Range{kMinStepS, false, kMaxStepS, false});
  if (auto a = m.get("joint_limits")) c.joint_limits = boolean(p, *a);
  if (auto a = m.get("limit_margin")) c.limit_margin = numberIn(p, *a, kNonNegative);
  if (auto a = m.get("max_target_jump_m")) c.max_target_jump_m = numberIn(p, *a, kPositive);
  if (auto a = m.get("max_target_jump_rad")) c.max_target_jump_rad = numberIn(p, *a, kPositive);
  if (auto a = m.get("lcp")) {
    const MapView l(p, *a, {"max_iterations", "tolerance", "sor", "max_pivots"});
    if (auto b = l.get("max_iterations"))
      c.lcp.max_iterations = static_cast<int>(integerIn(p, *b, 1, kMaxLcpCap));
    if (auto b = l.get("tolerance")) c.lcp.tolerance = numberIn(p, *b, kNonNegative);
    if (auto b = l.get("sor")) c.lcp.sor = numberIn(p, *b, Range{0.0, true, 2.0, true});
    if (auto b = l.get("max_pivots"))
      c.lcp.max_pivots = static_cast<int>(integerIn(p, *b, 0, kMaxLcpCap));
  }
}

void controlPoints(const Reader& p, const At& at, control::ControllerConfig& c,
                   std::vector<TargetSpec>& targets) {
  const std::vector<At> list = items(p, at);
  if (list.empty()) p.fail(at, "needs at least one control point");
  if (list.size() > kMaxControlPoints) {
    p.fail(at, "at most " + std::to_string(kMaxControlPoints) +
                   " control points (kMaxControlPoints), got " + std::to_string(list.size()));
  }
  for (std::size_t i = 0; i < list.size(); ++i) {
    const MapView m(p, list[i], {"name", "frame", "stiffness", "damping", "target"});
    control::ControlPointConfig cp;
    const At name_at = m.require("name");
    cp.name = safeName(p, name_at);
    for (std::size_t j = 0; j < i; ++j) {
      if (c.points[j].name == cp.name) {
        p.fail(name_at, "'" + cp.name + "' is already the name of control_points[" +
                            std::to_string(j) + "]");
      }
    }
    cp.frame = nonEmptyText(p, m.require("frame"));
    const At k_at = m.require("stiffness");
    cp.stiffness = gains(p, k_at, cp.name, true);
    cp.damping = gains(p, m.require("damping"), cp.name, false);
    // The point's own rate: λ_max of B_c⁻¹K [1/s] bounds the rate of the whole
    // system (B_a + ΣJᵀB_cJ only adds damping: a Rayleigh quotient), so one step
    // of dt stays far from the explicit integrators' divergence when λ_max dt <= 1.
    const Eigen::GeneralizedSelfAdjointEigenSolver<sim::Mat6> ge(cp.stiffness, cp.damping,
                                                                 Eigen::EigenvaluesOnly);
    const double rate = ge.info() == Eigen::Success ? ge.eigenvalues().maxCoeff() : kInf;
    if (!(rate * c.dt_s <= 1.0)) {
      p.fail(k_at, "with this damping the spring's time constant (the least B_c/K) is " +
                       num(1.0 / rate) +
                       " s, shorter than one step (controller.dt = " + num(c.dt_s) +
                       " s): the run would diverge; lower the stiffness, raise the damping or "
                       "shorten controller.dt");
    }
    TargetSpec t;
    if (auto a = m.get("target")) t = target(p, *a, c.dt_s);
    c.points.push_back(std::move(cp));
    targets.push_back(std::move(t));
  }
}

void wrenchPorts(const Reader& p, const At& at, control::ControllerConfig& c) {
  const std::vector<At> list = items(p, at);
  if (list.size() > kMaxControlPoints) {
    p.fail(at, "at most " + std::to_string(kMaxControlPoints) +
                   " wrench ports (kMaxControlPoints), got " + std::to_string(list.size()));
  }
  for (std::size_t i = 0; i < list.size(); ++i) {
    const MapView m(p, list[i], {"name", "frame"});
    control::WrenchPortConfig w;
    const At name_at = m.require("name");
    w.name = safeName(p, name_at);
    for (std::size_t j = 0; j < i; ++j) {
      if (c.wrench_ports[j].name == w.name) {
        p.fail(name_at,
               "'" + w.name + "' is already the name of wrench_ports[" + std::to_string(j) + "]");
      }
    }
    w.frame = nonEmptyText(p, m.require("frame"));
    c.wrench_ports.push_back(std::move(w));
  }
}

std::vector<control::NamedJointValue> jointValues(const Reader& p, const At& at) {
  std::vector<control::NamedJointValue> out;
  for (const auto& [joint, value] : entries(p, at)) {
    out.push_back(control::NamedJointValue{joint, jointValue(p, value)});
  }
  return out;
}

void internal(const Reader& p, const At& at, control::ControllerConfig& c) {
  const MapView m(p, at,
                  {"rest_stiffness", "rest_posture", "alpha", "projection", "projection_damping",
                   "safeguard", "self_projective_tolerance", "tank"});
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
  if (auto a = m.get("projection_damping")) in.projection_damping = numberIn(p, *a, kPositive);
  if (auto a = m.get("safeguard")) {
    in.safeguard = choice<control::InternalSafeguard>(
        p, *a,
        {{"none", control::InternalSafeguard::kNone},
         {"tank", control::InternalSafeguard::kTank},
         {"self_projective", control::InternalSafeguard::kSelfProjectiveOnly}});
  }
  if (auto a = m.get("self_projective_tolerance")) {
    in.self_projective_tolerance = numberIn(p, *a, kPositive);
  }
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
                   "stall_rate_rad_s", "persist_s", "energy_progress"});
  control::InfeasibilityConfig c;
  const std::pair<const char*, double*> fields[] = {
      {"position_tolerance_m", &c.position_tolerance_m},
      {"rotation_tolerance_rad", &c.rotation_tolerance_rad},
      {"stall_speed_m_s", &c.stall_speed_m_s},
      {"stall_rate_rad_s", &c.stall_rate_rad_s},
      {"persist_s", &c.persist_s},
      {"energy_progress", &c.energy_progress},
  };
  for (const auto& [key, field] : fields) {
    if (auto a = m.get(key)) *field = numberIn(p, *a, kPositive);
  }
  if (auto ok = control::validateInfeasibilityConfig(c); !ok) p.fail(at, ok.error().message);
  return c;
}

/// model.file: absolute as is; else relative to `base_dir` (the scene's
/// directory, or the current one) if it exists there; else a shipped model.
std::string resolveModel(const Reader& p, const At& at, const std::string& file,
                         const fs::path& base_dir, const char* base_what) {
  std::error_code ec;
  const fs::path f(file);
  if (f.is_absolute()) {
    if (fs::is_regular_file(f, ec)) return file;
    p.fail(at, "'" + file + "' does not exist (or is not a file)");
  }
  const fs::path local = base_dir.empty() ? f : base_dir / f;
  if (fs::is_regular_file(local, ec)) return local.lexically_normal().string();
  Expected<std::string> shipped = sim::modelPath(file);
  if (shipped) return *shipped;
  p.fail(at, "'" + file + "' not found: not in " + base_what + " (" + local.string() +
                 "), and not a shipped model (" + shipped.error().message + ")");
}

Scene parseScene(const Reader& p, const YAML::Node& root, const fs::path& base_dir,
                 const char* base_what) {
  if (!root.IsDefined() || root.IsNull()) {
    p.fail(At{root, "", 0}, "the scene is empty (it needs at least model and control_points)");
  }
  const MapView m(p, At{root, "", lineOf(root, 1)},
                  {"name", "description", "duration", "model", "dynamics", "controller",
                   "control_points", "wrench_ports", "internal", "infeasibility", "initial"});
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
    const MapView mm(p, m.require("model"), {"file", "scale", "free_floating"});
    const At file_at = mm.require("file");
    const std::string file = nonEmptyText(p, file_at);
    if (auto a = mm.get("scale")) {
      s.model_scale = numberIn(p, *a, Range{sim::kUrdfMinScale, false, sim::kUrdfMaxScale, false});
    }
    if (auto a = mm.get("free_floating")) s.free_floating = boolean(p, *a);
    s.model_file = resolveModel(p, file_at, file, base_dir, base_what);
  }
  if (auto a = m.get("dynamics")) s.dynamics = dynamics(p, *a);
  const std::optional<At> controller_at = m.get("controller");
  if (controller_at) controller(p, *controller_at, s.controller);
  // the run does the work it claims: at least one step, and not more than kMaxSteps
  if (auto n = runSteps(s.duration_s, s.controller.dt_s, "duration", "controller.dt"); !n) {
    p.fail(duration_at ? *duration_at : (controller_at ? *controller_at : m.self()),
           n.error().message);
  }
  controlPoints(p, m.require("control_points"), s.controller, s.targets);
  if (auto a = m.get("wrench_ports")) wrenchPorts(p, *a, s.controller);
  if (auto a = m.get("internal")) internal(p, *a, s.controller);
  if (auto a = m.get("infeasibility")) s.infeasibility = infeasibility(p, *a);
  if (auto a = m.get("initial")) s.initial_q = jointValues(p, *a);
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

bool isSafeName(std::string_view name) noexcept {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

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
