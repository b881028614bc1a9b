// Cost of the LCP solvers on contact-like problems: n normal contact rows on the
// default humanoid (36 DOF), W = J_c H⁻¹ J_cᵀ + R with H the controller matrix
// (B_a plus two hand springs, eq. 10) and R a small compliance (5 % of diag W,
// which makes W definite when n > nv), b = J_c v_free + gaps ≥ 0 [m/s]. PGS cold (from
// λ = 0) and warm (from the last cycle's λ, b moved by up to 1 mm/s), and
// Lemke. Nothing is asserted; the figures go to the README.
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>

#include "hc/contact/lcp.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"

namespace {

using namespace hc::contact;
using namespace hc::sim;

struct ContactProblem {
  LcpMatrix W;
  LcpVector b;       // this cycle
  LcpVector b_next;  // the next cycle: the bodies moved a little
};

const Model& humanoid() {
  static const Model m = [] {
    auto r = loadHumanoid();
    if (!r) {
      std::fprintf(stderr, "lcp_bench: %s\n", r.error().message.c_str());
      std::exit(1);
    }
    return std::move(r).value();
  }();
  return m;
}

std::unique_ptr<ContactProblem> contactProblem(int n) {
  const Model& m = humanoid();
  std::mt19937_64 rng(static_cast<unsigned>(1000 + n));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ConfigVector q(m.nq);
  for (int i = 0; i < m.nq; ++i) q[i] = 0.5 * u(rng);
  normalizeConfiguration(m, q);
  Data d(m);
  forwardKinematics(m, d, q);

  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  TangentMatrix H = dm.dampingMatrix();
  Jacobian J;
  for (const char* hand : {"l_hand", "r_hand"}) {
    computeFrameJacobian(m, d, *m.findFrame(hand), J);
    H.noalias() += 50.0 * J.transpose() * J;
  }
  const Eigen::LDLT<TangentMatrix> ldlt(H);

  // contact i: a point 0–10 cm from a random body's origin, a random normal
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(hc::kMaxConstraintRows),
                static_cast<int>(hc::kMaxDof)>
      Jc(n, m.nv);
  std::uniform_int_distribution<std::size_t> body(1, m.nbodies - 1);
  for (int i = 0; i < n; ++i) {
    computeFrameJacobian(m, d, m.body_frame[body(rng)], J);
    const Vec3 r = 0.1 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 normal = Vec3(u(rng), u(rng), u(rng)).normalized();
    // v_point = v + ω × r = (J_lin − [r]× J_ang) v
    for (int k = 0; k < m.nv; ++k) {
      const Vec3 vk = J.col(k).head<3>() + J.col(k).tail<3>().cross(r);
      Jc(i, k) = normal.dot(vk);
    }
  }
  auto p = std::make_unique<ContactProblem>();
  // H⁻¹ J_cᵀ is nv × n: n may exceed kMaxDof (a TangentMatrix would overflow)
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(hc::kMaxDof),
                      static_cast<int>(hc::kMaxConstraintRows)>
      X = ldlt.solve(Jc.transpose());
  p->W = Jc * X;
  p->W.diagonal() *= 1.05;
  TangentVector v_free(m.nv);
  for (int k = 0; k < m.nv; ++k) v_free[k] = 0.2 * u(rng);
  p->b = Jc * v_free;
  for (int i = 0; i < n; ++i) p->b[i] += std::max(0.0, 0.02 * u(rng));
  p->b_next = p->b;
  for (int i = 0; i < n; ++i) p->b_next[i] += 1e-3 * u(rng);
  return p;
}

// tolerance 1e-6 m/s on the contact velocities: 1 nm of drift per 1 ms cycle
LcpModel pgsModel() { return LcpModel::create({.max_iterations = 500, .tolerance = 1e-6}).value(); }

void BM_PgsCold(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const auto p = contactProblem(n);
  const LcpModel model = pgsModel();
  LcpData data(n);
  LcpVector lambda(n);
  LcpResult r;
  for (auto _ : st) {
    lambda.setZero();
    r = solvePgs(model, data, p->W, p->b, lambda);
    benchmark::DoNotOptimize(lambda.data());
  }
  st.counters["sweeps"] = r.iterations;
  st.counters["residual"] = r.residual;
  st.counters["converged"] = r.status == LcpStatus::kConverged;
}

void BM_PgsWarm(benchmark::State& st) {
  // each solve starts from the previous one's λ, b alternating between two cycles
  const int n = static_cast<int>(st.range(0));
  const auto p = contactProblem(n);
  const LcpModel model = pgsModel();
  LcpData data(n);
  LcpVector lambda(n);
  lambda.setZero();
  (void)solvePgs(model, data, p->W, p->b, lambda);
  bool next = true;
  double sweeps = 0.0, solves = 0.0, converged = 0.0;
  for (auto _ : st) {
    const LcpResult r = solvePgs(model, data, p->W, next ? p->b_next : p->b, lambda);
    next = !next;
    sweeps += r.iterations;
    solves += 1.0;
    converged += r.status == LcpStatus::kConverged;
    benchmark::DoNotOptimize(lambda.data());
  }
  st.counters["sweeps"] = sweeps / solves;
  st.counters["converged"] = converged / solves;
}

void BM_Lemke(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const auto p = contactProblem(n);
  const LcpModel model;
  LcpData data(n);
  LcpVector lambda(n);
  LcpResult r;
  for (auto _ : st) {
    r = solveLemke(model, data, p->W, p->b, lambda);
    benchmark::DoNotOptimize(lambda.data());
  }
  st.counters["pivots"] = r.iterations;
  st.counters["residual"] = r.residual;
  st.counters["converged"] = r.status == LcpStatus::kConverged;
}

// The cost rule of lcp.hpp (pgsWorstCaseNs / lemkeWorstCaseNs): the time of one
// PGS sweep (tolerance 0, so every solve runs its 20 sweeps) and of one Lemke
// pivot, against n. Fitted by hand: sweep ≈ a + c·n², pivot ≈ a + c·n(2n + 2).
void BM_PgsPerSweep(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const auto p = contactProblem(n);
  constexpr int kSweeps = 20;
  const LcpModel model = LcpModel::create({.max_iterations = kSweeps, .tolerance = 0.0}).value();
  LcpData data(n);
  LcpVector lambda(n);
  // every row pushed in (b < 0): all rows active and coupled, never solved in 20 sweeps
  LcpVector b = p->b;
  b.array() -= 1.0;
  LcpResult r;
  for (auto _ : st) {
    lambda.setZero();
    r = solvePgs(model, data, p->W, b, lambda);
    benchmark::DoNotOptimize(lambda.data());
  }
  st.counters["sweeps"] = r.iterations;
  st.counters["ns_per_sweep"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * r.iterations,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["rule_ns_per_sweep"] =
      pgsWorstCaseNs(LcpModel::create({.max_iterations = 1}).value(), n);
}

void BM_LemkePerPivot(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const auto p = contactProblem(n);
  const LcpModel model;
  LcpData data(n);
  LcpVector lambda(n);
  LcpResult r;
  for (auto _ : st) {
    r = solveLemke(model, data, p->W, p->b, lambda);
    benchmark::DoNotOptimize(lambda.data());
  }
  st.counters["pivots"] = r.iterations;
  st.counters["ns_per_pivot"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * std::max(1, r.iterations),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["rule_ns_per_pivot"] =
      lemkeWorstCaseNs(LcpModel::create({.max_pivots = 1}).value(), n);
}

BENCHMARK(BM_PgsPerSweep)
    ->Arg(8)
    ->Arg(16)
    ->Arg(32)
    ->Arg(64)
    ->Arg(128)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LemkePerPivot)
    ->Arg(8)
    ->Arg(16)
    ->Arg(32)
    ->Arg(64)
    ->Arg(128)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PgsCold)->Arg(12)->Arg(24)->Arg(48)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PgsWarm)->Arg(12)->Arg(24)->Arg(48)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Lemke)->Arg(12)->Arg(24)->Arg(48)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
