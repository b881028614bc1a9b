// hal::SimulatedExo: a HapticDevice from a DeviceConfig's simulation section —
// the scripted operator moves the joints (the master reads it), the joints start
// where the operator's arm is, the clock is its own or the caller's, and what it
// refuses.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <string>

#include "device_rig.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"

namespace hc::hal {
namespace {

using test::DeviceRig;

// two joints on two buses, each pulled by a scripted operator arm
DeviceConfig operatorDevice() {
  DeviceConfig d;
  d.name = "op";
  d.urdf = "exo4";
  d.buses.push_back({.name = "a", .interface = "virtual", .bitrate = 0});
  d.buses.push_back({.name = "b", .interface = "virtual", .bitrate = 0});
  for (int i = 0; i < 2; ++i) {
    DeviceJointConfig j;
    j.joint = i == 0 ? "shoulder" : "elbow";
    j.bus = i == 0 ? "a" : "b";
    j.node_id = 5;
    j.gear_ratio = 80.0;
    j.encoder_counts_per_rev = 4096.0;
    j.direction = i == 0 ? 1 : -1;
    j.zero_offset_rad = 0.25 * i;
    d.joints.push_back(j);
    SimulatedJointConfig s;
    s.joint = j.joint;
    s.inertia_kg_m2 = 0.1;
    s.viscous_nm_s_per_rad = 0.2;
    s.coulomb_nm = 0.05;
    s.operator_stiffness_nm_per_rad = 60.0;
    s.operator_damping_nm_s_per_rad = 4.0;
    s.offset_rad = 0.3 + 0.2 * i;
    s.amplitude_rad = 0.4;
    s.frequency_hz = 0.5;
    s.phase_rad = 0.5 * i;
    d.simulation.push_back(s);
  }
  return d;
}

TEST(SimulatedExo, TheScriptedOperatorMovesTheJointsAndTheMasterReadsIt) {
  const DeviceConfig d = operatorDevice();
  SimulatedExoOptions o;
  o.enable = true;
  DeviceRig rig(d, o);
  ASSERT_TRUE(rig.ok());
  SimulatedExo& x = *rig.sim;
  ASSERT_EQ(x.busCount(), 2u);
  EXPECT_EQ(x.findBus("b"), std::optional<std::size_t>(1));
  EXPECT_FALSE(x.findBus("c"));
  // the joints start where the arm is at t = 0
  EXPECT_DOUBLE_EQ(x.initialPositionRad(0), 0.3);
  EXPECT_DOUBLE_EQ(x.initialPositionRad(1), 0.5 + 0.4 * std::sin(0.5));
  double max_err = 0.0, min_q = 1e9, max_q = -1e9;
  for (int k = 0; k < 3000; ++k) {
    ASSERT_TRUE(rig.cycle(0.0).isOk());  // no torque: the operator alone
    if (k < 500) continue;
    for (std::size_t i = 0; i < 2; ++i) {
      const VirtualDrive& v = x.drive(i);
      // what the master read (last SYNC) against the drive's own joint angle now
      max_err = std::max(max_err, std::fabs(x.joint(i).position_rad - v.positionRad()));
    }
    min_q = std::min(min_q, x.joint(1).position_rad);
    max_q = std::max(max_q, x.joint(1).position_rad);
  }
  EXPECT_TRUE(x.allEnabled());
  EXPECT_LT(max_err, 5e-3);  // half a period of motion at most (0.4 rad x π rad/s x 0.5 ms)
  // the elbow swings about its offset 0.5 with nearly the arm's amplitude (K = 60 N·m/rad)
  EXPECT_NEAR(0.5 * (min_q + max_q), 0.5, 0.05);
  EXPECT_GT(max_q - min_q, 2 * 0.3);
  EXPECT_LT(max_q - min_q, 2 * 0.45);
  // the operator's torque acts on the drive's joint, not the master's command
  EXPECT_EQ(x.joint(1).commanded_nm, 0.0);
  EXPECT_NE(x.drive(1).operatorTorqueNm(), 0.0);
}

TEST(SimulatedExo, ItsOwnClockOrTheCallers) {
  const DeviceConfig d = operatorDevice();
  SimulatedExoOptions own;
  own.start_ns = 7'000'000'000;
  auto a = SimulatedExo::create(d, own);
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_GT((*a)->now(), own.start_ns);  // the boot took simulated time
  EXPECT_LT((*a)->now(), own.start_ns + 2'000'000'000);
  EXPECT_EQ((*a)->bus(0).now(), (*a)->now());
  EXPECT_EQ((*a)->bus(1).now(), (*a)->now());

  std::int64_t t = 3'000'000'000;
  SimulatedExoOptions theirs;
  theirs.now = [&t] { return t; };
  theirs.advance = [&t](std::int64_t dt) { t += dt; };
  theirs.boot_step_ns = 50'000;
  auto b = SimulatedExo::create(d, theirs);
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_GT(t, 3'000'000'000);  // their clock moved through the boot
  EXPECT_EQ((*b)->now(), t);
  EXPECT_FALSE((*b)->inSafeState());
  EXPECT_FALSE((*b)->allEnabled());  // enable is the caller's unless asked
}

TEST(SimulatedExo, UnbootedUntilAskedAndEnabledWhenAsked) {
  SimulatedExoOptions o;
  o.boot = false;
  o.enable = true;
  auto x = SimulatedExo::create(operatorDevice(), o);
  ASSERT_TRUE(x) << x.error().message;
  EXPECT_TRUE((*x)->inSafeState());
  EXPECT_EQ((*x)->safeReason(), SafeReason::kNotBooted);
  EXPECT_FALSE((*x)->requestEnable((*x)->now()).isOk());
  ASSERT_TRUE((*x)->boot());
  EXPECT_FALSE((*x)->inSafeState());
}

TEST(SimulatedExo, Refuses) {
  DeviceConfig d = operatorDevice();
  d.simulation.clear();
  auto none = SimulatedExo::create(d);
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message.find("simulation: no entries"), std::string::npos)
      << none.error().message;
  d = operatorDevice();
  d.simulation[1].inertia_kg_m2 = -1.0;
  auto bad = SimulatedExo::create(d);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("simulation[1] (elbow): inertia_kg_m2"), std::string::npos)
      << bad.error().message;
  auto x = SimulatedExo::create(operatorDevice());
  ASSERT_TRUE(x);
  EXPECT_FALSE((*x)->attachSniffer(2));
  EXPECT_TRUE((*x)->attachSniffer(1, "second"));
  EXPECT_FALSE((*x)->attachSniffer(1, "second"));  // names are unique on a bus
}

// The drive of each joint as the file says (node, gear, encoder, direction, zero
// offset, rated torque) and the simulation entry's mechanics.
TEST(SimulatedExo, VirtualDriveConfigForTakesTheJointsAndTheSimulationsValues) {
  const DeviceConfig d = operatorDevice();
  const VirtualDriveConfig v = virtualDriveConfigFor(d.joints[1], d.simulation[1]);
  EXPECT_EQ(v.node_id, 5);
  EXPECT_DOUBLE_EQ(v.scaling.gear_ratio, 80.0);
  EXPECT_EQ(v.scaling.direction, -1);
  EXPECT_DOUBLE_EQ(v.scaling.zero_offset_rad, 0.25);
  EXPECT_DOUBLE_EQ(v.scaling.rated_torque_mnm, 1000.0);  // the file says 0: 1 N·m
  EXPECT_DOUBLE_EQ(v.physics.inertia_kg_m2, 0.1);
  EXPECT_DOUBLE_EQ(v.physics.coulomb_nm, 0.05);
  EXPECT_DOUBLE_EQ(v.operator_arm.stiffness_nm_per_rad, 60.0);
  EXPECT_DOUBLE_EQ(v.operator_arm.offset_rad, 0.5);
  SimulatedJointConfig other = d.simulation[1];
  other.drive_gear_ratio = 50.0;
  other.drive_rated_torque_nm = 0.25;
  other.drive_has_scaling_objects = false;
  const VirtualDriveConfig w = virtualDriveConfigFor(d.joints[1], other);
  EXPECT_DOUBLE_EQ(w.scaling.gear_ratio, 50.0);
  EXPECT_DOUBLE_EQ(w.scaling.rated_torque_mnm, 250.0);
  EXPECT_FALSE(w.gear_ratio_object);
  EXPECT_FALSE(w.encoder_resolution_object);
  EXPECT_EQ(validateDriveConfig(w), nullptr);
}

}  // namespace
}  // namespace hc::hal
