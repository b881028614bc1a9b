#pragma once
/// A simulated exoskeleton for the coupling loop: one simulated CiA 402 drive
/// (hal::VirtualDrive) per joint of an exoskeleton model, each moved by a
/// scripted operator arm through an impedance, on an in-process CAN bus
/// (hal::VirtualBus), and the exo driver (hal::ExoDriver) booted and enabled on
/// it. The loop talks to driver() over master(), exactly as on a real bus; a
/// test can attach more ports (a sniffer sees every frame the master sends) and
/// inject faults on the bus or in a drive.
///
/// create() is setup (allocates, boots: the clock advances through the boot
/// when it is a simulated one). poll() is RT-safe: it lets the drives answer
/// (on hardware the drives do that by themselves) and is the "plant" of a
/// simulation.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "hc/coupling/loop.hpp"
#include "hc/hal/drive_bus.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/haptic_device.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::coupling {

/// The operator's scripted motion of one joint: θ(t) = offset + a·sin(2πft + φ).
struct JointScript {
  double offset_rad = 0.0;
  double amplitude_rad = 0.0;
  double frequency_hz = 0.0;
  double phase_rad = 0.0;
};

struct SimulatedExoConfig {
  std::vector<JointScript> script;    ///< one per exo joint (model velocity order)
  std::vector<double> inertia_kg_m2;  ///< per joint; empty: 0.15 each
  double operator_stiffness_n_m_per_rad = 40.0;
  double operator_damping_n_m_s_per_rad = 2.0;
  double torque_limit_nm = 8.0;      ///< the driver's |τ| limit per joint [N·m]
  double torque_rate_nm_s = 2000.0;  ///< the driver's |dτ/dt| limit [N·m/s]
  double rate_hz = 1000.0;           ///< SYNC rate [Hz]
  /// The driver's configuration besides the drives (heartbeats, timeouts); the
  /// drives and the rate are filled in from the fields above.
  hal::ExoDriverConfig driver;
  /// Boot steps the simulated clock by this much per poll [ns] (simulated clock only).
  std::int64_t boot_step_ns = 100'000;
  bool enable = true;  ///< requestEnable() after boot
};

class SimulatedExo final : public hal::HapticDevice {
 public:
  /// `exo_model`: its 1-DOF joints in velocity order name the drives (node ids
  /// 1..n). `clock` is the loop's clock; `advance`, when set, moves a simulated
  /// clock by dt [ns] (the boot needs time to pass). Setup only.
  static Expected<std::unique_ptr<SimulatedExo>> create(
      const sim::Model& exo_model, const SimulatedExoConfig& config, LoopClock clock,
      void (*advance)(void*, std::int64_t) = nullptr, void* advance_user = nullptr);

  // ---- HapticDevice (one bus; joint i is drive i, named after the model's joint) ----
  std::size_t jointCount() const noexcept override { return n_; }
  std::string_view jointName(std::size_t i) const noexcept override { return names_[i]; }
  void read(std::int64_t now_ns) noexcept override;
  const hal::DeviceJointState& joint(std::size_t i) const noexcept override { return joints_[i]; }
  Status write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept override;
  /// The drives answer what the master sent, at the clock's time. RT-safe.
  void poll(std::int64_t now_ns) noexcept override;
  void requestSafeState(std::int64_t now_ns) noexcept override {
    driver_->requestSafeState(hal::SafeReason::kRequested, now_ns);
  }
  Status requestEnable(std::int64_t now_ns) noexcept override {
    return driver_->requestEnable(now_ns);
  }
  void requestFaultReset() noexcept override { driver_->requestFaultReset(); }
  bool inSafeState() const noexcept override { return driver_->inSafeState(); }
  hal::SafeReason safeReason() const noexcept override { return driver_->safeReason(); }
  bool allEnabled() const noexcept override { return driver_->allEnabled(); }
  std::string describeSafeState() const override { return driver_->describeSafeState(); }

  hal::VirtualBus& bus() noexcept { return *bus_; }
  hal::VirtualBusPort& master() noexcept { return *master_; }
  hal::DriveBus& drives() noexcept { return *drives_; }
  hal::ExoDriver& driver() noexcept { return *driver_; }
  std::size_t joints() const noexcept { return n_; }
  /// Where joint i started [rad] (the operator's arm at t = 0).
  double initialPositionRad(std::size_t i) const noexcept { return initial_[i]; }

 private:
  SimulatedExo() = default;
  std::unique_ptr<hal::VirtualBus> bus_;
  hal::VirtualBusPort* master_ = nullptr;
  hal::VirtualBusPort* field_ = nullptr;
  std::unique_ptr<hal::DriveBus> drives_;
  std::unique_ptr<hal::ExoDriver> driver_;
  std::size_t n_ = 0;
  std::array<double, kMaxDrives> initial_{};
  std::vector<std::string> names_;  // sized at setup
  std::array<hal::DeviceJointState, kMaxDrives> joints_{};
};

}  // namespace hc::coupling
