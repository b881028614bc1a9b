#pragma once
/// `hc-scenario zwidth`: the Z-width (Colgate & Brown 1994) of the simulated
/// exoskeleton's joint — the largest virtual-wall stiffness K it renders stably
/// against the wall's damping B — at 1 and 4 kHz with one cycle of bus delay,
/// without and with the device port's passivity controller
/// (control/device_port.hpp), next to two references:
///   - Colgate's passivity bound b > KT/2 + |B| (Colgate & Schenkel 1997: a
///     sampled wall with backward-difference velocity and no delay), i.e.
///     K < 2(b − |B|)/T, b the joint's own viscous friction;
///   - the linear stability limit of the sampled loop, computed in the z-domain:
///     the joint (I θ̈ = τ − bθ̇) discretized exactly under the zero-order hold,
///     the wall τ = −Kθ − B(θₖ − θₖ₋₁)/T delayed by d periods, the largest K whose
///     closed-loop eigenvalues are inside the unit circle (bisection). At d = 0
///     it is about 2(b + B)/T (Gil et al. 2004), and it is what the simulation
///     must reproduce when friction and quantization are off (tests).
///
/// The simulated wall: the joint (the shipped sim-exo4's elbow: inertia,
/// viscous and Coulomb friction, the drive's torque limit, its encoder's
/// resolution at the joint) is integrated at 10 µs with the simulated drive's
/// physics (hal::stepJointPhysics) under a torque held over each period and
/// applied d periods after the sample it was computed from; the loop reads the
/// quantized position and a backward-difference velocity. The operator leans on
/// the wall with push_nm and the joint arrives at approach_rad_s (0.5 rad/s:
/// about 15 cm/s at the hand). A run is
/// stable when the oscillation about its mean over the last quarter is less
/// than half of that over the second quarter, or below 3 encoder counts (a wall
/// that settles; near the limit a slowly decaying wall counts as unstable, so
/// the figure errs low). K is scanned on a log grid; the reported K_max is the
/// largest grid value below which every run was stable.
///
/// Setup and batch work (not RT).

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hc/control/device_port.hpp"
#include "hc/hal/virtual_drive.hpp"
#include "hc/rt/expected.hpp"
#include "scenarios.hpp"

namespace hc::scenario {

struct ZwidthConfig {
  /// The joint: the shipped sim-exo4's elbow (apps/devices/sim-exo4.yaml):
  /// I = 0.05 kg·m², b = 0.5 N·m·s/rad, τ_c = 0.2 N·m, its drive's 8 N·m.
  hal::JointPhysics joint = [] {
    hal::JointPhysics p;
    p.inertia_kg_m2 = 0.05;
    p.viscous_nm_s_per_rad = 0.5;
    p.coulomb_nm = 0.2;
    p.torque_limit_nm = 8.0;
    p.step_s = 1e-5;
    return p;
  }();
  /// Encoder counts per joint radian (4096 counts behind a 100:1 gear); 0: unquantized.
  double counts_per_rad = 4096.0 * 100.0 / 6.283185307179586;
  std::vector<double> rates_hz{1000.0, 4000.0};
  std::uint32_t delay_cycles = 1;                              ///< the bus's delay [periods]
  std::vector<double> damping{0.0, 0.1, 0.25, 0.5, 1.0, 2.0};  ///< wall B [N·m·s/rad]
  double k_min = 10.0;                                         ///< the grid's first K [N·m/rad]
  double k_max = 1e5;                                          ///< its last [N·m/rad]
  int k_steps = 41;                                            ///< log-spaced values
  double duration_s = 2.0;                                     ///< per run [s]
  double push_nm = 1.0;         ///< the operator's lean on the wall [N·m]
  double approach_rad_s = 0.5;  ///< the joint's speed as it arrives [rad/s]
  /// The passivity controller's settings (its mode is set per case; its period
  /// and delay from the rate and delay_cycles; its torque limit the joint's).
  control::DevicePortConfig controller;
  control::DevicePassivityMode mode = control::DevicePassivityMode::kHannafordRyu;
};

/// One wall run.
struct WallRun {
  bool stable = false;
  double mid_amplitude_rad = 0.0;   ///< max |θ − mean| over the second quarter
  double late_amplitude_rad = 0.0;  ///< ... over the last quarter
  double min_energy_j = 0.0;        ///< the device port's observer minimum [J]
  double bound_j = 0.0;             ///< its bound [J]
  double dissipated_j = 0.0;        ///< what the passivity controller dissipated [J]
  std::uint64_t active = 0, saturated = 0, below_speed = 0;  ///< DevicePortState's counters
  /// what the observer's quantized positions may misread: half a count × Σ|Δτ| [J]
  double quantization_allowance_j = 0.0;
};

/// One wall at rate_hz, with the controller in `mode` (kOff: none). Batch work.
WallRun runWall(const ZwidthConfig& c, double rate_hz, std::uint32_t delay_cycles, double K,
                double B, control::DevicePassivityMode mode);

/// The linear z-domain stability limit (file comment) [N·m/rad]: the largest K
/// in (0, k_cap] with every closed-loop eigenvalue inside the unit circle
/// (k_cap if all are; 0 if none).
double linearStabilityLimit(double inertia_kg_m2, double viscous_nm_s_per_rad, double period_s,
                            std::uint32_t delay_cycles, double B, double k_cap);

struct ZwidthRow {
  double damping = 0.0;            ///< B [N·m·s/rad]
  double colgate_k = 0.0;          ///< 2(b − |B|)/T, 0 when B ≥ b [N·m/rad]
  double linear_k = 0.0;           ///< the z-domain limit at the bus's delay [N·m/rad]
  double linear_k_no_delay = 0.0;  ///< ... and without delay [N·m/rad]
  double k_off = 0.0;              ///< simulated K_max without the passivity controller
  double k_pc = 0.0;               ///< ... with it
  /// min over the stable runs with it of (observer min − bound) [J]
  double pc_min_margin_j = 0.0;
  /// min over those whose damper never met its limits of (margin + floor +
  /// quantization allowance): >= 0 is passive [J]
  double pc_worst_excess_j = 0.0;
  /// stable runs with it whose damper met its limits (saturated, below min_speed)
  std::uint64_t pc_limited_runs = 0;
  /// the first K of the grid that was unstable with it (0: none), its margin [J]
  /// and why the controller could not hold it: cycles below min_speed, saturated
  double pc_first_unstable_k = 0.0;
  double pc_unstable_margin_j = 0.0;
  std::uint64_t pc_unstable_below_speed = 0, pc_unstable_saturated = 0;
};

struct ZwidthRate {
  double rate_hz = 0.0;
  std::uint32_t delay_cycles = 0;
  std::vector<ZwidthRow> rows;
};

struct ZwidthResult {
  ZwidthConfig config;
  std::vector<ZwidthRate> rates;
  /// B, then per rate: colgate, linear, off, pc (K [N·m/rad])
  Series series;
  bool ok = false;  ///< the claim (why)
  std::string why;
};

/// The whole scan. Batch work.
Expected<ZwidthResult> runZwidth(const ZwidthConfig& c);

struct Command;
nlohmann::json toJson(const ZwidthResult& r);
/// `hc-scenario zwidth`: the scan with the shipped joint (--duration: per wall),
/// its table or JSON, --csv and --plot; exit 0 when the verdict holds.
int runZwidthCommand(const Command& cmd);

}  // namespace hc::scenario
