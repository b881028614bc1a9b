#pragma once
/// EventLogger: the non-RT side of an EventRing. A thread of its own drains the
/// ring every poll period and hands each event to a sink (by default one line per
/// event on a FILE*), and reports events the ring had to drop as one
/// kEventsDropped event. Setup / non-RT only: it allocates, locks and does I/O.
///
/// Create it from a non-RT thread: the logger's thread inherits the creating
/// thread's scheduling policy and affinity.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"

namespace hc {

class EventLogger {
 public:
  using Sink = std::function<void(const Event&)>;

  /// Starts the thread. poll_period_ns in 100 µs .. 10 s. The ring must outlive the logger.
  static Expected<std::unique_ptr<EventLogger>> start(EventRing& ring, Sink sink,
                                                      std::int64_t poll_period_ns = 10'000'000);

  /// A sink writing "<prefix>describe(event)\n" to f and flushing.
  static Sink fileSink(std::FILE* f, std::string prefix = "event: ");

  /// Stops the thread after a last drain, so nothing queued is lost.
  ~EventLogger();
  void stop();

  /// Events handed to the sink so far (the drop reports included).
  std::uint64_t delivered() const noexcept { return delivered_.load(std::memory_order_relaxed); }

  EventLogger(const EventLogger&) = delete;
  EventLogger& operator=(const EventLogger&) = delete;

 private:
  EventLogger(EventRing& ring, Sink sink, std::int64_t poll_period_ns);
  void loop();
  std::size_t drainOnce();

  EventRing& ring_;
  Sink sink_;
  std::int64_t poll_period_ns_;
  std::uint64_t dropped_reported_ = 0;
  std::atomic<std::uint64_t> delivered_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace hc
