// hc::dds::Bridge on loopback: the cost of the cycle-side calls, the latency from
// publishState to a subscriber's receive, and a synthetic cycle's time with the
// bridge publishing every cycle vs without a bridge (the ratio, in one run).
// Loopback-only Cyclone configuration as in the tests (CYCLONEDDS_URI set here).
#include <benchmark/benchmark.h>
#include <dds/dds.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "hc/dds/bridge.hpp"
#include "sensor_msgs/msg/JointState.h"

#include "dds_test_env.hpp"

namespace {

// loopback only, a tag and a domain per process (tests/dds/dds_test_env.hpp)
using hc::dds::test::loopbackDomain;

hc::dds::BridgeConfig benchConfig(const char* ns) {
  hc::dds::BridgeConfig cfg;
  cfg.domain_id = loopbackDomain();
  cfg.ns = ns;
  cfg.points = {"hand_r", "hand_l"};
  for (int i = 0; i < 20; ++i) cfg.manikin_joints.push_back("manikin_j" + std::to_string(i));
  for (int i = 0; i < 4; ++i) cfg.exo_joints.push_back("exo_j" + std::to_string(i));
  return cfg;
}

hc::dds::StateSample fullSample() {
  hc::dds::StateSample s;
  s.has_manikin = s.has_exo = s.has_wrench = true;
  for (std::size_t i = 0; i < hc::dds::kMaxJoints; ++i) s.manikin.position[i] = 0.01 * i;
  return s;
}

void sleepUntil(std::int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1'000'000'000), static_cast<long>(t_ns % 1'000'000'000)};
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
  return v[i];
}

// publishState + pollTarget + pollLiveness, at 1 kHz as in the loop (the calls are
// timed one by one, cache state as after a 1 ms sleep), with the bridge writing
// every sample: manual time per cycle's three calls.
void BM_CycleSideCalls(benchmark::State& state) {
  auto b = hc::dds::Bridge::create(benchConfig("bench_calls"));
  if (!b) {
    state.SkipWithError(b.error().message.c_str());
    return;
  }
  hc::dds::StateSample s = fullSample();
  hc::dds::TargetSample t;
  hc::dds::TargetLiveness live;
  std::int64_t next = hc::dds::monotonicNs();
  std::vector<double> ns;
  for (auto _ : state) {
    next += 1'000'000;
    sleepUntil(next);
    const std::int64_t t0 = hc::dds::monotonicNs();
    benchmark::DoNotOptimize((*b)->publishState(s));
    while ((*b)->pollTarget(t)) benchmark::DoNotOptimize(t);
    benchmark::DoNotOptimize((*b)->pollLiveness(live));
    const std::int64_t t1 = hc::dds::monotonicNs();
    state.SetIterationTime(static_cast<double>(t1 - t0) * 1e-9);
    ns.push_back(static_cast<double>(t1 - t0));
  }
  state.counters["p50_ns"] = percentile(ns, 0.5);
  state.counters["p99_ns"] = percentile(ns, 0.99);
  state.counters["max_ns"] = percentile(ns, 1.0);
  state.counters["dropped"] = static_cast<double>((*b)->stats().state_dropped);
}
BENCHMARK(BM_CycleSideCalls)->UseManualTime()->Iterations(2000)->Unit(benchmark::kNanosecond);

// From publishState (stamp = CLOCK_REALTIME then) to a plain C reader's take in
// another thread (stamp vs CLOCK_REALTIME on receive), 1 kHz, manikin JointState of
// 20 joints. Counters in [µs]. Includes up to one poll period of the bridge thread
// (the argument [ns]; 200 µs is the default).
void BM_StateLatency(benchmark::State& state) {
  auto cfg = benchConfig("bench_latency");
  cfg.poll_period_ns = state.range(0);
  auto b = hc::dds::Bridge::create(cfg);
  if (!b) {
    state.SkipWithError(b.error().message.c_str());
    return;
  }
  const dds_entity_t pp = dds_create_participant(loopbackDomain(), nullptr, nullptr);
  const dds_entity_t topic = dds_create_topic(pp, &sensor_msgs_msg_dds__JointState__desc,
                                              (*b)->topicManikin().c_str(), nullptr, nullptr);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 10);
  const dds_entity_t reader = dds_create_reader(pp, topic, q, nullptr);
  dds_delete_qos(q);
  dds_set_status_mask(reader, DDS_DATA_AVAILABLE_STATUS);
  const dds_entity_t ws = dds_create_waitset(pp);
  dds_waitset_attach(ws, reader, 0);

  std::vector<double> lat_us;
  lat_us.reserve(100000);
  std::atomic<bool> run{true};
  std::thread rx([&] {
    while (run.load()) {
      dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(10));
      void* samples[16] = {};
      dds_sample_info_t infos[16];
      const dds_return_t n = dds_take(reader, samples, infos, 16, 16);
      const std::int64_t now = hc::dds::wallClockNs();
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(samples[i]);
        const std::int64_t stamp = static_cast<std::int64_t>(m->header.stamp.sec) * 1'000'000'000 +
                                   m->header.stamp.nanosec;
        lat_us.push_back(static_cast<double>(now - stamp) * 1e-3);
      }
      if (n > 0) dds_return_loan(reader, samples, n);
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // discovery
  hc::dds::StateSample s = fullSample();
  s.has_exo = s.has_wrench = false;
  std::int64_t next = hc::dds::monotonicNs();
  for (auto _ : state) {
    next += 1'000'000;
    sleepUntil(next);
    s.stamp_ns = hc::dds::wallClockNs();
    benchmark::DoNotOptimize((*b)->publishState(s));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  run = false;
  rx.join();
  dds_delete(pp);
  state.counters["received"] = static_cast<double>(lat_us.size());
  state.counters["p50_us"] = percentile(lat_us, 0.5);
  state.counters["p99_us"] = percentile(lat_us, 0.99);
  state.counters["max_us"] = percentile(lat_us, 1.0);
}
BENCHMARK(BM_StateLatency)
    ->Arg(200000)
    ->Arg(50000)
    ->Iterations(3000)
    ->Unit(benchmark::kMillisecond);

// A synthetic cycle (a fixed arithmetic workload of about 50 µs) at 1 kHz, in
// alternating blocks of 500 cycles: without any bridge, then with a fresh bridge
// publishing a full state (joints, wrench, telemetry) every cycle, the cycle calling
// publishState and pollTarget; 3 pairs, so slow drifts of the machine hit both.
// Counters: median / p99 [µs] of each and the ratios with / without.
double workload(int n) {
  double acc = 0.0;
  for (int i = 1; i <= n; ++i) acc += std::sqrt(static_cast<double>(i)) * 1e-3;
  return acc;
}

void BM_CycleWithBridgeVsWithout(benchmark::State& state) {
  constexpr int kBlock = 500, kPairs = 3;
  int work = 20000;
  {  // calibrate the workload to about 50 µs (after a warm-up)
    for (int i = 0; i < 50; ++i) benchmark::DoNotOptimize(workload(work));
    const std::int64_t t0 = hc::dds::monotonicNs();
    for (int i = 0; i < 10; ++i) benchmark::DoNotOptimize(workload(work));
    const std::int64_t dt = (hc::dds::monotonicNs() - t0) / 10;
    if (dt > 0)
      work = static_cast<int>(static_cast<double>(work) * 50'000.0 / static_cast<double>(dt));
  }
  auto run = [&](hc::dds::Bridge* b, std::vector<double>& us) {
    hc::dds::StateSample s = fullSample();
    s.has_telemetry = true;
    hc::dds::TargetSample t;
    std::int64_t next = hc::dds::monotonicNs();
    for (int k = 0; k < kBlock; ++k) {
      next += 1'000'000;
      sleepUntil(next);
      const std::int64_t t0 = hc::dds::monotonicNs();
      s.manikin.position[0] = workload(work);
      benchmark::DoNotOptimize(s.manikin.position[0]);  // the workload in both phases
      if (b != nullptr) {
        benchmark::DoNotOptimize(b->publishState(s));
        while (b->pollTarget(t)) benchmark::DoNotOptimize(t);
      }
      us.push_back(static_cast<double>(hc::dds::monotonicNs() - t0) * 1e-3);
    }
  };
  auto cfg = benchConfig("bench_ratio");
  if (const char* e = std::getenv("HC_DDS_BENCH_POLL_NS")) cfg.poll_period_ns = std::atoll(e);
  for (auto _ : state) {
    std::vector<double> without, with;
    std::uint64_t published = 0;
    for (int p = 0; p < kPairs; ++p) {
      run(nullptr, without);
      auto b = hc::dds::Bridge::create(cfg);
      if (!b) {
        state.SkipWithError(b.error().message.c_str());
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));  // past the bridge's setup
      run(b->get(), with);
      published += (*b)->stats().state_published;
    }
    const double p50_0 = percentile(without, 0.5), p99_0 = percentile(without, 0.99);
    const double p50_1 = percentile(with, 0.5), p99_1 = percentile(with, 0.99);
    state.counters["without_p50_us"] = p50_0;
    state.counters["without_p99_us"] = p99_0;
    state.counters["with_p50_us"] = p50_1;
    state.counters["with_p99_us"] = p99_1;
    state.counters["ratio_p50"] = p50_1 / p50_0;
    state.counters["ratio_p99"] = p99_1 / p99_0;
    state.counters["published"] = static_cast<double>(published);
  }
}
BENCHMARK(BM_CycleWithBridgeVsWithout)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
