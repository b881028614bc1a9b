// The simulated drive's object dictionary: what exists, its types, reads and
// writes (PDO communication and mapping by the CiA 301 procedure).
#include "hc/hal/virtual_drive.hpp"

#include <cmath>
#include <cstring>

#include "virtual_drive_internal.hpp"

namespace hc::hal {

using namespace vdrive;

std::size_t VirtualDrive::typeSize(Type t) noexcept {
  switch (t) {
    case Type::kU8:
    case Type::kI8:
      return 1;
    case Type::kU16:
    case Type::kI16:
      return 2;
    case Type::kU32:
    case Type::kI32:
      return 4;
    case Type::kString:
      return 0;
  }
  return 0;
}

std::uint32_t VirtualDrive::lookup(std::uint16_t index, std::uint8_t sub, Type& type,
                                   bool& writable) const noexcept {
  writable = false;
  auto only0 = [&](Type t, bool w) -> std::uint32_t {
    if (sub != 0) return kAbortNoSub;
    type = t;
    writable = w;
    return 0;
  };
  switch (index) {
    case canopen::kDeviceType:
      return only0(Type::kU32, false);
    case canopen::kErrorRegister:
      return only0(Type::kU8, false);
    case kDeviceName1008:
      return only0(Type::kString, false);
    case canopen::kHeartbeatProducerTime:
      return only0(Type::kU16, true);
    case canopen::kConsumerHeartbeatTime:
      if (!cfg_.heartbeat_consumer) return kAbortNoObject;
      if (sub > kConsumerEntries) return kAbortNoSub;
      type = sub == 0 ? Type::kU8 : Type::kU32;
      writable = sub != 0;
      return 0;
    case canopen::kErrorBehavior:
      if (sub > 1) return kAbortNoSub;
      type = Type::kU8;
      writable = sub == 1;
      return 0;
    case canopen::kAbortConnectionOption:
      if (!cfg_.abort_connection_object) return kAbortNoObject;
      return only0(Type::kI16, true);
    case canopen::kIdentity:
      if (sub > 4) return kAbortNoSub;
      type = sub == 0 ? Type::kU8 : Type::kU32;
      return 0;
    case 0x1400:
    case 0x1401:
    case 0x1800:
    case 0x1801:
      if (sub > 2) return kAbortNoSub;
      type = sub == 1 ? Type::kU32 : Type::kU8;
      writable = sub != 0;
      return 0;
    case 0x1600:
    case 0x1601:
    case 0x1A00:
    case 0x1A01:
      if (sub > canopen::kMaxPdoEntries) return kAbortNoSub;
      type = sub == 0 ? Type::kU8 : Type::kU32;
      writable = true;
      return 0;
    case kManufacturerString:
      return only0(Type::kString, true);
    case kErrorCode:
      return only0(Type::kU16, false);
    case canopen::kControlword:
      return only0(Type::kU16, true);
    case canopen::kStatusword:
      return only0(Type::kU16, false);
    case canopen::kModesOfOperation:
      return only0(Type::kI8, true);
    case canopen::kModesOfOperationDisplay:
      return only0(Type::kI8, false);
    case canopen::kPositionActual:
    case canopen::kVelocityActual:
      return only0(Type::kI32, false);
    case canopen::kTargetTorque:
      return only0(Type::kI16, true);
    case canopen::kRatedTorque:
      if (!cfg_.rated_torque_object) return kAbortNoObject;
      return only0(Type::kU32, false);
    case canopen::kEncoderResolution:
    case canopen::kGearRatio:
      if (!(index == canopen::kGearRatio ? cfg_.gear_ratio_object
                                         : cfg_.encoder_resolution_object)) {
        return kAbortNoObject;
      }
      if (sub > 2) return kAbortNoSub;
      type = sub == 0 ? Type::kU8 : Type::kU32;
      return 0;
    case canopen::kTorqueActual:
      return only0(Type::kI16, false);
    case kSupportedDriveModes:
      return only0(Type::kU32, false);
    default:
      return kAbortNoObject;
  }
}

std::uint32_t VirtualDrive::readObject(std::uint16_t index, std::uint8_t sub, std::uint8_t* buf,
                                       std::size_t& len) const noexcept {
  Type type = Type::kU8;
  bool writable = false;
  if (const std::uint32_t ac = lookup(index, sub, type, writable); ac != 0) return ac;
  if (type == Type::kString) {
    const char* s = index == kDeviceName1008 ? kDeviceName : manufacturer_string_.data();
    const std::size_t n = index == kDeviceName1008 ? sizeof(kDeviceName) - 1 : manufacturer_len_;
    std::memcpy(buf, s, n);
    len = n;
    return 0;
  }
  const cia402::Scaling& sc = cfg_.scaling;
  std::uint32_t v = 0;
  switch (index) {
    case canopen::kDeviceType:
      v = canopen::kDeviceTypeCia402Servo;
      break;
    case canopen::kErrorRegister:
      v = error_register_;
      break;
    case canopen::kHeartbeatProducerTime:
      v = heartbeat_ms_;
      break;
    case canopen::kConsumerHeartbeatTime:
      v = sub == 0 ? static_cast<std::uint32_t>(kConsumerEntries) : consumers_[sub - 1].entry;
      break;
    case canopen::kErrorBehavior:
      v = sub == 0 ? 1u : error_behavior_;
      break;
    case canopen::kAbortConnectionOption:
      v = static_cast<std::uint16_t>(abort_option_);
      break;
    case canopen::kIdentity: {
      const std::uint32_t id[5] = {4, cfg_.vendor_id, cfg_.product_code, cfg_.revision,
                                   cfg_.node_id};
      v = id[sub];
      break;
    }
    case 0x1400:
    case 0x1401:
    case 0x1800:
    case 0x1801: {
      const Pdo& p = index < 0x1800 ? rpdo_[index - 0x1400] : tpdo_[index - 0x1800];
      v = sub == 0 ? 2u : sub == 1 ? p.cob_id : p.transmission;
      break;
    }
    case 0x1600:
    case 0x1601:
    case 0x1A00:
    case 0x1A01: {
      const Pdo& p = index < 0x1A00 ? rpdo_[index - 0x1600] : tpdo_[index - 0x1A00];
      v = sub == 0 ? p.count : p.entries[sub - 1];
      break;
    }
    case kErrorCode:
      v = error_code_;
      break;
    case canopen::kControlword:
      v = controlword_;
      break;
    case canopen::kStatusword:
      v = statusword();
      break;
    case canopen::kModesOfOperation:
    case canopen::kModesOfOperationDisplay:
      v = static_cast<std::uint8_t>(mode_);
      break;
    case canopen::kPositionActual:
      v = static_cast<std::uint32_t>(sc.positionCounts(pos_));
      break;
    case canopen::kVelocityActual:
      v = static_cast<std::uint32_t>(sc.velocityUnits(vel_));
      break;
    case canopen::kTargetTorque:
      v = static_cast<std::uint16_t>(target_torque_);
      break;
    case canopen::kRatedTorque:
      v = static_cast<std::uint32_t>(std::llround(sc.rated_torque_mnm));
      break;
    case canopen::kEncoderResolution:
      v = sub == 0 ? 2u : cfg_.encoder_resolution[sub - 1];
      break;
    case canopen::kGearRatio:
      v = sub == 0 ? 2u : cfg_.gear_ratio[sub - 1];
      break;
    case canopen::kTorqueActual:
      v = static_cast<std::uint16_t>(sc.torquePermille(commandedTorqueNm()));
      break;
    case kSupportedDriveModes:
      v = kSupportedModes;
      break;
    default:
      return kAbortNoObject;
  }
  len = typeSize(type);
  putLe32(buf, v, len);
  return 0;
}

bool VirtualDrive::mappable(bool rx, std::uint16_t index, std::uint8_t sub,
                            std::uint8_t bits) noexcept {
  if (sub != 0) return false;
  for (const MappableObject& m : kMappable) {
    if (m.index == index) return m.bits == bits && (!rx || m.rx);
  }
  return false;
}

void VirtualDrive::rebuild(Pdo& p) noexcept {
  p.map.cob_id = p.cob_id & 0x7FF;
  p.map.entries.clear();
  for (std::size_t i = 0; i < p.count && i < p.entries.size(); ++i) {
    const std::uint32_t e = p.entries[i];
    (void)p.map.entries.push_back(canopen::PdoEntry{static_cast<std::uint16_t>(e >> 16),
                                                    static_cast<std::uint8_t>(e >> 8),
                                                    static_cast<std::uint8_t>(e)});
  }
}

std::uint32_t VirtualDrive::writePdoComm(Pdo& p, bool rx, std::uint8_t sub,
                                         std::uint32_t v) noexcept {
  if (sub == 1) {
    const bool valid_now = (p.cob_id & kInvalid) == 0;
    const bool valid_new = (v & kInvalid) == 0;
    if (v == p.cob_id) return 0;
    // CiA 301: the CAN-ID may not change while the PDO exists; only 11-bit ids here
    if (valid_now && valid_new) return kAbortInvalidValue;
    if ((v & 0x20000000u) != 0 || (v & 0x1FFFF800u) != 0) return kAbortInvalidValue;
    if (valid_new) {
      const std::uint32_t can_id = v & 0x7FF;
      if (can_id == 0 || can_id == canopen::kSyncId) return kAbortInvalidValue;
    }
    p.cob_id = v;
    p.pending = false;
    p.sync_count = 0;
    rebuild(p);
    return 0;
  }
  // sub 2: transmission type. RPDO: 0–240 synchronous, 254/255 event; TPDO: 1–240.
  const bool ok = rx ? (v <= 240 || v == 254 || v == 255) : (v >= 1 && v <= 240);
  if (!ok) return kAbortInvalidValue;
  p.transmission = static_cast<std::uint8_t>(v);
  p.sync_count = 0;
  return 0;
}

std::uint32_t VirtualDrive::writePdoMapping(Pdo& p, bool rx, std::uint8_t sub,
                                            std::uint32_t v) noexcept {
  const bool valid = (p.cob_id & kInvalid) == 0;
  if (sub == 0) {
    if (v == p.count) return 0;           // no change
    if (valid) return kAbortDeviceState;  // step 1 first: invalidate the PDO
    if (v > canopen::kMaxPdoEntries) return kAbortMapLength;
    std::size_t bits = 0;
    for (std::size_t i = 0; i < v; ++i) {
      const std::uint32_t e = p.entries[i];
      const auto index = static_cast<std::uint16_t>(e >> 16);
      const auto s = static_cast<std::uint8_t>(e >> 8);
      const auto b = static_cast<std::uint8_t>(e);
      if (!mappable(rx, index, s, b)) return kAbortNotMappable;
      bits += b;
    }
    if (bits > 64) return kAbortMapLength;
    p.count = static_cast<std::uint8_t>(v);
    p.pending = false;
    rebuild(p);
    return 0;
  }
  if (valid) return kAbortDeviceState;               // the PDO exists: invalidate it first
  if (p.count != 0) return kAbortParamIncompatible;  // sub0 must be 0 while entries change
  if (v != 0) {
    const auto index = static_cast<std::uint16_t>(v >> 16);
    const auto s = static_cast<std::uint8_t>(v >> 8);
    Type t = Type::kU8;
    bool w = false;
    if (lookup(index, s, t, w) != 0) return kAbortNoObject;
    if (!mappable(rx, index, s, static_cast<std::uint8_t>(v))) return kAbortNotMappable;
  }
  p.entries[sub - 1] = v;
  return 0;
}

std::uint32_t VirtualDrive::writeObject(std::uint16_t index, std::uint8_t sub,
                                        const std::uint8_t* buf, std::size_t len) noexcept {
  Type type = Type::kU8;
  bool writable = false;
  if (const std::uint32_t ac = lookup(index, sub, type, writable); ac != 0) return ac;
  if (!writable) return kAbortReadOnly;
  if (type == Type::kString) {
    if (len > kMaxString) return kAbortTooLong;
    std::memcpy(manufacturer_string_.data(), buf, len);
    manufacturer_len_ = len;
    return 0;
  }
  if (len != typeSize(type)) return kAbortLength;
  const std::uint32_t v = le32(buf, len);
  switch (index) {
    case canopen::kHeartbeatProducerTime:
      heartbeat_ms_ = static_cast<std::uint16_t>(v);
      next_heartbeat_ns_ = now_ns_ + static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000;
      return 0;
    case canopen::kConsumerHeartbeatTime:
      return writeConsumer(sub, v);
    case canopen::kErrorBehavior:
      if (v > 2) return kAbortInvalidValue;  // 3..: reserved or manufacturer specific
      error_behavior_ = static_cast<std::uint8_t>(v);
      return 0;
    case canopen::kAbortConnectionOption: {
      const auto code = static_cast<std::int16_t>(v);
      if (code < 0) return kAbortValueTooLow;  // manufacturer specific: none here
      if (code > 3) return kAbortValueTooHigh;
      abort_option_ = code;
      return 0;
    }
    case 0x1400:
    case 0x1401:
      return writePdoComm(rpdo_[index - 0x1400], true, sub, v);
    case 0x1800:
    case 0x1801:
      return writePdoComm(tpdo_[index - 0x1800], false, sub, v);
    case 0x1600:
    case 0x1601:
      return writePdoMapping(rpdo_[index - 0x1600], true, sub, v);
    case 0x1A00:
    case 0x1A01:
      return writePdoMapping(tpdo_[index - 0x1A00], false, sub, v);
    case canopen::kControlword:
      controlword_ = static_cast<std::uint16_t>(v);  // an SDO write acts at once
      applyControlword(now_ns_);
      return 0;
    case canopen::kModesOfOperation:
      if (static_cast<std::int8_t>(v) != canopen::kModeCyclicSyncTorque) return kAbortInvalidValue;
      mode_ = static_cast<std::int8_t>(v);
      return 0;
    case canopen::kTargetTorque:
      target_torque_ = static_cast<std::int16_t>(v);
      return 0;
    default:
      return kAbortReadOnly;
  }
}

}  // namespace hc::hal
