#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>

#include "alloc_guard.hpp"
#include "hc/rt/triple_buffer.hpp"

namespace hc {
namespace {

struct Pose {
  std::uint64_t seq = 0;
  double x = 0, y = 0, z = 0;  // all derived from seq: a torn read shows
};

Pose makePose(std::uint64_t s) {
  const auto d = static_cast<double>(s);
  return {s, d, 2.0 * d, -d};
}
bool consistent(const Pose& p) {
  const auto d = static_cast<double>(p.seq);
  return p.x == d && p.y == 2.0 * d && p.z == -d;
}

TEST(TripleBuffer, ReaderSeesTheLatestPublishedValue) {
  TripleBuffer<int> tb(-1);
  EXPECT_FALSE(tb.update());
  EXPECT_EQ(tb.read(), -1);
  tb.write(1);
  tb.write(2);
  tb.write(3);  // the reader skips 1 and 2
  EXPECT_TRUE(tb.update());
  EXPECT_EQ(tb.read(), 3);
  EXPECT_FALSE(tb.update());  // nothing new: keeps 3
  EXPECT_EQ(tb.read(), 3);
  tb.writeSlot() = 4;  // not published yet
  EXPECT_FALSE(tb.update());
  tb.publish();
  int out = 0;
  EXPECT_TRUE(tb.readLatest(out));
  EXPECT_EQ(out, 4);
}

TEST(TripleBuffer, ConcurrentReadsAreNeverTornAndNeverGoBack) {
  TripleBuffer<Pose> tb;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> reads{0};
  bool ok = true;
  std::thread reader([&] {
    std::uint64_t last = 0;
    while (!done.load(std::memory_order_acquire)) {
      if (tb.update()) {
        const Pose& p = tb.read();
        if (!consistent(p) || p.seq < last) ok = false;
        last = p.seq;
        reads.fetch_add(1, std::memory_order_relaxed);
      }
    }
  });
  // write at least 500k values, and on until the reader has taken 1000 of them
  // (on one CPU the writer could otherwise finish before the reader runs)
  std::uint64_t s = 1;
  for (; s <= 500'000 || reads.load(std::memory_order_relaxed) < 1000; ++s) {
    tb.write(makePose(s));
    if (s % 1024 == 0) std::this_thread::yield();
  }
  done.store(true, std::memory_order_release);
  reader.join();
  EXPECT_TRUE(ok);
  EXPECT_GE(reads.load(), 1000u);
  tb.update();
  EXPECT_EQ(tb.read().seq, s - 1);  // the last value is never lost
}

TEST(TripleBuffer, NoAllocationOverManyCycles) {
  TripleBuffer<Pose> tb;
  tb.write(makePose(0));
  test::AllocGuard guard;
  Pose out;
  for (std::uint64_t s = 1; s <= 5000; ++s) {
    tb.write(makePose(s));
    (void)tb.readLatest(out);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(out.seq, 5000u);
}

}  // namespace
}  // namespace hc
