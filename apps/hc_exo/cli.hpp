#pragma once
/// hc-exo's command line. Setup only.
///
///   hc-exo --iface IFACE [--node-ids 1,2,3,4] scan|run [options]
///   hc-exo --device FILE run [options]
///
/// A run's device is a device file (--device: buses, node ids, joints, scaling,
/// the CANopen watches; apps/DEVICES.md), or, without one, the device the bus
/// options describe (--iface, --node-ids, --gear-ratio, ...: runDeviceConfig()).
/// The two do not mix: with --device, the options the file gives are refused.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "hc/hal/canopen.hpp"
#include "hc/rt/expected.hpp"

namespace hc::exo {

enum class Command : std::uint8_t { kNone, kScan, kRun };

/// The largest --torque-nm accepted without --force [N·m].
inline constexpr double kTorqueCapNm = 5.0;

struct Options {
  bool help = false;
  Command command = Command::kNone;
  /// run: --device, the device file; empty: the device of the bus options below
  std::string device_path;
  std::string iface;                   ///< --iface (required without --device)
  std::vector<std::uint8_t> node_ids;  ///< --node-ids; empty: run 1..4, scan whoever is heard
  bool node_ids_given = false;
  double duration_s = 5.0;    ///< run: --duration-s, the torque profile's length [s]
  double torque_nm = 0.2;     ///< run: --torque-nm, the sinusoid's amplitude [N·m]
  double frequency_hz = 0.5;  ///< run: --frequency-hz of the sinusoid [Hz]
  /// run: --rate-hz, the cycle (SYNC/PDO) rate [Hz], 100..4000 (the coupling loop's
  /// lower bound); with --device it overrides the file's rate_hz only when given
  double rate_hz = 1000.0;
  double heartbeat_ms = 50.0;           ///< run: --heartbeat-ms, the drives' producer time [ms]
  double heartbeat_timeout_ms = 200.0;  ///< run: --heartbeat-timeout-ms [ms]
  /// run: --max-feedback-age-periods, cycles a drive's TPDOs may be missing before
  /// the safe state (ExoDriverConfig::max_feedback_age_periods) [periods]
  std::uint32_t max_feedback_age_periods = 3;
  /// run: --master-heartbeat-ms, hc-exo's own heartbeat as NMT master; the drives
  /// watch it (0x1016) and stop by themselves if it stops (hc-exo killed, host
  /// frozen, cable pulled). 0: off, only for drives without a heartbeat consumer
  /// (they then hold their last command if hc-exo dies) [ms]
  double master_heartbeat_ms = 10.0;
  /// run: --consumer-timeout-ms, how long a drive waits for the master's heartbeat
  /// before its reaction (0x1016:01) [ms]
  double consumer_timeout_ms = 50.0;
  std::uint8_t master_node_id = 127;  ///< run: --master-node-id, the heartbeat's node id
  /// run: --comm-error-reaction, the drives' 0x6007
  hal::canopen::CommErrorReaction comm_error_reaction = hal::canopen::CommErrorReaction::kQuickStop;
  double listen_s = 0.5;          ///< scan: --listen-s, how long to listen for heartbeats [s]
  double sdo_timeout_ms = 200.0;  ///< --sdo-timeout-ms, per SDO response [ms]
  bool force = false;             ///< --force: allow --torque-nm above kTorqueCapNm
  double bitrate = 1e6;           ///< run: --bitrate, the bus's nominal rate for the budget [bit/s]
  /// run: --gear-ratio, every joint's [motor rev / joint rev], checked against each
  /// drive's 0x6091; 0: the drive's 0x6091 (the boot fails on a drive without it)
  double gear_ratio = 0.0;
  /// run: --encoder-counts, [increments / motor rev] checked against 0x608F; 0: the drive's
  double encoder_counts = 0.0;
  bool bus_check = true;  ///< run: --no-bus-check turns the budget off (vcan)
  /// run: --hard-limit-periods, the deadline monitor: one cycle longer than this
  /// many periods puts the drives in their safe state (the loop's default) [periods]
  double hard_limit_periods = 3.0;
  /// run: --max-overruns, the deadline monitor: this many cycles in a row over the
  /// budget put the drives in their safe state (the loop's default)
  std::uint32_t max_consecutive_overruns = 5;
  bool json = false;               ///< --json report
  std::vector<std::string> given;  ///< the options given, by name ("--iface", ...)

  bool wasGiven(std::string_view option) const;
};

/// The run options that describe the device (its buses, drives and watches):
/// a device file gives them instead.
extern const std::vector<std::string_view> kDeviceOptions;

std::string usageText();

/// Parses the arguments (without argv[0]); errors name the option.
Expected<Options> parseCommandLine(const std::vector<std::string>& args);

/// The node ids a run uses (the given ones, else 1..4).
std::vector<std::uint8_t> runNodeIds(const Options& o);

}  // namespace hc::exo
