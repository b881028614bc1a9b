#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/rt/histogram.hpp"

namespace hc {
namespace {

using H = LatencyHistogram;

TEST(LatencyHistogram, EveryValueFallsInsideItsBucket) {
  std::mt19937_64 rng(42);
  for (int i = 0; i < 200000; ++i) {
    // log-uniform over 1 ns .. 8 s
    const double e = std::uniform_real_distribution<double>(0.0, 33.0)(rng);
    const auto v = static_cast<std::uint64_t>(std::exp2(e));
    const std::size_t b = H::bucketIndex(v);
    ASSERT_LT(b, H::kBuckets);
    ASSERT_LE(H::bucketLowerNs(b), v) << v;
    if (b < H::kTrackedBuckets) {
      ASSERT_LT(v, H::bucketUpperNs(b)) << v;
    } else {
      ASSERT_GE(v, H::kMaxTrackedNs);
    }
  }
}

TEST(LatencyHistogram, BucketsTileTheLineWithoutGaps) {
  for (std::size_t i = 0; i + 1 < H::kTrackedBuckets; ++i) {
    ASSERT_EQ(H::bucketUpperNs(i), H::bucketLowerNs(i + 1)) << i;
    ASSERT_EQ(H::bucketIndex(H::bucketLowerNs(i)), i);
    ASSERT_EQ(H::bucketIndex(H::bucketUpperNs(i) - 1), i);
  }
}

TEST(LatencyHistogram, ResolutionAboutOneMicrosecondBelowOneMillisecond) {
  for (std::uint64_t v = 0; v < 1'000'000; v += 997) {
    const std::size_t b = H::bucketIndex(v);
    EXPECT_LE(H::bucketUpperNs(b) - H::bucketLowerNs(b), 1024u) << v;
  }
  // and relative resolution 1/512 up to seconds
  for (std::uint64_t v = 1024; v < H::kMaxTrackedNs; v = v * 3 / 2) {
    const std::size_t b = H::bucketIndex(v);
    const double width = static_cast<double>(H::bucketUpperNs(b) - H::bucketLowerNs(b));
    EXPECT_LE(width / static_cast<double>(v), 1.0 / 512 + 1e-12) << v;
  }
}

TEST(LatencyHistogram, PercentilesMatchSortedSamplesWithinABucket) {
  for (unsigned seed : {1u, 2u, 3u}) {
    std::mt19937_64 rng(seed);
    std::lognormal_distribution<double> dist(std::log(20'000.0), 1.0);  // ~20 µs median
    std::vector<std::int64_t> xs;
    H h;
    for (int i = 0; i < 50000; ++i) {
      const auto v = static_cast<std::int64_t>(dist(rng));
      xs.push_back(v);
      h.record(v);
    }
    std::sort(xs.begin(), xs.end());
    for (double q : {0.0, 0.5, 0.9, 0.99, 0.999, 0.9999}) {
      const auto rank =
          std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(q * xs.size())));
      const std::int64_t exact = xs[rank - 1];
      const std::int64_t got = h.percentileNs(q);
      // never optimistic, and at most one bucket width pessimistic
      EXPECT_GE(got, exact) << "seed " << seed << " q " << q;
      EXPECT_LE(static_cast<double>(got - exact), static_cast<double>(exact) / 512.0 + 1.0)
          << "seed " << seed << " q " << q;
    }
    EXPECT_EQ(h.percentileNs(1.0), xs.back());
    EXPECT_EQ(h.maxNs(), xs.back());
    EXPECT_EQ(h.minNs(), xs.front());
    EXPECT_EQ(h.count(), xs.size());
  }
}

TEST(LatencyHistogram, MergeEqualsRecordingEverything) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::int64_t> d(0, 5'000'000);
  H a, b, all;
  for (int i = 0; i < 10000; ++i) {
    const auto v = d(rng);
    (i % 3 ? a : b).record(v);
    all.record(v);
  }
  a.merge(b);
  EXPECT_EQ(a.count(), all.count());
  EXPECT_EQ(a.maxNs(), all.maxNs());
  EXPECT_EQ(a.minNs(), all.minNs());
  EXPECT_DOUBLE_EQ(a.meanNs(), all.meanNs());
  for (std::size_t i = 0; i < H::kBuckets; ++i) ASSERT_EQ(a.bucketCount(i), all.bucketCount(i));
}

TEST(LatencyHistogram, OverflowNegativeAndEmpty) {
  H h;
  EXPECT_EQ(h.percentileNs(0.5), 0);
  EXPECT_EQ(h.minNs(), 0);
  h.record(-5);              // counts as 0
  h.record(10'000'000'000);  // 10 s: overflow bucket, max still exact
  EXPECT_EQ(h.count(), 2u);
  EXPECT_EQ(h.overflowCount(), 1u);
  EXPECT_EQ(h.minNs(), 0);
  EXPECT_EQ(h.maxNs(), 10'000'000'000);
  EXPECT_EQ(h.percentileNs(0.99), 10'000'000'000);
  h.reset();
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.maxNs(), 0);
}

TEST(LatencyHistogram, JsonHasThePercentiles) {
  H h;
  for (int i = 1; i <= 1000; ++i) h.record(i * 1000);  // 1 .. 1000 µs
  const std::string j = h.toJson(true);
  for (const char* key : {"\"count\":1000", "\"p50_us\":", "\"p99_us\":", "\"p999_us\":",
                          "\"p9999_us\":", "\"max_us\":1000.000", "\"buckets\":[["}) {
    EXPECT_NE(j.find(key), std::string::npos) << key << " in " << j;
  }
}

TEST(LatencyHistogram, RecordDoesNotAllocate) {
  static H h;
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<std::int64_t> d(0, 20'000'000);
  for (int i = 0; i < 100; ++i) h.record(d(rng));
  test::AllocGuard guard;
  for (int i = 0; i < 10000; ++i) h.record(d(rng));
  const std::int64_t p99 = h.percentileNs(0.99);
  static H other;
  other.merge(h);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_GT(p99, 0);
}

}  // namespace
}  // namespace hc
