// Uses the installed headers, libraries and models: an executor cycle, a ring,
// and the shipped humanoid from the installed models directory.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "hc/rt/executor.hpp"
#include "hc/rt/spsc_ring.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"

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

  // the test points HC_MODELS_DIR at the installed models: they must be the ones used
  const char* want = std::getenv("HC_MODELS_DIR");
  if (want == nullptr || hc::sim::modelsDir() != want) {
    std::fprintf(stderr, "consumer: models dir '%s', expected '%s'\n", hc::sim::modelsDir().c_str(),
                 want ? want : "(unset)");
    return 1;
  }
  auto m = hc::sim::loadHumanoid();
  if (!m) {
    std::fprintf(stderr, "%s\n", m.error().message.c_str());
    return 1;
  }
  hc::sim::Data d(*m);
  hc::sim::forwardKinematics(*m, d, m->neutral());
  std::printf("consumer: humanoid nv %d, %zu bodies\n", m->nv, m->nbodies);
  return n == 50 && m->nv >= 30 ? 0 : 1;
}
