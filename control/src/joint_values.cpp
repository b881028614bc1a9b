#include "hc/control/joint_values.hpp"

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <optional>

namespace hc::control {

Expected<sim::ConfigVector> applyJointValues(const sim::Model& model,
                                             std::span<const NamedJointValue> values,
                                             sim::ConfigVector q, const std::string& what) {
  if (q.size() != model.nq) {
    return fail(StatusCode::kInvalidArgument,
                what + ": the configuration has " + std::to_string(q.size()) + " values, model '" +
                    model.name + "' has nq = " + std::to_string(model.nq));
  }
  for (const NamedJointValue& jv : values) {
    const std::string who = what + "." + jv.joint + ": ";
    const std::optional<std::size_t> j = model.findJoint(jv.joint);
    if (!j || *j == 0) {
      return fail(StatusCode::kInvalidArgument,
                  who + "no joint '" + jv.joint + "' in model '" + model.name + "'");
    }
    const sim::JointType type = model.joint_type[*j];
    const int nq = sim::jointNq(type);
    if (nq == 0) {
      return fail(StatusCode::kInvalidArgument,
                  who + "'" + jv.joint + "' is a fixed joint: it has no coordinates");
    }
    if (jv.q.size() != static_cast<std::size_t>(nq)) {
      const char* layout = type == sim::JointType::kSpherical ? " (a quaternion [x, y, z, w])"
                           : type == sim::JointType::kFree
                               ? " ([x, y, z, qx, qy, qz, qw]: position [m], quaternion)"
                           : type == sim::JointType::kPrismatic ? " (a displacement [m])"
                                                                : " (an angle [rad])";
      return fail(StatusCode::kInvalidArgument, who + "a " + sim::jointTypeName(type) +
                                                    " joint takes " + std::to_string(nq) +
                                                    (nq == 1 ? " value" : " values") + layout +
                                                    ", got " + std::to_string(jv.q.size()));
    }
    for (double v : jv.q) {
      if (!std::isfinite(v)) {
        return fail(StatusCode::kInvalidArgument, who + "the values must be finite");
      }
    }
    const int i0 = model.idx_q[*j];
    for (int k = 0; k < nq; ++k) q[i0 + k] = jv.q[static_cast<std::size_t>(k)];
    const int quat = type == sim::JointType::kSpherical ? i0
                     : type == sim::JointType::kFree    ? i0 + 3
                                                        : -1;
    if (quat >= 0) {
      const double norm = q.segment<4>(quat).norm();
      if (!(norm > 1e-9)) {
        char n[32];
        std::snprintf(n, sizeof n, "%g", norm);
        return fail(StatusCode::kInvalidArgument, who + "the quaternion [x, y, z, w] has norm " +
                                                      n + ": it cannot be normalised");
      }
      q.segment<4>(quat) /= norm;
    }
  }
  return q;
}

}  // namespace hc::control
