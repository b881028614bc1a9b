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
#include <cmath>
#include <cstdint>

#include <array>

#include "hc/rt/capacities.hpp"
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

/// Πᵀ = I − Jᵀ (J B_a⁻¹ Jᵀ + ε I)⁻¹ J B_a⁻¹: the B_a-weighted (dynamically
/// consistent) projector with the same kernel property, J B_a⁻¹ Πᵀ = 0, and
/// B_a⁻¹Πᵀ = B_a⁻¹ − B_a⁻¹Jᵀ(J B_a⁻¹Jᵀ)⁻¹J B_a⁻¹ symmetric PSD for every SPD B_a,
/// so dU/dt = −α ∂U B_a⁻¹Πᵀ ∂Uᵀ ≤ 0 (eq. 13). The paper's proof of eq. 14
/// (B_a⁻¹Πᵀ = √B_a⁻¹ Πᵀ √B_a⁻¹ for the orthogonal Πᵀ above) holds only when B_a
/// is a multiple of the identity; this one is what the controller uses
/// (InternalProjector::kWeighted). RT-safe.
void weightedNullSpaceProjector(const sim::Jacobian& J, const sim::TangentMatrix& Ba_inv,
                                double damping, sim::TangentMatrix& Pt) noexcept;

/// An energy tank: T = stored energy [J], capped at T_max. A non-passive action
/// (e.g. a projected internal torque Γ) is granted only the power the tank can
/// pay: withdraw() returns the scale s in [0, 1] to apply to Γ so that the tank
/// never drops below T_min. The tank is filled by deposit() (e.g. a share of the
/// energy the damping B_a dissipates). RT-safe.
struct EnergyTank {
  double energy_j = 1.0;    ///< T [J]
  double min_j = 0.01;      ///< ε: never spend below this [J]
  double max_j = 2.0;       ///< T̄: cap, so the tank cannot store without bound [J]
  double spent_j = 0.0;     ///< total paid out [J]
  double filled_j = 0.0;    ///< total deposited [J]
  double overflow_j = 0.0;  ///< offered to a full tank and not stored (lost to the cap) [J]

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
  /// The largest s in [0, 1] whose power P(s) = s·a + s²·b [W] (b >= 0) the tank
  /// can pay over dt without dropping below min_j: a = Γᵀq̇₀ (the power of the
  /// action at the velocity without it), b = ΓᵀH⁻¹Γ (its own velocity's share).
  double affordableScale(double a_w, double b_w, double dt_s) const noexcept {
    const double budget_w = std::max(0.0, energy_j - min_j) / dt_s;
    if (a_w + b_w <= budget_w) return 1.0;
    if (b_w > 1e-300) {
      const double disc = a_w * a_w + 4.0 * b_w * budget_w;
      const double s = (-a_w + std::sqrt(std::max(0.0, disc))) / (2.0 * b_w);
      return std::clamp(s, 0.0, 1.0);
    }
    return a_w > 0.0 ? std::clamp(budget_w / a_w, 0.0, 1.0) : 1.0;
  }
  /// Books what the action actually delivered, power_w over dt: > 0 is paid from
  /// the tank, < 0 (the action absorbed energy) refills it up to the cap.
  void book(double power_w, double dt_s) noexcept { charge(power_w * dt_s); }
  /// Pays e_j [J] from the tank (it may drop below min_j: the caller limits what it
  /// asks); e_j < 0 refills it up to the cap.
  void charge(double e_j) noexcept {
    if (e_j > 0.0) {
      energy_j -= e_j;
      spent_j += e_j;
    } else {
      deposit(-e_j);
    }
  }
  void deposit(double e_j) noexcept {
    if (e_j <= 0.0) return;
    const double room = std::max(0.0, max_j - energy_j);
    const double put = std::min(room, e_j);
    energy_j += put;
    filled_j += put;
    overflow_j += e_j - put;
  }
};

/// The energy through every port of the controller (ControllerData::ledger).
/// With S = Σ ½eᵀKe + gravity potential the storage, the balance is
///   S(t) − S(0) + dissipated = points + wrenches + internal + constraints,
/// and the controller seen from its external ports (targets and wrench ports)
/// is passive when `external` stays >= −S(0): −(S(0) + αU(0)) with an unprojected
/// internal potential U (Γ = −α∂Uᵀ, a gradient), −(S(0) + T(0)) with the tank
/// (its refill is a share of what B_a dissipated, so the bound stands). A
/// projected potential without the tank has no such bound: Γ = −α∂Uᵀ + αJ_Pᵀλ,
/// and the work of αJ_Pᵀλ has no potential (`internal` can exceed αU(0)). The
/// internal port's own books (InternalState): with the tank, internal ≤ T(0) +
/// refills; with the self-projective gate, internal ≤ T(0) − T − s·α·U
/// (gate_energy_j) + refilled_j, equal less tank.overflow_j while no refill meets
/// the cap, up to the last step's Γᵀq̇ dt, which the gate charges at the next step.
struct EnergyLedger {
  std::array<PortEnergy, kMaxControlPoints> points;    ///< fᵢᵀ v_dᵢ: through each target [J]
  std::array<PortEnergy, kMaxControlPoints> wrenches;  ///< Wₖᵀ Vₖ at each wrench port [J]
  PortEnergy internal;             ///< Γ_intᵀ q̇: injected by the internal task [J]
  PortEnergy constraints;          ///< (J_cᵀλ)ᵀ q̇: by the unilateral constraints [J]
  PortEnergy gravity;              ///< −Gᵀ q̇: by the weight [J]
  PortEnergy external;             ///< points + wrenches: the passivity observer [J]
  double dissipated_j = 0.0;       ///< ∫ q̇ᵀB_a q̇ + Σ (v_d − v)ᵀB_c(v_d − v) dt [J]
  double initial_storage_j = 0.0;  ///< S at the first booked step [J]
  bool started = false;            ///< a step has been booked
  double storage_j = 0.0;          ///< S at the last booked step [J]
};

}  // namespace hc::control
