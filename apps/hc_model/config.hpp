#pragma once
/// The model-dependent arguments of `hc-model fk`: the joint values of --q (a JSON
/// object) turned into a configuration vector, and the frame names of --frames
/// turned into frame indices. Every problem is a kInvalidArgument error that names
/// the option and the culprit (joint, frame, value); nothing is ignored. Setup only.

#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::inspect {

struct Configuration {
  sim::ConfigVector q;             ///< size nq, quaternions unit
  std::vector<std::string> notes;  ///< e.g. a value beyond a joint's position limits
};

// Ranges of --q values, checked on the values given (before any rotation or
// normalisation is derived from them).
inline constexpr double kMaxRotationVectorRad = 1e6;  ///< |rotation vector| [rad]
/// The least quaternion norm: the smallest normal double. Below it the components
/// are subnormal and lose their precision ([0, 0, 1e-320, 1e-320] is 0.7072 after
/// normalising, not 0.7071); a norm of 1e-300 normalises as well as 1.
inline constexpr double kMinQuaternionNorm = std::numeric_limits<double>::min();
inline constexpr double kMaxJointValue = 1e6;  ///< |revolute| [rad], |prismatic|, |free xyz| [m]

/// Parses `json_text`, an object {"joint": value, ...}, into a full configuration:
///   revolute, prismatic  a number [rad], [m]
///   spherical            [x, y, z, w] (quaternion, normalised; zero is an error) or
///                        [rx, ry, rz] (rotation vector [rad], via hc::sim::expQuat)
///   free                 [x, y, z, qx, qy, qz, qw] or [x, y, z, rx, ry, rz]
/// Joints not named are at zero (identity rotations). Errors: malformed JSON (with
/// its line and column), not an object, a key given twice, an unknown joint, a fixed
/// joint given a value, a value of the wrong shape, a number that is not finite, a
/// value beyond kMaxJointValue, a rotation vector beyond kMaxRotationVectorRad, a
/// quaternion of norm below kMinQuaternionNorm.
Expected<Configuration> parseConfiguration(const sim::Model& model, std::string_view json_text);

/// The indices of the frames `names` (in that order); empty `names`: every frame of
/// the model, in its order. An unknown name is an error naming it.
Expected<std::vector<std::size_t>> resolveFrames(const sim::Model& model,
                                                 const std::vector<std::string>& names);

}  // namespace hc::inspect
