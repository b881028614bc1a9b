#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/rt/clock.hpp"
#include "hc/rt/deadline_monitor.hpp"

namespace hc {
namespace {

constexpr std::int64_t kUs = 1000;

DeadlineMonitorConfig fivephases() {
  DeadlineMonitorConfig c;
  c.cycle_budget_ns = 800 * kUs;
  c.hard_limit_ns = 2000 * kUs;
  c.max_consecutive_overruns = 3;
  c.phases = {{"read", 50 * kUs},
              {"control", 200 * kUs},
              {"contact", 200 * kUs},
              {"solve", 200 * kUs},
              {"write", 50 * kUs}};
  return c;
}

struct Fixture : ::testing::Test {
  void SetUp() override {
    auto m = DeadlineMonitorModel::create(fivephases());
    ASSERT_TRUE(m) << m.error().message;
    model = std::make_unique<DeadlineMonitorModel>(*m);
    data = std::make_unique<DeadlineMonitorData>(*model);
    events = std::make_unique<EventRing>();
  }
  // One cycle with the given phase durations [ns], phases back to back from t.
  CycleVerdict cycle(std::int64_t t, const std::vector<std::int64_t>& phase_ns,
                     std::vector<Status>* statuses = nullptr) {
    beginCycle(*model, *data, t);
    for (std::size_t i = 0; i < phase_ns.size(); ++i) {
      beginPhase(*model, *data, i, t);
      t += phase_ns[i];
      Status s = endPhase(*model, *data, i, t, events.get());
      if (statuses) statuses->push_back(s);
    }
    return endCycle(*model, *data, t, events.get());
  }
  std::vector<Event> drain() {
    std::vector<Event> out;
    events->drain([&](const Event& e) { out.push_back(e); });
    return out;
  }
  std::unique_ptr<DeadlineMonitorModel> model;
  std::unique_ptr<DeadlineMonitorData> data;
  std::unique_ptr<EventRing> events;
};

TEST(DeadlineMonitorModel, RejectsBadConfigurationsWithAReason) {
  auto c = fivephases();
  c.phases[1].budget_ns = 600 * kUs;
  auto m = DeadlineMonitorModel::create(c);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("add up to"), std::string::npos) << m.error().message;

  c = fivephases();
  c.phases[4].name = "read";
  m = DeadlineMonitorModel::create(c);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("phase 4 ('read')"), std::string::npos) << m.error().message;

  c = fivephases();
  c.hard_limit_ns = 100 * kUs;
  EXPECT_FALSE(DeadlineMonitorModel::create(c));
  c = fivephases();
  c.cycle_budget_ns = 0;
  EXPECT_FALSE(DeadlineMonitorModel::create(c));
  c = fivephases();
  for (int i = 0; i < 5; ++i) c.phases.push_back({"extra" + std::to_string(i), 1});
  m = DeadlineMonitorModel::create(c);
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().code, StatusCode::kCapacityExceeded);
  c = fivephases();
  c.phases[0].name = std::string(kPhaseNameLen, 'x');
  EXPECT_FALSE(DeadlineMonitorModel::create(c));
}

TEST_F(Fixture, FindsPhasesByName) {
  EXPECT_EQ(model->findPhase("solve"), 3u);
  EXPECT_FALSE(model->findPhase("nope").has_value());
  EXPECT_STREQ(model->phaseName(4), "write");
}

TEST_F(Fixture, GoodCyclesRaiseNothing) {
  std::int64_t t = 0;
  for (int i = 0; i < 100; ++i, t += 1000 * kUs) {
    const CycleVerdict v = cycle(t, {10 * kUs, 100 * kUs, 100 * kUs, 100 * kUs, 10 * kUs});
    EXPECT_FALSE(v.overrun);
    EXPECT_FALSE(v.safe_state_request);
    EXPECT_EQ(v.cycle_ns, 320 * kUs);
  }
  EXPECT_EQ(data->cycles, 100u);
  EXPECT_EQ(data->cycle_overruns, 0u);
  EXPECT_FALSE(data->faults.any());
  EXPECT_TRUE(drain().empty());
  EXPECT_EQ(data->phase_hist[1].count(), 100u);
  EXPECT_EQ(data->cycle_hist.percentileNs(0.5), 320 * kUs);
}

TEST_F(Fixture, EscalatesOnTheNthConsecutiveOverrunExactly) {
  const std::vector<std::int64_t> slow = {10 * kUs, 300 * kUs, 300 * kUs, 300 * kUs, 10 * kUs};
  const std::vector<std::int64_t> fast = {10 * kUs, 100 * kUs, 100 * kUs, 100 * kUs, 10 * kUs};
  std::int64_t t = 0;
  // two overruns, a good cycle, then three in a row
  EXPECT_TRUE(cycle(t += kNsPerMs, slow).overrun);
  EXPECT_FALSE(cycle(t += kNsPerMs, slow).safe_state_request);
  EXPECT_FALSE(cycle(t += kNsPerMs, fast).overrun);
  EXPECT_EQ(data->consecutive_overruns, 0u);
  EXPECT_FALSE(cycle(t += kNsPerMs, slow).safe_state_request);
  EXPECT_FALSE(cycle(t += kNsPerMs, slow).safe_state_request);
  const CycleVerdict v = cycle(t += kNsPerMs, slow);
  EXPECT_TRUE(v.overrun);
  EXPECT_TRUE(v.safe_state_request);
  EXPECT_EQ(v.reason, SafeStateReason::kConsecutiveOverruns);
  EXPECT_EQ(data->cycle_overruns, 5u);
  EXPECT_TRUE(data->faults.isSet(kFaultConsecutiveOverruns));

  // latched: a good cycle still reports the request until the application clears it
  EXPECT_TRUE(cycle(t += kNsPerMs, fast).safe_state_request);
  clearSafeStateRequest(*data);
  EXPECT_FALSE(cycle(t += kNsPerMs, fast).safe_state_request);

  std::vector<EventCode> codes;
  for (const Event& e : drain()) codes.push_back(e.code);
  // one overrun event per streak (not per cycle), phase overruns per streak and phase
  EXPECT_EQ(std::count(codes.begin(), codes.end(), EventCode::kCycleOverrun), 2);
  EXPECT_EQ(std::count(codes.begin(), codes.end(), EventCode::kConsecutiveOverruns), 1);
  EXPECT_EQ(std::count(codes.begin(), codes.end(), EventCode::kSafeStateRequested), 1);
  EXPECT_EQ(std::count(codes.begin(), codes.end(), EventCode::kPhaseOverrun), 6);
}

TEST_F(Fixture, HardLimitRaisesTheRequestBeforeTheWritePhase) {
  std::vector<Status> st;
  // the solve phase hangs for 2.5 ms: the request must be visible at its end
  const CycleVerdict v = cycle(0, {10 * kUs, 100 * kUs, 100 * kUs, 2500 * kUs, 10 * kUs}, &st);
  ASSERT_EQ(st.size(), 5u);
  EXPECT_TRUE(st[0].isOk());
  EXPECT_TRUE(st[2].isOk());
  EXPECT_EQ(st[3].code(), StatusCode::kSafeState);  // seen before "write" runs
  EXPECT_EQ(st[4].code(), StatusCode::kSafeState);
  EXPECT_TRUE(v.safe_state_request);
  EXPECT_EQ(v.reason, SafeStateReason::kHardLimit);
  EXPECT_EQ(data->safe_state_since_ns, 2710 * kUs);
  EXPECT_EQ(data->phase_overruns[3], 1u);
}

TEST_F(Fixture, HardLimitAlsoWithoutPhases) {
  beginCycle(*model, *data, 0);
  const CycleVerdict v = endCycle(*model, *data, 2001 * kUs, events.get());
  EXPECT_TRUE(v.safe_state_request);
  EXPECT_EQ(v.reason, SafeStateReason::kHardLimit);
}

TEST_F(Fixture, ThresholdsOfZeroTurnEscalationOff) {
  auto c = fivephases();
  c.hard_limit_ns = 0;
  c.max_consecutive_overruns = 0;
  auto m = DeadlineMonitorModel::create(c);
  ASSERT_TRUE(m);
  model = std::make_unique<DeadlineMonitorModel>(*m);
  data = std::make_unique<DeadlineMonitorData>(*model);
  std::int64_t t = 0;
  for (int i = 0; i < 20; ++i) {
    EXPECT_FALSE(cycle(t += 10 * kNsPerMs, {10 * kUs, 5000 * kUs}).safe_state_request);
  }
  EXPECT_EQ(data->cycle_overruns, 20u);
}

TEST_F(Fixture, UnclosedPhaseIsLatched) {
  beginCycle(*model, *data, 0);
  beginPhase(*model, *data, 2, 0);
  endCycle(*model, *data, 100 * kUs, events.get());
  EXPECT_TRUE(data->faults.isSet(kFaultPhaseNotClosed));
  EXPECT_EQ(endPhase(*model, *data, 2, 200 * kUs).code(), StatusCode::kNotReady);
  EXPECT_EQ(endPhase(*model, *data, 42, 200 * kUs).code(), StatusCode::kNotReady);
}

TEST_F(Fixture, ReportJsonNamesEveryPhase) {
  cycle(0, {10 * kUs, 100 * kUs, 100 * kUs, 100 * kUs, 10 * kUs});
  const std::string j = monitorReportJson(*model, *data);
  for (const char* p : {"\"read\"", "\"control\"", "\"contact\"", "\"solve\"", "\"write\""}) {
    EXPECT_NE(j.find(p), std::string::npos) << j;
  }
}

TEST_F(Fixture, MonitorCycleDoesNotAllocate) {
  std::int64_t t = 0;
  for (int i = 0; i < 100; ++i) cycle(t += kNsPerMs, {kUs, kUs, kUs, kUs, kUs});
  test::AllocGuard guard;
  for (int i = 0; i < 2000; ++i) {
    t += kNsPerMs;
    beginCycle(*model, *data, t);
    for (std::size_t p = 0; p < 5; ++p) {
      beginPhase(*model, *data, p, t);
      t += (i % 7 == 0) ? 300 * kUs : 20 * kUs;  // some overruns, some escalations
      (void)endPhase(*model, *data, p, t, events.get());
    }
    const CycleVerdict v = endCycle(*model, *data, t, events.get());
    if (v.safe_state_request) clearSafeStateRequest(*data);
    Event e;
    while (events->pop(e)) {
    }
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_GT(data->cycle_overruns, 0u);
}

}  // namespace
}  // namespace hc
