#include "controller_internal.hpp"

#include <algorithm>
#include <cmath>

// The internal (null-space) task: the gradient of the internal potential, its
// projection (eq. 14/15), and the safeguard (tank, the passive self-projective
// gate, or the old self-projective switch).

namespace hc::control::detail {

namespace {

// The passive eq. 15 gate (InternalSafeguard::kSelfProjectiveOnly): books the
// last step against the gated potential, moves the latch and s, pays or refunds
// the change of s·α·U. st.potential_j and st.projection_residual are at q; st.scale
// still holds the last step's s. Returns the new s.
double gateScale(const InternalConfig& in, double dt, InternalState& st) noexcept {
  const double s_prev = std::isfinite(st.scale) ? std::clamp(st.scale, 0.0, 1.0) : 0.0;
  const double au = in.alpha * st.potential_j;  // α·U at q [J]
  // 1. the last step: its action Γᵀq̇ dt against the gated potential's own change,
  // s α (U(q) − U(q⁻)); what it did beyond that (projection residual,
  // discretisation) is charged to the tank
  if (st.power_booked && std::isfinite(au)) {
    const double m = st.booked_power_w * dt + s_prev * (au - st.alpha_potential_j);
    if (std::isfinite(m)) {
      st.tank.charge(m);
      st.gate_mismatch_j += m;
    }
  }
  st.power_booked = false;
  st.booked_power_w = 0.0;
  st.alpha_potential_j = std::isfinite(au) ? au : 0.0;
  // 2. the latch: opens at the tolerance, closes beyond gate_hysteresis tolerances
  const double r = st.projection_residual;
  const bool open = st.gate_open
                        ? std::isfinite(r) && r <= in.gate_hysteresis * in.self_projective_tolerance
                        : std::isfinite(r) && r <= in.self_projective_tolerance;
  if (open != st.gate_open) ++st.gate_transitions;
  st.gate_open = open;
  // 3. s toward its target at the rate limit; a tank the mismatch overdrew shuts
  // it at once (a fall refunds α U s, and passivity comes before smoothness)
  const double step = in.gate_rate_per_s * dt;
  double s = !open ? std::max(0.0, s_prev - step) : std::min(1.0, s_prev + step);
  if (st.tank.energy_j < st.tank.min_j) s = 0.0;
  if (!std::isfinite(au)) {
    st.gate_energy_j = 0.0;
    return 0.0;
  }
  double cost = au * (s - s_prev);  // the change of s·α·U at fixed q [J]
  if (s > s_prev && cost > 0.0) {
    const double can = std::max(0.0, st.tank.energy_j - st.tank.min_j);
    if (cost > can) {  // s rises only as far as the tank pays
      s = s_prev + can / au;
      cost = can;
    }
  }
  st.tank.charge(cost);
  if (cost > 0.0) {
    st.gate_paid_j += cost;
  } else {
    st.gate_refunded_j -= cost;
  }
  st.gate_energy_j = s * au;
  return s;
}

}  // namespace

// Γ_int = −α Πᵀ ∂Uᵀ at q (FK and the point Jacobians are at q, H is factored),
// scaled by the safeguard; adds its velocity to cd.qdot and holds it in tau_int.
void solveInternal(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                   const sim::ConfigVector& q) noexcept {
  InternalState& st = cd.internal;
  const InternalConfig& in = cm.internal();
  // ∂U/∂q: rest posture (exact for revolute/prismatic and isotropic SO(3) blocks)
  sim::difference(model, cm.restPosture(), q, st.qdot);  // st.qdot as scratch: q ⊖ q_rest
  st.gradient = cm.restStiffness().cwiseProduct(st.qdot);
  st.potential_j = 0.5 * st.qdot.dot(st.gradient);
  if (in.gradient != nullptr) {
    st.projected.setZero(model.nv);
    in.gradient(model, q, st.projected, in.user);
    st.gradient += st.projected;
  }
  if (in.potential != nullptr) st.potential_j += in.potential(model, q, in.user);
  // the projection of eq. 14 onto Ker(J_P B_a⁻¹), J_P the stacked port Jacobians
  Eigen::Index rows = 0;
  if (in.projection != InternalProjection::kNone) {
    for (std::size_t i = 0; i < cm.pointCount(); ++i) {
      if (!cm.projectsOn(i) || !cd.has_target[i]) continue;
      cd.A.middleRows(rows, 6).noalias() = cd.J[i] * cd.Ba_inv;
      cd.Jp.middleRows(rows, 6) = cd.J[i];
      rows += 6;
    }
  }
  // the extended projection covers the contact ports too: a posture that pushes
  // the hand into the table is a force on the environment's port (the paper's
  // "second port"). The rows beyond A's capacity are left out (with more rows
  // than nv the null space is empty anyway).
  if (in.projection == InternalProjection::kAllPorts) {
    for (int k = 0; k < cd.rows.rows && rows < cd.A.rows(); ++k) {
      if (cd.rows.kind[static_cast<std::size_t>(k)] != RowKind::kContact) continue;
      cd.A.row(rows).noalias() = cd.rows.J.row(k) * cd.Ba_inv;
      cd.Jp.row(rows) = cd.rows.J.row(k);
      ++rows;
    }
  }
  if (rows > 0) {
    // weighted: Πᵀg = g − J_Pᵀ (A J_Pᵀ + εI)⁻¹ A g; Euclidean (the paper's eq. 14
    // as written): g − Aᵀ (A Aᵀ + εI)⁻¹ A g. Both leave A Πᵀ g = 0 (no velocity at
    // the ports: J_P B_a⁻¹ Γ = 0, and then H⁻¹Γ = B_a⁻¹Γ for eq. 10's H); only the
    // weighted one keeps B_a⁻¹Πᵀ symmetric PSD for a non-scalar B_a
    const auto A = cd.A.topRows(rows);
    const bool weighted = in.projector == InternalProjector::kWeighted;
    const auto B = weighted ? cd.Jp.topRows(rows) : cd.A.topRows(rows);
    cd.AAt.resize(rows, rows);
    cd.AAt.noalias() = A * B.transpose();
    cd.AAt.diagonal().array() += in.projection_damping;
    cd.AAt_ldlt.compute(cd.AAt);
    cd.y.resize(rows);
    cd.y.noalias() = A * st.gradient;
    cd.y = cd.AAt_ldlt.solve(cd.y);
    st.projected = st.gradient;
    st.projected.noalias() -= B.transpose() * cd.y;
  } else {
    st.projected = st.gradient;
  }
  const double gnorm = st.gradient.norm();
  st.projection_residual = gnorm > 1e-300 ? (st.projected - st.gradient).norm() / gnorm : 0.0;
  st.self_projective = st.projection_residual <= in.self_projective_tolerance;
  st.torque = -in.alpha * st.projected;
  cd.dyn.solveFactored(st.torque, st.qdot);
  // the safeguard
  double s = 1.0;
  if (in.safeguard == InternalSafeguard::kTank) {
    s = st.tank.affordableScale(st.torque.dot(cd.qdot), st.torque.dot(st.qdot), cm.dt());
  } else if (in.safeguard == InternalSafeguard::kSelfProjectiveSwitch && !st.self_projective) {
    s = 0.0;
  } else if (in.safeguard == InternalSafeguard::kSelfProjectiveOnly) {
    s = gateScale(in, cm.dt(), st);
  }
  if (!std::isfinite(s) || !st.torque.allFinite()) {
    s = 0.0;
    st.gate_energy_j = 0.0;  // a non-finite potential: the gate forgets it, refunds nothing
  }
  if (s <= 0.0) ++st.dropped_steps;
  st.scale = s;
  st.torque *= s;
  st.qdot *= s;
  cd.tau_int = st.torque;
  cd.qdot += st.qdot;
}

}  // namespace hc::control::detail
