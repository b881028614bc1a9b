// Tests of hc-exo without CAN: its command line (hc_exo_lib), the torque profile,
// the exit codes of reports, the JSON shapes of both reports, and the program's
// exit code on a bad command line. hc-exo against drives on vcan0:
// exo_socketcan_test.cpp (label socketcan).

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../apps/program_runner.hpp"
#include "cli.hpp"
#include "exo.hpp"
#include "hc/app/process.hpp"
#include "hc/hal/exo_driver.hpp"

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
}
#endif

}  // namespace
}  // namespace hc::exo
