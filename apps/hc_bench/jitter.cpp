#include "jitter.hpp"

#include <cmath>
#include <cstdio>

#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "hc/app/text.hpp"
#include "hc/rt/clock.hpp"
#include "plot.hpp"

namespace hc::bench {

namespace {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
// mlockall would try to lock the sanitizer's terabytes of shadow memory.
constexpr bool kSanitizerBuild = true;
#else
constexpr bool kSanitizerBuild = false;
#endif

using app::strPrintf;

// Division, not * 1e-3: the result is the double nearest to the decimal value, so
// that JSON shows 57.599 rather than 57.599000000000004.
double us(std::int64_t ns) { return static_cast<double>(ns) / 1000.0; }
double us(double ns) { return std::round(ns) / 1000.0; }
double rounded3(double x) { return std::round(x * 1000.0) / 1000.0; }

std::string ctText(const CtValue& v) { return (v.in_overflow ? ">=" : "") + std::to_string(v.us); }

const char* policyName(RtPolicy p) { return p == RtPolicy::kEnforce ? "enforce" : "best-effort"; }

bool detectHypervisor() {
  if (auto cpuinfo = app::readFile("/proc/cpuinfo")) {
    if (cpuinfo->find(" hypervisor") != std::string::npos) return true;
  }
  if (auto type = app::readFile("/sys/hypervisor/type")) return !type->empty();
  return false;
}

// The cyclictest command line for messages and JSON: the temporary histogram
// file is named by its role, not its path.
std::string ctCommand(const CyclictestRun& run) {
  std::vector<std::string> argv = run.argv;
  for (std::string& a : argv) {
    if (a.starts_with("--histfile=")) a = "--histfile=TMPFILE";
  }
  return app::commandLine(argv);
}

// What the RT set-up amounts to, in one line.
std::string setupLine(const JitterResult& r) {
  std::vector<std::string> missing;
  for (const RtItem& it : r.rt.items) {
    if (!it.applied) missing.push_back(it.name);
  }
  std::string s;
  if (missing.empty() && r.options.prio > 0 && !r.memory_lock_skipped) {
    s = "  =>  real-time set-up complete: SCHED_FIFO " + std::to_string(r.options.prio) +
        ", memory locked" +
        (r.options.cpu ? ", pinned to CPU " + std::to_string(*r.options.cpu) : "");
  } else {
    s = "  =>  NOT a full real-time set-up:";
    if (r.options.prio == 0)
      s += " no SCHED_FIFO requested (--prio 0: SCHED_OTHER, 50 us timer slack);";
    if (r.memory_lock_skipped) s += " memory not locked (sanitizer build);";
    if (!missing.empty()) {
      s += " not applied:";
      for (std::size_t i = 0; i < missing.size(); ++i) s += (i ? ", " : " ") + missing[i];
      s += ";";
    }
    s += " the figures are not those of an RT set-up";
  }
  s += r.rt.preempt_rt ? " (PREEMPT_RT kernel)\n" : " (kernel not PREEMPT_RT)\n";
  return s;
}

}  // namespace

OurFigures ourFigures(const LatencyHistogram& h) {
  return {us(h.percentileNs(0.50)),  us(h.percentileNs(0.90)),   us(h.percentileNs(0.99)),
          us(h.percentileNs(0.999)), us(h.percentileNs(0.9999)), us(h.maxNs())};
}

CtFigures ctFigures(const CyclictestHistogram& h) {
  return {cyclictestPercentile(h, 0.50),   cyclictestPercentile(h, 0.90),
          cyclictestPercentile(h, 0.99),   cyclictestPercentile(h, 0.999),
          cyclictestPercentile(h, 0.9999), cyclictestMax(h)};
}

double latencyRatio(double ours_us, std::int64_t ct_us) noexcept {
  const double ours_bucket = std::floor(ours_us < 0.0 ? 0.0 : ours_us) + 0.5;
  const double ct_bucket = static_cast<double>(ct_us < 0 ? 0 : ct_us) + 0.5;
  return ours_bucket / ct_bucket;
}

Comparison compare(const OurFigures& ours, const CtFigures& ct) {
  Comparison c;
  c.p50 = latencyRatio(ours.p50, ct.p50.us);
  c.p99 = latencyRatio(ours.p99, ct.p99.us);
  c.max = latencyRatio(ours.max, ct.max.us);
  c.conclusive = !ct.p50.in_overflow && !ct.p99.in_overflow;
  c.within_goal = c.conclusive && c.p50 <= kGoalRatio && c.p99 <= kGoalRatio;
  return c;
}

std::string jitterVerdict(const JitterResult& r) {
  if (!r.cyclictest) {
    return strPrintf(
        "verdict: no reference run; add --vs-cyclictest to compare with cyclictest (goal: p50 and "
        "p99 within %.1fx of it)",
        kGoalRatio);
  }
  const OurFigures ours = ourFigures(r.stats->wake_latency);
  const CtFigures ct = ctFigures(r.cyclictest->hist);
  const Comparison c = compare(ours, ct);
  if (!c.conclusive) {
    return strPrintf(
        "verdict: inconclusive: cyclictest's %s lies beyond its histogram (%lld us); ours p50 %.1f "
        "us, p99 %.1f us",
        ct.p50.in_overflow ? "p50" : "p99", static_cast<long long>(r.cyclictest->hist.limitUs()),
        ours.p50, ours.p99);
  }
  if (c.within_goal) {
    return strPrintf(
        "verdict: GOAL MET: p50 and p99 within %.1fx of cyclictest (p50 %.2fx, p99 %.2fx; max "
        "%.2fx)",
        kGoalRatio, c.p50, c.p99, c.max);
  }
  std::string worse;
  if (c.p50 > kGoalRatio) worse += strPrintf("p50 %.2fx", c.p50);
  if (c.p99 > kGoalRatio) worse += strPrintf("%sp99 %.2fx", worse.empty() ? "" : ", ", c.p99);
  return strPrintf(
      "verdict: GOAL NOT MET: %s of cyclictest's (goal <= %.1fx; p50 %.2fx, p99 %.2fx, max %.2fx)",
      worse.c_str(), kGoalRatio, c.p50, c.p99, c.max);
}

std::string jitterSummary(const JitterResult& r) {
  const ExecutorStats& s = *r.stats;
  const OurFigures ours = ourFigures(s.wake_latency);
  std::string out;
  out += strPrintf("\n%-24s %10s", "wake-up latency [us]", "ours");
  out += r.cyclictest ? strPrintf("  %10s  %15s\n", "cyclictest", "ours/cyclictest") : "\n";
  struct Row {
    const char* name;
    double ours;
    const CtValue* ct;
    bool ratio;
  };
  const CtFigures ct = r.cyclictest ? ctFigures(r.cyclictest->hist) : CtFigures{};
  const Row rows[] = {
      {"p50", ours.p50, &ct.p50, true},         {"p90", ours.p90, &ct.p90, false},
      {"p99", ours.p99, &ct.p99, true},         {"p99.9", ours.p999, &ct.p999, false},
      {"p99.99", ours.p9999, &ct.p9999, false}, {"max", ours.max, &ct.max, true}};
  bool any_overflow = false;
  for (const Row& row : rows) {
    out += strPrintf("  %-22s %10.1f", row.name, row.ours);
    if (r.cyclictest) {
      out += strPrintf("  %10s", ctText(*row.ct).c_str());
      any_overflow = any_overflow || row.ct->in_overflow;
      if (row.ratio) out += strPrintf("  %15.2f", latencyRatio(row.ours, row.ct->us));
    }
    out += "\n";
  }
  out += strPrintf("  %-22s %10llu", "samples",
                   static_cast<unsigned long long>(s.wake_latency.count()));
  if (r.cyclictest) {
    out += strPrintf("  %10llu", static_cast<unsigned long long>(r.cyclictest->hist.samples()));
  }
  out += "\n";
  out += strPrintf("compute time [us]: p50 %.2f, p99 %.2f, max %.2f (--load-us %lld)\n",
                   us(s.compute.percentileNs(0.50)), us(s.compute.percentileNs(0.99)),
                   us(s.compute.maxNs()), static_cast<long long>(r.options.load_us));
  out += strPrintf("cycles %llu, overruns %llu, missed cycles %llu (%llu releases due)\n",
                   static_cast<unsigned long long>(s.cycles),
                   static_cast<unsigned long long>(s.overruns),
                   static_cast<unsigned long long>(s.missed_cycles),
                   static_cast<unsigned long long>(r.options.releases()));
  out += "\n" + jitterVerdict(r) + "\n";
  if (r.cyclictest) {
    out +=
        "note: ratios compare both at cyclictest's 1 us resolution (it truncates samples to "
        "whole us)\n";
    if (any_overflow) {
      out += strPrintf("note: '>=' marks a cyclictest percentile beyond its histogram (%lld us)\n",
                       static_cast<long long>(r.cyclictest->hist.limitUs()));
    }
    if (r.cyclictest->dma_latency_set && !holdsCpuDmaLatency()) {
      out +=
          "note: cyclictest held /dev/cpu_dma_latency at 0 (no deep C-states) during its run; "
          "ours could not (see the set-up report)\n";
    }
  }
  if (!r.rt.preempt_rt || r.hypervisor) {
    out += std::string("note: ") + (r.rt.preempt_rt ? "" : "not a PREEMPT_RT kernel") +
           (!r.rt.preempt_rt && r.hypervisor ? ", and " : "") +
           (r.hypervisor ? "running in a VM" : "") +
           ": absolute worst cases mean little here; only the ratio ours/cyclictest within one "
           "run counts\n";
  }
  return out;
}

nlohmann::json jitterJson(const JitterResult& r) {
  using nlohmann::json;
  const ExecutorStats& s = *r.stats;
  const OurFigures ours = ourFigures(s.wake_latency);
  json j;
  j["ours"] = {
      {"p50_us", ours.p50},
      {"p90_us", ours.p90},
      {"p99_us", ours.p99},
      {"p999_us", ours.p999},
      {"p9999_us", ours.p9999},
      {"max_us", ours.max},
      {"min_us", us(s.wake_latency.minNs())},
      {"mean_us", us(s.wake_latency.meanNs())},
      {"overruns", s.overruns},
      {"missed_cycles", s.missed_cycles},
      {"cycles", s.cycles},
      {"releases_due", r.options.releases()},
      {"compute",
       {{"p50_us", us(s.compute.percentileNs(0.50))},
        {"p90_us", us(s.compute.percentileNs(0.90))},
        {"p99_us", us(s.compute.percentileNs(0.99))},
        {"max_us", us(s.compute.maxNs())},
        {"mean_us", us(s.compute.meanNs())}}},
  };
  if (r.cyclictest) {
    const CyclictestHistogram& h = r.cyclictest->hist;
    const CtFigures ct = ctFigures(h);
    const Comparison c = compare(ours, ct);
    const auto opt = [](const std::optional<std::int64_t>& v) { return v ? json(*v) : json(); };
    j["cyclictest"] = {
        {"p50_us", ct.p50.us},
        {"p90_us", ct.p90.us},
        {"p99_us", ct.p99.us},
        {"p999_us", ct.p999.us},
        {"p9999_us", ct.p9999.us},
        {"max_us", ct.max.us},
        {"min_us", opt(h.min_us)},
        {"avg_us", opt(h.avg_us)},
        {"samples", h.samples()},
        {"overflows", h.overflows},
        {"hist_limit_us", h.limitUs()},
        {"beyond_hist_limit",
         {{"p50", ct.p50.in_overflow},
          {"p90", ct.p90.in_overflow},
          {"p99", ct.p99.in_overflow},
          {"p999", ct.p999.in_overflow},
          {"p9999", ct.p9999.in_overflow},
          {"max", ct.max.in_overflow}}},
        {"resolution_us", 1},
        {"dma_latency_set", r.cyclictest->dma_latency_set},
        {"command", ctCommand(*r.cyclictest)},
    };
    j["ratio"] = {{"p50", rounded3(c.p50)}, {"p99", rounded3(c.p99)}, {"max", rounded3(c.max)}};
    j["ratio_basis"] =
        "ours/cyclictest with ours truncated to whole us like cyclictest's samples, compared at "
        "the centres of the 1 us buckets";
    j["verdict"] = {{"goal_ratio", kGoalRatio},
                    {"conclusive", c.conclusive},
                    {"within_goal", c.within_goal},
                    {"text", jitterVerdict(r)}};
  }
  const JitterOptions& o = r.options;
  j["config"] = {{"period_us", o.period_us},
                 {"duration_s", o.duration_s},
                 {"prio", o.prio},
                 {"cpu", o.cpu ? json(*o.cpu) : json()},
                 {"load_us", o.load_us},
                 {"policy", policyName(o.policy)},
                 {"vs_cyclictest", o.vs_cyclictest}};
  json rt = json::parse(r.rt.toJson(), nullptr, /*allow_exceptions=*/false);
  j["rt_setup"] = rt.is_discarded() ? json(r.rt.toJson()) : rt;
  j["rt_setup"]["memory_lock_skipped_sanitizer"] = r.memory_lock_skipped;
  j["system"] = {{"hypervisor", r.hypervisor}};
  return j;
}

std::string plotTitle(const JitterResult& r) {
  const OurFigures ours = ourFigures(r.stats->wake_latency);
  std::string t = strPrintf(
      "hc-bench jitter: period %lld us, %lld s, prio %d%s%s - wake-up latency\n"
      "ours (hc::PeriodicExecutor): p50 %.1f / p99 %.1f / max %.1f us",
      static_cast<long long>(r.options.period_us), static_cast<long long>(r.options.duration_s),
      r.options.prio, r.options.cpu ? (", cpu " + std::to_string(*r.options.cpu)).c_str() : "",
      r.options.load_us > 0 ? (", load " + std::to_string(r.options.load_us) + " us").c_str() : "",
      ours.p50, ours.p99, ours.max);
  if (r.cyclictest) {
    const CtFigures ct = ctFigures(r.cyclictest->hist);
    t += strPrintf("; cyclictest: p50 %s / p99 %s / max %s us", ctText(ct.p50).c_str(),
                   ctText(ct.p99).c_str(), ctText(ct.max).c_str());
  }
  return t;
}

Expected<void> runJitter(const JitterOptions& o) {
  // Fail now rather than after the run: tools and output files.
  if (o.vs_cyclictest && !app::findExecutable("cyclictest")) {
    return fail(StatusCode::kUnavailable,
                "--vs-cyclictest: cyclictest is not installed (not found in PATH): install "
                "rt-tests, e.g. 'apt-get install rt-tests'");
  }
  if (!o.plot_path.empty() && !app::findExecutable("gnuplot")) {
    return fail(StatusCode::kUnavailable,
                "--plot: gnuplot is not installed (not found in PATH): install it, e.g. "
                "'apt-get install gnuplot-nox'");
  }
  for (const std::string* path : {&o.json_path, &o.plot_path}) {
    if (path->empty()) continue;
    if (auto w = app::checkWritable(*path); !w) {
      return fail(w.error().withContext(path == &o.json_path ? "--json" : "--plot"));
    }
  }

  JitterResult r;
  r.options = o;
  r.hypervisor = detectHypervisor();
  std::printf(
      "hc-bench jitter: period %lld us, %lld s (%llu releases), prio %d, cpu %s, load %lld "
      "us, policy %s\n\n",
      static_cast<long long>(o.period_us), static_cast<long long>(o.duration_s),
      static_cast<unsigned long long>(o.releases()), o.prio,
      o.cpu ? std::to_string(*o.cpu).c_str() : "any", static_cast<long long>(o.load_us),
      policyName(o.policy));

  RtConfig rc;
  rc.policy = o.policy;
  rc.sched_priority = o.prio;
  if (o.cpu) rc.cpus = {*o.cpu};
  rc.lock_memory = !kSanitizerBuild;
  rc.hold_cpu_dma_latency = true;  // as cyclictest does: both runs under the same conditions
  r.memory_lock_skipped = kSanitizerBuild;
  auto rep = configureRealtime(rc);
  if (!rep) return fail(rep.error());
  r.rt = std::move(*rep);
  std::printf("real-time set-up (hc::configureRealtime, policy %s):\n%s", policyName(o.policy),
              r.rt.summary().c_str());
  if (r.memory_lock_skipped) std::printf("  --  mlockall: skipped (sanitizer build)\n");
  std::printf("%s", setupLine(r).c_str());
  if (o.load_us >= o.period_us) {
    std::printf("note: --load-us %lld >= --period-us %lld: every cycle overruns\n",
                static_cast<long long>(o.load_us), static_cast<long long>(o.period_us));
  }

  const std::uint64_t releases = o.releases();
  auto exec =
      PeriodicExecutor<>::create({.period_ns = o.period_us * kNsPerUs, .max_cycles = releases});
  if (!exec) return fail(exec.error());
  std::printf("\nrunning hc::PeriodicExecutor for %lld s ...\n",
              static_cast<long long>(o.duration_s));
  std::fflush(stdout);
  const std::int64_t load_ns = o.load_us * kNsPerUs;
  exec->run([load_ns, releases](const CycleInfo& info) noexcept {
    if (load_ns > 0) {
      const std::int64_t until = monotonicNs() + load_ns;
      while (monotonicNs() < until) {
      }
    }
    // stop once the release of the run's last period has been served (or skipped)
    return info.index + info.missed_so_far + 1 >= releases ? CycleAction::kStop
                                                           : CycleAction::kContinue;
  });
  r.stats = std::make_unique<ExecutorStats>(exec->stats());

  if (o.vs_cyclictest) {
    auto tmp = app::TempDir::create("hc-bench-");
    if (!tmp) return fail(tmp.error());
    CyclictestParams p;
    p.period_us = o.period_us;
    p.duration_s = o.duration_s;
    p.prio = o.prio;
    p.cpu = o.cpu;
    p.hist_limit_us = cyclictestHistLimitUs(o.period_us);
    std::printf("running cyclictest for %lld s: %s\n", static_cast<long long>(o.duration_s),
                app::commandLine(cyclictestArgv(p, "TMPFILE")).c_str());
    std::fflush(stdout);
    auto ct = runCyclictest(p, *tmp);
    if (!ct) {
      std::printf("%s", jitterSummary(r).c_str());
      return fail(ct.error());
    }
    r.cyclictest = std::move(*ct);
  }

  std::printf("%s", jitterSummary(r).c_str());

  if (!o.json_path.empty()) {
    const std::string text =
        jitterJson(r).dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
    if (auto w = app::writeFile(o.json_path, text); !w) return fail(w.error());
    std::printf("wrote %s\n", o.json_path.c_str());
  }
  if (!o.plot_path.empty()) {
    PlotSpec spec;
    spec.output_path = o.plot_path;
    spec.title = plotTitle(r);
    spec.series.push_back({"ours: hc::PeriodicExecutor (" +
                               std::to_string(r.stats->wake_latency.count()) + " cycles)",
                           plotBins(r.stats->wake_latency)});
    if (r.cyclictest) {
      const CyclictestHistogram& h = r.cyclictest->hist;
      std::string title = "cyclictest (" + std::to_string(h.samples()) + " samples";
      if (h.overflows > 0) {
        title += ", " + std::to_string(h.overflows) + " beyond " + std::to_string(h.limitUs()) +
                 " us not shown";
      }
      spec.series.push_back({title + ")", plotBins(h)});
    }
    if (auto p = renderPlot(spec); !p) return fail(p.error());
    std::printf("wrote %s\n", o.plot_path.c_str());
  }
  return {};
}

}  // namespace hc::bench
