// TargetGate: every refusal class is refused and counted, next to the accepted
// neighbour case on the other side of its bound; the quaternion is normalised;
// the rate limit holds its long-run rate; a silent point falls back to hold or
// release and comes back; a refused sample never changes the last accepted
// target; no allocation over 10^5 checks; config errors name the field.

#include "hc/coupling/target_gate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <set>
#include <string>

#include "alloc_guard.hpp"

namespace hc::coupling {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kT0 = 1'000'000'000'000;  // a gate clock far from 0 [ns]

TargetGateConfig config() {
  TargetGateConfig c;
  TargetPointLimits hand;
  hand.name = "hand";
  hand.workspace_min_m = sim::Vec3(-0.5, -0.4, 0.0);
  hand.workspace_max_m = sim::Vec3(0.5, 0.4, 1.2);
  hand.max_speed_m_s = 1.0;
  hand.max_rate_rad_s = 2.0;
  hand.jump_tolerance_m = 0.005;
  hand.jump_tolerance_rad = 0.01;
  hand.rate_hz = 100.0;
  hand.rate_burst = 3.0;
  TargetPointLimits elbow = hand;
  elbow.name = "elbow";
  elbow.fallback = TargetFallback::kRelease;
  c.points = {hand, elbow};
  c.max_age_s = 0.05;
  c.max_future_skew_s = 0.005;
  c.quaternion_tolerance = 0.01;
  c.liveness_timeout_s = 0.2;
  return c;
}

TargetGate gate(const TargetGateConfig& c = config()) {
  auto g = TargetGate::create(c);
  EXPECT_TRUE(g.hasValue()) << (g ? "" : g.error().message);
  return std::move(g).value();
}

TargetSample sample(std::uint16_t point, std::int64_t stamp_ns, sim::Vec3 p,
                    sim::Quat q = sim::Quat::Identity()) {
  TargetSample s;
  s.point = point;
  s.stamp_ns = stamp_ns;
  s.position_m = {p.x(), p.y(), p.z()};
  s.orientation_xyzw = {q.x(), q.y(), q.z(), q.w()};
  return s;
}

const sim::Vec3 kP0(0.1, 0.0, 0.6);

TargetVerdict verdict(TargetGate& g, const TargetSample& s, std::int64_t now) {
  return g.check(s, now).verdict;
}

TEST(TargetGate, VerdictNamesAreTheTelemetryFields) {
  const char* expected[] = {"accepted",          "refused_nonfinite", "refused_quaternion",
                            "refused_workspace", "refused_jump",      "refused_rate",
                            "refused_stale",     "refused_future",    "refused_unknown_point"};
  ASSERT_EQ(std::size(expected), kTargetVerdictCount);
  for (std::size_t v = 0; v < kTargetVerdictCount; ++v)
    EXPECT_STREQ(targetVerdictName(static_cast<TargetVerdict>(v)), expected[v]);
}

TEST(TargetGate, UnknownPointRefusedKnownAccepted) {
  TargetGate g = gate();
  EXPECT_EQ(g.indexOf("hand"), 0);
  EXPECT_EQ(g.indexOf("elbow"), 1);
  EXPECT_EQ(g.indexOf("han"), kUnknownPoint);
  EXPECT_EQ(g.indexOf("hand2"), kUnknownPoint);
  EXPECT_EQ(g.indexOf(""), kUnknownPoint);

  for (std::uint16_t bad : {std::uint16_t{2}, std::uint16_t{15}, kUnknownPoint}) {
    const TargetCheck r = g.check(sample(bad, kT0, kP0), kT0);
    EXPECT_EQ(r.verdict, TargetVerdict::kRefusedUnknownPoint);
    EXPECT_EQ(r.point, kUnknownPoint);
  }
  EXPECT_EQ(g.total().of(TargetVerdict::kRefusedUnknownPoint), 3u);
  EXPECT_EQ(g.counters(0).refused() + g.counters(1).refused(), 0u);  // no point to blame
  // the same sample for a known point
  EXPECT_EQ(verdict(g, sample(g.indexOf("elbow"), kT0, kP0), kT0), TargetVerdict::kAccepted);
  EXPECT_EQ(g.counters(1).accepted(), 1u);
  EXPECT_EQ(g.counters(0).accepted(), 0u);
}

TEST(TargetGate, NonFiniteRefusedInEveryComponent) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  TargetGate g = gate();
  std::uint64_t refused = 0;
  for (int k = 0; k < 7; ++k) {
    for (double bad : {nan, inf, -inf}) {
      TargetSample s = sample(0, kT0, kP0);
      if (k < 3)
        s.position_m[k] = bad;
      else
        s.orientation_xyzw[k - 3] = bad;
      EXPECT_EQ(verdict(g, s, kT0), TargetVerdict::kRefusedNonFinite) << k;
      ++refused;
    }
  }
  EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedNonFinite), refused);
  EXPECT_EQ(g.total().of(TargetVerdict::kRefusedNonFinite), refused);
  EXPECT_EQ(g.liveness(0), TargetLiveness::kNever);
  EXPECT_EQ(verdict(g, sample(0, kT0, kP0), kT0), TargetVerdict::kAccepted);
}

TEST(TargetGate, QuaternionNormalisedWithinToleranceRefusedOutside) {
  // a known rotation: 0.3 rad about a unit axis; its matrix from Rodrigues (sim's
  // expSo3), a second construction from the one the gate uses (q → matrix)
  const sim::Vec3 axis = sim::Vec3(1.0, -2.0, 0.5).normalized();
  const sim::Quat q(Eigen::AngleAxisd(0.3, axis));
  const sim::Mat3 R_expected = sim::expSo3(0.3 * axis);
  const double eps = config().quaternion_tolerance;

  for (double scale : {1.0 + 0.99 * eps, 1.0 - 0.99 * eps}) {
    TargetGate g = gate();
    sim::Quat qs = q;
    qs.coeffs() *= scale;
    const TargetCheck r = g.check(sample(0, kT0, kP0, qs), kT0);
    ASSERT_EQ(r.verdict, TargetVerdict::kAccepted) << scale;
    EXPECT_LT((r.target.pose.R - R_expected).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((r.target.pose.R.transpose() * r.target.pose.R - sim::Mat3::Identity())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-12);
    EXPECT_NEAR(r.target.pose.R.determinant(), 1.0, 1e-12);
    // without the normalisation the matrix would be scaled by scale² (off by ~2 %)
    EXPECT_GT((qs.toRotationMatrix() - R_expected).cwiseAbs().maxCoeff(), 1e-3);
    EXPECT_EQ(r.target.pose.p, kP0);
  }
  for (double scale : {1.0 + 1.01 * eps, 1.0 - 1.01 * eps, 0.0, 1e200}) {
    TargetGate g = gate();
    sim::Quat qs = q;
    qs.coeffs() *= scale;
    EXPECT_EQ(verdict(g, sample(0, kT0, kP0, qs), kT0), TargetVerdict::kRefusedQuaternion) << scale;
    EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedQuaternion), 1u);
    EXPECT_EQ(g.liveness(0), TargetLiveness::kNever);
  }
}

TEST(TargetGate, WorkspaceBoundaryAcceptedJustOutsideRefused) {
  const TargetGateConfig c = config();
  const sim::Vec3 lo = c.points[0].workspace_min_m, hi = c.points[0].workspace_max_m;
  const sim::Vec3 centre = 0.5 * (lo + hi);
  for (int a = 0; a < 3; ++a) {
    for (bool upper : {false, true}) {
      sim::Vec3 on = centre;
      on[a] = upper ? hi[a] : lo[a];
      sim::Vec3 out = on;
      out[a] += upper ? 1e-9 : -1e-9;
      TargetGate g = gate();  // fresh: no jump reference
      EXPECT_EQ(verdict(g, sample(0, kT0, out), kT0), TargetVerdict::kRefusedWorkspace)
          << a << upper;
      EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedWorkspace), 1u);
      EXPECT_EQ(verdict(g, sample(0, kT0, on), kT0), TargetVerdict::kAccepted) << a << upper;
    }
  }
}

TEST(TargetGate, LinearJumpJustUnderAcceptedJustOverRefused) {
  const TargetPointLimits l = config().points[0];
  const std::int64_t dt = 10 * kMs;
  const double bound = l.max_speed_m_s * 0.010 + l.jump_tolerance_m;  // [m]
  const sim::Vec3 dir = sim::Vec3(1.0, 1.0, -1.0).normalized();
  TargetGate g = gate();
  ASSERT_EQ(verdict(g, sample(0, kT0, kP0), kT0), TargetVerdict::kAccepted);
  // over first: had it moved the reference, the one under would be measured from it
  EXPECT_EQ(verdict(g, sample(0, kT0 + dt, kP0 + 1.001 * bound * dir), kT0 + dt),
            TargetVerdict::kRefusedJump);
  EXPECT_EQ(verdict(g, sample(0, kT0 + dt, kP0 - 0.999 * bound * dir), kT0 + dt),
            TargetVerdict::kAccepted);
  EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedJump), 1u);
  EXPECT_EQ(g.counters(0).accepted(), 2u);
}

TEST(TargetGate, AngularJumpJustUnderAcceptedJustOverRefused) {
  const TargetPointLimits l = config().points[0];
  const std::int64_t dt = 10 * kMs;
  const double bound = l.max_rate_rad_s * 0.010 + l.jump_tolerance_rad;  // [rad]
  const sim::Vec3 axis = sim::Vec3(0.2, -1.0, 0.4).normalized();
  const sim::Quat q0(Eigen::AngleAxisd(2.5, sim::Vec3::UnitX()));  // far from identity
  TargetGate g = gate();
  ASSERT_EQ(verdict(g, sample(0, kT0, kP0, q0), kT0), TargetVerdict::kAccepted);
  const sim::Quat over = q0 * sim::Quat(Eigen::AngleAxisd(1.001 * bound, axis));
  const sim::Quat under = q0 * sim::Quat(Eigen::AngleAxisd(0.999 * bound, axis));
  EXPECT_EQ(verdict(g, sample(0, kT0 + dt, kP0, over), kT0 + dt), TargetVerdict::kRefusedJump);
  // −q is the same rotation: the angle must not depend on the sign
  sim::Quat under_neg = under;
  under_neg.coeffs() *= -1.0;
  EXPECT_EQ(verdict(g, sample(0, kT0 + dt, kP0, under_neg), kT0 + dt), TargetVerdict::kAccepted);
  EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedJump), 1u);
}

TEST(TargetGate, JumpRefusedRecoversAsTheStampsMoveOn) {
  // a target 0.1 m away: refused at 10 ms, accepted once v·Δt + tol covers it
  const TargetPointLimits l = config().points[0];
  const sim::Vec3 far = kP0 + sim::Vec3(0.1, 0.0, 0.0);
  const double dt_needed_s = (0.1 - l.jump_tolerance_m) / l.max_speed_m_s;  // 95 ms
  TargetGate g = gate();
  ASSERT_EQ(verdict(g, sample(0, kT0, kP0), kT0), TargetVerdict::kAccepted);
  std::int64_t t = kT0;
  int refused = 0;
  for (;;) {
    t += 10 * kMs;
    if (verdict(g, sample(0, t, far), t) == TargetVerdict::kAccepted) break;
    ++refused;
    ASSERT_LT(refused, 100);
  }
  EXPECT_GE(static_cast<double>(t - kT0) * 1e-9, dt_needed_s);
  EXPECT_LT(static_cast<double>(t - kT0) * 1e-9, dt_needed_s + 0.010 + 1e-12);
  EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedJump), static_cast<std::uint64_t>(refused));
  EXPECT_EQ(g.lastTarget(0).pose.p, far);
}

TEST(TargetGate, StaleAndOutOfOrderRefusedFreshAccepted) {
  const std::int64_t age = 50 * kMs;  // max_age_s
  {
    TargetGate g = gate();
    EXPECT_EQ(verdict(g, sample(0, kT0 - age - 1, kP0), kT0), TargetVerdict::kRefusedStale);
    EXPECT_EQ(verdict(g, sample(0, std::numeric_limits<std::int64_t>::min(), kP0), kT0),
              TargetVerdict::kRefusedStale);  // a - b overflows: still refused
    EXPECT_EQ(verdict(g, sample(0, kT0 - age, kP0), kT0), TargetVerdict::kAccepted);
    EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedStale), 2u);
  }
  {
    TargetGate g = gate();
    ASSERT_EQ(verdict(g, sample(0, kT0, kP0), kT0), TargetVerdict::kAccepted);
    const std::int64_t now = kT0 + 20 * kMs;
    EXPECT_EQ(verdict(g, sample(0, kT0, kP0), now), TargetVerdict::kRefusedStale);      // duplicate
    EXPECT_EQ(verdict(g, sample(0, kT0 - 1, kP0), now), TargetVerdict::kRefusedStale);  // older
    EXPECT_EQ(verdict(g, sample(0, kT0 + 1, kP0), now), TargetVerdict::kAccepted);
    EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedStale), 2u);
    // the other point has its own last stamp
    EXPECT_EQ(verdict(g, sample(1, kT0, kP0), now), TargetVerdict::kAccepted);
  }
}

TEST(TargetGate, FutureBeyondSkewRefusedWithinAccepted) {
  const std::int64_t skew = 5 * kMs;  // max_future_skew_s
  TargetGate g = gate();
  EXPECT_EQ(verdict(g, sample(0, kT0 + skew + 1, kP0), kT0), TargetVerdict::kRefusedFuture);
  EXPECT_EQ(verdict(g, sample(0, std::numeric_limits<std::int64_t>::max(), kP0), -kT0),
            TargetVerdict::kRefusedFuture);  // a - b overflows: still refused
  EXPECT_EQ(verdict(g, sample(0, kT0 + skew, kP0), kT0), TargetVerdict::kAccepted);
  EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedFuture), 2u);
}

// Samples of a still target every `interval` for `duration`, stamped at now.
std::uint64_t feed(TargetGate& g, std::int64_t t0, std::int64_t interval, std::int64_t duration) {
  std::uint64_t sent = 0;
  for (std::int64_t t = t0; t < t0 + duration; t += interval, ++sent)
    (void)g.check(sample(0, t, kP0), t);
  return sent;
}

TEST(TargetGate, RateLimitHoldsTheLongRunRate) {
  const TargetPointLimits l = config().points[0];  // 100 Hz, burst 3
  const double seconds = 20.0;
  const std::int64_t duration = static_cast<std::int64_t>(seconds * 1e9);
  {
    // 1 kHz offered: accepted ≈ rate·T plus the first full bucket
    TargetGate g = gate();
    const std::uint64_t sent = feed(g, kT0, 1 * kMs, duration);
    const double expected = l.rate_hz * seconds + (l.rate_burst - 1.0);
    EXPECT_NEAR(static_cast<double>(g.counters(0).accepted()), expected, 1.0);
    EXPECT_EQ(g.counters(0).accepted() + g.counters(0).of(TargetVerdict::kRefusedRate), sent);
  }
  {
    // the baseline under the limit: 50 Hz offered, all accepted
    TargetGate g = gate();
    const std::uint64_t sent = feed(g, kT0, 20 * kMs, duration);
    EXPECT_EQ(g.counters(0).accepted(), sent);
    EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedRate), 0u);
  }
  {
    // a burst after a pause: rate_burst back to back, then refused
    TargetGate g = gate();
    ASSERT_EQ(verdict(g, sample(0, kT0, kP0), kT0), TargetVerdict::kAccepted);
    const std::int64_t t = kT0 + 1000 * kMs;
    for (int k = 1; k <= 3; ++k)
      EXPECT_EQ(verdict(g, sample(0, t + k, kP0), t + k), TargetVerdict::kAccepted) << k;
    EXPECT_EQ(verdict(g, sample(0, t + 4, kP0), t + 4), TargetVerdict::kRefusedRate);
    // the bucket counts gate time in whole ns: the burst took 3 tokens at t + 1..3 and
    // refilled 2 ns meanwhile, so the next token is due one period after t + 1, not sooner
    const std::int64_t t1 = t + 1 + 10 * kMs;
    EXPECT_EQ(verdict(g, sample(0, t1 - 1, kP0), t1 - 1), TargetVerdict::kRefusedRate);
    EXPECT_EQ(verdict(g, sample(0, t1, kP0), t1), TargetVerdict::kAccepted);
    EXPECT_EQ(verdict(g, sample(0, t1 + 1, kP0), t1 + 1), TargetVerdict::kRefusedRate);
    EXPECT_EQ(g.counters(0).of(TargetVerdict::kRefusedRate), 3u);
  }
}

TEST(TargetGate, RefusedSampleNeverChangesTheLastAcceptedTarget) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const sim::Quat qa(Eigen::AngleAxisd(0.4, sim::Vec3::UnitZ()));
  TargetGate g = gate();
  const std::int64_t t = kT0;
  ASSERT_EQ(verdict(g, sample(0, t, kP0, qa), t), TargetVerdict::kAccepted);
  const control::Target a = g.lastTarget(0);
  const sim::Vec3 far = kP0 + sim::Vec3(0.3, 0.0, 0.0);
  const std::int64_t n = t + 5 * kMs;

  struct Bad {
    TargetVerdict expected;
    TargetSample s;
  };
  TargetSample nonfinite = sample(0, n, far);
  nonfinite.position_m[1] = nan;
  TargetSample quat = sample(0, n, far);
  quat.orientation_xyzw = {0.0, 0.0, 0.0, 0.5};
  const Bad bad[] = {
      {TargetVerdict::kRefusedNonFinite, nonfinite},
      {TargetVerdict::kRefusedQuaternion, quat},
      {TargetVerdict::kRefusedWorkspace, sample(0, n, sim::Vec3(2.0, 0.0, 0.6))},
      {TargetVerdict::kRefusedJump, sample(0, n, far)},
      {TargetVerdict::kRefusedStale, sample(0, n - 60 * kMs, far)},
      {TargetVerdict::kRefusedFuture, sample(0, n + 6 * kMs, far)},
  };
  for (const Bad& b : bad) {
    const TargetCheck r = g.check(b.s, n);
    EXPECT_EQ(r.verdict, b.expected) << targetVerdictName(b.expected);
    EXPECT_TRUE(g.lastTarget(0).pose.isApprox(a.pose, 0.0)) << targetVerdictName(b.expected);
    EXPECT_EQ(g.counters(0).of(b.expected), 1u) << targetVerdictName(b.expected);
  }
  // the jump reference is still a, at its stamp: a small step from a is accepted
  const sim::Vec3 near = kP0 + sim::Vec3(0.0, 0.005, 0.0);
  EXPECT_EQ(verdict(g, sample(0, n, near, qa), n), TargetVerdict::kAccepted);
  EXPECT_EQ(g.counters(0).accepted(), 2u);
  EXPECT_EQ(g.counters(0).refused(), std::size(bad));
}

TEST(TargetGate, SilentPointHoldsOrReleasesAndComesBack) {
  const std::int64_t timeout = 200 * kMs;
  TargetGate g = gate();
  EXPECT_EQ(g.fallback(0), TargetFallback::kHold);
  EXPECT_EQ(g.fallback(1), TargetFallback::kRelease);
  // nothing heard yet: nothing to report however long
  TargetPoll p = g.poll(kT0 + 10 * timeout);
  EXPECT_EQ(p.went_silent | p.came_back | p.release, 0u);

  ASSERT_EQ(verdict(g, sample(0, kT0, kP0), kT0), TargetVerdict::kAccepted);
  ASSERT_EQ(verdict(g, sample(1, kT0, kP0), kT0), TargetVerdict::kAccepted);
  const control::Target held = g.lastTarget(0);
  p = g.poll(kT0 + timeout);  // exactly T: still live
  EXPECT_EQ(p.went_silent, 0u);
  EXPECT_EQ(g.liveness(0), TargetLiveness::kLive);
  p = g.poll(kT0 + timeout + 1);
  EXPECT_EQ(p.went_silent, 0b11u);
  EXPECT_EQ(p.release, 0b10u);  // only the elbow is configured to release
  EXPECT_EQ(g.liveness(0), TargetLiveness::kSilent);
  EXPECT_EQ(g.liveness(1), TargetLiveness::kSilent);
  EXPECT_TRUE(g.lastTarget(0).pose.isApprox(held.pose, 0.0));  // held
  EXPECT_EQ(g.counters(0).timeouts, 1u);
  EXPECT_EQ(g.counters(1).timeouts, 1u);
  EXPECT_EQ(g.total().timeouts, 2u);
  // reported once
  p = g.poll(kT0 + 2 * timeout);
  EXPECT_EQ(p.went_silent | p.came_back, 0u);
  EXPECT_EQ(g.counters(0).timeouts, 1u);

  // the hand's publisher comes back (the target moved slowly meanwhile)
  const std::int64_t t = kT0 + 3 * timeout;
  ASSERT_EQ(verdict(g, sample(0, t, kP0 + sim::Vec3(0.05, 0, 0)), t), TargetVerdict::kAccepted);
  EXPECT_EQ(g.liveness(0), TargetLiveness::kLive);
  p = g.poll(t + 1);
  EXPECT_EQ(p.came_back, 0b01u);
  EXPECT_EQ(p.went_silent, 0u);
  EXPECT_EQ(g.counters(0).recoveries, 1u);
  EXPECT_EQ(g.liveness(1), TargetLiveness::kSilent);
  p = g.poll(t + 2);
  EXPECT_EQ(p.came_back, 0u);
  // and goes silent again after another T
  p = g.poll(t + timeout + 1);
  EXPECT_EQ(p.went_silent, 0b01u);
  EXPECT_EQ(g.counters(0).timeouts, 2u);
}

TEST(TargetGate, SnapshotCopiesCountersAndLiveness) {
  TargetGate g = gate();
  ASSERT_EQ(verdict(g, sample(1, kT0, kP0), kT0 + 1), TargetVerdict::kAccepted);
  (void)g.check(sample(1, kT0, kP0), kT0 + 2);  // duplicate: stale
  (void)g.check(sample(7, kT0, kP0), kT0 + 2);  // unknown
  TargetGateSnapshot s;
  g.snapshot(s);
  EXPECT_EQ(s.points, 2u);
  EXPECT_EQ(s.per_point[1].accepted(), 1u);
  EXPECT_EQ(s.per_point[1].of(TargetVerdict::kRefusedStale), 1u);
  EXPECT_EQ(s.per_point[0].accepted() + s.per_point[0].refused(), 0u);
  EXPECT_EQ(s.total.of(TargetVerdict::kRefusedUnknownPoint), 1u);
  EXPECT_EQ(s.total.accepted(), 1u);
  EXPECT_EQ(s.liveness[0], TargetLiveness::kNever);
  EXPECT_EQ(s.liveness[1], TargetLiveness::kLive);
  EXPECT_EQ(s.last_accept_ns[1], kT0 + 1);
  EXPECT_EQ(s.last_stamp_ns[1], kT0);
}

TEST(TargetGate, NoAllocationOverManyChecks) {
  TargetGate g = gate();
  TargetGateSnapshot snap;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::uint64_t n = 0;
  test::AllocGuard guard;
  for (int k = 0; k < 100000; ++k, ++n) {
    const std::int64_t now = kT0 + static_cast<std::int64_t>(k) * kMs / 4;  // 4 kHz offered
    const double x = 0.1 * std::sin(1e-3 * k);
    TargetSample s = sample(static_cast<std::uint16_t>(k % 3), now, kP0 + sim::Vec3(x, 0, 0));
    if (k % 7 == 0) s.position_m[2] = nan;
    if (k % 11 == 0) s.orientation_xyzw[3] = 2.0;
    if (k % 13 == 0) s.stamp_ns -= 100 * kMs;
    (void)g.check(s, now);
    if (k % 4 == 0) (void)g.poll(now);
    if (k % 100 == 0) g.snapshot(snap);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  g.snapshot(snap);
  EXPECT_EQ(snap.total.accepted() + snap.total.refused(), n);
  // the mix exercised the classes it was built for
  for (TargetVerdict v : {TargetVerdict::kAccepted, TargetVerdict::kRefusedNonFinite,
                          TargetVerdict::kRefusedQuaternion, TargetVerdict::kRefusedStale,
                          TargetVerdict::kRefusedRate, TargetVerdict::kRefusedUnknownPoint})
    EXPECT_GT(snap.total.of(v), 0u) << targetVerdictName(v);
}

TEST(TargetGate, ConfigErrorsNameTheField) {
  ASSERT_TRUE(TargetGate::create(config()).hasValue());
  struct Case {
    const char* field;
    std::function<void(TargetGateConfig&)> mutate;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Case cases[] = {
      {"targets.points:", [](TargetGateConfig& c) { c.points.clear(); }},
      {"targets.points:",
       [](TargetGateConfig& c) { c.points.resize(kMaxControlPoints + 1, c.points[0]); }},
      {"targets.max_age_s:", [](TargetGateConfig& c) { c.max_age_s = 0.0; }},
      {"targets.max_future_skew_s:", [](TargetGateConfig& c) { c.max_future_skew_s = -1e-3; }},
      {"targets.quaternion_tolerance:", [](TargetGateConfig& c) { c.quaternion_tolerance = 1.0; }},
      {"targets.liveness_timeout_s:", [=](TargetGateConfig& c) { c.liveness_timeout_s = nan; }},
      {"targets.points[1].name: must not be empty",
       [](TargetGateConfig& c) { c.points[1].name.clear(); }},
      {"targets.points[1].name: 'hand' is also points[0]",
       [](TargetGateConfig& c) { c.points[1].name = "hand"; }},
      {"targets.points[0].name:",
       [](TargetGateConfig& c) { c.points[0].name = std::string(65, 'a'); }},
      {"targets.points[1].workspace_max_m.y:",
       [](TargetGateConfig& c) { c.points[1].workspace_max_m.y() = -0.5; }},
      {"targets.points[0].workspace_min_m.z:",
       [=](TargetGateConfig& c) { c.points[0].workspace_min_m.z() = nan; }},
      {"targets.points[1].max_speed_m_s:",
       [](TargetGateConfig& c) { c.points[1].max_speed_m_s = -1; }},
      {"targets.points[0].max_rate_rad_s:",
       [](TargetGateConfig& c) { c.points[0].max_rate_rad_s = 0; }},
      {"targets.points[0].jump_tolerance_m:",
       [](TargetGateConfig& c) { c.points[0].jump_tolerance_m = -0.1; }},
      {"targets.points[1].jump_tolerance_rad:",
       [=](TargetGateConfig& c) { c.points[1].jump_tolerance_rad = nan; }},
      {"targets.points[0].rate_hz:", [](TargetGateConfig& c) { c.points[0].rate_hz = 0; }},
      {"targets.points[1].rate_burst:", [](TargetGateConfig& c) { c.points[1].rate_burst = 0.5; }},
  };
  for (const Case& k : cases) {
    TargetGateConfig c = config();
    k.mutate(c);
    auto g = TargetGate::create(c);
    ASSERT_FALSE(g.hasValue()) << k.field;
    EXPECT_EQ(g.error().code, StatusCode::kInvalidArgument);
    EXPECT_NE(g.error().message.find(k.field), std::string::npos)
        << "expected '" << k.field << "' in: " << g.error().message;
  }
  // a 64-byte name (the scenes' longest control point name) is the longest that fits
  TargetGateConfig c = config();
  c.points[0].name = std::string(64, 'a');
  auto g = TargetGate::create(c);
  ASSERT_TRUE(g.hasValue());
  EXPECT_EQ(g->indexOf(std::string(64, 'a')), 0);
  EXPECT_EQ(g->indexOf(std::string(63, 'a')), kUnknownPoint);
  EXPECT_EQ(g->indexOf(std::string(65, 'a')), kUnknownPoint);
}

}  // namespace
}  // namespace hc::coupling
