// Tests of the device file (apps/common/include/hc/app/device_file.hpp,
// apps/DEVICES.md): every shipped file loads, validates and builds its device
// (the simulated one boots, the CAN ones fit their bus budgets); sim-exo4 is
// hc-couple's simulated exoskeleton; every key lands in its field and the
// defaults are the header's; every error names the file, the line and the field,
// those hal::validateDeviceConfig finds included.

#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "hc/app/device_file.hpp"
#include "hc/app/file.hpp"
#include "hc/hal/can_exo.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/hal/virtual_bus.hpp"

namespace hc::app {
namespace {

const std::string kDevicesDir = HC_DEVICES_DIR;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::string errorOf(const std::string& yaml, const std::string& source = "dev.yaml") {
  Expected<hal::DeviceConfig> d = loadDeviceString(yaml, source);
  EXPECT_FALSE(d) << "loaded, expected an error:\n" << yaml;
  if (d) return {};
  EXPECT_EQ(d.error().code, StatusCode::kInvalidArgument) << d.error().message;
  return d.error().message;
}

/// The message names "dev.yaml:<line>: ", `field` and says `what`.
void expectError(const std::string& yaml, int line, const std::string& field,
                 const std::string& what) {
  const std::string msg = errorOf(yaml);
  const std::string where = "dev.yaml:" + std::to_string(line) + ": ";
  EXPECT_TRUE(contains(msg, where)) << "want '" << where << "' in: " << msg;
  EXPECT_TRUE(contains(msg, field)) << "want '" << field << "' in: " << msg;
  EXPECT_TRUE(contains(msg, what)) << "want '" << what << "' in: " << msg;
}

// A valid minimal device: 9 lines, one joint on one bus.
const std::string kMinimal =
    "urdf: exo4\n"                         // 1
    "buses:\n"                             // 2
    "  - name: arm\n"                      // 3
    "    interface: vcan0\n"               // 4
    "joints:\n"                            // 5
    "  - joint: exo_elbow\n"               // 6
    "    bus: arm\n"                       // 7
    "    node_id: 4\n"                     // 8
    "    gear_ratio: 100\n"                // 9
    "    encoder_counts_per_rev: 4096\n";  // 10

/// One in-process port per bus, standing in for the SocketCAN interfaces.
struct Ports {
  std::vector<std::unique_ptr<hal::VirtualBus>> buses;
  std::vector<hal::BusTransport> transports;
};

Ports portsFor(const hal::DeviceConfig& c) {
  Ports p;
  for (const hal::DeviceBusConfig& b : c.buses) {
    auto bus = hal::VirtualBus::create({});
    EXPECT_TRUE(bus) << bus.error().message;
    auto port = (*bus)->attach("master");
    EXPECT_TRUE(port) << port.error().message;
    p.transports.push_back({b.name, *port});
    p.buses.push_back(std::move(*bus));
  }
  return p;
}

// ---- the shipped files ----

TEST(DeviceFile, EveryShippedFileLoadsAndValidates) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kDevicesDir)) {
    if (entry.path().extension() != ".yaml") continue;
    ++n;
    Expected<hal::DeviceConfig> d = loadDeviceFile(entry.path().string());
    ASSERT_TRUE(d) << d.error().message;
    EXPECT_TRUE(hal::validateDeviceConfig(*d)) << entry.path();
    EXPECT_EQ(d->name, entry.path().stem().string());
    EXPECT_EQ(d->urdf, kShippedExoModel);
    EXPECT_EQ(d->joints.size(), 4u) << entry.path();
  }
  EXPECT_EQ(n, 3);
}

// hc-couple's scripted operator (apps/hc_couple/couple.cpp kScript) and mechanics.
TEST(DeviceFile, SimExo4IsHcCouplesSimulatedExoskeleton) {
  Expected<hal::DeviceConfig> d = loadDeviceFile(kDevicesDir + "/sim-exo4.yaml");
  ASSERT_TRUE(d) << d.error().message;
  ASSERT_EQ(d->buses.size(), 1u);
  EXPECT_EQ(d->buses[0].interface, "virtual");
  EXPECT_EQ(d->rate_hz, 1000.0);
  struct Script {
    const char* joint;
    double offset, amplitude, frequency_hz, phase, inertia;
  };
  const Script script[] = {{"exo_shoulder_abduction", 0.35, 0.20, 0.21, 0.0, 0.15},
                           {"exo_shoulder_flexion", 0.50, 0.40, 0.17, 1.0, 0.15},
                           {"exo_shoulder_rotation", 0.00, 0.30, 0.29, 2.0, 0.15},
                           {"exo_elbow", 1.00, 0.45, 0.23, 0.5, 0.05}};
  ASSERT_EQ(d->simulation.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    const hal::SimulatedJointConfig& s = d->simulation[i];
    EXPECT_EQ(s.joint, script[i].joint);
    EXPECT_EQ(d->joints[i].joint, script[i].joint);
    EXPECT_EQ(d->joints[i].node_id, i + 1);
    EXPECT_DOUBLE_EQ(d->joints[i].torque_limit_nm, 8.0);
    EXPECT_DOUBLE_EQ(s.offset_rad, script[i].offset);
    EXPECT_DOUBLE_EQ(s.amplitude_rad, script[i].amplitude);
    EXPECT_DOUBLE_EQ(s.frequency_hz, script[i].frequency_hz);
    EXPECT_DOUBLE_EQ(s.phase_rad, script[i].phase);
    EXPECT_DOUBLE_EQ(s.inertia_kg_m2, script[i].inertia);
    EXPECT_DOUBLE_EQ(s.operator_stiffness_nm_per_rad, 40.0);
    EXPECT_DOUBLE_EQ(s.operator_damping_nm_s_per_rad, 2.0);
  }
}

TEST(DeviceFile, SimExo4BootsAsASimulatedExoskeleton) {
  Expected<hal::DeviceConfig> d = loadDeviceFile(kDevicesDir + "/sim-exo4.yaml");
  ASSERT_TRUE(d) << d.error().message;
  hal::SimulatedExoOptions o;
  o.enable = true;
  auto x = hal::SimulatedExo::create(*d, o);
  ASSERT_TRUE(x) << x.error().message;
  EXPECT_EQ((*x)->jointCount(), 4u);
  EXPECT_EQ((*x)->jointName(3), "exo_elbow");
  EXPECT_FALSE((*x)->inSafeState()) << (*x)->describeSafeState();
  // the elbow starts where the operator's arm is at t = 0: 1.0 + 0.45 sin(0.5)
  EXPECT_NEAR((*x)->initialPositionRad(3), 1.0 + 0.45 * std::sin(0.5), 1e-12);
}

TEST(DeviceFile, CanFilesFitTheirBusBudgets) {
  for (const char* file : {"exo4-can.yaml", "vcan-exo4.yaml"}) {
    Expected<hal::DeviceConfig> d = loadDeviceFile(kDevicesDir + "/" + file);
    ASSERT_TRUE(d) << d.error().message;
    Ports p = portsFor(*d);
    auto exo = hal::CanExo::create(*d, p.transports);
    ASSERT_TRUE(exo) << file << ": " << exo.error().message;
    for (std::size_t b = 0; b < exo->busCount(); ++b) {
      EXPECT_LE(exo->driver(b).busLoadWorst(), d->buses[b].max_load) << file << " bus " << b;
    }
  }
  // exo4-can.yaml's comment: two buses of two drives fit at 900 Hz, not at 1 kHz
  Expected<hal::DeviceConfig> d = loadDeviceFile(kDevicesDir + "/exo4-can.yaml");
  ASSERT_TRUE(d) << d.error().message;
  ASSERT_EQ(d->buses.size(), 2u);
  EXPECT_EQ(d->buses[0].interface, "can0");
  EXPECT_EQ(d->buses[1].interface, "can1");
  EXPECT_EQ(d->buses[0].bitrate, 1'000'000u);
  {
    Ports p = portsFor(*d);
    auto exo = hal::CanExo::create(*d, p.transports);
    ASSERT_TRUE(exo) << exo.error().message;
    for (std::size_t b = 0; b < 2; ++b) {
      const double load = exo->driver(b).busLoadWorst();
      EXPECT_GT(load, 0.60) << b;  // 63.7 % + the master's heartbeat
      EXPECT_LT(load, 0.66) << b;
    }
  }
  d->rate_hz = 1000.0;
  Ports p = portsFor(*d);
  auto at_1khz = hal::CanExo::create(*d, p.transports);
  ASSERT_FALSE(at_1khz);
  EXPECT_TRUE(contains(at_1khz.error().message, "shoulder")) << at_1khz.error().message;
}

// The budget is checked when the file is read too, named at the bus.
TEST(DeviceFileErrors, BusBudgetIsNamedAtTheBus) {
  auto text = readFile(kDevicesDir + "/exo4-can.yaml");
  ASSERT_TRUE(text) << text.error().message;
  std::string yaml = *text;
  const std::size_t at = yaml.find("rate_hz: 900");
  ASSERT_NE(at, std::string::npos);
  yaml.replace(at, 12, "rate_hz: 1000");
  const std::string msg = errorOf(yaml, "exo4-can.yaml");
  EXPECT_TRUE(contains(msg, "exo4-can.yaml:24: buses[0]: bus 'shoulder' (can0): ")) << msg;
  EXPECT_TRUE(contains(msg, "70.8 % (worst case) > 70 %")) << msg;
  // vcan and the in-process bus have no bit rate: nothing to check
  yaml = kMinimal + "rate_hz: 10000\n";
  EXPECT_FALSE(loadDeviceString(yaml)) << "1 Mbit/s by default";
  yaml.replace(yaml.find("interface: vcan0"), 16, "interface: vcan0\n    bitrate: 0");
  Expected<hal::DeviceConfig> none = loadDeviceString(yaml);
  EXPECT_TRUE(none) << none.error().message;
}

// ---- every key, the defaults ----

TEST(DeviceFile, DefaultsAreTheHeaders) {
  Expected<hal::DeviceConfig> d = loadDeviceString(kMinimal, "dev.yaml");
  ASSERT_TRUE(d) << d.error().message;
  const hal::DeviceConfig c;
  const hal::DeviceBusConfig b;
  const hal::DeviceJointConfig j;
  EXPECT_EQ(d->name, "dev");
  EXPECT_EQ(d->hand_frame, c.hand_frame);
  EXPECT_EQ(d->rate_hz, c.rate_hz);
  EXPECT_EQ(d->heartbeat_producer_ms, c.heartbeat_producer_ms);
  EXPECT_EQ(d->heartbeat_timeout_ms, c.heartbeat_timeout_ms);
  EXPECT_EQ(d->max_feedback_age_periods, c.max_feedback_age_periods);
  EXPECT_EQ(d->master_node_id, c.master_node_id);
  EXPECT_EQ(d->master_heartbeat_ms, c.master_heartbeat_ms);
  EXPECT_EQ(d->consumer_timeout_ms, c.consumer_timeout_ms);
  EXPECT_EQ(d->comm_error_reaction, c.comm_error_reaction);
  EXPECT_TRUE(d->simulation.empty());
  ASSERT_EQ(d->buses.size(), 1u);
  EXPECT_EQ(d->buses[0].bitrate, b.bitrate);
  EXPECT_EQ(d->buses[0].fd, b.fd);
  EXPECT_EQ(d->buses[0].data_bitrate, b.data_bitrate);
  EXPECT_EQ(d->buses[0].max_load, b.max_load);
  ASSERT_EQ(d->joints.size(), 1u);
  EXPECT_EQ(d->joints[0].velocity_counts_per_s, j.velocity_counts_per_s);
  EXPECT_EQ(d->joints[0].direction, j.direction);
  EXPECT_EQ(d->joints[0].zero_offset_rad, j.zero_offset_rad);
  EXPECT_EQ(d->joints[0].rated_torque_nm, j.rated_torque_nm);
  EXPECT_EQ(d->joints[0].torque_limit_nm, j.torque_limit_nm);
  EXPECT_EQ(d->joints[0].torque_rate_nm_s, j.torque_rate_nm_s);
  const hal::SimulatedJointConfig s;
  Expected<hal::DeviceConfig> sim =
      loadDeviceString(kMinimal + "simulation:\n  - joint: exo_elbow\n", "dev.yaml");
  ASSERT_TRUE(sim) << sim.error().message;
  ASSERT_EQ(sim->simulation.size(), 1u);
  const hal::SimulatedJointConfig& t = sim->simulation[0];
  EXPECT_EQ(t.inertia_kg_m2, s.inertia_kg_m2);
  EXPECT_EQ(t.viscous_nm_s_per_rad, s.viscous_nm_s_per_rad);
  EXPECT_EQ(t.coulomb_nm, s.coulomb_nm);
  EXPECT_EQ(t.operator_stiffness_nm_per_rad, s.operator_stiffness_nm_per_rad);
  EXPECT_EQ(t.operator_damping_nm_s_per_rad, s.operator_damping_nm_s_per_rad);
  EXPECT_EQ(t.drive_has_scaling_objects, s.drive_has_scaling_objects);
}

TEST(DeviceFile, EveryKeyLandsInItsField) {
  const std::string yaml =
      "name: left-arm\n"
      "urdf: exo4\n"
      "hand_frame: exo_wrist\n"
      "rate_hz: 800\n"
      "buses:\n"
      "  - {name: a, interface: can0, bitrate: 800000, fd: true, data_bitrate: 2000000,\n"
      "     max_load: 0.6}\n"
      "  - {name: b, interface: can1}\n"
      "joints:\n"
      "  - {joint: j1, bus: a, node_id: 5, gear_ratio: 120.5, encoder_counts_per_rev: 65536,\n"
      "     velocity_counts_per_s: 0.1, direction: -1, zero_offset_rad: 0.25,\n"
      "     rated_torque_nm: 0.8, torque_limit_nm: 3, torque_rate_nm_s: 500}\n"
      "  - {joint: j2, bus: b, node_id: 5, gear_ratio: 50, encoder_counts_per_rev: 1000}\n"
      "heartbeat_producer_ms: 20\n"
      "heartbeat_timeout_ms: 90\n"
      "max_feedback_age_periods: 7\n"
      "master_node_id: 100\n"
      "master_heartbeat_ms: 5\n"
      "consumer_timeout_ms: 40\n"
      "comm_error_reaction: disable_voltage\n"
      "simulation:\n"
      "  - {joint: j1, inertia_kg_m2: 0.2, viscous_nm_s_per_rad: 0.3, coulomb_nm: 0.1,\n"
      "     initial_position_rad: 0.4, operator_stiffness_nm_per_rad: 30,\n"
      "     operator_damping_nm_s_per_rad: 1.5, offset_rad: 0.1, amplitude_rad: 0.2,\n"
      "     frequency_hz: 0.3, phase_rad: 0.4, drive_gear_ratio: 121,\n"
      "     drive_encoder_counts_per_rev: 4096, drive_rated_torque_nm: 0.9,\n"
      "     drive_has_scaling_objects: false}\n"
      "  - {joint: j2}\n";
  Expected<hal::DeviceConfig> d = loadDeviceString(yaml, "dev.yaml");
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->name, "left-arm");
  EXPECT_EQ(d->hand_frame, "exo_wrist");
  EXPECT_EQ(d->rate_hz, 800.0);
  ASSERT_EQ(d->buses.size(), 2u);
  const hal::DeviceBusConfig& a = d->buses[0];
  EXPECT_EQ(a.name, "a");
  EXPECT_EQ(a.interface, "can0");
  EXPECT_EQ(a.bitrate, 800'000u);
  EXPECT_TRUE(a.fd);
  EXPECT_EQ(a.data_bitrate, 2'000'000u);
  EXPECT_EQ(a.max_load, 0.6);
  EXPECT_EQ(d->buses[1].interface, "can1");
  ASSERT_EQ(d->joints.size(), 2u);
  const hal::DeviceJointConfig& j = d->joints[0];
  EXPECT_EQ(j.joint, "j1");
  EXPECT_EQ(j.bus, "a");
  EXPECT_EQ(j.node_id, 5);
  EXPECT_EQ(j.gear_ratio, 120.5);
  EXPECT_EQ(j.encoder_counts_per_rev, 65536.0);
  EXPECT_EQ(j.velocity_counts_per_s, 0.1);
  EXPECT_EQ(j.direction, -1);
  EXPECT_EQ(j.zero_offset_rad, 0.25);
  EXPECT_EQ(j.rated_torque_nm, 0.8);
  EXPECT_EQ(j.torque_limit_nm, 3.0);
  EXPECT_EQ(j.torque_rate_nm_s, 500.0);
  EXPECT_EQ(d->joints[1].bus, "b");
  EXPECT_EQ(d->heartbeat_producer_ms, 20);
  EXPECT_EQ(d->heartbeat_timeout_ms, 90.0);
  EXPECT_EQ(d->max_feedback_age_periods, 7u);
  EXPECT_EQ(d->master_node_id, 100);
  EXPECT_EQ(d->master_heartbeat_ms, 5);
  EXPECT_EQ(d->consumer_timeout_ms, 40);
  EXPECT_EQ(d->comm_error_reaction, hal::canopen::CommErrorReaction::kDisableVoltage);
  ASSERT_EQ(d->simulation.size(), 2u);
  const hal::SimulatedJointConfig& s = d->simulation[0];
  EXPECT_EQ(s.joint, "j1");
  EXPECT_EQ(s.inertia_kg_m2, 0.2);
  EXPECT_EQ(s.viscous_nm_s_per_rad, 0.3);
  EXPECT_EQ(s.coulomb_nm, 0.1);
  EXPECT_EQ(s.initial_position_rad, 0.4);
  EXPECT_EQ(s.operator_stiffness_nm_per_rad, 30.0);
  EXPECT_EQ(s.operator_damping_nm_s_per_rad, 1.5);
  EXPECT_EQ(s.offset_rad, 0.1);
  EXPECT_EQ(s.amplitude_rad, 0.2);
  EXPECT_EQ(s.frequency_hz, 0.3);
  EXPECT_EQ(s.phase_rad, 0.4);
  EXPECT_EQ(s.drive_gear_ratio, 121.0);
  EXPECT_EQ(s.drive_encoder_counts_per_rev, 4096.0);
  EXPECT_EQ(s.drive_rated_torque_nm, 0.9);
  EXPECT_FALSE(s.drive_has_scaling_objects);
  for (const char* r : {"quick_stop", "fault_signal", "no_action"}) {
    EXPECT_TRUE(loadDeviceString(kMinimal + "comm_error_reaction: " + r + "\n")) << r;
  }
}

TEST(DeviceFile, UrdfIsResolvedAgainstTheFilesDirectory) {
  auto tmp = TempDir::create("hc-device-test-");
  ASSERT_TRUE(tmp) << tmp.error().message;
  ASSERT_TRUE(writeFile(tmp->file("arm.urdf"), "<robot name='x'/>\n"));
  std::string yaml = kMinimal;
  yaml.replace(0, std::string("urdf: exo4").size(), "urdf: arm.urdf");
  ASSERT_TRUE(writeFile(tmp->file("dev.yaml"), yaml));
  Expected<hal::DeviceConfig> d = loadDeviceFile(tmp->file("dev.yaml"));
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->urdf, tmp->file("arm.urdf"));
  // from a string: against the current directory, where it is not
  const std::string msg = errorOf(yaml);
  EXPECT_TRUE(contains(msg, "dev.yaml:1: urdf: 'arm.urdf' is not a file")) << msg;
  EXPECT_TRUE(contains(msg, "'exo4' names the shipped")) << msg;
}

// ---- bad files: the file, the line, the field ----

TEST(DeviceFileErrors, NameTheLineAndTheField) {
  expectError(kMinimal + "rate: 1000\n", 11, "rate", "unknown key 'rate' (allowed here: name");
  expectError(kMinimal + "rate_hz: fast\n", 11, "rate_hz", "expected a number, got 'fast'");
  expectError(kMinimal + "rate_hz: !!str 1000\n", 11, "rate_hz", "tagged !!str");
  expectError(kMinimal + "rate_hz: \"1000\"\n", 11, "rate_hz", "the quoted string");
  expectError(kMinimal + "rate_hz: .inf\n", 11, "rate_hz", "must be a finite number");
  expectError(kMinimal + "rate_hz: 1000\nrate_hz: 500\n", 12, "rate_hz",
              "given twice (first on line 11)");
  expectError(kMinimal + "master_node_id: 128\n", 11, "master_node_id", "must be in [1, 127]");
  expectError(kMinimal + "master_heartbeat_ms: 70000\n", 11, "master_heartbeat_ms",
              "must be in [0, 65535]");
  expectError(kMinimal + "max_feedback_age_periods: 2.5\n", 11, "max_feedback_age_periods",
              "expected an integer");
  expectError(kMinimal + "comm_error_reaction: stop\n", 11, "comm_error_reaction",
              "must be one of quick_stop, disable_voltage, fault_signal, no_action");
  expectError(kMinimal + "simulation:\n  - {joint: exo_elbow, mass: 2}\n", 12, "simulation[0]",
              "unknown key 'mass'");
  expectError(kMinimal + "simulation:\n  - {joint: exo_elbow, drive_has_scaling_objects: 2}\n", 12,
              "simulation[0].drive_has_scaling_objects", "expected true or false");
  std::string yaml = kMinimal;
  yaml.replace(yaml.find("node_id: 4"), 10, "node_id: 0");
  expectError(yaml, 8, "joints[0].node_id", "must be in [1, 127], got 0");
  yaml = kMinimal;
  yaml.replace(yaml.find("    gear_ratio: 100\n"), 20, "");
  expectError(yaml, 6, "joints[0].gear_ratio", "required but missing");
  yaml = kMinimal;
  yaml.replace(yaml.find("interface: vcan0"), 16, "interface: \"can 0\"");
  expectError(yaml, 4, "buses[0].interface", "white space");
  yaml = kMinimal;
  yaml.replace(yaml.find("interface: vcan0"), 16, "interface: a-very-long-interface");
  expectError(yaml, 4, "buses[0].interface", "longer than 15 characters");
  expectError(kMinimal + "    direction: 0\n", 11, "joints[0].direction", "must be 1 or -1");
  expectError("urdf: exo4\nbuses: []\njoints: []\n", 2, "buses", "needs at least one bus");
  expectError("urdf: exo4\nbuses: {name: arm}\n", 2, "buses", "expected a list, got a map");
  expectError("buses: []\n", 1, "urdf", "required but missing");
  std::string five = "urdf: exo4\nbuses:\n";
  for (int i = 0; i < 5; ++i) five += "  - {name: b" + std::to_string(i) + ", interface: can0}\n";
  expectError(five + "joints: []\n", 3, "buses", "at most 4 buses, got 5");
}

// What hal::validateDeviceConfig refuses is named at the line of its field.
TEST(DeviceFileErrors, ValidationIsNamedAtItsLine) {
  std::string yaml = kMinimal;
  yaml.replace(yaml.find("gear_ratio: 100"), 15, "gear_ratio: -3");
  std::string msg = errorOf(yaml);
  EXPECT_TRUE(contains(msg, "dev.yaml:9: joints[0] (exo_elbow): gear_ratio must be > 0")) << msg;
  yaml = kMinimal;
  yaml.replace(yaml.find("bus: arm"), 8, "bus: leg");
  msg = errorOf(yaml);
  EXPECT_TRUE(contains(msg, "dev.yaml:7: joints[0] (exo_elbow): bus \"leg\" is none of the buses"))
      << msg;
  msg = errorOf(kMinimal + "rate_hz: 20000\n");
  EXPECT_TRUE(contains(msg, "dev.yaml:11: rate_hz")) << msg;
  EXPECT_TRUE(contains(msg, "10000")) << msg;
  msg = errorOf(kMinimal +
                "  - {joint: exo_elbow, bus: arm, node_id: 3, gear_ratio: 1,\n"
                "     encoder_counts_per_rev: 1}\n");
  EXPECT_TRUE(contains(msg, "dev.yaml:11: joints[1] (exo_elbow): joint is also joints[0]'s"))
      << msg;
  msg = errorOf(kMinimal + "simulation:\n  - {joint: exo_elbow, inertia_kg_m2: 0}\n");
  EXPECT_TRUE(contains(msg, "dev.yaml:12: simulation[0] (exo_elbow): inertia_kg_m2 must be > 0"))
      << msg;
  // a field left at its default has no line: the file is named
  msg = errorOf(kMinimal + "master_heartbeat_ms: 40\n");
  EXPECT_TRUE(contains(msg, "dev.yaml: consumer_timeout_ms")) << msg;
  EXPECT_TRUE(contains(msg, "2 x master_heartbeat_ms")) << msg;
  msg = errorOf(kMinimal + "master_heartbeat_ms: 40\nconsumer_timeout_ms: 60\n");
  EXPECT_TRUE(contains(msg, "dev.yaml:12: consumer_timeout_ms")) << msg;
}

TEST(DeviceFileErrors, DocumentsAndFiles) {
  std::string msg = errorOf(kMinimal + "---\nurdf: exo4\n");
  EXPECT_TRUE(contains(msg, "dev.yaml:11: a second YAML document: a device file holds one")) << msg;
  msg = errorOf("");
  EXPECT_TRUE(contains(msg, "dev.yaml: the device file is empty")) << msg;
  msg = errorOf("urdf: [exo4\n");
  EXPECT_TRUE(contains(msg, "YAML syntax error")) << msg;
  std::string deep = "urdf: exo4\nx: ";
  for (int i = 0; i < 40; ++i) deep += "[";
  for (int i = 0; i < 40; ++i) deep += "]";
  msg = errorOf(deep + "\n");
  EXPECT_TRUE(contains(msg, "nested deeper than 32 levels")) << msg;
  EXPECT_TRUE(contains(msg, "a device needs about 4")) << msg;
  Expected<hal::DeviceConfig> d = loadDeviceFile("/no/such/device.yaml");
  ASSERT_FALSE(d);
  EXPECT_TRUE(contains(d.error().message, "device file: cannot read '/no/such/device.yaml'"))
      << d.error().message;
  d = loadDeviceFile(kDevicesDir);
  ASSERT_FALSE(d);
  EXPECT_TRUE(contains(d.error().message, "not a regular file")) << d.error().message;
}

}  // namespace
}  // namespace hc::app
