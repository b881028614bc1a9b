#include "cli.hpp"

#include <algorithm>
#include <cmath>
#include <string_view>

#include "hc/app/args.hpp"
#include "hc/app/can_args.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::exo {

const std::vector<std::string_view> kDeviceOptions = {"--iface",
                                                      "--node-ids",
                                                      "--gear-ratio",
                                                      "--encoder-counts",
                                                      "--bitrate",
                                                      "--no-bus-check",
                                                      "--heartbeat-ms",
                                                      "--heartbeat-timeout-ms",
                                                      "--master-heartbeat-ms",
                                                      "--consumer-timeout-ms",
                                                      "--master-node-id",
                                                      "--comm-error-reaction",
                                                      "--max-feedback-age-periods"};

bool Options::wasGiven(std::string_view option) const {
  return std::find(given.begin(), given.end(), option) != given.end();
}

std::string usageText() {
  return "usage: hc-exo --iface IFACE [--node-ids 1,2,3,4] scan|run [options]\n"
         "       hc-exo --device FILE run [options]\n"
         "Commissioning of the exoskeleton's CiA 402 drives on a CAN interface.\n"
         "\n"
         "  scan   listen for heartbeats, then read by SDO each drive's device type (0x1000),\n"
         "         identity (0x1018:1..4) and statusword (0x6041): its NMT and CiA 402\n"
         "         states. Changes no state (sends SDO requests only).\n"
         "  run    boot and configure the drives (NMT, SDO, PDO mapping), enable them, apply\n"
         "         a small torque sinusoid per joint for --duration-s seconds at --rate-hz,\n"
         "         then disable them (also on Ctrl-C and on any fault); report per joint the\n"
         "         position/velocity range, faults, EMCYs, missed PDOs and how the run ended,\n"
         "         and the loop's timing. The profile is the hook of the coupling loop\n"
         "         (coupling/loop.hpp): its deadline monitor times every cycle, and any fault\n"
         "         (EMCY, a silent drive, stale feedback, heartbeat loss, bus-off, the\n"
         "         monitor's) puts every drive in its safe state in the cycle it is seen.\n"
         "\n"
         "  --device FILE              run: the device file (apps/DEVICES.md): buses, node ids,\n"
         "                             joints, scaling, the CANopen watches; a file with a\n"
         "                             simulation section runs simulated drives in-process.\n"
         "                             Without it the options below marked [bus] describe the\n"
         "                             device (one bus); with it they are refused\n"
         "  --iface IFACE              [bus] SocketCAN interface (e.g. can0, vcan0), required\n"
         "                             without --device\n"
         "  --node-ids A,B,...         [bus] the drives' node ids (run: default 1,2,3,4; scan:\n"
         "                             default every node heard)\n"
         "  --duration-s S             run: seconds of torque profile (default 5)\n"
         "  --torque-nm T              run: sinusoid amplitude per joint [N*m] (default 0.2,\n"
         "                             at most 5 without --force)\n"
         "  --frequency-hz F           run: sinusoid frequency [Hz] (default 0.5)\n"
         "  --rate-hz R                run: cycle (SYNC) rate, 100..4000 Hz (default 1000, with\n"
         "                             --device the file's rate_hz)\n"
         "  --bitrate B                [bus] run: the bus's bit rate for the load budget (default "
         "1000000);\n"
         "                             the run is refused above 70 % worst-case load (hc-busload)\n"
         "  --no-bus-check             [bus] run: no load budget (a bus without a bit rate: vcan)\n"
         "  --gear-ratio G             [bus] run: every joint's gear [motor rev / joint rev],\n"
         "                             checked against each drive's 0x6091 (default: the drive's;\n"
         "                             a drive without 0x6091 then needs this option)\n"
         "  --encoder-counts N         [bus] run: encoder increments per motor revolution,\n"
         "                             checked against 0x608F (default: the drive's)\n"
         "  --heartbeat-ms M           [bus] run: the drives' heartbeat period (default 50)\n"
         "  --heartbeat-timeout-ms M   [bus] run: a drive silent this long is lost (default 200)\n"
         "  --master-heartbeat-ms M    [bus] run: hc-exo's own heartbeat period as NMT master "
         "(default\n"
         "                             10); the drives watch it (0x1016) and stop by themselves\n"
         "                             if it stops (hc-exo killed, host frozen, cable pulled).\n"
         "                             0: off, only for drives without a heartbeat consumer:\n"
         "                             they then hold their last command if hc-exo dies\n"
         "  --consumer-timeout-ms M    [bus] run: a drive that hears no heartbeat of hc-exo this "
         "long\n"
         "                             applies --comm-error-reaction (default 50; at least 2 x\n"
         "                             --master-heartbeat-ms)\n"
         "  --master-node-id N         [bus] run: hc-exo's node id for its heartbeat (default "
         "127)\n"
         "  --comm-error-reaction R    [bus] run: the drives' 0x6007: quick_stop (default),\n"
         "                             disable_voltage, fault_signal or no_action\n"
         "  --max-feedback-age-periods N\n"
         "                             [bus] run: a drive whose TPDOs are missing for more than N\n"
         "                             cycles stops the run (safe state stale_feedback;\n"
         "                             default 3, 1..100000)\n"
         "  --hard-limit-periods N     run: deadline monitor: one cycle longer than N periods\n"
         "                             puts the drives in their safe state, 1..100 (default 3)\n"
         "  --max-overruns N           run: deadline monitor: N cycles in a row over the budget\n"
         "                             (80 % of the period) do, 1..1000 (default 5)\n"
         "  --listen-s S               scan: listen this long for heartbeats (default 0.5)\n"
         "  --sdo-timeout-ms M         per SDO response (default 200)\n"
         "  --force                    allow --torque-nm above 5 N*m\n"
         "  --json                     print the report as JSON\n"
         "  --help                     this text\n"
         "\n"
         "Exit status: 0 the command ended as asked (also when stopped by Ctrl-C or SIGTERM),\n"
         "1 a fault (safe state entered, reason printed) or a failed boot/scan, 2 a bad command\n"
         "line.\n";
}

Expected<Options> parseCommandLine(const std::vector<std::string>& args) {
  Options o;
  app::ArgReader in(args);
  while (!in.done()) {
    const app::Arg a = in.next();
    if (!a.isOption()) {
      if (o.command != Command::kNone) {
        return fail(app::usageError("unexpected argument '" + a.text + "' (one command only)"));
      }
      if (a.text == "scan") {
        o.command = Command::kScan;
      } else if (a.text == "run") {
        o.command = Command::kRun;
      } else {
        return fail(app::usageError("unknown command '" + a.text + "' (scan or run)"));
      }
      continue;
    }
    if (a.isOption()) o.given.push_back(a.name);
    if (a.name == "--help" || a.name == "-h") {
      if (auto f = in.flag(a, o.help); !f) return fail(f.error());
      continue;
    }
    if (a.name == "--json" || a.name == "--force" || a.name == "--no-bus-check") {
      bool& flag = a.name == "--json" ? o.json : a.name == "--force" ? o.force : o.bus_check;
      if (auto f = in.flag(a, flag, a.name != "--no-bus-check"); !f) return fail(f.error());
      continue;
    }
    auto text = in.value(a);
    if (!text) return fail(text.error());
    auto number = [&](double lo, double hi, double& out) {
      return app::parseRealInto(a.name, *text, lo, hi, out);
    };
    Expected<void> ok{};
    if (a.name == "--device") {
      if (text->empty()) return fail(app::usageError("option --device: no file named"));
      o.device_path = *text;
    } else if (a.name == "--iface") {
      auto iface = app::parseInterfaceName(a.name, *text);
      if (!iface) return fail(iface.error());
      o.iface = *iface;
    } else if (a.name == "--node-ids") {
      auto ids = app::parseNodeIds(a.name, *text, kMaxDrives);
      if (!ids) return fail(ids.error());
      o.node_ids = *ids;
      o.node_ids_given = true;
    } else if (a.name == "--duration-s") {
      ok = number(0.0, 86400.0, o.duration_s);
    } else if (a.name == "--torque-nm") {
      ok = number(0.0, 1000.0, o.torque_nm);
    } else if (a.name == "--frequency-hz") {
      ok = number(0.0, 20.0, o.frequency_hz);
    } else if (a.name == "--rate-hz") {
      ok = number(100.0, 4000.0, o.rate_hz);
    } else if (a.name == "--heartbeat-ms") {
      ok = number(1.0, 10000.0, o.heartbeat_ms);
    } else if (a.name == "--heartbeat-timeout-ms") {
      ok = number(2.0, 60000.0, o.heartbeat_timeout_ms);
    } else if (a.name == "--master-heartbeat-ms") {
      ok = number(0.0, 65535.0, o.master_heartbeat_ms);
    } else if (a.name == "--consumer-timeout-ms") {
      ok = number(1.0, 65535.0, o.consumer_timeout_ms);
    } else if (a.name == "--master-node-id") {
      auto v = app::parseInteger(a.name, *text, 1, 127);
      if (!v) return fail(v.error());
      o.master_node_id = static_cast<std::uint8_t>(*v);
    } else if (a.name == "--comm-error-reaction") {
      const auto r = hal::canopen::parseCommErrorReaction(text->c_str());
      if (!r) {
        return fail(app::usageError("option --comm-error-reaction: '" + *text +
                                    "' is none of quick_stop, disable_voltage, fault_signal, "
                                    "no_action"));
      }
      o.comm_error_reaction = *r;
    } else if (a.name == "--listen-s") {
      ok = number(0.05, 60.0, o.listen_s);
    } else if (a.name == "--sdo-timeout-ms") {
      ok = number(1.0, 10000.0, o.sdo_timeout_ms);
    } else if (a.name == "--bitrate") {
      ok = number(10000.0, 1e6, o.bitrate);
    } else if (a.name == "--gear-ratio") {
      ok = number(1e-3, 1e6, o.gear_ratio);
    } else if (a.name == "--encoder-counts") {
      ok = number(1.0, 4294967295.0, o.encoder_counts);
    } else if (a.name == "--hard-limit-periods") {
      ok = number(1.0, 100.0, o.hard_limit_periods);
    } else if (a.name == "--max-overruns") {
      auto v = app::parseInteger(a.name, *text, 1, 1000);
      if (!v) return fail(v.error());
      o.max_consecutive_overruns = static_cast<std::uint32_t>(*v);
    } else if (a.name == "--max-feedback-age-periods") {
      auto v = app::parseInteger(a.name, *text, 1, 100000);
      if (!v) return fail(v.error());
      o.max_feedback_age_periods = static_cast<std::uint32_t>(*v);
    } else {
      return fail(app::usageError("unknown option '" + a.name + "'"));
    }
    if (!ok) return fail(ok.error());
  }
  if (o.help) return o;
  if (!o.device_path.empty()) {
    if (o.command == Command::kScan) {
      return fail(app::usageError(
          "option --device: for run only (scan listens on one interface: --iface, --node-ids)"));
    }
    for (std::string_view opt : kDeviceOptions) {
      if (o.wasGiven(opt)) {
        return fail(app::usageError("option " + std::string(opt) +
                                    ": the device file (--device) describes the device; give "
                                    "one or the other"));
      }
    }
  } else if (o.iface.empty()) {
    return fail(
        app::usageError("option --iface is required (e.g. can0), or a device file (--device)"));
  }
  if (o.command == Command::kNone) return fail(app::usageError("no command: scan or run"));
  if (o.torque_nm > kTorqueCapNm && !o.force) {
    return fail(app::usageError("option --torque-nm: " + std::to_string(o.torque_nm) +
                                " N*m is above the commissioning cap of 5 N*m (--force to allow)"));
  }
  if (std::round(o.heartbeat_ms) != o.heartbeat_ms) {
    return fail(app::usageError("option --heartbeat-ms: whole milliseconds only"));
  }
  if (!(o.heartbeat_timeout_ms > 1.5 * o.heartbeat_ms)) {
    return fail(app::usageError("option --heartbeat-timeout-ms: must exceed 1.5 x --heartbeat-ms"));
  }
  if (std::round(o.master_heartbeat_ms) != o.master_heartbeat_ms ||
      std::round(o.consumer_timeout_ms) != o.consumer_timeout_ms) {
    return fail(app::usageError(
        "options --master-heartbeat-ms, --consumer-timeout-ms: whole milliseconds only"));
  }
  if (o.master_heartbeat_ms > 0 && o.consumer_timeout_ms < 2 * o.master_heartbeat_ms) {
    return fail(app::usageError(
        "option --consumer-timeout-ms: must be at least 2 x --master-heartbeat-ms (a late "
        "heartbeat must not stop the drives)"));
  }
  for (std::uint8_t id : o.node_ids) {
    if (id == o.master_node_id) {
      return fail(app::usageError("option --master-node-id: " + std::to_string(id) +
                                  " is a drive's node id (--node-ids)"));
    }
  }
  return o;
}

std::vector<std::uint8_t> runNodeIds(const Options& o) {
  if (!o.node_ids.empty()) return o.node_ids;
  return {1, 2, 3, 4};
}

}  // namespace hc::exo
