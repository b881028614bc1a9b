#pragma once
/// What describes a haptic device (the exoskeleton): its buses, its drives and
/// each joint's mechanics, named after the device URDF's joints. Filled from a
/// device file (YAML: apps/common's loader, format in apps/DEVICES.md) or by code.
/// Setup only. validateDeviceConfig() checks it; CanExo / SimulatedExo take it.
///
/// A joint's angle and torque from its drive's:
///   q_joint = direction · 2π · counts / (encoder_counts_per_rev · gear_ratio) + zero_offset_rad
///   τ_drive = direction · τ_joint
/// The drive's own values are read at boot where it has them — rated torque
/// (0x6076), position encoder resolution (0x608F), gear ratio (0x6091) — and a
/// mismatch with the file refuses the boot, naming node, object, file value and
/// drive value.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "hc/hal/canopen.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

/// Buses one device may span (CanExo, SimulatedExo).
inline constexpr std::size_t kMaxBuses = 4;

struct DeviceBusConfig {
  std::string name;       ///< how joints refer to it, e.g. "arm"; unique, [A-Za-z0-9_.-]
  std::string interface;  ///< SocketCAN interface ("can0", "vcan0"); "virtual": in-process
  /// Nominal bit rate [bit/s], up to 1 Mbit/s: the bus budget (70 % worst case by
  /// default) is checked against it at create(). 0: a bus without a bit rate (vcan,
  /// the in-process bus): not checked.
  std::uint32_t bitrate = 1'000'000;
  bool fd = false;  ///< CAN FD frames for the PDOs (not implemented yet: refused by CanExo)
  std::uint32_t data_bitrate = 0;  ///< FD data phase [bit/s] (fd only, >= bitrate)
  double max_load = 0.70;          ///< worst-case bus load allowed, (0, 1]
};

struct DeviceJointConfig {
  std::string joint;                    ///< the URDF joint of the device model; unique
  std::string bus;                      ///< a DeviceBusConfig::name
  std::uint8_t node_id = 0;             ///< CANopen node id on that bus, 1..127, unique per bus
  double gear_ratio = 0.0;              ///< motor revolutions per joint revolution, > 0
  double encoder_counts_per_rev = 0.0;  ///< position encoder increments per motor revolution, > 0
  double velocity_counts_per_s = 1.0;   ///< velocity actual unit: counts/s per unit
  int direction = 1;                    ///< +1 or −1 (see the file comment)
  double zero_offset_rad = 0.0;         ///< the joint angle where the drive reads 0 [rad]
  /// Rated torque (0x6076) at the motor [N·m]; 0: take the drive's. Else the drive's
  /// must agree within 0.1 %.
  double rated_torque_nm = 0.0;
  double torque_limit_nm = 10.0;     ///< |τ| at the joint [N·m]
  double torque_rate_nm_s = 2000.0;  ///< |dτ/dt| at the joint [N·m/s]
};

/// The simulated drives' mechanics and the scripted operator, per joint (SimulatedExo).
struct SimulatedJointConfig {
  std::string joint;                  ///< a DeviceJointConfig::joint
  double inertia_kg_m2 = 0.15;        ///< link + reflected rotor [kg·m²]
  double viscous_nm_s_per_rad = 0.5;  ///< [N·m·s/rad]
  double coulomb_nm = 0.2;            ///< [N·m]
  /// At power-on [rad]; ignored with an operator (stiffness > 0): the joint then
  /// starts where the operator's arm is at t = 0, offset + amplitude · sin(phase).
  double initial_position_rad = 0.0;
  /// The operator's arm on the joint: θ_op(t) = offset + amplitude · sin(2π f t + phase)
  /// through a spring-damper; stiffness 0: no operator.
  double operator_stiffness_nm_per_rad = 40.0;  ///< [N·m/rad]
  double operator_damping_nm_s_per_rad = 2.0;   ///< [N·m·s/rad]
  double offset_rad = 0.0;
  double amplitude_rad = 0.0;
  double frequency_hz = 0.0;
  double phase_rad = 0.0;
  // The simulated drive itself; 0 / true: as the joint's DeviceJointConfig says. A
  // drive unlike the file shows what the boot's check catches (0x608F / 0x6091 / 0x6076).
  double drive_gear_ratio = 0.0;              ///< its gear and its 0x6091 [motor rev / joint rev]
  double drive_encoder_counts_per_rev = 0.0;  ///< its encoder and its 0x608F [counts / motor rev]
  /// Its 0x6076 [N·m at the motor]; 0: the joint's rated_torque_nm, or 1 N·m when that is 0.
  double drive_rated_torque_nm = 0.0;
  bool drive_has_scaling_objects = true;  ///< false: no 0x608F / 0x6091 (SDO abort 0x06020000)
};

struct DeviceConfig {
  std::string name;  ///< for reports
  std::string urdf;  ///< the device's kinematics (a path, or "exo4" for the shipped one)
  std::string hand_frame = "exo_hand";  ///< the frame at the operator's hand
  double rate_hz = 1000.0;              ///< cycle and SYNC rate [Hz]
  std::vector<DeviceBusConfig> buses;
  std::vector<DeviceJointConfig> joints;
  // timing of the CANopen watches (ExoDriverConfig has their meaning)
  std::uint16_t heartbeat_producer_ms = 50;
  double heartbeat_timeout_ms = 200.0;
  std::uint32_t max_feedback_age_periods = 3;
  std::uint8_t master_node_id = 127;
  std::uint16_t master_heartbeat_ms = 10;
  std::uint16_t consumer_timeout_ms = 50;
  canopen::CommErrorReaction comm_error_reaction = canopen::CommErrorReaction::kQuickStop;
  /// Simulated drives (SimulatedExo) for these joints; empty for hardware.
  std::vector<SimulatedJointConfig> simulation;
};

/// Names unique and resolved (every joint's bus exists, every bus has a joint, a
/// simulation entry per joint or none), node ids 1..127, unique per bus, not the
/// master's, at most kMaxDrives joints (per bus and in all), numbers finite and in
/// range; the error names the field ("joints[2] (r_elbow): gear_ratio must be > 0,
/// is -3"). Setup only.
Expected<void> validateDeviceConfig(const DeviceConfig& config);

}  // namespace hc::hal
