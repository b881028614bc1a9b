// The drive's mechanics from the device file, checked against the drive at boot
// (0x6076 rated torque, 0x608F position encoder resolution, 0x6091 gear ratio):
// a mismatch refuses the boot naming node, object, file value and drive value; a
// drive without the objects leaves the file's values in use and the report says
// so; with the same gear in both, a torque profile moves the joint as the physics
// predicts (a drive geared other than the compiled-in 100 used to move 1000x
// less than predicted).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>

#include "device_rig.hpp"
#include "hc/hal/can_exo.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/simulated_exo.hpp"

namespace hc::hal {
namespace {

using test::DeviceRig;

struct Drive {
  double gear = 100.0, encoder = 4096.0, rated_nm = 0.0;  // the file's (rated 0: the drive's)
  double drive_gear = 0.0, drive_encoder = 0.0, drive_rated_nm = 0.0;  // 0: as the file
  bool objects = true;
};

DeviceConfig oneJoint(const Drive& d) {
  DeviceConfig c;
  c.name = "one";
  c.urdf = "exo4";
  c.buses.push_back({.name = "arm", .interface = "virtual", .bitrate = 0});
  DeviceJointConfig j;
  j.joint = "elbow";
  j.bus = "arm";
  j.node_id = 1;
  j.gear_ratio = d.gear;
  j.encoder_counts_per_rev = d.encoder;
  j.rated_torque_nm = d.rated_nm;
  j.torque_limit_nm = 2.0;
  c.joints.push_back(j);
  SimulatedJointConfig s;
  s.joint = "elbow";
  s.operator_stiffness_nm_per_rad = 0.0;
  s.operator_damping_nm_s_per_rad = 0.0;
  s.drive_gear_ratio = d.drive_gear;
  s.drive_encoder_counts_per_rev = d.drive_encoder;
  s.drive_rated_torque_nm = d.drive_rated_nm;
  s.drive_has_scaling_objects = d.objects;
  c.simulation.push_back(s);
  return c;
}

std::string bootError(const DeviceConfig& c, SimulatedExoOptions o = {}) {
  auto x = SimulatedExo::create(c, o);
  if (x) return "";
  return x.error().message;
}

void expectHas(const std::string& m, const std::string& needle) {
  EXPECT_NE(m.find(needle), std::string::npos) << "\"" << m << "\" lacks \"" << needle << "\"";
}

TEST(DriveScaling, GearMismatchRefusesTheBoot) {
  Drive d;
  d.drive_gear = 50.0;  // the drive's gear is 50, the file says 100
  const std::string m = bootError(oneJoint(d));
  ASSERT_FALSE(m.empty()) << "booted a drive geared 50 as 100";
  expectHas(m, "bus 'arm'");
  expectHas(m, "node 1 (elbow)");
  expectHas(m, "gear ratio 0x6091");
  expectHas(m, "the file says 100 motor revolutions per joint revolution");
  expectHas(m, "the drive 50 (50/1)");
}

TEST(DriveScaling, EncoderMismatchRefusesTheBoot) {
  Drive d;
  d.drive_encoder = 2048.0;
  const std::string m = bootError(oneJoint(d));
  ASSERT_FALSE(m.empty());
  expectHas(m, "node 1 (elbow)");
  expectHas(m, "position encoder resolution 0x608F");
  expectHas(m, "the file says 4096 increments per motor revolution");
  expectHas(m, "the drive 2048 (2048/1)");
}

TEST(DriveScaling, RatedTorqueMismatchRefusesTheBootWithinATenthOfAPercentItAccepts) {
  Drive d;
  d.rated_nm = 1.0;
  d.drive_rated_nm = 0.5;
  std::string m = bootError(oneJoint(d));
  ASSERT_FALSE(m.empty());
  expectHas(m, "node 1 (elbow)");
  expectHas(m, "rated torque 0x6076");
  expectHas(m, "the file says 1000 mN*m, the drive 500");
  d.drive_rated_nm = 1.002;  // 0.2 %
  EXPECT_FALSE(bootError(oneJoint(d)).empty());
  d.drive_rated_nm = 1.0;
  d.rated_nm = 1.0005;  // 0.05 %
  EXPECT_EQ(bootError(oneJoint(d)), "");
}

TEST(DriveScaling, TheSameMechanicsInFileAndDriveBoot) {
  Drive d;
  d.gear = d.drive_gear = 50.5;  // a fractional gear: the drive says 101/2
  d.encoder = 1000.0;
  auto x = SimulatedExo::create(oneJoint(d));
  ASSERT_TRUE(x) << x.error().message;
  const ExoDriver& drv = (*x)->exo().driver(0);
  EXPECT_TRUE(drv.identity(0).gear.on_drive);
  EXPECT_EQ(drv.identity(0).gear.num, 101u);
  EXPECT_EQ(drv.identity(0).gear.den, 2u);
  EXPECT_EQ(drv.identity(0).encoder.num, 1000u);
  EXPECT_DOUBLE_EQ(drv.drive(0).scaling.gear_ratio, 50.5);
  // rated torque 0 in the file: the drive's (1 N·m by default in the simulation)
  EXPECT_DOUBLE_EQ(drv.drive(0).scaling.rated_torque_mnm, 1000.0);
  const std::string s = (*x)->exo().describeScaling();
  expectHas(s, "bus 'arm': node 1 (elbow): encoder 1000 counts/rev (0x608F agrees)");
  expectHas(s, "gear 50.5 (0x6091 agrees)");
  expectHas(s, "rated torque 1000 mN*m (from the drive's 0x6076)");
}

TEST(DriveScaling, ADriveWithoutTheObjectsKeepsTheFilesValuesAndSaysSo) {
  Drive d;
  d.objects = false;    // no 0x608F, no 0x6091
  d.drive_gear = 50.0;  // unknowable at boot: the file's 100 is used
  auto x = SimulatedExo::create(oneJoint(d));
  ASSERT_TRUE(x) << x.error().message;
  const ExoDriver& drv = (*x)->exo().driver(0);
  EXPECT_TRUE(drv.identity(0).gear.read);
  EXPECT_FALSE(drv.identity(0).gear.on_drive);
  EXPECT_FALSE(drv.identity(0).encoder.on_drive);
  EXPECT_DOUBLE_EQ(drv.drive(0).scaling.gear_ratio, 100.0);
  const std::string s = (*x)->exo().describeScaling();
  expectHas(s, "encoder 4096 counts/rev (configured; the drive has no 0x608F)");
  expectHas(s, "gear 100 (configured; the drive has no 0x6091)");
}

TEST(DriveScaling, RatedTorqueAbsentUsesTheFilesOrRefusesWhenTheFileHasNone) {
  SimulatedExoOptions o;
  o.drive_setup = [](VirtualDriveConfig& v, std::size_t) { v.rated_torque_object = false; };
  Drive d;
  d.rated_nm = 0.8;
  auto x = SimulatedExo::create(oneJoint(d), o);
  ASSERT_TRUE(x) << x.error().message;
  EXPECT_DOUBLE_EQ((*x)->exo().driver(0).drive(0).scaling.rated_torque_mnm, 800.0);
  expectHas((*x)->exo().describeScaling(),
            "rated torque 800 mN*m (configured; the drive has no 0x6076)");
  d.rated_nm = 0.0;  // "take the drive's", and it has none
  const std::string m = bootError(oneJoint(d), o);
  expectHas(m, "node 1 (elbow): rated torque 0x6076: the drive does not have it");
  expectHas(m, "give it in the device file");
}

TEST(DriveScaling, ADriveReportingAZeroIsRefused) {
  SimulatedExoOptions o;
  o.drive_setup = [](VirtualDriveConfig& v, std::size_t) { v.gear_ratio = {7, 0}; };
  const std::string m = bootError(oneJoint({}), o);
  expectHas(m, "gear ratio 0x6091: the drive reports 7/0, which is no scaling");
}

// DriveValue::kFromDrive: the drive's value is taken, and required.
TEST(DriveScaling, FromTheDriveTakesItsValueAndNeedsTheObject) {
  for (bool objects : {true, false}) {
    Drive d;
    d.drive_gear = 50.0;
    d.drive_encoder = 1024.0;
    d.objects = objects;
    SimulatedExoOptions o;
    o.boot = false;
    auto x = SimulatedExo::create(oneJoint(d), o);
    ASSERT_TRUE(x) << x.error().message;
    ExoDriverConfig ec = exoDriverConfigFor(oneJoint(d), 0);
    ec.drives[0].gear_source = DriveValue::kFromDrive;
    ec.drives[0].encoder_source = DriveValue::kFromDrive;
    auto drv = ExoDriver::create(ec);
    ASSERT_TRUE(drv) << drv.error().message;
    std::int64_t t = (*x)->now();
    auto r = drv->boot((*x)->master(0),
                       [&] {
                         t += 100'000;
                         (*x)->poll(t);
                       },
                       [&] { return t; });
    if (objects) {
      ASSERT_TRUE(r) << r.error().message;
      EXPECT_DOUBLE_EQ(drv->drive(0).scaling.gear_ratio, 50.0);
      EXPECT_DOUBLE_EQ(drv->drive(0).scaling.counts_per_rev, 1024.0);
      expectHas(drv->describeScaling(0), "gear 50 (from the drive's 0x6091)");
    } else {
      ASSERT_FALSE(r);
      expectHas(r.error().message,
                "node 1 (elbow): position encoder resolution 0x608F: the drive does not have it");
    }
  }
}

// A constant 0.2 N·m on a joint geared 50 (encoder 2000, rated 20 mN·m: 1 per mille
// = 1 mN·m at the joint), mounted the other way round (direction -1) with a zero
// offset: the reading follows I θ̈ = τ − b θ̇ − τ_c from rest,
// θ = θ0 + v∞ (t − T (1 − e^{−t/T})), v∞ = (τ − τ_c)/b, T = I/b.
TEST(DriveScaling, ATorqueProfileMovesTheJointAsThePhysicsPredicts) {
  DeviceConfig c = oneJoint({});
  DeviceJointConfig& j = c.joints[0];
  j.gear_ratio = 50.0;
  j.encoder_counts_per_rev = 2000.0;
  j.rated_torque_nm = 0.02;
  j.direction = -1;
  j.zero_offset_rad = 0.1;
  j.torque_rate_nm_s = 5000.0;
  SimulatedJointConfig& s = c.simulation[0];
  s.inertia_kg_m2 = 0.05;
  s.viscous_nm_s_per_rad = 0.5;
  s.coulomb_nm = 0.05;
  s.initial_position_rad = 0.3;
  DeviceRig rig(c);
  ASSERT_TRUE(rig.ok());
  const VirtualDrive& drive = rig.sim->drive(0);
  EXPECT_DOUBLE_EQ(drive.config().scaling.gear_ratio, 50.0);  // the drive's gear is the file's
  ASSERT_TRUE(rig.enableAll());
  const double q0 = rig.sim->joint(0).position_rad;
  const double count_rad = 2.0 * std::numbers::pi / (2000.0 * 50.0);
  EXPECT_NEAR(q0, 0.3, count_rad);  // direction and zero offset undone
  const double tau = 0.2;
  const int n = 1000;
  for (int k = 0; k < n; ++k) ASSERT_TRUE(rig.cycle(tau).isOk());
  rig.sim->read(rig.now());
  // the torque acts from the first cycle's SYNC (half a period in), the last
  // reading is of the last cycle's SYNC: (n - 1) periods of torque
  const double t = (n - 1) * 1e-3;
  const double T = 0.05 / 0.5;
  const double v_inf = (tau - 0.05) / 0.5;
  const double q = q0 + v_inf * (t - T * (1.0 - std::exp(-t / T)));
  const double v = v_inf * (1.0 - std::exp(-t / T));
  const DeviceJointState& js = rig.sim->joint(0);
  std::printf(
      "gear 50, 0.2 N*m for %.3f s: moved %.5f rad (physics %.5f), %.5f rad/s (physics %.5f)\n", t,
      js.position_rad - q0, q - q0, js.velocity_rad_s, v);
  EXPECT_NEAR(js.position_rad, q, 0.005 * (q - q0)) << "moved " << js.position_rad - q0;
  EXPECT_NEAR(js.velocity_rad_s, v, 0.01 * v);
  EXPECT_NEAR(js.torque_nm, tau, 1e-3);                     // 0x6077 back through the same scaling
  EXPECT_NEAR(js.position_rad, drive.positionRad(), 2e-3);  // master vs the drive's truth
  // on the bus: the drive got -200 per mille (the drive's sense is the joint's reversed)
  EXPECT_EQ(rig.at(0, rig.next() - 1).rpdo[0].torque, -200);
}

}  // namespace
}  // namespace hc::hal
