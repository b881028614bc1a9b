// hc-scenario zwidth (apps/hc_scenario/zwidth.hpp): the z-domain limit against
// Gil et al.'s closed form, the simulated wall against the z-domain limit with
// friction and quantization off, and the passivity controller's widening.
#include "zwidth.hpp"

#include <gtest/gtest.h>

#include <cstdio>

namespace hc::scenario {
namespace {

TEST(Zwidth, LinearLimitWithoutDelayIsGilsTwoBPlusBOverT) {
  // Gil, Avello, Rubio, Flórez (2004): K < 2(b + B)/T for T much shorter than I/b
  const double I = 0.05, b = 0.5;
  for (const double T : {1e-3, 2.5e-4}) {
    for (const double B : {0.0, 0.25, 1.0}) {
      const double k = linearStabilityLimit(I, b, T, 0, B, 1e8);
      EXPECT_NEAR(k / (2.0 * (b + B) / T), 1.0, 0.02) << "T " << T << " B " << B;
    }
    // a cycle of delay shrinks it (to about a third at B = 0)
    const double k1 = linearStabilityLimit(I, b, T, 1, 0.0, 1e8);
    EXPECT_LT(k1, 0.5 * linearStabilityLimit(I, b, T, 0, 0.0, 1e8));
    EXPECT_GT(k1, 0.0);
  }
}

TEST(Zwidth, FrictionlessUnquantizedWallReproducesTheLinearLimit) {
  ZwidthConfig c;
  c.joint.coulomb_nm = 0.0;
  c.counts_per_rad = 0.0;
  c.joint.torque_limit_nm = 1e6;  // linear: no saturation
  c.duration_s = 4.0;
  for (const std::uint32_t d : {0u, 1u}) {
    for (const double B : {0.0, 0.5}) {
      const double T = 1e-3;
      const double lin =
          linearStabilityLimit(c.joint.inertia_kg_m2, c.joint.viscous_nm_s_per_rad, T, d, B, 1e8);
      const WallRun below =
          runWall(c, 1000.0, d, 0.85 * lin, B, control::DevicePassivityMode::kOff);
      const WallRun above =
          runWall(c, 1000.0, d, 1.15 * lin, B, control::DevicePassivityMode::kOff);
      EXPECT_TRUE(below.stable) << "d " << d << " B " << B << " K " << 0.85 * lin;
      EXPECT_FALSE(above.stable) << "d " << d << " B " << B << " K " << 1.15 * lin;
      std::printf(
          "d = %u, B = %.2f: linear limit %.0f N·m/rad; at 0.85x late/mid %.2f, at 1.15x "
          "%.2f\n",
          d, B, lin, below.late_amplitude_rad / below.mid_amplitude_rad,
          above.late_amplitude_rad / above.mid_amplitude_rad);
    }
  }
}

TEST(Zwidth, PassivityControllerWidensTheShippedJointsZwidth) {
  ZwidthConfig c;
  c.damping = {0.0, 1.0};
  auto r = runZwidth(c);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->ok) << r->why;
  for (const ZwidthRate& zr : r->rates) {
    for (const ZwidthRow& w : zr.rows) {
      EXPECT_GE(w.k_pc, w.k_off) << zr.rate_hz << " Hz, B " << w.damping;
      EXPECT_GT(w.k_off, 0.0);
      std::printf("%g Hz, B %.2f: Colgate %.0f, linear %.0f, off %.0f, with PC %.0f N·m/rad\n",
                  zr.rate_hz, w.damping, w.colgate_k, w.linear_k, w.k_off, w.k_pc);
    }
    // at B = 0 the controller at least doubles the stiffest stable wall
    EXPECT_GE(zr.rows.front().k_pc, 2.0 * zr.rows.front().k_off) << zr.rate_hz << " Hz";
  }
  // a bad scan is refused with a message
  ZwidthConfig bad;
  bad.rates_hz = {50.0};
  auto e = runZwidth(bad);
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().message.find("rates"), std::string::npos);
}

}  // namespace
}  // namespace hc::scenario
