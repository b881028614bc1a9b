#include "hc/hal/cia402.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace hc::hal::cia402 {

const char* stateName(State s) noexcept {
  switch (s) {
    case State::kNotReadyToSwitchOn:
      return "not_ready_to_switch_on";
    case State::kSwitchOnDisabled:
      return "switch_on_disabled";
    case State::kReadyToSwitchOn:
      return "ready_to_switch_on";
    case State::kSwitchedOn:
      return "switched_on";
    case State::kOperationEnabled:
      return "operation_enabled";
    case State::kQuickStopActive:
      return "quick_stop_active";
    case State::kFaultReactionActive:
      return "fault_reaction_active";
    case State::kFault:
      return "fault";
    case State::kUnknown:
      return "unknown";
  }
  return "unknown";
}

State decodeStatusword(std::uint16_t sw) noexcept {
  if ((sw & 0x4F) == 0x00) return State::kNotReadyToSwitchOn;
  if ((sw & 0x4F) == 0x40) return State::kSwitchOnDisabled;
  if ((sw & 0x6F) == 0x21) return State::kReadyToSwitchOn;
  if ((sw & 0x6F) == 0x23) return State::kSwitchedOn;
  if ((sw & 0x6F) == 0x27) return State::kOperationEnabled;
  if ((sw & 0x6F) == 0x07) return State::kQuickStopActive;
  if ((sw & 0x4F) == 0x0F) return State::kFaultReactionActive;
  if ((sw & 0x4F) == 0x08) return State::kFault;
  return State::kUnknown;
}

std::uint16_t nextControlword(State state, Goal goal, bool fault_reset,
                              std::uint16_t previous) noexcept {
  switch (state) {
    case State::kFault:
      // fault reset is the rising edge of bit 7: send 0 first if it was already set
      if (!fault_reset) return kCwDisableVoltage;
      return (previous & kCwFaultReset) != 0 ? kCwDisableVoltage : kCwFaultReset;
    case State::kFaultReactionActive:
    case State::kNotReadyToSwitchOn:
    case State::kUnknown:
      return kCwDisableVoltage;
    case State::kSwitchOnDisabled:
      return goal == Goal::kEnabled ? kCwShutdown : kCwDisableVoltage;
    case State::kReadyToSwitchOn:
      return goal == Goal::kEnabled ? kCwSwitchOn : kCwDisableVoltage;
    case State::kSwitchedOn:
      return goal == Goal::kEnabled ? kCwEnableOperation : kCwDisableVoltage;
    case State::kOperationEnabled:
      if (goal == Goal::kEnabled) return kCwEnableOperation;
      return goal == Goal::kQuickStop ? kCwQuickStop : kCwDisableVoltage;
    case State::kQuickStopActive:
      return goal == Goal::kQuickStop ? kCwQuickStop : kCwDisableVoltage;
  }
  return kCwDisableVoltage;
}

State applyControlword(State s, std::uint16_t cw, std::uint16_t previous_cw) noexcept {
  const bool reset_edge = (cw & 0x80) != 0 && (previous_cw & 0x80) == 0;
  // CiA 402 command decoding (bits 7, 3, 2, 1, 0)
  const bool disable_voltage = (cw & 0x02) == 0;  // xxxx xx0x
  const bool quick_stop = (cw & 0x06) == 0x02;    // xxxx x01x
  const bool shutdown = (cw & 0x87) == 0x06;      // 0xxx x110
  const bool switch_on = (cw & 0x8F) == 0x07;     // 0xxx 0111
  const bool enable_op = (cw & 0x8F) == 0x0F;     // 0xxx 1111
  switch (s) {
    case State::kNotReadyToSwitchOn:
      return State::kSwitchOnDisabled;  // transition 1: automatic
    case State::kSwitchOnDisabled:
      return shutdown ? State::kReadyToSwitchOn : s;  // 2
    case State::kReadyToSwitchOn:
      if (switch_on || enable_op) return State::kSwitchedOn;               // 3 (enable: 3 then 4)
      if (disable_voltage || quick_stop) return State::kSwitchOnDisabled;  // 7
      return s;
    case State::kSwitchedOn:
      if (enable_op) return State::kOperationEnabled;                      // 4
      if (shutdown) return State::kReadyToSwitchOn;                        // 6
      if (disable_voltage || quick_stop) return State::kSwitchOnDisabled;  // 10
      return s;
    case State::kOperationEnabled:
      if (quick_stop) return State::kQuickStopActive;        // 11
      if (disable_voltage) return State::kSwitchOnDisabled;  // 9
      if (shutdown) return State::kReadyToSwitchOn;          // 8
      if (switch_on) return State::kSwitchedOn;              // 5
      return s;
    case State::kQuickStopActive:
      if (disable_voltage) return State::kSwitchOnDisabled;  // 12
      if (enable_op) return State::kOperationEnabled;        // 16
      return s;
    case State::kFaultReactionActive:
      return State::kFault;  // 14: when the reaction is done
    case State::kFault:
      return reset_edge ? State::kSwitchOnDisabled : s;  // 15
    case State::kUnknown:
      return State::kSwitchOnDisabled;
  }
  return s;
}

std::uint16_t statuswordFor(State s) noexcept {
  constexpr std::uint16_t kRemote = 0x0200;
  constexpr std::uint16_t kVoltageEnabled = 0x0010;
  switch (s) {
    case State::kNotReadyToSwitchOn:
      return kRemote | 0x00;
    case State::kSwitchOnDisabled:
      return kRemote | 0x40;
    case State::kReadyToSwitchOn:
      return kRemote | kVoltageEnabled | 0x21;
    case State::kSwitchedOn:
      return kRemote | kVoltageEnabled | 0x23;
    case State::kOperationEnabled:
      return kRemote | kVoltageEnabled | 0x27;
    case State::kQuickStopActive:
      return kRemote | kVoltageEnabled | 0x07;
    case State::kFaultReactionActive:
      return kRemote | 0x0F;
    case State::kFault:
      return kRemote | 0x08;
    case State::kUnknown:
      return 0x00;
  }
  return 0x00;
}

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::int32_t saturate32(double v) noexcept {
  if (!std::isfinite(v)) return 0;
  constexpr double lo = std::numeric_limits<std::int32_t>::min();
  constexpr double hi = std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int32_t>(std::llround(v < lo ? lo : v > hi ? hi : v));
}
}  // namespace

double Scaling::positionRad(std::int32_t counts) const noexcept {
  return static_cast<double>(direction) * static_cast<double>(counts) /
             (counts_per_rev * gear_ratio) * kTwoPi +
         zero_offset_rad;
}
std::int32_t Scaling::positionCounts(double rad) const noexcept {
  return saturate32(static_cast<double>(direction) * (rad - zero_offset_rad) / kTwoPi *
                    counts_per_rev * gear_ratio);
}
double Scaling::velocityRadS(std::int32_t v) const noexcept {
  return static_cast<double>(direction) * static_cast<double>(v) * velocity_counts_per_s /
         (counts_per_rev * gear_ratio) * kTwoPi;
}
std::int32_t Scaling::velocityUnits(double rad_s) const noexcept {
  return saturate32(static_cast<double>(direction) * rad_s / kTwoPi * counts_per_rev * gear_ratio /
                    velocity_counts_per_s);
}
double Scaling::torqueNm(std::int16_t permille) const noexcept {
  return static_cast<double>(direction) * static_cast<double>(permille) * 1e-3 * rated_torque_mnm *
         1e-3 * gear_ratio;
}
std::int16_t Scaling::torquePermille(double nm) const noexcept {
  if (!std::isfinite(nm)) return 0;
  const double v =
      static_cast<double>(direction) * nm / (gear_ratio * rated_torque_mnm * 1e-3) * 1e3;
  const double c = v < -32768.0 ? -32768.0 : v > 32767.0 ? 32767.0 : v;
  return static_cast<std::int16_t>(std::lround(c));
}

bool toRatio(double value, std::uint32_t& num, std::uint32_t& den) noexcept {
  constexpr double kMax = 4294967295.0;
  if (!std::isfinite(value) || !(value > 0.0) || value > kMax || value * kMax < 1.0) return false;
  // convergents h/k of the continued fraction of value; the first within 1e-9 wins
  double h0 = 1.0, h1 = 0.0, k0 = 0.0, k1 = 1.0;  // h_{-1}, h_{-2}, k_{-1}, k_{-2}
  double x = value;
  double best_h = std::round(value), best_k = 1.0;
  for (int i = 0; i < 64; ++i) {  // bounded: convergents of a double end long before
    const double a = std::floor(x);
    const double h = a * h0 + h1;
    const double k = a * k0 + k1;
    if (h > kMax || k > kMax) break;
    best_h = h;
    best_k = k;
    if (std::fabs(h / k - value) <= 1e-9 * value) break;
    const double frac = x - a;
    if (frac < 1e-15) break;
    x = 1.0 / frac;
    h1 = h0;
    h0 = h;
    k1 = k0;
    k0 = k;
  }
  if (best_h < 1.0 || best_h > kMax || best_k < 1.0 || best_k > kMax) return false;
  num = static_cast<std::uint32_t>(best_h);
  den = static_cast<std::uint32_t>(best_k);
  return true;
}

}  // namespace hc::hal::cia402
