#pragma once
/// SimulatedExo: a HapticDevice for simulation and tests, from a DeviceConfig
/// with a `simulation:` section. Per bus an in-process VirtualBus (ports
/// "master" and "drives"), per joint a simulated CiA 402 drive (VirtualDrive:
/// its mechanics and scripted operator from the joint's SimulatedJointConfig,
/// its scaling — gear, encoder, direction, zero offset, rated torque — from the
/// joint's DeviceJointConfig unless the simulation entry gives the drive other
/// values), a DriveBus per bus, and a CanExo booted on top: the loop talks to it
/// exactly as to hardware, bus by bus.
///
/// create() is setup (allocates, boots every bus: the clock advances through the
/// boot when it is a simulated one). The cycle (RT-safe): the HapticDevice calls
/// (CanExo's), and poll(now), which lets every bus's drives answer what the
/// master sent (on hardware the drives do that by themselves): the plant of a
/// simulation, outside the loop's cycle.
///
/// For tests: the VirtualBus of each bus (fault injection: bus-off, drops,
/// delays), each joint's VirtualDrive (setFaults, injectFault, its physics),
/// attachSniffer() (a port that sees every frame on that bus).

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "hc/hal/can_exo.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/drive_bus.hpp"
#include "hc/hal/haptic_device.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/hal/virtual_drive.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

struct SimulatedExoOptions {
  /// The clock [ns]. Empty: the SimulatedExo's own simulated clock (now()), from
  /// start_ns, moved by boot_step_ns per boot poll and by the now_ns the cycle
  /// calls pass.
  std::function<std::int64_t()> now;
  /// Moves a simulated `now` by dt [ns] at each boot poll; empty with `now` set: a
  /// real clock (time passes by itself; boot then spins on it).
  std::function<void(std::int64_t)> advance;
  std::int64_t start_ns = 0;            ///< the own clock's start [ns]
  std::int64_t boot_step_ns = 100'000;  ///< per boot poll (simulated clocks) [ns]
  bool boot = true;                     ///< boot in create(); false: boot() later
  bool enable = false;                  ///< requestEnable() after boot
  CanExoOptions can;                    ///< SDO and boot timeouts
  /// The transport the CanExo uses on bus b: by default the master port itself;
  /// given, what it returns for (b, master port) — e.g. a recorder around it,
  /// which must outlive the SimulatedExo. Setup only.
  std::function<CanTransport&(std::size_t bus, CanTransport& master)> transport;
  /// Changes joint i's simulated drive before it is built (fault schedules, the
  /// quick stop time, absent objects, ...). Setup only.
  std::function<void(VirtualDriveConfig&, std::size_t joint)> drive_setup;
};

/// The simulated drive of one joint as SimulatedExo builds it (node id, scaling,
/// mechanics, operator), before SimulatedExoOptions::drive_setup. Setup only.
VirtualDriveConfig virtualDriveConfigFor(const DeviceJointConfig& joint,
                                         const SimulatedJointConfig& sim);

class SimulatedExo final : public HapticDevice {
 public:
  /// `config` must be valid (validateDeviceConfig) and have a simulation entry
  /// per joint. Bus interfaces are ignored: every bus is in-process. Setup only.
  static Expected<std::unique_ptr<SimulatedExo>> create(const DeviceConfig& config,
                                                        const SimulatedExoOptions& options = {});

  /// Boots every bus (create() does unless SimulatedExoOptions::boot is false),
  /// on the options' clock, then requestEnable() if they say so. Setup only.
  Expected<void> boot();

  // ---- HapticDevice: CanExo's, on the in-process buses ----
  std::size_t jointCount() const noexcept override { return exo_.jointCount(); }
  std::string_view jointName(std::size_t i) const noexcept override { return exo_.jointName(i); }
  void read(std::int64_t now_ns) noexcept override;
  const DeviceJointState& joint(std::size_t i) const noexcept override { return exo_.joint(i); }
  Status write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept override;
  double torqueLimitNm(std::size_t i) const noexcept override { return exo_.torqueLimitNm(i); }
  /// Every bus's clock to now_ns, then its drives take what arrived and tick.
  void poll(std::int64_t now_ns) noexcept override;
  void requestSafeState(std::int64_t now_ns) noexcept override { exo_.requestSafeState(now_ns); }
  Status requestEnable(std::int64_t now_ns) noexcept override { return exo_.requestEnable(now_ns); }
  void requestFaultReset() noexcept override { exo_.requestFaultReset(); }
  bool inSafeState() const noexcept override { return exo_.inSafeState(); }
  SafeReason safeReason() const noexcept override { return exo_.safeReason(); }
  bool allEnabled() const noexcept override { return exo_.allEnabled(); }
  std::string describeSafeState() const override { return exo_.describeSafeState(); }

  // ---- for tests and tools ----
  CanExo& exo() noexcept { return exo_; }
  const CanExo& exo() const noexcept { return exo_; }
  /// The latest time the buses were set to (the end of boot, then poll()'s) [ns].
  std::int64_t now() const noexcept { return now_ns_; }
  std::size_t busCount() const noexcept { return buses_.size(); }
  /// The bus index of a DeviceBusConfig::name, if any.
  std::optional<std::size_t> findBus(std::string_view name) const noexcept;
  VirtualBus& bus(std::size_t b) noexcept { return *buses_[b].bus; }
  /// The master's port on bus b (the CanExo's transport there).
  VirtualBusPort& master(std::size_t b) noexcept { return *buses_[b].master; }
  DriveBus& drives(std::size_t b) noexcept { return *buses_[b].drives; }
  /// Device joint i's simulated drive.
  VirtualDrive& drive(std::size_t i) noexcept;
  /// A new port on bus b that receives every frame sent there from now on
  /// (name unique on that bus). Setup only.
  Expected<VirtualBusPort*> attachSniffer(std::size_t b, const std::string& name = "sniffer");
  /// Where joint i started [rad] (the operator's arm at t = 0 with an operator).
  double initialPositionRad(std::size_t i) const noexcept { return initial_[i]; }

 private:
  SimulatedExo() = default;
  struct Bus {
    std::unique_ptr<VirtualBus> bus;
    VirtualBusPort* master = nullptr;
    VirtualBusPort* field = nullptr;
    std::unique_ptr<DriveBus> drives;
  };
  std::vector<Bus> buses_;  // sized at setup
  CanExo exo_;
  // the boot's clock (setup only)
  std::function<std::int64_t()> boot_now_;
  std::function<void(std::int64_t)> boot_advance_;
  std::int64_t boot_step_ns_ = 100'000;
  bool enable_ = false;
  std::int64_t now_ns_ = 0;
  std::array<double, kMaxDrives> initial_{};
};

}  // namespace hc::hal
