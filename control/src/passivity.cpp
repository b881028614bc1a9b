#include "hc/control/passivity.hpp"

#include <Eigen/Cholesky>

namespace hc::control {

namespace {

using RowBlock = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDof)>;

// Πᵀ = I − Bᵀ (A Bᵀ + ε I)⁻¹ A with A = J B_a⁻¹ (6 × n): both projectors onto
// Ker(A); B = A is the orthogonal one, B = J the B_a-weighted one
void projectorOntoKernel(const RowBlock& A, const RowBlock& B, double damping,
                         sim::TangentMatrix& Pt) noexcept {
  sim::Mat6 G;
  G.noalias() = A * B.transpose();
  G.diagonal().array() += damping;
  const Eigen::LDLT<sim::Mat6> ldlt(G);
  const RowBlock X = ldlt.solve(A);
  Pt.setIdentity(A.cols(), A.cols());
  Pt.noalias() -= B.transpose() * X;
}

}  // namespace

void nullSpaceProjector(const sim::Jacobian& J, const sim::TangentMatrix& Ba_inv, double damping,
                        sim::TangentMatrix& Pt) noexcept {
  RowBlock A;
  A.noalias() = J * Ba_inv;
  projectorOntoKernel(A, A, damping, Pt);
}

void weightedNullSpaceProjector(const sim::Jacobian& J, const sim::TangentMatrix& Ba_inv,
                                double damping, sim::TangentMatrix& Pt) noexcept {
  RowBlock A;
  A.noalias() = J * Ba_inv;
  projectorOntoKernel(A, J, damping, Pt);
}

}  // namespace hc::control
