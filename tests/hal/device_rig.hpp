#pragma once
// The test rig of a device on several buses: a hal::SimulatedExo from a
// DeviceConfig (one in-process bus per DeviceBusConfig, simulated drives) with a
// sniffer port on every bus that logs, cycle by cycle, what the master put on
// that bus (RPDO1 controlword and torque per drive, SYNC, its heartbeat) and what
// the drives sent (BusSniffer of exo_rig.hpp). Assertions are about frames on
// each bus.
//
// One cycle c at t_c: the device's read(t_c) and write(t_c) (every bus: RPDOs +
// SYNC), the sniffers' drain, then the drives at t_c + period/2 (they take the
// SYNC, answer with TPDOs) and at t_c + period.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "exo_rig.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"

namespace hc::hal::test {

struct DeviceRig {
  std::unique_ptr<SimulatedExo> sim;
  std::vector<BusSniffer> sniffers;         // per bus
  std::vector<std::vector<CycleLog>> logs;  // per bus, one per cycle
  std::int64_t period_ns = kPeriod;

  /// The SimulatedExo of `device` (booted unless options say otherwise), a sniffer per bus.
  explicit DeviceRig(const DeviceConfig& device, SimulatedExoOptions options = {}) {
    auto x = SimulatedExo::create(device, options);
    if (!x) {
      ADD_FAILURE() << x.error().message;
      return;
    }
    sim = std::move(*x);
    period_ns = static_cast<std::int64_t>(1e9 / device.rate_hz);
    sniffers.resize(sim->busCount());
    logs.resize(sim->busCount());
    for (std::size_t b = 0; b < sim->busCount(); ++b) {
      BusSniffer& s = sniffers[b];
      s.port = sim->attachSniffer(b).value();
      s.master_node_id = device.master_node_id;
      for (std::size_t i = 0; i < device.joints.size(); ++i) {
        if (sim->exo().jointBus(i) != b) continue;
        s.nodes[sim->exo().jointDrive(i)] = device.joints[i].node_id;
        ++s.n;
      }
      logs[b].reserve(1 << 15);
    }
  }
  bool ok() const { return sim != nullptr; }

  std::int64_t now() const { return sim->now(); }
  long next() const { return static_cast<long>(logs[0].size()); }
  const CycleLog& at(std::size_t bus, long c) const {
    return logs[bus][static_cast<std::size_t>(c)];
  }
  std::size_t drivesOn(std::size_t bus) const { return sniffers[bus].n; }

  /// One cycle (see the file comment); returns write()'s status.
  Status cycle(std::span<const double> tau) {
    const std::int64_t t = sim->now();
    sim->read(t);
    const Status s = sim->write(tau, t);
    for (std::size_t b = 0; b < sniffers.size(); ++b) {
      CycleLog c;
      c.t_ns = t;
      c.master_sent = true;
      sniffers[b].drain(&c);
      logs[b].push_back(c);
    }
    sim->poll(t + period_ns / 2);
    sim->poll(t + period_ns);
    return s;
  }
  Status cycle(double tau_all) {
    std::array<double, kMaxDrives> t{};
    t.fill(tau_all);
    return cycle(std::span<const double>(t.data(), sim->jointCount()));
  }

  /// requestEnable, then cycles with torque 0 until every drive reports operation enabled.
  bool enableAll(int max_cycles = 10) {
    if (!sim->requestEnable(sim->now()).isOk()) return false;
    for (int k = 0; k < max_cycles; ++k) {
      (void)cycle(0.0);
      if (sim->allEnabled()) return true;
    }
    return false;
  }

  /// Every bus's RPDOs in cycle c carry torque 0 and quick stop / disable voltage.
  bool allBusesSafe(long c) const {
    for (std::size_t b = 0; b < logs.size(); ++b) {
      if (!at(b, c).allSafe(drivesOn(b))) return false;
    }
    return true;
  }
  /// The first cycle >= from in which bus b's RPDOs are all safe, or -1.
  long firstSafe(std::size_t b, long from) const {
    for (long c = from; c < next(); ++c) {
      if (at(b, c).allSafe(drivesOn(b))) return c;
    }
    return -1;
  }
  /// Some RPDO on some bus in [from, to) carries torque or enable operation.
  bool anyTorqueOrEnable(long from, long to) const {
    for (std::size_t b = 0; b < logs.size(); ++b) {
      for (long c = from; c < to; ++c) {
        if (at(b, c).anyTorqueOrEnable(drivesOn(b))) return true;
      }
    }
    return false;
  }
};

}  // namespace hc::hal::test
