// TreeFactor (Featherstone's LᵀDL on the branch pattern) against independent
// dense references: Eigen's pivoted LDLT for the solutions, and a plain dense
// unpivoted LᵀDL (the test's own, below) for the factor itself, on the humanoid
// and on random trees with random matrices of the pattern.
#include "hc/sim/tree_factor.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"
#include "test_models.hpp"

namespace hc::sim {
namespace {

const Model& humanoid() {
  static const Model m = loadHumanoid().value();
  return m;
}

double relErr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& ref) {
  return (a - ref).norm() / ref.norm();
}

// Dense H = Lᵀ D L without pivoting, eliminating from the last row up (the
// reversed order of a textbook LDLᵀ): the reference factor. It does not know
// the pattern, so the zeros it leaves off the pattern are the math's, not ours.
void denseLtdl(const TangentMatrix& H, TangentMatrix& L, TangentVector& d) {
  const int n = static_cast<int>(H.rows());
  TangentMatrix A = H;
  L.setIdentity(n, n);
  d.resize(n);
  for (int k = n - 1; k >= 0; --k) {
    d[k] = A(k, k);
    for (int i = 0; i < k; ++i) L(k, i) = A(k, i) / d[k];
    for (int i = 0; i < k; ++i) {
      for (int j = 0; j < k; ++j) A(i, j) -= L(k, i) * d[k] * L(k, j);
    }
  }
}

TangentMatrix reconstruct(const TangentMatrix& L, const TangentVector& d) {
  return L.transpose() * d.asDiagonal() * L;
}

// The chain of a body: every DOF from it up to the root (a frame Jacobian is
// zero elsewhere).
std::vector<int> chainOf(const Model& m, std::size_t body) {
  std::vector<int> c;
  for (std::size_t b = body; b != 0; b = m.parent[b]) {
    for (int k = 0; k < jointNv(m.joint_type[b]); ++k) c.push_back(m.idx_v[b] + k);
  }
  return c;
}

// A random SPD matrix with the model's pattern: a random SPD block per joint
// (as B_a) plus GᵀG for random 6 × nv G on the chains of random bodies (as
// Jᵀ B_c J).
TangentMatrix randomPatternSpd(const Model& m, std::mt19937_64& rng, int terms) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  TangentMatrix H = TangentMatrix::Zero(m.nv, m.nv);
  for (std::size_t b = 1; b < m.nbodies; ++b) {
    const int n = jointNv(m.joint_type[b]);
    if (n == 0) continue;
    Eigen::MatrixXd R = Eigen::MatrixXd::NullaryExpr(n, n, [&] { return u(rng); });
    H.block(m.idx_v[b], m.idx_v[b], n, n) =
        R * R.transpose() + (0.5 + std::abs(u(rng))) * Eigen::MatrixXd::Identity(n, n);
  }
  std::uniform_int_distribution<std::size_t> body(1, m.nbodies - 1);
  for (int t = 0; t < terms; ++t) {
    const std::vector<int> c = chainOf(m, body(rng));
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(6, m.nv);
    for (int k : c) G.col(k) = 10.0 * Eigen::VectorXd::NullaryExpr(6, [&] { return u(rng); });
    H += G.transpose() * G;
  }
  return H;
}

// A random tree of `bodies` joints of every type, parents random among the
// bodies before (so idx_v follows the tree), a free root half of the time;
// nv <= 6 + 3 * 19 < kMaxDof.
Model randomTree(std::mt19937_64& rng, int bodies) {
  ModelBuilder b("random");
  std::uniform_int_distribution<int> type(0, 9);
  std::size_t first = 0;
  if (rng() % 2 == 0) {
    first = *b.addJoint("root", JointType::kFree, 0, Se3::identity(), {}, "base");
  }
  for (int i = 0; i < bodies; ++i) {
    const std::size_t parent =
        std::uniform_int_distribution<std::size_t>(first, b.bodyCount() - 1)(rng);
    const int t = type(rng);
    const JointType jt = t < 5   ? JointType::kRevolute
                         : t < 7 ? JointType::kPrismatic
                         : t < 9 ? JointType::kSpherical
                                 : JointType::kFixed;
    const auto r = b.addJoint("j" + std::to_string(i), jt, parent, Se3::identity(), {0, 0, 1},
                              "b" + std::to_string(i));
    EXPECT_TRUE(r) << r.error().message;
  }
  return std::move(b).build().value();
}

TEST(TreeFactor, ParentArrayOfTheHumanoid) {
  const Model& m = humanoid();
  auto f = TreeFactor::create(m);
  ASSERT_TRUE(f) << f.error().message;
  ASSERT_EQ(f->size(), m.nv);
  ASSERT_EQ(m.nv, 36);
  // the free base: DOFs 0..5 chain one after the other from the root
  EXPECT_EQ(f->parent(0), TreeFactor::kNoParent);
  for (int i = 1; i < 6; ++i) EXPECT_EQ(f->parent(i), i - 1);
  int roots = 0;
  for (int i = 0; i < m.nv; ++i) {
    EXPECT_LT(f->parent(i), i);
    roots += f->parent(i) == TreeFactor::kNoParent ? 1 : 0;
  }
  EXPECT_EQ(roots, 1);
  // the pattern is exactly the chains: DOF i and j on one path to the root
  for (std::size_t body = 1; body < m.nbodies; ++body) {
    for (int i : chainOf(m, body)) {
      for (int j : chainOf(m, body)) EXPECT_TRUE(f->onPattern(i, j));
    }
  }
  const std::vector<int> lhand = chainOf(m, m.frames[*m.findFrame("l_hand")].body);
  const std::vector<int> rhand = chainOf(m, m.frames[*m.findFrame("r_hand")].body);
  EXPECT_FALSE(f->onPattern(lhand.front(), rhand.front()));  // the two wrists
}

TEST(TreeFactor, RefusesANumberingWithAChildBeforeItsParent) {
  Model m = simtest::makeTree();
  // hinge (body 3, v 9) under ball (body 2, v 6..8): swap their v ranges
  ASSERT_EQ(m.idx_v[2], 6);
  ASSERT_EQ(m.idx_v[3], 9);
  m.idx_v[3] = 6;
  m.idx_v[2] = 7;
  auto f = TreeFactor::create(m);
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("before its parent DOF"), std::string::npos)
      << f.error().message;
  // overlapping joints are refused too
  m.idx_v[2] = 6;
  auto g = TreeFactor::create(m);
  ASSERT_FALSE(g);
  EXPECT_NE(g.error().message.find("another joint"), std::string::npos) << g.error().message;
}

TEST(TreeFactor, MatchesTheDenseLdltOnTheHumanoid) {
  const Model& m = humanoid();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  TreeFactor f = TreeFactor::create(m).value();
  Data d(m);
  std::mt19937_64 rng(7);
  const char* names[6] = {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"};
  for (int trial = 0; trial < 20; ++trial) {
    forwardKinematics(m, d, simtest::randomConfig(m, rng));
    TangentMatrix H = dm.dampingMatrix();
    for (const char* n : names) {
      Jacobian J(6, m.nv);
      computeFrameJacobian(m, d, *m.findFrame(n), J);
      Mat6 Bc = Mat6::Zero();
      Bc.diagonal() << 40, 40, 40, 2, 2, 2;
      H.noalias() += J.transpose() * Bc * J;
    }
    ASSERT_TRUE(f.hasPattern(H));
    ASSERT_TRUE(f.factor(H).isOk());
    const Eigen::LDLT<Eigen::MatrixXd> dense{Eigen::MatrixXd(H)};
    const TangentVector b = simtest::randomTangent(m, rng, 10.0);
    TangentVector x;
    f.solve(b, x);
    EXPECT_LT(relErr(x, dense.solve(Eigen::VectorXd(b))), 1e-10) << trial;
    Eigen::MatrixXd B = Eigen::MatrixXd::Random(m.nv, 12);
    TangentColumns X;
    f.solve(B, X);
    EXPECT_LT(relErr(X, dense.solve(B)), 1e-10) << trial;
  }
}

TEST(TreeFactor, MatchesTheDenseFactorsOnRandomTrees) {
  std::mt19937_64 rng(2005);
  int coupled = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Model m = randomTree(rng, 4 + trial % 16);
    TreeFactor f = TreeFactor::create(m).value();
    ASSERT_EQ(f.size(), m.nv);
    const TangentMatrix H = randomPatternSpd(m, rng, 1 + trial % 5);
    ASSERT_TRUE(f.hasPattern(H));
    ASSERT_TRUE(f.factor(H).isOk()) << trial;
    // the factor: equal to the dense unpivoted one, which has no entry off the
    // pattern (no fill-in), and it rebuilds H
    TangentMatrix L, Lref;
    TangentVector dv, dref;
    f.unitLower(L);
    f.pivots(dv);
    denseLtdl(H, Lref, dref);
    for (int i = 0; i < m.nv; ++i) {
      for (int j = 0; j < i; ++j) {
        if (!f.onPattern(i, j)) {
          EXPECT_LT(std::abs(Lref(i, j)), 1e-12) << trial;
        }
        if (std::abs(Lref(i, j)) > 1e-12) ++coupled;
      }
    }
    EXPECT_LT(relErr(L, Lref), 1e-10) << trial;
    EXPECT_LT(relErr(dv, dref), 1e-10) << trial;
    EXPECT_LT(relErr(reconstruct(L, dv), H), 1e-12) << trial;
    // the solves, against Eigen's pivoted LDLT
    const Eigen::LDLT<Eigen::MatrixXd> dense{Eigen::MatrixXd(H)};
    const TangentVector b = simtest::randomTangent(m, rng, 3.0);
    TangentVector x;
    f.solve(b, x);
    EXPECT_LT(relErr(x, dense.solve(Eigen::VectorXd(b))), 1e-10) << trial;
    const Eigen::MatrixXd B = Eigen::MatrixXd::Random(m.nv, 1 + trial % 9);
    TangentColumns X;
    f.solve(B, X);
    EXPECT_LT(relErr(X, dense.solve(B)), 1e-10) << trial;
  }
  EXPECT_GT(coupled, 0);  // the trees did have entries on the pattern to factor
}

// The comparisons above are tight enough to see a wrong factor: one L entry off
// by 1e-6 no longer rebuilds H, and a solve with it no longer matches.
TEST(TreeFactor, TheComparisonsSeeAPerturbedFactor) {
  const Model m = simtest::makeTree();
  std::mt19937_64 rng(3);
  const TangentMatrix H = randomPatternSpd(m, rng, 3);
  TreeFactor f = TreeFactor::create(m).value();
  ASSERT_TRUE(f.factor(H).isOk());
  TangentMatrix L;
  TangentVector dv;
  f.unitLower(L);
  f.pivots(dv);
  ASSERT_LT(relErr(reconstruct(L, dv), H), 1e-12);
  const int k = 12, i = f.parent(12);  // ball2's first DOF, under hinge2
  ASSERT_NE(i, TreeFactor::kNoParent);
  TangentMatrix Lbad = L;
  Lbad(k, i) += 1e-6;
  EXPECT_GT(relErr(reconstruct(Lbad, dv), H), 1e-10);
  // a factor of a matrix that differs in one entry solves visibly differently
  TangentMatrix H2 = H;
  H2(k, i) += 1e-6;
  H2(i, k) += 1e-6;
  TreeFactor g = f;
  ASSERT_TRUE(g.factor(H2).isOk());
  const TangentVector b = TangentVector::Ones(m.nv);
  TangentVector x, x2;
  f.solve(b, x);
  g.solve(b, x2);
  const Eigen::VectorXd ref =
      Eigen::LDLT<Eigen::MatrixXd>(Eigen::MatrixXd(H)).solve(Eigen::VectorXd(b));
  EXPECT_LT(relErr(x, ref), 1e-10);
  EXPECT_GT(relErr(x2, ref), 1e-10);
}

TEST(TreeFactor, RefusesMatricesThatAreNotSpdOrNotFinite) {
  const Model m = simtest::makeTree();
  std::mt19937_64 rng(4);
  const TangentMatrix H = randomPatternSpd(m, rng, 2);
  TreeFactor f = TreeFactor::create(m).value();
  ASSERT_TRUE(f.factor(H).isOk());
  EXPECT_TRUE(f.factored());
  TangentMatrix bad = H;
  bad(4, 4) = -1.0;
  EXPECT_EQ(f.factor(bad).code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(f.factored());
  // symmetric, positive diagonal, but indefinite: a parent–child pair coupled
  // more strongly than its diagonal allows (found only by the elimination)
  bad = H;
  const int k = 9, i = f.parent(9);
  bad(k, i) = bad(i, k) = 1.5 * std::sqrt(H(k, k) * H(i, i));
  ASSERT_GT(bad(k, k), 0.0);
  EXPECT_EQ(f.factor(bad).code(), StatusCode::kInvalidArgument);
  EXPECT_LT(
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(bad)).eigenvalues().minCoeff(),
      0.0);
  // singular: a zero row and column
  bad = H;
  bad.row(3).setZero();
  bad.col(3).setZero();
  EXPECT_EQ(f.factor(bad).code(), StatusCode::kInvalidArgument);
  // not finite, on the pattern (read) and off it (not read: hasPattern says no)
  bad = H;
  bad(k, i) = std::nan("");
  EXPECT_EQ(f.factor(bad).code(), StatusCode::kInvalidArgument);
  bad = H;
  bad(k, k) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(f.factor(bad).code(), StatusCode::kInvalidArgument);
  bad = H;
  ASSERT_FALSE(f.onPattern(14, 9));  // ball2 and hinge: two branches
  bad(14, 9) = std::nan("");
  EXPECT_FALSE(f.hasPattern(bad));
  EXPECT_TRUE(f.hasPattern(H));
  // a wrong size
  EXPECT_EQ(f.factor(TangentMatrix::Identity(3, 3)).code(), StatusCode::kInvalidArgument);
}

TEST(TreeFactor, SolveSpdPicksTheTreeOnThePatternAndDenseOffIt) {
  const Model m = simtest::makeTree();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  DynamicsData dd(m, dm);
  ASSERT_EQ(dd.method, SpdMethod::kTree);
  std::mt19937_64 rng(5);
  const TangentMatrix H = randomPatternSpd(m, rng, 3);
  const TangentVector b = simtest::randomTangent(m, rng, 2.0);
  const Eigen::VectorXd ref =
      Eigen::LDLT<Eigen::MatrixXd>(Eigen::MatrixXd(H)).solve(Eigen::VectorXd(b));
  TangentVector x, y;
  ASSERT_TRUE(solveSpd(dd, H, b, x).isOk());
  EXPECT_TRUE(dd.last_was_tree);
  EXPECT_LT(relErr(x, ref), 1e-10);
  dd.solveFactored(b, y);  // reuses the tree factor
  EXPECT_LT(relErr(y, ref), 1e-10);
  // a full SPD matrix (off the pattern) goes dense and is still solved right
  TangentMatrix full = H;
  full.array() += 0.01;  // rank one, PSD: H + 0.01 11ᵀ stays SPD
  ASSERT_FALSE(dd.tree.hasPattern(full));
  ASSERT_TRUE(solveSpd(dd, full, b, x).isOk());
  EXPECT_FALSE(dd.last_was_tree);
  const Eigen::VectorXd ref_full =
      Eigen::LDLT<Eigen::MatrixXd>(Eigen::MatrixXd(full)).solve(Eigen::VectorXd(b));
  EXPECT_LT(relErr(x, ref_full), 1e-10);
  dd.solveFactored(b, y);
  EXPECT_LT(relErr(y, ref_full), 1e-10);
  // kDense always goes dense
  dd.method = SpdMethod::kDense;
  ASSERT_TRUE(solveSpd(dd, H, b, x).isOk());
  EXPECT_FALSE(dd.last_was_tree);
  EXPECT_LT(relErr(x, ref), 1e-10);
  // a refused H on the tree path leaves x untouched
  dd.method = SpdMethod::kTree;
  TangentMatrix bad = H;
  bad(0, 0) = -1.0;
  const TangentVector before = x;
  EXPECT_EQ(solveSpd(dd, bad, b, x).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(x, before);
}

TEST(TreeFactor, DynamicsDataFallsBackToDenseWithoutATreeNumbering) {
  Model m = simtest::makeTree();
  const DynamicsModel dm = DynamicsModel::create(m, {}).value();
  m.idx_v[3] = 6;  // hinge before its parent ball, as above
  m.idx_v[2] = 7;
  DynamicsData dd(m, dm);
  EXPECT_EQ(dd.method, SpdMethod::kDense);
}

TEST(TreeFactor, FactorAndSolvesDoNotAllocate) {
  const Model& m = humanoid();
  std::mt19937_64 rng(6);
  const TangentMatrix H = randomPatternSpd(m, rng, 6);
  TreeFactor f = TreeFactor::create(m).value();
  const TangentVector b = simtest::randomTangent(m, rng, 2.0);
  TangentColumns B = TangentColumns::Random(m.nv, static_cast<Eigen::Index>(kMaxConstraintRows));
  TangentColumns X(m.nv, B.cols());
  TangentVector x(m.nv);
  double acc = 0.0;
  ::hc::test::AllocGuard guard;
  for (int k = 0; k < 1000; ++k) {
    acc += f.factor(H).isOk() ? 1.0 : 0.0;
    acc += f.hasPattern(H) ? 1.0 : 0.0;
    f.solve(b, x);
    f.solve(B.leftCols(1 + k % 16), X);
    acc += x.sum() + X(0, 0);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
}  // namespace hc::sim
