#include "hc/app/device_file.hpp"

#include <cctype>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "hc/app/can_args.hpp"
#include "hc/app/yaml.hpp"
#include "hc/hal/can_exo.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::app {

namespace {

namespace fs = std::filesystem;
namespace y = yaml;
using y::At;
using y::MapView;
using y::Reader;

const y::DocumentKind kDeviceDocument{"device", 4};

/// Where each value of the file is, by field path ("joints[2].gear_ratio"), so that
/// what hal::validateDeviceConfig refuses is named at its line too.
using Lines = std::vector<std::pair<std::string, int>>;

void collectLines(const Reader& r, const At& at, Lines& out) {
  out.emplace_back(at.path, at.line);
  if (at.node.IsMap()) {
    for (const auto& [key, value] : y::entries(r, at)) collectLines(r, value, out);
  } else if (at.node.IsSequence()) {
    for (const At& item : y::items(r, at)) collectLines(r, item, out);
  }
}

int lineFor(const Lines& lines, const std::string& path) {
  for (const auto& [p, l] : lines) {
    if (p == path) return l;
  }
  return 0;
}

/// The line of the field a validateDeviceConfig message names: it begins
/// "<list>[i] (<name>): <field> ..." or "<field> ..." / "<field>: ...".
int lineOfMessage(const Lines& lines, std::string_view message) {
  const auto ident = [&](std::size_t from) {
    std::size_t to = from;
    while (to < message.size() &&
           (std::isalnum(static_cast<unsigned char>(message[to])) != 0 || message[to] == '_')) {
      ++to;
    }
    return to;
  };
  std::size_t end = ident(0);
  const std::string first(message.substr(0, end));
  if (end >= message.size() || message[end] != '[') return lineFor(lines, first);
  const std::size_t close = message.find(']', end);
  if (close == std::string_view::npos) return lineFor(lines, first);
  const std::string base(message.substr(0, close + 1));
  std::size_t at = close + 1;
  if (message.substr(at, 2) == " (") {
    const std::size_t paren = message.find("): ", at);
    if (paren == std::string_view::npos) return lineFor(lines, base);
    at = paren + 1;
  }
  if (message.substr(at, 2) == ": ") at += 2;
  const std::string field(message.substr(at, ident(at) - at));
  if (const int l = lineFor(lines, y::childPath(base, field)); !field.empty() && l > 0) return l;
  return lineFor(lines, base);
}

std::uint32_t u32(const Reader& r, const At& at) {
  return static_cast<std::uint32_t>(y::integerIn(r, at, 0, 4'294'967'295LL));
}
std::uint16_t u16(const Reader& r, const At& at) {
  return static_cast<std::uint16_t>(y::integerIn(r, at, 0, 65'535));
}
std::uint8_t nodeId(const Reader& r, const At& at) {
  return static_cast<std::uint8_t>(y::integerIn(r, at, 1, 127));
}

/// A name for reports and references: printable ASCII, 1 to 64 characters.
std::string printableName(const Reader& r, const At& at) {
  std::string s = y::nonEmptyText(r, at);
  bool ok = s.size() <= 64;
  for (const char c : s) ok = ok && c >= 0x20 && c < 0x7f;
  if (!ok) {
    r.fail(at, "'" + y::printable(s) + "' is not a name: 1 to 64 printable characters");
  }
  return s;
}

/// `urdf:` as a path: the shipped model's name as it is, an absolute path as it is,
/// else relative to `base_dir`; the file must exist.
std::string resolveUrdf(const Reader& r, const At& at, const fs::path& base_dir,
                        const char* base_what) {
  const std::string file = y::nonEmptyText(r, at);
  if (file == kShippedExoModel) return file;
  std::error_code ec;
  const fs::path f(file);
  const fs::path p = f.is_absolute() || base_dir.empty() ? f : base_dir / f;
  if (!fs::is_regular_file(p, ec)) {
    r.fail(at, "'" + y::printable(file) + "' is not a file (looked in " + base_what + ": '" +
                   y::printable(p.string()) + "'); '" + kShippedExoModel +
                   "' names the shipped exoskeleton model");
  }
  return p.lexically_normal().string();
}

hal::DeviceBusConfig bus(const Reader& r, const At& at) {
  const MapView m(r, at, {"name", "interface", "bitrate", "fd", "data_bitrate", "max_load"});
  hal::DeviceBusConfig b;
  b.name = printableName(r, m.require("name"));
  const At iface = m.require("interface");
  b.interface = y::text(r, iface);
  if (const char* why = interfaceNameProblem(b.interface)) {
    r.fail(iface, "'" + y::printable(b.interface) + "': " + why +
                      " (a SocketCAN interface such as can0, or \"virtual\" for the in-process "
                      "bus)");
  }
  if (auto a = m.get("bitrate")) b.bitrate = u32(r, *a);
  if (auto a = m.get("fd")) b.fd = y::boolean(r, *a);
  if (auto a = m.get("data_bitrate")) b.data_bitrate = u32(r, *a);
  if (auto a = m.get("max_load")) b.max_load = y::number(r, *a);
  return b;
}

hal::DeviceJointConfig joint(const Reader& r, const At& at) {
  const MapView m(
      r, at,
      {"joint", "bus", "node_id", "gear_ratio", "encoder_counts_per_rev", "velocity_counts_per_s",
       "direction", "zero_offset_rad", "rated_torque_nm", "torque_limit_nm", "torque_rate_nm_s"});
  hal::DeviceJointConfig j;
  j.joint = printableName(r, m.require("joint"));
  j.bus = printableName(r, m.require("bus"));
  j.node_id = nodeId(r, m.require("node_id"));
  j.gear_ratio = y::number(r, m.require("gear_ratio"));
  j.encoder_counts_per_rev = y::number(r, m.require("encoder_counts_per_rev"));
  if (auto a = m.get("velocity_counts_per_s")) j.velocity_counts_per_s = y::number(r, *a);
  if (auto a = m.get("direction")) {
    j.direction = static_cast<int>(y::integerIn(r, *a, -1, 1));
    if (j.direction == 0) r.fail(*a, "must be 1 or -1, got 0");
  }
  if (auto a = m.get("zero_offset_rad")) j.zero_offset_rad = y::number(r, *a);
  if (auto a = m.get("rated_torque_nm")) j.rated_torque_nm = y::number(r, *a);
  if (auto a = m.get("torque_limit_nm")) j.torque_limit_nm = y::number(r, *a);
  if (auto a = m.get("torque_rate_nm_s")) j.torque_rate_nm_s = y::number(r, *a);
  return j;
}

hal::SimulatedJointConfig simulated(const Reader& r, const At& at) {
  const MapView m(
      r, at,
      {"joint", "inertia_kg_m2", "viscous_nm_s_per_rad", "coulomb_nm", "initial_position_rad",
       "operator_stiffness_nm_per_rad", "operator_damping_nm_s_per_rad", "offset_rad",
       "amplitude_rad", "frequency_hz", "phase_rad", "drive_gear_ratio",
       "drive_encoder_counts_per_rev", "drive_rated_torque_nm", "drive_has_scaling_objects"});
  hal::SimulatedJointConfig s;
  s.joint = printableName(r, m.require("joint"));
  const std::pair<const char*, double*> numbers[] = {
      {"inertia_kg_m2", &s.inertia_kg_m2},
      {"viscous_nm_s_per_rad", &s.viscous_nm_s_per_rad},
      {"coulomb_nm", &s.coulomb_nm},
      {"initial_position_rad", &s.initial_position_rad},
      {"operator_stiffness_nm_per_rad", &s.operator_stiffness_nm_per_rad},
      {"operator_damping_nm_s_per_rad", &s.operator_damping_nm_s_per_rad},
      {"offset_rad", &s.offset_rad},
      {"amplitude_rad", &s.amplitude_rad},
      {"frequency_hz", &s.frequency_hz},
      {"phase_rad", &s.phase_rad},
      {"drive_gear_ratio", &s.drive_gear_ratio},
      {"drive_encoder_counts_per_rev", &s.drive_encoder_counts_per_rev},
      {"drive_rated_torque_nm", &s.drive_rated_torque_nm},
  };
  for (const auto& [key, field] : numbers) {
    if (auto a = m.get(key)) *field = y::number(r, *a);
  }
  if (auto a = m.get("drive_has_scaling_objects")) s.drive_has_scaling_objects = y::boolean(r, *a);
  return s;
}

template <class T, class F>
std::vector<T> list(const Reader& r, const At& at, std::size_t max, const char* what,
                    const char* plural, F&& item) {
  const std::vector<At> all = y::items(r, at);
  if (all.empty()) r.fail(at, std::string("needs at least one ") + what);
  if (all.size() > max) {
    r.fail(at,
           "at most " + std::to_string(max) + " " + plural + ", got " + std::to_string(all.size()));
  }
  std::vector<T> out;
  for (const At& a : all) out.push_back(item(r, a));
  return out;
}

hal::DeviceConfig device(const Reader& r, const At& root, const fs::path& base_dir,
                         const char* base_what) {
  if (!root.node.IsDefined() || root.node.IsNull()) {
    r.fail(root, "the device file is empty (it needs at least urdf, buses and joints)");
  }
  const MapView m(
      r, root,
      {"name", "urdf", "hand_frame", "rate_hz", "buses", "joints", "heartbeat_producer_ms",
       "heartbeat_timeout_ms", "max_feedback_age_periods", "master_node_id", "master_heartbeat_ms",
       "consumer_timeout_ms", "comm_error_reaction", "simulation"});
  hal::DeviceConfig c;
  if (auto a = m.get("name")) {
    c.name = printableName(r, *a);
  } else {
    c.name = r.source() == "<string>" ? "device" : fs::path(r.source()).stem().string();
  }
  c.urdf = resolveUrdf(r, m.require("urdf"), base_dir, base_what);
  if (auto a = m.get("hand_frame")) c.hand_frame = printableName(r, *a);
  if (auto a = m.get("rate_hz")) c.rate_hz = y::number(r, *a);
  c.buses = list<hal::DeviceBusConfig>(r, m.require("buses"), hal::kMaxBuses, "bus", "buses", bus);
  c.joints =
      list<hal::DeviceJointConfig>(r, m.require("joints"), kMaxDrives, "joint", "joints", joint);
  if (auto a = m.get("heartbeat_producer_ms")) c.heartbeat_producer_ms = u16(r, *a);
  if (auto a = m.get("heartbeat_timeout_ms")) c.heartbeat_timeout_ms = y::number(r, *a);
  if (auto a = m.get("max_feedback_age_periods")) c.max_feedback_age_periods = u32(r, *a);
  if (auto a = m.get("master_node_id")) c.master_node_id = nodeId(r, *a);
  if (auto a = m.get("master_heartbeat_ms")) c.master_heartbeat_ms = u16(r, *a);
  if (auto a = m.get("consumer_timeout_ms")) c.consumer_timeout_ms = u16(r, *a);
  if (auto a = m.get("comm_error_reaction")) {
    using R = hal::canopen::CommErrorReaction;
    c.comm_error_reaction = y::choice<R>(r, *a,
                                         {{"quick_stop", R::kQuickStop},
                                          {"disable_voltage", R::kDisableVoltage},
                                          {"fault_signal", R::kFaultSignal},
                                          {"no_action", R::kNoAction}});
  }
  if (auto a = m.get("simulation")) {
    c.simulation = list<hal::SimulatedJointConfig>(r, *a, kMaxDrives, "simulated joint",
                                                   "simulated joints", simulated);
  }
  // the device's own rules (ranges, references, uniqueness), named at their line
  if (auto ok = hal::validateDeviceConfig(c); !ok) {
    Lines lines;
    collectLines(r, root, lines);
    At where = root;
    where.path.clear();
    where.line = lineOfMessage(lines, ok.error().message);
    r.fail(where, ok.error().message);
  }
  // each bus's budget, as CanExo::create checks it (buses without a bit rate: none),
  // named at the bus
  for (std::size_t b = 0; b < c.buses.size(); ++b) {
    if (c.buses[b].bitrate == 0) continue;
    if (auto d = hal::ExoDriver::create(hal::exoDriverConfigFor(c, b)); !d) {
      Lines lines;
      collectLines(r, root, lines);
      At where = root;
      where.path = "buses[" + std::to_string(b) + "]";
      where.line = lineFor(lines, where.path);
      r.fail(where,
             "bus '" + c.buses[b].name + "' (" + c.buses[b].interface + "): " + d.error().message);
    }
  }
  return c;
}

Expected<hal::DeviceConfig> parse(std::string_view text, const std::string& source,
                                  const fs::path& base_dir, const char* base_what, bool from_file) {
  hal::DeviceConfig c;
  auto schema = [&](const Reader& r, const At& root) { c = device(r, root, base_dir, base_what); };
  Expected<void> ok = from_file ? y::parseFile(source, kDeviceDocument, schema)
                                : y::parseDocument(text, source, kDeviceDocument, schema);
  if (!ok) return fail(ok.error());
  return c;
}

}  // namespace

Expected<hal::DeviceConfig> loadDeviceFile(const std::string& path) {
  try {
    return parse({}, path, fs::path(path).parent_path(), "the device file's directory", true);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, path + ": " + e.what());
  }
}

Expected<hal::DeviceConfig> loadDeviceString(std::string_view yaml, const std::string& source) {
  try {
    return parse(yaml, source, fs::path(), "the current directory", false);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, source + ": " + e.what());
  }
}

}  // namespace hc::app
