#pragma once
/// TargetGate: the validation between the network and the cycle. A target that
/// arrives from outside the process (a DDS PoseStamped per control point, decoded
/// by a non-RT bridge and handed over as a TargetSample) is hostile until this gate
/// has checked it; only an accepted sample, with its rotation normalised, may go
/// on to control::setTarget (which keeps its own checks: this gate is earlier and
/// counts every refusal per class and per point for telemetry).
///
/// TargetGate::create() is setup only (validates the config, fails naming the
/// field); check(), poll(), snapshot() and the accessors are RT-safe (noexcept,
/// no allocation, bounded by kMaxControlPoints). indexOf() is RT-safe too and
/// reads only the immutable config, so the bridge may call it from its own
/// thread; every other call belongs to the one thread that owns the gate (the
/// cycle).
///
/// The checks, in this order (the first that fails names the refusal):
///   unknown point   the sample's point index is not one of the config's points
///   non-finite      a NaN/Inf in the position or the quaternion
///   quaternion      |q| outside [1 − ε, 1 + ε] (inside: q / |q| is used)
///   stale           stamp older than now − max_age, or not newer than the last
///                   accepted stamp of the point (a duplicate or out of order)
///   future          stamp later than now + max_future_skew
///   workspace       the position outside the point's box (world frame)
///   jump            |Δp| > v_max·Δt + tol_m or the rotation angle between the
///                   poses > ω_max·Δt + tol_rad, Δt = stamp − last accepted stamp
///                   (the first sample of a point has no jump check)
///   rate            no token left in the point's bucket (at most rate_hz accepted
///                   samples per second in the long run, bursts up to rate_burst)
/// Only an accepted sample changes the point's state (last target, last stamp,
/// tokens, liveness); a refused one changes nothing but its counter.
///
/// The jump bound uses Δt uncapped: a point refused for a jump recovers once the
/// publisher's stamps have moved on far enough for the bound to cover the jump
/// (the gate never locks a point out for good); after a long silence a big step
/// is accepted here and left to setTarget's max_target_jump_m/_rad.
///
/// Stamps and now_ns are on the same clock (the publisher's header.stamp and the
/// gate's clock, e.g. CLOCK_REALTIME on hosts synchronised by PTP/NTP); the
/// future-skew tolerance absorbs their offset.
///
/// Liveness: poll(now_ns) reports a point whose last accepted sample is more
/// than liveness_timeout old as gone silent (once, counted in `timeouts`), with
/// its fallback: kHold (keep its last target; the default) or kRelease (the
/// caller clears its target). A silent point's next accepted sample brings it
/// back, reported by the next poll().
///
/// Name → index: the sample carries the point's index, resolved once by the
/// bridge with indexOf() from the same names (one topic per point, so the topic
/// names the point); the cycle never compares strings. A name the gate does not
/// know resolves to kUnknownPoint, which check() refuses and counts.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "hc/control/control_point.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/lie.hpp"

namespace hc::coupling {

/// What a point does when its publisher goes silent.
enum class TargetFallback : std::uint8_t {
  kHold = 0,     ///< keep its last accepted target (the spring holds there)
  kRelease = 1,  ///< drop its target (the caller calls control::clearTarget)
};

/// Limits of one control point's targets.
struct TargetPointLimits {
  std::string name;  ///< the control point's name (unique, 1 to 64 bytes)
  /// workspace box in the world frame: min <= p <= max per axis [m]
  sim::Vec3 workspace_min_m = sim::Vec3::Constant(-1.0);
  sim::Vec3 workspace_max_m = sim::Vec3::Constant(1.0);
  double max_speed_m_s = 1.0;        ///< jump bound: linear speed between samples [m/s], > 0
  double max_rate_rad_s = 3.0;       ///< jump bound: angular rate between samples [rad/s], > 0
  double jump_tolerance_m = 0.005;   ///< added to the linear bound [m], >= 0
  double jump_tolerance_rad = 0.02;  ///< added to the angular bound [rad], >= 0
  double rate_hz = 1000.0;           ///< accepted samples per second, long run [1/s], > 0
  double rate_burst = 4.0;           ///< accepted back to back after a pause [samples], >= 1
  TargetFallback fallback = TargetFallback::kHold;
};

struct TargetGateConfig {
  std::vector<TargetPointLimits> points;  ///< 1 .. kMaxControlPoints, index = position
  double max_age_s = 0.05;                ///< a stamp older than now − max_age is stale [s], > 0
  double max_future_skew_s = 0.005;       ///< a stamp later than now + skew is refused [s], >= 0
  double quaternion_tolerance = 0.01;  ///< ε: |q| in [1 − ε, 1 + ε] is normalised, in (0, 1)
  double liveness_timeout_s = 0.2;     ///< no accepted sample for this long: silent [s], > 0
};

/// Index a sample carries for a name the gate does not know.
inline constexpr std::uint16_t kUnknownPoint = 0xFFFF;

/// One target as the bridge hands it to the cycle (fixed-size, trivially
/// copyable: an SpscRing element). The layout follows geometry_msgs/PoseStamped.
struct TargetSample {
  std::uint16_t point = kUnknownPoint;  ///< index from TargetGate::indexOf
  std::int64_t stamp_ns = 0;            ///< header.stamp [ns], on the gate's clock
  std::array<double, 3> position_m{};   ///< pose.position x, y, z, world frame [m]
  std::array<double, 4> orientation_xyzw{0.0, 0.0, 0.0, 1.0};  ///< pose.orientation x, y, z, w
};

/// The outcome classes; also the counter index (kCount of them).
enum class TargetVerdict : std::uint8_t {
  kAccepted = 0,
  kRefusedNonFinite,
  kRefusedQuaternion,
  kRefusedWorkspace,
  kRefusedJump,
  kRefusedRate,
  kRefusedStale,
  kRefusedFuture,
  kRefusedUnknownPoint,
  kCount,
};
inline constexpr std::size_t kTargetVerdictCount = static_cast<std::size_t>(TargetVerdict::kCount);

/// Stable lowercase name, e.g. "refused_jump" (telemetry field names). RT-safe.
const char* targetVerdictName(TargetVerdict v) noexcept;

/// check()'s answer. RT-safe value type.
struct TargetCheck {
  TargetVerdict verdict = TargetVerdict::kRefusedUnknownPoint;
  std::uint16_t point = kUnknownPoint;  ///< the sample's point (kUnknownPoint if unknown)
  control::Target target;               ///< accepted: the pose, R from q / |q|; twist zero
  bool accepted() const noexcept { return verdict == TargetVerdict::kAccepted; }
};

/// Counters of one point (or of all points): one per verdict, plus liveness.
struct TargetCounters {
  std::array<std::uint64_t, kTargetVerdictCount> by_verdict{};
  std::uint64_t timeouts = 0;    ///< times the point went silent
  std::uint64_t recoveries = 0;  ///< times a silent point came back
  std::uint64_t of(TargetVerdict v) const noexcept {
    return by_verdict[static_cast<std::size_t>(v)];
  }
  std::uint64_t accepted() const noexcept { return of(TargetVerdict::kAccepted); }
  std::uint64_t refused() const noexcept;  ///< every refusal class summed
};

enum class TargetLiveness : std::uint8_t {
  kNever = 0,   ///< no sample accepted yet (no target from the network)
  kLive = 1,    ///< accepted within liveness_timeout
  kSilent = 2,  ///< went silent (its fallback applies)
};

/// poll()'s answer: bit i set for point i. RT-safe value type.
struct TargetPoll {
  std::uint32_t went_silent = 0;  ///< silent since this poll
  std::uint32_t release = 0;      ///< of went_silent, those to release (clearTarget)
  std::uint32_t came_back = 0;    ///< live again since the previous poll
};
static_assert(kMaxControlPoints <= 32, "TargetPoll's masks hold 32 points");

/// Telemetry: a copy of the gate's state, fixed-size. RT-safe value type.
struct TargetGateSnapshot {
  std::size_t points = 0;
  TargetCounters total;  ///< summed over points; unknown-point refusals only here
  std::array<TargetCounters, kMaxControlPoints> per_point{};
  std::array<TargetLiveness, kMaxControlPoints> liveness{};
  std::array<std::int64_t, kMaxControlPoints> last_accept_ns{};  ///< gate clock [ns]
  std::array<std::int64_t, kMaxControlPoints> last_stamp_ns{};   ///< its stamp [ns]
};

class TargetGate {
 public:
  /// Validates the config; the error names the field, e.g.
  /// "targets.points[1].max_speed_m_s: must be finite and > 0 (got -1)". Setup only.
  static Expected<TargetGate> create(const TargetGateConfig& config);

  /// The index of a point's name, or kUnknownPoint. RT-safe (bounded compare of
  /// at most kMaxControlPoints names) and safe from any thread.
  std::uint16_t indexOf(std::string_view name) const noexcept;
  std::size_t points() const noexcept { return n_; }
  const char* name(std::size_t i) const noexcept { return names_[i].data(); }

  /// Checks one sample at the gate's time now_ns [ns]; counts its verdict. RT-safe.
  TargetCheck check(const TargetSample& sample, std::int64_t now_ns) noexcept;
  /// Liveness at now_ns [ns]: which points went silent, which came back. RT-safe.
  TargetPoll poll(std::int64_t now_ns) noexcept;

  /// The last accepted target of point i (valid once liveness(i) != kNever). RT-safe.
  const control::Target& lastTarget(std::size_t i) const noexcept { return state_[i].target; }
  TargetLiveness liveness(std::size_t i) const noexcept { return state_[i].liveness; }
  const TargetCounters& counters(std::size_t i) const noexcept { return counters_[i]; }
  const TargetCounters& total() const noexcept { return total_; }
  TargetFallback fallback(std::size_t i) const noexcept { return limits_[i].fallback; }
  /// Fills a telemetry snapshot. RT-safe.
  void snapshot(TargetGateSnapshot& out) const noexcept;

 private:
  /// bytes per name, NUL included: 64 characters, as the scenes' control point names
  static constexpr std::size_t kNameLen = 65;

  struct Limits {
    sim::Vec3 lo = sim::Vec3::Zero(), hi = sim::Vec3::Zero();  // [m]
    double speed_m_s = 0.0, rate_rad_s = 0.0, tol_m = 0.0, tol_rad = 0.0;
    std::int64_t token_period_ns = 0;  // gate time one accepted sample costs [ns]
    std::int64_t bucket_ns = 0;        // bucket capacity: burst × period [ns]
    TargetFallback fallback = TargetFallback::kHold;
  };
  struct PointState {
    control::Target target;
    sim::Quat q = sim::Quat::Identity();  // the last accepted rotation, unit
    std::int64_t stamp_ns = 0;            // its stamp [ns]
    std::int64_t accept_ns = 0;           // gate time of its acceptance [ns]
    std::int64_t credit_ns = 0;           // the token bucket, in gate time [ns]
    std::int64_t refill_ns = 0;           // gate time the bucket was last filled [ns]
    bool credit_started = false;
    bool came_back = false;  // accepted while silent; reported by the next poll
    TargetLiveness liveness = TargetLiveness::kNever;
  };

  TargetGate() = default;
  TargetVerdict classify(const TargetSample& s, std::int64_t now_ns, sim::Quat& q) noexcept;
  void count(std::size_t point, TargetVerdict v) noexcept;
  /// The point's bucket at now_ns, refilled and capped, without changing it [ns].
  static std::int64_t credit(const PointState& st, const Limits& l, std::int64_t now_ns) noexcept;

  std::size_t n_ = 0;
  std::array<std::array<char, kNameLen>, kMaxControlPoints> names_{};
  std::array<Limits, kMaxControlPoints> limits_{};
  std::array<PointState, kMaxControlPoints> state_{};
  std::array<TargetCounters, kMaxControlPoints> counters_{};
  TargetCounters total_;
  std::int64_t max_age_ns_ = 0, max_skew_ns_ = 0, timeout_ns_ = 0;
  double q_tol_ = 0.0;
};

}  // namespace hc::coupling
