#include "controller_internal.hpp"

#include <array>

// One control cycle: the phases in order (velocity.cpp, internal_task.cpp,
// constraint_solve.cpp, energy_booking.cpp), then the move of q.

namespace hc::control {

namespace {

// q over dt into cd.q_next with the model's integrator. Lie–Euler reuses the
// q̇ of the step; the RKMK stages evaluate the field with tau_c and tau_int
// held, and the reports of the step stay those at q.
Status integrateStep(const sim::Model& model, const sim::DynamicsModel& dyn,
                     const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                     std::int64_t now_ns) noexcept {
  sim::ConfigVector& next = cd.q_next;
  Status stage = Status::ok();
  if (cm.integrator() == sim::IntegratorKind::kLieEuler) {
    sim::integrate(model, q, cd.qdot, cm.dt(), next);
  } else {
    const std::array<Vec6, kMaxControlPoints> err = cd.error, wr = cd.wrench, vel = cd.velocity;
    const std::array<double, kMaxControlPoints> en = cd.energy_j;
    const std::array<Vec6, kMaxControlPoints> pv = cd.port_velocity;
    cd.qdot_saved = cd.qdot;
    auto field = [&](const sim::ConfigVector& x, sim::TangentVector& xdot) noexcept {
      const Status s = detail::evaluateVelocity(model, dyn, cm, cd, x, now_ns);
      if (!s.isOk() && stage.isOk()) stage = s;
      xdot = cd.qdot;
    };
    sim::integratorStep(model, cm.integrator(), cd.integ, field, q, cm.dt(), next);
    cd.error = err;
    cd.wrench = wr;
    cd.velocity = vel;
    cd.energy_j = en;
    cd.port_velocity = pv;
    cd.qdot = cd.qdot_saved;
  }
  if (!stage.isOk()) {
    cd.faults.raise(kFaultSolve, now_ns);
    detail::zeroOutputs(model, cm, cd);
    return stage;
  }
  if (!next.allFinite()) {
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    detail::zeroOutputs(model, cm, cd);
    return {StatusCode::kInvalidArgument, "the step gave a non-finite configuration: not taken"};
  }
  return Status::ok();
}

}  // namespace

Status controllerStep(const sim::Model& model, const sim::DynamicsModel& dyn,
                      const ControllerModel& cm, ControllerData& cd, sim::ConfigVector& q,
                      std::int64_t now_ns) noexcept {
  // a NaN in a quaternion would read as the identity rotation: refuse it here
  if (!q.allFinite()) {
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    detail::zeroOutputs(model, cm, cd);
    return {StatusCode::kInvalidArgument, "q is not finite: the step was not taken"};
  }
  // 1. eq. 10 at q without the held torques: q̇₀, the point Jacobians, H factored
  cd.tau_c.setZero(model.nv);
  cd.tau_int.setZero(model.nv);
  if (const Status s = detail::evaluateVelocity(model, dyn, cm, cd, q, now_ns); !s.isOk()) {
    cd.faults.raise(kFaultSolve, now_ns);  // q̇ = 0, no force: hold still, say why
    return s;
  }
  // 2. the constraint rows at q (limits, contacts), the internal task (projected
  // off the control points and the contact rows), then the LCP (which sees its velocity)
  detail::collectConstraintRows(model, cm, cd, q, now_ns);
  if (cm.internalEnabled()) detail::solveInternal(model, cm, cd, q);
  if (const Status s = detail::solveConstraints(model, cm, cd, now_ns); !s.isOk()) {
    detail::zeroOutputs(model, cm, cd);
    return s;
  }
  detail::updatePointOutputs(cm, cd);
  // booked before moving: the RKMK stages overwrite the kinematics and G it
  // reads. A step that fails below has been booked with a q̇ it did not apply.
  detail::bookEnergy(model, dyn, cm, cd);
  // 3. move
  if (const Status s = integrateStep(model, dyn, cm, cd, q, now_ns); !s.isOk()) return s;
  q = cd.q_next;
  ++cd.steps;
  return Status::ok();
}

}  // namespace hc::control
