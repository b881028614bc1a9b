#include "hc/control/infeasibility.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace hc::control {

const char* infeasibleReasonName(InfeasibleReason r) noexcept {
  switch (r) {
    case InfeasibleReason::kNone:
      return "none";
    case InfeasibleReason::kStalled:
      return "stalled";
    case InfeasibleReason::kEnergyNotDecreasing:
      return "energy_not_decreasing";
    case InfeasibleReason::kLimitsSaturated:
      return "limits_saturated";
  }
  return "unknown";
}

Expected<void> validateInfeasibilityConfig(const InfeasibilityConfig& c) {
  for (double v : {c.position_tolerance_m, c.rotation_tolerance_rad, c.stall_speed_m_s,
                   c.stall_rate_rad_s, c.persist_s, c.energy_progress}) {
    if (!std::isfinite(v) || v <= 0.0) {
      return fail(StatusCode::kInvalidArgument,
                  "infeasibility monitor: every threshold must be finite and > 0");
    }
  }
  if (!std::isfinite(c.lag_time_factor) || (c.lag_time_factor != 0.0 && c.lag_time_factor < 1.0)) {
    return fail(StatusCode::kInvalidArgument,
                "infeasibility monitor: lag_time_factor must be 0 (no lag allowance) or >= 1 (the "
                "spring's own B_c/K is the least lag a point can have)");
  }
  return {};
}

namespace {
// A joint-limit row pushing (λ > 0) on a joint of point i's chain.
bool limitActiveOnChain(const ControllerModel& cm, const ControllerData& cd,
                        std::size_t i) noexcept {
  const int m = std::min<int>(cd.rows.rows, static_cast<int>(cd.lambda.size()));
  for (int r = 0; r < m; ++r) {
    if (!(cd.lambda[r] > 0.0)) continue;
    for (const int c : cm.chain(i)) {
      if (cd.rows.J(r, c) != 0.0) return true;
    }
  }
  return false;
}

// The lag allowance's time constants of point i [s]: lag_time_factor times the
// largest B_c,kk / K_kk over the linear (first) and the angular (second) axes.
std::pair<double, double> lagTimes(const InfeasibilityConfig& cfg, const ControllerModel& cm,
                                   std::size_t i) noexcept {
  double lin = 0.0, ang = 0.0;
  for (int k = 0; k < 6; ++k) {
    const double t = cm.damping(i)(k, k) / cm.stiffness(i)(k, k);
    (k < 3 ? lin : ang) = std::max(k < 3 ? lin : ang, t);
  }
  return {cfg.lag_time_factor * lin, cfg.lag_time_factor * ang};
}

// a ← a e^(−dt/τ) + s τ (1 − e^(−dt/τ)): ȧ = s − a/τ over dt with s held (exact,
// stable for any dt).
double followLag(double a, double speed, double tau, double dt) noexcept {
  if (!(tau > 0.0) || !(dt > 0.0)) return a;
  const double decay = std::exp(-dt / tau);
  return a * decay + speed * tau * (1.0 - decay);
}

}  // namespace

void updateInfeasibility(const InfeasibilityConfig& cfg, const ControllerModel& cm,
                         const ControllerData& cd, InfeasibilityData& inf, std::int64_t now_ns,
                         EventRing* events) noexcept {
  const auto persist_ns = static_cast<std::int64_t>(cfg.persist_s * 1e9);
  const double dt =
      inf.last_ns == 0 ? cm.dt() : std::max(0.0, static_cast<double>(now_ns - inf.last_ns) * 1e-9);
  inf.last_ns = now_ns;
  const std::size_t n = cm.pointCount();
  // 1. per point: the allowance, the energy book, the condition and the flag
  std::array<bool, kMaxControlPoints> was_infeasible = inf.infeasible;
  std::array<bool, kMaxControlPoints> was_displaced = inf.displaced;
  std::array<std::int16_t, kMaxControlPoints> was_by = inf.displaced_by;
  std::array<bool, kMaxControlPoints> flag{};
  for (std::size_t i = 0; i < n; ++i) {
    const bool has = cd.has_target[i];
    const Target& tg = cd.target[i];
    const auto [tau_p, tau_r] = lagTimes(cfg, cm, i);
    // the target's recent motion (a jump counts), and how fast the point closes in
    double speed = 0.0, rate = 0.0, closing = 0.0, turning = 0.0;
    if (has && inf.had_target[i] && dt > 0.0) {
      speed = (tg.pose.p - inf.last_target_p[i]).norm() / dt;
      rate = sim::logSo3(tg.pose.R * inf.last_target_R[i].transpose()).norm() / dt;
      closing = cd.velocity[i].head<3>().dot(cd.error[i].head<3>().normalized());  // 0 if e = 0
      turning = cd.velocity[i].tail<3>().dot(cd.error[i].tail<3>().normalized());
    }
    if (has) {
      inf.lag_m[i] = followLag(inf.lag_m[i], speed, tau_p, dt);
      inf.lag_rad[i] = followLag(inf.lag_rad[i], rate, tau_r, dt);
      inf.last_target_p[i] = tg.pose.p;
      inf.last_target_R[i] = tg.pose.R;
    } else {
      inf.lag_m[i] = 0.0;
      inf.lag_rad[i] = 0.0;
    }
    inf.had_target[i] = has;
    const double ep = cd.error[i].head<3>().norm();
    const double er = cd.error[i].tail<3>().norm();
    // the energy book: since the last update, the point's own motion put
    // −(K e)ᵀ v dt into its spring (the power of the last update over dt), the
    // target's motion the rest of the change
    const double energy = has ? cd.energy_j[i] : 0.0;
    const bool within =
        !has || (ep <= cfg.position_tolerance_m && er <= cfg.rotation_tolerance_rad);
    if (within) {
      inf.target_work_j[i] = 0.0;
      inf.drag_work_j[i] = 0.0;
    } else {
      const double drag = inf.last_drag_power_w[i] * dt;
      inf.drag_work_j[i] += drag;
      inf.target_work_j[i] += (energy - inf.last_energy_j[i]) - drag;
    }
    inf.last_energy_j[i] = energy;
    inf.last_drag_power_w[i] = has ? -(cm.stiffness(i) * cd.error[i]).dot(cd.velocity[i]) : 0.0;

    // lag excuses an error only while the point follows: it closes in at half the
    // speed the first-order follower would (a/τ) or more. A point that trails a
    // moving target closes in at about its speed; one held at the edge of its reach
    // does not close in, however fast its target moves.
    const double lag_p = tau_p > 0.0 && closing >= 0.5 * inf.lag_m[i] / tau_p ? inf.lag_m[i] : 0.0;
    const double lag_r =
        tau_r > 0.0 && turning >= 0.5 * inf.lag_rad[i] / tau_r ? inf.lag_rad[i] : 0.0;
    const bool off =
        has && (ep > cfg.position_tolerance_m + lag_p || er > cfg.rotation_tolerance_rad + lag_r);
    if (!off) {
      inf.condition_ns[i] = 0;
      continue;
    }
    if (inf.flagged(i)) {  // latched until the error is back within tolerance + allowance
      flag[i] = true;
      continue;
    }
    const bool stopped = cd.velocity[i].head<3>().norm() < cfg.stall_speed_m_s &&
                         cd.velocity[i].tail<3>().norm() < cfg.stall_rate_rad_s;
    if (inf.condition_ns[i] == 0) {
      inf.condition_ns[i] = now_ns;
      inf.energy_at_start[i] = cd.energy_j[i];
      continue;
    }
    if (now_ns - inf.condition_ns[i] < persist_ns) continue;
    // the error has persisted for persist_s: is the point still getting anywhere?
    const double e0 = inf.energy_at_start[i];
    const bool no_progress = cd.energy_j[i] > (1.0 - cfg.energy_progress) * e0;
    if (stopped || no_progress) {
      flag[i] = true;
      inf.reason[i] = limitActiveOnChain(cm, cd, i) ? InfeasibleReason::kLimitsSaturated
                      : stopped                     ? InfeasibleReason::kStalled
                                                    : InfeasibleReason::kEnergyNotDecreasing;
      inf.since_ns[i] = inf.condition_ns[i];
      ++inf.raised[i];
    } else {
      // still making progress: look again over the next window
      inf.condition_ns[i] = now_ns;
      inf.energy_at_start[i] = cd.energy_j[i];
    }
  }
  // 2. the cause: dragged more than pulled → displaced, else infeasible
  // (decided when the flag is raised and kept while it stays: once the target
  // heads back, its motion takes energy out and the book no longer tells)
  for (std::size_t i = 0; i < n; ++i) {
    const bool dragged = was_infeasible[i]  ? false
                         : was_displaced[i] ? true
                                            : inf.drag_work_j[i] > inf.target_work_j[i];
    inf.infeasible[i] = flag[i] && !dragged;
    inf.displaced[i] = flag[i] && dragged;
    if (!flag[i]) inf.reason[i] = InfeasibleReason::kNone;
  }
  // 3. by whom: eq. 10 is linear in the springs' pulls u_j = K_j e_j + B_c,j v_d,j,
  // q̇ = H⁻¹ Σ_j J_jᵀ u_j (+ gravity, limits, ports, internal): j's share of the
  // power that drags i off its target is −(K_i e_i)ᵀ J_i H⁻¹ J_jᵀ u_j (H of the
  // step's last solve). The infeasible point with the largest share displaces it.
  for (std::size_t i = 0; i < n; ++i) inf.displaced_by[i] = kNoPoint;
  std::array<double, kMaxControlPoints> best{};
  bool any_displaced = false;
  for (std::size_t i = 0; i < n; ++i) any_displaced = any_displaced || inf.displaced[i];
  for (std::size_t j = 0; any_displaced && j < n; ++j) {
    if (!inf.infeasible[j]) continue;
    const Vec6 u = cm.stiffness(j) * cd.error[j] + cm.damping(j) * cd.target[j].twist;
    inf.work.noalias() = cd.J[j].transpose() * u;
    cd.dyn.solveFactoredInPlace(inf.work);
    for (std::size_t i = 0; i < n; ++i) {
      if (!inf.displaced[i]) continue;
      const Vec6 v = cd.J[i] * inf.work;  // the velocity j's pull gives i
      const double share = -(cm.stiffness(i) * cd.error[i]).dot(v);
      if (share > best[i]) {
        best[i] = share;
        inf.displaced_by[i] = static_cast<std::int16_t>(j);
      }
    }
  }
  // 4. events: a new flag, a displaced point's new puller, a cleared flag
  if (events == nullptr) return;
  for (std::size_t i = 0; i < n; ++i) {
    const auto src = static_cast<std::uint16_t>(i);
    if (inf.infeasible[i] && !was_infeasible[i]) {
      events->push(now_ns, EventCode::kInfeasibleTarget, src,
                   static_cast<std::int64_t>(inf.reason[i]));
    } else if (inf.displaced[i] && (!was_displaced[i] || was_by[i] != inf.displaced_by[i])) {
      events->push(now_ns, EventCode::kPointDisplaced, src, inf.displaced_by[i]);
    } else if (!inf.flagged(i) && (was_infeasible[i] || was_displaced[i])) {
      events->push(now_ns, EventCode::kTargetFeasibleAgain, src, 0);
    }
  }
}

}  // namespace hc::control
