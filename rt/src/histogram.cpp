#include "hc/rt/histogram.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>

namespace hc {

void LatencyHistogram::merge(const LatencyHistogram& other) noexcept {
  for (std::size_t i = 0; i < kBuckets; ++i) counts_[i] += other.counts_[i];
  total_ += other.total_;
  sum_ns_ += other.sum_ns_;
  if (other.min_ns_ < min_ns_) min_ns_ = other.min_ns_;
  if (other.max_ns_ > max_ns_) max_ns_ = other.max_ns_;
}

void LatencyHistogram::reset() noexcept {
  counts_.fill(0);
  total_ = 0;
  sum_ns_ = 0;
  min_ns_ = UINT64_MAX;
  max_ns_ = 0;
}

std::uint64_t LatencyHistogram::bucketLowerNs(std::size_t i) noexcept {
  if (i < kSubBuckets) return i;
  if (i >= kTrackedBuckets) return kMaxTrackedNs;
  const std::size_t j = i - kSubBuckets;
  const std::size_t shift = j / kSubBuckets;
  const std::uint64_t sub = j % kSubBuckets;
  return (kSubBuckets + sub) << shift;
}

std::uint64_t LatencyHistogram::bucketUpperNs(std::size_t i) noexcept {
  if (i >= kTrackedBuckets) return UINT64_MAX;
  if (i < kSubBuckets) return i + 1;
  const std::size_t j = i - kSubBuckets;
  const std::size_t shift = j / kSubBuckets;
  const std::uint64_t sub = j % kSubBuckets;
  return (kSubBuckets + sub + 1) << shift;
}

std::int64_t LatencyHistogram::percentileNs(double q) const noexcept {
  if (total_ == 0) return 0;
  if (!(q < 1.0)) return maxNs();  // also catches NaN
  if (q < 0.0) q = 0.0;
  // rank = ceil(q * total), at least 1: the rank-th smallest sample
  auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total_)));
  if (rank == 0) rank = 1;
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < kBuckets; ++i) {
    seen += counts_[i];
    if (seen >= rank) {
      // the largest value the bucket can hold, clamped to what was really seen
      std::uint64_t v = bucketUpperNs(i);
      if (v != UINT64_MAX) v -= 1;
      if (v > max_ns_) v = max_ns_;
      if (v < min_ns_) v = min_ns_;
      return static_cast<std::int64_t>(v);
    }
  }
  return maxNs();
}

namespace {
void appendF(std::string& out, const char* key, double v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "\"%s\":%.3f", key, v);
  out += buf;
}
}  // namespace

std::string LatencyHistogram::toJson(bool include_buckets) const {
  std::string out = "{";
  char buf[64];
  std::snprintf(buf, sizeof buf, "\"count\":%" PRIu64 ",\"overflow\":%" PRIu64 ",", total_,
                overflowCount());
  out += buf;
  const double us = 1e-3;
  appendF(out, "min_us", static_cast<double>(minNs()) * us);
  out += ',';
  appendF(out, "mean_us", meanNs() * us);
  out += ',';
  appendF(out, "p50_us", static_cast<double>(percentileNs(0.50)) * us);
  out += ',';
  appendF(out, "p90_us", static_cast<double>(percentileNs(0.90)) * us);
  out += ',';
  appendF(out, "p99_us", static_cast<double>(percentileNs(0.99)) * us);
  out += ',';
  appendF(out, "p999_us", static_cast<double>(percentileNs(0.999)) * us);
  out += ',';
  appendF(out, "p9999_us", static_cast<double>(percentileNs(0.9999)) * us);
  out += ',';
  appendF(out, "max_us", static_cast<double>(maxNs()) * us);
  if (include_buckets) {
    out += ",\"buckets\":[";
    bool first = true;
    for (std::size_t i = 0; i < kBuckets; ++i) {
      if (counts_[i] == 0) continue;
      const std::uint64_t hi = bucketUpperNs(i);
      std::snprintf(buf, sizeof buf, "%s[%.3f,%.3f,%" PRIu64 "]", first ? "" : ",",
                    static_cast<double>(bucketLowerNs(i)) * us,
                    hi == UINT64_MAX ? -1.0 : static_cast<double>(hi) * us, counts_[i]);
      out += buf;
      first = false;
    }
    out += ']';
  }
  out += '}';
  return out;
}

}  // namespace hc
