// CanExo on two in-process buses (through hal::SimulatedExo), judged on the
// frames each bus carries: boot and enable on both, torques out by joint name on
// the right bus and drive, a fault on one bus (EMCY, heartbeat loss, bus-off, a
// NaN, a stop request) puts both buses' RPDOs at torque 0 + quick stop in the same
// cycle, nothing re-enables until requestEnable() after the cause; the budget is
// checked per bus; the cycle allocates nothing, faults included.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "device_rig.hpp"
#include "hc/hal/can_exo.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/rt/event_ring.hpp"

namespace hc::hal {
namespace {

using test::CycleLog;
using test::DeviceRig;
using test::kPeriod;

// Bus "arm": a0 (node 1), a1 (node 2, mounted reversed); bus "hand": b0 (node 1),
// b1 (node 3). Device order a0, b0, a1, b1. 1 per mille of rated torque is 1 mN·m
// at every joint (arm: gear 100, rated 10 mN·m; hand: gear 50, rated 20 mN·m).
DeviceConfig twoBuses() {
  DeviceConfig d;
  d.name = "two";
  d.urdf = "exo4";
  d.buses.push_back({.name = "arm", .interface = "vcan0", .bitrate = 0});
  d.buses.push_back({.name = "hand", .interface = "vcan1", .bitrate = 0});
  struct J {
    const char* name;
    const char* bus;
    std::uint8_t node;
    double gear, rated;
    int dir;
  };
  for (const J& j : {J{"a0", "arm", 1, 100.0, 0.01, 1}, J{"b0", "hand", 1, 50.0, 0.02, 1},
                     J{"a1", "arm", 2, 100.0, 0.01, -1}, J{"b1", "hand", 3, 50.0, 0.02, 1}}) {
    DeviceJointConfig c;
    c.joint = j.name;
    c.bus = j.bus;
    c.node_id = j.node;
    c.gear_ratio = j.gear;
    c.encoder_counts_per_rev = 4096.0;
    c.rated_torque_nm = j.rated;
    c.direction = j.dir;
    c.torque_limit_nm = 1.0;
    c.torque_rate_nm_s = 5000.0;
    d.joints.push_back(c);
    SimulatedJointConfig s;
    s.joint = j.name;
    s.inertia_kg_m2 = 0.05;
    s.operator_stiffness_nm_per_rad = 0.0;
    s.operator_damping_nm_s_per_rad = 0.0;
    d.simulation.push_back(s);
  }
  return d;
}

constexpr std::size_t kArm = 0, kHand = 1;
constexpr double kTau = 0.3;  // 300 per mille on every drive

// the cycle's torques for every joint
std::array<double, 4> all(double t) { return {t, t, t, t}; }

TEST(CanExo, TwoBusesBootEnableAndCarryEachJointsTorqueByName) {
  DeviceRig rig(twoBuses());
  ASSERT_TRUE(rig.ok());
  CanExo& exo = rig.sim->exo();
  ASSERT_EQ(exo.busCount(), 2u);
  EXPECT_EQ(exo.busName(kHand), "hand");
  ASSERT_EQ(rig.sim->jointCount(), 4u);
  EXPECT_EQ(rig.sim->jointName(1), "b0");
  EXPECT_EQ(exo.findJoint("b1"), std::optional<std::size_t>(3));
  EXPECT_FALSE(exo.findJoint("c0"));
  EXPECT_EQ(exo.jointBus(2), kArm);
  EXPECT_EQ(exo.jointDrive(2), 1u);
  EXPECT_FALSE(rig.sim->inSafeState());
  ASSERT_TRUE(rig.enableAll());
  // by name: a0 0.1, b0 0.2, a1 0.3, b1 0.4 N·m
  std::array<double, 4> tau{};
  tau[*exo.findJoint("a0")] = 0.1;
  tau[*exo.findJoint("b0")] = 0.2;
  tau[*exo.findJoint("a1")] = 0.3;
  tau[*exo.findJoint("b1")] = 0.4;
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(rig.cycle(tau).isOk());
  const CycleLog& arm = rig.at(kArm, rig.next() - 1);
  const CycleLog& hand = rig.at(kHand, rig.next() - 1);
  EXPECT_TRUE(arm.sync);
  EXPECT_TRUE(hand.sync);
  ASSERT_TRUE(arm.rpdo[0].seen && arm.rpdo[1].seen);
  ASSERT_TRUE(hand.rpdo[0].seen && hand.rpdo[1].seen);
  EXPECT_EQ(arm.rpdo[0].torque, 100);   // a0, node 1 on arm
  EXPECT_EQ(arm.rpdo[1].torque, -300);  // a1, node 2 on arm, reversed
  EXPECT_EQ(hand.rpdo[0].torque, 200);  // b0, node 1 on hand
  EXPECT_EQ(hand.rpdo[1].torque, 400);  // b1, node 3 on hand
  EXPECT_EQ(arm.rpdo[0].cw, cia402::kCwEnableOperation);
  EXPECT_EQ(hand.rpdo[1].cw, cia402::kCwEnableOperation);
  // each bus has its own master heartbeat
  bool hb_arm = false, hb_hand = false;
  for (long c = 0; c < rig.next(); ++c) {
    hb_arm = hb_arm || rig.at(kArm, c).master_heartbeat;
    hb_hand = hb_hand || rig.at(kHand, c).master_heartbeat;
  }
  EXPECT_TRUE(hb_arm && hb_hand);
  // the drives got it, in the joint's sense, and the readings come back by name
  EXPECT_NEAR(rig.sim->drive(*exo.findJoint("a1")).motorTorqueNm(), 0.3, 1e-9);
  EXPECT_NEAR(rig.sim->drive(*exo.findJoint("b1")).motorTorqueNm(), 0.4, 1e-9);
  for (std::size_t i = 0; i < 4; ++i) {
    const DeviceJointState& j = rig.sim->joint(i);
    EXPECT_TRUE(j.valid && j.fresh && j.enabled) << i;
    EXPECT_NEAR(j.commanded_nm, tau[i], 1e-12) << i;
    EXPECT_NEAR(j.position_rad, rig.sim->drive(i).positionRad(), 1e-3) << i;
  }
  EXPECT_TRUE(rig.sim->allEnabled());
}

// ---- a fault on one bus stops every bus in the same write ---------------------------

struct FaultCase {
  const char* name;
  std::size_t bus;                                         // where the fault is
  std::function<void(DeviceRig&)> inject;                  // before cycle F
  std::function<long(const DeviceRig&, long F)> expected;  // the cycle both must be safe in
  std::function<void(DeviceRig&)> clear;                   // the cause goes away
  SafeReason reason;
  bool bus_silent = false;  // the faulty bus sends nothing while the fault lasts (bus-off)
};

void PrintTo(const FaultCase& c, std::ostream* os) { *os << c.name; }

std::int64_t sinceOn(DeviceRig& r, std::size_t joint) {
  return r.now() - r.sim->drive(joint).powerOnNs();
}

std::vector<FaultCase> faultCases() {
  std::vector<FaultCase> v;
  {
    FaultCase c{"emcy_on_arm", kArm, nullptr, nullptr, nullptr, SafeReason::kEmergency};
    c.inject = [](DeviceRig& r) {
      FaultInjection f;
      f.emcy_at_ns = sinceOn(r, 2) + 1;  // a1: at its next tick, after this cycle's write
      f.emcy_code = 0x2310;
      r.sim->drive(2).setFaults(f);
    };
    c.expected = [](const DeviceRig& r, long F) {
      for (long k = F; k < r.next(); ++k) {
        if (r.at(kArm, k).emcy[1] != 0) return k;  // the cycle whose read has the EMCY
      }
      return -1L;
    };
    c.clear = [](DeviceRig& r) { r.sim->requestFaultReset(); };
    v.push_back(c);
  }
  {
    FaultCase c{"heartbeat_loss_on_hand",  kHand, nullptr, nullptr, nullptr,
                SafeReason::kHeartbeatLost};
    c.inject = [](DeviceRig& r) {
      FaultInjection f;
      f.stop_heartbeat_at_ns = sinceOn(r, 3);  // b1
      r.sim->drive(3).setFaults(f);
    };
    c.expected = [](const DeviceRig& r, long F) {
      long last = -1;
      for (long k = 0; k < F + 1; ++k) {
        if (r.at(kHand, k).heartbeat[1]) last = k;
      }
      // the first cycle more than 200 ms after the last heartbeat was read
      return last < 0 ? -1 : last + 200'000'000 / kPeriod + 1;
    };
    c.clear = [](DeviceRig& r) { r.sim->drive(3).setFaults({}); };
    v.push_back(c);
  }
  {
    FaultCase c{"bus_off_on_arm", kArm, nullptr, nullptr, nullptr, SafeReason::kBusOff};
    c.bus_silent = true;
    c.inject = [](DeviceRig& r) { r.sim->master(kArm).forceBusOff(); };
    c.expected = [](const DeviceRig&, long F) { return F; };
    c.clear = [](DeviceRig& r) { r.sim->master(kArm).recover(); };
    v.push_back(c);
  }
  {
    FaultCase c{"nan_on_hand_joint",          kHand, nullptr, nullptr, nullptr,
                SafeReason::kNonFiniteCommand};
    c.inject = [](DeviceRig&) {};  // the torque of cycle F is NaN (below)
    c.expected = [](const DeviceRig&, long F) { return F; };
    c.clear = [](DeviceRig&) {};
    v.push_back(c);
  }
  {
    FaultCase c{"requested", CanExo::kNoBus, nullptr, nullptr, nullptr, SafeReason::kRequested};
    c.inject = [](DeviceRig& r) { r.sim->requestSafeState(r.now()); };
    c.expected = [](const DeviceRig&, long F) { return F; };
    c.clear = [](DeviceRig&) {};
    v.push_back(c);
  }
  return v;
}

class CanExoFault : public ::testing::TestWithParam<FaultCase> {};

TEST_P(CanExoFault, EveryBusIsSafeInTheCycleTheFaultIsSeenAndStaysSoUntilAsked) {
  const FaultCase& fc = GetParam();
  DeviceRig rig(twoBuses());
  ASSERT_TRUE(rig.ok());
  ASSERT_TRUE(rig.enableAll());
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(rig.cycle(kTau).isOk());  // heartbeats seen
  const long F = rig.next();
  fc.inject(rig);
  for (int k = 0; k < 300; ++k) {
    std::array<double, 4> tau = all(kTau);
    if (k == 0 && fc.reason == SafeReason::kNonFiniteCommand) tau[3] = std::nan("");
    (void)rig.cycle(tau);
    if (k == 10 && fc.bus_silent) {
      EXPECT_FALSE(rig.sim->requestEnable(rig.now()).isOk()) << fc.name << ": enabled while off";
    }
    if (k == 30 && fc.bus_silent) fc.clear(rig);  // a bus-off long enough to see, not to time out
  }
  const long k = fc.expected(rig, F);
  ASSERT_GE(k, F) << fc.name << ": the fault was not seen on the bus";
  const std::size_t other = fc.bus == kArm ? kHand : kArm;
  // torque out on both buses until the fault is seen: the write before it
  EXPECT_TRUE(rig.at(kArm, k - 1).anyTorqueOrEnable(2)) << fc.name;
  EXPECT_TRUE(rig.at(kHand, k - 1).anyTorqueOrEnable(2)) << fc.name;
  // the cycle it is seen: torque 0 + quick stop on every bus that can send
  EXPECT_TRUE(rig.at(other, k).allSafe(2)) << fc.name << ": bus " << other << " not safe in " << k;
  EXPECT_EQ(rig.at(other, k).rpdo[0].cw, cia402::kCwQuickStop) << fc.name;
  if (fc.bus_silent) {
    EXPECT_FALSE(rig.at(fc.bus, k).anyRpdo(2)) << fc.name << ": frames left while bus-off";
    const long back = rig.firstSafe(fc.bus, k);  // after the recovery: the safe command first
    ASSERT_GT(back, k) << fc.name;
    for (long c = k; c < back; ++c) EXPECT_FALSE(rig.at(fc.bus, c).anyRpdo(2)) << c;
  } else {
    EXPECT_TRUE(rig.allBusesSafe(k)) << fc.name << ": not every bus safe in cycle " << k;
  }
  std::printf("%-24s fault at cycle %ld, every bus safe in cycle %ld (%s)\n", fc.name, F, k,
              rig.sim->describeSafeState().c_str());
  EXPECT_EQ(rig.sim->safeReason(), fc.reason) << safeReasonName(rig.sim->safeReason());
  EXPECT_EQ(rig.sim->exo().safeBus(),
            fc.reason == SafeReason::kNonFiniteCommand ? CanExo::kNoBus : fc.bus);
  if (fc.bus != CanExo::kNoBus && fc.reason != SafeReason::kNonFiniteCommand) {
    const std::string want = "bus '" + std::string(fc.bus == kArm ? "arm" : "hand") + "'";
    EXPECT_NE(rig.sim->describeSafeState().find(want), std::string::npos)
        << rig.sim->describeSafeState();
  }
  // nothing re-enables by itself, on either bus, though the torque is still asked
  EXPECT_FALSE(rig.anyTorqueOrEnable(k, rig.next())) << fc.name;
  // the cause persisting: refused (bus-off and NaN have no persisting cause by now)
  if (!fc.bus_silent && fc.reason != SafeReason::kNonFiniteCommand &&
      fc.reason != SafeReason::kRequested) {
    EXPECT_FALSE(rig.sim->requestEnable(rig.now()).isOk()) << fc.name;
    for (int c = 0; c < 20; ++c) (void)rig.cycle(kTau);
    EXPECT_FALSE(rig.anyTorqueOrEnable(k, rig.next())) << fc.name << ": a refusal enabled";
    fc.clear(rig);
  }
  // the cause gone, requestEnable() brings both buses back
  bool enabled = false;
  for (int c = 0; c < 400 && !enabled; ++c) {
    (void)rig.cycle(0.0);
    enabled = rig.sim->requestEnable(rig.now()).isOk();
  }
  ASSERT_TRUE(enabled) << fc.name << ": " << rig.sim->describeSafeState();
  const long resumed = rig.next();
  for (int c = 0; c < 20; ++c) (void)rig.cycle(kTau);
  EXPECT_TRUE(rig.sim->allEnabled()) << fc.name;
  EXPECT_TRUE(rig.at(kArm, rig.next() - 1).anyTorqueOrEnable(2));
  EXPECT_TRUE(rig.at(kHand, rig.next() - 1).anyTorqueOrEnable(2));
  EXPECT_GT(rig.next(), resumed);
}

INSTANTIATE_TEST_SUITE_P(Faults, CanExoFault, ::testing::ValuesIn(faultCases()),
                         [](const auto& p) { return std::string(p.param.name); });

// A refused enable changes nothing on any bus: the other bus stays disabled too.
TEST(CanExo, AnEnableRefusedOnOneBusEnablesNoBus) {
  DeviceRig rig(twoBuses());
  ASSERT_TRUE(rig.ok());
  ASSERT_TRUE(rig.enableAll());
  FaultInjection f;
  f.stop_heartbeat_at_ns = sinceOn(rig, 1);  // b0 on hand goes silent for good
  rig.sim->drive(1).setFaults(f);
  for (int k = 0; k < 300 && !rig.sim->inSafeState(); ++k) (void)rig.cycle(kTau);
  ASSERT_EQ(rig.sim->safeReason(), SafeReason::kHeartbeatLost);
  const long from = rig.next();
  for (int k = 0; k < 100; ++k) {
    EXPECT_FALSE(rig.sim->requestEnable(rig.now()).isOk());
    // nothing changed on any bus, not even until the next read (the arm is fine)
    EXPECT_TRUE(rig.sim->exo().driver(kArm).inSafeState()) << k;
    EXPECT_TRUE(rig.sim->exo().driver(kHand).inSafeState()) << k;
    (void)rig.cycle(kTau);
  }
  EXPECT_FALSE(rig.anyTorqueOrEnable(from, rig.next()));
  for (std::size_t i = 0; i < 4; ++i) EXPECT_FALSE(rig.sim->joint(i).enabled) << i;
}

// ---- create(): transports, FD, the budget per bus -----------------------------------

struct Ports {
  std::unique_ptr<VirtualBus> a = VirtualBus::create({}).value();
  std::unique_ptr<VirtualBus> b = VirtualBus::create({}).value();
  VirtualBusPort* pa = a->attach("master").value();
  VirtualBusPort* pb = b->attach("master").value();
  std::vector<BusTransport> both() { return {{"arm", pa}, {"hand", pb}}; }
};

std::string createError(const DeviceConfig& d, const std::vector<BusTransport>& t) {
  auto x = CanExo::create(d, t);
  return x ? std::string() : x.error().message;
}

void expectHas(const std::string& m, const std::string& needle) {
  EXPECT_NE(m.find(needle), std::string::npos) << "\"" << m << "\" lacks \"" << needle << "\"";
}

TEST(CanExoCreate, EveryBusNeedsItsTransport) {
  Ports p;
  const DeviceConfig d = twoBuses();
  EXPECT_EQ(createError(d, p.both()), "");
  expectHas(createError(d, {{"arm", p.pa}}), "bus 'hand' (vcan1): no transport given for it");
  expectHas(createError(d, {{"arm", p.pa}, {"hand", p.pb}, {"leg", p.pb}}),
            "a transport for bus 'leg', which the device does not have");
  expectHas(createError(d, {{"arm", p.pa}, {"arm", p.pb}}), "bus 'arm' (vcan0): two transports");
  expectHas(createError(d, {{"arm", p.pa}, {"hand", nullptr}}), "bus 'hand' (vcan1): no transport");
  DeviceConfig bad = d;
  bad.joints[2].gear_ratio = -1.0;
  expectHas(createError(bad, p.both()), "device: joints[2] (a1): gear_ratio must be > 0");
  DeviceConfig fd = d;
  fd.buses[1].fd = true;
  fd.buses[1].data_bitrate = 5'000'000;
  expectHas(createError(fd, p.both()), "bus 'hand' (vcan1): fd: CAN FD PDOs are not implemented");
}

// 1 kHz, classic CAN at 1 Mbit/s, 70 %: one drive's cycle is 325 bits worst case +
// the SYNC's 55, so 2 drives (70.5 %) do not fit a bus and 1 does; the refusal names
// the bus that does not fit and what would.
TEST(CanExoCreate, TheBudgetIsCheckedPerBusNamingTheBusAndWhatWouldFit) {
  Ports p;
  DeviceConfig d = twoBuses();
  d.buses[0].bitrate = 1'000'000;
  d.buses[1].bitrate = 1'000'000;
  std::string m = createError(d, p.both());
  ASSERT_FALSE(m.empty()) << "2 drives per bus at 1 kHz accepted";
  expectHas(m, "bus 'arm' (vcan0)");
  expectHas(m, "would fit");
  // the hand's two joints alone on a bus without a bit rate, the arm's still too many
  d.buses[1].bitrate = 0;
  expectHas(createError(d, p.both()), "bus 'arm' (vcan0)");
  // arm with one joint fits; now hand (back at 1 Mbit/s) is the one refused
  d.joints[2].bus = "hand";  // a1 to hand: node 2 there
  d.buses[1].bitrate = 1'000'000;
  m = createError(d, p.both());
  ASSERT_FALSE(m.empty());
  expectHas(m, "bus 'hand' (vcan1)");
  EXPECT_EQ(m.find("bus 'arm'"), std::string::npos) << m;
  // at 500 Hz both fit
  d.rate_hz = 500.0;
  EXPECT_EQ(createError(d, p.both()), "");
  auto x = CanExo::create(d, p.both());
  ASSERT_TRUE(x);
  EXPECT_GT(x->driver(kHand).busLoadWorst(), x->driver(kArm).busLoadWorst());  // 3 vs 1 drives
  EXPECT_LT(x->driver(kHand).busLoadWorst(), 0.70);
}

TEST(CanExoCreate, ExoDriverConfigForCarriesTheFilesMechanics) {
  const DeviceConfig d = twoBuses();
  const ExoDriverConfig arm = exoDriverConfigFor(d, kArm);
  ASSERT_EQ(arm.drives.size(), 2u);
  EXPECT_EQ(arm.drives[1].joint, "a1");
  EXPECT_EQ(arm.drives[1].node_id, 2);
  EXPECT_EQ(arm.drives[1].scaling.direction, -1);
  EXPECT_DOUBLE_EQ(arm.drives[1].scaling.gear_ratio, 100.0);
  EXPECT_DOUBLE_EQ(arm.drives[1].scaling.rated_torque_mnm, 10.0);
  EXPECT_EQ(arm.drives[1].rated_torque_source, DriveValue::kConfigured);
  EXPECT_EQ(arm.drives[1].gear_source, DriveValue::kConfigured);
  EXPECT_FALSE(arm.check_bus_load);  // bitrate 0
  DeviceConfig z = d;
  z.joints[0].rated_torque_nm = 0.0;
  EXPECT_EQ(exoDriverConfigFor(z, kArm).drives[0].rated_torque_source, DriveValue::kFromDrive);
}

// ---- the cycle allocates nothing, faults included ------------------------------------

// 1500 guarded cycles of SimulatedExo read + write + poll: an EMCY on arm at 300,
// a fault reset and re-enable, a bus-off of hand at 700 for 20 cycles and the
// re-enable, a NaN at 1100, a stop request at 1305; each is checked to have latched.
TEST(CanExo, ReadWritePollAllocateNothingThroughFaults) {
  DeviceRig rig(twoBuses());
  ASSERT_TRUE(rig.ok());
  auto events = std::make_unique<EventRing>();
  rig.sim->exo().setEvents(events.get());
  ASSERT_TRUE(rig.enableAll());
  for (int k = 0; k < 50; ++k) (void)rig.cycle(kTau);  // warm-up
  SimulatedExo& x = *rig.sim;
  FaultInjection emcy;
  emcy.emcy_at_ns = sinceOn(rig, 0) + 300 * kPeriod;  // a0, 300 cycles on
  x.drive(0).setFaults(emcy);
  std::array<double, 4> tau = all(kTau);
  std::array<double, 4> nan_tau = all(kTau);
  nan_tau[1] = std::numeric_limits<double>::quiet_NaN();
  std::uint64_t allocs = 0, frees = 0;
  std::vector<SafeReason> seen;
  seen.reserve(16);
  SafeReason last = SafeReason::kNone;
  std::int64_t t = x.now();
  for (long k = 0; k < 1500; ++k) {
    {
      ::hc::test::AllocGuard guard;
      if (k == 700) x.master(kHand).forceBusOff();
      if (k == 720) x.master(kHand).recover();
      if (k == 1305) x.requestSafeState(t);
      x.read(t);
      if (x.inSafeState() && k % 10 == 0) {
        x.requestFaultReset();
        (void)x.requestEnable(t);
      }
      (void)x.write(k == 1100 ? std::span<const double>(nan_tau) : std::span<const double>(tau), t);
      x.poll(t + kPeriod / 2);
      x.poll(t + kPeriod);
      allocs += guard.allocations();
      frees += guard.frees();
    }
    if (x.safeReason() != last) {
      last = x.safeReason();
      if (last != SafeReason::kNone) seen.push_back(last);
    }
    test::BusSniffer& a = rig.sniffers[kArm];
    test::BusSniffer& h = rig.sniffers[kHand];
    a.drain(nullptr);
    h.drain(nullptr);
    t += kPeriod;
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  auto has = [&](SafeReason r) { return std::find(seen.begin(), seen.end(), r) != seen.end(); };
  EXPECT_TRUE(has(SafeReason::kEmergency));
  EXPECT_TRUE(has(SafeReason::kBusOff));
  EXPECT_TRUE(has(SafeReason::kNonFiniteCommand));
  EXPECT_TRUE(has(SafeReason::kRequested));
  Event e;
  int device_events = 0;
  while (events->pop(e)) {
    if (e.code == EventCode::kHalSafeState && e.source >= 0x100) ++device_events;
  }
  EXPECT_GE(device_events, 4);
}

}  // namespace
}  // namespace hc::hal
