// The numerical reproduction of the paper's section II: the non-prioritised
// controller is passive; prioritised external tasks (eq. 3-4) break passivity
// (the counterexample of eq. 7-8); a projected internal potential injects energy
// at a second port (eq. 13 and after), and an energy tank prevents it.
#include "hc/control/passivity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "alloc_guard.hpp"
#include "hc/control/controller.hpp"

namespace hc::control {
namespace {

using sim::ConfigVector;
using sim::Jacobian;
using sim::JointType;
using sim::Model;
using sim::TangentMatrix;
using sim::TangentVector;

// A planar arm of n revolute links (axes z, links 0.3 m along x), frames "mid"
// (end of link 2) and "tip".
Model planarArm(int n) {
  sim::ModelBuilder b("planar" + std::to_string(n));
  std::size_t parent = 0;
  for (int i = 0; i < n; ++i) {
    sim::Se3 at;
    at.p = Vec3(i == 0 ? 0.0 : 0.3, 0.0, 0.0);
    std::string jn = "j", ln = "l";
    jn += std::to_string(i);
    ln += std::to_string(i);
    parent = *b.addJoint(jn, JointType::kRevolute, parent, at, Vec3::UnitZ(), ln);
    if (i == 1) {
      sim::Se3 end;
      end.p = Vec3(0.3, 0, 0);
      (void)b.addFrame("mid", parent, end);
    }
  }
  sim::Se3 end;
  end.p = Vec3(0.3, 0, 0);
  (void)b.addFrame("tip", parent, end);
  return std::move(b).build().value();
}

TangentMatrix dampingInverse(const sim::DynamicsModel& dyn) {
  return dyn.dampingMatrix().inverse();
}

// Case 1: the controller of eq. 10 with random, moving targets and random gains.
// The power into it through the target ports, Σ fᵢ·v_dᵢ, integrates to at least
// −V(0): it can only give back the energy its springs held at the start.
TEST(Passivity, NonPrioritisedControllerIsPassiveForRandomTargetsAndGains) {
  const Model m = planarArm(4);
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  for (unsigned seed : {1u, 2u, 3u, 4u}) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_real_distribution<double> gain(10.0, 500.0);
    ControllerConfig c;
    c.dt_s = 2e-4;
    c.integrator = sim::IntegratorKind::kRkmk4;
    c.max_first_target_distance_m = 1.0;  // the random targets start up to 0.6 m away
    c.max_first_target_distance_rad = 3.2;
    for (const char* f : {"mid", "tip"}) {
      const double k = gain(rng), kr = gain(rng) / 50.0;
      c.points.push_back(ControlPointConfig::diagonal(f, f, k, k / 20.0, kr, kr / 20.0));
    }
    const ControllerModel cm = ControllerModel::create(m, c).value();
    auto cd = std::make_unique<ControllerData>(m, dyn, cm);
    ConfigVector q = m.neutral();
    Target t[2];
    Vec6 vel[2];
    for (int i = 0; i < 2; ++i) {
      t[i].pose.p = Vec3(0.3 + 0.3 * u(rng), 0.3 * u(rng), 0.0);
      vel[i] << 0.3 * u(rng), 0.3 * u(rng), 0, 0, 0, 0.5 * u(rng);
      t[i].twist = vel[i];
      ASSERT_TRUE(setTarget(cm, *cd, i, t[i], 0).isOk());
    }
    ASSERT_TRUE(computeVelocity(m, dyn, cm, *cd, q).isOk());
    const double v0 = totalSpringEnergy(cm, *cd);
    PortEnergy port;
    for (int step = 0; step < 20000; ++step) {  // 4 s
      // the power in through the target side of both springs, at this state
      double p = 0.0;
      for (int i = 0; i < 2; ++i) p += cd->wrench[i].dot(t[i].twist);
      port.add(p, c.dt_s);
      for (int i = 0; i < 2; ++i) {
        // targets move with their twist; now and then the twist changes at random
        if (step % 2000 == 0) vel[i] << 0.3 * u(rng), 0.3 * u(rng), 0, 0, 0, 0.5 * u(rng);
        t[i].twist = vel[i];
        t[i].pose.p += vel[i].head<3>() * c.dt_s;
        t[i].pose.R = sim::expSo3(vel[i].tail<3>() * c.dt_s) * t[i].pose.R;
        ASSERT_TRUE(setTarget(cm, *cd, i, t[i], step).isOk());
      }
      ASSERT_TRUE(controllerStep(m, dyn, cm, *cd, q, step).isOk());
    }
    // bounded below by the initial spring energy (with a margin for the time discretisation)
    EXPECT_GE(port.min_energy_j, -v0 - 1e-3 * (1.0 + v0)) << "seed " << seed;
  }
}

// Case 2 (eq. 3-8) on the controller: two external ports at the tip (J₂ = J₁).
// Task 1 is a wrench port with W₁; task 2 the wrench W₂ given to the internal
// task as its user gradient ∂U = −J₂ᵀW₂ and projected by Π₁ᵀ (kPorts on a
// control point at the tip whose spring is negligible, K = B_c = 1e-9), so
// Γ = J₁ᵀW₁ + Π₁ᵀJ₂ᵀW₂ (eq. 3). With W₁ = −½W₂ (eq. 7) the power at the two
// ports, W₁ᵀV₁ (the ledger's) + W₂ᵀV₂ (V₂ = J₁q̇, the point's velocity), is
// −¼W₂ᵀJ₂B_a⁻¹J₂ᵀW₂ < 0 at every step (eq. 8) and the energy falls without bound.
// The controller's discrete form changes nothing here: the power is booked at the
// step's q with its q̇ (Lie–Euler), where eq. 8 holds exactly; the weak spring
// and the projection damping ε (1e-12 here; at the default 1e-8 the mismatch
// reaches 2e-4 W where J B_a⁻¹ Jᵀ is least well conditioned) move it by < 1e-4 W. The baseline: the
// same wrenches with the projection off (Γ = J₁ᵀ(W₁ + W₂)) take nothing out.
struct TaskTwo {
  const ControllerData* cd = nullptr;
  Vec6 w2 = Vec6::Zero();  // [N; N·m]
};

void taskTwoGradient(const Model&, const ConfigVector&, TangentVector& g, void* user) {
  const auto* t = static_cast<const TaskTwo*>(user);
  g.noalias() -= t->cd->Jw[0].transpose() * t->w2;  // J₂ = the port's Jacobian, at q
}

struct EquationEight {
  PortEnergy energy;
  double energy_at_half_j = 0.0;
  double worst_mismatch_w = 0.0;  // max |P − eq. 8| [W]
  int non_negative_steps = 0;
};

EquationEight runEquationEight(InternalProjection projection) {
  const Model m = planarArm(4);
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  TaskTwo task;
  ControllerConfig c;
  c.dt_s = 1e-3;
  c.points.push_back(ControlPointConfig::diagonal("task2", "tip", 1e-9, 1e-9, 1e-9, 1e-9));
  c.wrench_ports = {{"task1", "tip"}};
  c.internal.enabled = true;
  c.internal.gradient = &taskTwoGradient;
  c.internal.user = &task;
  c.internal.projection = projection;
  c.internal.project_on = {"task2"};
  c.internal.projection_damping = 1e-12;  // ε: the eq. 8 mismatch is ε over J B_a⁻¹ Jᵀ's least σ
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  task.cd = cd.get();
  ConfigVector q = m.neutral();
  q << 0.3, 0.5, -0.4, 0.8;
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  const std::size_t tip = *m.findFrame("tip");
  Target hold;
  hold.pose = sim::framePlacement(m, d, tip);
  EXPECT_TRUE(setTarget(cm, *cd, 0, hold, 0).isOk());
  Jacobian J1(6, m.nv);
  EquationEight out;
  for (int step = 0; step < 4000; ++step) {
    sim::forwardKinematics(m, d, q);
    sim::computeFrameJacobian(m, d, tip, J1);
    // any direction; scaled so that eq. 8 takes 1 W out at every instant
    Vec6 w2;
    w2 << std::cos(1e-3 * step), 1.0, 0, 0, 0, 0.2;
    w2 *= std::sqrt(4.0 / w2.dot(J1 * cd->Ba_inv * J1.transpose() * w2));
    task.w2 = w2;
    EXPECT_TRUE(setPortWrench(cm, *cd, 0, -0.5 * w2, step).isOk());  // eq. 7
    EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, step).isOk());
    const double power = cd->ledger.wrenches[0].last_power_w + w2.dot(cd->velocity[0]);
    const double eq8 = -0.25 * w2.dot(J1 * cd->Ba_inv * J1.transpose() * w2);  // −1 W
    out.worst_mismatch_w = std::max(out.worst_mismatch_w, std::abs(power - eq8));
    if (power >= 0.0) ++out.non_negative_steps;
    out.energy.add(power, c.dt_s);
    if (step == 1999) out.energy_at_half_j = out.energy.energy_j;
  }
  return out;
}

TEST(Passivity, PrioritisedExternalTasksBreakPassivityAsInEquationEight) {
  const EquationEight e = runEquationEight(InternalProjection::kPorts);
  EXPECT_EQ(e.non_negative_steps, 0);   // < 0 at every step
  EXPECT_LT(e.worst_mismatch_w, 1e-4);  // eq. 8 holds (of 1 W)
  // −1 W for 2 s, then for 4 s: the deficit grows with time, without a lower bound
  EXPECT_NEAR(e.energy_at_half_j, -2.0, 1e-3);
  EXPECT_NEAR(e.energy.energy_j, -4.0, 1e-3);
  EXPECT_FALSE(e.energy.passiveWithin(3.9));
  // the baseline: unprojected, the two wrenches only push (W₁ + W₂)ᵀJB_a⁻¹Jᵀ(W₁ + W₂) >= 0 in
  const EquationEight g = runEquationEight(InternalProjection::kNone);
  EXPECT_GE(g.energy.min_energy_j, -1e-9);
  EXPECT_GT(g.energy.energy_j, 0.5);
}

// Case 3 (eq. 11-15) on the controller: the tip held by its spring (port 1, the
// projection's port), a static rest-posture potential U = ½k|q|² (no time
// dependence), and at "mid" (port 2) an adversary that knows the controller's
// state and picks the wrench that makes the internal task do the most work net
// of what the controller stores (as hc-scenario's passivity cases). Unprojected
// (Γ = −α∂Uᵀ, a gradient) the internal work stays within αU(0); projected by Π₁ᵀ
// it does not (the projected torque is no gradient); with the tank
// (InternalSafeguard::kTank, EnergyTank::affordableScale) it stays within what
// the tank held and was refilled with, and the ports within −(S(0) + T(0)).
struct InternalCase {
  double alpha_u0_j = 0.0, storage0_j = 0.0;
  double internal_work_j = 0.0;  // the ledger's ∫ Γ_intᵀq̇ dt [J]
  double external_min_j = 0.0;   // the ledger's observer minimum [J]
  double tank_min_j = 1e300, tank_filled_j = 0.0, tank_spent_j = 0.0, tank_final_j = 0.0;
  double ledger_over_spent_j = 0.0;  // ∫ Γ_intᵀq̇ − what the tank paid out [J]
};

InternalCase runInternalCase(InternalProjection projection, InternalSafeguard safeguard,
                             double seconds) {
  const Model m = planarArm(4);
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  ControllerConfig c;
  c.dt_s = 1e-3;
  c.points.push_back(ControlPointConfig::diagonal("tip", "tip", 20.0, 1.0, 2.0, 0.1));
  c.wrench_ports = {{"environment", "mid"}};
  c.internal.enabled = true;
  c.internal.rest_stiffness = 10.0;  // [N·m/rad], the rest at q = 0
  c.internal.alpha = 1.0;
  c.internal.projection = projection;
  c.internal.project_on = {"tip"};
  c.internal.safeguard = safeguard;
  c.internal.tank = {0.5, 0.0, 0.5, 0.5};  // T(0), floor, cap [J], refill share
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  ConfigVector q = m.neutral();
  q << 0.3, 0.5, -0.4, 0.8;
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  const std::size_t mid = *m.findFrame("mid");
  Target hold;
  hold.pose = sim::framePlacement(m, d, *m.findFrame("tip"));
  EXPECT_TRUE(setTarget(cm, *cd, 0, hold, 0).isOk());
  Jacobian J2(6, m.nv);
  TangentVector x(m.nv), other(m.nv), cvec(m.nv);
  Eigen::Matrix<double, 6, 6> M;
  Vec6 W = Vec6::Zero();
  InternalCase out;
  const int steps = static_cast<int>(seconds / c.dt_s);
  for (int step = 0; step < steps; ++step) {
    sim::forwardKinematics(m, d, q);
    sim::computeFrameJacobian(m, d, mid, J2);
    if (step > 0) {
      x = cd->Jw[0].transpose() * W;
      cd->dyn.solveFactoredInPlace(x);
      other = cd->qdot - x;
      cvec = cd->J[0].transpose() * (cm.stiffness(0) * cd->error[0]);
      cvec -= c.internal.alpha * cd->internal.gradient;
      cd->dyn.solveFactoredInPlace(cvec);
      for (int col = 0; col < 6; ++col) {
        x = J2.row(col).transpose();
        cd->dyn.solveFactoredInPlace(x);
        M.col(col) = J2 * x;
      }
      M = (0.5 * (M + M.transpose())).eval();
      M.diagonal().array() += 1e-9;  // the planar arm's out-of-plane rows are zero
      W = -0.5 * M.ldlt().solve(J2 * other + J2 * cvec);
      if (W.head<3>().norm() > 200.0) W *= 200.0 / W.head<3>().norm();
    }
    EXPECT_TRUE(setPortWrench(cm, *cd, 0, W, step).isOk());
    EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, step).isOk());
    if (step == 0) out.alpha_u0_j = c.internal.alpha * cd->internal.potential_j;
    out.tank_min_j = std::min(out.tank_min_j, cd->internal.tank.energy_j);
  }
  const EnergyLedger& L = cd->ledger;
  out.storage0_j = L.initial_storage_j;
  out.internal_work_j = L.internal.energy_j;
  out.external_min_j = L.external.min_energy_j;
  const EnergyTank& t = cd->internal.tank;
  out.tank_filled_j = t.filled_j;
  out.tank_spent_j = t.spent_j;
  out.tank_final_j = t.energy_j;
  out.ledger_over_spent_j = L.internal.energy_j - t.spent_j;
  return out;
}

TEST(Passivity, ProjectedInternalPotentialIsNoGradientUnlessTanked) {
  const InternalCase grad =
      runInternalCase(InternalProjection::kNone, InternalSafeguard::kNone, 10.0);
  const InternalCase proj5 =
      runInternalCase(InternalProjection::kPorts, InternalSafeguard::kNone, 5.0);
  const InternalCase proj10 =
      runInternalCase(InternalProjection::kPorts, InternalSafeguard::kNone, 10.0);
  const InternalCase tank =
      runInternalCase(InternalProjection::kPorts, InternalSafeguard::kTank, 10.0);
  std::printf(
      "internal work: gradient %.3f J (aU(0) = %.3f J); projected %.3f J (5 s), %.3f J "
      "(10 s); tank %.3f J (spent %.3f, refilled %.3f J); port minima %.3f / %.3f / %.3f J\n",
      grad.internal_work_j, grad.alpha_u0_j, proj5.internal_work_j, proj10.internal_work_j,
      tank.internal_work_j, tank.tank_spent_j, tank.tank_filled_j, grad.external_min_j,
      proj10.external_min_j, tank.external_min_j);
  ASSERT_GT(grad.alpha_u0_j, 0.5);
  // the gradient: the internal task gives no more than αU(0), the ports within −(S(0) + αU(0))
  EXPECT_LE(grad.internal_work_j, grad.alpha_u0_j + 1e-6);
  EXPECT_GE(grad.external_min_j, -(grad.storage0_j + grad.alpha_u0_j) - 1e-6);
  // projected: the same adversary gets more than αU(0) of work out of it, and more with time
  EXPECT_GT(proj10.internal_work_j, 2.0 * proj10.alpha_u0_j);
  EXPECT_GT(proj10.internal_work_j, 1.5 * proj5.internal_work_j);
  // the tank: what the internal task did (the ledger) is no more than the tank paid
  // (T(0) − T + filled), it never went below its floor, and the ports stay within
  // −(S(0) + T(0)): the refill is a share of B_a's dissipation, energy the ledger
  // has already counted as lost
  EXPECT_LE(tank.ledger_over_spent_j, 1e-6);
  EXPECT_NEAR(tank.tank_spent_j, 0.5 - tank.tank_final_j + tank.tank_filled_j, 1e-9);
  EXPECT_GE(tank.tank_min_j, -1e-12);
  EXPECT_LE(tank.internal_work_j, 0.5 + tank.tank_filled_j + 1e-6);
  EXPECT_GE(tank.external_min_j, -(tank.storage0_j + 0.5) - 1e-6);
}

TEST(Passivity, ProjectorIsOrthogonalOntoTheKernel) {
  const Model m = planarArm(4);
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  const TangentMatrix Bi = dampingInverse(dyn);
  sim::Data d(m);
  ConfigVector q(4);
  q << 0.2, -0.7, 1.1, 0.4;
  sim::forwardKinematics(m, d, q);
  Jacobian J(6, 4);
  sim::computeFrameJacobian(m, d, *m.findFrame("tip"), J);
  TangentMatrix Pt(4, 4);
  nullSpaceProjector(J, Bi, 1e-12, Pt);
  EXPECT_LT((Pt - Pt.transpose()).norm(), 1e-9);  // symmetric
  EXPECT_LT((Pt * Pt - Pt).norm(), 1e-6);         // idempotent
  Jacobian JB(6, 4), JBP(6, 4);
  JB.noalias() = J * Bi;
  JBP.noalias() = JB * Pt;
  EXPECT_LT(JBP.cwiseAbs().maxCoeff(), 1e-6);  // into Ker(J B_a⁻¹)
  EXPECT_NEAR(Pt.trace(), 1.0, 1e-6);          // 4 joints − rank 3
  // B_a⁻¹ Π₁ᵀ is symmetric PSD (the paper's argument for eq. 13)
  const TangentMatrix BP = Bi * Pt;
  EXPECT_LT((BP - BP.transpose()).norm(), 1e-9);
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 1000; ++i) nullSpaceProjector(J, Bi, 1e-12, Pt);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

// The paper's eq. 14 holds its proof only for a scalar B_a. The issue's
// counterexample: B_a = diag(1, 4), J = [1 1], ∂U = (1, 0.5). With q̇ =
// −B_a⁻¹Πᵀ∂Uᵀ the orthogonal projector gives dU/dt = +1/34 (= 0.0294, computed
// by hand: Πᵀ = I − AᵀA/|A|², A = [1, 1/4]) and the weighted one −1/20 (Πᵀ = I −
// Jᵀ J B_a⁻¹ / (J B_a⁻¹ Jᵀ), J B_a⁻¹ Jᵀ = 5/4). Both keep J q̇ = 0. Then random
// diagonal B_a (per joint, 1:100) and J: the weighted never climbs, the
// orthogonal does.
TEST(Passivity, WeightedProjectorCorrectsEquationFourteen) {
  Jacobian J = Jacobian::Zero(6, 2);
  J.row(0) << 1.0, 1.0;
  TangentMatrix Bi = TangentMatrix::Zero(2, 2);
  Bi.diagonal() << 1.0, 0.25;
  TangentVector g(2);
  g << 1.0, 0.5;
  TangentMatrix Pe(2, 2), Pw(2, 2);
  nullSpaceProjector(J, Bi, 1e-14, Pe);
  weightedNullSpaceProjector(J, Bi, 1e-14, Pw);
  const TangentVector qe = -Bi * Pe * g, qw = -Bi * Pw * g;
  EXPECT_NEAR(g.dot(qe), 1.0 / 34.0, 1e-9);
  EXPECT_NEAR(g.dot(qw), -1.0 / 20.0, 1e-9);
  EXPECT_LT(std::abs((J * qe)(0)), 1e-12);
  EXPECT_LT(std::abs((J * qw)(0)), 1e-12);
  const TangentMatrix BPw = Bi * Pw, BPe = Bi * Pe;
  EXPECT_LT((BPw - BPw.transpose()).norm(), 1e-12);  // symmetric
  EXPECT_GT((BPe - BPe.transpose()).norm(), 0.1);    // not: the paper's step fails
  // random per-joint damping and Jacobians
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0), lg(0.0, 2.0);
  int climbs_e = 0, climbs_w = 0;
  for (int k = 0; k < 1000; ++k) {
    const int n = 7, rows = 3;
    Jacobian Jr = Jacobian::Zero(6, n);
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < n; ++c) Jr(r, c) = u(rng);
    }
    TangentMatrix B = TangentMatrix::Zero(n, n);
    for (int c = 0; c < n; ++c) B(c, c) = std::pow(10.0, -lg(rng));
    TangentVector gr(n);
    for (int c = 0; c < n; ++c) gr[c] = u(rng);
    TangentMatrix P1(n, n), P2(n, n);
    nullSpaceProjector(Jr, B, 1e-12, P1);
    weightedNullSpaceProjector(Jr, B, 1e-12, P2);
    climbs_e += -gr.dot(B * P1 * gr) > 1e-9 ? 1 : 0;
    climbs_w += -gr.dot(B * P2 * gr) > 1e-9 ? 1 : 0;
    ASSERT_LT((Jr * B * P2).cwiseAbs().maxCoeff(), 1e-6) << k;
  }
  std::printf("random B_a (1:100), 1000 draws: dU/dt > 0 with eq. 14 in %d, weighted in %d\n",
              climbs_e, climbs_w);
  EXPECT_EQ(climbs_w, 0);
  EXPECT_GT(climbs_e, 10);
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 1000; ++i) weightedNullSpaceProjector(J, Bi, 1e-12, Pw);
  EXPECT_EQ(guard.allocations(), 0u);
}

TEST(Passivity, TankNeverGoesBelowItsFloorNorAboveItsCap) {
  EnergyTank tank;
  tank.energy_j = 1.0;
  tank.min_j = 0.1;
  tank.max_j = 1.5;
  double got = 0.0;
  for (int i = 0; i < 100; ++i) got += tank.withdraw(50.0, 1e-3) * 50.0 * 1e-3;
  EXPECT_NEAR(got, 0.9, 1e-12);
  EXPECT_NEAR(tank.energy_j, 0.1, 1e-12);
  EXPECT_EQ(tank.withdraw(10.0, 1e-3), 0.0);
  tank.deposit(10.0);
  EXPECT_NEAR(tank.energy_j, 1.5, 1e-12);
  EXPECT_EQ(tank.withdraw(-20.0, 1e-2), 1.0);  // an absorbing action refills (up to the cap)
  EXPECT_NEAR(tank.energy_j, 1.5, 1e-12);
}

}  // namespace
}  // namespace hc::control
