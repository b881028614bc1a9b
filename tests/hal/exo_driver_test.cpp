// The exoskeleton driver against simulated CiA 402 drives on the in-process
// virtual bus: boot (NMT, SDO configuration, PDO mapping), enable, >= 1000 cycles
// of SYNC/PDO exchange with the joints moving as physics says, and every fault of
// the issue reaching the safe state within one cycle (the RPDOs of the cycle the
// cause is seen carry torque 0 and quick stop), with the reason reported.
#include "hc/hal/exo_driver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/hal/virtual_drive.hpp"

namespace hc::hal {
namespace {

using canopen::NmtState;

constexpr std::int64_t kPeriod = 1'000'000;  // 1 kHz

struct Rig {
  std::unique_ptr<VirtualBus> bus = VirtualBus::create({}).value();
  VirtualBusPort* master = bus->attach("master").value();
  VirtualBusPort* field = bus->attach("drives").value();
  std::vector<std::unique_ptr<VirtualDrive>> drives;
  FixedVector<CanFrame, 256> outbox;
  std::vector<CanFrame> seen_by_drives;  // every frame the master sent since clear
  bool record = false;
  ExoDriver driver;

  explicit Rig(int n, FaultInjection faults = {}, int faulty = -1)
      : driver([&] {
          ExoDriverConfig c;
          c.check_bus_load = false;  // the in-process bus has no bit rate
          for (int i = 0; i < n; ++i) {
            DriveConfig d;
            d.node_id = static_cast<std::uint8_t>(i + 1);
            d.joint = "j" + std::to_string(i);
            d.torque_limit_nm = 10.0;
            d.torque_rate_nm_s = 5000.0;
            c.drives.push_back(d);
          }
          return ExoDriver::create(c).value();
        }()) {
    for (int i = 0; i < n; ++i) {
      VirtualDriveConfig dc;
      dc.node_id = static_cast<std::uint8_t>(i + 1);
      dc.scaling.rated_torque_mnm = 250.0 + 50.0 * i;  // the driver must read these
      if (i == faulty) dc.faults = faults;
      drives.push_back(std::make_unique<VirtualDrive>(dc));
    }
  }

  // the drives' side, at the bus's time: deliver, tick, send what they produced
  void pump() {
    std::array<CanFrame, 64> in;
    const std::int64_t now = bus->now();
    while (true) {
      const std::size_t got = field->receive(in);
      for (std::size_t k = 0; k < got; ++k) {
        if (record) seen_by_drives.push_back(in[k]);
        for (auto& d : drives) {
          outbox.clear();
          d->handle(in[k], now, outbox);
          (void)field->send(std::span<const CanFrame>(outbox.data(), outbox.size()));
        }
      }
      if (got < in.size()) break;
    }
    for (auto& d : drives) {
      outbox.clear();
      d->tick(now, outbox);
      (void)field->send(std::span<const CanFrame>(outbox.data(), outbox.size()));
    }
  }

  void boot() {
    auto r = driver.boot(
        *master,
        [&] {
          bus->advance(100'000);
          pump();
        },
        [&] { return bus->now(); });
    ASSERT_TRUE(r) << r.error().message;
    std::printf("booted %zu drives at bus time %.1f ms\n", drives.size(),
                1e-6 * static_cast<double>(bus->now()));
  }

  // one control cycle: receive, send the torques (RPDOs + SYNC), the drives react
  // within the period
  Status cycle(std::span<const double> tau) {
    driver.receive(*master, bus->now());
    const Status s = driver.send(*master, tau, bus->now());
    bus->advance(kPeriod / 2);
    pump();
    bus->advance(kPeriod / 2);
    pump();
    return s;
  }

  bool enableAll(int max_cycles = 10) {
    const std::vector<double> zero(drives.size(), 0.0);
    if (!driver.requestEnable(bus->now()).isOk()) return false;
    for (int k = 0; k < max_cycles; ++k) {
      (void)cycle(zero);
      if (driver.allEnabled()) return true;
    }
    return false;
  }

  // the RPDO1 the drives received from the master in the recorded frames: for each
  // drive, the last one (controlword, target torque per-mille)
  struct Rpdo {
    std::uint16_t cw = 0xFFFF;
    std::int16_t torque = 0x7FFF;
  };
  Rpdo lastRpdo(std::size_t i) const {
    Rpdo r;
    for (const CanFrame& f : seen_by_drives) {
      if (f.id == 0x200u + i + 1 && f.len == 4) {
        r.cw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
        r.torque = static_cast<std::int16_t>(f.data[2] | f.data[3] << 8);
      }
    }
    return r;
  }
};

TEST(ExoDriver, BootsConfiguresAndEnablesFourDrives) {
  Rig rig(4);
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
// says; the others, unpowered, stay still; no TPDO is missed.
TEST(ExoDriver, ThousandCyclesMoveTheJointsAsPhysicsSays) {
  Rig rig(4);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const std::vector<double> tau = {1.0, 0.0, 0.0, 0.0};
  for (int k = 0; k < 1200; ++k) ASSERT_TRUE(rig.cycle(tau).isOk()) << k;
  rig.driver.receive(*rig.master, rig.bus->now());
  const JointPhysics ph;  // the drives' defaults
  // steady velocity of I θ̈ = τ − b θ̇ − τ_c: (τ − τ_c) / b, reached with time constant I/b = 0.1 s
  const double v_inf = (1.0 - ph.coulomb_n_m) / ph.viscous_n_m_s_per_rad;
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

// The frames the drives receive in the cycle a cause is seen: torque 0, quick stop.
void expectSafeFramesThisCycle(Rig& rig, const std::vector<double>& tau) {
  rig.seen_by_drives.clear();
  rig.record = true;
  (void)rig.cycle(tau);
  rig.record = false;
  for (std::size_t i = 0; i < rig.drives.size(); ++i) {
    const Rig::Rpdo r = rig.lastRpdo(i);
    EXPECT_EQ(r.torque, 0) << "drive " << i;
    EXPECT_EQ(r.cw, 0x0002) << "drive " << i << ": quick stop";
  }
}

// Runs enabled with a torque until the driver sees the cause; checks the safe
// frames went out in that very cycle.
void runUntilSafe(Rig& rig, SafeReason want, int max_cycles) {
  const std::vector<double> tau(rig.drives.size(), 0.5);
  for (int k = 0; k < max_cycles; ++k) {
    rig.seen_by_drives.clear();
    rig.record = true;
    (void)rig.cycle(tau);
    rig.record = false;
    if (rig.driver.inSafeState()) {
      std::printf("safe state (%s) after %d cycles, at bus time %.1f ms: %s\n",
                  safeReasonName(rig.driver.safeReason()), k + 1,
                  1e-6 * static_cast<double>(rig.bus->now()),
                  rig.driver.describeSafeState().c_str());
      EXPECT_EQ(rig.driver.safeReason(), want) << safeReasonName(rig.driver.safeReason());
      for (std::size_t i = 0; i < rig.drives.size(); ++i) {
        const Rig::Rpdo r = rig.lastRpdo(i);
        EXPECT_EQ(r.torque, 0) << "drive " << i << ", cycle " << k;
        EXPECT_EQ(r.cw, 0x0002) << "drive " << i << ": quick stop in the same cycle";
      }
      return;
    }
  }
  ADD_FAILURE() << "no safe state within " << max_cycles << " cycles";
}

TEST(ExoDriver, HeartbeatLossReachesTheSafeStateWithinOneCycle) {
  FaultInjection f;
  f.stop_heartbeat_at_ns = 300'000'000;
  Rig rig(4, f, 2);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  runUntilSafe(rig, SafeReason::kHeartbeatLost, 1000);
  EXPECT_EQ(rig.driver.safeDrive(), 2u);
  EXPECT_NE(rig.driver.describeSafeState().find("node 3"), std::string::npos)
      << rig.driver.describeSafeState();
  // re-enabling is refused while the drive stays silent
  EXPECT_FALSE(rig.driver.requestEnable(rig.bus->now()).isOk());
}

TEST(ExoDriver, EmergencyReachesTheSafeStateWithinOneCycle) {
  FaultInjection f;
  f.emcy_at_ns = 200'000'000;
  f.emcy_code = 0x4310;
  Rig rig(4, f, 1);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  runUntilSafe(rig, SafeReason::kEmergency, 1000);
  EXPECT_EQ(rig.driver.safeDrive(), 1u);
  const std::string why = rig.driver.describeSafeState();
  EXPECT_NE(why.find("0x4310"), std::string::npos) << why;
  EXPECT_NE(why.find("temperature"), std::string::npos) << why;
  // the faulty drive: fault; reset it, then re-enable explicitly
  const std::vector<double> zero(4, 0.0);
  for (int k = 0; k < 30; ++k) (void)rig.cycle(zero);
  EXPECT_EQ(rig.drives[1]->driveState(), cia402::State::kFault);
  EXPECT_FALSE(rig.driver.requestEnable(rig.bus->now()).isOk());  // still in fault
  rig.driver.requestFaultReset();
  for (int k = 0; k < 5; ++k) (void)rig.cycle(zero);
  EXPECT_EQ(rig.drives[1]->driveState(), cia402::State::kSwitchOnDisabled);
  EXPECT_TRUE(rig.driver.inSafeState());  // nothing re-enables by itself
  EXPECT_TRUE(rig.enableAll());
  EXPECT_FALSE(rig.driver.inSafeState());
}

TEST(ExoDriver, SilentDriveReachesTheSafeState) {
  FaultInjection f;
  f.silent_at_ns = 250'000'000;
  Rig rig(2, f, 0);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  runUntilSafe(rig, SafeReason::kStaleFeedback, 1000);
  EXPECT_GT(rig.driver.joint(0).missed_pdos, 0u);  // its TPDOs stopped too
}

TEST(ExoDriver, NanCommandReachesTheSafeStateInTheSameCycle) {
  Rig rig(3);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const std::vector<double> ok = {0.5, 0.5, 0.5};
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(rig.cycle(ok).isOk());
  rig.seen_by_drives.clear();
  rig.record = true;
  const std::vector<double> bad = {0.5, std::nan(""), 0.5};
  EXPECT_EQ(rig.cycle(bad).code(), StatusCode::kInvalidArgument);
  rig.record = false;
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kNonFiniteCommand);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(rig.lastRpdo(i).torque, 0) << i;
    EXPECT_EQ(rig.lastRpdo(i).cw, 0x0002) << i;
  }
  // then the drives leave operation: quick stop → switch on disabled, torque stays 0
  for (int k = 0; k < 40; ++k) (void)rig.cycle(ok);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(rig.drives[i]->driveState(), cia402::State::kSwitchOnDisabled) << i;
    EXPECT_EQ(rig.drives[i]->motorTorqueNm(), 0.0);
  }
  EXPECT_TRUE(rig.enableAll());  // an explicit request re-enables
}

TEST(ExoDriver, DeadlineMonitorRequestAndBusOff) {
  Rig rig(2);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  rig.driver.requestSafeState(SafeReason::kRequested, rig.bus->now());
  expectSafeFramesThisCycle(rig, {1.0, 1.0});
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kRequested);
  for (int k = 0; k < 40; ++k) (void)rig.cycle(std::vector<double>{0.0, 0.0});
  ASSERT_TRUE(rig.enableAll());
  // bus-off: the controller is off the bus; the driver latches it in receive()
  rig.master->forceBusOff();
  (void)rig.cycle(std::vector<double>{0.5, 0.5});
  EXPECT_EQ(rig.driver.safeReason(), SafeReason::kBusOff);
  EXPECT_NE(rig.driver.describeSafeState().find("bus-off"), std::string::npos);
  for (std::size_t i = 0; i < 2; ++i) EXPECT_EQ(rig.driver.joint(i).commanded_nm, 0.0);
}

TEST(ExoDriver, TorqueAndRateLimits) {
  Rig rig(1);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const std::vector<double> big = {50.0};
  (void)rig.cycle(big);
  // 5000 N·m/s at 1 kHz: 5 N·m per cycle, then the 10 N·m limit
  EXPECT_NEAR(rig.driver.joint(0).commanded_nm, 5.0, 1e-9);
  (void)rig.cycle(big);
  (void)rig.cycle(big);
  EXPECT_NEAR(rig.driver.joint(0).commanded_nm, 10.0, 1e-9);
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
// the safe state.
TEST(ExoDriver, CycleDoesNotAllocate) {
  Rig rig(4);
  rig.boot();
  if (HasFatalFailure()) return;
  ASSERT_TRUE(rig.enableAll());
  const std::vector<double> tau = {0.3, -0.3, 0.1, 0.0};
  rig.seen_by_drives.reserve(1 << 16);
  std::int64_t allocs = 0;
  for (int k = 0; k < 1000; ++k) {
    ::hc::test::AllocGuard guard;
    rig.driver.receive(*rig.master, rig.bus->now());
    (void)rig.driver.send(*rig.master, tau, rig.bus->now());
    if (k == 900) rig.driver.requestSafeState(SafeReason::kRequested, rig.bus->now());
    allocs += static_cast<std::int64_t>(guard.allocations());
    rig.bus->advance(kPeriod);
    rig.pump();
  }
  EXPECT_EQ(allocs, 0);
}

}  // namespace
}  // namespace hc::hal
