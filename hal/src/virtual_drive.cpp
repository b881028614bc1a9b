#include "hc/hal/virtual_drive.hpp"

#include <cmath>
#include <cstring>
#include <numbers>

namespace hc::hal {

namespace {

using canopen::NmtState;
using cia402::State;

constexpr char kDeviceName[] = "hc-exo-sim drive";  // 16 bytes: a segmented upload
constexpr std::uint32_t kInvalid = 0x80000000u;     // PDO COB-ID bit 31
constexpr std::uint32_t kSupportedModes = 1u << 9;  // 0x6502: cyclic synchronous torque
constexpr std::uint16_t kErrorCode = 0x603F;
constexpr std::uint16_t kSupportedDriveModes = 0x6502;
constexpr std::uint16_t kDeviceName1008 = 0x1008;
constexpr std::uint16_t kManufacturerString = 0x2000;
constexpr std::uint16_t kEmcyPdoLength = 0x8210;      // PDO not processed due to length error
constexpr std::uint16_t kEmcyCommunication = 0x8100;  // communication, generic (0x603F)

// the objects PDOs can carry, all in the process image
struct MappableObject {
  std::uint16_t index;
  std::uint8_t bits;
  bool rx;  // may be mapped into an RPDO (written by the master)
};
constexpr MappableObject kMappable[] = {
    {canopen::kControlword, 16, true},     {canopen::kStatusword, 16, false},
    {canopen::kModesOfOperation, 8, true}, {canopen::kModesOfOperationDisplay, 8, false},
    {canopen::kPositionActual, 32, false}, {canopen::kVelocityActual, 32, false},
    {canopen::kTargetTorque, 16, true},    {canopen::kTorqueActual, 16, false},
};

std::uint32_t le32(const std::uint8_t* p, std::size_t len) noexcept {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < len && i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}

void putLe32(std::uint8_t* p, std::uint32_t v, std::size_t len) noexcept {
  for (std::size_t i = 0; i < len && i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

std::uint8_t errorRegisterFor(std::uint16_t code) noexcept {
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

double sign(double v) noexcept { return v > 0.0 ? 1.0 : v < 0.0 ? -1.0 : 0.0; }

bool due(std::int64_t at_ns, std::int64_t since_boot_ns) noexcept {
  return at_ns > 0 && since_boot_ns >= at_ns;
}

}  // namespace

const char* validateDriveConfig(const VirtualDriveConfig& c) noexcept {
  if (!canopen::validNodeId(c.node_id)) return "node id must be 1..127";
  const JointPhysics& p = c.physics;
  if (!(p.inertia_kg_m2 > 0.0) || !std::isfinite(p.inertia_kg_m2)) return "inertia must be > 0";
  if (!(p.viscous_n_m_s_per_rad >= 0.0)) return "viscous friction must be >= 0";
  if (!(p.coulomb_n_m >= 0.0)) return "Coulomb friction must be >= 0";
  if (!(p.stiction_band_rad_s > 0.0)) return "stiction band must be > 0";
  if (!(p.torque_limit_n_m >= 0.0)) return "torque limit must be >= 0";
  if (!(p.step_s >= 1e-6 && p.step_s <= 1e-2)) return "physics step must be 1 us..10 ms";
  if (!std::isfinite(p.initial_position_rad)) return "initial position must be finite";
  const OperatorModel& o = c.operator_arm;
  if (!(o.stiffness_n_m_per_rad >= 0.0) || !(o.damping_n_m_s_per_rad >= 0.0))
    return "operator stiffness and damping must be >= 0";
  if (!std::isfinite(o.amplitude_rad) || !(o.frequency_hz >= 0.0) || !std::isfinite(o.phase_rad) ||
      !std::isfinite(o.offset_rad))
    return "operator motion must be finite, frequency >= 0";
  if (!(c.scaling.counts_per_rev > 0.0) || !(c.scaling.gear_ratio > 0.0) ||
      !(c.scaling.rated_torque_mnm >= 1.0) || !(c.scaling.rated_torque_mnm <= 4294967295.0) ||
      !(c.scaling.velocity_counts_per_s > 0.0))
    return "scaling: counts, gear, velocity unit must be > 0, rated torque 1..2^32-1 mN*m";
  const FaultInjection& f = c.faults;
  if (f.stop_heartbeat_at_ns < 0 || f.emcy_at_ns < 0 || f.silent_at_ns < 0 || f.pdo_delay_ns < 0 ||
      f.pdo_delay_at_ns < 0 || f.drop_out_at_ns < 0)
    return "fault injection times must be >= 0";
  if (f.drop_out_to != State::kSwitchOnDisabled && f.drop_out_to != State::kQuickStopActive &&
      f.drop_out_to != State::kReadyToSwitchOn && f.drop_out_to != State::kSwitchedOn)
    return "drop_out_to must be switch on disabled, quick stop active, ready to switch on or "
           "switched on";
  if (c.default_mode != canopen::kModeCyclicSyncTorque) return "only mode 10 (CST) is supported";
  if (c.fault_reaction_ns < 0 || c.quick_stop_ns < 0) return "state timers must be >= 0";
  if (c.abort_connection_option < 0 || c.abort_connection_option > 3)
    return "abort connection option code (0x6007) must be 0..3";
  if (c.error_behavior > 2) return "error behaviour (0x1029:01) must be 0..2";
  return nullptr;
}

VirtualDrive::VirtualDrive(const VirtualDriveConfig& config) noexcept : cfg_(config) {
  step_ns_ = static_cast<std::int64_t>(std::llround(cfg_.physics.step_s * 1e9));
  if (step_ns_ < 1000) step_ns_ = 1000;
  for (const MappableObject& m : kMappable) (void)image_.declare(m.index, 0);  // 8 < kMaxObjects
  pos_ = cfg_.physics.initial_position_rad;
  resetApplication();
  resetCommunication();
}

// ---- power, NMT -----------------------------------------------------------------

void VirtualDrive::resetApplication() noexcept {
  state_ = State::kSwitchOnDisabled;  // not ready to switch on → switch on disabled (automatic)
  controlword_ = 0;
  previous_cw_ = 0;
  hold_cw_ = false;
  mode_ = cfg_.default_mode;
  target_torque_ = 0;
  error_register_ = 0;
  error_code_ = 0;
  manufacturer_len_ = 0;
  manufacturer_string_.fill(0);
  tau_motor_ = 0.0;
  abort_option_ = cfg_.abort_connection_option;  // 0x6007: the application area
  comm_error_ = false;
}

void VirtualDrive::resetCommunication() noexcept {
  const std::uint8_t id = cfg_.node_id;
  heartbeat_ms_ = cfg_.heartbeat_ms;
  auto set = [](Pdo& p, std::uint32_t cob, const canopen::PdoMapping* m) {
    p = Pdo{};
    p.cob_id = cob;
    p.transmission = 1;
    if (m != nullptr) {
      for (const canopen::PdoEntry& e : m->entries) {
        if (p.count < p.entries.size()) p.entries[p.count++] = e.mappingValue();
      }
    }
    rebuild(p);
  };
  const canopen::PdoMapping r1 = canopen::defaultRpdo1(id);
  const canopen::PdoMapping t1 = canopen::defaultTpdo1(id);
  const canopen::PdoMapping t2 = canopen::defaultTpdo2(id);
  set(rpdo_[0], canopen::kRpdoBase[0] + id, &r1);
  set(rpdo_[1], kInvalid | (canopen::kRpdoBase[1] + id), nullptr);
  set(tpdo_[0], canopen::kTpdoBase[0] + id, &t1);
  set(tpdo_[1], canopen::kTpdoBase[1] + id, &t2);
  delayed_.clear();
  sdo_state_ = SdoState::kIdle;
  // 0x1016 and 0x1029 are communication objects: back to their defaults, so no
  // watch until the master configures one again (and it sends a heartbeat)
  for (Consumer& c : consumers_) c = Consumer{};
  error_behavior_ = cfg_.error_behavior;
  if (comm_error_) endCommError();
}

void VirtualDrive::powerOn(std::int64_t now_ns, DriveOutbox& out) noexcept {
  powered_ = true;
  boot_ns_ = now_ns;
  now_ns_ = now_ns;
  sim_ns_ = now_ns;
  state_since_ns_ = now_ns;
  pos_ = cfg_.physics.initial_position_rad;
  vel_ = 0.0;
  resetApplication();
  resetCommunication();
  bootUp(now_ns, out);
}

void VirtualDrive::bootUp(std::int64_t now_ns, DriveOutbox& out) noexcept {
  emit(canopen::heartbeatFrame(cfg_.node_id, NmtState::kBootUp), out);
  nmt_ = NmtState::kPreOperational;  // automatic after initialisation
  next_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000;
  sdo_state_ = SdoState::kIdle;
}

void VirtualDrive::emit(const CanFrame& f, DriveOutbox& out) noexcept {
  if (out.push_back(f)) {
    ++counters_.frames_out;
  } else {
    ++counters_.outbox_full;
  }
}

void VirtualDrive::handleNmt(const CanFrame& f, std::int64_t now_ns, DriveOutbox& out) noexcept {
  if (f.len != 2 || (f.data[1] != 0 && f.data[1] != cfg_.node_id)) return;
  ++counters_.frames_in;
  const NmtState before = nmt_;
  switch (static_cast<canopen::NmtCommand>(f.data[0])) {
    case canopen::NmtCommand::kStart:
      nmt_ = NmtState::kOperational;
      if (before != NmtState::kOperational) {
        for (Pdo& p : tpdo_) p.sync_count = 0;
      }
      break;
    case canopen::NmtCommand::kStop:
      nmt_ = NmtState::kStopped;
      sdo_state_ = SdoState::kIdle;
      break;
    case canopen::NmtCommand::kPreOperational:
      nmt_ = NmtState::kPreOperational;
      break;
    case canopen::NmtCommand::kResetNode:
      resetApplication();
      resetCommunication();
      state_since_ns_ = now_ns;
      bootUp(now_ns, out);
      return;
    case canopen::NmtCommand::kResetCommunication:
      resetCommunication();
      bootUp(now_ns, out);
      // leaving operational below (PDOs stop): same reaction as any other exit
      break;
    default:
      return;  // unknown command specifier: ignored
  }
  if (before == NmtState::kOperational && nmt_ != NmtState::kOperational) {
    const NmtState to = nmt_;
    nmt_ = before;
    leaveOperational(to, now_ns);
  }
}

// Leaving operational ends the PDO connection: the drive applies its abort
// connection option code (CiA 402 6007h names the NMT transitions out of
// operational among its causes).
void VirtualDrive::leaveOperational(NmtState to, std::int64_t now_ns) noexcept {
  nmt_ = to;
  if (to == NmtState::kStopped) sdo_state_ = SdoState::kIdle;
  for (Pdo& p : rpdo_) p.pending = false;
  abortConnection(kEmcyCommunication, now_ns);
}

// CiA 402 6007h: 0 no action, 1 fault signal, 2 disable voltage, 3 quick stop.
// The controlword the drive holds (the master's last, usually enable operation)
// must not undo the reaction (quick stop active + 0x000F is transition 16 back to
// operation enabled): only a new command moves the state machine again.
void VirtualDrive::abortConnection(std::uint16_t cause, std::int64_t now_ns) noexcept {
  advance(now_ns);  // the torque acted until now
  const State before = state_;
  switch (abort_option_) {
    case 1:
      if (state_ != State::kFault && state_ != State::kFaultReactionActive) {
        error_code_ = cause;
        error_register_ |= errorRegisterFor(cause);
        setState(State::kFaultReactionActive, now_ns);
      }
      break;
    case 2:
      if (state_ == State::kReadyToSwitchOn || state_ == State::kSwitchedOn ||
          state_ == State::kOperationEnabled || state_ == State::kQuickStopActive) {
        setState(State::kSwitchOnDisabled, now_ns);
      }
      break;
    case 3:
      if (state_ == State::kOperationEnabled) {
        setState(State::kQuickStopActive, now_ns);
      } else if (state_ == State::kReadyToSwitchOn || state_ == State::kSwitchedOn) {
        setState(State::kSwitchOnDisabled, now_ns);
      }
      break;
    default:
      break;  // 0: no action
  }
  if (state_ != before) {
    hold_cw_ = true;
    held_cw_ = controlword_;
  }
}

// ---- heartbeat consumer (CiA 301 1016h) --------------------------------------------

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

// ---- frames in --------------------------------------------------------------------

void VirtualDrive::handle(const CanFrame& in, std::int64_t now_ns, DriveOutbox& out) noexcept {
  if (!powered_) powerOn(now_ns, out);
  now_ns_ = now_ns;
  handleFrame(in, now_ns, out);
  if (!silent_) flushResetEmcy(out);
}

void VirtualDrive::handleFrame(const CanFrame& in, std::int64_t now_ns, DriveOutbox& out) noexcept {
  if (!silent_ && due(cfg_.faults.silent_at_ns, now_ns - boot_ns_)) silent_ = true;
  if (silent_) {
    ++counters_.ignored_silent;
    return;
  }
  if (in.error || in.extended || in.fd || in.rtr) return;
  const std::uint32_t id = in.id;
  if (id == canopen::kNmtId) {
    advance(now_ns);
    handleNmt(in, now_ns, out);
    return;
  }
  // error control (the heartbeat consumer) works in every NMT state, stopped too
  if (id > canopen::kHeartbeatBase && id <= canopen::kHeartbeatBase + 127) {
    if (consumeHeartbeat(in, now_ns, out)) return;
  }
  if (nmt_ == NmtState::kStopped) return;  // only NMT is served when stopped
  if (id == canopen::kSyncId) {
    if (in.len > 1) return;
    ++counters_.frames_in;
    ++counters_.syncs;
    handleSync(now_ns, out);
    return;
  }
  if (id == canopen::kSdoRxBase + cfg_.node_id) {
    ++counters_.frames_in;
    advance(now_ns);
    handleSdo(in, out);
    return;
  }
  for (std::size_t i = 0; i < rpdo_.size(); ++i) {
    const Pdo& p = rpdo_[i];
    if ((p.cob_id & kInvalid) == 0 && (p.cob_id & 0x7FF) == id) {
      ++counters_.frames_in;
      if (nmt_ == NmtState::kOperational) handleRpdo(i, in, now_ns, out);
      return;
    }
  }
}

void VirtualDrive::handleSync(std::int64_t now_ns, DriveOutbox& out) noexcept {
  advance(now_ns);  // the old torque acted until now
  if (nmt_ != NmtState::kOperational) return;
  for (std::size_t i = 0; i < rpdo_.size(); ++i) {
    if (rpdo_[i].pending) {
      applyRpdo(i);
      rpdo_[i].pending = false;
    }
  }
  applyControlword(now_ns);
  updateImage();
  sendTpdos(now_ns, out);
}

void VirtualDrive::handleRpdo(std::size_t i, const CanFrame& f, std::int64_t now_ns,
                              DriveOutbox& out) noexcept {
  Pdo& p = rpdo_[i];
  if (p.count == 0) return;
  if (f.len != p.map.bytes()) {
    ++counters_.rpdo_length_errors;
    sendEmcy(kEmcyPdoLength, out);  // CiA 301: PDO not processed due to length error
    return;
  }
  ++counters_.rpdos;
  if (p.transmission <= 240) {  // synchronous: takes effect at the next SYNC
    p.frame = f;
    p.pending = true;
    return;
  }
  advance(now_ns);  // event-driven (254/255): takes effect now
  p.frame = f;
  applyRpdo(i);
  applyControlword(now_ns);
}

void VirtualDrive::applyRpdo(std::size_t i) noexcept {
  updateImage();
  if (!canopen::decodePdo(rpdo_[i].map, rpdo_[i].frame, image_)) return;
  controlword_ = image_.u16(canopen::kControlword);
  target_torque_ = image_.i16(canopen::kTargetTorque);
  const auto mode = static_cast<std::int8_t>(image_.raw(canopen::kModesOfOperation, 0) & 0xFF);
  if (mode == canopen::kModeCyclicSyncTorque) mode_ = mode;  // other modes are not supported
}

void VirtualDrive::sendTpdos(std::int64_t now_ns, DriveOutbox& out) noexcept {
  for (Pdo& p : tpdo_) {
    if ((p.cob_id & kInvalid) != 0 || p.count == 0) continue;
    if (++p.sync_count < p.transmission) continue;
    p.sync_count = 0;
    const CanFrame f = canopen::encodePdo(p.map, image_);
    ++counters_.tpdos;
    const bool delaying =
        cfg_.faults.pdo_delay_ns > 0 &&
        (cfg_.faults.pdo_delay_at_ns == 0 || due(cfg_.faults.pdo_delay_at_ns, now_ns - boot_ns_));
    if (delaying) {
      if (!delayed_.push_back(Delayed{now_ns + cfg_.faults.pdo_delay_ns, f})) {
        ++counters_.delay_queue_full;
      }
    } else {
      emit(f, out);
    }
  }
}

void VirtualDrive::sendEmcy(std::uint16_t code, DriveOutbox& out) noexcept {
  if (nmt_ == NmtState::kStopped) return;
  canopen::Emergency e;
  e.node = cfg_.node_id;
  e.error_code = code;
  e.error_register = code == 0 ? 0 : (error_register_ | errorRegisterFor(code));
  emit(canopen::emcyFrame(e), out);
  ++counters_.emcys;
}

void VirtualDrive::injectFault(std::uint16_t code, std::int64_t now_ns, DriveOutbox& out) noexcept {
  if (!powered_) powerOn(now_ns, out);
  advance(now_ns);
  error_code_ = code;
  error_register_ = errorRegisterFor(code);
  sendEmcy(code, out);
  if (state_ != State::kFault && state_ != State::kFaultReactionActive) {
    setState(State::kFaultReactionActive, now_ns);
  }
}

// ---- time -------------------------------------------------------------------------

void VirtualDrive::faultTimers(std::int64_t now_ns, DriveOutbox& out) noexcept {
  const std::int64_t t = now_ns - boot_ns_;
  if (!silent_ && due(cfg_.faults.silent_at_ns, t)) silent_ = true;
  if (silent_) return;
  if (due(cfg_.faults.stop_heartbeat_at_ns, t)) heartbeat_stopped_ = true;
  if (!emcy_injected_ && due(cfg_.faults.emcy_at_ns, t)) {
    emcy_injected_ = true;
    injectFault(cfg_.faults.emcy_code, now_ns, out);
  }
  if (!dropped_out_ && due(cfg_.faults.drop_out_at_ns, t) && state_ == State::kOperationEnabled) {
    dropped_out_ = true;
    advance(now_ns);  // the torque acted until now
    setState(cfg_.faults.drop_out_to, now_ns);
    hold_cw_ = true;
    held_cw_ = controlword_;
  }
}

void VirtualDrive::setFaults(const FaultInjection& faults) noexcept {
  cfg_.faults = faults;
  const std::int64_t t = now_ns_ - boot_ns_;
  heartbeat_stopped_ = powered_ && due(faults.stop_heartbeat_at_ns, t);
  silent_ = powered_ && due(faults.silent_at_ns, t);
  emcy_injected_ = false;
  dropped_out_ = false;
}

void VirtualDrive::tick(std::int64_t now_ns, DriveOutbox& out) noexcept {
  if (!powered_) powerOn(now_ns, out);
  now_ns_ = now_ns;
  faultTimers(now_ns, out);
  advance(now_ns);
  if (silent_) return;
  consumerTimers(now_ns, out);

  // the drive's own transitions, then the controlword evaluated continuously
  if (state_ == State::kFaultReactionActive && now_ns - state_since_ns_ >= cfg_.fault_reaction_ns) {
    setState(State::kFault, now_ns);
  }
  if (state_ == State::kQuickStopActive && now_ns - state_since_ns_ >= cfg_.quick_stop_ns) {
    setState(State::kSwitchOnDisabled, now_ns);  // quick stop option code 2
  }
  if (nmt_ == NmtState::kOperational || nmt_ == NmtState::kPreOperational) {
    applyControlword(now_ns);
  }
  flushResetEmcy(out);

  if (heartbeat_ms_ > 0 && !heartbeat_stopped_ && now_ns >= next_heartbeat_ns_) {
    emit(canopen::heartbeatFrame(cfg_.node_id, nmt_), out);
    ++counters_.heartbeats;
    const std::int64_t period = static_cast<std::int64_t>(heartbeat_ms_) * 1'000'000;
    next_heartbeat_ns_ += period;
    if (next_heartbeat_ns_ <= now_ns) next_heartbeat_ns_ = now_ns + period;  // no bursts
  }

  // delayed TPDOs leave in order (same delay for all: due times are monotonic)
  std::size_t n = 0;
  while (n < delayed_.size() && delayed_[n].due_ns <= now_ns) {
    emit(delayed_[n].frame, out);
    ++n;
  }
  if (n > 0) {
    for (std::size_t i = n; i < delayed_.size(); ++i) delayed_[i - n] = delayed_[i];
    for (std::size_t i = 0; i < n; ++i) delayed_.pop_back();
  }
}

void VirtualDrive::flushResetEmcy(DriveOutbox& out) noexcept {
  if (!reset_emcy_pending_) return;
  reset_emcy_pending_ = false;
  sendEmcy(0x0000, out);
}

void VirtualDrive::setState(State s, std::int64_t now_ns) noexcept {
  if (s == state_) return;
  state_ = s;
  state_since_ns_ = now_ns;
}

void VirtualDrive::applyControlword(std::int64_t now_ns) noexcept {
  const std::uint16_t cw = controlword_;
  const std::uint16_t prev = previous_cw_;
  previous_cw_ = cw;
  // fault reaction and quick stop end on the drive's own timers (tick)
  if (state_ == State::kFaultReactionActive) return;
  if (hold_cw_) {
    if (cw == held_cw_) return;  // dropped out: only a new command moves it
    hold_cw_ = false;
  }
  const State next = cia402::applyControlword(state_, cw, prev);
  if (state_ == State::kFault && next != State::kFault) {
    error_code_ = 0;
    // EMCY 0x0000 (error reset), sent by handle()/tick(), unless a heartbeat event
    // is still present
    error_register_ = comm_error_ ? errorRegisterFor(canopen::kEmcyHeartbeatError) : 0;
    reset_emcy_pending_ = !comm_error_;
  }
  setState(next, now_ns);
}

double VirtualDrive::commandedTorqueNm() const noexcept {
  if (state_ != State::kOperationEnabled || mode_ != canopen::kModeCyclicSyncTorque) return 0.0;
  const double t = cfg_.scaling.torqueNm(target_torque_);
  const double lim = cfg_.physics.torque_limit_n_m;
  return t > lim ? lim : t < -lim ? -lim : t;
}

double VirtualDrive::operatorTargetRad(double t_s) const noexcept {
  const OperatorModel& o = cfg_.operator_arm;
  return o.offset_rad +
         o.amplitude_rad * std::sin(2.0 * std::numbers::pi * o.frequency_hz * t_s + o.phase_rad);
}

void VirtualDrive::advance(std::int64_t now_ns) noexcept {
  if (now_ns <= sim_ns_) return;
  std::int64_t n = (now_ns - sim_ns_) / step_ns_;
  if (n > static_cast<std::int64_t>(kMaxStepsPerCall)) {
    ++counters_.physics_lag_skips;  // a jump of the clock: skip, do not integrate for ever
    sim_ns_ = now_ns - static_cast<std::int64_t>(kMaxStepsPerCall) * step_ns_;
    n = static_cast<std::int64_t>(kMaxStepsPerCall);
  }
  tau_motor_ = commandedTorqueNm();  // the state and target are constant over this call
  const double dt = static_cast<double>(step_ns_) * 1e-9;
  for (std::int64_t i = 0; i < n; ++i) {
    step(dt, static_cast<double>(sim_ns_ - boot_ns_) * 1e-9);
    sim_ns_ += step_ns_;
  }
}

void VirtualDrive::step(double dt, double t_s) noexcept {
  const JointPhysics& ph = cfg_.physics;
  const OperatorModel& o = cfg_.operator_arm;
  const double w = 2.0 * std::numbers::pi * o.frequency_hz;
  const double q_op = operatorTargetRad(t_s);
  const double v_op = o.amplitude_rad * w * std::cos(w * t_s + o.phase_rad);
  tau_op_ = o.stiffness_n_m_per_rad * (q_op - pos_) + o.damping_n_m_s_per_rad * (v_op - vel_);
  const double drive = tau_motor_ + tau_op_ - ph.viscous_n_m_s_per_rad * vel_;
  const double tc = ph.coulomb_n_m;
  double v = vel_;
  if (std::fabs(v) < ph.stiction_band_rad_s) {
    // at rest: static friction holds up to τ_c, beyond it the joint breaks away
    if (std::fabs(drive) <= tc) {
      v = 0.0;
    } else {
      v += dt * (drive - tc * sign(drive)) / ph.inertia_kg_m2;
    }
  } else {
    const double vn = v + dt * (drive - tc * sign(v)) / ph.inertia_kg_m2;
    v = (vn * v < 0.0) ? 0.0 : vn;  // friction stops the joint, it never reverses it
  }
  vel_ = v;
  pos_ += dt * vel_;  // semi-implicit Euler
}

std::uint16_t VirtualDrive::statusword() const noexcept { return cia402::statuswordFor(state_); }

void VirtualDrive::updateImage() noexcept {
  const cia402::Scaling& s = cfg_.scaling;
  image_.setRaw(canopen::kControlword, 0, controlword_);
  image_.setRaw(canopen::kStatusword, 0, statusword());
  image_.setRaw(canopen::kModesOfOperation, 0, static_cast<std::uint8_t>(mode_));
  image_.setRaw(canopen::kModesOfOperationDisplay, 0, static_cast<std::uint8_t>(mode_));
  image_.setRaw(canopen::kPositionActual, 0, static_cast<std::uint32_t>(s.positionCounts(pos_)));
  image_.setRaw(canopen::kVelocityActual, 0, static_cast<std::uint32_t>(s.velocityUnits(vel_)));
  image_.setRaw(canopen::kTargetTorque, 0, static_cast<std::uint16_t>(target_torque_));
  image_.setRaw(canopen::kTorqueActual, 0,
                static_cast<std::uint16_t>(s.torquePermille(commandedTorqueNm())));
}

// ---- object dictionary --------------------------------------------------------------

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
      return only0(Type::kU32, false);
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

// ---- SDO server ---------------------------------------------------------------------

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
