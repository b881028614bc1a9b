#include "controller_internal.hpp"

// The energy ledger: once per step, the work through every port, the storage,
// what the dampers dissipated, and the tank's share.

namespace hc::control {

namespace detail {

// The ledger at the state the step starts from, with its final q̇.
void bookEnergy(const sim::Model& model, const sim::DynamicsModel& dyn, const ControllerModel& cm,
                ControllerData& cd) noexcept {
  EnergyLedger& L = cd.ledger;
  const double dt = cm.dt();
  double storage = dyn.gravity() ? sim::gravityPotential(model, cd.kin) : 0.0;
  double external = 0.0;
  double dissipated = cd.qdot.dot(dyn.dampingMatrix() * cd.qdot);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) {
      L.points[i].add(0.0, dt);
      cd.booked_has_target[i] = false;
      continue;
    }
    storage += cd.energy_j[i];
    // the work the target's motion did on the spring since the last step
    double p = 0.0;
    if (cd.booked_has_target[i]) {
      const Target& a = cd.booked_target[i];
      const Target& b = cd.target[i];
      Vec6 delta;
      delta.head<3>() = b.pose.p - a.pose.p;
      delta.tail<3>() = sim::logSo3(b.pose.R * a.pose.R.transpose());
      const Vec6 f_mid = cd.wrench[i] - 0.5 * (cm.stiffness(i) * delta);
      p = f_mid.dot(delta) / dt;
    }
    cd.booked_target[i] = cd.target[i];
    cd.booked_has_target[i] = true;
    L.points[i].add(p, dt);
    external += p;
    const Vec6 slip = cd.target[i].twist - cd.velocity[i];
    dissipated += slip.dot(cm.damping(i) * slip);
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    const double p = cd.port_wrench[k].dot(cd.port_velocity[k]);
    L.wrenches[k].add(p, dt);
    external += p;
  }
  L.external.add(external, dt);
  const double p_int = cd.tau_int.dot(cd.qdot);
  L.internal.add(p_int, dt);
  L.constraints.add(cd.tau_c.dot(cd.qdot), dt);
  L.gravity.add(dyn.gravity() ? -cd.dyn.G.dot(cd.qdot) : 0.0, dt);
  L.dissipated_j += dissipated * dt;
  if (!L.started) {
    L.initial_storage_j = storage;
    L.started = true;
  }
  L.storage_j = storage;
  const InternalSafeguard guard = cm.internal().safeguard;
  if (cm.internalEnabled() &&
      (guard == InternalSafeguard::kTank || guard == InternalSafeguard::kSelfProjectiveOnly)) {
    InternalState& st = cd.internal;
    if (guard == InternalSafeguard::kTank) {
      st.tank.book(p_int, dt);
    } else {  // the gate charges it at the next step, against the potential's change
      st.booked_power_w = p_int;
      st.power_booked = true;
    }
    const double before = st.tank.filled_j;
    st.tank.deposit(cm.internal().tank.fill_fraction * cd.qdot.dot(dyn.dampingMatrix() * cd.qdot) *
                    dt);
    st.refilled_j += st.tank.filled_j - before;
  }
}

}  // namespace detail

double totalSpringEnergy(const ControllerModel& cm, const ControllerData& cd) noexcept {
  double e = 0.0;
  for (std::size_t i = 0; i < cm.pointCount(); ++i) e += cd.energy_j[i];
  return e;
}

}  // namespace hc::control
