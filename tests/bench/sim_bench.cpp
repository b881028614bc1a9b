// Cost of the manikin's cycle-side computations on the default humanoid (issue
// goals on this machine: FK <= 2 µs, FK + 6 frame Jacobians <= 5 µs). Nothing is
// asserted; the figures go to the README.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <random>

#include "hc/sim/dynamics.hpp"
#include "hc/sim/integrator.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"

namespace {

using namespace hc::sim;

const Model& humanoid() {
  static const Model m = [] {
    auto r = loadHumanoid();
    if (!r) {
      std::fprintf(stderr, "sim_bench: %s\n", r.error().message.c_str());
      std::exit(1);
    }
    return std::move(r).value();
  }();
  return m;
}

ConfigVector somePose(const Model& m) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  ConfigVector q(m.nq);
  for (int i = 0; i < m.nq; ++i) q[i] = u(rng);
  normalizeConfiguration(m, q);
  return q;
}

void BM_ForwardKinematicsAllBodies(benchmark::State& st) {
  const Model& m = humanoid();
  Data d(m);
  const ConfigVector q = somePose(m);
  for (auto _ : st) {
    forwardKinematics(m, d, q);
    benchmark::DoNotOptimize(d.oMi[m.nbodies - 1]);
  }
  st.counters["bodies"] = static_cast<double>(m.nbodies - 1);
  st.counters["nv"] = m.nv;
}
BENCHMARK(BM_ForwardKinematicsAllBodies);

void BM_FkPlusSixFrameJacobians(benchmark::State& st) {
  const Model& m = humanoid();
  Data d(m);
  const ConfigVector q = somePose(m);
  std::size_t frames[6];
  const char* names[6] = {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"};
  for (int i = 0; i < 6; ++i) frames[i] = *m.findFrame(names[i]);
  Jacobian J[6];
  for (auto _ : st) {
    forwardKinematics(m, d, q);
    for (int i = 0; i < 6; ++i) computeFrameJacobian(m, d, frames[i], J[i]);
    benchmark::DoNotOptimize(J[5].data());
  }
}
BENCHMARK(BM_FkPlusSixFrameJacobians);

void BM_GeneralizedGravity(benchmark::State& st) {
  const Model& m = humanoid();
  Data d(m);
  const ConfigVector q = somePose(m);
  TangentVector G;
  for (auto _ : st) {
    computeGeneralizedGravity(m, d, q, G);
    benchmark::DoNotOptimize(G.data());
  }
}
BENCHMARK(BM_GeneralizedGravity);

template <IntegratorKind kKind>
void BM_IntegratorStepOnEquationTwo(benchmark::State& st) {
  const Model& m = humanoid();
  DynamicsConfig c;
  c.gravity = true;
  const DynamicsModel dm = DynamicsModel::create(m, c).value();
  Data d(m);
  DynamicsData dd(m, dm);
  IntegratorData id(m);
  const TangentVector tau = TangentVector::Constant(m.nv, 0.1);
  auto f = [&](const ConfigVector& q, TangentVector& qdot) noexcept {
    (void)solveVelocity(m, dm, d, dd, q, tau, qdot);
  };
  ConfigVector q = somePose(m);
  for (auto _ : st) {
    integratorStep(m, kKind, id, f, q, 1e-3, q);
    benchmark::DoNotOptimize(q.data());
  }
}
BENCHMARK(BM_IntegratorStepOnEquationTwo<IntegratorKind::kLieEuler>)->Name("BM_LieEulerStep");
BENCHMARK(BM_IntegratorStepOnEquationTwo<IntegratorKind::kRkmk4>)->Name("BM_Rkmk4Step");

void BM_SpdSolveControllerMatrix(benchmark::State& st) {
  // (B_a + Σ JᵀB_cJ) q̇ = b with 6 control points: assembly and LDLT (eq. 10)
  const Model& m = humanoid();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  Data d(m);
  DynamicsData dd(m, dm);
  const ConfigVector q = somePose(m);
  forwardKinematics(m, d, q);
  const char* names[6] = {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"};
  Jacobian J[6];
  for (int i = 0; i < 6; ++i) computeFrameJacobian(m, d, *m.findFrame(names[i]), J[i]);
  const Mat6 Bc = 50.0 * Mat6::Identity();
  TangentMatrix H(m.nv, m.nv);
  const TangentVector b = TangentVector::Constant(m.nv, 1.0);
  TangentVector x(m.nv);
  for (auto _ : st) {
    H = dm.dampingMatrix();
    for (int i = 0; i < 6; ++i) H.noalias() += J[i].transpose() * Bc * J[i];
    benchmark::DoNotOptimize(solveSpd(dd, H, b, x));
  }
}
BENCHMARK(BM_SpdSolveControllerMatrix);

// Eq. 10's H on the humanoid (B_a + 6 chain blocks JᵀB_cJ), built once.
TangentMatrix controllerMatrix(const Model& m, const DynamicsModel& dm) {
  Data d(m);
  forwardKinematics(m, d, somePose(m));
  TangentMatrix H = dm.dampingMatrix();
  for (const char* n : {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"}) {
    Jacobian J(6, m.nv);
    computeFrameJacobian(m, d, *m.findFrame(n), J);
    H.noalias() += J.transpose() * (50.0 * Mat6::Identity()) * J;
  }
  return H;
}

// Factor + one solve of eq. 10 alone, the tree vs the dense LDLT: solveSpd with
// its checks (finite; on the tree path the pattern too), as the controller calls it.
template <SpdMethod kMethod>
void BM_SpdFactorSolve(benchmark::State& st) {
  const Model& m = humanoid();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  DynamicsData dd(m, dm);
  dd.method = kMethod;
  const TangentMatrix H = controllerMatrix(m, dm);
  const TangentVector b = TangentVector::Constant(m.nv, 1.0);
  TangentVector x(m.nv);
  for (auto _ : st) {
    benchmark::DoNotOptimize(solveSpd(dd, H, b, x));
    benchmark::DoNotOptimize(x.data());
  }
  st.counters["tree"] = dd.last_was_tree ? 1.0 : 0.0;
}
BENCHMARK(BM_SpdFactorSolve<SpdMethod::kTree>)->Name("BM_SpdFactorSolve/tree");
BENCHMARK(BM_SpdFactorSolve<SpdMethod::kDense>)->Name("BM_SpdFactorSolve/dense");

// The pieces alone: TreeFactor::factor, and its vector solve; and H⁻¹B for a
// block of 8 right-hand sides (the Delassus X with 8 limit rows), tree vs dense.
void BM_TreeFactorOnly(benchmark::State& st) {
  const Model& m = humanoid();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  TreeFactor f = TreeFactor::create(m).value();
  const TangentMatrix H = controllerMatrix(m, dm);
  for (auto _ : st) benchmark::DoNotOptimize(f.factor(H));
}
BENCHMARK(BM_TreeFactorOnly);

void BM_TreePatternCheck(benchmark::State& st) {
  const Model& m = humanoid();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  TreeFactor f = TreeFactor::create(m).value();
  const TangentMatrix H = controllerMatrix(m, dm);
  for (auto _ : st) benchmark::DoNotOptimize(f.hasPattern(H));
}
BENCHMARK(BM_TreePatternCheck);

template <SpdMethod kMethod>
void BM_SpdSolveColumns(benchmark::State& st) {
  const Model& m = humanoid();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  DynamicsData dd(m, dm);
  dd.method = kMethod;
  const TangentMatrix H = controllerMatrix(m, dm);
  TangentVector x(m.nv);
  (void)solveSpd(dd, H, TangentVector::Ones(m.nv), x);
  const TangentColumns B = TangentColumns::Identity(m.nv, 8);
  TangentColumns X;
  for (auto _ : st) {
    dd.solveFactored(B, X);
    benchmark::DoNotOptimize(X.data());
  }
}
BENCHMARK(BM_SpdSolveColumns<SpdMethod::kTree>)->Name("BM_SpdSolveColumns8/tree");
BENCHMARK(BM_SpdSolveColumns<SpdMethod::kDense>)->Name("BM_SpdSolveColumns8/dense");

}  // namespace

BENCHMARK_MAIN();
