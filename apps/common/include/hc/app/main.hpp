#pragma once
/// What every hc-* program's main() does alike: run the program's body on its
/// arguments as the one place that catches (an exception escaping it is an
/// internal error: named, exit kExitFailure), say a bad command line the same way,
/// and turn SIGINT / SIGTERM into a stop request. Setup only.

#include <atomic>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace hc::app {

/// Runs `body` on argv[1..argc) and returns its exit code. Anything it throws is
/// caught here: "<program>: internal error: <what>" on stderr, kExitFailure.
int runMain(std::string_view program, int argc, char** argv,
            const std::function<int(const std::vector<std::string>& args)>& body) noexcept;

/// "<program>: <message>" and "Try '<help_command> --help'." on stderr (the help
/// command defaults to the program); returns kExitUsage.
int usageFailure(std::string_view program, const std::string& message,
                 std::string_view help_command = {});

/// "<program>: error: <message>" on stderr; returns `exit_code`.
int errorExit(std::string_view program, const std::string& message, int exit_code);

/// From now on SIGINT and SIGTERM set the returned flag (a lock-free store: async-
/// signal-safe) instead of ending the process; the program polls it and stops
/// cleanly (drives disabled, files written). The same flag for every call.
const std::atomic<bool>& stopOnSignals();

}  // namespace hc::app
