// The coupling loop's report helpers (hc/app/loop_report.hpp), shared by hc-couple
// and hc-exo: the fault log as JSON (with and without a manikin) and as text.

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "hc/app/loop_report.hpp"

namespace hc::app {
namespace {

std::vector<coupling::CycleRecord> sampleLog(std::size_t n) {
  std::vector<coupling::CycleRecord> log(n);
  for (std::size_t k = 0; k < n; ++k) {
    coupling::CycleRecord& c = log[k];
    c.cycle = 100 + k;
    c.wake_ns = 1'000'000'000 + static_cast<std::int64_t>(k) * 1'000'000;
    for (std::size_t i = 0; i < 2; ++i) {
      c.position_rad[i] = 0.1 * static_cast<double>(i + k);
      c.velocity_rad_s[i] = -0.5;
      c.torque_nm[i] = k + 1 == n ? 0.0 : 0.25;
    }
    c.hand_target_m = {0.1, 0.2, 0.3};
    c.force_n = {1.0, 2.0, 3.0};
    c.fault = k + 1 == n ? coupling::LoopFault::kDeviceSafeState : coupling::LoopFault::kNone;
  }
  return log;
}

TEST(LoopReport, FaultLogJson) {
  const auto log = sampleLog(3);
  const nlohmann::json j = faultLogJson(log, 2, true);
  ASSERT_EQ(j.size(), 3u);
  EXPECT_EQ(j[0]["cycle"], 100);
  EXPECT_DOUBLE_EQ(j[1]["t_s"].get<double>(), 1.001);
  EXPECT_EQ(j[0]["position_rad"].size(), 2u) << "the device's joints only";
  EXPECT_DOUBLE_EQ(j[2]["position_rad"][1].get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(j[0]["torque_nm"][0].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(j[0]["hand_target_m"][2].get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(j[0]["force_n"][1].get<double>(), 2.0);
  EXPECT_EQ(j[0]["fault"], "none");
  EXPECT_EQ(j[2]["fault"], "device_safe_state");
  // a device loop (no manikin) has no hand or force
  const nlohmann::json d = faultLogJson(log, 2, false);
  EXPECT_FALSE(d[0].contains("hand_target_m"));
  EXPECT_FALSE(d[0].contains("force_n"));
  EXPECT_EQ(d[2]["fault"], "device_safe_state");
  EXPECT_TRUE(faultLogJson({}, 2, true).empty());
}

TEST(LoopReport, FaultLogTextShowsTheLastCycles) {
  EXPECT_EQ(faultLogText({}, 4), "");
  const auto log = sampleLog(6);
  const std::string t = faultLogText(log, 2);
  EXPECT_EQ(t.find("the last cycles before the fault (of 6 in the JSON):\n"), 0u) << t;
  EXPECT_EQ(t.find("cycle 101 "), std::string::npos) << "only the last 4: " << t;
  EXPECT_NE(t.find("  cycle 102 t 1.0020 s  q [0.2000 0.3000] rad  tau [0.25 0.25] N·m  none\n"),
            std::string::npos)
      << t;
  EXPECT_NE(t.find("  cycle 105 t 1.0050 s  q [0.5000 0.6000] rad  tau [0.00 0.00] N·m  "
                   "device_safe_state\n"),
            std::string::npos)
      << t;
  EXPECT_NE(faultLogText(log, 2, 6).find("cycle 100 "), std::string::npos);
}

}  // namespace
}  // namespace hc::app
