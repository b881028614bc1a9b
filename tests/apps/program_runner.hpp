#pragma once
// Running a built program from a test: argv spawned (hc::app::runProcess), its
// stdout and stderr captured in files of a private temporary directory and read
// back, how it ended. A program that cannot be started fails the test where it
// is called (EXPECT), and the run reads as not exited. Shared by the program
// tests of tests/apps and tests/hal.

#include <gtest/gtest.h>

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hc/app/file.hpp"
#include "hc/app/process.hpp"

extern char** environ;

namespace hc::test {

/// What a run did.
struct ProgramRun {
  app::ProcessResult result;  ///< exited, exit_code, signal
  std::string out;            ///< all of its stdout
  std::string err;            ///< all of its stderr
};

struct ProgramOptions {
  /// The child's whole environment ("NAME=value"); unset: ours (environmentWith).
  std::optional<std::vector<std::string>> environment;
  std::string working_directory;  ///< empty: ours
};

/// Our environment with NAME set to `value` (added, or replacing NAME's), or
/// without NAME when `value` is nullopt.
inline std::vector<std::string> environmentWith(std::string_view name,
                                                const std::optional<std::string>& value) {
  const std::string prefix = std::string(name) + "=";
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e) {
    if (!std::string_view(*e).starts_with(prefix)) env.emplace_back(*e);
  }
  if (value) env.push_back(prefix + *value);
  return env;
}

/// Runs argv (argv[0] a path, or looked up in PATH) and waits for it.
inline ProgramRun runProgram(const std::vector<std::string>& argv,
                             const ProgramOptions& options = {}) {
  ProgramRun run;
  auto tmp = app::TempDir::create("hc-program-test-");
  EXPECT_TRUE(tmp) << tmp.error().message;
  if (!tmp) return run;
  app::ProcessOptions o;
  o.stdout_path = tmp->file("stdout");
  o.stderr_path = tmp->file("stderr");
  o.environment = options.environment;
  o.working_directory = options.working_directory;
  auto r = app::runProcess(argv, o);
  EXPECT_TRUE(r) << app::commandLine(argv) << ": " << r.error().message;
  if (!r) return run;
  run.result = *r;
  if (auto out = app::readFile(o.stdout_path)) run.out = std::move(*out);
  if (auto err = app::readFile(o.stderr_path)) run.err = std::move(*err);
  return run;
}

/// runProgram of `program` followed by `args`.
inline ProgramRun runProgram(const std::string& program, const std::vector<std::string>& args,
                             const ProgramOptions& options = {}) {
  std::vector<std::string> argv = {program};
  argv.insert(argv.end(), args.begin(), args.end());
  return runProgram(argv, options);
}

}  // namespace hc::test
