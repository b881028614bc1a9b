#include "hc/app/scene_schema.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "hc/guides/guides.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/sim/integrator.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::app::scene {

namespace fs = std::filesystem;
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
using yaml::MapView;
using yaml::nonEmptyText;
using yaml::num;
using yaml::number;
using yaml::numberIn;
using yaml::numbers;
using yaml::printable;
using yaml::Range;
using yaml::Reader;

bool isSafeName(std::string_view name) noexcept {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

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

double springRate(const control::ControlPointConfig& point) {
  const Eigen::GeneralizedSelfAdjointEigenSolver<sim::Mat6> ge(point.stiffness, point.damping,
                                                               Eigen::EigenvaluesOnly);
  return ge.info() == Eigen::Success ? ge.eigenvalues().maxCoeff()
                                     : std::numeric_limits<double>::infinity();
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
  if (auto a = m.get("revolute")) d.revolute_nm_s_per_rad = numberIn(p, *a, kDamping);
  if (auto a = m.get("prismatic")) d.prismatic_n_s_per_m = numberIn(p, *a, kDamping);
  if (auto a = m.get("spherical")) d.spherical_nm_s_per_rad = numberIn(p, *a, kDamping);
  if (auto a = m.get("free_linear")) d.free_linear_n_s_per_m = numberIn(p, *a, kDamping);
  if (auto a = m.get("free_angular")) d.free_angular_nm_s_per_rad = numberIn(p, *a, kDamping);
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

void controller(const Reader& p, const At& at, control::ControllerConfig& c,
                const ControllerKeys& keys) {
  const MapView m(p, at,
                  {"integrator", "dt", "joint_limits", "limit_margin", "max_target_jump_m",
                   "max_target_jump_rad", "lcp"});
  auto refuse = [&](const char* key) {
    if (auto a = m.get(key)) {
      At where = *a;
      p.fail(where, std::string("not a key of this file: ") + keys.refused_why);
    }
  };
  if (!keys.dt) refuse("dt");
  if (!keys.max_target_jumps) {
    refuse("max_target_jump_m");
    refuse("max_target_jump_rad");
  }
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
    if (auto b = l.get("max_iterations")) {
      c.lcp.max_iterations = static_cast<int>(integerIn(p, *b, 1, kMaxLcpCap));
    }
    if (auto b = l.get("tolerance")) c.lcp.tolerance = numberIn(p, *b, kNonNegative);
    if (auto b = l.get("sor")) c.lcp.sor = numberIn(p, *b, Range{0.0, true, 2.0, true});
    if (auto b = l.get("max_pivots")) {
      c.lcp.max_pivots = static_cast<int>(integerIn(p, *b, 0, kMaxLcpCap));
    }
  }
}

void controlPoints(const Reader& p, const At& at, control::ControllerConfig& c,
                   const std::vector<const char*>& extra_keys, const PointExtra& extra) {
  const std::vector<At> list = items(p, at);
  if (list.empty()) p.fail(at, "needs at least one control point");
  if (list.size() > kMaxControlPoints) {
    p.fail(at, "at most " + std::to_string(kMaxControlPoints) +
                   " control points (kMaxControlPoints), got " + std::to_string(list.size()));
  }
  std::vector<const char*> keys = {"name", "frame", "stiffness", "damping"};
  keys.insert(keys.end(), extra_keys.begin(), extra_keys.end());
  const std::size_t first = c.points.size();
  for (std::size_t i = 0; i < list.size(); ++i) {
    const MapView m(p, list[i], keys);
    control::ControlPointConfig cp;
    const At name_at = m.require("name");
    cp.name = safeName(p, name_at);
    for (std::size_t j = first; j < c.points.size(); ++j) {
      if (c.points[j].name == cp.name) {
        p.fail(name_at, "'" + cp.name + "' is already the name of control_points[" +
                            std::to_string(j - first) + "]");
      }
    }
    cp.frame = nonEmptyText(p, m.require("frame"));
    const At k_at = m.require("stiffness");
    cp.stiffness = gains(p, k_at, cp.name, true);
    cp.damping = gains(p, m.require("damping"), cp.name, false);
    if (extra) extra(m, cp, k_at);
    c.points.push_back(std::move(cp));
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

namespace {

// sizes of environment shapes [m]: positive, at most kMaxPositionM
constexpr Range kSize{0.0, true, kMaxPositionM, false};

contact::Shape environmentShape(const Reader& p, const At& at) {
  const MapView m(p, at, {"box", "sphere", "capsule", "cylinder", "hull"});
  std::optional<At> kind;
  std::string kind_name;
  for (const char* k : {"box", "sphere", "capsule", "cylinder", "hull"}) {
    if (auto a = m.get(k)) {
      if (kind) {
        p.fail(*a, "a shape is exactly one of box, sphere, capsule, cylinder, hull: '" + kind_name +
                       "' is already given");
      }
      kind = a;
      kind_name = k;
    }
  }
  if (!kind) p.fail(at, "give exactly one of box, sphere, capsule, cylinder, hull");
  if (kind_name == "box") {
    const MapView b(p, *kind, {"size"});
    const At size_at = b.require("size");
    const sim::Vec3 size = vec3(p, size_at, "[x, y, z] edge lengths in m");
    const std::vector<At> list = items(p, size_at);
    for (int k = 0; k < 3; ++k) (void)numberIn(p, list[static_cast<std::size_t>(k)], kSize);
    return contact::Shape::box(0.5 * size);
  }
  if (kind_name == "sphere") {
    const MapView b(p, *kind, {"radius"});
    return contact::Shape::sphere(numberIn(p, b.require("radius"), kSize));
  }
  if (kind_name == "capsule" || kind_name == "cylinder") {
    const MapView b(p, *kind, {"radius", "length"});
    const double radius = numberIn(p, b.require("radius"), kSize);
    const double length = numberIn(p, b.require("length"), kSize);
    return kind_name == "capsule" ? contact::Shape::capsule(radius, length)
                                  : contact::Shape::cylinder(radius, length);
  }
  const MapView b(p, *kind, {"points"});
  const At points_at = b.require("points");
  std::vector<sim::Vec3> pts;
  for (const At& item : items(p, points_at)) pts.push_back(position3(p, item));
  auto hull = contact::makeHull(pts);
  if (!hull) p.fail(points_at, hull.error().message);
  return *hull;
}

sim::Mat3 rotationFromRpy(const sim::Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), sim::Vec3::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), sim::Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), sim::Vec3::UnitX()))
      .toRotationMatrix();
}

std::uint32_t groupBits(const Reader& p, const At& at) {
  return static_cast<std::uint32_t>(integerIn(p, at, 0, 0xFFFFFFFFLL));
}

}  // namespace

void environment(const Reader& p, const At& at, control::ContactConfig& c) {
  const MapView m(p, at,
                  {"objects", "skin_margin", "self_collision", "exclude_touching_at_neutral",
                   "excluded_pairs", "max_rows", "bias_fraction"});
  c.enabled = true;
  if (auto a = m.get("skin_margin")) {
    c.collision.skin_margin_m = numberIn(p, *a, Range{0.0, false, 0.1, false});
  }
  if (auto a = m.get("self_collision")) c.collision.self_collision = boolean(p, *a);
  if (auto a = m.get("exclude_touching_at_neutral")) {
    c.collision.exclude_touching_at_neutral = boolean(p, *a);
  }
  if (auto a = m.get("max_rows")) {
    c.max_rows = static_cast<int>(integerIn(p, *a, 1, static_cast<std::int64_t>(kMaxContacts)));
  }
  if (auto a = m.get("bias_fraction")) {
    c.bias_fraction = numberIn(p, *a, Range{0.0, true, 1.0, false});
  }
  if (auto a = m.get("excluded_pairs")) {
    for (const At& item : items(p, *a)) {
      const std::vector<At> two = items(p, item);
      if (two.size() != 2) {
        p.fail(item, "a pair is [object, object], got " + std::to_string(two.size()) + " names");
      }
      c.collision.excluded_pairs.emplace_back(nonEmptyText(p, two[0]), nonEmptyText(p, two[1]));
    }
  }
  if (auto a = m.get("objects")) {
    const std::vector<At> list = items(p, *a);
    if (list.size() > contact::kMaxEnvironmentObjects) {
      p.fail(*a, "at most " + std::to_string(contact::kMaxEnvironmentObjects) +
                     " objects (contact::kMaxEnvironmentObjects), got " +
                     std::to_string(list.size()));
    }
    for (const At& item : list) {
      const MapView om(
          p, item, {"name", "shape", "position", "rpy", "margin", "kinematic", "group", "mask"});
      contact::EnvironmentObject o;
      const At name_at = om.require("name");
      o.name = safeName(p, name_at);
      for (const contact::EnvironmentObject& prev : c.environment) {
        if (prev.name == o.name) p.fail(name_at, "object name '" + o.name + "' is used twice");
      }
      o.shape = environmentShape(p, om.require("shape"));
      o.pose.p = position3(p, om.require("position"));
      if (auto r = om.get("rpy"))
        o.pose.R = rotationFromRpy(vec3(p, *r, "[roll, pitch, yaw] in rad"));
      if (auto r = om.get("margin")) o.margin_m = numberIn(p, *r, Range{0.0, false, 0.1, false});
      if (auto r = om.get("kinematic")) o.kinematic = boolean(p, *r);
      if (auto r = om.get("group")) o.group = groupBits(p, *r);
      if (auto r = om.get("mask")) o.mask = groupBits(p, *r);
      c.environment.push_back(std::move(o));
    }
  }
}

namespace {

// A direction is normalised by GuideModel::create: shorter than this it is noise,
// not a direction; each component within ±kMaxDirection (its square stays finite).
constexpr double kMinDirectionLength = 1e-9;
constexpr double kMaxDirection = 1e3;
// Consecutive path points closer than this [m] give the segment no tangent.
constexpr double kMinPathSegmentM = 1e-9;
// The guide's springs and dampers: positive, within what the solve resolves
// (kMaxGain, as the control points' gains) [N/m, N·m/rad, N·s/m, N·m·s/rad].
constexpr Range kGuideGain{0.0, true, kMaxGain, false};

// The keys that depend on the type; every type takes a subset (typeKeys).
constexpr const char* kGeometryKeys[] = {
    "origin", "direction",  "tool_axis", "target_point",
    "aim_at", "aim_offset", "path",      "cone_half_angle_deg"};

/// The geometry keys a type takes (the others are refused, naming these).
std::vector<const char*> typeKeys(guides::GuideType t) {
  switch (t) {
    case guides::GuideType::kAxis:
    case guides::GuideType::kPlane:
      return {"origin", "direction", "tool_axis"};
    case guides::GuideType::kPointAt:
      return {"tool_axis", "target_point", "aim_at", "aim_offset"};
    case guides::GuideType::kPath:
      return {"path"};  // the orientation is the one it engaged with: no tool axis
    case guides::GuideType::kCone:
      return {"direction", "tool_axis", "cone_half_angle_deg"};
  }
  return {};
}

/// 3 numbers, each within ±kMaxDirection, of length > kMinDirectionLength.
sim::Vec3 direction3(const Reader& p, const At& at) {
  const sim::Vec3 v = vec3(p, at, "[x, y, z]");
  const std::vector<At> list = items(p, at);
  for (int k = 0; k < 3; ++k) {
    const At& e = list[static_cast<std::size_t>(k)];
    if (!(std::abs(v[k]) <= kMaxDirection)) {
      p.fail(e, "must be in [-" + num(kMaxDirection) + ", " + num(kMaxDirection) + "], got " +
                    e.node.Scalar());
    }
  }
  if (!(v.norm() > kMinDirectionLength)) {
    p.fail(at, "must be a non-zero vector (length > " + num(kMinDirectionLength) + "), got [" +
                   num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]");
  }
  return v;
}

/// `name` must be one of the scene's control points.
std::string controlPointName(const Reader& p, const At& at,
                             const std::vector<std::string>& point_names) {
  const std::string n = nonEmptyText(p, at);
  if (std::find(point_names.begin(), point_names.end(), n) == point_names.end()) {
    p.fail(at, "'" + printable(n) + "' is not a control point of this scene (control points: " +
                   joinNames(point_names) + ")");
  }
  return n;
}

/// {linear, angular}, each optional (the field keeps its default), each in kGuideGain.
void linearAngular(const Reader& p, const At& at, double& linear, double& angular) {
  const MapView g(p, at, {"linear", "angular"});
  if (auto a = g.get("linear")) linear = numberIn(p, *a, kGuideGain);
  if (auto a = g.get("angular")) angular = numberIn(p, *a, kGuideGain);
}

/// One guide; `before`: the guides read so far (names unique, one guide per point).
guides::GuideConfig guide(const Reader& p, const At& at,
                          const std::vector<std::string>& point_names,
                          const std::vector<guides::GuideConfig>& before) {
  const MapView m(p, at,
                  {"name", "type", "point", "origin", "direction", "tool_axis", "target_point",
                   "aim_at", "aim_offset", "path", "cone_half_angle_deg", "stiffness", "damping",
                   "mechanism_damping", "engage_at_s", "release_at_s", "ramp_s", "tank"});
  guides::GuideConfig g;
  const At name_at = m.require("name");
  g.name = safeName(p, name_at);
  for (std::size_t j = 0; j < before.size(); ++j) {
    if (before[j].name == g.name) {
      p.fail(name_at, "'" + g.name + "' is already the name of guides[" + std::to_string(j) + "]");
    }
  }
  using guides::GuideType;
  using guides::guideTypeName;
  g.type = choice<GuideType>(p, m.require("type"),
                             {{guideTypeName(GuideType::kAxis), GuideType::kAxis},
                              {guideTypeName(GuideType::kPlane), GuideType::kPlane},
                              {guideTypeName(GuideType::kPointAt), GuideType::kPointAt},
                              {guideTypeName(GuideType::kPath), GuideType::kPath},
                              {guideTypeName(GuideType::kCone), GuideType::kCone}});
  const At point_at = m.require("point");
  g.point = controlPointName(p, point_at, point_names);
  for (std::size_t j = 0; j < before.size(); ++j) {
    if (before[j].point == g.point) {
      p.fail(point_at, "'" + g.point + "' is already guided by guides[" + std::to_string(j) +
                           "] ('" + before[j].name + "'): one guide per control point");
    }
  }

  // a key of another type is a mistake (a plane's `path`), never silently ignored
  const std::vector<const char*> own = typeKeys(g.type);
  std::string own_list;
  for (const char* k : own) own_list += (own_list.empty() ? "" : ", ") + std::string(k);
  for (const char* k : kGeometryKeys) {
    const bool allowed = std::find_if(own.begin(), own.end(), [&](const char* o) {
                           return std::string_view(o) == k;
                         }) != own.end();
    if (auto a = m.get(k); a && !allowed) {
      p.fail(*a, std::string("not a key of ") + (g.type == GuideType::kAxis ? "an " : "a ") +
                     guideTypeName(g.type) + " guide (its keys: " + own_list + ")");
    }
  }

  if (auto a = m.get("tool_axis")) g.tool_axis = direction3(p, *a);
  switch (g.type) {
    case GuideType::kAxis:
    case GuideType::kPlane:
      g.origin = position3(p, m.require("origin"));
      g.direction = direction3(p, m.require("direction"));
      break;
    case GuideType::kPointAt: {
      const std::optional<At> target = m.get("target_point");
      const std::optional<At> aim = m.get("aim_at");
      if (target && aim) p.fail(*aim, "give either target_point or aim_at, not both");
      if (!target && !aim) {
        p.fail(m.self(),
               "a point_at guide needs exactly one of target_point (a fixed point) or "
               "aim_at (a control point's target)");
      }
      if (target) {
        g.target_point = position3(p, *target);
        if (auto a = m.get("aim_offset")) {
          p.fail(*a,
                 "only with aim_at (it moves the aimed-at target); with target_point, move "
                 "the point itself");
        }
      } else {
        g.aim_at = controlPointName(p, *aim, point_names);
        if (auto a = m.get("aim_offset")) g.aim_offset = position3(p, *a);
      }
      break;
    }
    case GuideType::kPath: {
      const At path_at = m.require("path");
      const std::vector<At> list = items(p, path_at);
      if (list.size() < 2) {
        p.fail(path_at, "a path needs at least 2 points, got " + std::to_string(list.size()));
      }
      if (list.size() > guides::kMaxPathPoints) {
        p.fail(path_at, "at most " + std::to_string(guides::kMaxPathPoints) +
                            " points (guides::kMaxPathPoints), got " + std::to_string(list.size()));
      }
      for (std::size_t k = 0; k < list.size(); ++k) {
        const sim::Vec3 q = position3(p, list[k]);
        if (k > 0 && !((q - g.path.back()).norm() > kMinPathSegmentM)) {
          p.fail(list[k], "the same point as path[" + std::to_string(k - 1) +
                              "]: consecutive points must be distinct");
        }
        g.path.push_back(q);
      }
      break;
    }
    case GuideType::kCone: {
      g.direction = direction3(p, m.require("direction"));
      // degrees in the file (a person writes 15, not 0.2618), radians in the config
      const double deg =
          numberIn(p, m.require("cone_half_angle_deg"), Range{0.0, true, 90.0, false});
      g.cone_half_angle_rad = deg * std::numbers::pi / 180.0;
      break;
    }
  }

  if (auto a = m.get("stiffness")) {
    linearAngular(p, *a, g.stiffness_n_per_m, g.stiffness_nm_per_rad);
  }
  if (auto a = m.get("damping")) linearAngular(p, *a, g.damping_n_s_per_m, g.damping_nm_s_per_rad);
  if (auto a = m.get("mechanism_damping")) {
    linearAngular(p, *a, g.mechanism_damping_n_s_per_m, g.mechanism_damping_nm_s_per_rad);
  }

  if (auto a = m.get("engage_at_s")) g.engage_at_s = numberIn(p, *a, kNonNegative);
  if (auto a = m.get("release_at_s")) {
    // finite when written (a number is): left out, the guide is never released
    g.release_at_s = numberIn(p, *a, kNonNegative);
    if (!(g.release_at_s > g.engage_at_s)) {
      p.fail(*a, "must be > engage_at_s (" + num(g.engage_at_s) + " s), got " + a->node.Scalar());
    }
  }
  if (auto a = m.get("ramp_s")) g.ramp_s = numberIn(p, *a, kNonNegative);
  if (auto a = m.get("tank")) {
    const MapView t(p, *a, {"initial_j", "max_j"});
    const std::optional<At> ini = t.get("initial_j");
    const std::optional<At> hi = t.get("max_j");
    if (ini) g.tank_initial_j = numberIn(p, *ini, kNonNegative);
    if (hi) g.tank_max_j = numberIn(p, *hi, kPositive);
    // blame a field that was written
    if (!(g.tank_initial_j <= g.tank_max_j)) {
      p.fail(hi ? *hi : *ini,
             "initial_j <= max_j is required, got initial_j = " + num(g.tank_initial_j) +
                 " J, max_j = " + num(g.tank_max_j) + " J");
    }
  }
  return g;
}

}  // namespace

std::vector<guides::GuideConfig> guides(const Reader& p, const At& at,
                                        const std::vector<std::string>& point_names) {
  const std::vector<At> list = items(p, at);
  if (list.size() > guides::kMaxGuides) {
    p.fail(at, "at most " + std::to_string(guides::kMaxGuides) +
                   " guides (guides::kMaxGuides), got " + std::to_string(list.size()));
  }
  std::vector<guides::GuideConfig> out;
  for (const At& item : list) out.push_back(guide(p, item, point_names, out));
  return out;
}

ModelSpec model(const Reader& p, const At& at, const fs::path& base_dir, const char* base_what) {
  const MapView m(p, at, {"file", "scale", "free_floating"});
  ModelSpec s;
  const At file_at = m.require("file");
  const std::string file = nonEmptyText(p, file_at);
  if (auto a = m.get("scale")) {
    s.scale = numberIn(p, *a, Range{sim::kUrdfMinScale, false, sim::kUrdfMaxScale, false});
  }
  if (auto a = m.get("free_floating")) s.free_floating = boolean(p, *a);
  // absolute as is; else relative to base_dir if it exists there; else a shipped model
  std::error_code ec;
  const fs::path f(file);
  if (f.is_absolute()) {
    if (fs::is_regular_file(f, ec)) {
      s.file = file;
      return s;
    }
    p.fail(file_at, "'" + printable(file) + "' does not exist (or is not a file)");
  }
  const fs::path local = base_dir.empty() ? f : base_dir / f;
  if (fs::is_regular_file(local, ec)) {
    s.file = local.lexically_normal().string();
    return s;
  }
  Expected<std::string> shipped = sim::modelPath(file);
  if (!shipped) {
    p.fail(file_at, "'" + printable(file) + "' not found: not in " + base_what + " (" +
                        printable(local.string()) + "), and not a shipped model (" +
                        shipped.error().message + ")");
  }
  s.file = *shipped;
  return s;
}

}  // namespace hc::app::scene
