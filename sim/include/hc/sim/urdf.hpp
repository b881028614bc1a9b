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

#include <string>

#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::sim {

struct UrdfOptions {
  /// Puts a free (SE(3)) joint named "root_joint" between the world and the root link
  /// (else the root link is fixed to the world at the origin).
  bool free_floating_root = false;
  /// Geometric scale s > 0, time unscaled: lengths (origins, centres of mass,
  /// collision sizes, prismatic limits) x s, masses x s³, inertias x s⁵, revolute
  /// angle limits unchanged, prismatic velocity limits x s (revolute: unchanged),
  /// efforts: torques x s⁴ (mass · g · length), forces x s³ (mass · g).
  double scale = 1.0;
};

/// Loads the URDF file at `path`. Setup only.
Expected<Model> loadUrdfFile(const std::string& path, const UrdfOptions& options = {});

/// Loads URDF text; `source_name` stands for the file in error messages. Setup only.
Expected<Model> loadUrdfString(const std::string& xml, const std::string& source_name,
                               const UrdfOptions& options = {});

}  // namespace hc::sim
