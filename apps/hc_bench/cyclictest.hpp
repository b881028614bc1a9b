#pragma once
/// cyclictest (from rt-tests) as the reference for hc-bench: building its
/// command line, running it, and parsing the histogram file it writes with
/// `-h LIMIT --histfile=FILE`. Setup only.
///
/// The histogram file holds one line per 1 µs bucket, "NNNNNN CCCCCC" (the
/// latency in µs, then one count per thread), and comment lines starting with
/// '#', among them "# Total:", "# Min Latencies:", "# Avg Latencies:",
/// "# Max Latencies:" (one value per thread) and "# Histogram Overflows:"
/// (samples at or above LIMIT, per thread). cyclictest truncates every sample to
/// whole µs: bucket i holds the latencies in [i, i + 1) µs.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/app/file.hpp"
#include "hc/rt/expected.hpp"

namespace hc::bench {

/// What cyclictest's histogram file says (threads summed).
struct CyclictestHistogram {
  std::vector<std::uint64_t> counts;        ///< counts[i]: samples in [i, i + 1) µs
  std::uint64_t overflows = 0;              ///< samples >= limitUs() ("# Histogram Overflows")
  std::optional<std::uint64_t> total_line;  ///< "# Total:" as printed (in-range samples)
  std::optional<std::int64_t> min_us;       ///< "# Min Latencies" (smallest over threads)
  std::optional<std::int64_t> avg_us;       ///< "# Avg Latencies" (first thread)
  std::optional<std::int64_t> max_us;       ///< "# Max Latencies" (largest over threads)

  /// The histogram's limit: the first latency that counts as an overflow [µs].
  std::int64_t limitUs() const noexcept { return static_cast<std::int64_t>(counts.size()); }
  std::uint64_t inRange() const noexcept;
  std::uint64_t samples() const noexcept { return inRange() + overflows; }
};

/// Parses the text of a histogram file. Pure; fails on a malformed line (with
/// its number) or when the text holds no histogram at all.
Expected<CyclictestHistogram> parseCyclictestHistogram(std::string_view text);

/// A percentile read from a cyclictest histogram, in whole µs.
struct CtValue {
  std::int64_t us = 0;
  bool in_overflow = false;  ///< beyond the histogram: `us` is its limit, a lower bound
};

/// The q-quantile (q in [0, 1)) as the smallest bucket holding at least
/// ceil(q * samples) samples, the same rank rule as hc::LatencyHistogram. If it
/// falls among the overflows: the limit, flagged. 0 when empty.
CtValue cyclictestPercentile(const CyclictestHistogram& h, double q);

/// The maximum: "# Max Latencies" when present, else the highest non-empty
/// bucket (or the limit, flagged, when there were overflows).
CtValue cyclictestMax(const CyclictestHistogram& h);

struct CyclictestParams {
  std::int64_t period_us = 1000;
  std::int64_t duration_s = 10;
  int prio = 0;            ///< 0: no -p (cyclictest then runs SCHED_OTHER)
  std::optional<int> cpu;  ///< -a CPU
  std::int64_t hist_limit_us = 10'000;
};

/// The histogram limit hc-bench uses for a period: 2 periods, within 10 ms .. 100 ms.
std::int64_t cyclictestHistLimitUs(std::int64_t period_us) noexcept;

/// "cyclictest -q -m -t1 -i PERIOD -D DURATION [-p PRIO] [-a CPU] -h LIMIT
/// --histfile=FILE". Pure.
std::vector<std::string> cyclictestArgv(const CyclictestParams& p, const std::string& histfile);

struct CyclictestRun {
  std::vector<std::string> argv;
  CyclictestHistogram hist;
  std::string log;               ///< its stdout and stderr
  bool dma_latency_set = false;  ///< it held /dev/cpu_dma_latency at 0 (no deep C-states)
};

/// Runs cyclictest with its files in `tmp` and parses its histogram. Fails
/// (kUnavailable) when cyclictest is not installed, or when it fails, with its output.
Expected<CyclictestRun> runCyclictest(const CyclictestParams& p, const app::TempDir& tmp);

}  // namespace hc::bench
