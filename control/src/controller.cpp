#include "hc/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

namespace hc::control {

const char* internalProjectionName(InternalProjection p) noexcept {
  switch (p) {
    case InternalProjection::kNone:
      return "none";
    case InternalProjection::kPorts:
      return "ports";
    case InternalProjection::kAllPorts:
      return "all";
  }
  return "?";
}

const char* internalSafeguardName(InternalSafeguard s) noexcept {
  switch (s) {
    case InternalSafeguard::kNone:
      return "none";
    case InternalSafeguard::kTank:
      return "tank";
    case InternalSafeguard::kSelfProjectiveOnly:
      return "self_projective";
  }
  return "?";
}

const char* controllerFaultName(std::size_t bit) noexcept {
  switch (bit) {
    case kFaultNonFiniteTarget:
      return "non_finite_target";
    case kFaultTargetJump:
      return "target_jump";
    case kFaultSolve:
      return "solve";
    case kFaultNonFiniteState:
      return "non_finite_state";
    case kFaultNonFiniteWrench:
      return "non_finite_wrench";
    case kFaultTargetNotRotation:
      return "target_not_rotation";
    case kFaultTargetTwist:
      return "target_twist";
    case kFaultFirstTargetFar:
      return "first_target_far";
    case kFaultLcpNotConverged:
      return "lcp_not_converged";
    case kFaultLcpFailed:
      return "lcp_failed";
    default:
      return "unknown";
  }
}

namespace {

bool finiteNonNegative(double x) { return std::isfinite(x) && x >= 0.0; }
bool finitePositive(double x) { return std::isfinite(x) && x > 0.0; }

std::string microseconds(double ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f us", ns * 1e-3);
  return buf;
}

// The worst case of the constraint solve against its share of the cycle (the
// rule in contact/lcp.hpp): PGS at its cap, then Lemke at its cap, for the most
// rows the model's limits can give. kAutoPivots becomes the most pivots that fit.
Expected<void> budgetConstraintSolve(const ControllerConfig& c, int rows, contact::LcpModel& lcp,
                                     double& worst_ns) {
  worst_ns = 0.0;
  if (rows == 0) return {};
  const double budget_ns = c.lcp_budget_fraction * c.dt_s * 1e9;
  const double pgs_ns = contact::pgsWorstCaseNs(lcp, rows);
  const std::string where =
      "controller: the constraint solve of up to " + std::to_string(rows) +
      " rows (joint limits) must fit lcp_budget_fraction x dt_s = " + microseconds(budget_ns) +
      "; ";
  const double sweep_ns = pgs_ns / lcp.maxIterations();
  if (pgs_ns > budget_ns) {
    return fail(StatusCode::kInvalidArgument,
                where + "lcp.max_iterations = " + std::to_string(lcp.maxIterations()) +
                    " PGS sweeps may take " + microseconds(pgs_ns) + ": at most " +
                    std::to_string(static_cast<long>(budget_ns / sweep_ns)) +
                    " fit (or raise lcp_budget_fraction, or use a longer dt_s)");
  }
  contact::LcpConfig one = c.lcp;
  one.max_pivots = 1;
  const double pivot_ns = contact::lemkeWorstCaseNs(contact::LcpModel::create(one).value(), rows);
  const auto fit = static_cast<long>((budget_ns - pgs_ns) / pivot_ns);
  if (c.lcp.max_pivots == contact::kAutoPivots) {
    const long cap = std::min<long>(fit, lcp.maxPivots(rows));
    if (cap < rows + 1) {
      return fail(StatusCode::kInvalidArgument,
                  where + "after " + std::to_string(lcp.maxIterations()) + " PGS sweeps (" +
                      microseconds(pgs_ns) + ") only " + std::to_string(std::max(0L, fit)) +
                      " Lemke pivots fit, the fallback needs at least " + std::to_string(rows + 1) +
                      ": lower lcp.max_iterations, raise lcp_budget_fraction, or use a "
                      "longer dt_s");
    }
    contact::LcpConfig resolved = c.lcp;
    resolved.max_pivots = static_cast<int>(cap);
    lcp = contact::LcpModel::create(resolved).value();
  } else if (lcp.maxPivots(rows) > fit) {
    return fail(
        StatusCode::kInvalidArgument,
        where + "lcp.max_pivots = " + std::to_string(c.lcp.max_pivots) + " Lemke pivots after " +
            std::to_string(lcp.maxIterations()) + " PGS sweeps may take " +
            microseconds(pgs_ns + contact::lemkeWorstCaseNs(lcp, rows)) + ": at most " +
            std::to_string(std::max(0L, fit)) + " pivots fit (or lower lcp.max_iterations)");
  }
  worst_ns = pgs_ns + contact::lemkeWorstCaseNs(lcp, rows);
  return {};
}

Expected<void> resolveInternal(const sim::Model& model, const ControllerConfig& c,
                               const std::vector<std::string>& names, sim::ConfigVector& rest_q,
                               sim::TangentVector& rest_k,
                               std::array<bool, kMaxControlPoints>& mask) {
  const InternalConfig& in = c.internal;
  auto bad = [](const std::string& what) {
    return fail(StatusCode::kInvalidArgument, "controller: internal." + what);
  };
  if (!finiteNonNegative(in.alpha)) return bad("alpha must be finite and >= 0");
  if (!finiteNonNegative(in.rest_stiffness)) return bad("rest_stiffness must be finite and >= 0");
  if (!(in.projection_damping > 0.0) || !std::isfinite(in.projection_damping)) {
    return bad("projection_damping must be finite and > 0");
  }
  if (!(in.self_projective_tolerance > 0.0) || !std::isfinite(in.self_projective_tolerance)) {
    return bad("self_projective_tolerance must be finite and > 0");
  }
  const TankConfig& t = in.tank;
  if (!finiteNonNegative(t.min_j) || !std::isfinite(t.initial_j) || !std::isfinite(t.max_j) ||
      t.initial_j < t.min_j || t.max_j < t.initial_j) {
    return bad("tank: need 0 <= min_j <= initial_j <= max_j, all finite");
  }
  if (!(t.fill_fraction >= 0.0 && t.fill_fraction <= 1.0)) {
    return bad("tank.fill_fraction must be in [0, 1]");
  }
  rest_q = model.neutral();
  for (const NamedJointValue& v : in.rest_posture) {
    const auto j = model.findJoint(v.joint);
    if (!j || *j == 0) return bad("rest_posture: no joint '" + v.joint + "' in the model");
    const int nqj = sim::jointNq(model.joint_type[*j]);
    if (static_cast<int>(v.q.size()) != nqj) {
      return bad("rest_posture." + v.joint + ": " + std::to_string(v.q.size()) +
                 " values, the joint has " + std::to_string(nqj));
    }
    for (int k = 0; k < nqj; ++k) {
      if (!std::isfinite(v.q[static_cast<std::size_t>(k)])) {
        return bad("rest_posture." + v.joint + ": not finite");
      }
      rest_q[model.idx_q[*j] + k] = v.q[static_cast<std::size_t>(k)];
    }
  }
  sim::normalizeConfiguration(model, rest_q);
  rest_k.setZero(model.nv);
  for (std::size_t j = 1; j < model.njoints(); ++j) {
    const int nvj = sim::jointNv(model.joint_type[j]);
    if (model.joint_type[j] == sim::JointType::kFree) continue;  // never pull the root
    rest_k.segment(model.idx_v[j], nvj).setConstant(in.rest_stiffness);
  }
  mask.fill(false);
  if (in.projection == InternalProjection::kAllPorts) {
    for (std::size_t i = 0; i < names.size(); ++i) mask[i] = true;
  } else if (in.projection == InternalProjection::kPorts) {
    if (in.project_on.empty()) return bad("projection = ports needs project_on");
    for (const std::string& n : in.project_on) {
      const auto it = std::find(names.begin(), names.end(), n);
      if (it == names.end()) return bad("project_on: '" + n + "' is not a control point");
      mask[static_cast<std::size_t>(it - names.begin())] = true;
    }
  }
  return {};
}

}  // namespace

Expected<ControllerModel> ControllerModel::create(const sim::Model& model,
                                                  const ControllerConfig& c) {
  if (c.points.size() > kMaxControlPoints) {
    return fail(StatusCode::kCapacityExceeded, "controller: " + std::to_string(c.points.size()) +
                                                   " control points, at most kMaxControlPoints = " +
                                                   std::to_string(kMaxControlPoints));
  }
  if (c.wrench_ports.size() > kMaxControlPoints) {
    return fail(
        StatusCode::kCapacityExceeded,
        "controller: " + std::to_string(c.wrench_ports.size()) +
            " wrench ports, at most kMaxControlPoints = " + std::to_string(kMaxControlPoints));
  }
  if (!(c.dt_s > 0.0) || !std::isfinite(c.dt_s) || c.dt_s > 0.1) {
    return fail(StatusCode::kInvalidArgument,
                "controller: dt_s = " + std::to_string(c.dt_s) + " must be in (0, 0.1] s");
  }
  if (!(c.max_target_jump_m > 0.0) || !(c.max_target_jump_rad > 0.0)) {
    return fail(StatusCode::kInvalidArgument,
                "controller: max_target_jump_m and max_target_jump_rad must be > 0");
  }
  if (!(c.rotation_tolerance > 0.0 && c.rotation_tolerance <= 1e-2)) {
    return fail(StatusCode::kInvalidArgument,
                "controller: rotation_tolerance = " + std::to_string(c.rotation_tolerance) +
                    " must be in (0, 0.01] (|R^T R - I| of a target's rotation)");
  }
  if (!finitePositive(c.max_target_speed_m_s) || !finitePositive(c.max_target_rate_rad_s)) {
    return fail(
        StatusCode::kInvalidArgument,
        "controller: max_target_speed_m_s and max_target_rate_rad_s must be finite and > 0");
  }
  if (!finitePositive(c.max_first_target_distance_m) ||
      !finitePositive(c.max_first_target_distance_rad)) {
    return fail(StatusCode::kInvalidArgument,
                "controller: max_first_target_distance_m and max_first_target_distance_rad must "
                "be finite and > 0");
  }
  if (!(c.lcp_budget_fraction > 0.0 && c.lcp_budget_fraction <= 1.0)) {
    return fail(StatusCode::kInvalidArgument,
                "controller: lcp_budget_fraction = " + std::to_string(c.lcp_budget_fraction) +
                    " must be in (0, 1] (a share of dt_s)");
  }
  ControllerModel cm;
  cm.integrator_ = c.integrator;
  cm.dt_ = c.dt_s;
  cm.max_jump_m_ = c.max_target_jump_m;
  cm.max_jump_rad_ = c.max_target_jump_rad;
  cm.rotation_tolerance_ = c.rotation_tolerance;
  cm.max_speed_m_s_ = c.max_target_speed_m_s;
  cm.max_rate_rad_s_ = c.max_target_rate_rad_s;
  cm.max_first_m_ = c.max_first_target_distance_m;
  cm.max_first_rad_ = c.max_first_target_distance_rad;
  cm.joint_limits_ = c.joint_limits;
  if (!(c.limit_margin >= 0.0) || !std::isfinite(c.limit_margin)) {
    return fail(StatusCode::kInvalidArgument, "controller: limit_margin must be finite and >= 0");
  }
  cm.limit_margin_ = c.limit_margin;
  auto lcp = contact::LcpModel::create(c.lcp);
  if (!lcp) return fail(lcp.error().withContext("controller: lcp"));
  cm.lcp_ = *lcp;
  cm.max_rows_ = c.joint_limits ? maxJointLimitRows(model, c.limit_margin) : 0;
  if (auto b = budgetConstraintSolve(c, cm.max_rows_, cm.lcp_, cm.lcp_worst_ns_); !b) {
    return fail(b.error());
  }
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const ControlPointConfig& p = c.points[i];
    if (p.name.empty()) {
      return fail(StatusCode::kInvalidArgument,
                  "controller: control point " + std::to_string(i) + " has no name");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (c.points[j].name == p.name) {
        return fail(StatusCode::kInvalidArgument,
                    "controller: control point name '" + p.name + "' is used twice");
      }
    }
    const auto f = model.findFrame(p.frame);
    if (!f) {
      return fail(StatusCode::kInvalidArgument, "control point '" + p.name + "': frame '" +
                                                    p.frame + "' is not in model '" + model.name +
                                                    "'");
    }
    if (auto g = validateGains(p); !g) return fail(g.error());
    cm.frame_[i] = *f;
    cm.K_[i] = p.stiffness;
    cm.B_[i] = p.damping;
    cm.names_.push_back(p.name);
    // the chain: every joint from the frame's body up to the root
    std::array<bool, kMaxDof> on{};
    for (std::size_t b = model.frames[*f].body; b != 0; b = model.parent[b]) {
      const int nvj = sim::jointNv(model.joint_type[b]);
      for (int k = 0; k < nvj; ++k) on[static_cast<std::size_t>(model.idx_v[b] + k)] = true;
    }
    for (int k = 0; k < model.nv; ++k) {
      if (on[static_cast<std::size_t>(k)]) (void)cm.chain_[i].push_back(k);  // nv <= kMaxDof
    }
  }
  cm.count_ = c.points.size();
  for (std::size_t k = 0; k < c.wrench_ports.size(); ++k) {
    const WrenchPortConfig& w = c.wrench_ports[k];
    if (w.name.empty()) {
      return fail(StatusCode::kInvalidArgument,
                  "controller: wrench port " + std::to_string(k) + " has no name");
    }
    for (std::size_t j = 0; j < k; ++j) {
      if (c.wrench_ports[j].name == w.name) {
        return fail(StatusCode::kInvalidArgument,
                    "controller: wrench port name '" + w.name + "' is used twice");
      }
    }
    const auto f = model.findFrame(w.frame);
    if (!f) {
      return fail(StatusCode::kInvalidArgument, "wrench port '" + w.name + "': frame '" + w.frame +
                                                    "' is not in model '" + model.name + "'");
    }
    cm.wrench_frame_[k] = *f;
    cm.wrench_names_.push_back(w.name);
  }
  cm.wrench_count_ = c.wrench_ports.size();
  cm.internal_enabled_ = c.internal.enabled;
  cm.internal_ = c.internal;
  if (c.internal.enabled) {
    if (auto r = resolveInternal(model, c, cm.names_, cm.rest_q_, cm.rest_k_, cm.project_mask_);
        !r) {
      return fail(r.error());
    }
  } else {
    cm.rest_q_ = model.neutral();
    cm.rest_k_.setZero(model.nv);
  }
  return cm;
}

std::optional<std::size_t> ControllerModel::findPoint(std::string_view n) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (names_[i] == n) return i;
  }
  return std::nullopt;
}

std::optional<std::size_t> ControllerModel::findWrenchPort(std::string_view n) const noexcept {
  for (std::size_t i = 0; i < wrench_count_; ++i) {
    if (wrench_names_[i] == n) return i;
  }
  return std::nullopt;
}

ControllerData::ControllerData(const sim::Model& model, const sim::DynamicsModel& dyn_model,
                               const ControllerModel& cm)
    : kin(model),
      dyn(model, dyn_model),
      integ(model),
      lcp(static_cast<int>(kMaxConstraintRows)),
      AAt_ldlt(static_cast<Eigen::Index>(6 * kMaxControlPoints)) {
  for (std::size_t i = 0; i < kMaxControlPoints; ++i) {
    J[i].setZero(6, model.nv);
    Jg[i].setZero(6, model.nv);
    BJ[i].setZero(6, model.nv);
    Jw[i].setZero(6, model.nv);
  }
  H.setZero(model.nv, model.nv);
  M.setZero(model.nv, model.nv);
  r.setZero(model.nv);
  q_next.setZero(model.nq);
  rows.clear(model.nv);
  tau_c.setZero(model.nv);
  tau_int.setZero(model.nv);
  qdot_saved.setZero(model.nv);
  lambda.resize(0);
  lambda_prev.resize(0);
  lambda_rows = 0;
  rhs.setZero(model.nv);
  qdot.setZero(model.nv);
  Ba_inv = dyn.ldlt_damping.solve(sim::TangentMatrix::Identity(model.nv, model.nv));
  internal.gradient.setZero(model.nv);
  internal.projected.setZero(model.nv);
  internal.torque.setZero(model.nv);
  internal.qdot.setZero(model.nv);
  const TankConfig& t = cm.internal().tank;
  internal.tank.energy_j = t.initial_j;
  internal.tank.min_j = t.min_j;
  internal.tank.max_j = t.max_j;
  A.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints), model.nv);
  AAt.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints),
              6 * static_cast<Eigen::Index>(kMaxControlPoints));
  y.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints));
}

namespace {

Status refuse(ControllerData& cd, ControllerFault bit, std::int64_t now_ns,
              const char* why) noexcept {
  cd.faults.raise(bit, now_ns);
  ++cd.refused_targets;
  return {StatusCode::kInvalidArgument, why};
}

}  // namespace

// Every bound is tested as !(x <= bound): a NaN that slipped through fails it.
Status setTarget(const ControllerModel& cm, ControllerData& cd, std::size_t point, const Target& t,
                 std::int64_t now_ns) noexcept {
  if (point >= cm.pointCount()) return {StatusCode::kOutOfRange, "no such control point"};
  if (!t.pose.R.allFinite() || !t.pose.p.allFinite() || !t.twist.allFinite()) {
    return refuse(cd, kFaultNonFiniteTarget, now_ns,
                  "target is not finite: the last valid one is held");
  }
  // a zero or scaled matrix has no log (NaN error) or pulls with a wrong one
  const double orthonormality = (t.pose.R.transpose() * t.pose.R - sim::Mat3::Identity()).norm();
  if (!(orthonormality <= cm.rotationTolerance()) || !(t.pose.R.determinant() > 0.0)) {
    return refuse(cd, kFaultTargetNotRotation, now_ns,
                  "target rotation is not orthonormal with det +1: the last valid one is held");
  }
  if (!(t.twist.head<3>().norm() <= cm.maxTargetSpeed()) ||
      !(t.twist.tail<3>().norm() <= cm.maxTargetRate())) {
    return refuse(cd, kFaultTargetTwist, now_ns,
                  "target twist is faster than the configured bound: the last valid one is held");
  }
  if (cd.has_target[point]) {
    const Target& last = cd.target[point];
    const double jump_m = (t.pose.p - last.pose.p).norm();
    const double jump_rad = sim::logSo3(t.pose.R * last.pose.R.transpose()).norm();
    if (!(jump_m <= cm.maxJumpM()) || !(jump_rad <= cm.maxJumpRad())) {
      return refuse(cd, kFaultTargetJump, now_ns,
                    "target jumps beyond the configured bound: the last valid one is held");
    }
  } else {
    cd.first_pending[point] = true;  // checked against the frame at the next step
  }
  cd.target[point] = t;
  cd.has_target[point] = true;
  return Status::ok();
}

void clearTarget(ControllerData& cd, std::size_t point) noexcept {
  if (point < kMaxControlPoints) {
    cd.has_target[point] = false;
    cd.first_pending[point] = false;
  }
}

Status setPortWrench(const ControllerModel& cm, ControllerData& cd, std::size_t port,
                     const Vec6& wrench, std::int64_t now_ns) noexcept {
  if (port >= cm.wrenchPortCount()) return {StatusCode::kOutOfRange, "no such wrench port"};
  if (!wrench.allFinite()) {
    cd.port_wrench[port].setZero();
    cd.faults.raise(kFaultNonFiniteWrench, now_ns);
    ++cd.refused_wrenches;
    return {StatusCode::kInvalidArgument, "port wrench is not finite: the port is set to zero"};
  }
  cd.port_wrench[port] = wrench;
  return Status::ok();
}

namespace {

// What a step that fails outputs: no motion and no force.
void zeroOutputs(const sim::Model& model, const ControllerModel& cm, ControllerData& cd) noexcept {
  cd.qdot.setZero(model.nv);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    cd.wrench[i].setZero();
    cd.velocity[i].setZero();
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) cd.port_velocity[k].setZero();
}

// The first targets set since the last step, against the frames' poses at q (FK
// done): one too far is dropped before it pulls. A frame that is not finite
// (q is not) leaves the check for a step that can make it.
void checkFirstTargets(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                       std::int64_t now_ns) noexcept {
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.first_pending[i]) continue;
    const Se3 x = sim::framePlacement(model, cd.kin, cm.frame(i));
    if (!x.p.allFinite() || !x.R.allFinite()) continue;
    cd.first_pending[i] = false;
    if (!cd.has_target[i]) continue;
    const Vec6 e = poseError(x, cd.target[i].pose);
    if (!(e.head<3>().norm() <= cm.maxFirstTargetM()) ||
        !(e.tail<3>().norm() <= cm.maxFirstTargetRad())) {
      cd.has_target[i] = false;
      cd.faults.raise(kFaultFirstTargetFar, now_ns);
      ++cd.refused_targets;
    }
  }
}

// Eq. 10 at q without latching: a failure zeroes the outputs and is returned.
Status evaluateVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                        const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                        std::int64_t now_ns) noexcept {
  cd.H = dyn.dampingMatrix();
  if (dyn.gravity()) {
    sim::computeGeneralizedGravity(model, cd.kin, q, cd.dyn.G);  // runs FK too
    cd.rhs = -cd.dyn.G;
  } else {
    sim::forwardKinematics(model, cd.kin, q);
    cd.rhs.setZero(model.nv);
  }
  checkFirstTargets(model, cm, cd, now_ns);
  cd.rhs += cd.tau_c;
  cd.rhs += cd.tau_int;
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    sim::computeFrameJacobian(model, cd.kin, cm.wrenchFrame(k), cd.Jw[k]);
    cd.rhs.noalias() += cd.Jw[k].transpose() * cd.port_wrench[k];
  }
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) {
      cd.error[i].setZero();
      cd.energy_j[i] = 0.0;
      continue;
    }
    const Se3 x = sim::framePlacement(model, cd.kin, cm.frame(i));
    sim::computeFrameJacobian(model, cd.kin, cm.frame(i), cd.J[i]);
    const Target& t = cd.target[i];
    cd.error[i] = poseError(x, t.pose);
    cd.energy_j[i] = springEnergy(cm.stiffness(i), cd.error[i]);
    const Vec6 u = cm.stiffness(i) * cd.error[i] + cm.damping(i) * t.twist;
    // Jᵀ B_c J and Jᵀ u on the chain's columns only (J is zero elsewhere)
    const auto& ch = cm.chain(i);
    const auto m = static_cast<Eigen::Index>(ch.size());
    cd.Jg[i].resize(6, m);
    for (Eigen::Index a = 0; a < m; ++a)
      cd.Jg[i].col(a) = cd.J[i].col(ch[static_cast<std::size_t>(a)]);
    cd.BJ[i].resize(6, m);
    cd.BJ[i].noalias() = cm.damping(i) * cd.Jg[i];
    cd.M.resize(m, m);
    cd.M.noalias() = cd.Jg[i].transpose() * cd.BJ[i];
    cd.r.resize(m);
    cd.r.noalias() = cd.Jg[i].transpose() * u;
    for (Eigen::Index b = 0; b < m; ++b) {
      const int cb = ch[static_cast<std::size_t>(b)];
      for (Eigen::Index a = 0; a < m; ++a) cd.H(ch[static_cast<std::size_t>(a)], cb) += cd.M(a, b);
      cd.rhs[cb] += cd.r[b];
    }
  }
  const Status s = sim::solveSpd(cd.dyn, cd.H, cd.rhs, cd.qdot);
  if (!s.isOk()) {
    zeroOutputs(model, cm, cd);
    return s;
  }
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) {
      cd.velocity[i].setZero();
      cd.wrench[i].setZero();
      continue;
    }
    cd.velocity[i].noalias() = cd.J[i] * cd.qdot;
    cd.wrench[i] =
        cm.stiffness(i) * cd.error[i] + cm.damping(i) * (cd.target[i].twist - cd.velocity[i]);
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    cd.port_velocity[k].noalias() = cd.Jw[k] * cd.qdot;
  }
  return Status::ok();
}

}  // namespace

Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                       std::int64_t now_ns) noexcept {
  if (!q.allFinite()) {  // as in controllerStep: FK would read a NaN quaternion as identity
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    zeroOutputs(model, cm, cd);
    return {StatusCode::kInvalidArgument, "q is not finite"};
  }
  const Status s = evaluateVelocity(model, dyn, cm, cd, q, now_ns);
  if (!s.isOk()) cd.faults.raise(kFaultSolve, now_ns);
  return s;
}

Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd,
                       const sim::ConfigVector& q) noexcept {
  return computeVelocity(model, dyn, cm, cd, q, 0);
}

namespace {

// The point velocities and spring wrenches for the final q̇ of the step.
void updatePointOutputs(const ControllerModel& cm, ControllerData& cd) noexcept {
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) continue;
    cd.velocity[i].noalias() = cd.J[i] * cd.qdot;
    cd.wrench[i] =
        cm.stiffness(i) * cd.error[i] + cm.damping(i) * (cd.target[i].twist - cd.velocity[i]);
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    cd.port_velocity[k].noalias() = cd.Jw[k] * cd.qdot;
  }
}

// Γ_int = −α Πᵀ ∂Uᵀ at q (FK and the point Jacobians are at q, H is factored),
// scaled by the safeguard; adds its velocity to cd.qdot and holds it in tau_int.
void solveInternal(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                   const sim::ConfigVector& q) noexcept {
  InternalState& st = cd.internal;
  const InternalConfig& in = cm.internal();
  // ∂U/∂q: rest posture (exact for revolute/prismatic and isotropic SO(3) blocks)
  sim::difference(model, cm.restPosture(), q, st.qdot);  // st.qdot as scratch: q ⊖ q_rest
  st.gradient = cm.restStiffness().cwiseProduct(st.qdot);
  st.potential_j = 0.5 * st.qdot.dot(st.gradient);
  if (in.gradient != nullptr) {
    st.projected.setZero(model.nv);
    in.gradient(model, q, st.projected, in.user);
    st.gradient += st.projected;
  }
  // the projection of eq. 14 onto Ker(J_P B_a⁻¹), J_P the stacked port Jacobians
  Eigen::Index rows = 0;
  if (in.projection != InternalProjection::kNone) {
    for (std::size_t i = 0; i < cm.pointCount(); ++i) {
      if (!cm.projectsOn(i) || !cd.has_target[i]) continue;
      cd.A.middleRows(rows, 6).noalias() = cd.J[i] * cd.Ba_inv;
      rows += 6;
    }
  }
  if (rows > 0) {
    const auto A = cd.A.topRows(rows);
    cd.AAt.resize(rows, rows);
    cd.AAt.noalias() = A * A.transpose();
    cd.AAt.diagonal().array() += in.projection_damping;
    cd.AAt_ldlt.compute(cd.AAt);
    cd.y.resize(rows);
    cd.y.noalias() = A * st.gradient;
    cd.y = cd.AAt_ldlt.solve(cd.y);
    st.projected = st.gradient;
    st.projected.noalias() -= A.transpose() * cd.y;
  } else {
    st.projected = st.gradient;
  }
  const double gnorm = st.gradient.norm();
  st.projection_residual = gnorm > 1e-300 ? (st.projected - st.gradient).norm() / gnorm : 0.0;
  st.self_projective = st.projection_residual <= in.self_projective_tolerance;
  st.torque = -in.alpha * st.projected;
  st.qdot = cd.dyn.ldlt.solve(st.torque);
  // the safeguard
  double s = 1.0;
  if (in.safeguard == InternalSafeguard::kTank) {
    s = st.tank.affordableScale(st.torque.dot(cd.qdot), st.torque.dot(st.qdot), cm.dt());
  } else if (in.safeguard == InternalSafeguard::kSelfProjectiveOnly && !st.self_projective) {
    s = 0.0;
  }
  if (!std::isfinite(s) || !st.torque.allFinite()) s = 0.0;
  if (s <= 0.0) ++st.dropped_steps;
  st.scale = s;
  st.torque *= s;
  st.qdot *= s;
  cd.tau_int = st.torque;
  cd.qdot += st.qdot;
}

// The warm start of this step's λ: each row takes the last step's λ of the row
// with the same key (the same limit of the same joint), a new row starts at 0.
// Keys are ascending on both sides (addJointLimitRows' order), so one merge
// pass; rows out of order only lose their warm start, never take another's.
void warmStart(ControllerData& cd, int m) noexcept {
  const int p = cd.lambda_rows;
  cd.lambda_prev = cd.lambda;
  cd.lambda.setZero(m);
  int j = 0;
  for (int k = 0; k < m; ++k) {
    const std::uint32_t key = cd.rows.key[static_cast<std::size_t>(k)];
    while (j < p && cd.lambda_key[static_cast<std::size_t>(j)] < key) ++j;
    if (j < p && cd.lambda_key[static_cast<std::size_t>(j)] == key)
      cd.lambda[k] = cd.lambda_prev[j];
  }
}

void rememberRows(ControllerData& cd, int m) noexcept {
  for (int k = 0; k < m; ++k) {
    cd.lambda_key[static_cast<std::size_t>(k)] = cd.rows.key[static_cast<std::size_t>(k)];
  }
  cd.lambda_rows = m;
}

// λ for this step: the LCP on the Delassus operator of the rows active at q, with
// the velocity computed so far (held torques included); adds H⁻¹J_cᵀλ to q̇.
// PGS first; if it stops at its cap above accept_residual, Lemke from scratch
// (counted, kFaultLcpNotConverged latched with PGS's residual in the data). If
// that is still not accepted the step fails: a λ that far from a solution lets
// a limit be crossed or pushes where no row asked, and the constraint torque
// reaches the operator through q̇ and the point wrenches, so no force is safer
// than a wrong one; the caller sees a non-OK step and holds, or goes to its
// safe state. A fallback that is accepted is as good as a converged PGS: OK.
Status solveConstraints(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                        const sim::ConfigVector& q, std::int64_t now_ns) noexcept {
  cd.rows.clear(model.nv);
  if (cm.jointLimits()) addJointLimitRows(model, q, cm.limitMargin(), cd.rows);
  const int m = cd.rows.rows;
  if (m == 0) {
    cd.lambda.resize(0);
    cd.lambda_rows = 0;
    cd.lcp_result = {contact::LcpStatus::kConverged, 0, 0.0};
    cd.lcp_pgs_result = cd.lcp_result;
    return Status::ok();
  }
  const auto Jc = cd.rows.J.topRows(m);
  cd.X.noalias() = cd.dyn.ldlt.solve(Jc.transpose());
  cd.W.noalias() = Jc * cd.X;
  cd.b.noalias() = Jc * cd.qdot;
  cd.b += cd.rows.gap.head(m) / cm.dt();
  warmStart(cd, m);
  cd.lcp_pgs_result = contact::solvePgs(cm.lcp(), cd.lcp, cd.W, cd.b, cd.lambda);
  cd.lcp_result = cd.lcp_pgs_result;
  rememberRows(cd, m);
  if (cd.lcp_result.status == contact::LcpStatus::kIterationCap) ++cd.lcp_iteration_caps;
  if (cd.lcp_result.status == contact::LcpStatus::kInvalidInput) {
    cd.lambda.setZero(m);
    ++cd.lcp_failures;
    cd.faults.raise(kFaultLcpFailed, now_ns);
    return {StatusCode::kInvalidArgument, "constraint LCP input is not finite: step not taken"};
  }
  if (!cm.lcp().accepts(cd.lcp_result)) {
    ++cd.lcp_fallbacks;
    cd.lcp_fallback_residual = cd.lcp_result.residual;
    cd.lcp_worst_fallback_residual =
        std::max(cd.lcp_worst_fallback_residual, cd.lcp_result.residual);
    cd.faults.raise(kFaultLcpNotConverged, now_ns);
    cd.lambda_prev = cd.lambda;  // PGS's best: the next warm start if Lemke fails too
    cd.lcp_result = contact::solveLemke(cm.lcp(), cd.lcp, cd.W, cd.b, cd.lambda);
    if (!cm.lcp().accepts(cd.lcp_result)) {
      cd.lambda = cd.lambda_prev;
      ++cd.lcp_failures;
      cd.faults.raise(kFaultLcpFailed, now_ns);
      return {StatusCode::kOutOfRange,
              "constraint LCP not solved within accept_residual (PGS, then Lemke): step not taken"};
    }
  }
  cd.tau_c.noalias() = Jc.transpose() * cd.lambda;
  cd.qdot.noalias() += cd.X * cd.lambda;
  return Status::ok();
}

// The ledger at the state the step starts from, with its final q̇.
void bookEnergy(const sim::Model& model, const sim::DynamicsModel& dyn, const ControllerModel& cm,
                ControllerData& cd) noexcept {
  EnergyLedger& L = cd.ledger;
  const double dt = cm.dt();
  double storage = dyn.gravity() ? sim::gravityPotential(model, cd.kin) : 0.0;
  double external = 0.0;
  double dissipated = cd.qdot.dot(dyn.dampingMatrix() * cd.qdot);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.has_target[i]) {
      L.points[i].add(0.0, dt);
      cd.booked_has_target[i] = false;
      continue;
    }
    storage += cd.energy_j[i];
    // the work the target's motion did on the spring since the last step
    double p = 0.0;
    if (cd.booked_has_target[i]) {
      const Target& a = cd.booked_target[i];
      const Target& b = cd.target[i];
      Vec6 delta;
      delta.head<3>() = b.pose.p - a.pose.p;
      delta.tail<3>() = sim::logSo3(b.pose.R * a.pose.R.transpose());
      const Vec6 f_mid = cd.wrench[i] - 0.5 * (cm.stiffness(i) * delta);
      p = f_mid.dot(delta) / dt;
    }
    cd.booked_target[i] = cd.target[i];
    cd.booked_has_target[i] = true;
    L.points[i].add(p, dt);
    external += p;
    const Vec6 slip = cd.target[i].twist - cd.velocity[i];
    dissipated += slip.dot(cm.damping(i) * slip);
  }
  for (std::size_t k = 0; k < cm.wrenchPortCount(); ++k) {
    const double p = cd.port_wrench[k].dot(cd.port_velocity[k]);
    L.wrenches[k].add(p, dt);
    external += p;
  }
  L.external.add(external, dt);
  const double p_int = cd.tau_int.dot(cd.qdot);
  L.internal.add(p_int, dt);
  L.constraints.add(cd.tau_c.dot(cd.qdot), dt);
  L.gravity.add(dyn.gravity() ? -cd.dyn.G.dot(cd.qdot) : 0.0, dt);
  L.dissipated_j += dissipated * dt;
  if (!L.started) {
    L.initial_storage_j = storage;
    L.started = true;
  }
  L.storage_j = storage;
  if (cm.internalEnabled() && cm.internal().safeguard == InternalSafeguard::kTank) {
    InternalState& st = cd.internal;
    st.tank.book(p_int, dt);
    st.tank.deposit(cm.internal().tank.fill_fraction * cd.qdot.dot(dyn.dampingMatrix() * cd.qdot) *
                    dt);
  }
}

}  // namespace

Status controllerStep(const sim::Model& model, const sim::DynamicsModel& dyn,
                      const ControllerModel& cm, ControllerData& cd, sim::ConfigVector& q,
                      std::int64_t now_ns) noexcept {
  // a NaN in a quaternion would read as the identity rotation: refuse it here
  if (!q.allFinite()) {
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    zeroOutputs(model, cm, cd);
    return {StatusCode::kInvalidArgument, "q is not finite: the step was not taken"};
  }
  // 1. eq. 10 at q without the held torques: q̇₀, the point Jacobians, H factored
  cd.tau_c.setZero(model.nv);
  cd.tau_int.setZero(model.nv);
  if (const Status s = evaluateVelocity(model, dyn, cm, cd, q, now_ns); !s.isOk()) {
    cd.faults.raise(kFaultSolve, now_ns);  // q̇ = 0, no force: hold still, say why
    return s;
  }
  // 2. the internal task, then the constraints (which see its velocity)
  if (cm.internalEnabled()) solveInternal(model, cm, cd, q);
  if (const Status s = solveConstraints(model, cm, cd, q, now_ns); !s.isOk()) {
    zeroOutputs(model, cm, cd);
    return s;
  }
  updatePointOutputs(cm, cd);
  // booked before moving: the RKMK stages overwrite the kinematics and G it
  // reads. A step that fails below has been booked with a q̇ it did not apply.
  bookEnergy(model, dyn, cm, cd);
  // 3. move
  sim::ConfigVector& next = cd.q_next;
  Status stage = Status::ok();
  if (cm.integrator() == sim::IntegratorKind::kLieEuler) {
    sim::integrate(model, q, cd.qdot, cm.dt(), next);
  } else {
    // the stages evaluate the field with tau_c and tau_int held; the reports of
    // the step stay those at q
    const std::array<Vec6, kMaxControlPoints> err = cd.error, wr = cd.wrench, vel = cd.velocity;
    const std::array<double, kMaxControlPoints> en = cd.energy_j;
    const std::array<Vec6, kMaxControlPoints> pv = cd.port_velocity;
    cd.qdot_saved = cd.qdot;
    auto field = [&](const sim::ConfigVector& x, sim::TangentVector& xdot) noexcept {
      const Status s = evaluateVelocity(model, dyn, cm, cd, x, now_ns);
      if (!s.isOk() && stage.isOk()) stage = s;
      xdot = cd.qdot;
    };
    sim::integratorStep(model, cm.integrator(), cd.integ, field, q, cm.dt(), next);
    cd.error = err;
    cd.wrench = wr;
    cd.velocity = vel;
    cd.energy_j = en;
    cd.port_velocity = pv;
    cd.qdot = cd.qdot_saved;
  }
  if (!stage.isOk()) {
    cd.faults.raise(kFaultSolve, now_ns);
    zeroOutputs(model, cm, cd);
    return stage;
  }
  if (!next.allFinite()) {
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    zeroOutputs(model, cm, cd);
    return {StatusCode::kInvalidArgument, "the step gave a non-finite configuration: not taken"};
  }
  q = next;
  ++cd.steps;
  return Status::ok();
}

double totalSpringEnergy(const ControllerModel& cm, const ControllerData& cd) noexcept {
  double e = 0.0;
  for (std::size_t i = 0; i < cm.pointCount(); ++i) e += cd.energy_j[i];
  return e;
}

}  // namespace hc::control
