#include "controller_internal.hpp"

// Eq. 10: its assembly at q, the solve for q̇, and the outputs that follow from
// q̇ (point velocities and wrenches, port velocities) or replace them when a
// step fails.

namespace hc::control {

namespace detail {

// What a step that fails outputs: no motion and no force.
void zeroOutputs(const sim::Model& model, const ControllerModel& cm, ControllerData& cd) noexcept {
  cd.qdot.setZero(model.nv);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    cd.wrench[i].setZero();
    cd.velocity[i].setZero();
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) cd.port_velocity[k].setZero();
}

// Eq. 10 at q without latching: a failure zeroes the outputs and is returned.
Status evaluateVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                        const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                        std::int64_t now_ns) noexcept {
  cd.H = dyn.dampingMatrix();
  if (dyn.gravity()) {
    sim::computeGeneralizedGravity(model, cd.kin, q, cd.dyn.G);  // runs FK too
    cd.rhs = -cd.dyn.G;
  } else {
    sim::forwardKinematics(model, cd.kin, q);
    cd.rhs.setZero(model.nv);
  }
  checkFirstTargets(model, cm, cd, now_ns);
  cd.rhs += cd.tau_c;
  cd.rhs += cd.tau_int;
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    sim::computeFrameJacobian(model, cd.kin, cm.wrenchFrame(k), cd.Jw[k]);
    cd.rhs.noalias() += cd.Jw[k].transpose() * cd.port_wrench[k];
  }
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) {
      cd.error[i].setZero();
      cd.energy_j[i] = 0.0;
      continue;
    }
    const Se3 x = sim::framePlacement(model, cd.kin, cm.frame(i));
    sim::computeFrameJacobian(model, cd.kin, cm.frame(i), cd.J[i]);
    const Target& t = cd.target[i];
    cd.error[i] = poseError(x, t.pose);
    cd.energy_j[i] = springEnergy(cm.stiffness(i), cd.error[i]);
    const Vec6 u = cm.stiffness(i) * cd.error[i] + cm.damping(i) * t.twist;
    // Jᵀ B_c J and Jᵀ u on the chain's columns only (J is zero elsewhere)
    const auto& ch = cm.chain(i);
    const auto m = static_cast<Eigen::Index>(ch.size());
    cd.Jg[i].resize(6, m);
    for (Eigen::Index a = 0; a < m; ++a)
      cd.Jg[i].col(a) = cd.J[i].col(ch[static_cast<std::size_t>(a)]);
    // inner dimension 6: coefficient-wise products beat Eigen's blocked GEMM here
    cd.BJ[i].resize(6, m);
    cd.BJ[i].noalias() = cm.damping(i).lazyProduct(cd.Jg[i]);
    cd.M.resize(m, m);
    cd.M.noalias() = cd.Jg[i].transpose().lazyProduct(cd.BJ[i]);
    cd.r.resize(m);
    cd.r.noalias() = cd.Jg[i].transpose() * u;
    for (Eigen::Index b = 0; b < m; ++b) {
      const int cb = ch[static_cast<std::size_t>(b)];
      for (Eigen::Index a = 0; a < m; ++a) cd.H(ch[static_cast<std::size_t>(a)], cb) += cd.M(a, b);
      cd.rhs[cb] += cd.r[b];
    }
  }
  // B_a (block diagonal by joint) and the chain blocks keep H on the tree pattern
  const Status s = sim::solveSpd(cd.dyn, cd.H, cd.rhs, cd.qdot, sim::SpdPattern::kOnTree);
  if (!s.isOk()) {
    zeroOutputs(model, cm, cd);
    return s;
  }
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) {
      cd.velocity[i].setZero();
      cd.wrench[i].setZero();
      continue;
    }
    cd.velocity[i].noalias() = cd.J[i] * cd.qdot;
    cd.wrench[i] =
        cm.stiffness(i) * cd.error[i] + cm.damping(i) * (cd.target[i].twist - cd.velocity[i]);
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    cd.port_velocity[k].noalias() = cd.Jw[k] * cd.qdot;
  }
  return Status::ok();
}

// The point velocities and spring wrenches for the final q̇ of the step.
void updatePointOutputs(const ControllerModel& cm, ControllerData& cd) noexcept {
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) continue;
    cd.velocity[i].noalias() = cd.J[i] * cd.qdot;
    cd.wrench[i] =
        cm.stiffness(i) * cd.error[i] + cm.damping(i) * (cd.target[i].twist - cd.velocity[i]);
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    cd.port_velocity[k].noalias() = cd.Jw[k] * cd.qdot;
  }
}

}  // namespace detail

Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                       std::int64_t now_ns) noexcept {
  if (!q.allFinite()) {  // as in controllerStep: FK would read a NaN quaternion as identity
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    detail::zeroOutputs(model, cm, cd);
    return {StatusCode::kInvalidArgument, "q is not finite"};
  }
  const Status s = detail::evaluateVelocity(model, dyn, cm, cd, q, now_ns);
  if (!s.isOk()) cd.faults.raise(kFaultSolve, now_ns);
  return s;
}

Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd,
                       const sim::ConfigVector& q) noexcept {
  return computeVelocity(model, dyn, cm, cd, q, 0);
}

}  // namespace hc::control
