// hc-scenario: runs the paper's scenarios on the controller (see cli.hpp). main()
// is hc::app::runMain, the only place that catches.
#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/app/args.hpp"
#include "hc/app/main.hpp"

namespace {

constexpr const char* kProgram = "hc-scenario";

int run(const std::vector<std::string>& args) {
  auto cmd = hc::scenario::parseCommandLine(args);
  if (!cmd) {
    if (args.empty()) std::fputs(hc::scenario::usageText().c_str(), stderr);
    return hc::app::usageFailure(kProgram, cmd.error().message);
  }
  return hc::scenario::run(*cmd);
}

}  // namespace

int main(int argc, char** argv) { return hc::app::runMain(kProgram, argc, argv, run); }
