#pragma once
/// Events and faults raised in the cycle, handed to a non-RT thread that logs
/// them. push() is RT-safe (wait-free, no allocation; a full ring counts the
/// event as dropped and says so); drain()/describe() are for the non-RT side.
///
/// Also FaultLatch: the "bit + counter + first occurrence" record every Data
/// keeps for its faults. RT-safe.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

#include "hc/rt/capacities.hpp"
#include "hc/rt/spsc_ring.hpp"

namespace hc {

/// What happened. Modules add codes here as they land (values are stable).
enum class EventCode : std::uint16_t {
  kNone = 0,
  kCycleOverrun = 1,         ///< cycle took longer than its budget; value = cycle time ns
  kPhaseOverrun = 2,         ///< a phase exceeded its budget; source = phase, value = ns
  kHardLimitExceeded = 3,    ///< cycle time beyond the hard limit; value = ns
  kConsecutiveOverruns = 4,  ///< N overruns in a row; value = N
  kSafeStateRequested = 5,   ///< the monitor asks the application for its safe state
  kMissedCycles = 6,         ///< the executor skipped releases; value = how many
  kPhaseNotClosed = 7,       ///< a phase was begun but not ended before the cycle closed
  kEventsDropped = 8,     ///< (logger) the ring was full; value = events lost since the last report
  kInfeasibleTarget = 9,  ///< (control) a target cannot be reached; source = point, value = reason
  kTargetFeasibleAgain = 10,  ///< (control) that target is within reach again; source = point
  kHalSafeState = 11,  ///< (hal) the driver entered its safe state; source = drive, value = reason
  kHalEmergency = 12,  ///< (hal) an EMCY arrived; source = drive, value = error code
  kHalHeartbeatLost = 13,  ///< (hal) a drive fell silent; source = drive, value = ns silent
  kHalBusOff = 14,         ///< (hal) our controller went bus-off
  kLoopSafeState = 15,     ///< (coupling) the loop's safe state; source = cause, value = detail
  /// (control) a point is held off its (reachable) target by another point's pull;
  /// source = point, value = the pulling point's index (-1: not a control point)
  kPointDisplaced = 16,
};

/// Stable lowercase name, e.g. "cycle_overrun". RT-safe.
const char* eventCodeName(EventCode code) noexcept;

/// One event: when, what, which part (phase index, drive index, ...), and a value.
struct Event {
  std::int64_t t_ns = 0;  ///< monotonic time of the event
  EventCode code = EventCode::kNone;
  std::uint16_t source = 0;  ///< index of the phase, drive, control point, ... or 0
  std::int64_t value = 0;    ///< code-specific figure (ns, a count, an error code)
};

/// "t=12.345678 s cycle_overrun source=0 value=1234567" style line. Setup only.
std::string describe(const Event& e);

class EventRing {
 public:
  /// Producer (RT thread): false if the ring was full; the drop is counted.
  bool push(const Event& e) noexcept {
    if (ring_.tryPush(e)) return true;
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  bool push(std::int64_t t_ns, EventCode code, std::uint16_t source, std::int64_t value) noexcept {
    return push(Event{t_ns, code, source, value});
  }

  /// Consumer (one non-RT thread): pops one event.
  bool pop(Event& out) noexcept { return ring_.tryPop(out); }

  /// Consumer: calls sink(const Event&) for everything queued now; returns how many.
  /// Bounded by the capacity, so it also suits a slow thread that must not starve.
  template <class Sink>
  std::size_t drain(Sink&& sink) {
    std::size_t n = 0;
    Event e;
    while (n < kEventRingSize && ring_.tryPop(e)) {
      sink(e);
      ++n;
    }
    return n;
  }

  /// Events lost because the consumer was too slow.
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

 private:
  SpscRing<Event, kEventRingSize> ring_;
  std::atomic<std::uint64_t> dropped_{0};
};

/// Latched faults: for each of up to 64 fault bits, whether it is set, how often
/// it was raised, and when it first was. Clearing is explicit. RT-safe.
class FaultLatch {
 public:
  static constexpr std::size_t kBits = 64;

  /// Raises fault `bit` at time t_ns; returns true if it was not latched before.
  bool raise(std::size_t bit, std::int64_t t_ns) noexcept {
    if (bit >= kBits) bit = kBits - 1;  // the last bit doubles as "unknown fault"
    ++count_[bit];
    const std::uint64_t mask = 1ULL << bit;
    if ((bits_ & mask) != 0) return false;
    bits_ |= mask;
    first_ns_[bit] = t_ns;
    return true;
  }
  bool isSet(std::size_t bit) const noexcept { return bit < kBits && ((bits_ >> bit) & 1U) != 0; }
  bool any() const noexcept { return bits_ != 0; }
  std::uint64_t bits() const noexcept { return bits_; }
  /// Times raised since construction (not reset by clear()).
  std::uint64_t count(std::size_t bit) const noexcept { return bit < kBits ? count_[bit] : 0; }
  /// Time of the first raise since the last clear; 0 if not set.
  std::int64_t firstNs(std::size_t bit) const noexcept { return isSet(bit) ? first_ns_[bit] : 0; }
  void clear(std::size_t bit) noexcept {
    if (bit < kBits) bits_ &= ~(1ULL << bit);
  }
  void clearAll() noexcept { bits_ = 0; }

 private:
  std::uint64_t bits_ = 0;
  std::array<std::uint64_t, kBits> count_{};
  std::array<std::int64_t, kBits> first_ns_{};
};

}  // namespace hc
