#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/rt/event_ring.hpp"

namespace hc {
namespace {

TEST(EventRing, DrainsInOrderAndCountsDrops) {
  auto ring = std::make_unique<EventRing>();
  for (std::size_t i = 0; i < kEventRingSize + 10; ++i) {
    const bool pushed = ring->push(static_cast<std::int64_t>(i), EventCode::kCycleOverrun, 0,
                                   static_cast<std::int64_t>(i));
    EXPECT_EQ(pushed, i < kEventRingSize);
  }
  EXPECT_EQ(ring->dropped(), 10u);
  std::vector<std::int64_t> seen;
  const std::size_t n = ring->drain([&](const Event& e) { seen.push_back(e.value); });
  EXPECT_EQ(n, kEventRingSize);
  ASSERT_EQ(seen.size(), kEventRingSize);
  for (std::size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], static_cast<std::int64_t>(i));
}

TEST(EventRing, DescribeNamesTheEvent) {
  const std::string s = describe(Event{1'500'000'000, EventCode::kPhaseOverrun, 2, 1234});
  EXPECT_EQ(s, "t=1.500000 s phase_overrun source=2 value=1234");
  for (int c = 0; c <= static_cast<int>(EventCode::kPointDisplaced); ++c) {
    EXPECT_STRNE(eventCodeName(static_cast<EventCode>(c)), "unknown_event");
  }
}

TEST(FaultLatch, BitCounterAndFirstOccurrence) {
  FaultLatch f;
  EXPECT_TRUE(f.raise(3, 100));
  EXPECT_FALSE(f.raise(3, 200));  // already latched: count goes up, first time stays
  EXPECT_TRUE(f.isSet(3));
  EXPECT_EQ(f.count(3), 2u);
  EXPECT_EQ(f.firstNs(3), 100);
  f.clear(3);
  EXPECT_FALSE(f.any());
  EXPECT_TRUE(f.raise(3, 300));
  EXPECT_EQ(f.firstNs(3), 300);
  EXPECT_EQ(f.count(3), 3u);
}

TEST(EventRing, ConcurrentDrainLosesNothingButCountedDrops) {
  auto ring = std::make_unique<EventRing>();
  constexpr int kEvents = 200'000;
  std::atomic<bool> done{false};
  std::uint64_t received = 0;
  bool ordered = true;
  std::thread logger([&] {
    std::int64_t last = -1;
    auto sink = [&](const Event& e) {
      if (e.value <= last) ordered = false;
      last = e.value;
      ++received;
    };
    while (!done.load(std::memory_order_acquire)) {
      if (ring->drain(sink) == 0) std::this_thread::yield();
    }
    ring->drain(sink);
  });
  std::uint64_t pushed = 0;
  for (int i = 0; i < kEvents; ++i) pushed += ring->push(i, EventCode::kCycleOverrun, 0, i) ? 1 : 0;
  done.store(true, std::memory_order_release);
  logger.join();
  EXPECT_TRUE(ordered);
  EXPECT_EQ(received, pushed);
  EXPECT_EQ(pushed + ring->dropped(), static_cast<std::uint64_t>(kEvents));
}

TEST(EventRing, PushAndPopDoNotAllocate) {
  auto ring = std::make_unique<EventRing>();
  FaultLatch latch;
  test::AllocGuard guard;
  for (int i = 0; i < 5000; ++i) {
    (void)ring->push(i, EventCode::kMissedCycles, 1, i);
    latch.raise(static_cast<std::size_t>(i % 70), i);
    Event e;
    (void)ring->pop(e);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

}  // namespace
}  // namespace hc
