#include <gtest/gtest.h>

#include <sys/resource.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "hc/rt/rt_setup.hpp"

namespace hc {
namespace {

bool has(const RtReport& r, const std::string& name, bool applied) {
  for (const auto& it : r.items) {
    if (it.name == name) return it.applied == applied;
  }
  return false;
}

TEST(RtSetup, ConfigurationErrorsFailUnderEveryPolicy) {
  for (RtPolicy p : {RtPolicy::kEnforce, RtPolicy::kBestEffort}) {
    RtConfig c;
    c.policy = p;
    c.lock_memory = false;
    c.sched_priority = 150;
    auto r = configureRealtime(c);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("outside SCHED_FIFO's range"), std::string::npos);

    c.sched_priority = 0;
    c.cpus = {4096};
    r = configureRealtime(c);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("CPU 4096 is not available"), std::string::npos)
        << r.error().message;
  }
}

TEST(RtSetup, BestEffortReportsEveryRequestedStep) {
  RtConfig c;
  c.policy = RtPolicy::kBestEffort;
  c.lock_memory = false;  // keep the test process unlocked
  c.heap_reserve_bytes = 1u << 20;
  c.stack_prefault_bytes = 128u << 10;
  c.cpus = {allowedCpus().front()};
  auto r = configureRealtime(c);
  ASSERT_TRUE(r) << r.error().message;
#if defined(__SANITIZE_ADDRESS__)
  EXPECT_TRUE(has(*r, "malloc_tuning", false));  // ASan's malloc refuses mallopt
#elif defined(__SANITIZE_THREAD__)
  EXPECT_TRUE(has(*r, "malloc_tuning", true) || has(*r, "malloc_tuning", false));
#else
  EXPECT_TRUE(has(*r, "malloc_tuning", true));
#endif
  EXPECT_TRUE(has(*r, "heap_reserve", true));
  EXPECT_TRUE(has(*r, "affinity", true));
  EXPECT_TRUE(has(*r, "stack_prefault", true));
  EXPECT_NE(r->summary().find("stack_prefault"), std::string::npos);
  EXPECT_NE(r->toJson().find("\"items\":["), std::string::npos);
}

TEST(RtSetup, CpuDmaLatencyIsHeldOrTheReasonGiven) {
  RtConfig c;
  c.lock_memory = false;
  c.hold_cpu_dma_latency = true;
  auto r = configureRealtime(c);
  ASSERT_TRUE(r) << r.error().message;
  const bool applied = has(*r, "cpu_dma_latency", true);
  EXPECT_TRUE(applied || has(*r, "cpu_dma_latency", false));
  EXPECT_EQ(applied, holdsCpuDmaLatency());
  if (geteuid() == 0 && access("/dev/cpu_dma_latency", W_OK) == 0) {
    EXPECT_TRUE(applied) << r->summary();
  }
}

TEST(RtSetup, StackPrefaultIsCappedToTheStack) {
  EXPECT_EQ(prefaultStack(64u << 10), 64u << 10);
  EXPECT_LT(prefaultStack(std::size_t{1} << 40), std::size_t{1} << 40);
}

// In a child process with no right to real-time priority: enforce must fail and
// say how to fix it; best effort must run and report it.
void dropRtRights() {
  rlimit zero{0, 0};
  setrlimit(RLIMIT_RTPRIO, &zero);
  if (geteuid() == 0) {
    // root has CAP_SYS_NICE whatever the limit: become nobody
    if (setgid(65534) != 0 || setuid(65534) != 0) std::_Exit(3);
  }
}

TEST(RtSetupDeathTest, EnforceFailsWithTheFixWhenPriorityIsRefused) {
  EXPECT_EXIT(
      {
        dropRtRights();
        RtConfig c;
        c.policy = RtPolicy::kEnforce;
        c.lock_memory = false;
        c.tune_malloc = false;  // (refused under sanitizers; this test is about priority)
        c.sched_priority = 80;
        auto r = configureRealtime(c);
        if (r) std::_Exit(1);
        const std::string& m = r.error().message;
        const bool good = m.find("sched_fifo") != std::string::npos &&
                          m.find("rtprio") != std::string::npos &&
                          m.find("limits.conf") != std::string::npos;
        std::_Exit(good ? 0 : 2);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST(RtSetupDeathTest, BestEffortRunsAndReportsWhatWasRefused) {
  EXPECT_EXIT(
      {
        dropRtRights();
        RtConfig c;
        c.policy = RtPolicy::kBestEffort;
        c.lock_memory = false;
        c.sched_priority = 80;
        auto r = configureRealtime(c);
        if (!r) std::_Exit(1);
        std::_Exit(has(*r, "sched_fifo", false) && !r->allApplied() ? 0 : 2);
      },
      ::testing::ExitedWithCode(0), "");
}

}  // namespace
}  // namespace hc
