#pragma once
/// Bounded-iteration solvers of the linear complementarity problem (LCP)
///
///   w = W λ + b,   λ ≥ 0,   w ≥ 0,   λᵀ w = 0,
///
/// with W (n × n, n ≤ kMaxConstraintRows) symmetric positive (semi)definite, e.g.
/// the Delassus operator J_c H⁻¹ J_cᵀ of the contact rows, and b the free
/// constraint velocity. Two solvers share one Model (limits) and one Data
/// (every workspace, sized at setup):
///   - solvePgs: projected Gauss–Seidel (SOR), warm-started, capped sweeps. The cycle's solver.
///   - solveLemke: Lemke's complementary pivoting, capped pivots. Exact (up to
///     rounding) on P-matrices and on solvable PSD problems; the reference the tests
///     check PGS against, and a fallback.
/// Both report {status, iterations, residual}, the residual being the natural map
/// ‖min(λ, Wλ + b)‖∞ (zero exactly at a solution, same units as b).
/// LcpModel::create and the LcpData constructor are setup only; the solvers are RT-safe.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"

namespace hc::contact {

/// n × n LCP matrix W. Bounded: never allocates (128 KB at kMaxConstraintRows).
using LcpMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(kMaxConstraintRows),
                  static_cast<int>(kMaxConstraintRows)>;
/// LCP vector (b, λ, w), size n. Bounded: never allocates.
using LcpVector =
    Eigen::Matrix<double, Eigen::Dynamic, 1, 0, static_cast<int>(kMaxConstraintRows), 1>;

/// LcpConfig::max_pivots value meaning "min(1000, 50 n)" (Drake's Lemke default).
inline constexpr int kAutoPivots = 0;

/// Solver limits, as a person writes them. Validated by LcpModel::create.
struct LcpConfig {
  int max_iterations = 100;      ///< PGS: hard cap on sweeps, >= 1
  double tolerance = 1e-9;       ///< PGS: stop when the residual <= this (units of b), >= 0
  double sor = 1.0;              ///< PGS: relaxation ω in (0, 2); 1 = plain Gauss–Seidel
  int max_pivots = kAutoPivots;  ///< Lemke: hard cap on pivots, >= 1, or kAutoPivots
  /// A solve that stopped at its cap is still accepted when its residual is at
  /// most this (units of b), >= tolerance; above it the caller must not use λ as
  /// is (the controller then falls back to Lemke, see LcpModel::accepts).
  double accept_residual = 1e-6;
};

struct LcpResult;

/// Validated solver limits (immutable). Default-constructed = LcpConfig's defaults.
class LcpModel {
 public:
  LcpModel() = default;
  /// Checks every field of `config` and names the first bad one. Setup only.
  static Expected<LcpModel> create(const LcpConfig& config);

  int maxIterations() const noexcept { return max_iterations_; }
  double tolerance() const noexcept { return tolerance_; }
  double sor() const noexcept { return sor_; }
  double acceptResidual() const noexcept { return accept_residual_; }
  /// The pivot cap for an LCP of n rows (resolves kAutoPivots). RT-safe.
  int maxPivots(int n) const noexcept;
  /// True if λ of `r` may be used: a valid input whose residual is at most
  /// acceptResidual() (NaN fails), whether the solver converged or stopped at its cap. RT-safe.
  bool accepts(const LcpResult& r) const noexcept;

 private:
  int max_iterations_ = LcpConfig{}.max_iterations;
  double tolerance_ = LcpConfig{}.tolerance;
  double sor_ = LcpConfig{}.sor;
  int max_pivots_ = LcpConfig{}.max_pivots;
  double accept_residual_ = LcpConfig{}.accept_residual;
};

enum class LcpStatus : std::uint8_t {
  kConverged,       ///< PGS: residual <= tolerance; Lemke: the artificial variable left the basis
  kIterationCap,    ///< PGS: max_iterations sweeps without convergence (normal; best iterate kept)
  kInvalidInput,    ///< sizes, capacity or non-finite W/b; λ set to 0
  kRayTermination,  ///< Lemke: no pivot row (W not copositive-plus, or the LCP infeasible)
  kPivotCap,        ///< Lemke: max_pivots pivots without termination
};

/// "converged", "iteration_cap", "invalid_input", "ray_termination", "pivot_cap". RT-safe.
const char* lcpStatusName(LcpStatus s) noexcept;

struct LcpResult {
  LcpStatus status = LcpStatus::kInvalidInput;
  int iterations = 0;  ///< PGS: sweeps done; Lemke: pivots done
  double residual = 0.0;  ///< ‖min(λ, Wλ + b)‖∞ of the λ returned (units of b); +inf if invalid
};

/// Workspace of both solvers, for LCPs of up to `max_rows` rows. The Lemke
/// tableau (max_rows × (2 max_rows + 2) doubles, 264 KB at 128 rows) is one heap
/// block allocated here: a bounded Eigen matrix that large exceeds Eigen's 128 KB
/// limit on inline storage. Setup only (constructor); the solvers reuse it.
class LcpData {
 public:
  /// `max_rows` is clamped to [0, kMaxConstraintRows].
  explicit LcpData(int max_rows);

  int maxRows() const noexcept { return max_rows_; }

  /// Result of the last solve (either solver): w = Wλ + b of the λ returned (0 on kInvalidInput).
  LcpVector w;

  // workspaces (read them for diagnostics only)
  LcpVector best_lambda;  ///< PGS: the iterate with the smallest residual so far
  LcpVector inv_diag;     ///< PGS: 1 / W_ii, 0 on rows whose W_ii is tiny
  std::array<int, kMaxConstraintRows> basis{};  ///< Lemke: basic variable of each row

 private:
  friend LcpResult solveLemke(const LcpModel&, LcpData&, const LcpMatrix&, const LcpVector&,
                              LcpVector&) noexcept;
  int max_rows_ = 0;
  std::unique_ptr<double[]> tableau_;  // row-major n × (2n + 2), n <= max_rows_
};

/// Projected Gauss–Seidel with relaxation ω = model.sor():
///   λ_i ← max(0, λ_i − ω (Wλ + b)_i / W_ii),  i = 0 … n−1, sweep after sweep.
/// Warm start: from the λ passed in, clamped to ≥ 0 (non-finite entries → 0); if
/// its size is not n it is resized to n and zeroed. Stops as soon as the residual
/// ≤ tolerance (0 sweeps if the warm start already satisfies it, e.g. λ = 0 and
/// b ≥ 0) or after max_iterations sweeps (kIterationCap, a normal outcome): λ is
/// then the best iterate seen (smallest residual, the warm start included),
/// always ≥ 0 and finite. A sweep that produces non-finite values (W not PSD)
/// also ends the solve as kIterationCap with the best iterate.
/// Rows with W_ii ≤ 1e-12 · max(1, max_j W_jj): for a PSD W such a row of W is
/// (nearly) zero, so w_i ≈ b_i whatever λ is. If b_i ≥ 0, λ_i = 0; otherwise
/// row i cannot be satisfied (the LCP has no solution), λ_i is left as it is and
/// the residual, ≥ |b_i|, reports it.
/// kInvalidInput (λ = 0, size of b; residual +inf) if W is not n × n with
/// n = b.size() ≤ data.maxRows(), or if W or b is not finite.
/// W's symmetry and definiteness are assumed, not checked. data.w = Wλ + b on return.
/// Cost: O(n²) per sweep; no allocation. RT-safe.
LcpResult solvePgs(const LcpModel& model, LcpData& data, const LcpMatrix& W, const LcpVector& b,
                   LcpVector& lambda) noexcept;

/// Friction rows of an LCP: row i with normal[i] = k >= 0 is a friction row of
/// the contact whose normal row is k (k < i), bounded by |λ_i| <= mu[i] · λ_k
/// (a box that scales with the normal force: the pyramid of Coulomb's cone, one
/// row per tangent direction); normal[i] = -1 for a unilateral row (λ_i >= 0).
struct LcpFriction {
  std::array<std::int16_t, kMaxConstraintRows> normal{};  ///< -1: unilateral
  std::array<double, kMaxConstraintRows> mu{};            ///< >= 0 (dimensionless)
};

/// Projected Gauss–Seidel on the unilateral rows and the friction rows of
/// `friction` together: unilateral rows as solvePgs, a friction row i projected
/// on [−μ_i λ_k, μ_i λ_k] with the current λ_k of its normal row (Coulomb
/// friction as a boxed LCP whose bounds move with λ; no convergence proof, so
/// the residual says how good λ is). Residual: for a friction row
/// |λ_i − clamp(λ_i − w_i, −μλ_k, μλ_k)|, for the others min(λ_i, w_i) as in
/// solvePgs; its ∞-norm, zero exactly at a solution. Warm start, caps, results
/// and kInvalidInput as solvePgs (also for a normal index that is not a
/// unilateral row before i, or a μ < 0 or not finite). RT-safe.
LcpResult solvePgsFriction(const LcpModel& model, LcpData& data, const LcpMatrix& W,
                           const LcpVector& b, const LcpFriction& friction,
                           LcpVector& lambda) noexcept;

/// The residual of solvePgsFriction at λ, writing w = Wλ + b; +inf on bad sizes. RT-safe.
double lcpFrictionResidual(const LcpMatrix& W, const LcpVector& b, const LcpFriction& friction,
                           const LcpVector& lambda, LcpVector& w) noexcept;

/// Lemke's method with the covering vector of ones, on the tableau in `data`
/// (W and b scaled by 1 / max|W_ij| first), lexicographic ratio test (no
/// cycling), the artificial variable leaving first on ties. Ignores λ's value
/// on entry. b ≥ 0: λ = 0 with 0 pivots. kConverged: λ is a solution up to
/// rounding. kPivotCap (model.maxPivots(n) pivots) or kRayTermination: λ is the
/// last almost-complementary point's z (≥ 0; the residual says how far from a
/// solution). kInvalidInput as for solvePgs. data.w = Wλ + b on return.
/// Cost: O(n²) per pivot (n × (2n + 2) tableau); no allocation. RT-safe.
LcpResult solveLemke(const LcpModel& model, LcpData& data, const LcpMatrix& W, const LcpVector& b,
                     LcpVector& lambda) noexcept;

/// Worst-case cost of the solvers, for budgeting a cycle. The rule: a solve of n
/// rows that runs to its caps costs at most
///   pgs(n)   = max_iterations · (kPgsSweepBaseNs + kPgsSweepNsPerCell · n²)
///   lemke(n) = maxPivots(n) · (kLemkePivotBaseNs + kLemkePivotNsPerCell · n (2n + 2))
/// and the caps are acceptable when pgs(n_max) (+ lemke(n_max) with a Lemke
/// fallback) fits the share of the cycle budget given to the constraint solve
/// (the controller checks this at create(): ControllerConfig::lcp_budget_fraction).
/// The constants are twice the cost measured on the development machine (2-core
/// x86-64 VM at 2.1 GHz, -O3, hot cache, CPU time) by
/// `hc_contact_bench --benchmark_filter='PerSweep|PerPivot'`: one PGS sweep
/// 71, 158, 475, 1502, 5648 ns and one Lemke pivot (the tableau's set-up shared
/// out) 227, 337, 1218, 2063, 14928 ns at n = 8, 16, 32, 64, 128, which
/// 130 + 0.35·n² and 250 + 0.45·n(2n + 2) ns bound; the factor 2 covers cold
/// caches and a slower target. Re-measure on the RT host and raise them if it is slower.
inline constexpr double kPgsSweepBaseNs = 260.0;
inline constexpr double kPgsSweepNsPerCell = 0.7;
inline constexpr double kLemkePivotBaseNs = 500.0;
inline constexpr double kLemkePivotNsPerCell = 0.9;

/// pgs(n) above [ns]. RT-safe.
double pgsWorstCaseNs(const LcpModel& model, int n) noexcept;
/// lemke(n) above [ns]. RT-safe.
double lemkeWorstCaseNs(const LcpModel& model, int n) noexcept;

/// ‖min(λ, Wλ + b)‖∞, writing w = Wλ + b; +inf if the sizes do not match. RT-safe.
double lcpResidual(const LcpMatrix& W, const LcpVector& b, const LcpVector& lambda,
                   LcpVector& w) noexcept;

}  // namespace hc::contact
