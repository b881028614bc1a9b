// The simulated drive: frames in and out (dispatch), NMT, the process data
// (SYNC, RPDOs, TPDOs), EMCY, time and the fault schedule. Its other parts:
// virtual_drive_od.cpp (object dictionary), _sdo.cpp (SDO server), _cia402.cpp
// (the CiA 402 state machine), _heartbeat.cpp (heartbeat consumer), _plant.cpp
// (the joint and the operator).
#include "hc/hal/virtual_drive.hpp"

#include <cmath>

#include "virtual_drive_internal.hpp"

namespace hc::hal {

using namespace vdrive;

const char* validateDriveConfig(const VirtualDriveConfig& c) noexcept {
  if (!canopen::validNodeId(c.node_id)) return "node id must be 1..127";
  const JointPhysics& p = c.physics;
  if (!(p.inertia_kg_m2 > 0.0) || !std::isfinite(p.inertia_kg_m2)) return "inertia must be > 0";
  if (!(p.viscous_nm_s_per_rad >= 0.0)) return "viscous friction must be >= 0";
  if (!(p.coulomb_nm >= 0.0)) return "Coulomb friction must be >= 0";
  if (!(p.stiction_band_rad_s > 0.0)) return "stiction band must be > 0";
  if (!(p.torque_limit_nm >= 0.0)) return "torque limit must be >= 0";
  if (!(p.step_s >= 1e-6 && p.step_s <= 1e-2)) return "physics step must be 1 us..10 ms";
  if (!std::isfinite(p.initial_position_rad)) return "initial position must be finite";
  const OperatorModel& o = c.operator_arm;
  if (!(o.stiffness_nm_per_rad >= 0.0) || !(o.damping_nm_s_per_rad >= 0.0))
    return "operator stiffness and damping must be >= 0";
  if (!std::isfinite(o.amplitude_rad) || !(o.frequency_hz >= 0.0) || !std::isfinite(o.phase_rad) ||
      !std::isfinite(o.offset_rad))
    return "operator motion must be finite, frequency >= 0";
  if (!(c.scaling.counts_per_rev > 0.0) || !(c.scaling.gear_ratio > 0.0) ||
      !(c.scaling.rated_torque_mnm >= 1.0) || !(c.scaling.rated_torque_mnm <= 4294967295.0) ||
      !(c.scaling.velocity_counts_per_s > 0.0))
    return "scaling: counts, gear, velocity unit must be > 0, rated torque 1..2^32-1 mN*m";
  if (c.scaling.direction != 1 && c.scaling.direction != -1)
    return "scaling: direction must be +1 or -1";
  if (!std::isfinite(c.scaling.zero_offset_rad)) return "scaling: zero offset must be finite";
  std::uint32_t num = 0, den = 0;
  if (!cia402::toRatio(c.scaling.counts_per_rev, num, den) ||
      !cia402::toRatio(c.scaling.gear_ratio, num, den))
    return "scaling: counts and gear must be ratios of two 32-bit integers (0x608F, 0x6091)";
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
  // 0x608F / 0x6091 as the drive reports them (validateDriveConfig: expressible)
  if (cfg_.encoder_resolution[0] == 0 && cfg_.encoder_resolution[1] == 0) {
    (void)cia402::toRatio(cfg_.scaling.counts_per_rev, cfg_.encoder_resolution[0],
                          cfg_.encoder_resolution[1]);
  }
  if (cfg_.gear_ratio[0] == 0 && cfg_.gear_ratio[1] == 0) {
    (void)cia402::toRatio(cfg_.scaling.gear_ratio, cfg_.gear_ratio[0], cfg_.gear_ratio[1]);
  }
  step_ns_ = static_cast<std::int64_t>(std::llround(cfg_.physics.step_s * 1e9));
  if (step_ns_ < 1000) step_ns_ = 1000;
  for (const MappableObject& m : kMappable) (void)image_.declare(m.index, 0);  // 8 < kMaxObjects
  pos_ = cfg_.physics.initial_position_rad;
  resetApplication();
  resetCommunication();
}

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

}  // namespace hc::hal
