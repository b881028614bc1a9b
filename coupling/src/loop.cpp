#include "hc/coupling/loop.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "hc/rt/clock.hpp"
#include "hc/sim/lie.hpp"

namespace hc::coupling {

const char* loopPhaseName(std::size_t phase) noexcept {
  switch (phase) {
    case kPhaseRead:
      return "read";
    case kPhaseTargets:
      return "targets";
    case kPhaseWorld:
      return "world";
    case kPhaseHaptic:
      return "haptic";
    case kPhaseHook:
      return "hook";
    case kPhaseWrite:
      return "write";
    default:
      return "?";
  }
}

const char* loopFaultName(LoopFault f) noexcept {
  switch (f) {
    case LoopFault::kNone:
      return "none";
    case LoopFault::kDeviceSafeState:
      return "device_safe_state";
    case LoopFault::kMonitor:
      return "deadline_monitor";
    case LoopFault::kTargetTooFast:
      return "target_too_fast";
    case LoopFault::kTargetRefused:
      return "target_refused";
    case LoopFault::kWorldStepFailed:
      return "world_step_failed";
    case LoopFault::kNonFiniteCommand:
      return "non_finite_command";
    case LoopFault::kRequested:
      return "requested";
  }
  return "unknown";
}

std::int64_t LoopClock::operator()() const noexcept { return now ? now(user) : monotonicNs(); }

/// Times one phase on the monitor (RAII: begun here, ended when the scope
/// closes); a phase the monitor ends with kSafeState is a loop fault now, so
/// the write phase of this same cycle already sends the safe command.
class PhaseSpan {
 public:
  PhaseSpan(CouplingLoop& loop, std::size_t phase) noexcept : loop_(loop), phase_(phase) {
    beginPhase(loop_.monitor_, *loop_.mdata_, phase_, loop_.now());
  }
  ~PhaseSpan() {
    const Status s =
        endPhase(loop_.monitor_, *loop_.mdata_, phase_, loop_.now(), loop_.cfg_.events);
    if (s.code() == StatusCode::kSafeState) {
      loop_.fault(LoopFault::kMonitor, static_cast<std::uint64_t>(loop_.mdata_->safe_state_reason));
    }
  }
  PhaseSpan(const PhaseSpan&) = delete;
  PhaseSpan& operator=(const PhaseSpan&) = delete;

 private:
  CouplingLoop& loop_;
  std::size_t phase_;
};

CouplingLoop::CouplingLoop(const sim::Model& manikin, const sim::DynamicsModel& dyn,
                           const sim::Model& exo_model, hal::ExoDriver& exo, hal::CanTransport& bus,
                           const CouplingConfig& config, DeadlineMonitorModel monitor)
    : m_(manikin),
      dyn_(dyn),
      em_(exo_model),
      exo_(exo),
      bus_(bus),
      cfg_(config),
      monitor_(std::move(monitor)),
      ed_(exo_model) {}

Expected<std::unique_ptr<CouplingLoop>> CouplingLoop::create(
    const sim::Model& manikin, const sim::DynamicsModel& dyn, control::ControllerConfig controller,
    const sim::ConfigVector& q0, const sim::Model& exo_model, hal::ExoDriver& exo,
    hal::CanTransport& bus, const CouplingConfig& c) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "coupling loop: " + m);
  };
  auto in = [](double x, double lo, double hi) { return x >= lo && x <= hi; };  // NaN fails
  if (!in(c.rate_hz, 100.0, 10000.0)) return bad("rate_hz must be in [100, 10000] Hz");
  if (!in(c.feedback_gain, 0.0, 1.0)) return bad("feedback_gain must be in [0, 1]");
  if (!in(c.max_operator_speed_m_s, 1e-3, 100.0)) {
    return bad("max_operator_speed_m_s must be in [0.001, 100] m/s");
  }
  if (!in(c.max_operator_rate_rad_s, 1e-3, 1000.0)) {
    return bad("max_operator_rate_rad_s must be in [0.001, 1000] rad/s");
  }
  if (!in(c.cycle_budget_fraction, 0.1, 1.0))
    return bad("cycle_budget_fraction must be in [0.1, 1]");
  if (!in(c.hard_limit_periods, 1.0, 100.0)) return bad("hard_limit_periods must be in [1, 100]");
  if (exo.driveCount() == 0 || static_cast<int>(exo.driveCount()) != exo_model.nv) {
    return bad("the exoskeleton model has " + std::to_string(exo_model.nv) +
               " joints, the driver " + std::to_string(exo.driveCount()) + " drives");
  }
  const auto exo_hand = exo_model.findFrame(c.exo_hand_frame);
  if (!exo_hand) return bad("the exoskeleton model has no frame '" + c.exo_hand_frame + "'");
  if (q0.size() != manikin.nq) return bad("q0 has the wrong size");

  const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / c.rate_hz));
  const double period_s = static_cast<double>(period_ns) * 1e-9;
  // the monitor: the cycle budget split over the phases (shares of 80 %)
  DeadlineMonitorConfig mc;
  const double budget = c.cycle_budget_fraction * static_cast<double>(period_ns);
  mc.cycle_budget_ns = static_cast<std::int64_t>(budget);
  mc.hard_limit_ns =
      static_cast<std::int64_t>(c.hard_limit_periods * static_cast<double>(period_ns));
  if (mc.hard_limit_ns <= mc.cycle_budget_ns) mc.hard_limit_ns = mc.cycle_budget_ns + 1;
  mc.max_consecutive_overruns = c.max_consecutive_overruns;
  constexpr double kShare[kPhaseCount] = {0.10, 0.05, 0.40, 0.05, 0.10, 0.10};
  for (std::size_t p = 0; p < kPhaseCount; ++p) {
    mc.phases.push_back(
        {loopPhaseName(p),
         std::max<std::int64_t>(1, static_cast<std::int64_t>(budget * kShare[p] / 0.80 * 0.999))});
  }
  auto monitor = DeadlineMonitorModel::create(mc);
  if (!monitor) return fail(monitor.error().withContext("coupling loop"));

  // the controller: its step is the loop's period; its jump bound a backstop
  // at the operator's top speed over the hard limit (the loop checks the speed
  // itself against the time since the last accepted target)
  controller.dt_s = period_s;
  controller.max_target_jump_m = c.max_operator_speed_m_s * c.hard_limit_periods * period_s;
  controller.max_target_jump_rad = c.max_operator_rate_rad_s * c.hard_limit_periods * period_s;
  auto cm = control::ControllerModel::create(manikin, controller);
  if (!cm) return fail(cm.error().withContext("coupling loop"));
  const auto hand = cm->findPoint(c.hand_point);
  if (!hand) return bad("the controller has no control point '" + c.hand_point + "'");

  std::unique_ptr<CouplingLoop> l(
      new CouplingLoop(manikin, dyn, exo_model, exo, bus, c, std::move(*monitor)));
  l->mdata_ = std::make_unique<DeadlineMonitorData>(l->monitor_);
  l->cm_ = std::make_unique<control::ControllerModel>(std::move(*cm));
  l->cd_ = std::make_unique<control::ControllerData>(manikin, dyn, *l->cm_);
  l->q_ = q0;
  l->hand_point_ = *hand;
  l->exo_hand_ = *exo_hand;
  l->joints_ = exo.driveCount();
  l->period_ns_ = period_ns;
  l->period_s_ = period_s;
  l->qe_ = exo_model.neutral();
  l->qde_ = sim::TangentVector::Zero(exo_model.nv);
  l->Je_ = sim::Jacobian::Zero(6, exo_model.nv);
  l->state_.command.joints = l->joints_;
  // every point starts held where it is
  sim::forwardKinematics(manikin, l->cd_->kin, l->q_);
  const std::int64_t t0 = l->now();
  for (std::size_t i = 0; i < l->cm_->pointCount(); ++i) {
    control::Target t;
    t.pose = sim::framePlacement(manikin, l->cd_->kin, l->cm_->frame(i));
    if (const Status s = control::setTarget(*l->cm_, *l->cd_, i, t, t0); !s.isOk()) {
      return bad("the start target of point '" + l->cm_->name(i) + "' was refused: " + s.what());
    }
    if (i == l->hand_point_) l->state_.hand_target = t;
  }
  l->hand_origin_ = l->state_.hand_target.pose;
  l->state_.last_target_ns = t0;
  return l;
}

// ---- the cycle ----

Status CouplingLoop::cycle(std::int64_t wake_ns) noexcept {
  wake_ns_ = wake_ns;
  cycle_fault_ = false;
  beginCycle(monitor_, *mdata_, wake_ns);
  {
    PhaseSpan span(*this, kPhaseRead);
    readDevice();
  }
  {
    PhaseSpan span(*this, kPhaseTargets);
    operatorTargets();
  }
  {
    PhaseSpan span(*this, kPhaseWorld);
    worldStep();
  }
  {
    PhaseSpan span(*this, kPhaseHaptic);
    hapticPort();
  }
  {
    PhaseSpan span(*this, kPhaseHook);
    userHook();
  }
  {
    PhaseSpan span(*this, kPhaseWrite);
    writeDevice();
  }
  const CycleVerdict v = endCycle(monitor_, *mdata_, now(), cfg_.events);
  if (v.safe_state_request) fault(LoopFault::kMonitor, static_cast<std::uint64_t>(v.reason));
  ++state_.cycles;
  if (inSafeState()) return {StatusCode::kSafeState, "the coupling loop is in its safe state"};
  return Status::ok();
}

void CouplingLoop::readDevice() noexcept {
  exo_.receive(bus_, now());
  if (exo_.inSafeState()) {
    fault(LoopFault::kDeviceSafeState, static_cast<std::uint64_t>(exo_.safeReason()));
  }
}

void CouplingLoop::operatorTargets() noexcept {
  bool measured = true;  // a reading we have not received is not a reading
  for (std::size_t i = 0; i < joints_; ++i) {
    const hal::JointState& j = exo_.joint(i);
    qe_[static_cast<Eigen::Index>(i)] = j.position_rad;
    qde_[static_cast<Eigen::Index>(i)] = j.velocity_rad_s;
    measured = measured && j.tpdos > 0;
  }
  if (!measured) return;  // the hand target stays where it is, the command is 0
  sim::forwardKinematics(em_, ed_, qe_);
  state_.operator_hand = sim::framePlacement(em_, ed_, exo_hand_);
  sim::computeFrameJacobian(em_, ed_, exo_hand_, Je_);
  if (!anchored_) {  // the mapping starts where both are now: no jump
    exo_origin_ = state_.operator_hand;
    hand_origin_ = state_.hand_target.pose;
    state_.last_target_ns = wake_ns_;
    anchored_ = true;
  }
  if (inSafeState()) return;  // the manikin holds its hand target until resumed
  control::Target t;
  t.pose.p = hand_origin_.p + (state_.operator_hand.p - exo_origin_.p);
  t.pose.R = state_.operator_hand.R * exo_origin_.R.transpose() * hand_origin_.R;
  t.twist.noalias() = Je_ * qde_;  // the operator's hand velocity, fed forward (eq. 9's v_d)
  // faster than a person moves: a sensor fault, not a motion
  const double elapsed_s =
      static_cast<double>(std::max(period_ns_, wake_ns_ - state_.last_target_ns)) * 1e-9;
  const double dp = (t.pose.p - state_.hand_target.pose.p).norm();
  const double dr = sim::logSo3(t.pose.R * state_.hand_target.pose.R.transpose()).norm();
  if (!(dp <= cfg_.max_operator_speed_m_s * elapsed_s) ||
      !(dr <= cfg_.max_operator_rate_rad_s * elapsed_s)) {
    ++state_.refused_targets;
    fault(LoopFault::kTargetTooFast, 0);
    return;
  }
  if (const Status s = control::setTarget(*cm_, *cd_, hand_point_, t, wake_ns_); !s.isOk()) {
    ++state_.refused_targets;
    fault(LoopFault::kTargetRefused, cd_->faults.bits());
    return;
  }
  state_.hand_target = t;
  state_.last_target_ns = wake_ns_;
}

void CouplingLoop::worldStep() noexcept {
  const Status s = control::controllerStep(m_, dyn_, *cm_, *cd_, q_, wake_ns_);
  if (!s.isOk()) fault(LoopFault::kWorldStepFailed, cd_->faults.bits());
  state_.force_n = cd_->wrench[hand_point_].head<3>();
  state_.tracking_error_m = cd_->error[hand_point_].head<3>().norm();
}

void CouplingLoop::hapticPort() noexcept {
  Command& c = state_.command;
  c.joints = joints_;
  // the hand spring pulls the manikin towards the target; its reaction, on the
  // operator, is −f at the hand: τ = −g J_exoᵀ f
  const bool feed = anchored_ && !inSafeState();
  for (std::size_t i = 0; i < joints_; ++i) {
    c.torque_nm[i] = feed ? -cfg_.feedback_gain *
                                Je_.col(static_cast<Eigen::Index>(i)).head<3>().dot(state_.force_n)
                          : 0.0;
  }
}

void CouplingLoop::userHook() noexcept {
  if (cfg_.hook == nullptr) return;
  CycleView v;
  v.index = state_.cycles;
  v.wake_ns = wake_ns_;
  v.exo = &exo_;
  v.operator_hand = &state_.operator_hand;
  v.hand_target = &state_.hand_target;
  v.world = cd_.get();
  v.safe = inSafeState();
  cfg_.hook(v, state_.command, cfg_.hook_user);
  ++state_.hook_calls;
}

void CouplingLoop::writeDevice() noexcept {
  Command& c = state_.command;
  for (std::size_t i = 0; i < joints_; ++i) {
    if (!std::isfinite(c.torque_nm[i])) fault(LoopFault::kNonFiniteCommand, i);
  }
  if (exo_.inSafeState())
    fault(LoopFault::kDeviceSafeState, static_cast<std::uint64_t>(exo_.safeReason()));
  // the gate: a fault seen in this cycle (or before) sends torque 0 + quick stop now
  if (inSafeState()) {
    for (std::size_t i = 0; i < joints_; ++i) c.torque_nm[i] = 0.0;
    if (!exo_.inSafeState()) exo_.requestSafeState(hal::SafeReason::kRequested, now());
    ++state_.safe_cycles;
  }
  const Status s = exo_.send(bus_, std::span<const double>(c.torque_nm.data(), joints_), now());
  if (!s.isOk()) ++state_.send_errors;  // a bus that refuses frames goes bus-off: read next cycle
}

void CouplingLoop::fault(LoopFault f, std::uint64_t detail) noexcept {
  cycle_fault_ = true;
  const std::int64_t t = wake_ns_;
  state_.faults.raise(static_cast<std::size_t>(f), t);
  if (state_.fault != LoopFault::kNone) return;  // the first cause is kept
  state_.fault = f;
  state_.fault_ns = t;
  state_.fault_cycle = state_.cycles;
  state_.fault_detail = detail;
  if (f == LoopFault::kMonitor) ++state_.monitor_requests;
  if (cfg_.events) {
    cfg_.events->push(t, EventCode::kLoopSafeState, static_cast<std::uint16_t>(f),
                      static_cast<std::int64_t>(detail));
  }
}

void CouplingLoop::requestSafeState(std::int64_t now_ns) noexcept {
  wake_ns_ = now_ns;
  fault(LoopFault::kRequested, 0);
  if (!exo_.inSafeState()) exo_.requestSafeState(hal::SafeReason::kRequested, now_ns);
}

Status CouplingLoop::requestResume(std::int64_t now_ns) noexcept {
  if (!inSafeState() && !exo_.inSafeState()) return Status::ok();
  if (const Status s = exo_.requestEnable(now_ns); !s.isOk()) return s;
  clearSafeStateRequest(*mdata_);
  state_.fault = LoopFault::kNone;
  state_.faults.clearAll();  // the counts keep the history
  anchored_ = false;         // the next fresh reading re-anchors the hand mapping
  return Status::ok();
}

std::string CouplingLoop::describeSafeState() const {
  if (!inSafeState()) return "not in the safe state";
  char head[160];
  std::snprintf(head, sizeof head, "%s at cycle %llu (t = %.6f s)", loopFaultName(state_.fault),
                static_cast<unsigned long long>(state_.fault_cycle),
                static_cast<double>(state_.fault_ns) * 1e-9);
  std::string s = head;
  switch (state_.fault) {
    case LoopFault::kDeviceSafeState:
      return s + ": " + exo_.describeSafeState();
    case LoopFault::kMonitor:
      return s + ": " + safeStateReasonName(static_cast<SafeStateReason>(state_.fault_detail));
    case LoopFault::kTargetTooFast:
      return s + ": the operator's hand moved faster than " +
             std::to_string(cfg_.max_operator_speed_m_s) + " m/s or " +
             std::to_string(cfg_.max_operator_rate_rad_s) + " rad/s (a sensor fault)";
    case LoopFault::kTargetRefused:
    case LoopFault::kWorldStepFailed: {
      std::string bits;
      for (std::size_t b = 0; b < FaultLatch::kBits; ++b) {
        if ((state_.fault_detail >> b) & 1U) {
          bits += (bits.empty() ? "" : ", ") + std::string(control::controllerFaultName(b));
        }
      }
      return s + ": controller faults: " + (bits.empty() ? "none latched" : bits);
    }
    case LoopFault::kNonFiniteCommand:
      return s + ": the torque of exo joint " + std::to_string(state_.fault_detail) +
             " was NaN/Inf after the hook";
    case LoopFault::kRequested:
    case LoopFault::kNone:
      break;
  }
  return s;
}

}  // namespace hc::coupling
