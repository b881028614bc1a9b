#include "hc/coupling/loop.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include <Eigen/Cholesky>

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
    case kPhaseContact:
      return "contact";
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
    case LoopFault::kShutdown:
      return "shutdown";
    case LoopFault::kGuideRefused:
      return "guide_refused";
  }
  return "unknown";
}

const char* feedbackModeName(FeedbackMode m) noexcept {
  switch (m) {
    case FeedbackMode::kForce:
      return "force";
    case FeedbackMode::kWrench:
      return "wrench";
  }
  return "unknown";
}

void mapWrenchToJoints(const sim::Jacobian& J, std::span<const int> columns, const sim::Vec6& W,
                       double gain, std::span<double> torque_nm, sim::Vec6* unrendered,
                       double lever_m) noexcept {
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0,
                              static_cast<int>(kMaxDrives), static_cast<int>(kMaxDrives)>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, static_cast<int>(kMaxDrives), 1>;
  using SmallJ = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, static_cast<int>(kMaxDrives)>;
  const auto n = static_cast<Eigen::Index>(
      std::min({columns.size(), torque_nm.size(), static_cast<std::size_t>(kMaxDrives)}));
  SmallJ Jd(6, n);  // J's columns in device order
  for (Eigen::Index i = 0; i < n; ++i) Jd.col(i) = J.col(columns[static_cast<std::size_t>(i)]);
  const SmallVec b = Jd.transpose() * W;  // the generalized force of W on the device's joints
  for (Eigen::Index i = 0; i < n; ++i) torque_nm[static_cast<std::size_t>(i)] = -gain * b[i];
  if (unrendered == nullptr) return;
  // W_r = M⁻¹ J x with Jᵀ W_r = Jᵀ W: (Jᵀ M⁻¹ J + λ²) x = Jᵀ W, M⁻¹ = diag(1, L²)
  SmallJ MJ = Jd;
  MJ.bottomRows<3>() *= lever_m * lever_m;
  Small A = Jd.transpose() * MJ;
  A.diagonal().array() += kFeedbackDamping;
  const Eigen::LLT<Small> llt(A);
  const SmallVec x = llt.solve(b);
  *unrendered = W - MJ * x;
}

std::int64_t LoopClock::now() const noexcept { return now_fn ? now_fn(user) : monotonicNs(); }

void LoopClock::sleepUntil(std::int64_t t_ns) const noexcept {
  if (sleep_fn) {
    sleep_fn(user, t_ns);
  } else {
    sleepUntilNs(t_ns);
  }
}

LoopClock VirtualClock::clock() noexcept {
  LoopClock c;
  c.now_fn = [](void* u) noexcept { return static_cast<VirtualClock*>(u)->now(); };
  c.sleep_fn = [](void* u, std::int64_t t) noexcept {
    static_cast<VirtualClock*>(u)->sleepUntil(t);
  };
  c.user = this;
  return c;
}

/// Times one phase on the monitor (RAII: begun here, ended when the scope
/// closes); a phase the monitor ends with kSafeState is a loop fault now, so
/// the write phase of this same cycle already sends the safe command.
///
/// carveOut(sub, ns): the last `ns` of the span were another phase's, measured
/// by whoever did the work (the controller's contact phase inside its step):
/// the span ends `ns` early (never before it began) and `sub` is reported from
/// there to the span's end with exactly `ns`, so the two are disjoint shares of
/// the cycle, each judged against its own budget.
class PhaseSpan {
 public:
  PhaseSpan(CouplingLoop& loop, std::size_t phase) noexcept
      : loop_(loop), phase_(phase), start_(loop.now()) {
    beginPhase(loop_.monitor_, *loop_.mdata_, phase_, start_);
  }
  void carveOut(std::size_t sub, std::int64_t ns) noexcept {
    sub_ = sub;
    sub_ns_ = ns > 0 ? ns : 0;
  }
  ~PhaseSpan() {
    const std::int64_t end = loop_.now();
    if (sub_ >= kPhaseCount) {
      check(endPhase(loop_.monitor_, *loop_.mdata_, phase_, end, loop_.cfg_.events));
      return;
    }
    check(endPhase(loop_.monitor_, *loop_.mdata_, phase_, std::max(start_, end - sub_ns_),
                   loop_.cfg_.events));
    beginPhase(loop_.monitor_, *loop_.mdata_, sub_, end - sub_ns_);
    check(endPhase(loop_.monitor_, *loop_.mdata_, sub_, end, loop_.cfg_.events));
  }
  PhaseSpan(const PhaseSpan&) = delete;
  PhaseSpan& operator=(const PhaseSpan&) = delete;

 private:
  void check(const Status& s) noexcept {
    if (s.code() == StatusCode::kSafeState && !loop_.warmingUp()) {
      loop_.fault(LoopFault::kMonitor, static_cast<std::uint64_t>(loop_.mdata_->safe_state_reason));
    }
  }
  CouplingLoop& loop_;
  std::size_t phase_;
  std::int64_t start_;
  std::size_t sub_ = kPhaseCount;  // none
  std::int64_t sub_ns_ = 0;
};

CouplingLoop::CouplingLoop(const sim::Model* manikin, const sim::DynamicsModel* dyn,
                           const sim::Model* exo_model, hal::HapticDevice& device,
                           const CouplingConfig& config, DeadlineMonitorModel monitor)
    : m_(manikin),
      dyn_(dyn),
      em_(exo_model),
      device_(device),
      cfg_(config),
      monitor_(std::move(monitor)),
      world_(manikin != nullptr) {
  if (exo_model != nullptr) ed_ = std::make_unique<sim::Data>(*exo_model);
}

namespace {

// the checks and the monitor both kinds of loop share
Expected<DeadlineMonitorModel> loopMonitor(const CouplingConfig& c, std::int64_t* period_ns) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "coupling loop: " + m);
  };
  auto in = [](double x, double lo, double hi) { return x >= lo && x <= hi; };  // NaN fails
  if (!in(c.rate_hz, 100.0, 10000.0)) return bad("rate_hz must be in [100, 10000] Hz");
  if (!in(c.feedback_gain, 0.0, 1.0)) return bad("feedback_gain must be in [0, 1]");
  if (!in(c.feedback_lever_m, 1e-3, 10.0)) return bad("feedback_lever_m must be in [0.001, 10] m");
  if (!in(c.max_operator_speed_m_s, 1e-3, 100.0)) {
    return bad("max_operator_speed_m_s must be in [0.001, 100] m/s");
  }
  if (!in(c.max_operator_rate_rad_s, 1e-3, 1000.0)) {
    return bad("max_operator_rate_rad_s must be in [0.001, 1000] rad/s");
  }
  if (!in(c.cycle_budget_fraction, 0.1, 1.0)) {
    return bad("cycle_budget_fraction must be in [0.1, 1]");
  }
  if (!in(c.hard_limit_periods, 1.0, 100.0)) return bad("hard_limit_periods must be in [1, 100]");
  if (c.warmup_cycles > 100) return bad("warmup_cycles must be in [0, 100]");
  // the world phase's share of the period, before the contact phase's is taken out
  constexpr double kShare[kPhaseCount] = {0.10, 0.05, 0.40, 0.0, 0.05, 0.10, 0.10};
  const double world_share = c.cycle_budget_fraction * kShare[kPhaseWorld] / 0.80;
  if (!(c.contact_budget_fraction > 0.0) || !(c.contact_budget_fraction <= 0.5 * world_share)) {
    char m[320];
    std::snprintf(m, sizeof m,
                  "contact_budget_fraction must be in (0, %g] (a share of the period): it is "
                  "taken out of the world phase's budget (%g of the period at "
                  "cycle_budget_fraction %g) and may take at most half of it; got %g",
                  0.5 * world_share, world_share, c.cycle_budget_fraction,
                  c.contact_budget_fraction);
    return bad(m);
  }
  *period_ns = static_cast<std::int64_t>(std::llround(1e9 / c.rate_hz));
  // the monitor: the cycle budget split over the phases (shares of 80 %); the
  // contact phase's budget is taken out of the world phase's (they are disjoint
  // parts of the controller's step: PhaseSpan::carveOut)
  DeadlineMonitorConfig mc;
  const double period = static_cast<double>(*period_ns);
  const double budget = c.cycle_budget_fraction * period;
  mc.cycle_budget_ns = static_cast<std::int64_t>(budget);
  mc.hard_limit_ns = static_cast<std::int64_t>(c.hard_limit_periods * period);
  if (mc.hard_limit_ns <= mc.cycle_budget_ns) mc.hard_limit_ns = mc.cycle_budget_ns + 1;
  mc.max_consecutive_overruns = c.max_consecutive_overruns;
  const double contact_ns = c.contact_budget_fraction * period;
  for (std::size_t p = 0; p < kPhaseCount; ++p) {
    double ns = budget * kShare[p] / 0.80 * 0.999;
    if (p == kPhaseWorld) ns -= contact_ns;
    if (p == kPhaseContact) ns = contact_ns;
    mc.phases.push_back(
        {loopPhaseName(p), std::max<std::int64_t>(1, static_cast<std::int64_t>(ns))});
  }
  auto monitor = DeadlineMonitorModel::create(mc);
  if (!monitor) return fail(monitor.error().withContext("coupling loop"));
  return monitor;
}

}  // namespace

Status CouplingLoop::finishSetup(std::int64_t period_ns) {
  period_ns_ = period_ns;
  period_s_ = static_cast<double>(period_ns) * 1e-9;
  mdata_ = std::make_unique<DeadlineMonitorData>(monitor_);
  joints_ = device_.jointCount();
  state_.command.joints = joints_;
  ExecutorConfig xc;
  xc.period_ns = period_ns;
  auto exec = PeriodicExecutor<ExecClock>::create(xc, ExecClock{cfg_.clock});
  if (!exec)
    return {StatusCode::kInvalidArgument, "coupling loop: the executor refused the period"};
  exec_ = std::make_unique<PeriodicExecutor<ExecClock>>(std::move(*exec));
  return Status::ok();
}

Expected<void> CouplingLoop::setupDevicePort() {
  // the device port: the loop's period, the device's torque limits where it says
  control::DevicePortConfig pc = cfg_.device_port;
  pc.period_s = period_s_;
  for (std::size_t i = 0; i < joints_; ++i) {
    const double lim = device_.torqueLimitNm(i);
    if (lim > 0.0) pc.torque_limit_nm[i] = lim;
  }
  auto port = control::DevicePort::create(pc, joints_);
  if (!port) return fail(port.error().withContext("coupling loop"));
  port_ = std::make_unique<control::DevicePort>(std::move(*port));
  cfg_.device_port = pc;
  bookDevicePort();
  return {};
}

Expected<std::unique_ptr<CouplingLoop>> CouplingLoop::createDeviceLoop(hal::HapticDevice& device,
                                                                       const CouplingConfig& c) {
  if (c.hook == nullptr) {
    return fail(StatusCode::kInvalidArgument,
                "coupling loop: a device loop needs a hook: it is what commands the torques");
  }
  const std::size_t n = device.jointCount();
  if (n == 0 || n > kMaxDrives) {
    return fail(StatusCode::kInvalidArgument, "coupling loop: the device has " + std::to_string(n) +
                                                  " joints, need 1.." + std::to_string(kMaxDrives));
  }
  std::int64_t period_ns = 0;
  auto monitor = loopMonitor(c, &period_ns);
  if (!monitor) return fail(monitor.error());
  std::unique_ptr<CouplingLoop> l(
      new CouplingLoop(nullptr, nullptr, nullptr, device, c, std::move(*monitor)));
  if (const Status s = l->finishSetup(period_ns); !s.isOk()) {
    return fail(StatusCode::kInvalidArgument, s.what());
  }
  if (auto p = l->setupDevicePort(); !p) return fail(p.error());
  return l;
}

Expected<std::unique_ptr<CouplingLoop>> CouplingLoop::create(
    const sim::Model& manikin, const sim::DynamicsModel& dyn, control::ControllerConfig controller,
    const sim::ConfigVector& q0, const sim::Model& exo_model, hal::HapticDevice& device,
    const CouplingConfig& c) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "coupling loop: " + m);
  };
  std::int64_t period_ns = 0;
  auto monitor = loopMonitor(c, &period_ns);
  if (!monitor) return fail(monitor.error());
  // the device's joints are the model's 1-DOF joints, by name
  const std::size_t n = device.jointCount();
  if (n == 0 || n > kMaxDrives) {
    return bad("the device has " + std::to_string(n) + " joints, need 1.." +
               std::to_string(kMaxDrives));
  }
  std::array<int, kMaxDrives> index{};
  for (std::size_t i = 0; i < n; ++i) {
    const std::string name(device.jointName(i));
    const auto j = exo_model.findJoint(name);
    if (!j || sim::jointNv(exo_model.joint_type[*j]) != 1) {
      return bad("device joint '" + name + "' is not a 1-DOF joint of the exoskeleton model");
    }
    index[i] = exo_model.idx_v[*j];
    for (std::size_t k = 0; k < i; ++k) {
      if (index[k] == index[i]) return bad("device joint '" + name + "' is given twice");
    }
  }
  if (static_cast<int>(n) != exo_model.nv) {
    return bad("the exoskeleton model has " + std::to_string(exo_model.nv) +
               " degrees of freedom, the device " + std::to_string(n) +
               " joints: every model joint needs its device joint");
  }
  const auto exo_hand = exo_model.findFrame(c.exo_hand_frame);
  if (!exo_hand) return bad("the exoskeleton model has no frame '" + c.exo_hand_frame + "'");
  if (q0.size() != manikin.nq) return bad("q0 has the wrong size");

  const double period_s = static_cast<double>(period_ns) * 1e-9;
  // the controller: its step is the loop's period; its jump bound a backstop
  // at the operator's top speed over the hard limit (the loop checks the speed
  // itself against the time since the last accepted target)
  controller.dt_s = period_s;
  controller.max_target_jump_m = c.max_operator_speed_m_s * c.hard_limit_periods * period_s;
  controller.max_target_jump_rad = c.max_operator_rate_rad_s * c.hard_limit_periods * period_s;
  const VirtualCouplingConfig& vc = c.virtual_coupling;
  if (vc.enabled) {
    auto finite_pos = [](double x) { return std::isfinite(x) && x > 0.0; };
    auto finite_nonneg = [](double x) { return std::isfinite(x) && x >= 0.0; };
    if (!finite_pos(vc.stiffness_n_m) || !finite_pos(vc.stiffness_nm_rad)) {
      return bad("virtual_coupling: the stiffnesses must be finite and > 0");
    }
    if (!finite_nonneg(vc.damping_n_s_m) || !finite_nonneg(vc.damping_nm_s_rad)) {
      return bad("virtual_coupling: the dampings must be finite and >= 0");
    }
    if (!c.guides.empty()) return bad("virtual_coupling: not together with guides");
    const control::ControlPointConfig* hp = nullptr;
    for (const control::ControlPointConfig& p : controller.points) {
      if (p.name == c.hand_point) hp = &p;
    }
    if (hp == nullptr) return bad("the controller has no control point '" + c.hand_point + "'");
    controller.wrench_ports.push_back({"virtual_coupling", hp->frame});
  }
  auto cm = control::ControllerModel::create(manikin, controller);
  if (!cm) return fail(cm.error().withContext("coupling loop"));
  const auto hand = cm->findPoint(c.hand_point);
  if (!hand) return bad("the controller has no control point '" + c.hand_point + "'");

  std::unique_ptr<CouplingLoop> l(
      new CouplingLoop(&manikin, &dyn, &exo_model, device, c, std::move(*monitor)));
  if (const Status s = l->finishSetup(period_ns); !s.isOk()) return bad(s.what());
  if (auto p = l->setupDevicePort(); !p) return fail(p.error());
  l->cm_ = std::make_unique<control::ControllerModel>(std::move(*cm));
  l->cd_ = std::make_unique<control::ControllerData>(manikin, dyn, *l->cm_);
  l->q_ = q0;
  l->hand_point_ = *hand;
  l->exo_hand_ = *exo_hand;
  l->exo_index_ = index;
  l->qe_ = exo_model.neutral();
  l->qde_ = sim::TangentVector::Zero(exo_model.nv);
  l->Je_ = sim::Jacobian::Zero(6, exo_model.nv);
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
    l->start_targets_.push_back(t);
  }
  l->state_.operator_target = l->state_.hand_target;
  l->hand_origin_ = l->state_.hand_target.pose;
  if (c.virtual_coupling.enabled) {
    l->vc_port_ = *l->cm_->findWrenchPort("virtual_coupling");  // the hand keeps its start target
  }
  l->state_.last_target_ns = t0;
  l->start_ns_ = t0;
  if (!c.guides.empty()) {
    if (auto g = l->setupGuides(); !g) return fail(g.error());
  }
  if (c.network_targets.source != nullptr) {
    if (auto nt = l->setupNetworkTargets(); !nt) return fail(nt.error());
  }
  return l;
}

Expected<void> CouplingLoop::setupNetworkTargets() {
  const NetworkTargetsConfig& n = cfg_.network_targets;
  const auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "coupling loop: network_targets: " + m);
  };
  if (n.max_per_cycle < 1 || n.max_per_cycle > 1024) {
    return bad("max_per_cycle must be in [1, 1024] (got " + std::to_string(n.max_per_cycle) + ")");
  }
  auto g = TargetGate::create(n.gate);
  if (!g) return fail(g.error().withContext("coupling loop: network_targets"));
  gate_ = std::make_unique<TargetGate>(std::move(*g));
  bool hand_listed = false;
  for (std::size_t i = 0; i < gate_->points(); ++i) {
    const auto cp = cm_->findPoint(gate_->name(i));
    if (!cp) {
      return bad(std::string("the controller has no control point '") + gate_->name(i) + "'");
    }
    net_cp_[i] = *cp;
    if (*cp == hand_point_) hand_listed = true;
  }
  if (n.hand_from_network && !hand_listed) {
    return bad("hand_from_network: the hand point '" + cfg_.hand_point +
               "' is not one of the gate's points");
  }
  if (!n.hand_from_network && hand_listed) {
    return bad("the hand point '" + cfg_.hand_point +
               "' follows the exoskeleton: not a network point unless hand_from_network");
  }
  if (n.hand_from_network && (gm_ || cfg_.virtual_coupling.enabled)) {
    return bad("hand_from_network: not together with guides or the virtual coupling");
  }
  net_hand_ = n.hand_from_network;
  return {};
}

Expected<void> CouplingLoop::setupGuides() {
  // the guides on the controller's points, in its order, with every point's K
  // and B_c: without B_c the guide would feed the control point's damper back
  // one step late, unstable (guides.hpp, GuideModel::create)
  const std::size_t n = cm_->pointCount();
  auto gm = guides::GuideModel::createFor(cfg_.guides, *cm_);  // the controller's dt: the period
  if (!gm) return fail(gm.error().withContext("coupling loop: guides"));
  gm_ = std::make_unique<guides::GuideModel>(std::move(*gm));
  gd_ = std::make_unique<guides::GuideData>(*gm_);
  op_targets_ = start_targets_;
  cp_targets_ = start_targets_;
  cp_wrench_.assign(n, sim::Vec6::Zero());
  // every point held where it starts: the mechanisms start at those targets'
  // projections onto their guides (w = 0: the targets untouched)
  if (const Status s = guides::initialize(*gm_, *gd_, op_targets_); !s.isOk()) {
    return fail(StatusCode::kInvalidArgument,
                std::string("coupling loop: guides: the start targets were refused: ") + s.what());
  }
  for (std::size_t g = 0; g < gm_->size(); ++g) {
    guided_[gm_->pointIndex(g)] = true;
    if (gm_->pointIndex(g) == hand_point_) hand_guide_ = g;
  }
  state_.guide_tanks_initial_j = gm_->tanksInitialJ();
  state_.hand_guided = hand_guide_ != guides::GuideModel::kNoPoint;
  return {};
}

// ---- the cycle ----

Status CouplingLoop::cycle(std::int64_t wake_ns) noexcept {
  prev_interval_ns_ = last_wake_ns_ > 0 ? wake_ns_ - last_wake_ns_ : 0;  // the cycle before this
  last_wake_ns_ = wake_ns_;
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
    networkTargets();
  }
  {
    PhaseSpan span(*this, kPhaseWorld);
    worldStep();
    span.carveOut(kPhaseContact, state_.contact_phase_ns);  // measured inside the step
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
  if (warmingUp()) {
    clearSafeStateRequest(*mdata_);  // a warm-up cycle is not judged (it wrote no torque)
  } else if (v.safe_state_request) {
    fault(LoopFault::kMonitor, static_cast<std::uint64_t>(v.reason));
  }
  recordCycle();
  ++state_.cycles;
  if (inSafeState()) return {StatusCode::kSafeState, "the coupling loop is in its safe state"};
  return Status::ok();
}

void CouplingLoop::readDevice() noexcept {
  device_.read(now());
  if (device_.inSafeState()) {
    fault(LoopFault::kDeviceSafeState, static_cast<std::uint64_t>(device_.safeReason()));
  }
  // the device port: the interval since the last full reading, charged the
  // command held over it (delay_cycles on the bus); a resume starts it again
  std::array<double, kMaxDrives> theta{};
  bool valid = true;
  for (std::size_t i = 0; i < joints_; ++i) {
    const hal::DeviceJointState& j = device_.joint(i);
    theta[i] = j.position_rad;
    valid = valid && j.valid;
  }
  if (!valid) return;
  const std::span<const double> th(theta.data(), joints_);
  if (port_reset_) {
    port_->reset(th);
    port_reset_ = false;
  } else {
    (void)port_->observe(th);
  }
}

void CouplingLoop::operatorTargets() noexcept {
  if (!world_) return;   // a device loop: the hook commands the torques
  bool measured = true;  // a reading we have not received is not a reading
  for (std::size_t i = 0; i < joints_; ++i) {
    const hal::DeviceJointState& j = device_.joint(i);
    qe_[exo_index_[i]] = j.position_rad;
    qde_[exo_index_[i]] = j.velocity_rad_s;
    measured = measured && j.valid;
  }
  if (!measured) return;  // the hand target stays where it is, the command is 0
  sim::forwardKinematics(*em_, *ed_, qe_);
  state_.operator_hand = sim::framePlacement(*em_, *ed_, exo_hand_);
  sim::computeFrameJacobian(*em_, *ed_, exo_hand_, Je_);
  if (!anchored_) {  // the mapping starts where both are now: no jump
    exo_origin_ = state_.operator_hand;
    // from the operator's last target (the hand's, without a guide): the
    // operator's side goes on without a jump, and so does a guide's mechanism
    hand_origin_ = state_.operator_target.pose;
    state_.last_target_ns = wake_ns_;
    anchored_ = true;
  }
  if (net_hand_) return;                  // the hand follows the network (networkTargets)
  if (inSafeState()) {                    // the manikin holds its hand target until resumed
    if (cfg_.virtual_coupling.enabled) {  // and the coupling lets go of it
      state_.vc_wrench.setZero();
      if (!control::setPortWrench(*cm_, *cd_, vc_port_, state_.vc_wrench, wake_ns_).isOk()) {
        fault(LoopFault::kTargetRefused, cd_->faults.bits());  // already safe: latched, said
      }
    }
    return;
  }
  control::Target t;
  t.pose.p = hand_origin_.p + (state_.operator_hand.p - exo_origin_.p);
  t.pose.R = state_.operator_hand.R * exo_origin_.R.transpose() * hand_origin_.R;
  t.twist.noalias() = Je_ * qde_;  // the operator's hand velocity, fed forward (eq. 9's v_d)
  // faster than a person moves: a sensor fault, not a motion. The drives sample
  // their position when the SYNC of the previous cycle reaches them, so two
  // readings are as far apart as the previous cycle was long, not this one: a
  // late cycle followed by a prompt one brings a reading of the late interval.
  // The time allowed is therefore the longer of the time since the last
  // accepted target and the previous cycle's length, plus a period of margin,
  // but never more than the hard limit: after a longer gap (a stalled loop) the
  // hand's real motion over it would reach the manikin as one step (a force step
  // of K · jump on the operator), which the controller's own jump bound (v_max ·
  // the hard limit) refuses anyway. Such a refusal is named for the gap.
  const std::int64_t spacing_ns =
      std::max(wake_ns_ - state_.last_target_ns, prev_interval_ns_) + period_ns_;
  const std::int64_t hard_limit_ns =
      static_cast<std::int64_t>(cfg_.hard_limit_periods * static_cast<double>(period_ns_));
  const double elapsed_s = static_cast<double>(std::min(spacing_ns, hard_limit_ns)) * 1e-9;
  const double dp = (t.pose.p - state_.operator_target.pose.p).norm();
  const double dr = sim::logSo3(t.pose.R * state_.operator_target.pose.R.transpose()).norm();
  if (!(dp <= cfg_.max_operator_speed_m_s * elapsed_s) ||
      !(dr <= cfg_.max_operator_rate_rad_s * elapsed_s)) {
    ++state_.refused_targets;
    // detail: the gap [ns] when it was longer than the hard limit, else 0
    fault(LoopFault::kTargetTooFast,
          spacing_ns > hard_limit_ns ? static_cast<std::uint64_t>(spacing_ns) : 0);
    return;
  }
  if (gm_) {
    guidedTargets(t);
    return;
  }
  if (cfg_.virtual_coupling.enabled) {
    virtualCoupling(t);
    return;
  }
  if (const Status s = control::setTarget(*cm_, *cd_, hand_point_, t, wake_ns_); !s.isOk()) {
    ++state_.refused_targets;
    fault(LoopFault::kTargetRefused, cd_->faults.bits());
    return;
  }
  state_.hand_target = t;
  state_.operator_target = t;
  state_.last_target_ns = wake_ns_;
}

void CouplingLoop::networkTargets() noexcept {
  if (!world_ || !gate_) return;
  const NetworkTargetsConfig& n = cfg_.network_targets;
  const std::int64_t gnow = n.gate_now ? n.gate_now(n.gate_now_user) : realtimeNowNs();
  const bool safe = inSafeState();  // samples are still taken and counted, not applied
  TargetSample sample;
  for (std::uint32_t k = 0; k < n.max_per_cycle && n.source->pollTarget(sample); ++k) {
    const TargetCheck c = gate_->check(sample, gnow);
    if (!c.accepted() || safe) continue;
    const std::size_t cp = net_cp_[c.point];
    if (const Status s = control::setTarget(*cm_, *cd_, cp, c.target, wake_ns_); !s.isOk()) {
      ++state_.net_setter_refused;
      continue;
    }
    if (cp == hand_point_) {
      state_.hand_target = c.target;
      state_.operator_target = c.target;
      state_.last_target_ns = wake_ns_;
    }
  }
  const TargetPoll p = gate_->poll(gnow);
  state_.net_silent_mask = (state_.net_silent_mask | p.went_silent) & ~p.came_back;
  for (std::size_t i = 0; i < gate_->points(); ++i) {
    if ((p.release >> i) & 1U) {
      control::clearTarget(*cd_, net_cp_[i]);
      ++state_.net_released;
    }
  }
}

void CouplingLoop::virtualCoupling(const control::Target& t) noexcept {
  // the operator's side: the exo hand mapped into the manikin's world, as the
  // hand target would be (accepted by the speed check above)
  state_.hand_target = t;
  state_.operator_target = t;
  state_.last_target_ns = wake_ns_;
  // the manikin's side: its hand now, and its velocity at the port (the last step's)
  sim::forwardKinematics(*m_, cd_->kin, q_);
  const sim::Se3 x = sim::framePlacement(*m_, cd_->kin, cm_->wrenchFrame(vc_port_));
  const VirtualCouplingConfig& vc = cfg_.virtual_coupling;
  sim::Vec6 e;
  e.head<3>() = t.pose.p - x.p;
  e.tail<3>() = sim::logSo3(t.pose.R * x.R.transpose());
  const sim::Vec6 slip = t.twist - cd_->port_velocity[vc_port_];
  sim::Vec6 k, b;
  k << vc.stiffness_n_m, vc.stiffness_n_m, vc.stiffness_n_m, vc.stiffness_nm_rad,
      vc.stiffness_nm_rad, vc.stiffness_nm_rad;
  b << vc.damping_n_s_m, vc.damping_n_s_m, vc.damping_n_s_m, vc.damping_nm_s_rad,
      vc.damping_nm_s_rad, vc.damping_nm_s_rad;
  const sim::Vec6 W = k.cwiseProduct(e) + b.cwiseProduct(slip);
  state_.vc_wrench = W;
  state_.vc_stored_j = 0.5 * e.dot(k.cwiseProduct(e));
  state_.vc_dissipated_j += slip.dot(b.cwiseProduct(slip)) * period_s_;
  state_.tracking_error_m = e.head<3>().norm();
  if (const Status s = control::setPortWrench(*cm_, *cd_, vc_port_, W, wake_ns_); !s.isOk()) {
    ++state_.refused_targets;
    fault(LoopFault::kTargetRefused, cd_->faults.bits());
    return;
  }
  // the hand point: its spring at rest where the hand is, its damper towards the
  // operator's velocity, B_c (v_d − v), implicit in eq. 10. Without it (a slack
  // point) only the joints' damping holds the hand and the explicit coupling
  // spring diverges in a few steps.
  control::Target hold;
  hold.pose = x;
  hold.twist = t.twist;
  if (const Status s = control::setTarget(*cm_, *cd_, hand_point_, hold, wake_ns_); !s.isOk()) {
    ++state_.refused_targets;
    fault(LoopFault::kTargetRefused, cd_->faults.bits());
  }
}

void CouplingLoop::guidedTargets(const control::Target& hand) noexcept {
  // the operator's targets: the exoskeleton drives the hand, every other point
  // is held where it started
  const std::size_t n = cm_->pointCount();
  for (std::size_t i = 0; i < n; ++i) {
    op_targets_[i] = start_targets_[i];
    cp_wrench_[i] = cd_->wrench[i];  // the last step's spring wrench: the mechanisms' reaction
  }
  op_targets_[hand_point_] = hand;
  // the operator's hand target was accepted (the speed check is about him,
  // not about the guide): the next check is against it
  state_.operator_target = hand;
  state_.last_target_ns = wake_ns_;
  const double t_s = static_cast<double>(wake_ns_ - start_ns_) * 1e-9;  // scene time
  const Status g = guides::step(*gm_, *gd_, t_s, op_targets_, cp_wrench_, cp_targets_);
  if (!g.isOk()) {
    // a refused input holds that guide (its point keeps its last target): the
    // coupling is no longer what the operator is shown, so it stops here
    state_.guide_refusal = g.what();
    fault(LoopFault::kGuideRefused, static_cast<std::uint64_t>(g.code()));
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!guided_[i] && i != hand_point_) continue;  // an unguided point keeps its held target
    if (const Status s = control::setTarget(*cm_, *cd_, i, cp_targets_[i], wake_ns_); !s.isOk()) {
      ++state_.refused_targets;
      fault(LoopFault::kTargetRefused, cd_->faults.bits());
      return;
    }
  }
  state_.hand_target = cp_targets_[hand_point_];
  if (hand_guide_ != guides::GuideModel::kNoPoint) {
    const guides::GuideState& gs = gd_->state[hand_guide_];
    state_.guide_w = gs.w;
    state_.guide_operator_wrench = gs.operator_wrench;
  }
}

void CouplingLoop::worldStep() noexcept {
  state_.contact_phase_ns = 0;
  if (!world_) return;
  // a step that fails before its contact phase leaves the last figure: this
  // cycle's contact phase is 0 unless the step measures one
  cd_->contact_phase_ns = 0;
  const Status s = control::controllerStep(*m_, *dyn_, *cm_, *cd_, q_, wake_ns_);
  if (!s.isOk()) fault(LoopFault::kWorldStepFailed, cd_->faults.bits());
  state_.force_n = cd_->wrench[hand_point_].head<3>();
  state_.hand_wrench = cd_->wrench[hand_point_];
  if (cfg_.virtual_coupling.enabled) {
    // what pulls the manikin's hand: the coupling and the hand point's damper
    state_.hand_wrench = state_.vc_wrench + cd_->wrench[hand_point_];
    state_.force_n = state_.hand_wrench.head<3>();
  } else {
    state_.tracking_error_m = cd_->error[hand_point_].head<3>().norm();
  }
  state_.contact_rows = cd_->contact_rows;
  state_.max_penetration_m = cd_->max_penetration_m;
  state_.worst_penetration_m = std::max(state_.worst_penetration_m, cd_->max_penetration_m);
  state_.contact_phase_ns = cd_->contact_phase_ns;
  // the passivity observer, seen from the operator: a guided point's port is its
  // guide's operator port, in place of the controller's point port (which the
  // guide's mechanism drives, not the operator)
  const control::EnergyLedger& L = cd_->ledger;
  const double observer_before = state_.observer_j;
  if (!gm_) {
    state_.observer_j = L.external.energy_j;
    state_.observer_min_j = L.external.min_energy_j;
    observer_delta_j_ = state_.observer_j - observer_before;
    return;
  }
  if (hand_guide_ != guides::GuideModel::kNoPoint) {
    // the manikin's hand where this step started (its target less the spring's
    // stretch) from the guide's set: what the guide keeps it on
    sim::Se3 x = cd_->target[hand_point_].pose;
    x.p -= cd_->error[hand_point_].head<3>();
    state_.guide_distance_m = (x.p - guides::project(*gm_, hand_guide_, x).p).norm();
  }
  const double e = guides::operatorPortEnergy(*gm_, *gd_, L);
  state_.observer_j = e;
  state_.observer_min_j = std::min(state_.observer_min_j, e);
  observer_delta_j_ = e - observer_before;
}

void CouplingLoop::hapticPort() noexcept {
  Command& c = state_.command;
  c.joints = joints_;
  // the hand spring pulls the manikin towards the target; its reaction, on the
  // operator, is −W at the hand: τ = −g J_exoᵀ W (W's linear part only in force
  // mode). The target moves with the exo's hand by displacement (positions) and
  // by the same rotation (orientations), so world-aligned wrenches and twists
  // are the same on both sides, and Wᵀ J_exo θ̇ is the power the manikin's port
  // books. With a guide on the hand the operator holds the guide's spring, not
  // the hand's: W blends towards F_op (the guide's spring pulling its mechanism
  // towards the operator's target; its reaction pulls the operator back onto
  // the guide) as the guide engages
  sim::Vec6 W = state_.hand_wrench;
  if (state_.hand_guided) {
    const double w = state_.guide_w;
    W = (1.0 - w) * state_.hand_wrench + w * state_.guide_operator_wrench;
  }
  if (cfg_.feedback == FeedbackMode::kForce) W.tail<3>().setZero();
  state_.haptic_wrench = W;
  state_.haptic_force_n = W.head<3>();
  fed_ = world_ && anchored_ && !inSafeState();
  const std::span<double> tau(c.torque_nm.data(), joints_);
  if (!fed_) {
    for (std::size_t i = 0; i < joints_; ++i) c.torque_nm[i] = 0.0;
    state_.unrendered_force_n = 0.0;
    state_.unrendered_torque_nm = 0.0;
    return;
  }
  sim::Vec6 Wn = sim::Vec6::Zero();
  mapWrenchToJoints(Je_, std::span<const int>(exo_index_.data(), joints_), W, cfg_.feedback_gain,
                    tau, &Wn, cfg_.feedback_lever_m);
  state_.unrendered_force_n = Wn.head<3>().norm();
  state_.unrendered_torque_nm = Wn.tail<3>().norm();
  state_.worst_unrendered_force_n =
      std::max(state_.worst_unrendered_force_n, state_.unrendered_force_n);
  state_.worst_unrendered_torque_nm =
      std::max(state_.worst_unrendered_torque_nm, state_.unrendered_torque_nm);
}

void CouplingLoop::userHook() noexcept {
  if (cfg_.hook == nullptr) return;
  CycleView v;
  v.index = state_.cycles;
  v.wake_ns = wake_ns_;
  v.device = &device_;
  v.operator_hand = &state_.operator_hand;
  v.hand_target = &state_.hand_target;
  v.world = cd_ ? cd_.get() : nullptr;
  v.safe = inSafeState();
  cfg_.hook(v, state_.command, cfg_.hook_user);
  ++state_.hook_calls;
}

void CouplingLoop::writeDevice() noexcept {
  Command& c = state_.command;
  for (std::size_t i = 0; i < joints_; ++i) {
    if (!std::isfinite(c.torque_nm[i])) fault(LoopFault::kNonFiniteCommand, i);
  }
  if (device_.inSafeState()) {
    fault(LoopFault::kDeviceSafeState, static_cast<std::uint64_t>(device_.safeReason()));
  }
  if (warmingUp()) {  // the first cycles: every phase ran, no torque goes out
    for (std::size_t i = 0; i < joints_; ++i) c.torque_nm[i] = 0.0;
  }
  // the gate: a fault seen in this cycle (or before) sends torque 0 + quick stop now
  const std::span<double> tau(c.torque_nm.data(), joints_);
  if (inSafeState()) {
    for (std::size_t i = 0; i < joints_; ++i) c.torque_nm[i] = 0.0;
    if (!device_.inSafeState()) device_.requestSafeState(now());
    ++state_.safe_cycles;
  }
  const bool out = !(inSafeState() || warmingUp());
  // the gain's share of what the manikin's ports booked: all of it when nothing went out
  const double g = out && fed_ ? cfg_.feedback_gain : 0.0;
  state_.gain_hidden_j += (1.0 - g) * observer_delta_j_;
  observer_delta_j_ = 0.0;
  if (!out) {
    // torque 0 goes out: the passivity controller adds nothing in the safe state
    port_->recordSent(tau);
  } else {
    // within the drives' limits first (the device clamps anyway), then the
    // passivity controller's damper at the joints' velocity, which keeps them
    std::array<double, kMaxDrives> vel{};
    const control::DevicePortConfig& pc = port_->config();
    for (std::size_t i = 0; i < joints_; ++i) {
      vel[i] = device_.joint(i).velocity_rad_s;
      const double lim = pc.torque_limit_nm[i];
      if (lim > 0.0) c.torque_nm[i] = std::clamp(c.torque_nm[i], -lim, lim);
    }
    (void)port_->filter(tau, std::span<const double>(vel.data(), joints_));
  }
  const Status s = device_.write(std::span<const double>(c.torque_nm.data(), joints_), now());
  if (!s.isOk()) ++state_.send_errors;  // a bus that refuses frames goes bus-off: read next cycle
  // the observer charges each interval what the drives applied (their rate limit,
  // a drive not yet enabled, the bus's torque resolution): the device's sent_nm
  std::array<double, kMaxDrives> applied{};
  for (std::size_t i = 0; i < joints_; ++i) applied[i] = device_.joint(i).sent_nm;
  port_->amendSent(std::span<const double>(applied.data(), joints_));
  bookDevicePort();
}

void CouplingLoop::bookDevicePort() noexcept {
  const control::DevicePortState& p = port_->state();
  state_.device_port_j = p.energy_j;
  state_.device_port_min_j = p.min_energy_j;
  state_.device_port_bound_j = p.bound_j;
  state_.device_port_tank_j = p.tank_j;
  state_.device_port_dissipated_j = p.dissipated_j;
  state_.device_port_damping = p.last_damping;
  state_.device_port_active = p.active;
  state_.device_port_saturated = p.saturated;
  state_.device_port_below_speed = p.below_speed;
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

void CouplingLoop::recordCycle() noexcept {
  CycleRecord& r = state_.ring[state_.ring_next];
  r.cycle = state_.cycles;
  r.wake_ns = wake_ns_;
  for (std::size_t i = 0; i < joints_; ++i) {
    const hal::DeviceJointState& j = device_.joint(i);
    r.position_rad[i] = j.position_rad;
    r.velocity_rad_s[i] = j.velocity_rad_s;
    r.torque_nm[i] = state_.command.torque_nm[i];
  }
  r.hand_target_m = state_.hand_target.pose.p;
  r.force_n = state_.force_n;
  r.fault = state_.fault;
  state_.ring_next = (state_.ring_next + 1) % kFaultLogCycles;
  // the first fault freezes the log: the cycles before it and its own, oldest first
  if (state_.fault != LoopFault::kNone && !state_.fault_log_frozen) {
    const std::size_t have = std::min<std::uint64_t>(state_.cycles + 1, kFaultLogCycles);
    const std::size_t first = (state_.ring_next + kFaultLogCycles - have) % kFaultLogCycles;
    for (std::size_t k = 0; k < have; ++k) {
      state_.fault_log[k] = state_.ring[(first + k) % kFaultLogCycles];
    }
    state_.fault_log_size = have;
    state_.fault_log_frozen = true;
  }
}

void CouplingLoop::publishStatus() noexcept {
  LoopStatus& s = status_.writeSlot();
  const ExecutorStats& x = exec_->stats();
  s.cycles = state_.cycles;
  s.overruns = x.overruns;
  s.missed = x.missed_cycles;
  s.worst_wake_ns = x.wake_latency.maxNs();
  s.worst_cycle_ns = mdata_->cycle_hist.maxNs();
  s.now_ns = wake_ns_;
  s.tracking_error_m = state_.tracking_error_m;
  s.force_n = state_.force_n.norm();
  s.observer_j = state_.observer_j;
  s.observer_min_j = state_.observer_min_j;
  s.unrendered_force_n = state_.unrendered_force_n;
  s.unrendered_torque_nm = state_.unrendered_torque_nm;
  s.gain_hidden_j = state_.gain_hidden_j;
  s.device_port_j = state_.device_port_j;
  s.device_port_min_j = state_.device_port_min_j;
  s.device_port_bound_j = state_.device_port_bound_j;
  s.device_port_tank_j = state_.device_port_tank_j;
  s.device_port_dissipated_j = state_.device_port_dissipated_j;
  s.device_port_damping = state_.device_port_damping;
  s.device_port_active = state_.device_port_active;
  s.device_port_saturated = state_.device_port_saturated;
  s.device_port_below_speed = state_.device_port_below_speed;
  s.hand_guided = state_.hand_guided;
  s.guide_w = state_.guide_w;
  s.guide_force_n = state_.guide_operator_wrench.head<3>().norm();
  s.guide_distance_m = state_.guide_distance_m;
  s.contact_rows = state_.contact_rows;
  s.max_penetration_m = state_.max_penetration_m;
  s.worst_penetration_m = state_.worst_penetration_m;
  s.fault = state_.fault;
  s.device_reason = device_.safeReason();
  if (gate_) {
    s.net_verdicts = gate_->total().by_verdict;
    s.net_timeouts = gate_->total().timeouts;
  }
  s.net_setter_refused = state_.net_setter_refused;
  s.net_silent_mask = state_.net_silent_mask;
  status_.publish();
}

Expected<RunReport> CouplingLoop::run(const RunConfig& rc) {
  RunReport report;
  if (!(rc.duration_s >= 0.0) || rc.duration_s > 1e7) {
    return fail(StatusCode::kInvalidArgument,
                "coupling loop run: duration_s must be in [0, 1e7] s");
  }
  if (rc.duration_s == 0.0 && rc.stop == nullptr && !rc.stop_on_safe_state) {
    return fail(StatusCode::kInvalidArgument,
                "coupling loop run: no duration, no stop flag and no stop on the safe state: it "
                "would never return");
  }
  if (rc.rt) {
    auto r = configureRealtime(*rc.rt);
    if (!r) return fail(r.error().withContext("coupling loop run"));
    report.rt_items = r->items;
  }
  const auto max_cycles =
      static_cast<std::uint64_t>(std::llround(rc.duration_s / period_s_));  // 0: no limit
  const std::uint64_t start = state_.cycles;
  bool by_request = false, by_safe = false;
  std::uint32_t safe_run = 0;
  struct Body {
    CouplingLoop& l;
    const RunConfig& rc;
    std::uint64_t start, max_cycles;
    bool& by_request;
    bool& by_safe;
    std::uint32_t& safe_run;
    CycleAction operator()(const CycleInfo& info) noexcept {
      const Status s = l.cycle(info.wake_ns);
      const std::int64_t p0 = l.now();
      l.device_.poll(p0);  // simulated drives answer here; hardware by itself
      l.poll_hist_->record(l.now() - p0);
      l.publishStatus();
      if (rc.after_cycle) rc.after_cycle(info, l, rc.after_cycle_user);
      if (rc.stop != nullptr && rc.stop->load(std::memory_order_relaxed)) {
        by_request = true;
        return CycleAction::kStop;
      }
      // after a fault, a few cycles more carry the safe command (quick stop, then
      // disable voltage) before returning
      safe_run = s.isOk() ? 0 : safe_run + 1;
      if (rc.stop_on_safe_state && safe_run > rc.shutdown_cycles) {
        by_safe = true;
        return CycleAction::kStop;
      }
      if (max_cycles != 0 && l.state_.cycles - start >= max_cycles) return CycleAction::kStop;
      return CycleAction::kContinue;
    }
  } body{*this, rc, start, max_cycles, by_request, by_safe, safe_run};
  exec_->run(body);
  report.fault_at_end = state_.fault;
  report.cycles = state_.cycles - start;
  if (inSafeState()) report.fault_description = describeSafeState();
  // a clean stop: the drives commanded to their safe state before returning
  if (by_request || !inSafeState()) {
    wake_ns_ = now();
    fault(LoopFault::kShutdown, 0);
    if (!device_.inSafeState()) device_.requestSafeState(wake_ns_);
    std::uint32_t left = rc.shutdown_cycles;
    struct Shutdown {
      CouplingLoop& l;
      std::uint32_t& left;
      CycleAction operator()(const CycleInfo& info) noexcept {
        if (l.cycle(info.wake_ns).code() != StatusCode::kSafeState) ++l.state_.send_errors;
        l.device_.poll(l.now());
        l.publishStatus();
        return left-- == 0 ? CycleAction::kStop : CycleAction::kContinue;
      }
    } down{*this, left};
    exec_->run(down);
  }
  report.stopped_by_request = by_request;
  report.stopped_by_safe_state = by_safe;
  return report;
}

void CouplingLoop::requestSafeState(std::int64_t now_ns) noexcept {
  wake_ns_ = now_ns;
  fault(LoopFault::kRequested, 0);
  if (!device_.inSafeState()) device_.requestSafeState(now_ns);
}

Status CouplingLoop::requestResume(std::int64_t now_ns) noexcept {
  if (!inSafeState() && !device_.inSafeState()) return Status::ok();
  if (const Status s = device_.requestEnable(now_ns); !s.isOk()) return s;
  clearSafeStateRequest(*mdata_);
  state_.fault = LoopFault::kNone;
  state_.faults.clearAll();  // the counts keep the history
  anchored_ = false;         // the next fresh reading re-anchors the hand mapping
  port_reset_ = true;        // and starts the device port again (torque 0 was held)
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
      return s + ": " + device_.describeSafeState();
    case LoopFault::kMonitor:
      return s + ": " + safeStateReasonName(static_cast<SafeStateReason>(state_.fault_detail));
    case LoopFault::kTargetTooFast:
      if (state_.fault_detail > 0) {
        char gap[512];
        std::snprintf(gap, sizeof gap,
                      ": the loop was late: its readings were %.1f ms apart, more than the hard "
                      "limit (%.1f ms), and the hand's motion over that gap is too large a step "
                      "to feed to the manikin (a stalled loop, not a sensor fault)",
                      static_cast<double>(state_.fault_detail) * 1e-6,
                      cfg_.hard_limit_periods * static_cast<double>(period_ns_) * 1e-6);
        return s + gap;
      }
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
    case LoopFault::kShutdown:
      return s + ": the run ended; the drives were commanded to their safe state";
    case LoopFault::kGuideRefused:
      return s + ": the guides refused their inputs: " + state_.guide_refusal;
    case LoopFault::kRequested:
    case LoopFault::kNone:
      break;
  }
  return s;
}

}  // namespace hc::coupling
