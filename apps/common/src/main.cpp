#include "hc/app/main.hpp"

#include <csignal>
#include <cstdio>
#include <exception>

#include "hc/app/args.hpp"

namespace hc::app {

namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler stores to it");

extern "C" void onStopSignal(int) { g_stop.store(true, std::memory_order_relaxed); }

}  // namespace

int runMain(std::string_view program, int argc, char** argv,
            const std::function<int(const std::vector<std::string>& args)>& body) noexcept {
  const std::string name(program);
  try {
    return body(std::vector<std::string>(argv + (argc > 0 ? 1 : 0), argv + argc));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", name.c_str(), e.what());
  } catch (...) {
    std::fprintf(stderr, "%s: internal error (unknown exception)\n", name.c_str());
  }
  return kExitFailure;
}

int usageFailure(std::string_view program, const std::string& message,
                 std::string_view help_command) {
  const std::string name(program);
  const std::string help(help_command.empty() ? program : help_command);
  std::fprintf(stderr, "%s: %s\nTry '%s --help'.\n", name.c_str(), message.c_str(), help.c_str());
  return kExitUsage;
}

int errorExit(std::string_view program, const std::string& message, int exit_code) {
  const std::string name(program);
  std::fprintf(stderr, "%s: error: %s\n", name.c_str(), message.c_str());
  return exit_code;
}

const std::atomic<bool>& stopOnSignals() {
  struct sigaction sa {};
  sa.sa_handler = onStopSignal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  return g_stop;
}

}  // namespace hc::app
