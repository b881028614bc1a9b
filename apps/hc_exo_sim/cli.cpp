#include "cli.hpp"

#include <cmath>
#include <string_view>

#include "hc/app/args.hpp"
#include "hc/app/can_args.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::exosim {

std::string usageText() {
  return "usage: hc-exo-sim --iface IFACE [options]\n"
         "Simulated CiA 402 drives (cyclic synchronous torque) of the exoskeleton on a CAN\n"
         "interface: NMT, SDO, SYNC, PDOs, heartbeats, EMCY, the CiA 402 state machine and\n"
         "one joint's physics per drive, moved by an operator arm model. Each drive can\n"
         "watch the master's heartbeat (0x1016, set by the master at boot) and stop by\n"
         "itself when it stops (EMCY 0x8130, 0x6007 reaction, pre-operational).\n"
         "\n"
         "  --iface IFACE                  SocketCAN interface (e.g. vcan0), required\n"
         "  --drives N                     number of drives, 1..8 (default 4)\n"
         "  --node-ids A,B,...             their node ids (default 1..N)\n"
         "  --model generic|exo4           joint parameters (default generic)\n"
         "  --duration-s S                 run S seconds (default: until SIGINT/SIGTERM)\n"
         "  --poll-us U                    poll period 200..1000 us (default 500)\n"
         "  --operator-amplitude-rad A     operator motion amplitude [rad] (default 0: none)\n"
         "  --operator-frequency-hz F      operator motion frequency [Hz]\n"
         "  --operator-stiffness K         operator arm stiffness [N*m/rad] (default 50)\n"
         "  --operator-damping B           operator arm damping [N*m*s/rad] (default 2)\n"
         "  --stop-heartbeat-at S          stop heartbeats S seconds after start\n"
         "  --emcy-at S                    EMCY 0x2310 and fault S seconds after start\n"
         "  --silent-at S                  go silent (send and answer nothing) at S\n"
         "  --delay-pdo-us U               send every TPDO U microseconds late\n"
         "  --delay-pdo-at S               ... from S seconds after start on (default: from "
         "start)\n"
         "  --drop-out-at S                leave operation enabled by itself at S (or when next\n"
         "                                 enabled after it): to switch on disabled\n"
         "  --fault-drive I                inject the faults above into drive I only (0-based)\n"
         "  --no-heartbeat-consumer        drives without 0x1016: they cannot watch the master\n"
         "  --error-behavior B             0x1029:01 at power-on: what a heartbeat loss does\n"
         "                                 to NMT: 0 pre-operational (default), 1 stay, 2 stop\n"
         "  --json                         print the summary as JSON\n"
         "  --help                         this text\n";
}

Expected<Options> parseCommandLine(const std::vector<std::string>& args) {
  Options o;
  bool ids_given = false;
  bool drives_given = false;
  app::ArgReader in(args);
  while (!in.done()) {
    const app::Arg a = in.next();
    if (!a.isOption()) return fail(app::usageError("unexpected argument '" + a.text + "'"));
    if (a.name == "--help" || a.name == "-h") {
      if (auto f = in.flag(a, o.help); !f) return fail(f.error());
      continue;
    }
    if (a.name == "--json" || a.name == "--no-heartbeat-consumer") {
      bool& flag = a.name == "--json" ? o.json : o.heartbeat_consumer;
      if (auto f = in.flag(a, flag, a.name == "--json"); !f) return fail(f.error());
      continue;
    }
    auto text = in.value(a);
    if (!text) return fail(text.error());
    auto number = [&](double lo, double hi, double& out) {
      return app::parseRealInto(a.name, *text, lo, hi, out);
    };
    Expected<void> ok{};
    if (a.name == "--iface") {
      auto iface = app::parseInterfaceName(a.name, *text);
      if (!iface) return fail(iface.error());
      o.iface = *iface;
    } else if (a.name == "--drives") {
      auto n = app::parseInteger(a.name, *text, 1, static_cast<std::int64_t>(kMaxDrives));
      if (!n) return fail(n.error());
      o.drives = static_cast<std::size_t>(*n);
      drives_given = true;
    } else if (a.name == "--node-ids") {
      auto ids = app::parseNodeIds(a.name, *text, kMaxDrives);
      if (!ids) return fail(ids.error());
      o.node_ids = *ids;
      ids_given = true;
    } else if (a.name == "--model") {
      auto m = app::parseChoice(a.name, *text, {"generic", "exo4"});
      if (!m) return fail(m.error());
      o.model = *m;
    } else if (a.name == "--duration-s") {
      ok = number(0.0, 1e7, o.duration_s);
    } else if (a.name == "--poll-us") {
      ok = number(200.0, 1000.0, o.poll_us);
    } else if (a.name == "--operator-amplitude-rad") {
      ok = number(-3.2, 3.2, o.operator_amplitude_rad);
    } else if (a.name == "--operator-frequency-hz") {
      ok = number(0.0, 50.0, o.operator_frequency_hz);
    } else if (a.name == "--operator-stiffness") {
      ok = number(0.0, 1e4, o.operator_stiffness);
    } else if (a.name == "--operator-damping") {
      ok = number(0.0, 1e3, o.operator_damping);
    } else if (a.name == "--stop-heartbeat-at") {
      ok = number(0.0, 1e7, o.stop_heartbeat_at_s);
    } else if (a.name == "--emcy-at") {
      ok = number(0.0, 1e7, o.emcy_at_s);
    } else if (a.name == "--silent-at") {
      ok = number(0.0, 1e7, o.silent_at_s);
    } else if (a.name == "--delay-pdo-at") {
      ok = number(0.0, 1e7, o.delay_pdo_at_s);
    } else if (a.name == "--drop-out-at") {
      ok = number(0.0, 1e7, o.drop_out_at_s);
    } else if (a.name == "--delay-pdo-us") {
      ok = number(0.0, 1e6, o.delay_pdo_us);
    } else if (a.name == "--error-behavior") {
      auto n = app::parseInteger(a.name, *text, 0, 2);
      if (!n) return fail(n.error());
      o.error_behavior = static_cast<std::uint8_t>(*n);
    } else if (a.name == "--fault-drive") {
      auto n = app::parseInteger(a.name, *text, 0, static_cast<std::int64_t>(kMaxDrives) - 1);
      if (!n) return fail(n.error());
      o.fault_drive = static_cast<int>(*n);
    } else {
      return fail(app::usageError("unknown option '" + a.name + "'"));
    }
    if (!ok) return fail(ok.error());
  }
  if (o.help) return o;
  if (o.iface.empty()) return fail(app::usageError("option --iface is required (e.g. vcan0)"));
  if (ids_given) {
    if (drives_given && o.node_ids.size() != o.drives) {
      return fail(app::usageError("option --node-ids: " + std::to_string(o.node_ids.size()) +
                                  " ids for --drives " + std::to_string(o.drives)));
    }
    o.drives = o.node_ids.size();
  } else {
    for (std::size_t i = 0; i < o.drives; ++i)
      o.node_ids.push_back(static_cast<std::uint8_t>(i + 1));
  }
  if (o.model == "exo4" && o.drives > exo4Joints().size()) {
    return fail(app::usageError("option --drives: the exo4 model has " +
                                std::to_string(exo4Joints().size()) + " joints, not " +
                                std::to_string(o.drives)));
  }
  if (o.fault_drive >= static_cast<int>(o.drives)) {
    return fail(app::usageError("option --fault-drive: " + std::to_string(o.fault_drive) +
                                " is not a drive index below " + std::to_string(o.drives)));
  }
  return o;
}

const std::vector<JointTable>& exo4Joints() {
  // Effective inertia about each axis of sim/models/exo4.urdf at the zero pose (the
  // distal links' masses times their squared distances to the axis plus their own
  // inertias, rounded), plus 0.1 kg·m² of rotor inertia reflected through the
  // 100:1 gear (1e-5 kg·m² × 100²). Friction: a harmonic drive's typical figures.
  static const std::vector<JointTable> t = {
      {"exo_shoulder_abduction", 0.50, 0.8, 0.4, 20.0},
      {"exo_shoulder_flexion", 0.45, 0.8, 0.4, 20.0},
      {"exo_shoulder_rotation", 0.13, 0.4, 0.2, 10.0},
      {"exo_elbow", 0.14, 0.4, 0.2, 10.0},
  };
  return t;
}

Expected<std::vector<hal::VirtualDriveConfig>> driveConfigs(const Options& o) {
  std::vector<hal::VirtualDriveConfig> out;
  const auto ns = [](double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); };
  for (std::size_t i = 0; i < o.drives; ++i) {
    hal::VirtualDriveConfig c;
    c.node_id = o.node_ids[i];
    c.heartbeat_consumer = o.heartbeat_consumer;
    c.error_behavior = o.error_behavior;
    if (o.model == "exo4") {
      const JointTable& j = exo4Joints()[i];
      c.physics.inertia_kg_m2 = j.inertia_kg_m2;
      c.physics.viscous_nm_s_per_rad = j.viscous;
      c.physics.coulomb_nm = j.coulomb;
      c.physics.torque_limit_nm = j.torque_limit;
    }
    if (o.operator_amplitude_rad != 0.0) {
      c.operator_arm.stiffness_nm_per_rad = o.operator_stiffness;
      c.operator_arm.damping_nm_s_per_rad = o.operator_damping;
      c.operator_arm.amplitude_rad = o.operator_amplitude_rad;
      c.operator_arm.frequency_hz = o.operator_frequency_hz;
      c.operator_arm.phase_rad = 0.5 * static_cast<double>(i);  // the joints not in step
    }
    if (o.fault_drive < 0 || o.fault_drive == static_cast<int>(i)) {
      c.faults.stop_heartbeat_at_ns = ns(o.stop_heartbeat_at_s);
      c.faults.emcy_at_ns = ns(o.emcy_at_s);
      c.faults.silent_at_ns = ns(o.silent_at_s);
      c.faults.pdo_delay_ns = ns(o.delay_pdo_us * 1e-6);
      c.faults.pdo_delay_at_ns = ns(o.delay_pdo_at_s);
      c.faults.drop_out_at_ns = ns(o.drop_out_at_s);
    }
    if (const char* why = hal::validateDriveConfig(c); why != nullptr) {
      return fail(app::usageError("drive " + std::to_string(i) + ": " + why));
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace hc::exosim
