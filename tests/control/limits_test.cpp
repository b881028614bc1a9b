// Joint limits as unilateral constraints (LCP on the Delassus operator): a target
// that pulls a joint past its limit never takes it more than a small tolerance
// beyond; with the limits off the same target does (so the test can fail).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "alloc_guard.hpp"
#include "hc/control/controller.hpp"
#include "hc/control/infeasibility.hpp"
#include "hc/sim/models.hpp"

namespace hc::control {
namespace {

using sim::ConfigVector;
using sim::Model;

struct ElbowCase {
  double worst_below_lower = 0.0;  // how far the elbow went below its lower limit [rad]
  double worst_sphere_excess = 0.0;
  contact::LcpResult last;
  InfeasibleReason hand_reason = InfeasibleReason::kNone;  // the monitor's verdict on r_hand
  bool hand_flagged = false;
};

// the right hand is pulled to where a hyperextended elbow (−0.8 rad) would put it
ElbowCase run(bool limits, sim::IntegratorKind kind) {
  const Model m = sim::loadHumanoid().value();
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  ControllerConfig c;
  c.joint_limits = limits;
  c.integrator = kind;
  c.max_target_jump_m = 5.0;
  // the hand's target is 0.37 m away and turned 1.1 rad on purpose
  c.max_first_target_distance_m = 1.0;
  c.max_first_target_distance_rad = 3.2;
  c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 800.0, 40.0, 20.0, 2.0));
  c.points.push_back(ControlPointConfig::diagonal("pelvis", "pelvis", 5000.0, 500.0, 500.0, 50.0));
  // the upper arm held where it is: only the elbow (and wrist) can bring the hand there
  c.points.push_back(
      ControlPointConfig::diagonal("r_upper_arm", "r_upper_arm", 5000.0, 500.0, 500.0, 50.0));
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  const std::size_t elbow = *m.findJoint("r_elbow");
  const std::size_t shoulder = *m.findJoint("r_shoulder");
  ConfigVector goal = m.neutral();
  goal[m.idx_q[elbow]] = -0.8;  // beyond the lower limit 0
  // and the shoulder turned past its max_angle (2.97 rad) is not asked here; the
  // sphere check below watches every spherical joint anyway
  sim::Data d(m);
  sim::forwardKinematics(m, d, goal);
  for (std::size_t p = 0; p < cm.pointCount(); ++p) {
    Target t;
    t.pose = sim::framePlacement(m, d, cm.frame(p));
    (void)setTarget(cm, *cd, p, t, 0);
  }
  ConfigVector q = m.neutral();
  q[m.idx_q[elbow]] = 0.3;
  ElbowCase out;
  const InfeasibilityConfig icfg;
  InfeasibilityData inf;
  for (int i = 0; i < 3000; ++i) {
    EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, i).isOk());
    updateInfeasibility(icfg, cm, *cd, inf, (i + 1) * 1'000'000LL);
    out.worst_below_lower =
        std::max(out.worst_below_lower, m.limits[elbow].lower - q[m.idx_q[elbow]]);
    for (std::size_t j = 1; j < m.nbodies; ++j) {
      if (m.joint_type[j] != sim::JointType::kSpherical) continue;
      const int iq = m.idx_q[j];
      const double w = std::abs(q[iq + 3]);
      const double theta = 2.0 * std::atan2(q.segment<3>(iq).norm(), w);
      out.worst_sphere_excess =
          std::max(out.worst_sphere_excess, theta - m.limits[j].max_angle_rad);
    }
  }
  (void)shoulder;
  out.last = cd->lcp_result;
  out.hand_flagged = inf.infeasible[0];
  out.hand_reason = inf.reason[0];
  return out;
}

TEST(JointLimits, ElbowNeverPassesItsLimitWhenATargetPullsItThere) {
  for (auto kind : {sim::IntegratorKind::kLieEuler, sim::IntegratorKind::kRkmk4}) {
    const ElbowCase with = run(true, kind);
    EXPECT_LT(with.worst_below_lower, 1e-3) << sim::integratorName(kind);  // stated tolerance
    EXPECT_LT(with.worst_sphere_excess, 1e-3);
    EXPECT_NE(with.last.status, contact::LcpStatus::kInvalidInput);
  }
  const ElbowCase without = run(false, sim::IntegratorKind::kLieEuler);
  EXPECT_GT(without.worst_below_lower, 0.2);  // the target really pulls it there
}

// The infeasibility monitor says why the hand cannot get there: the elbow limit.
TEST(JointLimits, MonitorNamesTheSaturatedLimitAsTheReason) {
  const ElbowCase with = run(true, sim::IntegratorKind::kLieEuler);
  EXPECT_TRUE(with.hand_flagged);
  EXPECT_EQ(with.hand_reason, InfeasibleReason::kLimitsSaturated)
      << infeasibleReasonName(with.hand_reason);
  const ElbowCase without = run(false, sim::IntegratorKind::kLieEuler);
  EXPECT_NE(without.hand_reason, InfeasibleReason::kLimitsSaturated);
}

TEST(JointLimits, RowsForRevoluteAndSphericalLimits) {
  const Model m = sim::loadHumanoid().value();
  ConfigVector q = m.neutral();
  const std::size_t knee = *m.findJoint("l_knee");
  const std::size_t hip = *m.findJoint("l_hip");
  q[m.idx_q[knee]] = 0.01;  // 0.01 rad above its lower limit 0
  const Eigen::Quaterniond r(sim::expSo3(sim::Vec3(0, 2.08, 0)));  // hip near its max angle
  q.segment<4>(m.idx_q[hip]) << r.x(), r.y(), r.z(), r.w();
  ConstraintRows rows;
  rows.clear(m.nv);
  addJointLimitRows(m, q, 0.05, rows);
  bool knee_row = false, hip_row = false;
  for (int k = 0; k < rows.rows; ++k) {
    if (rows.source[static_cast<std::size_t>(k)] == knee) {
      knee_row = true;
      EXPECT_NEAR(rows.gap[k], 0.01, 1e-12);
      EXPECT_EQ(rows.J(k, m.idx_v[knee]), 1.0);
    }
    if (rows.source[static_cast<std::size_t>(k)] == hip) {
      hip_row = true;
      EXPECT_NEAR(rows.gap[k], m.limits[hip].max_angle_rad - 2.08, 1e-9);
      EXPECT_NEAR(rows.J(k, m.idx_v[hip] + 1), -1.0, 1e-9);  // along −axis (y)
    }
  }
  EXPECT_TRUE(knee_row);
  EXPECT_TRUE(hip_row);
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 1000; ++i) {
    rows.clear(m.nv);
    addJointLimitRows(m, q, 0.05, rows);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

// Each row says what it constrains (joint, lower/upper/cone), in ascending key
// order; the most rows at once is what maxJointLimitRows says.
TEST(JointLimits, RowsAreKeyedAndTheirMostIsKnown) {
  const Model m = sim::loadHumanoid().value();
  // every joint at a limit: revolute ones alternately at lower and upper, spherical at max
  ConfigVector q = m.neutral();
  int expected = 0;
  for (std::size_t j = 1; j < m.nbodies; ++j) {
    const sim::JointLimits& lim = m.limits[j];
    if (m.joint_type[j] == sim::JointType::kRevolute && lim.has_position) {
      q[m.idx_q[j]] = j % 2 == 0 ? lim.lower : lim.upper;
      ++expected;
    } else if (m.joint_type[j] == sim::JointType::kSpherical && lim.max_angle_rad > 0.0) {
      const Eigen::Quaterniond r(sim::expSo3(sim::Vec3(lim.max_angle_rad, 0, 0)));
      q.segment<4>(m.idx_q[j]) << r.x(), r.y(), r.z(), r.w();
      ++expected;
    }
  }
  ConstraintRows rows;
  rows.clear(m.nv);
  addJointLimitRows(m, q, 0.05, rows);
  EXPECT_EQ(rows.rows, expected);
  EXPECT_EQ(maxJointLimitRows(m, 0.05), expected);
  for (int k = 0; k < rows.rows; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const std::size_t j = rows.source[i];
    const RowKind kind = m.joint_type[j] == sim::JointType::kSpherical
                             ? RowKind::kConeLimit
                             : (j % 2 == 0 ? RowKind::kLowerLimit : RowKind::kUpperLimit);
    EXPECT_EQ(rows.kind[i], kind) << m.joint_names[j];
    EXPECT_EQ(rows.key[i], constraintRowKey(kind, j));
    if (k > 0) {
      EXPECT_LT(rows.key[i - 1], rows.key[i]);
    }
  }
  // a joint whose range is narrower than twice the margin can have both rows
  sim::ModelBuilder b("narrow");
  sim::JointLimits lim;
  lim.has_position = true;
  lim.lower = 0.0;
  lim.upper = 0.06;
  (void)b.addJoint("j", sim::JointType::kRevolute, 0, sim::Se3::identity(), sim::Vec3::UnitZ(), "l",
                   lim);
  const Model narrow = std::move(b).build().value();
  EXPECT_EQ(maxJointLimitRows(narrow, 0.05), 2);
  EXPECT_EQ(maxJointLimitRows(narrow, 0.02), 1);
  ConfigVector qn(1);
  qn << 0.03;
  rows.clear(1);
  addJointLimitRows(narrow, qn, 0.05, rows);
  ASSERT_EQ(rows.rows, 2);
  EXPECT_EQ(rows.key[0], constraintRowKey(RowKind::kLowerLimit, 1));
  EXPECT_EQ(rows.key[1], constraintRowKey(RowKind::kUpperLimit, 1));
}

TEST(JointLimits, ConstrainedCycleDoesNotAllocate) {
  const Model m = sim::loadHumanoid().value();
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  ControllerConfig c;
  c.max_target_jump_m = 5.0;
  c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 800.0, 40.0, 20.0, 2.0));
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  ConfigVector q = m.neutral();  // the elbow sits at its lower limit: a row is active
  Target t;
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  t.pose = sim::framePlacement(m, d, cm.frame(0));
  t.pose.p.x() += 0.1;
  (void)setTarget(cm, *cd, 0, t, 0);
  (void)controllerStep(m, dyn, cm, *cd, q, 0);
  ::hc::test::AllocGuard guard;
  for (int i = 0; i < 1000; ++i) (void)controllerStep(m, dyn, cm, *cd, q, i);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_GT(cd->rows.rows, 0);
}

}  // namespace
}  // namespace hc::control
