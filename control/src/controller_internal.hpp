#pragma once
// The phases of a controller step, shared by the files that implement them and
// by controller_step.cpp, which drives them. Private to control/. All RT-safe:
// noexcept, no allocation.

#include <cstdint>

#include "hc/control/controller.hpp"

namespace hc::control::detail {

// velocity.cpp

/// Eq. 10 at q with the held torques tau_c and tau_int, without latching a
/// fault: q̇ into cd.qdot, the point Jacobians, errors, energies, wrenches and
/// velocities; runs the pending first-target checks. A failure zeroes the
/// outputs and is returned.
Status evaluateVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                        const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                        std::int64_t now_ns) noexcept;

/// The point velocities and spring wrenches, and the port velocities, for the
/// final q̇ of the step (the Jacobians are those of evaluateVelocity).
void updatePointOutputs(const ControllerModel& cm, ControllerData& cd) noexcept;

/// What a step that fails outputs: q̇ = 0, zero point wrenches and velocities,
/// zero port velocities.
void zeroOutputs(const sim::Model& model, const ControllerModel& cm, ControllerData& cd) noexcept;

// inputs.cpp

/// The first targets set since the last step, against the frames' poses at q
/// (FK done): one too far is dropped before it pulls.
void checkFirstTargets(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                       std::int64_t now_ns) noexcept;

// internal_task.cpp

/// Γ_int at q (FK, the point Jacobians and H factored by evaluateVelocity),
/// scaled by the safeguard: held in cd.tau_int, its velocity added to cd.qdot.
void solveInternal(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                   const sim::ConfigVector& q) noexcept;

// constraint_solve.cpp, contact_rows.cpp

/// The constraint rows active at q (FK done): the joint limits, then the
/// contacts. Before the internal task, whose extended projection covers the
/// contact rows too.
void collectConstraintRows(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                           const sim::ConfigVector& q, std::int64_t now_ns) noexcept;

/// The contact rows at the kinematics in cd.kin, appended to cd.rows.
void addContactRows(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                    std::int64_t now_ns) noexcept;

/// λ of the rows collected (collectConstraintRows) for the velocity so far: held in cd.tau_c, its
/// velocity added to cd.qdot. Non-OK (latched) when no solve is accepted.
Status solveConstraints(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                        std::int64_t now_ns) noexcept;

// energy_booking.cpp

/// Books the ledger (and the tank) at the state the step starts from, with its
/// final q̇; before the configuration moves.
void bookEnergy(const sim::Model& model, const sim::DynamicsModel& dyn, const ControllerModel& cm,
                ControllerData& cd) noexcept;

}  // namespace hc::control::detail
