#include "hc/control/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "alloc_guard.hpp"
#include "hc/sim/models.hpp"

namespace hc::control {
namespace {

using sim::ConfigVector;
using sim::JointType;
using sim::Model;
using sim::TangentVector;

// One prismatic joint along x carrying a frame: eq. 10 reduces to
// (b_a + b_c) q̇ = k (x_d − q), so q(t) = x_d + (q0 − x_d) exp(−k t / (b_a + b_c)).
struct Slider {
  Model model;
  sim::DynamicsModel dyn;
  Slider()
      : model([] {
          sim::ModelBuilder b("slider");
          (void)b.addJoint("x", JointType::kPrismatic, 0, sim::Se3::identity(), Vec3::UnitX(),
                           "cart");
          return std::move(b).build().value();
        }()),
        dyn([&] {
          sim::DynamicsConfig c;
          c.prismatic_n_s_per_m = 30.0;
          return sim::DynamicsModel::create(model, c).value();
        }()) {}
};

TEST(Controller, OneDimensionalSpringFollowsTheAnalyticSolution) {
  Slider s;
  for (auto kind : {sim::IntegratorKind::kLieEuler, sim::IntegratorKind::kRkmk4}) {
    ControllerConfig c;
    c.points.push_back(ControlPointConfig::diagonal("cart", "cart", 200.0, 10.0, 1.0, 1.0));
    c.integrator = kind;
    c.dt_s = 1e-3;
    const ControllerModel cm = ControllerModel::create(s.model, c).value();
    auto cd = std::make_unique<ControllerData>(s.model, s.dyn, cm);
    Target t;
    t.pose.p = Vec3(0.2, 0.0, 0.0);
    ASSERT_TRUE(setTarget(cm, *cd, 0, t, 0).isOk());
    ConfigVector q = s.model.neutral();
    ConfigVector q_start = q;  // the step reports the state it starts from
    for (int i = 0; i < 500; ++i) {
      q_start = q;
      ASSERT_TRUE(controllerStep(s.model, s.dyn, cm, *cd, q, i).isOk());
    }
    const double exact = 0.2 - 0.2 * std::exp(-200.0 * 0.5 / (30.0 + 10.0));
    const double tol = kind == sim::IntegratorKind::kLieEuler ? 2e-4 : 1e-10;
    EXPECT_NEAR(q[0], exact, tol) << sim::integratorName(kind);
    // the point's wrench is eq. 9: K e + B_c (v_d − v)
    EXPECT_NEAR(cd->wrench[0][0], 200.0 * (0.2 - q_start[0]) - 10.0 * cd->velocity[0][0], 1e-9);
  }
}

sim::Model humanoid() { return sim::loadHumanoid().value(); }

ControllerConfig fivePoints() {
  ControllerConfig c;
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot", "head"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  return c;
}

TEST(Controller, VelocitySolvesTheGeneralisedEquationTen) {
  const Model m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  const auto dyn = sim::DynamicsModel::create(m, dc).value();
  const ControllerModel cm = ControllerModel::create(m, fivePoints()).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  ConfigVector q = m.neutral();
  for (int i = 7; i < m.nq; ++i) q[i] += u(rng);
  sim::normalizeConfiguration(m, q);
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, d, cm.frame(i));
    t.pose.p += Vec3(0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng));
    t.twist << u(rng), u(rng), u(rng), u(rng), u(rng), u(rng);
    ASSERT_TRUE(setTarget(cm, *cd, i, t, 0).isOk());
  }
  ASSERT_TRUE(computeVelocity(m, dyn, cm, *cd, q).isOk());
  // assemble eq. 10 independently, term by term
  sim::TangentMatrix H = dyn.dampingMatrix();
  sim::TangentVector rhs(m.nv);
  sim::computeGeneralizedGravity(m, d, q, rhs);
  rhs = -rhs;
  sim::Jacobian J;
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    sim::computeFrameJacobian(m, d, cm.frame(i), J);
    const sim::Se3 x = sim::framePlacement(m, d, cm.frame(i));
    Vec6 e;
    e << cd->target[i].pose.p - x.p, sim::logSo3(cd->target[i].pose.R * x.R.transpose());
    H += J.transpose() * cm.damping(i) * J;
    rhs += J.transpose() * (cm.stiffness(i) * e + cm.damping(i) * cd->target[i].twist);
  }
  EXPECT_LT((H * cd->qdot - rhs).norm(), 1e-9 * (1.0 + rhs.norm()));
}

// With static targets and no gravity, dV/dt = −(JᵀKe)ᵀ H⁻¹ (JᵀKe) ≤ 0: the springs
// only ever lose energy, and feasible targets are reached.
TEST(Controller, HumanoidReachesFeasibleTargetsAndSpringEnergyNeverGrows) {
  const Model m = humanoid();
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  const ControllerModel cm = ControllerModel::create(m, fivePoints()).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  // targets taken from a pose the manikin can reach
  ConfigVector goal = m.neutral();
  goal[*&m.idx_q[*m.findJoint("r_elbow")]] = 1.2;
  goal[*&m.idx_q[*m.findJoint("l_elbow")]] = 0.6;
  goal[*&m.idx_q[*m.findJoint("l_knee")]] = 0.5;
  goal[2] = -0.05;  // pelvis 5 cm down
  sim::Data d(m);
  sim::forwardKinematics(m, d, goal);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, d, cm.frame(i));
    ASSERT_TRUE(setTarget(cm, *cd, i, t, 0).isOk());
  }
  ConfigVector q = m.neutral();
  ASSERT_TRUE(computeVelocity(m, dyn, cm, *cd, q).isOk());
  double last = totalSpringEnergy(cm, *cd);
  const double start = last;
  for (int i = 0; i < 10000; ++i) {  // 10 s
    ASSERT_TRUE(controllerStep(m, dyn, cm, *cd, q, i).isOk());
    const double e = totalSpringEnergy(cm, *cd);
    ASSERT_LE(e, last + 1e-12 * (1.0 + last)) << "step " << i;
    last = e;
  }
  EXPECT_LT(last, 1e-3 * start);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    EXPECT_LT(cd->error[i].head<3>().norm(), 0.01) << cm.name(i);  // within 1 cm
    EXPECT_LT(cd->error[i].tail<3>().norm(), 0.05) << cm.name(i);
  }
}

TEST(Controller, RefusesNonFiniteAndJumpingTargetsAndHoldsTheLastOne) {
  const Model m = humanoid();
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  const ControllerModel cm = ControllerModel::create(m, fivePoints()).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  Target t;
  t.pose.p = Vec3(0.3, 0.2, 0.1);
  ASSERT_TRUE(setTarget(cm, *cd, 0, t, 10).isOk());
  Target bad = t;
  bad.pose.p.x() = std::nan("");
  EXPECT_EQ(setTarget(cm, *cd, 0, bad, 20).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(cd->target[0].pose.p.isApprox(t.pose.p));
  EXPECT_TRUE(cd->faults.isSet(kFaultNonFiniteTarget));
  EXPECT_EQ(cd->faults.firstNs(kFaultNonFiniteTarget), 20);
  Target far = t;
  far.pose.p.x() += 1.0;  // beyond max_target_jump_m = 0.25
  EXPECT_EQ(setTarget(cm, *cd, 0, far, 30).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(cd->faults.isSet(kFaultTargetJump));
  Target turned = t;
  turned.pose.R = sim::expSo3(Vec3(0, 0, 2.0));  // beyond 1 rad
  EXPECT_FALSE(setTarget(cm, *cd, 0, turned, 40).isOk());
  EXPECT_EQ(cd->refused_targets, 3u);
  EXPECT_TRUE(cd->target[0].pose.p.isApprox(t.pose.p));
  Target near = t;
  near.pose.p.x() += 0.1;
  EXPECT_TRUE(setTarget(cm, *cd, 0, near, 50).isOk());
  EXPECT_EQ(setTarget(cm, *cd, 99, near, 50).code(), StatusCode::kOutOfRange);
}

TEST(Controller, SetupRejectsBadGainsFramesAndSteps) {
  const Model m = humanoid();
  ControllerConfig c = fivePoints();
  c.points[1].stiffness(2, 2) = -1.0;
  auto r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("control point 'r_hand': stiffness K is not positive definite"),
            std::string::npos)
      << r.error().message;
  c = fivePoints();
  c.points[0].damping(0, 1) = 3.0;  // not symmetric
  r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("damping B_c is not symmetric"), std::string::npos);
  c = fivePoints();
  c.points[2].frame = "left_hoof";
  r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("frame 'left_hoof'"), std::string::npos);
  c = fivePoints();
  c.dt_s = 0.0;
  EXPECT_FALSE(ControllerModel::create(m, c));
  c = fivePoints();
  c.points[3].name = c.points[0].name;
  EXPECT_FALSE(ControllerModel::create(m, c));
}

TEST(Controller, CycleDoesNotAllocate) {
  const Model m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  const auto dyn = sim::DynamicsModel::create(m, dc).value();
  for (auto kind : {sim::IntegratorKind::kLieEuler, sim::IntegratorKind::kRkmk4}) {
    ControllerConfig c = fivePoints();
    c.integrator = kind;
    const ControllerModel cm = ControllerModel::create(m, c).value();
    auto cd = std::make_unique<ControllerData>(m, dyn, cm);
    ConfigVector q = m.neutral();
    sim::Data d(m);
    sim::forwardKinematics(m, d, q);
    Target t;
    (void)controllerStep(m, dyn, cm, *cd, q, 0);  // warm-up
    ::hc::test::AllocGuard guard;
    for (int i = 0; i < 1000; ++i) {
      for (std::size_t p = 0; p < cm.pointCount(); ++p) {
        t.pose = sim::framePlacement(m, d, cm.frame(p));
        t.pose.p.z() += 0.1 * std::sin(1e-3 * i);
        (void)setTarget(cm, *cd, p, t, i);
      }
      (void)controllerStep(m, dyn, cm, *cd, q, i);
    }
    EXPECT_EQ(guard.allocations(), 0u) << sim::integratorName(kind);
    EXPECT_EQ(guard.frees(), 0u) << sim::integratorName(kind);
    EXPECT_TRUE(q.allFinite());
  }
}

}  // namespace
}  // namespace hc::control
