// The exoskeleton driver against simulated CiA 402 drives on the in-process
// virtual bus (tests/hal/exo_rig.hpp): boot (NMT, SDO configuration, PDO
// mapping), enable, >= 1000 cycles of SYNC/PDO exchange with the joints moving as
// physics says, the feedback-age rules, and faults reaching the safe state at
// their bound: the cycle the cause reaches the master or its timeout expires,
// computed from the configuration and the frames on the bus (a sniffer port),
// with that cycle's RPDOs carrying torque 0 and quick stop. The full fault matrix
// is exo_fault_matrix_test.cpp.
#include "hc/hal/exo_driver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "alloc_guard.hpp"
#include "exo_rig.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/hal/virtual_drive.hpp"

namespace hc::hal {
namespace {

using canopen::NmtState;
using test::ExoRig;
using test::kPeriod;
using test::RigOptions;

RigOptions drives(int n) {
  RigOptions o;
  o.drives = n;
  return o;
}

TEST(ExoDriver, BootsConfiguresAndEnablesFourDrives) {
  ExoRig rig;
  rig.boot();
  if (HasFatalFailure()) return;
  for (std::size_t i = 0; i < 4; ++i) {
    const VirtualDrive& d = *rig.drives[i];
    EXPECT_EQ(d.nmtState(), NmtState::kOperational) << i;
    EXPECT_EQ(rig.driver.identity(i).device_type, canopen::kDeviceTypeCia402Servo);
    EXPECT_EQ(rig.driver.identity(i).serial, i + 1);
    EXPECT_EQ(rig.driver.identity(i).rated_torque_mnm, 250u + 50u * i);  // read from 0x6076
    EXPECT_DOUBLE_EQ(rig.driver.drive(i).scaling.rated_torque_mnm, 250.0 + 50.0 * i);
    // the mapping the drive holds is the one the driver wrote
    ASSERT_TRUE(d.rpdoValid(0));
    ASSERT_TRUE(d.tpdoValid(0));
    ASSERT_TRUE(d.tpdoValid(1));
    EXPECT_EQ(d.rpdo(0).entries.size(), 2u);
    EXPECT_EQ(d.rpdo(0).entries[1].index, canopen::kTargetTorque);
    EXPECT_EQ(d.tpdo(0).entries[1].index, canopen::kPositionActual);
    EXPECT_EQ(d.tpdo(1).entries[0].index, canopen::kVelocityActual);
  }
  EXPECT_FALSE(rig.driver.inSafeState());
  EXPECT_TRUE(rig.enableAll());
}

// >= 1000 cycles: a constant torque on joint 0 accelerates it as I θ̈ = τ − b θ̇ − τ_c
// says; the others, unpowered, stay still; no TPDO is missed, every reading fresh.
TEST(ExoDriver, ThousandCyclesMoveTheJointsAsPhysicsSays) {
  ExoRig rig;
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const std::vector<double> tau = {1.0, 0.0, 0.0, 0.0};
  for (int k = 0; k < 1200; ++k) {
    ASSERT_TRUE(rig.cycle(tau).isOk()) << k;
    ASSERT_TRUE(rig.driver.allFresh()) << k;
    for (std::size_t i = 0; i < 4; ++i) ASSERT_EQ(rig.driver.feedbackAgeNs(i), 0) << k;
  }
  rig.driver.receive(*rig.master, rig.bus->now());
  const JointPhysics ph;  // the drives' defaults
  // steady velocity of I θ̈ = τ − b θ̇ − τ_c: (τ − τ_c) / b, reached with time constant I/b = 0.1 s
  const double v_inf = (1.0 - ph.coulomb_nm) / ph.viscous_nm_s_per_rad;
  const JointState& j0 = rig.driver.joint(0);
  EXPECT_NEAR(j0.velocity_rad_s, v_inf, 0.02 * v_inf);
  EXPECT_NEAR(j0.position_rad, rig.drives[0]->positionRad(), 1e-3);  // driver vs drive
  EXPECT_NEAR(j0.torque_nm, 1.0, 0.01);                              // torque actual
  for (std::size_t i = 1; i < 4; ++i) EXPECT_NEAR(rig.driver.joint(i).position_rad, 0.0, 1e-3);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(rig.driver.joint(i).missed_pdos, 0u) << i;
    EXPECT_GE(rig.driver.joint(i).tpdos, 1200u) << i;
  }
  EXPECT_FALSE(rig.driver.inSafeState());
  EXPECT_GE(rig.driver.cycles(), 1200u);
}

// Cycles with torque until the driver latches (at most max_cycles); returns the
// cycle of the latch (-1 if none). That cycle's RPDOs must be the safe ones.
long runUntilSafe(ExoRig& rig, int max_cycles) {
  for (int k = 0; k < max_cycles; ++k) {
    const long c = rig.next();
    (void)rig.cycle(0.5);
    if (rig.driver.inSafeState()) {
      std::printf("safe state (%s) in cycle %ld, at bus time %.1f ms: %s\n",
                  safeReasonName(rig.driver.safeReason()), c,
                  1e-6 * static_cast<double>(rig.log.back().t_ns),
                  rig.driver.describeSafeState().c_str());
      EXPECT_TRUE(rig.log.back().allSafe(rig.n())) << "torque 0 + quick stop in the latch cycle";
      EXPECT_FALSE(rig.log[static_cast<std::size_t>(c - 1)].allSafe(rig.n()));
      return c;
    }
  }
  return -1;
}

TEST(ExoDriver, HeartbeatLossReachesTheSafeStateWhenItsTimeoutExpires) {
  FaultInjection f;
  f.stop_heartbeat_at_ns = 300'000'000;
  ExoRig rig({}, f, 2);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const long latched = runUntilSafe(rig, 600);  // 300 ms + 200 ms timeout from power-on
  ASSERT_GE(latched, 0);
  // the bound: the cycle that read the last heartbeat + 200 ms / 1 ms + 1
  EXPECT_EQ(latched, rig.timeoutCycle(rig.lastHeartbeat(2), 200'000'000));
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kHeartbeatLost);
  EXPECT_EQ(rig.driver.safeDrive(), 2u);
  EXPECT_NE(rig.driver.describeSafeState().find("node 3"), std::string::npos)
      << rig.driver.describeSafeState();
  // re-enabling is refused while the drive stays silent
  EXPECT_FALSE(rig.driver.requestEnable(rig.bus->now()).isOk());
}

TEST(ExoDriver, EmergencyReachesTheSafeStateInTheCycleItArrives) {
  FaultInjection f;
  f.emcy_at_ns = 200'000'000;
  f.emcy_code = 0x4310;
  ExoRig rig({}, f, 1);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const long latched = runUntilSafe(rig, 300);
  ASSERT_GE(latched, 0);
  EXPECT_EQ(latched, rig.firstEmcy(1, 0));
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kEmergency);
  EXPECT_EQ(rig.driver.safeDrive(), 1u);
  const std::string why = rig.driver.describeSafeState();
  EXPECT_NE(why.find("0x4310"), std::string::npos) << why;
  EXPECT_NE(why.find("temperature"), std::string::npos) << why;
  // the faulty drive: fault; reset it, then re-enable explicitly
  for (int k = 0; k < 30; ++k) (void)rig.cycle(0.0);
  EXPECT_EQ(rig.drives[1]->driveState(), cia402::State::kFault);
  EXPECT_FALSE(rig.driver.requestEnable(rig.bus->now()).isOk());  // still in fault
  rig.driver.requestFaultReset();
  for (int k = 0; k < 5; ++k) (void)rig.cycle(0.0);
  EXPECT_EQ(rig.drives[1]->driveState(), cia402::State::kSwitchOnDisabled);
  EXPECT_EQ(rig.driver.joint(1).last_emcy_code, 0u) << "the EMCY 0x0000 of the reset";
  EXPECT_TRUE(rig.driver.inSafeState());  // nothing re-enables by itself
  EXPECT_TRUE(rig.enableAll());
  EXPECT_FALSE(rig.driver.inSafeState());
}

// An EMCY whose drive does not fault (here from another node on the bus, as a
// cansend would): the safe state, and requestEnable() refused until that node's
// EMCY 0x0000 (error reset), or a new boot.
TEST(ExoDriver, AnEmcyBlocksEnableUntilItsErrorReset) {
  ExoRig rig(drives(2));
  VirtualBusPort* peer = rig.bus->attach("peer").value();
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  auto emcy = [&](std::uint16_t code) {
    canopen::Emergency e;
    e.node = 2;
    e.error_code = code;
    const CanFrame f = canopen::emcyFrame(e);
    ASSERT_EQ(peer->send(std::span<const CanFrame>(&f, 1)), 1u);
  };
  emcy(0x2310);
  (void)rig.cycle(0.5);
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kEmergency);
  EXPECT_TRUE(rig.log.back().allSafe(2));
  for (int k = 0; k < 30; ++k) (void)rig.cycle(0.0);
  EXPECT_EQ(rig.driver.joint(1).state, cia402::State::kSwitchOnDisabled) << "not in fault";
  const Status refused = rig.driver.requestEnable(rig.now());
  EXPECT_FALSE(refused.isOk());
  EXPECT_NE(std::string(refused.what()).find("EMCY"), std::string::npos) << refused.what();
  emcy(0x0000);
  (void)rig.cycle(0.0);
  EXPECT_TRUE(rig.enableAll()) << "after the error reset";
  // and a new boot clears it too
  emcy(0x2310);
  (void)rig.cycle(0.0);
  EXPECT_FALSE(rig.driver.requestEnable(rig.now()).isOk());
  rig.boot();
  if (HasFatalFailure()) return;
  EXPECT_TRUE(rig.enableAll()) << "after a new boot";
}

// A silent drive (no frame at all): its TPDOs stop first, so the feedback-age
// limit (3 periods) trips long before the heartbeat timeout (200 ms).
TEST(ExoDriver, SilentDriveReachesTheSafeStateAtTheFeedbackAgeLimit) {
  FaultInjection f;
  f.silent_at_ns = 250'000'000;
  ExoRig rig(drives(2), f, 0);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const long start = rig.next();
  const long latched = runUntilSafe(rig, 300);
  ASSERT_GE(latched, 0);
  const long last = rig.lastTpdoPairBeforeGap(0, start);
  EXPECT_EQ(latched, last + 3 + 1) << "the last TPDO pair in cycle " << last;
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kStaleFeedback);
  const std::string why = rig.driver.describeSafeState();
  EXPECT_NE(why.find("node 1"), std::string::npos) << why;
  EXPECT_NE(why.find("4.0 ms"), std::string::npos) << why;
  EXPECT_EQ(rig.driver.joint(0).missed_pdos, 4u);
  EXPECT_FALSE(rig.driver.joint(0).fresh);
  EXPECT_EQ(rig.driver.feedbackAgeNs(0), 4 * kPeriod);
  EXPECT_FALSE(rig.driver.requestEnable(rig.bus->now()).isOk()) << "feedback still stale";
}

// max_feedback_age_periods = 3: TPDOs 3 ms late leave 3 cycles without a reading
// (not fresh, age up to 3 periods), tolerated; 3.6 ms late leave 4, the 4th trips.
TEST(ExoDriver, FeedbackAgeToleratesNLateCyclesAndTripsOnTheNext) {
  for (const std::int64_t delay : {3'000'000, 3'600'000}) {
    ExoRig rig;
    rig.boot();
    if (HasFatalFailure()) return;
    ASSERT_TRUE(rig.enableAll());
    for (int k = 0; k < 10; ++k) (void)rig.cycle(0.5);
    FaultInjection f;
    f.pdo_delay_ns = delay;
    f.pdo_delay_at_ns = rig.driveTime(0);
    rig.drives[0]->setFaults(f);
    std::int64_t max_age = 0;
    int not_fresh = 0;
    for (int k = 0; k < 50 && !rig.driver.inSafeState(); ++k) {
      (void)rig.cycle(0.5);
      max_age = std::max(max_age, rig.driver.feedbackAgeNs(0));
      not_fresh += rig.driver.joint(0).fresh ? 0 : 1;
      EXPECT_TRUE(rig.driver.joint(1).fresh);
    }
    if (delay == 3'000'000) {
      EXPECT_FALSE(rig.driver.inSafeState()) << rig.driver.describeSafeState();
      EXPECT_EQ(max_age, 3 * kPeriod);
      EXPECT_EQ(not_fresh, 3);
    } else {
      EXPECT_EQ(rig.driver.safeReason(), SafeReason::kStaleFeedback);
      EXPECT_EQ(max_age, 4 * kPeriod);
      EXPECT_TRUE(rig.log.back().allSafe(rig.n()));
    }
  }
}

// Before the first SYNC no TPDO is due: a long wait after boot (heartbeats still
// flowing) trips nothing; feedback counts as absent until both TPDOs came.
TEST(ExoDriver, FeedbackAgeStartsWithTheFirstSync) {
  ExoRig rig;
  rig.boot();
  if (HasFatalFailure()) return;
  for (int k = 0; k < 500; ++k) {
    rig.bus->advance(kPeriod);
    rig.pump();
  }
  rig.driver.receive(*rig.master, rig.now());
  EXPECT_FALSE(rig.driver.inSafeState()) << rig.driver.describeSafeState();
  EXPECT_EQ(rig.driver.feedbackAgeNs(0), ExoDriver::kNoFeedback);
  EXPECT_FALSE(rig.driver.allFresh());
  EXPECT_TRUE(rig.driver.requestEnable(rig.now()).isOk());
  for (int k = 0; k < 20; ++k) (void)rig.cycle(0.0);
  EXPECT_FALSE(rig.driver.inSafeState()) << rig.driver.describeSafeState();
  EXPECT_TRUE(rig.driver.allFresh());
  EXPECT_TRUE(rig.driver.allEnabled());
}

// A drive that never sends a TPDO trips the limit N + 1 = 4 cycles after the first SYNC.
TEST(ExoDriver, ADriveThatNeverSendsTripsFromTheFirstSync) {
  ExoRig rig(drives(2));
  rig.boot();
  if (HasFatalFailure()) return;
  FaultInjection f;
  f.silent_at_ns = rig.driveTime(1);
  rig.drives[1]->setFaults(f);
  long latched = -1;
  for (int k = 0; k < 10 && latched < 0; ++k) {
    const long c = rig.next();
    (void)rig.cycle(0.0);
    if (rig.driver.inSafeState()) latched = c;
  }
  EXPECT_EQ(latched, 4) << "the first SYNC in cycle 0, the limit 3 periods";
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kStaleFeedback);
  EXPECT_EQ(rig.driver.safeDrive(), 1u);
  const std::string why = rig.driver.describeSafeState();
  EXPECT_NE(why.find("ever"), std::string::npos) << why;
}

// TPDO1 and TPDO2 need not come in the same receive(): hand-made TPDOs (the
// simulated drive no longer pumped) with TPDO1 in even cycles and TPDO2 in odd
// ones: never fresh (never both in one cycle), age 1 period, no safe state; a
// drive that had never sent both would have tripped after 3 periods.
TEST(ExoDriver, FeedbackAgeTakesTpdo1AndTpdo2FromDifferentCycles) {
  ExoRig rig(drives(1));
  VirtualBusPort* fake = rig.bus->attach("fake drive").value();
  rig.boot();  // the simulated drive is not pumped from here on: it sends nothing
  if (HasFatalFailure()) return;
  auto tpdo = [&](std::uint32_t id) {
    CanFrame f;
    f.id = id;
    f.len = 6;
    const std::uint16_t sw = cia402::statuswordFor(cia402::State::kOperationEnabled);
    if (id == 0x181) {
      f.data[0] = static_cast<std::uint8_t>(sw & 0xFF);
      f.data[1] = static_cast<std::uint8_t>(sw >> 8);
    }
    ASSERT_EQ(fake->send(std::span<const CanFrame>(&f, 1)), 1u);
  };
  const std::vector<double> zero = {0.0};
  for (int k = 0; k < 40; ++k) {
    rig.driver.receive(*rig.master, rig.now());
    if (k >= 2) {  // both have come once
      EXPECT_FALSE(rig.driver.joint(0).fresh) << k;
      EXPECT_EQ(rig.driver.feedbackAgeNs(0), kPeriod) << k;
    }
    ASSERT_FALSE(rig.driver.inSafeState()) << k << ": " << rig.driver.describeSafeState();
    (void)rig.driver.send(*rig.master, zero, rig.now());
    rig.bus->advance(kPeriod / 2);
    tpdo(k % 2 == 0 ? 0x181 : 0x281);
    rig.bus->advance(kPeriod / 2);
  }
}

// Leaving operation enabled is a drop-out only when unasked: requestDisable() and
// the enable sequence are not; a second requestEnable() while enabled does not
// hide a later drop-out; after one, nothing of the enable sequence (0x06, 0x07,
// 0x0F) goes to the drives.
TEST(ExoDriver, DropOutOnlyWhenUnasked) {
  ExoRig rig;
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  for (int k = 0; k < 10; ++k) (void)rig.cycle(0.5);
  rig.driver.requestDisable();
  for (int k = 0; k < 30; ++k) (void)rig.cycle(0.5);
  EXPECT_FALSE(rig.driver.inSafeState()) << rig.driver.describeSafeState();
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(rig.drives[i]->driveState(), cia402::State::kSwitchOnDisabled) << i;
  }
  ASSERT_TRUE(rig.enableAll());  // through ready to switch on, switched on: no drop-out
  EXPECT_FALSE(rig.driver.inSafeState()) << rig.driver.describeSafeState();
  EXPECT_TRUE(rig.driver.requestEnable(rig.now()).isOk());  // again, while enabled
  for (int k = 0; k < 10; ++k) (void)rig.cycle(0.5);
  FaultInjection f;
  f.drop_out_at_ns = rig.driveTime(3);
  f.drop_out_to = cia402::State::kSwitchOnDisabled;
  rig.drives[3]->setFaults(f);
  const long from = rig.next();
  const long latched = runUntilSafe(rig, 10);
  ASSERT_GE(latched, 0);
  EXPECT_EQ(latched, rig.firstNotEnabled(3, from));
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kDriveDroppedOut);
  EXPECT_EQ(rig.driver.safeDrive(), 3u);
  const std::string why = rig.driver.describeSafeState();
  EXPECT_NE(why.find("node 4 (j3)"), std::string::npos) << why;
  EXPECT_NE(why.find("switch_on_disabled"), std::string::npos) << why;
  for (int k = 0; k < 50; ++k) (void)rig.cycle(0.5);
  for (long c = latched; c < rig.next(); ++c) {
    const test::CycleLog& l = rig.log[static_cast<std::size_t>(c)];
    for (std::size_t i = 0; i < 4; ++i) {
      EXPECT_EQ(l.rpdo[i].torque, 0);
      EXPECT_NE(l.rpdo[i].cw, cia402::kCwShutdown) << "cycle " << c << " drive " << i;
      EXPECT_NE(l.rpdo[i].cw, cia402::kCwSwitchOn) << "cycle " << c << " drive " << i;
      EXPECT_NE(l.rpdo[i].cw, cia402::kCwEnableOperation) << "cycle " << c << " drive " << i;
    }
  }
  EXPECT_EQ(rig.drives[3]->driveState(), cia402::State::kSwitchOnDisabled);
  EXPECT_TRUE(rig.enableAll());  // an explicit request
}

TEST(ExoDriver, NanCommandReachesTheSafeStateInTheSameCycle) {
  ExoRig rig(drives(3));
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(rig.cycle(0.5).isOk());
  const std::vector<double> bad = {0.5, std::nan(""), 0.5};
  EXPECT_EQ(rig.cycle(bad).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kNonFiniteCommand);
  EXPECT_TRUE(rig.log.back().allSafe(3));
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(rig.log.back().rpdo[i].cw, 0x0002) << i;
  // then the drives leave operation: quick stop → switch on disabled, torque stays 0
  for (int k = 0; k < 40; ++k) (void)rig.cycle(0.5);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(rig.drives[i]->driveState(), cia402::State::kSwitchOnDisabled) << i;
    EXPECT_EQ(rig.drives[i]->motorTorqueNm(), 0.0);
  }
  EXPECT_TRUE(rig.enableAll());  // an explicit request re-enables
}

TEST(ExoDriver, DeadlineMonitorRequestAndBusOff) {
  ExoRig rig(drives(2));
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  rig.driver.requestSafeState(SafeReason::kRequested, rig.bus->now());
  (void)rig.cycle(1.0);
  EXPECT_TRUE(rig.log.back().allSafe(2));
  EXPECT_EQ(rig.log.back().rpdo[0].cw, 0x0002);
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kRequested);
  for (int k = 0; k < 40; ++k) (void)rig.cycle(0.0);
  ASSERT_TRUE(rig.enableAll());
  // bus-off: the controller is off the bus; the driver latches it in receive()
  rig.master->forceBusOff();
  (void)rig.cycle(0.5);
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kBusOff);
  EXPECT_NE(rig.driver.describeSafeState().find("bus-off"), std::string::npos);
  for (std::size_t i = 0; i < 2; ++i) EXPECT_EQ(rig.driver.joint(i).commanded_nm, 0.0);
  EXPECT_FALSE(rig.driver.requestEnable(rig.now()).isOk()) << "enable accepted while bus-off";
}

TEST(ExoDriver, TorqueAndRateLimits) {
  ExoRig rig(drives(1));
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  (void)rig.cycle(50.0);
  // 5000 N·m/s at 1 kHz: 5 N·m per cycle, then the 10 N·m limit
  EXPECT_NEAR(rig.driver.joint(0).commanded_nm, 5.0, 1e-9);
  (void)rig.cycle(50.0);
  (void)rig.cycle(50.0);
  EXPECT_NEAR(rig.driver.joint(0).commanded_nm, 10.0, 1e-9);
}

TEST(ExoDriver, MaxFeedbackAgeIsValidated) {
  ExoDriverConfig c;
  c.check_bus_load = false;
  c.drives.resize(1);
  c.max_feedback_age_periods = 0;
  auto zero = ExoDriver::create(c);
  ASSERT_FALSE(zero);
  EXPECT_NE(zero.error().message.find("max_feedback_age_periods"), std::string::npos)
      << zero.error().message;
  c.max_feedback_age_periods = 100001;
  EXPECT_FALSE(ExoDriver::create(c));
  c.max_feedback_age_periods = 5;
  c.cycle_hz = 500.0;
  auto ok = ExoDriver::create(c);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->maxFeedbackAgeNs(), 10'000'000);  // 5 periods of 2 ms
}

TEST(ExoDriver, BootFailsClearlyWithoutDrivesAndOnBadConfig) {
  ExoDriverConfig c;
  EXPECT_FALSE(ExoDriver::create(c));
  c.drives.resize(2);
  c.drives[0].node_id = 5;
  c.drives[1].node_id = 5;
  auto dup = ExoDriver::create(c);
  ASSERT_FALSE(dup);
  EXPECT_NE(dup.error().message.find("used twice"), std::string::npos);
  c.drives[1].node_id = 6;
  c.boot_timeout_ns = 50'000'000;
  c.check_bus_load = false;
  ExoDriver d = ExoDriver::create(c).value();
  auto bus = VirtualBus::create({}).value();
  VirtualBusPort* p = bus->attach("master").value();
  auto r = d.boot(
      *p, [&] { bus->advance(1'000'000); }, [&] { return bus->now(); });
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("node 5"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("boot-up"), std::string::npos) << r.error().message;
  const std::vector<double> zero = {0.0, 0.0};
  EXPECT_EQ(d.send(*p, zero, 0).code(), StatusCode::kUnavailable);
}

// The bus budget is checked before the loop: 4 drives at 1 kHz on classic CAN at
// 1 Mbit/s (SYNC + 12 PDOs, 135.8 % worst case) is refused with what would fit;
// at 500 Hz it fits.
TEST(ExoDriver, RefusesAConfigurationTheBusCannotCarry) {
  ExoDriverConfig c;
  for (std::uint8_t id = 1; id <= 4; ++id) {
    DriveConfig d;
    d.node_id = id;
    c.drives.push_back(d);
  }
  auto r = ExoDriver::create(c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("exo driver"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("would fit"), std::string::npos) << r.error().message;
  c.cycle_hz = 500.0;
  auto ok = ExoDriver::create(c);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_GT(ok->busLoadWorst(), 0.5);
  EXPECT_LE(ok->busLoadWorst(), 0.70);
  c.cycle_hz = 1000.0;
  c.drives.resize(2);  // 2 drives at 1 kHz: 70.6 % worst, just above the default 70 %
  EXPECT_FALSE(ExoDriver::create(c));
  c.max_bus_load = 0.8;
  EXPECT_TRUE(ExoDriver::create(c));
}

// The cycle path allocates nothing: receive, send (limits, state machine, encode),
// the requested safe state (the fault branches: exo_fault_matrix_test.cpp).
TEST(ExoDriver, CycleDoesNotAllocate) {
  ExoRig rig;
  rig.logging = false;
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const std::vector<double> tau = {0.3, -0.3, 0.1, 0.0};
  std::uint64_t allocs = 0, frees = 0;
  for (int k = 0; k < 1000; ++k) {
    {
      ::hc::test::AllocGuard guard;
      rig.driver.receive(*rig.master, rig.bus->now());
      (void)rig.driver.send(*rig.master, tau, rig.bus->now());
      if (k == 900) rig.driver.requestSafeState(SafeReason::kRequested, rig.bus->now());
      allocs += guard.allocations();
      frees += guard.frees();
    }
    rig.drainSniffer(nullptr);
    rig.bus->advance(kPeriod);
    rig.pump();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_TRUE(rig.driver.inSafeState());
}

}  // namespace
}  // namespace hc::hal
