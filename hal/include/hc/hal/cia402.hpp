#pragma once
/// The CiA 402 drive profile: the state machine read from the statusword, the
/// controlword that moves a drive towards a wanted state, and SI scaling.
/// Facts: ../shared/notes/canopen.md. All RT-safe.

#include <cstdint>

namespace hc::hal::cia402 {

enum class State : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  ///< a statusword that matches no state
};
const char* stateName(State s) noexcept;

/// The state a statusword (0x6041) reports (mask/value pairs of CiA 402).
State decodeStatusword(std::uint16_t sw) noexcept;

inline constexpr std::uint16_t kCwShutdown = 0x0006;
inline constexpr std::uint16_t kCwSwitchOn = 0x0007;
inline constexpr std::uint16_t kCwEnableOperation = 0x000F;
inline constexpr std::uint16_t kCwDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCwQuickStop = 0x0002;
inline constexpr std::uint16_t kCwDisableOperation = 0x0007;
inline constexpr std::uint16_t kCwFaultReset = 0x0080;  ///< acts on the rising edge of bit 7

/// What the master wants of a drive.
enum class Goal : std::uint8_t {
  kDisabled,   ///< switch on disabled (power stage off)
  kEnabled,    ///< operation enabled
  kQuickStop,  ///< quick stop active, then (drive's option code) switch on disabled
};

/// The controlword to send this cycle to move a drive in `state` one transition
/// towards `goal`. A drive in fault is reset (rising edge of bit 7) only when
/// `fault_reset` is set; `previous` is the last controlword sent (for the edge).
std::uint16_t nextControlword(State state, Goal goal, bool fault_reset,
                              std::uint16_t previous) noexcept;

/// The drive-side transition: what a CiA 402 drive does with a controlword in a
/// state (used by the simulated drives; `fault` = a fault is present).
State applyControlword(State state, std::uint16_t cw, std::uint16_t previous_cw) noexcept;
/// The statusword a drive in `state` reports (bit 9 remote set, bit 4 voltage enabled
/// when the power stage is on).
std::uint16_t statuswordFor(State state) noexcept;

/// SI scaling of one joint: encoder counts per motor revolution, gear ratio
/// (motor revolutions per joint revolution), rated torque 0x6076 [mN·m] at the motor,
/// torque at the joint = motor torque × gear × efficiency (efficiency 1 here); the
/// drive's sense of rotation against the joint's (direction) and the joint angle
/// where the drive reads 0 (zero offset):
///   q_joint [rad]    = direction · 2π · counts / (counts_per_rev · gear_ratio) + zero_offset_rad
///   q̇_joint [rad/s]  = direction · 2π · v · velocity_counts_per_s / (counts_per_rev · gear_ratio)
///   τ_joint [N·m]    = direction · permille / 1000 · rated_torque_mnm / 1000 · gear_ratio
/// (τ_drive = direction · τ_joint). Angles, velocities and torques at the joint are in
/// the URDF's sense and zero. Unchecked here: counts_per_rev, gear_ratio,
/// rated_torque_mnm, velocity_counts_per_s > 0 and direction = ±1 are the caller's
/// (validateDeviceConfig, ExoDriver::create, validateDriveConfig check them).
struct Scaling {
  double counts_per_rev = 4096.0;      ///< encoder [counts / motor rev]
  double gear_ratio = 100.0;           ///< [motor rev / joint rev]
  double rated_torque_mnm = 1000.0;    ///< 0x6076 at the motor [mN·m]
  double velocity_counts_per_s = 1.0;  ///< velocity actual unit: counts/s per unit (1 = counts/s)
  int direction = 1;                   ///< +1: the drive counts up as the joint angle grows; −1
  double zero_offset_rad = 0.0;        ///< the joint angle where the drive reads 0 counts [rad]

  double positionRad(std::int32_t counts) const noexcept;
  /// The counts for a joint angle, rounded, saturated to int32 (0 for NaN).
  std::int32_t positionCounts(double rad) const noexcept;
  double velocityRadS(std::int32_t v) const noexcept;
  std::int32_t velocityUnits(double rad_s) const noexcept;
  /// Joint torque [N·m] of a per-mille-of-rated-torque value (0x6071 / 0x6077).
  double torqueNm(std::int16_t permille) const noexcept;
  /// The per-mille value for a joint torque, rounded, saturated to int16.
  std::int16_t torquePermille(double nm) const noexcept;
};

/// A ratio num/den within 1e-9 (relative) of `value` with num, den in 1..2^32-1,
/// den as small as that allows (continued fractions): how a drive reports a gear
/// ratio (0x6091) or an encoder resolution (0x608F) as two integers. False for a
/// value that is not finite, <= 0 or beyond what two u32 can express. RT-safe.
bool toRatio(double value, std::uint32_t& num, std::uint32_t& den) noexcept;

}  // namespace hc::hal::cia402
