#include "hc/sim/dynamics.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <random>

#include "alloc_guard.hpp"
#include "test_models.hpp"

namespace hc::sim {
namespace {

TEST(Dynamics, DampingMatrixIsBlockDiagonalAndSpd) {
  const Model m = simtest::makeTree();
  DynamicsConfig c;
  c.overrides.push_back({"hinge", 7.0, {}});
  c.overrides.push_back({"ball", 0.0, {3, 1, 0, 1, 3, 0, 0, 0, 2}});
  auto dm = DynamicsModel::create(m, c);
  ASSERT_TRUE(dm) << dm.error().message;
  const TangentMatrix& B = dm->dampingMatrix();
  EXPECT_EQ(B.rows(), m.nv);
  EXPECT_EQ(B(0, 0), c.free_linear_n_s_per_m);
  EXPECT_EQ(B(5, 5), c.free_angular_nm_s_per_rad);
  EXPECT_EQ(B(6, 7), 1.0);  // the ball's block
  EXPECT_EQ(B(9, 9), 7.0);  // hinge: v index 9, after root (6) and ball (3)
  EXPECT_EQ(B(0, 6), 0.0);
  EXPECT_TRUE((B - B.transpose()).isZero());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<TangentMatrix>(B).eigenvalues().minCoeff(), 0.0);
}

TEST(Dynamics, RejectsBadDamping) {
  const Model m = simtest::makeTree();
  DynamicsConfig c;
  c.overrides.push_back({"nope", 1.0, {}});
  auto r = DynamicsModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("'nope': no such joint"), std::string::npos);
  c.overrides = {{"ball", 0.0, {1, 2, 3}}};
  EXPECT_FALSE(DynamicsModel::create(m, c));
  c.overrides = {{"ball", 0.0, {1, 0, 0, 0, -1, 0, 0, 0, 1}}};  // not definite
  r = DynamicsModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("positive definite"), std::string::npos);
  c.overrides.clear();
  c.revolute_nm_s_per_rad = 0.0;
  EXPECT_FALSE(DynamicsModel::create(m, c));
}

TEST(Dynamics, VelocitySolvesEquationTwo) {
  const Model m = simtest::makeTree();
  std::mt19937_64 rng(21);
  for (bool gravity : {false, true}) {
    DynamicsConfig c;
    c.gravity = gravity;
    const DynamicsModel dm = DynamicsModel::create(m, c).value();
    Data d(m);
    DynamicsData dd(m, dm);
    TangentVector qdot, G;
    for (int trial = 0; trial < 20; ++trial) {
      const ConfigVector q = simtest::randomConfig(m, rng);
      const TangentVector tau = simtest::randomTangent(m, rng, 10.0);
      ASSERT_TRUE(solveVelocity(m, dm, d, dd, q, tau, qdot).isOk());
      computeGeneralizedGravity(m, d, q, G);
      const TangentVector residual =
          dm.dampingMatrix() * qdot - tau + (gravity ? G : TangentVector::Zero(m.nv));
      EXPECT_LT(residual.norm(), 1e-10);
    }
  }
}

TEST(Dynamics, SpdSolveOfTheControllerMatrixAndRefusal) {
  const Model m = simtest::makeTree();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  Data d(m);
  DynamicsData dd(m, dm);
  std::mt19937_64 rng(22);
  const ConfigVector q = simtest::randomConfig(m, rng);
  forwardKinematics(m, d, q);
  Jacobian J;
  computeFrameJacobian(m, d, *m.findFrame("tip"), J);
  // H = B_a + Jᵀ B_c J (eq. 10)
  const Mat6 Bc = 30.0 * Mat6::Identity();
  TangentMatrix H = dm.dampingMatrix();
  H.noalias() += J.transpose() * Bc * J;
  const TangentVector b = simtest::randomTangent(m, rng, 5.0);
  TangentVector x;
  ASSERT_TRUE(solveSpd(dd, H, b, x).isOk());
  EXPECT_LT((H * x - b).norm(), 1e-10);
  // an indefinite matrix is refused and x is left as it was
  TangentMatrix bad = H;
  bad(3, 3) = -5.0;
  const TangentVector before = x;
  EXPECT_EQ(solveSpd(dd, bad, b, x).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(x, before);
  bad = H;
  bad(0, 0) = std::nan("");
  EXPECT_EQ(solveSpd(dd, bad, b, x).code(), StatusCode::kInvalidArgument);
}

TEST(Dynamics, SolvesDoNotAllocate) {
  const Model m = simtest::makeTree();
  DynamicsConfig c;
  c.gravity = true;
  const DynamicsModel dm = DynamicsModel::create(m, c).value();
  Data d(m);
  DynamicsData dd(m, dm);
  std::mt19937_64 rng(23);
  const ConfigVector q = simtest::randomConfig(m, rng);
  const TangentVector tau = simtest::randomTangent(m, rng, 10.0);
  TangentVector qdot(m.nv), x(m.nv);
  Jacobian J(6, m.nv);
  TangentMatrix H(m.nv, m.nv);
  const Mat6 Bc = 30.0 * Mat6::Identity();
  double acc = 0;
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 1000; ++i) {
    (void)solveVelocity(m, dm, d, dd, q, tau, qdot);
    computeFrameJacobian(m, d, *&m.body_frame[3], J);
    H = dm.dampingMatrix();
    H.noalias() += J.transpose() * Bc * J;
    (void)solveSpd(dd, H, tau, x);
    acc += qdot.sum() + x.sum();
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
}  // namespace hc::sim
