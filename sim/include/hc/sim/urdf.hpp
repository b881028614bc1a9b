#pragma once
/// URDF loading (setup only): reads a URDF file or string into a validated Model.
///
/// Supported: <robot name>; <link> with <inertial> (<origin xyz rpy>, <mass value>,
/// <inertia ixx ixy ixz iyy iyz izz>) and any number of <collision> (<origin>,
/// <geometry> box | cylinder | sphere | capsule); <joint name type> with <parent
/// link>, <child link>, <origin xyz rpy>, <axis xyz> (default 1 0 0), <limit lower
/// upper velocity effort>. <visual>, <material>, <dynamics>, <mimic>, <gazebo>,
/// <transmission> and other elements are ignored.
///
///   revolute    -> JointType::kRevolute, <limit lower upper> required (has_position)
///   continuous  -> JointType::kRevolute without position limits
///   prismatic   -> JointType::kPrismatic, <limit lower upper> required
///   fixed       -> JointType::kFixed (kept as a body: nq = nv = 0)
///   floating    -> JointType::kFree
///   planar      -> error (unsupported)
///
/// rpy is fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll). The inertial
/// origin's rotation turns the inertia tensor into the link frame (I_link = R I Rᵀ);
/// its xyz is the centre of mass.
///
/// Extensions (the file stays valid URDF; other tools ignore them, see
/// sim/models/README.md):
///  - <capsule radius length/> (also <drake:capsule>) inside <geometry>: a capsule
///    along z of the collision origin; length is the distance between the cap centres.
///  - <hc_spherical name joints="a b c" max_angle/> under <robot>: three revolute or
///    continuous joints a, b, c forming a chain parent -> link_a -> link_b -> child,
///    b's and c's origins identity, axes mutually orthogonal, link_a and link_b
///    massless without collisions, are replaced by one spherical joint `name` from a's
///    parent to c's child at a's origin. max_angle [rad] (default 0 = unlimited) becomes
///    JointLimits::max_angle_rad; velocity and effort are the smallest nonzero ones of
///    the three joints.
///
/// Bodies are added depth-first from the root link (the one link that is no joint's
/// child), children in file order. The root hangs from the world by a joint named
/// "root_joint": free if UrdfOptions::free_floating_root, else fixed. A root link
/// named "world" is the world itself (body 0): its children hang from body 0 and its
/// collisions are static shapes of body 0.
///
/// Errors name the source, the line and the element, e.g.
///   "arm.urdf:12: <joint name="elbow">: <axis xyz="0 0 0">: the axis has zero length"
/// and no Model is returned.

#include <cstddef>
#include <string>

#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::sim {

// What a URDF file may hold, checked on the values as written (before scaling) so
// that everything derived from them (scaled lengths, masses × s³, inertias × s⁵,
// efforts × s⁴, forward kinematics over every body) stays finite. A value beyond
// is an error naming the element, the attribute and the line.
inline constexpr double kUrdfMinScale = 1e-3;    ///< UrdfOptions::scale, at least
inline constexpr double kUrdfMaxScale = 1e3;     ///< ... and at most
inline constexpr double kUrdfMaxLengthM = 1e4;   ///< |origin xyz|, sizes, radii, lengths [m]
inline constexpr double kUrdfMaxMassKg = 1e6;    ///< <mass value> [kg]
inline constexpr double kUrdfMaxInertia = 1e6;   ///< |<inertia> entries| [kg·m²]
inline constexpr double kUrdfMaxLimit = 1e9;     ///< |lower|, |upper| [rad, m], velocity, effort
inline constexpr double kUrdfMaxAngleRad = 1e6;  ///< |rpy| [rad]
/// The most a URDF file may hold: 16 MiB (regular files only; see loadUrdfFile).
inline constexpr std::size_t kUrdfMaxFileBytes = std::size_t{16} << 20;

struct UrdfOptions {
  /// Puts a free (SE(3)) joint named "root_joint" between the world and the root link
  /// (else the root link is fixed to the world at the origin).
  bool free_floating_root = false;
  /// Geometric scale s in [kUrdfMinScale, kUrdfMaxScale], time unscaled: lengths (origins, centres
  /// of mass, collision sizes, prismatic limits) x s, masses x s³, inertias x s⁵, revolute angle
  /// limits unchanged, prismatic velocity limits x s (revolute: unchanged), efforts: torques x s⁴
  /// (mass · g · length), forces x s³ (mass · g).
  double scale = 1.0;
};

/// Loads the URDF file at `path`: a regular file (not a directory, FIFO or device:
/// checked before it is opened, and on the opened file, which is opened
/// non-blocking) of at most kUrdfMaxFileBytes. Setup only.
Expected<Model> loadUrdfFile(const std::string& path, const UrdfOptions& options = {});

/// Loads URDF text; `source_name` stands for the file in error messages. Setup only.
Expected<Model> loadUrdfString(const std::string& xml, const std::string& source_name,
                               const UrdfOptions& options = {});

}  // namespace hc::sim
