#include "hc/rt/event_logger.hpp"

#include <chrono>
#include <string>
#include <utility>

#include "hc/rt/clock.hpp"

namespace hc {

Expected<std::unique_ptr<EventLogger>> EventLogger::start(EventRing& ring, Sink sink,
                                                          std::int64_t poll_period_ns) {
  if (!sink) return fail(StatusCode::kInvalidArgument, "event logger: no sink given");
  if (poll_period_ns < 100 * kNsPerUs || poll_period_ns > 10 * kNsPerS) {
    return fail(StatusCode::kInvalidArgument,
                "event logger: poll_period_ns = " + std::to_string(poll_period_ns) +
                    " is outside 100 µs .. 10 s");
  }
  std::unique_ptr<EventLogger> logger(new EventLogger(ring, std::move(sink), poll_period_ns));
  logger->thread_ = std::thread([p = logger.get()] { p->loop(); });
  return logger;
}

EventLogger::Sink EventLogger::fileSink(std::FILE* f, std::string prefix) {
  return [f, prefix = std::move(prefix)](const Event& e) {
    std::fprintf(f, "%s%s\n", prefix.c_str(), describe(e).c_str());
    std::fflush(f);
  };
}

EventLogger::EventLogger(EventRing& ring, Sink sink, std::int64_t poll_period_ns)
    : ring_(ring), sink_(std::move(sink)), poll_period_ns_(poll_period_ns) {}

EventLogger::~EventLogger() { stop(); }

void EventLogger::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::size_t EventLogger::drainOnce() {
  const std::size_t n = ring_.drain([this](const Event& e) { sink_(e); });
  delivered_.fetch_add(n, std::memory_order_relaxed);
  const std::uint64_t dropped = ring_.dropped();
  if (dropped != dropped_reported_) {
    sink_(Event{monotonicNs(), EventCode::kEventsDropped, 0,
                static_cast<std::int64_t>(dropped - dropped_reported_)});
    dropped_reported_ = dropped;
    delivered_.fetch_add(1, std::memory_order_relaxed);
  }
  return n;
}

void EventLogger::loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    lock.unlock();
    drainOnce();
    lock.lock();
    wake_.wait_for(lock, std::chrono::nanoseconds(poll_period_ns_), [this] { return stopping_; });
  }
  lock.unlock();
  // what arrived since the last poll (one drain takes at most a ring's worth)
  for (int i = 0; i < 64; ++i) {
    if (drainOnce() == 0) break;
  }
}

}  // namespace hc
