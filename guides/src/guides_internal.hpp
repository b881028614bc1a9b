#pragma once
// Geometry shared by the mechanisms and the cycle. RT-safe.

#include "hc/guides/guides.hpp"

namespace hc::guides::detail {

using sim::Mat3;

/// The smallest rotation taking the unit vector `from` onto the unit vector
/// `to` (for opposite vectors: π about an axis orthogonal to both).
Mat3 minimalRotation(const Vec3& from, const Vec3& to) noexcept;

/// The rotation by `angle` [rad] turning the unit vector `from` towards the unit
/// vector `to` (about from × to; for opposite vectors, about the axis
/// minimalRotation picks).
Mat3 turnTowards(const Vec3& from, const Vec3& to, double angle) noexcept;

/// The angle between two unit vectors [rad], accurate near 0 and π.
double angleBetween(const Vec3& a, const Vec3& b) noexcept;

/// path: the point at arc length σ (clamped to [0, L]) and the unit tangent of
/// its segment (at a vertex, the segment after it; at L, the last one).
void pathPoint(const GuideModel& gm, std::size_t g, double sigma, Vec3& p, Vec3& tangent) noexcept;

/// path: the arc length of the polyline's nearest point to x, and its distance [m].
double pathNearest(const GuideModel& gm, std::size_t g, const Vec3& x, double& distance) noexcept;

/// point_at: the aim point of guide g given the aim point's target (unused
/// for a static target_point) [m, world].
Vec3 aimPoint(const GuideModel& gm, std::size_t g, const control::Target* aim_target) noexcept;

/// axis_error_rad and set_distance_m of an end pose (see GuideState).
void measure(const GuideModel& gm, std::size_t g, const Se3& end, const Vec3& aim, double& axis_err,
             double& set_dist) noexcept;

}  // namespace hc::guides::detail
