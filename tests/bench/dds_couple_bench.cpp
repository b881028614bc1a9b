// The real coupling cycle (CouplingLoop on the humanoid and the simulated exo4)
// with the DDS bridge publishing its state every cycle and polling its targets
// (hc_coupling_dds) vs the same loop without DDS: the ratio, in one run. Paced
// at 1 kHz of real time; the loop's own clock is simulated (1 ms per cycle).
// Loopback-only Cyclone configuration (CYCLONEDDS_URI set here).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "hc/coupling/dds_link.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/sim/models.hpp"

#include "dds_test_env.hpp"

namespace {

using namespace hc;

// loopback only, a tag and a domain per process (tests/dds/dds_test_env.hpp)
using hc::dds::test::loopbackDomain;

hal::DeviceConfig simExo4() {  // apps/devices/sim-exo4.yaml, written out
  hal::DeviceConfig d;
  d.name = "sim-exo4";
  d.urdf = "exo4";
  d.buses.push_back({.name = "arm", .interface = "virtual", .bitrate = 0});
  const char* names[4] = {"exo_shoulder_abduction", "exo_shoulder_flexion", "exo_shoulder_rotation",
                          "exo_elbow"};
  for (int i = 0; i < 4; ++i) {
    hal::DeviceJointConfig j;
    j.joint = names[i];
    j.bus = "arm";
    j.node_id = static_cast<std::uint8_t>(i + 1);
    j.gear_ratio = 100;
    j.encoder_counts_per_rev = 4096;
    j.torque_limit_nm = 8;
    d.joints.push_back(j);
    hal::SimulatedJointConfig s;
    s.joint = names[i];
    s.inertia_kg_m2 = i == 3 ? 0.05 : 0.15;
    s.offset_rad = 0.3;
    s.amplitude_rad = 0.2;
    s.frequency_hz = 0.3;
    d.simulation.push_back(s);
  }
  return d;
}

struct Rig {
  std::int64_t t = 1'000'000'000;
  sim::Model human, exo_model;
  std::unique_ptr<sim::DynamicsModel> dyn;
  std::unique_ptr<hal::SimulatedExo> sx;
  std::unique_ptr<dds::Bridge> bridge;
  std::unique_ptr<coupling::BridgeTargetSource> source;
  std::unique_ptr<coupling::CouplingLoop> loop;
  std::unique_ptr<coupling::DdsStatePublisher> pub;
  std::string error;

  explicit Rig(bool with_dds) {
    human = sim::loadHumanoid().value();
    exo_model = sim::loadExo4().value();
    dyn = std::make_unique<sim::DynamicsModel>(sim::DynamicsModel::create(human, {}).value());
    hal::SimulatedExoOptions so;
    so.now = [this] { return t; };
    so.advance = [this](std::int64_t dt) { t += dt; };
    so.enable = true;
    sx = std::move(hal::SimulatedExo::create(simExo4(), so).value());
    coupling::CouplingConfig lc;
    lc.clock = {[](void* u) noexcept { return *static_cast<std::int64_t*>(u); }, nullptr, &t};
    control::ControllerConfig cc;
    cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
    cc.points.push_back(
        control::ControlPointConfig::diagonal("pelvis", "pelvis", 3000, 300, 300, 30));
    cc.points.push_back(control::ControlPointConfig::diagonal("l_hand", "l_hand", 600, 30, 10, 1));
    if (with_dds) {  // the left hand takes DDS targets (none are sent: the poll's cost)
      coupling::TargetPointLimits l;
      l.name = "l_hand";
      lc.network_targets.gate.points = {l};
      dds::BridgeConfig bc;
      bc.domain_id = loopbackDomain();
      bc.ns = "couple_bench";
      coupling::fillBridgeConfig(bc, human, *sx, &lc.network_targets.gate);
      auto b = dds::Bridge::create(bc);
      if (!b) {
        error = b.error().message;
        return;
      }
      bridge = std::move(*b);
      source = std::make_unique<coupling::BridgeTargetSource>(*bridge);
      lc.network_targets.source = source.get();
    }
    sim::ConfigVector q = human.neutral();
    q[human.idx_q[*human.findJoint("r_elbow")]] = 1.0;
    auto l = coupling::CouplingLoop::create(human, *dyn, cc, q, exo_model, *sx, lc);
    if (!l) {
      error = l.error().message;
      return;
    }
    loop = std::move(*l);
    if (with_dds) pub = std::move(coupling::DdsStatePublisher::create(*bridge, human, *sx).value());
  }
};

void sleepUntil(std::int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1'000'000'000), static_cast<long>(t_ns % 1'000'000'000)};
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
}
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

// Counters: p50 / p99 [µs] of the cycle (+ publish) with and without DDS, their
// ratios, what the bridge published and dropped.
void BM_CouplingCycleWithDdsVsWithout(benchmark::State& state) {
  constexpr int kBlock = 500, kPairs = 3;
  Rig plain(false), net(true);
  if (!plain.error.empty() || !net.error.empty()) {
    state.SkipWithError((plain.error + net.error).c_str());
    return;
  }
  auto run = [](Rig& r, std::vector<double>& us) {
    std::int64_t next = dds::monotonicNs();
    for (int k = 0; k < kBlock; ++k) {
      next += 1'000'000;
      sleepUntil(next);
      r.t += 1'000'000;
      const std::int64_t t0 = dds::monotonicNs();
      benchmark::DoNotOptimize(r.loop->cycle(r.t));
      if (r.pub) benchmark::DoNotOptimize(r.pub->publish(*r.loop));
      us.push_back(static_cast<double>(dds::monotonicNs() - t0) * 1e-3);
      r.sx->poll(r.t);
    }
  };
  for (auto _ : state) {
    std::vector<double> without, with, warm;
    run(plain, warm);  // first cycles are slow: not counted
    run(net, warm);
    for (int p = 0; p < kPairs; ++p) {
      run(plain, without);
      run(net, with);
    }
    const double p50_0 = percentile(without, 0.5), p99_0 = percentile(without, 0.99);
    const double p50_1 = percentile(with, 0.5), p99_1 = percentile(with, 0.99);
    state.counters["without_p50_us"] = p50_0;
    state.counters["without_p99_us"] = p99_0;
    state.counters["with_p50_us"] = p50_1;
    state.counters["with_p99_us"] = p99_1;
    state.counters["ratio_p50"] = p50_1 / p50_0;
    state.counters["ratio_p99"] = p99_1 / p99_0;
    state.counters["published"] = static_cast<double>(net.bridge->stats().state_published);
    state.counters["dropped"] = static_cast<double>(net.bridge->stats().state_dropped);
    state.counters["faults"] =
        static_cast<double>(plain.loop->inSafeState() + net.loop->inSafeState());
  }
}
BENCHMARK(BM_CouplingCycleWithDdsVsWithout)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
