#pragma once
/// The device file: one YAML file that describes a haptic device (the
/// exoskeleton) — its kinematics, its CAN buses, per joint its drive (bus, node
/// id, gear, encoder, direction, zero offset, rated torque, limits), the CANopen
/// watches' timing and, for simulated drives, each joint's mechanics and a
/// scripted operator — read into a hal::DeviceConfig. Format: apps/DEVICES.md.
///
/// Reading goes through the strict reader (hc/app/yaml.hpp: unknown keys, types,
/// tags, duplicates, one document, file limits), then hal::validateDeviceConfig,
/// then each bus's budget (the exo driver's check, for buses with a bit rate);
/// every error names the file, the line and the field, e.g.
///   "devices/exo4-can.yaml:31: joints[2] (exo_shoulder_rotation): gear_ratio must
///    be > 0 (motor revolutions per joint revolution, up to 1e6), is -3".
/// What needs the device's model (do the joints exist in the URDF?) or the drives
/// (do their 0x608F / 0x6091 / 0x6076 agree?) is checked when the device is
/// created and booted (hal::CanExo, hal::SimulatedExo). Setup only.

#include <string>
#include <string_view>

#include "hc/hal/device_config.hpp"
#include "hc/rt/expected.hpp"

namespace hc::app {

/// `urdf:` naming the shipped exoskeleton model (sim/models/exo4.urdf).
inline constexpr const char* kShippedExoModel = "exo4";

/// Reads a device file. `urdf:` is resolved against the file's directory (an
/// absolute path stays; kShippedExoModel stays as it is); the file it names must
/// exist. Errors: kInvalidArgument naming file, line and field.
Expected<hal::DeviceConfig> loadDeviceFile(const std::string& path);

/// The same from a string; a relative `urdf:` is resolved against the current
/// directory. `source` names it in the messages.
Expected<hal::DeviceConfig> loadDeviceString(std::string_view yaml,
                                             const std::string& source = "<string>");

}  // namespace hc::app
