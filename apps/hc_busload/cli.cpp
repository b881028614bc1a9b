#include "cli.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>

#include "hc/app/args.hpp"
#include "hc/app/text.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::busload {

namespace {

Expected<double> realInRange(const app::Arg& a, const std::string& text, double lo, bool lo_open,
                             double hi) {
  auto v = app::parseReal(a.name, text);
  if (!v) return v;
  if ((lo_open ? !(*v > lo) : !(*v >= lo)) || !(*v <= hi)) {
    return fail(app::usageError(app::strPrintf("option %s: %s is not in %s%g, %g]", a.name.c_str(),
                                               text.c_str(), lo_open ? "(" : "[", lo, hi)));
  }
  return v;
}

}  // namespace

Expected<Command> parseCommandLine(const std::vector<std::string>& args) {
  Command cmd;
  hal::BusConfig& c = cmd.config;
  bool have_data_bitrate = false;
  std::int64_t first_node = c.first_node_id;
  app::ArgReader in(args);
  while (!in.done()) {
    const app::Arg a = in.next();
    if (!a.isOption()) return fail(app::usageError("unexpected argument '" + a.text + "'"));
    const auto flag = [&]() { return in.flag(a); };
    if (a.name == "--help" || a.name == "-h") {
      if (auto f = flag(); !f) return fail(f.error());
      cmd.help = true;
    } else if (a.name == "--json") {
      if (auto f = flag(); !f) return fail(f.error());
      cmd.json = true;
    } else if (a.name == "--fd") {
      if (auto f = flag(); !f) return fail(f.error());
      c.fd = true;
    } else if (a.name == "--one-tpdo") {
      if (auto f = flag(); !f) return fail(f.error());
      c.one_tpdo = true;
    } else if (a.name == "--packed-torque") {
      if (auto f = flag(); !f) return fail(f.error());
      c.packed_torque = true;
    } else {
      if (a.name != "--drives" && a.name != "--rate-hz" && a.name != "--bitrate" &&
          a.name != "--data-bitrate" && a.name != "--first-node" && a.name != "--heartbeat-ms" &&
          a.name != "--max-load") {
        return fail(app::usageError("unknown option " + a.name));
      }
      auto text = in.value(a);
      if (!text) return fail(text.error());
      if (a.name == "--drives") {
        auto v = app::parseInteger(a.name, *text, 1, static_cast<std::int64_t>(kMaxDrives));
        if (!v) return fail(v.error());
        c.drives = static_cast<std::size_t>(*v);
      } else if (a.name == "--rate-hz") {
        auto v = realInRange(a, *text, hal::kMinCycleRateHz, false, hal::kMaxCycleRateHz);
        if (!v) return fail(v.error());
        c.rate_hz = *v;
      } else if (a.name == "--bitrate") {
        auto v = app::parseInteger(a.name, *text, 1, hal::kMaxNominalBitrate);
        if (!v) return fail(v.error());
        c.bitrate = static_cast<std::uint32_t>(*v);
      } else if (a.name == "--data-bitrate") {
        auto v = app::parseInteger(a.name, *text, 1, hal::kMaxDataBitrate);
        if (!v) return fail(v.error());
        c.data_bitrate = static_cast<std::uint32_t>(*v);
        have_data_bitrate = true;
      } else if (a.name == "--first-node") {
        auto v = app::parseInteger(a.name, *text, 1, 127);
        if (!v) return fail(v.error());
        first_node = *v;
      } else if (a.name == "--heartbeat-ms") {
        auto v = realInRange(a, *text, 0.0, false, hal::kMaxHeartbeatPeriodS * 1000.0);
        if (!v) return fail(v.error());
        if (*v != 0.0 && *v < hal::kMinHeartbeatPeriodS * 1000.0) {
          return fail(app::usageError(app::strPrintf(
              "option --heartbeat-ms: %s is neither 0 (no heartbeats) nor in [%g, %g]",
              text->c_str(), hal::kMinHeartbeatPeriodS * 1000.0,
              hal::kMaxHeartbeatPeriodS * 1000.0)));
        }
        c.heartbeat_period_s = *v / 1000.0;
      } else {  // --max-load
        auto v = realInRange(a, *text, 0.0, true, 100.0);
        if (!v) return fail(v.error());
        c.max_load = *v / 100.0;
      }
    }
  }
  if (cmd.help) return cmd;
  if (have_data_bitrate && !c.fd) {
    return fail(app::usageError("option --data-bitrate needs --fd (classic CAN has one bit rate)"));
  }
  if (have_data_bitrate && c.data_bitrate < c.bitrate) {
    return fail(app::usageError(
        app::strPrintf("option --data-bitrate: %u bit/s is below the nominal --bitrate %u bit/s",
                       static_cast<unsigned>(c.data_bitrate), static_cast<unsigned>(c.bitrate))));
  }
  if (c.one_tpdo && !c.fd) {
    return fail(
        app::usageError("option --one-tpdo needs --fd (12 bytes do not fit in a classic frame)"));
  }
  if (first_node + static_cast<std::int64_t>(c.drives) - 1 > 127) {
    return fail(app::usageError(app::strPrintf(
        "option --first-node: node ids %lld..%lld of --drives %zu go past 127",
        static_cast<long long>(first_node),
        static_cast<long long>(first_node + static_cast<std::int64_t>(c.drives) - 1), c.drives)));
  }
  c.first_node_id = static_cast<std::uint8_t>(first_node);
  if (auto v = hal::validateBusConfig(c); !v) return fail(app::usageError(v.error().message));
  return cmd;
}

std::string usageText() {
  return app::strPrintf(
      "usage: hc-busload [--drives N] [--rate-hz R] [--bitrate B]\n"
      "                  [--fd [--data-bitrate D] [--one-tpdo]] [--packed-torque]\n"
      "                  [--first-node ID] [--heartbeat-ms P] [--max-load PCT] [--json]\n"
      "\n"
      "The CAN bus load of one control cycle of N CiA 402 drives in cyclic\n"
      "synchronous torque: one SYNC (0x080), per drive RPDO1 (0x200+id: controlword,\n"
      "target torque), TPDO1 (0x180+id: statusword, position actual) and TPDO2\n"
      "(0x280+id: velocity actual, torque actual); heartbeats (0x700+id) averaged in.\n"
      "Frame lengths are exact: every field, 3 bits of intermission, and no or\n"
      "worst-case bit stuffing (classic CAN; CAN FD with its two bit rates).\n"
      "\n"
      "options:\n"
      "  --drives N          drives, 1..%zu (default 4)\n"
      "  --rate-hz R         cycle rate [Hz], 1..100000 (default 1000)\n"
      "  --bitrate B         nominal bit rate [bit/s], up to 1000000 (default 1000000)\n"
      "  --fd                CAN FD frames\n"
      "  --data-bitrate D    FD data-phase bit rate [bit/s], B..%u; above B the\n"
      "                      frames switch bit rate (BRS) (default: B, no switch)\n"
      "  --one-tpdo          FD: all four TPDO objects of a drive in one 12-byte TPDO\n"
      "  --packed-torque     the target torques of up to 4 drives (FD: all) in one\n"
      "                      RPDO; the controlword is then sent only when it changes\n"
      "  --first-node ID     node id of the first drive (default 1; then 2, 3, ...)\n"
      "  --heartbeat-ms P    heartbeat period of every drive [ms], 1..65535 (default\n"
      "                      100; 0: none)\n"
      "  --max-load PCT      refused above this worst-case load [%%] (default 70)\n"
      "  --json              JSON on stdout: {\"frames\": [{\"id\", \"bytes\", \"fd\", \"brs\",\n"
      "                      \"mapping\", \"bits\", ...}], \"bits_per_cycle\": {\"nominal\",\n"
      "                      \"worst\"}, \"load_pct\": {\"nominal\", \"worst\"}, \"fits\", ...}\n"
      "  -h, --help          this text\n"
      "\n"
      "exit code: 0 = fits, 1 = does not fit (what would fit is printed),\n"
      "2 = bad command line.\n",
      kMaxDrives, static_cast<unsigned>(hal::kMaxDataBitrate));
}

}  // namespace hc::busload
