#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/rt/executor.hpp"

namespace hc {
namespace {

// A clock the test drives: sleeping jumps to the release time plus a wake-up
// latency; the cycle "computes" by advancing the time.
struct FakeTime {
  std::int64_t now = 1'000'000'000;
  std::int64_t wake_latency = 0;
};
struct FakeClock {
  FakeTime* t;
  std::int64_t now() const noexcept { return t->now; }
  void sleepUntil(std::int64_t at) const noexcept {
    if (t->now < at) t->now = at;
    t->now += t->wake_latency;
  }
};

constexpr std::int64_t kP = 1'000'000;  // 1 ms

TEST(PeriodicExecutor, RejectsAbsurdPeriods) {
  auto a = PeriodicExecutor<>::create({.period_ns = 0});
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("period_ns = 0"), std::string::npos);
  EXPECT_FALSE(PeriodicExecutor<>::create({.period_ns = 20 * kNsPerS}));
}

TEST(PeriodicExecutor, ReleasesOnAnAbsoluteGridWithoutDrift) {
  FakeTime t;
  t.wake_latency = 37'000;  // late wake-ups and compute must not shift the grid
  auto ex =
      PeriodicExecutor<FakeClock>::create({.period_ns = kP, .max_cycles = 1000}, FakeClock{&t});
  ASSERT_TRUE(ex);
  const std::int64_t start = t.now;
  std::vector<std::int64_t> releases;
  releases.reserve(1000);
  ex->run([&](const CycleInfo& c) noexcept {
    releases.push_back(c.release_ns);
    t.now += 200'000;  // 0.2 ms of work
  });
  ASSERT_EQ(releases.size(), 1000u);
  for (std::size_t k = 0; k < releases.size(); ++k) {
    ASSERT_EQ(releases[k], start + static_cast<std::int64_t>(k + 1) * kP) << k;
  }
  const ExecutorStats& s = ex->stats();
  EXPECT_EQ(s.cycles, 1000u);
  EXPECT_EQ(s.overruns, 0u);
  EXPECT_EQ(s.wake_latency.percentileNs(0.5), 37'000);
  EXPECT_EQ(s.compute.maxNs(), 200'000);
}

TEST(PeriodicExecutor, OverrunSkipsMissedReleasesAndKeepsThePhase) {
  FakeTime t;
  EventRing events;
  auto ex = PeriodicExecutor<FakeClock>::create({.period_ns = kP, .max_cycles = 5}, FakeClock{&t});
  ASSERT_TRUE(ex);
  ex->setEventRing(&events);
  const std::int64_t start = t.now;
  std::vector<CycleInfo> seen;
  seen.reserve(8);
  ex->run([&](const CycleInfo& c) noexcept {
    seen.push_back(c);
    if (c.index == 1) t.now += 3 * kP + 500'000;  // ends 3.5 periods after its release
  });
  ASSERT_EQ(seen.size(), 5u);
  EXPECT_EQ(seen[1].release_ns, start + 2 * kP);
  // releases at +3, +4, +5 ms passed during cycle 1: skipped; next on the grid at +6 ms
  EXPECT_EQ(seen[2].release_ns, start + 6 * kP);
  EXPECT_EQ(seen[2].missed_so_far, 3u);
  EXPECT_EQ(seen[3].release_ns, start + 7 * kP);
  EXPECT_EQ(ex->stats().overruns, 1u);
  EXPECT_EQ(ex->stats().missed_cycles, 3u);
  Event e;
  ASSERT_TRUE(events.pop(e));
  EXPECT_EQ(e.code, EventCode::kMissedCycles);
  EXPECT_EQ(e.value, 3);
}

TEST(PeriodicExecutor, OverrunEndingExactlyOnTheNextReleaseIsNotAnOverrun) {
  FakeTime t;
  auto ex = PeriodicExecutor<FakeClock>::create({.period_ns = kP, .max_cycles = 3}, FakeClock{&t});
  ASSERT_TRUE(ex);
  ex->run([&](const CycleInfo&) noexcept { t.now += kP; });  // ends exactly at the next release
  EXPECT_EQ(ex->stats().overruns, 0u);
  EXPECT_EQ(ex->stats().missed_cycles, 0u);
}

TEST(PeriodicExecutor, RephasePolicyStartsANewGridAfterTheOverrun) {
  FakeTime t;
  auto ex = PeriodicExecutor<FakeClock>::create(
      {.period_ns = kP, .max_cycles = 3, .overrun_policy = OverrunPolicy::kRephase}, FakeClock{&t});
  ASSERT_TRUE(ex);
  std::vector<std::int64_t> releases;
  releases.reserve(4);
  std::int64_t end_of_long_cycle = 0;
  ex->run([&](const CycleInfo& c) noexcept {
    releases.push_back(c.release_ns);
    if (c.index == 0) {
      t.now += 2 * kP + 300'000;
      end_of_long_cycle = t.now;
    }
  });
  ASSERT_EQ(releases.size(), 3u);
  EXPECT_EQ(releases[1], end_of_long_cycle + kP);
  EXPECT_EQ(releases[2], end_of_long_cycle + 2 * kP);
  EXPECT_EQ(ex->stats().missed_cycles, 2u);
}

TEST(PeriodicExecutor, StopsOnRequestOrOnKStop) {
  FakeTime t;
  auto ex = PeriodicExecutor<FakeClock>::create({.period_ns = kP}, FakeClock{&t});
  ASSERT_TRUE(ex);
  int n = 0;
  ex->run([&](const CycleInfo& c) noexcept {
    return c.index == 9 ? CycleAction::kStop : (++n, CycleAction::kContinue);
  });
  EXPECT_EQ(ex->stats().cycles, 10u);
  EXPECT_EQ(n, 9);
  ex->run([&](const CycleInfo& c) noexcept {
    if (c.index == 14) ex->requestStop();
  });
  EXPECT_EQ(ex->stats().cycles, 15u);
  // a request made before run() starts is not lost: run() returns without a cycle
  ex->requestStop();
  ex->run([](const CycleInfo&) noexcept {});
  EXPECT_EQ(ex->stats().cycles, 15u);
  // and it is used up: the next run runs
  ex->run([&](const CycleInfo& c) noexcept {
    return c.index == 16 ? CycleAction::kStop : CycleAction::kContinue;
  });
  EXPECT_EQ(ex->stats().cycles, 17u);
}

TEST(PeriodicExecutor, RealClockRunsTheRequestedCycles) {
  auto ex = PeriodicExecutor<>::create({.period_ns = 200'000, .max_cycles = 200});
  ASSERT_TRUE(ex);
  std::int64_t last_release = 0;
  std::uint64_t missed_before_last = 0;
  bool increasing = true;
  ex->run([&](const CycleInfo& c) noexcept {
    if (c.release_ns <= last_release) increasing = false;
    last_release = c.release_ns;
    missed_before_last = c.missed_so_far;
  });
  const ExecutorStats& s = ex->stats();
  EXPECT_EQ(s.cycles, 200u);
  EXPECT_TRUE(increasing);
  EXPECT_GE(s.wake_latency.minNs(), 0);  // clock_nanosleep never returns early
  // every release up to the last one run is accounted for: run, or skipped and counted
  EXPECT_EQ((last_release - s.first_release_ns) / 200'000 + 1,
            static_cast<std::int64_t>(s.cycles + missed_before_last));
  EXPECT_GE(s.missed_cycles, missed_before_last);
}

TEST(PeriodicExecutor, CycleLoopDoesNotAllocate) {
  auto ex = PeriodicExecutor<>::create({.period_ns = 100'000, .max_cycles = 100});
  ASSERT_TRUE(ex);
  volatile double sink = 0;
  auto cycle = [&](const CycleInfo& c) noexcept { sink = sink + static_cast<double>(c.index); };
  ex->run(cycle);  // warm-up
  auto ex2 = PeriodicExecutor<>::create({.period_ns = 100'000, .max_cycles = 1000});
  ASSERT_TRUE(ex2);
  test::AllocGuard guard;
  ex2->run(cycle);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(ex2->stats().cycles, 1000u);
}

}  // namespace
}  // namespace hc
