// Tests of the control points' target trajectories (control/trajectory.hpp):
// rpy convention, held and posed targets, waypoints hit exactly, twists that are
// the exact time derivative of the pose, the start time, what validation refuses,
// and no allocation in the evaluation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "alloc_guard.hpp"
#include "hc/control/trajectory.hpp"

namespace hc::control {
namespace {

sim::Se3 someInitialPose() {
  sim::Se3 x;
  x.R = rpyMatrix(sim::Vec3(0.3, -0.4, 1.1));
  x.p = sim::Vec3(0.2, -0.3, 1.1);
  return x;
}

/// Twist by central differences of the pose: Δp/2h and log(R(t+h) R(t−h)ᵀ)/2h.
sim::Vec6 finiteDifferenceTwist(const TargetTrajectory& spec, const sim::Se3& x0, double t) {
  const double h = 1e-6;
  const Target a = evaluateTrajectory(spec, x0, t - h);
  const Target b = evaluateTrajectory(spec, x0, t + h);
  sim::Vec6 v;
  v.head<3>() = (b.pose.p - a.pose.p) / (2 * h);
  v.tail<3>() = sim::logSo3(b.pose.R * a.pose.R.transpose()) / (2 * h);
  return v;
}

TEST(Trajectory, RpyIsRzRyRx) {
  const sim::Vec3 rpy(0.1, 0.2, 0.3);
  const sim::Mat3 expected = sim::expSo3(sim::Vec3::UnitZ() * 0.3) *
                             sim::expSo3(sim::Vec3::UnitY() * 0.2) *
                             sim::expSo3(sim::Vec3::UnitX() * 0.1);
  EXPECT_TRUE(rpyMatrix(rpy).isApprox(expected, 1e-14));
}

TEST(Trajectory, HoldAndPoseHaveZeroTwist) {
  const sim::Se3 x0 = someInitialPose();
  TargetTrajectory hold;
  for (double t : {0.0, 0.5, 3.0}) {
    const Target tg = evaluateTrajectory(hold, x0, t);
    EXPECT_TRUE(tg.pose.isApprox(x0, 0.0));
    EXPECT_EQ(tg.twist, sim::Vec6::Zero());
  }

  TargetTrajectory pose;
  pose.kind = TargetTrajectory::Kind::kPose;
  Waypoint w;
  w.position_m = sim::Vec3(0.05, -0.02, 0.03);
  w.has_rpy = true;
  w.rpy_rad = sim::Vec3(0.0, 0.1, -0.2);
  pose.waypoints = {w};
  for (double t : {0.0, 1.0, 10.0}) {
    const Target tg = evaluateTrajectory(pose, x0, t);
    EXPECT_TRUE(tg.pose.p.isApprox(x0.p + w.position_m, 1e-15));
    EXPECT_TRUE(tg.pose.R.isApprox(rpyMatrix(w.rpy_rad) * x0.R, 1e-15));
    EXPECT_EQ(tg.twist, sim::Vec6::Zero());
  }
  // Absolute: the pose itself; without rpy the orientation stays the initial one.
  pose.relative = false;
  Target abs = evaluateTrajectory(pose, x0, 1.0);
  EXPECT_EQ(abs.pose.p, w.position_m);
  EXPECT_TRUE(abs.pose.R.isApprox(rpyMatrix(w.rpy_rad), 1e-15));
  pose.waypoints[0].has_rpy = false;
  abs = evaluateTrajectory(pose, x0, 1.0);
  EXPECT_EQ(abs.pose.R, x0.R);
}

TargetTrajectory someWaypoints(bool relative) {
  TargetTrajectory s;
  s.kind = TargetTrajectory::Kind::kWaypoints;
  s.relative = relative;
  Waypoint a;
  a.t_s = 0.5;
  a.position_m = sim::Vec3(0.0, 0.0, 0.0);
  Waypoint b;
  b.t_s = 1.5;
  b.position_m = sim::Vec3(0.06, -0.01, 0.04);
  b.has_rpy = true;
  b.rpy_rad = sim::Vec3(0.2, -0.1, 0.4);
  Waypoint c;
  c.t_s = 2.0;
  c.position_m = sim::Vec3(0.1, 0.02, 0.08);
  c.has_rpy = true;
  c.rpy_rad = sim::Vec3(-0.3, 0.5, 1.2);
  Waypoint d;
  d.t_s = 3.25;
  d.position_m = sim::Vec3(0.02, 0.0, 0.01);
  s.waypoints = {a, b, c, d};
  return s;
}

TEST(Trajectory, WaypointsHitTheirPosesExactly) {
  const sim::Se3 x0 = someInitialPose();
  for (bool relative : {true, false}) {
    const TargetTrajectory s = someWaypoints(relative);
    for (const Waypoint& w : s.waypoints) {
      const Target tg = evaluateTrajectory(s, x0, w.t_s);
      const sim::Vec3 p = relative ? sim::Vec3(x0.p + w.position_m) : w.position_m;
      const sim::Mat3 R = !w.has_rpy ? x0.R
                          : relative ? sim::Mat3(rpyMatrix(w.rpy_rad) * x0.R)
                                     : rpyMatrix(w.rpy_rad);
      EXPECT_EQ(tg.pose.p, p) << "t = " << w.t_s;
      EXPECT_EQ(tg.pose.R, R) << "t = " << w.t_s;
    }
    // Held before the first and after the last, still.
    const Target before = evaluateTrajectory(s, x0, 0.1);
    EXPECT_EQ(before.pose.p, evaluateTrajectory(s, x0, 0.5).pose.p);
    EXPECT_EQ(before.twist, sim::Vec6::Zero());
    const Target after = evaluateTrajectory(s, x0, 9.0);
    EXPECT_EQ(after.pose.p, evaluateTrajectory(s, x0, 3.25).pose.p);
    EXPECT_EQ(after.pose.R, evaluateTrajectory(s, x0, 3.25).pose.R);
    EXPECT_EQ(after.twist, sim::Vec6::Zero());
  }
}

TEST(Trajectory, WaypointTwistIsTheDerivativeOfThePose) {
  const sim::Se3 x0 = someInitialPose();
  for (bool relative : {true, false}) {
    const TargetTrajectory s = someWaypoints(relative);
    for (double t : {0.6, 1.0, 1.49, 1.7, 1.99, 2.5, 3.2}) {
      const Target tg = evaluateTrajectory(s, x0, t);
      const sim::Vec6 fd = finiteDifferenceTwist(s, x0, t);
      EXPECT_LT((tg.twist - fd).cwiseAbs().maxCoeff(), 1e-7)
          << "t = " << t << "\ntwist " << tg.twist.transpose() << "\nfd    " << fd.transpose();
      EXPECT_GT(tg.twist.norm(), 1e-3) << "moving at t = " << t;
    }
    // Linear in position: the midpoint of a segment.
    const Target mid = evaluateTrajectory(s, x0, 1.0);
    const sim::Vec3 base = relative ? x0.p : sim::Vec3::Zero();
    EXPECT_TRUE(mid.pose.p.isApprox(base + 0.5 * s.waypoints[1].position_m, 1e-14));
  }
}

TEST(Trajectory, SineTwistIsTheDerivativeOfThePose) {
  const sim::Se3 x0 = someInitialPose();
  TargetTrajectory s;
  s.kind = TargetTrajectory::Kind::kSine;
  s.amplitude_m = sim::Vec3(0.02, -0.01, 0.03);
  s.frequency_hz = 0.7;
  s.phase_rad = 0.4;
  s.offset_m = sim::Vec3(0.0, 0.01, -0.02);
  for (double t : {0.0, 0.3, 1.1, 2.6, 4.9}) {
    const Target tg = evaluateTrajectory(s, x0, t + 1e-3);
    const sim::Vec6 fd = finiteDifferenceTwist(s, x0, t + 1e-3);
    EXPECT_LT((tg.twist - fd).cwiseAbs().maxCoeff(), 1e-7) << "t = " << t;
    EXPECT_EQ(tg.pose.R, x0.R);
    EXPECT_EQ(tg.twist.tail<3>(), sim::Vec3::Zero());
  }
  // The crest: sin = 1 at 2π f t + φ = π/2.
  const double t_crest = (std::numbers::pi / 2 - s.phase_rad) / (2 * std::numbers::pi * 0.7);
  const Target crest = evaluateTrajectory(s, x0, t_crest);
  EXPECT_TRUE(crest.pose.p.isApprox(x0.p + s.offset_m + s.amplitude_m, 1e-14));
  EXPECT_LT(crest.twist.norm(), 1e-12);
  s.relative = false;
  EXPECT_TRUE(
      evaluateTrajectory(s, x0, t_crest).pose.p.isApprox(s.offset_m + s.amplitude_m, 1e-14));
}

TEST(Trajectory, BeforeStartIsAsAtStart) {
  const sim::Se3 x0 = someInitialPose();
  TargetTrajectory s;
  s.kind = TargetTrajectory::Kind::kSine;
  s.amplitude_m = sim::Vec3(0.02, 0.0, 0.0);
  s.frequency_hz = 1.0;
  s.start_s = 1.25;
  const Target at_start = evaluateTrajectory(s, x0, 1.25);
  for (double t : {0.0, 1.0, std::nan("")}) {
    const Target tg = evaluateTrajectory(s, x0, t);
    EXPECT_EQ(tg.pose.p, at_start.pose.p);
    EXPECT_EQ(tg.twist, at_start.twist);
  }
  EXPECT_NE(evaluateTrajectory(s, x0, 1.3).pose.p, at_start.pose.p);
}

const TargetTrajectory& someWaypointsStatic() {
  static const TargetTrajectory t = someWaypoints(true);
  return t;
}

TEST(Trajectory, ValidationNamesTheField) {
  EXPECT_TRUE(validateTrajectory(TargetTrajectory{}));
  EXPECT_TRUE(validateTrajectory(someWaypoints(true)));
  const auto errorOf = [](const TargetTrajectory& t) {
    auto ok = validateTrajectory(t);
    EXPECT_FALSE(ok);
    return ok ? std::string() : ok.error().message;
  };
  TargetTrajectory w = someWaypoints(true);
  w.waypoints[2].t_s = w.waypoints[1].t_s;
  EXPECT_NE(errorOf(w).find("waypoints[2].t_s must be > the previous"), std::string::npos);
  w = someWaypoints(false);
  w.waypoints[1].position_m.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(errorOf(w).find("waypoints[1].position_m must be finite"), std::string::npos);
  w = someWaypoints(false);
  w.waypoints.clear();
  EXPECT_NE(errorOf(w).find("at least one waypoint"), std::string::npos);
  TargetTrajectory pose;
  pose.kind = TargetTrajectory::Kind::kPose;
  EXPECT_NE(errorOf(pose).find("exactly one waypoint"), std::string::npos);
  TargetTrajectory sine;
  sine.kind = TargetTrajectory::Kind::kSine;
  EXPECT_NE(errorOf(sine).find("frequency_hz must be finite and > 0"), std::string::npos);
  sine.frequency_hz = 1.0;
  EXPECT_TRUE(validateTrajectory(sine));
  sine.start_s = -1.0;
  EXPECT_NE(errorOf(sine).find("start_s"), std::string::npos);
}

TEST(Trajectory, CapacityIsBoundedAndRefusesMore) {
  TargetTrajectory t;
  t.kind = TargetTrajectory::Kind::kWaypoints;
  for (std::size_t i = 0; i < kMaxWaypoints; ++i) {
    Waypoint w;
    w.t_s = static_cast<double>(i);
    ASSERT_TRUE(t.waypoints.push_back(w));
  }
  EXPECT_FALSE(t.waypoints.push_back(Waypoint{}));
  EXPECT_EQ(t.waypoints.size(), kMaxWaypoints);
  EXPECT_TRUE(validateTrajectory(t));
}

// The evaluation is a cycle entry point: no allocation on any kind, kMaxWaypoints
// waypoints (the binary search's longest path) included.
TEST(Trajectory, EvaluationAllocatesNothing) {
  const sim::Se3 x0 = someInitialPose();
  TargetTrajectory full;
  full.kind = TargetTrajectory::Kind::kWaypoints;
  for (std::size_t i = 0; i < kMaxWaypoints; ++i) {
    Waypoint w;
    w.t_s = 0.01 * static_cast<double>(i);
    w.position_m = sim::Vec3(0.001 * static_cast<double>(i), 0.0, 0.0);
    w.has_rpy = (i % 2) == 1;
    w.rpy_rad = sim::Vec3(0.0, 0.0, 0.01 * static_cast<double>(i));
    ASSERT_TRUE(full.waypoints.push_back(w));
  }
  TargetTrajectory sine;
  sine.kind = TargetTrajectory::Kind::kSine;
  sine.amplitude_m = sim::Vec3(0.01, 0.02, 0.0);
  sine.frequency_hz = 2.0;
  TargetTrajectory pose;
  pose.kind = TargetTrajectory::Kind::kPose;
  ASSERT_TRUE(pose.waypoints.push_back(full.waypoints[3]));
  const TargetTrajectory* all[] = {&full, &sine, &pose, &someWaypointsStatic()};
  double sum = 0.0;
  for (int k = 0; k < 20; ++k) {
    for (const TargetTrajectory* t : all) sum += evaluateTrajectory(*t, x0, 1e-3 * k).pose.p.x();
  }
  std::uint64_t allocations = 0, frees = 0;
  {
    ::hc::test::AllocGuard guard;
    for (int k = 0; k < 1000; ++k) {
      for (const TargetTrajectory* t : all) {
        const Target tg = evaluateTrajectory(*t, x0, 1e-3 * k);
        sum += tg.pose.p.x() + tg.twist.norm();
      }
      sum += rpyMatrix(sim::Vec3(0.001 * k, 0.0, 0.0))(0, 0);
    }
    allocations = guard.allocations();
    frees = guard.frees();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
}  // namespace hc::control
