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

// Case 2 (eq. 3-8): two external ports with J₂ = J₁, port 2 projected into the
// null space of port 1 (Π₁ᵀ, eq. 14), and W₁ = −½W₂ so that J₁ᵀW₁ + ½J₂ᵀW₂ = 0:
// the power is −¼ W₂ᵀJ₂B_a⁻¹J₂ᵀW₂ < 0 at every instant and the energy falls without bound.
TEST(Passivity, PrioritisedExternalTasksBreakPassivityAsInEquationEight) {
  const Model m = planarArm(4);
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  const TangentMatrix Bi = dampingInverse(dyn);
  sim::Data d(m);
  ConfigVector q = m.neutral();
  q << 0.3, 0.5, -0.4, 0.8;
  const std::size_t tip = *m.findFrame("tip");
  Jacobian J1(6, m.nv);
  TangentMatrix Pt(m.nv, m.nv);
  const double dt = 1e-3;
  PortEnergy energy;
  double energy_at_half = 0.0;
  double worst_mismatch = 0.0;
  for (int step = 0; step < 4000; ++step) {
    sim::forwardKinematics(m, d, q);
    sim::computeFrameJacobian(m, d, tip, J1);
    nullSpaceProjector(J1, Bi, 1e-10, Pt);
    // any direction; scaled so that eq. 8 takes 1 W out at every instant
    Vec6 W2;
    W2 << std::cos(1e-3 * step), 1.0, 0, 0, 0, 0.2;
    W2 *= std::sqrt(4.0 / W2.dot(J1 * Bi * J1.transpose() * W2));
    const Vec6 W1 = -0.5 * W2;
    const TangentVector gamma = J1.transpose() * W1 + Pt * (J1.transpose() * W2);  // eq. 3
    const TangentVector qdot = Bi * gamma;                                         // eq. 2
    const Vec6 V = J1 * qdot;  // V₁ = V₂ (J₂ = J₁)
    const double power = W1.dot(V) + W2.dot(V);
    const double eq8 = -0.25 * W2.dot(J1 * Bi * J1.transpose() * W2);
    worst_mismatch = std::max(worst_mismatch, std::abs(power - eq8));
    ASSERT_LT(power, 0.0) << "step " << step;
    energy.add(power, dt);
    if (step == 1999) energy_at_half = energy.energy_j;
    q += qdot * dt;
  }
  EXPECT_LT(worst_mismatch, 1e-4);  // eq. 8 holds (of 1 W; up to the projector damping)
  // −1 W for 2 s, then for 4 s: the deficit grows with time, without a lower bound
  EXPECT_NEAR(energy_at_half, -2.0, 1e-3);
  EXPECT_NEAR(energy.energy_j, -4.0, 1e-3);
  EXPECT_FALSE(energy.passiveWithin(3.9));
}

// Case 3 (eq. 11-15): a redundant arm keeps its tip port 1 still (W₁ = 0) while an
// internal potential U = ½k|q − q_rest(t)|², projected by Π₁ᵀ (eq. 14), drags it
// along its self-motion; port 2 (the "mid" frame) meets an adversarial wrench W₂.
// Without a tank the energy through port 2 falls without bound; with the tank
// the internal action only spends what the tank holds, and port 2 stays above −T₀.
struct InternalCase {
  double final_energy_j, min_energy_j;
};

InternalCase runInternalCase(bool with_tank, double seconds) {
  const Model m = planarArm(4);
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  const TangentMatrix Bi = dampingInverse(dyn);
  sim::Data d(m);
  ConfigVector q = m.neutral();
  q << 0.3, 0.5, -0.4, 0.8;
  const std::size_t tip = *m.findFrame("tip"), mid = *m.findFrame("mid");
  Jacobian J1(6, m.nv), J2(6, m.nv);
  TangentMatrix Pt(m.nv, m.nv);
  const double dt = 1e-3, k = 50.0, alpha = 1.0;  // k [N·m/rad]
  EnergyTank tank;
  tank.energy_j = 0.5;
  tank.max_j = 0.5;
  PortEnergy port2;
  const int steps = static_cast<int>(seconds / dt);
  for (int step = 0; step < steps; ++step) {
    const double t = step * dt;
    sim::forwardKinematics(m, d, q);
    sim::computeFrameJacobian(m, d, tip, J1);
    sim::computeFrameJacobian(m, d, mid, J2);
    nullSpaceProjector(J1, Bi, 1e-10, Pt);
    // a rest posture that keeps moving (a gait-like internal target)
    TangentVector q_rest = q;
    q_rest[1] = 0.5 + 0.6 * std::sin(2.0 * t);
    q_rest[2] = -0.4 + 0.6 * std::cos(1.3 * t);
    const TangentVector grad = k * (q - q_rest);
    TangentVector gamma_int = -alpha * (Pt * grad);
    // the adversary at port 2 pushes against where the internal action moves it, with
    // the strength that takes the most energy out: W₂ = −γu, γ = |u|²/(2uᵀMu)
    const Vec6 u = J2 * (Bi * gamma_int);
    const Vec6 Mu = J2 * (Bi * (J2.transpose() * u));
    const double den = u.dot(Mu);
    const Vec6 W2 = den > 1e-12 ? Vec6(-(u.squaredNorm() / (2.0 * den)) * u) : Vec6::Zero();
    TangentVector qdot = Bi * (J2.transpose() * W2 + gamma_int);
    if (with_tank) {
      // the internal action delivers Γ_intᵀq̇: the tank pays for it, or it is scaled down
      const double s = tank.withdraw(gamma_int.dot(qdot), dt);
      gamma_int *= s;
      qdot = Bi * (J2.transpose() * W2 + gamma_int);
    }
    port2.add(W2.dot(J2 * qdot), dt);
    q += qdot * dt;
  }
  return {port2.energy_j, port2.min_energy_j};
}

TEST(Passivity, ProjectedInternalPotentialInjectsEnergyAtASecondPortUnlessTanked) {
  const InternalCase free5 = runInternalCase(false, 5.0);
  const InternalCase free10 = runInternalCase(false, 10.0);
  EXPECT_LT(free5.final_energy_j, 0.0);
  EXPECT_LT(free10.final_energy_j, 2.0 * free5.final_energy_j);  // keeps falling, faster
  EXPECT_LT(free10.final_energy_j, -0.5);  // past any bound the tank would allow
  const InternalCase tank10 = runInternalCase(true, 10.0);
  EXPECT_GE(tank10.min_energy_j, -0.5 - 1e-9);  // β² = the tank's initial energy
  std::printf("port-2 energy: no tank %.3f J (5 s), %.3f J (10 s); with tank min %.3f J\n",
              free5.final_energy_j, free10.final_energy_j, tank10.min_energy_j);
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
