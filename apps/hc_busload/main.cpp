// hc-busload: the CAN bus-load budget of a configuration (see cli.cpp for the
// command line). main() is hc::app::runMain, the only place that catches.

#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/app/args.hpp"
#include "hc/app/main.hpp"
#include "hc/hal/bus_load.hpp"
#include "report.hpp"

namespace {

constexpr const char* kProgram = "hc-busload";

int run(const std::vector<std::string>& args) {
  auto cmd = hc::busload::parseCommandLine(args);
  if (!cmd) {
    return hc::app::usageFailure(kProgram, cmd.error().message);
  }
  if (cmd->help) {
    std::fputs(hc::busload::usageText().c_str(), stdout);
    return hc::app::kExitOk;
  }
  auto report = hc::hal::computeBusLoad(cmd->config);
  if (!report) {  // parseCommandLine validated the configuration already
    std::fprintf(stderr, "hc-busload: %s\n", report.error().message.c_str());
    return hc::app::kExitUsage;
  }
  std::vector<hc::hal::FitSuggestion> suggestions;
  if (!report->fits) suggestions = hc::hal::suggestFits(cmd->config);
  const std::string out = cmd->json ? hc::busload::reportJson(*report, suggestions).dump(2) + "\n"
                                    : hc::busload::reportText(*report, suggestions);
  std::fputs(out.c_str(), stdout);
  return report->fits ? hc::app::kExitOk : hc::app::kExitFailure;
}

}  // namespace

int main(int argc, char** argv) { return hc::app::runMain(kProgram, argc, argv, run); }
