#pragma once
/// The kinematic tree: Model (immutable, built and validated at setup by
/// ModelBuilder) and the vector types of the configuration (q, size nq) and
/// tangent (v, size nv) spaces. Model is read by the cycle; building it is setup only.
///
/// Structure: body 0 is the world. Every other body i (1 .. nbodies−1) hangs from
/// its parent body by joint i, at `joint_placement[i]` (the joint frame in the
/// parent body frame at q = 0); the body frame is the joint frame moved by the
/// joint's motion. Bodies are in topological order: parent[i] < i.
///
/// Joints and their coordinates (q: configuration, v: velocity):
///   fixed      nq 0 nv 0
///   revolute   nq 1 nv 1  angle [rad] about `axis` (unit, joint frame)
///   prismatic  nq 1 nv 1  displacement [m] along `axis`
///   spherical  nq 4 nv 3  quaternion [x, y, z, w]; v = angular velocity [rad/s] in the body frame
///   free       nq 7 nv 6  [p_x, p_y, p_z, q_x, q_y, q_z, q_w]; v = body twist [v; ω]
/// Spherical and free joints move by right multiplication: M ← M · Exp(v dt).
///
/// Jacobian convention (one for the whole library): a frame Jacobian J (6 × nv)
/// maps v to [linear; angular] velocity of the frame origin, expressed in
/// world-aligned axes (Pinocchio's LOCAL_WORLD_ALIGNED).

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/lie.hpp"

namespace hc::sim {

/// Configuration vector (size nq). Bounded: never allocates.
using ConfigVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, static_cast<int>(kMaxNq), 1>;
/// Tangent vector: velocities, torques (size nv). Bounded: never allocates.
using TangentVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, static_cast<int>(kMaxDof), 1>;
/// nv × nv matrix (B_a, H). Bounded: never allocates.
using TangentMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0,
                                    static_cast<int>(kMaxDof), static_cast<int>(kMaxDof)>;
/// 6 × nv frame Jacobian. Bounded: never allocates.
using Jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDof)>;

enum class JointType : std::uint8_t { kFixed, kRevolute, kPrismatic, kSpherical, kFree };

/// "fixed", "revolute", "prismatic", "spherical", "free". RT-safe.
const char* jointTypeName(JointType t) noexcept;
constexpr int jointNq(JointType t) noexcept {
  return t == JointType::kFixed       ? 0
         : t == JointType::kSpherical ? 4
         : t == JointType::kFree      ? 7
                                      : 1;
}
constexpr int jointNv(JointType t) noexcept {
  return t == JointType::kFixed       ? 0
         : t == JointType::kSpherical ? 3
         : t == JointType::kFree      ? 6
                                      : 1;
}

/// Joint limits, in the joint's units (rad, m; rad/s, m/s; N·m, N).
struct JointLimits {
  bool has_position = false;   ///< revolute/prismatic: lower/upper apply
  double lower = 0.0;          ///< [rad] or [m]
  double upper = 0.0;          ///< [rad] or [m]
  double max_angle_rad = 0.0;  ///< spherical: |log R| <= this; 0 = unlimited
  double velocity = 0.0;       ///< [rad/s] or [m/s] per coordinate; 0 = unlimited
  double effort = 0.0;         ///< [N·m] or [N] per coordinate; 0 = unlimited
};

/// Mass properties of a body, in its body frame.
struct Inertial {
  double mass_kg = 0.0;
  Vec3 com_m = Vec3::Zero();          ///< centre of mass [m]
  Mat3 inertia_kg_m2 = Mat3::Zero();  ///< about the com, body axes [kg·m²]
};

enum class ShapeType : std::uint8_t { kSphere, kBox, kCapsule, kCylinder };
const char* shapeTypeName(ShapeType t) noexcept;

/// A convex piece of the rigid skin, for the contact module. Capsules and
/// cylinders lie along the shape frame's z axis (as URDF cylinders do).
struct CollisionShape {
  std::string name;
  std::size_t body = 0;
  ShapeType type = ShapeType::kSphere;
  Se3 placement;                   ///< shape frame in the body frame
  double radius_m = 0.0;           ///< sphere, capsule, cylinder
  double length_m = 0.0;           ///< capsule (between the cap centres), cylinder
  Vec3 box_size_m = Vec3::Zero();  ///< box: full extents along x, y, z
};

/// A named frame fixed to a body (each body also has a frame of its own name).
struct Frame {
  std::string name;
  std::size_t body = 0;
  Se3 placement;  ///< in the body frame
};

class ModelBuilder;

class Model {
 public:
  std::string name;

  int nq = 0;
  int nv = 0;
  std::size_t nbodies = 1;  ///< with the world (body 0)
  Vec3 gravity_m_s2{0.0, 0.0, -9.81};

  // per body / joint i (index 0 = world, unused joint)
  std::array<std::size_t, kMaxBodies> parent{};
  std::array<JointType, kMaxBodies> joint_type{};
  std::array<Se3, kMaxBodies> joint_placement{};
  std::array<Vec3, kMaxBodies> axis{};
  std::array<int, kMaxBodies> idx_q{};  ///< first q coordinate of joint i
  std::array<int, kMaxBodies> idx_v{};  ///< first v coordinate of joint i
  std::array<JointLimits, kMaxBodies> limits{};
  std::array<Inertial, kMaxBodies> inertial{};

  std::vector<std::string> body_names;               ///< setup only (lookups, reports)
  std::vector<std::string> joint_names;              ///< joint i's name; [0] = "universe"
  std::vector<Frame> frames;                         ///< in creation order; frames[0] is "world"
  std::array<std::size_t, kMaxBodies> body_frame{};  ///< the frame named after body i
  std::vector<CollisionShape> shapes;

  /// Index of a body, joint or frame by name. Setup only.
  std::optional<std::size_t> findBody(std::string_view n) const noexcept;
  std::optional<std::size_t> findJoint(std::string_view n) const noexcept;
  std::optional<std::size_t> findFrame(std::string_view n) const noexcept;

  std::size_t njoints() const noexcept { return nbodies; }
  std::size_t nframes() const noexcept { return frames.size(); }

  /// Total mass [kg].
  double totalMass() const noexcept;

  /// The zero configuration: angles 0, identity rotations. RT-safe.
  void neutral(ConfigVector& q) const noexcept;
  ConfigVector neutral() const noexcept {
    ConfigVector q;
    neutral(q);
    return q;
  }

 private:
  friend class ModelBuilder;
};

/// Builds a Model body by body; build() validates. Setup only.
class ModelBuilder {
 public:
  explicit ModelBuilder(std::string model_name = "model");

  /// Adds body `body_name` under `parent` (a body index, 0 = world) through a joint.
  /// `axis` is normalised (revolute/prismatic); it must not be zero. Returns the
  /// new body's index, or an error naming the joint.
  Expected<std::size_t> addJoint(std::string joint_name, JointType type, std::size_t parent,
                                 const Se3& placement, const Vec3& axis, std::string body_name,
                                 const JointLimits& limits = {}, const Inertial& inertial = {});
  /// Adds a frame fixed to a body.
  Expected<std::size_t> addFrame(std::string frame_name, std::size_t body, const Se3& placement);
  /// Adds a collision shape to a body.
  Expected<void> addShape(CollisionShape shape);
  void setGravity(const Vec3& g_m_s2) { model_.gravity_m_s2 = g_m_s2; }

  std::size_t bodyCount() const noexcept { return model_.nbodies; }
  const Model& peek() const noexcept { return model_; }

  /// Returns the model. Each add*() already checked its part (capacities, finite
  /// and consistent limits, masses >= 0, inertias symmetric PSD, unique names,
  /// rigid placements); build() checks what concerns the whole.
  Expected<Model> build() &&;

 private:
  Model model_;
  std::string error_;  // first error seen while adding, reported again by build()
};

}  // namespace hc::sim
