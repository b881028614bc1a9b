#include "inspect.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "hc/app/text.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::inspect {

namespace {

using Json = nlohmann::ordered_json;
using sim::JointType;

// ---- JSON pieces ----

Json vec3Json(const sim::Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json mat3Json(const sim::Mat3& m) {
  Json rows = Json::array();
  for (int r = 0; r < 3; ++r) rows.push_back(Json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return rows;
}

Json placementJson(const sim::Se3& M) { return Json{{"p", vec3Json(M.p)}, {"R", mat3Json(M.R)}}; }

// A limit of the model, where 0 means "none": null then.
Json orNull(double v) { return v == 0.0 ? Json() : Json(v); }

Json limitsJson(const sim::Model& m, std::size_t j) {
  const sim::JointLimits& l = m.limits[j];
  const Json lower = l.has_position ? Json(l.lower) : Json();
  const Json upper = l.has_position ? Json(l.upper) : Json();
  switch (m.joint_type[j]) {
    case JointType::kFixed:
      return Json::object();
    case JointType::kRevolute:
      return Json{{"lower_rad", lower},
                  {"upper_rad", upper},
                  {"velocity_rad_s", orNull(l.velocity)},
                  {"effort_N_m", orNull(l.effort)}};
    case JointType::kPrismatic:
      return Json{{"lower_m", lower},
                  {"upper_m", upper},
                  {"velocity_m_s", orNull(l.velocity)},
                  {"effort_N", orNull(l.effort)}};
    case JointType::kSpherical:
      return Json{{"max_angle_rad", orNull(l.max_angle_rad)},
                  {"velocity_rad_s", orNull(l.velocity)},
                  {"effort_N_m", orNull(l.effort)}};
    case JointType::kFree:
      return Json{{"velocity_per_coordinate_m_s_or_rad_s", orNull(l.velocity)},
                  {"effort_per_coordinate_N_or_N_m", orNull(l.effort)}};
  }
  return Json::object();
}

Json shapeDimensionsJson(const sim::CollisionShape& s) {
  switch (s.type) {
    case sim::ShapeType::kSphere:
      return Json{{"radius_m", s.radius_m}};
    case sim::ShapeType::kBox:
      return Json{{"size_m", vec3Json(s.box_size_m)}};
    case sim::ShapeType::kCapsule:
    case sim::ShapeType::kCylinder:
      return Json{{"radius_m", s.radius_m}, {"length_m", s.length_m}};
  }
  return Json::object();
}

bool hasAxis(JointType t) { return t == JointType::kRevolute || t == JointType::kPrismatic; }

// ---- text pieces ----

// For the text only: -0.000000 reads as a sign that is not there.
double unsignedZero(double x) { return std::abs(x) < 5e-7 ? 0.0 : x; }

std::string num(double v) { return app::strPrintf("%.6g", v); }

std::string vec3Text(const sim::Vec3& v) {
  return app::strPrintf("[%s %s %s]", num(v.x()).c_str(), num(v.y()).c_str(), num(v.z()).c_str());
}

// "0", "3..6" (inclusive), "-" when there are none.
std::string indexRange(int first, int count) {
  if (count == 0) return "-";
  if (count == 1) return std::to_string(first);
  return std::to_string(first) + ".." + std::to_string(first + count - 1);
}

std::string limitsText(const sim::Model& m, std::size_t j) {
  const sim::JointLimits& l = m.limits[j];
  const JointType t = m.joint_type[j];
  if (t == JointType::kFixed) return "-";
  const bool linear = t == JointType::kPrismatic;
  const char* pos_unit = linear ? "m" : "rad";
  const char* vel_unit = t == JointType::kFree ? "(m|rad)/s" : linear ? "m/s" : "rad/s";
  const char* eff_unit = t == JointType::kFree ? "N|N m" : linear ? "N" : "N m";
  std::vector<std::string> parts;
  if (l.has_position) {
    parts.push_back("[" + num(l.lower) + ", " + num(l.upper) + "] " + pos_unit);
  } else if (hasAxis(t)) {
    parts.push_back("no position limits");
  }
  if (l.max_angle_rad > 0.0) parts.push_back("|angle| <= " + num(l.max_angle_rad) + " rad");
  if (l.velocity > 0.0) parts.push_back(num(l.velocity) + " " + vel_unit);
  if (l.effort > 0.0) parts.push_back(num(l.effort) + " " + eff_unit);
  if (parts.empty()) return "-";
  std::string s;
  for (const std::string& p : parts) s += (s.empty() ? "" : ", ") + p;
  return s;
}

std::string shapeDimensionsText(const sim::CollisionShape& s) {
  switch (s.type) {
    case sim::ShapeType::kSphere:
      return "radius " + num(s.radius_m);
    case sim::ShapeType::kBox:
      return "size " + vec3Text(s.box_size_m);
    case sim::ShapeType::kCapsule:
    case sim::ShapeType::kCylinder:
      return "radius " + num(s.radius_m) + ", length " + num(s.length_m);
  }
  return "";
}

// Columns left-aligned, two spaces apart, trailing blanks trimmed.
class Table {
 public:
  explicit Table(std::vector<std::string> header) { rows_.push_back(std::move(header)); }
  void add(std::vector<std::string> row) { rows_.push_back(std::move(row)); }

  std::string render(const std::string& indent) const {
    std::vector<std::size_t> width;
    for (const auto& row : rows_) {
      if (width.size() < row.size()) width.resize(row.size(), 0);
      for (std::size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
    }
    std::string out;
    for (const auto& row : rows_) {
      std::string line = indent;
      for (std::size_t c = 0; c < row.size(); ++c) {
        line += row[c];
        if (c + 1 < row.size()) line += std::string(width[c] - row[c].size() + 2, ' ');
      }
      while (!line.empty() && line.back() == ' ') line.pop_back();
      out += line + "\n";
    }
    return out;
  }

 private:
  std::vector<std::vector<std::string>> rows_;
};

std::string scalarText(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

void appendJson(const Json& j, int indent, std::string& out) {
  const std::string pad(static_cast<std::size_t>(indent + 2), ' ');
  if (j.is_object()) {
    if (j.empty()) {
      out += "{}";
      return;
    }
    out += "{\n";
    bool first = true;
    for (const auto& [key, value] : j.items()) {
      out += (first ? "" : ",\n") + pad + scalarText(Json(key)) + ": ";
      appendJson(value, indent + 2, out);
      first = false;
    }
    out += "\n" + std::string(static_cast<std::size_t>(indent), ' ') + "}";
  } else if (j.is_array()) {
    const bool flat =
        std::none_of(j.begin(), j.end(), [](const Json& e) { return e.is_structured(); });
    if (flat) {
      out += "[";
      for (std::size_t k = 0; k < j.size(); ++k) out += (k > 0 ? ", " : "") + scalarText(j[k]);
      out += "]";
      return;
    }
    out += "[\n";
    for (std::size_t k = 0; k < j.size(); ++k) {
      out += (k > 0 ? ",\n" : "") + pad;
      appendJson(j[k], indent + 2, out);
    }
    out += "\n" + std::string(static_cast<std::size_t>(indent), ' ') + "]";
  } else {
    out += scalarText(j);
  }
}

}  // namespace

std::string jsonText(const Json& j) {
  std::string out;
  appendJson(j, 0, out);
  return out + "\n";
}

Expected<sim::Model> loadModel(const LoadOptions& load) {
  sim::UrdfOptions o;
  o.free_floating_root = load.free_floating;
  o.scale = load.scale;
  return sim::loadUrdfFile(load.path, o);
}

Json infoJson(const sim::Model& m, const LoadOptions& load) {
  Json j;
  j["model"] = m.name;
  j["file"] = load.path;
  j["options"] = Json{{"free_floating", load.free_floating}, {"scale", load.scale}};
  j["nq"] = m.nq;
  j["nv"] = m.nv;
  j["nbodies"] = m.nbodies;
  j["total_mass_kg"] = m.totalMass();
  j["gravity_m_s2"] = vec3Json(m.gravity_m_s2);
  j["jacobian_convention"] = kJacobianConvention;

  Json bodies = Json::array();
  for (std::size_t i = 0; i < m.nbodies; ++i) {
    const bool world = i == 0;
    bodies.push_back(Json{{"index", i},
                          {"name", m.body_names[i]},
                          {"parent", world ? Json() : Json(m.body_names[m.parent[i]])},
                          {"joint", world ? Json() : Json(m.joint_names[i])},
                          {"mass_kg", m.inertial[i].mass_kg},
                          {"com_m", vec3Json(m.inertial[i].com_m)},
                          {"inertia_kg_m2", mat3Json(m.inertial[i].inertia_kg_m2)}});
  }
  j["bodies"] = std::move(bodies);

  Json joints = Json::array();
  for (std::size_t i = 1; i < m.nbodies; ++i) {
    const JointType t = m.joint_type[i];
    const int nq = sim::jointNq(t);
    const int nv = sim::jointNv(t);
    joints.push_back(Json{{"index", i},
                          {"name", m.joint_names[i]},
                          {"type", sim::jointTypeName(t)},
                          {"q_index", nq > 0 ? Json(m.idx_q[i]) : Json()},
                          {"v_index", nv > 0 ? Json(m.idx_v[i]) : Json()},
                          {"nq", nq},
                          {"nv", nv},
                          {"parent", m.body_names[m.parent[i]]},
                          {"child", m.body_names[i]},
                          {"axis", hasAxis(t) ? vec3Json(m.axis[i]) : Json()},
                          {"origin", placementJson(m.joint_placement[i])},
                          {"limits", limitsJson(m, i)}});
  }
  j["joints"] = std::move(joints);

  Json frames = Json::array();
  for (std::size_t f = 0; f < m.nframes(); ++f) {
    const sim::Frame& fr = m.frames[f];
    frames.push_back(Json{{"index", f},
                          {"name", fr.name},
                          {"body", m.body_names[fr.body]},
                          {"placement", placementJson(fr.placement)}});
  }
  j["frames"] = std::move(frames);

  Json shapes = Json::array();
  for (const sim::CollisionShape& s : m.shapes) {
    shapes.push_back(Json{{"name", s.name},
                          {"body", m.body_names[s.body]},
                          {"type", sim::shapeTypeName(s.type)},
                          {"dimensions", shapeDimensionsJson(s)},
                          {"placement", placementJson(s.placement)}});
  }
  j["shapes"] = std::move(shapes);
  return j;
}

std::string infoText(const sim::Model& m, const LoadOptions& load) {
  std::string out = "model '" + m.name + "' from " + load.path;
  if (load.free_floating || load.scale != 1.0) {
    out += " (";
    if (load.free_floating) out += "free-floating";
    if (load.free_floating && load.scale != 1.0) out += ", ";
    if (load.scale != 1.0) out += "scale " + num(load.scale);
    out += ")";
  }
  out += "\n";
  out += app::strPrintf("  nq %d, nv %d, %zu bodies (world included), total mass %s kg\n", m.nq,
                        m.nv, m.nbodies, num(m.totalMass()).c_str());
  out += "  gravity " + vec3Text(m.gravity_m_s2) + " m/s^2\n";
  out += "  Jacobian convention: " + std::string(kJacobianConvention) + "\n";

  bool spherical = false;
  bool free = false;
  Table joints({"#", "joint", "type", "q", "v", "parent -> child", "axis", "limits"});
  for (std::size_t i = 1; i < m.nbodies; ++i) {
    const JointType t = m.joint_type[i];
    spherical = spherical || t == JointType::kSpherical;
    free = free || t == JointType::kFree;
    joints.add({std::to_string(i), m.joint_names[i], sim::jointTypeName(t),
                indexRange(m.idx_q[i], sim::jointNq(t)), indexRange(m.idx_v[i], sim::jointNv(t)),
                m.body_names[m.parent[i]] + " -> " + m.body_names[i],
                hasAxis(t) ? vec3Text(m.axis[i]) : "-", limitsText(m, i)});
  }
  out += app::strPrintf("\njoints (%zu; q and v are index ranges in the vectors)\n", m.nbodies - 1);
  out += joints.render("  ");
  if (spherical) out += "  spherical: q = quaternion [x, y, z, w], v = angular velocity (body)\n";
  if (free) out += "  free: q = [x, y, z, qx, qy, qz, qw], v = body twist [v; w]\n";

  Table bodies({"#", "body", "parent", "mass [kg]", "com [m]"});
  for (std::size_t i = 0; i < m.nbodies; ++i) {
    bodies.add({std::to_string(i), m.body_names[i], i == 0 ? "-" : m.body_names[m.parent[i]],
                num(m.inertial[i].mass_kg), vec3Text(m.inertial[i].com_m)});
  }
  out += app::strPrintf("\nbodies (%zu)\n", m.nbodies);
  out += bodies.render("  ");

  Table frames({"#", "frame", "body", "position in body [m]"});
  for (std::size_t f = 0; f < m.nframes(); ++f) {
    const sim::Frame& fr = m.frames[f];
    frames.add({std::to_string(f), fr.name, m.body_names[fr.body], vec3Text(fr.placement.p)});
  }
  out += app::strPrintf("\nframes (%zu)\n", m.nframes());
  out += frames.render("  ");

  out += app::strPrintf("\ncollision shapes (%zu)\n", m.shapes.size());
  if (!m.shapes.empty()) {
    Table shapes({"shape", "body", "type", "dimensions [m]", "position in body [m]"});
    for (const sim::CollisionShape& s : m.shapes) {
      shapes.add({s.name, m.body_names[s.body], sim::shapeTypeName(s.type), shapeDimensionsText(s),
                  vec3Text(s.placement.p)});
    }
    out += shapes.render("  ");
  }
  return out;
}

std::vector<FrameKinematics> computeFrames(const sim::Model& m, const sim::ConfigVector& q,
                                           const std::vector<std::size_t>& frames) {
  sim::Data data(m);
  sim::forwardKinematics(m, data, q);
  std::vector<FrameKinematics> out;
  out.reserve(frames.size());
  for (std::size_t f : frames) {
    FrameKinematics k;
    k.frame = f;
    k.placement = sim::framePlacement(m, data, f);
    sim::computeFrameJacobian(m, data, f, k.J);
    out.push_back(k);
  }
  return out;
}

Json fkJson(const sim::Model& m, const sim::ConfigVector& q,
            const std::vector<FrameKinematics>& frames) {
  Json j;
  j["nq"] = m.nq;
  j["nv"] = m.nv;
  Json qj = Json::array();
  for (int k = 0; k < q.size(); ++k) qj.push_back(q[k]);
  j["q"] = std::move(qj);
  Json fj = Json::object();
  for (const FrameKinematics& k : frames) {
    Json rows = Json::array();
    for (int r = 0; r < 6; ++r) {
      Json row = Json::array();
      for (int c = 0; c < k.J.cols(); ++c) row.push_back(k.J(r, c));
      rows.push_back(std::move(row));
    }
    fj[m.frames[k.frame].name] =
        Json{{"p", vec3Json(k.placement.p)}, {"R", mat3Json(k.placement.R)}, {"J", rows}};
  }
  j["frames"] = std::move(fj);
  return j;
}

std::string fkText(const sim::Model& m, const sim::ConfigVector& q,
                   const std::vector<FrameKinematics>& frames) {
  std::string out = app::strPrintf("nq %d, nv %d\nq = [", m.nq, m.nv);
  for (int k = 0; k < q.size(); ++k) out += (k > 0 ? ", " : "") + num(q[k]);
  out += "]\n";
  for (const FrameKinematics& k : frames) {
    const sim::Frame& fr = m.frames[k.frame];
    const sim::Se3& M = k.placement;
    out += "\n" + fr.name + " (body " + m.body_names[fr.body] + ")\n";
    out += app::strPrintf("  p [m]  % .6f % .6f % .6f\n", unsignedZero(M.p.x()),
                          unsignedZero(M.p.y()), unsignedZero(M.p.z()));
    for (int r = 0; r < 3; ++r) {
      out +=
          app::strPrintf("  %-5s  % .6f % .6f % .6f\n", r == 0 ? "R" : "", unsignedZero(M.R(r, 0)),
                         unsignedZero(M.R(r, 1)), unsignedZero(M.R(r, 2)));
    }
  }
  return out;
}

}  // namespace hc::inspect
