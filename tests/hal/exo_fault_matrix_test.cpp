// The exoskeleton driver's fault matrix, measured on the bus from the fault: 4
// simulated drives on the in-process virtual bus, a sniffer port logging the
// RPDO1 (controlword, target torque) the master sends each cycle. For each fault
// class, injected at a known cycle F, the bound k is computed from the
// configuration and what the sniffer saw (the cycle a timeout expires, or the
// cycle the cause first reaches the master), never from the driver's latch; the
// first cycle whose RPDOs carry torque 0 with quick stop (0x0002) or disable
// voltage (0x0000) for every drive must be k or k+1, every cycle before it
// (from the start of the torque) carries torque with enable operation (no early
// trip), and nothing re-enables: 60 cycles on, no RPDO with torque or 0x000F
// goes out; requestEnable() is refused while the cause persists, and after the
// cause is gone nothing re-enables until an explicit requestEnable(), which does.
// The measured figures are printed as a table (and recorded as test properties).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "exo_rig.hpp"
#include "hc/rt/event_ring.hpp"

namespace hc::hal::test {
namespace {

constexpr double kTau = 0.5;   // N·m on every joint: every enabled RPDO carries torque
constexpr long kWarmup = 100;  // torque cycles before the fault
constexpr long kAfter = 60;    // cycles checked after the safe state

struct FaultCase {
  const char* name;
  const char* detection;  // how the driver sees it
  const char* bound;      // how k is computed
  SafeReason reason;
  std::size_t faulty;  // the drive it concerns (the reported one), or 0
  // at the start of cycle F (before its receive())
  std::function<void(ExoRig&, long F)> inject;
  // the torque of cycle c
  std::function<double(long c, long F, std::size_t drive)> tau = [](long, long, std::size_t) {
    return kTau;
  };
  // k, from the configuration and the sniffer's log
  std::function<long(const ExoRig&, long F)> expected;
  bool cause_persists;  // requestEnable() must be refused right after the latch
  // takes the cause away (after the checks); then `settle` cycles
  std::function<void(ExoRig&)> clear = [](ExoRig&) {};
  long settle = 30;
  RigOptions options = {};
};

// gtest prints a parameter by name, not as bytes
void PrintTo(const FaultCase& c, std::ostream* os) { *os << c.name; }

std::vector<FaultCase> cases() {
  std::vector<FaultCase> v;
  {
    FaultCase c;
    c.name = "heartbeat_loss";
    c.detection = "no heartbeat for heartbeat_timeout_ms (receive)";
    c.bound = "cycle of the last heartbeat + timeout/period + 1";
    c.reason = SafeReason::kHeartbeatLost;
    c.faulty = 2;
    c.inject = [](ExoRig& r, long) {
      FaultInjection f;
      f.stop_heartbeat_at_ns = r.driveTime(2);
      r.drives[2]->setFaults(f);
    };
    c.expected = [](const ExoRig& r, long) {
      return r.timeoutCycle(r.lastHeartbeat(2),
                            static_cast<std::int64_t>(r.config.heartbeat_timeout_ms * 1e6));
    };
    c.cause_persists = true;
    c.clear = [](ExoRig& r) { r.drives[2]->setFaults({}); };
    c.settle = 60;  // the next heartbeat within 50 ms
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "emcy";
    c.detection = "EMCY with a non-zero error code (receive)";
    c.bound = "cycle the EMCY arrives";
    c.reason = SafeReason::kEmergency;
    c.faulty = 1;
    c.inject = [](ExoRig& r, long) {
      FaultInjection f;
      f.emcy_at_ns = r.driveTime(1);
      f.emcy_code = 0x4310;
      r.drives[1]->setFaults(f);
    };
    c.expected = [](const ExoRig& r, long F) { return r.firstEmcy(1, F); };
    c.cause_persists = true;  // the drive is in fault until a fault reset
    c.clear = [](ExoRig& r) { r.driver.requestFaultReset(); };
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "silent_drive";
    c.detection = "no TPDO for max_feedback_age_periods (receive); heartbeat later";
    c.bound = "min(last TPDO pair + N + 1, last heartbeat + timeout/period + 1)";
    c.reason = SafeReason::kStaleFeedback;
    c.faulty = 3;
    c.inject = [](ExoRig& r, long) {
      FaultInjection f;
      f.silent_at_ns = r.driveTime(3);
      r.drives[3]->setFaults(f);
    };
    c.expected = [](const ExoRig& r, long F) {
      const long stale = r.timeoutCycle(r.lastTpdoPairBeforeGap(3, F), r.driver.maxFeedbackAgeNs());
      const long hb = r.timeoutCycle(
          r.lastHeartbeat(3), static_cast<std::int64_t>(r.config.heartbeat_timeout_ms * 1e6));
      return std::min(stale, hb);
    };
    c.cause_persists = true;
    c.clear = [](ExoRig& r) { r.drives[3]->setFaults({}); };
    c.settle = 60;
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "stale_tpdo";
    c.detection = "TPDOs 150 ms late: none for max_feedback_age_periods (receive)";
    c.bound = "cycle of the last TPDO pair in time + N + 1";
    c.reason = SafeReason::kStaleFeedback;
    c.faulty = 0;
    c.inject = [](ExoRig& r, long) {
      FaultInjection f;
      f.pdo_delay_ns = 150'000'000;
      f.pdo_delay_at_ns = r.driveTime(0);
      r.drives[0]->setFaults(f);
    };
    c.expected = [](const ExoRig& r, long F) {
      return r.timeoutCycle(r.lastTpdoPairBeforeGap(0, F), r.driver.maxFeedbackAgeNs());
    };
    c.cause_persists = true;
    c.clear = [](ExoRig& r) { r.drives[0]->setFaults({}); };
    c.settle = 200;  // the TPDOs still delayed leave within 150 ms
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "dropout_quick_stop";
    c.detection = "TPDO1 statusword leaves operation enabled unasked (receive)";
    c.bound = "cycle the TPDO1 with quick stop active arrives";
    c.reason = SafeReason::kDriveDroppedOut;
    c.faulty = 1;
    c.inject = [](ExoRig& r, long) {
      FaultInjection f;
      f.drop_out_at_ns = r.driveTime(1);
      f.drop_out_to = cia402::State::kQuickStopActive;
      r.drives[1]->setFaults(f);
    };
    c.expected = [](const ExoRig& r, long F) { return r.firstNotEnabled(1, F); };
    c.cause_persists = true;  // the driver sees quick stop active until its disable lands
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "dropout_switch_on_disabled";
    c.detection = "TPDO1 statusword leaves operation enabled unasked (receive)";
    c.bound = "cycle the TPDO1 with switch on disabled arrives";
    c.reason = SafeReason::kDriveDroppedOut;
    c.faulty = 2;
    c.inject = [](ExoRig& r, long) {
      FaultInjection f;
      f.drop_out_at_ns = r.driveTime(2);
      f.drop_out_to = cia402::State::kSwitchOnDisabled;
      r.drives[2]->setFaults(f);
    };
    c.expected = [](const ExoRig& r, long F) { return r.firstNotEnabled(2, F); };
    c.cause_persists = false;  // nothing the driver can see persists: enable is explicit
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "nan_torque";
    c.detection = "non-finite command (send)";
    c.bound = "cycle F of the command";
    c.reason = SafeReason::kNonFiniteCommand;
    c.inject = [](ExoRig&, long) {};
    c.tau = [](long cyc, long F, std::size_t i) {
      return cyc == F && i == 1 ? std::numeric_limits<double>::quiet_NaN() : kTau;
    };
    c.expected = [](const ExoRig&, long F) { return F; };
    c.cause_persists = false;
    v.push_back(c);
  }
  {
    FaultCase c;
    c.name = "request_safe_state";
    c.detection = "requestSafeState() (the deadline monitor)";
    c.bound = "cycle F of the request";
    c.reason = SafeReason::kRequested;
    c.inject = [](ExoRig& r, long) { r.driver.requestSafeState(SafeReason::kRequested, r.now()); };
    c.expected = [](const ExoRig&, long F) { return F; };
    c.cause_persists = false;
    v.push_back(c);
  }
  return v;
}

void printRow(const FaultCase& c, long F, long k, long m, const ExoRig& r) {
  const double ms = static_cast<double>(r.log[static_cast<std::size_t>(m)].t_ns -
                                        r.log[static_cast<std::size_t>(F)].t_ns) *
                    1e-6;
  std::printf("| %-27s | %-62s | %-30s | k = F%+-4ld | F%+-4ld | %ld | %6.1f ms |\n", c.name,
              c.detection, safeReasonName(c.reason), k - F, m - F, m - k, ms);
  ::testing::Test::RecordProperty(std::string(c.name) + "_delay_cycles", std::to_string(m - k));
  ::testing::Test::RecordProperty(std::string(c.name) + "_fault_to_safe_ms", std::to_string(ms));
}

void checkNothingOut(const ExoRig& r, long from, long to, const char* what) {
  for (long c = from; c < to; ++c) {
    EXPECT_FALSE(r.log[static_cast<std::size_t>(c)].anyTorqueOrEnable(r.n()))
        << what << ": cycle " << c << " has torque or enable operation on the bus";
  }
}

class FaultMatrix : public ::testing::TestWithParam<FaultCase> {};

TEST_P(FaultMatrix, SafeOnTheBusWithinOneCycleOfTheBoundAndNothingReEnables) {
  const FaultCase& fc = GetParam();
  ExoRig r(fc.options);
  r.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(r.enableAll());
  const long T0 = r.next();  // the first torque cycle
  for (long k = 0; k < kWarmup; ++k) ASSERT_TRUE(r.cycle(kTau).isOk());
  ASSERT_FALSE(r.driver.inSafeState()) << r.driver.describeSafeState();

  // the fault at cycle F; cycle until the driver latches (at most 400 cycles: the
  // slowest bound, a heartbeat timeout, is < 260)
  const long F = r.next();
  fc.inject(r, F);
  std::array<double, kMaxDrives> tau{};
  bool refusal_checked = false;
  for (long k = 0; k < 400 && r.next() < F + 400; ++k) {
    const long c = r.next();
    for (std::size_t i = 0; i < r.n(); ++i) tau[i] = fc.tau(c, F, i);
    (void)r.cycle(std::span<const double>(tau.data(), r.n()));
    if (r.driver.inSafeState() && !refusal_checked) {
      refusal_checked = true;
      if (fc.cause_persists) {
        // right after the latch the cause is still there: refused, nothing changes
        EXPECT_FALSE(r.driver.requestEnable(r.now()).isOk()) << fc.name;
        EXPECT_TRUE(r.driver.inSafeState());
      }
    }
    if (r.driver.inSafeState() && c > F + 2 && r.firstSafe(T0) >= 0) break;
  }
  ASSERT_TRUE(r.driver.inSafeState()) << fc.name << ": no safe state within 400 cycles";
  EXPECT_EQ(r.driver.safeReason(), fc.reason)
      << fc.name << ": " << safeReasonName(r.driver.safeReason());
  if (fc.reason != SafeReason::kNonFiniteCommand && fc.reason != SafeReason::kRequested) {
    EXPECT_EQ(r.driver.safeDrive(), fc.faulty) << r.driver.describeSafeState();
  }
  const long k = fc.expected(r, F);
  ASSERT_GE(k, F) << fc.name << ": the bound could not be computed from the bus log";
  const long m = r.firstSafe(T0);
  ASSERT_GE(m, 0) << fc.name << ": no cycle with torque 0 and quick stop on the bus";
  EXPECT_GE(m, k) << fc.name << ": safe frames before the bound (an early trip)";
  EXPECT_LE(m, k + 1) << fc.name << ": torque 0 + quick stop later than k + 1";
  // before m: every drive enabled with torque (no partial stop, no early trip)
  for (long c = T0; c < m; ++c) {
    const CycleLog& l = r.log[static_cast<std::size_t>(c)];
    for (std::size_t i = 0; i < r.n(); ++i) {
      if (fc.reason == SafeReason::kNonFiniteCommand && c == F) continue;
      EXPECT_EQ(l.rpdo[i].cw, cia402::kCwEnableOperation) << fc.name << " cycle " << c;
      EXPECT_NE(l.rpdo[i].torque, 0) << fc.name << " cycle " << c << " drive " << i;
    }
  }
  std::printf("%s: %s\n", fc.name, r.driver.describeSafeState().c_str());
  printRow(fc, F, k, m, r);

  // nothing re-enables: kAfter more cycles asking for torque
  for (long c = 0; c < kAfter; ++c) (void)r.cycle(kTau);
  if (fc.cause_persists && fc.reason != SafeReason::kDriveDroppedOut) {
    EXPECT_FALSE(r.driver.requestEnable(r.now()).isOk()) << fc.name << ": cause still there";
  }
  // the cause goes; still nothing re-enables by itself
  fc.clear(r);
  for (long c = 0; c < fc.settle; ++c) (void)r.cycle(kTau);
  EXPECT_TRUE(r.driver.inSafeState()) << fc.name << ": left the safe state by itself";
  const long before_request = r.next();
  checkNothingOut(r, m, before_request, fc.name);
  for (std::size_t i = 0; i < r.n(); ++i) {
    EXPECT_EQ(r.drives[i]->motorTorqueNm(), 0.0) << fc.name << " drive " << i;
  }
  // an explicit request re-enables: the frames show it (the check above can fail)
  const Status s = r.driver.requestEnable(r.now());
  ASSERT_TRUE(s.isOk()) << fc.name << ": " << s.what();
  bool enabled = false;
  for (int c = 0; c < 10 && !enabled; ++c) {
    (void)r.cycle(kTau);
    enabled = r.driver.allEnabled();
  }
  ASSERT_TRUE(enabled) << fc.name;
  for (int c = 0; c < 5; ++c) (void)r.cycle(kTau);
  EXPECT_FALSE(r.driver.inSafeState()) << r.driver.describeSafeState();
  EXPECT_TRUE(r.log.back().anyTorqueOrEnable(r.n())) << fc.name;
  EXPECT_NE(r.log.back().rpdo[0].torque, 0) << fc.name;
}

INSTANTIATE_TEST_SUITE_P(Classes, FaultMatrix, ::testing::ValuesIn(cases()),
                         [](const ::testing::TestParamInfo<FaultCase>& p) {
                           return std::string(p.param.name);
                         });

// Bus-off: nothing can leave the master while its controller is off the bus, so
// the frame check is on the first RPDOs after recovery (they must be safe: cycle
// R of the recovery or R + 1); while off, the sniffer sees no RPDO at all and
// requestEnable() is refused. The driver latches it in cycle F (its receive()).
TEST(FaultMatrixBusOff, NoFrameWhileOffAndTheFirstAfterRecoveryAreSafe) {
  ExoRig r;
  r.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(r.enableAll());
  const long T0 = r.next();
  for (long k = 0; k < kWarmup; ++k) ASSERT_TRUE(r.cycle(kTau).isOk());
  const long F = r.next();
  r.master->forceBusOff();
  (void)r.cycle(kTau);
  EXPECT_EQ(r.driver.safeReason(), SafeReason::kBusOff);
  EXPECT_EQ(r.driver.safeSinceNs(), r.log[static_cast<std::size_t>(F)].t_ns) << "latched in F";
  for (int k = 0; k < 29; ++k) (void)r.cycle(kTau);
  const Status refused = r.driver.requestEnable(r.now());
  EXPECT_FALSE(refused.isOk()) << "enable accepted while bus-off";
  EXPECT_NE(std::string(refused.what()).find("bus-off"), std::string::npos) << refused.what();
  const long R = r.next();
  for (long c = F; c < R; ++c) {
    EXPECT_FALSE(r.log[static_cast<std::size_t>(c)].anyRpdo(r.n())) << "an RPDO left while off";
  }
  r.master->recover();
  for (long c = 0; c < kAfter; ++c) (void)r.cycle(kTau);
  const long k = R;  // the first cycle frames can leave again
  const long m = r.firstSafe(T0);
  ASSERT_GE(m, 0);
  EXPECT_GE(m, k);
  EXPECT_LE(m, k + 1);
  // the first RPDOs after the recovery are the safe ones: none with torque before
  long first_after = -1;
  for (long c = R; c < r.next() && first_after < 0; ++c) {
    if (r.log[static_cast<std::size_t>(c)].anyRpdo(r.n())) first_after = c;
  }
  EXPECT_EQ(first_after, m) << "the first frames after recovery were not the safe ones";
  checkNothingOut(r, F, r.next(), "bus_off");
  std::printf("bus_off: %s\n", r.driver.describeSafeState().c_str());
  std::printf(
      "| %-27s | %-62s | %-30s | k = R(F%+-3ld) | F%+-4ld | %ld | latched in F; no frame "
      "while off |\n",
      "bus_off", "bus state bus-off after receive(); sends fail while off", "bus_off", R - F, m - F,
      m - k);
  ::testing::Test::RecordProperty("bus_off_delay_cycles", std::to_string(m - k));
  // after recovery: enable is explicit
  EXPECT_TRUE(r.driver.inSafeState());
  ASSERT_TRUE(r.driver.requestEnable(r.now()).isOk());
  bool enabled = false;
  for (int c = 0; c < 10 && !enabled; ++c) {
    (void)r.cycle(kTau);
    enabled = r.driver.allEnabled();
  }
  EXPECT_TRUE(enabled);
}

// requestEnable() while the bus is off is refused even with no safe state
// latched yet (the bus went off between two cycles: the driver saw it in receive()).
TEST(FaultMatrixBusOff, RequestEnableRefusedWhileBusOff) {
  ExoRig r;
  r.boot();
  if (HasFatalFailure()) return;
  r.master->forceBusOff();
  r.driver.receive(*r.master, r.now());
  EXPECT_EQ(r.driver.busState(), BusState::kBusOff);
  const Status s = r.driver.requestEnable(r.now());
  EXPECT_FALSE(s.isOk());
  EXPECT_EQ(s.code(), StatusCode::kUnavailable);
  EXPECT_NE(std::string(s.what()).find("bus-off"), std::string::npos) << s.what();
  r.master->recover();
  r.driver.receive(*r.master, r.now());
  EXPECT_EQ(r.driver.busState(), BusState::kErrorActive);
  EXPECT_TRUE(r.driver.requestEnable(r.now()).isOk());
}

// ---- the cycle allocates nothing on the fault branches ----------------------------

struct AllocCase {
  const char* name;
  SafeReason reason;
  std::function<void(ExoRig&)> inject;  // inside the guarded region
};

void PrintTo(const AllocCase& c, std::ostream* os) { *os << c.name; }

class FaultBranchAllocation : public ::testing::TestWithParam<AllocCase> {};

// 1200 guarded cycles (receive + send, the fault injected at guarded cycle 500 and
// detected inside the guard), the drives pumped outside the guard.
TEST_P(FaultBranchAllocation, CycleThroughTheFaultAllocatesNothing) {
  const AllocCase& ac = GetParam();
  ExoRig r;
  auto events = std::make_unique<EventRing>();
  r.driver.setEvents(events.get());
  r.logging = false;
  r.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(r.enableAll());
  for (int k = 0; k < 20; ++k) (void)r.cycle(kTau);  // warm-up
  std::array<double, 4> tau = {kTau, kTau, kTau, kTau};
  std::uint64_t allocs = 0, frees = 0;
  long latched_at = -1;
  for (long k = 0; k < 1200; ++k) {
    {
      ::hc::test::AllocGuard guard;
      if (k == 500) ac.inject(r);
      r.driver.receive(*r.master, r.now());
      (void)r.driver.send(*r.master, tau, r.now());
      allocs += guard.allocations();
      frees += guard.frees();
    }
    if (latched_at < 0 && r.driver.inSafeState()) latched_at = k;
    r.drainSniffer(nullptr);
    r.bus->advance(kPeriod / 2);
    r.pump();
    r.bus->advance(kPeriod / 2);
    r.pump();
  }
  EXPECT_EQ(allocs, 0u) << ac.name;
  EXPECT_EQ(frees, 0u) << ac.name;
  ASSERT_GE(latched_at, 500) << ac.name << ": latched before the fault";
  EXPECT_LT(latched_at, 1200 - 500) << ac.name << ": the fault branch ran too late to count";
  EXPECT_EQ(r.driver.safeReason(), ac.reason) << safeReasonName(r.driver.safeReason());
  Event e;
  bool pushed = false;
  while (events->pop(e)) pushed = pushed || e.code == EventCode::kHalSafeState;
  EXPECT_TRUE(pushed) << "the safe state's event";
}

std::vector<AllocCase> allocCases() {
  return {
      {"emcy", SafeReason::kEmergency,
       [](ExoRig& r) {
         FaultInjection f;
         f.emcy_at_ns = r.driveTime(1);
         r.drives[1]->setFaults(f);
       }},
      {"heartbeat_loss", SafeReason::kHeartbeatLost,
       [](ExoRig& r) {
         FaultInjection f;
         f.stop_heartbeat_at_ns = r.driveTime(2);
         r.drives[2]->setFaults(f);
       }},
      {"bus_off", SafeReason::kBusOff, [](ExoRig& r) { r.master->forceBusOff(); }},
      {"dropout", SafeReason::kDriveDroppedOut,
       [](ExoRig& r) {
         FaultInjection f;
         f.drop_out_at_ns = r.driveTime(3);
         f.drop_out_to = cia402::State::kQuickStopActive;
         r.drives[3]->setFaults(f);
       }},
      {"stale_feedback", SafeReason::kStaleFeedback,
       [](ExoRig& r) {
         FaultInjection f;
         f.pdo_delay_ns = 150'000'000;
         f.pdo_delay_at_ns = r.driveTime(0);
         r.drives[0]->setFaults(f);
       }},
  };
}

INSTANTIATE_TEST_SUITE_P(Branches, FaultBranchAllocation, ::testing::ValuesIn(allocCases()),
                         [](const ::testing::TestParamInfo<AllocCase>& p) {
                           return std::string(p.param.name);
                         });

}  // namespace
}  // namespace hc::hal::test
