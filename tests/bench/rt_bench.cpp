// Cost of the rt/ primitives the cycle calls. Figures go to the README; nothing
// here is asserted.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <random>
#include <thread>

#include "hc/rt/clock.hpp"
#include "hc/rt/deadline_monitor.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/histogram.hpp"
#include "hc/rt/spsc_ring.hpp"
#include "hc/rt/triple_buffer.hpp"

namespace {

void BM_MonotonicNs(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(hc::monotonicNs());
}
BENCHMARK(BM_MonotonicNs);

void BM_HistogramRecord(benchmark::State& st) {
  auto h = std::make_unique<hc::LatencyHistogram>();
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<std::int64_t> d(0, 5'000'000);
  std::int64_t vals[1024];
  for (auto& v : vals) v = d(rng);
  std::size_t i = 0;
  for (auto _ : st) {
    h->record(vals[i++ & 1023]);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_HistogramRecord);

void BM_HistogramP99(benchmark::State& st) {
  auto h = std::make_unique<hc::LatencyHistogram>();
  for (int i = 0; i < 100000; ++i) h->record(i * 17 % 3'000'000);
  for (auto _ : st) benchmark::DoNotOptimize(h->percentileNs(0.99));
}
BENCHMARK(BM_HistogramP99);

void BM_SpscPushPopSameThread(benchmark::State& st) {
  auto r = std::make_unique<hc::SpscRing<std::uint64_t, 1024>>();
  std::uint64_t v = 0;
  for (auto _ : st) {
    (void)r->tryPush(v);
    (void)r->tryPop(v);
    benchmark::DoNotOptimize(v);
  }
}
BENCHMARK(BM_SpscPushPopSameThread);

// Producer cost with a consumer draining on the other core.
void BM_SpscPushCrossThread(benchmark::State& st) {
  auto r = std::make_unique<hc::SpscRing<std::uint64_t, 1024>>();
  std::atomic<bool> done{false};
  std::thread consumer([&] {
    std::uint64_t v;
    while (!done.load(std::memory_order_relaxed)) {
      while (r->tryPop(v)) benchmark::DoNotOptimize(v);
    }
  });
  std::uint64_t i = 0, refused = 0;
  for (auto _ : st) {
    if (!r->tryPush(i++)) ++refused;
  }
  done = true;
  consumer.join();
  st.counters["refused"] = static_cast<double>(refused);
}
BENCHMARK(BM_SpscPushCrossThread);

struct State {
  double q[7], dq[7], tau[7];
  std::int64_t t_ns;
};

void BM_TripleBufferWriteRead(benchmark::State& st) {
  auto tb = std::make_unique<hc::TripleBuffer<State>>();
  State s{}, out{};
  for (auto _ : st) {
    s.t_ns++;
    tb->write(s);
    tb->readLatest(out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_TripleBufferWriteRead);

void BM_DeadlineMonitorFivePhases(benchmark::State& st) {
  hc::DeadlineMonitorConfig c;
  c.cycle_budget_ns = 800'000;
  c.hard_limit_ns = 2'000'000;
  c.phases = {{"read", 100'000},
              {"control", 100'000},
              {"contact", 100'000},
              {"solve", 100'000},
              {"write", 100'000}};
  auto m = hc::DeadlineMonitorModel::create(c);
  auto d = std::make_unique<hc::DeadlineMonitorData>(*m);
  hc::EventRing events;
  std::int64_t t = 0;
  for (auto _ : st) {
    hc::beginCycle(*m, *d, t);
    for (std::size_t p = 0; p < 5; ++p) {
      hc::beginPhase(*m, *d, p, t);
      t += 10'000;
      benchmark::DoNotOptimize(hc::endPhase(*m, *d, p, t, &events));
    }
    benchmark::DoNotOptimize(hc::endCycle(*m, *d, t, &events));
  }
}
BENCHMARK(BM_DeadlineMonitorFivePhases);

}  // namespace

BENCHMARK_MAIN();
