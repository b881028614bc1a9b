#include "hc/control/controller.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

// Setup: the checks of a ControllerConfig against the model, the resolved
// ControllerModel, and ControllerData sized for it. Allocates and reports in
// strings; nothing here runs in the cycle.

namespace hc::control {

namespace {

bool finiteNonNegative(double x) { return std::isfinite(x) && x >= 0.0; }
bool finitePositive(double x) { return std::isfinite(x) && x > 0.0; }

std::string microseconds(double ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f us", ns * 1e-3);
  return buf;
}

// The worst case of the constraint solve against its share of the cycle (the
// rule in contact/lcp.hpp): PGS at its cap on the most rows a step can have,
// then Lemke at its cap on those without friction (`lemke_rows`). kAutoPivots becomes the most
// pivots that fit.
Expected<void> budgetConstraintSolve(const ControllerConfig& c, int rows, int lemke_rows,
                                     contact::LcpModel& lcp, double& worst_ns) {
  worst_ns = 0.0;
  if (rows == 0) return {};
  const double budget_ns = c.lcp_budget_fraction * c.dt_s * 1e9;
  const double pgs_ns = contact::pgsWorstCaseNs(lcp, rows);
  const std::string where =
      "controller: the constraint solve of up to " + std::to_string(rows) +
      " rows (joint limits and contacts) must fit lcp_budget_fraction x dt_s = " +
      microseconds(budget_ns) + "; ";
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
  const double pivot_ns =
      contact::lemkeWorstCaseNs(contact::LcpModel::create(one).value(), lemke_rows);
  const auto fit = static_cast<long>((budget_ns - pgs_ns) / pivot_ns);
  if (c.lcp.max_pivots == contact::kAutoPivots) {
    const long cap = std::min<long>(fit, lcp.maxPivots(lemke_rows));
    if (cap < lemke_rows + 1) {
      return fail(StatusCode::kInvalidArgument,
                  where + "after " + std::to_string(lcp.maxIterations()) + " PGS sweeps (" +
                      microseconds(pgs_ns) + ") only " + std::to_string(std::max(0L, fit)) +
                      " Lemke pivots fit, the fallback needs at least " +
                      std::to_string(lemke_rows + 1) +
                      ": lower lcp.max_iterations, raise lcp_budget_fraction, or use a "
                      "longer dt_s");
    }
    contact::LcpConfig resolved = c.lcp;
    resolved.max_pivots = static_cast<int>(cap);
    lcp = contact::LcpModel::create(resolved).value();
  } else if (lcp.maxPivots(lemke_rows) > fit) {
    return fail(
        StatusCode::kInvalidArgument,
        where + "lcp.max_pivots = " + std::to_string(c.lcp.max_pivots) + " Lemke pivots after " +
            std::to_string(lcp.maxIterations()) + " PGS sweeps may take " +
            microseconds(pgs_ns + contact::lemkeWorstCaseNs(lcp, lemke_rows)) + ": at most " +
            std::to_string(std::max(0L, fit)) + " pivots fit (or lower lcp.max_iterations)");
  }
  worst_ns = pgs_ns + contact::lemkeWorstCaseNs(lcp, lemke_rows);
  return {};
}

}  // namespace

// The collision world of ContactConfig, and its row budget.
Expected<void> ControllerModel::setupContacts(const sim::Model& model, const ContactConfig& c,
                                              ControllerModel& cm) {
  if (c.max_rows < 1 || c.max_rows > static_cast<int>(kMaxContacts)) {
    return fail(StatusCode::kInvalidArgument, "controller: contacts.max_rows must be in [1, " +
                                                  std::to_string(kMaxContacts) + "], got " +
                                                  std::to_string(c.max_rows));
  }
  if (!(c.bias_fraction > 0.0 && c.bias_fraction <= 1.0)) {
    return fail(StatusCode::kInvalidArgument,
                "controller: contacts.bias_fraction must be in (0, 1], got " +
                    std::to_string(c.bias_fraction));
  }
  auto world = contact::CollisionWorld::create(model, c.environment, c.collision);
  if (!world) return fail(world.error().withContext("controller: contacts"));
  cm.world_ = std::make_shared<const contact::CollisionWorld>(std::move(*world));
  cm.environment_count_ = c.environment.size();
  cm.max_contact_rows_ = c.max_rows;
  cm.contact_bias_ = c.bias_fraction;
  if (c.friction.enabled && !(c.friction.mu >= 0.0 && std::isfinite(c.friction.mu))) {
    return fail(StatusCode::kInvalidArgument,
                "controller: contacts.friction.mu must be finite and >= 0, got " +
                    std::to_string(c.friction.mu));
  }
  if (c.friction.enabled &&
      !(c.friction.accept_residual > 0.0 && std::isfinite(c.friction.accept_residual))) {
    return fail(StatusCode::kInvalidArgument,
                "controller: contacts.friction.accept_residual must be finite and > 0");
  }
  cm.friction_accept_ = c.friction.accept_residual;
  cm.friction_ = c.friction.enabled;
  cm.mu_ = c.friction.enabled ? c.friction.mu : 0.0;
  return {};
}

namespace {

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
  if (!(in.gate_hysteresis >= 1.0) || !std::isfinite(in.gate_hysteresis)) {
    return bad("gate_hysteresis must be finite and >= 1");
  }
  if (!(in.gate_rate_per_s > 0.0) || !std::isfinite(in.gate_rate_per_s)) {
    return bad("gate_rate_per_s must be finite and > 0");
  }
  if (in.enabled && in.safeguard == InternalSafeguard::kSelfProjectiveOnly &&
      in.gradient != nullptr && in.potential == nullptr) {
    return bad(
        "potential: the self-projective gate books s·α·U and needs the user potential's "
        "value with its gradient");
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
  int lemke_rows = cm.max_rows_;  // Lemke never sees friction rows
  if (c.contacts.enabled) {
    if (auto w = setupContacts(model, c.contacts, cm); !w) return fail(w.error());
    const int per_point = cm.friction_ ? 3 : 1;
    constexpr int kCap = static_cast<int>(kMaxConstraintRows);
    lemke_rows = std::min(cm.max_rows_ + cm.max_contact_rows_, kCap);
    cm.max_rows_ = std::min(cm.max_rows_ + per_point * cm.max_contact_rows_, kCap);
  }
  if (auto b = budgetConstraintSolve(c, cm.max_rows_, lemke_rows, cm.lcp_, cm.lcp_worst_ns_); !b) {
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

std::optional<std::size_t> ControllerModel::findEnvironmentObject(
    std::string_view n) const noexcept {
  for (std::size_t e = 0; e < environment_count_; ++e) {
    if (world_->name(world_->environmentObject(e)) == n) return e;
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
  // the gate starts closed: s(0)·α·U(0) = 0, every rise is paid
  if (cm.internal().safeguard == InternalSafeguard::kSelfProjectiveOnly) internal.scale = 0.0;
  A.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints), model.nv);
  Jp.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints), model.nv);
  AAt.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints),
              6 * static_cast<Eigen::Index>(kMaxControlPoints));
  y.setZero(6 * static_cast<Eigen::Index>(kMaxControlPoints));
  if (const contact::CollisionWorld* w = cm.collisionWorld()) {
    collision = std::make_unique<contact::CollisionData>(*w);
  }
  for (Vec6& twist : environment_twist) twist.setZero();
}

}  // namespace hc::control
