#pragma once
/// `hc-bench jitter`: hc::PeriodicExecutor on the real clock with an empty cycle
/// (or a busy-wait of --load-us), its wake-up latency and compute time, and
/// optionally cyclictest run right after it with the same period, priority, CPU
/// and duration, side by side. The report (a table, a verdict, JSON) is built by
/// pure functions from a JitterResult so that it can be tested without a run.
/// Setup only: nothing here is RT code except the cycle callable in runJitter().

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "cyclictest.hpp"
#include "hc/rt/executor.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/rt_setup.hpp"

namespace hc::bench {

/// Goal: our p50 and p99 at most this many times cyclictest's.
inline constexpr double kGoalRatio = 1.2;

struct JitterOptions {
  std::int64_t period_us = 1000;
  std::int64_t duration_s = 10;
  int prio = 0;              ///< SCHED_FIFO priority; 0: none
  std::optional<int> cpu;    ///< pin to this CPU
  std::int64_t load_us = 0;  ///< busy-wait per cycle
  std::string json_path;     ///< empty: no JSON
  std::string plot_path;     ///< empty: no PNG
  bool vs_cyclictest = false;
  RtPolicy policy = RtPolicy::kBestEffort;

  /// Releases due in the run: duration / period.
  std::uint64_t releases() const noexcept {
    return static_cast<std::uint64_t>(duration_s * 1'000'000 / period_us);
  }
};

/// Percentiles of our histogram [µs].
struct OurFigures {
  double p50 = 0, p90 = 0, p99 = 0, p999 = 0, p9999 = 0, max = 0;
};
OurFigures ourFigures(const LatencyHistogram& h);

/// Percentiles of cyclictest's histogram [whole µs, flagged when beyond its limit].
struct CtFigures {
  CtValue p50, p90, p99, p999, p9999, max;
};
CtFigures ctFigures(const CyclictestHistogram& h);

/// ours / cyclictest at cyclictest's resolution: cyclictest truncates every
/// sample to whole µs, so ours is truncated the same way and both are compared
/// at the centres of their 1 µs buckets ((floor(ours) + 0.5) / (ct + 0.5)).
/// Without this a 1 µs-class p50 would look up to 1.5x worse than it is.
double latencyRatio(double ours_us, std::int64_t ct_us) noexcept;

struct Comparison {
  double p50 = 0, p99 = 0, max = 0;  ///< latencyRatio of each
  bool conclusive = true;            ///< false: cyclictest's p50 or p99 is beyond its histogram
  bool within_goal = false;          ///< p50 and p99 <= kGoalRatio (when conclusive)
};
Comparison compare(const OurFigures& ours, const CtFigures& ct);

/// Everything a report is built from.
struct JitterResult {
  JitterOptions options;
  RtReport rt;
  bool memory_lock_skipped = false;  ///< sanitizer build: mlockall not attempted
  bool hypervisor = false;           ///< the CPU flags say we run in a VM
  std::unique_ptr<ExecutorStats> stats;
  std::optional<CyclictestRun> cyclictest;
};

/// The human summary: setup verdict, table, compute time, counts, verdict, notes.
std::string jitterSummary(const JitterResult& r);

/// The one-line verdict.
std::string jitterVerdict(const JitterResult& r);

/// The --json document.
nlohmann::json jitterJson(const JitterResult& r);

/// The gnuplot title line(s).
std::string plotTitle(const JitterResult& r);

/// Runs the benchmark, printing to stdout as it goes, and writes --json/--plot.
/// Errors: kInvalidArgument (a bad configuration, e.g. a CPU that does not
/// exist), others when the run or a tool fails.
Expected<void> runJitter(const JitterOptions& options);

}  // namespace hc::bench
