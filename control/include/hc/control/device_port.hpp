#pragma once
/// Passivity at the haptic device's port (Hannaford & Ryu, "Time-domain
/// passivity control of haptic interfaces", IEEE T-RA 18(1), 2002): the energy
/// the operator puts into the virtual side through the device's joints, observed
/// from what the drives report, and a variable damper at the device that
/// dissipates the observed excess, with an energy-tank variant.
///
/// Sign convention: τ is the torque the loop commands on the device's joints
/// (what the operator's arm feels), θ the joints' positions. The power the
/// operator puts into the virtual side is −τᵀθ̇ (a torque that resists the
/// motion takes energy from the operator), so the virtual side seen from the
/// device is passive iff E(n) = Σ −τᵀΔθ ≥ −E₀ for all n (E₀: what it held at
/// the start: 0 for Hannaford–Ryu, the tank's initial energy with the tank).
///
/// The zero-order hold and the bus delay. A command is held over a whole
/// period, so its work over the interval is exactly τᵀ(θ(t_{k+1}) − θ(t_k)) —
/// positions, not τᵀθ̇Δt, which would charge the hold's error to the port. On
/// the CAN bus a command written in cycle k is applied at that cycle's SYNC and
/// the positions the loop reads in cycle k were sampled at the previous SYNC:
/// the command of cycle k is held over the interval the loop observes in cycle
/// k + 1 + delay_cycles (delay_cycles = 1 on the bus: DevicePortConfig). The
/// observer pairs each interval with the command that was held over it, from a
/// ring of the last commands, so a delayed command's energy is charged to the
/// interval it acted in.
///
/// The passivity controller (DevicePortConfig::controller). The observer only
/// sees a command's energy after it acted; the controller acts on a forecast:
/// the tank's level now, plus the energy of the delay_cycles commands sent but
/// not yet observed and of the one being sent, each at the current velocity
/// (P = −τᵀθ̇ over a period). If the forecast ends below the floor, the command
/// gets a damper −α θ̇ with α = (floor − forecast) / (|θ̇|² T) ≥ 0: exactly the
/// forecast excess dissipated, as Hannaford–Ryu's α(n) = −E(n)/(v(n)² ΔT). Its
/// limits, each counted in DevicePortState: α ≤ max_damping; each joint's
/// torque within its limit (the damper is scaled down, never the operator's
/// torque clipped by it); below min_speed the velocity is mostly noise and the
/// damper would be a noise amplifier, so it does not act (the deficit stays and
/// is paid when the joint moves). The observer, not the forecast, is the truth:
/// the forecast's error shows in the observer, and the floor (a small margin
/// above 0) absorbs it.
///
/// Modes. kHannafordRyu: the tank starts empty with no cap (E₀ = 0): every
/// joule the operator put in can be given back, none more. kTank: it starts
/// with initial_j and is capped at max_j (what the operator puts in above the
/// cap is spilled, booked): energy stored long ago cannot be spent all at once,
/// the known weakness of the plain observer (a large store switches the
/// controller off for a long time). kOff: the observer only, the command is
/// passed through.
///
/// configure() is setup (validates, fails with a message); reset(), observe()
/// and filter() are RT-safe: noexcept, no allocation, O(joints · delay).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"

namespace hc::control {

enum class DevicePassivityMode : std::uint8_t {
  kOff,           ///< observe only; commands pass through
  kHannafordRyu,  ///< E₀ = 0, no cap
  kTank,          ///< E₀ = initial_j, capped at max_j
};
const char* devicePassivityModeName(DevicePassivityMode m) noexcept;

inline constexpr std::size_t kMaxDevicePortDelay = 4;  ///< delay_cycles at most

struct DevicePortConfig {
  DevicePassivityMode controller = DevicePassivityMode::kOff;
  double period_s = 1e-3;          ///< T: the loop's period [s]
  std::uint32_t delay_cycles = 1;  ///< cycles between a command and its interval (file comment)
  double floor_j = 1e-3;           ///< the controller keeps the forecast tank above this [J]
  double initial_j = 0.05;         ///< kTank: E₀ [J]
  double max_j = 0.2;              ///< kTank: cap [J], >= initial_j
  double max_damping = 50.0;       ///< α at most [N·m·s/rad]
  double min_speed_rad_s = 0.01;   ///< |θ̇| below this: the damper does not act [rad/s]
  /// per joint: |τ| at most [N·m] (the drives' limits); 0 entries: unlimited
  std::array<double, kMaxDrives> torque_limit_nm{};
};

/// What the port observed and did; all of it is the cycle's state.
struct DevicePortState {
  std::size_t joints = 0;
  double energy_j = 0.0;          ///< E(n) = Σ −τᵀΔθ: into the virtual side [J]
  double min_energy_j = 0.0;      ///< its minimum [J]
  double bound_j = 0.0;           ///< −E₀: passive while min_energy_j >= bound_j [J]
  double tank_j = 0.0;            ///< E₀ + E(n) − spilled (kTank: capped) [J]
  double spilled_j = 0.0;         ///< kTank: put in above the cap [J]
  double dissipated_j = 0.0;      ///< the damper's planned dissipation, Σ α|θ̇|²T [J]
  double last_damping = 0.0;      ///< α of the last filter() [N·m·s/rad]
  double forecast_j = 0.0;        ///< the last forecast, before the damper [J]
  std::uint64_t observed = 0;     ///< intervals observed
  std::uint64_t active = 0;       ///< filter() calls that added a damper
  std::uint64_t saturated = 0;    ///< ... that hit max_damping or a torque limit
  std::uint64_t below_speed = 0;  ///< ... that wanted to act below min_speed
  bool started = false;
  std::array<double, kMaxDrives> last_position{};  ///< θ at the last observe() [rad]
  /// the last delay_cycles + 1 commands sent, newest at `head` [N·m]
  std::array<std::array<double, kMaxDrives>, kMaxDevicePortDelay + 1> sent{};
  std::size_t head = 0;
};

class DevicePort {
 public:
  /// Validates `c` for `joints` joints (1..kMaxDrives). Setup only.
  static Expected<DevicePort> create(const DevicePortConfig& c, std::size_t joints);

  const DevicePortConfig& config() const noexcept { return cfg_; }
  const DevicePortState& state() const noexcept { return st_; }

  /// Starts (again) at positions θ: the energy at 0, the tank at E₀, no
  /// command in flight (a resume: the drives were disabled). RT-safe.
  void reset(std::span<const double> position_rad) noexcept;

  /// The interval since the last call: E += −τ_heldᵀ(θ − θ_prev), τ_held the
  /// command that was held over it (file comment). Returns the increment [J].
  /// The first call after reset() only takes θ. RT-safe.
  double observe(std::span<const double> position_rad) noexcept;

  /// The command to send this cycle: `torque_nm` (in/out, the desired torques,
  /// already within the drives' limits) plus the controller's damper at the
  /// joints' velocity θ̇ (the drives' report) [rad/s]; then records it as sent.
  /// With kOff only records it. Returns α [N·m·s/rad]. RT-safe.
  double filter(std::span<double> torque_nm, std::span<const double> velocity_rad_s) noexcept;

  /// Records a command sent without filter() (e.g. the safe state's zeros), so
  /// the observer pairs the next intervals right. RT-safe.
  void recordSent(std::span<const double> torque_nm) noexcept;

  /// Replaces the command last recorded (by filter() or recordSent()) with the
  /// one the device applied: its own limits and torque rate limit may have
  /// changed it (HapticDevice's commanded_nm after write()), and the observer
  /// must charge each interval what acted over it. RT-safe.
  void amendSent(std::span<const double> torque_nm) noexcept;

 private:
  const std::array<double, kMaxDrives>& heldOver(std::size_t ago) const noexcept;
  DevicePortConfig cfg_;
  DevicePortState st_;
};

}  // namespace hc::control
