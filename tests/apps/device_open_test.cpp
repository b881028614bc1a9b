// The device a device file describes, opened (hc/app/device_open.hpp): the shipped
// sim-exo4 as simulated drives in-process (booted on a simulated clock, its joints
// by their URDF names, enabled), and a file of SocketCAN buses refused here, where
// the kernel has no CAN, naming the bus (the SocketCAN path runs in the VM: hc-exo
// --device in tests/hal/exo_socketcan_test.cpp).

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "hc/app/device_file.hpp"
#include "hc/app/device_open.hpp"

namespace hc::app {
namespace {

std::string shipped(const std::string& name) {
  return std::string(HC_SOURCE_DIR) + "/apps/devices/" + name;
}

TEST(DeviceOpen, SimulationSectionOpensSimulatedDrives) {
  auto d = loadDeviceFile(shipped("sim-exo4.yaml"));
  ASSERT_TRUE(d) << d.error().message;
  std::int64_t t = 1'000'000'000;
  DeviceOpenOptions o;
  o.now = [&] { return t; };
  o.advance = [&](std::int64_t dt) { t += dt; };
  int built = 0;
  o.drive_setup = [&](hal::VirtualDriveConfig&, std::size_t) { ++built; };
  auto x = OpenedDevice::open(*d, o);
  ASSERT_TRUE(x) << x.error().message;
  OpenedDevice& dev = **x;
  EXPECT_TRUE(dev.simulated());
  ASSERT_NE(dev.simulation(), nullptr);
  EXPECT_EQ(built, 4);
  EXPECT_TRUE(dev.device().inSafeState()) << "not booted yet";
  ASSERT_TRUE(dev.boot());
  EXPECT_GT(t, 1'000'000'000) << "the boot ran on the given clock";
  EXPECT_FALSE(dev.device().inSafeState()) << dev.device().describeSafeState();
  ASSERT_EQ(dev.device().jointCount(), 4u);
  EXPECT_EQ(dev.device().jointName(3), "exo_elbow");
  EXPECT_EQ(&dev.exo(), &dev.simulation()->exo());
  EXPECT_EQ(dev.exo().busCount(), 1u);
  EXPECT_TRUE(dev.device().requestEnable(t).isOk());
}

TEST(DeviceOpen, SocketCanBusesWithoutCanNameTheBus) {
  auto d = loadDeviceFile(shipped("vcan-exo4.yaml"));
  ASSERT_TRUE(d) << d.error().message;
  d->buses[0].interface = "hcnosuchcan0";  // absent everywhere, with or without CAN
  auto x = OpenedDevice::open(*d);
  ASSERT_FALSE(x);
  EXPECT_NE(x.error().message.find("bus 'arm'"), std::string::npos) << x.error().message;
}

}  // namespace
}  // namespace hc::app
