#include "hc/control/constraints.hpp"

#include <algorithm>
#include <cmath>

namespace hc::control {

namespace {
void pushRow(ConstraintRows& r, int nv, int col, const double* coeffs, int n, double gap,
             std::size_t joint, RowKind kind) noexcept {
  if (r.rows >= static_cast<int>(kMaxConstraintRows)) {
    ++r.dropped;
    return;
  }
  if (r.J.cols() != nv) r.clear(nv);
  const int k = r.rows++;
  r.J.row(k).setZero();
  for (int i = 0; i < n; ++i) r.J(k, col + i) = coeffs[i];
  r.gap[k] = gap;
  r.source[static_cast<std::size_t>(k)] = static_cast<std::uint16_t>(joint);
  r.kind[static_cast<std::size_t>(k)] = kind;
  r.key[static_cast<std::size_t>(k)] = constraintRowKey(kind, joint);
}
}  // namespace

int maxJointLimitRows(const sim::Model& model, double margin) noexcept {
  std::size_t n = 0;
  for (std::size_t j = 1; j < model.nbodies; ++j) {
    const sim::JointLimits& lim = model.limits[j];
    switch (model.joint_type[j]) {
      case sim::JointType::kRevolute:
      case sim::JointType::kPrismatic:
        // both rows at once only where both limits are within the margin of one q
        if (lim.has_position) n += lim.upper - lim.lower < 2.0 * margin ? 2 : 1;
        break;
      case sim::JointType::kSpherical:
        if (lim.max_angle_rad > 0.0) ++n;
        break;
      default:
        break;
    }
  }
  return static_cast<int>(std::min(n, kMaxConstraintRows));
}

void addJointLimitRows(const sim::Model& model, const sim::ConfigVector& q, double margin,
                       ConstraintRows& rows) noexcept {
  for (std::size_t j = 1; j < model.nbodies; ++j) {
    const sim::JointLimits& lim = model.limits[j];
    const int iq = model.idx_q[j];
    const int iv = model.idx_v[j];
    switch (model.joint_type[j]) {
      case sim::JointType::kRevolute:
      case sim::JointType::kPrismatic: {
        if (!lim.has_position) break;
        const double lo_gap = q[iq] - lim.lower;  // d/dt = +q̇
        const double hi_gap = lim.upper - q[iq];  // d/dt = −q̇
        const double plus = 1.0, minus = -1.0;
        if (lo_gap < margin) pushRow(rows, model.nv, iv, &plus, 1, lo_gap, j, RowKind::kLowerLimit);
        if (hi_gap < margin)
          pushRow(rows, model.nv, iv, &minus, 1, hi_gap, j, RowKind::kUpperLimit);
        break;
      }
      case sim::JointType::kSpherical: {
        if (lim.max_angle_rad <= 0.0) break;
        // q = [x y z w]; θ = |log R|, n its axis; with body-frame ω, dθ/dt = nᵀω
        Eigen::Quaterniond r(q[iq + 3], q[iq], q[iq + 1], q[iq + 2]);
        r.normalize();
        if (r.w() < 0.0) r.coeffs() = -r.coeffs();
        const double s = r.vec().norm();
        const double theta = 2.0 * std::atan2(s, r.w());
        const double gap = lim.max_angle_rad - theta;
        if (gap < margin && s > 1e-12) {
          const sim::Vec3 n = r.vec() / s;
          const double row[3] = {-n.x(), -n.y(), -n.z()};
          pushRow(rows, model.nv, iv, row, 3, gap, j, RowKind::kConeLimit);
        }
        break;
      }
      default:
        break;
    }
  }
}

}  // namespace hc::control
