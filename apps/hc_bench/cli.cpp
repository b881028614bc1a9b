#include "cli.hpp"

#include "hc/app/args.hpp"

namespace hc::bench {

namespace {

Expected<JitterOptions> parseJitter(const std::vector<std::string>& args, bool& help) {
  JitterOptions o;
  app::ArgReader in(args);
  while (!in.done()) {
    const app::Arg a = in.next();
    if (!a.isOption()) return fail(app::usageError("unexpected argument '" + a.text + "'"));

    const auto integer = [&](std::int64_t lo, std::int64_t hi) -> Expected<std::int64_t> {
      auto text = in.value(a);
      if (!text) return fail(text.error());
      return app::parseInteger(a.name, *text, lo, hi);
    };
    const auto text = [&]() { return in.value(a); };

    if (a.name == "--help" || a.name == "-h") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      help = true;
    } else if (a.name == "--period-us") {
      auto v = integer(kMinPeriodUs, kMaxPeriodUs);
      if (!v) return fail(v.error());
      o.period_us = *v;
    } else if (a.name == "--duration-s") {
      auto v = integer(1, kMaxDurationS);
      if (!v) return fail(v.error());
      o.duration_s = *v;
    } else if (a.name == "--prio") {
      auto v = integer(0, kMaxPrio);
      if (!v) return fail(v.error());
      o.prio = static_cast<int>(*v);
    } else if (a.name == "--cpu") {
      auto v = integer(0, kMaxCpu);
      if (!v) return fail(v.error());
      o.cpu = static_cast<int>(*v);
    } else if (a.name == "--load-us") {
      auto v = integer(0, kMaxLoadUs);
      if (!v) return fail(v.error());
      o.load_us = *v;
    } else if (a.name == "--json") {
      auto v = text();
      if (!v) return fail(v.error());
      o.json_path = *v;
    } else if (a.name == "--plot") {
      auto v = text();
      if (!v) return fail(v.error());
      o.plot_path = *v;
    } else if (a.name == "--vs-cyclictest") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      o.vs_cyclictest = true;
    } else if (a.name == "--policy") {
      auto v = text();
      if (!v) return fail(v.error());
      auto c = app::parseChoice(a.name, *v, {"enforce", "best-effort"});
      if (!c) return fail(c.error());
      o.policy = *c == "enforce" ? RtPolicy::kEnforce : RtPolicy::kBestEffort;
    } else {
      return fail(app::usageError("unknown option " + a.name));
    }
  }
  if (!help && o.releases() == 0) {
    return fail(app::usageError("option --duration-s: " + std::to_string(o.duration_s) +
                                " s is shorter than one period (--period-us " +
                                std::to_string(o.period_us) + ")"));
  }
  return o;
}

}  // namespace

Expected<Command> parseCommandLine(const std::vector<std::string>& args) {
  Command cmd;
  if (args.empty()) return fail(app::usageError("no command given"));
  const std::string& first = args.front();
  if (first == "--help" || first == "-h" || first == "help") {
    cmd.kind = CommandKind::kUsage;
    return cmd;
  }
  if (first != "jitter") {
    if (first.starts_with("-")) return fail(app::usageError("unknown option " + first));
    return fail(app::usageError("unknown command '" + first + "'"));
  }
  bool help = false;
  auto o = parseJitter(std::vector<std::string>(args.begin() + 1, args.end()), help);
  if (!o) return fail(o.error().withContext("jitter"));
  cmd.kind = help ? CommandKind::kJitterUsage : CommandKind::kJitter;
  cmd.jitter = std::move(*o);
  return cmd;
}

std::string usageText() {
  return "usage: hc-bench COMMAND [OPTIONS]\n"
         "\n"
         "Timing benchmarks of the haptic_coupling runtime.\n"
         "\n"
         "commands:\n"
         "  jitter    wake-up latency and compute time of hc::PeriodicExecutor,\n"
         "            optionally side by side with cyclictest\n"
         "  doctor    is this host ready for the real-time loop? (PREEMPT_RT, CPUs,\n"
         "            limits, CAN interface: OK / WARN / FAIL, each with its fix)\n"
         "\n"
         "'hc-bench jitter --help' and 'hc-bench doctor --help' list their options.\n";
}

std::string jitterUsageText() {
  return "usage: hc-bench jitter [OPTIONS]\n"
         "\n"
         "Runs hc::PeriodicExecutor on CLOCK_MONOTONIC with an empty cycle (or a\n"
         "busy-wait) and reports its wake-up latency and compute time percentiles,\n"
         "overruns and missed cycles. With --vs-cyclictest, cyclictest runs right\n"
         "after it with the same period, priority, CPU and duration.\n"
         "\n"
         "options:\n"
         "  --period-us N          cycle period [us], 10 .. 10000000 (default 1000)\n"
         "  --duration-s N         run length [s], 1 .. 86400 (default 10)\n"
         "  --prio N               SCHED_FIFO priority 1 .. 99; 0 = none (default 0)\n"
         "  --cpu N                pin the loop (and cyclictest) to CPU N\n"
         "  --load-us N            busy-wait N us in every cycle (default 0)\n"
         "  --policy P             real-time set-up: best-effort (default) applies what\n"
         "                         it can and says what not; enforce fails instead\n"
         "  --vs-cyclictest        also run cyclictest (rt-tests) and compare\n"
         "  --json FILE            write the figures as JSON\n"
         "  --plot FILE.png        plot the latency histogram(s) with gnuplot\n"
         "  -h, --help             this text\n"
         "\n"
         "Timing is reported, never judged by the exit code: 0 = the run worked,\n"
         "1 = it failed (a tool missing or failing, a file not written), 2 = bad\n"
         "command line.\n";
}

}  // namespace hc::bench
