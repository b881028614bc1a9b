// hc-bench: timing benchmarks of the haptic_coupling runtime (see cli.cpp for
// the command line). The only place in the program that catches exceptions.

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/app/args.hpp"
#include "jitter.hpp"

namespace {

int run(const std::vector<std::string>& args) {
  auto cmd = hc::bench::parseCommandLine(args);
  if (!cmd) {
    if (args.empty()) std::fputs(hc::bench::usageText().c_str(), stderr);
    const bool jitter = !args.empty() && args.front() == "jitter";
    std::fprintf(stderr, "hc-bench: %s\nTry 'hc-bench%s --help'.\n", cmd.error().message.c_str(),
                 jitter ? " jitter" : "");
    return hc::app::kExitUsage;
  }
  switch (cmd->kind) {
    case hc::bench::CommandKind::kUsage:
      std::fputs(hc::bench::usageText().c_str(), stdout);
      return hc::app::kExitOk;
    case hc::bench::CommandKind::kJitterUsage:
      std::fputs(hc::bench::jitterUsageText().c_str(), stdout);
      return hc::app::kExitOk;
    case hc::bench::CommandKind::kJitter:
      break;
  }
  auto r = hc::bench::runJitter(cmd->jitter);
  if (!r) {
    std::fflush(stdout);
    std::fprintf(stderr, "hc-bench: error: %s\n", r.error().message.c_str());
    return r.error().code == hc::StatusCode::kInvalidArgument ? hc::app::kExitUsage
                                                              : hc::app::kExitFailure;
  }
  return hc::app::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hc-bench: internal error: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "hc-bench: internal error (unknown exception)\n");
  }
  return hc::app::kExitFailure;
}
