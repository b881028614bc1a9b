// hc-couple: the coupling loop runs end to end on the simulated exoskeleton, on
// a simulated clock. Behaviour only (timing is for the benchmarks and the main
// job): the loop
// runs its cycles, the exoskeleton stays enabled, the manikin's hand follows the
// operator's, the force goes back, and the controller is passive at its ports.
#include "couple.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace hc::couple {
namespace {

TEST(HcCouple, ParsesAndRefusesWithTheOption) {
  bool help = false;
  auto o =
      parseCommandLine({"--duration-s", "2", "--rate-hz", "500", "--feedback-gain", "0.5"}, &help);
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_FALSE(help);
  EXPECT_DOUBLE_EQ(o->duration_s, 2.0);
  EXPECT_DOUBLE_EQ(o->rate_hz, 500.0);
  EXPECT_DOUBLE_EQ(o->feedback_gain, 0.5);
  auto msg = [](std::vector<std::string> a) {
    bool h = false;
    auto r = parseCommandLine(a, &h);
    return r ? std::string("accepted") : r.error().message;
  };
  EXPECT_NE(msg({"--rate-hz", "50"}).find("--rate-hz"), std::string::npos);
  EXPECT_NE(msg({"--feedback-gain", "2"}).find("outside"), std::string::npos);
  EXPECT_NE(msg({"--prio", "x"}).find("--prio"), std::string::npos);
  EXPECT_NE(msg({"--nope"}).find("--nope"), std::string::npos);
  EXPECT_NE(msg({"--gravity=1"}).find("--gravity"), std::string::npos);
}

TEST(HcCouple, LoopCouplesTheManikinToTheSimulatedExoskeleton) {
  CoupleOptions o;
  o.duration_s = 3.0;
  o.rate_hz = 500.0;
  o.virtual_time = true;  // behaviour, the same on any build and load
  auto r = runCouple(o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->cycles, 1500u);
  EXPECT_FALSE(r->exo_safe) << r->exo_safe_reason;
  EXPECT_FALSE(r->loop_safe) << r->loop_safe_reason;
  EXPECT_EQ(r->refused_targets, 0u);
  EXPECT_EQ(r->safe_cycles, 0u);
  EXPECT_GT(r->hand_travel_mm, 50.0);                      // the operator did move
  EXPECT_LT(r->tracking_mm.p50, 0.5 * r->hand_travel_mm);  // and the manikin followed
  EXPECT_GT(r->force_n.max, 0.1);                          // a force went back
  EXPECT_GE(
      r->external_min_j,
      -r->initial_storage_j - 1e-3 * std::max(1.0, std::abs(r->external_final_j) +
                                                       r->dissipated_j));  // passive at its ports
  EXPECT_NE(r->external_final_j, 0.0);  // energy did flow through the port
  const nlohmann::json j = toJson(o, *r);
  for (const char* k : {"cycles", "wake_latency_us", "cycle_us", "phase_us", "tracking_mm",
                        "feedback_force_n", "energy_j", "exo_safe_state", "loop_safe_state",
                        "loop_safe_reason", "refused_targets", "goal_met", "verdict"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  for (const char* k : {"read", "targets", "world", "haptic", "write", "plant"})
    EXPECT_TRUE(j["phase_us"].contains(k));
  // no feedback: the operator feels nothing
  o.feedback_gain = 0.0;
  o.duration_s = 1.0;
  auto r0 = runCouple(o);
  ASSERT_TRUE(r0);
  EXPECT_FALSE(r0->exo_safe);
  // the simulated clock is deterministic: the same run gives the same figures
  auto r1 = runCouple(o);
  ASSERT_TRUE(r1);
  EXPECT_EQ(r1->tracking_mm.max, r0->tracking_mm.max);
  EXPECT_EQ(r1->external_final_j, r0->external_final_j);
}

}  // namespace
}  // namespace hc::couple
