// hc-couple: the haptic coupling loop on a simulated exoskeleton (couple.hpp).
// The only place in the program that catches exceptions.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "couple.hpp"
#include "hc/app/args.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop.store(true); }  // async-signal-safe: a lock-free store
}  // namespace

int main(int argc, char** argv) {
  try {
    bool help = false;
    auto o = hc::couple::parseCommandLine(std::vector<std::string>(argv + 1, argv + argc), &help);
    if (!o) {
      std::fprintf(stderr, "hc-couple: %s\nTry 'hc-couple --help'.\n", o.error().message.c_str());
      return hc::app::kExitUsage;
    }
    if (help) {
      std::fputs(hc::couple::usageText().c_str(), stdout);
      return hc::app::kExitOk;
    }
    struct sigaction sa {};
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, nullptr);
    ::sigaction(SIGTERM, &sa, nullptr);
    o->stop = &g_stop;
    auto r = hc::couple::runCouple(*o);
    if (!r) {
      std::fprintf(stderr, "hc-couple: %s\n", r.error().message.c_str());
      return hc::app::kExitFailure;
    }
    std::fputs(hc::couple::report(*o, *r).c_str(), stdout);
    return hc::couple::goalMet(*r) ? hc::app::kExitOk : hc::app::kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hc-couple: internal error: %s\n", e.what());
    return hc::app::kExitFailure;
  }
}
