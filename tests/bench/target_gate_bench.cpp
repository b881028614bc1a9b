// coupling::TargetGate: the cost of one check() of an accepted sample (every
// check runs, the jump's quaternion product included), of a refused one (the
// first check refuses), and of one poll() with 16 live points.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <string>

#include "hc/coupling/target_gate.hpp"

namespace {

using hc::coupling::TargetGate;
using hc::coupling::TargetGateConfig;
using hc::coupling::TargetSample;

TargetGate makeGate(std::size_t points) {
  TargetGateConfig c;
  for (std::size_t i = 0; i < points; ++i) {
    hc::coupling::TargetPointLimits l;
    l.name = "point_" + std::to_string(i);
    l.rate_hz = 1e9;  // no rate refusal: the accepted path every time
    l.rate_burst = 1e6;
    c.points.push_back(l);
  }
  c.liveness_timeout_s = 1e6;
  return std::move(TargetGate::create(c)).value();
}

// a pose on a circle, at phase s [rad]
TargetSample sampleAt(std::int64_t t_ns, double s) {
  TargetSample x;
  x.point = 0;
  x.stamp_ns = t_ns;
  x.position_m = {0.1 * std::sin(s), 0.1 * std::cos(s), 0.5};
  const double h = 0.25 * std::sin(s);  // half angle about z [rad]
  x.orientation_xyzw = {0.0, 0.0, std::sin(h), std::cos(h)};
  return x;
}

void BM_CheckAccepted(benchmark::State& state) {
  TargetGate g = makeGate(1);
  std::int64_t t = 1'000'000'000'000;
  // one turn made beforehand (the loop times the gate, not sin/cos); steps of 0.6 mm
  std::array<TargetSample, 1024> samples;
  for (std::size_t k = 0; k < samples.size(); ++k)
    samples[k] = sampleAt(0, 2.0 * M_PI * static_cast<double>(k) / 1024.0);
  std::size_t k = 0;
  for (auto _ : state) {
    t += 1'000'000;  // 1 kHz stamps
    TargetSample& s = samples[k++ & 1023];
    s.stamp_ns = t;
    benchmark::DoNotOptimize(g.check(s, t));
  }
  if (g.total().accepted() != static_cast<std::uint64_t>(state.iterations()))
    state.SkipWithError("a sample was refused");
}
BENCHMARK(BM_CheckAccepted);

void BM_CheckRefusedNonFinite(benchmark::State& state) {
  TargetGate g = makeGate(1);
  std::int64_t t = 1'000'000'000'000;
  TargetSample bad = sampleAt(t, 0.0);
  bad.position_m[0] = std::nan("");
  for (auto _ : state) benchmark::DoNotOptimize(g.check(bad, t));
}
BENCHMARK(BM_CheckRefusedNonFinite);

void BM_Poll16(benchmark::State& state) {
  TargetGate g = makeGate(16);
  const std::int64_t t = 1'000'000'000'000;
  for (std::uint16_t i = 0; i < 16; ++i) {
    TargetSample s = sampleAt(t, 0.0);
    s.point = i;
    (void)g.check(s, t);
  }
  for (auto _ : state) benchmark::DoNotOptimize(g.poll(t + 1));
}
BENCHMARK(BM_Poll16);

}  // namespace

BENCHMARK_MAIN();
