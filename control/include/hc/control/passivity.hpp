#pragma once
/// Passivity tools (paper section II): energy ledgers per port, the passivity
/// observer of Hannaford & Ryu (2002), the null-space projection of eq. 14, and
/// an energy tank (Ferraguti et al. 2015) that lets a non-passive action spend
/// only energy the system has stored. All RT-safe except where noted.
///
/// Sign convention: the power *into* the manikin/controller through a port is
/// WᵀV (W the wrench applied at the port, V its velocity). A block is passive if
/// ∫₀ᵗ WᵀV dt ≥ −β² for all inputs (eq. 5): the energy it can give back is bounded.

#include <algorithm>
#include <cstdint>

#include "hc/sim/model.hpp"

namespace hc::control {

/// The running integral of the power through one port and its minimum (the
/// passivity observer E(n) = Σ WᵀV ΔT and min_n E(n)). RT-safe.
struct PortEnergy {
  double energy_j = 0.0;      ///< ∫ WᵀV dt [J]
  double min_energy_j = 0.0;  ///< the smallest value energy_j took [J]
  double last_power_w = 0.0;  ///< WᵀV of the last sample [W]
  std::uint64_t samples = 0;

  void add(double power_w, double dt_s) noexcept {
    last_power_w = power_w;
    energy_j += power_w * dt_s;
    min_energy_j = std::min(min_energy_j, energy_j);
    ++samples;
  }
  /// Passive so far within β² [J]: the port never gave back more than beta_sq_j.
  bool passiveWithin(double beta_sq_j) const noexcept { return min_energy_j >= -beta_sq_j; }
};

/// Πᵀ = I − A⁺A for A = J B_a⁻¹ (eq. 14): the orthogonal projector onto
/// Ker(J B_a⁻¹). A⁺A is formed as Aᵀ (A Aᵀ + ε I)⁻¹ A with a small damping ε
/// (exact for full row rank as ε → 0, and bounded near singularities). J has at
/// most 6 rows here (one port). RT-safe.
void nullSpaceProjector(const sim::Jacobian& J, const sim::TangentMatrix& Ba_inv, double damping,
                        sim::TangentMatrix& Pt) noexcept;

/// An energy tank: T = stored energy [J], capped at T_max. A non-passive action
/// (e.g. a projected internal torque Γ) is granted only the power the tank can
/// pay: withdraw() returns the scale s in [0, 1] to apply to Γ so that the tank
/// never drops below T_min. The tank is filled by deposit() (e.g. a share of the
/// energy the damping B_a dissipates). RT-safe.
struct EnergyTank {
  double energy_j = 1.0;  ///< T [J]
  double min_j = 0.01;    ///< ε: never spend below this [J]
  double max_j = 2.0;     ///< T̄: cap, so the tank cannot store without bound [J]
  double spent_j = 0.0;   ///< total paid out [J]
  double filled_j = 0.0;  ///< total deposited [J]

  /// The action would deliver `power_w` (> 0: energy leaves the tank) for dt.
  /// Returns the scale to apply to it and books the energy.
  double withdraw(double power_w, double dt_s) noexcept {
    if (power_w <= 0.0) {  // the action absorbs energy: it fills the tank
      deposit(-power_w * dt_s);
      return 1.0;
    }
    const double want = power_w * dt_s;
    const double can = std::max(0.0, energy_j - min_j);
    const double s = want <= can ? 1.0 : can / want;
    energy_j -= s * want;
    spent_j += s * want;
    return s;
  }
  void deposit(double e_j) noexcept {
    if (e_j <= 0.0) return;
    const double room = std::max(0.0, max_j - energy_j);
    const double put = std::min(room, e_j);
    energy_j += put;
    filled_j += put;
  }
};

}  // namespace hc::control
