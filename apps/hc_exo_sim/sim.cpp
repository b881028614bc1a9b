#include "sim.hpp"

#include <cinttypes>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "hc/rt/clock.hpp"

namespace hc::exosim {

Expected<RunReport> run(const Options& o, hal::CanTransport& bus, const std::atomic<bool>& stop) {
  auto configs = driveConfigs(o);
  if (!configs) return fail(configs.error());
  auto created = hal::DriveBus::create(bus, *configs);
  if (!created) return fail(created.error());
  hal::DriveBus& drives = *created;

  RunReport r;
  r.iface = o.iface;
  r.model = o.model;
  const auto period = static_cast<std::int64_t>(o.poll_us * 1e3);
  r.poll_period_us = static_cast<double>(period) * 1e-3;
  const std::int64_t start = monotonicNs();
  const std::int64_t end =
      o.duration_s > 0.0 ? start + static_cast<std::int64_t>(o.duration_s * 1e9) : INT64_MAX;
  std::int64_t next = start;
  while (!stop.load(std::memory_order_relaxed)) {
    const std::int64_t now = monotonicNs();
    if (now >= end) break;
    if (now - next > period) ++r.late_polls;
    drives.poll(now);
    ++r.polls;
    next += period;
    if (next < now) next = now;  // after a stall: no burst of catch-up polls
    sleepUntilNs(next);
  }
  r.elapsed_s = static_cast<double>(monotonicNs() - start) * 1e-9;
  r.bus = drives.stats();
  r.transport = bus.stats();
  for (std::size_t i = 0; i < drives.size(); ++i) {
    const hal::VirtualDrive& d = drives.drive(i);
    DriveReport dr;
    dr.node_id = d.nodeId();
    dr.counters = d.counters();
    dr.nmt = d.nmtState();
    dr.state = d.driveState();
    dr.silent = d.silent();
    dr.position_rad = d.positionRad();
    dr.velocity_rad_s = d.velocityRadS();
    dr.torque_nm = d.motorTorqueNm();
    dr.consumer_entry = d.consumerEntry(0);
    dr.heartbeat_error = d.heartbeatErrorActive();
    dr.last_heartbeat_event_ns = d.lastHeartbeatEventNs();
    r.drives.push_back(dr);
  }
  return r;
}

std::string reportText(const RunReport& r) {
  std::string s;
  char line[512];
  std::snprintf(line, sizeof line,
                "hc-exo-sim: %zu drives (%s) on %s for %.3f s, %" PRIu64
                " polls every %.0f us (%" PRIu64 " late)\n",
                r.drives.size(), r.model.c_str(), r.iface.c_str(), r.elapsed_s, r.polls,
                r.poll_period_us, r.late_polls);
  s += line;
  std::snprintf(line, sizeof line,
                "bus: %" PRIu64 " frames in, %" PRIu64 " out, %" PRIu64
                " retried; transport rx_dropped %" PRIu64 ", tx_no_buffer %" PRIu64
                ", tx_errors %" PRIu64 "\n",
                r.bus.rx_frames, r.bus.tx_frames, r.bus.tx_retried, r.transport.rx_dropped,
                r.transport.tx_no_buffer, r.transport.tx_errors);
  s += line;
  s += "node  in       out      sync     rpdo     tpdo     sdo   abort  hb     emcy  nmt           "
       "   "
       "cia402                 position[rad]  master lost\n";
  for (const DriveReport& d : r.drives) {
    const auto& c = d.counters;
    std::snprintf(line, sizeof line,
                  "%-5u %-8" PRIu64 " %-8" PRIu64 " %-8" PRIu64 " %-8" PRIu64 " %-8" PRIu64
                  " %-5" PRIu64 " %-6" PRIu64 " %-6" PRIu64 " %-5" PRIu64
                  " %-16s %-22s %+.5f       %" PRIu64 "%s\n",
                  d.node_id, c.frames_in, c.frames_out, c.syncs, c.rpdos, c.tpdos, c.sdo_requests,
                  c.sdo_aborts, c.heartbeats, c.emcys, hal::canopen::nmtStateName(d.nmt),
                  hal::cia402::stateName(d.state), d.position_rad, c.heartbeat_events,
                  d.silent ? " (silent)" : "");
    s += line;
  }
  return s;
}

std::string reportJson(const RunReport& r) {
  nlohmann::json j;
  j["iface"] = r.iface;
  j["model"] = r.model;
  j["elapsed_s"] = r.elapsed_s;
  j["poll_period_us"] = r.poll_period_us;
  j["polls"] = r.polls;
  j["late_polls"] = r.late_polls;
  j["bus"] = {{"rx_frames", r.bus.rx_frames},
              {"tx_frames", r.bus.tx_frames},
              {"tx_retried", r.bus.tx_retried},
              {"rx_dropped", r.transport.rx_dropped},
              {"tx_no_buffer", r.transport.tx_no_buffer},
              {"tx_errors", r.transport.tx_errors}};
  nlohmann::json drives = nlohmann::json::array();
  for (const DriveReport& d : r.drives) {
    const auto& c = d.counters;
    drives.push_back({{"node_id", d.node_id},
                      {"frames_in", c.frames_in},
                      {"frames_out", c.frames_out},
                      {"syncs", c.syncs},
                      {"rpdos", c.rpdos},
                      {"tpdos", c.tpdos},
                      {"sdo_requests", c.sdo_requests},
                      {"sdo_aborts", c.sdo_aborts},
                      {"heartbeats", c.heartbeats},
                      {"emcys", c.emcys},
                      {"rpdo_length_errors", c.rpdo_length_errors},
                      {"outbox_full", c.outbox_full},
                      {"nmt", hal::canopen::nmtStateName(d.nmt)},
                      {"cia402", hal::cia402::stateName(d.state)},
                      {"silent", d.silent},
                      {"position_rad", d.position_rad},
                      {"velocity_rad_s", d.velocity_rad_s},
                      {"torque_nm", d.torque_nm},
                      {"consumer_entry", d.consumer_entry},
                      {"heartbeats_consumed", c.heartbeats_consumed},
                      {"heartbeat_events", c.heartbeat_events},
                      {"heartbeat_error", d.heartbeat_error},
                      {"last_heartbeat_event_ns", d.last_heartbeat_event_ns}});
  }
  j["drives"] = drives;
  return j.dump(2) + "\n";
}

}  // namespace hc::exosim
