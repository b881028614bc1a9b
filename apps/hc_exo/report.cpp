#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "exo.hpp"
#include "hc/app/loop_report.hpp"
#include "hc/app/text.hpp"

namespace hc::exo {

namespace {

std::string hex(std::uint32_t v, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*" PRIX32, digits, v);
  return b;
}

nlohmann::json percentiles(const Percentiles& p) {
  return {{"p50", p.p50}, {"p99", p.p99}, {"max", p.max}};
}

}  // namespace

std::string reportText(const ScanReport& r) {
  std::string s;
  std::string line;
  line = app::strPrintf("hc-exo scan on %s (listened %.2f s): %zu drive(s)\n", r.iface.c_str(),
                        r.listen_s, r.drives.size());
  s += line;
  if (r.drives.empty()) {
    s += "no heartbeat heard: are the drives powered and on this bus (bit rate, termination)?\n";
    return s;
  }
  s += "node  nmt              device type  vendor      product     revision    serial      "
       "statusword  cia402\n";
  for (const ScanDrive& d : r.drives) {
    line = app::strPrintf("%-5u %-16s %-12s %-11s %-11s %-11s %-11s %-11s %s%s\n", d.node_id,
                          d.heard ? d.nmt.c_str() : "not heard", hex(d.device_type, 8).c_str(),
                          hex(d.vendor, 8).c_str(), hex(d.product, 8).c_str(),
                          hex(d.revision, 8).c_str(), hex(d.serial, 8).c_str(),
                          d.statusword ? hex(*d.statusword, 4).c_str() : "-", d.state.c_str(),
                          d.cia402 || d.device_type == 0 ? "" : " (not a CiA 402 servo drive)");
    s += line;
    if (!d.error.empty()) s += "      error: " + d.error + "\n";
  }
  return s;
}

std::string reportJson(const ScanReport& r) {
  nlohmann::json j;
  j["command"] = "scan";
  j["iface"] = r.iface;
  j["listen_s"] = r.listen_s;
  nlohmann::json drives = nlohmann::json::array();
  for (const ScanDrive& d : r.drives) {
    nlohmann::json e = {{"node_id", d.node_id},
                        {"heard", d.heard},
                        {"nmt", d.nmt},
                        {"state", d.state},
                        {"device_type", d.device_type},
                        {"cia402", d.cia402},
                        {"vendor_id", d.vendor},
                        {"product_code", d.product},
                        {"revision", d.revision},
                        {"serial", d.serial},
                        {"error", d.error}};
    e["statusword"] = d.statusword ? nlohmann::json(*d.statusword) : nlohmann::json(nullptr);
    drives.push_back(e);
  }
  j["drives"] = drives;
  return j.dump(2) + "\n";
}

std::string reportText(const RunReport& r) {
  std::string s;
  std::string line;
  line = app::strPrintf(
      "hc-exo run on %s%s%s%s: %zu drive(s), %.3g N*m at %.3g Hz for %.3g s at %.0f Hz\n",
      r.iface.empty() ? "?" : r.iface.c_str(), r.device_file.empty() ? "" : " (device ",
      r.device_file.c_str(), r.device_file.empty() ? "" : ")", r.drives.size(), r.torque_nm,
      r.frequency_hz, r.duration_s, r.rate_hz);
  s += line;
  line = app::strPrintf("ended: %s%s%s after %.3f s of profile, %" PRIu64 " cycles (%" PRIu64
                        " late, %" PRIu64 " missed)\n",
                        runEndName(r.ended), r.message.empty() ? "" : ": ", r.message.c_str(),
                        r.elapsed_s, r.cycles, r.late_cycles, r.missed_cycles);
  s += line;
  const LoopFigures& f = r.loop;
  if (r.ended != RunEnd::kBootFailed) {
    s += app::strPrintf("loop: %" PRIu64
                        " overruns; deadline monitor: budget %.0f us, hard limit "
                        "%.0f us, %u overruns in a row, %" PRIu64 " safe-state requests; %" PRIu64
                        " cycles sent the safe command\n",
                        f.overruns, f.budget_us, f.hard_limit_us, f.max_consecutive_overruns,
                        f.monitor_requests, f.safe_cycles);
    s += app::strPrintf("%-22s %9s %9s %9s\n", "[us]", "p50", "p99", "max");
    auto row = [&](const char* name, const Percentiles& p) {
      s += app::strPrintf("%-22s %9.1f %9.1f %9.1f\n", name, p.p50, p.p99, p.max);
    };
    row("wake-up latency", f.wake_us);
    row("cycle (all phases)", f.cycle_us);
    row("  read (drives)", f.read_us);
    row("  hook (profile)", f.hook_us);
    row("  write (drives)", f.write_us);
    if (f.fault != "none") s += "loop safe state: " + f.fault_description + "\n";
    s += app::faultLogText(f.fault_log, r.drives.size());
  }
  line = app::strPrintf("feedback age limit: %u periods (%.3g ms)\n", r.max_feedback_age_periods,
                        r.max_feedback_age_ms);
  s += line;
  if (r.drives_watch_master) {
    line = app::strPrintf("the drives watch hc-exo: heartbeat of node %u every %.0f ms (%" PRIu64
                          " sent); a drive that hears none for %.0f ms stops by itself (%s)\n",
                          r.master_node_id, r.master_heartbeat_ms, r.master_heartbeats,
                          r.consumer_timeout_ms, r.comm_error_reaction.c_str());
  } else {
    line = app::strPrintf(
        "the drives do NOT watch hc-exo (--master-heartbeat-ms 0): they hold their "
        "last command if hc-exo dies\n");
  }
  s += line;
  line = app::strPrintf("bus: %s, %" PRIu64 " frames in, %" PRIu64 " out, %" PRIu64
                        " dropped, %" PRIu64 " refused, %" PRIu64 " errors\n",
                        r.bus_state.c_str(), r.bus.rx_frames, r.bus.tx_frames, r.bus.rx_dropped,
                        r.bus.tx_no_buffer, r.bus.tx_errors);
  s += line;
  if (r.buses.size() > 1) {
    for (const RunBus& b : r.buses) {
      s += app::strPrintf("  bus '%s' (%s): %s, %" PRIu64 " frames in, %" PRIu64 " out, %" PRIu64
                          " dropped, %" PRIu64 " refused, %" PRIu64 " errors\n",
                          b.name.c_str(), b.iface.c_str(), b.state.c_str(), b.stats.rx_frames,
                          b.stats.tx_frames, b.stats.rx_dropped, b.stats.tx_no_buffer,
                          b.stats.tx_errors);
    }
  }
  int width = 9;
  for (const RunDrive& d : r.drives) width = std::max(width, static_cast<int>(d.joint.size()));
  s += app::strPrintf(
      "node  %-*s state                 nmt          position [rad]         "
      "velocity [rad/s]       |tau|max  tpdo     missed emcy  age max [ms]\n",
      width, "joint");
  for (const RunDrive& d : r.drives) {
    line = app::strPrintf(
        "%-5u %-*s %-21s %-12s %+9.4f .. %+9.4f  %+9.4f .. %+9.4f  %8.3f  %-8" PRIu64 " %-6" PRIu64
        " %-5" PRIu64 " %.3g\n",
        d.node_id, width, d.joint.c_str(), d.state.c_str(), d.nmt.c_str(), d.position_min_rad,
        d.position_max_rad, d.velocity_min_rad_s, d.velocity_max_rad_s, d.torque_max_nm, d.tpdos,
        d.missed_pdos, d.emcys, d.feedback_age_max_ms);
    s += line;
    if (!d.scaling.empty()) s += "      scaling: " + d.scaling + "\n";
    for (const std::string& fault : d.faults) s += "      fault: " + fault + "\n";
  }
  return s;
}

std::string reportJson(const RunReport& r) {
  nlohmann::json j;
  j["command"] = "run";
  j["iface"] = r.iface;
  j["device"] = r.device;
  j["device_file"] = r.device_file;
  j["rate_hz"] = r.rate_hz;
  j["duration_s"] = r.duration_s;
  j["torque_nm"] = r.torque_nm;
  j["frequency_hz"] = r.frequency_hz;
  j["elapsed_s"] = r.elapsed_s;
  j["max_feedback_age_periods"] = r.max_feedback_age_periods;
  j["max_feedback_age_ms"] = r.max_feedback_age_ms;
  j["master"] = {{"drives_watch_master", r.drives_watch_master},
                 {"node_id", r.master_node_id},
                 {"heartbeat_ms", r.master_heartbeat_ms},
                 {"consumer_timeout_ms", r.consumer_timeout_ms},
                 {"comm_error_reaction", r.comm_error_reaction},
                 {"heartbeats", r.master_heartbeats}};
  j["cycles"] = r.cycles;
  j["late_cycles"] = r.late_cycles;
  j["missed_cycles"] = r.missed_cycles;
  j["enabled_after_cycles"] = r.enabled_after_cycles;
  j["ended"] = runEndName(r.ended);
  j["reason"] = r.reason;
  j["message"] = r.message;
  j["bus"] = {{"state", r.bus_state},
              {"rx_frames", r.bus.rx_frames},
              {"tx_frames", r.bus.tx_frames},
              {"rx_dropped", r.bus.rx_dropped},
              {"tx_no_buffer", r.bus.tx_no_buffer},
              {"tx_errors", r.bus.tx_errors},
              {"error_frames", r.bus.error_frames}};
  nlohmann::json buses = nlohmann::json::array();
  for (const RunBus& b : r.buses) {
    buses.push_back({{"name", b.name},
                     {"iface", b.iface},
                     {"state", b.state},
                     {"rx_frames", b.stats.rx_frames},
                     {"tx_frames", b.stats.tx_frames},
                     {"rx_dropped", b.stats.rx_dropped},
                     {"tx_no_buffer", b.stats.tx_no_buffer},
                     {"tx_errors", b.stats.tx_errors},
                     {"error_frames", b.stats.error_frames}});
  }
  j["buses"] = buses;
  const LoopFigures& f = r.loop;
  j["loop"] = {{"overruns", f.overruns},
               {"missed_cycles", r.missed_cycles},
               {"late_cycles", r.late_cycles},
               {"monitor_requests", f.monitor_requests},
               {"safe_cycles", f.safe_cycles},
               {"cycle_budget_us", f.budget_us},
               {"hard_limit_us", f.hard_limit_us},
               {"max_consecutive_overruns", f.max_consecutive_overruns},
               {"wake_latency_us", percentiles(f.wake_us)},
               {"cycle_us", percentiles(f.cycle_us)},
               {"phase_us",
                {{"read", percentiles(f.read_us)},
                 {"hook", percentiles(f.hook_us)},
                 {"write", percentiles(f.write_us)}}},
               {"safe_state", f.fault},
               {"safe_state_description", f.fault_description},
               {"fault_log", app::faultLogJson(f.fault_log, r.drives.size(), false)}};
  nlohmann::json drives = nlohmann::json::array();
  for (const RunDrive& d : r.drives) {
    nlohmann::json e = {{"node_id", d.node_id},
                        {"joint", d.joint},
                        {"bus", d.bus},
                        {"state", d.state},
                        {"nmt", d.nmt},
                        {"faults", d.faults},
                        {"emcys", d.emcys},
                        {"last_emcy_code", d.last_emcy_code},
                        {"tpdos", d.tpdos},
                        {"missed_pdos", d.missed_pdos},
                        {"feedback_age_max_ms", d.feedback_age_max_ms},
                        {"torque_max_nm", d.torque_max_nm},
                        {"scaling", d.scaling}};
    if (d.seen) {
      e["position_rad"] = {{"min", d.position_min_rad}, {"max", d.position_max_rad}};
      e["velocity_rad_s"] = {{"min", d.velocity_min_rad_s}, {"max", d.velocity_max_rad_s}};
    } else {
      e["position_rad"] = nullptr;
      e["velocity_rad_s"] = nullptr;
    }
    e["identity"] = {
        {"device_type", d.identity.device_type}, {"vendor_id", d.identity.vendor},
        {"product_code", d.identity.product},    {"revision", d.identity.revision},
        {"serial", d.identity.serial},           {"rated_torque_mnm", d.identity.rated_torque_mnm}};
    drives.push_back(e);
  }
  j["drives"] = drives;
  return j.dump(2) + "\n";
}

}  // namespace hc::exo
