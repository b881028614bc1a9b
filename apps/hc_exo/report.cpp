#include <cinttypes>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "exo.hpp"
#include "hc/app/text.hpp"

namespace hc::exo {

namespace {

std::string hex(std::uint32_t v, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*" PRIX32, digits, v);
  return b;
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
      "hc-exo run on %s: %zu drive(s), %.3g N*m at %.3g Hz for %.3g s at %.0f Hz\n",
      r.iface.c_str(), r.drives.size(), r.torque_nm, r.frequency_hz, r.duration_s, r.rate_hz);
  s += line;
  line = app::strPrintf("ended: %s%s%s after %.3f s of profile, %" PRIu64 " cycles (%" PRIu64
                        " late, %" PRIu64 " missed)\n",
                        runEndName(r.ended), r.message.empty() ? "" : ": ", r.message.c_str(),
                        r.elapsed_s, r.cycles, r.late_cycles, r.missed_cycles);
  s += line;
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
  s += "node  joint     state                 nmt          position [rad]         velocity "
       "[rad/s]       |tau|max  tpdo     missed emcy  age max [ms]\n";
  for (const RunDrive& d : r.drives) {
    line = app::strPrintf(
        "%-5u %-9s %-21s %-12s %+9.4f .. %+9.4f  %+9.4f .. %+9.4f  %8.3f  %-8" PRIu64 " %-6" PRIu64
        " %-5" PRIu64 " %.3g\n",
        d.node_id, d.joint.c_str(), d.state.c_str(), d.nmt.c_str(), d.position_min_rad,
        d.position_max_rad, d.velocity_min_rad_s, d.velocity_max_rad_s, d.torque_max_nm, d.tpdos,
        d.missed_pdos, d.emcys, d.feedback_age_max_ms);
    s += line;
    if (!d.scaling.empty()) s += "      scaling: " + d.scaling + "\n";
    for (const std::string& f : d.faults) s += "      fault: " + f + "\n";
  }
  return s;
}

std::string reportJson(const RunReport& r) {
  nlohmann::json j;
  j["command"] = "run";
  j["iface"] = r.iface;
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
  nlohmann::json drives = nlohmann::json::array();
  for (const RunDrive& d : r.drives) {
    nlohmann::json e = {{"node_id", d.node_id},
                        {"joint", d.joint},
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
