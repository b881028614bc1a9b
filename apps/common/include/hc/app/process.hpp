#pragma once
/// Running another program (cyclictest, gnuplot, ...) as a child process with
/// posix_spawn, waiting for it and reporting how it ended. Setup only.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::app {

struct ProcessOptions {
  std::string stdout_path;  ///< the child's stdout goes to this file (truncated); empty: ours
  std::string stderr_path;  ///< likewise stderr; the same path as stdout_path: one shared file
  /// Start the child under SCHED_OTHER at priority 0, whatever the caller runs
  /// at (a SCHED_FIFO caller's priority would otherwise be inherited).
  bool reset_scheduling = true;
  /// The child's whole environment ("NAME=value"); unset: ours.
  std::optional<std::vector<std::string>> environment;
  /// The child starts in this directory; empty: ours. stdout_path and stderr_path
  /// are opened before the change (relative to ours), and argv[0] is looked up
  /// before it too.
  std::string working_directory;
};

/// How a child process ended.
struct ProcessResult {
  bool exited = false;  ///< it returned from main / called exit
  int exit_code = -1;   ///< when exited
  int signal = 0;       ///< the signal that ended it, when !exited

  bool success() const noexcept { return exited && exit_code == 0; }
  /// "exit code 3", "killed by signal 9 (Killed)".
  std::string describe() const;
};

/// Runs argv (argv[0] is looked up in PATH unless it contains a '/') and waits
/// for it. A program that cannot be started is an error (kUnavailable when it is
/// not found); a program that runs and fails is a ProcessResult.
Expected<ProcessResult> runProcess(const std::vector<std::string>& argv,
                                   const ProcessOptions& options = {});

/// The full path of `name` found in PATH (or `name` itself if it contains a '/'
/// and is executable); nullopt if there is none.
std::optional<std::string> findExecutable(std::string_view name);

/// argv as a line a shell would accept (arguments quoted where needed), for messages.
std::string commandLine(const std::vector<std::string>& argv);

}  // namespace hc::app
