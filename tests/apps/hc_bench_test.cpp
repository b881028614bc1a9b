// Tests of hc-bench: the cyclictest histogram parser, the command line, the
// report and plot helpers, the shared app helpers (hc_app_common), and the built
// program run end to end. Timing is never asserted: only counts and consistency.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "cyclictest.hpp"
#include "hc/app/args.hpp"
#include "hc/app/file.hpp"
#include "hc/app/gnuplot.hpp"
#include "hc/app/process.hpp"
#include "jitter.hpp"
#include "plot.hpp"
#include "program_runner.hpp"

extern char** environ;

namespace hc::bench {
namespace {

using nlohmann::json;

// 100 samples: 97 in 1 µs buckets 0..9 (limit 10 µs), 3 beyond.
constexpr const char* kSample =
    "# /dev/cpu_dma_latency set to 0us\n"
    "# Histogram\n"
    "000000 000000\n"
    "000001 000000\n"
    "000002 000010\n"
    "000003 000050\n"
    "000004 000030\n"
    "000005 000005\n"
    "000006 000000\n"
    "000007 000000\n"
    "000008 000000\n"
    "000009 000002\n"
    "# Total: 000000097\n"
    "# Min Latencies: 00002\n"
    "# Avg Latencies: 00004\n"
    "# Max Latencies: 00042\n"
    "# Histogram Overflows: 00003\n"
    "# Histogram Overflow at cycle number:\n"
    "# Thread 0: 00011 00050 00077\n";

CyclictestHistogram sampleHistogram() {
  auto h = parseCyclictestHistogram(kSample);
  EXPECT_TRUE(h) << h.error().message;
  return *h;
}

// ---- cyclictest histogram parser ----

TEST(HcBenchCyclictestParser, ReadsBucketsAndSummaryLines) {
  const CyclictestHistogram h = sampleHistogram();
  ASSERT_EQ(h.counts.size(), 10u);
  EXPECT_EQ(h.limitUs(), 10);
  EXPECT_EQ(h.counts[2], 10u);
  EXPECT_EQ(h.counts[3], 50u);
  EXPECT_EQ(h.counts[9], 2u);
  EXPECT_EQ(h.inRange(), 97u);
  EXPECT_EQ(h.overflows, 3u);
  EXPECT_EQ(h.samples(), 100u);
  ASSERT_TRUE(h.total_line);
  EXPECT_EQ(*h.total_line, 97u);
  EXPECT_EQ(h.min_us, 2);
  EXPECT_EQ(h.avg_us, 4);
  EXPECT_EQ(h.max_us, 42);
}

TEST(HcBenchCyclictestParser, PercentilesUseTheRankRuleAndFlagTheOverflow) {
  const CyclictestHistogram h = sampleHistogram();
  const auto at = [&](double q) { return cyclictestPercentile(h, q); };
  EXPECT_EQ(at(0.0).us, 2);   // rank 1
  EXPECT_EQ(at(0.10).us, 2);  // rank 10: the last sample of bucket 2
  EXPECT_EQ(at(0.11).us, 3);  // rank 11
  EXPECT_EQ(at(0.50).us, 3);  // rank 50
  EXPECT_EQ(at(0.90).us, 4);  // rank 90
  EXPECT_EQ(at(0.95).us, 5);  // rank 95
  EXPECT_EQ(at(0.97).us, 9);  // rank 97: the last in-range sample
  EXPECT_FALSE(at(0.97).in_overflow);
  const CtValue p99 = at(0.99);  // rank 99: among the 3 overflows
  EXPECT_TRUE(p99.in_overflow);
  EXPECT_EQ(p99.us, 10);  // reported as the histogram's limit
  // the max comes from "# Max Latencies", exact even beyond the limit
  const CtValue max = cyclictestMax(h);
  EXPECT_EQ(max.us, 42);
  EXPECT_FALSE(max.in_overflow);
  EXPECT_EQ(at(1.0).us, 42);
}

TEST(HcBenchCyclictestParser, SumsThreadColumns) {
  auto h = parseCyclictestHistogram(
      "000000 000001 000000\n000001 000002 000003\n"
      "# Max Latencies: 00005 00009\n# Min Latencies: 00003 00000\n"
      "# Histogram Overflows: 00001 00002\n");
  ASSERT_TRUE(h) << h.error().message;
  EXPECT_EQ(h->counts[0], 1u);
  EXPECT_EQ(h->counts[1], 5u);
  EXPECT_EQ(h->overflows, 3u);
  EXPECT_EQ(h->max_us, 9);
  EXPECT_EQ(h->min_us, 0);
}

TEST(HcBenchCyclictestParser, MaxWithoutTheMaxLine) {
  auto h = parseCyclictestHistogram("000000 000000\r\n000001 000004\r\n000002 000000\r\n");
  ASSERT_TRUE(h) << h.error().message;
  EXPECT_EQ(cyclictestMax(*h).us, 1);
  EXPECT_FALSE(cyclictestMax(*h).in_overflow);
  h->overflows = 1;
  EXPECT_EQ(cyclictestMax(*h).us, 3);
  EXPECT_TRUE(cyclictestMax(*h).in_overflow);
}

TEST(HcBenchCyclictestParser, RejectsMalformedText) {
  auto bad_row = parseCyclictestHistogram("000000 000001\n000001 abc\n");
  ASSERT_FALSE(bad_row);
  EXPECT_EQ(bad_row.error().code, StatusCode::kInvalidArgument);
  EXPECT_NE(bad_row.error().message.find("line 2"), std::string::npos) << bad_row.error().message;

  auto lone = parseCyclictestHistogram("000000\n");
  EXPECT_FALSE(lone);

  auto bad_max = parseCyclictestHistogram("000000 000001\n# Max Latencies: lots\n");
  ASSERT_FALSE(bad_max);
  EXPECT_NE(bad_max.error().message.find("Max Latencies"), std::string::npos);

  auto empty = parseCyclictestHistogram("# Histogram\n# Total: 000000000\n");
  ASSERT_FALSE(empty);
  EXPECT_NE(empty.error().message.find("no histogram"), std::string::npos);
}

TEST(HcBenchCyclictestParser, EmptyHistogramGivesZero) {
  auto h = parseCyclictestHistogram("000000 000000\n000001 000000\n");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->samples(), 0u);
  EXPECT_EQ(cyclictestPercentile(*h, 0.5).us, 0);
}

TEST(HcBenchCyclictestArgv, MatchesOurRun) {
  CyclictestParams p;
  p.period_us = 1000;
  p.duration_s = 10;
  p.hist_limit_us = 10'000;
  const std::vector<std::string> plain = cyclictestArgv(p, "F");
  EXPECT_EQ(plain, (std::vector<std::string>{"cyclictest", "-q", "-m", "-t1", "-i", "1000", "-D",
                                             "10", "-h", "10000", "--histfile=F"}));
  p.prio = 80;
  p.cpu = 1;
  const std::vector<std::string> rt = cyclictestArgv(p, "F");
  EXPECT_EQ(rt, (std::vector<std::string>{"cyclictest", "-q", "-m", "-t1", "-i", "1000", "-D", "10",
                                          "-p", "80", "-a", "1", "-h", "10000", "--histfile=F"}));
  EXPECT_EQ(cyclictestHistLimitUs(1000), 10'000);
  EXPECT_EQ(cyclictestHistLimitUs(20'000), 40'000);
  EXPECT_EQ(cyclictestHistLimitUs(10'000'000), 100'000);
}

// ---- command line ----

Expected<Command> parse(std::vector<std::string> args) { return parseCommandLine(args); }

TEST(HcBenchArgs, Defaults) {
  auto c = parse({"jitter"});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->kind, CommandKind::kJitter);
  const JitterOptions& o = c->jitter;
  EXPECT_EQ(o.period_us, 1000);
  EXPECT_EQ(o.duration_s, 10);
  EXPECT_EQ(o.prio, 0);
  EXPECT_FALSE(o.cpu);
  EXPECT_EQ(o.load_us, 0);
  EXPECT_TRUE(o.json_path.empty());
  EXPECT_TRUE(o.plot_path.empty());
  EXPECT_FALSE(o.vs_cyclictest);
  EXPECT_EQ(o.policy, RtPolicy::kBestEffort);
  EXPECT_EQ(o.releases(), 10'000u);
}

TEST(HcBenchArgs, EveryOptionInBothSpellings) {
  auto c = parse({"jitter", "--period-us", "500", "--duration-s=3", "--prio", "80", "--cpu=1",
                  "--load-us", "100", "--json", "out.json", "--plot=out.png", "--vs-cyclictest",
                  "--policy", "enforce"});
  ASSERT_TRUE(c) << c.error().message;
  const JitterOptions& o = c->jitter;
  EXPECT_EQ(o.period_us, 500);
  EXPECT_EQ(o.duration_s, 3);
  EXPECT_EQ(o.prio, 80);
  EXPECT_EQ(o.cpu, 1);
  EXPECT_EQ(o.load_us, 100);
  EXPECT_EQ(o.json_path, "out.json");
  EXPECT_EQ(o.plot_path, "out.png");
  EXPECT_TRUE(o.vs_cyclictest);
  EXPECT_EQ(o.policy, RtPolicy::kEnforce);
  EXPECT_EQ(o.releases(), 6000u);
}

TEST(HcBenchArgs, Help) {
  EXPECT_EQ(parse({"--help"})->kind, CommandKind::kUsage);
  EXPECT_EQ(parse({"-h"})->kind, CommandKind::kUsage);
  EXPECT_EQ(parse({"jitter", "--help"})->kind, CommandKind::kJitterUsage);
  EXPECT_EQ(parse({"jitter", "--period-us", "500", "-h"})->kind, CommandKind::kJitterUsage);
  EXPECT_NE(jitterUsageText().find("--vs-cyclictest"), std::string::npos);
  EXPECT_NE(usageText().find("jitter"), std::string::npos);
}

TEST(HcBenchArgs, ErrorsNameTheOptionAndTheProblem) {
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> expected;  // all in the message
  };
  const std::vector<Case> cases = {
      {{"jitter", "--period-us", "abc"}, {"--period-us", "'abc' is not an integer"}},
      {{"jitter", "--period-us", "0"}, {"--period-us", "out of range", "10 .. 10000000"}},
      {{"jitter", "--period-us", "9"}, {"--period-us", "out of range"}},
      {{"jitter", "--period-us", "10000001"}, {"--period-us", "out of range"}},
      {{"jitter", "--period-us", "99999999999999999999"}, {"--period-us", "out of range"}},
      {{"jitter", "--period-us", "1e3"}, {"--period-us", "not an integer"}},
      {{"jitter", "--period-us="}, {"--period-us", "needs a value"}},
      {{"jitter", "--period-us"}, {"--period-us", "needs a value"}},
      {{"jitter", "--duration-s", "0"}, {"--duration-s", "out of range"}},
      {{"jitter", "--duration-s", "-3"}, {"--duration-s", "out of range"}},
      {{"jitter", "--period-us", "5000000", "--duration-s", "1"}, {"--duration-s", "one period"}},
      {{"jitter", "--prio", "100"}, {"--prio", "out of range"}},
      {{"jitter", "--cpu", "one"}, {"--cpu", "not an integer"}},
      {{"jitter", "--load-us", "1.5"}, {"--load-us", "not an integer"}},
      {{"jitter", "--json", "--plot", "p.png"}, {"--json", "needs a value"}},
      {{"jitter", "--vs-cyclictest=yes"}, {"--vs-cyclictest", "takes no value"}},
      {{"jitter", "--policy", "strict"}, {"--policy", "'strict'", "enforce, best-effort"}},
      {{"jitter", "--bogus"}, {"unknown option --bogus"}},
      {{"jitter", "stray"}, {"unexpected argument 'stray'"}},
      {{"frobnicate"}, {"unknown command 'frobnicate'"}},
      {{"--bogus"}, {"unknown option --bogus"}},
      {{}, {"no command"}},
  };
  for (const Case& c : cases) {
    auto r = parseCommandLine(c.args);
    std::string joined;
    for (const std::string& a : c.args) joined += a + " ";
    ASSERT_FALSE(r) << joined;
    EXPECT_EQ(r.error().code, StatusCode::kInvalidArgument) << joined;
    for (const std::string& e : c.expected) {
      EXPECT_NE(r.error().message.find(e), std::string::npos)
          << joined << "-> '" << r.error().message << "' lacks '" << e << "'";
    }
  }
}

TEST(HcBenchArgs, ParseIntegerIsStrict) {
  EXPECT_EQ(*app::parseInteger("--x", "42", 0, 100), 42);
  EXPECT_EQ(*app::parseInteger("--x", "-7", -10, 100), -7);
  EXPECT_FALSE(app::parseInteger("--x", "", 0, 100));
  EXPECT_FALSE(app::parseInteger("--x", " 4", 0, 100));
  EXPECT_FALSE(app::parseInteger("--x", "4 ", 0, 100));
  EXPECT_FALSE(app::parseInteger("--x", "+4", 0, 100));
  EXPECT_FALSE(app::parseInteger("--x", "0x10", 0, 100));
  EXPECT_FALSE(app::parseInteger("--x", "101", 0, 100));
}

// ---- report ----

TEST(HcBenchReport, RatiosAreTakenAtCyclictestsResolution) {
  EXPECT_DOUBLE_EQ(latencyRatio(52.3, 52), 1.0);  // same 1 µs bucket
  EXPECT_DOUBLE_EQ(latencyRatio(1.9, 1), 1.0);
  EXPECT_DOUBLE_EQ(latencyRatio(0.4, 0), 1.0);  // no division by zero
  EXPECT_DOUBLE_EQ(latencyRatio(2.0, 1), 2.5 / 1.5);
  EXPECT_DOUBLE_EQ(latencyRatio(60.0, 49), 60.5 / 49.5);
}

JitterResult fakeResult(bool with_cyclictest) {
  JitterResult r;
  r.options.period_us = 1000;
  r.options.duration_s = 1;
  r.options.vs_cyclictest = with_cyclictest;
  r.rt.items.push_back({"mlockall", true, "MCL_CURRENT | MCL_FUTURE"});
  r.rt.items.push_back({"sched_fifo", false, "Operation \"not\" permitted"});
  r.stats = std::make_unique<ExecutorStats>();
  for (int i = 0; i < 1000; ++i) {
    r.stats->wake_latency.record(i < 980 ? 3'200 : 9'500);  // p50 3.2 µs, p99 9.5 µs
    r.stats->compute.record(150);
  }
  r.stats->cycles = 1000;
  if (with_cyclictest) {
    CyclictestRun ct;
    ct.argv = {"cyclictest", "-q", "--histfile=/some/tmp/file"};
    ct.hist = sampleHistogram();  // p50 3, p99 beyond the limit, max 42
    r.cyclictest = std::move(ct);
  }
  return r;
}

TEST(HcBenchReport, JsonHasEveryField) {
  const JitterResult r = fakeResult(true);
  const json j = jitterJson(r);
  for (const char* k : {"p50_us", "p90_us", "p99_us", "p999_us", "p9999_us", "max_us", "overruns",
                        "missed_cycles", "cycles", "compute"}) {
    EXPECT_TRUE(j["ours"].contains(k)) << k;
  }
  for (const char* k : {"p50_us", "p99_us", "max_us"}) {
    EXPECT_TRUE(j["ours"]["compute"].contains(k)) << k;
  }
  EXPECT_NEAR(j["ours"]["p50_us"].get<double>(), 3.2, 0.01);  // a bucket's upper edge
  EXPECT_EQ(j["ours"]["cycles"].get<int>(), 1000);
  EXPECT_EQ(j["cyclictest"]["p50_us"].get<int>(), 3);
  EXPECT_EQ(j["cyclictest"]["p99_us"].get<int>(), 10);
  EXPECT_TRUE(j["cyclictest"]["beyond_hist_limit"]["p99"].get<bool>());
  EXPECT_EQ(j["cyclictest"]["max_us"].get<int>(), 42);
  EXPECT_EQ(j["cyclictest"]["samples"].get<int>(), 100);
  // no path of the machine in the document
  EXPECT_EQ(j["cyclictest"]["command"].get<std::string>().find("/some/tmp"), std::string::npos);
  EXPECT_DOUBLE_EQ(j["ratio"]["p50"].get<double>(), 1.0);
  EXPECT_TRUE(j["ratio"].contains("p99"));
  EXPECT_TRUE(j["ratio"].contains("max"));
  EXPECT_FALSE(j["verdict"]["conclusive"].get<bool>());
  for (const char* k : {"period_us", "duration_s", "prio", "cpu", "load_us"}) {
    EXPECT_TRUE(j["config"].contains(k)) << k;
  }
  EXPECT_TRUE(j["config"]["cpu"].is_null());
  ASSERT_TRUE(j["rt_setup"]["items"].is_array());
  EXPECT_EQ(j["rt_setup"]["items"][1]["detail"].get<std::string>(), "Operation \"not\" permitted");
}

TEST(HcBenchReport, WithoutCyclictestThereIsNoComparison) {
  const JitterResult r = fakeResult(false);
  const json j = jitterJson(r);
  EXPECT_FALSE(j.contains("cyclictest"));
  EXPECT_FALSE(j.contains("ratio"));
  const std::string s = jitterSummary(r);
  EXPECT_NE(s.find("p99.99"), std::string::npos);
  EXPECT_NE(s.find("verdict: no reference run"), std::string::npos) << s;
  const std::size_t header = s.find("wake-up latency [us]");
  ASSERT_NE(header, std::string::npos);
  const std::string header_line = s.substr(header, s.find('\n', header) - header);
  EXPECT_EQ(header_line.find("cyclictest"), std::string::npos) << header_line;
}

TEST(HcBenchReport, SummaryShowsBothAndAVerdict) {
  JitterResult r = fakeResult(true);
  std::string s = jitterSummary(r);
  EXPECT_NE(s.find("ours/cyclictest"), std::string::npos) << s;
  EXPECT_NE(s.find(">=10"), std::string::npos) << s;  // the flagged overflow
  EXPECT_NE(s.find("verdict: inconclusive"), std::string::npos) << s;

  // all within range: cyclictest p50 3 µs, p99 5 µs
  r.cyclictest->hist.overflows = 0;
  r.cyclictest->hist.counts[9] = 0;
  r.cyclictest->hist.counts[4] += 5;
  s = jitterSummary(r);
  EXPECT_NE(s.find("verdict: GOAL NOT MET: p99"), std::string::npos) << s;  // ours 9.5 vs 5
  const Comparison c = compare(ourFigures(r.stats->wake_latency), ctFigures(r.cyclictest->hist));
  EXPECT_TRUE(c.conclusive);
  EXPECT_FALSE(c.within_goal);
  EXPECT_DOUBLE_EQ(c.p50, 1.0);
}

// ---- plot ----

TEST(HcBenchPlot, OurBucketsAreRegroupedIntoReadableBins) {
  LatencyHistogram h;
  for (std::int64_t v : {500, 1500, 1500, 1500, 1600, 52'300, 2'500'000, 1'200'000'000})
    h.record(v);
  const std::vector<PlotBin> bins = plotBins(h);
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < bins.size(); ++i) {
    total += bins[i].count;
    EXPECT_LT(bins[i].lower_us, bins[i].upper_us);
    if (i > 0) {
      EXPECT_LE(bins[i - 1].upper_us, bins[i].lower_us + 1e-9);
    }
    if (bins[i].upper_us <= 1000.0) {
      EXPECT_DOUBLE_EQ(bins[i].upper_us - bins[i].lower_us, 1.0);
    } else {
      EXPECT_NEAR(bins[i].upper_us / bins[i].lower_us, std::pow(10.0, 1.0 / 20.0), 1e-9);
    }
  }
  EXPECT_EQ(total, h.count());
  ASSERT_EQ(bins.size(), 5u);
  EXPECT_EQ(bins[0].lower_us, 0.0);  // 0.5 µs
  EXPECT_EQ(bins[0].count, 1u);
  EXPECT_EQ(bins[1].lower_us, 1.0);  // 1.5 µs x3, 1.6 µs
  EXPECT_EQ(bins[1].count, 4u);
  EXPECT_EQ(bins[2].lower_us, 52.0);
  EXPECT_LE(bins[3].lower_us, 2500.0);  // 2.5 ms
  EXPECT_GT(bins[3].upper_us, 2500.0);
  EXPECT_LE(bins[4].lower_us, 1.2e6);  // 1.2 s
  EXPECT_GT(bins[4].upper_us, 1.2e6);
}

TEST(HcBenchPlot, CyclictestBucketsKeepTheirWidthAndLeaveOverflowsOut) {
  const std::vector<PlotBin> bins = plotBins(sampleHistogram());
  ASSERT_EQ(bins.size(), 5u);
  std::uint64_t total = 0;
  for (const PlotBin& b : bins) total += b.count;
  EXPECT_EQ(total, 97u);
  EXPECT_EQ(bins[1].lower_us, 3.0);
  EXPECT_EQ(bins[1].count, 50u);
}

TEST(HcBenchPlot, ScriptHasLogAxesAndQuotesNames) {
  PlotSpec spec;
  spec.output_path = "it's\nsystem(\"touch x\").png";
  spec.title = "line one\nline \"two\" `touch y`";
  spec.series.push_back({"ours", {{1.0, 2.0, 3}}});
  spec.series.push_back({"cyclictest's", {{2.0, 3.0, 4}}});
  const auto script = gnuplotScript(spec, {"a.dat", "b.dat"});
  ASSERT_TRUE(script) << script.error().message;
  const std::string& s = *script;
  EXPECT_NE(s.find("set logscale xy"), std::string::npos);
  // the output path is not in the script at all: gnuplot writes a generated name
  // and the PNG is copied to the user's path (hc/app/gnuplot.hpp)
  EXPECT_EQ(s.find("it's"), std::string::npos) << s;
  EXPECT_EQ(s.find("set output"), std::string::npos) << s;
  // titles are single-quoted pieces (no backquote substitution inside them)
  EXPECT_NE(s.find(R"(set title 'line one'."\n".'line "two" `touch y`')"), std::string::npos) << s;
  EXPECT_EQ(s.find("\"line"), std::string::npos) << s;
  EXPECT_NE(s.find("'a.dat'"), std::string::npos);
  EXPECT_NE(s.find("'b.dat'"), std::string::npos);
  EXPECT_NE(s.find("title 'cyclictest''s'"), std::string::npos) << s;
  // a control character other than a line break cannot be made literal: refused
  spec.title = "a\rb";
  EXPECT_FALSE(gnuplotScript(spec, {"a.dat", "b.dat"}));
  const std::string full = app::gnuplotScript(app::GnuplotPlot{1280, 720, s, {}});
  EXPECT_EQ(full.rfind("set terminal pngcairo size 1280,720", 0), 0u) << full;
  EXPECT_NE(full.find(std::string("set output '") + app::kGnuplotOutputName + "'\n"),
            std::string::npos)
      << full;
}

// ---- hc_app_common ----

TEST(HcBenchAppCommon, RunProcessCapturesOutputAndExitStatus) {
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp) << tmp.error().message;
  app::ProcessOptions o;
  o.stdout_path = tmp->file("out");
  o.stderr_path = tmp->file("err");
  auto r = app::runProcess({"sh", "-c", "echo out; echo err >&2; exit 3"}, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->exited);
  EXPECT_EQ(r->exit_code, 3);
  EXPECT_FALSE(r->success());
  EXPECT_EQ(r->describe(), "exit code 3");
  EXPECT_EQ(*app::readFile(o.stdout_path), "out\n");
  EXPECT_EQ(*app::readFile(o.stderr_path), "err\n");

  o.stderr_path = o.stdout_path;  // one shared log
  r = app::runProcess({"sh", "-c", "echo out; echo err >&2"}, o);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->success());
  EXPECT_EQ(*app::readFile(o.stdout_path), "out\nerr\n");

  r = app::runProcess({"sh", "-c", "kill -TERM $$"});
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->exited);
  EXPECT_EQ(r->signal, 15);
  EXPECT_NE(r->describe().find("signal 15"), std::string::npos);
}

TEST(HcBenchAppCommon, MissingProgramsAreUnavailable) {
  auto r = app::runProcess({"hc-no-such-program-xyz"});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StatusCode::kUnavailable);
  EXPECT_NE(r.error().message.find("hc-no-such-program-xyz"), std::string::npos);
  EXPECT_FALSE(app::findExecutable("hc-no-such-program-xyz"));
  EXPECT_TRUE(app::findExecutable("sh"));

  app::ProcessOptions o;
  o.environment = std::vector<std::string>{"PATH=/hc-no-such-dir"};
  r = app::runProcess({"sh", "-c", "true"}, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StatusCode::kUnavailable);
}

TEST(HcBenchAppCommon, CommandLineQuotes) {
  EXPECT_EQ(app::commandLine({"cyclictest", "-i", "1000", "--histfile=a/b.txt"}),
            "cyclictest -i 1000 --histfile=a/b.txt");
  EXPECT_EQ(app::commandLine({"a", "b c", "it's", ""}), "a 'b c' 'it'\\''s' ''");
}

TEST(HcBenchAppCommon, FilesAndTempDirs) {
  std::string dir;
  {
    auto tmp = app::TempDir::create("hc-bench-test-");
    ASSERT_TRUE(tmp) << tmp.error().message;
    dir = tmp->path();
    ASSERT_TRUE(app::writeFile(tmp->file("a.txt"), "hello\n"));
    EXPECT_EQ(*app::readFile(tmp->file("a.txt")), "hello\n");
    EXPECT_TRUE(app::checkWritable(tmp->file("new.json")));
    EXPECT_FALSE(app::checkWritable(tmp->path()));  // a directory
    auto missing_dir = app::checkWritable(tmp->file("no/such/dir/x.json"));
    ASSERT_FALSE(missing_dir);
    EXPECT_NE(missing_dir.error().message.find("does not exist"), std::string::npos);
    auto missing = app::readFile(tmp->file("nothing"));
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.error().message.find("nothing"), std::string::npos);
  }
  EXPECT_FALSE(app::readFile(dir + "/a.txt"));  // removed with its directory
}

TEST(HcBenchAppCommon, ReadFileTakesRegularFilesOnly) {
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp);
  // a FIFO without a writer blocked the open forever; /dev/zero never ended
  const std::string fifo = tmp->file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const auto& [path, kind] : std::vector<std::pair<std::string, std::string>>{
           {fifo, "a FIFO"}, {"/dev/zero", "a character device"}, {tmp->path(), "a directory"}}) {
    auto r = app::readFile(path);
    ASSERT_FALSE(r) << path;
    EXPECT_EQ(r.error().message, "cannot read '" + path + "': it is " + kind +
                                     (kind == "a FIFO" ? " (named pipe)" : "") +
                                     ", not a regular file");
  }
  ASSERT_TRUE(app::writeFile(tmp->file("ten"), "0123456789"));
  EXPECT_TRUE(app::readFile(tmp->file("ten"), 10));
  auto big = app::readFile(tmp->file("ten"), 9);
  ASSERT_FALSE(big);
  EXPECT_NE(big.error().message.find("it has 10 bytes, more than the"), std::string::npos)
      << big.error().message;
  EXPECT_FALSE(app::readFile(""));
}

TEST(HcBenchAppCommon, ArgReaderRefusesRepeatsAndEmptyValues) {
  const auto first_error = [](std::vector<std::string> args) -> std::string {
    app::ArgReader in(std::move(args));
    while (!in.done()) {
      const app::Arg a = in.next();
      if (!a.isOption()) continue;
      if (a.name == "--flag") {
        if (auto f = in.flag(a); !f) return f.error().message;
      } else if (auto v = in.value(a); !v) {
        return v.error().message;
      }
    }
    return "accepted";
  };
  EXPECT_EQ(first_error({"--x", "1", "--y", "2"}), "accepted");
  EXPECT_EQ(first_error({"--x", "1", "--x", "2"}), "option --x is given twice: give it once");
  EXPECT_EQ(first_error({"--x=1", "--x", "2"}), "option --x is given twice: give it once");
  EXPECT_EQ(first_error({"--flag", "--flag"}), "option --flag is given twice: give it once");
  EXPECT_EQ(first_error({"--x", ""}), "option --x needs a value (it is empty)");
  EXPECT_EQ(first_error({"--x="}), "option --x needs a value (it is empty)");
  EXPECT_EQ(first_error({"--x", "-5"}), "accepted");  // a negative number is a value
}

TEST(HcBenchAppCommon, GnuplotStringsAreLiteral) {
  EXPECT_EQ(*app::gnuplotString("plain", "t"), "'plain'");
  EXPECT_EQ(*app::gnuplotString("it's", "t"), "'it''s'");
  EXPECT_EQ(*app::gnuplotString("a\nb", "t"), R"('a'."\n".'b')");
  EXPECT_EQ(*app::gnuplotString("`x` \"y\" @z $w", "t"), "'`x` \"y\" @z $w'");
  auto bad = app::gnuplotString("a\tb", "the title");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("the title: control character 0x09"), std::string::npos);
}

TEST(HcBenchAppCommon, ChildProcessInAnotherDirectory) {
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp);
  EXPECT_TRUE(tmp->path().starts_with("/")) << tmp->path();
  app::ProcessOptions o;
  o.stdout_path = tmp->file("out");  // opened before the change of directory
  o.working_directory = tmp->path();
  auto r = app::runProcess({"sh", "-c", "pwd; touch here"}, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->success());
  EXPECT_EQ(*app::readFile(o.stdout_path), tmp->path() + "\n");
  EXPECT_TRUE(app::readFile(tmp->file("here")));
}

TEST(HcBenchAppCommon, RenderPngChecksGnuplotAndTheOutput) {
  if (!app::findExecutable("gnuplot")) GTEST_SKIP() << "needs gnuplot (toolchain/setup.sh)";
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp);
  app::GnuplotPlot p;
  p.width_px = 320;
  p.height_px = 200;
  p.data = {{"d.dat", "0 0\n1 1\n"}};
  p.commands = "plot 'd.dat' using 1:2 with lines title " + *app::gnuplotString("it's", "t") + "\n";
  const std::string png = tmp->file("a.png");
  ASSERT_TRUE(app::renderPng(p, png));
  auto data = app::readFile(png);
  ASSERT_TRUE(data);
  EXPECT_EQ(data->compare(0, 8, "\x89PNG\r\n\x1a\n"), 0);
  // a failed write is an error naming the file (it said "wrote" before)
  if (::access("/dev/full", W_OK) == 0) {
    auto full = app::renderPng(p, "/dev/full");
    ASSERT_FALSE(full);
    EXPECT_NE(full.error().message.find("'/dev/full': No space left on device"), std::string::npos)
        << full.error().message;
  }
  // gnuplot failing is an error naming the output file, with gnuplot's words
  p.commands = "plot 'no-such.dat' using 1:2\n";
  auto failed = app::renderPng(p, tmp->file("b.png"));
  ASSERT_FALSE(failed);
  EXPECT_NE(failed.error().message.find("the plot '" + tmp->file("b.png") + "'"), std::string::npos)
      << failed.error().message;
  EXPECT_FALSE(app::readFile(tmp->file("b.png")));
  // data files have generated names only
  p.data = {{"../x", ""}};
  EXPECT_FALSE(app::renderPng(p, tmp->file("c.png")));
}

// ---- the program, end to end ----

using BenchRun = test::ProgramRun;

// Runs the built hc-bench; `path` replaces PATH in its environment if given.
BenchRun runBench(const std::vector<std::string>& args,
                  const std::optional<std::string>& path = std::nullopt) {
  test::ProgramOptions o;
  if (path) o.environment = test::environmentWith("PATH", *path);
  return test::runProgram(HC_BENCH_EXE, args, o);
}

json readJson(const std::string& path) {
  auto text = app::readFile(path);
  EXPECT_TRUE(text) << text.error().message;
  if (!text) return json();
  json j = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << *text;
  return j;
}

TEST(HcBenchCli, HelpExitsZero) {
  BenchRun b = runBench({"--help"});
  EXPECT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_NE(b.out.find("usage: hc-bench"), std::string::npos) << b.out;
  b = runBench({"jitter", "--help"});
  EXPECT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_NE(b.out.find("--period-us"), std::string::npos) << b.out;
  EXPECT_NE(b.out.find("--vs-cyclictest"), std::string::npos) << b.out;
  b = runBench({});
  EXPECT_EQ(b.result.exit_code, 2);
  EXPECT_NE(b.err.find("usage: hc-bench"), std::string::npos) << b.err;
}

TEST(HcBenchCli, BadArgumentsExitTwoNamingTheOption) {
  struct Case {
    std::vector<std::string> args;
    std::string named;
  };
  for (const Case& c : std::vector<Case>{{{"jitter", "--period-us", "abc"}, "--period-us"},
                                         {{"jitter", "--period-us", "0"}, "--period-us"},
                                         {{"jitter", "--bogus"}, "--bogus"},
                                         {{"jitter", "--prio", "100"}, "--prio"},
                                         {{"jitter", "--duration-s"}, "--duration-s"}}) {
    const BenchRun b = runBench(c.args);
    EXPECT_TRUE(b.result.exited);
    EXPECT_EQ(b.result.exit_code, 2) << c.named << ": " << b.err;
    EXPECT_NE(b.err.find(c.named), std::string::npos) << b.err;
    EXPECT_NE(b.err.find("hc-bench jitter --help"), std::string::npos) << b.err;
    EXPECT_TRUE(b.out.empty()) << b.out;
  }
}

TEST(HcBenchCli, JitterWritesJson) {
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp);
  const std::string json_path = tmp->file("j.json");
  const BenchRun b =
      runBench({"jitter", "--period-us", "1000", "--duration-s", "1", "--json", json_path});
  ASSERT_EQ(b.result.exit_code, 0) << b.out << b.err;
  EXPECT_NE(b.out.find("real-time set-up"), std::string::npos) << b.out;
  EXPECT_NE(b.out.find("p99.99"), std::string::npos) << b.out;
  EXPECT_NE(b.out.find("verdict:"), std::string::npos) << b.out;

  const json j = readJson(json_path);
  ASSERT_TRUE(j.is_object());
  const json& ours = j["ours"];
  for (const char* k : {"p50_us", "p90_us", "p99_us", "p999_us", "p9999_us", "max_us", "overruns",
                        "missed_cycles", "cycles"}) {
    EXPECT_TRUE(ours.contains(k) && ours[k].is_number()) << k;
  }
  for (const char* k : {"p50_us", "p99_us", "max_us"}) {
    EXPECT_TRUE(ours["compute"].contains(k) && ours["compute"][k].is_number()) << k;
  }
  const auto cycles = ours["cycles"].get<std::int64_t>();
  const auto missed = ours["missed_cycles"].get<std::int64_t>();
  EXPECT_GE(cycles, 500);
  EXPECT_LE(cycles, 1001);
  EXPECT_LE(std::abs(cycles + missed - 1000), 5) << cycles << " + " << missed;
  EXPECT_LE(ours["p50_us"].get<double>(), ours["p99_us"].get<double>());
  EXPECT_LE(ours["p99_us"].get<double>(), ours["max_us"].get<double>());
  EXPECT_LE(ours["compute"]["p50_us"].get<double>(), ours["compute"]["max_us"].get<double>());
  EXPECT_EQ(j["config"]["period_us"].get<int>(), 1000);
  EXPECT_EQ(j["config"]["duration_s"].get<int>(), 1);
  EXPECT_EQ(j["config"]["prio"].get<int>(), 0);
  EXPECT_TRUE(j["config"]["cpu"].is_null());
  EXPECT_EQ(j["config"]["load_us"].get<int>(), 0);
  EXPECT_TRUE(j["rt_setup"]["items"].is_array());
  EXPECT_TRUE(j["rt_setup"].contains("preempt_rt"));
  EXPECT_FALSE(j.contains("cyclictest"));
  EXPECT_FALSE(j.contains("ratio"));
}

TEST(HcBenchCli, VsCyclictestWithJsonAndPlot) {
  if (!app::findExecutable("cyclictest") || !app::findExecutable("gnuplot")) {
    // in CI a skip would hide a missing install step: fail there
    if (std::getenv("CI") != nullptr)
      FAIL() << "cyclictest or gnuplot missing: setup.sh must install them";
    GTEST_SKIP() << "needs cyclictest (rt-tests) and gnuplot (toolchain/setup.sh installs them)";
  }
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp);
  const std::string json_path = tmp->file("j.json");
  const std::string png_path = tmp->file("p.png");
  const BenchRun b = runBench(
      {"jitter", "--vs-cyclictest", "--duration-s", "1", "--json", json_path, "--plot", png_path});
  ASSERT_EQ(b.result.exit_code, 0) << b.out << b.err;
  EXPECT_NE(b.out.find("ours/cyclictest"), std::string::npos) << b.out;
  EXPECT_NE(b.out.find("verdict:"), std::string::npos) << b.out;

  const json j = readJson(json_path);
  ASSERT_TRUE(j.is_object());
  const json& ct = j["cyclictest"];
  for (const char* k : {"p50_us", "p90_us", "p99_us", "p999_us", "max_us", "samples"}) {
    EXPECT_TRUE(ct.contains(k) && ct[k].is_number()) << k;
  }
  EXPECT_GT(ct["samples"].get<std::int64_t>(), 500);
  EXPECT_LE(ct["p50_us"].get<std::int64_t>(), ct["p99_us"].get<std::int64_t>());
  if (!ct["beyond_hist_limit"]["max"].get<bool>()) {
    EXPECT_LE(ct["p99_us"].get<std::int64_t>(), ct["max_us"].get<std::int64_t>());
  }
  for (const char* k : {"p50", "p99", "max"}) {
    EXPECT_TRUE(j["ratio"].contains(k) && j["ratio"][k].get<double>() > 0.0) << k;
  }
  EXPECT_TRUE(j["verdict"]["text"].is_string());

  auto png = app::readFile(png_path);
  ASSERT_TRUE(png) << png.error().message;
  ASSERT_GT(png->size(), 8u);
  EXPECT_EQ(png->compare(0, 8, "\x89PNG\r\n\x1a\n"), 0);
}

TEST(HcBenchCli, MissingToolsAreReportedBeforeTheRun) {
  auto tmp = app::TempDir::create("hc-bench-test-");
  ASSERT_TRUE(tmp);
  const std::string json_path = tmp->file("j.json");
  BenchRun b = runBench({"jitter", "--vs-cyclictest", "--json", json_path}, tmp->path());
  EXPECT_EQ(b.result.exit_code, 1) << b.out << b.err;
  EXPECT_NE(b.err.find("cyclictest is not installed"), std::string::npos) << b.err;
  EXPECT_FALSE(app::readFile(json_path));

  b = runBench({"jitter", "--plot", tmp->file("p.png")}, tmp->path());
  EXPECT_EQ(b.result.exit_code, 1) << b.out << b.err;
  EXPECT_NE(b.err.find("gnuplot is not installed"), std::string::npos) << b.err;
}

}  // namespace
}  // namespace hc::bench
