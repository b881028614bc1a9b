#pragma once
// The test rig of the exoskeleton driver: an ExoDriver on the in-process virtual
// bus with N simulated CiA 402 drives (a one-bus hal::SimulatedExo, booted by
// boot(); the driver is its bus's), and a sniffer port on the same bus that
// logs, cycle by cycle, what the master put on the bus (RPDO1 controlword and
// target torque of every drive, the SYNC) and what arrived for that cycle's
// receive() (TPDO1 statusword, TPDO2, heartbeats, EMCYs). Assertions on the log
// are about frames on the bus, not about the driver's own latch.
//
// One cycle c at bus time t_c = cycleTime(c): the driver's receive(t_c) and
// send(t_c) (RPDOs + SYNC, delivered at t_c), the sniffer's drain (the drives'
// frames due by t_c: exactly those receive() read, and the master's frames of
// t_c), then the drives: half a period later they take the SYNC (apply the RPDOs,
// answer with their TPDOs), and they tick again at t_c + period.
//
// The master can also be absent (drivesOnly(): a crashed or frozen master) while
// the drives go on ticking every half period, and frames can be kept from the
// drives (drop_to_drives: e.g. the master's heartbeat lost on the way).

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "hc/hal/can_exo.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/hal/virtual_drive.hpp"

namespace hc::hal::test {

constexpr std::int64_t kPeriod = 1'000'000;  // 1 kHz

/// What the sniffer saw in one cycle.
struct CycleLog {
  struct Rpdo {
    bool seen = false;
    std::uint16_t cw = 0;
    std::int16_t torque = 0;  ///< per mille of rated torque
  };
  std::int64_t t_ns = 0;
  bool sync = false;                     ///< the master's SYNC went out
  std::array<Rpdo, kMaxDrives> rpdo{};   ///< the master's RPDO1 per drive
  std::array<bool, kMaxDrives> tpdo1{};  ///< arrived for this cycle's receive()
  std::array<bool, kMaxDrives> tpdo2{};
  std::array<cia402::State, kMaxDrives> tpdo1_state{};  ///< from the last TPDO1's statusword
  std::array<bool, kMaxDrives> heartbeat{};
  std::array<std::uint16_t, kMaxDrives> emcy{};  ///< a non-zero EMCY error code, else 0
  /// The NMT state drive i's heartbeat reported in this cycle (only where heartbeat[i]).
  std::array<canopen::NmtState, kMaxDrives> heartbeat_state{};
  bool master_heartbeat = false;  ///< the master's heartbeat went out (0x700 + master id)
  bool master_sent = false;       ///< the master ran this cycle (receive + send)

  /// Every drive got torque 0 with quick stop (0x0002) or disable voltage (0x0000).
  bool allSafe(std::size_t n) const {
    for (std::size_t i = 0; i < n; ++i) {
      if (!rpdo[i].seen || rpdo[i].torque != 0) return false;
      if (rpdo[i].cw != cia402::kCwQuickStop && rpdo[i].cw != cia402::kCwDisableVoltage) {
        return false;
      }
    }
    return true;
  }
  bool anyRpdo(std::size_t n) const {
    for (std::size_t i = 0; i < n; ++i) {
      if (rpdo[i].seen) return true;
    }
    return false;
  }
  /// Some RPDO carries torque or the enable-operation controlword.
  bool anyTorqueOrEnable(std::size_t n) const {
    for (std::size_t i = 0; i < n; ++i) {
      if (rpdo[i].seen && (rpdo[i].torque != 0 || rpdo[i].cw == cia402::kCwEnableOperation)) {
        return true;
      }
    }
    return false;
  }
};

/// Decodes what one bus's sniffer port saw into a CycleLog: the master's RPDO1
/// and SYNC, the drives' TPDOs, heartbeats and EMCYs, the master's heartbeat.
/// Drive i of the log is the drive with node id nodes[i].
struct BusSniffer {
  VirtualBusPort* port = nullptr;
  std::array<std::uint8_t, kMaxDrives> nodes{};
  std::size_t n = 0;
  std::uint8_t master_node_id = 127;
  std::array<CanFrame, 64> frames{};

  // reads everything the port has, into `c` (nullptr: discards)
  void drain(CycleLog* c) {
    while (true) {
      const std::size_t got = port->receive(frames);
      for (std::size_t k = 0; c != nullptr && k < got; ++k) note(frames[k], *c);
      if (got < frames.size()) break;
    }
  }

  void note(const CanFrame& f, CycleLog& c) const {
    if (f.error || f.extended) return;
    if (f.id == canopen::kSyncId && f.len == 0) {
      c.sync = true;
      return;
    }
    if (f.id == canopen::kHeartbeatBase + master_node_id && f.len == 1) {
      c.master_heartbeat = true;
      return;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t node = nodes[i];
      if (f.id == 0x200 + node && f.len == 4) {
        c.rpdo[i].seen = true;
        c.rpdo[i].cw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
        c.rpdo[i].torque = static_cast<std::int16_t>(f.data[2] | f.data[3] << 8);
      } else if (f.id == 0x180 + node && f.len == 6) {
        c.tpdo1[i] = true;
        c.tpdo1_state[i] =
            cia402::decodeStatusword(static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8));
      } else if (f.id == 0x280 + node && f.len == 6) {
        c.tpdo2[i] = true;
      } else if (f.id == 0x700 + node && f.len == 1) {
        c.heartbeat[i] = true;
        c.heartbeat_state[i] = static_cast<canopen::NmtState>(f.data[0]);
      } else if (f.id == 0x080 + node && f.len == 8) {
        const auto code = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
        if (code != 0) c.emcy[i] = code;
      }
    }
  }
};

struct RigOptions {
  int drives = 4;
  std::uint32_t max_feedback_age_periods = 3;
  std::uint16_t heartbeat_producer_ms = 50;
  double heartbeat_timeout_ms = 200.0;
  std::int64_t quick_stop_ns = 20'000'000;  ///< the simulated drives' quick stop time
  // the drives watch the master (ExoDriverConfig's fields of the same names)
  std::uint16_t master_heartbeat_ms = ExoDriverConfig{}.master_heartbeat_ms;
  std::uint16_t consumer_timeout_ms = ExoDriverConfig{}.consumer_timeout_ms;
  canopen::CommErrorReaction comm_error_reaction = ExoDriverConfig{}.comm_error_reaction;
  /// Changes drive i's simulation before it is built (e.g. no heartbeat consumer).
  std::function<void(VirtualDriveConfig&, int)> drive_setup;
};

/// The device of an ExoRig: one in-process bus "bus", drives j0..jN-1 at node ids
/// 1..N, 4096 counts/rev, gear 100, the drive's rated torque, torque limit 10 N·m
/// and rate 5000 N·m/s, the simulated joints of JointPhysics{} without operator.
inline DeviceConfig rigDevice(const RigOptions& o) {
  DeviceConfig d;
  d.name = "rig";
  d.urdf = "exo4";
  d.buses.push_back({.name = "bus", .interface = "virtual", .bitrate = 0});
  d.heartbeat_producer_ms = o.heartbeat_producer_ms;
  d.heartbeat_timeout_ms = o.heartbeat_timeout_ms;
  d.max_feedback_age_periods = o.max_feedback_age_periods;
  d.master_heartbeat_ms = o.master_heartbeat_ms;
  d.consumer_timeout_ms = o.consumer_timeout_ms;
  d.comm_error_reaction = o.comm_error_reaction;
  for (int i = 0; i < o.drives; ++i) {
    DeviceJointConfig j;
    j.joint = "j" + std::to_string(i);
    j.bus = "bus";
    j.node_id = static_cast<std::uint8_t>(i + 1);
    j.gear_ratio = 100.0;
    j.encoder_counts_per_rev = 4096.0;
    j.rated_torque_nm = 0.0;  // the drive's: the driver must read it
    j.torque_limit_nm = 10.0;
    j.torque_rate_nm_s = 5000.0;
    d.joints.push_back(j);
    SimulatedJointConfig s;
    s.joint = j.joint;
    s.operator_stiffness_nm_per_rad = 0.0;
    s.operator_damping_nm_s_per_rad = 0.0;
    d.simulation.push_back(s);
  }
  return d;
}

/// The ExoRig's SimulatedExo, not booted: its drives as the rig has them.
inline std::unique_ptr<SimulatedExo> rigExo(const RigOptions& o, const FaultInjection& faults,
                                            int faulty) {
  SimulatedExoOptions so;
  so.boot = false;
  so.drive_setup = [&](VirtualDriveConfig& dc, std::size_t joint) {
    const int i = static_cast<int>(joint);
    dc.physics = JointPhysics{};  // the drives' defaults, no operator
    dc.operator_arm = OperatorModel{};
    dc.scaling.rated_torque_mnm = 250.0 + 50.0 * i;  // the driver must read these
    dc.quick_stop_ns = o.quick_stop_ns;
    if (i == faulty) dc.faults = faults;
    if (o.drive_setup) o.drive_setup(dc, i);
  };
  auto x = SimulatedExo::create(rigDevice(o), so);
  if (!x) {
    ADD_FAILURE() << x.error().message;
    std::abort();
  }
  return std::move(*x);
}

struct ExoRig {
  RigOptions options;
  std::unique_ptr<SimulatedExo> sim;
  VirtualBus* bus = &sim->bus(0);
  VirtualBusPort* master = &sim->master(0);
  BusSniffer sniff;
  std::vector<VirtualDrive*> drives;
  ExoDriverConfig config;
  ExoDriver& driver = sim->exo().driver(0);
  std::vector<CycleLog> log;  // one per cycle(), reserved: no allocation while cycling
  bool logging = true;
  /// Frames for which this returns true never reach the drives (the sniffer sees them).
  std::function<bool(const CanFrame&)> drop_to_drives;
  /// Called after every pump of the drives with the bus time (the drives' side).
  std::function<void(std::int64_t)> on_pump;
  std::uint64_t master_heartbeats_to_drives = 0;  ///< delivered to the drives
  std::int64_t last_master_heartbeat_to_drives_ns = 0;

  explicit ExoRig(const RigOptions& o = {}, FaultInjection faults = {}, int faulty = -1)
      : options(o), sim(rigExo(o, faults, faulty)), config(makeConfig(o)) {
    sniff.port = bus->attach("sniffer").value();
    sniff.n = static_cast<std::size_t>(o.drives);
    sniff.master_node_id = config.master_node_id;
    for (std::size_t i = 0; i < sniff.n; ++i) {
      sniff.nodes[i] = static_cast<std::uint8_t>(i + 1);
      drives.push_back(&sim->drive(i));
    }
    sim->drives(0).setFilter(&ExoRig::filter, this);
    log.reserve(1 << 16);
  }
  ExoRig(const ExoRig&) = delete;
  ExoRig& operator=(const ExoRig&) = delete;

  /// The driver configuration the rig's device gives its bus.
  static ExoDriverConfig makeConfig(const RigOptions& o) {
    return exoDriverConfigFor(rigDevice(o), 0);
  }

  std::size_t n() const { return drives.size(); }
  std::int64_t now() const { return bus->now(); }

  // what the drives receive: counted, and kept from them where the test says so
  static bool filter(const CanFrame& f, std::int64_t t, void* user) noexcept {
    auto* r = static_cast<ExoRig*>(user);
    if (r->drop_to_drives && r->drop_to_drives(f)) return true;
    if (f.id == canopen::kHeartbeatBase + r->config.master_node_id && f.len == 1) {
      ++r->master_heartbeats_to_drives;
      r->last_master_heartbeat_to_drives_ns = t;
    }
    return false;
  }

  // the drives' side, at the bus's time: deliver, tick, send what they produced
  void pump() {
    sim->poll(bus->now());
    if (on_pump) on_pump(bus->now());
  }

  void boot() {
    auto r = sim->exo().boot(
        [&] {
          bus->advance(100'000);
          pump();
        },
        [&] { return bus->now(); });
    ASSERT_TRUE(r) << r.error().message;
    drainSniffer(nullptr);  // the boot's frames
  }

  // reads everything the sniffer has, into `c` (nullptr: discards)
  void drainSniffer(CycleLog* c) { sniff.drain(c); }

  /// One control cycle (see the file comment); returns send()'s status.
  Status cycle(std::span<const double> tau) {
    const std::int64_t t = bus->now();
    driver.receive(*master, t);
    const Status s = driver.send(*master, tau, t);
    if (logging) {
      CycleLog c;
      c.t_ns = t;
      c.master_sent = true;
      drainSniffer(&c);
      log.push_back(c);
    } else {
      drainSniffer(nullptr);
    }
    bus->advance(kPeriod / 2);
    pump();
    bus->advance(kPeriod / 2);
    pump();
    return s;
  }
  /// One period without the master (it crashed or froze): only the drives run,
  /// as in cycle(); the sniffer's log goes on.
  void drivesOnly() {
    if (logging) {
      CycleLog c;
      c.t_ns = bus->now();
      drainSniffer(&c);
      log.push_back(c);
    } else {
      drainSniffer(nullptr);
    }
    bus->advance(kPeriod / 2);
    pump();
    bus->advance(kPeriod / 2);
    pump();
  }
  Status cycle(double tau_all) {
    std::array<double, kMaxDrives> t{};
    t.fill(tau_all);
    return cycle(std::span<const double>(t.data(), n()));
  }

  /// requestEnable, then cycles with torque 0 until every drive reports operation enabled.
  bool enableAll(int max_cycles = 10) {
    if (!driver.requestEnable(bus->now()).isOk()) return false;
    for (int k = 0; k < max_cycles; ++k) {
      (void)cycle(0.0);
      if (driver.allEnabled()) return true;
    }
    return false;
  }

  /// The cycle index the next cycle() will log.
  long next() const { return static_cast<long>(log.size()); }

  /// Drive i's time since power-on now [ns] (its fault schedule's clock).
  std::int64_t driveTime(std::size_t i) const { return bus->now() - drives[i]->powerOnNs(); }

  // ---- bounds computed from the log and the configuration ----

  /// The first logged cycle >= from whose RPDOs are all safe, or -1.
  long firstSafe(long from) const {
    for (long c = from; c < next(); ++c) {
      if (log[static_cast<std::size_t>(c)].allSafe(n())) return c;
    }
    return -1;
  }
  /// The first cycle c > after with t_c − t_after > limit_ns (a timeout that
  /// counts from what arrived for cycle `after`'s receive), by the period grid.
  long timeoutCycle(long after, std::int64_t limit_ns) const {
    return after + static_cast<long>(limit_ns / kPeriod) + 1;
  }
  /// The last cycle in [from, next) in which drive i's heartbeat arrived, or -1.
  long lastHeartbeat(std::size_t i, long from = 0) const {
    long last = -1;
    for (long c = from; c < next(); ++c) {
      if (log[static_cast<std::size_t>(c)].heartbeat[i]) last = c;
    }
    return last;
  }
  /// The last cycle before the first one >= from without drive i's TPDO1 + TPDO2.
  long lastTpdoPairBeforeGap(std::size_t i, long from) const {
    for (long c = from; c < next(); ++c) {
      const CycleLog& l = log[static_cast<std::size_t>(c)];
      if (!(l.tpdo1[i] && l.tpdo2[i])) return c - 1;
    }
    return -1;
  }
  /// The last logged cycle whose frames carried the master's heartbeat, or -1.
  long lastMasterHeartbeat() const {
    for (long c = next() - 1; c >= 0; --c) {
      if (log[static_cast<std::size_t>(c)].master_heartbeat) return c;
    }
    return -1;
  }
  /// The first cycle >= from in which a non-zero EMCY of drive i arrived, or -1.
  long firstEmcy(std::size_t i, long from) const {
    for (long c = from; c < next(); ++c) {
      if (log[static_cast<std::size_t>(c)].emcy[i] != 0) return c;
    }
    return -1;
  }
  /// The first cycle >= from in which drive i's TPDO1 reported a state other than
  /// operation enabled, or -1.
  long firstNotEnabled(std::size_t i, long from) const {
    for (long c = from; c < next(); ++c) {
      const CycleLog& l = log[static_cast<std::size_t>(c)];
      if (l.tpdo1[i] && l.tpdo1_state[i] != cia402::State::kOperationEnabled) return c;
    }
    return -1;
  }
};

}  // namespace hc::hal::test
