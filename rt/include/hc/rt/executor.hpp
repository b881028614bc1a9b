#pragma once
/// PeriodicExecutor: runs a `noexcept` cycle callable on absolute release times
/// (release_k = release_0 + k·period, clock_nanosleep TIMER_ABSTIME: no drift),
/// measures per cycle the wake-up latency (wake − release) and the compute time
/// (end − wake) into histograms, and handles overruns by a stated policy.
/// create() is setup only; run() is the RT loop (no allocation, no locks).
///
/// Overrun: a cycle whose end lies after the next release. The releases that
/// passed meanwhile are *missed*: they are not run late in a burst, they are
/// skipped and counted (`missed_cycles`), and the loop goes on with
///  - kSkipMissed (default): the next release still on the original grid
///    (release_0 + k·period), so the phase to other periodic parts (SYNC on the
///    bus, a sensor) is kept;
///  - kRephase: a new grid starting one period after the overrunning cycle ended.

#include <atomic>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <utility>

#include "hc/rt/clock.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/histogram.hpp"

namespace hc {

enum class OverrunPolicy : std::uint8_t { kSkipMissed, kRephase };

struct ExecutorConfig {
  std::int64_t period_ns = 1'000'000;  ///< cycle period [ns], 10 µs .. 10 s
  std::uint64_t max_cycles = 0;        ///< stop after this many cycles (0 = until stopped)
  OverrunPolicy overrun_policy = OverrunPolicy::kSkipMissed;
};

/// What the cycle callable is told about its cycle.
struct CycleInfo {
  std::uint64_t index = 0;           ///< cycles run before this one
  std::int64_t release_ns = 0;       ///< the absolute time this cycle was due
  std::int64_t wake_ns = 0;          ///< when the thread actually woke
  std::int64_t wake_latency_ns = 0;  ///< wake_ns − release_ns (>= 0 on a real clock)
  std::uint64_t missed_so_far = 0;   ///< releases skipped because of overruns so far
};

/// Returned by the cycle callable (a callable returning void means kContinue).
enum class CycleAction : std::uint8_t { kContinue, kStop };

/// Timing record of a run. Large (two histograms): lives on the heap, allocated at setup.
struct ExecutorStats {
  LatencyHistogram wake_latency;    ///< wake − release, ns
  LatencyHistogram compute;         ///< end − wake, ns
  std::uint64_t cycles = 0;         ///< cycles run
  std::uint64_t overruns = 0;       ///< cycles that ended after the next release
  std::uint64_t missed_cycles = 0;  ///< releases skipped (not run) because of overruns
  std::int64_t first_release_ns = 0;
  std::int64_t last_end_ns = 0;

  void reset() noexcept {
    wake_latency.reset();
    compute.reset();
    cycles = overruns = missed_cycles = 0;
    first_release_ns = last_end_ns = 0;
  }
};

template <class Clock = MonotonicClock>
class PeriodicExecutor {
 public:
  /// Validates the configuration and allocates the statistics. Setup only.
  static Expected<PeriodicExecutor> create(const ExecutorConfig& config, Clock clock = Clock{}) {
    if (config.period_ns < 10 * kNsPerUs || config.period_ns > 10 * kNsPerS) {
      return fail(StatusCode::kInvalidArgument,
                  "executor period_ns = " + std::to_string(config.period_ns) +
                      " is outside 10 µs .. 10 s (10000 .. 10000000000 ns)");
    }
    return PeriodicExecutor(config, std::move(clock));
  }

  PeriodicExecutor(PeriodicExecutor&& other) noexcept
      : config_(other.config_),
        clock_(std::move(other.clock_)),
        stats_(std::move(other.stats_)),
        events_(other.events_),
        stop_(other.stop_.load()) {}
  PeriodicExecutor& operator=(PeriodicExecutor&&) = delete;
  PeriodicExecutor(const PeriodicExecutor&) = delete;
  PeriodicExecutor& operator=(const PeriodicExecutor&) = delete;

  /// Overrun events (kMissedCycles, value = releases skipped) go here if set. Setup only.
  void setEventRing(EventRing* events) noexcept { events_ = events; }

  /// Asks run() to return after the current cycle (or at once, if it has not started
  /// yet); the request is used up when run() returns. Any thread, or the cycle. RT-safe.
  void requestStop() noexcept { stop_.store(true, std::memory_order_relaxed); }

  /// Runs cycle(const CycleInfo&) every period until it returns kStop, max_cycles
  /// are done, or requestStop() is called. The first release is one period after
  /// the call. Statistics accumulate across runs (stats().reset() to forget). RT-safe.
  template <class F>
  void run(F&& cycle) noexcept {
    using R = std::invoke_result_t<F&, const CycleInfo&>;
    static_assert(std::is_nothrow_invocable_v<F&, const CycleInfo&>,
                  "the cycle callable must be noexcept");
    static_assert(std::is_void_v<R> || std::is_same_v<R, CycleAction>,
                  "the cycle callable returns void or hc::CycleAction");

    const std::int64_t period = config_.period_ns;
    ExecutorStats& s = *stats_;
    std::int64_t release = clock_.now() + period;
    if (s.cycles == 0) s.first_release_ns = release;
    std::uint64_t run_cycles = 0;

    while (!stop_.load(std::memory_order_relaxed) &&
           (config_.max_cycles == 0 || run_cycles < config_.max_cycles)) {
      clock_.sleepUntil(release);
      const std::int64_t wake = clock_.now();
      const CycleInfo info{s.cycles, release, wake, wake - release, s.missed_cycles};

      CycleAction action = CycleAction::kContinue;
      if constexpr (std::is_void_v<R>) {
        cycle(info);
      } else {
        action = cycle(info);
      }

      const std::int64_t end = clock_.now();
      s.wake_latency.record(wake - release);
      s.compute.record(end - wake);
      ++s.cycles;
      ++run_cycles;
      s.last_end_ns = end;

      std::int64_t next = release + period;
      if (end > next) {
        // releases in (release, end) are skipped: m = ceil((end - release) / period) - 1
        const std::int64_t m = (end - release + period - 1) / period - 1;
        ++s.overruns;
        s.missed_cycles += static_cast<std::uint64_t>(m);
        if (events_ != nullptr) events_->push(end, EventCode::kMissedCycles, 0, m);
        next = config_.overrun_policy == OverrunPolicy::kSkipMissed ? release + (m + 1) * period
                                                                    : end + period;
      }
      release = next;
      if (action == CycleAction::kStop) break;
    }
    stop_.store(false, std::memory_order_relaxed);  // a stop request is used up by one run
  }

  const ExecutorStats& stats() const noexcept { return *stats_; }
  ExecutorStats& stats() noexcept { return *stats_; }
  const ExecutorConfig& config() const noexcept { return config_; }
  Clock& clock() noexcept { return clock_; }

 private:
  PeriodicExecutor(const ExecutorConfig& config, Clock clock)
      : config_(config), clock_(std::move(clock)), stats_(std::make_unique<ExecutorStats>()) {}

  ExecutorConfig config_;
  Clock clock_;
  std::unique_ptr<ExecutorStats> stats_;
  EventRing* events_ = nullptr;
  std::atomic<bool> stop_{false};
};

}  // namespace hc
