// Uses the installed headers and library: an executor cycle, a histogram, a ring.
#include <cstdio>

#include "hc/rt/executor.hpp"
#include "hc/rt/spsc_ring.hpp"

int main() {
  auto ex = hc::PeriodicExecutor<>::create({.period_ns = 100'000, .max_cycles = 50});
  if (!ex) {
    std::fprintf(stderr, "%s\n", ex.error().message.c_str());
    return 1;
  }
  hc::SpscRing<int, 64> ring;
  ex->run([&](const hc::CycleInfo& c) noexcept { (void)ring.tryPush(static_cast<int>(c.index)); });
  int n = 0, v = 0;
  while (ring.tryPop(v)) ++n;
  std::printf("consumer: %d cycles, p50 wake-up latency %lld ns\n", n,
              static_cast<long long>(ex->stats().wake_latency.percentileNs(0.5)));
  return n == 50 ? 0 : 1;
}
