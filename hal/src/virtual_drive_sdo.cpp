// The simulated drive's SDO server (CiA 301): expedited and segmented
// download and upload, the abort codes. The counterpart of sdo_client.cpp.
#include "hc/hal/virtual_drive.hpp"

#include <cstring>

#include "virtual_drive_internal.hpp"

namespace hc::hal {

using namespace vdrive;

void VirtualDrive::sdoRespond(const std::array<std::uint8_t, 8>& d, DriveOutbox& out) noexcept {
  CanFrame f;
  f.id = canopen::kSdoTxBase + cfg_.node_id;
  f.len = 8;
  for (std::size_t i = 0; i < 8; ++i) f.data[i] = d[i];
  emit(f, out);
}

void VirtualDrive::sdoAbort(std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                            DriveOutbox& out) noexcept {
  sdo_state_ = SdoState::kIdle;
  ++counters_.sdo_aborts;
  emit(canopen::sdoAbort(canopen::kSdoTxBase + cfg_.node_id, index, sub, code), out);
}

void VirtualDrive::handleSdo(const CanFrame& f, DriveOutbox& out) noexcept {
  const auto req = canopen::parseSdo(f);
  if (!req) return;  // not 8 bytes: not an SDO request
  ++counters_.sdo_requests;
  const std::uint8_t cmd = req->cmd;
  const std::uint8_t* d = req->raw.data();
  std::array<std::uint8_t, 8> r{};
  switch (cmd >> 5) {
    case 1: {  // initiate download
      const bool expedited = (cmd & 0x02) != 0;
      const bool sized = (cmd & 0x01) != 0;
      sdo_state_ = SdoState::kIdle;
      Type type = Type::kU8;
      bool writable = false;
      if (const std::uint32_t ac = lookup(req->index, req->sub, type, writable); ac != 0) {
        sdoAbort(req->index, req->sub, ac, out);
        return;
      }
      if (!writable) {
        sdoAbort(req->index, req->sub, kAbortReadOnly, out);
        return;
      }
      if (expedited) {
        std::size_t len = sized ? 4 - ((cmd >> 2) & 0x03) : typeSize(type);
        if (len == 0) len = 4;  // a string of unspecified size: all 4 bytes
        if (const std::uint32_t ac = writeObject(req->index, req->sub, d + 4, len); ac != 0) {
          sdoAbort(req->index, req->sub, ac, out);
          return;
        }
      } else {
        const std::size_t size = sized ? le32(d + 4, 4) : 0;
        const std::size_t cap = type == Type::kString ? kMaxString : typeSize(type);
        if (sized && size > cap) {
          sdoAbort(req->index, req->sub, type == Type::kString ? kAbortTooLong : kAbortLength, out);
          return;
        }
        sdo_state_ = SdoState::kDownload;
        sdo_index_ = req->index;
        sdo_sub_ = req->sub;
        sdo_size_ = size;
        sdo_offset_ = 0;
        sdo_toggle_ = false;
      }
      r[0] = 0x60;
      r[1] = d[1];
      r[2] = d[2];
      r[3] = d[3];
      sdoRespond(r, out);
      return;
    }
    case 0: {  // download segment
      if (sdo_state_ != SdoState::kDownload) {
        sdoAbort(sdo_index_, sdo_sub_, kAbortCommand, out);
        return;
      }
      const bool toggle = (cmd & 0x10) != 0;
      if (toggle != sdo_toggle_) {
        sdoAbort(sdo_index_, sdo_sub_, kAbortToggle, out);
        return;
      }
      const std::size_t n = 7 - ((cmd >> 1) & 0x07);
      const bool last = (cmd & 0x01) != 0;
      if (sdo_offset_ + n > kMaxString) {
        sdoAbort(sdo_index_, sdo_sub_, kAbortTooLong, out);
        return;
      }
      std::memcpy(sdo_buf_.data() + sdo_offset_, d + 1, n);
      sdo_offset_ += n;
      if (last) {
        if (sdo_size_ != 0 && sdo_offset_ != sdo_size_) {
          sdoAbort(sdo_index_, sdo_sub_, kAbortLength, out);
          return;
        }
        if (const std::uint32_t ac =
                writeObject(sdo_index_, sdo_sub_, sdo_buf_.data(), sdo_offset_);
            ac != 0) {
          sdoAbort(sdo_index_, sdo_sub_, ac, out);
          return;
        }
        sdo_state_ = SdoState::kIdle;
      }
      r[0] = static_cast<std::uint8_t>(0x20 | (toggle ? 0x10 : 0x00));
      sdo_toggle_ = !sdo_toggle_;
      sdoRespond(r, out);
      return;
    }
    case 2: {  // initiate upload
      sdo_state_ = SdoState::kIdle;
      std::size_t len = 0;
      if (const std::uint32_t ac = readObject(req->index, req->sub, sdo_buf_.data(), len);
          ac != 0) {
        sdoAbort(req->index, req->sub, ac, out);
        return;
      }
      r[1] = d[1];
      r[2] = d[2];
      r[3] = d[3];
      if (len >= 1 && len <= 4) {
        r[0] = static_cast<std::uint8_t>(0x43 | (4 - len) << 2);
        for (std::size_t i = 0; i < len; ++i) r[4 + i] = sdo_buf_[i];
      } else {
        r[0] = 0x41;  // segmented, size indicated
        putLe32(&r[4], static_cast<std::uint32_t>(len), 4);
        sdo_state_ = SdoState::kUpload;
        sdo_index_ = req->index;
        sdo_sub_ = req->sub;
        sdo_size_ = len;
        sdo_offset_ = 0;
        sdo_toggle_ = false;
      }
      sdoRespond(r, out);
      return;
    }
    case 3: {  // upload segment
      if (sdo_state_ != SdoState::kUpload) {
        sdoAbort(sdo_index_, sdo_sub_, kAbortCommand, out);
        return;
      }
      const bool toggle = (cmd & 0x10) != 0;
      if (toggle != sdo_toggle_) {
        sdoAbort(sdo_index_, sdo_sub_, kAbortToggle, out);
        return;
      }
      std::size_t n = sdo_size_ - sdo_offset_;
      if (n > 7) n = 7;
      const bool last = sdo_offset_ + n >= sdo_size_;
      r[0] = static_cast<std::uint8_t>((toggle ? 0x10 : 0x00) | (7 - n) << 1 | (last ? 1 : 0));
      for (std::size_t i = 0; i < n; ++i) r[1 + i] = sdo_buf_[sdo_offset_ + i];
      sdo_offset_ += n;
      sdo_toggle_ = !sdo_toggle_;
      if (last) sdo_state_ = SdoState::kIdle;
      sdoRespond(r, out);
      return;
    }
    case 4:  // abort from the client: no answer
      sdo_state_ = SdoState::kIdle;
      return;
    default:  // block transfers (5, 6) and 7 are not supported
      sdoAbort(req->index, req->sub, kAbortCommand, out);
      return;
  }
}

}  // namespace hc::hal
