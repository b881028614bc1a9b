#include "hc/hal/canopen.hpp"

#include <cstring>

namespace hc::hal::canopen {

namespace {

CanFrame frame(std::uint32_t id, std::uint8_t len) noexcept {
  CanFrame f;
  f.id = id;
  f.len = len;
  return f;
}

void put16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}

std::uint16_t get16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | p[1] << 8);
}

void sdoHeader(CanFrame& f, std::uint8_t cmd, std::uint16_t index, std::uint8_t sub) noexcept {
  f.data[0] = cmd;
  put16(&f.data[1], index);
  f.data[3] = sub;
}

}  // namespace

const char* nmtStateName(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp:
      return "boot-up";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
    case NmtState::kUnknown:
      return "unknown";
  }
  return "unknown";
}

CanFrame nmtFrame(NmtCommand cmd, std::uint8_t node) noexcept {
  CanFrame f = frame(kNmtId, 2);
  f.data[0] = static_cast<std::uint8_t>(cmd);
  f.data[1] = node;
  return f;
}

CanFrame syncFrame() noexcept { return frame(kSyncId, 0); }

CanFrame heartbeatFrame(std::uint8_t node, NmtState state) noexcept {
  CanFrame f = frame(kHeartbeatBase + node, 1);
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

std::optional<Heartbeat> parseHeartbeat(const CanFrame& f) noexcept {
  if (f.extended || f.fd || f.error || f.rtr || f.len != 1) return std::nullopt;
  if (f.id <= kHeartbeatBase || f.id > kHeartbeatBase + 127) return std::nullopt;
  Heartbeat h;
  h.node = static_cast<std::uint8_t>(f.id - kHeartbeatBase);
  const std::uint8_t s = f.data[0] & 0x7F;  // bit 7 is the toggle of node guarding
  switch (s) {
    case 0x00:
    case 0x04:
    case 0x05:
    case 0x7F:
      h.state = static_cast<NmtState>(s);
      break;
    default:
      h.state = NmtState::kUnknown;
  }
  return h;
}

CanFrame emcyFrame(const Emergency& e) noexcept {
  CanFrame f = frame(kEmcyBase + e.node, 8);
  put16(&f.data[0], e.error_code);
  f.data[2] = e.error_register;
  for (std::size_t i = 0; i < 5; ++i) f.data[3 + i] = e.manufacturer[i];
  return f;
}

std::optional<Emergency> parseEmcy(const CanFrame& f) noexcept {
  if (f.extended || f.fd || f.error || f.rtr || f.len != 8) return std::nullopt;
  if (f.id <= kEmcyBase || f.id > kEmcyBase + 127) return std::nullopt;
  Emergency e;
  e.node = static_cast<std::uint8_t>(f.id - kEmcyBase);
  e.error_code = get16(&f.data[0]);
  e.error_register = f.data[2];
  for (std::size_t i = 0; i < 5; ++i) e.manufacturer[i] = f.data[3 + i];
  return e;
}

const char* emcyClassName(std::uint16_t code) noexcept {
  // CiA 301, emergency error codes: the high byte (or nibble) names the class
  const unsigned hi = code >> 8;
  if (code == 0x0000) return "error reset or no error";
  if (hi == 0x10) return "generic error";
  if (hi == 0x81) return "communication";
  if (hi == 0x82) return "protocol error";
  if (hi == 0x50) return "device hardware";
  if (hi == 0x70) return "additional modules";
  if (hi == 0x90) return "external error";
  if (hi == 0xF0) return "additional functions";
  if (hi == 0xFF) return "device specific";
  switch (code >> 12) {
    case 0x2:
      return "current";
    case 0x3:
      return "voltage";
    case 0x4:
      return "temperature";
    case 0x6:
      return "device software";
    case 0x8:
      return "monitoring";
    default:
      return "unknown class";
  }
}

const char* commErrorReactionName(CommErrorReaction r) noexcept {
  switch (r) {
    case CommErrorReaction::kNoAction:
      return "no_action";
    case CommErrorReaction::kFaultSignal:
      return "fault_signal";
    case CommErrorReaction::kDisableVoltage:
      return "disable_voltage";
    case CommErrorReaction::kQuickStop:
      return "quick_stop";
  }
  return "unknown";
}

std::optional<CommErrorReaction> parseCommErrorReaction(const char* name) noexcept {
  if (name == nullptr) return std::nullopt;
  for (const CommErrorReaction r :
       {CommErrorReaction::kNoAction, CommErrorReaction::kFaultSignal,
        CommErrorReaction::kDisableVoltage, CommErrorReaction::kQuickStop}) {
    if (std::strcmp(name, commErrorReactionName(r)) == 0) return r;
  }
  return std::nullopt;
}

const char* sdoAbortName(std::uint32_t code) noexcept {
  switch (code) {
    case 0x05030000:
      return "toggle bit not alternated";
    case 0x05040000:
      return "SDO protocol timed out";
    case 0x05040001:
      return "client/server command specifier not valid or unknown";
    case 0x05040005:
      return "out of memory";
    case 0x06010000:
      return "unsupported access to an object";
    case 0x06010001:
      return "attempt to read a write-only object";
    case 0x06010002:
      return "attempt to write a read-only object";
    case 0x06020000:
      return "object does not exist in the object dictionary";
    case 0x06040041:
      return "object cannot be mapped to the PDO";
    case 0x06040042:
      return "the number and length of the objects to be mapped would exceed the PDO length";
    case 0x06040043:
      return "general parameter incompatibility";
    case 0x06060000:
      return "access failed due to a hardware error";
    case 0x06070010:
      return "data type does not match, length of service parameter does not match";
    case 0x06070012:
      return "data type does not match, length of service parameter too high";
    case 0x06070013:
      return "data type does not match, length of service parameter too low";
    case 0x06090011:
      return "sub-index does not exist";
    case 0x06090030:
      return "invalid value for parameter";
    case 0x06090031:
      return "value of parameter written too high";
    case 0x06090032:
      return "value of parameter written too low";
    case 0x08000000:
      return "general error";
    case 0x08000020:
      return "data cannot be transferred or stored to the application";
    case 0x08000021:
      return "data cannot be transferred because of local control";
    case 0x08000022:
      return "data cannot be transferred because of the present device state";
    default:
      return "unknown abort code";
  }
}

CanFrame sdoExpeditedDownload(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                              const std::uint8_t* data, std::size_t len) noexcept {
  CanFrame f = frame(kSdoRxBase + node, 8);
  if (len < 1) len = 1;
  if (len > 4) len = 4;
  // ccs 1, n = 4 − len unused bytes, e = 1, s = 1: 0x23 / 0x27 / 0x2B / 0x2F
  const auto n = static_cast<std::uint8_t>(4 - len);
  sdoHeader(f, static_cast<std::uint8_t>(0x23 | n << 2), index, sub);
  for (std::size_t i = 0; i < len; ++i) f.data[4 + i] = data[i];
  return f;
}

CanFrame sdoInitiateSegmentedDownload(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                      std::uint32_t size) noexcept {
  CanFrame f = frame(kSdoRxBase + node, 8);
  sdoHeader(f, 0x21, index, sub);  // ccs 1, e = 0, s = 1: size in bytes 4..7
  for (int i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(size >> (8 * i));
  return f;
}

CanFrame sdoDownloadSegment(std::uint8_t node, bool toggle, const std::uint8_t* data,
                            std::size_t len, bool last) noexcept {
  CanFrame f = frame(kSdoRxBase + node, 8);
  if (len > 7) len = 7;
  // ccs 0, t, n = 7 − len unused bytes, c = last
  f.data[0] = static_cast<std::uint8_t>((toggle ? 0x10 : 0x00) | (7 - len) << 1 | (last ? 1 : 0));
  for (std::size_t i = 0; i < len; ++i) f.data[1 + i] = data[i];
  return f;
}

CanFrame sdoInitiateUpload(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept {
  CanFrame f = frame(kSdoRxBase + node, 8);
  sdoHeader(f, 0x40, index, sub);
  return f;
}

CanFrame sdoUploadSegmentRequest(std::uint8_t node, bool toggle) noexcept {
  CanFrame f = frame(kSdoRxBase + node, 8);
  f.data[0] = static_cast<std::uint8_t>(0x60 | (toggle ? 0x10 : 0x00));
  return f;
}

CanFrame sdoAbort(std::uint32_t cob_id, std::uint16_t index, std::uint8_t sub,
                  std::uint32_t code) noexcept {
  CanFrame f = frame(cob_id, 8);
  sdoHeader(f, 0x80, index, sub);
  for (int i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(code >> (8 * i));
  return f;
}

std::optional<SdoFrame> parseSdo(const CanFrame& f) noexcept {
  if (f.extended || f.fd || f.error || f.rtr || f.len != 8) return std::nullopt;
  SdoFrame s;
  if (f.id > kSdoRxBase && f.id <= kSdoRxBase + 127) {
    s.request = true;
    s.node = static_cast<std::uint8_t>(f.id - kSdoRxBase);
  } else if (f.id > kSdoTxBase && f.id <= kSdoTxBase + 127) {
    s.node = static_cast<std::uint8_t>(f.id - kSdoTxBase);
  } else {
    return std::nullopt;
  }
  s.cmd = f.data[0];
  s.index = get16(&f.data[1]);
  s.sub = f.data[3];
  for (std::size_t i = 0; i < 8; ++i) s.raw[i] = f.data[i];
  return s;
}

std::size_t PdoMapping::bytes() const noexcept {
  std::size_t bits = 0;
  for (const PdoEntry& e : entries) bits += e.bits;
  return (bits + 7) / 8;
}

bool ProcessImage::declare(std::uint16_t index, std::uint8_t sub) noexcept {
  if (has(index, sub)) return false;
  return slots_.push_back({index, sub, 0});
}

bool ProcessImage::has(std::uint16_t index, std::uint8_t sub) const noexcept {
  for (const Slot& s : slots_) {
    if (s.index == index && s.sub == sub) return true;
  }
  return false;
}

std::uint32_t ProcessImage::raw(std::uint16_t index, std::uint8_t sub) const noexcept {
  for (const Slot& s : slots_) {
    if (s.index == index && s.sub == sub) return s.value;
  }
  return 0;
}

void ProcessImage::setRaw(std::uint16_t index, std::uint8_t sub, std::uint32_t v) noexcept {
  for (Slot& s : slots_) {
    if (s.index == index && s.sub == sub) {
      s.value = v;
      return;
    }
  }
}

CanFrame encodePdo(const PdoMapping& m, const ProcessImage& image) noexcept {
  CanFrame f = frame(m.cob_id & 0x7FF, static_cast<std::uint8_t>(m.bytes()));
  std::size_t bit = 0;
  for (const PdoEntry& e : m.entries) {
    const std::uint32_t v = image.raw(e.index, e.sub);
    if (bit % 8 == 0 && e.bits % 8 == 0 && e.bits <= 32) {  // byte-aligned: whole bytes
      for (std::size_t b = 0; b < e.bits / 8u; ++b) {
        f.data[bit / 8 + b] = static_cast<std::uint8_t>(v >> (8 * b));
      }
      bit += e.bits;
      continue;
    }
    for (std::size_t b = 0; b < e.bits && b < 32; ++b, ++bit) {  // little-endian, LSB first
      if ((v >> b) & 1u) f.data[bit / 8] |= static_cast<std::uint8_t>(1u << (bit % 8));
    }
  }
  return f;
}

bool decodePdo(const PdoMapping& m, const CanFrame& f, ProcessImage& image) noexcept {
  if (f.len != m.bytes() || f.error || f.rtr) return false;
  std::size_t bit = 0;
  for (const PdoEntry& e : m.entries) {
    std::uint32_t v = 0;
    if (bit % 8 == 0 && e.bits % 8 == 0 && e.bits <= 32) {  // byte-aligned: whole bytes
      for (std::size_t b = 0; b < e.bits / 8u; ++b) {
        v |= static_cast<std::uint32_t>(f.data[bit / 8 + b]) << (8 * b);
      }
      bit += e.bits;
    } else {
      for (std::size_t b = 0; b < e.bits && b < 32; ++b, ++bit) {
        if ((f.data[bit / 8] >> (bit % 8)) & 1u) v |= 1u << b;
      }
    }
    if (image.has(e.index, e.sub)) image.setRaw(e.index, e.sub, v);
  }
  return true;
}

namespace {
PdoMapping mapping(std::uint32_t cob, std::initializer_list<PdoEntry> es) noexcept {
  PdoMapping m;
  m.cob_id = cob;
  for (const PdoEntry& e : es) (void)m.entries.push_back(e);  // <= kMaxPdoEntries
  return m;
}
}  // namespace

PdoMapping defaultRpdo1(std::uint8_t node) noexcept {
  return mapping(kRpdoBase[0] + node, {{kControlword, 0, 16}, {kTargetTorque, 0, 16}});
}
PdoMapping defaultTpdo1(std::uint8_t node) noexcept {
  return mapping(kTpdoBase[0] + node, {{kStatusword, 0, 16}, {kPositionActual, 0, 32}});
}
PdoMapping defaultTpdo2(std::uint8_t node) noexcept {
  return mapping(kTpdoBase[1] + node, {{kVelocityActual, 0, 32}, {kTorqueActual, 0, 16}});
}

}  // namespace hc::hal::canopen
