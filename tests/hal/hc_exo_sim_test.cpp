// Tests of hc-exo-sim without CAN: the options that decide whether its drives
// can watch the master (0x1016) and what a heartbeat loss does to their NMT state
// (0x1029), and the summary's consumer fields. hc-exo-sim against the driver on
// vcan0: exo_socketcan_test.cpp (label socketcan).

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli.hpp"
#include "sim.hpp"

namespace hc::exosim {
namespace {

TEST(HcExoSimCli, DrivesWatchTheMasterByDefault) {
  auto o = parseCommandLine({"--iface", "vcan0"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_TRUE(o->heartbeat_consumer);
  EXPECT_EQ(o->error_behavior, 0);
  auto c = driveConfigs(*o);
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_EQ(c->size(), 4u);
  for (const hal::VirtualDriveConfig& d : *c) {
    EXPECT_TRUE(d.heartbeat_consumer);
    EXPECT_EQ(d.error_behavior, 0);
  }
}

TEST(HcExoSimCli, NoHeartbeatConsumerAndErrorBehavior) {
  auto o = parseCommandLine(
      {"--iface", "vcan0", "--drives", "2", "--no-heartbeat-consumer", "--error-behavior", "1"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_FALSE(o->heartbeat_consumer);
  EXPECT_EQ(o->error_behavior, 1);
  auto c = driveConfigs(*o);
  ASSERT_TRUE(c) << c.error().message;
  for (const hal::VirtualDriveConfig& d : *c) {
    EXPECT_FALSE(d.heartbeat_consumer);
    EXPECT_EQ(d.error_behavior, 1);
  }
  for (const char* bad : {"3", "-1", "x"}) {
    auto b = parseCommandLine({"--iface", "vcan0", "--error-behavior", bad});
    ASSERT_FALSE(b) << bad;
    EXPECT_NE(b.error().message.find("--error-behavior"), std::string::npos) << b.error().message;
  }
  auto flag = parseCommandLine({"--iface", "vcan0", "--no-heartbeat-consumer=1"});
  EXPECT_FALSE(flag);
  EXPECT_NE(usageText().find("--no-heartbeat-consumer"), std::string::npos);
}

TEST(HcExoSimReport, SaysWhatTheConsumerDid) {
  RunReport r;
  r.iface = "vcan0";
  r.model = "generic";
  DriveReport d;
  d.node_id = 1;
  d.counters.heartbeat_events = 1;
  d.counters.heartbeats_consumed = 42;
  d.consumer_entry = 0x007F0032u;
  d.heartbeat_error = true;
  d.last_heartbeat_event_ns = 123;
  r.drives.push_back(d);
  const auto j = nlohmann::json::parse(reportJson(r));
  const auto& e = j["drives"][0];
  EXPECT_EQ(e["heartbeat_events"], 1);
  EXPECT_EQ(e["heartbeats_consumed"], 42);
  EXPECT_EQ(e["consumer_entry"], 0x007F0032u);
  EXPECT_EQ(e["heartbeat_error"], true);
  EXPECT_EQ(e["last_heartbeat_event_ns"], 123);
  EXPECT_NE(reportText(r).find("master lost"), std::string::npos) << reportText(r);
}

}  // namespace
}  // namespace hc::exosim
