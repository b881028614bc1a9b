#include <gtest/gtest.h>

#include <cstdint>
#include <thread>

#include "alloc_guard.hpp"
#include "hc/rt/spsc_ring.hpp"

namespace hc {
namespace {

TEST(SpscRing, FifoFullAndEmpty) {
  SpscRing<int, 4> r;
  int out = -1;
  EXPECT_FALSE(r.tryPop(out));
  EXPECT_EQ(out, -1);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(r.tryPush(i));
  EXPECT_FALSE(r.tryPush(99));  // all 4 slots usable, the 5th refused
  EXPECT_EQ(r.sizeApprox(), 4u);
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(r.tryPop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(r.tryPop(out));
}

TEST(SpscRing, WrapsAroundManyTimes) {
  SpscRing<std::uint64_t, 8> r;
  std::uint64_t next_out = 0;
  std::uint64_t next_in = 0;
  for (int round = 0; round < 10000; ++round) {
    const int n = round % 9;  // 0..8 pushes, some refused
    for (int i = 0; i < n; ++i) {
      if (r.tryPush(next_in)) ++next_in;
    }
    std::uint64_t v = 0;
    for (int i = 0; i < (round % 5); ++i) {
      if (!r.tryPop(v)) break;
      ASSERT_EQ(v, next_out);
      ++next_out;
    }
  }
  EXPECT_GT(next_in, 10000u);
}

TEST(SpscRing, IndicesLiveOnSeparateCacheLines) {
  // The producer's and the consumer's hot state must not share a line.
  struct Probe : SpscRing<int, 16> {};
  EXPECT_GE(sizeof(Probe), 3 * kCacheLine);
  EXPECT_EQ(alignof(Probe), kCacheLine);
}

TEST(SpscRing, ConcurrentProducerConsumerKeepOrderAndLoseNothing) {
  constexpr std::uint64_t kItems = 1'000'000;
  SpscRing<std::uint64_t, 64> r;
  std::uint64_t received = 0;
  bool in_order = true;
  std::thread consumer([&] {
    std::uint64_t expect = 0;
    while (expect < kItems) {
      std::uint64_t v = 0;
      if (r.tryPop(v)) {
        if (v != expect) in_order = false;
        ++expect;
        ++received;
      } else {
        std::this_thread::yield();
      }
    }
  });
  for (std::uint64_t i = 0; i < kItems;) {
    if (r.tryPush(i)) {
      ++i;
    } else {
      std::this_thread::yield();
    }
  }
  consumer.join();
  EXPECT_TRUE(in_order);
  EXPECT_EQ(received, kItems);
}

TEST(SpscRing, NoAllocationOverManyCycles) {
  struct Sample {
    double q[7];
    std::int64_t t;
  };
  static SpscRing<Sample, 128> r;
  Sample s{};
  for (int i = 0; i < 100; ++i) (void)r.tryPush(s);  // warm-up
  test::AllocGuard guard;
  for (int cycle = 0; cycle < 5000; ++cycle) {
    s.t = cycle;
    (void)r.tryPush(s);
    Sample out{};
    (void)r.tryPop(out);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

}  // namespace
}  // namespace hc
