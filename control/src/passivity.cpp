#include "hc/control/passivity.hpp"

#include <Eigen/Cholesky>

namespace hc::control {

void nullSpaceProjector(const sim::Jacobian& J, const sim::TangentMatrix& Ba_inv, double damping,
                        sim::TangentMatrix& Pt) noexcept {
  const Eigen::Index n = J.cols();
  // A = J B_a⁻¹ (6 × n), A⁺A = Aᵀ (A Aᵀ + ε I)⁻¹ A
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDof)> A;
  A.noalias() = J * Ba_inv;
  sim::Mat6 G;
  G.noalias() = A * A.transpose();
  G.diagonal().array() += damping;
  const Eigen::LDLT<sim::Mat6> ldlt(G);
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDof)> X = ldlt.solve(A);
  Pt.setIdentity(n, n);
  Pt.noalias() -= A.transpose() * X;
}

void weightedNullSpaceProjector(const sim::Jacobian& J, const sim::TangentMatrix& Ba_inv,
                                double damping, sim::TangentMatrix& Pt) noexcept {
  const Eigen::Index n = J.cols();
  // A = J B_a⁻¹ (6 × n), Πᵀ = I − Jᵀ (A Jᵀ + ε I)⁻¹ A
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDof)> A;
  A.noalias() = J * Ba_inv;
  sim::Mat6 G;
  G.noalias() = A * J.transpose();
  G.diagonal().array() += damping;
  const Eigen::LDLT<sim::Mat6> ldlt(G);
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDof)> X = ldlt.solve(A);
  Pt.setIdentity(n, n);
  Pt.noalias() -= J.transpose() * X;
}

}  // namespace hc::control
