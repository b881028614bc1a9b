// The HAL's per-cycle cost, on in-process virtual buses (the bus's own queueing
// included, the simulated drives excluded from the timing), the drives booted by
// hal::SimulatedExo from a DeviceConfig:
//  - ExoDriver::receive (decode 8 TPDOs, heartbeats, checks) + ExoDriver::send
//    (limits, CiA 402, encode 4 RPDOs + SYNC) for 4 drives on one bus;
//  - the same through CanExo (HapticDevice read + write) on one bus and on two
//    buses of 2 drives each (two drivers, the safe state across buses).
// SocketCAN's system calls are not in these figures: they cost what the kernel
// costs (measure on the target).
#include <benchmark/benchmark.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "hc/hal/canopen.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/rt/clock.hpp"

namespace {

using namespace hc;
using namespace hc::hal;

constexpr std::int64_t kPeriodNs = 1'000'000;

// 4 joints on `buses` in-process buses (no bit rate), gear 100, 4096 counts/rev,
// the drives' rated torque, no operator
DeviceConfig device(int buses) {
  DeviceConfig d;
  d.name = "bench";
  d.urdf = "exo4";
  for (int b = 0; b < buses; ++b) {
    d.buses.push_back({.name = "bus" + std::to_string(b), .interface = "virtual", .bitrate = 0});
  }
  for (int i = 0; i < 4; ++i) {
    DeviceJointConfig j;
    j.joint = "j" + std::to_string(i);
    j.bus = "bus" + std::to_string(i % buses);
    j.node_id = static_cast<std::uint8_t>(i / buses + 1);
    j.gear_ratio = 100.0;
    j.encoder_counts_per_rev = 4096.0;
    d.joints.push_back(j);
    SimulatedJointConfig s;
    s.joint = j.joint;
    s.operator_stiffness_nm_per_rad = 0.0;
    s.operator_damping_nm_s_per_rad = 0.0;
    d.simulation.push_back(s);
  }
  return d;
}

std::unique_ptr<SimulatedExo> bootOrDie(int buses) {
  SimulatedExoOptions o;
  o.enable = true;
  auto x = SimulatedExo::create(device(buses), o);
  if (!x) {
    std::fprintf(stderr, "hal_bench: %s\n", x.error().message.c_str());
    std::exit(1);
  }
  return std::move(*x);
}

void BM_ExoDriverCycle4Drives(benchmark::State& st) {
  auto x = bootOrDie(1);
  ExoDriver& drv = x->exo().driver(0);
  VirtualBusPort& master = x->master(0);
  const std::array<double, 4> tau = {0.2, -0.1, 0.05, 0.0};
  std::int64_t t = x->now();
  for (auto _ : st) {
    const std::int64_t t0 = monotonicNs();
    drv.receive(master, t);
    const Status s = drv.send(master, tau, t);
    const std::int64_t t1 = monotonicNs();
    benchmark::DoNotOptimize(s);
    st.SetIterationTime(static_cast<double>(t1 - t0) * 1e-9);
    t += kPeriodNs;  // the drives answer the SYNC (not timed)
    x->poll(t);
  }
  st.counters["enabled"] = drv.allEnabled() ? 1 : 0;
  st.counters["safe"] = drv.inSafeState() ? 1 : 0;
  st.counters["tpdos_per_cycle"] =
      static_cast<double>(drv.joint(0).tpdos) / static_cast<double>(drv.cycles());
}
BENCHMARK(BM_ExoDriverCycle4Drives)->UseManualTime();

// HapticDevice read + write of a CanExo, 4 joints over 1 or 2 buses.
void BM_CanExoCycle4Joints(benchmark::State& st) {
  const int buses = static_cast<int>(st.range(0));
  auto x = bootOrDie(buses);
  CanExo& exo = x->exo();
  const std::array<double, 4> tau = {0.2, -0.1, 0.05, 0.0};
  std::int64_t t = x->now();
  for (auto _ : st) {
    const std::int64_t t0 = monotonicNs();
    exo.read(t);
    const Status s = exo.write(tau, t);
    const std::int64_t t1 = monotonicNs();
    benchmark::DoNotOptimize(s);
    st.SetIterationTime(static_cast<double>(t1 - t0) * 1e-9);
    t += kPeriodNs;
    x->poll(t);
  }
  st.counters["enabled"] = exo.allEnabled() ? 1 : 0;
  st.counters["safe"] = exo.inSafeState() ? 1 : 0;
}
BENCHMARK(BM_CanExoCycle4Joints)->Arg(1)->Arg(2)->UseManualTime();

void BM_PdoEncodeDecode(benchmark::State& st) {
  const canopen::PdoMapping m = canopen::defaultTpdo1(1);
  canopen::ProcessImage img;
  (void)img.declare(canopen::kStatusword, 0);
  (void)img.declare(canopen::kPositionActual, 0);
  std::uint32_t k = 0;
  for (auto _ : st) {
    img.setRaw(canopen::kPositionActual, 0, ++k);
    const CanFrame f = canopen::encodePdo(m, img);
    benchmark::DoNotOptimize(canopen::decodePdo(m, f, img));
  }
}
BENCHMARK(BM_PdoEncodeDecode);

}  // namespace

BENCHMARK_MAIN();
