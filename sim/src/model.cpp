#include "hc/sim/model.hpp"

#include <cmath>
#include <string>
#include <utility>

#include <Eigen/Eigenvalues>

namespace hc::sim {

const char* jointTypeName(JointType t) noexcept {
  switch (t) {
    case JointType::kFixed:
      return "fixed";
    case JointType::kRevolute:
      return "revolute";
    case JointType::kPrismatic:
      return "prismatic";
    case JointType::kSpherical:
      return "spherical";
    case JointType::kFree:
      return "free";
  }
  return "unknown";
}

const char* shapeTypeName(ShapeType t) noexcept {
  switch (t) {
    case ShapeType::kSphere:
      return "sphere";
    case ShapeType::kBox:
      return "box";
    case ShapeType::kCapsule:
      return "capsule";
    case ShapeType::kCylinder:
      return "cylinder";
  }
  return "unknown";
}

namespace {
template <class V>
std::optional<std::size_t> findName(const V& names, std::string_view n) {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == n) return i;
  }
  return std::nullopt;
}

bool finite(const Se3& m) { return m.R.allFinite() && m.p.allFinite(); }

bool isRotation(const Mat3& R) {
  return (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
         std::abs(R.determinant() - 1.0) < 1e-6;
}
}  // namespace

std::optional<std::size_t> Model::findBody(std::string_view n) const noexcept {
  return findName(body_names, n);
}
std::optional<std::size_t> Model::findJoint(std::string_view n) const noexcept {
  return findName(joint_names, n);
}
std::optional<std::size_t> Model::findFrame(std::string_view n) const noexcept {
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].name == n) return i;
  }
  return std::nullopt;
}

double Model::totalMass() const noexcept {
  double m = 0.0;
  for (std::size_t i = 1; i < nbodies; ++i) m += inertial[i].mass_kg;
  return m;
}

void Model::neutral(ConfigVector& q) const noexcept {
  q.setZero(nq);
  for (std::size_t i = 1; i < nbodies; ++i) {
    if (joint_type[i] == JointType::kSpherical) q[idx_q[i] + 3] = 1.0;
    if (joint_type[i] == JointType::kFree) q[idx_q[i] + 6] = 1.0;
  }
}

ModelBuilder::ModelBuilder(std::string model_name) {
  model_.name = std::move(model_name);
  model_.body_names.push_back("world");
  model_.joint_names.push_back("universe");
  model_.frames.push_back({"world", 0, Se3::identity()});
  model_.parent[0] = 0;
  model_.joint_type[0] = JointType::kFixed;
  model_.body_frame[0] = 0;
}

Expected<std::size_t> ModelBuilder::addJoint(std::string joint_name, JointType type,
                                             std::size_t parent, const Se3& placement,
                                             const Vec3& axis, std::string body_name,
                                             const JointLimits& limits, const Inertial& inertial) {
  Model& m = model_;
  const std::string where = "joint '" + joint_name + "': ";
  if (m.nbodies >= kMaxBodies) {
    return fail(StatusCode::kCapacityExceeded,
                where + "the model would have more than kMaxBodies = " +
                    std::to_string(kMaxBodies) + " bodies (world included)");
  }
  if (joint_name.empty() || body_name.empty()) {
    return fail(StatusCode::kInvalidArgument, where + "joint and body need non-empty names");
  }
  if (parent >= m.nbodies) {
    return fail(StatusCode::kInvalidArgument,
                where + "parent body index " + std::to_string(parent) + " does not exist yet");
  }
  if (m.findJoint(joint_name)) {
    return fail(StatusCode::kInvalidArgument, where + "a joint of this name already exists");
  }
  if (m.findBody(body_name) || m.findFrame(body_name)) {
    return fail(StatusCode::kInvalidArgument,
                where + "a body or frame named '" + body_name + "' already exists");
  }
  if (!finite(placement) || !isRotation(placement.R)) {
    return fail(StatusCode::kInvalidArgument,
                where + "origin is not finite or its rotation is not a rotation matrix");
  }
  Vec3 a = axis;
  if (type == JointType::kRevolute || type == JointType::kPrismatic) {
    const double n = a.norm();
    if (!std::isfinite(n) || n < 1e-9) {
      return fail(StatusCode::kInvalidArgument, where + "axis has zero length or is not finite");
    }
    a /= n;
  } else {
    a = Vec3::Zero();
  }
  if (m.frames.size() >= kMaxFrames) {
    return fail(StatusCode::kCapacityExceeded, where + "its body frame would exceed kMaxFrames = " +
                                                   std::to_string(kMaxFrames) + " frames");
  }
  if (m.nq + jointNq(type) > static_cast<int>(kMaxNq) ||
      m.nv + jointNv(type) > static_cast<int>(kMaxDof)) {
    return fail(StatusCode::kCapacityExceeded,
                where + "the model would exceed kMaxNq = " + std::to_string(kMaxNq) +
                    " or kMaxDof = " + std::to_string(kMaxDof) + " coordinates");
  }
  if (limits.has_position) {
    if (!std::isfinite(limits.lower) || !std::isfinite(limits.upper) ||
        limits.lower > limits.upper) {
      return fail(StatusCode::kInvalidArgument,
                  where + "limit lower = " + std::to_string(limits.lower) + " and upper = " +
                      std::to_string(limits.upper) + " must be finite with lower <= upper");
    }
  }
  if (!std::isfinite(limits.velocity) || limits.velocity < 0 || !std::isfinite(limits.effort) ||
      limits.effort < 0 || !std::isfinite(limits.max_angle_rad) || limits.max_angle_rad < 0) {
    return fail(StatusCode::kInvalidArgument,
                where + "velocity, effort and angle limits must be finite and >= 0");
  }
  if (!std::isfinite(inertial.mass_kg) || inertial.mass_kg < 0 || !inertial.com_m.allFinite() ||
      !inertial.inertia_kg_m2.allFinite()) {
    return fail(StatusCode::kInvalidArgument,
                "body '" + body_name + "': mass must be finite and >= 0, com and inertia finite");
  }
  const Mat3& I = inertial.inertia_kg_m2;
  if ((I - I.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1.0 + I.cwiseAbs().maxCoeff())) {
    return fail(StatusCode::kInvalidArgument,
                "body '" + body_name + "': inertia tensor is not symmetric");
  }
  if (Eigen::SelfAdjointEigenSolver<Mat3>(I, Eigen::EigenvaluesOnly).eigenvalues().minCoeff() <
      -1e-9 * (1.0 + I.cwiseAbs().maxCoeff())) {
    return fail(StatusCode::kInvalidArgument,
                "body '" + body_name + "': inertia tensor is not positive semi-definite");
  }

  const std::size_t i = m.nbodies++;
  m.parent[i] = parent;
  m.joint_type[i] = type;
  m.joint_placement[i] = placement;
  m.axis[i] = a;
  m.idx_q[i] = m.nq;
  m.idx_v[i] = m.nv;
  m.nq += jointNq(type);
  m.nv += jointNv(type);
  m.limits[i] = limits;
  m.inertial[i] = inertial;
  m.joint_names.push_back(std::move(joint_name));
  m.body_names.push_back(body_name);
  m.body_frame[i] = m.frames.size();
  m.frames.push_back({std::move(body_name), i, Se3::identity()});
  return i;
}

Expected<std::size_t> ModelBuilder::addFrame(std::string frame_name, std::size_t body,
                                             const Se3& placement) {
  Model& m = model_;
  if (m.frames.size() >= kMaxFrames) {
    return fail(StatusCode::kCapacityExceeded,
                "frame '" + frame_name + "': more than kMaxFrames = " + std::to_string(kMaxFrames) +
                    " frames");
  }
  if (frame_name.empty() || m.findFrame(frame_name)) {
    return fail(StatusCode::kInvalidArgument,
                "frame '" + frame_name + "': the name is empty or already used");
  }
  if (body >= m.nbodies) {
    return fail(StatusCode::kInvalidArgument,
                "frame '" + frame_name + "': body " + std::to_string(body) + " does not exist");
  }
  if (!finite(placement) || !isRotation(placement.R)) {
    return fail(StatusCode::kInvalidArgument,
                "frame '" + frame_name + "': placement is not a finite rigid transform");
  }
  m.frames.push_back({std::move(frame_name), body, placement});
  return m.frames.size() - 1;
}

Expected<void> ModelBuilder::addShape(CollisionShape shape) {
  Model& m = model_;
  const std::string where = "collision shape '" + shape.name + "': ";
  if (m.shapes.size() >= kMaxShapes) {
    return fail(StatusCode::kCapacityExceeded,
                where + "more than kMaxShapes = " + std::to_string(kMaxShapes) + " shapes");
  }
  if (shape.body >= m.nbodies) {
    return fail(StatusCode::kInvalidArgument, where + "body does not exist");
  }
  for (const CollisionShape& other : m.shapes) {
    if (!shape.name.empty() && other.name == shape.name) {
      return fail(StatusCode::kInvalidArgument, where + "a shape of this name already exists");
    }
  }
  if (!finite(shape.placement) || !isRotation(shape.placement.R)) {
    return fail(StatusCode::kInvalidArgument, where + "placement is not a finite rigid transform");
  }
  bool ok = true;
  switch (shape.type) {
    case ShapeType::kSphere:
      ok = std::isfinite(shape.radius_m) && shape.radius_m > 0;
      break;
    case ShapeType::kBox:
      ok = shape.box_size_m.allFinite() && shape.box_size_m.minCoeff() > 0;
      break;
    case ShapeType::kCapsule:
    case ShapeType::kCylinder:
      ok = std::isfinite(shape.radius_m) && shape.radius_m > 0 && std::isfinite(shape.length_m) &&
           shape.length_m >= 0;
      break;
  }
  if (!ok) {
    return fail(StatusCode::kInvalidArgument, where + std::string(shapeTypeName(shape.type)) +
                                                  " dimensions must be finite and positive");
  }
  m.shapes.push_back(std::move(shape));
  return {};
}

Expected<Model> ModelBuilder::build() && {
  Model& m = model_;
  if (!m.gravity_m_s2.allFinite()) {
    return fail(StatusCode::kInvalidArgument, "model '" + m.name + "': gravity is not finite");
  }
  return std::move(m);
}

}  // namespace hc::sim
