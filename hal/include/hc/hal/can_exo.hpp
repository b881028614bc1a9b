#pragma once
/// CanExo: the exoskeleton as a HapticDevice over one or more CAN buses. One
/// ExoDriver per bus (its own SYNC, heartbeats, master heartbeat and bus budget),
/// the device's joints mapped by name to (bus, drive) from a DeviceConfig; each
/// drive's scaling (gear, encoder, direction, zero offset, rated torque) from the
/// file, checked against the drive at boot (exo_driver.hpp).
///
/// Setup: create() (validates the configuration, checks every bus's budget:
/// refused with what would fit, naming the bus), boot() (every bus in turn).
/// The cycle (RT-safe: noexcept, no allocation, bounded): read(), write(),
/// requestSafeState(), requestEnable(), requestFaultReset(), the queries.
///
/// The safe state spans the buses: a fault any bus's driver sees (heartbeat
/// loss, EMCY, bus-off, stale feedback, a drop-out, a drive in fault) or a
/// non-finite command puts every bus in its safe state before the next write:
/// that write's RPDOs carry torque 0 + quick stop (then disable voltage) on
/// every bus. The first cause is latched (bus, reason); requestEnable() leaves
/// it, refused while a cause persists on any bus (nothing changes when refused).

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "hc/hal/can.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/haptic_device.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

/// The transport of one bus of a DeviceConfig; it must outlive the CanExo.
struct BusTransport {
  std::string bus;                    ///< a DeviceBusConfig::name
  CanTransport* transport = nullptr;  ///< SocketCanTransport, VirtualBusPort, ...
};

/// What create() takes besides the device file (setup timing).
struct CanExoOptions {
  std::int64_t sdo_timeout_ns = 200'000'000;     ///< per SDO response at boot [ns]
  std::int64_t boot_timeout_ns = 2'000'000'000;  ///< per bus, for boot-up and operational [ns]
};

/// The ExoDriverConfig of one bus of a device (its joints in device order, their
/// scaling and limits, the device's timing). Exposed for tools and tests. Setup only.
ExoDriverConfig exoDriverConfigFor(const DeviceConfig& device, std::size_t bus,
                                   const CanExoOptions& options = {});

class CanExo final : public HapticDevice {
 public:
  static constexpr std::size_t kNoBus = std::numeric_limits<std::size_t>::max();

  /// Validates `config` (validateDeviceConfig), creates one ExoDriver per bus
  /// (its budget checked at the bus's bitrate unless it is 0) and maps the
  /// joints. Every bus needs exactly one transport. Setup only.
  static Expected<CanExo> create(const DeviceConfig& config,
                                 std::span<const BusTransport> transports,
                                 const CanExoOptions& options = {});

  /// Boots every bus's drives in turn (ExoDriver::boot); an error names the bus.
  /// `pump` runs on every poll (in-process simulations step their drives there),
  /// `now` is the clock [ns] (empty: the monotonic clock). Setup only.
  Expected<void> boot(const std::function<void()>& pump = {},
                      const std::function<std::int64_t()>& now = {});

  // ---- HapticDevice ----
  std::size_t jointCount() const noexcept override { return n_; }
  std::string_view jointName(std::size_t i) const noexcept override { return names_[i]; }
  void read(std::int64_t now_ns) noexcept override;
  const DeviceJointState& joint(std::size_t i) const noexcept override { return joints_[i]; }
  Status write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept override;
  /// DeviceJointConfig::torque_limit_nm of device joint i [N·m].
  double torqueLimitNm(std::size_t i) const noexcept override {
    return config_.joints[i].torque_limit_nm;
  }
  void requestSafeState(std::int64_t now_ns) noexcept override;
  Status requestEnable(std::int64_t now_ns) noexcept override;
  void requestFaultReset() noexcept override;
  bool inSafeState() const noexcept override;
  /// The first cause's reason (kNone when not in the safe state).
  SafeReason safeReason() const noexcept override { return safe_; }
  bool allEnabled() const noexcept override;
  /// "bus 'arm' (can0): heartbeat lost: node 3 (r_elbow) silent for 201 ms; every bus
  /// in its safe state". Allocates.
  std::string describeSafeState() const override;

  // ---- buses and the joint map ----
  std::size_t busCount() const noexcept { return buses_.size(); }
  const std::string& busName(std::size_t b) const noexcept { return bus_names_[b]; }
  ExoDriver& driver(std::size_t b) noexcept { return drivers_[b]; }
  const ExoDriver& driver(std::size_t b) const noexcept { return drivers_[b]; }
  CanTransport& transport(std::size_t b) noexcept { return *buses_[b]; }
  /// The bus and the drive index on its driver of device joint i.
  std::size_t jointBus(std::size_t i) const noexcept { return map_[i].bus; }
  std::size_t jointDrive(std::size_t i) const noexcept { return map_[i].drive; }
  /// The device joint of that URDF joint name, if any. RT-safe.
  std::optional<std::size_t> findJoint(std::string_view name) const noexcept;
  /// The bus of the latched first cause (kNoBus: none, or a device-wide cause:
  /// requestSafeState(), a non-finite command).
  std::size_t safeBus() const noexcept { return safe_bus_; }
  std::int64_t safeSinceNs() const noexcept { return safe_since_ns_; }
  /// Every drive's scaling and where each value came from (ExoDriver::describeScaling),
  /// one line per joint, prefixed with its bus. Allocates.
  std::string describeScaling() const;
  /// Events of every bus's driver (source = drive index on its bus) and the device's
  /// own kHalSafeState (source = 0x100 + the cause's bus). Setup.
  void setEvents(EventRing* events) noexcept;

 private:
  friend class SimulatedExo;
  CanExo() = default;
  struct JointRef {
    std::size_t bus = 0;
    std::size_t drive = 0;
  };
  // latches the first cause seen on any bus and puts every bus in its safe state
  void propagate(std::int64_t now_ns) noexcept;
  void latch(SafeReason r, std::size_t bus, std::int64_t now_ns) noexcept;
  void refreshJoints() noexcept;

  DeviceConfig config_;
  std::vector<CanTransport*> buses_;    // per bus, sized at setup
  std::vector<std::string> bus_names_;  // per bus
  std::vector<ExoDriver> drivers_;      // per bus
  std::vector<std::string> names_;      // per device joint
  std::array<JointRef, kMaxDrives> map_{};
  std::array<DeviceJointState, kMaxDrives> joints_{};
  std::size_t n_ = 0;
  // per bus, the torques of its drives for this write
  std::array<std::array<double, kMaxDrives>, kMaxBuses> bus_tau_{};
  SafeReason safe_ = SafeReason::kNotBooted;
  std::size_t safe_bus_ = kNoBus;
  std::int64_t safe_since_ns_ = 0;
  bool booted_ = false;
  EventRing* events_ = nullptr;
};

}  // namespace hc::hal
