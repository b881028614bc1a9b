#pragma once
/// LatencyHistogram: fixed-memory, log-linear histogram of durations in ns.
/// record() is RT-safe and O(1); merge/percentiles are cheap but scan all
/// buckets; toJson() is setup-side (allocates a string).
///
/// Buckets (HdrHistogram-style, 512 sub-buckets per power of two):
///  - values below 1024 ns are exact (1 ns buckets);
///  - in [2^k, 2^(k+1)) ns the bucket width is 2^(k-9) ns, i.e. a relative
///    resolution of 1/512 (0.2 %): 1.024 µs wide just below 1.05 ms, 2 µs up to
///    2.1 ms, ... 4.2 ms up to 4.3 s;
///  - values of 2^32 ns (≈ 4.29 s) and more go to one overflow bucket.
/// Count, min, max and sum are kept exactly, so max and mean are exact.
/// A percentile is reported as the upper edge of the bucket that holds it
/// (never optimistic), clamped to the exact max.

#include <array>
#include <cstdint>
#include <string>

namespace hc {

class LatencyHistogram {
 public:
  static constexpr int kSubBucketBits = 9;
  static constexpr std::uint64_t kSubBuckets = 1ULL << kSubBucketBits;  // 512
  static constexpr int kMaxExponent = 31;  // last tracked octave: [2^31, 2^32) ns
  static constexpr std::size_t kTrackedBuckets =
      kSubBuckets + static_cast<std::size_t>(kMaxExponent - kSubBucketBits + 1) * kSubBuckets;
  static constexpr std::size_t kBuckets = kTrackedBuckets + 1;  // + overflow
  static constexpr std::uint64_t kMaxTrackedNs = 1ULL << (kMaxExponent + 1);

  LatencyHistogram() noexcept = default;

  /// Adds one duration; negative values count as 0. RT-safe, O(1).
  void record(std::int64_t value_ns) noexcept {
    const std::uint64_t v = value_ns < 0 ? 0 : static_cast<std::uint64_t>(value_ns);
    ++counts_[bucketIndex(v)];
    ++total_;
    sum_ns_ += v;
    if (v < min_ns_) min_ns_ = v;
    if (v > max_ns_) max_ns_ = v;
  }

  /// Adds every count of other into this. RT-safe (bounded, kBuckets steps).
  void merge(const LatencyHistogram& other) noexcept;

  /// Forgets everything. RT-safe (bounded).
  void reset() noexcept;

  std::uint64_t count() const noexcept { return total_; }
  std::uint64_t overflowCount() const noexcept { return counts_[kTrackedBuckets]; }
  /// 0 when empty.
  std::int64_t minNs() const noexcept { return total_ ? static_cast<std::int64_t>(min_ns_) : 0; }
  std::int64_t maxNs() const noexcept { return static_cast<std::int64_t>(max_ns_); }
  double meanNs() const noexcept {
    return total_ ? static_cast<double>(sum_ns_) / static_cast<double>(total_) : 0.0;
  }

  /// Smallest bucket upper edge u such that at least q of the samples are <= u
  /// (q in [0, 1]), clamped to [min, max]; 0 when empty. q >= 1 gives the max.
  std::int64_t percentileNs(double q) const noexcept;

  /// Bucket arithmetic, exposed for tests and plots.
  static std::size_t bucketIndex(std::uint64_t v_ns) noexcept {
    if (v_ns < kSubBuckets) return static_cast<std::size_t>(v_ns);
    const int k = 63 - __builtin_clzll(v_ns);  // v in [2^k, 2^(k+1)), k >= 9
    if (k > kMaxExponent) return kTrackedBuckets;
    const int shift = k - kSubBucketBits;
    const std::uint64_t sub = (v_ns >> shift) - kSubBuckets;  // [0, 512)
    return static_cast<std::size_t>(kSubBuckets + static_cast<std::uint64_t>(shift) * kSubBuckets +
                                    sub);
  }
  /// Inclusive lower edge of bucket i, in ns.
  static std::uint64_t bucketLowerNs(std::size_t i) noexcept;
  /// Exclusive upper edge of bucket i, in ns (the overflow bucket has none: UINT64_MAX).
  static std::uint64_t bucketUpperNs(std::size_t i) noexcept;

  std::uint64_t bucketCount(std::size_t i) const noexcept { return counts_[i]; }

  /// Summary as JSON, times in µs:
  /// {"count","overflow","min_us","mean_us","p50_us","p90_us","p99_us","p999_us",
  ///  "p9999_us","max_us","buckets":[[lower_us, upper_us, count], ...]} (non-empty
  /// buckets only when include_buckets). Setup only (allocates).
  std::string toJson(bool include_buckets = false) const;

 private:
  std::array<std::uint64_t, kBuckets> counts_{};
  std::uint64_t total_ = 0;
  std::uint64_t sum_ns_ = 0;
  std::uint64_t min_ns_ = UINT64_MAX;
  std::uint64_t max_ns_ = 0;
};

}  // namespace hc
