#include "hc/coupling/target_gate.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include <time.h>

#include "hc/coupling/network_targets.hpp"

namespace hc::coupling {

const char* targetVerdictName(TargetVerdict v) noexcept {
  switch (v) {
    case TargetVerdict::kAccepted:
      return "accepted";
    case TargetVerdict::kRefusedNonFinite:
      return "refused_nonfinite";
    case TargetVerdict::kRefusedQuaternion:
      return "refused_quaternion";
    case TargetVerdict::kRefusedWorkspace:
      return "refused_workspace";
    case TargetVerdict::kRefusedJump:
      return "refused_jump";
    case TargetVerdict::kRefusedRate:
      return "refused_rate";
    case TargetVerdict::kRefusedStale:
      return "refused_stale";
    case TargetVerdict::kRefusedFuture:
      return "refused_future";
    case TargetVerdict::kRefusedUnknownPoint:
      return "refused_unknown_point";
    case TargetVerdict::kCount:
      break;
  }
  return "unknown";
}

std::uint64_t TargetCounters::refused() const noexcept {
  std::uint64_t sum = 0;
  for (std::size_t v = 1; v < kTargetVerdictCount; ++v) sum += by_verdict[v];
  return sum;
}

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

Unexpected<Error> bad(const std::string& field, const std::string& rule, double got) {
  return fail(StatusCode::kInvalidArgument,
              "targets." + field + ": must be " + rule + " (got " + fmt(got) + ")");
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }
bool nonNegative(double v) { return std::isfinite(v) && v >= 0.0; }

// Seconds to nanoseconds for a validated, bounded value.
std::int64_t toNs(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

constexpr double kMaxSeconds = 1e6;  // bound on every duration [s] (int64 ns stays far away)

// a − b, or nullopt-like false when it overflows (stamps come from the network).
bool diff(std::int64_t a, std::int64_t b, std::int64_t& out) noexcept {
  return !__builtin_sub_overflow(a, b, &out);
}

}  // namespace

Expected<TargetGate> TargetGate::create(const TargetGateConfig& c) {
  if (c.points.empty() || c.points.size() > kMaxControlPoints)
    return bad("points", "1 to " + std::to_string(kMaxControlPoints) + " points",
               static_cast<double>(c.points.size()));
  if (!positive(c.max_age_s) || c.max_age_s > kMaxSeconds)
    return bad("max_age_s", "finite, > 0 and <= 1e6 [s]", c.max_age_s);
  if (!nonNegative(c.max_future_skew_s) || c.max_future_skew_s > kMaxSeconds)
    return bad("max_future_skew_s", "finite, >= 0 and <= 1e6 [s]", c.max_future_skew_s);
  if (!(std::isfinite(c.quaternion_tolerance) && c.quaternion_tolerance > 0.0 &&
        c.quaternion_tolerance < 1.0))
    return bad("quaternion_tolerance", "in (0, 1)", c.quaternion_tolerance);
  if (!positive(c.liveness_timeout_s) || c.liveness_timeout_s > kMaxSeconds)
    return bad("liveness_timeout_s", "finite, > 0 and <= 1e6 [s]", c.liveness_timeout_s);

  TargetGate g;
  g.n_ = c.points.size();
  g.max_age_ns_ = toNs(c.max_age_s);
  g.max_skew_ns_ = toNs(c.max_future_skew_s);
  g.timeout_ns_ = toNs(c.liveness_timeout_s);
  g.q_tol_ = c.quaternion_tolerance;
  for (std::size_t i = 0; i < g.n_; ++i) {
    const TargetPointLimits& p = c.points[i];
    const std::string f = "points[" + std::to_string(i) + "].";
    if (p.name.empty())
      return fail(StatusCode::kInvalidArgument, "targets." + f + "name: must not be empty");
    if (p.name.size() >= kNameLen)
      return fail(StatusCode::kInvalidArgument, "targets." + f + "name: '" + p.name +
                                                    "' is longer than " +
                                                    std::to_string(kNameLen - 1) + " bytes");
    for (std::size_t j = 0; j < i; ++j)
      if (c.points[j].name == p.name)
        return fail(StatusCode::kInvalidArgument, "targets." + f + "name: '" + p.name +
                                                      "' is also points[" + std::to_string(j) +
                                                      "]'s name");
    for (int a = 0; a < 3; ++a) {
      const char* axis = a == 0 ? "x" : a == 1 ? "y" : "z";
      if (!std::isfinite(p.workspace_min_m[a]))
        return bad(f + "workspace_min_m." + axis, "finite [m]", p.workspace_min_m[a]);
      if (!std::isfinite(p.workspace_max_m[a]))
        return bad(f + "workspace_max_m." + axis, "finite [m]", p.workspace_max_m[a]);
      if (p.workspace_max_m[a] < p.workspace_min_m[a])
        return bad(f + "workspace_max_m." + axis,
                   ">= workspace_min_m." + std::string(axis) + " = " + fmt(p.workspace_min_m[a]),
                   p.workspace_max_m[a]);
    }
    if (!positive(p.max_speed_m_s))
      return bad(f + "max_speed_m_s", "finite and > 0 [m/s]", p.max_speed_m_s);
    if (!positive(p.max_rate_rad_s))
      return bad(f + "max_rate_rad_s", "finite and > 0 [rad/s]", p.max_rate_rad_s);
    if (!nonNegative(p.jump_tolerance_m))
      return bad(f + "jump_tolerance_m", "finite and >= 0 [m]", p.jump_tolerance_m);
    if (!nonNegative(p.jump_tolerance_rad))
      return bad(f + "jump_tolerance_rad", "finite and >= 0 [rad]", p.jump_tolerance_rad);
    if (!(positive(p.rate_hz) && p.rate_hz <= 1e9))
      return bad(f + "rate_hz", "finite, > 0 and <= 1e9 [1/s]", p.rate_hz);
    if (!(std::isfinite(p.rate_burst) && p.rate_burst >= 1.0 && p.rate_burst <= 1e6))
      return bad(f + "rate_burst", "finite, >= 1 and <= 1e6 [samples]", p.rate_burst);
    if (p.fallback != TargetFallback::kHold && p.fallback != TargetFallback::kRelease)
      return bad(f + "fallback", "hold or release", static_cast<double>(p.fallback));

    std::memcpy(g.names_[i].data(), p.name.data(), p.name.size());
    g.names_[i][p.name.size()] = '\0';
    Limits& l = g.limits_[i];
    l.lo = p.workspace_min_m;
    l.hi = p.workspace_max_m;
    l.speed_m_s = p.max_speed_m_s;
    l.rate_rad_s = p.max_rate_rad_s;
    l.tol_m = p.jump_tolerance_m;
    l.tol_rad = p.jump_tolerance_rad;
    l.token_period_ns = std::max<std::int64_t>(1, std::llround(1e9 / p.rate_hz));
    l.bucket_ns = static_cast<std::int64_t>(std::llround(p.rate_burst * 1e9 / p.rate_hz));
    l.bucket_ns = std::max(l.bucket_ns, l.token_period_ns);
    l.fallback = p.fallback;
  }
  return g;
}

std::uint16_t TargetGate::indexOf(std::string_view name) const noexcept {
  if (name.size() >= kNameLen) return kUnknownPoint;
  for (std::size_t i = 0; i < n_; ++i) {
    const char* s = names_[i].data();
    if (std::strlen(s) == name.size() && std::memcmp(s, name.data(), name.size()) == 0)
      return static_cast<std::uint16_t>(i);
  }
  return kUnknownPoint;
}

std::int64_t TargetGate::credit(const PointState& st, const Limits& l,
                                std::int64_t now_ns) noexcept {
  if (!st.credit_started) return l.bucket_ns;  // a fresh bucket is full
  std::int64_t since_ns = 0;
  if (!diff(now_ns, st.refill_ns, since_ns) || since_ns < 0) since_ns = 0;  // clock went back
  return std::min(l.bucket_ns, st.credit_ns + std::min(since_ns, l.bucket_ns));
}

TargetVerdict TargetGate::classify(const TargetSample& s, std::int64_t now_ns,
                                   sim::Quat& q) noexcept {
  const std::size_t i = s.point;
  const Limits& l = limits_[i];
  const PointState& st = state_[i];

  for (double v : s.position_m)
    if (!std::isfinite(v)) return TargetVerdict::kRefusedNonFinite;
  for (double v : s.orientation_xyzw)
    if (!std::isfinite(v)) return TargetVerdict::kRefusedNonFinite;

  // ROS order x, y, z, w; Eigen's constructor takes w first
  q = sim::Quat(s.orientation_xyzw[3], s.orientation_xyzw[0], s.orientation_xyzw[1],
                s.orientation_xyzw[2]);
  const double norm = q.norm();  // may overflow to Inf for huge entries: refused below
  if (!(std::abs(norm - 1.0) <= q_tol_)) return TargetVerdict::kRefusedQuaternion;
  q.coeffs() /= norm;

  std::int64_t age_ns = 0;
  if (!diff(now_ns, s.stamp_ns, age_ns)) {
    return now_ns > s.stamp_ns ? TargetVerdict::kRefusedStale : TargetVerdict::kRefusedFuture;
  }
  if (age_ns > max_age_ns_) return TargetVerdict::kRefusedStale;
  if (-age_ns > max_skew_ns_) return TargetVerdict::kRefusedFuture;
  const bool has_last = st.liveness != TargetLiveness::kNever;
  if (has_last && s.stamp_ns <= st.stamp_ns) return TargetVerdict::kRefusedStale;

  const sim::Vec3 p(s.position_m[0], s.position_m[1], s.position_m[2]);
  if ((p.array() < l.lo.array()).any() || (p.array() > l.hi.array()).any())
    return TargetVerdict::kRefusedWorkspace;

  if (has_last) {
    // s.stamp_ns > st.stamp_ns, both within max_age / skew of gate times: no overflow
    const double dt_s = static_cast<double>(s.stamp_ns - st.stamp_ns) * 1e-9;
    const double dist_m = (p - st.target.pose.p).norm();
    // the rotation angle of q_last⁻¹ q, by atan2 (acos loses digits near 0)
    const sim::Quat d = st.q.conjugate() * q;
    const double angle_rad = 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
    if (dist_m > l.speed_m_s * dt_s + l.tol_m || angle_rad > l.rate_rad_s * dt_s + l.tol_rad)
      return TargetVerdict::kRefusedJump;
  }

  if (credit(st, l, now_ns) < l.token_period_ns) return TargetVerdict::kRefusedRate;
  return TargetVerdict::kAccepted;
}

void TargetGate::count(std::size_t point, TargetVerdict v) noexcept {
  const auto k = static_cast<std::size_t>(v);
  ++total_.by_verdict[k];
  if (point < n_) ++counters_[point].by_verdict[k];
}

TargetCheck TargetGate::check(const TargetSample& s, std::int64_t now_ns) noexcept {
  TargetCheck out;
  if (s.point >= n_) {
    count(kUnknownPoint, TargetVerdict::kRefusedUnknownPoint);
    return out;  // kRefusedUnknownPoint, point kUnknownPoint
  }
  out.point = s.point;
  sim::Quat q;
  out.verdict = classify(s, now_ns, q);
  count(s.point, out.verdict);
  if (!out.accepted()) return out;

  // accepted: the only place a point's state changes
  PointState& st = state_[s.point];
  const Limits& l = limits_[s.point];
  st.credit_ns = credit(st, l, now_ns);
  st.credit_started = true;
  st.credit_ns -= l.token_period_ns;
  st.refill_ns = now_ns;

  st.target.pose.p = sim::Vec3(s.position_m[0], s.position_m[1], s.position_m[2]);
  st.target.pose.R = q.toRotationMatrix();
  st.target.twist.setZero();
  st.q = q;
  st.stamp_ns = s.stamp_ns;
  st.accept_ns = now_ns;
  if (st.liveness == TargetLiveness::kSilent) st.came_back = true;
  st.liveness = TargetLiveness::kLive;
  out.target = st.target;
  return out;
}

TargetPoll TargetGate::poll(std::int64_t now_ns) noexcept {
  TargetPoll r;
  for (std::size_t i = 0; i < n_; ++i) {
    PointState& st = state_[i];
    const std::uint32_t bit = 1u << i;
    if (st.came_back) {
      st.came_back = false;
      r.came_back |= bit;
      ++counters_[i].recoveries;
      ++total_.recoveries;
    }
    if (st.liveness != TargetLiveness::kLive) continue;
    std::int64_t since_ns = 0;
    if (diff(now_ns, st.accept_ns, since_ns) && since_ns <= timeout_ns_) continue;
    st.liveness = TargetLiveness::kSilent;
    r.went_silent |= bit;
    if (limits_[i].fallback == TargetFallback::kRelease) r.release |= bit;
    ++counters_[i].timeouts;
    ++total_.timeouts;
  }
  return r;
}

void TargetGate::snapshot(TargetGateSnapshot& out) const noexcept {
  out.points = n_;
  out.total = total_;
  for (std::size_t i = 0; i < kMaxControlPoints; ++i) {
    const bool used = i < n_;
    out.per_point[i] = used ? counters_[i] : TargetCounters{};
    out.liveness[i] = used ? state_[i].liveness : TargetLiveness::kNever;
    out.last_accept_ns[i] = used ? state_[i].accept_ns : 0;
    out.last_stamp_ns[i] = used ? state_[i].stamp_ns : 0;
  }
}

std::int64_t realtimeNowNs() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace hc::coupling
