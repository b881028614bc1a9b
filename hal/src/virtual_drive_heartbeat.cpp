// The simulated drive as a heartbeat consumer (CiA 301 1016h, 1029h).
#include "hc/hal/virtual_drive.hpp"

#include "virtual_drive_internal.hpp"

namespace hc::hal {

using namespace vdrive;

// A heartbeat of a watched node restarts its entry's timer; its boot-up message
// does not (the watch starts with the first heartbeat, as CiA 301 has it, and a
// node that rebooted is watched again from its next one). Returns whether an
// entry watches that node.
bool VirtualDrive::consumeHeartbeat(const CanFrame& f, std::int64_t now_ns,
                                    DriveOutbox& out) noexcept {
  const auto h = canopen::parseHeartbeat(f);
  if (!h) return false;
  bool watched = false;
  for (Consumer& c : consumers_) {
    if ((c.entry & 0xFFFF) == 0 || ((c.entry >> 16) & 0xFF) != h->node) continue;
    watched = true;
    if (h->state == NmtState::kBootUp) {
      c.armed = false;
      c.expired = false;
      continue;
    }
    c.armed = true;
    c.expired = false;
    c.last_ns = now_ns;
  }
  if (!watched) return false;
  ++counters_.frames_in;
  ++counters_.heartbeats_consumed;
  if (comm_error_) {
    bool any_expired = false;
    for (const Consumer& c : consumers_) any_expired = any_expired || c.expired;
    if (!any_expired) {
      endCommError();
      flushResetEmcy(out);
    }
  }
  return true;
}

void VirtualDrive::consumerTimers(std::int64_t now_ns, DriveOutbox& out) noexcept {
  for (Consumer& c : consumers_) {
    const std::int64_t time_ns = static_cast<std::int64_t>(c.entry & 0xFFFF) * 1'000'000;
    if (time_ns == 0 || !c.armed || c.expired) continue;
    if (now_ns - c.last_ns > time_ns) {
      c.expired = true;
      heartbeatEvent(now_ns, out);
    }
  }
}

// The heartbeat event (once per loss): CiA 301 reports it by EMCY 0x8130 "life
// guard error or heartbeat error" (error register: generic + communication); the
// application reacts by 0x6007 (CiA 402); and it is a communication error that
// CiA 301 V4.2.0 §7.5.2.32 (1029h, error behaviour) makes an operational device
// leave operational: pre-operational by default (0), stay (1) or stopped (2).
void VirtualDrive::heartbeatEvent(std::int64_t now_ns, DriveOutbox& out) noexcept {
  ++counters_.heartbeat_events;
  hb_event_ns_ = now_ns;
  comm_error_ = true;
  error_register_ |= errorRegisterFor(canopen::kEmcyHeartbeatError);
  sendEmcy(canopen::kEmcyHeartbeatError, out);  // before a stop silences EMCY
  abortConnection(canopen::kEmcyHeartbeatError, now_ns);
  if (nmt_ == NmtState::kOperational && error_behavior_ != 1) {
    leaveOperational(error_behavior_ == 2 ? NmtState::kStopped : NmtState::kPreOperational, now_ns);
  }
}

// The communication error is gone: EMCY 0x0000 (sent by the caller's flush or
// the next handle()/tick()) when no other error is present.
void VirtualDrive::endCommError() noexcept {
  comm_error_ = false;
  if (error_code_ == 0) {
    error_register_ = 0;
    reset_emcy_pending_ = true;
  }
}

std::uint32_t VirtualDrive::writeConsumer(std::uint8_t sub, std::uint32_t v) noexcept {
  if ((v & 0xFF000000u) != 0) return kAbortInvalidValue;  // bits 31..24 are reserved
  const std::uint32_t node = (v >> 16) & 0xFF;
  const bool used = (v & 0xFFFF) != 0 && node >= 1 && node <= 127;
  // CiA 301 1016h: two entries with a time for the same node are refused
  for (std::size_t i = 0; used && i < consumers_.size(); ++i) {
    const std::uint32_t e = consumers_[i].entry;
    if (i + 1 != sub && (e & 0xFFFF) != 0 && ((e >> 16) & 0xFF) == node) {
      return kAbortParamIncompatible;
    }
  }
  Consumer& c = consumers_[sub - 1];
  const bool was_expired = c.expired;
  c = Consumer{};  // a new watch starts with the node's next heartbeat
  c.entry = v;
  if (was_expired && comm_error_) {
    bool any_expired = false;
    for (const Consumer& k : consumers_) any_expired = any_expired || k.expired;
    if (!any_expired) endCommError();
  }
  return 0;
}

}  // namespace hc::hal
