#include "hc/rt/event_logger.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace hc {
namespace {

struct Collected {
  std::mutex m;
  std::vector<Event> events;
  EventLogger::Sink sink() {
    return [this](const Event& e) {
      std::lock_guard<std::mutex> lock(m);
      events.push_back(e);
    };
  }
};

TEST(EventLogger, DeliversEverythingQueuedAndReportsDrops) {
  auto ring = std::make_unique<EventRing>();
  Collected got;
  {
    auto logger = EventLogger::start(*ring, got.sink(), 1'000'000);
    ASSERT_TRUE(logger) << logger.error().message;
    // overfill the ring before the logger's first poll can empty it
    std::uint64_t pushed = 0;
    for (int i = 0; i < 3 * static_cast<int>(kEventRingSize); ++i) {
      pushed += ring->push(i, EventCode::kCycleOverrun, 0, i) ? 1 : 0;
    }
    (void)pushed;
  }  // destructor: stop after a last drain
  std::uint64_t normal = 0, dropped_reported = 0;
  for (const Event& e : got.events) {
    if (e.code == EventCode::kEventsDropped) {
      dropped_reported += static_cast<std::uint64_t>(e.value);
    } else {
      ++normal;
    }
  }
  EXPECT_EQ(normal + dropped_reported, 3 * kEventRingSize);
  EXPECT_EQ(dropped_reported, ring->dropped());
}

TEST(EventLogger, FileSinkWritesOneLinePerEvent) {
  auto ring = std::make_unique<EventRing>();
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    auto logger = EventLogger::start(*ring, EventLogger::fileSink(f, "hc: "), 200'000);
    ASSERT_TRUE(logger);
    (void)ring->push(2'000'000'000, EventCode::kSafeStateRequested, 1, 0);
    (void)ring->push(2'001'000'000, EventCode::kPhaseOverrun, 3, 250'000);
    (*logger)->stop();
    EXPECT_EQ((*logger)->delivered(), 2u);
  }
  std::rewind(f);
  char buf[256];
  std::string text;
  while (std::fgets(buf, sizeof buf, f)) text += buf;
  std::fclose(f);
  EXPECT_EQ(text,
            "hc: t=2.000000 s safe_state_requested source=1 value=0\n"
            "hc: t=2.001000 s phase_overrun source=3 value=250000\n");
}

TEST(EventLogger, RejectsBadArguments) {
  auto ring = std::make_unique<EventRing>();
  EXPECT_FALSE(EventLogger::start(*ring, nullptr));
  auto bad = EventLogger::start(
      *ring, [](const Event&) {}, 10);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("poll_period_ns = 10"), std::string::npos);
}

}  // namespace
}  // namespace hc
