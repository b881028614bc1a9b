#include "hc/contact/lcp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace hc::contact {

namespace {

constexpr int kMaxRows = static_cast<int>(kMaxConstraintRows);
constexpr double kInf = std::numeric_limits<double>::infinity();

// PGS: a diagonal this small (relative to the largest one) marks a row that no
// λ can move; see solvePgs in the header.
constexpr double kTinyDiagonal = 1e-12;
// Lemke, on the scaled tableau (max|W_ij| = 1): the smallest pivot accepted, relative
// to the entering column's largest entry; smaller ones are rounding noise, and a
// division by them would wreck the tableau.
constexpr double kPivotTolerance = 1e-11;
// Lemke: ratios closer than this (relative) are ties, resolved lexicographically.
constexpr double kTieTolerance = 1e-12;

using TableauMap =
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

// ‖min(λ, w)‖∞; +inf as soon as an entry is not finite (so callers can tell
// divergence from a large residual).
double naturalResidual(const LcpVector& lambda, const LcpVector& w) noexcept {
  double r = 0.0;
  for (Eigen::Index i = 0; i < lambda.size(); ++i) {
    const double l = lambda[i];
    const double wi = w[i];
    if (!std::isfinite(l) || !std::isfinite(wi)) return kInf;
    r = std::max(r, std::abs(std::min(l, wi)));
  }
  return r;
}

// PGS's 1 / W_ii, 0 on rows whose diagonal is tiny (see solvePgs in the header).
void invertDiagonal(const LcpMatrix& W, int n, LcpData& data) noexcept {
  double dmax = 0.0;
  for (int i = 0; i < n; ++i) dmax = std::max(dmax, W(i, i));
  const double tiny = kTinyDiagonal * std::max(1.0, dmax);
  data.inv_diag.resize(n);
  for (int i = 0; i < n; ++i) data.inv_diag[i] = W(i, i) > tiny ? 1.0 / W(i, i) : 0.0;
}

bool validInput(const LcpData& data, const LcpMatrix& W, const LcpVector& b) noexcept {
  const Eigen::Index n = b.size();
  return n <= data.maxRows() && W.rows() == n && W.cols() == n && W.allFinite() && b.allFinite();
}

LcpResult invalidInput(LcpData& data, const LcpVector& b, LcpVector& lambda) noexcept {
  lambda.setZero(b.size());
  data.w.setZero(b.size());
  return {LcpStatus::kInvalidInput, 0, kInf};
}

// Variables of the tableau: w_0..w_{n-1} are columns 0..n-1, z_0..z_{n-1} columns
// n..2n-1, the artificial z0 column 2n, the right-hand side column 2n+1.
int complementOf(int var, int n) noexcept { return var < n ? var + n : var - n; }

// Gauss–Jordan pivot on (r, e): column e becomes the unit vector of row r.
void pivot(TableauMap& t, int r, int e) noexcept {
  t.row(r) *= 1.0 / t(r, e);
  t(r, e) = 1.0;
  for (Eigen::Index i = 0; i < t.rows(); ++i) {
    if (i == r) continue;
    const double f = t(i, e);
    if (f == 0.0) continue;
    t.row(i) -= f * t.row(r);
    t(i, e) = 0.0;
  }
}

// Leaving row for entering column e, or -1 if the column has no positive entry
// (ray). Minimum ratio rhs_i / t_ie over t_ie > 0; among ties the artificial
// variable's row (it ends the solve), then the lexicographic minimum of the rows
// of B⁻¹ (tableau columns 0..n-1) divided by t_ie, which never cycles; the
// smallest index last.
int ratioTest(const TableauMap& t, int e, const std::array<int, kMaxConstraintRows>& basis,
              std::array<int, kMaxConstraintRows>& candidates) noexcept {
  const int n = static_cast<int>(t.rows());
  const int rhs = 2 * n + 1;
  const int z0 = 2 * n;
  double cmax = 0.0;
  for (int i = 0; i < n; ++i) cmax = std::max(cmax, std::abs(t(i, e)));
  const double piv_tol = kPivotTolerance * std::max(1.0, cmax);

  double theta = kInf;
  for (int i = 0; i < n; ++i) {
    if (t(i, e) > piv_tol) theta = std::min(theta, t(i, rhs) / t(i, e));
  }
  if (theta == kInf) return -1;

  int count = 0;
  const double tie = theta + kTieTolerance * std::abs(theta);
  for (int i = 0; i < n; ++i) {
    if (t(i, e) > piv_tol && t(i, rhs) / t(i, e) <= tie) candidates[count++] = i;
  }
  if (count == 1) return candidates[0];
  for (int k = 0; k < count; ++k) {
    if (basis[candidates[k]] == z0) return candidates[k];
  }
  for (int j = 0; j < n && count > 1; ++j) {
    double vmin = kInf;
    for (int k = 0; k < count; ++k) {
      const int i = candidates[k];
      vmin = std::min(vmin, t(i, j) / t(i, e));
    }
    const double vtie = vmin + kTieTolerance * std::abs(vmin);
    int kept = 0;
    for (int k = 0; k < count; ++k) {
      const int i = candidates[k];
      if (t(i, j) / t(i, e) <= vtie) candidates[kept++] = i;
    }
    count = kept;
  }
  return candidates[0];
}

}  // namespace

const char* lcpStatusName(LcpStatus s) noexcept {
  switch (s) {
    case LcpStatus::kConverged:
      return "converged";
    case LcpStatus::kIterationCap:
      return "iteration_cap";
    case LcpStatus::kInvalidInput:
      return "invalid_input";
    case LcpStatus::kRayTermination:
      return "ray_termination";
    case LcpStatus::kPivotCap:
      return "pivot_cap";
  }
  return "unknown";
}

Expected<LcpModel> LcpModel::create(const LcpConfig& c) {
  if (c.max_iterations < 1) {
    return fail(StatusCode::kInvalidArgument,
                "lcp: max_iterations must be >= 1, got " + std::to_string(c.max_iterations));
  }
  if (!std::isfinite(c.tolerance) || c.tolerance < 0.0) {
    return fail(StatusCode::kInvalidArgument,
                "lcp: tolerance must be finite and >= 0, got " + std::to_string(c.tolerance));
  }
  if (!(c.sor > 0.0 && c.sor < 2.0)) {
    return fail(StatusCode::kInvalidArgument,
                "lcp: sor (relaxation) must be in (0, 2), got " + std::to_string(c.sor));
  }
  if (!(c.accept_residual >= c.tolerance) || !std::isfinite(c.accept_residual)) {
    return fail(StatusCode::kInvalidArgument,
                "lcp: accept_residual must be finite and >= tolerance (" +
                    std::to_string(c.tolerance) + "), got " + std::to_string(c.accept_residual));
  }
  if (c.max_pivots < 0) {
    return fail(StatusCode::kInvalidArgument,
                "lcp: max_pivots must be >= 1, or 0 for min(1000, 50 n), got " +
                    std::to_string(c.max_pivots));
  }
  LcpModel m;
  m.max_iterations_ = c.max_iterations;
  m.tolerance_ = c.tolerance;
  m.sor_ = c.sor;
  m.max_pivots_ = c.max_pivots;
  m.accept_residual_ = c.accept_residual;
  return m;
}

bool LcpModel::accepts(const LcpResult& r) const noexcept {
  return r.status != LcpStatus::kInvalidInput && r.residual <= accept_residual_;
}

double pgsWorstCaseNs(const LcpModel& model, int n) noexcept {
  const double rows = std::max(0, n);
  return model.maxIterations() * (kPgsSweepBaseNs + kPgsSweepNsPerCell * rows * rows);
}

double lemkeWorstCaseNs(const LcpModel& model, int n) noexcept {
  const double rows = std::max(0, n);
  return model.maxPivots(n) *
         (kLemkePivotBaseNs + kLemkePivotNsPerCell * rows * (2.0 * rows + 2.0));
}

int LcpModel::maxPivots(int n) const noexcept {
  if (max_pivots_ != kAutoPivots) return max_pivots_;
  return std::max(1, std::min(1000, 50 * n));
}

LcpData::LcpData(int max_rows) : max_rows_(std::clamp(max_rows, 0, kMaxRows)) {
  w.setZero(max_rows_);
  best_lambda.setZero(max_rows_);
  inv_diag.setZero(max_rows_);
  const std::size_t cells =
      static_cast<std::size_t>(max_rows_) * static_cast<std::size_t>(2 * max_rows_ + 2);
  if (cells > 0) tableau_ = std::make_unique<double[]>(cells);
}

double lcpResidual(const LcpMatrix& W, const LcpVector& b, const LcpVector& lambda,
                   LcpVector& w) noexcept {
  const Eigen::Index n = b.size();
  if (W.rows() != n || W.cols() != n || lambda.size() != n) return kInf;
  w = b;
  w.noalias() += W * lambda;
  return naturalResidual(lambda, w);
}

LcpResult solvePgs(const LcpModel& model, LcpData& data, const LcpMatrix& W, const LcpVector& b,
                   LcpVector& lambda) noexcept {
  if (!validInput(data, W, b)) return invalidInput(data, b, lambda);
  const int n = static_cast<int>(b.size());
  LcpVector& w = data.w;

  // warm start, made feasible
  if (lambda.size() != n) {
    lambda.setZero(n);
  } else {
    for (int i = 0; i < n; ++i) {
      if (!(lambda[i] > 0.0) || !std::isfinite(lambda[i])) lambda[i] = 0.0;
    }
  }

  invertDiagonal(W, n, data);

  w = b;
  w.noalias() += W * lambda;
  double res = naturalResidual(lambda, w);
  const double tol = model.tolerance();
  if (res <= tol) return {LcpStatus::kConverged, 0, res};
  double best = res;
  data.best_lambda = lambda;

  const double omega = model.sor();
  const int cap = model.maxIterations();
  int sweeps = 0;
  while (sweeps < cap) {
    // w is kept equal to Wλ + b by a column update after each change of λ_i
    // (O(n) per row, the same as a row product), so a sweep is one pass over W.
    for (int i = 0; i < n; ++i) {
      const double li = data.inv_diag[i] > 0.0
                            ? std::max(0.0, lambda[i] - omega * w[i] * data.inv_diag[i])
                            : (b[i] >= 0.0 ? 0.0 : lambda[i]);
      const double d = li - lambda[i];
      if (d == 0.0) continue;
      lambda[i] = li;
      w.noalias() += d * W.col(i);
    }
    ++sweeps;
    res = naturalResidual(lambda, w);
    if (res == kInf) break;  // diverging (W not PSD): keep the best iterate
    if (res <= tol) {
      // the running w drifts by rounding: confirm on a fresh product
      w = b;
      w.noalias() += W * lambda;
      res = naturalResidual(lambda, w);
      if (res <= tol) return {LcpStatus::kConverged, sweeps, res};
    }
    if (res < best) {
      best = res;
      data.best_lambda = lambda;
    }
  }

  lambda = data.best_lambda;
  res = lcpResidual(W, b, lambda, w);
  return {LcpStatus::kIterationCap, sweeps, res};
}

namespace {

bool validFriction(const LcpFriction& f, int n) noexcept {
  for (int i = 0; i < n; ++i) {
    const int k = f.normal[static_cast<std::size_t>(i)];
    if (k < 0) continue;
    const double mu = f.mu[static_cast<std::size_t>(i)];
    if (k >= i || f.normal[static_cast<std::size_t>(k)] >= 0) return false;
    if (!(mu >= 0.0) || !std::isfinite(mu)) return false;
  }
  return true;
}

double frictionResidual(const LcpFriction& f, const LcpVector& lambda,
                        const LcpVector& w) noexcept {
  double r = 0.0;
  for (Eigen::Index i = 0; i < lambda.size(); ++i) {
    const int k = f.normal[static_cast<std::size_t>(i)];
    double ri;
    if (k < 0) {
      ri = std::abs(std::min(lambda[i], w[i]));
    } else {
      const double bound = f.mu[static_cast<std::size_t>(i)] * std::max(0.0, lambda[k]);
      ri = std::abs(lambda[i] - std::clamp(lambda[i] - w[i], -bound, bound));
    }
    if (!std::isfinite(ri)) return kInf;
    r = std::max(r, ri);
  }
  return r;
}

}  // namespace

double lcpFrictionResidual(const LcpMatrix& W, const LcpVector& b, const LcpFriction& friction,
                           const LcpVector& lambda, LcpVector& w) noexcept {
  const Eigen::Index n = b.size();
  if (W.rows() != n || W.cols() != n || lambda.size() != n) return kInf;
  w = b;
  w.noalias() += W * lambda;
  return frictionResidual(friction, lambda, w);
}

LcpResult solvePgsFriction(const LcpModel& model, LcpData& data, const LcpMatrix& W,
                           const LcpVector& b, const LcpFriction& friction,
                           LcpVector& lambda) noexcept {
  if (!validInput(data, W, b) || !validFriction(friction, static_cast<int>(b.size()))) {
    return invalidInput(data, b, lambda);
  }
  const int n = static_cast<int>(b.size());
  LcpVector& w = data.w;
  auto normalOf = [&](int i) { return friction.normal[static_cast<std::size_t>(i)]; };
  // warm start, made feasible: unilateral rows >= 0, then friction rows in their box
  if (lambda.size() != n) lambda.setZero(n);
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(lambda[i]) || (normalOf(i) < 0 && !(lambda[i] > 0.0))) lambda[i] = 0.0;
  }
  for (int i = 0; i < n; ++i) {
    if (const int k = normalOf(i); k >= 0) {
      const double bound = friction.mu[static_cast<std::size_t>(i)] * lambda[k];
      lambda[i] = std::clamp(lambda[i], -bound, bound);
    }
  }
  invertDiagonal(W, n, data);

  w = b;
  w.noalias() += W * lambda;
  double res = frictionResidual(friction, lambda, w);
  const double tol = model.tolerance();
  if (res <= tol) return {LcpStatus::kConverged, 0, res};
  double best = res;
  data.best_lambda = lambda;
  const double omega = model.sor();
  const int cap = model.maxIterations();
  int sweeps = 0;
  while (sweeps < cap) {
    for (int i = 0; i < n; ++i) {
      const int k = normalOf(i);
      double li;
      if (data.inv_diag[i] <= 0.0) {
        li = k < 0 ? (b[i] >= 0.0 ? 0.0 : lambda[i]) : 0.0;
      } else if (k < 0) {
        li = std::max(0.0, lambda[i] - omega * w[i] * data.inv_diag[i]);
      } else {
        const double bound = friction.mu[static_cast<std::size_t>(i)] * lambda[k];
        li = std::clamp(lambda[i] - omega * w[i] * data.inv_diag[i], -bound, bound);
      }
      const double d = li - lambda[i];
      if (d == 0.0) continue;
      lambda[i] = li;
      w.noalias() += d * W.col(i);
    }
    // a normal that shrank leaves its friction rows outside their box: back in
    for (int i = 0; i < n; ++i) {
      const int k = normalOf(i);
      if (k < 0) continue;
      const double bound = friction.mu[static_cast<std::size_t>(i)] * lambda[k];
      const double li = std::clamp(lambda[i], -bound, bound);
      if (li != lambda[i]) {
        w.noalias() += (li - lambda[i]) * W.col(i);
        lambda[i] = li;
      }
    }
    ++sweeps;
    res = frictionResidual(friction, lambda, w);
    if (res == kInf) break;
    if (res <= tol) {
      w = b;
      w.noalias() += W * lambda;
      res = frictionResidual(friction, lambda, w);
      if (res <= tol) return {LcpStatus::kConverged, sweeps, res};
    }
    if (res < best) {
      best = res;
      data.best_lambda = lambda;
    }
  }
  lambda = data.best_lambda;
  res = lcpFrictionResidual(W, b, friction, lambda, w);
  return {LcpStatus::kIterationCap, sweeps, res};
}

LcpResult solveLemke(const LcpModel& model, LcpData& data, const LcpMatrix& W, const LcpVector& b,
                     LcpVector& lambda) noexcept {
  if (!validInput(data, W, b)) return invalidInput(data, b, lambda);
  const int n = static_cast<int>(b.size());
  lambda.setZero(n);
  if (n == 0 || b.minCoeff() >= 0.0) {
    data.w = b;
    return {LcpStatus::kConverged, 0, 0.0};
  }
  if (!data.tableau_) return invalidInput(data, b, lambda);  // a moved-from LcpData

  // Scaling W and b by the same factor leaves λ unchanged and makes the pivot
  // tolerances absolute.
  const double wmax = W.cwiseAbs().maxCoeff();
  const double inv_scale = wmax > 0.0 ? 1.0 / wmax : 1.0;
  const int z0 = 2 * n;
  const int rhs = 2 * n + 1;
  TableauMap t(data.tableau_.get(), n, 2 * n + 2);
  // w − W z − 1 z0 = b, basis w
  t.leftCols(n).setIdentity();
  t.middleCols(n, n) = -inv_scale * W;
  t.col(z0).setConstant(-1.0);
  t.col(rhs) = inv_scale * b;
  for (int i = 0; i < n; ++i) data.basis[i] = i;

  // z0 enters at the most negative b_i; among ties the largest index keeps the
  // rows of [rhs | B⁻¹] lexicographically positive.
  int r = 0;
  for (int i = 1; i < n; ++i) {
    if (t(i, rhs) <= t(r, rhs)) r = i;
  }
  pivot(t, r, z0);
  int entering = complementOf(data.basis[r], n);
  data.basis[r] = z0;
  int pivots = 1;
  const int cap = model.maxPivots(n);
  std::array<int, kMaxConstraintRows> candidates{};
  LcpStatus status = LcpStatus::kConverged;
  for (;;) {
    r = ratioTest(t, entering, data.basis, candidates);
    if (r < 0) {
      status = LcpStatus::kRayTermination;
      break;
    }
    if (pivots >= cap) {
      status = LcpStatus::kPivotCap;
      break;
    }
    pivot(t, r, entering);
    ++pivots;
    const int leaving = data.basis[r];
    data.basis[r] = entering;
    if (leaving == z0) break;  // a complementary basis: solved
    entering = complementOf(leaving, n);
  }

  for (int i = 0; i < n; ++i) {
    const int var = data.basis[i];
    if (var >= n && var < z0) lambda[var - n] = std::max(0.0, t(i, rhs));
  }
  const double res = lcpResidual(W, b, lambda, data.w);
  return {status, pivots, res};
}

}  // namespace hc::contact
