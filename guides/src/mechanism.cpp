#include <algorithm>
#include <cmath>

#include "guides_internal.hpp"

// The five mechanisms: their coordinates, end pose and Jacobian, and the
// projections onto their sets. Every loop is bounded by kMaxPathPoints.

namespace hc::guides {

namespace detail {

namespace {
// For opposite vectors: the world axis least aligned with `from`, made orthogonal.
Vec3 orthogonalTo(const Vec3& from) noexcept {
  Eigen::Index k = 0;
  from.cwiseAbs().minCoeff(&k);
  return (Vec3::Unit(k) - from(k) * from).normalized();
}
}  // namespace

Mat3 minimalRotation(const Vec3& from, const Vec3& to) noexcept {
  const Vec3 axis = from.cross(to);
  const double s = axis.norm();
  const double c = from.dot(to);
  if (s < 1e-300) {
    if (c > 0.0) return Mat3::Identity();
    const Vec3 n = orthogonalTo(from);  // π about n
    return 2.0 * n * n.transpose() - Mat3::Identity();
  }
  return sim::expSo3(axis * (std::atan2(s, c) / s));
}

Mat3 turnTowards(const Vec3& from, const Vec3& to, double angle) noexcept {
  const Vec3 axis = from.cross(to);
  const double s = axis.norm();
  return sim::expSo3((s < 1e-300 ? orthogonalTo(from) : Vec3(axis / s)) * angle);
}

double angleBetween(const Vec3& a, const Vec3& b) noexcept {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

void pathPoint(const GuideModel& gm, std::size_t g, double sigma, Vec3& p, Vec3& tangent) noexcept {
  const auto& pts = gm.config(g).path;
  const std::size_t n = pts.size();
  sigma = std::clamp(sigma, 0.0, gm.pathLength(g));
  std::size_t i = 0;  // the segment [i, i + 1] holding σ
  while (i + 2 < n && sigma >= gm.pathArcLength(g, i + 1)) ++i;
  const double s0 = gm.pathArcLength(g, i);
  const double len = gm.pathArcLength(g, i + 1) - s0;
  tangent = (pts[i + 1] - pts[i]) / len;
  p = pts[i] + (sigma - s0) * tangent;
}

double pathNearest(const GuideModel& gm, std::size_t g, const Vec3& x, double& distance) noexcept {
  const auto& pts = gm.config(g).path;
  double best_sigma = 0.0;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double s0 = gm.pathArcLength(g, i);
    const double len = gm.pathArcLength(g, i + 1) - s0;
    const Vec3 t = (pts[i + 1] - pts[i]) / len;
    const double a = std::clamp((x - pts[i]).dot(t), 0.0, len);
    const double d = (x - (pts[i] + a * t)).norm();
    if (d < best) {
      best = d;
      best_sigma = s0 + a;
    }
  }
  distance = best;
  return best_sigma;
}

Vec3 aimPoint(const GuideModel& gm, std::size_t g, const control::Target* aim_target) noexcept {
  const GuideConfig& c = gm.config(g);
  if (gm.aimIndex(g) == GuideModel::kNoPoint || aim_target == nullptr) return c.target_point;
  return aim_target->pose.act(c.aim_offset);
}

void measure(const GuideModel& gm, std::size_t g, const Se3& end, const Vec3& aim, double& axis_err,
             double& set_dist) noexcept {
  const GuideConfig& c = gm.config(g);
  const Vec3 z = end.R * c.tool_axis;
  axis_err = 0.0;
  set_dist = 0.0;
  switch (c.type) {
    case GuideType::kAxis: {
      axis_err = angleBetween(z, c.direction);
      const Vec3 r = end.p - c.origin;
      set_dist = (r - r.dot(c.direction) * c.direction).norm();
      break;
    }
    case GuideType::kPlane:
      axis_err = angleBetween(z, c.direction);
      set_dist = std::abs((end.p - c.origin).dot(c.direction));
      break;
    case GuideType::kPointAt: {
      const Vec3 r = aim - end.p;
      if (r.norm() > 0.0) axis_err = angleBetween(z, r.normalized());
      break;
    }
    case GuideType::kPath:
      pathNearest(gm, g, end.p, set_dist);
      break;
    case GuideType::kCone:
      axis_err = angleBetween(z, c.direction);
      break;
  }
}

}  // namespace detail

using detail::minimalRotation;

Se3 project(const GuideModel& gm, std::size_t g, const Se3& x, const Vec3* aim) noexcept {
  const GuideConfig& c = gm.config(g);
  const Vec3 z = x.R * c.tool_axis;
  Se3 out = x;
  switch (c.type) {
    case GuideType::kAxis:
      out.p = c.origin + (x.p - c.origin).dot(c.direction) * c.direction;
      out.R = minimalRotation(z, c.direction) * x.R;
      break;
    case GuideType::kPlane:
      out.p = x.p - (x.p - c.origin).dot(c.direction) * c.direction;
      out.R = minimalRotation(z, c.direction) * x.R;
      break;
    case GuideType::kPointAt: {
      const Vec3 r = (aim != nullptr ? *aim : c.target_point) - x.p;
      const double n = r.norm();
      if (n > 0.0) out.R = minimalRotation(z, r / n) * x.R;
      break;
    }
    case GuideType::kPath: {
      double d = 0.0;
      Vec3 t;
      detail::pathPoint(gm, g, detail::pathNearest(gm, g, x.p, d), out.p, t);
      break;
    }
    case GuideType::kCone: {
      const double theta = detail::angleBetween(z, c.direction);
      if (theta > c.cone_half_angle_rad) {
        // turn towards direction by what is beyond the limit
        out.R = detail::turnTowards(z, c.direction, theta - c.cone_half_angle_rad) * x.R;
      }
      break;
    }
  }
  return out;
}

Se3 endPose(const GuideModel& gm, std::size_t g, const GuideState& gs, const Vec6& s) noexcept {
  const GuideConfig& c = gm.config(g);
  Se3 x;
  switch (c.type) {
    case GuideType::kAxis:
      x.p = c.origin + s(0) * c.direction;
      x.R = sim::expSo3(c.direction * s(1)) * gs.anchor_R;
      break;
    case GuideType::kPlane:
      x.p = c.origin + s(0) * gm.planeE1(g) + s(1) * gm.planeE2(g);
      x.R = sim::expSo3(c.direction * s(2)) * gs.anchor_R;
      break;
    case GuideType::kPointAt: {
      // the tool axis turned minimally onto the beam from p, then rolled about it
      x.p = s.head<3>();
      const Vec3 r = gs.aim - x.p;
      const double n = r.norm();
      if (n > 0.0) {
        const Vec3 u = r / n;
        x.R = sim::expSo3(u * s(3)) * minimalRotation(gs.anchor_R * c.tool_axis, u) * gs.anchor_R;
      } else {
        x.R = gs.anchor_R;
      }
      break;
    }
    case GuideType::kPath: {
      Vec3 t;
      detail::pathPoint(gm, g, s(0), x.p, t);
      x.R = gs.anchor_R;
      break;
    }
    case GuideType::kCone:
      x.p = s.head<3>();
      x.R = sim::expSo3(s.tail<3>()) * gs.anchor_R;
      break;
  }
  return x;
}

Mat6 jacobian(const GuideModel& gm, std::size_t g, const GuideState& gs, const Vec6& s) noexcept {
  const GuideConfig& c = gm.config(g);
  Mat6 J = Mat6::Zero();
  switch (c.type) {
    case GuideType::kAxis:
      J.block<3, 1>(0, 0) = c.direction;
      J.block<3, 1>(3, 1) = c.direction;
      break;
    case GuideType::kPlane:
      J.block<3, 1>(0, 0) = gm.planeE1(g);
      J.block<3, 1>(0, 1) = gm.planeE2(g);
      J.block<3, 1>(3, 2) = c.direction;
      break;
    case GuideType::kPointAt: {
      // ω = −(u × ṗ)/r + u φ̇: the beam u = (c − p)/r turns with u̇ = −(I − uuᵀ) ṗ / r
      J.block<3, 3>(0, 0).setIdentity();
      const Vec3 r = gs.aim - s.head<3>();
      const double n = r.norm();
      if (n > 0.0) {
        const Vec3 u = r / n;
        J.block<3, 3>(3, 0) = -sim::hat(u) / n;
        J.block<3, 1>(3, 3) = u;
      }
      break;
    }
    case GuideType::kPath: {
      Vec3 p, t;
      detail::pathPoint(gm, g, s(0), p, t);
      J.block<3, 1>(0, 0) = t;
      break;
    }
    case GuideType::kCone:
      // exp(θ + δ) ≈ exp(J_l(θ) δ) exp(θ): ω = J_l(θ) θ̇
      J.block<3, 3>(0, 0).setIdentity();
      J.block<3, 3>(3, 3) = sim::leftJacobianSo3(s.tail<3>());
      break;
  }
  return J;
}

}  // namespace hc::guides
