#pragma once
/// hc-exo-sim's command line: options → the drives' configurations. Setup only.

#include <cstdint>
#include <string>
#include <vector>

#include "hc/hal/virtual_drive.hpp"
#include "hc/rt/expected.hpp"

namespace hc::exosim {

struct Options {
  bool help = false;
  std::string iface;                    ///< --iface (required)
  std::size_t drives = 4;               ///< --drives, 1..kMaxDrives
  std::vector<std::uint8_t> node_ids;   ///< --node-ids (default 1..drives)
  std::string model = "generic";        ///< --model generic | exo4
  double duration_s = 0.0;              ///< --duration-s, 0 = until SIGINT/SIGTERM
  double poll_us = 500.0;               ///< --poll-us, 200..1000
  double operator_amplitude_rad = 0.0;  ///< --operator-amplitude-rad
  double operator_frequency_hz = 0.0;   ///< --operator-frequency-hz
  double operator_stiffness = 50.0;     ///< --operator-stiffness [N·m/rad]
  double operator_damping = 2.0;        ///< --operator-damping [N·m·s/rad]
  double stop_heartbeat_at_s = 0.0;     ///< --stop-heartbeat-at, 0 = never
  double emcy_at_s = 0.0;               ///< --emcy-at
  double silent_at_s = 0.0;             ///< --silent-at
  double delay_pdo_us = 0.0;            ///< --delay-pdo-us
  double delay_pdo_at_s = 0.0;          ///< --delay-pdo-at: the delay from then on (0: start)
  double drop_out_at_s = 0.0;           ///< --drop-out-at: leave operation enabled by itself
  int fault_drive = -1;                 ///< --fault-drive i: faults on drive i only (-1: all)
  /// --no-heartbeat-consumer: the drives have no 0x1016 (they cannot watch the master)
  bool heartbeat_consumer = true;
  std::uint8_t error_behavior = 0;  ///< --error-behavior, 0x1029:01 at power-on (0..2)
  bool json = false;                ///< --json summary
};

std::string usageText();

/// Parses the arguments (without argv[0]); errors name the option.
Expected<Options> parseCommandLine(const std::vector<std::string>& args);

/// The exo4 joints (shoulder abduction, flexion, rotation, elbow).
struct JointTable {
  const char* name;
  double inertia_kg_m2;
  double viscous;
  double coulomb;
  double torque_limit;
};
/// A fixed table (see sim.cpp for where the numbers come from).
const std::vector<JointTable>& exo4Joints();

/// One drive configuration per drive (validated).
Expected<std::vector<hal::VirtualDriveConfig>> driveConfigs(const Options& o);

}  // namespace hc::exosim
