// Tests of what the programs share from apps/common: the CAN programs' interface
// names and node id lists (can_args.hpp), real-number options (args.hpp), and
// main()'s helpers (main.hpp: the catch, the exit codes, the stop signals).

#include <gtest/gtest.h>

#include <csignal>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "hc/app/args.hpp"
#include "hc/app/can_args.hpp"
#include "hc/app/main.hpp"
#include "program_runner.hpp"

namespace hc::app {
namespace {

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(CanArgs, InterfaceNames) {
  for (const char* ok : {"can0", "vcan0", "virtual", "can-fd.1", "a23456789012345"}) {
    EXPECT_EQ(interfaceNameProblem(ok), nullptr) << ok;
    auto p = parseInterfaceName("--iface", ok);
    ASSERT_TRUE(p) << p.error().message;
    EXPECT_EQ(*p, ok);
  }
  const struct {
    std::string name;
    const char* why;
  } bad[] = {{"", "empty"},
             {"a234567890123456", "longer than 15"},
             {".", "not an interface name"},
             {"..", "not an interface name"},
             {"can/0", "'/'"},
             {"can:0", "':'"},
             {"can 0", "white space"},
             {"can\n0", "control"},
             {std::string("can\0", 4), "control"}};
  for (const auto& b : bad) {
    const char* why = interfaceNameProblem(b.name);
    ASSERT_NE(why, nullptr) << b.name;
    EXPECT_TRUE(contains(why, b.why)) << b.name << ": " << why;
    auto p = parseInterfaceName("--iface", b.name);
    ASSERT_FALSE(p) << b.name;
    EXPECT_EQ(p.error().code, StatusCode::kInvalidArgument);
    EXPECT_TRUE(contains(p.error().message, "option --iface: ")) << p.error().message;
    EXPECT_FALSE(contains(p.error().message, "\n")) << "a name shown raw: " << p.error().message;
  }
  EXPECT_TRUE(contains(parseInterfaceName("--iface", "a-very-long-interface-name").error().message,
                       "'a-very-long-interface-name' is longer than 15 characters"));
}

TEST(CanArgs, NodeIdLists) {
  auto ids = parseNodeIds("--node-ids", "5,1,127", 8);
  ASSERT_TRUE(ids) << ids.error().message;
  EXPECT_EQ(*ids, (std::vector<std::uint8_t>{5, 1, 127}));
  const struct {
    const char* text;
    const char* says;
  } bad[] = {{"", "is not an integer"},
             {"0", "out of range"},
             {"128", "out of range"},
             {"1,,2", "is not an integer"},
             {"1,2,", "is not an integer"},
             {"1,x", "is not an integer"},
             {"3,4,3", "node id 3 is given twice"},
             {"1,2,3", "at most 2 drives"}};
  for (const auto& b : bad) {
    auto r = parseNodeIds("--node-ids", b.text, 2);
    ASSERT_FALSE(r) << b.text;
    EXPECT_TRUE(contains(r.error().message, "option --node-ids: ")) << r.error().message;
    EXPECT_TRUE(contains(r.error().message, b.says)) << b.text << ": " << r.error().message;
  }
}

TEST(Args, RealNumbers) {
  EXPECT_EQ(*parseReal("--x", "2.5"), 2.5);
  EXPECT_EQ(*parseReal("--x", "-1e-3"), -1e-3);
  EXPECT_EQ(*parseReal("--x", "7", 0, 7), 7.0);
  for (const char* t : {"", "abc", "1.5x", " 1", "0x10"}) {
    auto r = parseReal("--x", t);
    ASSERT_FALSE(r) << t;
    EXPECT_TRUE(contains(r.error().message, "is not a number")) << r.error().message;
  }
  for (const char* t : {"inf", "nan", "1e999"}) {
    auto r = parseReal("--x", t);
    ASSERT_FALSE(r) << t;
    EXPECT_TRUE(contains(r.error().message, "is not a finite number")) << r.error().message;
  }
  auto out = parseReal("--rate-hz", "5", 10, 4000);
  ASSERT_FALSE(out);
  EXPECT_EQ(out.error().message, "option --rate-hz: 5 is out of range [10, 4000]");
}

TEST(Args, FlagsAndNumbersInto) {
  ArgReader in({"--off", "--on=1"});
  bool off = true, on = false;
  ASSERT_TRUE(in.flag(in.next(), off, false));
  EXPECT_FALSE(off);
  auto bad = in.flag(in.next(), on);
  ASSERT_FALSE(bad);
  EXPECT_TRUE(contains(bad.error().message, "takes no value")) << bad.error().message;
  EXPECT_FALSE(on);  // unchanged on an error
  double x = 1.0;
  ASSERT_TRUE(parseRealInto("--x", "2.5", 0, 10, x));
  EXPECT_EQ(x, 2.5);
  EXPECT_FALSE(parseRealInto("--x", "11", 0, 10, x));
  EXPECT_FALSE(parseRealInto("--x", "y", 0, 10, x));
  EXPECT_EQ(x, 2.5);
}

TEST(Main, RunMainCatchesAndExitCodes) {
  char prog[] = "hc-test";
  char a1[] = "one";
  char a2[] = "two";
  char* argv[] = {prog, a1, a2, nullptr};
  std::vector<std::string> seen;
  EXPECT_EQ(runMain("hc-test", 3, argv,
                    [&](const std::vector<std::string>& args) {
                      seen = args;
                      return 7;
                    }),
            7);
  EXPECT_EQ(seen, (std::vector<std::string>{"one", "two"}));
  EXPECT_EQ(
      runMain("hc-test", 3, argv,
              [](const std::vector<std::string>&) -> int { throw std::runtime_error("boom"); }),
      kExitFailure);
  EXPECT_EQ(runMain("hc-test", 3, argv, [](const std::vector<std::string>&) -> int { throw 5; }),
            kExitFailure);
  EXPECT_EQ(usageFailure("hc-test", "bad"), kExitUsage);
  EXPECT_EQ(errorExit("hc-test", "worse", kExitFailure), kExitFailure);
}

TEST(Main, StopSignalsSetTheFlagAndTheProcessLives) {
  const std::atomic<bool>& stop = stopOnSignals();
  EXPECT_FALSE(stop.load());
  ASSERT_EQ(std::raise(SIGTERM), 0);
  EXPECT_TRUE(stop.load());
  EXPECT_EQ(&stopOnSignals(), &stop);
  ASSERT_EQ(std::raise(SIGINT), 0);
  EXPECT_TRUE(stop.load());
  // back to the default, as for the other tests in this process
  std::signal(SIGTERM, SIG_DFL);
  std::signal(SIGINT, SIG_DFL);
}

// The program tests' runner (tests/apps/program_runner.hpp): output captured apart,
// the exit code, the environment given.
TEST(ProgramRunner, CapturesAndSetsTheEnvironment) {
  test::ProgramRun r = test::runProgram({"sh", "-c", "echo out; echo err >&2; exit 3"});
  EXPECT_TRUE(r.result.exited);
  EXPECT_EQ(r.result.exit_code, 3);
  EXPECT_EQ(r.out, "out\n");
  EXPECT_EQ(r.err, "err\n");
  test::ProgramOptions o;
  o.environment = test::environmentWith("HC_RUNNER_PROBE", "a b");
  r = test::runProgram("sh", {"-c", "printf %s \"$HC_RUNNER_PROBE\""}, o);
  EXPECT_TRUE(r.result.success());
  EXPECT_EQ(r.out, "a b");
  ::setenv("HC_RUNNER_PROBE", "set", 1);
  o.environment = test::environmentWith("HC_RUNNER_PROBE", std::nullopt);
  r = test::runProgram("sh", {"-c", "printf %s \"${HC_RUNNER_PROBE-unset}\""}, o);
  EXPECT_EQ(r.out, "unset");
  ::unsetenv("HC_RUNNER_PROBE");
  r = test::runProgram("sh", {"-c", "kill -TERM $$"});
  EXPECT_FALSE(r.result.exited);
  EXPECT_EQ(r.result.signal, SIGTERM);
}

}  // namespace
}  // namespace hc::app
