#include "hc/sim/lie.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "alloc_guard.hpp"

namespace hc::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

Vec3 randomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// rotation vectors over the whole range, with extra weight near 0 and near π
Vec3 randomRotVec(std::mt19937_64& rng, int i) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double theta;
  switch (i % 4) {
    case 0:
      theta = std::pow(10.0, -9.0 + 8.0 * u(rng));  // 1e-9 .. 0.1
      break;
    case 1:
      theta = kPi - std::pow(10.0, -9.0 + 8.0 * u(rng));  // within 0.1 of π
      break;
    default:
      theta = kPi * u(rng);
  }
  return theta * randomUnit(rng);
}

Vec6 randomTwist(std::mt19937_64& rng, int i) {
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Vec6 xi;
  xi.head<3>() = Vec3(u(rng), u(rng), u(rng));
  xi.tail<3>() = randomRotVec(rng, i);
  return xi;
}

TEST(So3, HatVeeAndRodriguesAgainstTheMatrixExponential) {
  std::mt19937_64 rng(1);
  for (int i = 0; i < 400; ++i) {
    const Vec3 w = randomRotVec(rng, i);
    EXPECT_TRUE(vee(hat(w)).isApprox(w, 1e-15) || w.norm() < 1e-300);
    const Mat3 ref = hat(w).exp();  // a second algorithm: Padé / scaling-squaring
    EXPECT_LT((expSo3(w) - ref).cwiseAbs().maxCoeff(), 1e-13) << w.transpose();
    EXPECT_LT((expQuat(w).toRotationMatrix() - ref).cwiseAbs().maxCoeff(), 1e-13);
  }
}

TEST(So3, ExpLogRoundTripsNearZeroAndNearPi) {
  std::mt19937_64 rng(2);
  for (int i = 0; i < 4000; ++i) {
    const Vec3 w = randomRotVec(rng, i);
    const Mat3 R = expSo3(w);
    const Vec3 w2 = logSo3(R);
    // exp(log(R)) = R always
    EXPECT_LT((expSo3(w2) - R).cwiseAbs().maxCoeff(), 1e-12) << "theta " << w.norm();
    // log(exp(w)) = w below π (at π both ±w are right)
    if (w.norm() < kPi - 1e-6) {
      EXPECT_LT((w2 - w).norm(), 1e-9 * (1.0 + 1.0 / (kPi - w.norm()))) << "theta " << w.norm();
    }
    EXPECT_LE(w2.norm(), kPi + 1e-12);
  }
  EXPECT_EQ(logSo3(Mat3::Identity()).norm(), 0.0);
  const Vec3 half_turn = logSo3(expSo3(Vec3(0, 0, kPi)));
  EXPECT_NEAR(half_turn.norm(), kPi, 1e-12);
  EXPECT_NEAR(std::abs(half_turn.z()), kPi, 1e-12);
}

// d/dε log(Exp(x + εδ) Exp(x)⁻¹) at 0 = J_l(x) δ, by central differences
TEST(So3, LeftAndRightJacobiansMatchFiniteDifferences) {
  std::mt19937_64 rng(3);
  const double eps = 1e-6;
  for (int i = 0; i < 300; ++i) {
    Vec3 x = randomRotVec(rng, i);
    if (x.norm() > 3.0) x *= 3.0 / x.norm();  // keep x ± εδ on one side of π
    const Vec3 d = randomUnit(rng);
    const Mat3 R = expSo3(x);
    const Vec3 fd_l = (logSo3(expSo3(x + eps * d) * R.transpose()) -
                       logSo3(expSo3(x - eps * d) * R.transpose())) /
                      (2 * eps);
    const Vec3 fd_r = (logSo3(R.transpose() * expSo3(x + eps * d)) -
                       logSo3(R.transpose() * expSo3(x - eps * d))) /
                      (2 * eps);
    EXPECT_LT((leftJacobianSo3(x) * d - fd_l).norm(), 1e-7) << x.transpose();
    EXPECT_LT((rightJacobianSo3(x) * d - fd_r).norm(), 1e-7) << x.transpose();
  }
}

TEST(So3, JacobianTimesInverseIsIdentity) {
  std::mt19937_64 rng(4);
  for (int i = 0; i < 1000; ++i) {
    Vec3 x = randomRotVec(rng, i);
    if (x.norm() > 3.0) x *= 3.0 / x.norm();  // J_l⁻¹ is singular at 2π only, stay well below
    EXPECT_LT((leftJacobianSo3(x) * leftJacobianInverseSo3(x) - Mat3::Identity()).norm(), 1e-12);
    EXPECT_LT((rightJacobianSo3(x) * rightJacobianInverseSo3(x) - Mat3::Identity()).norm(), 1e-12);
  }
}

Eigen::Matrix4d toMatrix(const Se3& M) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = M.R;
  T.topRightCorner<3, 1>() = M.p;
  return T;
}

TEST(Se3, ExpAgainstTheMatrixExponentialAndLogRoundTrip) {
  std::mt19937_64 rng(5);
  for (int i = 0; i < 400; ++i) {
    const Vec6 xi = randomTwist(rng, i);
    const Eigen::Matrix4d ref = hatSe3(xi).exp();
    EXPECT_LT((toMatrix(expSe3(xi)) - ref).cwiseAbs().maxCoeff(), 1e-11) << xi.transpose();
    if (xi.tail<3>().norm() < kPi - 1e-3) {
      EXPECT_LT((logSe3(expSe3(xi)) - xi).norm(), 1e-9) << xi.transpose();
    }
    const Se3 M = expSe3(xi);
    EXPECT_TRUE(expSe3(logSe3(M)).isApprox(M, 1e-10));
  }
}

TEST(Se3, AdjointConjugatesTwistsAndAdIsTheBracket) {
  std::mt19937_64 rng(6);
  for (int i = 0; i < 200; ++i) {
    const Se3 M = expSe3(randomTwist(rng, i + 2));
    const Vec6 xi = 0.3 * randomTwist(rng, i + 3);
    // M Exp(ξ) M⁻¹ = Exp(Ad_M ξ)
    EXPECT_TRUE((M * expSe3(xi) * M.inverse()).isApprox(expSe3(adjoint(M) * xi), 1e-10));
    // [ξ₁, ξ₂]^ = ξ̂₁ξ̂₂ − ξ̂₂ξ̂₁
    const Vec6 a = randomTwist(rng, 2), b = randomTwist(rng, 3);
    const Eigen::Matrix4d br = hatSe3(a) * hatSe3(b) - hatSe3(b) * hatSe3(a);
    EXPECT_LT((hatSe3(adSe3(a) * b) - br).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Se3, LeftAndRightJacobiansMatchFiniteDifferences) {
  std::mt19937_64 rng(7);
  const double eps = 1e-6;
  for (int i = 0; i < 300; ++i) {
    Vec6 x = randomTwist(rng, i);
    if (x.tail<3>().norm() > 3.0) x.tail<3>() *= 3.0 / x.tail<3>().norm();
    Vec6 d;
    d << randomUnit(rng), randomUnit(rng);
    const Se3 Mi = expSe3(x).inverse();
    const Vec6 fd_l =
        (logSe3(expSe3(x + eps * d) * Mi) - logSe3(expSe3(x - eps * d) * Mi)) / (2 * eps);
    const Vec6 fd_r =
        (logSe3(Mi * expSe3(x + eps * d)) - logSe3(Mi * expSe3(x - eps * d))) / (2 * eps);
    EXPECT_LT((leftJacobianSe3(x) * d - fd_l).norm(), 1e-6) << x.transpose();
    EXPECT_LT((rightJacobianSe3(x) * d - fd_r).norm(), 1e-6) << x.transpose();
    EXPECT_LT((leftJacobianSe3(x) * leftJacobianInverseSe3(x) - Mat6::Identity()).norm(), 1e-11);
  }
}

TEST(Lie, NoAllocation) {
  std::mt19937_64 rng(8);
  Vec6 acc = Vec6::Zero();
  const Vec6 xi0 = randomTwist(rng, 2);
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 2000; ++i) {
    const Vec6 xi = xi0 * (1.0 + 1e-4 * i);
    const Se3 M = expSe3(xi);
    acc += logSe3(M) + rightJacobianInverseSe3(xi) * xi + adjoint(M) * xi;
    acc.tail<3>() += logSo3(expSo3(xi.tail<3>())) + expQuat(xi.tail<3>()).vec();
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_TRUE(acc.allFinite());
}

}  // namespace
}  // namespace hc::sim
