// Internal (null-space) control in the controller loop (paper section II.B.3),
// wrench ports and the energy ledger.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/control/controller.hpp"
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

ConfigVector randomPose(const Model& m, unsigned seed, double spread) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-spread, spread);
  ConfigVector q = m.neutral();
  for (int i = 7; i < m.nq; ++i) q[i] += u(rng);
  sim::normalizeConfiguration(m, q);
  return q;
}

// A controller on the humanoid whose points hold the frames where they are.
struct Rig {
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
};

Rig makeRig(const ControllerConfig& c, const ConfigVector& q, bool gravity = false) {
  const Model& m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = gravity;
  auto dyn = sim::DynamicsModel::create(m, dc).value();
  auto cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  sim::forwardKinematics(m, cd->kin, q);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, cd->kin, cm.frame(i));
    EXPECT_TRUE(setTarget(cm, *cd, i, t, 0).isOk());
  }
  return {std::move(dyn), std::move(cm), std::move(cd)};
}

ControllerConfig handsAndFeet() {
  ControllerConfig c;
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  c.joint_limits = false;
  c.internal.enabled = true;
  c.internal.rest_stiffness = 5.0;
  return c;
}

// U_rest = ½ k |q ⊖ q_rest|²: the gradient the controller uses against central
// differences of the potential it reports (spherical joints included).
TEST(Internal, RestPostureGradientMatchesFiniteDifferences) {
  const Model& m = humanoid();
  ControllerConfig c = handsAndFeet();
  c.internal.projection = InternalProjection::kNone;
  c.internal.rest_posture = {{"r_elbow", {0.8}}, {"l_shoulder", {0.1, 0.2, 0.0, 0.97}}};
  const ConfigVector q = randomPose(m, 11, 0.4);
  Rig r = makeRig(c, q);
  auto potential = [&](const ConfigVector& x) {
    ConfigVector y = x;
    EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, y, 0).isOk());
    return r.cd->internal.potential_j;
  };
  (void)potential(q);
  const TangentVector g = r.cd->internal.gradient;
  EXPECT_GT(g.norm(), 0.1);
  EXPECT_EQ(g.head(6).norm(), 0.0);  // the free root is never pulled
  const double h = 1e-6;
  for (int k = 6; k < m.nv; ++k) {
    TangentVector e = TangentVector::Zero(m.nv);
    e[k] = h;
    ConfigVector qp(m.nq), qm(m.nq);
    sim::integrate(m, q, e, 1.0, qp);
    sim::integrate(m, q, -e, 1.0, qm);
    const double fd = (potential(qp) - potential(qm)) / (2.0 * h);
    EXPECT_NEAR(g[k], fd, 1e-5 * (1.0 + std::abs(fd))) << "coordinate " << k;
  }
}

// Eq. 11-12: projected into Ker(J B_a⁻¹) of every port, the internal action
// causes no velocity at any port; unprojected it does.
TEST(Internal, ExtendedProjectionLeavesEveryPortStill) {
  const Model& m = humanoid();
  const ConfigVector q = randomPose(m, 12, 0.3);
  for (auto proj : {InternalProjection::kAllPorts, InternalProjection::kNone}) {
    ControllerConfig c = handsAndFeet();
    c.internal.projection = proj;
    c.internal.projection_damping = 1e-12;
    Rig r = makeRig(c, q);
    ConfigVector x = q;
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, x, 0).isOk());
    const InternalState& st = r.cd->internal;
    ASSERT_GT(st.qdot.norm(), 1e-3);  // the internal task does move the body
    double worst = 0.0, scale = 0.0;
    for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
      worst = std::max(worst, (r.cd->J[i] * st.qdot).norm());
      scale = std::max(scale, (r.cd->J[i] * (r.cd->Ba_inv * st.torque)).norm());
    }
    if (proj == InternalProjection::kAllPorts) {
      EXPECT_LT(worst, 1e-8) << "port velocity caused by the projected internal torque";
      EXPECT_GT(st.projection_residual, 1e-2);  // this rest posture is not self-projective
    } else {
      EXPECT_GT(worst, 1e-3);
      EXPECT_EQ(st.projection_residual, 0.0);
    }
    (void)scale;
  }
}

// The correction of the paper's eq. 14: with per-joint damping (B_a not a
// multiple of the identity) the orthogonal projector onto Ker(J B_a⁻¹) makes
// the internal task climb its own potential at some configurations, dU/dt =
// ∂U q̇_int > 0; the B_a-weighted one never does. On the humanoid, the right
// hand held (the paper's one port), a rest-posture potential on every arm and
// leg joint towards random postures, B_a from per-joint overrides spanning
// 1:1000; over random configurations the worst dU/dt of each. Both leave the
// port still (the kernel property).
TEST(Internal, WeightedProjectorNeverClimbsThePotentialTheEuclideanOneDoes) {
  const Model& m = humanoid();
  sim::DynamicsConfig dc;
  const char* joints[] = {"r_elbow",
                          "r_wrist_flexion",
                          "r_wrist_deviation",
                          "l_elbow",
                          "l_wrist_flexion",
                          "l_wrist_deviation",
                          "r_knee",
                          "l_knee",
                          "r_ankle_flexion",
                          "l_ankle_flexion",
                          "r_shoulder",
                          "l_shoulder",
                          "lumbar",
                          "neck"};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> lg(-1.5, 1.5), u(-0.6, 0.6);
  for (const char* j : joints) dc.overrides.push_back({j, std::pow(10.0, lg(rng)), {}});
  const auto dyn = sim::DynamicsModel::create(m, dc);
  ASSERT_TRUE(dyn) << dyn.error().message;
  double worst[2] = {-1e300, -1e300}, port[2] = {0.0, 0.0};
  int climbs[2] = {0, 0};
  for (unsigned seed = 1; seed <= 60; ++seed) {
    // away from rest only along the held arm's chain (elsewhere ∂U = 0 and the
    // projection is the identity: those joints only ever descend)
    ConfigVector q = m.neutral();
    for (const char* j : {"lumbar", "r_shoulder"}) {
      const auto ji = *m.findJoint(j);
      const Eigen::Quaterniond r(sim::expSo3(Vec3(u(rng), u(rng), u(rng))));
      const int iq = m.idx_q[ji];
      q.segment<4>(iq) << r.x(), r.y(), r.z(), r.w();
    }
    for (const char* j : {"r_elbow", "r_wrist_flexion", "r_wrist_deviation"}) {
      q[m.idx_q[*m.findJoint(j)]] = 0.3 + 0.4 * u(rng);
    }
    std::vector<NamedJointValue> rest;  // the rest posture: the neutral one
    for (int k = 0; k < 2; ++k) {
      ControllerConfig c;
      c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 400.0, 20.0, 40.0, 2.0));
      c.joint_limits = false;
      c.internal.enabled = true;
      c.internal.rest_stiffness = 5.0;
      c.internal.projection = InternalProjection::kAllPorts;
      c.internal.projector = k == 0 ? InternalProjector::kWeighted : InternalProjector::kEuclidean;
      c.internal.projection_damping = 1e-12;
      c.internal.rest_posture = rest;
      auto cm = ControllerModel::create(m, c);
      ASSERT_TRUE(cm) << cm.error().message;
      auto cd = std::make_unique<ControllerData>(m, *dyn, *cm);
      sim::forwardKinematics(m, cd->kin, q);
      Target t;
      t.pose = sim::framePlacement(m, cd->kin, cm->frame(0));
      ASSERT_TRUE(setTarget(*cm, *cd, 0, t, 0).isOk());
      ConfigVector x = q;
      ASSERT_TRUE(controllerStep(m, *dyn, *cm, *cd, x, 0).isOk());
      const InternalState& st = cd->internal;
      // the internal task's own power on its potential, relative to |∂U|²
      const double du = st.gradient.dot(st.qdot) / std::max(1e-12, st.gradient.squaredNorm());
      worst[k] = std::max(worst[k], du);
      climbs[k] += du > 1e-9 ? 1 : 0;
      port[k] = std::max(port[k], (cd->J[0] * st.qdot).norm());
    }
  }
  std::printf(
      "dU/dt / |dU|^2 over 60 configurations, worst: weighted %.3g (climbs %d), euclidean %.3g "
      "(climbs %d); port velocity at most %.2g / %.2g\n",
      worst[0], climbs[0], worst[1], climbs[1], port[0], port[1]);
  EXPECT_EQ(climbs[0], 0);
  EXPECT_LE(worst[0], 1e-9);
  EXPECT_GT(climbs[1], 0) << "the baseline: eq. 14 as the paper writes it should climb somewhere";
  EXPECT_LT(port[0], 1e-8);
  EXPECT_LT(port[1], 1e-8);
}

// Projection onto one port (eq. 14 with J₁): that port stays still, another moves
// (the paper's second-port case).
TEST(Internal, SinglePortProjectionLeavesOnlyThatPortStill) {
  const Model& m = humanoid();
  const ConfigVector q = randomPose(m, 13, 0.3);
  ControllerConfig c = handsAndFeet();
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"r_hand"};
  c.internal.projection_damping = 1e-12;
  // with only this port's spring in H, Woodbury gives J₁ H⁻¹ Πᵀ = 0 exactly
  ControllerConfig one = c;
  one.points = {c.points[1]};
  Rig r = makeRig(one, q);
  ConfigVector x = q;
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, x, 0).isOk());
  const InternalState& st = r.cd->internal;
  EXPECT_LT((r.cd->J[0] * st.qdot).norm(), 1e-8);
  sim::Jacobian Jl(6, m.nv);
  sim::computeFrameJacobian(m, r.cd->kin, *m.findFrame("l_hand"), Jl);
  EXPECT_GT((Jl * st.qdot).norm(), 1e-3);
}

// Eq. 15: a potential on the neck only is self-projective for hand/foot ports
// (B_a is block-diagonal and the neck is on none of their chains); one on the
// elbow is not, and the kSelfProjectiveSwitch baseline then drops the action.
struct NeckOrElbow {
  int coordinate;
};
void userGradient(const Model&, const ConfigVector&, TangentVector& g, void* user) {
  const auto* w = static_cast<const NeckOrElbow*>(user);
  g[w->coordinate] += 2.0;
}

TEST(Internal, SelfProjectiveTestOfEquationFifteen) {
  const Model& m = humanoid();
  const ConfigVector q = randomPose(m, 14, 0.3);
  const auto neck = *m.findJoint("neck"), elbow = *m.findJoint("r_elbow");
  for (const auto& [joint, expect_sp] : {std::pair{neck, true}, std::pair{elbow, false}}) {
    NeckOrElbow w{m.idx_v[joint]};
    ControllerConfig c = handsAndFeet();
    c.internal.rest_stiffness = 0.0;
    c.internal.gradient = &userGradient;
    c.internal.user = &w;
    c.internal.safeguard = InternalSafeguard::kSelfProjectiveSwitch;
    Rig r = makeRig(c, q);
    ConfigVector x = q;
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, x, 0).isOk());
    const InternalState& st = r.cd->internal;
    EXPECT_EQ(st.self_projective, expect_sp) << m.joint_names[joint];
    if (expect_sp) {
      EXPECT_LT(st.projection_residual, 1e-12);
      EXPECT_EQ(st.scale, 1.0);
      EXPECT_NEAR(st.torque[w.coordinate], -2.0, 1e-12);  // −α ∂Uᵀ, unchanged
    } else {
      EXPECT_GT(st.projection_residual, 1e-2);
      EXPECT_EQ(st.scale, 0.0);
      EXPECT_EQ(st.torque.norm(), 0.0);
      EXPECT_EQ(st.dropped_steps, 1u);
    }
  }
}

// The energy balance the ledger books, against the storage it did not book:
//   S(t) − S(0) + dissipated = Σ ports,  with moving targets, gravity, a wrench
// port and an (unprojected) internal task, Lie–Euler at a small step.
void ledgerBalance(InternalSafeguard guard) {
  const Model& m = humanoid();
  ControllerConfig c = handsAndFeet();
  c.internal.projection = InternalProjection::kNone;
  c.internal.safeguard = guard;
  c.internal.tank = {100.0, 0.0, 200.0, 0.0};  // [J]: U here is tens of J
  c.internal.rest_posture = {{"r_elbow", {0.8}}};
  c.wrench_ports = {{"push", "head"}};
  c.dt_s = 1e-4;
  const ConfigVector q0 = randomPose(m, 15, 0.3);
  Rig r = makeRig(c, q0, /*gravity=*/true);
  ControllerData& cd = *r.cd;
  Vec6 w;
  w << 3.0, -2.0, 1.0, 0.1, 0.0, -0.2;
  ASSERT_TRUE(setPortWrench(r.cm, cd, 0, w, 0).isOk());
  ConfigVector q = q0;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  std::array<Target, kMaxControlPoints> t = cd.target;
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) t[i].twist << u(rng), u(rng), u(rng), 0, 0, 0;
  for (int k = 0; k < 5000; ++k) {  // 0.5 s
    for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
      t[i].pose.p += t[i].twist.head<3>() * c.dt_s;
      ASSERT_TRUE(setTarget(r.cm, cd, i, t[i], k).isOk());
    }
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, cd, q, k).isOk());
  }
  // S at the final q, evaluated apart from the ledger (targets as of the last step)
  ASSERT_TRUE(computeVelocity(m, r.dyn, r.cm, cd, q).isOk());
  const double s_end = totalSpringEnergy(r.cm, cd) + sim::gravityPotential(m, cd.kin);
  const EnergyLedger& L = cd.ledger;
  double ports = L.external.energy_j + L.internal.energy_j + L.constraints.energy_j;
  double points = 0.0;
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) points += L.points[i].energy_j;
  EXPECT_NEAR(L.external.energy_j, points + L.wrenches[0].energy_j, 1e-9);
  const double lhs = s_end - L.initial_storage_j + L.dissipated_j;
  const double flow =
      std::abs(L.external.energy_j) + std::abs(L.internal.energy_j) + L.dissipated_j;
  std::printf(
      "balance: dS + D = %.6f J, ports = %.6f J (external %.4f, internal %.4f, "
      "constraints %.4f), dissipated %.4f J\n",
      lhs, ports, L.external.energy_j, L.internal.energy_j, L.constraints.energy_j, L.dissipated_j);
  ASSERT_GT(flow, 0.1);
  EXPECT_NEAR(lhs, ports, 1e-2 * flow) << "balance: storage change + dissipation vs port energy";
  EXPECT_NE(L.wrenches[0].energy_j, 0.0);
  EXPECT_NE(L.internal.energy_j, 0.0);
  EXPECT_NE(L.gravity.energy_j, 0.0);
  if (guard == InternalSafeguard::kSelfProjectiveOnly) {
    const InternalState& st = cd.internal;
    EXPECT_GT(st.scale, 0.999);  // open (rate 2/s: by the end of the 0.5 s run)
    const double pending = L.internal.last_power_w * c.dt_s;  // charged at the next step
    EXPECT_NEAR(
        L.internal.energy_j - pending,
        c.internal.tank.initial_j - st.tank.energy_j - st.gate_energy_j - st.tank.overflow_j, 1e-9);
  }
}

// The same with the passive eq. 15 gate (the projection off: the potential is
// self-projective, the gate opens): the internal port is a port like the others,
// and its energy is what the tank and the gated potential s·α·U gave up.
TEST(Internal, LedgerBalancesTheStoredAndDissipatedEnergy) {
  for (auto guard : {InternalSafeguard::kNone, InternalSafeguard::kSelfProjectiveOnly}) {
    SCOPED_TRACE(internalSafeguardName(guard));
    ledgerBalance(guard);
  }
}

// With the tank the internal action never spends more than the tank held.
TEST(Internal, TankBoundsWhatTheInternalTaskInjects) {
  const Model& m = humanoid();
  ControllerConfig c = handsAndFeet();
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"r_hand"};
  c.internal.rest_stiffness = 20.0;
  c.internal.rest_posture = {{"l_elbow", {1.2}}, {"r_elbow", {1.2}}, {"l_knee", {0.8}}};
  c.internal.safeguard = InternalSafeguard::kTank;
  c.internal.tank = {0.05, 0.0, 0.05, 0.0};
  const ConfigVector q0 = randomPose(m, 16, 0.2);
  Rig r = makeRig(c, q0);
  ConfigVector q = q0;
  for (int k = 0; k < 3000; ++k) ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, q, k).isOk());
  const InternalState& st = r.cd->internal;
  EXPECT_LE(r.cd->ledger.internal.energy_j, 0.05 + 1e-6);
  EXPECT_GE(st.tank.energy_j, -1e-6);
  EXPECT_GT(st.tank.spent_j, 0.04);  // it did act until the tank ran dry
  EXPECT_LT(st.scale, 1e-3);
}

TEST(Internal, PortWrenchRefusesNonFiniteValues) {
  const Model& m = humanoid();
  ControllerConfig c = handsAndFeet();
  c.wrench_ports = {{"push", "head"}};
  Rig r = makeRig(c, m.neutral());
  Vec6 w = Vec6::Constant(1.0);
  ASSERT_TRUE(setPortWrench(r.cm, *r.cd, 0, w, 5).isOk());
  w[3] = std::nan("");
  const Status s = setPortWrench(r.cm, *r.cd, 0, w, 7);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(r.cd->port_wrench[0].norm(), 0.0);
  EXPECT_TRUE(r.cd->faults.isSet(kFaultNonFiniteWrench));
  EXPECT_EQ(r.cd->refused_wrenches, 1u);
  EXPECT_EQ(setPortWrench(r.cm, *r.cd, 1, w, 7).code(), StatusCode::kOutOfRange);
}

TEST(Internal, BadConfigurationsAreRefusedWithTheField) {
  const Model& m = humanoid();
  auto err = [&](const ControllerConfig& c) {
    auto r = ControllerModel::create(m, c);
    return r ? std::string("accepted") : r.error().message;
  };
  ControllerConfig c = handsAndFeet();
  c.internal.alpha = -1.0;
  EXPECT_NE(err(c).find("internal.alpha"), std::string::npos) << err(c);
  c = handsAndFeet();
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"nose"};
  EXPECT_NE(err(c).find("'nose' is not a control point"), std::string::npos) << err(c);
  c = handsAndFeet();
  c.internal.tank = {3.0, 0.0, 2.0, 0.0};
  EXPECT_NE(err(c).find("internal.tank"), std::string::npos) << err(c);
  c = handsAndFeet();
  c.internal.rest_posture = {{"r_elbow", {0.1, 0.2}}};
  EXPECT_NE(err(c).find("rest_posture.r_elbow: 2 values, the joint has 1"), std::string::npos)
      << err(c);
  c = handsAndFeet();
  c.internal.rest_posture = {{"tail", {0.1}}};
  EXPECT_NE(err(c).find("no joint 'tail'"), std::string::npos) << err(c);
  c = handsAndFeet();
  c.internal.gate_rate_per_s = 0.0;
  EXPECT_NE(err(c).find("internal.gate_rate_per_s"), std::string::npos) << err(c);
  c = handsAndFeet();
  c.internal.gate_hysteresis = 0.9;
  EXPECT_NE(err(c).find("internal.gate_hysteresis"), std::string::npos) << err(c);
  c = handsAndFeet();  // the gate books s α U: a user gradient needs its value
  c.internal.safeguard = InternalSafeguard::kSelfProjectiveOnly;
  c.internal.gradient = &userGradient;
  EXPECT_NE(err(c).find("internal.potential"), std::string::npos) << err(c);
  c.internal.safeguard = InternalSafeguard::kSelfProjectiveSwitch;
  EXPECT_EQ(err(c), "accepted");
  c = handsAndFeet();
  c.wrench_ports = {{"push", "nowhere"}};
  EXPECT_NE(err(c).find("wrench port 'push': frame 'nowhere'"), std::string::npos) << err(c);
}

// Every cycle entry point with everything on: limits active, internal task with
// the tank, a wrench port; Lie–Euler and RKMK4.
TEST(Internal, FullCycleDoesNotAllocate) {
  const Model& m = humanoid();
  for (auto kind : {sim::IntegratorKind::kLieEuler, sim::IntegratorKind::kRkmk4}) {
    ControllerConfig c = handsAndFeet();
    c.joint_limits = true;
    c.integrator = kind;
    c.wrench_ports = {{"push", "head"}};
    c.internal.projection = InternalProjection::kAllPorts;
    c.internal.safeguard = InternalSafeguard::kTank;
    c.internal.tank.fill_fraction = 0.5;
    Rig r = makeRig(c, m.neutral(), true);
    ConfigVector q = m.neutral();
    Target t = r.cd->target[1];
    Vec6 w = Vec6::Zero();
    ::hc::test::AllocGuard guard;
    for (int k = 0; k < 1000; ++k) {
      t.pose.p.z() = r.cd->target[1].pose.p.z() + 1e-4;  // the right hand pulls up
      (void)setTarget(r.cm, *r.cd, 1, t, k);
      w[0] = std::sin(1e-2 * k);
      (void)setPortWrench(r.cm, *r.cd, 0, w, k);
      ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, q, k).isOk());
    }
    EXPECT_EQ(guard.allocations(), 0u) << sim::integratorName(kind);
    EXPECT_EQ(guard.frees(), 0u) << sim::integratorName(kind);
    EXPECT_GT(r.cd->rows.rows, 0);  // the elbows and knees sit at their limits
  }
}

// ---- the eq. 15 gate: the old switch pumps energy, the passive gate does not ----
//
// Ports: the left hand and both feet (projected on), and the right hand, a control
// point the internal task is not projected off: the adversary drives it. The user
// potential, on the right elbow x, the right wrist flexion y and the left elbow z,
//   U = ½ k (x − x₀)² + ψ(y − y₀) c (z − z₀),  ψ a smoothstep from 0 (y − y₀ ≤ 0.2)
//                                                to 1 (y − y₀ ≥ 0.4),
// is self-projective while ψ = 0 (x and y are on no projected chain) and not while
// ψ > 0 (z is on the left hand's chain). The adversary moves the right hand's
// target around a cycle in (x, y): y up (the gate's test fails), x up by X (U rises
// while the switch is off, for free), y down (the switch turns on), x down (the
// potential does α ½ k X² through the internal port, which nothing paid).
struct Adversarial {
  int x_v, x_q, y_v, y_q, z_v, z_q;
  double x0, y0, z0;
  double k = 4.0;  // [N·m/rad]
  double c = 1.0;  // [N·m]
};
double smoothstep(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}
double smoothstepSlope(double t) { return t <= 0.0 || t >= 1.0 ? 0.0 : 6.0 * t * (1.0 - t); }
double adversarialPotential(const Model&, const ConfigVector& q, void* user) {
  const auto* a = static_cast<const Adversarial*>(user);
  const double dx = q[a->x_q] - a->x0;
  const double psi = smoothstep((q[a->y_q] - a->y0 - 0.2) / 0.2);
  return 0.5 * a->k * dx * dx + psi * a->c * (q[a->z_q] - a->z0);
}
void adversarialGradient(const Model&, const ConfigVector& q, TangentVector& g, void* user) {
  const auto* a = static_cast<const Adversarial*>(user);
  const double u = (q[a->y_q] - a->y0 - 0.2) / 0.2;
  g[a->x_v] += a->k * (q[a->x_q] - a->x0);
  g[a->y_v] += smoothstepSlope(u) / 0.2 * a->c * (q[a->z_q] - a->z0);
  g[a->z_v] += smoothstep(u) * a->c;
}

// The gradient above against central differences of the value (the baseline's
// pumping must come from the switch, not from a non-conservative gradient).
TEST(InternalGate, AdversarialPotentialGradientMatchesItsValue) {
  const Model& m = humanoid();
  const auto jx = *m.findJoint("r_elbow"), jy = *m.findJoint("r_wrist_flexion"),
             jz = *m.findJoint("l_elbow");
  Adversarial a{m.idx_v[jx], m.idx_q[jx], m.idx_v[jy], m.idx_q[jy], m.idx_v[jz],
                m.idx_q[jz], 0.1,         -0.1,        0.2};
  for (double y : {0.0, 0.25, 0.3, 0.35, 0.6}) {
    ConfigVector q = m.neutral();
    q[a.x_q] = 0.7;
    q[a.y_q] = a.y0 + y;
    q[a.z_q] = 0.5;
    TangentVector g = TangentVector::Zero(m.nv);
    adversarialGradient(m, q, g, &a);
    for (int i : {a.x_q, a.y_q, a.z_q}) {
      const int v = i == a.x_q ? a.x_v : i == a.y_q ? a.y_v : a.z_v;
      ConfigVector qp = q, qm = q;
      qp[i] += 1e-6;
      qm[i] -= 1e-6;
      const double fd = (adversarialPotential(m, qp, &a) - adversarialPotential(m, qm, &a)) / 2e-6;
      EXPECT_NEAR(g[v], fd, 1e-6) << "y " << y << " coordinate " << i;
    }
  }
}

struct CycleRun {
  double internal_j = 0.0;  // ∫ Γ_intᵀq̇ dt, the ledger's internal port [J]
  std::vector<double> per_cycle_j;
  double tank_initial_j = 0.0, tank_end_j = 0.0, gate_energy_j = 0.0;
  double refilled_j = 0.0, overflow_j = 0.0;
  double pending_j = 0.0;  // the last step's Γᵀq̇ dt, charged to the tank at the next step [J]
  std::uint64_t switch_on_steps = 0;
};

CycleRun runAdversary(InternalSafeguard guard, int cycles, double fill_fraction) {
  const Model& m = humanoid();
  ControllerConfig c;
  for (const char* f : {"l_hand", "l_foot", "r_foot", "pelvis", "head"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 2000.0, 50.0, 100.0, 5.0));
  c.joint_limits = false;
  c.internal.enabled = true;
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"l_hand", "l_foot", "r_foot", "pelvis", "head"};
  c.internal.safeguard = guard;
  c.internal.tank = {0.5, 0.0, 0.5, fill_fraction};
  const auto jx = *m.findJoint("r_elbow"), jy = *m.findJoint("r_wrist_flexion"),
             jz = *m.findJoint("l_elbow");
  ConfigVector q0 = m.neutral();
  q0[m.idx_q[jx]] = 0.4;
  q0[m.idx_q[jz]] = 0.4;
  Adversarial a{m.idx_v[jx], m.idx_q[jx],     m.idx_v[jy],     m.idx_q[jy],    m.idx_v[jz],
                m.idx_q[jz], q0[m.idx_q[jx]], q0[m.idx_q[jy]], q0[m.idx_q[jz]]};
  c.internal.gradient = &adversarialGradient;
  c.internal.potential = &adversarialPotential;
  c.internal.user = &a;
  Rig r = makeRig(c, q0);
  ControllerData& cd = *r.cd;
  CycleRun out;
  out.tank_initial_j = cd.internal.tank.energy_j;
  sim::Data kin(m);
  constexpr double kX = 1.0, kY = 0.6;  // the cycle's size [rad]
  const int leg = static_cast<int>(0.5 / c.dt_s);
  ConfigVector q = q0;
  std::int64_t k = 0;
  for (int n = 0; n < cycles; ++n) {
    for (int phase = 0; phase < 4; ++phase) {
      for (int i = 0; i < leg; ++i, ++k) {
        const double t = smoothstep(static_cast<double>(i + 1) / leg);
        const double xs[4] = {0.0, t, 1.0, 1.0 - t}, ys[4] = {t, 1.0, 1.0 - t, 0.0};
        ConfigVector qa = q0;
        qa[a.x_q] = a.x0 + kX * xs[phase];
        qa[a.y_q] = a.y0 + kY * ys[phase];
        sim::forwardKinematics(m, kin, qa);
        Target tg;
        tg.pose = sim::framePlacement(m, kin, r.cm.frame(5));
        EXPECT_TRUE(setTarget(r.cm, cd, 5, tg, k).isOk());
        EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, cd, q, k).isOk());
        if (cd.internal.scale > 0.0) ++out.switch_on_steps;
      }
    }
    out.per_cycle_j.push_back(cd.ledger.internal.energy_j);
  }
  out.internal_j = cd.ledger.internal.energy_j;
  out.tank_end_j = cd.internal.tank.energy_j;
  out.refilled_j = cd.internal.refilled_j;
  out.overflow_j = cd.internal.tank.overflow_j;
  out.pending_j = cd.ledger.internal.last_power_w * c.dt_s;
  out.gate_energy_j = cd.internal.gate_energy_j;
  return out;
}

// The baseline (the old switch) injects α ½ k X² per cycle without bound; the
// passive gate injects at most what its tank held and was refilled with.
TEST(InternalGate, SwitchPumpsEnergyTheGateDoesNot) {
  constexpr int kCyclesRun = 16;
  const CycleRun sw = runAdversary(InternalSafeguard::kSelfProjectiveSwitch, kCyclesRun, 0.0);
  const CycleRun gate = runAdversary(InternalSafeguard::kSelfProjectiveOnly, kCyclesRun, 0.0);
  const CycleRun filled = runAdversary(InternalSafeguard::kSelfProjectiveOnly, kCyclesRun, 0.5);
  constexpr double kTankMax = 0.5;  // [J], as configured
  std::printf(
      "switch: internal port %.3f J after %d cycles (first %.3f J, last %.3f J per cycle)\n",
      sw.internal_j, kCyclesRun, sw.per_cycle_j[0],
      sw.per_cycle_j[kCyclesRun - 1] - sw.per_cycle_j[kCyclesRun - 2]);
  std::printf("gate: internal port %.4f J (tank %.4f -> %.4f J, gate energy %.4f J)\n",
              gate.internal_j, gate.tank_initial_j, gate.tank_end_j, gate.gate_energy_j);
  std::printf("gate, fill 0.5: internal port %.4f J (tank %.4f -> %.4f J, refilled %.4f J)\n",
              filled.internal_j, filled.tank_initial_j, filled.tank_end_j, filled.refilled_j);
  // the switch: every cycle injects about the same, the total passes any bound
  EXPECT_GT(sw.internal_j, 10.0 * kTankMax);
  for (int n = 1; n < kCyclesRun; ++n) {
    EXPECT_GT(sw.per_cycle_j[n] - sw.per_cycle_j[n - 1], 0.2) << "cycle " << n;
  }
  EXPECT_GT(sw.switch_on_steps, 0u);
  // the gate: ∫Γᵀq̇ ≤ T(0) (s(0) = 0, no refill), and it did act (it is not just off)
  EXPECT_LE(gate.internal_j, gate.tank_initial_j + 1e-3);
  EXPECT_GT(gate.internal_j, 0.1);
  EXPECT_GT(gate.switch_on_steps, 0u);
  // ... what it injected is what the tank and the gated potential gave up (less
  // what a full tank could not take back)
  EXPECT_NEAR(gate.internal_j - gate.pending_j,
              gate.tank_initial_j - gate.tank_end_j - gate.gate_energy_j - gate.overflow_j, 1e-9);
  // refilled from B_a: ∫Γᵀq̇ ≤ T(0) + refill − T(t)
  EXPECT_GT(filled.refilled_j, 0.1);
  EXPECT_LE(filled.internal_j,
            filled.tank_initial_j + filled.refilled_j - filled.tank_end_j + 1e-3);
}

// A residual hovering at the tolerance: the switch chatters, the gate's latch
// (hysteresis 2) opens once and stays open.
struct Hover {
  int x_v, x_q, z_v, z_q;
  double c = 0.0;  // the non-self-projective share, set by the test every step
};
double hoverPotential(const Model&, const ConfigVector& q, void* user) {
  const auto* h = static_cast<const Hover*>(user);
  return 10.0 + q[h->x_q] + h->c * q[h->z_q];
}
void hoverGradient(const Model&, const ConfigVector&, TangentVector& g, void* user) {
  const auto* h = static_cast<const Hover*>(user);
  g[h->x_v] += 1.0;
  g[h->z_v] += h->c;
}

TEST(InternalGate, HoveringResidualDoesNotMakeTheGateChatter) {
  const Model& m = humanoid();
  const auto jx = *m.findJoint("r_elbow"), jz = *m.findJoint("l_elbow");
  for (auto guard :
       {InternalSafeguard::kSelfProjectiveSwitch, InternalSafeguard::kSelfProjectiveOnly}) {
    Hover h{m.idx_v[jx], m.idx_q[jx], m.idx_v[jz], m.idx_q[jz], 1e-3};
    ControllerConfig c;
    for (const char* f : {"l_hand", "l_foot", "r_foot"}) {
      c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
    }
    c.joint_limits = false;
    c.internal.enabled = true;
    c.internal.projection = InternalProjection::kPorts;
    c.internal.project_on = {"l_hand", "l_foot", "r_foot"};
    c.internal.safeguard = guard;
    c.internal.self_projective_tolerance = 1e-3;
    c.internal.gate_hysteresis = 2.0;
    c.internal.tank = {20.0, 0.0, 20.0, 0.0};
    c.internal.gradient = &hoverGradient;
    c.internal.potential = &hoverPotential;
    c.internal.user = &h;
    ConfigVector q = m.neutral();
    q[m.idx_q[jz]] = 0.5;
    Rig r = makeRig(c, q);
    InternalState& st = r.cd->internal;
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    int flips = 0, above = 0, below = 0;
    bool last = false;
    for (int k = 0; k < 3000; ++k) {
      ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, q, k).isOk());
      const bool on = st.self_projective;
      if (k > 0 && on != last) ++flips;
      last = on;
      (st.projection_residual > 1e-3 ? above : below) += 1;
      // the residual is about linear in c: aim the next one at 1e-3 (1 ± 0.3)
      if (st.projection_residual > 0.0) h.c *= 1e-3 * (1.0 + u(rng)) / st.projection_residual;
    }
    EXPECT_GT(above, 500);
    EXPECT_GT(below, 500);
    if (guard == InternalSafeguard::kSelfProjectiveSwitch) {
      EXPECT_GT(flips, 500);  // s jumps 0 ↔ 1 at every crossing
    } else {
      EXPECT_EQ(st.gate_transitions, 1u);  // opened once, never closed
      EXPECT_TRUE(st.gate_open);
      EXPECT_EQ(st.scale, 1.0);
    }
    std::printf("%s: %d crossings of the tolerance, gate transitions %llu, s = %.3f\n",
                internalSafeguardName(guard), flips,
                static_cast<unsigned long long>(st.gate_transitions), st.scale);
  }
}

// A truly self-projective potential (the rest posture of the right elbow, on no
// projected chain): the gate opens fully at its rate, paying α U ds from the tank,
// and then acts exactly as the unguarded task.
TEST(InternalGate, SelfProjectivePotentialOpensTheGateFully) {
  const Model& m = humanoid();
  ControllerConfig c;
  for (const char* f : {"l_hand", "l_foot", "r_foot"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  c.joint_limits = false;
  c.internal.enabled = true;
  c.internal.rest_stiffness = 3.0;
  c.internal.projection = InternalProjection::kPorts;
  c.internal.project_on = {"l_hand", "l_foot", "r_foot"};
  c.internal.safeguard = InternalSafeguard::kSelfProjectiveOnly;
  c.internal.gate_rate_per_s = 4.0;  // fully open after 0.25 s
  c.internal.tank = {2.0, 0.0, 2.0, 0.0};
  ConfigVector q = m.neutral();
  const auto je = *m.findJoint("r_elbow");
  q[m.idx_q[je]] = 0.8;  // U(0) = ½ 3 0.8² = 0.96 J
  Rig r = makeRig(c, q);
  InternalState& st = r.cd->internal;
  double paid_expected = 0.0;
  int full_at = -1;
  for (int k = 0; k < 400; ++k) {
    const double s_before = st.scale;
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, q, k).isOk());
    paid_expected += c.internal.alpha * st.potential_j * (st.scale - s_before);
    if (full_at < 0 && st.scale == 1.0) full_at = k;
    EXPECT_LT(st.projection_residual, 1e-12);
  }
  EXPECT_EQ(full_at, 249);  // s = (k + 1) · rate · dt
  EXPECT_EQ(st.scale, 1.0);
  EXPECT_EQ(st.gate_transitions, 1u);
  EXPECT_NEAR(st.gate_paid_j, paid_expected, 1e-12);
  EXPECT_GT(st.gate_paid_j, 0.1);
  // fully open, the torque is −α Πᵀ∂Uᵀ = −α ∂Uᵀ, unscaled
  EXPECT_LT((st.torque + c.internal.alpha * st.gradient).norm(), 1e-12);
  EXPECT_GT(st.torque.norm(), 0.1);
  // the books: the internal port gave what the tank and the gated potential lost
  const double injected = r.cd->ledger.internal.energy_j;
  EXPECT_GT(injected, 0.1);
  const double pending = r.cd->ledger.internal.last_power_w * c.dt_s;  // charged at the next step
  EXPECT_NEAR(injected - pending, 2.0 - st.tank.energy_j - st.gate_energy_j - st.tank.overflow_j,
              1e-9);
}

}  // namespace
}  // namespace hc::control
