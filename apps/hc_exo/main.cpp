// hc-exo: the commissioning tool (see cli.cpp for the command line). main() is
// hc::app::runMain, the only place that catches.

#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "exo.hpp"
#include "hc/app/args.hpp"
#include "hc/app/main.hpp"
#include "hc/hal/socketcan.hpp"

namespace {

constexpr const char* kProgram = "hc-exo";

int run(const std::vector<std::string>& args) {
  auto opts = hc::exo::parseCommandLine(args);
  if (!opts) return hc::app::usageFailure(kProgram, opts.error().message);
  if (opts->help) {
    std::fputs(hc::exo::usageText().c_str(), stdout);
    return hc::app::kExitOk;
  }
  // before any frame is sent: Ctrl-C / SIGTERM end the run with the drives disabled
  const std::atomic<bool>& stop = hc::app::stopOnSignals();

  if (opts->command == hc::exo::Command::kScan) {
    hc::hal::SocketCanConfig sc;
    sc.interface = opts->iface;
    sc.rcvbuf_bytes = 1 << 20;  // a stall of the process must not drop frames
    auto transport = hc::hal::SocketCanTransport::open(sc);
    if (!transport) {
      return hc::app::errorExit(kProgram, transport.error().message, hc::app::kExitFailure);
    }
    auto report = hc::exo::scan(*opts, **transport);
    if (!report) return hc::app::errorExit(kProgram, report.error().message, hc::app::kExitFailure);
    const std::string out =
        opts->json ? hc::exo::reportJson(*report) : hc::exo::reportText(*report);
    std::fputs(out.c_str(), stdout);
    return hc::exo::exitCode(*report);
  }
  // run: the device (--device, or the bus options) opened, booted and driven by the
  // coupling loop (exo.hpp)
  const hc::exo::RunReport report = hc::exo::runCommand(*opts, stop);
  const std::string out = opts->json ? hc::exo::reportJson(report) : hc::exo::reportText(report);
  std::fputs(out.c_str(), stdout);
  if (hc::exo::exitCode(report) != 0) {
    std::fprintf(stderr, "%s: %s: %s\n", kProgram, hc::exo::runEndName(report.ended),
                 report.message.c_str());
  }
  return hc::exo::exitCode(report);
}

}  // namespace

int main(int argc, char** argv) { return hc::app::runMain(kProgram, argc, argv, run); }
