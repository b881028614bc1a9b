#include "hc/control/trajectory.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

namespace hc::control {

namespace {

bool finite3(const sim::Vec3& v) noexcept { return v.allFinite(); }

sim::Se3 waypointPose(const TargetTrajectory& tr, const Waypoint& w,
                      const sim::Se3& initial) noexcept {
  sim::Se3 x;
  x.p = tr.relative ? sim::Vec3(initial.p + w.position_m) : w.position_m;
  if (!w.has_rpy) {
    x.R = initial.R;
  } else {
    x.R = tr.relative ? sim::Mat3(rpyMatrix(w.rpy_rad) * initial.R) : rpyMatrix(w.rpy_rad);
  }
  return x;
}

}  // namespace

Expected<void> validateTrajectory(const TargetTrajectory& tr) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "trajectory: " + m);
  };
  if (!std::isfinite(tr.start_s) || tr.start_s < 0.0) return bad("start_s must be finite and >= 0");
  for (std::size_t i = 0; i < tr.waypoints.size(); ++i) {
    const Waypoint& w = tr.waypoints[i];
    const std::string at = "waypoints[" + std::to_string(i) + "]";
    if (!finite3(w.position_m)) return bad(at + ".position_m must be finite");
    if (w.has_rpy && !finite3(w.rpy_rad)) return bad(at + ".rpy_rad must be finite");
    if (tr.kind != TargetTrajectory::Kind::kWaypoints) continue;
    if (!std::isfinite(w.t_s) || w.t_s < 0.0) return bad(at + ".t_s must be finite and >= 0");
    if (i > 0 && !(w.t_s > tr.waypoints[i - 1].t_s)) {
      return bad(at + ".t_s must be > the previous waypoint's");
    }
  }
  switch (tr.kind) {
    case TargetTrajectory::Kind::kHold:
      return {};
    case TargetTrajectory::Kind::kPose:
      if (tr.waypoints.size() != 1) return bad("a pose needs exactly one waypoint");
      return {};
    case TargetTrajectory::Kind::kWaypoints:
      if (tr.waypoints.empty()) return bad("waypoints needs at least one waypoint");
      return {};
    case TargetTrajectory::Kind::kSine:
      if (!finite3(tr.amplitude_m) || !finite3(tr.offset_m) || !std::isfinite(tr.phase_rad)) {
        return bad("the sine's amplitude_m, offset_m and phase_rad must be finite");
      }
      if (!(tr.frequency_hz > 0.0) || !std::isfinite(tr.frequency_hz)) {
        return bad("the sine's frequency_hz must be finite and > 0");
      }
      return {};
  }
  return bad("unknown kind");
}

sim::Mat3 rpyMatrix(const sim::Vec3& rpy_rad) noexcept {
  return (Eigen::AngleAxisd(rpy_rad.z(), sim::Vec3::UnitZ()) *
          Eigen::AngleAxisd(rpy_rad.y(), sim::Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy_rad.x(), sim::Vec3::UnitX()))
      .toRotationMatrix();
}

Target evaluateTrajectory(const TargetTrajectory& tr, const sim::Se3& initial,
                          double t_s) noexcept {
  Target out;
  out.pose = initial;
  out.twist.setZero();
  const double t = t_s >= tr.start_s ? t_s : tr.start_s;  // NaN -> start
  const auto& wp = tr.waypoints;
  switch (tr.kind) {
    case TargetTrajectory::Kind::kHold:
      return out;
    case TargetTrajectory::Kind::kPose:
      if (!wp.empty()) out.pose = waypointPose(tr, wp.front(), initial);
      return out;
    case TargetTrajectory::Kind::kWaypoints: {
      if (wp.empty()) return out;
      if (t < wp.front().t_s) {
        out.pose = waypointPose(tr, wp.front(), initial);
        return out;
      }
      if (t >= wp.back().t_s) {
        out.pose = waypointPose(tr, wp.back(), initial);
        return out;
      }
      // wp[k].t_s <= t < wp[k + 1].t_s (t is below the last, so k + 1 exists)
      const Waypoint* next = std::upper_bound(
          wp.begin(), wp.end(), t, [](double v, const Waypoint& w) { return v < w.t_s; });
      const auto k = static_cast<std::size_t>(next - wp.begin()) - 1;
      const sim::Se3 a = waypointPose(tr, wp[k], initial);
      const sim::Se3 b = waypointPose(tr, wp[k + 1], initial);
      const double dt = wp[k + 1].t_s - wp[k].t_s;
      const double s = (t - wp[k].t_s) / dt;
      const sim::Vec3 dp = b.p - a.p;
      const sim::Vec3 w = sim::logSo3(b.R * a.R.transpose());
      out.pose.p = a.p + s * dp;
      out.pose.R = sim::expSo3(s * w) * a.R;
      out.twist.head<3>() = dp / dt;
      out.twist.tail<3>() = w / dt;
      return out;
    }
    case TargetTrajectory::Kind::kSine: {
      const double omega = 2.0 * std::numbers::pi * tr.frequency_hz;
      const double arg = omega * t + tr.phase_rad;
      const sim::Vec3 centre = (tr.relative ? initial.p : sim::Vec3::Zero()) + tr.offset_m;
      out.pose.p = centre + std::sin(arg) * tr.amplitude_m;
      out.pose.R = initial.R;
      out.twist.head<3>() = (omega * std::cos(arg)) * tr.amplitude_m;
      return out;
    }
  }
  return out;
}

}  // namespace hc::control
