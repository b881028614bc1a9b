#include "hc/control/controller.hpp"

#include <cmath>
#include <utility>

namespace hc::control {

Expected<ControllerModel> ControllerModel::create(const sim::Model& model,
                                                  const ControllerConfig& c) {
  if (c.points.size() > kMaxControlPoints) {
    return fail(StatusCode::kCapacityExceeded, "controller: " + std::to_string(c.points.size()) +
                                                   " control points, at most kMaxControlPoints = " +
                                                   std::to_string(kMaxControlPoints));
  }
  if (!(c.dt_s > 0.0) || !std::isfinite(c.dt_s) || c.dt_s > 0.1) {
    return fail(StatusCode::kInvalidArgument,
                "controller: dt_s = " + std::to_string(c.dt_s) + " must be in (0, 0.1] s");
  }
  if (!(c.max_target_jump_m > 0.0) || !(c.max_target_jump_rad > 0.0)) {
    return fail(StatusCode::kInvalidArgument,
                "controller: max_target_jump_m and max_target_jump_rad must be > 0");
  }
  ControllerModel cm;
  cm.integrator_ = c.integrator;
  cm.dt_ = c.dt_s;
  cm.max_jump_m_ = c.max_target_jump_m;
  cm.max_jump_rad_ = c.max_target_jump_rad;
  cm.joint_limits_ = c.joint_limits;
  if (!(c.limit_margin >= 0.0) || !std::isfinite(c.limit_margin)) {
    return fail(StatusCode::kInvalidArgument, "controller: limit_margin must be finite and >= 0");
  }
  cm.limit_margin_ = c.limit_margin;
  auto lcp = contact::LcpModel::create(c.lcp);
  if (!lcp) return fail(lcp.error().withContext("controller: lcp"));
  cm.lcp_ = *lcp;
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
  }
  cm.count_ = c.points.size();
  return cm;
}

std::optional<std::size_t> ControllerModel::findPoint(std::string_view n) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (names_[i] == n) return i;
  }
  return std::nullopt;
}

ControllerData::ControllerData(const sim::Model& model, const sim::DynamicsModel& dyn_model,
                               const ControllerModel& cm)
    : kin(model), dyn(model, dyn_model), integ(model), lcp(static_cast<int>(kMaxConstraintRows)) {
  for (std::size_t i = 0; i < kMaxControlPoints; ++i) {
    J[i].setZero(6, model.nv);
    BJ[i].setZero(6, model.nv);
  }
  H.setZero(model.nv, model.nv);
  q_next.setZero(model.nq);
  rows.clear(model.nv);
  tau_c.setZero(model.nv);
  lambda.resize(0);
  rhs.setZero(model.nv);
  qdot.setZero(model.nv);
  (void)cm;
}

Status setTarget(const ControllerModel& cm, ControllerData& cd, std::size_t point, const Target& t,
                 std::int64_t now_ns) noexcept {
  if (point >= cm.pointCount()) return {StatusCode::kOutOfRange, "no such control point"};
  if (!t.pose.R.allFinite() || !t.pose.p.allFinite() || !t.twist.allFinite()) {
    cd.faults.raise(kFaultNonFiniteTarget, now_ns);
    ++cd.refused_targets;
    return {StatusCode::kInvalidArgument, "target is not finite: the last valid one is held"};
  }
  if (cd.has_target[point]) {
    const Target& last = cd.target[point];
    const double jump_m = (t.pose.p - last.pose.p).norm();
    const double jump_rad = sim::logSo3(t.pose.R * last.pose.R.transpose()).norm();
    if (jump_m > cm.maxJumpM() || jump_rad > cm.maxJumpRad()) {
      cd.faults.raise(kFaultTargetJump, now_ns);
      ++cd.refused_targets;
      return {StatusCode::kInvalidArgument,
              "target jumps beyond the configured bound: the last valid one is held"};
    }
  }
  cd.target[point] = t;
  cd.has_target[point] = true;
  return Status::ok();
}

void clearTarget(ControllerData& cd, std::size_t point) noexcept {
  if (point < kMaxControlPoints) cd.has_target[point] = false;
}

Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd,
                       const sim::ConfigVector& q) noexcept {
  cd.H = dyn.dampingMatrix();
  if (dyn.gravity()) {
    sim::computeGeneralizedGravity(model, cd.kin, q, cd.dyn.G);  // runs FK too
    cd.rhs = -cd.dyn.G;
  } else {
    sim::forwardKinematics(model, cd.kin, q);
    cd.rhs.setZero(model.nv);
  }
  cd.rhs += cd.tau_c;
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
    cd.BJ[i].noalias() = cm.damping(i) * cd.J[i];
    cd.H.noalias() += cd.J[i].transpose() * cd.BJ[i];
    cd.rhs.noalias() += cd.J[i].transpose() * u;
  }
  const Status s = sim::solveSpd(cd.dyn, cd.H, cd.rhs, cd.qdot);
  if (!s.isOk()) {
    cd.qdot.setZero(model.nv);
    cd.faults.raise(kFaultSolve, 0);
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
  return Status::ok();
}

namespace {
// λ for this step from the state at q: the LCP on the Delassus operator of the
// rows active at q, with the free velocity of eq. 10 (tau_c = 0).
Status solveConstraints(const sim::Model& model, const sim::DynamicsModel& dyn,
                        const ControllerModel& cm, ControllerData& cd,
                        const sim::ConfigVector& q) noexcept {
  cd.tau_c.setZero(model.nv);
  cd.rows.clear(model.nv);
  if (cm.jointLimits()) addJointLimitRows(model, q, cm.limitMargin(), cd.rows);
  const int m = cd.rows.rows;
  if (m == 0) {
    cd.lambda.resize(0);
    cd.lcp_result = {contact::LcpStatus::kConverged, 0, 0.0};
    return Status::ok();
  }
  const Status s = computeVelocity(model, dyn, cm, cd, q);  // q̇_free; H factored in cd.dyn
  if (!s.isOk()) return s;
  const auto Jc = cd.rows.J.topRows(m);
  cd.X.noalias() = cd.dyn.ldlt.solve(Jc.transpose());
  cd.W.noalias() = Jc * cd.X;
  cd.b.noalias() = Jc * cd.qdot;
  cd.b += cd.rows.gap.head(m) / cm.dt();
  if (cd.lambda.size() != m) cd.lambda.setZero(m);  // warm start only on the same rows
  cd.lcp_result = contact::solvePgs(cm.lcp(), cd.lcp, cd.W, cd.b, cd.lambda);
  if (cd.lcp_result.status == contact::LcpStatus::kIterationCap) ++cd.lcp_iteration_caps;
  if (cd.lcp_result.status == contact::LcpStatus::kInvalidInput) {
    return {StatusCode::kInvalidArgument, "constraint LCP input is not finite"};
  }
  cd.tau_c.noalias() = Jc.transpose() * cd.lambda;
  return Status::ok();
}
}  // namespace

Status controllerStep(const sim::Model& model, const sim::DynamicsModel& dyn,
                      const ControllerModel& cm, ControllerData& cd, sim::ConfigVector& q,
                      std::int64_t now_ns) noexcept {
  Status first = solveConstraints(model, dyn, cm, cd, q);
  auto field = [&](const sim::ConfigVector& x, sim::TangentVector& xdot) noexcept {
    const Status s = computeVelocity(model, dyn, cm, cd, x);
    if (!s.isOk() && first.isOk()) first = s;
    xdot = cd.qdot;
  };
  sim::ConfigVector& next = cd.q_next;
  sim::integratorStep(model, cm.integrator(), cd.integ, field, q, cm.dt(), next);
  if (!next.allFinite()) {
    cd.faults.raise(kFaultNonFiniteState, now_ns);
    (void)computeVelocity(model, dyn, cm, cd, q);
    return {StatusCode::kInvalidArgument, "the step gave a non-finite configuration: not taken"};
  }
  q = next;
  ++cd.steps;
  const Status s = computeVelocity(model, dyn, cm, cd, q);  // state at the new q
  if (!first.isOk()) {
    cd.faults.raise(kFaultSolve, now_ns);
    return first;
  }
  return s;
}

double totalSpringEnergy(const ControllerModel& cm, const ControllerData& cd) noexcept {
  double e = 0.0;
  for (std::size_t i = 0; i < cm.pointCount(); ++i) e += cd.energy_j[i];
  return e;
}

}  // namespace hc::control
