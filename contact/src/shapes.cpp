#include "hc/contact/shapes.hpp"

#include <cmath>
#include <string>

namespace hc::contact {

const char* shapeKindName(ShapeKind k) noexcept {
  switch (k) {
    case ShapeKind::kSphere:
      return "sphere";
    case ShapeKind::kCapsule:
      return "capsule";
    case ShapeKind::kBox:
      return "box";
    case ShapeKind::kCylinder:
      return "cylinder";
    case ShapeKind::kHull:
      return "hull";
  }
  return "unknown";
}

Shape Shape::sphere(double radius_m) noexcept {
  Shape s;
  s.kind = ShapeKind::kSphere;
  s.radius_m = radius_m;
  s.bounding_radius_m = radius_m;
  return s;
}

Shape Shape::capsule(double radius_m, double length_m) noexcept {
  Shape s;
  s.kind = ShapeKind::kCapsule;
  s.radius_m = radius_m;
  s.length_m = length_m;
  s.bounding_radius_m = radius_m + 0.5 * length_m;
  return s;
}

Shape Shape::box(const Vec3& half_extents_m) noexcept {
  Shape s;
  s.kind = ShapeKind::kBox;
  s.half_extents_m = half_extents_m;
  s.bounding_radius_m = half_extents_m.norm();
  return s;
}

Shape Shape::cylinder(double radius_m, double length_m) noexcept {
  Shape s;
  s.kind = ShapeKind::kCylinder;
  s.radius_m = radius_m;
  s.length_m = length_m;
  s.bounding_radius_m = std::hypot(radius_m, 0.5 * length_m);
  return s;
}

Expected<Shape> makeHull(std::span<const Vec3> points_m) {
  if (points_m.size() < 4 || points_m.size() > kMaxHullPoints) {
    return fail(StatusCode::kInvalidArgument,
                "convex hull: " + std::to_string(points_m.size()) + " points; a hull needs 4 to " +
                    std::to_string(kMaxHullPoints) + " (reduce the point set at setup)");
  }
  Shape s;
  s.kind = ShapeKind::kHull;
  s.hull_count = points_m.size();
  Vec3 c = Vec3::Zero();
  for (std::size_t i = 0; i < points_m.size(); ++i) {
    if (!points_m[i].allFinite()) {
      return fail(StatusCode::kInvalidArgument,
                  "convex hull: point " + std::to_string(i) + " is not finite");
    }
    s.hull[i] = points_m[i];
    c += points_m[i];
  }
  c /= static_cast<double>(points_m.size());
  s.hull_center_m = c;
  // a volume: some tetrahedron of the points must have a non-zero volume
  double extent = 0.0;
  for (std::size_t i = 0; i < s.hull_count; ++i) extent = std::max(extent, s.hull[i].norm());
  s.bounding_radius_m = extent;
  double best = 0.0;
  std::size_t i1 = 0;
  for (std::size_t i = 1; i < s.hull_count; ++i) {
    if ((s.hull[i] - s.hull[0]).norm() > best) best = (s.hull[i] - s.hull[0]).norm(), i1 = i;
  }
  const Vec3 e1 = s.hull[i1] - s.hull[0];
  best = 0.0;
  std::size_t i2 = 0;
  for (std::size_t i = 1; i < s.hull_count; ++i) {
    const double a = e1.cross(s.hull[i] - s.hull[0]).norm();
    if (a > best) best = a, i2 = i;
  }
  const Vec3 nrm = e1.cross(s.hull[i2] - s.hull[0]);
  double vol = 0.0;
  for (std::size_t i = 1; i < s.hull_count; ++i) {
    vol = std::max(vol, std::abs(nrm.dot(s.hull[i] - s.hull[0])));
  }
  const double scale = std::max(extent, 1e-9);
  if (!(vol > 1e-9 * scale * scale * scale)) {
    return fail(StatusCode::kInvalidArgument,
                "convex hull: the points are (nearly) coplanar; a hull needs a volume "
                "(give a thin box a thickness)");
  }
  return s;
}

Expected<Shape> shapeFromUrdf(const sim::CollisionShape& s) {
  const auto bad = [&](const char* what) {
    return fail(StatusCode::kInvalidArgument,
                "collision shape '" + s.name + "' (" + sim::shapeTypeName(s.type) + "): " + what);
  };
  const auto pos = [](double x) { return std::isfinite(x) && x > 0.0; };
  switch (s.type) {
    case sim::ShapeType::kSphere:
      if (!pos(s.radius_m)) return bad("radius must be > 0 [m]");
      return Shape::sphere(s.radius_m);
    case sim::ShapeType::kCapsule:
      if (!pos(s.radius_m)) return bad("radius must be > 0 [m]");
      if (!(std::isfinite(s.length_m) && s.length_m >= 0.0)) return bad("length must be >= 0 [m]");
      return Shape::capsule(s.radius_m, s.length_m);
    case sim::ShapeType::kCylinder:
      if (!pos(s.radius_m) || !pos(s.length_m)) return bad("radius and length must be > 0 [m]");
      return Shape::cylinder(s.radius_m, s.length_m);
    case sim::ShapeType::kBox:
      if (!pos(s.box_size_m.x()) || !pos(s.box_size_m.y()) || !pos(s.box_size_m.z())) {
        return bad("every box size must be > 0 [m]");
      }
      return Shape::box(0.5 * s.box_size_m);
  }
  return bad("unknown shape type");
}

Vec3 supportLocal(const Shape& s, const Vec3& d) noexcept {
  switch (s.kind) {
    case ShapeKind::kSphere: {
      const double n = d.norm();
      return n > 0.0 ? Vec3(d * (s.radius_m / n)) : Vec3(s.radius_m, 0.0, 0.0);
    }
    case ShapeKind::kCapsule: {
      const double n = d.norm();
      Vec3 p = n > 0.0 ? Vec3(d * (s.radius_m / n)) : Vec3(s.radius_m, 0.0, 0.0);
      p.z() += d.z() >= 0.0 ? 0.5 * s.length_m : -0.5 * s.length_m;
      return p;
    }
    case ShapeKind::kBox:
      return {d.x() >= 0.0 ? s.half_extents_m.x() : -s.half_extents_m.x(),
              d.y() >= 0.0 ? s.half_extents_m.y() : -s.half_extents_m.y(),
              d.z() >= 0.0 ? s.half_extents_m.z() : -s.half_extents_m.z()};
    case ShapeKind::kCylinder: {
      const double r = std::hypot(d.x(), d.y());
      Vec3 p =
          r > 0.0 ? Vec3(d.x() * s.radius_m / r, d.y() * s.radius_m / r, 0.0) : Vec3(0.0, 0.0, 0.0);
      p.z() = d.z() >= 0.0 ? 0.5 * s.length_m : -0.5 * s.length_m;
      return p;
    }
    case ShapeKind::kHull: {
      std::size_t best = 0;
      double best_dot = s.hull[0].dot(d);
      for (std::size_t i = 1; i < s.hull_count; ++i) {
        const double v = s.hull[i].dot(d);
        if (v > best_dot) best_dot = v, best = i;
      }
      return s.hull[best];
    }
  }
  return Vec3::Zero();
}

Aabb worldAabb(const Shape& s, const Se3& pose, double margin_m) noexcept {
  Aabb b;
  const Vec3 grow = Vec3::Constant(margin_m);
  switch (s.kind) {
    case ShapeKind::kSphere:
      b.lo = pose.p - Vec3::Constant(s.radius_m) - grow;
      b.hi = pose.p + Vec3::Constant(s.radius_m) + grow;
      return b;
    case ShapeKind::kCapsule: {
      const Vec3 h = pose.R.col(2).cwiseAbs() * (0.5 * s.length_m);
      b.lo = pose.p - h - Vec3::Constant(s.radius_m) - grow;
      b.hi = pose.p + h + Vec3::Constant(s.radius_m) + grow;
      return b;
    }
    case ShapeKind::kBox: {
      const Vec3 h = pose.R.cwiseAbs() * s.half_extents_m;
      b.lo = pose.p - h - grow;
      b.hi = pose.p + h + grow;
      return b;
    }
    case ShapeKind::kCylinder: {
      // the disc of radius r about axis a has half-extent r·sqrt(1 − a_i²) along i
      const Vec3 a = pose.R.col(2);
      Vec3 h;
      for (int i = 0; i < 3; ++i) {
        h[i] = std::abs(a[i]) * 0.5 * s.length_m +
               s.radius_m * std::sqrt(std::max(0.0, 1.0 - a[i] * a[i]));
      }
      b.lo = pose.p - h - grow;
      b.hi = pose.p + h + grow;
      return b;
    }
    case ShapeKind::kHull: {
      b.lo = b.hi = pose.act(s.hull[0]);
      for (std::size_t i = 1; i < s.hull_count; ++i) {
        const Vec3 w = pose.act(s.hull[i]);
        b.lo = b.lo.cwiseMin(w);
        b.hi = b.hi.cwiseMax(w);
      }
      b.lo -= grow;
      b.hi += grow;
      return b;
    }
  }
  return b;
}

}  // namespace hc::contact
