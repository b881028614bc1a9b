#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "guides_internal.hpp"

// The cycle: the engagement's tank-gated ramp, each mechanism's first-order
// step on its group, the exact energy booking and the blended targets.
//
// The step. With the end x_v = c at the start, the operator's new target b and
// e = e(c, b), the spring is taken at the step's midpoint (its force
// K (e − ½ J ṡ dt): the implicit midpoint rule, A-stable, and for the linear
// part exact in energy) and the damper at the new velocity, so
//   (B_v + J_vᵀ (D_op + ½ dt K_op) J_v) ṡ = J_vᵀ (K_op e + D_op v_op − w F_cp).
//
// The booking. A first-order step cannot make ½eᵀKe change by exactly the
// work of its own forces (the spring's energy is quadratic, and the rotation's
// error goes through the log), and with the defaults that gap is about 1e-5 J
// per second of motion, above what the ledger is tested to. So each step books
// the exact change of the spring's energy, split between its two ends:
//   operator's end:   E(c, b) − E(c, a) (a: the last booked target), plus the
//                     damper's work on it, dt F_dᵀ v_op;
//   mechanism's end:  E(d', b) − E(c, b) (d': where the mechanism's own motion
//                     took the end) = −dt F_sᵀ J ṡ − numerical; the work
//                     dt (F_s + F_d)ᵀ J ṡ is the out port and ṡᵀB_vṡ dt exactly
//                     (that is what the linear solve says), and `numerical`
//                     is the step's own error, booked with the dissipation;
//   the rest:         E(d, b) − E(d', b), the end moved by the guide's
//                     kinematics, not by ṡ (kinematic_j).
// The balance then closes to rounding and numerical_j says how far the
// first-order step is from exact.

namespace hc::guides {

namespace {

using detail::Mat3;

double springEnergy(const Vec6& k, const Se3& x, const Se3& x_d) noexcept {
  const Vec6 e = control::poseError(x, x_d);
  return 0.5 * e.dot(k.cwiseProduct(e));
}

// x ⊖ y: [p_x − p_y; log(R_x R_yᵀ)]
Vec6 difference(const Se3& x, const Se3& y) noexcept { return control::poseError(y, x); }

bool finiteTarget(const control::Target& t) noexcept {
  return t.pose.R.allFinite() && t.pose.p.allFinite() && t.twist.allFinite();
}

// The engagement the ramps want at t [-]: up from engage_at_s, down from release_at_s.
double wantedEngagement(const GuideConfig& c, double t) noexcept {
  double up = 0.0;
  if (t >= c.engage_at_s) up = c.ramp_s > 0.0 ? std::min(1.0, (t - c.engage_at_s) / c.ramp_s) : 1.0;
  double down = 1.0;
  if (t >= c.release_at_s) {
    down = c.ramp_s > 0.0 ? std::max(0.0, 1.0 - (t - c.release_at_s) / c.ramp_s) : 0.0;
  }
  return std::min(up, down);
}

std::size_t guideOfPoint(const GuideModel& gm, std::size_t point) noexcept {
  for (std::size_t g = 0; g < gm.size(); ++g) {
    if (gm.pointIndex(g) == point) return g;
  }
  return GuideModel::kNoPoint;
}

// The target the aim point of guide g reads this cycle: the aimed point's own
// guide's output if it stepped already, its last one if it steps later, the
// operator's target if it has no guide. nullptr: a static target_point.
const control::Target* aimTarget(const GuideModel& gm, const GuideData& gd, std::size_t g,
                                 std::span<const control::Target> operator_targets,
                                 std::span<const control::Target> cp_targets) noexcept {
  const std::size_t j = gm.aimIndex(g);
  if (j == GuideModel::kNoPoint) return nullptr;
  const std::size_t h = guideOfPoint(gm, j);
  if (h == GuideModel::kNoPoint) return &operator_targets[j];
  return h < g ? &cp_targets[j] : &gd.state[h].last_target;
}

// The chart at the projection of the operator's target.
void place(const GuideModel& gm, std::size_t g, GuideState& st, const Se3& x_op,
           const Vec3& aim) noexcept {
  const GuideConfig& c = gm.config(g);
  const Se3 xp = project(gm, g, x_op, &aim);
  st.s.setZero();
  st.anchor_R = xp.R;
  st.aim = aim;
  switch (c.type) {
    case GuideType::kAxis:
      st.s(0) = (xp.p - c.origin).dot(c.direction);
      break;
    case GuideType::kPlane:
      st.s(0) = (xp.p - c.origin).dot(gm.planeE1(g));
      st.s(1) = (xp.p - c.origin).dot(gm.planeE2(g));
      break;
    case GuideType::kPointAt:
    case GuideType::kCone:
      st.s.head<3>() = xp.p;
      break;
    case GuideType::kPath: {
      double d = 0.0;
      st.s(0) = detail::pathNearest(gm, g, x_op.p, d);
      break;
    }
  }
  st.end = endPose(gm, g, st, st.s);
}

control::Target blend(const control::Target& op, const Se3& end, const Vec6& end_twist,
                      double w) noexcept {
  control::Target t;
  t.pose.p = op.pose.p + w * (end.p - op.pose.p);
  t.pose.R = sim::expSo3(w * sim::logSo3(end.R * op.pose.R.transpose())) * op.pose.R;
  t.twist = (1.0 - w) * op.twist + w * end_twist;
  return t;
}

}  // namespace

Status initialize(const GuideModel& gm, GuideData& gd,
                  std::span<const control::Target> operator_targets) noexcept {
  if (operator_targets.size() != gm.pointCount()) {
    return {StatusCode::kInvalidArgument,
            "guides: operator_targets does not hold one target per control point"};
  }
  for (std::size_t g = 0; g < gm.size(); ++g) {
    const std::size_t a = gm.aimIndex(g);
    if (!finiteTarget(operator_targets[gm.pointIndex(g)]) ||
        (a != GuideModel::kNoPoint && !finiteTarget(operator_targets[a]))) {
      return {StatusCode::kInvalidArgument,
              "guides: an operator target is not finite: not initialized"};
    }
  }
  for (std::size_t g = 0; g < gm.size(); ++g) {
    const GuideConfig& c = gm.config(g);
    const control::Target& op = operator_targets[gm.pointIndex(g)];
    const std::size_t a = gm.aimIndex(g);
    const Vec3 aim =
        detail::aimPoint(gm, g, a == GuideModel::kNoPoint ? nullptr : &operator_targets[a]);
    GuideState& st = gd.state[g];
    st = GuideState{};
    place(gm, g, st, op.pose, aim);
    st.ledger.tank_j = c.tank_initial_j;
    st.ledger.stored_j = springEnergy(gm.operatorStiffness(g), st.end, op.pose);
    st.last_operator = op;
    st.last_target = op;
    detail::measure(gm, g, st.end, st.aim, st.axis_error_rad, st.set_distance_m);
  }
  gd.steps = 0;
  gd.initialized = true;
  return Status::ok();
}

namespace {

// One guide's cycle; the inputs are finite.
void stepGuide(const GuideModel& gm, std::size_t g, GuideState& st, double t,
               const control::Target& op, const Vec6& f_cp, const Vec3& aim_new) noexcept {
  const GuideConfig& c = gm.config(g);
  const double dt = gm.dt();
  const Vec6& K = gm.operatorStiffness(g);
  const Vec6& D = gm.operatorDamping(g);
  const Vec6& B = gm.mechanismDamping(g);
  const int k = gm.dof(g);
  GuideLedger& L = st.ledger;
  const Se3 c_end = st.end;

  // the engagement: its step moves the control point's target by Δw (x_v ⊖ x_op),
  // which does F_cpᵀ Δw (x_v ⊖ x_op) on the control point's spring
  st.engaged = t >= c.engage_at_s && t < c.release_at_s;
  st.waiting_for_tank = false;
  double dw = wantedEngagement(c, t) - st.w;
  if (dw != 0.0) {
    // work(λ) = λ a + λ² b for the step λ dw, b = ½ dw² ΔᵀK_cpΔ >= 0 (convex, 0 at λ = 0)
    const Vec6 delta = difference(c_end, op.pose);
    const double a = dw * f_cp.dot(delta);
    const double b = 0.5 * dw * dw * delta.dot(gm.pointStiffness(g) * delta);
    double work = a + b;
    if (work > L.tank_j) {
      // the largest λ the tank pays: the root of b λ² + a λ = tank, in its stable form
      const double tank = std::max(0.0, L.tank_j);
      const double disc = std::sqrt(std::max(0.0, a * a + 4.0 * b * tank));
      const double root =
          a > 0.0 ? 2.0 * tank / (a + disc) : (b > 0.0 ? (disc - a) / (2.0 * b) : 1.0);
      const double lambda = std::clamp(root, 0.0, 1.0);
      dw *= lambda;
      work = tank;
      st.waiting_for_tank = true;
    }
    L.tank_j -= work;
    if (L.tank_j > c.tank_max_j) {
      L.spilled_j += L.tank_j - c.tank_max_j;
      L.tank_j = c.tank_max_j;
    }
    L.engagement_j += work;
    st.w = std::clamp(st.w + dw, 0.0, 1.0);
  }
  const double w = st.w;

  // the mechanism's first-order step (see the file's comment). The control
  // point's damper B_c acts on the target's twist: the last step's share of it
  // (B_c · the last target twist) is taken out of f_cp and the damper applied at
  // this step's twist, (1 − w) v_op + w J ṡ, with its w J ṡ part implicit
  // (GuideModel::create: delayed, it is an unstable feedback of ṡ)
  const Mat6& Dcp = gm.pointDamping(g);
  const Vec6 f_rest = f_cp - Dcp * st.last_target.twist + (1.0 - w) * (Dcp * op.twist);
  const Mat6 J = jacobian(gm, g, st, st.s);
  const Vec6 e = control::poseError(c_end, op.pose);
  const Vec6 kd = D + 0.5 * dt * K;
  Mat6 A = J.transpose() * (Mat6(kd.asDiagonal()) + (w * w) * Dcp) * J;
  for (int j = 0; j < 6; ++j) A(j, j) += j < k ? B(j) : 1.0;
  const Vec6 rhs = J.transpose() * (K.cwiseProduct(e) + D.cwiseProduct(op.twist) - w * f_rest);
  Vec6 sdot = A.ldlt().solve(rhs);
  for (int j = k; j < 6; ++j) sdot(j) = 0.0;

  Vec6 s_new = st.s + dt * sdot;
  if (c.type == GuideType::kPath) {
    // the phase is clamped to [0, L], its velocity into the clamp cut to what lands on it
    s_new(0) = std::clamp(s_new(0), 0.0, gm.pathLength(g));
    sdot(0) = (s_new(0) - st.s(0)) / dt;
  } else if (c.type == GuideType::kCone) {
    // at the limit the angle's outward rate is removed (θ̇ = ω·m, m = a × z / |a × z|);
    // the angular block of A is isotropic, so this is the constrained solution
    const Vec3 z = c_end.R * c.tool_axis;
    const Vec3 axz = c.direction.cross(z);
    const double theta = detail::angleBetween(z, c.direction);
    if (theta >= c.cone_half_angle_rad - 1e-9 && axz.norm() > 0.0) {
      const Vec3 m = axz.normalized();
      const double out = sdot.tail<3>().dot(m);
      if (out > 0.0) sdot.tail<3>() -= out * m;
    }
    s_new = st.s + dt * sdot;
  }
  const Vec6 v_v = J * sdot;
  // the control point's wrench on the mechanism at this step's twist
  const Vec6 f_cp_now = f_rest + w * (Dcp * v_v);

  // where the mechanism's own motion takes the end (d'), then the kinematics (d)
  Se3 d_mech;
  if (c.type == GuideType::kPointAt || c.type == GuideType::kCone) {
    d_mech.p = s_new.head<3>();
    d_mech.R = sim::expSo3(dt * v_v.tail<3>()) * st.anchor_R;
  } else {
    d_mech = endPose(gm, g, st, s_new);
  }
  Se3 d = d_mech;
  switch (c.type) {
    case GuideType::kPointAt: {
      // re-aimed at the aim point as it is now: its motion and the step's drift
      const Vec3 r = aim_new - d.p;
      if (r.norm() > 0.0) d.R = detail::minimalRotation(d.R * c.tool_axis, r.normalized()) * d.R;
      st.aim = aim_new;
      break;
    }
    case GuideType::kCone: {
      // what the finite step carried beyond the limit is turned back onto it
      const Vec3 z = d.R * c.tool_axis;
      const double theta = detail::angleBetween(z, c.direction);
      if (theta > c.cone_half_angle_rad) {
        d.R = detail::turnTowards(z, c.direction, theta - c.cone_half_angle_rad) * d.R;
      }
      break;
    }
    case GuideType::kPath:
      if (!st.engaged && st.w == 0.0) d.R = op.pose.R;  // held only once engaged
      break;
    default:
      break;
  }
  if (c.type == GuideType::kPointAt || c.type == GuideType::kCone) {
    st.s.head<3>() = d.p;
    st.s.tail<3>().setZero();
  } else {
    st.s = s_new;
  }
  st.anchor_R = c.type == GuideType::kAxis || c.type == GuideType::kPlane ? st.anchor_R : d.R;

  // the ledger (see the file's comment)
  const Vec6 slip = op.twist - v_v;
  const Vec6 f_d = D.cwiseProduct(slip);
  const Vec6 f_s = K.cwiseProduct(e - 0.5 * dt * v_v);
  const double mech = dt * (f_s + f_d - w * f_cp_now).dot(v_v);
  const double damper = dt * slip.dot(f_d);
  const double e_cb = 0.5 * e.dot(K.cwiseProduct(e));
  const double e_mb = springEnergy(K, d_mech, op.pose);
  const double e_db = springEnergy(K, d, op.pose);
  const double numerical = -(e_mb - e_cb) - dt * f_s.dot(v_v);
  L.operator_port_j += (e_cb - L.stored_j) + dt * f_d.dot(op.twist);
  L.out_port_j += dt * w * f_cp_now.dot(v_v);
  L.dissipated_j += mech + damper + numerical;
  L.numerical_j += numerical;
  L.kinematic_j += e_db - e_mb;
  L.stored_j = e_db;
  L.tank_j += mech + damper;
  if (L.tank_j > c.tank_max_j) {
    L.spilled_j += L.tank_j - c.tank_max_j;
    L.tank_j = c.tank_max_j;
  }

  st.end_twist.head<3>() = (d.p - c_end.p) / dt;
  st.end_twist.tail<3>() = sim::logSo3(d.R * c_end.R.transpose()) / dt;
  st.end = d;
  st.operator_wrench = f_s + f_d;
  detail::measure(gm, g, d, st.aim, st.axis_error_rad, st.set_distance_m);
  st.last_operator = op;
  st.last_target = blend(op, d, st.end_twist, w);
}

}  // namespace

Status step(const GuideModel& gm, GuideData& gd, double t_s,
            std::span<const control::Target> operator_targets, std::span<const Vec6> cp_wrench,
            std::span<control::Target> cp_targets) noexcept {
  if (!gd.initialized) return {StatusCode::kNotReady, "guides: step before initialize"};
  const std::size_t n = gm.pointCount();
  if (operator_targets.size() != n || cp_wrench.size() != n || cp_targets.size() != n) {
    return {StatusCode::kInvalidArgument,
            "guides: the spans do not hold one entry per control point"};
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (guideOfPoint(gm, i) == GuideModel::kNoPoint) cp_targets[i] = operator_targets[i];
  }
  Status result = Status::ok();
  if (!std::isfinite(t_s)) {
    result = {StatusCode::kInvalidArgument, "guides: the scene time is not finite: targets held"};
  }
  for (std::size_t g = 0; g < gm.size(); ++g) {
    const std::size_t i = gm.pointIndex(g);
    GuideState& st = gd.state[g];
    const control::Target* aim_t = aimTarget(gm, gd, g, operator_targets, cp_targets);
    Status refused = Status::ok();
    if (!std::isfinite(t_s)) {
      refused = result;
    } else if (!finiteTarget(operator_targets[i])) {
      refused = {StatusCode::kInvalidArgument,
                 "guides: an operator target is not finite: its guide holds its state"};
    } else if (!cp_wrench[i].allFinite()) {
      refused = {StatusCode::kInvalidArgument,
                 "guides: a control point wrench is not finite: its guide holds its state"};
    } else if (aim_t != nullptr && !finiteTarget(*aim_t)) {
      refused = {StatusCode::kInvalidArgument,
                 "guides: a point_at guide's aim point is not finite: the guide holds its state"};
    }
    if (!refused.isOk()) {
      if (result.isOk()) result = refused;
      cp_targets[i] = st.last_target;
      continue;
    }
    stepGuide(gm, g, st, t_s, operator_targets[i], cp_wrench[i], detail::aimPoint(gm, g, aim_t));
    cp_targets[i] = st.last_target;
  }
  ++gd.steps;
  return result;
}

double operatorPortEnergy(const GuideModel& gm, const GuideData& gd,
                          const control::EnergyLedger& ledger) noexcept {
  double e = ledger.external.energy_j;
  for (std::size_t g = 0; g < gm.size(); ++g) {
    e += gd.state[g].ledger.operator_port_j - ledger.points[gm.pointIndex(g)].energy_j;
  }
  return e;
}

}  // namespace hc::guides
