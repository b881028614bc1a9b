#include "hc/sim/tree_factor.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace hc::sim {

Expected<TreeFactor> TreeFactor::create(const Model& model) {
  const int n = model.nv;
  if (n < 0 || n > static_cast<int>(kMaxDof)) {
    return fail(StatusCode::kInvalidArgument,
                "tree factor: nv = " + std::to_string(n) + " is outside [0, kMaxDof]");
  }
  TreeFactor f;
  f.n_ = n;
  std::array<bool, kMaxDof> seen{};
  for (std::size_t b = 1; b < model.nbodies; ++b) {
    const std::string where = "tree factor: joint " + std::to_string(b) + ": ";
    if (model.parent[b] >= b) {
      return fail(StatusCode::kInvalidArgument, where + "its parent body does not precede it");
    }
    const int nvj = jointNv(model.joint_type[b]);
    if (nvj == 0) continue;
    const int iv = model.idx_v[b];
    if (iv < 0 || iv + nvj > n) {
      return fail(StatusCode::kInvalidArgument, where + "its DOFs are outside [0, nv)");
    }
    // the last DOF of the nearest ancestor joint that moves (fixed joints have none)
    std::size_t p = model.parent[b];
    while (p != 0 && jointNv(model.joint_type[p]) == 0) p = model.parent[p];
    int up = p == 0 ? kNoParent : model.idx_v[p] + jointNv(model.joint_type[p]) - 1;
    for (int k = 0; k < nvj; ++k) {
      const auto i = static_cast<std::size_t>(iv + k);
      if (seen[i]) {
        return fail(StatusCode::kInvalidArgument,
                    where + "DOF " + std::to_string(i) + " belongs to another joint too");
      }
      seen[i] = true;
      // the factorisation eliminates from the last DOF up: a parent must come first
      if (up >= static_cast<int>(i)) {
        return fail(StatusCode::kInvalidArgument,
                    where + "DOF " + std::to_string(i) + " is numbered before its parent DOF " +
                        std::to_string(up) + " (the tree factor needs parent < child)");
      }
      f.lambda_[i] = up;
      up = static_cast<int>(i);
    }
  }
  for (int i = 0; i < n; ++i) {
    if (!seen[static_cast<std::size_t>(i)]) {
      return fail(StatusCode::kInvalidArgument,
                  "tree factor: DOF " + std::to_string(i) + " belongs to no joint");
    }
  }
  // depths, packed rows, and the pattern (ancestors, self, descendants)
  std::array<std::uint64_t, kMaxDof> anc{};  // bit j of [i]: j is i or an ancestor of i
  int offset = 0;
  for (int i = 0; i < n; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const int up = f.lambda_[ui];
    f.depth_[ui] = up == kNoParent ? 0 : f.depth_[static_cast<std::size_t>(up)] + 1;
    anc[ui] = (up == kNoParent ? 0u : anc[static_cast<std::size_t>(up)]) |
              (std::uint64_t{1} << static_cast<unsigned>(i));
    f.offset_[ui] = offset;
    int slot = offset;
    for (int j = up; j != kNoParent; j = f.lambda_[static_cast<std::size_t>(j)]) {
      f.dof_[static_cast<std::size_t>(slot++)] = j;
    }
    offset += f.depth_[ui];
  }
  for (int j = 0; j < n; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    f.pattern_[uj] |= anc[uj];
    for (int i = 0; i < n; ++i) {
      if (((anc[uj] >> static_cast<unsigned>(i)) & 1u) != 0) {
        f.pattern_[static_cast<std::size_t>(i)] |= std::uint64_t{1} << static_cast<unsigned>(j);
      }
    }
  }
  return f;
}

bool TreeFactor::hasPattern(const TangentMatrix& A) const noexcept {
  if (A.rows() != n_ || A.cols() != n_) return false;
  for (int j = 0; j < n_; ++j) {
    for (int i = 0; i < n_; ++i) {
      if (!onPattern(i, j) && A(i, j) != 0.0) return false;  // a NaN off the pattern too
    }
  }
  return true;
}

Status TreeFactor::factor(const TangentMatrix& H) noexcept {
  factored_ = false;
  if (H.rows() != n_ || H.cols() != n_) {
    return {StatusCode::kInvalidArgument, "matrix size is not the model's nv"};
  }
  bool finite = true;
  for (int k = 0; k < n_; ++k) {
    const auto uk = static_cast<std::size_t>(k);
    d_[uk] = H(k, k);
    finite = finite && std::isfinite(d_[uk]);
    const int off = offset_[uk];
    for (int p = 0; p < depth_[uk]; ++p) {
      const auto s = static_cast<std::size_t>(off + p);
      values_[s] = H(k, dof_[s]);  // dof_[s] < k: the lower triangle
      finite = finite && std::isfinite(values_[s]);
    }
  }
  if (!finite) return {StatusCode::kInvalidArgument, "matrix is not finite"};
  // Featherstone's LTDL: eliminate from the leaves up; k's pivot is final once
  // its descendants (all numbered after it) are done
  for (int k = n_ - 1; k >= 0; --k) {
    const auto uk = static_cast<std::size_t>(k);
    const double dk = d_[uk];
    if (!(dk > 0.0)) return {StatusCode::kInvalidArgument, "matrix is not positive definite"};
    double* rk = &values_[static_cast<std::size_t>(offset_[uk])];
    const int* ak = &dof_[static_cast<std::size_t>(offset_[uk])];
    const int m = depth_[uk];
    for (int p = 0; p < m; ++p) {
      const auto ui = static_cast<std::size_t>(ak[p]);
      const double a = rk[p] / dk;
      d_[ui] -= a * rk[p];
      // row i on i's ancestors minus a times row k there: the tail of row k
      double* ri = &values_[static_cast<std::size_t>(offset_[ui])];
      const double* tail = rk + p + 1;
      const int len = m - p - 1;  // = depth(i)
      for (int t = 0; t < len; ++t) ri[t] -= a * tail[t];
      rk[p] = a;
    }
  }
  double dmin = 0.0, dmax = 0.0;
  if (n_ > 0) {
    dmin = *std::min_element(d_.begin(), d_.begin() + n_);
    dmax = *std::max_element(d_.begin(), d_.begin() + n_);
  }
  if (n_ > 0 && dmin <= 1e-14 * dmax) {
    return {StatusCode::kInvalidArgument, "matrix is not positive definite"};
  }
  for (int i = 0; i < n_; ++i)
    dinv_[static_cast<std::size_t>(i)] = 1.0 / d_[static_cast<std::size_t>(i)];
  factored_ = true;
  return Status::ok();
}

void TreeFactor::solveInPlace(double* x) const noexcept {
  // H⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ: Lᵀ (upper) from the leaves up, then L from the roots down
  for (int i = n_ - 1; i >= 0; --i) {
    const auto ui = static_cast<std::size_t>(i);
    const double xi = x[i];
    if (xi == 0.0) continue;  // a sparse right-hand side fills in only its ancestors
    const double* li = &values_[static_cast<std::size_t>(offset_[ui])];
    const int* ai = &dof_[static_cast<std::size_t>(offset_[ui])];
    for (int p = 0; p < depth_[ui]; ++p) x[ai[p]] -= li[p] * xi;
  }
  for (int i = 0; i < n_; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const double* li = &values_[static_cast<std::size_t>(offset_[ui])];
    const int* ai = &dof_[static_cast<std::size_t>(offset_[ui])];
    double s = x[i] * dinv_[ui];
    for (int p = 0; p < depth_[ui]; ++p) s -= li[p] * x[ai[p]];
    x[i] = s;
  }
}

namespace {

// X(:, c0 .. c0 + w) ← H⁻¹ X(:, c0 .. c0 + w), w <= kWidth, through a row-major
// copy of the block: each row operation is then one contiguous fixed-width
// axpy (vectorised), and the block's columns are independent chains, where one
// column at a time is a latency-bound gather/scatter. Columns past w are zero
// and stay zero. A row still zero on the way up (the right-hand sides of limit
// rows are unit vectors: only their ancestors fill in) is skipped.
template <int kWidth>
void solveBlock(int n, const int* depth, const int* offset, const int* dof, const double* values,
                const double* dinv, TangentColumns& X, Eigen::Index c0, int w) noexcept {
  alignas(64) std::array<double, kMaxDof * kWidth> buf;  // <= 4 KiB of stack, written below
  for (int i = 0; i < n; ++i) {
    double* row = &buf[static_cast<std::size_t>(i * kWidth)];
    for (int c = 0; c < w; ++c) row[c] = X(i, c0 + c);
    for (int c = w; c < kWidth; ++c) row[c] = 0.0;
  }
  for (int i = n - 1; i >= 0; --i) {
    const double* xi = &buf[static_cast<std::size_t>(i * kWidth)];
    bool zero = true;
    for (int c = 0; c < kWidth; ++c) zero = zero && xi[c] == 0.0;
    if (zero) continue;
    const double* li = values + offset[i];
    const int* ai = dof + offset[i];
    for (int p = 0; p < depth[i]; ++p) {
      double* xa = &buf[static_cast<std::size_t>(ai[p] * kWidth)];
      const double l = li[p];
      for (int c = 0; c < kWidth; ++c) xa[c] -= l * xi[c];
    }
  }
  for (int i = 0; i < n; ++i) {
    double* xi = &buf[static_cast<std::size_t>(i * kWidth)];
    const double inv = dinv[i];
    for (int c = 0; c < kWidth; ++c) xi[c] *= inv;
    const double* li = values + offset[i];
    const int* ai = dof + offset[i];
    for (int p = 0; p < depth[i]; ++p) {
      const double* xa = &buf[static_cast<std::size_t>(ai[p] * kWidth)];
      const double l = li[p];
      for (int c = 0; c < kWidth; ++c) xi[c] -= l * xa[c];
    }
  }
  for (int i = 0; i < n; ++i) {
    const double* row = &buf[static_cast<std::size_t>(i * kWidth)];
    for (int c = 0; c < w; ++c) X(i, c0 + c) = row[c];
  }
}

}  // namespace

void TreeFactor::solveInPlace(TangentColumns& X) const noexcept {
  // blocks of 8 columns, the rest by 4 (padded) or alone
  const Eigen::Index m = X.cols();
  Eigen::Index c0 = 0;
  while (c0 < m) {
    const auto left = static_cast<int>(m - c0);
    if (left > 4) {
      const int w = left < 8 ? left : 8;
      solveBlock<8>(n_, depth_.data(), offset_.data(), dof_.data(), values_.data(), dinv_.data(), X,
                    c0, w);
      c0 += w;
    } else if (left > 1) {
      solveBlock<4>(n_, depth_.data(), offset_.data(), dof_.data(), values_.data(), dinv_.data(), X,
                    c0, left);
      c0 += left;
    } else {
      solveInPlace(X.col(c0).data());
      ++c0;
    }
  }
}

void TreeFactor::unitLower(TangentMatrix& L) const noexcept {
  L.setIdentity(n_, n_);
  for (int k = 0; k < n_; ++k) {
    const auto uk = static_cast<std::size_t>(k);
    for (int p = 0; p < depth_[uk]; ++p) {
      const auto s = static_cast<std::size_t>(offset_[uk] + p);
      L(k, dof_[s]) = values_[s];
    }
  }
}

void TreeFactor::pivots(TangentVector& d) const noexcept {
  d.resize(n_);
  for (int i = 0; i < n_; ++i) d[i] = d_[static_cast<std::size_t>(i)];
}

}  // namespace hc::sim
