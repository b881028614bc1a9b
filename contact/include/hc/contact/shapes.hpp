#pragma once
/// Convex collision shapes and their support functions. RT-safe (value types,
/// noexcept functions); `makeHull` is setup only.
///
/// A shape is described in its own frame:
///   sphere    centred at the origin, radius_m
///   capsule   the segment z ∈ [−length_m/2, +length_m/2] swept by a ball of radius_m
///   box       half_extents_m along x, y, z (centred)
///   cylinder  radius_m, z ∈ [−length_m/2, +length_m/2] (as URDF cylinders)
///   hull      the convex hull of up to kMaxHullPoints points (fixed storage)
/// Capsules and cylinders lie along z, as sim::CollisionShape says. The margin is
/// not part of the shape: the queries take it per shape instance (narrow_phase.hpp).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "hc/rt/expected.hpp"
#include "hc/sim/lie.hpp"
#include "hc/sim/model.hpp"

namespace hc::contact {

using sim::Mat3;
using sim::Se3;
using sim::Vec3;

/// Points of one convex hull (fixed storage, no allocation).
inline constexpr std::size_t kMaxHullPoints = 64;

enum class ShapeKind : std::uint8_t { kSphere, kCapsule, kBox, kCylinder, kHull };
inline constexpr std::size_t kShapeKindCount = 5;
/// "sphere", "capsule", "box", "cylinder", "hull". RT-safe.
const char* shapeKindName(ShapeKind k) noexcept;

/// A convex shape in its own frame (see the file comment). Plain value, RT-safe.
struct Shape {
  ShapeKind kind = ShapeKind::kSphere;
  double radius_m = 0.0;                    ///< sphere, capsule, cylinder
  double length_m = 0.0;                    ///< capsule (cap centre to cap centre), cylinder
  Vec3 half_extents_m = Vec3::Zero();       ///< box
  std::array<Vec3, kMaxHullPoints> hull{};  ///< hull: points [m] in the shape frame
  std::size_t hull_count = 0;               ///< hull: points used
  Vec3 hull_center_m = Vec3::Zero();        ///< hull: mean of its points (an interior point)
  double bounding_radius_m = 0.0;           ///< max |x| over the shape (filled by the makers)

  static Shape sphere(double radius_m) noexcept;
  static Shape capsule(double radius_m, double length_m) noexcept;
  static Shape box(const Vec3& half_extents_m) noexcept;
  static Shape cylinder(double radius_m, double length_m) noexcept;
};

/// A hull from points (setup only): 4 ≤ n ≤ kMaxHullPoints finite points that span a
/// volume (not all on one plane). Points inside the hull are kept; they cost time only.
Expected<Shape> makeHull(std::span<const Vec3> points_m);

/// A shape from the URDF skin (sim::CollisionShape: sphere, box, capsule, cylinder),
/// checked (positive finite sizes). Setup only.
Expected<Shape> shapeFromUrdf(const sim::CollisionShape& s);

/// The farthest point of `s` along `dir` (need not be unit; zero gives some point
/// of the shape), in the shape frame. RT-safe.
Vec3 supportLocal(const Shape& s, const Vec3& dir) noexcept;

/// Axis-aligned bounding box in the world of `s` at `pose`, grown by `margin_m`. RT-safe.
struct Aabb {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Zero();
  bool overlaps(const Aabb& o) const noexcept {
    return lo.x() <= o.hi.x() && o.lo.x() <= hi.x() && lo.y() <= o.hi.y() && o.lo.y() <= hi.y() &&
           lo.z() <= o.hi.z() && o.lo.z() <= hi.z();
  }
};
Aabb worldAabb(const Shape& s, const Se3& pose, double margin_m) noexcept;

}  // namespace hc::contact
