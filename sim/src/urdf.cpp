#include "hc/sim/urdf.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <tinyxml2.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace hc::sim {
namespace {

using tinyxml2::XMLAttribute;
using tinyxml2::XMLElement;

constexpr double kIdentityTol = 1e-9;    ///< hc_spherical: "zero" xyz / rpy
constexpr double kOrthogonalTol = 1e-6;  ///< hc_spherical: |a_i · a_j| of unit axes
constexpr double kMinAxisNorm = 1e-9;

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string quoted(std::string_view s) {
  // (appends rather than operator+: g++ 12 -O3 warns falsely on "\"" + str, PR 105651)
  std::string out;
  out.reserve(s.size() + 2);
  out.push_back('"');
  out.append(s);
  out.push_back('"');
  return out;
}

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/// Splits on XML whitespace.
std::vector<std::string_view> tokens(std::string_view text) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && isSpace(text[i])) ++i;
    std::size_t j = i;
    while (j < text.size() && !isSpace(text[j])) ++j;
    if (j > i) out.push_back(text.substr(i, j - i));
    i = j;
  }
  return out;
}

/// Strictly parses exactly `n` finite numbers separated by whitespace. On failure
/// `why` says what is wrong.
bool parseNumbers(std::string_view text, double* out, int n, std::string& why) {
  const std::vector<std::string_view> toks = tokens(text);
  if (static_cast<int>(toks.size()) != n) {
    why = "expects " + std::to_string(n) + (n == 1 ? " number" : " numbers") + ", got " +
          std::to_string(toks.size());
    return false;
  }
  for (int k = 0; k < n; ++k) {
    const std::string_view tok = toks[static_cast<std::size_t>(k)];
    std::string_view digits = tok;
    if (digits.size() > 1 && digits[0] == '+' && digits[1] != '-' && digits[1] != '+') {
      digits.remove_prefix(1);
    }
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
    if (ec == std::errc::result_out_of_range) {
      why = quoted(tok) + " is out of the range of a double";
      return false;
    }
    if (ec != std::errc() || ptr != digits.data() + digits.size()) {
      why = quoted(tok) + " is not a number";
      return false;
    }
    if (!std::isfinite(v)) {
      why = quoted(tok) + " is not a finite number";
      return false;
    }
    out[k] = v;
  }
  return true;
}

Mat3 rpyToMatrix(const double* rpy) {
  return (Eigen::AngleAxisd(rpy[2], Vec3::UnitZ()) * Eigen::AngleAxisd(rpy[1], Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Vec3::UnitX()))
      .toRotationMatrix();
}

/// tinyxml2's error, said for a person: what is wrong, then tinyxml2's own detail.
std::string xmlError(const tinyxml2::XMLDocument& doc) {
  std::string what;
  switch (doc.ErrorID()) {
    case tinyxml2::XML_ERROR_EMPTY_DOCUMENT:
      what = "the document is empty";
      break;
    case tinyxml2::XML_ERROR_MISMATCHED_ELEMENT:
      what = "an element is not closed, or closed in the wrong order";
      break;
    case tinyxml2::XML_ERROR_PARSING_ATTRIBUTE:
      what = "an attribute is malformed (name=\"value\", with quotes)";
      break;
    case tinyxml2::XML_ERROR_PARSING_ELEMENT:
      what = "an element is malformed";
      break;
    default:
      what = doc.ErrorName();
      break;
  }
  // ErrorStr(): "Error=NAME ErrorID=N (0xN) Line number=L: detail"
  const std::string_view full = doc.ErrorStr() ? doc.ErrorStr() : "";
  const std::size_t at = full.find("Line number=");
  const std::size_t colon = at == std::string_view::npos ? at : full.find(": ", at);
  if (colon != std::string_view::npos) what += " (" + std::string(full.substr(colon + 2)) + ")";
  return what;
}

int lineOf(const XMLElement* e, const char* attr) {
  const XMLAttribute* a = e->FindAttribute(attr);
  return a ? a->GetLineNum() : e->GetLineNum();
}

struct CollisionInfo {
  std::string name;
  int line = 0;
  ShapeType type = ShapeType::kSphere;
  Se3 placement;
  double radius = 0.0;
  double length = 0.0;
  Vec3 box = Vec3::Zero();
};

struct LinkInfo {
  std::string name;
  int line = 0;
  Inertial inertial;
  std::vector<CollisionInfo> collisions;
  int parent_joint = -1;                  ///< index in joints_, -1: none
  std::vector<std::size_t> child_joints;  ///< file order
};

struct JointInfo {
  std::string name;
  std::string context;  ///< "<joint name=\"x\">" (or the hc_spherical that replaced it)
  int line = 0;
  JointType type = JointType::kFixed;
  std::string parent_name;
  std::string child_name;
  int parent_line = 0;
  int child_line = 0;
  std::size_t parent = 0;  ///< link index
  std::size_t child = 0;   ///< link index
  Se3 origin;
  std::array<double, 6> origin_raw{};  ///< xyz rpy as written
  Vec3 axis{1.0, 0.0, 0.0};            ///< unit for revolute / prismatic
  JointLimits limits;
  int spherical = -1;  ///< the hc_spherical that uses it
};

struct SphericalInfo {
  std::string name;
  int line = 0;
  std::vector<std::string> joint_names;
  double max_angle = 0.0;
};

class Loader {
 public:
  Loader(const std::string& source, const UrdfOptions& options)
      : source_(source), free_root_(options.free_floating_root), s_(options.scale) {}

  Expected<Model> load(const std::string& xml);

 private:
  /// Records the first error; returns false so that callers can `return setError(...)`.
  bool setError(int line, const std::string& context, const std::string& what,
                StatusCode code = StatusCode::kInvalidArgument) {
    if (!error_) {
      error_ = Error(code, source_ + ":" + std::to_string(line) + ": " + context + ": " + what);
    }
    return false;
  }
  Unexpected<Error> takeError() { return fail(std::move(*error_)); }

  bool readNumbers(const XMLElement* e, const char* attr, double* out, int n, bool required,
                   const std::string& context, bool* present = nullptr);
  /// readNumbers, then |each| <= max_abs [unit].
  bool readBounded(const XMLElement* e, const char* attr, double* out, int n, bool required,
                   double max_abs, const char* unit, const std::string& context,
                   bool* present = nullptr);
  bool readPositive(const XMLElement* e, const char* attr, double& out, bool allow_zero,
                    const std::string& context);
  bool readOrigin(const XMLElement* parent, const std::string& context, Se3& out,
                  std::array<double, 6>* raw = nullptr);
  bool parseLink(const XMLElement* e);
  bool parseInertial(const XMLElement* e, const std::string& context, Inertial& out);
  bool parseCollision(const XMLElement* e, const std::string& context, std::size_t index,
                      const std::string& link_name, CollisionInfo& out);
  bool parseJoint(const XMLElement* e);
  bool parseSpherical(const XMLElement* e);
  bool connect(const XMLElement* robot, const std::string& robot_context);
  bool reportCycle(std::size_t start, bool no_root);
  bool builderError(int line, const std::string& context, const std::string& name, const Error& e);
  bool mergeSpherical(std::size_t k);
  bool addShapes(ModelBuilder& b, const LinkInfo& link, std::size_t body);

  std::string source_;
  bool free_root_;
  double s_;
  std::optional<Error> error_;
  std::vector<LinkInfo> links_;
  std::vector<JointInfo> joints_;
  std::vector<SphericalInfo> sphericals_;
  std::map<std::string, std::size_t, std::less<>> link_index_;
  std::map<std::string, std::size_t, std::less<>> joint_index_;
  std::size_t root_ = 0;
};

bool Loader::readNumbers(const XMLElement* e, const char* attr, double* out, int n, bool required,
                         const std::string& context, bool* present) {
  const char* text = e->Attribute(attr);
  if (present) *present = text != nullptr;
  if (!text) {
    if (!required) return true;
    return setError(e->GetLineNum(), context,
                    "<" + std::string(e->Name()) + ">: attribute " + attr + " is missing");
  }
  std::string why;
  if (!parseNumbers(text, out, n, why)) {
    return setError(lineOf(e, attr), context,
                    "<" + std::string(e->Name()) + "> " + attr + "=" + quoted(text) + ": " + why);
  }
  return true;
}

bool Loader::readBounded(const XMLElement* e, const char* attr, double* out, int n, bool required,
                         double max_abs, const char* unit, const std::string& context,
                         bool* present) {
  bool here = false;
  if (!readNumbers(e, attr, out, n, required, context, &here)) return false;
  if (present) *present = here;
  if (!here) return true;
  for (int k = 0; k < n; ++k) {
    if (!(std::abs(out[k]) <= max_abs)) {
      return setError(lineOf(e, attr), context,
                      "<" + std::string(e->Name()) + "> " + attr + "=" +
                          quoted(e->Attribute(attr)) + ": " + num(out[k]) + " is beyond ±" +
                          num(max_abs) + " " + unit + ", the most a URDF value may be here");
    }
  }
  return true;
}

bool Loader::readPositive(const XMLElement* e, const char* attr, double& out, bool allow_zero,
                          const std::string& context) {
  if (!readBounded(e, attr, &out, 1, true, kUrdfMaxLengthM, "m", context)) return false;
  if (out > 0.0 || (allow_zero && out == 0.0)) return true;
  return setError(lineOf(e, attr), context,
                  "<" + std::string(e->Name()) + "> " + attr + "=" + quoted(e->Attribute(attr)) +
                      ": must be " + (allow_zero ? ">= 0" : "> 0") + " [m]");
}

bool Loader::readOrigin(const XMLElement* parent, const std::string& context, Se3& out,
                        std::array<double, 6>* raw) {
  out = Se3::identity();
  if (raw) raw->fill(0.0);
  const XMLElement* o = parent->FirstChildElement("origin");
  if (!o) return true;
  double v[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  if (!readBounded(o, "xyz", v, 3, false, kUrdfMaxLengthM, "m", context)) return false;
  if (!readBounded(o, "rpy", v + 3, 3, false, kUrdfMaxAngleRad, "rad", context)) return false;
  out.p = s_ * Vec3(v[0], v[1], v[2]);
  out.R = rpyToMatrix(v + 3);
  if (raw) std::copy(v, v + 6, raw->begin());
  return true;
}

bool Loader::parseInertial(const XMLElement* e, const std::string& context, Inertial& out) {
  Se3 origin;
  if (!readOrigin(e, context, origin)) return false;
  const XMLElement* mass = e->FirstChildElement("mass");
  if (!mass) return setError(e->GetLineNum(), context, "<inertial> has no <mass value=\"...\">");
  double m = 0.0;
  if (!readBounded(mass, "value", &m, 1, true, kUrdfMaxMassKg, "kg", context)) return false;
  if (m < 0.0) {
    return setError(
        lineOf(mass, "value"), context,
        "<mass value=" + quoted(mass->Attribute("value")) + ">: mass must be >= 0 [kg]");
  }
  const XMLElement* in = e->FirstChildElement("inertia");
  if (!in) {
    return setError(e->GetLineNum(), context,
                    "<inertial> has no <inertia ixx ixy ixz iyy iyz izz> (write zeros for a "
                    "point mass)");
  }
  static constexpr std::array<const char*, 6> kNames = {"ixx", "ixy", "ixz", "iyy", "iyz", "izz"};
  std::array<double, 6> c{};
  for (std::size_t k = 0; k < kNames.size(); ++k) {
    if (!readBounded(in, kNames[k], &c[k], 1, true, kUrdfMaxInertia, "kg·m²", context)) {
      return false;
    }
  }
  Mat3 I;
  I << c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5];
  const double scale = 1.0 + I.cwiseAbs().maxCoeff();
  const Vec3 ev = Eigen::SelfAdjointEigenSolver<Mat3>(I, Eigen::EigenvaluesOnly).eigenvalues();
  if (ev.minCoeff() < -1e-9 * scale) {
    return setError(in->GetLineNum(), context,
                    "<inertia>: the tensor is not positive semi-definite (eigenvalues " +
                        num(ev[0]) + ", " + num(ev[1]) + ", " + num(ev[2]) +
                        " kg·m²); check the signs of ixy, ixz, iyz and the diagonal");
  }
  out.mass_kg = m * s_ * s_ * s_;
  out.com_m = origin.p;
  out.inertia_kg_m2 = std::pow(s_, 5) * (origin.R * I * origin.R.transpose());
  // Exactly symmetric (the rotation may leave rounding differences).
  out.inertia_kg_m2 = 0.5 * (out.inertia_kg_m2 + out.inertia_kg_m2.transpose()).eval();
  return true;
}

bool Loader::parseCollision(const XMLElement* e, const std::string& context, std::size_t index,
                            const std::string& link_name, CollisionInfo& out) {
  out.line = e->GetLineNum();
  const char* name = e->Attribute("name");
  out.name = name && *name ? std::string(name) : link_name + "_" + std::to_string(index);
  if (!readOrigin(e, context, out.placement)) return false;
  const XMLElement* geometry = e->FirstChildElement("geometry");
  if (!geometry) return setError(e->GetLineNum(), context, "<collision> has no <geometry>");
  const XMLElement* g = geometry->FirstChildElement();
  if (!g) {
    return setError(geometry->GetLineNum(), context,
                    "<geometry> is empty; give a <box>, <cylinder>, <sphere> or <capsule>");
  }
  const std::string_view kind = g->Name();
  if (kind == "box") {
    out.type = ShapeType::kBox;
    double size[3];
    if (!readBounded(g, "size", size, 3, true, kUrdfMaxLengthM, "m", context)) return false;
    if (std::min({size[0], size[1], size[2]}) <= 0.0) {
      return setError(lineOf(g, "size"), context,
                      "<box size=" + quoted(g->Attribute("size")) + ">: sizes must be > 0 [m]");
    }
    out.box = s_ * Vec3(size[0], size[1], size[2]);
  } else if (kind == "cylinder" || kind == "capsule" || kind == "drake:capsule") {
    out.type = kind == "cylinder" ? ShapeType::kCylinder : ShapeType::kCapsule;
    if (!readPositive(g, "radius", out.radius, false, context)) return false;
    if (!readPositive(g, "length", out.length, kind != "cylinder", context)) return false;
    out.radius *= s_;
    out.length *= s_;
  } else if (kind == "sphere") {
    out.type = ShapeType::kSphere;
    if (!readPositive(g, "radius", out.radius, false, context)) return false;
    out.radius *= s_;
  } else if (kind == "mesh") {
    return setError(g->GetLineNum(), context,
                    "<mesh> collision geometry is not supported; approximate it with <box>, "
                    "<cylinder>, <sphere> or <capsule> elements");
  } else {
    return setError(g->GetLineNum(), context,
                    "unknown geometry <" + std::string(kind) +
                        ">; expected <box>, <cylinder>, <sphere> or <capsule>");
  }
  return true;
}

bool Loader::parseLink(const XMLElement* e) {
  const char* name = e->Attribute("name");
  if (!name || !*name) return setError(e->GetLineNum(), "<link>", "attribute name is missing");
  const std::string context = "<link name=" + quoted(name) + ">";
  if (const auto it = link_index_.find(name); it != link_index_.end()) {
    return setError(e->GetLineNum(), context,
                    "a link of this name already exists (line " +
                        std::to_string(links_[it->second].line) + "); link names must be unique");
  }
  LinkInfo link;
  link.name = name;
  link.line = e->GetLineNum();
  if (const XMLElement* inertial = e->FirstChildElement("inertial")) {
    if (!parseInertial(inertial, context, link.inertial)) return false;
  }
  for (const XMLElement* c = e->FirstChildElement("collision"); c;
       c = c->NextSiblingElement("collision")) {
    CollisionInfo info;
    if (!parseCollision(c, context, link.collisions.size(), link.name, info)) return false;
    link.collisions.push_back(std::move(info));
  }
  link_index_.emplace(link.name, links_.size());
  links_.push_back(std::move(link));
  return true;
}

bool Loader::parseJoint(const XMLElement* e) {
  const char* name = e->Attribute("name");
  if (!name || !*name) return setError(e->GetLineNum(), "<joint>", "attribute name is missing");
  JointInfo j;
  j.name = name;
  j.context = "<joint name=" + quoted(name) + ">";
  j.line = e->GetLineNum();
  const std::string& context = j.context;
  if (const auto it = joint_index_.find(j.name); it != joint_index_.end()) {
    return setError(j.line, context,
                    "a joint of this name already exists (line " +
                        std::to_string(joints_[it->second].line) + "); joint names must be unique");
  }

  const char* type = e->Attribute("type");
  if (!type) {
    return setError(j.line, context,
                    "attribute type is missing (revolute, continuous, prismatic, fixed or "
                    "floating)");
  }
  const std::string_view t = type;
  bool continuous = false;
  if (t == "revolute") {
    j.type = JointType::kRevolute;
  } else if (t == "continuous") {
    j.type = JointType::kRevolute;
    continuous = true;
  } else if (t == "prismatic") {
    j.type = JointType::kPrismatic;
  } else if (t == "fixed") {
    j.type = JointType::kFixed;
  } else if (t == "floating") {
    j.type = JointType::kFree;
  } else if (t == "planar") {
    return setError(lineOf(e, "type"), context,
                    "type \"planar\" is not supported; build it from two prismatic joints and a "
                    "revolute joint with massless links between them");
  } else {
    return setError(lineOf(e, "type"), context,
                    "unknown joint type " + quoted(t) +
                        "; expected revolute, continuous, prismatic, fixed or floating");
  }

  for (const char* which : {"parent", "child"}) {
    const XMLElement* p = e->FirstChildElement(which);
    const char* link = p ? p->Attribute("link") : nullptr;
    if (!link || !*link) {
      return setError(p ? p->GetLineNum() : j.line, context,
                      "<" + std::string(which) + " link=\"...\"> is missing");
    }
    (which[0] == 'p' ? j.parent_name : j.child_name) = link;
    (which[0] == 'p' ? j.parent_line : j.child_line) = p->GetLineNum();
  }

  if (!readOrigin(e, context, j.origin, &j.origin_raw)) return false;

  if (const XMLElement* axis = e->FirstChildElement("axis")) {
    double a[3] = {1.0, 0.0, 0.0};
    if (!readNumbers(axis, "xyz", a, 3, false, context)) return false;
    j.axis = Vec3(a[0], a[1], a[2]);
    // stableNorm: "1e200 0 0" is a direction too (its squared norm is not finite)
    if ((j.type == JointType::kRevolute || j.type == JointType::kPrismatic) &&
        !(j.axis.stableNorm() >= kMinAxisNorm)) {
      return setError(axis->GetLineNum(), context,
                      "<axis xyz=" + quoted(axis->Attribute("xyz")) +
                          ">: the axis has zero length; give a direction such as \"0 0 1\"");
    }
  }
  if (j.type == JointType::kRevolute || j.type == JointType::kPrismatic) j.axis.stableNormalize();

  const XMLElement* limit = e->FirstChildElement("limit");
  double lower = 0.0;
  double upper = 0.0;
  bool has_lower = false;
  bool has_upper = false;
  if (limit) {
    const char* unit = j.type == JointType::kPrismatic ? "m" : "rad";
    if (!readBounded(limit, "lower", &lower, 1, false, kUrdfMaxLimit, unit, context, &has_lower) ||
        !readBounded(limit, "upper", &upper, 1, false, kUrdfMaxLimit, unit, context, &has_upper) ||
        !readBounded(limit, "velocity", &j.limits.velocity, 1, false, kUrdfMaxLimit,
                     j.type == JointType::kPrismatic ? "m/s" : "rad/s", context) ||
        !readBounded(limit, "effort", &j.limits.effort, 1, false, kUrdfMaxLimit,
                     j.type == JointType::kPrismatic ? "N" : "N·m", context)) {
      return false;
    }
    for (const char* attr : {"velocity", "effort"}) {
      const double v = attr[0] == 'v' ? j.limits.velocity : j.limits.effort;
      if (v < 0.0) {
        return setError(lineOf(limit, attr), context,
                        std::string("<limit> ") + attr + "=" + quoted(limit->Attribute(attr)) +
                            ": must be >= 0 (0 = unlimited)");
      }
    }
  }
  const bool needs_position =
      !continuous && (j.type == JointType::kRevolute || j.type == JointType::kPrismatic);
  if (needs_position) {
    if (!limit || !has_lower || !has_upper) {
      return setError(limit ? limit->GetLineNum() : j.line, context,
                      std::string(type) + " joint needs <limit lower=\"...\" upper=\"...\">" +
                          (j.type == JointType::kRevolute
                               ? " (a revolute joint without position limits is type "
                                 "\"continuous\")"
                               : ""));
    }
    if (lower > upper) {
      return setError(limit->GetLineNum(), context,
                      "<limit lower=" + quoted(limit->Attribute("lower")) + " upper=" +
                          quoted(limit->Attribute("upper")) + ">: lower is greater than upper");
    }
    j.limits.has_position = true;
    j.limits.lower = lower;
    j.limits.upper = upper;
  }
  // Scaling (time unscaled): prismatic lengths and speeds x s, forces x s³;
  // revolute torques x s⁴; angles and angular speeds unchanged.
  if (j.type == JointType::kPrismatic) {
    j.limits.lower *= s_;
    j.limits.upper *= s_;
    j.limits.velocity *= s_;
    j.limits.effort *= s_ * s_ * s_;
  } else if (j.type == JointType::kRevolute) {
    j.limits.effort *= s_ * s_ * s_ * s_;
  } else {
    j.limits = JointLimits{};  // fixed / floating: <limit> does not apply
  }

  joint_index_.emplace(j.name, joints_.size());
  joints_.push_back(std::move(j));
  return true;
}

bool Loader::parseSpherical(const XMLElement* e) {
  const char* name = e->Attribute("name");
  if (!name || !*name) {
    return setError(e->GetLineNum(), "<hc_spherical>", "attribute name is missing");
  }
  SphericalInfo sph;
  sph.name = name;
  sph.line = e->GetLineNum();
  const std::string context = "<hc_spherical name=" + quoted(name) + ">";
  const char* joints = e->Attribute("joints");
  if (!joints) {
    return setError(sph.line, context,
                    "attribute joints is missing; name the three revolute joints, parent first");
  }
  for (const std::string_view tok : tokens(joints)) sph.joint_names.emplace_back(tok);
  if (sph.joint_names.size() != 3) {
    return setError(lineOf(e, "joints"), context,
                    "joints=" + quoted(joints) + " names " +
                        std::to_string(sph.joint_names.size()) +
                        " joints; it must name exactly three, parent first");
  }
  if (!readBounded(e, "max_angle", &sph.max_angle, 1, false, kUrdfMaxAngleRad, "rad", context)) {
    return false;
  }
  if (sph.max_angle < 0.0) {
    return setError(
        lineOf(e, "max_angle"), context,
        "max_angle=" + quoted(e->Attribute("max_angle")) + ": must be >= 0 [rad] (0 = unlimited)");
  }
  for (const SphericalInfo& other : sphericals_) {
    if (other.name == sph.name) {
      return setError(sph.line, context,
                      "an <hc_spherical> of this name already exists (line " +
                          std::to_string(other.line) + ")");
    }
  }
  sphericals_.push_back(std::move(sph));
  return true;
}

/// Reports the cycle reached by walking up the parents from link `start`.
bool Loader::reportCycle(std::size_t start, bool no_root) {
  std::vector<int> seen(links_.size(), -1);  // position in the walk
  std::vector<std::size_t> walk;
  std::size_t l = start;
  while (seen[l] < 0) {
    seen[l] = static_cast<int>(walk.size());
    walk.push_back(l);
    l = joints_[static_cast<std::size_t>(links_[l].parent_joint)].parent;
  }
  // walk[seen[l]] ... walk.back() is the cycle, from child to parent; the parent of
  // walk.back() is l. Reported from l down: l -> walk.back() -> ... -> l.
  std::string names = links_[l].name;
  for (auto it = walk.rbegin(); it != walk.rend() - seen[l]; ++it)
    names += " -> " + links_[*it].name;
  const JointInfo& j = joints_[static_cast<std::size_t>(links_[walk.back()].parent_joint)];
  return setError(j.line, j.context,
                  "the joints form a cycle (" + names + ")" +
                      (no_root ? " and no link is left as the root" : "") +
                      "; URDF describes a tree: remove one of the joints of the cycle");
}

bool Loader::connect(const XMLElement* robot, const std::string& robot_context) {
  if (links_.empty()) return setError(robot->GetLineNum(), robot_context, "no <link> element");
  for (std::size_t k = 0; k < joints_.size(); ++k) {
    JointInfo& j = joints_[k];
    const auto p = link_index_.find(j.parent_name);
    if (p == link_index_.end()) {
      return setError(j.parent_line, j.context,
                      "<parent link=" + quoted(j.parent_name) +
                          ">: no <link name=" + quoted(j.parent_name) + "> in the file");
    }
    const auto c = link_index_.find(j.child_name);
    if (c == link_index_.end()) {
      return setError(j.child_line, j.context,
                      "<child link=" + quoted(j.child_name) +
                          ">: no <link name=" + quoted(j.child_name) + "> in the file");
    }
    j.parent = p->second;
    j.child = c->second;
    LinkInfo& child = links_[j.child];
    if (child.parent_joint >= 0) {
      const JointInfo& first = joints_[static_cast<std::size_t>(child.parent_joint)];
      return setError(j.child_line, j.context,
                      "<child link=" + quoted(j.child_name) +
                          ">: the link is already the child of " + first.context + " (line " +
                          std::to_string(first.line) + "); a link can have only one parent joint");
    }
    child.parent_joint = static_cast<int>(k);
    links_[j.parent].child_joints.push_back(k);
  }

  std::vector<std::size_t> roots;
  for (std::size_t l = 0; l < links_.size(); ++l) {
    if (links_[l].parent_joint < 0) roots.push_back(l);
  }
  if (roots.empty()) return reportCycle(0, true);
  if (roots.size() > 1) {
    std::string names;
    for (const std::size_t r : roots) {
      names += (names.empty() ? "" : ", ") + quoted(links_[r].name) + " (line " +
               std::to_string(links_[r].line) + ")";
    }
    const LinkInfo& second = links_[roots[1]];
    return setError(second.line, "<link name=" + quoted(second.name) + ">",
                    "the file has " + std::to_string(roots.size()) + " root links (" + names +
                        "); every link but one must be the child of a joint: connect them");
  }
  root_ = roots[0];

  // Every link reachable from the root? The others hang from a cycle.
  std::vector<char> reached(links_.size(), 0);
  std::vector<std::size_t> stack{root_};
  while (!stack.empty()) {
    const std::size_t l = stack.back();
    stack.pop_back();
    reached[l] = 1;
    for (const std::size_t j : links_[l].child_joints) stack.push_back(joints_[j].child);
  }
  for (std::size_t l = 0; l < links_.size(); ++l) {
    if (!reached[l]) return reportCycle(l, false);
  }
  return true;
}

bool Loader::mergeSpherical(std::size_t k) {
  const SphericalInfo& sph = sphericals_[k];
  const std::string context = "<hc_spherical name=" + quoted(sph.name) + ">";
  std::array<std::size_t, 3> idx{};
  for (std::size_t n = 0; n < 3; ++n) {
    const auto it = joint_index_.find(sph.joint_names[n]);
    if (it == joint_index_.end()) {
      return setError(sph.line, context,
                      "joints: no <joint name=" + quoted(sph.joint_names[n]) + "> in the file");
    }
    idx[n] = it->second;
    const JointInfo& j = joints_[idx[n]];
    if (j.type != JointType::kRevolute) {
      return setError(sph.line, context,
                      "joints: " + j.context + " (line " + std::to_string(j.line) +
                          ") is not revolute or continuous");
    }
    if (j.spherical >= 0) {
      return setError(sph.line, context,
                      "joints: " + j.context + " is already used by <hc_spherical name=" +
                          quoted(sphericals_[static_cast<std::size_t>(j.spherical)].name) + ">");
    }
    for (std::size_t m = 0; m < n; ++m) {
      if (idx[m] == idx[n]) {
        return setError(sph.line, context, "joints: " + j.context + " is named twice");
      }
    }
  }
  if (const auto it = joint_index_.find(sph.name);
      it != joint_index_.end() && std::find(idx.begin(), idx.end(), it->second) == idx.end()) {
    return setError(sph.line, context,
                    "the name is already used by " + joints_[it->second].context + " (line " +
                        std::to_string(joints_[it->second].line) + ")");
  }
  JointInfo& a = joints_[idx[0]];
  const JointInfo& b = joints_[idx[1]];
  const JointInfo& c = joints_[idx[2]];
  using Link = std::pair<const JointInfo*, const JointInfo*>;
  for (const auto& [upper, lower] : std::array<Link, 2>{Link{&a, &b}, Link{&b, &c}}) {
    if (lower->parent != upper->child) {
      return setError(sph.line, context,
                      "the joints are not a chain: " + lower->context + " (line " +
                          std::to_string(lower->line) + ") has parent " +
                          quoted(lower->parent_name) + ", but " + upper->context + " has child " +
                          quoted(upper->child_name) + "; list the joints from parent to child");
    }
  }
  for (const JointInfo* j : {&b, &c}) {
    const bool identity = std::all_of(j->origin_raw.begin(), j->origin_raw.end(),
                                      [](double v) { return std::abs(v) <= kIdentityTol; });
    if (!identity) {
      return setError(sph.line, context,
                      j->context + " (line " + std::to_string(j->line) +
                          ") has a non-identity <origin>; the 2nd and 3rd joints need xyz=\"0 0 "
                          "0\" rpy=\"0 0 0\" so that the three axes meet at the 1st joint");
    }
  }
  const std::array<const JointInfo*, 3> js = {&a, &b, &c};
  for (std::size_t n = 0; n < 3; ++n) {
    for (std::size_t m = n + 1; m < 3; ++m) {
      const double d = js[n]->axis.dot(js[m]->axis);
      if (std::abs(d) > kOrthogonalTol) {
        return setError(sph.line, context,
                        "the axes of " + js[n]->context + " and " + js[m]->context +
                            " are not orthogonal (cosine " + num(d) +
                            "); a spherical joint needs three mutually orthogonal axes");
      }
    }
  }
  for (const JointInfo* j : {js[0], js[1]}) {
    const LinkInfo& l = links_[j->child];
    const std::string what = "the intermediate <link name=" + quoted(l.name) + "> (line " +
                             std::to_string(l.line) + ") ";
    if (l.inertial.mass_kg != 0.0 || !l.inertial.inertia_kg_m2.isZero(0.0)) {
      return setError(sph.line, context,
                      what +
                          "has mass or inertia; it must be massless (no <inertial>, or mass "
                          "and inertia 0): put the mass on the last link");
    }
    if (!l.collisions.empty()) {
      return setError(sph.line, context,
                      what + "has a <collision>; move it to the last link " + quoted(c.child_name));
    }
    if (l.child_joints.size() != 1) {
      return setError(sph.line, context,
                      what + "has " + std::to_string(l.child_joints.size()) +
                          " child joints; it may only carry the next joint of the chain");
    }
  }

  JointLimits limits;
  limits.max_angle_rad = sph.max_angle;
  for (const JointInfo* j : js) {
    const JointLimits& jl = j->limits;
    if (jl.velocity > 0 && (limits.velocity == 0 || jl.velocity < limits.velocity)) {
      limits.velocity = jl.velocity;
    }
    if (jl.effort > 0 && (limits.effort == 0 || jl.effort < limits.effort)) {
      limits.effort = jl.effort;
    }
  }
  // The 2nd and 3rd joints and the two intermediate links are no longer reached from
  // the root: the 1st joint now leads straight to the 3rd joint's child.
  for (const std::size_t n : idx) joints_[n].spherical = static_cast<int>(k);
  const std::size_t child = c.child;
  const std::string child_name = c.child_name;
  a.name = sph.name;
  a.context = context;
  a.line = sph.line;
  a.type = JointType::kSpherical;
  a.axis = Vec3::Zero();
  a.limits = limits;
  a.child = child;
  a.child_name = child_name;
  links_[child].parent_joint = static_cast<int>(idx[0]);
  return true;
}

/// A ModelBuilder error with the file context (its own "joint 'x': " prefix dropped).
bool Loader::builderError(int line, const std::string& context, const std::string& name,
                          const Error& e) {
  const std::string prefix = "joint '" + name + "': ";
  const bool has_prefix = e.message.rfind(prefix, 0) == 0;
  return setError(line, context, has_prefix ? e.message.substr(prefix.size()) : e.message, e.code);
}

bool Loader::addShapes(ModelBuilder& b, const LinkInfo& link, std::size_t body) {
  for (const CollisionInfo& c : link.collisions) {
    CollisionShape shape;
    shape.name = c.name;
    shape.body = body;
    shape.type = c.type;
    shape.placement = c.placement;
    shape.radius_m = c.radius;
    shape.length_m = c.length;
    shape.box_size_m = c.box;
    const Expected<void> added = b.addShape(std::move(shape));
    if (!added) {
      return setError(c.line, "<link name=" + quoted(link.name) + ">", added.error().message,
                      added.error().code);
    }
  }
  return true;
}

Expected<Model> Loader::load(const std::string& xml) {
  if (!(s_ >= kUrdfMinScale && s_ <= kUrdfMaxScale)) {
    return fail(StatusCode::kInvalidArgument, source_ + ": UrdfOptions::scale = " + num(s_) +
                                                  " must be in [" + num(kUrdfMinScale) + ", " +
                                                  num(kUrdfMaxScale) + "]");
  }
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.data(), xml.size()) != tinyxml2::XML_SUCCESS) {
    return fail(StatusCode::kInvalidArgument, source_ + ":" +
                                                  std::to_string(std::max(1, doc.ErrorLineNum())) +
                                                  ": malformed XML: " + xmlError(doc));
  }
  const XMLElement* robot = doc.RootElement();
  if (!robot) {
    return fail(StatusCode::kInvalidArgument, source_ + ":1: no <robot> element");
  }
  if (std::string_view(robot->Name()) != "robot") {
    setError(robot->GetLineNum(), "<" + std::string(robot->Name()) + ">",
             "the top element must be <robot>; is this a URDF file?");
    return takeError();
  }
  const char* robot_name = robot->Attribute("name");
  if (!robot_name || !*robot_name) {
    setError(robot->GetLineNum(), "<robot>", "attribute name is missing");
    return takeError();
  }
  const std::string robot_context = "<robot name=" + quoted(robot_name) + ">";

  for (const XMLElement* e = robot->FirstChildElement(); e; e = e->NextSiblingElement()) {
    const std::string_view n = e->Name();
    const bool ok = n == "link"           ? parseLink(e)
                    : n == "joint"        ? parseJoint(e)
                    : n == "hc_spherical" ? parseSpherical(e)
                                          : true;
    if (!ok) return takeError();
  }
  if (!connect(robot, robot_context)) return takeError();
  for (std::size_t k = 0; k < sphericals_.size(); ++k) {
    if (!mergeSpherical(k)) return takeError();
  }

  ModelBuilder b(robot_name);
  std::vector<std::size_t> body_of(links_.size(), 0);
  const LinkInfo& root = links_[root_];
  const std::string root_context = "<link name=" + quoted(root.name) + ">";
  if (root.name == "world") {
    if (free_root_) {
      setError(root.line, root_context,
               "the root link is the fixed world; it cannot be free-floating (load with "
               "UrdfOptions::free_floating_root = false, or remove the \"world\" link)");
      return takeError();
    }
    if (root.inertial.mass_kg != 0.0 || !root.inertial.inertia_kg_m2.isZero(0.0)) {
      setError(root.line, root_context,
               "the root link \"world\" is the fixed world (body 0) and cannot have mass");
      return takeError();
    }
    body_of[root_] = 0;
  } else {
    const Expected<std::size_t> added =
        b.addJoint("root_joint", free_root_ ? JointType::kFree : JointType::kFixed, 0,
                   Se3::identity(), Vec3::Zero(), root.name, {}, root.inertial);
    if (!added) {
      builderError(root.line, root_context, "root_joint", added.error());
      return takeError();
    }
    body_of[root_] = *added;
  }
  if (!addShapes(b, root, body_of[root_])) return takeError();

  // Depth first, children in file order.
  std::vector<std::size_t> stack(links_[root_].child_joints.rbegin(),
                                 links_[root_].child_joints.rend());
  while (!stack.empty()) {
    const JointInfo& j = joints_[stack.back()];
    stack.pop_back();
    const LinkInfo& child = links_[j.child];
    const Expected<std::size_t> added = b.addJoint(j.name, j.type, body_of[j.parent], j.origin,
                                                   j.axis, child.name, j.limits, child.inertial);
    if (!added) {
      builderError(j.line, j.context, j.name, added.error());
      return takeError();
    }
    body_of[j.child] = *added;
    if (!addShapes(b, child, *added)) return takeError();
    stack.insert(stack.end(), child.child_joints.rbegin(), child.child_joints.rend());
  }

  Expected<Model> model = std::move(b).build();
  if (!model) return fail(model.error().withContext(source_));
  return model;
}

const char* fileKind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory (give the path of a .urdf file)";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// What is wrong with `st` as a URDF file, or empty.
std::string checkFile(const struct stat& st) {
  if (!S_ISREG(st.st_mode)) return std::string("it is ") + fileKind(st.st_mode);
  if (st.st_size < 0 || static_cast<std::uintmax_t>(st.st_size) > kUrdfMaxFileBytes) {
    return "it has " + std::to_string(st.st_size) + " bytes, more than the " +
           std::to_string(kUrdfMaxFileBytes >> 20) + " MiB a URDF file may have";
  }
  return {};
}

/// The whole file: a regular file of at most kUrdfMaxFileBytes. stat() first (a
/// FIFO blocks the open until a writer comes; /dev/zero never ends), then an
/// O_NONBLOCK open (a FIFO swapped in between does not hang) and fstat() on
/// what was opened.
Expected<std::string> readUrdfFile(const std::string& path) {
  const auto io = [&](const char* what, int err) {
    return fail(err == ENOENT ? StatusCode::kUnavailable : StatusCode::kIoError,
                path + ": " + what + " the URDF file: " + std::strerror(err));
  };
  const auto refuse = [&](const std::string& why) {
    return fail(StatusCode::kInvalidArgument, path + ": cannot read the URDF file: " + why);
  };
  if (path.empty()) return refuse("the file name is empty");
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return io("cannot open", errno);
  if (std::string why = checkFile(st); !why.empty()) return refuse(why);
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) return io("cannot open", errno);
  std::string xml;
  std::string why;
  int err = 0;
  if (::fstat(fd, &st) != 0) {
    err = errno;
  } else if (why = checkFile(st); why.empty()) {
    xml.reserve(static_cast<std::size_t>(st.st_size));
    char buf[65536];
    while (true) {
      const ssize_t n = ::read(fd, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        err = errno;
        break;
      }
      if (n == 0) break;
      xml.append(buf, static_cast<std::size_t>(n));
      if (xml.size() > kUrdfMaxFileBytes) {  // it grew while being read
        why = "it grew beyond the " + std::to_string(kUrdfMaxFileBytes >> 20) +
              " MiB a URDF file may have";
        break;
      }
    }
  }
  ::close(fd);
  if (err != 0) return io("cannot read", err);
  if (!why.empty()) return refuse(why);
  return xml;
}

}  // namespace

Expected<Model> loadUrdfString(const std::string& xml, const std::string& source_name,
                               const UrdfOptions& options) {
  return Loader(source_name, options).load(xml);
}

Expected<Model> loadUrdfFile(const std::string& path, const UrdfOptions& options) {
  auto xml = readUrdfFile(path);
  if (!xml) return fail(xml.error());
  return loadUrdfString(*xml, path, options);
}

}  // namespace hc::sim
