#include "controller_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

// The constraint solve: the rows active at q (joint limits, contacts), their LCP (PGS, then
// Lemke as the fallback) with a warm start keyed by row, and the torque J_cᵀλ.

namespace hc::control::detail {

namespace {

// The warm start of this step's λ: each row takes the last step's λ of the row
// with the same key (the same limit of the same joint), a new row starts at 0.
// Keys are ascending on both sides (addJointLimitRows' order), so one merge
// pass; rows out of order only lose their warm start, never take another's.
void warmStart(ControllerData& cd, int m) noexcept {
  const int p = cd.lambda_rows;
  cd.lambda_prev = cd.lambda;
  cd.lambda.setZero(m);
  int j = 0;
  for (int k = 0; k < m; ++k) {
    const std::uint32_t key = cd.rows.key[static_cast<std::size_t>(k)];
    while (j < p && cd.lambda_key[static_cast<std::size_t>(j)] < key) ++j;
    if (j < p && cd.lambda_key[static_cast<std::size_t>(j)] == key)
      cd.lambda[k] = cd.lambda_prev[j];
  }
}

// With friction rows the solve is accepted at contacts.friction.accept_residual
// (every row: the normal rows of an edge's two points converge as slowly as
// their friction rows).
bool acceptsWithFriction(const ControllerModel& cm, const ControllerData& cd) noexcept {
  return cd.lcp_result.status != contact::LcpStatus::kInvalidInput &&
         cd.lcp_result.residual <= cm.frictionAcceptResidual();
}

void rememberRows(ControllerData& cd, int m) noexcept {
  for (int k = 0; k < m; ++k) {
    cd.lambda_key[static_cast<std::size_t>(k)] = cd.rows.key[static_cast<std::size_t>(k)];
  }
  cd.lambda_rows = m;
}

}  // namespace

// λ for this step: the LCP on the Delassus operator of the rows active at q, with
// the velocity computed so far (held torques included); adds H⁻¹J_cᵀλ to q̇.
// PGS first; if it stops at its cap above accept_residual, Lemke from scratch
// (counted, kFaultLcpNotConverged latched with PGS's residual in the data). If
// that is still not accepted the step fails: a λ that far from a solution lets
// a limit be crossed or pushes where no row asked, and the constraint torque
// reaches the operator through q̇ and the point wrenches, so no force is safer
// than a wrong one; the caller sees a non-OK step and holds, or goes to its
// safe state. A fallback that is accepted is as good as a converged PGS: OK.
void collectConstraintRows(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                           const sim::ConfigVector& q, std::int64_t now_ns) noexcept {
  cd.rows.clear(model.nv);
  if (cm.jointLimits()) addJointLimitRows(model, q, cm.limitMargin(), cd.rows);
  addContactRows(model, cm, cd, now_ns);
}

Status solveConstraints(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                        std::int64_t now_ns) noexcept {
  (void)model;
  const int m = cd.rows.rows;
  if (m == 0) {
    cd.lambda.resize(0);
    cd.lambda_rows = 0;
    cd.lcp_result = {contact::LcpStatus::kConverged, 0, 0.0};
    cd.lcp_pgs_result = cd.lcp_result;
    return Status::ok();
  }
  const auto Jc = cd.rows.J.topRows(m);
  cd.dyn.solveFactored(Jc.transpose(), cd.X);
  cd.W.noalias() = Jc * cd.X;
  cd.b.noalias() = Jc * cd.qdot;
  cd.b += cd.rows.gap.head(m) / cm.dt();
  warmStart(cd, m);
  const bool friction = cd.friction_rows > 0;
  cd.lcp_pgs_result =
      friction ? contact::solvePgsFriction(cm.lcp(), cd.lcp, cd.W, cd.b, cd.friction, cd.lambda)
               : contact::solvePgs(cm.lcp(), cd.lcp, cd.W, cd.b, cd.lambda);
  cd.lcp_result = cd.lcp_pgs_result;
  rememberRows(cd, m);
  if (cd.lcp_result.status == contact::LcpStatus::kIterationCap) ++cd.lcp_iteration_caps;
  if (cd.lcp_result.status == contact::LcpStatus::kInvalidInput) {
    cd.lambda.setZero(m);
    ++cd.lcp_failures;
    cd.faults.raise(kFaultLcpFailed, now_ns);
    return {StatusCode::kInvalidArgument, "constraint LCP input is not finite: step not taken"};
  }
  if (friction ? !acceptsWithFriction(cm, cd) : !cm.lcp().accepts(cd.lcp_result)) {
    ++cd.lcp_fallbacks;
    cd.lcp_fallback_residual = cd.lcp_result.residual;
    cd.lcp_worst_fallback_residual =
        std::max(cd.lcp_worst_fallback_residual, cd.lcp_result.residual);
    cd.faults.raise(kFaultLcpNotConverged, now_ns);
    cd.lambda_prev = cd.lambda;  // PGS's best: the next warm start if Lemke fails too
    // Lemke solves the unilateral rows only (the friction rows are last): this
    // step goes without friction
    const int mu = m - cd.friction_rows;
    if (friction) {
      ++cd.friction_dropped;
      cd.W.conservativeResize(mu, mu);
      cd.b.conservativeResize(mu);
    }
    cd.lcp_result = contact::solveLemke(cm.lcp(), cd.lcp, cd.W, cd.b, cd.lambda);
    if (friction) {
      cd.lambda.conservativeResize(m);
      cd.lambda.tail(m - mu).setZero();
    }
    if (!cm.lcp().accepts(cd.lcp_result)) {
      cd.lambda = cd.lambda_prev;
      ++cd.lcp_failures;
      cd.faults.raise(kFaultLcpFailed, now_ns);
      return {StatusCode::kOutOfRange,
              "constraint LCP not solved within accept_residual (PGS, then Lemke): step not taken"};
    }
  }
  cd.tau_c.noalias() = Jc.transpose() * cd.lambda;
  cd.qdot.noalias() += cd.X * cd.lambda;
  return Status::ok();
}

}  // namespace hc::control::detail
