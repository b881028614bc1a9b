#pragma once
/// The device a device file describes, opened: simulated drives in-process
/// (hal::SimulatedExo) when the file has a `simulation:` section, else CiA 402
/// drives on SocketCAN, one socket per bus (hal::CanExo over
/// hal::SocketCanTransport). Either way the caller gets the hal::HapticDevice the
/// loop runs on and the hal::CanExo under it (its per-bus drivers, for reports).
/// Nothing is booted here: boot() does it, on the clock given. Setup only.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "hc/hal/can_exo.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/haptic_device.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/hal/socketcan.hpp"
#include "hc/rt/expected.hpp"

namespace hc::app {

struct DeviceOpenOptions {
  hal::CanExoOptions can;  ///< SDO and boot timeouts
  /// Each bus's socket receive buffer [bytes]: a stall of the process must not drop TPDOs.
  int rcvbuf_bytes = 1 << 20;
  /// The clock [ns] of the boot and of the simulated drives; empty: the monotonic clock.
  std::function<std::int64_t()> now;
  /// Simulated drives on a simulated clock: moves `now` by dt [ns] at each boot
  /// poll (see hal::SimulatedExoOptions::advance); empty: time passes by itself.
  std::function<void(std::int64_t)> advance;
  /// Changes joint i's simulated drive before it is built (tests inject faults). Setup only.
  std::function<void(hal::VirtualDriveConfig&, std::size_t joint)> drive_setup;
};

class OpenedDevice {
 public:
  /// Opens what `device` describes (it must be valid: hal::validateDeviceConfig).
  /// Errors name the bus (a socket that cannot be opened) or the device.
  static Expected<std::unique_ptr<OpenedDevice>> open(const hal::DeviceConfig& device,
                                                      const DeviceOpenOptions& options = {});

  /// Boots every bus (hal::CanExo::boot; simulated drives stepped while it waits).
  Expected<void> boot();

  hal::HapticDevice& device() noexcept;
  hal::CanExo& exo() noexcept;
  const hal::CanExo& exo() const noexcept;
  bool simulated() const noexcept { return sim_ != nullptr; }
  /// The simulated device (nullptr on SocketCAN): its drives and buses, for tests.
  hal::SimulatedExo* simulation() noexcept { return sim_.get(); }

 private:
  OpenedDevice() = default;
  DeviceOpenOptions options_;
  std::unique_ptr<hal::SimulatedExo> sim_;
  std::vector<std::unique_ptr<hal::SocketCanTransport>> sockets_;
  std::unique_ptr<hal::CanExo> can_;
};

}  // namespace hc::app
