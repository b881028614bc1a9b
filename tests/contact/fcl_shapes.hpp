#pragma once
// Our shapes as FCL geometries, for the differential test and the benchmark's
// ratio. Setup only. A hull's faces are found by brute force (every triple whose
// plane has all points on one side): the hulls used here have no four coplanar
// points on a face.
#include <fcl/fcl.h>

#include <memory>
#include <vector>

#include "hc/contact/shapes.hpp"

namespace hc::contact::test {

inline std::shared_ptr<fcl::CollisionGeometryd> fclGeometry(const Shape& s) {
  switch (s.kind) {
    case ShapeKind::kSphere:
      return std::make_shared<fcl::Sphered>(s.radius_m);
    case ShapeKind::kCapsule:
      return std::make_shared<fcl::Capsuled>(s.radius_m, s.length_m);
    case ShapeKind::kBox:
      return std::make_shared<fcl::Boxd>(2.0 * s.half_extents_m.x(), 2.0 * s.half_extents_m.y(),
                                         2.0 * s.half_extents_m.z());
    case ShapeKind::kCylinder:
      return std::make_shared<fcl::Cylinderd>(s.radius_m, s.length_m);
    case ShapeKind::kHull:
      break;
  }
  auto v = std::make_shared<std::vector<fcl::Vector3d>>();
  for (std::size_t i = 0; i < s.hull_count; ++i) v->push_back(s.hull[i]);
  auto f = std::make_shared<std::vector<int>>();
  int nf = 0;
  const std::size_t n = s.hull_count;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      for (std::size_t k = j + 1; k < n; ++k) {
        const Vec3 nrm = (s.hull[j] - s.hull[i]).cross(s.hull[k] - s.hull[i]);
        int pos = 0, neg = 0;
        for (std::size_t l = 0; l < n; ++l) {
          const double d = nrm.dot(s.hull[l] - s.hull[i]);
          pos += d > 1e-12 ? 1 : 0;
          neg += d < -1e-12 ? 1 : 0;
        }
        if (pos > 0 && neg > 0) continue;
        // outward: counter-clockwise seen from outside (all points on the negative side)
        f->push_back(3);
        f->push_back(static_cast<int>(i));
        if (pos == 0) {
          f->push_back(static_cast<int>(j));
          f->push_back(static_cast<int>(k));
        } else {
          f->push_back(static_cast<int>(k));
          f->push_back(static_cast<int>(j));
        }
        ++nf;
      }
    }
  }
  return std::make_shared<fcl::Convexd>(v, nf, f);
}

inline fcl::Transform3d fclPose(const Se3& X) {
  fcl::Transform3d T = fcl::Transform3d::Identity();
  T.linear() = X.R;
  T.translation() = X.p;
  return T;
}

}  // namespace hc::contact::test
