// The controller's cycle on the tree factorisation (sim::TreeFactor) gives the
// q̇ of the dense Eigen LDLT (the reference, SpdMethod::kDense): eq. 10's solve,
// the internal task's H⁻¹Γ_int and the Delassus operator's H⁻¹J_cᵀ all go
// through the factor, so the two controllers, stepped side by side from the
// same q and targets, must agree step by step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "hc/control/controller.hpp"
#include "hc/sim/models.hpp"

namespace hc::control {
namespace {

const sim::Model& humanoid() {
  static const sim::Model m = sim::loadHumanoid().value();
  return m;
}

struct Rig {
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
  sim::ConfigVector q;
  std::array<Target, kMaxControlPoints> start{};
};

// Hands, feet, head, pelvis with gravity and the joint limits (the elbows and
// knees start at their limits: LCP rows are active); the internal task projected
// on three ports, so every use of the factor is exercised.
Rig makeRig(sim::IntegratorKind kind) {
  const sim::Model& m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  auto dyn = sim::DynamicsModel::create(m, dc).value();
  ControllerConfig c;
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  c.integrator = kind;
  c.joint_limits = true;
  c.internal.enabled = true;
  c.internal.rest_stiffness = 5.0;
  c.internal.rest_posture = {{"r_elbow", {0.8}}, {"l_elbow", {0.6}}};
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"r_hand", "l_foot", "r_foot"};
  c.internal.safeguard = InternalSafeguard::kTank;
  auto cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  Rig r{std::move(dyn), std::move(cm), std::move(cd), m.neutral(), {}};
  sim::forwardKinematics(m, r.cd->kin, r.q);
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    r.start[i].pose = sim::framePlacement(m, r.cd->kin, r.cm.frame(i));
    EXPECT_TRUE(setTarget(r.cm, *r.cd, i, r.start[i], 0).isOk());
  }
  return r;
}

Status step(Rig& r, int k) {
  Target t = r.start[1];  // the right hand up by 15 cm and back
  t.pose.p.z() += 0.15 * std::sin(3e-3 * k);
  t.twist[2] = 0.45e-3 * std::cos(3e-3 * k);
  (void)setTarget(r.cm, *r.cd, 1, t, k);
  t = r.start[0];  // the left hand forward
  t.pose.p.x() += 0.1 * std::sin(2e-3 * k);
  (void)setTarget(r.cm, *r.cd, 0, t, k);
  return controllerStep(humanoid(), r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k);
}

double relDiff(const sim::TangentVector& a, const sim::TangentVector& ref) {
  return (a - ref).norm() / std::max(ref.norm(), 1e-300);
}

void expectTreeMatchesDense(sim::IntegratorKind kind, int steps) {
  Rig tree = makeRig(kind);
  Rig dense = makeRig(kind);
  ASSERT_EQ(tree.cd->dyn.method, sim::SpdMethod::kTree);
  dense.cd->dyn.method = sim::SpdMethod::kDense;
  int with_rows = 0;
  double worst = 0.0;
  for (int k = 0; k < steps; ++k) {
    ASSERT_TRUE(step(tree, k).isOk()) << k;
    ASSERT_TRUE(step(dense, k).isOk()) << k;
    ASSERT_TRUE(tree.cd->dyn.last_was_tree);
    ASSERT_FALSE(dense.cd->dyn.last_was_tree);
    ASSERT_EQ(tree.cd->rows.rows, dense.cd->rows.rows) << k;
    with_rows += tree.cd->rows.rows > 0 ? 1 : 0;
    ASSERT_GT(dense.cd->qdot.norm(), 0.0);
    const double d = relDiff(tree.cd->qdot, dense.cd->qdot);
    worst = std::max(worst, d);
    ASSERT_LT(d, 1e-10) << "step " << k;
    ASSERT_LT((tree.q - dense.q).norm(), 1e-10 * (1.0 + dense.q.norm())) << k;
  }
  EXPECT_GT(with_rows, 0);  // the Delassus solve was exercised
  EXPECT_GT(tree.cd->internal.torque.norm(), 0.0);
  ::testing::Test::RecordProperty("worst_relative_qdot_difference", std::to_string(worst));
}

TEST(TreeSolve, ControllerStepMatchesTheDenseReferenceLieEuler) {
  expectTreeMatchesDense(sim::IntegratorKind::kLieEuler, 400);
}

TEST(TreeSolve, ControllerStepMatchesTheDenseReferenceRkmk4) {
  expectTreeMatchesDense(sim::IntegratorKind::kRkmk4, 100);
}

// The comparison is sharp enough to see a wrong factor: the reference's H
// perturbed by 1e-6 in one parent–child entry (still SPD) gives a q̇ that
// differs by more than the tolerance.
TEST(TreeSolve, TheComparisonSeesAPerturbedMatrix) {
  Rig r = makeRig(sim::IntegratorKind::kLieEuler);
  ASSERT_TRUE(step(r, 0).isOk());
  sim::TangentMatrix H = r.cd->H;
  sim::TangentVector x, x2;
  ASSERT_TRUE(sim::solveSpd(r.cd->dyn, H, r.cd->rhs, x).isOk());
  ASSERT_TRUE(r.cd->dyn.last_was_tree);
  const int k = r.cd->dyn.tree.size() - 1, i = r.cd->dyn.tree.parent(k);
  H(k, i) += 1e-6 * H(k, k);
  H(i, k) = H(k, i);
  ASSERT_TRUE(sim::solveSpd(r.cd->dyn, H, r.cd->rhs, x2).isOk());
  EXPECT_GT(relDiff(x2, x), 1e-10);
}

}  // namespace
}  // namespace hc::control
