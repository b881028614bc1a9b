// The controller's cycle allocates nothing on any branch: the integrators, every
// internal projection and safeguard, a user gradient, and each fault path
// (refused targets of every kind, a failed solve, a non-finite q, the LCP
// fallback and its failure). Each case checks that its branch was taken in the
// guarded cycles, so the test fails if the branch silently stops being exercised.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include "alloc_guard.hpp"
#include "hc/control/controller.hpp"
#include "hc/control/infeasibility.hpp"
#include "hc/sim/models.hpp"

namespace hc::control {
namespace {

using sim::ConfigVector;
using sim::Model;
using sim::TangentVector;

const Model& humanoid() {
  static const Model m = sim::loadHumanoid().value();
  return m;
}

constexpr int kWarmUp = 20;
constexpr int kCycles = 1000;

// `cycle(k)` kWarmUp times, then kCycles times under the guard: no allocation, no free.
template <class Cycle>
void expectNoHeapInTheCycle(const char* what, Cycle&& cycle) {
  for (int k = 0; k < kWarmUp; ++k) cycle(k);
  std::uint64_t allocations = 0, frees = 0;
  {
    ::hc::test::AllocGuard guard;
    for (int k = kWarmUp; k < kWarmUp + kCycles; ++k) cycle(k);
    allocations = guard.allocations();
    frees = guard.frees();
  }
  EXPECT_EQ(allocations, 0u) << what;
  EXPECT_EQ(frees, 0u) << what;
}

struct Rig {
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
  ConfigVector q;
  std::array<Target, kMaxControlPoints> start{};
};

// Hands, feet, head, pelvis on the humanoid with gravity, targets at the frames;
// elbows and knees at their limits (limit rows active).
Rig makeRig(ControllerConfig c) {
  const Model& m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  auto dyn = sim::DynamicsModel::create(m, dc).value();
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  auto cm = ControllerModel::create(m, c);
  EXPECT_TRUE(cm) << cm.error().message;
  auto cd = std::make_unique<ControllerData>(m, dyn, *cm);
  Rig r{std::move(dyn), std::move(*cm), std::move(cd), m.neutral(), {}};
  sim::forwardKinematics(m, r.cd->kin, r.q);
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    r.start[i].pose = sim::framePlacement(m, r.cd->kin, r.cm.frame(i));
    EXPECT_TRUE(setTarget(r.cm, *r.cd, i, r.start[i], 0).isOk());
  }
  return r;
}

// The right hand moves up and down by 10 cm, its target fed every cycle.
Status stepWithMovingHand(Rig& r, int k) {
  Target t = r.start[1];
  t.pose.p.z() += 0.1 * std::sin(2e-3 * k);
  t.twist[2] = 0.2e-3 * std::cos(2e-3 * k);
  (void)setTarget(r.cm, *r.cd, 1, t, k);
  return controllerStep(humanoid(), r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k);
}

TEST(ControllerCycleAlloc, Rkmk2) {
  ControllerConfig c;
  c.integrator = sim::IntegratorKind::kRkmk2;
  Rig r = makeRig(c);
  const std::uint64_t steps = r.cd->steps;
  expectNoHeapInTheCycle("rkmk2", [&](int k) { EXPECT_TRUE(stepWithMovingHand(r, k).isOk()); });
  EXPECT_EQ(r.cd->steps, steps + kWarmUp + kCycles);
  EXPECT_GT(r.cd->rows.rows, 0);
}

TEST(ControllerCycleAlloc, SinglePortProjection) {
  ControllerConfig c;
  c.internal.enabled = true;
  c.internal.rest_stiffness = 5.0;
  c.internal.rest_posture = {{"r_elbow", {0.8}}, {"l_elbow", {0.6}}};
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"r_hand"};
  Rig r = makeRig(c);
  expectNoHeapInTheCycle("kPorts, one point",
                         [&](int k) { EXPECT_TRUE(stepWithMovingHand(r, k).isOk()); });
  EXPECT_GT(r.cd->internal.torque.norm(), 0.0);  // the projected task acted
  EXPECT_GT(r.cd->internal.projection_residual, 0.0);
}

// A user potential on the elbow (not self-projective for the hand ports: the
// safeguard drops it every step) and one on the neck (self-projective for the
// hand and foot ports, whose chains do not hold the neck: it acts).
struct OnCoordinate {
  int coordinate;
};
void userGradient(const Model&, const ConfigVector&, TangentVector& g, void* user) {
  g[static_cast<const OnCoordinate*>(user)->coordinate] += 2.0;
}

TEST(ControllerCycleAlloc, SelfProjectiveSafeguardAndUserGradient) {
  const Model& m = humanoid();
  for (const char* joint : {"r_elbow", "neck"}) {
    OnCoordinate on{m.idx_v[*m.findJoint(joint)]};
    ControllerConfig c;
    c.internal.enabled = true;
    c.internal.gradient = &userGradient;
    c.internal.user = &on;
    c.internal.projection = InternalProjection::kPorts;
    c.internal.project_on = {"l_hand", "r_hand", "l_foot", "r_foot"};
    c.internal.safeguard = InternalSafeguard::kSelfProjectiveSwitch;
    Rig r = makeRig(c);
    const std::uint64_t dropped = r.cd->internal.dropped_steps;
    expectNoHeapInTheCycle(joint, [&](int k) { EXPECT_TRUE(stepWithMovingHand(r, k).isOk()); });
    if (std::string(joint) == "r_elbow") {
      EXPECT_EQ(r.cd->internal.dropped_steps, dropped + kWarmUp + kCycles) << joint;
    } else {
      EXPECT_EQ(r.cd->internal.dropped_steps, dropped) << joint;
      EXPECT_GT(r.cd->internal.torque.norm(), 1.0) << joint;
    }
  }
}

// The passive eq. 15 gate (kSelfProjectiveOnly) with a user potential and its
// value: on the neck it opens and pays its rise from the tank (refilled from
// B_a), on the elbow its latch stays closed.
struct Linear {
  int v, q;  // U = 10 + 2 q[q] (exact for the revolute elbow; a value for the books on the neck)
};
void linearGradient(const Model&, const ConfigVector&, TangentVector& g, void* user) {
  g[static_cast<const Linear*>(user)->v] += 2.0;
}
double linearPotential(const Model&, const ConfigVector& q, void* user) {
  return 10.0 + 2.0 * q[static_cast<const Linear*>(user)->q];
}

TEST(ControllerCycleAlloc, SelfProjectiveGateWithUserPotential) {
  const Model& m = humanoid();
  for (const char* joint : {"r_elbow", "neck"}) {
    const auto j = *m.findJoint(joint);
    Linear lin{m.idx_v[j], m.idx_q[j]};
    ControllerConfig c;
    c.internal.enabled = true;
    c.internal.gradient = &linearGradient;
    c.internal.potential = &linearPotential;
    c.internal.user = &lin;
    c.internal.projection = InternalProjection::kPorts;
    c.internal.project_on = {"l_hand", "r_hand", "l_foot", "r_foot"};
    c.internal.safeguard = InternalSafeguard::kSelfProjectiveOnly;
    c.internal.gate_rate_per_s = 5.0;
    c.internal.tank.fill_fraction = 0.5;
    Rig r = makeRig(c);
    expectNoHeapInTheCycle(joint, [&](int k) { EXPECT_TRUE(stepWithMovingHand(r, k).isOk()); });
    const InternalState& st = r.cd->internal;
    if (std::string(joint) == "r_elbow") {
      EXPECT_FALSE(st.gate_open) << joint;
      EXPECT_EQ(st.scale, 0.0) << joint;
    } else {
      EXPECT_TRUE(st.gate_open) << joint;
      EXPECT_GT(st.scale, 0.0) << joint;
      EXPECT_NE(st.gate_paid_j, 0.0) << joint;
      EXPECT_NE(st.gate_mismatch_j, 0.0) << joint;  // the step-late booking ran
    }
  }
}

TEST(ControllerCycleAlloc, UserGradientWithTheTank) {
  const Model& m = humanoid();
  OnCoordinate on{m.idx_v[*m.findJoint("l_knee")]};
  ControllerConfig c;
  c.integrator = sim::IntegratorKind::kRkmk4;
  c.internal.enabled = true;
  c.internal.rest_stiffness = 2.0;
  c.internal.gradient = &userGradient;
  c.internal.user = &on;
  c.internal.projection = InternalProjection::kNone;
  c.internal.safeguard = InternalSafeguard::kTank;
  c.internal.tank.fill_fraction = 0.5;
  Rig r = makeRig(c);
  expectNoHeapInTheCycle("user gradient, tank",
                         [&](int k) { EXPECT_TRUE(stepWithMovingHand(r, k).isOk()); });
  EXPECT_NE(r.cd->internal.gradient[on.coordinate], 0.0);
  EXPECT_GT(r.cd->internal.tank.spent_j + r.cd->internal.tank.filled_j, 0.0);
}

// Every kind of refused target, every cycle, between good steps.
TEST(ControllerCycleAlloc, RefusedTargetsOfEveryKind) {
  Rig r = makeRig({});
  ControllerData& cd = *r.cd;
  const std::uint64_t refused = cd.refused_targets;
  expectNoHeapInTheCycle("refused targets", [&](int k) {
    Target t = r.start[0];
    t.pose.p.x() = std::nan("");
    (void)setTarget(r.cm, cd, 0, t, k);
    t = r.start[0];
    t.pose.R.setZero();
    (void)setTarget(r.cm, cd, 0, t, k);
    t = r.start[0];
    t.pose.R *= 2.0;
    (void)setTarget(r.cm, cd, 0, t, k);
    t = r.start[0];
    t.twist[1] = 1e300;
    (void)setTarget(r.cm, cd, 0, t, k);
    t = r.start[0];
    t.pose.p.y() += 1.0;
    (void)setTarget(r.cm, cd, 0, t, k);
    // a first target 100 m away, refused at the step
    clearTarget(cd, 4);
    t = r.start[4];
    t.pose.p.x() += 100.0;
    (void)setTarget(r.cm, cd, 4, t, k);
    EXPECT_TRUE(stepWithMovingHand(r, k).isOk());
    (void)setTarget(r.cm, cd, 4, r.start[4], k);  // the head gets its target back
  });
  EXPECT_EQ(cd.refused_targets, refused + 6u * (kWarmUp + kCycles));
  for (ControllerFault f : {kFaultNonFiniteTarget, kFaultTargetNotRotation, kFaultTargetTwist,
                            kFaultTargetJump, kFaultFirstTargetFar}) {
    EXPECT_GE(cd.faults.count(f), static_cast<std::uint64_t>(kWarmUp + kCycles))
        << controllerFaultName(f);
  }
}

// A failed solve, a non-finite q and computeVelocity's failure, every cycle,
// between good steps.
TEST(ControllerCycleAlloc, FailedSteps) {
  Rig r = makeRig({});
  ControllerData& cd = *r.cd;
  const Model& m = humanoid();
  // a good step first: the first targets are checked at the q it is given
  ASSERT_TRUE(stepWithMovingHand(r, 0).isOk());
  ConfigVector far(m.nq), nan(m.nq);
  expectNoHeapInTheCycle("failed steps", [&](int k) {
    far = r.q;
    far[0] = 1e306;  // K e overflows: the solve fails
    EXPECT_FALSE(controllerStep(m, r.dyn, r.cm, cd, far, k).isOk());
    EXPECT_FALSE(computeVelocity(m, r.dyn, r.cm, cd, far, k).isOk());
    nan = r.q;
    nan[10] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(controllerStep(m, r.dyn, r.cm, cd, nan, k).isOk());
    EXPECT_TRUE(stepWithMovingHand(r, k).isOk());
  });
  EXPECT_EQ(cd.faults.count(kFaultSolve), 2u * (kWarmUp + kCycles));
  EXPECT_EQ(cd.faults.count(kFaultNonFiniteState), 1u * (kWarmUp + kCycles));
}

// One PGS sweep: most steps fall back to Lemke; with one Lemke pivot too, most fail.
TEST(ControllerCycleAlloc, LcpFallbackAndFailure) {
  for (int pivots : {contact::kAutoPivots, 1}) {
    ControllerConfig c;
    c.lcp.max_iterations = 1;
    c.lcp.max_pivots = pivots;
    Rig r = makeRig(c);
    ControllerData& cd = *r.cd;
    // pull both hands up: the elbows press on their limits
    for (std::size_t i = 0; i < 2; ++i) r.start[i].pose.p.z() += 0.1;
    std::uint64_t fallbacks = 0, failures = 0;
    expectNoHeapInTheCycle(pivots == 1 ? "lcp failure" : "lcp fallback", [&](int k) {
      if (k == kWarmUp) {
        fallbacks = cd.lcp_fallbacks;
        failures = cd.lcp_failures;
      }
      (void)setTarget(r.cm, cd, 0, r.start[0], k);
      (void)stepWithMovingHand(r, k);
    });
    if (pivots == 1) {
      EXPECT_GT(cd.lcp_failures, failures + 100) << "the failure branch was not taken";
    } else {
      EXPECT_GT(cd.lcp_fallbacks, fallbacks + 100) << "the fallback branch was not taken";
      EXPECT_EQ(cd.lcp_failures, 0u);
    }
  }
}

// Contacts: a table 2 cm under the right hand (which moves down 10 cm into it),
// a kinematic plate moved every cycle against the left hand, self-collision on,
// the extended projection over the contact rows; with max_rows = 1 the
// dropped-contacts branch too, and with friction its rows and solve.
TEST(ControllerCycleAlloc, ContactRowsTableKinematicPlateSelfCollision) {
  const Model& m = humanoid();
  sim::Data d(m);
  sim::forwardKinematics(m, d, m.neutral());
  auto aabbOf = [&](const char* shape) {
    for (const auto& s : m.shapes) {
      if (s.name == shape) {
        return contact::worldAabb(*contact::shapeFromUrdf(s), d.oMi[s.body] * s.placement, 0.0);
      }
    }
    ADD_FAILURE() << shape;
    return contact::Aabb{};
  };
  const contact::Aabb rh = aabbOf("r_hand"), lh = aabbOf("l_hand");
  for (int max_rows : {16, 1, 8}) {
    const bool friction = max_rows == 8;  // the friction rows, their PGS and its fallback
    ControllerConfig c;
    c.contacts.enabled = true;
    c.contacts.max_rows = max_rows;
    c.contacts.friction.enabled = friction;
    contact::EnvironmentObject table{
        "table", contact::Shape::box({0.1, 0.08, 0.02}), {}, 0.002, false};
    table.pose.p = {0.5 * (rh.lo.x() + rh.hi.x()), 0.5 * (rh.lo.y() + rh.hi.y()),
                    rh.lo.z() - 0.02 - 0.02};
    contact::EnvironmentObject plate{
        "plate", contact::Shape::box({0.1, 0.02, 0.1}), {}, 0.002, true};
    plate.pose.p = {0.5 * (lh.lo.x() + lh.hi.x()), lh.hi.y() + 0.02 - 0.001,
                    0.5 * (lh.lo.z() + lh.hi.z())};
    c.contacts.environment = {table, plate};
    c.internal.enabled = true;
    c.internal.rest_stiffness = 5.0;
    c.internal.rest_posture = {{"r_elbow", {0.8}}};
    c.internal.projection = InternalProjection::kAllPorts;
    Rig r = makeRig(c);
    ControllerData& cd = *r.cd;
    int most_rows = 0;
    std::uint64_t dropped = 0;
    expectNoHeapInTheCycle(max_rows == 1 ? "contacts, rows dropped" : "contacts", [&](int k) {
      if (k == kWarmUp) dropped = cd.contact_rows_dropped;
      sim::Se3 p = plate.pose;
      p.p.y() += 0.002 * std::sin(5e-3 * k);
      Vec6 twist = Vec6::Zero();
      twist[1] = 1e-2 * std::cos(5e-3 * k);
      EXPECT_TRUE(setEnvironmentPose(r.cm, cd, 1, p, twist).isOk());
      EXPECT_TRUE(stepWithMovingHand(r, k).isOk());
      if (k >= kWarmUp) most_rows = std::max(most_rows, cd.contact_rows);
    });
    if (friction) {
      EXPECT_GT(cd.friction_rows, 0) << "no friction rows in the guarded cycles";
    } else if (max_rows == 1) {
      EXPECT_GT(cd.contact_rows_dropped, dropped) << "the dropping branch was not taken";
    } else {
      EXPECT_GE(most_rows, 2) << "no contact rows in the guarded cycles";
    }
  }
}

// The infeasibility monitor after every step (a cycle entry point): the left
// hand's target goes 2 m to the side and comes back within the guarded cycles, so
// the lag allowance, the energy book, an infeasible flag, displaced flags with
// their attribution solves (H⁻¹ J_jᵀ u_j), their events and the clearing all run.
TEST(ControllerCycleAlloc, InfeasibilityMonitorRaisesAttributesAndClears) {
  Rig r = makeRig(ControllerConfig{});
  // without gravity (the same B_a): with it the whole body sags off every target
  r.dyn = sim::DynamicsModel::create(humanoid(), {}).value();
  ControllerData& cd = *r.cd;
  InfeasibilityConfig icfg;
  icfg.persist_s = 0.05;  // [s]: 50 cycles, so every branch fits in the guarded ones
  auto inf = std::make_unique<InfeasibilityData>();
  EventRing events;
  int infeasible = 0, displaced = 0, cleared = 0;
  expectNoHeapInTheCycle("infeasibility monitor", [&](int k) {
    const int j = k - kWarmUp;  // out over cycles [0, 100), held, back over [400, 500)
    Target t = r.start[0];
    t.pose.p.y() += 2.0 * (std::clamp(j, 0, 100) - std::clamp(j - 400, 0, 100)) / 100.0;
    (void)setTarget(r.cm, cd, 0, t, k);
    EXPECT_TRUE(controllerStep(humanoid(), r.dyn, r.cm, cd, r.q, 1'000'000LL * (k + 1)).isOk());
    updateInfeasibility(icfg, r.cm, cd, *inf, 1'000'000LL * (k + 1), &events);
    for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
      infeasible += inf->infeasible[i];
      displaced += inf->displaced[i];
    }
  });
  events.drain([&](const Event& e) { cleared += e.code == EventCode::kTargetFeasibleAgain; });
  EXPECT_GT(infeasible, 0) << "no point flagged infeasible in the guarded cycles";
  EXPECT_GT(displaced, 0) << "no point flagged displaced in the guarded cycles";
  EXPECT_GT(cleared, 0) << "no flag cleared in the guarded cycles";
}

// The eq. 10 factor on both paths: the tree factorisation (the default on the
// humanoid) and the dense LDLT (the reference, or the fallback off the tree
// pattern), each checked to be the one that ran; and the factor's entry points
// called directly (factor, the vector solve, H⁻¹J_cᵀ on the active rows).
TEST(ControllerCycleAlloc, TreeAndDenseFactorisations) {
  ControllerConfig c;
  c.internal.enabled = true;
  c.internal.rest_stiffness = 5.0;
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"r_hand"};
  for (sim::SpdMethod method : {sim::SpdMethod::kTree, sim::SpdMethod::kDense}) {
    const bool tree = method == sim::SpdMethod::kTree;
    Rig r = makeRig(c);
    ControllerData& cd = *r.cd;
    ASSERT_EQ(cd.dyn.method, sim::SpdMethod::kTree);
    cd.dyn.method = method;
    int wrong_path = 0, factored = 0;
    sim::TangentVector x(humanoid().nv);
    sim::TangentColumns X;
    expectNoHeapInTheCycle(tree ? "tree factor" : "dense factor", [&](int k) {
      EXPECT_TRUE(stepWithMovingHand(r, k).isOk());
      wrong_path += cd.dyn.last_was_tree != tree ? 1 : 0;
      factored += cd.dyn.tree.factor(cd.H).isOk() ? 1 : 0;
      cd.dyn.tree.solve(cd.rhs, x);
      cd.dyn.solveFactored(cd.rhs, x);
      cd.dyn.solveFactored(cd.rows.J.topRows(cd.rows.rows).transpose(), X);
      cd.dyn.tree.solve(cd.rows.J.topRows(cd.rows.rows).transpose(), X);
    });
    EXPECT_EQ(wrong_path, 0);
    EXPECT_EQ(factored, kWarmUp + kCycles);
    EXPECT_GT(cd.rows.rows, 0);
    EXPECT_GT(cd.internal.torque.norm(), 0.0);
  }
}

}  // namespace
}  // namespace hc::control
