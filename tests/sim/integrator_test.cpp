#include "hc/sim/integrator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/sim/dynamics.hpp"
#include "test_models.hpp"

namespace hc::sim {
namespace {

// A model whose field has a known solution. Joint "time" (prismatic) carries t
// itself (ṫ = 1), so the field is autonomous; then
//   revolute θ:  θ̇ = cos t                        → θ(t) = sin t
//   spherical R: ω_body = exp(−t² b̂) a + 2t b      → R(t) = exp(t â) exp(t² b̂)
//   free M:      ξ_body = Ad(Exp(−t²B)) A + 2t B   → M(t) = Exp(tA) Exp(t²B)
struct KnownSolution {
  Model model;
  Vec3 a{0.7, -0.3, 0.5}, b{-0.2, 0.6, 0.4};
  Vec6 A, B;

  KnownSolution() {
    ModelBuilder mb("known");
    (void)mb.addJoint("time", JointType::kPrismatic, 0, Se3::identity(), Vec3::UnitX(), "clock");
    (void)mb.addJoint("hinge", JointType::kRevolute, 0, Se3::identity(), Vec3::UnitZ(), "h");
    (void)mb.addJoint("ball", JointType::kSpherical, 0, Se3::identity(), {}, "s");
    (void)mb.addJoint("root", JointType::kFree, 0, Se3::identity(), {}, "f");
    model = std::move(mb).build().value();
    A << 0.4, -0.1, 0.3, 0.5, 0.2, -0.6;
    B << -0.2, 0.3, 0.1, 0.3, -0.4, 0.2;
  }

  void field(const ConfigVector& q, TangentVector& v) const noexcept {
    const double t = q[0];
    v.resize(model.nv);
    v[0] = 1.0;
    v[1] = std::cos(t);
    v.segment<3>(2) = expSo3(-t * t * b) * a + 2.0 * t * b;
    v.segment<6>(5) = adjoint(expSe3(-t * t * B)) * A + 2.0 * t * B;
  }

  ConfigVector exact(double t) const {
    ConfigVector q = model.neutral();
    q[0] = t;
    q[1] = std::sin(t);
    const Quat r(expSo3(t * a) * expSo3(t * t * b));
    q.segment<4>(2) << r.x(), r.y(), r.z(), r.w();
    const Se3 M = expSe3(t * A) * expSe3(t * t * B);
    const Quat rm(M.R);
    q.segment<3>(6) = M.p;
    q.segment<4>(9) << rm.x(), rm.y(), rm.z(), rm.w();
    return q;
  }
};

double errorAt(const KnownSolution& ks, IntegratorKind kind, int steps, double T) {
  IntegratorData d(ks.model);
  ConfigVector q = ks.exact(0.0);
  const double h = T / steps;
  auto f = [&ks](const ConfigVector& qq, TangentVector& v) noexcept { ks.field(qq, v); };
  for (int i = 0; i < steps; ++i) integratorStep(ks.model, kind, d, f, q, h, q);
  TangentVector e;
  difference(ks.model, ks.exact(T), q, e);
  return e.norm();
}

double observedOrder(IntegratorKind kind, const std::vector<int>& steps) {
  KnownSolution ks;
  std::vector<double> err;
  for (int n : steps) err.push_back(errorAt(ks, kind, n, 1.5));
  // least-squares slope of log(error) against log(h)
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(steps.size());
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const double x = std::log(1.5 / steps[i]), y = std::log(err[i]);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

TEST(Integrators, ExactSolutionIsRight) {
  // the known solution itself, by finite differences against the field
  KnownSolution ks;
  const double t = 0.8, eps = 1e-6;
  TangentVector fd, v;
  difference(ks.model, ks.exact(t - eps), ks.exact(t + eps), fd);
  fd /= 2 * eps;
  ks.field(ks.exact(t), v);
  EXPECT_LT((fd - v).norm(), 1e-8);
}

TEST(Integrators, ConvergenceOrdersAreOneTwoFour) {
  const double p1 = observedOrder(IntegratorKind::kLieEuler, {40, 80, 160, 320});
  const double p2 = observedOrder(IntegratorKind::kRkmk2, {40, 80, 160, 320});
  const double p4 = observedOrder(IntegratorKind::kRkmk4, {10, 20, 40, 80});
  EXPECT_NEAR(p1, 1.0, 0.15) << "Lie-Euler";
  EXPECT_NEAR(p2, 2.0, 0.15) << "RKMK2";
  EXPECT_NEAR(p4, 4.0, 0.25) << "RKMK4";
  std::printf("observed orders: Lie-Euler %.3f, RKMK2 %.3f, RKMK4 %.3f\n", p1, p2, p4);
}

TEST(Integrators, Rkmk4NeedsTheDexpInverseCorrection) {
  // the same scheme with dexp⁻¹ left out drops to order 2 on this field
  KnownSolution ks;
  auto f = [&ks](const ConfigVector& qq, TangentVector& v) noexcept { ks.field(qq, v); };
  auto naive = [&](int steps) {
    IntegratorData d(ks.model);
    ConfigVector q = ks.exact(0.0);
    const double h = 1.5 / steps;
    for (int i = 0; i < steps; ++i) {
      f(q, d.k1);
      integrate(ks.model, q, d.k1, 0.5 * h, d.q_stage);
      f(d.q_stage, d.k2);
      integrate(ks.model, q, d.k2, 0.5 * h, d.q_stage);
      f(d.q_stage, d.k3);
      integrate(ks.model, q, d.k3, h, d.q_stage);
      f(d.q_stage, d.k4);
      d.u = (d.k1 + 2.0 * d.k2 + 2.0 * d.k3 + d.k4) / 6.0;
      integrate(ks.model, q, d.u, h, q);
    }
    TangentVector e;
    difference(ks.model, ks.exact(1.5), q, e);
    return e.norm();
  };
  const double ratio = naive(20) / naive(40);
  const double rkmk =
      errorAt(ks, IntegratorKind::kRkmk4, 20, 1.5) / errorAt(ks, IntegratorKind::kRkmk4, 40, 1.5);
  EXPECT_LT(std::log2(ratio), 3.0);
  EXPECT_GT(std::log2(rkmk), 3.6);
}

TEST(Integrators, QuaternionsStayUnit) {
  KnownSolution ks;
  auto f = [&ks](const ConfigVector& qq, TangentVector& v) noexcept { ks.field(qq, v); };
  for (IntegratorKind k :
       {IntegratorKind::kLieEuler, IntegratorKind::kRkmk2, IntegratorKind::kRkmk4}) {
    IntegratorData d(ks.model);
    ConfigVector q = ks.exact(0.0);
    for (int i = 0; i < 5000; ++i) integratorStep(ks.model, k, d, f, q, 1e-3, q);
    EXPECT_NEAR(q.segment<4>(2).norm(), 1.0, 1e-14) << integratorName(k);
    EXPECT_NEAR(q.segment<4>(9).norm(), 1.0, 1e-14) << integratorName(k);
  }
}

TEST(Integrators, NamesRoundTrip) {
  for (IntegratorKind k :
       {IntegratorKind::kLieEuler, IntegratorKind::kRkmk2, IntegratorKind::kRkmk4}) {
    EXPECT_EQ(*parseIntegrator(integratorName(k)), k);
  }
  auto bad = parseIntegrator("rk45");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("lie_euler, rkmk2 or rkmk4"), std::string::npos);
}

// The manikin's own field, eq. 2 with gravity: one step of each integrator per
// cycle allocates nothing.
TEST(Integrators, StepsOnTheDynamicsFieldDoNotAllocate) {
  const Model m = simtest::makeTree();
  DynamicsConfig c;
  c.gravity = true;
  const DynamicsModel dm = DynamicsModel::create(m, c).value();
  Data d(m);
  DynamicsData dd(m, dm);
  IntegratorData id(m);
  const TangentVector tau = TangentVector::Constant(m.nv, 0.5);
  auto f = [&](const ConfigVector& q, TangentVector& qdot) noexcept {
    (void)solveVelocity(m, dm, d, dd, q, tau, qdot);
  };
  ConfigVector q = m.neutral();
  integratorStep(m, IntegratorKind::kRkmk4, id, f, q, 1e-3, q);  // warm-up
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 1000; ++i) {
    integratorStep(m, IntegratorKind::kLieEuler, id, f, q, 1e-3, q);
    integratorStep(m, IntegratorKind::kRkmk2, id, f, q, 1e-3, q);
    integratorStep(m, IntegratorKind::kRkmk4, id, f, q, 1e-3, q);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_TRUE(q.allFinite());
}

}  // namespace
}  // namespace hc::sim
