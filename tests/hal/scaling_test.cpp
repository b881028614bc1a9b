// cia402::Scaling with direction and zero offset, against a computation written
// out here (q = d·2π·counts/(enc·gear) + z, τ_drive = d·τ_joint), round trips,
// and the ratio a drive reports its gear and encoder with (cia402::toRatio).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>

#include "hc/hal/cia402.hpp"

namespace hc::hal::cia402 {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

Scaling scaling(double enc, double gear, double rated_mnm, int dir, double zero, double vel = 1.0) {
  Scaling s;
  s.counts_per_rev = enc;
  s.gear_ratio = gear;
  s.rated_torque_mnm = rated_mnm;
  s.direction = dir;
  s.zero_offset_rad = zero;
  s.velocity_counts_per_s = vel;
  return s;
}

TEST(Scaling, AgainstTheFormulaWrittenOut) {
  std::mt19937_64 rng(20240610);
  std::uniform_real_distribution<double> enc(256.0, 1 << 20), gear(1.0, 200.0), rated(10.0, 5000.0),
      zero(-3.0, 3.0), vel(0.1, 10.0);
  std::uniform_int_distribution<std::int32_t> counts(-2'000'000'000, 2'000'000'000);
  std::uniform_int_distribution<int> permille(-32768, 32767);
  for (int k = 0; k < 2000; ++k) {
    const int dir = (k % 2 == 0) ? 1 : -1;
    const Scaling s =
        scaling(std::round(enc(rng)), gear(rng), rated(rng), dir, zero(rng), vel(rng));
    const std::int32_t c = counts(rng);
    // independent: the joint turns 1/gear of the motor; the motor turns c/enc revolutions
    const double motor_rev = static_cast<double>(c) / s.counts_per_rev;
    const double joint_rad = dir * motor_rev / s.gear_ratio * kTwoPi + s.zero_offset_rad;
    EXPECT_NEAR(s.positionRad(c), joint_rad, 1e-12 * (1.0 + std::fabs(joint_rad))) << k;
    const double joint_rad_s =
        dir * c * s.velocity_counts_per_s / s.counts_per_rev / s.gear_ratio * kTwoPi;
    EXPECT_NEAR(s.velocityRadS(c), joint_rad_s, 1e-12 * (1.0 + std::fabs(joint_rad_s))) << k;
    const auto p = static_cast<std::int16_t>(permille(rng));
    // per mille of the rated motor torque [mN·m], times the gear, in the joint's sense
    const double tau_joint = dir * (p / 1000.0) * (s.rated_torque_mnm / 1000.0) * s.gear_ratio;
    EXPECT_NEAR(s.torqueNm(p), tau_joint, 1e-12 * (1.0 + std::fabs(tau_joint))) << k;
  }
}

TEST(Scaling, RoundTripsWithDirectionAndZeroOffset) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> q(-6.0, 6.0), v(-20.0, 20.0), tau(-30.0, 30.0);
  for (int dir : {1, -1}) {
    for (double zero : {0.0, 0.35, -1.7}) {
      const Scaling s = scaling(4096.0, 50.0, 1000.0, dir, zero);
      const double rad_per_count = kTwoPi / (4096.0 * 50.0);
      const double nm_per_permille = 1e-3 * 1.0 * 50.0;
      for (int k = 0; k < 500; ++k) {
        const double a = q(rng);
        // counts → angle → counts is exact; angle → counts → angle within half a count
        const std::int32_t c = s.positionCounts(a);
        EXPECT_EQ(s.positionCounts(s.positionRad(c)), c);
        EXPECT_NEAR(s.positionRad(c), a, 0.5 * rad_per_count + 1e-12);
        // the sense: a joint angle above the zero is positive counts for +1, negative for −1
        if (std::fabs(a - zero) > rad_per_count) {
          EXPECT_EQ(c > 0, (a > zero) == (dir > 0)) << a;
        }
        const double w = v(rng);
        EXPECT_NEAR(s.velocityRadS(s.velocityUnits(w)), w, 0.5 * rad_per_count + 1e-12);
        const double t = tau(rng);
        const std::int16_t p = s.torquePermille(t);
        EXPECT_NEAR(s.torqueNm(p), t, 0.5 * nm_per_permille + 1e-12);
        EXPECT_EQ(s.torquePermille(s.torqueNm(p)), p);
        if (std::fabs(t) > nm_per_permille) {
          EXPECT_EQ(p > 0, (t > 0) == (dir > 0)) << t;
        }
      }
      // the drive's zero is the joint's zero_offset
      EXPECT_EQ(s.positionCounts(zero), 0);
      EXPECT_DOUBLE_EQ(s.positionRad(0), zero);
    }
  }
}

TEST(Scaling, DirectionFlipsEverySignAndNothingElse) {
  const Scaling up = scaling(1000.0, 80.0, 500.0, 1, 0.2);
  const Scaling down = scaling(1000.0, 80.0, 500.0, -1, 0.2);
  for (std::int32_t c : {-40000, -1, 0, 1, 12345}) {
    EXPECT_DOUBLE_EQ(down.positionRad(c) - 0.2, -(up.positionRad(c) - 0.2));
    EXPECT_DOUBLE_EQ(down.velocityRadS(c), -up.velocityRadS(c));
  }
  EXPECT_EQ(down.torquePermille(1.0), -up.torquePermille(1.0));
  EXPECT_EQ(down.positionCounts(0.2 + 0.01), -up.positionCounts(0.2 + 0.01));
}

TEST(Scaling, SaturatesNeverWraps) {
  const Scaling s = scaling(4096.0, 100.0, 1000.0, -1, 1.0);
  EXPECT_EQ(s.positionCounts(1e12), std::numeric_limits<std::int32_t>::min());  // dir −1
  EXPECT_EQ(s.positionCounts(-1e12), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(s.positionCounts(std::numeric_limits<double>::quiet_NaN()), 0);
  EXPECT_EQ(s.torquePermille(1e9), -32768);
  EXPECT_EQ(s.torquePermille(std::numeric_limits<double>::infinity()), 0);
}

TEST(ToRatio, AsADriveReportsIt) {
  std::uint32_t n = 0, d = 0;
  ASSERT_TRUE(toRatio(100.0, n, d));
  EXPECT_EQ(n, 100u);
  EXPECT_EQ(d, 1u);
  ASSERT_TRUE(toRatio(50.5, n, d));
  EXPECT_EQ(n, 101u);
  EXPECT_EQ(d, 2u);
  ASSERT_TRUE(toRatio(4096.0, n, d));
  EXPECT_EQ(n, 4096u);
  EXPECT_EQ(d, 1u);
  ASSERT_TRUE(toRatio(0.25, n, d));  // a step-up gear
  EXPECT_EQ(n, 1u);
  EXPECT_EQ(d, 4u);
  for (double v : {3.14159, 121.0 / 7.0, 36.789123, 0.0123, 250000.5}) {
    ASSERT_TRUE(toRatio(v, n, d)) << v;
    EXPECT_NEAR(static_cast<double>(n) / d, v, 1e-9 * v) << v << " = " << n << "/" << d;
  }
  ASSERT_TRUE(toRatio(121.0 / 7.0, n, d));
  EXPECT_EQ(n, 121u);
  EXPECT_EQ(d, 7u);
  for (double v : {0.0, -2.0, std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::infinity(), 1e10, 1e-12}) {
    EXPECT_FALSE(toRatio(v, n, d)) << v;
  }
}

}  // namespace
}  // namespace hc::hal::cia402
