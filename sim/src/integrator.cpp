#include "hc/sim/integrator.hpp"

#include <string>

namespace hc::sim {

const char* integratorName(IntegratorKind k) noexcept {
  switch (k) {
    case IntegratorKind::kLieEuler:
      return "lie_euler";
    case IntegratorKind::kRkmk2:
      return "rkmk2";
    case IntegratorKind::kRkmk4:
      return "rkmk4";
  }
  return "unknown";
}

Expected<IntegratorKind> parseIntegrator(std::string_view name) {
  for (IntegratorKind k :
       {IntegratorKind::kLieEuler, IntegratorKind::kRkmk2, IntegratorKind::kRkmk4}) {
    if (name == integratorName(k)) return k;
  }
  return fail(StatusCode::kInvalidArgument,
              "unknown integrator '" + std::string(name) + "' (choose lie_euler, rkmk2 or rkmk4)");
}

IntegratorData::IntegratorData(const Model& model) {
  q_stage.setZero(model.nq);
  for (TangentVector* v : {&k1, &k2, &k3, &k4, &f, &u}) v->setZero(model.nv);
}

void dexpInvRight(const Model& model, const TangentVector& u, const TangentVector& w,
                  TangentVector& out) noexcept {
  out = w;
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    const int iv = model.idx_v[i];
    switch (model.joint_type[i]) {
      case JointType::kSpherical:
        out.segment<3>(iv) = rightJacobianInverseSo3(u.segment<3>(iv)) * w.segment<3>(iv);
        break;
      case JointType::kFree:
        out.segment<6>(iv) = rightJacobianInverseSe3(u.segment<6>(iv)) * w.segment<6>(iv);
        break;
      default:
        break;
    }
  }
}

}  // namespace hc::sim
