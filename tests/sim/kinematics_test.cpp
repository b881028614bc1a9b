#include "hc/sim/kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "alloc_guard.hpp"
#include "test_models.hpp"

namespace hc::sim {
namespace {

using simtest::makeTree;

TEST(Model, CoordinatesAndNames) {
  const Model m = makeTree();
  EXPECT_EQ(m.nq, 18);
  EXPECT_EQ(m.nv, 15);
  EXPECT_EQ(m.nbodies, 8u);
  EXPECT_EQ(m.idx_q[*m.findJoint("ball")], 7);
  EXPECT_EQ(m.idx_v[*m.findJoint("ball")], 6);
  ASSERT_TRUE(m.findFrame("tip"));
  EXPECT_FALSE(m.findFrame("nope"));
  EXPECT_NEAR(m.totalMass(), 15.6, 1e-12);
  const ConfigVector q0 = m.neutral();
  EXPECT_EQ(q0[6], 1.0);   // root quaternion w
  EXPECT_EQ(q0[10], 1.0);  // ball quaternion w
}

TEST(ModelBuilder, RejectsBadJoints) {
  ModelBuilder b("bad");
  EXPECT_FALSE(b.addJoint("j", JointType::kRevolute, 0, Se3::identity(), Vec3::Zero(), "a"));
  auto zero_axis = b.addJoint("j", JointType::kRevolute, 0, Se3::identity(), Vec3::Zero(), "a");
  ASSERT_FALSE(zero_axis);
  EXPECT_NE(zero_axis.error().message.find("joint 'j': axis has zero length"), std::string::npos);
  Se3 nan_origin;
  nan_origin.p.x() = std::nan("");
  EXPECT_FALSE(b.addJoint("j", JointType::kRevolute, 0, nan_origin, Vec3::UnitZ(), "a"));
  EXPECT_FALSE(b.addJoint("j", JointType::kRevolute, 5, Se3::identity(), Vec3::UnitZ(), "a"));
  JointLimits bad;
  bad.has_position = true;
  bad.lower = 1;
  bad.upper = -1;
  EXPECT_FALSE(b.addJoint("j", JointType::kRevolute, 0, Se3::identity(), Vec3::UnitZ(), "a", bad));
  ASSERT_TRUE(b.addJoint("j", JointType::kRevolute, 0, Se3::identity(), Vec3::UnitZ(), "a"));
  EXPECT_FALSE(b.addJoint("j", JointType::kRevolute, 1, Se3::identity(), Vec3::UnitZ(), "b"));
  EXPECT_FALSE(b.addJoint("k", JointType::kRevolute, 1, Se3::identity(), Vec3::UnitZ(), "a"));
  Inertial neg;
  neg.mass_kg = -1;
  EXPECT_FALSE(
      b.addJoint("k", JointType::kRevolute, 1, Se3::identity(), Vec3::UnitZ(), "b", {}, neg));
}

TEST(ModelBuilder, RefusesMoreBodiesThanTheCapacity) {
  ModelBuilder b("chain");
  std::size_t parent = 0;
  for (std::size_t i = 1; i < kMaxBodies; ++i) {
    // (appending, not operator+: g++ 12's -Wrestrict false positive on "j" + to_string)
    std::string jn = "j", bn = "b";
    jn += std::to_string(i);
    bn += std::to_string(i);
    auto r =
        b.addJoint(jn, JointType::kRevolute, parent, simtest::pose(0, 0, 0.1), Vec3::UnitY(), bn);
    ASSERT_TRUE(r);
    parent = *r;
  }
  auto over =
      b.addJoint("one_too_many", JointType::kRevolute, parent, Se3::identity(), Vec3::UnitY(), "x");
  ASSERT_FALSE(over);
  EXPECT_EQ(over.error().code, StatusCode::kCapacityExceeded);
}

TEST(Kinematics, PlanarTwoLinkArmByHand) {
  ModelBuilder b("planar");
  auto l1 = b.addJoint("shoulder", JointType::kRevolute, 0, Se3::identity(), Vec3::UnitZ(), "l1");
  auto l2 =
      b.addJoint("elbow", JointType::kRevolute, *l1, simtest::pose(0.3, 0, 0), Vec3::UnitZ(), "l2");
  ASSERT_TRUE(b.addFrame("hand", *l2, simtest::pose(0.25, 0, 0)));
  const Model m = std::move(b).build().value();
  Data d(m);
  ConfigVector q(2);
  q << 0.4, -0.9;
  forwardKinematics(m, d, q);
  updateFramePlacements(m, d);
  const std::size_t hand = *m.findFrame("hand");
  const Vec3 p = d.oMf[hand].p;
  EXPECT_NEAR(p.x(), 0.3 * std::cos(0.4) + 0.25 * std::cos(-0.5), 1e-15);
  EXPECT_NEAR(p.y(), 0.3 * std::sin(0.4) + 0.25 * std::sin(-0.5), 1e-15);
  Jacobian J;
  computeFrameJacobian(m, d, hand, J);
  // analytic planar Jacobian
  EXPECT_NEAR(J(0, 0), -p.y(), 1e-15);
  EXPECT_NEAR(J(1, 0), p.x(), 1e-15);
  EXPECT_NEAR(J(0, 1), -0.25 * std::sin(-0.5), 1e-15);
  EXPECT_NEAR(J(1, 1), 0.25 * std::cos(-0.5), 1e-15);
  EXPECT_EQ(J(5, 0), 1.0);
  EXPECT_EQ(J(5, 1), 1.0);
}

// The library's Jacobian convention, checked column by column against finite
// differences through integrate(): [linear; angular] in world-aligned axes.
TEST(Kinematics, FrameJacobiansMatchFiniteDifferencesThroughIntegrate) {
  const Model m = makeTree();
  Data d(m);
  std::mt19937_64 rng(11);
  const double eps = 1e-6;
  Jacobian J;
  ConfigVector qp, qm;
  for (int trial = 0; trial < 30; ++trial) {
    const ConfigVector q = simtest::randomConfig(m, rng);
    forwardKinematics(m, d, q);
    for (std::size_t f = 0; f < m.nframes(); ++f) {
      forwardKinematics(m, d, q);
      computeFrameJacobian(m, d, f, J);
      for (int k = 0; k < m.nv; ++k) {
        TangentVector e = TangentVector::Zero(m.nv);
        e[k] = 1.0;
        integrate(m, q, e, eps, qp);
        integrate(m, q, e, -eps, qm);
        forwardKinematics(m, d, qp);
        const Se3 Mp = framePlacement(m, d, f);
        forwardKinematics(m, d, qm);
        const Se3 Mm = framePlacement(m, d, f);
        const Vec3 lin = (Mp.p - Mm.p) / (2 * eps);
        const Vec3 ang = logSo3(Mp.R * Mm.R.transpose()) / (2 * eps);
        ASSERT_LT((J.block<3, 1>(0, k) - lin).norm(), 1e-7)
            << "frame " << m.frames[f].name << " column " << k;
        ASSERT_LT((J.block<3, 1>(3, k) - ang).norm(), 1e-7)
            << "frame " << m.frames[f].name << " column " << k;
      }
    }
  }
}

TEST(Kinematics, FrameVelocityEqualsJacobianTimesV) {
  const Model m = makeTree();
  Data d(m);
  std::mt19937_64 rng(12);
  Jacobian J;
  for (int trial = 0; trial < 50; ++trial) {
    const ConfigVector q = simtest::randomConfig(m, rng);
    const TangentVector v = simtest::randomTangent(m, rng, 2.0);
    forwardKinematics(m, d, q);
    for (std::size_t f = 0; f < m.nframes(); ++f) {
      computeFrameJacobian(m, d, f, J);
      EXPECT_LT((frameVelocity(m, d, f, v) - J * v).norm(), 1e-12);
    }
  }
}

TEST(Manifold, IntegrateAndDifferenceAreInverse) {
  const Model m = makeTree();
  std::mt19937_64 rng(13);
  ConfigVector q1, q2;
  TangentVector dv;
  for (int trial = 0; trial < 200; ++trial) {
    const ConfigVector q0 = simtest::randomConfig(m, rng);
    const TangentVector v = simtest::randomTangent(m, rng, 1.0);  // rotations below π
    integrate(m, q0, v, 1.0, q1);
    difference(m, q0, q1, dv);
    EXPECT_LT((dv - v).norm(), 1e-11);
    // and the other way: any two configurations
    const ConfigVector qb = simtest::randomConfig(m, rng);
    difference(m, q0, qb, dv);
    integrate(m, q0, dv, 1.0, q2);
    TangentVector back;
    difference(m, qb, q2, back);  // zero up to quaternion sign
    EXPECT_LT(back.norm(), 1e-10);
  }
}

TEST(Manifold, IntegrateKeepsQuaternionsUnitAndMayAlias) {
  const Model m = makeTree();
  std::mt19937_64 rng(14);
  ConfigVector q = simtest::randomConfig(m, rng);
  for (int i = 0; i < 100000; ++i) integrate(m, q, simtest::randomTangent(m, rng, 3.0), 1e-2, q);
  for (int at : {3, 7, 14}) {
    EXPECT_NEAR(q.segment<4>(at).norm(), 1.0, 1e-14) << at;
  }
}

TEST(Manifold, FreeJointMovesOnSe3) {
  // the free joint's motion under a constant body twist is exactly Exp(ξt)
  const Model m = makeTree();
  ConfigVector q = m.neutral(), q1;
  TangentVector v = TangentVector::Zero(m.nv);
  v.head<6>() << 0.3, -0.2, 0.5, 0.7, -0.4, 0.9;
  integrate(m, q, v, 2.0, q1);
  Data d(m);
  forwardKinematics(m, d, q1);
  EXPECT_TRUE(d.oMi[1].isApprox(expSe3(2.0 * v.head<6>()), 1e-13));
}

TEST(Gravity, GeneralisedGravityIsTheGradientOfThePotential) {
  const Model m = makeTree();
  Data d(m);
  std::mt19937_64 rng(15);
  const double eps = 1e-6;
  TangentVector G;
  ConfigVector qp, qm;
  for (int trial = 0; trial < 50; ++trial) {
    const ConfigVector q = simtest::randomConfig(m, rng);
    computeGeneralizedGravity(m, d, q, G);
    for (int k = 0; k < m.nv; ++k) {
      TangentVector e = TangentVector::Zero(m.nv);
      e[k] = 1.0;
      integrate(m, q, e, eps, qp);
      integrate(m, q, e, -eps, qm);
      forwardKinematics(m, d, qp);
      const double Vp = gravityPotential(m, d);
      forwardKinematics(m, d, qm);
      const double Vm = gravityPotential(m, d);
      ASSERT_NEAR(G[k], (Vp - Vm) / (2 * eps), 1e-6) << "coordinate " << k;
    }
  }
}

TEST(Gravity, HoldingTheRootAgainstGravityTakesItsWeight) {
  const Model m = makeTree();
  Data d(m);
  TangentVector G;
  computeGeneralizedGravity(m, d, m.neutral(), G);
  // at the neutral pose the free joint's linear part carries the whole weight
  EXPECT_NEAR(G[2], m.totalMass() * 9.81, 1e-9);
  EXPECT_NEAR(G[0], 0.0, 1e-12);
}

TEST(Kinematics, CycleEntryPointsDoNotAllocate) {
  const Model m = makeTree();
  Data d(m);
  std::mt19937_64 rng(16);
  const ConfigVector q0 = simtest::randomConfig(m, rng);
  const TangentVector v = simtest::randomTangent(m, rng);
  ConfigVector q = q0;
  TangentVector dv(m.nv), G(m.nv);
  Jacobian J(6, m.nv);
  Vec6 acc = Vec6::Zero();
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 2000; ++i) {
    forwardKinematics(m, d, q);
    updateFramePlacements(m, d);
    for (std::size_t f = 0; f < m.nframes(); ++f) {
      computeFrameJacobian(m, d, f, J);
      acc += frameVelocity(m, d, f, v) + J * v;
    }
    integrate(m, q, v, 1e-3, q);
    difference(m, q0, q, dv);
    normalizeConfiguration(m, q);
    computeGeneralizedGravity(m, d, q, G);
    acc[0] += gravityPotential(m, d) + G.sum() + dv.sum();
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_TRUE(acc.allFinite());
}

}  // namespace
}  // namespace hc::sim
