// hc-bench: timing benchmarks of the haptic_coupling runtime (see cli.cpp for
// the command line). main() is hc::app::runMain, the only place that catches.

#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "doctor.hpp"
#include "hc/app/args.hpp"
#include "hc/app/main.hpp"
#include "jitter.hpp"

namespace {

constexpr const char* kProgram = "hc-bench";

int run(const std::vector<std::string>& args) {
  if (!args.empty() && args.front() == "doctor") {
    return hc::bench::doctorMain(std::vector<std::string>(args.begin() + 1, args.end()));
  }
  auto cmd = hc::bench::parseCommandLine(args);
  if (!cmd) {
    if (args.empty()) std::fputs(hc::bench::usageText().c_str(), stderr);
    const bool jitter = !args.empty() && args.front() == "jitter";
    return hc::app::usageFailure(kProgram, cmd.error().message,
                                 jitter ? "hc-bench jitter" : kProgram);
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
    return hc::app::errorExit(kProgram, r.error().message,
                              r.error().code == hc::StatusCode::kInvalidArgument
                                  ? hc::app::kExitUsage
                                  : hc::app::kExitFailure);
  }
  return hc::app::kExitOk;
}

}  // namespace

int main(int argc, char** argv) { return hc::app::runMain(kProgram, argc, argv, run); }
