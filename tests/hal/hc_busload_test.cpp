// Tests of hc-busload: its command line (hc_busload_lib), and the built program
// run end to end: exit codes, the text verdict, and the JSON, whose totals are
// recomputed here from the frames it lists.

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "hc/app/file.hpp"
#include "hc/app/process.hpp"

#include "../apps/program_runner.hpp"

namespace hc::busload {
namespace {

using nlohmann::json;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// ---- the command line ------------------------------------------------------------

TEST(HcBusloadCli, Defaults) {
  auto c = parseCommandLine({});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->config.drives, 4u);
  EXPECT_DOUBLE_EQ(c->config.rate_hz, 1000.0);
  EXPECT_EQ(c->config.bitrate, 1'000'000u);
  EXPECT_FALSE(c->config.fd);
  EXPECT_DOUBLE_EQ(c->config.max_load, 0.70);
  EXPECT_DOUBLE_EQ(c->config.heartbeat_period_s, 0.100);
  EXPECT_FALSE(c->json);
}

TEST(HcBusloadCli, EveryOption) {
  auto c =
      parseCommandLine({"--drives", "3", "--rate-hz=800", "--bitrate", "500000", "--fd",
                        "--data-bitrate", "2000000", "--one-tpdo", "--packed-torque",
                        "--first-node", "5", "--heartbeat-ms", "0", "--max-load", "60", "--json"});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->config.drives, 3u);
  EXPECT_DOUBLE_EQ(c->config.rate_hz, 800.0);
  EXPECT_EQ(c->config.bitrate, 500'000u);
  EXPECT_TRUE(c->config.fd);
  EXPECT_EQ(c->config.data_bitrate, 2'000'000u);
  EXPECT_TRUE(c->config.brs());
  EXPECT_TRUE(c->config.one_tpdo);
  EXPECT_TRUE(c->config.packed_torque);
  EXPECT_EQ(c->config.first_node_id, 5);
  EXPECT_DOUBLE_EQ(c->config.heartbeat_period_s, 0.0);
  EXPECT_DOUBLE_EQ(c->config.max_load, 0.60);
  EXPECT_TRUE(c->json);
}

TEST(HcBusloadCli, BadArgumentsNameTheOption) {
  struct Case {
    std::vector<std::string> args;
    std::string part;
  };
  const std::vector<Case> cases = {
      {{"--drives", "0"}, "--drives"},
      {{"--drives", "9"}, "--drives"},
      {{"--drives"}, "--drives"},
      {{"--rate-hz", "fast"}, "--rate-hz"},
      {{"--rate-hz", "0"}, "--rate-hz"},
      {{"--bitrate", "2000000"}, "--bitrate"},
      {{"--bitrate", "0"}, "--bitrate"},
      {{"--data-bitrate", "5000000"}, "--data-bitrate needs --fd"},
      {{"--fd", "--data-bitrate", "500000"}, "--data-bitrate"},
      {{"--fd", "--data-bitrate", "10000000"}, "--data-bitrate"},
      {{"--one-tpdo"}, "--one-tpdo needs --fd"},
      {{"--first-node", "126"}, "--first-node"},
      {{"--first-node", "0"}, "--first-node"},
      {{"--heartbeat-ms", "-1"}, "--heartbeat-ms"},
      // values whose figures would not be finite: refused as given, not after deriving
      {{"--rate-hz", "1e-308"}, "option --rate-hz: 1e-308 is not in [1, 100000]"},
      {{"--rate-hz", "0.5"}, "option --rate-hz: 0.5 is not in [1, 100000]"},
      {{"--heartbeat-ms", "1e-300"}, "option --heartbeat-ms: 1e-300 is neither 0"},
      {{"--heartbeat-ms", "70000"}, "--heartbeat-ms"},
      // the argument reader: an option once, never empty
      {{"--drives", "2", "--drives", "3"}, "option --drives is given twice"},
      {{"--json", "--json"}, "option --json is given twice"},
      {{"--rate-hz", ""}, "option --rate-hz needs a value (it is empty)"},
      {{"--max-load", "120"}, "--max-load"},
      {{"--json=yes"}, "--json"},
      {{"--frobnicate"}, "unknown option --frobnicate"},
      {{"stray"}, "unexpected argument 'stray'"},
  };
  for (const Case& k : cases) {
    auto c = parseCommandLine(k.args);
    ASSERT_FALSE(c) << k.part;
    EXPECT_EQ(c.error().code, StatusCode::kInvalidArgument);
    EXPECT_TRUE(contains(c.error().message, k.part)) << c.error().message;
  }
}

// ---- the program ---------------------------------------------------------------------

using BusloadRun = test::ProgramRun;

BusloadRun runBusload(const std::vector<std::string>& args) {
  return test::runProgram(HC_BUSLOAD_EXE, args);
}

json parseOut(const BusloadRun& b) {
  json j = json::parse(b.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << b.out;
  return j;
}

// Checks the JSON's shape and recomputes its totals from the frames it lists.
void checkTotals(const json& j, double nominal_rate, double data_rate) {
  ASSERT_TRUE(j.contains("frames"));
  double nominal = 0.0, worst = 0.0;
  const auto add = [&](const json& f, double share) {
    for (const char* k : {"id", "bytes", "fd", "brs", "mapping", "bits"}) {
      ASSERT_TRUE(f.contains(k)) << k << " in " << f.dump();
    }
    const json& bits = f["bits"];
    const double scale = f["brs"].get<bool>() ? nominal_rate / data_rate : 1.0;
    nominal += share * (bits["arbitration"]["nominal"].get<double>() +
                        bits["data"]["nominal"].get<double>() * scale);
    worst += share * (bits["arbitration"]["worst"].get<double>() +
                      bits["data"]["worst"].get<double>() * scale);
    int mapped = 0;
    for (const json& m : f["mapping"]) mapped += m["bits"].get<int>();
    EXPECT_LE(mapped, 8 * f["bytes"].get<int>()) << f.dump();
  };
  for (const json& f : j["frames"]) add(f, 1.0);
  for (const json& f : j["heartbeats"]["frames"])
    add(f, j["heartbeats"]["per_cycle"].get<double>());
  EXPECT_NEAR(j["bits_per_cycle"]["nominal"].get<double>(), nominal, 1e-6);
  EXPECT_NEAR(j["bits_per_cycle"]["worst"].get<double>(), worst, 1e-6);
  const double cycle_bits = nominal_rate / j["config"]["rate_hz"].get<double>();
  EXPECT_NEAR(j["load_pct"]["nominal"].get<double>(), 100.0 * nominal / cycle_bits, 1e-6);
  EXPECT_NEAR(j["load_pct"]["worst"].get<double>(), 100.0 * worst / cycle_bits, 1e-6);
}

TEST(HcBusloadProgram, HelpExitsZero) {
  BusloadRun b = runBusload({"--help"});
  EXPECT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_TRUE(contains(b.out, "usage: hc-busload")) << b.out;
}

TEST(HcBusloadProgram, FourClassicDrivesDoNotFit) {
  BusloadRun b =
      runBusload({"--drives", "4", "--rate-hz", "1000", "--bitrate", "1000000", "--json"});
  ASSERT_TRUE(b.result.exited);
  EXPECT_EQ(b.result.exit_code, 1) << b.err;
  const json j = parseOut(b);
  ASSERT_TRUE(j.is_object());
  ASSERT_EQ(j["frames"].size(), 13u);
  const json& sync = j["frames"][0];
  EXPECT_EQ(sync["id"], 0x080);
  EXPECT_EQ(sync["bytes"], 0);
  EXPECT_EQ(sync["fd"], false);
  EXPECT_EQ(sync["brs"], false);
  EXPECT_EQ(sync["bits"]["worst"], 55);
  const json& rpdo = j["frames"][1];
  EXPECT_EQ(rpdo["id"], 0x201);
  EXPECT_EQ(rpdo["bytes"], 4);
  EXPECT_EQ(rpdo["bits"]["nominal"], 79);
  EXPECT_EQ(rpdo["bits"]["worst"], 95);
  EXPECT_EQ(rpdo["mapping"][0]["index"], "0x6040");
  EXPECT_EQ(rpdo["mapping"][1]["index"], "0x6071");
  const json& tpdo2 = j["frames"][6];
  EXPECT_EQ(tpdo2["id"], 0x281);
  EXPECT_EQ(tpdo2["bytes"], 6);
  EXPECT_EQ(tpdo2["bits"]["worst"], 115);
  EXPECT_NEAR(j["bits_per_cycle"]["nominal"].get<double>(), 1125.2, 1e-9);
  EXPECT_NEAR(j["bits_per_cycle"]["worst"].get<double>(), 1357.6, 1e-9);
  EXPECT_NEAR(j["load_pct"]["worst"].get<double>(), 135.76, 1e-9);
  EXPECT_EQ(j["fits"], false);
  EXPECT_EQ(j["assumptions"]["intermission_bits"], 3);
  ASSERT_EQ(j["suggestions"].size(), 3u);
  for (const json& s : j["suggestions"]) EXPECT_LE(s["load_pct_worst"].get<double>(), 70.0);
  EXPECT_TRUE(contains(j["verdict"].get<std::string>(), "4 drives at 514 Hz")) << j["verdict"];
  checkTotals(j, 1e6, 1e6);
}

TEST(HcBusloadProgram, FourFdDrivesFit) {
  BusloadRun b = runBusload({"--drives", "4", "--rate-hz", "1000", "--bitrate", "1000000", "--fd",
                             "--data-bitrate", "5000000", "--json"});
  EXPECT_EQ(b.result.exit_code, 0) << b.err;
  const json j = parseOut(b);
  ASSERT_TRUE(j.is_object());
  ASSERT_EQ(j["frames"].size(), 13u);
  for (const json& f : j["frames"]) {
    EXPECT_EQ(f["fd"], true);
    EXPECT_EQ(f["brs"], true);
  }
  EXPECT_EQ(j["frames"][0]["bits"]["arbitration"]["worst"], 32);
  EXPECT_EQ(j["frames"][0]["bits"]["data"]["worst"], 35);
  EXPECT_NEAR(j["bits_per_cycle"]["nominal"].get<double>(), 567.4, 1e-9);
  EXPECT_NEAR(j["bits_per_cycle"]["worst"].get<double>(), 637.6, 1e-9);
  EXPECT_NEAR(j["load_pct"]["worst"].get<double>(), 63.76, 1e-9);
  EXPECT_EQ(j["fits"], true);
  EXPECT_TRUE(j["suggestions"].empty());
  checkTotals(j, 1e6, 5e6);
}

TEST(HcBusloadProgram, TextVerdict) {
  BusloadRun b = runBusload({"--drives", "2"});
  EXPECT_EQ(b.result.exit_code, 1) << b.err;
  EXPECT_TRUE(contains(b.out, "load: nominal 58.6 %, worst 70.6 % (limit 70 %)")) << b.out;
  EXPECT_TRUE(contains(b.out, "or a packed torque RPDO")) << b.out;
  b = runBusload({"--drives", "2", "--packed-torque"});
  EXPECT_EQ(b.result.exit_code, 0) << b.out;
  EXPECT_TRUE(contains(b.out, "fits: bus load 61.1 % (worst case) <= 70 %")) << b.out;
}

TEST(HcBusloadProgram, BadCommandLineExitsTwo) {
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"--drives", "0"},
                                             {"--bitrate", "2000000"},
                                             {"--data-bitrate", "5000000"},
                                             {"--frobnicate"}}) {
    BusloadRun b = runBusload(args);
    EXPECT_EQ(b.result.exit_code, 2) << args[0];
    EXPECT_TRUE(contains(b.err, args[0])) << b.err;
    EXPECT_TRUE(b.out.empty()) << b.out;
  }
}

}  // namespace
}  // namespace hc::busload
