#pragma once
/// Monotonic time in nanoseconds and absolute sleeps. RT-safe (vDSO clock reads,
/// clock_nanosleep with TIMER_ABSTIME).
///
/// A "clock" in this library is any type with `std::int64_t now() noexcept` and
/// `void sleepUntil(std::int64_t t_ns) noexcept`; MonotonicClock is the real one,
/// tests supply fake ones to drive the executor and the monitor deterministically.

#include <cerrno>
#include <cstdint>
#include <ctime>

namespace hc {

inline constexpr std::int64_t kNsPerUs = 1'000;
inline constexpr std::int64_t kNsPerMs = 1'000'000;
inline constexpr std::int64_t kNsPerS = 1'000'000'000;

/// CLOCK_MONOTONIC now, in ns. RT-safe.
inline std::int64_t monotonicNs() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

inline timespec toTimespec(std::int64_t t_ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(t_ns % kNsPerS);
  return ts;
}

/// Sleeps until CLOCK_MONOTONIC reaches t_ns (absolute: no drift); resumes after
/// signals. Returns at once if t_ns is in the past. RT-safe.
inline void sleepUntilNs(std::int64_t t_ns) noexcept {
  const timespec ts = toTimespec(t_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

/// The real clock. RT-safe.
struct MonotonicClock {
  std::int64_t now() const noexcept { return monotonicNs(); }
  void sleepUntil(std::int64_t t_ns) const noexcept { sleepUntilNs(t_ns); }
};

}  // namespace hc
