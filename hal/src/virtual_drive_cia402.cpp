// The simulated drive's CiA 402 side: the state machine driven by the
// controlword, the abort connection reaction (0x6007), the torque it applies.
#include "hc/hal/virtual_drive.hpp"

#include "virtual_drive_internal.hpp"

namespace hc::hal {

using namespace vdrive;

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
  const double lim = cfg_.physics.torque_limit_nm;
  return t > lim ? lim : t < -lim ? -lim : t;
}

std::uint16_t VirtualDrive::statusword() const noexcept { return cia402::statuswordFor(state_); }

}  // namespace hc::hal
