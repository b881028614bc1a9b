#pragma once
/// Joint values by name (NamedJointValue) applied to a configuration: one
/// implementation for every place that names joints — the controller's rest
/// posture, a scene's or a coupling scene's start posture. Setup only.

#include <span>
#include <string>

#include "hc/control/controller.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::control {

/// `base` (a configuration of `model`, nq values) with each named joint's values
/// written at its coordinates: one value for a revolute [rad] or prismatic [m]
/// joint, a quaternion [x, y, z, w] for a spherical one, [x, y, z, qx, qy, qz, qw]
/// (position [m], quaternion) for the free root. Quaternions are normalised; one
/// of (near) zero norm is refused, as are a joint the model lacks (or the
/// universe), a fixed joint, a wrong count and a non-finite value. Errors
/// (kInvalidArgument) read "<what>.<joint>: ..." (e.g. "scene.yaml: initial.r_elbw:
/// no joint 'r_elbw' in model 'humanoid'"). A joint named twice: the last wins.
Expected<sim::ConfigVector> applyJointValues(const sim::Model& model,
                                             std::span<const NamedJointValue> values,
                                             sim::ConfigVector base, const std::string& what);

}  // namespace hc::control
