#pragma once
/// Infeasibility monitor (paper section I: "knowing if the movement is feasible
/// or not"): per control point, flags a target the manikin cannot reach, tells
/// that from lag, and names the cause. A warning, never a stop. Configuration is
/// setup only; updateInfeasibility() is RT-safe.
///
/// Lag is not infeasibility. A point follows its target through its spring with
/// the first-order dynamics of eq. 10: along one axis, (B_body + B_c) v =
/// K e + B_c v_d, so ė = (B_body v_d − K e)/(B_body + B_c): a target moving at
/// speed v leaves an error of at most v·τ, τ = (B_body + B_c)/K (B_body the
/// joint damping B_a seen at the point, (J B_a⁻¹ Jᵀ)⁻¹). The monitor keeps that
/// bound per point, the lag allowance a: ȧ = |ṗ_d| − a/τ (and the same for the
/// rotation), with |ṗ_d| from the target's last two poses (a jump counts as
/// motion) and τ = lag_time_factor × max over the axes of B_c,kk/K_kk (B_body is
/// unbounded where the chain is stretched, exactly where a target goes out of
/// reach, so it cannot be computed: the factor stands for it; on the humanoid's
/// hand, in the lag test, B_body came out about 1.5 B_c, hence the default 3). The allowance
/// excuses an error only while the point follows: it closes in on its target (velocity along the
/// error) at half the speed of that follower (a/τ) or more; a point held at the edge of its reach
/// does not close in, however fast its target moves. A point is off when its error exceeds
/// tolerance + the allowance it is granted; off for persist_s while it has stopped or its spring
/// energy no longer falls, it is flagged; the flag clears when the point is no longer off.
///
/// The cause. A flagged point's spring energy E = ½ eᵀ K e changes by what its
/// target's motion puts in and by what the point's own motion does,
/// −(K e)ᵀ v dt: its own spring only ever pulls the point towards its target, so
/// a positive share means the body dragged it away. Summed since the error left
/// the tolerance, the first is target_work_j, the second drag_work_j. A flagged
/// point whose energy came more from being dragged (drag_work_j > target_work_j)
/// is *displaced* (its own target is where it can be), the others *infeasible*
/// (their target went where the body cannot follow). The cause is decided when
/// the flag is raised and kept until it clears (a target heading back takes
/// energy out, and the book then no longer tells). Who displaces it: eq. 10 is
/// linear in the springs' pulls u_j = K_j e_j + B_c,j v_d,j, q̇ = H⁻¹ Σ_j J_jᵀ u_j
/// (+ the rest), so j's share of the power dragging i off its target is
/// −(K_i e_i)ᵀ J_i H⁻¹ J_jᵀ u_j; the infeasible point with the largest positive
/// share is displaced_by[i] (kNoPoint if none: a port, a limit, the internal
/// task). It uses the factor of H the step's last solve left (cd.dyn; with RKMK the last stage's),
/// one back-substitution per infeasible point. The reason (stalled, energy not decreasing, a joint
/// limit on the chain) says why the flag was raised.

#include <array>
#include <cstdint>

#include "hc/control/controller.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"

namespace hc::control {

struct InfeasibilityConfig {
  double position_tolerance_m = 0.02;   ///< |p_d − p| above this counts as an error [m]
  double rotation_tolerance_rad = 0.1;  ///< |log(R_d Rᵀ)| above this counts as an error [rad]
  double stall_speed_m_s = 0.005;       ///< the point is "stopped" below this speed [m/s]
  double stall_rate_rad_s = 0.02;       ///< ... and below this angular speed [rad/s]
  double persist_s = 0.3;               ///< the condition must hold this long [s]
  /// relative decrease of the spring energy over persist_s below which it "no longer decreases"
  double energy_progress = 0.01;
  /// the lag allowance's time constant in units of the spring's own B_c/K (the
  /// largest over the axes), >= 1: the share of the body's damping B_a it covers
  /// (1: none). 2 covers a body as damped at the point as the spring (B_body = B_c).
  /// 0: no allowance (every error above tolerance counts: the rule before lag was
  /// told apart, kept as a baseline).
  double lag_time_factor = 3.0;
};

enum class InfeasibleReason : std::uint8_t {
  kNone,
  kStalled,              ///< error persists while the point has stopped
  kEnergyNotDecreasing,  ///< error persists and the spring energy no longer falls
  kLimitsSaturated,      ///< ... and a joint limit on the point's chain is pushing back
};
const char* infeasibleReasonName(InfeasibleReason r) noexcept;

/// displaced_by[i] when the pull is not a control point's (a port, a limit, the internal task)
inline constexpr std::int16_t kNoPoint = -1;

/// The monitor's state per control point. At most one of infeasible[i] and
/// displaced[i] is set (flagged(i)); the cause is kept while flagged, the
/// displacing point (displaced_by) may change (an event per change).
struct InfeasibilityData {
  /// flagged, and its own target is out of reach
  std::array<bool, kMaxControlPoints> infeasible{};
  /// flagged, held off its target by point displaced_by[i]'s pull
  std::array<bool, kMaxControlPoints> displaced{};
  std::array<std::int16_t, kMaxControlPoints> displaced_by{};  ///< a point index or kNoPoint
  std::array<InfeasibleReason, kMaxControlPoints> reason{};
  std::array<std::int64_t, kMaxControlPoints> since_ns{};  ///< when the condition began, flagged
  std::array<std::int64_t, kMaxControlPoints>
      condition_ns{};                                       ///< when the condition began (0: not)
  std::array<double, kMaxControlPoints> energy_at_start{};  ///< spring energy then [J]
  std::array<std::uint64_t, kMaxControlPoints> raised{};    ///< how often flagged
  // lag allowance (see the top)
  std::array<double, kMaxControlPoints> lag_m{};        ///< position allowance a [m]
  std::array<double, kMaxControlPoints> lag_rad{};      ///< rotation allowance [rad]
  std::array<Vec3, kMaxControlPoints> last_target_p{};  ///< the target at the last update [m]
  std::array<sim::Mat3, kMaxControlPoints> last_target_R{};
  std::array<bool, kMaxControlPoints> had_target{};
  // energy book (see the top), since the error left the tolerance
  std::array<double, kMaxControlPoints> target_work_j{};      ///< put in by the target's motion [J]
  std::array<double, kMaxControlPoints> drag_work_j{};        ///< put in by the point's motion [J]
  std::array<double, kMaxControlPoints> last_energy_j{};      ///< E at the last update [J]
  std::array<double, kMaxControlPoints> last_drag_power_w{};  ///< −(K e)ᵀ v then [W]
  std::int64_t last_ns = 0;                                   ///< the last update (0: none yet)
  sim::TangentVector work;  ///< H⁻¹ J_jᵀ u_j workspace (fixed capacity: no allocation)

  bool flagged(std::size_t i) const noexcept { return infeasible[i] || displaced[i]; }
};

/// Validates the thresholds. Setup only.
Expected<void> validateInfeasibilityConfig(const InfeasibilityConfig& c);

/// Updates the flags from the controller's last computeVelocity/controllerStep
/// (call it once per step, after it). Pushes kInfeasibleTarget (source = point,
/// value = reason) when a point is flagged infeasible, kPointDisplaced (source =
/// point, value = displaced_by) when flagged displaced (either again when the
/// cause or the pulling point changes), and kTargetFeasibleAgain when the flag
/// clears. Bounded by the points and their chains; RT-safe.
void updateInfeasibility(const InfeasibilityConfig& cfg, const ControllerModel& cm,
                         const ControllerData& cd, InfeasibilityData& inf, std::int64_t now_ns,
                         EventRing* events = nullptr) noexcept;

}  // namespace hc::control
