#pragma once
// Private to the simulated drive (virtual_drive*.cpp): constants and helpers its
// parts share. Not installed.

#include <cstddef>
#include <cstdint>

#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"

namespace hc::hal::vdrive {

using canopen::NmtState;
using cia402::State;

inline constexpr char kDeviceName[] = "hc-exo-sim drive";  // 16 bytes: a segmented upload
inline constexpr std::uint32_t kInvalid = 0x80000000u;     // PDO COB-ID bit 31
inline constexpr std::uint32_t kSupportedModes = 1u << 9;  // 0x6502: cyclic synchronous torque
inline constexpr std::uint16_t kErrorCode = 0x603F;
inline constexpr std::uint16_t kSupportedDriveModes = 0x6502;
inline constexpr std::uint16_t kDeviceName1008 = 0x1008;
inline constexpr std::uint16_t kManufacturerString = 0x2000;
inline constexpr std::uint16_t kEmcyPdoLength = 0x8210;  // PDO not processed due to length error
inline constexpr std::uint16_t kEmcyCommunication = 0x8100;  // communication, generic (0x603F)

// the objects PDOs can carry, all in the process image
struct MappableObject {
  std::uint16_t index;
  std::uint8_t bits;
  bool rx;  // may be mapped into an RPDO (written by the master)
};
inline constexpr MappableObject kMappable[] = {
    {canopen::kControlword, 16, true},     {canopen::kStatusword, 16, false},
    {canopen::kModesOfOperation, 8, true}, {canopen::kModesOfOperationDisplay, 8, false},
    {canopen::kPositionActual, 32, false}, {canopen::kVelocityActual, 32, false},
    {canopen::kTargetTorque, 16, true},    {canopen::kTorqueActual, 16, false},
};

inline std::uint32_t le32(const std::uint8_t* p, std::size_t len) noexcept {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < len && i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}

inline void putLe32(std::uint8_t* p, std::uint32_t v, std::size_t len) noexcept {
  for (std::size_t i = 0; i < len && i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

inline std::uint8_t errorRegisterFor(std::uint16_t code) noexcept {
  std::uint8_t r = 0x01;  // generic error: set whenever an error is present
  switch (code >> 12) {
    case 0x2:
      r |= 0x02;  // current
      break;
    case 0x3:
      r |= 0x04;  // voltage
      break;
    case 0x4:
      r |= 0x08;  // temperature
      break;
    case 0x8:
      r |= 0x10;  // communication
      break;
    default:
      break;
  }
  if ((code >> 8) == 0xFF) r |= 0x80;  // manufacturer specific
  return r;
}

inline double sign(double v) noexcept { return v > 0.0 ? 1.0 : v < 0.0 ? -1.0 : 0.0; }

inline bool due(std::int64_t at_ns, std::int64_t since_boot_ns) noexcept {
  return at_ns > 0 && since_boot_ns >= at_ns;
}

}  // namespace hc::hal::vdrive
