#include "hc/hal/device_config.hpp"

#include <cmath>
#include <cstdio>
#include <string>

#include "hc/hal/canopen.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::hal {

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

bool nameChars(const std::string& s) {
  for (const char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return !s.empty();
}

// "joints[2] (r_elbow)"
std::string where(const char* list, std::size_t i, const std::string& name) {
  return std::string(list) + "[" + std::to_string(i) + "]" +
         (name.empty() ? std::string() : " (" + name + ")");
}

// a field of the device itself: "rate_hz must be ..."
Unexpected<Error> top(const std::string& what) { return fail(StatusCode::kInvalidArgument, what); }

Unexpected<Error> bad(const std::string& field, const std::string& what) {
  return fail(StatusCode::kInvalidArgument, field + ": " + what);
}

// a finite number in (lo, hi] or [lo, hi]
bool inRange(double v, double lo, double hi, bool lo_open) {
  if (!std::isfinite(v)) return false;
  return (lo_open ? v > lo : v >= lo) && v <= hi;
}

}  // namespace

Expected<void> validateDeviceConfig(const DeviceConfig& c) {
  // ---- the device ----
  if (!inRange(c.rate_hz, 0.0, 10000.0, true)) {
    return top("rate_hz must be in (0, 10000] Hz, is " + num(c.rate_hz));
  }
  if (c.heartbeat_producer_ms == 0) {
    return top("heartbeat_producer_ms must be > 0 (the drives' heartbeat period, 0x1017)");
  }
  if (!std::isfinite(c.heartbeat_timeout_ms) ||
      !(c.heartbeat_timeout_ms > 1.5 * c.heartbeat_producer_ms)) {
    return top("heartbeat_timeout_ms must exceed 1.5 x heartbeat_producer_ms (" +
               num(1.5 * c.heartbeat_producer_ms) + " ms), is " + num(c.heartbeat_timeout_ms));
  }
  if (c.max_feedback_age_periods < 1 || c.max_feedback_age_periods > 100000) {
    return top("max_feedback_age_periods must be 1..100000, is " +
               std::to_string(c.max_feedback_age_periods));
  }
  if (!canopen::validNodeId(c.master_node_id)) {
    return top("master_node_id must be 1..127, is " + std::to_string(c.master_node_id));
  }
  const auto reaction = static_cast<int>(c.comm_error_reaction);
  if (reaction < 0 || reaction > 3) {
    return top(
        "comm_error_reaction must be no_action, fault_signal, disable_voltage or "
        "quick_stop (0..3), is " +
        std::to_string(reaction));
  }
  if (c.master_heartbeat_ms > 0 && c.consumer_timeout_ms < 2 * c.master_heartbeat_ms) {
    return top("consumer_timeout_ms must be at least 2 x master_heartbeat_ms (" +
               std::to_string(2 * c.master_heartbeat_ms) + " ms), is " +
               std::to_string(c.consumer_timeout_ms));
  }

  // ---- buses ----
  if (c.buses.empty() || c.buses.size() > kMaxBuses) {
    return bad("buses",
               std::to_string(c.buses.size()) + " buses, need 1.." + std::to_string(kMaxBuses));
  }
  for (std::size_t b = 0; b < c.buses.size(); ++b) {
    const DeviceBusConfig& bus = c.buses[b];
    const std::string at = where("buses", b, bus.name);
    if (!nameChars(bus.name)) {
      return bad(at, "name must be non-empty letters, digits, _ - . (joints refer to it)");
    }
    for (std::size_t k = 0; k < b; ++k) {
      if (c.buses[k].name == bus.name) {
        return bad(at, "name is also buses[" + std::to_string(k) + "]'s: bus names are unique");
      }
    }
    if (bus.interface.empty()) {
      return bad(at, "interface must be given (\"can0\", \"vcan0\", or \"virtual\")");
    }
    if (bus.bitrate > 1'000'000) {
      return bad(at,
                 "bitrate must be at most 1000000 bit/s (0: no bit rate, the budget is not "
                 "checked), is " +
                     std::to_string(bus.bitrate));
    }
    if (bus.fd) {
      if (bus.data_bitrate < bus.bitrate || bus.data_bitrate > 8'000'000) {
        return bad(at, "data_bitrate must be in [bitrate, 8000000] bit/s on an FD bus, is " +
                           std::to_string(bus.data_bitrate));
      }
    } else if (bus.data_bitrate != 0) {
      return bad(at, "data_bitrate is for fd buses (set fd: true, or leave it out)");
    }
    if (!inRange(bus.max_load, 0.0, 1.0, true)) {
      return bad(at, "max_load must be in (0, 1], is " + num(bus.max_load));
    }
  }

  // ---- joints ----
  if (c.joints.empty() || c.joints.size() > kMaxDrives) {
    return bad("joints", std::to_string(c.joints.size()) + " joints, need 1..kMaxDrives = " +
                             std::to_string(kMaxDrives) + " (all buses together)");
  }
  for (std::size_t i = 0; i < c.joints.size(); ++i) {
    const DeviceJointConfig& j = c.joints[i];
    const std::string at = where("joints", i, j.joint);
    if (j.joint.empty()) return bad(at, "joint must name a joint of the device's URDF");
    for (std::size_t k = 0; k < i; ++k) {
      if (c.joints[k].joint == j.joint) {
        return bad(at, "joint is also joints[" + std::to_string(k) + "]'s: one drive per joint");
      }
    }
    std::size_t bus = c.buses.size();
    for (std::size_t b = 0; b < c.buses.size(); ++b) {
      if (c.buses[b].name == j.bus) bus = b;
    }
    if (bus == c.buses.size()) {
      std::string names;
      for (const DeviceBusConfig& b : c.buses) names += (names.empty() ? "" : ", ") + b.name;
      return bad(at, "bus \"" + j.bus + "\" is none of the buses (" + names + ")");
    }
    if (!canopen::validNodeId(j.node_id)) {
      return bad(at, "node_id must be 1..127, is " + std::to_string(j.node_id));
    }
    if (j.node_id == c.master_node_id) {
      return bad(at, "node_id " + std::to_string(j.node_id) +
                         " is the master's (master_node_id): their heartbeats would collide");
    }
    for (std::size_t k = 0; k < i; ++k) {
      if (c.joints[k].bus == j.bus && c.joints[k].node_id == j.node_id) {
        return bad(at, "node_id " + std::to_string(j.node_id) + " is also joints[" +
                           std::to_string(k) + "] (" + c.joints[k].joint + ")'s on bus " + j.bus);
      }
    }
    // (per bus at most kMaxDrives follows from the total: one driver per bus holds kMaxDrives)
    if (!inRange(j.gear_ratio, 0.0, 1e6, true)) {
      return bad(at,
                 "gear_ratio must be > 0 (motor revolutions per joint revolution, up to "
                 "1e6), is " +
                     num(j.gear_ratio));
    }
    if (!inRange(j.encoder_counts_per_rev, 0.0, 4294967295.0, true)) {
      return bad(at,
                 "encoder_counts_per_rev must be > 0 (increments per motor revolution, up to "
                 "2^32 - 1), is " +
                     num(j.encoder_counts_per_rev));
    }
    if (!inRange(j.velocity_counts_per_s, 0.0, 1e9, true)) {
      return bad(at, "velocity_counts_per_s must be > 0 (counts/s per velocity unit), is " +
                         num(j.velocity_counts_per_s));
    }
    if (j.direction != 1 && j.direction != -1) {
      return bad(at, "direction must be 1 or -1, is " + std::to_string(j.direction));
    }
    if (!inRange(j.zero_offset_rad, -1e3, 1e3, false)) {
      return bad(at,
                 "zero_offset_rad must be finite, within 1000 rad, is " + num(j.zero_offset_rad));
    }
    if (!inRange(j.rated_torque_nm, 0.0, 4294967.295, false)) {
      return bad(at,
                 "rated_torque_nm must be >= 0 (0: the drive's 0x6076; up to 4294967.295 "
                 "N*m, 0x6076 is u32 mN*m), is " +
                     num(j.rated_torque_nm));
    }
    if (j.rated_torque_nm > 0.0 && j.rated_torque_nm < 1e-3) {
      return bad(at,
                 "rated_torque_nm must be 0 or at least 0.001 N*m (1 mN*m, 0x6076's unit), "
                 "is " +
                     num(j.rated_torque_nm));
    }
    if (!inRange(j.torque_limit_nm, 0.0, 1e4, true)) {
      return bad(at, "torque_limit_nm must be > 0 (up to 10000 N*m), is " + num(j.torque_limit_nm));
    }
    if (!inRange(j.torque_rate_nm_s, 0.0, 1e9, true)) {
      return bad(at, "torque_rate_nm_s must be > 0, is " + num(j.torque_rate_nm_s));
    }
  }
  for (std::size_t b = 0; b < c.buses.size(); ++b) {
    bool used = false;
    for (const DeviceJointConfig& j : c.joints) used = used || j.bus == c.buses[b].name;
    if (!used) return bad(where("buses", b, c.buses[b].name), "no joint is on this bus");
  }

  // ---- simulation ----
  for (std::size_t s = 0; s < c.simulation.size(); ++s) {
    const SimulatedJointConfig& m = c.simulation[s];
    const std::string at = where("simulation", s, m.joint);
    bool found = false;
    for (const DeviceJointConfig& j : c.joints) found = found || j.joint == m.joint;
    if (!found) return bad(at, "joint \"" + m.joint + "\" is none of the joints");
    for (std::size_t k = 0; k < s; ++k) {
      if (c.simulation[k].joint == m.joint) {
        return bad(at, "joint is also simulation[" + std::to_string(k) + "]'s");
      }
    }
    if (!inRange(m.inertia_kg_m2, 0.0, 1e3, true)) {
      return bad(at, "inertia_kg_m2 must be > 0 (up to 1000), is " + num(m.inertia_kg_m2));
    }
    const struct {
      const char* name;
      double v;
      double hi;
    } nonneg[] = {{"viscous_nm_s_per_rad", m.viscous_nm_s_per_rad, 1e4},
                  {"coulomb_nm", m.coulomb_nm, 1e4},
                  {"operator_stiffness_nm_per_rad", m.operator_stiffness_nm_per_rad, 1e6},
                  {"operator_damping_nm_s_per_rad", m.operator_damping_nm_s_per_rad, 1e4},
                  {"frequency_hz", m.frequency_hz, 1e3},
                  {"drive_gear_ratio", m.drive_gear_ratio, 1e6},
                  {"drive_encoder_counts_per_rev", m.drive_encoder_counts_per_rev, 4294967295.0},
                  {"drive_rated_torque_nm", m.drive_rated_torque_nm, 4294967.295}};
    for (const auto& f : nonneg) {
      if (!inRange(f.v, 0.0, f.hi, false)) {
        return bad(at, std::string(f.name) + " must be in [0, " + num(f.hi) + "], is " + num(f.v));
      }
    }
    const struct {
      const char* name;
      double v;
    } angles[] = {{"initial_position_rad", m.initial_position_rad},
                  {"offset_rad", m.offset_rad},
                  {"amplitude_rad", m.amplitude_rad},
                  {"phase_rad", m.phase_rad}};
    for (const auto& f : angles) {
      if (!inRange(f.v, -1e3, 1e3, false)) {
        return bad(at, std::string(f.name) + " must be finite, within 1000 rad, is " + num(f.v));
      }
    }
  }
  if (!c.simulation.empty()) {
    for (std::size_t i = 0; i < c.joints.size(); ++i) {
      bool found = false;
      for (const SimulatedJointConfig& m : c.simulation)
        found = found || m.joint == c.joints[i].joint;
      if (!found) {
        return bad("simulation", "no entry for joints[" + std::to_string(i) + "] (" +
                                     c.joints[i].joint + "): simulate every joint or none");
      }
    }
  }
  return {};
}

}  // namespace hc::hal
