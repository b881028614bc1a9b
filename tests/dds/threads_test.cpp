// The participant's threads must not inherit the scheduling of the thread that
// calls Bridge::create (in a deployment: the loop, SCHED_FIFO on an isolated CPU).
// Without root the test gives the creating thread SCHED_BATCH and an affinity of
// CPU 0 only, then reads every new thread's policy and affinity. Baseline: a
// participant created directly on such a thread has threads that do inherit both.
#include <dds/dds.h>
#include <dirent.h>
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/types.h>
#include <unistd.h>

#include <set>
#include <string>
#include <thread>

#include "dds_test_env.hpp"
#include "hc/dds/bridge.hpp"

namespace {

std::set<pid_t> threadIds() {
  std::set<pid_t> ids;
  DIR* d = opendir("/proc/self/task");
  if (d == nullptr) return ids;
  while (dirent* e = readdir(d))
    if (e->d_name[0] != '.') ids.insert(static_cast<pid_t>(std::stoi(e->d_name)));
  closedir(d);
  return ids;
}

struct Sched {
  int policy = -1;
  int cpus = 0;  // CPUs in the affinity mask
  bool cpu0_only = false;
};

Sched schedOf(pid_t tid) {
  Sched s;
  s.policy = sched_getscheduler(tid);
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(tid, sizeof(set), &set) == 0) {
    s.cpus = CPU_COUNT(&set);
    s.cpu0_only = s.cpus == 1 && CPU_ISSET(0, &set);
  }
  return s;
}

/// Runs f on a thread with SCHED_BATCH and affinity {CPU 0}; returns false if the
/// machine does not allow it (one CPU).
template <class F>
bool onRestrictedThread(F f) {
  bool ok = false;
  std::thread th([&] {
    sched_param sp{};
    if (sched_setscheduler(0, SCHED_BATCH, &sp) != 0) return;
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(0, &one);
    if (sched_setaffinity(0, sizeof(one), &one) != 0) return;
    ok = true;
    f();
  });
  th.join();
  return ok;
}

std::string comm(pid_t tid) {
  char path[64];
  std::snprintf(path, sizeof(path), "/proc/self/task/%d/comm", static_cast<int>(tid));
  FILE* f = std::fopen(path, "r");
  if (f == nullptr) return "?";
  char buf[32] = {};
  if (std::fgets(buf, sizeof(buf), f) == nullptr) buf[0] = 0;
  std::fclose(f);
  std::string s(buf);
  if (!s.empty() && s.back() == '\n') s.pop_back();
  return s;
}

TEST(DdsThreads, BridgeThreadsDoNotInheritTheCreatorsPolicyOrAffinity) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one CPU: affinity not observable";
  const std::uint32_t domain = hc::dds::test::loopbackDomain();
  const std::set<pid_t> before = threadIds();
  std::unique_ptr<hc::dds::Bridge> bridge;
  ASSERT_TRUE(onRestrictedThread([&] {
    hc::dds::BridgeConfig cfg;
    cfg.domain_id = domain;
    cfg.ns = "threads_bridge";
    cfg.points = {"p"};
    auto b = hc::dds::Bridge::create(cfg);
    ASSERT_TRUE(b) << b.error().message;
    bridge = std::move(*b);
  }));
  ASSERT_TRUE(bridge);
  const Sched process = schedOf(getpid());  // the main thread: never restricted
  int fresh = 0;
  for (pid_t tid : threadIds()) {
    if (before.count(tid) != 0) continue;
    ++fresh;
    const Sched s = schedOf(tid);
    EXPECT_EQ(s.policy, SCHED_OTHER) << "thread " << comm(tid);
    EXPECT_FALSE(s.cpu0_only) << "thread " << comm(tid);
    EXPECT_EQ(s.cpus, process.cpus) << "thread " << comm(tid);
  }
  EXPECT_GE(fresh, 4);  // hc-dds and the participant's threads (6 in 0.10)
  EXPECT_NE(before.count(bridge->threadId()), 1u);
}

TEST(DdsThreads, ParticipantCreatedOnTheRestrictedThreadInheritsBaseline) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one CPU: affinity not observable";
  const std::uint32_t domain = hc::dds::test::loopbackDomain();
  const std::set<pid_t> before = threadIds();
  dds_entity_t pp = 0;
  ASSERT_TRUE(onRestrictedThread([&] { pp = dds_create_participant(domain, nullptr, nullptr); }));
  ASSERT_GT(pp, 0);
  int fresh = 0, inherited = 0;
  for (pid_t tid : threadIds()) {
    if (before.count(tid) != 0) continue;
    ++fresh;
    const Sched s = schedOf(tid);
    if (s.policy == SCHED_BATCH && s.cpu0_only) ++inherited;
  }
  EXPECT_GE(fresh, 4);
  // every DDS thread took the creator's scheduling; under TSan one more thread,
  // the sanitizer's own background thread (started lazily, not by the creator),
  // may appear in the same window
  EXPECT_GE(inherited, 4);
  EXPECT_GE(inherited, fresh - 1) << fresh << " new threads, " << inherited << " inherited";
  dds_delete(pp);
}

}  // namespace
