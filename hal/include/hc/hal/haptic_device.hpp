#pragma once
/// HapticDevice: what the coupling loop needs of a haptic device (the
/// exoskeleton), whatever carries it — CiA 402 drives on one or more CAN buses
/// (CanExo), simulated drives on an in-process bus (SimulatedExo): joint states
/// in, joint torques out, a safe state. Joints are named after the device's URDF
/// joints; users map them by name, never by position. Angles, velocities and
/// torques are at the joint, in the URDF's sense of rotation and zero (direction
/// and zero offset applied), SI units.
///
/// Setup: an implementation's create() / boot(). The cycle (RT-safe: noexcept,
/// no allocation, bounded): read(), joint(), write(), poll(), requestSafeState(),
/// requestEnable(), requestFaultReset(), the state queries. describeSafeState()
/// allocates: not from the cycle.
///
/// The safe state: read() or write() enter it on any fault the device sees
/// (heartbeat loss, EMCY, bus-off, stale feedback, a drive that drops out, a
/// non-finite command, …); requestSafeState() enters it at once. In it, every
/// write() sends torque 0 + quick stop (then disable voltage) to every drive on
/// every bus, in the same write. Only requestEnable(), refused while a cause
/// persists, leaves it.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>

#include "hc/hal/exo_driver.hpp"
#include "hc/rt/status.hpp"

namespace hc::hal {

/// One joint as the device reports it (see the file comment for units and sense).
struct DeviceJointState {
  double position_rad = 0.0;    ///< [rad] (or [m] for a prismatic joint)
  double velocity_rad_s = 0.0;  ///< [rad/s]
  double torque_nm = 0.0;       ///< measured joint torque [N·m]
  double commanded_nm = 0.0;    ///< what the last write() sent, after limits [N·m]
  /// commanded_nm at the bus's torque resolution: what the drive applies [N·m]
  double sent_nm = 0.0;
  bool valid = false;  ///< a reading has arrived since boot
  bool fresh = false;  ///< the latest read() brought a new reading
  std::int64_t age_ns = std::numeric_limits<std::int64_t>::max();  ///< how old it is [ns]
  bool enabled = false;  ///< the drive reports operation enabled
};

class HapticDevice {
 public:
  virtual ~HapticDevice() = default;

  /// Joints, in the device's own order (names: jointName). Setup-side or RT.
  virtual std::size_t jointCount() const noexcept = 0;
  /// The URDF joint this device joint is. Stable for the device's lifetime.
  virtual std::string_view jointName(std::size_t i) const noexcept = 0;

  /// Reads what arrived on every bus: joint states, heartbeats, EMCYs, bus states;
  /// enters the safe state on a fault seen here. RT-safe.
  virtual void read(std::int64_t now_ns) noexcept = 0;
  virtual const DeviceJointState& joint(std::size_t i) const noexcept = 0;
  /// Sends one torque per joint [N·m] (limits applied; torque 0 + quick stop in
  /// the safe state), then each bus's SYNC. kInvalidArgument for a wrong size or a
  /// non-finite value (the safe state is entered in this same call). RT-safe.
  virtual Status write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept = 0;
  /// Joint i's torque limit as the device applies it in write() [N·m]; 0: the
  /// device does not say (the caller's configuration then). RT-safe.
  virtual double torqueLimitNm(std::size_t /*i*/) const noexcept { return 0.0; }
  /// Simulated devices step their drives and physics here (after write, outside
  /// the loop's cycle); hardware does nothing. RT-safe.
  virtual void poll(std::int64_t /*now_ns*/) noexcept {}

  /// Safe state now, on every bus (a stop button, the deadline monitor). RT-safe.
  virtual void requestSafeState(std::int64_t now_ns) noexcept = 0;
  /// Operation enabled on every drive (over the next writes), refused while a
  /// safe-state cause persists on any bus. RT-safe.
  virtual Status requestEnable(std::int64_t now_ns) noexcept = 0;
  /// A fault reset edge for drives in fault, on the next writes. RT-safe.
  virtual void requestFaultReset() noexcept = 0;

  virtual bool inSafeState() const noexcept = 0;
  virtual SafeReason safeReason() const noexcept = 0;
  /// Every joint reports operation enabled.
  virtual bool allEnabled() const noexcept = 0;
  /// "bus 1 (can1): heartbeat lost: node 3 (elbow) silent for 201 ms", etc. Allocates.
  virtual std::string describeSafeState() const = 0;
};

}  // namespace hc::hal
