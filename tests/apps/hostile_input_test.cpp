// Hostile and careless input to the programs, as a table: each row runs one
// program with its arguments (and input files written for it) and expects its
// exit code and a message that names the culprit (the file and line, the field,
// the option). The next program gets the same treatment by adding rows.
//
// Every run has HC_HOSTILE_MARKER in its environment: the injection payloads
// ("touch $HC_HOSTILE_MARKER") would create it, and no run may.
//
// HC_HOSTILE_BIN_DIR=<dir> runs the rows against the programs in <dir> instead of
// the ones just built (e.g. the landed build/bin, to see what they did before);
// the runs are then also limited in memory, as the old ones read /dev/zero to
// exhaustion. Every run is under a time limit: a hang fails the row, never the suite.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "program_runner.hpp"

namespace hc {
namespace {

constexpr int kTimeoutS = 120;  // far beyond any row's run; a hang ends here

struct ProgramPath {
  const char* name;
  const char* built;
};

const ProgramPath kPrograms[] = {
    {"hc-scenario", HC_SCENARIO_EXE}, {"hc-model", HC_MODEL_EXE},   {"hc-bench", HC_BENCH_EXE},
    {"hc-busload", HC_BUSLOAD_EXE},   {"hc-couple", HC_COUPLE_EXE},
};

std::string programPath(const std::string& name) {
  for (const ProgramPath& p : kPrograms) {
    if (name != p.name) continue;
    if (const char* dir = std::getenv("HC_HOSTILE_BIN_DIR"); dir != nullptr && *dir != '\0') {
      return std::string(dir) + "/" + p.name;
    }
    return p.built;
  }
  ADD_FAILURE() << "no program " << name;
  return name;
}

bool againstOtherBinaries() {
  const char* dir = std::getenv("HC_HOSTILE_BIN_DIR");
  return dir != nullptr && *dir != '\0';
}

/// An input file of a row: written to the row's directory before the run.
struct Input {
  std::string name;
  std::string content;
};

enum class Special {
  kNone,
  kFifo,       ///< "{dir}/fifo.yaml" and "{dir}/fifo.urdf" are FIFOs (no writer)
  kBigSparse,  ///< "{dir}/big.yaml": 16 MiB + 1 byte (sparse: nothing written)
};

struct Row {
  std::string program;
  std::vector<std::string> args;  ///< "{dir}" is the row's directory
  std::vector<Input> inputs;      ///< "{dir}" in a content is replaced too
  int exit_code = 2;
  std::vector<std::string> message;  ///< each in stderr ("{dir}" replaced)
  Special special = Special::kNone;
};

std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) {
    s.replace(at, from.size(), to);
  }
  return s;
}

struct RunResult {
  app::ProcessResult result;
  std::string out;
  std::string err;
  bool marker = false;  ///< the injection marker exists after the run
};

// Runs `program` with `args` under the time limit, HC_HOSTILE_MARKER in its
// environment pointing into `dir`.
RunResult runIn(const std::string& dir, const std::string& program,
                const std::vector<std::string>& args) {
  RunResult out;
  const std::string marker = dir + "/MARKER";
  std::vector<std::string> argv;
  if (app::findExecutable("timeout")) {
    argv = {"timeout", "-k", "5", std::to_string(kTimeoutS)};
  }
  if (againstOtherBinaries()) {
    // 4 GB of address space: enough for the programs, not for reading /dev/zero
    argv.insert(argv.end(), {"sh", "-c", "ulimit -v 4000000 && exec \"$0\" \"$@\""});
  }
  argv.push_back(programPath(program));
  argv.insert(argv.end(), args.begin(), args.end());
  test::ProgramOptions o;
  o.environment = test::environmentWith("HC_HOSTILE_MARKER", marker);
  test::ProgramRun run = test::runProgram(argv, o);
  out.result = run.result;
  out.out = std::move(run.out);
  out.err = std::move(run.err);
  out.marker = std::filesystem::exists(marker);
  return out;
}

bool isCharacterDevice(const char* path) {
  struct stat st {};
  return ::stat(path, &st) == 0 && S_ISCHR(st.st_mode);
}

std::string describeRow(const Row& row, const std::string& dir) {
  std::string s = row.program;
  for (const std::string& a : row.args) s += " " + app::commandLine({replaceAll(a, "{dir}", dir)});
  return s;
}

// ---- the inputs ----

// A valid scene of one held control point: 7 lines, a duration that the rows replace.
const std::string kScene =
    "model:\n"                                     // 1
    "  file: humanoid.urdf\n"                      // 2
    "control_points:\n"                            // 3
    "  - name: r_hand\n"                           // 4
    "    frame: r_hand\n"                          // 5
    "    stiffness: {linear: 400, angular: 20}\n"  // 6
    "    damping: {linear: 40, angular: 2}\n";     // 7

std::string sceneWith(const std::string& tail) { return kScene + tail; }

// The same scene with another line in place of a part of it.
std::string sceneReplacing(const std::string& from, const std::string& to) {
  return replaceAll(kScene, from, to);
}

// A control point's name that closes gnuplot's quote and runs a command.
const std::string kInjectedName = R"(x' ; system("touch $HC_HOSTILE_MARKER") ; print ')";

// A two-link arm whose joint origin (line 6) is 1e308 m away; its second link is the
// scene's control point's frame, so that the scene would run on it.
const std::string kFarUrdf =
    "<robot name=\"far\">\n"  // 1
    "  <link name=\"a\"/>\n"  // 2
    "  <link name=\"r_hand\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" "
    "ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\n"  // 3
    "  <joint name=\"j\" type=\"continuous\">\n"                     // 4
    "    <parent link=\"a\"/><child link=\"r_hand\"/>\n"             // 5
    "    <origin xyz=\"1e308 0 0\"/><axis xyz=\"0 0 1\"/>\n"         // 6
    "  </joint>\n"                                                   // 7
    "</robot>\n";                                                    // 8

// The same arm with a ball joint and a sane origin.
const std::string kBallUrdf =
    "<robot name=\"ball\">\n"
    "  <link name=\"a\"/>\n"
    "  <link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" "
    "iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\n"
    "  <link name=\"m1\"/>\n"
    "  <link name=\"m2\"/>\n"
    "  <joint name=\"bx\" type=\"continuous\"><parent link=\"a\"/><child link=\"m1\"/>"
    "<origin xyz=\"0 0 0.5\"/><axis xyz=\"1 0 0\"/></joint>\n"
    "  <joint name=\"by\" type=\"continuous\"><parent link=\"m1\"/><child link=\"m2\"/>"
    "<axis xyz=\"0 1 0\"/></joint>\n"
    "  <joint name=\"bz\" type=\"continuous\"><parent link=\"m2\"/><child link=\"b\"/>"
    "<axis xyz=\"0 0 1\"/></joint>\n"
    "  <hc_spherical name=\"ball\" joints=\"bx by bz\"/>\n"
    "</robot>\n";

std::string deepList(int depth) {
  return "description: " + std::string(std::size_t(depth), '[') +
         std::string(std::size_t(depth), ']') + "\n";
}

// The table. Exit codes are each program's own: 2 a bad command line or input
// (hc-scenario's scenes), 1 a run or file that failed (hc-model: the model file
// could not be loaded; an output that could not be written).
std::vector<Row> rows() {
  const std::string bench_short = "--period-us";  // hc-bench jitter: 1 s at 100 Hz
  return {
      // ---- hc-scenario: scenes ----
      {"hc-scenario",
       {"reach", "--scene", "{dir}/inj.yaml", "--plot", "{dir}/out.png"},
       {{"inj.yaml", sceneReplacing("name: r_hand",
                                    "name: \"" + replaceAll(kInjectedName, "\"", "\\\"") + "\"")}},
       2,
       {"{dir}/inj.yaml:4: control_points[0].name: ", "letters, digits"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("duration: 1e308\n")}},
       2,
       {"{dir}/s.yaml:8: duration: must be in (0, 3600], got 1e308"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("duration: 1e16\n")}},
       2,
       {"{dir}/s.yaml:8: duration: must be in (0, 3600], got 1e16"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("duration: 1e9\n")}},
       2,
       {"{dir}/s.yaml:8: duration: must be in (0, 3600], got 1e9"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("controller: {dt: 1e-300}\n")}},
       2,
       {"{dir}/s.yaml:8: controller.dt: must be in [1e-05, 0.1], got 1e-300"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("duration: 3600\ncontroller: {dt: 1e-5}\n")}},
       2,
       {"{dir}/s.yaml:8: duration: ", "more than 10000000 (kMaxSteps)"}},
      {"hc-scenario",
       {"reach", "--duration", "1e-300"},
       {},
       2,
       {"--duration = 1e-300 s at controller.dt = 0.001 s: less than one step"}},
      {"hc-scenario",
       {"passivity", "--duration", "1e-300"},
       {},
       2,
       {"--duration = 1e-300 s", "less than one step"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("    target: {sine: {amplitude: [0.01, 0, 0], frequency_hz: 1e308}}\n"
                             "duration: 0.1\n")}},
       2,
       {"{dir}/s.yaml:8: control_points[0].target.sine.frequency_hz: must be <= 500 Hz"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneReplacing("{linear: 40,", "{linear: 1e300,")}},
       2,
       {"{dir}/s.yaml:7: control_points[0].damping.linear: must be in (0, 1e+09], got 1e300"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneReplacing("{linear: 400,", "{linear: 1e6,") + "duration: 0.2\n"}},
       2,
       {"{dir}/s.yaml:6: control_points[0].stiffness: ", "shorter than one step"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith(deepList(500))}},
       2,
       {"{dir}/s.yaml:8: nested deeper than 32 levels"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("duration: !!str 0.2\n")}},
       2,
       {"{dir}/s.yaml:8: duration: expected a number, got '0.2' tagged !!str"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", sceneWith("duration: 0.1\n---\nduration: 7\n")}},
       2,
       {"{dir}/s.yaml:9: a second YAML document"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", replaceAll(kScene, "  file: humanoid.urdf\n",
                              "  file: humanoid.urdf\n  scale: 1e-300\n")}},
       2,
       {"{dir}/s.yaml:3: model.scale: must be in [0.001, 1000], got 1e-300"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/s.yaml"},
       {{"s.yaml", replaceAll(kScene, "humanoid.urdf", "far.urdf") + "duration: 0.1\n"},
        {"far.urdf", kFarUrdf}},
       2,
       {"{dir}/s.yaml: model.file: {dir}/far.urdf:6: <joint name=\"j\">: <origin> xyz=\"1e308 0 "
        "0\""}},
      {"hc-scenario",
       {"reach", "--scene", "/dev/zero"},
       {},
       2,
       {"'/dev/zero': it is a character device, not a regular file"}},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/fifo.yaml"},
       {},
       2,
       {"'{dir}/fifo.yaml': it is a FIFO (named pipe), not a regular file"},
       Special::kFifo},
      {"hc-scenario",
       {"reach", "--scene", "{dir}/big.yaml"},
       {},
       2,
       {"'{dir}/big.yaml': it has 16777217 bytes, more than the 16 MiB"},
       Special::kBigSparse},
      {"hc-scenario",
       {"reach", "--plot", "/dev/full"},
       {},
       1,
       {"--plot", "'/dev/full': No space left on device"}},
      // ---- hc-scenario: the command line ----
      {"hc-scenario", {"reach", "--scene", ""}, {}, 2, {"option --scene needs a value"}},
      // (refused before too: kept so that the reader's rework cannot lose it)
      {"hc-scenario", {"reach", "--scene="}, {}, 2, {"option --scene needs a value"}},
      {"hc-scenario",
       {"reach", "--duration", "0.1", "--duration", "0.2"},
       {},
       2,
       {"option --duration is given twice"}},
      {"hc-scenario", {"reach", "--json", "--json"}, {}, 2, {"option --json is given twice"}},
      // ---- hc-model ----
      {"hc-model",
       {"fk", "{dir}/ball.urdf", "--q", R"({"ball": [1e155, 0, 0]})", "--json"},
       {{"ball.urdf", kBallUrdf}},
       2,
       {"--q: joint 'ball' (spherical): the rotation vector [1e+155, 0, 0]"}},
      {"hc-model",
       {"fk", "{dir}/ball.urdf", "--q", R"({"ball": [0, 0, 1e-320, 1e-320]})"},
       {{"ball.urdf", kBallUrdf}},
       2,
       {"--q: joint 'ball' (spherical): the quaternion", "too small to give a direction"}},
      {"hc-model",
       {"info", "{dir}/ball.urdf", "--scale", "1e-300"},
       {{"ball.urdf", kBallUrdf}},
       2,
       {"option --scale: 1e-300 is not in [0.001, 1000]"}},
      {"hc-model",
       {"info", "{dir}/ball.urdf", "--scale", "1e9"},
       {{"ball.urdf", kBallUrdf}},
       2,
       {"option --scale: 1e9 is not in [0.001, 1000]"}},
      {"hc-model",
       {"fk", "{dir}/far.urdf"},
       {{"far.urdf", kFarUrdf}},
       1,
       {"{dir}/far.urdf:6: <joint name=\"j\">: <origin> xyz=\"1e308 0 0\"", "beyond ±10000 m"}},
      {"hc-model",
       {"info", "/dev/zero"},
       {},
       1,
       {"/dev/zero: cannot read the URDF file: it is a character device"}},
      {"hc-model",
       {"info", "{dir}/fifo.urdf"},
       {},
       1,
       {"{dir}/fifo.urdf: cannot read the URDF file: it is a FIFO"},
       Special::kFifo},
      {"hc-model",
       {"info", "{dir}/ball.urdf", "--scale", "2", "--scale", "3"},
       {{"ball.urdf", kBallUrdf}},
       2,
       {"option --scale is given twice"}},
      {"hc-model",
       {"fk", "{dir}/ball.urdf", "--q", ""},
       {{"ball.urdf", kBallUrdf}},
       2,
       {"option --q needs a value"}},
      // ---- hc-bench ----
      {"hc-bench",
       {"jitter", "--duration-s", "1", bench_short, "10000", "--plot", "/dev/full"},
       {},
       1,
       {"'/dev/full': No space left on device"}},
      {"hc-bench",
       {"jitter", "--duration-s", "1", "--duration-s", "2"},
       {},
       2,
       {"option --duration-s is given twice"}},
      {"hc-bench", {"jitter", "--json", ""}, {}, 2, {"option --json needs a value"}},
      // ---- hc-busload ----
      {"hc-busload", {"--rate-hz", "1e-308"}, {}, 2, {"option --rate-hz: 1e-308 is not in [1,"}},
      {"hc-busload",
       {"--heartbeat-ms", "1e-300"},
       {},
       2,
       {"option --heartbeat-ms: 1e-300 is neither 0"}},
      {"hc-busload", {"--drives", "2", "--drives", "3"}, {}, 2, {"option --drives is given twice"}},
      {"hc-busload", {"--rate-hz", ""}, {}, 2, {"option --rate-hz needs a value"}},
      // ---- hc-couple: its flags through apps/common's reader ----
      {"hc-couple",
       {"--virtual-time", "--duration-s", "0.05", "--duration-s", "0.1"},
       {},
       2,
       {"option --duration-s is given twice"}},
      {"hc-couple",
       {"--virtual-time", "--duration-s", "0.05", "--json", ""},
       {},
       2,
       {"option --json needs a value"}},
      {"hc-couple",
       {"--virtual-time", "--virtual-time"},
       {},
       2,
       {"option --virtual-time is given twice"}},
  };
}

class HostileInput : public ::testing::TestWithParam<std::size_t> {};

TEST_P(HostileInput, RefusedNamingTheCulprit) {
  const std::vector<Row> all = rows();
  ASSERT_LT(GetParam(), all.size());
  const Row& row = all[GetParam()];
  auto tmp = app::TempDir::create("hc-hostile-");
  ASSERT_TRUE(tmp) << tmp.error().message;
  const std::string dir = tmp->path();
  for (const Input& in : row.inputs) {
    ASSERT_TRUE(app::writeFile(tmp->file(in.name), replaceAll(in.content, "{dir}", dir)));
  }
  if (row.special == Special::kFifo) {
    for (const char* name : {"fifo.yaml", "fifo.urdf"}) {
      ASSERT_EQ(::mkfifo(tmp->file(name).c_str(), 0600), 0) << name;
    }
  } else if (row.special == Special::kBigSparse) {
    const std::string big = tmp->file("big.yaml");
    ASSERT_TRUE(app::writeFile(big, kScene));
    std::filesystem::resize_file(big, app::kMaxInputFileBytes + 1);
  }
  std::vector<std::string> args;
  bool dev_full = false;
  for (const std::string& a : row.args) {
    args.push_back(replaceAll(a, "{dir}", dir));
    dev_full = dev_full || a == "/dev/full";
  }
  const std::string what = describeRow(row, dir);
  if (dev_full) {
    ASSERT_TRUE(isCharacterDevice("/dev/full")) << "/dev/full is not the device it should be";
    // the landed hc-bench removed its --plot target before drawing: run as root it
    // deleted the device (restore: mknod -m 666 /dev/full c 1 7)
    if (againstOtherBinaries()) GTEST_SKIP() << what << ": not run against other binaries";
  }
  const RunResult r = runIn(dir, row.program, args);
  EXPECT_FALSE(r.marker) << what << ": the planted command ran";
  EXPECT_TRUE(r.result.exited) << what << ": " << r.result.describe();
  EXPECT_EQ(r.result.exit_code, row.exit_code) << what << "\n--- stderr ---\n"
                                               << r.err << "--- stdout (first 400) ---\n"
                                               << r.out.substr(0, 400);
  for (const std::string& m : row.message) {
    const std::string want = replaceAll(m, "{dir}", dir);
    EXPECT_NE(r.err.find(want), std::string::npos)
        << what << "\n  stderr lacks: " << want << "\n--- stderr ---\n"
        << r.err;
  }
  EXPECT_EQ(r.err.find("internal error"), std::string::npos) << what << ": " << r.err;
  if (dev_full) {
    EXPECT_TRUE(isCharacterDevice("/dev/full")) << what << " replaced /dev/full";
  }
}

INSTANTIATE_TEST_SUITE_P(Programs, HostileInput, ::testing::Range<std::size_t>(0, rows().size()),
                         [](const ::testing::TestParamInfo<std::size_t>& p) {
                           const Row row = rows()[p.param];
                           std::string name = row.program + "_" + std::to_string(p.param);
                           for (char& c : name) {
                             if (c == '-') c = '_';
                           }
                           return name;
                         });

// ---- plots: an odd but valid --plot path is written, and nothing it holds runs ----

// A --plot file name holding a quote and line breaks: pasted into a gnuplot script
// it ends the string and the line, and the next line runs (it did, in both programs).
std::string oddPlotName() { return "x'\nsystem(\"touch $HC_HOSTILE_MARKER\")\nprint 'y.png"; }

bool isPngFile(const std::string& path) {
  auto data = app::readFile(path);
  return data && data->size() > 8 && data->compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

TEST(HostilePlot, ScenarioWritesAnOddPathAndRunsNothing) {
  if (!app::findExecutable("gnuplot")) GTEST_SKIP() << "needs gnuplot (toolchain/setup.sh)";
  auto tmp = app::TempDir::create("hc-hostile-");
  ASSERT_TRUE(tmp);
  // a held point: the verdict holds after a short run
  ASSERT_TRUE(app::writeFile(tmp->file("hold.yaml"), sceneWith("duration: 0.1\n")));
  const std::string png = tmp->file(oddPlotName());
  const RunResult r = runIn(tmp->path(), "hc-scenario",
                            {"reach", "--scene", tmp->file("hold.yaml"), "--plot", png});
  EXPECT_FALSE(r.marker) << "the command in the --plot path ran";
  EXPECT_EQ(r.result.exit_code, 0) << r.err << r.out;
  EXPECT_TRUE(isPngFile(png)) << "no PNG at the odd path";
}

TEST(HostilePlot, BenchWritesAnOddPathAndRunsNothing) {
  if (!app::findExecutable("gnuplot")) GTEST_SKIP() << "needs gnuplot (toolchain/setup.sh)";
  auto tmp = app::TempDir::create("hc-hostile-");
  ASSERT_TRUE(tmp);
  const std::string png = tmp->file(oddPlotName());
  const RunResult r = runIn(tmp->path(), "hc-bench",
                            {"jitter", "--duration-s", "1", "--period-us", "10000", "--plot", png});
  EXPECT_FALSE(r.marker) << "the command in the --plot path ran";
  EXPECT_EQ(r.result.exit_code, 0) << r.err << r.out;
  EXPECT_TRUE(isPngFile(png)) << "no PNG at the odd path";
}

TEST(HostilePlot, ScenarioNameThatWouldRunACommand) {
  // the same name as the table's first row, run for what it would do: nothing runs,
  // and the scene is refused before any run or plot
  auto tmp = app::TempDir::create("hc-hostile-");
  ASSERT_TRUE(tmp);
  const std::string yaml =
      sceneReplacing("name: r_hand", "name: \"" + replaceAll(kInjectedName, "\"", "\\\"") + "\"");
  ASSERT_TRUE(app::writeFile(tmp->file("inj.yaml"), yaml));
  const RunResult r =
      runIn(tmp->path(), "hc-scenario",
            {"reach", "--scene", tmp->file("inj.yaml"), "--plot", tmp->file("out.png")});
  EXPECT_FALSE(r.marker) << "the command in the control point's name ran";
  EXPECT_EQ(r.result.exit_code, 2) << r.err << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp->file("out.png")));
}

}  // namespace
}  // namespace hc
