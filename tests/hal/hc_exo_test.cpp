// Tests of hc-exo without CAN: its command line (hc_exo_lib), the device of a run
// (a device file, or the one the bus options describe, with the drives' own
// scaling read where the options leave it to them), the torque profile, the run
// itself as the hook of the coupling loop on the simulated drives of the shipped
// sim-exo4 (in-process, on a virtual clock: completed, stopped, and faults — EMCY,
// a silent drive, heartbeat loss, bus-off — ending in the safe state through the
// loop, the cycles allocation-free), the exit codes and JSON shapes of both
// reports, and the program on a bad command line and on a device file. hc-exo
// against drives on vcan0: exo_socketcan_test.cpp (label socketcan).

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../apps/program_runner.hpp"
#include "alloc_guard.hpp"
#include "cli.hpp"
#include "exo.hpp"
#include "hc/app/device_file.hpp"
#include "hc/app/device_open.hpp"
#include "hc/app/process.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/hal/can_exo.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/simulated_exo.hpp"

namespace hc::exo {
namespace {

using nlohmann::json;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(HcExoCli, Defaults) {
  auto o = parseCommandLine({"--iface", "vcan0", "run"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_EQ(o->command, Command::kRun);
  EXPECT_EQ(o->iface, "vcan0");
  EXPECT_TRUE(o->node_ids.empty());
  EXPECT_EQ(runNodeIds(*o), (std::vector<std::uint8_t>{1, 2, 3, 4}));
  EXPECT_DOUBLE_EQ(o->duration_s, 5.0);
  EXPECT_DOUBLE_EQ(o->torque_nm, 0.2);
  EXPECT_DOUBLE_EQ(o->rate_hz, 1000.0);
  EXPECT_DOUBLE_EQ(o->listen_s, 0.5);
  EXPECT_EQ(o->max_feedback_age_periods, 3u);
  EXPECT_FALSE(o->json);
  EXPECT_FALSE(o->force);
  // the drives watch hc-exo by default (the driver's defaults)
  const hal::ExoDriverConfig d;
  EXPECT_DOUBLE_EQ(o->master_heartbeat_ms, d.master_heartbeat_ms);
  EXPECT_DOUBLE_EQ(o->consumer_timeout_ms, d.consumer_timeout_ms);
  EXPECT_EQ(o->master_node_id, d.master_node_id);
  EXPECT_EQ(o->comm_error_reaction, hal::canopen::CommErrorReaction::kQuickStop);
  EXPECT_GT(o->master_heartbeat_ms, 0.0);
  // no compiled-in gear or encoder: the drives' own 0x6091 / 0x608F
  EXPECT_EQ(o->gear_ratio, 0.0);
  EXPECT_EQ(o->encoder_counts, 0.0);
}

TEST(HcExoCli, ScalingOptions) {
  auto o = parseCommandLine(
      {"--iface", "vcan0", "run", "--gear-ratio", "50.5", "--encoder-counts", "2048"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_DOUBLE_EQ(o->gear_ratio, 50.5);
  EXPECT_DOUBLE_EQ(o->encoder_counts, 2048.0);
  for (const char* bad : {"0", "-3", "nan", "2e6"}) {
    auto b = parseCommandLine({"--iface", "vcan0", "run", "--gear-ratio", bad});
    ASSERT_FALSE(b) << bad;
    EXPECT_TRUE(contains(b.error().message, "--gear-ratio")) << b.error().message;
  }
  auto e = parseCommandLine({"--iface", "vcan0", "run", "--encoder-counts", "0.5"});
  ASSERT_FALSE(e);
  EXPECT_TRUE(contains(e.error().message, "--encoder-counts")) << e.error().message;
  EXPECT_TRUE(contains(usageText(), "--gear-ratio"));
}

TEST(HcExoCli, MasterHeartbeatOptions) {
  auto o = parseCommandLine({"--iface", "vcan0", "run", "--master-heartbeat-ms", "20",
                             "--consumer-timeout-ms", "120", "--master-node-id", "100",
                             "--comm-error-reaction", "disable_voltage"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_DOUBLE_EQ(o->master_heartbeat_ms, 20.0);
  EXPECT_DOUBLE_EQ(o->consumer_timeout_ms, 120.0);
  EXPECT_EQ(o->master_node_id, 100);
  EXPECT_EQ(o->comm_error_reaction, hal::canopen::CommErrorReaction::kDisableVoltage);
  auto off = parseCommandLine({"--iface", "vcan0", "run", "--master-heartbeat-ms", "0"});
  ASSERT_TRUE(off) << off.error().message;
  EXPECT_DOUBLE_EQ(off->master_heartbeat_ms, 0.0);
  EXPECT_TRUE(contains(usageText(), "--master-heartbeat-ms"));
  EXPECT_TRUE(contains(usageText(), "hold their last command"));
}

TEST(HcExoCli, EveryOption) {
  auto o = parseCommandLine({"--iface=can1",
                             "--node-ids",
                             "5,6,7",
                             "run",
                             "--duration-s",
                             "2.5",
                             "--torque-nm",
                             "0.5",
                             "--frequency-hz",
                             "1.5",
                             "--rate-hz",
                             "500",
                             "--heartbeat-ms",
                             "100",
                             "--heartbeat-timeout-ms",
                             "400",
                             "--sdo-timeout-ms",
                             "300",
                             "--listen-s",
                             "1",
                             "--max-feedback-age-periods",
                             "7",
                             "--json"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_EQ(o->iface, "can1");
  EXPECT_EQ(o->node_ids, (std::vector<std::uint8_t>{5, 6, 7}));
  EXPECT_EQ(runNodeIds(*o), o->node_ids);
  EXPECT_DOUBLE_EQ(o->duration_s, 2.5);
  EXPECT_DOUBLE_EQ(o->torque_nm, 0.5);
  EXPECT_DOUBLE_EQ(o->frequency_hz, 1.5);
  EXPECT_DOUBLE_EQ(o->rate_hz, 500.0);
  EXPECT_DOUBLE_EQ(o->heartbeat_ms, 100.0);
  EXPECT_DOUBLE_EQ(o->heartbeat_timeout_ms, 400.0);
  EXPECT_DOUBLE_EQ(o->sdo_timeout_ms, 300.0);
  EXPECT_DOUBLE_EQ(o->listen_s, 1.0);
  EXPECT_EQ(o->max_feedback_age_periods, 7u);
  EXPECT_TRUE(o->json);
  auto s = parseCommandLine({"scan", "--iface", "vcan0"});  // the command anywhere
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->command, Command::kScan);
}

TEST(HcExoCli, TorqueCapNeedsForce) {
  auto over = parseCommandLine({"--iface", "vcan0", "run", "--torque-nm", "6"});
  ASSERT_FALSE(over);
  EXPECT_TRUE(contains(over.error().message, "--force")) << over.error().message;
  auto at = parseCommandLine({"--iface", "vcan0", "run", "--torque-nm", "5"});
  EXPECT_TRUE(at) << at.error().message;
  auto forced = parseCommandLine({"--iface", "vcan0", "run", "--torque-nm", "6", "--force"});
  ASSERT_TRUE(forced) << forced.error().message;
  EXPECT_DOUBLE_EQ(forced->torque_nm, 6.0);
}

TEST(HcExoCli, BadArgumentsNameTheOption) {
  struct Case {
    std::vector<std::string> args;
    const char* says;
  };
  const std::vector<Case> cases = {
      {{"run"}, "--iface"},
      {{"--iface", "vcan0"}, "no command"},
      {{"--iface", "vcan0", "probe"}, "unknown command 'probe'"},
      {{"--iface", "vcan0", "scan", "run"}, "one command"},
      {{"--iface", "vcan0", "run", "--bogus", "1"}, "unknown option '--bogus'"},
      {{"--iface", "vcan0", "run", "--node-ids", "1,1"}, "given twice"},
      {{"--iface", "vcan0", "run", "--node-ids", "0"}, "--node-ids"},
      {{"--iface", "vcan0", "run", "--node-ids", "128"}, "--node-ids"},
      {{"--iface", "vcan0", "run", "--node-ids", "1,2,3,4,5,6,7,8,9"}, "at most"},
      {{"--iface", "vcan0", "run", "--node-ids", "1,,2"}, "--node-ids"},
      {{"--iface", "vcan0", "run", "--duration-s", "x"}, "--duration-s"},
      {{"--iface", "vcan0", "run", "--duration-s", "-1"}, "out of range"},
      {{"--iface", "vcan0", "run", "--torque-nm", "nan"}, "--torque-nm"},
      {{"--iface", "vcan0", "run", "--rate-hz", "5"}, "--rate-hz"},
      {{"--iface", "vcan0", "run", "--heartbeat-ms", "2.5"}, "whole milliseconds"},
      {{"--iface", "vcan0", "run", "--heartbeat-ms", "100", "--heartbeat-timeout-ms", "120"},
       "1.5 x"},
      {{"--iface", "vcan0", "run", "--duration-s"}, "--duration-s"},
      {{"--iface", "vcan0", "run", "--master-heartbeat-ms", "2.5"}, "whole milliseconds"},
      {{"--iface", "vcan0", "run", "--master-heartbeat-ms", "70000"}, "out of range"},
      {{"--iface", "vcan0", "run", "--master-heartbeat-ms", "30"}, "2 x --master-heartbeat-ms"},
      {{"--iface", "vcan0", "run", "--consumer-timeout-ms", "15"}, "2 x --master-heartbeat-ms"},
      {{"--iface", "vcan0", "run", "--master-node-id", "0"}, "--master-node-id"},
      {{"--iface", "vcan0", "--node-ids", "1,127", "run"}, "a drive's node id"},
      {{"--iface", "vcan0", "run", "--comm-error-reaction", "stop"}, "--comm-error-reaction"},
      {{"--iface", "vcan0", "run", "--max-feedback-age-periods", "0"},
       "--max-feedback-age-periods"},
      {{"--iface", "vcan0", "run", "--max-feedback-age-periods", "2.5"},
       "--max-feedback-age-periods"},
      {{"--iface", "vcan0", "run", "--json=yes"}, "--json"},
      {{"--iface", "", "run"}, "--iface"},
      {{"--iface", "a-very-long-interface-name", "run"}, "15 characters"},
  };
  for (const Case& c : cases) {
    auto o = parseCommandLine(c.args);
    ASSERT_FALSE(o) << app::commandLine(c.args);
    EXPECT_EQ(o.error().code, StatusCode::kInvalidArgument) << app::commandLine(c.args);
    EXPECT_TRUE(contains(o.error().message, c.says))
        << app::commandLine(c.args) << ": " << o.error().message;
  }
  auto help = parseCommandLine({"--help"});
  ASSERT_TRUE(help);
  EXPECT_TRUE(help->help);
  EXPECT_TRUE(contains(usageText(), "scan|run"));
}

TEST(HcExoProfile, SinusoidPerJointInQuadrature) {
  Options o;
  o.torque_nm = 0.2;
  o.frequency_hz = 0.5;
  EXPECT_NEAR(profileTorque(o, 0, 0.0), 0.0, 1e-12);
  EXPECT_NEAR(profileTorque(o, 1, 0.0), 0.2, 1e-12);
  EXPECT_NEAR(profileTorque(o, 0, 0.5), 0.2, 1e-12);  // a quarter period
  for (double t = 0.0; t < 4.0; t += 0.01) {
    for (std::size_t i = 0; i < 4; ++i) EXPECT_LE(std::abs(profileTorque(o, i, t)), 0.2 + 1e-12);
  }
}

RunReport sampleRun() {
  RunReport r;
  r.iface = "vcan0";
  r.rate_hz = 1000;
  r.duration_s = 2;
  r.torque_nm = 0.2;
  r.frequency_hz = 0.5;
  r.elapsed_s = 1.2;
  r.max_feedback_age_periods = 3;
  r.max_feedback_age_ms = 3.0;
  r.drives_watch_master = true;
  r.master_node_id = 127;
  r.master_heartbeat_ms = 10;
  r.consumer_timeout_ms = 50;
  r.comm_error_reaction = "quick_stop";
  r.master_heartbeats = 121;
  r.cycles = 1210;
  r.ended = RunEnd::kFault;
  r.reason = "emergency";
  r.message = "emergency from node 2 (joint1): error code 0x2310 (current)";
  for (std::uint8_t id = 1; id <= 2; ++id) {
    RunDrive d;
    d.node_id = id;
    d.joint = "joint" + std::to_string(id - 1);
    d.state = id == 2 ? "fault" : "switch_on_disabled";
    d.nmt = "operational";
    d.seen = id == 1;
    d.position_min_rad = -0.1;
    d.position_max_rad = 0.3;
    d.velocity_min_rad_s = -0.5;
    d.velocity_max_rad_s = 0.7;
    d.tpdos = 1200;
    d.missed_pdos = 3;
    d.feedback_age_max_ms = 2.0;
    d.identity.device_type = 0x00020192;
    d.identity.serial = id;
    if (id == 2) {
      d.emcys = 1;
      d.last_emcy_code = 0x2310;
      d.faults = {r.message, "EMCY 0x2310 (current), 1 EMCY frame(s)"};
    }
    r.drives.push_back(d);
  }
  return r;
}

TEST(HcExoReport, RunJsonShape) {
  const RunReport r = sampleRun();
  EXPECT_EQ(exitCode(r), 1);
  const json j = json::parse(reportJson(r));
  EXPECT_EQ(j["command"], "run");
  EXPECT_EQ(j["iface"], "vcan0");
  EXPECT_EQ(j["ended"], "fault");
  EXPECT_EQ(j["reason"], "emergency");
  EXPECT_EQ(j["cycles"], 1210);
  for (const char* k : {"rate_hz", "duration_s", "torque_nm", "frequency_hz", "elapsed_s",
                        "late_cycles", "missed_cycles", "enabled_after_cycles", "message", "bus",
                        "max_feedback_age_periods", "max_feedback_age_ms"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  ASSERT_EQ(j["drives"].size(), 2u);
  for (const json& d : j["drives"]) {
    for (const char* k : {"node_id", "joint", "state", "nmt", "faults", "emcys", "last_emcy_code",
                          "tpdos", "missed_pdos", "feedback_age_max_ms", "torque_max_nm",
                          "position_rad", "velocity_rad_s", "identity", "scaling"}) {
      EXPECT_TRUE(d.contains(k)) << k;
    }
    EXPECT_TRUE(d["faults"].is_array());
  }
  const json& d0 = j["drives"][0];
  EXPECT_EQ(d0["node_id"], 1);
  EXPECT_EQ(d0["state"], "switch_on_disabled");
  EXPECT_DOUBLE_EQ(d0["position_rad"]["min"].get<double>(), -0.1);
  EXPECT_DOUBLE_EQ(d0["velocity_rad_s"]["max"].get<double>(), 0.7);
  EXPECT_EQ(d0["identity"]["device_type"], 0x00020192);
  EXPECT_TRUE(d0["faults"].empty());
  const json& d1 = j["drives"][1];
  EXPECT_TRUE(d1["position_rad"].is_null());  // no TPDO seen
  EXPECT_EQ(d1["faults"].size(), 2u);
  EXPECT_EQ(d1["last_emcy_code"], 0x2310);
  // the text names the end and the faults
  const std::string text = reportText(r);
  EXPECT_TRUE(contains(text, "ended: fault")) << text;
  EXPECT_TRUE(contains(text, "fault: EMCY 0x2310")) << text;
  EXPECT_TRUE(contains(text, "feedback age limit: 3 periods (3 ms)")) << text;
  EXPECT_EQ(j["max_feedback_age_periods"], 3);
  EXPECT_DOUBLE_EQ(j["max_feedback_age_ms"].get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(j["drives"][0]["feedback_age_max_ms"].get<double>(), 2.0);
  // whether the drives watch hc-exo, in both
  ASSERT_TRUE(j.contains("master"));
  EXPECT_EQ(j["master"]["drives_watch_master"], true);
  EXPECT_EQ(j["master"]["node_id"], 127);
  EXPECT_DOUBLE_EQ(j["master"]["heartbeat_ms"].get<double>(), 10.0);
  EXPECT_DOUBLE_EQ(j["master"]["consumer_timeout_ms"].get<double>(), 50.0);
  EXPECT_EQ(j["master"]["comm_error_reaction"], "quick_stop");
  EXPECT_EQ(j["master"]["heartbeats"], 121);
  EXPECT_TRUE(contains(text, "the drives watch hc-exo: heartbeat of node 127 every 10 ms")) << text;
  EXPECT_TRUE(contains(text, "for 50 ms stops by itself (quick_stop)")) << text;
  RunReport blind = sampleRun();
  blind.drives_watch_master = false;
  EXPECT_TRUE(contains(reportText(blind), "the drives do NOT watch hc-exo")) << reportText(blind);
  EXPECT_EQ(json::parse(reportJson(blind))["master"]["drives_watch_master"], false);

  RunReport ok = sampleRun();
  ok.ended = RunEnd::kCompleted;
  EXPECT_EQ(exitCode(ok), 0);
  ok.ended = RunEnd::kInterrupted;
  EXPECT_EQ(exitCode(ok), 0);
  ok.ended = RunEnd::kBootFailed;
  EXPECT_EQ(exitCode(ok), 1);
  EXPECT_EQ(json::parse(reportJson(ok))["ended"], "boot_failed");
}

TEST(HcExoReport, ScanJsonShape) {
  ScanReport r;
  r.iface = "vcan0";
  r.listen_s = 0.5;
  EXPECT_EQ(exitCode(r), 1);  // nothing found
  EXPECT_TRUE(contains(reportText(r), "no heartbeat heard"));
  ScanDrive a;
  a.node_id = 1;
  a.heard = true;
  a.nmt = "pre-operational";
  a.device_type = 0x00020192;
  a.cia402 = true;
  a.vendor = 0x4C3;
  a.serial = 1;
  a.statusword = 0x0250;
  a.state = "switch_on_disabled";
  r.drives.push_back(a);
  EXPECT_EQ(exitCode(r), 0);
  ScanDrive b;
  b.node_id = 9;
  b.error = "node 9: SDO read 0x1000:00: no response within 200 ms";
  r.drives.push_back(b);
  EXPECT_EQ(exitCode(r), 1);
  const json j = json::parse(reportJson(r));
  EXPECT_EQ(j["command"], "scan");
  ASSERT_EQ(j["drives"].size(), 2u);
  const json& d = j["drives"][0];
  for (const char* k : {"node_id", "heard", "nmt", "state", "statusword", "device_type", "cia402",
                        "vendor_id", "product_code", "revision", "serial", "error"}) {
    EXPECT_TRUE(d.contains(k)) << k;
  }
  EXPECT_EQ(d["state"], "switch_on_disabled");
  EXPECT_EQ(d["statusword"], 0x0250);
  EXPECT_EQ(d["nmt"], "pre-operational");
  EXPECT_TRUE(j["drives"][1]["statusword"].is_null());
  EXPECT_FALSE(j["drives"][1]["heard"].get<bool>());
  EXPECT_TRUE(contains(reportText(r), "not heard"));
}

// ---- the device of a run ----------------------------------------------------------

std::string shippedDevice(const std::string& name) {
  return std::string(HC_SOURCE_DIR) + "/apps/devices/" + name;
}

TEST(HcExoCli, DeviceFileInsteadOfTheBusOptions) {
  auto o =
      parseCommandLine({"--device", "dev.yaml", "run", "--duration-s", "2", "--rate-hz", "500"});
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_EQ(o->device_path, "dev.yaml");
  EXPECT_TRUE(o->iface.empty());
  EXPECT_TRUE(o->wasGiven("--rate-hz"));
  EXPECT_FALSE(o->wasGiven("--iface"));
  // what the file describes is not taken from the command line as well
  for (const std::vector<std::string>& extra :
       std::vector<std::vector<std::string>>{{"--iface", "can0"},
                                             {"--node-ids", "1,2"},
                                             {"--gear-ratio", "50"},
                                             {"--encoder-counts", "2048"},
                                             {"--no-bus-check"},
                                             {"--heartbeat-ms", "100"},
                                             {"--master-heartbeat-ms", "0"},
                                             {"--max-feedback-age-periods", "9"}}) {
    std::vector<std::string> args = {"--device", "dev.yaml", "run"};
    args.insert(args.end(), extra.begin(), extra.end());
    auto bad = parseCommandLine(args);
    ASSERT_FALSE(bad) << app::commandLine(args);
    EXPECT_TRUE(contains(bad.error().message, "option " + extra[0] + ": the device file"))
        << bad.error().message;
  }
  auto scan = parseCommandLine({"--device", "dev.yaml", "scan"});
  ASSERT_FALSE(scan);
  EXPECT_TRUE(contains(scan.error().message, "for run only")) << scan.error().message;
  auto none = parseCommandLine({"run"});
  ASSERT_FALSE(none);
  EXPECT_TRUE(contains(none.error().message, "--device")) << none.error().message;
  auto empty = parseCommandLine({"--device", "", "run"});
  ASSERT_FALSE(empty);
  EXPECT_TRUE(contains(empty.error().message, "--device")) << empty.error().message;
  // the deadline monitor's limits
  auto m = parseCommandLine(
      {"--iface", "vcan0", "run", "--hard-limit-periods", "40", "--max-overruns", "50"});
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_DOUBLE_EQ(m->hard_limit_periods, 40.0);
  EXPECT_EQ(m->max_consecutive_overruns, 50u);
  EXPECT_DOUBLE_EQ(o->hard_limit_periods, coupling::CouplingConfig{}.hard_limit_periods);
  EXPECT_EQ(o->max_consecutive_overruns, coupling::CouplingConfig{}.max_consecutive_overruns);
  EXPECT_FALSE(parseCommandLine({"--iface", "vcan0", "run", "--hard-limit-periods", "0.5"}));
  EXPECT_FALSE(parseCommandLine({"--iface", "vcan0", "run", "--max-overruns", "0"}));
  // the loop's rate range
  EXPECT_FALSE(parseCommandLine({"--iface", "vcan0", "run", "--rate-hz", "50"}));
  EXPECT_TRUE(parseCommandLine({"--iface", "vcan0", "run", "--rate-hz", "100"}));
  EXPECT_TRUE(contains(usageText(), "--device FILE"));
}

// Without --device the options describe one bus; the exo driver made from it is
// the one hc-exo always configured from the same options.
TEST(HcExoDevice, BusOptionsBuildTheDriverTheyAlwaysDid) {
  auto o = parseCommandLine({"--iface",
                             "can1",
                             "--node-ids",
                             "5,6,7",
                             "run",
                             "--gear-ratio",
                             "50",
                             "--encoder-counts",
                             "2048",
                             "--rate-hz",
                             "500",
                             "--torque-nm",
                             "0.5",
                             "--heartbeat-ms",
                             "100",
                             "--heartbeat-timeout-ms",
                             "400",
                             "--master-heartbeat-ms",
                             "20",
                             "--consumer-timeout-ms",
                             "120",
                             "--master-node-id",
                             "100",
                             "--comm-error-reaction",
                             "disable_voltage",
                             "--max-feedback-age-periods",
                             "7",
                             "--bitrate",
                             "500000",
                             "--sdo-timeout-ms",
                             "300"});
  ASSERT_TRUE(o) << o.error().message;
  auto d = runDeviceConfig(*o);
  ASSERT_TRUE(d) << d.error().message;
  ASSERT_TRUE(hal::validateDeviceConfig(*d)) << hal::validateDeviceConfig(*d).error().message;
  ASSERT_EQ(d->buses.size(), 1u);
  EXPECT_EQ(d->buses[0].interface, "can1");
  ASSERT_EQ(d->joints.size(), 3u);
  hal::CanExoOptions co;
  co.sdo_timeout_ns = 300'000'000;
  const hal::ExoDriverConfig c = hal::exoDriverConfigFor(*d, 0, co);
  EXPECT_DOUBLE_EQ(c.cycle_hz, 500.0);
  EXPECT_EQ(c.bitrate, 500000u);
  EXPECT_TRUE(c.check_bus_load);
  EXPECT_EQ(c.heartbeat_producer_ms, 100);
  EXPECT_DOUBLE_EQ(c.heartbeat_timeout_ms, 400.0);
  EXPECT_EQ(c.max_feedback_age_periods, 7u);
  EXPECT_EQ(c.master_node_id, 100);
  EXPECT_EQ(c.master_heartbeat_ms, 20);
  EXPECT_EQ(c.consumer_timeout_ms, 120);
  EXPECT_EQ(c.comm_error_reaction, hal::canopen::CommErrorReaction::kDisableVoltage);
  EXPECT_EQ(c.sdo_timeout_ns, 300'000'000);
  ASSERT_EQ(c.drives.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const hal::DriveConfig& dc = c.drives[i];
    EXPECT_EQ(dc.node_id, 5 + i);
    EXPECT_EQ(dc.joint, "joint" + std::to_string(i));
    EXPECT_DOUBLE_EQ(dc.scaling.gear_ratio, 50.0);
    EXPECT_DOUBLE_EQ(dc.scaling.counts_per_rev, 2048.0);
    EXPECT_EQ(dc.gear_source, hal::DriveValue::kConfigured);  // checked against 0x6091
    EXPECT_EQ(dc.encoder_source, hal::DriveValue::kConfigured);
    EXPECT_EQ(dc.rated_torque_source, hal::DriveValue::kFromDrive);
    EXPECT_DOUBLE_EQ(dc.torque_limit_nm, 0.5);  // the profile's fence
    EXPECT_DOUBLE_EQ(dc.torque_rate_nm_s, 20.0);
  }
  auto vcan = parseCommandLine({"--iface", "vcan0", "run", "--no-bus-check"});
  ASSERT_TRUE(vcan);
  EXPECT_EQ(runDeviceConfig(*vcan)->buses[0].bitrate, 0u);  // no budget to check
  // without --gear-ratio / --encoder-counts the drives' own values are read first
  auto own = parseCommandLine({"--iface", "vcan0", "run"});
  ASSERT_TRUE(own);
  auto od = runDeviceConfig(*own);
  ASSERT_TRUE(od);
  EXPECT_EQ(od->joints.size(), 4u);
  EXPECT_EQ(od->joints[0].gear_ratio, 0.0);
  EXPECT_EQ(od->joints[0].encoder_counts_per_rev, 0.0);
}

// The drives' 0x6091 / 0x608F read before the boot where the options leave them
// (on the simulated drives of sim-exo4, given other mechanics than the file's).
TEST(HcExoDevice, ReadsTheDrivesScalingWhereTheOptionsLeaveIt) {
  auto file = app::loadDeviceFile(shippedDevice("sim-exo4.yaml"));
  ASSERT_TRUE(file) << file.error().message;
  auto drives = [&](bool objects) {
    hal::DeviceConfig d = *file;
    for (hal::SimulatedJointConfig& s : d.simulation) {
      s.drive_gear_ratio = 50;
      s.drive_encoder_counts_per_rev = 2048;
      s.drive_has_scaling_objects = objects;
    }
    return d;
  };
  std::int64_t t = 1'000'000'000;
  hal::SimulatedExoOptions so;
  so.now = [&] { return t; };
  so.advance = [&](std::int64_t dt) { t += dt; };
  so.boot = false;
  auto sx = hal::SimulatedExo::create(drives(true), so);
  ASSERT_TRUE(sx) << sx.error().message;
  hal::SimulatedExo& sim = **sx;
  auto pump = [&] {
    t += 100'000;
    sim.poll(t);
  };
  auto o = parseCommandLine({"--iface", "vcan0", "run", "--gear-ratio", "50"});
  ASSERT_TRUE(o);
  hal::DeviceConfig d = *runDeviceConfig(*o);
  auto notes = readDriveScaling(d, sim.master(0), 200'000'000, pump, [&] { return t; });
  ASSERT_TRUE(notes) << notes.error().message;
  ASSERT_EQ(notes->size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(d.joints[i].gear_ratio, 50.0) << "given: kept";
    EXPECT_DOUBLE_EQ(d.joints[i].encoder_counts_per_rev, 2048.0) << "the drive's";
    EXPECT_TRUE(contains((*notes)[i],
                         "position encoder resolution read from the drive (0x608F = "
                         "2048/1, no --encoder-counts)"))
        << (*notes)[i];
    EXPECT_FALSE(contains((*notes)[i], "gear")) << (*notes)[i];
  }
  EXPECT_TRUE(hal::validateDeviceConfig(d));

  auto bare = hal::SimulatedExo::create(drives(false), so);
  ASSERT_TRUE(bare) << bare.error().message;
  hal::SimulatedExo& b = **bare;
  auto own = parseCommandLine({"--iface", "vcan0", "run"});
  ASSERT_TRUE(own);
  hal::DeviceConfig db = *runDeviceConfig(*own);
  auto refused = readDriveScaling(
      db, b.master(0), 200'000'000,
      [&] {
        t += 100'000;
        b.poll(t);
      },
      [&] { return t; });
  ASSERT_FALSE(refused);
  EXPECT_TRUE(contains(refused.error().message, "node 1 (joint0)")) << refused.error().message;
  EXPECT_TRUE(contains(refused.error().message, "0x6091")) << refused.error().message;
  EXPECT_TRUE(contains(refused.error().message, "give --gear-ratio")) << refused.error().message;
}

TEST(HcExoDevice, DeviceFileWithTheProfilesFence) {
  auto o = parseCommandLine({"--device", shippedDevice("sim-exo4.yaml"), "run"});
  ASSERT_TRUE(o);
  auto d = runDeviceConfig(*o);
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->name, "sim-exo4");
  EXPECT_DOUBLE_EQ(d->rate_hz, 1000.0);  // the file's
  ASSERT_EQ(d->joints.size(), 4u);
  EXPECT_EQ(d->joints[3].joint, "exo_elbow");
  EXPECT_DOUBLE_EQ(d->joints[3].gear_ratio, 100.0);
  EXPECT_DOUBLE_EQ(d->joints[3].torque_limit_nm, 0.2);
  EXPECT_DOUBLE_EQ(d->joints[3].torque_rate_nm_s, 20.0);
  auto faster = parseCommandLine({"--device", shippedDevice("sim-exo4.yaml"), "run", "--rate-hz",
                                  "250", "--torque-nm", "8", "--force"});
  ASSERT_TRUE(faster);
  EXPECT_DOUBLE_EQ(runDeviceConfig(*faster)->rate_hz, 250.0);
  auto over = parseCommandLine(
      {"--device", shippedDevice("sim-exo4.yaml"), "run", "--torque-nm", "9", "--force"});
  ASSERT_TRUE(over);
  auto refused = runDeviceConfig(*over);
  ASSERT_FALSE(refused);
  EXPECT_TRUE(contains(refused.error().message,
                       "9 N*m is above joint exo_shoulder_abduction's torque_limit_nm (8 N*m)"))
      << refused.error().message;
  auto missing = parseCommandLine({"--device", "no/such/device.yaml", "run"});
  ASSERT_TRUE(missing);
  EXPECT_FALSE(runDeviceConfig(*missing));
}

// ---- the run on simulated drives, through the coupling loop -------------------------

/// The loop's clock in these tests: a VirtualClock (a release is reached at once)
/// that counts the sleep-to-sleep intervals in which this thread allocated or
/// freed, and at given times sets the stop flag, puts the bus off, or stalls one
/// cycle inside its read phase (the clock jumps while the phase runs).
struct TestClock {
  coupling::VirtualClock vc;
  std::atomic<bool>* stop = nullptr;
  std::int64_t stop_at_ns = 0;  ///< 0: never
  hal::VirtualBusPort* bus_off_port = nullptr;
  std::int64_t bus_off_at_ns = 0;  ///< 0: never
  std::int64_t stall_at_ns = 0;    ///< 0: never
  std::int64_t stall_ns = 0;
  int stall_reads = 0;
  std::uint64_t sleeps = 0;
  std::uint64_t alloc_intervals = 0;
  test::AllocCounts last{};

  coupling::LoopClock clock() {
    coupling::LoopClock c;
    c.now_fn = [](void* u) noexcept { return static_cast<TestClock*>(u)->now(); };
    c.sleep_fn = [](void* u, std::int64_t t) noexcept { static_cast<TestClock*>(u)->sleep(t); };
    c.user = this;
    return c;
  }
  std::int64_t now() noexcept {
    // the 3rd reading of a cycle past stall_at_ns is inside its read phase (the
    // executor's wake, the phase's begin, the device's read)
    if (stall_at_ns > 0 && vc.now() >= stall_at_ns && ++stall_reads == 3) {
      vc.advance(stall_ns);
      stall_at_ns = 0;
    }
    return vc.now();
  }
  void sleep(std::int64_t t) noexcept {
    vc.sleepUntil(t);
    const test::AllocCounts now = test::threadAllocCounts();
    if (sleeps > 0 && (now.allocations() != last.allocations() ||
                       now.free + now.deletes != last.free + last.deletes)) {
      ++alloc_intervals;
    }
    last = now;
    ++sleeps;
    if (stop != nullptr && stop_at_ns > 0 && vc.now() >= stop_at_ns) stop->store(true);
    if (bus_off_port != nullptr && bus_off_at_ns > 0 && vc.now() >= bus_off_at_ns) {
      bus_off_port->forceBusOff();
      bus_off_at_ns = 0;
    }
    if (stall_at_ns > 0) stall_reads = 0;  // counted per cycle
  }
};

/// What a test does to a simulated run (times from the start of the boot [s]).
struct SimEvents {
  /// changes joint i's drive (its fault schedule, from its power-on at the boot)
  std::function<void(hal::VirtualDriveConfig&, std::size_t)> drive_setup;
  double stop_after_s = 0.0;     ///< the stop flag (SIGINT / SIGTERM) set
  double bus_off_after_s = 0.0;  ///< the master's port goes bus-off
  double stall_after_s = 0.0;    ///< one cycle's read phase takes stall_periods
  double stall_periods = 0.0;
};

struct SimRun {
  RunReport report;
  std::uint64_t alloc_intervals = 0;
  std::uint64_t sleeps = 0;
};

/// hc-exo run with `args` on the shipped sim-exo4 (simulated drives, in-process)
/// on a virtual clock, with `events`.
SimRun runSim(std::vector<std::string> args, SimEvents events = {}) {
  SimRun out;
  std::vector<std::string> all = {"--device", shippedDevice("sim-exo4.yaml"), "run"};
  all.insert(all.end(), args.begin(), args.end());
  auto o = parseCommandLine(all);
  EXPECT_TRUE(o) << o.error().message;
  if (!o) return out;
  auto d = runDeviceConfig(*o);
  EXPECT_TRUE(d) << d.error().message;
  if (!d) return out;
  RunSetup setup;
  setup.device = *d;
  auto tc = std::make_unique<TestClock>();
  app::DeviceOpenOptions oo;
  TestClock* c = tc.get();
  oo.now = [c] { return c->vc.now(); };
  oo.advance = [c](std::int64_t dt) { c->vc.advance(dt); };
  oo.drive_setup = std::move(events.drive_setup);
  auto opened = app::OpenedDevice::open(setup.device, oo);
  EXPECT_TRUE(opened) << opened.error().message;
  if (!opened) return out;
  EXPECT_TRUE((*opened)->simulated());
  std::atomic<bool> stop{false};
  const std::int64_t t0 = tc->vc.now();
  auto at = [t0](double s) { return t0 + static_cast<std::int64_t>(s * 1e9); };
  tc->stop = &stop;
  if (events.stop_after_s > 0) tc->stop_at_ns = at(events.stop_after_s);
  if (events.bus_off_after_s > 0) {
    tc->bus_off_port = &(*opened)->simulation()->master(0);
    tc->bus_off_at_ns = at(events.bus_off_after_s);
  }
  if (events.stall_after_s > 0) {
    tc->stall_at_ns = at(events.stall_after_s);
    tc->stall_ns = static_cast<std::int64_t>(events.stall_periods * 1e9 / setup.device.rate_hz);
  }
  out.report = run(*o, setup, **opened, stop, tc->clock());
  out.alloc_intervals = tc->alloc_intervals;
  out.sleeps = tc->sleeps;
  return out;
}

TEST(HcExoRun, ProfileOnSimulatedDrivesThroughTheLoop) {
  const SimRun s = runSim({"--duration-s", "1", "--torque-nm", "0.3"});
  const RunReport& r = s.report;
  ASSERT_EQ(r.ended, RunEnd::kCompleted) << r.message;
  EXPECT_EQ(exitCode(r), 0);
  EXPECT_EQ(r.device, "sim-exo4");
  EXPECT_EQ(r.iface, "virtual");
  EXPECT_NEAR(r.elapsed_s, 1.0, 2e-3);
  EXPECT_GE(r.enabled_after_cycles, 0);
  EXPECT_LT(r.enabled_after_cycles, 100);
  // every cycle the loop's: the enabling, 1 s of profile, the shutdown (0.3 s)
  EXPECT_EQ(r.cycles, s.sleeps);
  EXPECT_GE(r.cycles, 1000u + 300u);
  EXPECT_LT(r.cycles, 1000u + 300u + 100u);
  EXPECT_EQ(r.late_cycles, 0u);  // a virtual clock wakes on time
  EXPECT_EQ(r.missed_cycles, 0u);
  EXPECT_EQ(r.loop.overruns, 0u);
  EXPECT_EQ(r.loop.fault, "none");
  EXPECT_TRUE(r.loop.fault_log.empty()) << "the shutdown is no fault";
  EXPECT_GE(r.loop.safe_cycles, 300u) << "the shutdown sent the safe command";
  EXPECT_DOUBLE_EQ(r.loop.budget_us, 800.0);
  EXPECT_EQ(s.alloc_intervals, 0u) << "the cycles allocated or freed";
  ASSERT_EQ(r.drives.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    const RunDrive& d = r.drives[i];
    EXPECT_EQ(d.node_id, i + 1);
    EXPECT_EQ(d.bus, "arm");
    EXPECT_EQ(d.state, "switch_on_disabled") << i << ": disabled at the end";
    EXPECT_EQ(d.nmt, "operational") << i;
    EXPECT_TRUE(d.faults.empty()) << d.faults[0];
    EXPECT_NEAR(d.torque_max_nm, 0.3, 0.01) << i;
    EXPECT_GE(d.tpdos, 1000u) << i;
    EXPECT_EQ(d.missed_pdos, 0u) << i;
    EXPECT_TRUE(d.seen);
    EXPECT_LT(d.position_min_rad, d.position_max_rad) << i;
    EXPECT_TRUE(contains(d.scaling, "0x6091 agrees")) << d.scaling;
    EXPECT_EQ(d.identity.serial, i + 1);
  }
  EXPECT_EQ(r.drives[3].joint, "exo_elbow");
  EXPECT_GT(r.master_heartbeats, 100u);
  ASSERT_EQ(r.buses.size(), 1u);
  EXPECT_EQ(r.buses[0].name, "arm");
  EXPECT_GT(r.bus.tx_frames, 4000u);
  // the loop's figures in both reports
  const json j = json::parse(reportJson(r));
  EXPECT_EQ(j["ended"], "completed");
  EXPECT_EQ(j["device_file"], shippedDevice("sim-exo4.yaml"));
  for (const char* k :
       {"overruns", "missed_cycles", "late_cycles", "monitor_requests", "safe_cycles",
        "cycle_budget_us", "hard_limit_us", "max_consecutive_overruns", "wake_latency_us",
        "cycle_us", "phase_us", "safe_state", "safe_state_description", "fault_log"}) {
    EXPECT_TRUE(j["loop"].contains(k)) << k;
  }
  EXPECT_EQ(j["loop"]["safe_state"], "none");
  EXPECT_TRUE(j["loop"]["phase_us"].contains("hook"));
  EXPECT_EQ(j["buses"].size(), 1u);
  EXPECT_EQ(j["drives"][0]["bus"], "arm");
  const std::string text = reportText(r);
  EXPECT_TRUE(contains(text, "ended: completed")) << text;
  EXPECT_TRUE(contains(text, "loop: 0 overruns; deadline monitor: budget 800 us")) << text;
  EXPECT_TRUE(contains(text, "hook (profile)")) << text;
  EXPECT_TRUE(contains(text, "exo_elbow")) << text;
  EXPECT_FALSE(contains(text, "loop safe state")) << text;
}

// An EMCY of one drive mid-profile: the loop sees the device's safe state in the
// cycle it arrives and the gate writes torque 0 + quick stop in that same cycle.
TEST(HcExoRun, EmcyEndsInTheSafeStateThroughTheLoop) {
  SimEvents e;
  e.drive_setup = [](hal::VirtualDriveConfig& c, std::size_t i) {
    if (i == 1) c.faults.emcy_at_ns = 2'000'000'000;
  };
  const SimRun s = runSim({"--duration-s", "5"}, e);
  const RunReport& r = s.report;
  ASSERT_EQ(r.ended, RunEnd::kFault) << r.message;
  EXPECT_EQ(exitCode(r), 1);
  EXPECT_EQ(r.reason, "emergency");
  EXPECT_TRUE(contains(r.message, "0x2310")) << r.message;
  EXPECT_GT(r.elapsed_s, 0.5);
  EXPECT_LT(r.elapsed_s, 3.0);
  EXPECT_EQ(r.loop.fault, "device_safe_state");
  EXPECT_TRUE(contains(r.loop.fault_description, "emergency")) << r.loop.fault_description;
  // the fault log: the profile's torque up to the fault, torque 0 in the cycle that saw it
  ASSERT_FALSE(r.loop.fault_log.empty());
  const coupling::CycleRecord& last = r.loop.fault_log.back();
  EXPECT_EQ(last.fault, coupling::LoopFault::kDeviceSafeState);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(last.torque_nm[i], 0.0) << i;
  ASSERT_GE(r.loop.fault_log.size(), 2u);
  const coupling::CycleRecord& before = r.loop.fault_log[r.loop.fault_log.size() - 2];
  EXPECT_EQ(before.fault, coupling::LoopFault::kNone);
  EXPECT_NE(before.torque_nm[0], 0.0);
  ASSERT_EQ(r.drives.size(), 4u);
  EXPECT_FALSE(r.drives[1].faults.empty());
  EXPECT_EQ(r.drives[1].last_emcy_code, 0x2310);
  for (std::size_t i : {std::size_t{0}, std::size_t{2}, std::size_t{3}}) {
    EXPECT_EQ(r.drives[i].state, "switch_on_disabled") << i;
    EXPECT_TRUE(r.drives[i].faults.empty()) << i << ": " << r.drives[i].faults[0];
  }
  EXPECT_LE(s.alloc_intervals, 1u) << "beyond the fault's description between run and shutdown";
  const std::string text = reportText(r);
  std::printf("%s", text.c_str());
  EXPECT_TRUE(contains(text, "loop safe state: device_safe_state")) << text;
  EXPECT_TRUE(contains(text, "the last cycles before the fault")) << text;
  const json j = json::parse(reportJson(r));
  EXPECT_EQ(j["reason"], "emergency");
  EXPECT_EQ(j["loop"]["safe_state"], "device_safe_state");
  EXPECT_EQ(j["loop"]["fault_log"].size(), r.loop.fault_log.size());
  EXPECT_EQ(j["loop"]["fault_log"].back()["fault"], "device_safe_state");
}

TEST(HcExoRun, SilenceHeartbeatLossAndBusOffEndInTheSafeState) {
  struct Case {
    const char* name;
    std::function<void(hal::VirtualDriveConfig&, std::size_t)> setup;
    double bus_off_after_s;
    const char* reason;
  };
  const std::vector<Case> cases = {
      {"silent drive",
       [](hal::VirtualDriveConfig& c, std::size_t i) {
         if (i == 2) c.faults.silent_at_ns = 2'000'000'000;
       },
       0.0, "stale_feedback"},
      {"heartbeat loss",
       [](hal::VirtualDriveConfig& c, std::size_t i) {
         if (i == 0) c.faults.stop_heartbeat_at_ns = 2'000'000'000;
       },
       0.0, "heartbeat_lost"},
      {"bus-off", {}, 1.5, "bus_off"},
  };
  for (const Case& c : cases) {
    SimEvents e;
    e.drive_setup = c.setup;
    e.bus_off_after_s = c.bus_off_after_s;
    const SimRun s = runSim({"--duration-s", "5"}, e);
    const RunReport& r = s.report;
    EXPECT_EQ(r.ended, RunEnd::kFault) << c.name << ": " << r.message;
    EXPECT_EQ(r.reason, c.reason) << c.name << ": " << r.message;
    EXPECT_EQ(r.loop.fault, "device_safe_state") << c.name;
    EXPECT_LT(r.elapsed_s, 4.0) << c.name;
    ASSERT_FALSE(r.loop.fault_log.empty()) << c.name;
    for (std::size_t i = 0; i < 4; ++i) {
      EXPECT_EQ(r.loop.fault_log.back().torque_nm[i], 0.0) << c.name << " " << i;
    }
    EXPECT_LE(s.alloc_intervals, 1u) << c.name;
  }
}

// A stop request (SIGINT / SIGTERM set the flag) mid-profile: the drives are
// brought to rest, the run says interrupted, exit 0.
TEST(HcExoRun, StopRequestDisablesTheDrives) {
  SimEvents e;
  e.stop_after_s = 1.5;
  const SimRun s = runSim({"--duration-s", "60"}, e);
  const RunReport& r = s.report;
  ASSERT_EQ(r.ended, RunEnd::kInterrupted) << r.message;
  EXPECT_EQ(exitCode(r), 0);
  EXPECT_TRUE(contains(r.message, "stopped by a signal")) << r.message;
  EXPECT_GT(r.elapsed_s, 1.0);
  EXPECT_LT(r.elapsed_s, 1.5);
  EXPECT_EQ(r.loop.fault, "none");
  ASSERT_EQ(r.drives.size(), 4u);
  for (const RunDrive& d : r.drives) {
    EXPECT_EQ(d.state, "switch_on_disabled") << d.joint;
    EXPECT_TRUE(d.faults.empty()) << d.joint;
  }
  EXPECT_EQ(s.alloc_intervals, 0u);
}

// A cycle that takes 5 periods (its read phase stalls): the deadline monitor's
// hard limit (3 periods) puts the drives in their safe state in that cycle; with
// --hard-limit-periods 10 the same stall is an overrun, not a fault.
TEST(HcExoRun, DeadlineMonitorHardLimitEndsInTheSafeState) {
  SimEvents e;
  e.stall_after_s = 1.5;
  e.stall_periods = 5.0;
  const SimRun s = runSim({"--duration-s", "5"}, e);
  const RunReport& r = s.report;
  ASSERT_EQ(r.ended, RunEnd::kFault) << r.message;
  EXPECT_EQ(r.reason, "deadline_monitor") << r.message;
  EXPECT_EQ(r.loop.fault, "deadline_monitor");
  EXPECT_TRUE(contains(r.message, "hard_limit")) << r.message;
  EXPECT_GE(r.loop.monitor_requests, 1u);
  EXPECT_GE(r.loop.overruns, 1u);
  ASSERT_FALSE(r.loop.fault_log.empty());
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(r.loop.fault_log.back().torque_nm[i], 0.0) << i;
  for (const RunDrive& d : r.drives) EXPECT_EQ(d.state, "switch_on_disabled") << d.joint;
  EXPECT_LE(s.alloc_intervals, 1u);

  const SimRun lax = runSim({"--duration-s", "3", "--hard-limit-periods", "10"}, e);
  EXPECT_EQ(lax.report.ended, RunEnd::kCompleted) << lax.report.message;
  EXPECT_GE(lax.report.loop.overruns, 1u);
  EXPECT_EQ(lax.report.loop.monitor_requests, 0u);
}

// A drive that leaves operation enabled by itself (its own stop input) as soon as
// it gets there: the driver's drop-out, named, ends the run.
TEST(HcExoRun, DriveThatDropsOutEndsTheRun) {
  SimEvents e;
  e.drive_setup = [](hal::VirtualDriveConfig& c, std::size_t i) {
    if (i == 3) c.faults.drop_out_at_ns = 1;
  };
  const SimRun s = runSim({"--duration-s", "5"}, e);
  const RunReport& r = s.report;
  EXPECT_EQ(r.ended, RunEnd::kFault) << r.message;
  EXPECT_EQ(exitCode(r), 1);
  EXPECT_EQ(r.reason, "drive_dropped_out") << r.message;
  EXPECT_TRUE(contains(r.message, "node 4 (exo_elbow)")) << r.message;
  ASSERT_EQ(r.drives.size(), 4u);
  EXPECT_FALSE(r.drives[3].faults.empty());
}

#ifdef HC_EXO_EXE
TEST(HcExoProgram, BadCommandLineExitsTwo) {
  test::ProgramRun r =
      test::runProgram(HC_EXO_EXE, {"--iface", "vcan0", "run", "--torque-nm", "50"});
  EXPECT_TRUE(r.result.exited);
  EXPECT_EQ(r.result.exit_code, 2);
  EXPECT_TRUE(contains(r.err, "hc-exo: option --torque-nm")) << r.err;
  EXPECT_TRUE(contains(r.err, "Try 'hc-exo --help'.")) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  r = test::runProgram(HC_EXO_EXE, {"--iface", "can/0", "scan"});
  EXPECT_EQ(r.result.exit_code, 2);
  EXPECT_TRUE(contains(r.err, "option --iface: 'can/0' may hold no '/'")) << r.err;
  r = test::runProgram(HC_EXO_EXE, {"--help"});
  EXPECT_TRUE(r.result.success()) << r.result.describe();
  EXPECT_TRUE(contains(r.out, "usage: hc-exo")) << r.out;
  r = test::runProgram(HC_EXO_EXE, {"--device", "dev.yaml", "--iface", "can0", "run"});
  EXPECT_EQ(r.result.exit_code, 2);
  EXPECT_TRUE(contains(r.err, "option --iface: the device file (--device)")) << r.err;
}

// The program on the shipped simulated exoskeleton (in-process drives, real time,
// at 250 Hz to spare a loaded machine the monitor's limits): the JSON report.
TEST(HcExoProgram, RunsADeviceFileOfSimulatedDrives) {
  test::ProgramRun r =
      test::runProgram(HC_EXO_EXE, {"--device", shippedDevice("sim-exo4.yaml"), "run",
                                    "--duration-s", "0.5", "--rate-hz", "250", "--json"});
  EXPECT_TRUE(r.result.success()) << r.result.describe() << r.err << r.out;
  const json j = json::parse(r.out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r.out << r.err;
  EXPECT_EQ(j["ended"], "completed") << j.dump(2);
  EXPECT_EQ(j["device"], "sim-exo4");
  EXPECT_DOUBLE_EQ(j["rate_hz"].get<double>(), 250.0);
  EXPECT_EQ(j["drives"].size(), 4u);
  EXPECT_EQ(j["loop"]["safe_state"], "none");
  for (const json& d : j["drives"]) EXPECT_EQ(d["state"], "switch_on_disabled") << d.dump();
  // a device file that does not load: a failed boot naming it, exit 1
  r = test::runProgram(HC_EXO_EXE, {"--device", "no/such/device.yaml", "run"});
  EXPECT_EQ(r.result.exit_code, 1) << r.result.describe();
  EXPECT_TRUE(contains(r.err, "hc-exo: boot_failed:")) << r.err;
  EXPECT_TRUE(contains(r.err, "no/such/device.yaml")) << r.err;
}
#endif

}  // namespace
}  // namespace hc::exo
