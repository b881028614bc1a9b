#include "hc/contact/lcp.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "alloc_guard.hpp"

namespace hc::contact {
namespace {

struct Problem {
  LcpMatrix W;
  LcpVector b;
};

// W = AᵀA + εI with A (2n × n) Gaussian: SPD with a condition number ~ 35, so the
// solution is unique. b uniform in [-1, 1]: mixed signs, some rows active.
Problem randomSpd(int n, std::mt19937_64& rng, double eps = 1e-2) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  LcpMatrix A(2 * n, n);  // 2n <= 120 rows: fits the bound
  for (int i = 0; i < A.rows(); ++i) {
    for (int j = 0; j < n; ++j) A(i, j) = g(rng) / std::sqrt(2.0 * n);
  }
  Problem p;
  p.W = A.transpose() * A + eps * LcpMatrix::Identity(n, n);
  p.b.resize(n);
  for (int i = 0; i < n; ++i) p.b[i] = u(rng);
  return p;
}

// The Delassus matrix of redundant contacts: W = AᵀA, A (k × n) with k = ⌈n/2⌉ < n,
// rank k. A random b can make such an LCP infeasible; b = Aᵀc + p (p ≥ 0) is the
// b of a contact problem (J v_free plus non-negative gaps), whose LCP is the dual
// of a feasible QP and so always has a solution, with w unique.
Problem randomPsd(int n, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int k = (n + 1) / 2;
  LcpMatrix A(k, n);
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < n; ++j) A(i, j) = g(rng) / std::sqrt(static_cast<double>(k));
  }
  LcpVector c(k);
  for (int i = 0; i < k; ++i) c[i] = u(rng);
  Problem p;
  p.W = A.transpose() * A;
  p.b = A.transpose() * c;
  for (int i = 0; i < n; ++i) p.b[i] += std::max(0.0, 0.5 * u(rng));
  return p;
}

const std::vector<int> kSizes = {1, 2, 3, 5, 8, 13, 20, 31, 45, 60};
const std::vector<unsigned> kSeeds = {1, 2, 3, 4, 5};

LcpModel makeModel(const LcpConfig& c) {
  auto m = LcpModel::create(c);
  EXPECT_TRUE(m) << m.error().message;
  return m.value();
}

LcpVector wOf(const Problem& p, const LcpVector& lambda) {
  LcpVector w = p.b;
  w.noalias() += p.W * lambda;
  return w;
}

// ‖min(λ, Wλ + b)‖∞, computed here independently of the library.
double naturalResidualOf(const Problem& p, const LcpVector& lambda) {
  const LcpVector w = wOf(p, lambda);
  double r = 0.0;
  for (int i = 0; i < w.size(); ++i) r = std::max(r, std::abs(std::min(lambda[i], w[i])));
  return r;
}

// The solution conditions, checked on w recomputed here. An iterative solution
// meets complementarity through the natural map (|min(λ_i, w_i)| <= tol), so for
// it |λ_i w_i| scales with λ_i: `lambda_scaled` allows 1e-9 · max(1, λ_i).
void expectSolution(const Problem& p, const LcpVector& lambda, const char* what,
                    bool lambda_scaled = false) {
  ASSERT_EQ(lambda.size(), p.b.size()) << what;
  const LcpVector w = wOf(p, lambda);
  for (int i = 0; i < lambda.size(); ++i) {
    EXPECT_GE(lambda[i], -1e-12) << what << " row " << i;
    EXPECT_GE(w[i], -1e-9) << what << " row " << i;
    const double bound = lambda_scaled ? 1e-9 * std::max(1.0, lambda[i]) : 1e-9;
    EXPECT_LE(std::abs(lambda[i] * w[i]), bound) << what << " row " << i;
  }
}

TEST(LcpModel, CreateValidatesEveryField) {
  EXPECT_TRUE(LcpModel::create({}));
  const auto message = [](const LcpConfig& c) {
    auto m = LcpModel::create(c);
    EXPECT_FALSE(m);
    return m ? std::string() : m.error().message;
  };
  EXPECT_NE(message({.max_iterations = 0}).find("max_iterations"), std::string::npos);
  EXPECT_NE(message({.tolerance = -1.0}).find("tolerance"), std::string::npos);
  EXPECT_NE(message({.tolerance = std::nan("")}).find("tolerance"), std::string::npos);
  for (double sor : {0.0, 2.0, -0.5, std::nan("")}) {
    EXPECT_NE(message({.sor = sor}).find("sor"), std::string::npos) << sor;
  }
  EXPECT_NE(message({.max_pivots = -1}).find("max_pivots"), std::string::npos);
  for (double a : {1e-10, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_NE(message({.tolerance = 1e-9, .accept_residual = a}).find("accept_residual"),
              std::string::npos)
        << a;
  }
  EXPECT_EQ(LcpModel::create({}).value().maxIterations(), LcpConfig{}.max_iterations);
  EXPECT_EQ(makeModel({.tolerance = 1e-9, .accept_residual = 1e-9}).acceptResidual(), 1e-9);
}

// A capped solve is usable when its residual is small enough; nothing else is.
TEST(LcpModel, AcceptsByResidualWhateverTheSolverSays) {
  const LcpModel m = makeModel({.accept_residual = 1e-6});
  EXPECT_TRUE(m.accepts({LcpStatus::kConverged, 3, 1e-10}));
  EXPECT_TRUE(m.accepts({LcpStatus::kIterationCap, 100, 1e-6}));
  EXPECT_FALSE(m.accepts({LcpStatus::kIterationCap, 100, 2e-6}));
  EXPECT_FALSE(m.accepts({LcpStatus::kPivotCap, 10, 0.3}));
  EXPECT_TRUE(m.accepts({LcpStatus::kPivotCap, 10, 0.0}));
  EXPECT_FALSE(m.accepts({LcpStatus::kIterationCap, 1, std::nan("")}));
  EXPECT_FALSE(m.accepts({LcpStatus::kInvalidInput, 0, 0.0}));
  EXPECT_FALSE(m.accepts({LcpStatus::kRayTermination, 4, std::numeric_limits<double>::infinity()}));
}

// The cost rule of lcp.hpp: caps times the per-sweep / per-pivot bound.
TEST(LcpModel, WorstCaseCostFollowsTheDocumentedRule) {
  const LcpModel pgs = makeModel({.max_iterations = 10});
  EXPECT_DOUBLE_EQ(pgsWorstCaseNs(pgs, 20),
                   10 * (kPgsSweepBaseNs + kPgsSweepNsPerCell * 20.0 * 20.0));
  const LcpModel lemke = makeModel({.max_pivots = 7});
  EXPECT_DOUBLE_EQ(lemkeWorstCaseNs(lemke, 20),
                   7 * (kLemkePivotBaseNs + kLemkePivotNsPerCell * 20.0 * 42.0));
  EXPECT_DOUBLE_EQ(lemkeWorstCaseNs(LcpModel{}, 12),
                   600 * (kLemkePivotBaseNs + kLemkePivotNsPerCell * 12.0 * 26.0));  // auto cap
  double last = 0.0;
  for (int n = 0; n <= static_cast<int>(kMaxConstraintRows); n += 8) {
    const double c = pgsWorstCaseNs(pgs, n);
    EXPECT_GT(c, last) << n;
    last = c;
  }
  EXPECT_DOUBLE_EQ(pgsWorstCaseNs(pgs, -3), pgsWorstCaseNs(pgs, 0));
}

TEST(LcpModel, DefaultPivotCapIsDrakes) {
  const LcpModel m;  // default: max_pivots = kAutoPivots
  EXPECT_EQ(m.maxPivots(1), 50);
  EXPECT_EQ(m.maxPivots(12), 600);
  EXPECT_EQ(m.maxPivots(20), 1000);
  EXPECT_EQ(m.maxPivots(128), 1000);
  EXPECT_EQ(makeModel({.max_pivots = 7}).maxPivots(60), 7);
}

TEST(LcpData, CapacityIsClampedAndEnforced) {
  EXPECT_EQ(LcpData(1000).maxRows(), static_cast<int>(kMaxConstraintRows));
  EXPECT_EQ(LcpData(-3).maxRows(), 0);
  LcpData small(4);
  std::mt19937_64 rng(9);
  const Problem p = randomSpd(5, rng);
  LcpVector lambda = LcpVector::Ones(5);
  for (auto solve : {solvePgs, solveLemke}) {
    const LcpResult r = solve(LcpModel{}, small, p.W, p.b, lambda);
    EXPECT_EQ(r.status, LcpStatus::kInvalidInput);
    EXPECT_EQ(lambda, LcpVector::Zero(5));
  }
}

TEST(Lcp, AnalyticTwoByTwo) {
  // W = [[2, 1], [1, 2]]: by hand, for each b, the active set and λ = −W_AA⁻¹ b_A.
  Problem p;
  p.W.resize(2, 2);
  p.W << 2.0, 1.0, 1.0, 2.0;
  struct Case {
    double b0, b1, l0, l1, w0, w1;
  };
  const Case cases[] = {
      {-1.0, 1.0, 0.5, 0.0, 0.0, 1.5},               // row 0 active
      {1.0, -2.0, 0.0, 1.0, 2.0, 0.0},               // row 1 active
      {-1.0, -1.0, 1.0 / 3.0, 1.0 / 3.0, 0.0, 0.0},  // both active
      {1.0, 0.5, 0.0, 0.0, 1.0, 0.5},                // none
  };
  const LcpModel model = makeModel({.max_iterations = 200, .tolerance = 1e-13});
  LcpData data(2);
  for (const Case& c : cases) {
    p.b.resize(2);
    p.b << c.b0, c.b1;
    for (auto solve : {solvePgs, solveLemke}) {
      LcpVector lambda;
      const LcpResult r = solve(model, data, p.W, p.b, lambda);
      EXPECT_EQ(r.status, LcpStatus::kConverged) << c.b0 << " " << c.b1;
      EXPECT_NEAR(lambda[0], c.l0, 1e-12);
      EXPECT_NEAR(lambda[1], c.l1, 1e-12);
      EXPECT_NEAR(data.w[0], c.w0, 1e-12);
      EXPECT_NEAR(data.w[1], c.w1, 1e-12);
      EXPECT_LE(r.residual, 1e-12);
    }
  }
}

TEST(Lemke, SolvesRandomSpdExactly) {
  LcpData data(60);
  const LcpModel model;
  int count = 0;
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(seed);
    for (int n : kSizes) {
      const Problem p = randomSpd(n, rng);
      LcpVector lambda;
      const LcpResult r = solveLemke(model, data, p.W, p.b, lambda);
      ASSERT_EQ(r.status, LcpStatus::kConverged) << "seed " << seed << " n " << n;
      EXPECT_LE(r.iterations, model.maxPivots(n));
      EXPECT_LE(r.residual, 1e-10);
      expectSolution(p, lambda, "lemke spd");
      EXPECT_LT((data.w - wOf(p, lambda)).cwiseAbs().maxCoeff(), 1e-12);
      ++count;
    }
  }
  EXPECT_EQ(count, 50);
}

TEST(Lemke, SolvesRandomPsd) {
  LcpData data(60);
  const LcpModel model;
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(100 + seed);
    for (int n : kSizes) {
      const Problem p = randomPsd(n, rng);
      LcpVector lambda;
      const LcpResult r = solveLemke(model, data, p.W, p.b, lambda);
      ASSERT_EQ(r.status, LcpStatus::kConverged) << "seed " << seed << " n " << n;
      EXPECT_LE(r.residual, 1e-10);
      expectSolution(p, lambda, "lemke psd");
    }
  }
}

TEST(Lemke, DegenerateProblemsConverge) {
  LcpData data(8);
  const LcpModel model;
  // W = I, b all equal: every ratio test ties
  Problem p;
  p.W = LcpMatrix::Identity(6, 6);
  p.b = LcpVector::Constant(6, -1.0);
  LcpVector lambda;
  LcpResult r = solveLemke(model, data, p.W, p.b, lambda);
  ASSERT_EQ(r.status, LcpStatus::kConverged);
  EXPECT_LT((lambda - LcpVector::Ones(6)).cwiseAbs().maxCoeff(), 1e-12);
  // W = 11ᵀ (rank 1), zeros and ties in b: λ is not unique (any split with Σλ = 1
  // over the rows where b = −1), w = b + 1 is
  p.W = LcpMatrix::Ones(5, 5);
  p.b.resize(5);
  p.b << -1.0, -1.0, 0.0, -1.0, 0.0;
  r = solveLemke(model, data, p.W, p.b, lambda);
  ASSERT_EQ(r.status, LcpStatus::kConverged);
  expectSolution(p, lambda, "rank one");
  EXPECT_NEAR(lambda.sum(), 1.0, 1e-12);
  EXPECT_LT((data.w - (p.b + LcpVector::Ones(5))).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Lemke, SolvesDegenerateIntegerProblems) {
  // entries in {-1, 0, 1}, b integer: ratio ties and zero right-hand sides everywhere
  LcpData data(8);
  const LcpModel model;
  int solved = 0;
  for (unsigned seed = 0; seed < 2000; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<int> entry(-1, 1), size(2, 8), rhs(-2, 1);
    const int n = size(rng);
    LcpMatrix A(n, n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) A(i, j) = entry(rng);
    }
    LcpVector c(n);
    for (int i = 0; i < n; ++i) c[i] = rhs(rng);
    Problem p;
    const bool psd = seed % 2 == 1;  // PSD: b = Aᵀc keeps it solvable
    p.W = A.transpose() * A;
    if (!psd) p.W += LcpMatrix::Identity(n, n);
    p.b = psd ? LcpVector(A.transpose() * c) : c;
    LcpVector lambda;
    const LcpResult r = solveLemke(model, data, p.W, p.b, lambda);
    ASSERT_EQ(r.status, LcpStatus::kConverged) << "seed " << seed;
    expectSolution(p, lambda, "integer");
    ++solved;
  }
  EXPECT_EQ(solved, 2000);
}

TEST(Pgs, MatchesLemkeOnSpd) {
  const LcpModel model = makeModel({.max_iterations = 5000, .tolerance = 1e-10});
  LcpData data(60);
  double worst = 0.0;
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(seed);
    for (int n : kSizes) {
      const Problem p = randomSpd(n, rng);
      LcpVector exact;
      ASSERT_EQ(solveLemke(model, data, p.W, p.b, exact).status, LcpStatus::kConverged);
      LcpVector lambda;
      const LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
      ASSERT_EQ(r.status, LcpStatus::kConverged) << "seed " << seed << " n " << n;
      EXPECT_LE(r.residual, model.tolerance());
      EXPECT_LE(r.iterations, model.maxIterations());
      EXPECT_NEAR(r.residual, naturalResidualOf(p, lambda), 1e-14);
      worst = std::max(worst, (lambda - exact).cwiseAbs().maxCoeff());
      expectSolution(p, lambda, "pgs spd");
    }
  }
  // the error bound of a P-matrix LCP: |λ − λ*| <= c · residual, c ~ ‖W‖/μ ~ 50 here
  EXPECT_LT(worst, 1e-8);
}

TEST(Pgs, MatchesLemkeOnPsdInW) {
  // Most of these take < 500 sweeps; seed 1, n = 20 takes ~1.3e5 (λ* up to 55 on an
  // ill-conditioned active set of redundant rows): PGS is slow there, not wrong.
  const LcpModel model = makeModel({.max_iterations = 300000, .tolerance = 1e-10});
  LcpData data(60);
  double worst_w = 0.0;
  int sweeps = 0;
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(100 + seed);
    for (int n : kSizes) {
      const Problem p = randomPsd(n, rng);
      LcpVector exact;
      ASSERT_EQ(solveLemke(model, data, p.W, p.b, exact).status, LcpStatus::kConverged);
      const LcpVector w_exact = data.w;
      LcpVector lambda;
      const LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
      ASSERT_EQ(r.status, LcpStatus::kConverged) << "seed " << seed << " n " << n;
      EXPECT_LE(r.residual, model.tolerance());
      EXPECT_LE(r.iterations, model.maxIterations());
      sweeps = std::max(sweeps, r.iterations);
      // λ need not be Lemke's (it is not unique), w is
      worst_w = std::max(worst_w, (data.w - w_exact).cwiseAbs().maxCoeff());
      expectSolution(p, lambda, "pgs psd", true);
    }
  }
  EXPECT_LT(worst_w, 1e-7);
  RecordProperty("max_sweeps", sweeps);
}

TEST(Pgs, RelaxedSweepsReachTheSameSolution) {
  LcpData data(31);
  std::mt19937_64 rng(7);
  const Problem p = randomSpd(31, rng);
  LcpVector exact;
  ASSERT_EQ(solveLemke(LcpModel{}, data, p.W, p.b, exact).status, LcpStatus::kConverged);
  for (double sor : {0.6, 1.0, 1.4}) {
    const LcpModel model = makeModel({.max_iterations = 5000, .tolerance = 1e-11, .sor = sor});
    LcpVector lambda;
    const LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
    ASSERT_EQ(r.status, LcpStatus::kConverged) << sor;
    EXPECT_LT((lambda - exact).cwiseAbs().maxCoeff(), 1e-9) << sor;
  }
}

// A plain PGS written from the formula (row products, no running w): the
// library's iterates must be these, and at the cap the smallest-residual one.
struct ReferencePgs {
  std::vector<LcpVector> iterates;  // [0] = the start
  std::vector<double> residuals;
  ReferencePgs(const Problem& p, int sweeps, double omega) {
    LcpVector l = LcpVector::Zero(p.b.size());
    iterates.push_back(l);
    residuals.push_back(naturalResidualOf(p, l));
    for (int k = 0; k < sweeps; ++k) {
      for (int i = 0; i < l.size(); ++i) {
        const double wi = p.W.row(i).dot(l) + p.b[i];
        l[i] = std::max(0.0, l[i] - omega * wi / p.W(i, i));
      }
      iterates.push_back(l);
      residuals.push_back(naturalResidualOf(p, l));
    }
  }
};

TEST(Pgs, CountsSweepsAndReturnsTheBestIterateAtTheCap) {
  LcpData data(45);
  int best_not_last = 0;  // over-relaxed sweeps are not monotone in the residual
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(200 + seed);
    for (const Problem& p : {randomSpd(45, rng, 1e-3), randomPsd(45, rng)}) {
      for (double sor : {1.0, 1.8}) {
        for (int cap : {1, 2, 3, 5, 8, 13}) {
          const ReferencePgs ref(p, cap + 1, sor);
          const LcpModel model = makeModel({.max_iterations = cap, .tolerance = 1e-12, .sor = sor});
          LcpVector lambda;
          const LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
          ASSERT_EQ(r.status, LcpStatus::kIterationCap) << "cap " << cap;
          EXPECT_EQ(r.iterations, cap);
          std::size_t best = 0;
          for (std::size_t k = 1; k <= static_cast<std::size_t>(cap); ++k) {
            if (ref.residuals[k] < ref.residuals[best]) best = k;
          }
          best_not_last += best != static_cast<std::size_t>(cap);
          EXPECT_LT((lambda - ref.iterates[best]).cwiseAbs().maxCoeff(), 1e-12)
              << "cap " << cap << " sor " << sor;
          EXPECT_NEAR(r.residual, ref.residuals[best], 1e-12);
          // one sweep more would have been a different iterate: the count is exact
          EXPECT_GT((ref.iterates[cap + 1] - ref.iterates[cap]).cwiseAbs().maxCoeff(), 1e-9);
        }
      }
    }
  }
  EXPECT_GT(best_not_last, 10);
}

TEST(Pgs, ThreeSweepsHitTheCapWithAFeasibleFiniteResult) {
  const LcpModel model = makeModel({.max_iterations = 3, .tolerance = 1e-10});
  LcpData data(60);
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(300 + seed);
    for (int n : {20, 45, 60}) {
      for (const Problem& p : {randomSpd(n, rng), randomPsd(n, rng)}) {
        LcpVector lambda;
        const LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
        EXPECT_EQ(r.status, LcpStatus::kIterationCap);
        EXPECT_EQ(r.iterations, 3);
        EXPECT_GE(lambda.minCoeff(), 0.0);
        EXPECT_TRUE(lambda.allFinite());
        EXPECT_TRUE(std::isfinite(r.residual));
        EXPECT_GT(r.residual, model.tolerance());
        EXPECT_NEAR(r.residual, naturalResidualOf(p, lambda), 1e-14);
        // the best iterate is never worse than the start (λ = 0)
        EXPECT_LE(r.residual, naturalResidualOf(p, LcpVector::Zero(n)));
      }
    }
  }
}

TEST(Pgs, WarmStartFromTheSolutionTakesAtMostTwoSweeps) {
  const LcpModel model = makeModel({.max_iterations = 5000, .tolerance = 1e-10});
  LcpData data(60);
  long cold_total = 0, warm_total = 0;
  for (unsigned seed : kSeeds) {
    std::mt19937_64 rng(400 + seed);
    for (int n : kSizes) {
      Problem p = randomSpd(n, rng);
      LcpVector lambda;
      const LcpResult cold = solvePgs(model, data, p.W, p.b, lambda);
      ASSERT_EQ(cold.status, LcpStatus::kConverged);
      const LcpResult again = solvePgs(model, data, p.W, p.b, lambda);
      EXPECT_EQ(again.status, LcpStatus::kConverged);
      EXPECT_LE(again.iterations, 2);
      // the next cycle's problem: b moved a little; warm beats cold
      for (int i = 0; i < n; ++i) p.b[i] += 1e-3 * std::sin(3.0 * i + seed);
      LcpVector zero;
      const LcpResult next_cold = solvePgs(model, data, p.W, p.b, zero);
      const LcpResult next_warm = solvePgs(model, data, p.W, p.b, lambda);
      ASSERT_EQ(next_warm.status, LcpStatus::kConverged);
      EXPECT_LT((lambda - zero).cwiseAbs().maxCoeff(), 1e-8);
      cold_total += next_cold.iterations;
      warm_total += next_warm.iterations;
    }
  }
  // PGS converges linearly: starting 1e-3 from the solution instead of ~1 saves
  // about 3 of the 10 decades down to the tolerance
  EXPECT_LT(static_cast<double>(warm_total), 0.8 * static_cast<double>(cold_total));
}

TEST(Pgs, WarmStartIsMadeFeasible) {
  const LcpModel model = makeModel({.max_iterations = 5000, .tolerance = 1e-10});
  LcpData data(13);
  std::mt19937_64 rng(11);
  const Problem p = randomSpd(13, rng);
  LcpVector exact;
  ASSERT_EQ(solveLemke(model, data, p.W, p.b, exact).status, LcpStatus::kConverged);
  LcpVector bad = LcpVector::Constant(13, -5.0);
  bad[2] = std::nan("");
  bad[3] = std::numeric_limits<double>::infinity();
  bad[4] = 1e3;
  LcpVector wrong_size = LcpVector::Ones(7);
  for (LcpVector* start : {&bad, &wrong_size}) {
    const LcpResult r = solvePgs(model, data, p.W, p.b, *start);
    ASSERT_EQ(r.status, LcpStatus::kConverged);
    ASSERT_EQ(start->size(), 13);
    EXPECT_LT((*start - exact).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(Pgs, RowsWithAZeroDiagonal) {
  // row 1 of W is zero (a constraint no λ can move): w_1 = b_1 whatever λ is
  std::mt19937_64 rng(12);
  Problem p = randomSpd(4, rng);
  p.W.row(1).setZero();
  p.W.col(1).setZero();
  const LcpModel model = makeModel({.max_iterations = 500, .tolerance = 1e-10});
  LcpData data(4);
  // b_1 >= 0: λ_1 = 0 and the others solve the reduced problem
  p.b[1] = 0.3;
  LcpVector lambda = LcpVector::Constant(4, 0.7);
  LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
  ASSERT_EQ(r.status, LcpStatus::kConverged);
  EXPECT_EQ(lambda[1], 0.0);
  expectSolution(p, lambda, "zero row, b >= 0");
  // b_1 < 0: no solution; λ_1 left as it was, the residual reports |b_1|
  p.b[1] = -0.25;
  lambda = LcpVector::Constant(4, 0.7);
  r = solvePgs(model, data, p.W, p.b, lambda);
  EXPECT_EQ(r.status, LcpStatus::kIterationCap);
  EXPECT_EQ(r.iterations, model.maxIterations());
  EXPECT_EQ(lambda[1], 0.7);
  EXPECT_NEAR(r.residual, 0.25, 1e-12);
  EXPECT_GE(lambda.minCoeff(), 0.0);
  // and Lemke finds no solution either
  EXPECT_EQ(solveLemke(model, data, p.W, p.b, lambda).status, LcpStatus::kRayTermination);
}

TEST(Lcp, NonFiniteInputIsRejected) {
  std::mt19937_64 rng(13);
  const Problem good = randomSpd(5, rng);
  LcpData data(8);
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<Problem> bad(4, good);
  bad[0].W(2, 3) = nan;
  bad[1].W(0, 0) = inf;
  bad[2].b[4] = nan;
  bad[3].b[0] = -inf;
  for (auto solve : {solvePgs, solveLemke}) {
    for (const Problem& p : bad) {
      LcpVector lambda = LcpVector::Constant(5, 2.0);
      const LcpResult r = solve(LcpModel{}, data, p.W, p.b, lambda);
      EXPECT_EQ(r.status, LcpStatus::kInvalidInput);
      EXPECT_EQ(lambda, LcpVector::Zero(5));
      EXPECT_EQ(r.residual, inf);
    }
    // sizes that do not match
    LcpVector lambda = LcpVector::Constant(5, 2.0);
    const LcpVector b6 = LcpVector::Ones(6);
    EXPECT_EQ(solve(LcpModel{}, data, good.W, b6, lambda).status, LcpStatus::kInvalidInput);
    EXPECT_EQ(lambda, LcpVector::Zero(6));
  }
}

TEST(Lemke, PivotCapIsReported) {
  std::mt19937_64 rng(14);
  Problem p = randomSpd(20, rng);
  p.b = -p.b.cwiseAbs();  // all rows pushed: many pivots
  LcpData data(20);
  LcpVector lambda;
  const LcpResult full = solveLemke(LcpModel{}, data, p.W, p.b, lambda);
  ASSERT_EQ(full.status, LcpStatus::kConverged);
  ASSERT_GT(full.iterations, 5);
  for (int cap = 1; cap < full.iterations; cap += 4) {
    const LcpResult r = solveLemke(makeModel({.max_pivots = cap}), data, p.W, p.b, lambda);
    EXPECT_EQ(r.status, LcpStatus::kPivotCap) << cap;
    EXPECT_EQ(r.iterations, cap);
    EXPECT_GE(lambda.minCoeff(), 0.0);
    EXPECT_TRUE(std::isfinite(r.residual));
    EXPECT_GT(r.residual, 1e-9);
  }
  const LcpResult exact =
      solveLemke(makeModel({.max_pivots = full.iterations}), data, p.W, p.b, lambda);
  EXPECT_EQ(exact.status, LcpStatus::kConverged);
}

TEST(Lemke, InfeasibleProblemsEndInARay) {
  LcpData data(2);
  Problem p;
  p.W.resize(2, 2);
  p.W << 1.0, -1.0, -1.0, 1.0;  // PSD; w_0 + w_1 = b_0 + b_1 < 0 for every λ
  p.b = LcpVector::Constant(2, -1.0);
  LcpVector lambda;
  LcpResult r = solveLemke(LcpModel{}, data, p.W, p.b, lambda);
  EXPECT_EQ(r.status, LcpStatus::kRayTermination);
  EXPECT_GE(lambda.minCoeff(), 0.0);
  EXPECT_GT(r.residual, 0.5);
  // and PGS: the cap, λ feasible, the residual says it is not a solution
  const LcpModel model = makeModel({.max_iterations = 50});
  r = solvePgs(model, data, p.W, p.b, lambda);
  EXPECT_EQ(r.status, LcpStatus::kIterationCap);
  EXPECT_GE(lambda.minCoeff(), 0.0);
  EXPECT_GT(r.residual, 0.5);
}

TEST(Lcp, NonNegativeBIsSolvedByZero) {
  LcpData data(60);
  std::mt19937_64 rng(15);
  for (int n : kSizes) {
    Problem p = randomSpd(n, rng);
    p.b = p.b.cwiseAbs();
    if (n > 2) p.b[n / 2] = 0.0;
    for (auto solve : {solvePgs, solveLemke}) {
      LcpVector lambda;
      const LcpResult r = solve(LcpModel{}, data, p.W, p.b, lambda);
      EXPECT_EQ(r.status, LcpStatus::kConverged);
      EXPECT_LE(r.iterations, 1);
      EXPECT_EQ(lambda, LcpVector::Zero(n));
      EXPECT_EQ(r.residual, 0.0);
    }
  }
}

TEST(Lcp, EmptyProblem) {
  LcpData data(4);
  const LcpMatrix W(0, 0);
  const LcpVector b(0);
  for (auto solve : {solvePgs, solveLemke}) {
    LcpVector lambda = LcpVector::Ones(3);
    const LcpResult r = solve(LcpModel{}, data, W, b, lambda);
    EXPECT_EQ(r.status, LcpStatus::kConverged);
    EXPECT_EQ(r.iterations, 0);
    EXPECT_EQ(lambda.size(), 0);
  }
}

TEST(Lcp, StatusNames) {
  EXPECT_STREQ(lcpStatusName(LcpStatus::kConverged), "converged");
  EXPECT_STREQ(lcpStatusName(LcpStatus::kIterationCap), "iteration_cap");
  EXPECT_STREQ(lcpStatusName(LcpStatus::kInvalidInput), "invalid_input");
  EXPECT_STREQ(lcpStatusName(LcpStatus::kRayTermination), "ray_termination");
  EXPECT_STREQ(lcpStatusName(LcpStatus::kPivotCap), "pivot_cap");
}

// Problems of several sizes, built before the guard (the test may allocate there).
std::vector<Problem> allocationProblems() {
  std::vector<Problem> ps;
  std::mt19937_64 rng(16);
  for (int n : {3, 12, 24, 48, 60}) {
    ps.push_back(randomSpd(n, rng));
    ps.push_back(randomPsd(n, rng));
  }
  return ps;
}

TEST(Pgs, DoesNotAllocate) {
  const std::vector<Problem> ps = allocationProblems();
  const LcpModel model = makeModel({.max_iterations = 200, .tolerance = 1e-9});
  LcpData data(60);
  LcpVector lambda, w;
  for (const Problem& p : ps) (void)solvePgs(model, data, p.W, p.b, lambda);  // warm-up
  int converged = 0, capped = 0;
  ::hc::test::AllocGuard guard;
  for (int k = 0; k < 1000; ++k) {
    const Problem& p = ps[static_cast<std::size_t>(k) % ps.size()];
    if (k % 3 == 0) lambda.setZero(p.b.size());  // cold; otherwise warm (and sizes change)
    const LcpResult r = solvePgs(model, data, p.W, p.b, lambda);
    converged += r.status == LcpStatus::kConverged;
    capped += r.status == LcpStatus::kIterationCap;
    (void)lcpResidual(p.W, p.b, lambda, w);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(converged + capped, 1000);
  EXPECT_GT(converged, 0);
}

TEST(Lemke, DoesNotAllocate) {
  const std::vector<Problem> ps = allocationProblems();
  const LcpModel model;
  LcpData data(60);
  LcpVector lambda;
  for (const Problem& p : ps) (void)solveLemke(model, data, p.W, p.b, lambda);  // warm-up
  int converged = 0;
  ::hc::test::AllocGuard guard;
  for (int k = 0; k < 1000; ++k) {
    const Problem& p = ps[static_cast<std::size_t>(k) % ps.size()];
    converged += solveLemke(model, data, p.W, p.b, lambda).status == LcpStatus::kConverged;
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(converged, 1000);
}

// ---- friction rows (solvePgsFriction) ----

// One contact, decoupled rows W = diag(a, c): λ_n = −b_n / a, and the friction
// row takes −b_t / c clamped to ±μ λ_n: inside the cone (stick) and at its edge
// (slip).
TEST(PgsFriction, AnalyticSingleContact) {
  const LcpModel model;
  LcpData data(2);
  LcpMatrix W(2, 2);
  W << 2.0, 0.0, 0.0, 4.0;
  LcpFriction f;
  f.normal[0] = -1;
  f.normal[1] = 0;
  f.mu[1] = 0.5;
  LcpVector b(2), lambda;
  b << -1.0, -0.4;  // λ_n = 0.5, wanted λ_t = 0.1 < 0.25: sticks
  LcpResult r = solvePgsFriction(model, data, W, b, f, lambda);
  ASSERT_EQ(r.status, LcpStatus::kConverged);
  EXPECT_NEAR(lambda[0], 0.5, 1e-9);
  EXPECT_NEAR(lambda[1], 0.1, 1e-9);
  EXPECT_NEAR(data.w[1], 0.0, 1e-9);  // no tangential velocity
  b << -1.0, 2.0;  // wanted λ_t = −0.5: slips at −μλ_n = −0.25, w_t > 0 (moving)
  r = solvePgsFriction(model, data, W, b, f, lambda);
  ASSERT_EQ(r.status, LcpStatus::kConverged);
  EXPECT_NEAR(lambda[1], -0.25, 1e-9);
  EXPECT_NEAR(data.w[1], 1.0, 1e-9);
  b << 1.0, -0.4;  // separating: no normal force, no friction
  r = solvePgsFriction(model, data, W, b, f, lambda);
  EXPECT_NEAR(lambda[0], 0.0, 1e-12);
  EXPECT_NEAR(lambda[1], 0.0, 1e-12);
  // bad coupling: a friction row whose "normal" is itself a friction row
  f.normal[0] = 1;
  EXPECT_EQ(solvePgsFriction(model, data, W, b, f, lambda).status, LcpStatus::kInvalidInput);
}

// Random contact problems (normals and two tangents per contact on a random
// PSD Delassus operator J M⁻¹ Jᵀ): the solution satisfies, checked one by one
// here and not through the solver's residual: λ_n ≥ 0, w_n ≥ 0, λ_n w_n = 0;
// |λ_t| ≤ μλ_n; strictly inside the box w_t = 0; at +μλ_n w_t ≤ 0; at −μλ_n w_t ≥ 0.
TEST(PgsFriction, RandomContactsSatisfyTheBoxConditions) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  LcpConfig cfg;
  cfg.max_iterations = 2000;
  cfg.tolerance = 1e-10;
  const LcpModel model = LcpModel::create(cfg).value();
  int solved = 0, sticking = 0, slipping = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const int contacts = 1 + static_cast<int>(u(rng) * 5);
    const int n = 3 * contacts;
    const int dof = n + 3;
    Eigen::MatrixXd J(n, dof);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < dof; ++j) J(i, j) = g(rng);
    LcpMatrix W = (J * J.transpose()).eval();
    LcpVector b(n);
    LcpFriction f;
    for (int c = 0; c < contacts; ++c) {
      f.normal[static_cast<std::size_t>(c)] = -1;  // normals first, then tangents
      b[c] = g(rng) - 0.5;
      for (int t = 0; t < 2; ++t) {
        const int i = contacts + 2 * c + t;
        f.normal[static_cast<std::size_t>(i)] = static_cast<std::int16_t>(c);
        f.mu[static_cast<std::size_t>(i)] = u(rng);
        b[i] = g(rng);
      }
    }
    LcpData data(n);
    LcpVector lambda;
    const LcpResult r = solvePgsFriction(model, data, W, b, f, lambda);
    if (r.status != LcpStatus::kConverged) continue;
    ++solved;
    const LcpVector w = W * lambda + b;
    const double tol = 1e-7;
    for (int i = 0; i < n; ++i) {
      const int k = f.normal[static_cast<std::size_t>(i)];
      if (k < 0) {
        EXPECT_GE(lambda[i], -tol);
        EXPECT_GE(w[i], -tol);
        EXPECT_LE(std::abs(lambda[i] * w[i]), tol * (1.0 + std::abs(lambda[i])));
        continue;
      }
      const double bound = f.mu[static_cast<std::size_t>(i)] * lambda[k];
      EXPECT_LE(std::abs(lambda[i]), bound + tol);
      if (std::abs(lambda[i]) < bound - tol) {
        EXPECT_NEAR(w[i], 0.0, tol) << "inside the cone: sticks";
        ++sticking;
      } else if (bound > tol) {
        EXPECT_LE(w[i] * (lambda[i] > 0 ? 1.0 : -1.0), tol) << "at the edge: slips against λ";
        ++slipping;
      }
    }
  }
  EXPECT_GE(solved, 150);
  EXPECT_GT(sticking, 50);
  EXPECT_GT(slipping, 50);
}

TEST(PgsFriction, DoesNotAllocate) {
  const std::vector<Problem> ps = allocationProblems();
  const LcpModel model;
  LcpData data(60);
  LcpVector lambda;
  LcpFriction f;
  for (std::size_t i = 0; i < kMaxConstraintRows; ++i) {
    f.normal[i] = static_cast<std::int16_t>(i % 3 == 0 ? -1 : static_cast<int>(i - i % 3));
    f.mu[i] = 0.5;
  }
  for (const Problem& p : ps) (void)solvePgsFriction(model, data, p.W, p.b, f, lambda);
  ::hc::test::AllocGuard guard;
  for (int k = 0; k < 1000; ++k) {
    const Problem& p = ps[static_cast<std::size_t>(k) % ps.size()];
    (void)solvePgsFriction(model, data, p.W, p.b, f, lambda);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

}  // namespace
}  // namespace hc::contact
