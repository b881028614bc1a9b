// validateDeviceConfig: each check refuses its field with a message naming it
// (list, index, joint or bus name, field), and the boundaries it accepts.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "hc/hal/device_config.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::hal {
namespace {

// two buses, four joints, a simulation of each: valid
DeviceConfig goodDevice() {
  DeviceConfig d;
  d.name = "exo4";
  d.urdf = "exo4";
  d.buses.push_back({.name = "arm", .interface = "can0"});
  d.buses.push_back({.name = "wrist", .interface = "can1"});
  const char* names[] = {"r_shoulder_abd", "r_shoulder_flex", "r_elbow", "r_wrist"};
  for (int i = 0; i < 4; ++i) {
    DeviceJointConfig j;
    j.joint = names[i];
    j.bus = i < 3 ? "arm" : "wrist";
    j.node_id = static_cast<std::uint8_t>(i + 1);
    j.gear_ratio = 100.0;
    j.encoder_counts_per_rev = 4096.0;
    d.joints.push_back(j);
    SimulatedJointConfig s;
    s.joint = names[i];
    d.simulation.push_back(s);
  }
  return d;
}

struct Row {
  const char* what;
  std::function<void(DeviceConfig&)> change;
  const char* message;  // must appear in the error
};

void PrintTo(const Row& r, std::ostream* os) { *os << r.what; }

class DeviceConfigRefuses : public ::testing::TestWithParam<Row> {};

TEST(DeviceConfig, TheGoodOneValidates) {
  const auto v = validateDeviceConfig(goodDevice());
  EXPECT_TRUE(v) << v.error().message;
}

TEST_P(DeviceConfigRefuses, NamingTheField) {
  const Row& r = GetParam();
  DeviceConfig d = goodDevice();
  r.change(d);
  const auto v = validateDeviceConfig(d);
  ASSERT_FALSE(v) << r.what << ": accepted";
  EXPECT_EQ(v.error().code, StatusCode::kInvalidArgument);
  EXPECT_NE(v.error().message.find(r.message), std::string::npos)
      << r.what << ": \"" << v.error().message << "\" lacks \"" << r.message << "\"";
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

const Row kRows[] = {
    // ---- joints: mechanics ----
    {"gear negative", [](DeviceConfig& d) { d.joints[2].gear_ratio = -3.0; },
     "joints[2] (r_elbow): gear_ratio must be > 0"},
    {"gear zero", [](DeviceConfig& d) { d.joints[2].gear_ratio = 0.0; },
     "joints[2] (r_elbow): gear_ratio must be > 0"},
    {"gear NaN", [](DeviceConfig& d) { d.joints[0].gear_ratio = kNaN; },
     "joints[0] (r_shoulder_abd): gear_ratio"},
    {"gear inf", [](DeviceConfig& d) { d.joints[0].gear_ratio = kInf; },
     "joints[0] (r_shoulder_abd): gear_ratio"},
    {"encoder zero", [](DeviceConfig& d) { d.joints[1].encoder_counts_per_rev = 0.0; },
     "joints[1] (r_shoulder_flex): encoder_counts_per_rev must be > 0"},
    {"encoder NaN", [](DeviceConfig& d) { d.joints[1].encoder_counts_per_rev = kNaN; },
     "joints[1] (r_shoulder_flex): encoder_counts_per_rev"},
    {"encoder beyond u32", [](DeviceConfig& d) { d.joints[1].encoder_counts_per_rev = 5e9; },
     "encoder_counts_per_rev"},
    {"velocity unit zero", [](DeviceConfig& d) { d.joints[3].velocity_counts_per_s = 0.0; },
     "joints[3] (r_wrist): velocity_counts_per_s"},
    {"direction 0", [](DeviceConfig& d) { d.joints[3].direction = 0; },
     "joints[3] (r_wrist): direction must be 1 or -1, is 0"},
    {"direction 2", [](DeviceConfig& d) { d.joints[3].direction = 2; },
     "direction must be 1 or -1"},
    {"zero offset NaN", [](DeviceConfig& d) { d.joints[2].zero_offset_rad = kNaN; },
     "joints[2] (r_elbow): zero_offset_rad"},
    {"rated torque negative", [](DeviceConfig& d) { d.joints[2].rated_torque_nm = -1.0; },
     "joints[2] (r_elbow): rated_torque_nm must be >= 0"},
    {"rated torque below 1 mN*m", [](DeviceConfig& d) { d.joints[2].rated_torque_nm = 5e-4; },
     "rated_torque_nm must be 0 or at least 0.001"},
    {"torque limit zero", [](DeviceConfig& d) { d.joints[0].torque_limit_nm = 0.0; },
     "joints[0] (r_shoulder_abd): torque_limit_nm must be > 0"},
    {"torque limit inf", [](DeviceConfig& d) { d.joints[0].torque_limit_nm = kInf; },
     "torque_limit_nm"},
    {"torque rate zero", [](DeviceConfig& d) { d.joints[0].torque_rate_nm_s = 0.0; },
     "joints[0] (r_shoulder_abd): torque_rate_nm_s must be > 0"},
    // ---- joints: names, buses, node ids ----
    {"no joint name", [](DeviceConfig& d) { d.joints[1].joint.clear(); },
     "joints[1]: joint must name a joint"},
    {"joint twice", [](DeviceConfig& d) { d.joints[3].joint = "r_elbow"; },
     "joints[3] (r_elbow): joint is also joints[2]'s"},
    {"bus unknown", [](DeviceConfig& d) { d.joints[1].bus = "leg"; },
     "joints[1] (r_shoulder_flex): bus \"leg\" is none of the buses (arm, wrist)"},
    {"node id 0", [](DeviceConfig& d) { d.joints[1].node_id = 0; },
     "joints[1] (r_shoulder_flex): node_id must be 1..127, is 0"},
    {"node id 128", [](DeviceConfig& d) { d.joints[1].node_id = 128; }, "node_id must be 1..127"},
    {"node id twice on a bus", [](DeviceConfig& d) { d.joints[2].node_id = 1; },
     "joints[2] (r_elbow): node_id 1 is also joints[0] (r_shoulder_abd)'s on bus arm"},
    {"node id the master's", [](DeviceConfig& d) { d.joints[0].node_id = 127; },
     "joints[0] (r_shoulder_abd): node_id 127 is the master's"},
    {"no joints", [](DeviceConfig& d) { d.joints.clear(); },
     "joints: 0 joints, need 1..kMaxDrives"},
    {"more joints than the loop holds",
     [](DeviceConfig& d) {
       while (d.joints.size() <= kMaxDrives) {
         DeviceJointConfig j = d.joints[3];
         j.joint = "extra" + std::to_string(d.joints.size());
         j.node_id = static_cast<std::uint8_t>(10 + d.joints.size());
         d.joints.push_back(j);
       }
       d.simulation.clear();
     },
     "joints: 9 joints, need 1..kMaxDrives = 8"},
    // ---- buses ----
    {"no buses", [](DeviceConfig& d) { d.buses.clear(); }, "buses: 0 buses, need 1..4"},
    {"five buses",
     [](DeviceConfig& d) {
       for (const char* n : {"b3", "b4", "b5"}) d.buses.push_back({.name = n, .interface = "x"});
     },
     "buses: 5 buses, need 1..4"},
    {"bus name empty", [](DeviceConfig& d) { d.buses[1].name.clear(); },
     "buses[1]: name must be non-empty"},
    {"bus name with a space", [](DeviceConfig& d) { d.buses[1].name = "my bus"; },
     "buses[1] (my bus): name must be non-empty letters"},
    {"bus name twice", [](DeviceConfig& d) { d.buses[1].name = "arm"; },
     "buses[1] (arm): name is also buses[0]'s"},
    {"no interface", [](DeviceConfig& d) { d.buses[0].interface.clear(); },
     "buses[0] (arm): interface must be given"},
    {"bitrate above 1 Mbit/s", [](DeviceConfig& d) { d.buses[0].bitrate = 2'000'000; },
     "buses[0] (arm): bitrate must be at most 1000000"},
    {"fd without a data rate", [](DeviceConfig& d) { d.buses[0].fd = true; },
     "buses[0] (arm): data_bitrate must be in [bitrate, 8000000]"},
    {"data rate without fd", [](DeviceConfig& d) { d.buses[0].data_bitrate = 5'000'000; },
     "buses[0] (arm): data_bitrate is for fd buses"},
    {"max load 0", [](DeviceConfig& d) { d.buses[1].max_load = 0.0; },
     "buses[1] (wrist): max_load must be in (0, 1]"},
    {"max load 1.5", [](DeviceConfig& d) { d.buses[1].max_load = 1.5; },
     "max_load must be in (0, 1]"},
    {"a bus without joints", [](DeviceConfig& d) { d.joints[3].bus = "arm"; },
     "buses[1] (wrist): no joint is on this bus"},
    // ---- the device's timing ----
    {"rate 0", [](DeviceConfig& d) { d.rate_hz = 0.0; }, "rate_hz must be in (0, 10000]"},
    {"rate NaN", [](DeviceConfig& d) { d.rate_hz = kNaN; }, "rate_hz"},
    {"heartbeat producer 0", [](DeviceConfig& d) { d.heartbeat_producer_ms = 0; },
     "heartbeat_producer_ms must be > 0"},
    {"heartbeat timeout short", [](DeviceConfig& d) { d.heartbeat_timeout_ms = 60.0; },
     "heartbeat_timeout_ms must exceed 1.5 x heartbeat_producer_ms (75 ms), is 60"},
    {"feedback age 0", [](DeviceConfig& d) { d.max_feedback_age_periods = 0; },
     "max_feedback_age_periods must be 1..100000"},
    {"master node 0", [](DeviceConfig& d) { d.master_node_id = 0; },
     "master_node_id must be 1..127, is 0"},
    {"reaction 9",
     [](DeviceConfig& d) { d.comm_error_reaction = static_cast<canopen::CommErrorReaction>(9); },
     "comm_error_reaction must be"},
    {"consumer timeout short", [](DeviceConfig& d) { d.consumer_timeout_ms = 15; },
     "consumer_timeout_ms must be at least 2 x master_heartbeat_ms (20 ms), is 15"},
    // ---- simulation ----
    {"simulation of an unknown joint", [](DeviceConfig& d) { d.simulation[1].joint = "r_knee"; },
     "simulation[1] (r_knee): joint \"r_knee\" is none of the joints"},
    {"simulation twice", [](DeviceConfig& d) { d.simulation[3].joint = "r_elbow"; },
     "simulation[3] (r_elbow): joint is also simulation[2]'s"},
    {"simulation missing a joint", [](DeviceConfig& d) { d.simulation.pop_back(); },
     "simulation: no entry for joints[3] (r_wrist): simulate every joint or none"},
    {"inertia 0", [](DeviceConfig& d) { d.simulation[2].inertia_kg_m2 = 0.0; },
     "simulation[2] (r_elbow): inertia_kg_m2 must be > 0"},
    {"viscous negative", [](DeviceConfig& d) { d.simulation[2].viscous_nm_s_per_rad = -0.1; },
     "simulation[2] (r_elbow): viscous_nm_s_per_rad must be in [0"},
    {"coulomb NaN", [](DeviceConfig& d) { d.simulation[2].coulomb_nm = kNaN; }, "coulomb_nm"},
    {"operator stiffness negative",
     [](DeviceConfig& d) { d.simulation[0].operator_stiffness_nm_per_rad = -1.0; },
     "simulation[0] (r_shoulder_abd): operator_stiffness_nm_per_rad"},
    {"amplitude inf", [](DeviceConfig& d) { d.simulation[0].amplitude_rad = kInf; },
     "simulation[0] (r_shoulder_abd): amplitude_rad must be finite"},
    {"drive gear negative", [](DeviceConfig& d) { d.simulation[0].drive_gear_ratio = -50.0; },
     "drive_gear_ratio"},
};

INSTANTIATE_TEST_SUITE_P(Rows, DeviceConfigRefuses, ::testing::ValuesIn(kRows));

TEST(DeviceConfig, WhatItAccepts) {
  auto ok = [](const std::function<void(DeviceConfig&)>& change, const char* what) {
    DeviceConfig d = goodDevice();
    change(d);
    const auto v = validateDeviceConfig(d);
    EXPECT_TRUE(v) << what << ": " << v.error().message;
  };
  // node ids repeat across buses: each bus is its own CANopen network
  ok([](DeviceConfig& d) { d.joints[3].node_id = 1; }, "the same node id on another bus");
  ok([](DeviceConfig& d) { d.joints[1].direction = -1; }, "direction -1");
  ok([](DeviceConfig& d) { d.joints[1].zero_offset_rad = -1.2; }, "a zero offset");
  ok([](DeviceConfig& d) { d.joints[1].rated_torque_nm = 0.0; }, "rated torque from the drive");
  ok([](DeviceConfig& d) { d.joints[1].gear_ratio = 50.5; }, "a fractional gear");
  ok([](DeviceConfig& d) { d.buses[0].bitrate = 0; }, "no bit rate (vcan)");
  ok([](DeviceConfig& d) { d.buses[0].max_load = 1.0; }, "max_load 1");
  ok(
      [](DeviceConfig& d) {
        d.buses[0].fd = true;
        d.buses[0].data_bitrate = 5'000'000;
      },
      "an FD bus with its data rate");
  ok([](DeviceConfig& d) { d.simulation.clear(); }, "no simulation (hardware)");
  ok([](DeviceConfig& d) { d.master_heartbeat_ms = 0; }, "the master's heartbeat off");
  ok(
      [](DeviceConfig& d) {
        d.buses.resize(1);
        for (DeviceJointConfig& j : d.joints) j.bus = "arm";
        d.joints[3].node_id = 4;
        while (d.joints.size() < kMaxDrives) {
          DeviceJointConfig j = d.joints[3];
          j.joint = "extra" + std::to_string(d.joints.size());
          j.node_id = static_cast<std::uint8_t>(1 + d.joints.size());
          d.joints.push_back(j);
        }
        d.simulation.clear();
      },
      "kMaxDrives joints on one bus");
}

}  // namespace
}  // namespace hc::hal
