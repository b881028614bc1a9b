#pragma once
/// Featherstone's LᵀDL factorisation of a matrix with the branch-induced
/// sparsity of a kinematic tree ("Efficient factorization of the joint-space
/// inertia matrix for branched kinematic trees", IJRR 24(6), 2005, §4-5).
///
/// The pattern: over the model's DOFs with the parent array λ (a DOF's parent is
/// the previous DOF of its joint, or the last DOF of the nearest moving ancestor
/// joint; −1 at a root), H(i, j) may be non-zero only when i and j lie on one
/// path to the root (one is an ancestor of the other, or i = j). B_a (block
/// diagonal by joint) and every Jᵀ B_c J of a frame Jacobian (non-zero on the
/// frame's chain only) have it, so eq. 10's H = B_a + Σ Jᵀ B_c J has it. With
/// λ(i) < i, H = Lᵀ D L with L unit lower triangular and L(k, i) ≠ 0 only for i
/// an ancestor of k: no fill-in, and the cost is Σ_k depth(k)² instead of n³/3.
///
/// create() is setup only; factor() and the solves are RT-safe (noexcept, no
/// allocation, loops bounded by nv times the tree depth).

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"
#include "hc/sim/model.hpp"

namespace hc::sim {

/// nv × m right-hand sides (e.g. J_cᵀ of the constraint rows). Bounded: never allocates.
using TangentColumns =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(kMaxDof),
                  static_cast<int>(kMaxConstraintRows)>;

class TreeFactor {
 public:
  static constexpr int kNoParent = -1;

  /// The DOF parent array of the model. Fails (with the DOF named) if the
  /// model's DOF numbering is not a tree numbering with λ(i) < i, or if a
  /// joint's DOFs are not contiguous inside [0, nv). Setup only.
  static Expected<TreeFactor> create(const Model& model);

  /// An empty factor (size 0): create() gives a usable one.
  TreeFactor() = default;

  int size() const noexcept { return n_; }
  /// λ(i): the parent DOF of DOF i, kNoParent at a root. RT-safe.
  int parent(int i) const noexcept { return lambda_[static_cast<std::size_t>(i)]; }
  /// Number of ancestors of DOF i (0 at a root). RT-safe.
  int depth(int i) const noexcept { return depth_[static_cast<std::size_t>(i)]; }
  /// True if H(i, j) may be non-zero: i = j, or one is an ancestor of the other. RT-safe.
  bool onPattern(int i, int j) const noexcept {
    return ((pattern_[static_cast<std::size_t>(i)] >> static_cast<unsigned>(j)) & 1u) != 0;
  }
  /// True if every entry of A (size() × size()) off the pattern is exactly 0:
  /// then factor(A) factors A itself. RT-safe (size()² reads).
  bool hasPattern(const TangentMatrix& A) const noexcept;

  /// Factors H = Lᵀ D L in the factor's own storage, reading only the lower
  /// triangle of H on the pattern (as Eigen's LDLT reads only its lower
  /// triangle). kInvalidArgument, the previous factor lost, if an entry read is
  /// not finite or H is not positive definite (a pivot <= 1e-14 max pivot, the
  /// criterion of solveSpd). RT-safe.
  Status factor(const TangentMatrix& H) noexcept;
  /// Whether the last factor() succeeded (solves need it). RT-safe.
  bool factored() const noexcept { return factored_; }

  /// x ← H⁻¹ x with the H of the last successful factor(). x has size() entries,
  /// contiguous. RT-safe.
  void solveInPlace(double* x) const noexcept;
  void solveInPlace(TangentVector& x) const noexcept { solveInPlace(x.data()); }
  /// X ← H⁻¹ X, column by column (X: size() × m, m <= kMaxConstraintRows). RT-safe.
  void solveInPlace(TangentColumns& X) const noexcept;
  /// x = H⁻¹ b. RT-safe.
  void solve(const TangentVector& b, TangentVector& x) const noexcept {
    x = b;
    solveInPlace(x);
  }
  /// X = H⁻¹ B for any nv × m expression B (e.g. J_cᵀ of row-major J_c; the
  /// copy into X is the only pass over B). RT-safe.
  template <class Derived>
  void solve(const Eigen::MatrixBase<Derived>& B, TangentColumns& X) const noexcept {
    X = B;
    solveInPlace(X);
  }

  /// L(k, i) of the last factor(): 1 on the diagonal, 0 above it and off the
  /// pattern. RT-safe (fills a bounded matrix), for tests and diagnostics.
  void unitLower(TangentMatrix& L) const noexcept;
  /// D of the last factor() (the pivots). RT-safe.
  void pivots(TangentVector& d) const noexcept;

 private:
  // Row k of L on the pattern is stored packed at values_[offset_[k] ..
  // offset_[k] + depth_[k]), ordered by the walk k → λ(k) → λ(λ(k)) → …; the
  // DOF of each slot is in dof_ at the same place. The ancestors of λ(k) are a
  // suffix of those of k, so the inner update of the factorisation (row λ…(k)
  // minus a multiple of row k) is one contiguous axpy.
  static constexpr std::size_t kMaxPacked = kMaxDof * (kMaxDof - 1) / 2;

  int n_ = 0;
  bool factored_ = false;
  std::array<int, kMaxDof> lambda_{};
  std::array<int, kMaxDof> depth_{};
  std::array<int, kMaxDof> offset_{};
  std::array<std::uint64_t, kMaxDof> pattern_{};  // bit j of [i]: onPattern(i, j)
  std::array<int, kMaxPacked> dof_{};
  std::array<double, kMaxPacked> values_{};
  std::array<double, kMaxDof> d_{};
  std::array<double, kMaxDof> dinv_{};  // 1 / d_: the solves multiply
};

static_assert(kMaxDof <= 64, "TreeFactor's pattern is one 64-bit mask per DOF");

}  // namespace hc::sim
