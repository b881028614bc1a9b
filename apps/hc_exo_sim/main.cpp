// hc-exo-sim: simulated CiA 402 drives of the exoskeleton on a SocketCAN interface
// (see cli.cpp for the command line). main() is hc::app::runMain, the only place
// that catches.

#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/app/args.hpp"
#include "hc/app/main.hpp"
#include "hc/hal/socketcan.hpp"
#include "sim.hpp"

namespace {

constexpr const char* kProgram = "hc-exo-sim";

int run(const std::vector<std::string>& args) {
  auto opts = hc::exosim::parseCommandLine(args);
  if (!opts) return hc::app::usageFailure(kProgram, opts.error().message);
  if (opts->help) {
    std::fputs(hc::exosim::usageText().c_str(), stdout);
    return hc::app::kExitOk;
  }
  // check the drives' configuration before touching the interface
  if (auto cfg = hc::exosim::driveConfigs(*opts); !cfg) {
    std::fprintf(stderr, "%s: %s\n", kProgram, cfg.error().message.c_str());
    return hc::app::kExitUsage;
  }
  hc::hal::SocketCanConfig sc;
  sc.interface = opts->iface;
  auto transport = hc::hal::SocketCanTransport::open(sc);
  if (!transport) {
    return hc::app::errorExit(kProgram, transport.error().message, hc::app::kExitFailure);
  }
  const std::atomic<bool>& stop = hc::app::stopOnSignals();
  auto report = hc::exosim::run(*opts, **transport, stop);
  if (!report) return hc::app::errorExit(kProgram, report.error().message, hc::app::kExitFailure);
  const std::string out =
      opts->json ? hc::exosim::reportJson(*report) : hc::exosim::reportText(*report);
  std::fputs(out.c_str(), stdout);
  return hc::app::kExitOk;
}

}  // namespace

int main(int argc, char** argv) { return hc::app::runMain(kProgram, argc, argv, run); }
