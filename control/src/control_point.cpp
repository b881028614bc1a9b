#include "hc/control/control_point.hpp"

#include <Eigen/Eigenvalues>
#include <utility>

namespace hc::control {

ControlPointConfig ControlPointConfig::diagonal(std::string name, std::string frame,
                                                double k_n_per_m, double b_n_s_per_m,
                                                double k_nm_per_rad, double b_nm_s_per_rad) {
  ControlPointConfig c;
  c.name = std::move(name);
  c.frame = std::move(frame);
  c.stiffness.diagonal() << k_n_per_m, k_n_per_m, k_n_per_m, k_nm_per_rad, k_nm_per_rad,
      k_nm_per_rad;
  c.damping.diagonal() << b_n_s_per_m, b_n_s_per_m, b_n_s_per_m, b_nm_s_per_rad, b_nm_s_per_rad,
      b_nm_s_per_rad;
  return c;
}

namespace {
Expected<void> checkSpd(const Mat6& M, const std::string& what) {
  if (!M.allFinite()) return fail(StatusCode::kInvalidArgument, what + " is not finite");
  if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1.0 + M.cwiseAbs().maxCoeff())) {
    return fail(StatusCode::kInvalidArgument, what + " is not symmetric");
  }
  const double min_eig = Eigen::SelfAdjointEigenSolver<Mat6>(M).eigenvalues().minCoeff();
  if (!(min_eig > 0.0)) {
    return fail(
        StatusCode::kInvalidArgument,
        what + " is not positive definite (smallest eigenvalue " + std::to_string(min_eig) + ")");
  }
  return {};
}
}  // namespace

Expected<void> validateGains(const ControlPointConfig& c) {
  const std::string who = "control point '" + c.name + "': ";
  if (auto r = checkSpd(c.stiffness, who + "stiffness K"); !r) return r;
  if (auto r = checkSpd(c.damping, who + "damping B_c"); !r) return r;
  return {};
}

Vec6 poseError(const Se3& x, const Se3& x_d) noexcept {
  Vec6 e;
  e.head<3>() = x_d.p - x.p;
  e.tail<3>() = sim::logSo3(x_d.R * x.R.transpose());
  return e;
}

double springEnergy(const Mat6& K, const Vec6& e) noexcept { return 0.5 * e.dot(K * e); }

}  // namespace hc::control
