// The drives stop by themselves when the master dies. 4 simulated CiA 402 drives
// on the in-process virtual bus, booted and enabled by the exo driver with a
// torque on every joint; then the master stops: it crashes (no more send()), its
// controller goes bus-off (its frames stop while its loop runs on), or only its
// heartbeat stops reaching the drives (SYNC and RPDOs with torque go on). Judged
// from the drives' side, at every tick of the drives: each one's applied motor
// torque (VirtualDrive::motorTorqueNm) is 0, in quick stop, more than the consumer
// time after the master's last heartbeat reached it and within that time plus
// one drive tick (half a period here), never before the master stopped; its EMCY
// 0x8130 and its heartbeat (pre-operational) or TPDO1 state are on the bus. The
// baseline, side by side: with the watch turned off (master_heartbeat_ms = 0)
// the same drives keep the last torque. Also: the master's heartbeat on the bus
// at its period, the boot's SDO writes (and a drive that refuses them), create()'s
// checks and the bus budget, no allocation in the cycle that produces the
// heartbeat, and that nothing re-enables after the master comes back without a
// new boot and an explicit requestEnable().
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "exo_rig.hpp"
#include "hc/hal/bus_load.hpp"
#include "hc/rt/event_ring.hpp"

namespace hc::hal::test {
namespace {

constexpr double kTau = 0.5;                 // N·m on every joint
constexpr std::int64_t kTick = kPeriod / 2;  // the rig's drives tick every half period
constexpr std::int64_t kMs = 1'000'000;

/// The drives' side, noted at every pump: the first time each one's motor torque
/// is 0, when its consumer had last heard the master then, and its state.
struct Watch {
  std::array<std::int64_t, kMaxDrives> stop_ns{};
  std::array<std::int64_t, kMaxDrives> heard_ns{};
  std::array<cia402::State, kMaxDrives> state_at_stop{};
  std::array<double, kMaxDrives> torque_nm{};  ///< at the latest pump
  bool all(std::size_t n) const {
    for (std::size_t i = 0; i < n; ++i) {
      if (stop_ns[i] == 0) return false;
    }
    return true;
  }
};

void arm(ExoRig& r, Watch& w) {
  r.on_pump = [&r, &w](std::int64_t t) {
    for (std::size_t i = 0; i < r.n(); ++i) {
      const VirtualDrive& d = *r.drives[i];
      w.torque_nm[i] = d.motorTorqueNm();
      if (w.stop_ns[i] == 0 && d.motorTorqueNm() == 0.0) {
        w.stop_ns[i] = t;
        w.heard_ns[i] = d.consumerLastHeardNs(0);
        w.state_at_stop[i] = d.driveState();
      }
    }
  };
}

/// Boot, enable, torque on every joint; the watch is armed once every drive
/// applies it, then `cycles` more torque cycles.
void startTorque(ExoRig& r, Watch& w, long cycles) {
  r.boot();
  if (::testing::Test::HasFatalFailure()) return;
  ASSERT_TRUE(r.enableAll());
  for (int k = 0; k < 2; ++k) ASSERT_TRUE(r.cycle(kTau).isOk());
  for (std::size_t i = 0; i < r.n(); ++i) {
    ASSERT_GT(r.drives[i]->motorTorqueNm(), 0.0) << "drive " << i << " applies no torque";
  }
  arm(r, w);
  for (long k = 0; k < cycles; ++k) ASSERT_TRUE(r.cycle(kTau).isOk());
  ASSERT_FALSE(r.driver.inSafeState()) << r.driver.describeSafeState();
  for (std::size_t i = 0; i < r.n(); ++i) {
    ASSERT_EQ(w.stop_ns[i], 0) << "drive " << i << " stopped while the master ran";
  }
}

std::int64_t consumerNs(const ExoRig& r) {
  return static_cast<std::int64_t>(r.config.consumer_timeout_ms) * kMs;
}

/// The bus time of the master's last heartbeat in the log (0 if none: then the
/// checks that use it fail).
std::int64_t lastHeartbeatNs(const ExoRig& r) {
  const long c = r.lastMasterHeartbeat();
  EXPECT_GE(c, 0) << "no heartbeat of the master on the bus";
  return c < 0 ? 0 : r.log[static_cast<std::size_t>(c)].t_ns;
}

/// The first logged cycle >= from with drive i's EMCY `code`, or -1.
long emcyCycle(const ExoRig& r, std::size_t i, long from, std::uint16_t code) {
  for (long c = from; c < r.next(); ++c) {
    if (r.log[static_cast<std::size_t>(c)].emcy[i] == code) return c;
  }
  return -1;
}

/// Every drive stopped by itself: torque 0 in quick stop, more than T after the
/// master's last heartbeat reached it, within T + one drive tick; from the bus:
/// within T + a period of that heartbeat's cycle (it reaches the drives half a
/// period after it left); never before t_master_stopped; its EMCY 0x8130 on the bus.
void expectStoppedByTheConsumer(const ExoRig& r, const Watch& w, std::int64_t t_master_stopped,
                                std::int64_t t_last_heartbeat_on_bus, const char* what) {
  const std::int64_t T = consumerNs(r);
  for (std::size_t i = 0; i < r.n(); ++i) {
    ASSERT_NE(w.stop_ns[i], 0) << what << ": drive " << i << " never stopped";
    EXPECT_GT(w.stop_ns[i], t_master_stopped) << what << ": drive " << i << " stopped early";
    EXPECT_EQ(w.heard_ns[i], r.last_master_heartbeat_to_drives_ns) << what << " " << i;
    EXPECT_GT(w.stop_ns[i] - w.heard_ns[i], T) << what << ": drive " << i;
    EXPECT_LE(w.stop_ns[i] - w.heard_ns[i], T + kTick) << what << ": drive " << i;
    EXPECT_GT(w.stop_ns[i] - t_last_heartbeat_on_bus, T) << what << ": drive " << i;
    EXPECT_LE(w.stop_ns[i] - t_last_heartbeat_on_bus, T + kPeriod) << what << ": drive " << i;
    EXPECT_EQ(w.state_at_stop[i], cia402::State::kQuickStopActive) << what << ": drive " << i;
    const long first_cycle = static_cast<long>((t_master_stopped - r.log[0].t_ns) / kPeriod);
    EXPECT_GE(emcyCycle(r, i, first_cycle, canopen::kEmcyHeartbeatError), 0)
        << what << ": no EMCY 0x8130 of drive " << i << " on the bus";
    EXPECT_EQ(r.drives[i]->counters().heartbeat_events, 1u) << what << ": drive " << i;
  }
}

void printStops(const char* what, const ExoRig& r, const Watch& w, std::int64_t t_stopped,
                std::int64_t t_hb) {
  std::int64_t lo = INT64_MAX, hi = 0;
  for (std::size_t i = 0; i < r.n(); ++i) {
    lo = std::min(lo, w.stop_ns[i] - t_stopped);
    hi = std::max(hi, w.stop_ns[i] - t_stopped);
  }
  std::printf(
      "| %-34s | heartbeat %2u ms, consumer %3u ms | last heartbeat %5.1f ms before | drives "
      "torque 0 after %5.1f .. %5.1f ms | %5.1f ms after that heartbeat |\n",
      what, r.config.master_heartbeat_ms, r.config.consumer_timeout_ms,
      static_cast<double>(t_stopped - t_hb) * 1e-6, static_cast<double>(lo) * 1e-6,
      static_cast<double>(hi) * 1e-6, static_cast<double>(w.stop_ns[0] - t_hb) * 1e-6);
  ::testing::Test::RecordProperty(std::string(what) + "_stop_after_ms_max",
                                  std::to_string(static_cast<double>(hi) * 1e-6));
}

// ---- the master crashes: no more receive()/send() ---------------------------------------

class MasterCrash : public ::testing::TestWithParam<long> {};

// The crash comes `GetParam()` cycles after a heartbeat (0..9 of the 10-cycle
// period): the drives stop T (+ a tick) after that heartbeat reached them, so
// T - phase .. T + 1 ms after the crash.
TEST_P(MasterCrash, DrivesQuickStopWithinTheConsumerTime) {
  const long phase = GetParam();
  ExoRig r;
  Watch w;
  startTorque(r, w, 100);
  if (HasFatalFailure()) return;
  ASSERT_GE(r.lastMasterHeartbeat(), 0) << "no heartbeat of the master on the bus";
  for (int k = 0; k < 20 && r.next() - 1 - r.lastMasterHeartbeat() != phase; ++k) {
    ASSERT_TRUE(r.cycle(kTau).isOk());
  }
  ASSERT_EQ(r.next() - 1 - r.lastMasterHeartbeat(), phase);
  const std::int64_t t_crash = r.now();  // the first cycle the master does not run
  const std::int64_t t_hb = lastHeartbeatNs(r);
  for (int k = 0; k < 200; ++k) r.drivesOnly();
  expectStoppedByTheConsumer(r, w, t_crash, t_hb, "crash");
  for (std::size_t i = 0; i < r.n(); ++i) {
    EXPECT_EQ(r.drives[i]->driveState(), cia402::State::kSwitchOnDisabled) << i;
    EXPECT_EQ(r.drives[i]->nmtState(), canopen::NmtState::kPreOperational) << i;
    EXPECT_EQ(r.drives[i]->motorTorqueNm(), 0.0) << i;
    // CiA 301 1029h: pre-operational, as their heartbeats on the bus say
    bool pre_op = false;
    for (long c = 0; c < r.next(); ++c) {
      const CycleLog& l = r.log[static_cast<std::size_t>(c)];
      pre_op =
          pre_op || (l.heartbeat[i] && l.heartbeat_state[i] == canopen::NmtState::kPreOperational &&
                     l.t_ns > t_crash);
    }
    EXPECT_TRUE(pre_op) << "drive " << i << ": no pre-operational heartbeat after the event";
  }
  char what[64];
  std::snprintf(what, sizeof what, "crash %ld cycles after a heartbeat", phase);
  printStops(what, r, w, t_crash, t_hb);
}

INSTANTIATE_TEST_SUITE_P(Phases, MasterCrash, ::testing::Values(0L, 1L, 5L, 9L));

// The same crash with and without the watch: with it the drives stop within the
// consumer time; without it (master_heartbeat_ms = 0, the documented opt-out)
// they keep applying the last torque for as long as anyone looks (1 s here).
TEST(MasterLoss, SideBySideTheOptOutKeepsTheLastTorque) {
  RigOptions off;
  off.master_heartbeat_ms = 0;
  ExoRig watched, blind(off);
  Watch ww, wb;
  startTorque(watched, ww, 105);
  if (HasFatalFailure()) return;
  startTorque(blind, wb, 105);
  if (HasFatalFailure()) return;
  std::array<double, kMaxDrives> before{};
  for (std::size_t i = 0; i < blind.n(); ++i) before[i] = blind.drives[i]->motorTorqueNm();
  const std::int64_t t_crash = watched.now();  // each rig's own (their boots differ)
  const std::int64_t t_crash_blind = blind.now();
  const std::int64_t t_hb = lastHeartbeatNs(watched);
  for (int k = 0; k < 1000; ++k) {
    watched.drivesOnly();
    blind.drivesOnly();
  }
  expectStoppedByTheConsumer(watched, ww, t_crash, t_hb, "crash (watched)");
  EXPECT_EQ(blind.lastMasterHeartbeat(), -1) << "the opt-out produces no heartbeat";
  EXPECT_GE(blind.now() - t_crash_blind, 1000 * kPeriod);
  for (std::size_t i = 0; i < blind.n(); ++i) {
    EXPECT_EQ(blind.drives[i]->consumerEntry(0), 0u) << "0x1016 written despite the opt-out";
    EXPECT_EQ(wb.stop_ns[i], 0) << "drive " << i << " stopped without a watch: the test's "
                                << "stop is not the consumer's";
    EXPECT_EQ(blind.drives[i]->driveState(), cia402::State::kOperationEnabled) << i;
    EXPECT_EQ(blind.drives[i]->motorTorqueNm(), before[i]) << i;
    EXPECT_GT(blind.drives[i]->motorTorqueNm(), 0.0) << i;
    EXPECT_EQ(blind.firstEmcy(i, 0), -1) << i;
  }
  printStops("crash, drives watch the master", watched, ww, t_crash, t_hb);
  std::printf(
      "| %-34s | master_heartbeat_ms = 0 (opt-out)          | drives still apply %.2f N*m "
      "1000 ms after the crash |\n",
      "crash, no watch (baseline)", blind.drives[0]->motorTorqueNm());
}

// ---- the master's controller goes bus-off: its loop runs, its frames stop ------------------

TEST(MasterLoss, BusOffDrivesStopWhileTheMasterCannotTellThem) {
  RigOptions off;
  off.master_heartbeat_ms = 0;
  ExoRig watched, blind(off);
  Watch ww, wb;
  startTorque(watched, ww, 103);
  if (HasFatalFailure()) return;
  startTorque(blind, wb, 103);
  if (HasFatalFailure()) return;
  const std::int64_t t_off = watched.now();
  const std::int64_t t_hb = lastHeartbeatNs(watched);
  watched.master->forceBusOff();
  blind.master->forceBusOff();
  for (int k = 0; k < 300; ++k) {
    (void)watched.cycle(kTau);
    (void)blind.cycle(kTau);
  }
  // the master saw it (and latched), but none of its frames left
  EXPECT_EQ(watched.driver.safeReason(), SafeReason::kBusOff);
  const long F = static_cast<long>((t_off - watched.log[0].t_ns) / kPeriod);
  for (long c = F; c < watched.next(); ++c) {
    EXPECT_FALSE(watched.log[static_cast<std::size_t>(c)].anyRpdo(watched.n())) << c;
    EXPECT_FALSE(watched.log[static_cast<std::size_t>(c)].master_heartbeat) << c;
  }
  expectStoppedByTheConsumer(watched, ww, t_off, t_hb, "bus-off");
  for (std::size_t i = 0; i < blind.n(); ++i) {
    EXPECT_EQ(wb.stop_ns[i], 0) << "drive " << i;
    EXPECT_EQ(blind.drives[i]->driveState(), cia402::State::kOperationEnabled) << i;
    EXPECT_GT(blind.drives[i]->motorTorqueNm(), 0.0) << i;
  }
  printStops("master bus-off", watched, ww, t_off, t_hb);
  std::printf("| %-34s | master_heartbeat_ms = 0 | drives still apply %.2f N*m 300 ms on |\n",
              "master bus-off, no watch (baseline)", blind.drives[0]->motorTorqueNm());
}

// ---- only the heartbeat stops: SYNC and RPDOs with torque go on -----------------------------

struct HeartbeatOnlyCase {
  const char* name;
  std::uint8_t error_behavior;  // the drives' 0x1029:01
};
void PrintTo(const HeartbeatOnlyCase& c, std::ostream* os) { *os << c.name; }

class HeartbeatOnlyLost : public ::testing::TestWithParam<HeartbeatOnlyCase> {};

// The heartbeat is the liveness signal: a master that still sends SYNC and torque
// RPDOs but whose heartbeat no longer reaches the drives trips them. They stop by
// themselves first; the master learns it from their EMCY 0x8130 and latches.
TEST_P(HeartbeatOnlyLost, DrivesStopThoughSyncAndTorqueRpdosGoOn) {
  const HeartbeatOnlyCase& hc = GetParam();
  RigOptions o;
  o.drive_setup = [&hc](VirtualDriveConfig& d, int) { d.error_behavior = hc.error_behavior; };
  ExoRig r(o);
  Watch w;
  startTorque(r, w, 104);
  if (HasFatalFailure()) return;
  const std::int64_t t_lost = r.now();
  const std::int64_t t_hb = lastHeartbeatNs(r);
  const std::uint32_t hb_id = canopen::kHeartbeatBase + r.config.master_node_id;
  r.drop_to_drives = [hb_id](const CanFrame& f) { return f.id == hb_id; };
  const long L = r.next();
  for (int k = 0; k < 200; ++k) (void)r.cycle(kTau);
  expectStoppedByTheConsumer(r, w, t_lost, t_hb, hc.name);
  // the master went on: heartbeats (lost to the drives), SYNCs and torque RPDOs,
  // until the EMCY of the drives' own stop reached it
  const long m = r.firstSafe(L);
  ASSERT_GT(m, L);
  for (long c = L; c < m; ++c) {
    const CycleLog& l = r.log[static_cast<std::size_t>(c)];
    EXPECT_TRUE(l.sync) << c;
    EXPECT_TRUE(l.anyTorqueOrEnable(r.n())) << c;
  }
  long on_bus = 0;
  for (long c = L; c < r.next(); ++c) on_bus += r.log[static_cast<std::size_t>(c)].master_heartbeat;
  EXPECT_GE(on_bus, 19) << "the master's heartbeat went on on the bus";
  for (std::size_t i = 0; i < r.n(); ++i) {
    EXPECT_LE(w.stop_ns[i], r.log[static_cast<std::size_t>(m)].t_ns)
        << "drive " << i << " stopped by the master's RPDOs, not by itself";
  }
  EXPECT_EQ(r.driver.safeReason(), SafeReason::kEmergency) << r.driver.describeSafeState();
  const std::string why = r.driver.describeSafeState();
  EXPECT_NE(why.find("0x8130"), std::string::npos) << why;
  EXPECT_NE(why.find("no heartbeat of the master"), std::string::npos) << why;
  // the EMCY reaches the master in the cycle after the drives' stop: it latches there
  const long e = emcyCycle(r, 0, L, canopen::kEmcyHeartbeatError);
  ASSERT_GE(e, 0);
  EXPECT_GE(m, e);
  EXPECT_LE(m, e + 1);
  if (hc.error_behavior == 1) {
    // still operational: their TPDO1 tells the quick stop they made themselves
    for (std::size_t i = 0; i < r.n(); ++i) {
      const long off = r.firstNotEnabled(i, L);
      ASSERT_GE(off, 0) << i;
      EXPECT_EQ(r.log[static_cast<std::size_t>(off)].tpdo1_state[i],
                cia402::State::kQuickStopActive)
          << i;
      EXPECT_EQ(r.drives[i]->nmtState(), canopen::NmtState::kOperational) << i;
    }
  } else {
    for (std::size_t i = 0; i < r.n(); ++i) {
      EXPECT_EQ(r.drives[i]->nmtState(), canopen::NmtState::kPreOperational) << i;
    }
  }
  std::printf("%s: %s\n", hc.name, why.c_str());
  printStops(hc.name, r, w, t_lost, t_hb);
}

INSTANTIATE_TEST_SUITE_P(ErrorBehaviour, HeartbeatOnlyLost,
                         ::testing::Values(HeartbeatOnlyCase{"heartbeat_lost_pre_operational", 0},
                                           HeartbeatOnlyCase{"heartbeat_lost_stay_operational", 1}),
                         [](const ::testing::TestParamInfo<HeartbeatOnlyCase>& p) {
                           return std::string(p.param.name);
                         });

// ---- the heartbeat on the bus ---------------------------------------------------------------

struct PeriodCase {
  double cycle_hz;
  std::uint16_t heartbeat_ms;
};
void PrintTo(const PeriodCase& c, std::ostream* os) {
  *os << c.cycle_hz << " Hz, " << c.heartbeat_ms << " ms";
}

class HeartbeatPeriod : public ::testing::TestWithParam<PeriodCase> {};

// From the first send() after boot, one heartbeat of the master (0x77F, state
// operational) per period on a grid: every interval within one cycle period of
// it, the average the period. It goes on in the safe state (the master is alive).
TEST_P(HeartbeatPeriod, OnTheBusAtTheConfiguredPeriod) {
  const PeriodCase pc = GetParam();
  RigOptions o;
  o.master_heartbeat_ms = pc.heartbeat_ms;
  o.consumer_timeout_ms = static_cast<std::uint16_t>(5 * pc.heartbeat_ms);
  ExoRig r(o);
  r.config.cycle_hz = pc.cycle_hz;
  auto d = ExoDriver::create(r.config);
  ASSERT_TRUE(d) << d.error().message;
  r.driver = std::move(*d);
  r.boot();
  if (HasFatalFailure()) return;
  const auto period = static_cast<std::int64_t>(1e9 / pc.cycle_hz + 0.5);
  std::vector<std::int64_t> at;
  std::array<double, 4> tau{};
  std::int64_t first_send = -1;
  for (int k = 0; k < 2000; ++k) {
    const std::int64_t t = r.bus->now();
    r.driver.receive(*r.master, t);
    (void)r.driver.send(*r.master, std::span<const double>(tau.data(), r.n()), t);
    if (first_send < 0) first_send = t;
    if (k == 1000) r.driver.requestSafeState(SafeReason::kRequested, t);
    while (true) {
      const std::size_t got = r.sniff.port->receive(r.sniff.frames);
      for (std::size_t i = 0; i < got; ++i) {
        const CanFrame& f = r.sniff.frames[i];
        if (f.id == canopen::kHeartbeatBase + r.config.master_node_id) {
          ASSERT_EQ(f.len, 1);
          EXPECT_EQ(f.data[0], 0x05) << "state operational";
          at.push_back(f.t_ns);
        }
      }
      if (got < r.sniff.frames.size()) break;
    }
    r.bus->advance(period);
    r.pump();
  }
  ASSERT_GE(at.size(), 2u);
  EXPECT_EQ(at.front(), first_send) << "the first heartbeat with the first send()";
  const std::int64_t P = std::int64_t{pc.heartbeat_ms} * kMs;
  std::int64_t lo = INT64_MAX, hi = 0;
  for (std::size_t k = 1; k < at.size(); ++k) {
    const std::int64_t dt = at[k] - at[k - 1];
    lo = std::min(lo, dt);
    hi = std::max(hi, dt);
    EXPECT_GT(dt, P - period) << k;
    EXPECT_LT(dt, P + period) << k;
  }
  const double mean =
      static_cast<double>(at.back() - at.front()) / static_cast<double>(at.size() - 1);
  EXPECT_NEAR(mean, static_cast<double>(P),
              static_cast<double>(period) / static_cast<double>(at.size() - 1) + 1.0);
  const std::int64_t span = 2000 * period;
  EXPECT_NEAR(static_cast<double>(at.size()), static_cast<double>(span) / static_cast<double>(P),
              1.0);
  EXPECT_EQ(r.driver.masterHeartbeats(), at.size());
  EXPECT_TRUE(r.driver.inSafeState());
  std::printf(
      "cycle %.0f Hz, heartbeat %u ms: %zu heartbeats, intervals %.3f .. %.3f ms, mean %.4f ms\n",
      pc.cycle_hz, pc.heartbeat_ms, at.size(), static_cast<double>(lo) * 1e-6,
      static_cast<double>(hi) * 1e-6, mean * 1e-6);
}

INSTANTIATE_TEST_SUITE_P(Rates, HeartbeatPeriod,
                         ::testing::Values(PeriodCase{1000.0, 10}, PeriodCase{1000.0, 7},
                                           PeriodCase{400.0, 10}, PeriodCase{300.0, 10},
                                           PeriodCase{4000.0, 1}));

// ---- boot ---------------------------------------------------------------------------------

Expected<void> tryBoot(ExoRig& r) {
  return r.driver.boot(
      *r.master,
      [&] {
        r.bus->advance(100'000);
        r.pump();
      },
      [&] { return r.bus->now(); });
}

// What boot wrote, read from the drives themselves.
TEST(MasterLossBoot, EachDriveWatchesTheMasterAsConfigured) {
  {
    ExoRig r;
    r.boot();
    if (HasFatalFailure()) return;
    for (std::size_t i = 0; i < r.n(); ++i) {
      EXPECT_EQ(r.drives[i]->consumerEntry(0), 0x007F0032u) << "node 127, 50 ms: drive " << i;
      EXPECT_EQ(r.drives[i]->consumerEntry(1), 0u) << i;
      EXPECT_EQ(r.drives[i]->abortConnectionOption(), 3) << i;
    }
    EXPECT_TRUE(r.driver.drivesWatchMaster());
  }
  {
    RigOptions o;
    o.consumer_timeout_ms = 80;
    o.comm_error_reaction = canopen::CommErrorReaction::kDisableVoltage;
    o.drive_setup = [](VirtualDriveConfig& d, int) { d.abort_connection_option = 0; };
    ExoRig r(o);
    r.config.master_node_id = 100;
    r.driver = ExoDriver::create(r.config).value();
    r.boot();
    if (HasFatalFailure()) return;
    for (std::size_t i = 0; i < r.n(); ++i) {
      EXPECT_EQ(r.drives[i]->consumerEntry(0), (100u << 16) | 80u) << i;
      EXPECT_EQ(r.drives[i]->abortConnectionOption(), 2) << i;
    }
  }
  {  // the opt-out writes neither object
    RigOptions o;
    o.master_heartbeat_ms = 0;
    o.drive_setup = [](VirtualDriveConfig& d, int) { d.abort_connection_option = 1; };
    ExoRig r(o);
    r.boot();
    if (HasFatalFailure()) return;
    for (std::size_t i = 0; i < r.n(); ++i) {
      EXPECT_EQ(r.drives[i]->consumerEntry(0), 0u) << i;
      EXPECT_EQ(r.drives[i]->abortConnectionOption(), 1) << i;
    }
    EXPECT_FALSE(r.driver.drivesWatchMaster());
  }
}

// A drive without a heartbeat consumer (0x1016 aborted) or without 0x6007 fails
// the boot with a message naming node, object and the abort; the opt-out boots it.
TEST(MasterLossBoot, ADriveThatRefusesTheWatchFailsTheBoot) {
  struct Case {
    const char* name;
    void (*setup)(VirtualDriveConfig&);
    const char* object;
  };
  const Case cases[] = {
      {"no 0x1016", [](VirtualDriveConfig& d) { d.heartbeat_consumer = false; }, "0x1016:01"},
      {"no 0x6007", [](VirtualDriveConfig& d) { d.abort_connection_object = false; }, "0x6007:00"},
  };
  for (const Case& c : cases) {
    for (const bool opt_out : {false, true}) {
      RigOptions o;
      if (opt_out) o.master_heartbeat_ms = 0;
      auto setup = c.setup;
      o.drive_setup = [setup](VirtualDriveConfig& d, int i) {
        if (i == 2) setup(d);
      };
      ExoRig r(o);
      const auto b = tryBoot(r);
      if (opt_out) {
        EXPECT_TRUE(b) << c.name << ": " << b.error().message;
        continue;
      }
      ASSERT_FALSE(b) << c.name << ": booted a drive that cannot watch the master";
      const std::string& m = b.error().message;
      std::printf("%s: %s\n", c.name, m.c_str());
      EXPECT_NE(m.find("node 3"), std::string::npos) << m;
      EXPECT_NE(m.find(c.object), std::string::npos) << m;
      EXPECT_NE(m.find("0x06020000"), std::string::npos) << m;
      EXPECT_NE(m.find("object does not exist"), std::string::npos) << m;
      EXPECT_NE(m.find("master"), std::string::npos) << m;
      if (c.object[3] == '1') {
        EXPECT_NE(m.find("master_heartbeat_ms = 0"), std::string::npos) << m;
        EXPECT_NE(m.find("hold their last command"), std::string::npos) << m;
      }
    }
  }
}

// ---- create() ------------------------------------------------------------------------------

TEST(MasterLossConfig, CreateChecksTheWatch) {
  const ExoDriverConfig good = ExoRig::makeConfig({});
  ASSERT_TRUE(ExoDriver::create(good));
  auto refused = [](ExoDriverConfig c, const char* needle) {
    const auto d = ExoDriver::create(c);
    ASSERT_FALSE(d) << needle;
    EXPECT_NE(d.error().message.find(needle), std::string::npos) << d.error().message;
  };
  ExoDriverConfig c = good;
  c.master_node_id = 0;
  refused(c, "master_node_id");
  c.master_node_id = 128;
  refused(c, "master_node_id");
  c.master_node_id = 3;  // a drive's
  refused(c, "the master's");
  c = good;
  c.consumer_timeout_ms = 19;  // < 2 x 10 ms
  refused(c, "consumer_timeout_ms is 19 ms, must be at least 20 ms");
  c.consumer_timeout_ms = 20;
  EXPECT_TRUE(ExoDriver::create(c));
  c = good;
  c.cycle_hz = 100.0;  // 10 ms cycles: at least 10 + 20 ms
  c.consumer_timeout_ms = 29;
  refused(c, "at least 30 ms");
  c.master_heartbeat_ms = 5;  // shorter than a cycle
  refused(c, "shorter than the cycle period");
  c = good;
  c.comm_error_reaction = static_cast<canopen::CommErrorReaction>(7);
  refused(c, "comm_error_reaction 7");
  // the opt-out does not look at the rest
  c.master_heartbeat_ms = 0;
  c.consumer_timeout_ms = 0;
  EXPECT_TRUE(ExoDriver::create(c));
}

// The budget counts the master's heartbeat: a configuration that fits without it
// can be refused with it, and says so.
TEST(MasterLossConfig, TheBusBudgetCountsTheMastersHeartbeat) {
  RigOptions one;
  one.drives = 1;
  ExoDriverConfig c = ExoRig::makeConfig(one);
  c.check_bus_load = true;
  c.bitrate = 1'000'000;
  c.cycle_hz = 1700.0;  // one drive: 380 bits per cycle (worst case), 64.6 % + its heartbeats
  c.master_heartbeat_ms = 0;
  auto base = ExoDriver::create(c);
  ASSERT_TRUE(base) << base.error().message;
  EXPECT_EQ(base->masterHeartbeatLoad(), 0.0);
  c.master_heartbeat_ms = 10;
  auto with = ExoDriver::create(c);
  ASSERT_TRUE(with) << with.error().message;
  // a 1-byte classic frame: 47 + 8 + floor((33 + 8) / 4) = 65 bits worst case = 65 µs
  EXPECT_NEAR(with->masterHeartbeatLoad(), 65e-6 / 10e-3, 1e-12);
  EXPECT_NEAR(with->busLoadWorst() - base->busLoadWorst(), 65e-6 / 10e-3, 1e-12);
  c.master_heartbeat_ms = 1;
  c.consumer_timeout_ms = 5;
  const auto refused = ExoDriver::create(c);
  ASSERT_FALSE(refused) << "fits at " << base->busLoadWorst() + 0.065;
  EXPECT_EQ(refused.error().code, StatusCode::kCapacityExceeded);
  EXPECT_NE(refused.error().message.find("master's heartbeat"), std::string::npos)
      << refused.error().message;
  std::printf("%s\n", refused.error().message.c_str());
}

// ---- the cycle allocates nothing ---------------------------------------------------------

// 1200 guarded cycles (receive + send) that produce the master's heartbeat, then
// lose it on the way to the drives (guarded cycle 600): their EMCY 0x8130 latches
// the safe state inside the guard; the drives are pumped outside it.
TEST(MasterLossAllocation, HeartbeatProductionAndItsLossAllocateNothing) {
  ExoRig r;
  auto events = std::make_unique<EventRing>();
  r.driver.setEvents(events.get());
  r.logging = false;
  r.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(r.enableAll());
  for (int k = 0; k < 20; ++k) (void)r.cycle(kTau);  // warm-up
  const std::uint32_t hb_id = canopen::kHeartbeatBase + r.config.master_node_id;
  std::array<double, 4> tau = {kTau, kTau, kTau, kTau};
  std::uint64_t allocs = 0, frees = 0;
  const std::uint64_t hb0 = r.driver.masterHeartbeats();
  std::uint64_t hb_guarded_before_loss = 0;
  long latched_at = -1;
  for (long k = 0; k < 1200; ++k) {
    if (k == 600) {
      hb_guarded_before_loss = r.driver.masterHeartbeats() - hb0;
      r.drop_to_drives = [hb_id](const CanFrame& f) { return f.id == hb_id; };
    }
    {
      ::hc::test::AllocGuard guard;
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
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_GE(hb_guarded_before_loss, 59u) << "heartbeats produced inside the guard";
  EXPECT_GE(r.driver.masterHeartbeats() - hb0, 119u);
  // the last heartbeat that reached the drives left at most a period (10 cycles)
  // before cycle 600; their EMCY comes T (50 cycles) + a tick after it
  ASSERT_GE(latched_at, 600 + 50 - 10) << "latched before the consumer time";
  EXPECT_LE(latched_at, 600 + 50 + 2);
  EXPECT_EQ(r.driver.safeReason(), SafeReason::kEmergency) << r.driver.describeSafeState();
}

// ---- the master comes back ----------------------------------------------------------------

struct ComebackCase {
  const char* name;
  canopen::CommErrorReaction reaction;
  bool new_driver;  // a restarted process (a new ExoDriver) or the same one after a freeze
};
void PrintTo(const ComebackCase& c, std::ostream* os) { *os << c.name; }

class MasterComesBack : public ::testing::TestWithParam<ComebackCase> {};

// After the drives stopped, nothing re-enables them: the master that resumes is
// refused (they left NMT operational); a new boot leaves them disabled while
// torque is asked; requestFaultReset() + requestEnable() enable them again, and
// the watch works again (a second crash stops them again).
TEST_P(MasterComesBack, ReEnableNeedsABootAndAnExplicitRequest) {
  const ComebackCase& cc = GetParam();
  RigOptions o;
  o.comm_error_reaction = cc.reaction;
  ExoRig r(o);
  Watch w;
  startTorque(r, w, 50);
  if (HasFatalFailure()) return;
  for (int k = 0; k < 200; ++k) r.drivesOnly();  // the master is away
  ASSERT_TRUE(w.all(r.n()));
  const cia402::State stopped = cc.reaction == canopen::CommErrorReaction::kFaultSignal
                                    ? cia402::State::kFault
                                    : cia402::State::kSwitchOnDisabled;
  for (std::size_t i = 0; i < r.n(); ++i) EXPECT_EQ(r.drives[i]->driveState(), stopped) << i;
  if (cc.new_driver) {
    r.driver = ExoDriver::create(r.config).value();
  } else {
    // the same master resumes: it sees what happened and refuses to enable
    const long back = r.next();
    for (int k = 0; k < 50; ++k) (void)r.cycle(kTau);
    EXPECT_TRUE(r.driver.inSafeState());
    EXPECT_FALSE(r.driver.requestEnable(r.now()).isOk());
    for (int k = 0; k < 50; ++k) (void)r.cycle(kTau);
    for (long c = back; c < r.next(); ++c) {
      EXPECT_FALSE(r.log[static_cast<std::size_t>(c)].anyTorqueOrEnable(r.n())) << c;
    }
    std::printf("%s: the resumed master: %s\n", cc.name, r.driver.describeSafeState().c_str());
  }
  ASSERT_TRUE(tryBoot(r));
  // booted: torque asked, nothing enables by itself
  const long booted = r.next();
  for (int k = 0; k < 100; ++k) (void)r.cycle(kTau);
  for (long c = booted; c < r.next(); ++c) {
    EXPECT_FALSE(r.log[static_cast<std::size_t>(c)].anyTorqueOrEnable(r.n())) << c;
  }
  for (std::size_t i = 0; i < r.n(); ++i) {
    EXPECT_EQ(r.drives[i]->driveState(), stopped) << i;
    EXPECT_EQ(r.drives[i]->motorTorqueNm(), 0.0) << i;
  }
  if (stopped == cia402::State::kFault) {
    const Status s = r.driver.requestEnable(r.now());
    EXPECT_FALSE(s.isOk()) << "enabled a drive in fault";
    EXPECT_NE(std::string(s.what()).find("fault"), std::string::npos) << s.what();
  }
  r.driver.requestFaultReset();
  for (int k = 0; k < 5; ++k) (void)r.cycle(kTau);
  ASSERT_TRUE(r.enableAll()) << r.driver.describeSafeState();
  for (int k = 0; k < 5; ++k) (void)r.cycle(kTau);
  for (std::size_t i = 0; i < r.n(); ++i) EXPECT_GT(r.drives[i]->motorTorqueNm(), 0.0) << i;
  // and the watch again
  Watch again;
  arm(r, again);
  const std::int64_t t_crash = r.now();
  for (int k = 0; k < 100; ++k) r.drivesOnly();
  for (std::size_t i = 0; i < r.n(); ++i) {
    ASSERT_NE(again.stop_ns[i], 0) << "drive " << i << " not watching after the new boot";
    EXPECT_LE(again.stop_ns[i] - t_crash, consumerNs(r) + kTick) << i;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Ways, MasterComesBack,
    ::testing::Values(
        ComebackCase{"resumed_quick_stop", canopen::CommErrorReaction::kQuickStop, false},
        ComebackCase{"restarted_quick_stop", canopen::CommErrorReaction::kQuickStop, true},
        ComebackCase{"restarted_fault_signal", canopen::CommErrorReaction::kFaultSignal, true}),
    [](const ::testing::TestParamInfo<ComebackCase>& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace hc::hal::test
