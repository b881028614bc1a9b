// Differential test of the narrow phase against FCL (see fclQuery for what
// answers inside FCL), 10^5 random pose pairs for each
// of the 15 shape-kind pairs. Margins 5 mm per shape: a contact is due when FCL's
// signed distance is <= 10 mm. Counted per pair: missed contacts (FCL within the
// margin by more than the band, we see none), phantom contacts (we report one,
// FCL is beyond the margin by more than the band), distance errors and normal
// errors; of those errors, the ones a certificate does not refute as FCL's (the
// "ours?" columns, see fclDistanceRefuted). Thresholds below can fail; the counts
// are printed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "fcl_shapes.hpp"
#include "hc/contact/narrow_phase.hpp"

namespace {

using namespace hc::contact;

constexpr double kMargin = 0.005;           // per shape [m]
constexpr double kThreshold = 2 * kMargin;  // contact when distance <= this
constexpr double kBand = 1e-4;              // classification band around it [m]
constexpr double kShallow = 0.005;          // |penetration| up to this is "shallow" [m]
constexpr double kDistTol = 5e-4;           // a distance error above this counts [m]
constexpr double kNormalTol = 0.1;          // a normal error above this counts [rad]

std::vector<Shape> shapes() {
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec3> pts;
  for (int i = 0; i < 12; ++i) {
    Vec3 p(g(rng), g(rng), g(rng));
    p.normalize();
    pts.emplace_back(0.06 * p.x(), 0.05 * p.y(), 0.04 * p.z());
  }
  return {Shape::sphere(0.05), Shape::capsule(0.04, 0.15), Shape::box({0.06, 0.03, 0.09}),
          Shape::cylinder(0.05, 0.12), *makeHull(pts)};
}

Se3 randomRotation(std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  Se3 X;
  X.R = q.toRotationMatrix();
  return X;
}

struct FclAnswer {
  double distance_m;
  Vec3 normal;  // from A to B
};

// FCL's answer with its default solver (GST_LIBCCD): fcl::collide with contacts for
// the penetration (FCL's own analytic routines for sphere–sphere, sphere–capsule,
// capsule–capsule, sphere–box, box–box, ...; libccd's GJK + EPA otherwise), and
// fcl::distance for separated shapes (analytic, or libccd's GJK distance): the
// algorithms our narrow phase does not use. Not used, and why: FCL's GST_INDEP
// solver (its EPA returns wrong, even negative, depths for capsules in FCL 0.7) and
// fcl::distance's signed distance (it loops in libccd's ccdPtNearest on some
// sphere–sphere poses).
FclAnswer fclQuery(const fcl::CollisionObjectd& a, const fcl::CollisionObjectd& b) {
  fcl::CollisionRequestd creq(8, true);
  fcl::CollisionResultd cres;
  fcl::collide(&a, &b, creq, cres);
  if (cres.isCollision()) {
    std::size_t best = 0;
    for (std::size_t i = 1; i < cres.numContacts(); ++i) {
      if (cres.getContact(i).penetration_depth > cres.getContact(best).penetration_depth) best = i;
    }
    const auto& c = cres.getContact(best);
    return {-c.penetration_depth, c.normal.normalized()};
  }
  fcl::DistanceRequestd dreq(true);
  fcl::DistanceResultd dres;
  fcl::distance(&a, &b, dreq, dres);
  const Vec3 d = dres.nearest_points[1] - dres.nearest_points[0];
  return {dres.min_distance, d.norm() > 0 ? Vec3(d.normalized()) : Vec3::UnitZ()};
}

TEST(FclDifferential, ConventionsMatch) {
  const Shape s = Shape::sphere(0.05);
  fcl::CollisionObjectd a(test::fclGeometry(s), test::fclPose(Se3{}));
  Se3 X;
  X.p = {0.09, 0.0, 0.0};
  fcl::CollisionObjectd b(test::fclGeometry(s), test::fclPose(X));
  const FclAnswer f = fclQuery(a, b);
  EXPECT_NEAR(f.distance_m, -0.01, 1e-5);
  EXPECT_NEAR(f.normal.x(), 1.0, 1e-4);
  X.p.x() = 0.11;
  b.setTransform(test::fclPose(X));
  b.computeAABB();
  const FclAnswer g = fclQuery(a, b);
  EXPECT_NEAR(g.distance_m, 0.01, 1e-9);
  EXPECT_NEAR(g.normal.x(), 1.0, 1e-9);
}

// The gap between the real shapes' projections on n (unit): by the separating-axis
// theorem a lower bound of the signed distance for every n (equal to it at the
// true normal). Our answers are such gaps (the closed forms' and MPR's alike).
double gapAlong(const ShapeInstance& a, const ShapeInstance& b, const Vec3& n) {
  const Vec3 sa = a.pose.act(supportLocal(*a.shape, a.pose.R.transpose() * n));
  const Vec3 sb = b.pose.act(supportLocal(*b.shape, b.pose.R.transpose() * -n));
  return (sb - sa).dot(n);
}

// x (world) in the shape, up to tol [m]; hulls are never claimed (no face list)
bool contains(const ShapeInstance& s, const Vec3& x, double tol) {
  const Vec3 l = s.pose.R.transpose() * (x - s.pose.p);
  const Shape& sh = *s.shape;
  const double hz = 0.5 * sh.length_m;
  switch (sh.kind) {
    case ShapeKind::kSphere:
      return l.norm() <= sh.radius_m + tol;
    case ShapeKind::kCapsule:
      return Vec3(l.x(), l.y(), l.z() - std::clamp(l.z(), -hz, hz)).norm() <= sh.radius_m + tol;
    case ShapeKind::kBox:
      return (l.cwiseAbs() - sh.half_extents_m).maxCoeff() <= tol;
    case ShapeKind::kCylinder:
      return std::hypot(l.x(), l.y()) <= sh.radius_m + tol && std::abs(l.z()) <= hz + tol;
    case ShapeKind::kHull:
      return false;
  }
  return false;
}

// A disagreement is FCL's when a certificate refutes FCL's answer: its signed
// distance below the gap along our normal (no pose can be deeper than a separating
// axis allows), or, apart, above the distance of our witness points (both checked
// to lie in their shapes); its normal when the gap along it is narrower than along
// ours (it is then not the maximising direction). Otherwise it counts as ours.
bool fclDistanceRefuted(const ShapeInstance& a, const ShapeInstance& b, const PairQuery& q,
                        double fcl_distance_m) {
  constexpr double kTol = 1e-9;
  if (fcl_distance_m < gapAlong(a, b, q.normal) - kTol) return true;
  return q.distance_m > 0.0 && contains(a, q.point_a, kTol) && contains(b, q.point_b, kTol) &&
         fcl_distance_m > (q.point_b - q.point_a).norm() + kTol;
}
bool fclNormalRefuted(const ShapeInstance& a, const ShapeInstance& b, const PairQuery& q,
                      const Vec3& fcl_normal) {
  return gapAlong(a, b, fcl_normal) < gapAlong(a, b, q.normal) - 1e-9;
}

// pairs our narrow phase answers in closed form (exact): a disagreement with FCL
// there must be FCL's
bool closedFormPair(ShapeKind a, ShapeKind b) {
  const auto ok = [](ShapeKind k) {
    return k == ShapeKind::kSphere || k == ShapeKind::kCapsule || k == ShapeKind::kBox;
  };
  const bool sphere_cylinder = (a == ShapeKind::kSphere && b == ShapeKind::kCylinder) ||
                               (a == ShapeKind::kCylinder && b == ShapeKind::kSphere);
  return sphere_cylinder || (ok(a) && ok(b));
}

struct Counts {
  long samples = 0, fcl_contacts = 0, ours = 0, missed = 0, phantom = 0;
  long shallow = 0, shallow_dist_err = 0, normal_checked = 0, normal_err = 0;
  long dist_err_ours = 0, normal_err_ours = 0, deep_err_ours = 0;  // not refuted as FCL's
  long deep = 0, deep_dist_err = 0;
  double max_shallow_err = 0.0, max_deep_err = 0.0;
  std::uint32_t max_support_calls = 0;
};

TEST(FclDifferential, EveryShapePairOnRandomPoses) {
  // 10^5 pose pairs per shape pair; 10^4 in the ASan build, which checks memory,
  // not the statistics (its thresholds are fractions; the samples are the first
  // ones of the same sequences), and where 10^5 took 84 s of CI's time and 2·10^4,
  // with the checks of FCL's own errors, 118 s
#if defined(__SANITIZE_ADDRESS__)
  long n = 10000;
#else
  long n = 100000;
#endif
  if (const char* e = std::getenv("HC_FCL_DIFF_SAMPLES")) n = std::max(1000L, std::atol(e));
  const auto sh = shapes();
  Counts total;
  std::printf("%-18s %8s %8s %7s %7s %8s %8s %6s %9s %8s %8s %6s %22s %7s\n", "pair", "contacts",
              "ours", "missed", "phantom", "shallow", "d>0.5mm", "ours?", "max|d| mm", "normals",
              ">0.1rad", "ours?", "deep: d>0.5mm/ours?/of", "support");
  for (std::size_t ka = 0; ka < sh.size(); ++ka) {
    for (std::size_t kb = ka; kb < sh.size(); ++kb) {
      std::mt19937 rng(static_cast<unsigned>(100 + 10 * ka + kb));
      std::uniform_real_distribution<double> u(0.0, 1.0);
      const double reach = sh[ka].bounding_radius_m + sh[kb].bounding_radius_m + 0.02;
      fcl::CollisionObjectd fa(test::fclGeometry(sh[ka]), fcl::Transform3d::Identity());
      fcl::CollisionObjectd fb(test::fclGeometry(sh[kb]), fcl::Transform3d::Identity());
      Counts c;
      for (long k = 0; k < n; ++k) {
        const Se3 Xa = randomRotation(rng);
        Se3 Xb = randomRotation(rng);
        Vec3 dir = randomRotation(rng).R.col(0);
        Xb.p = dir * (reach * u(rng));
        fa.setTransform(test::fclPose(Xa));
        fa.computeAABB();
        fb.setTransform(test::fclPose(Xb));
        fb.computeAABB();
        const FclAnswer f = fclQuery(fa, fb);
        const ShapeInstance ia{&sh[ka], Xa, kMargin}, ib{&sh[kb], Xb, kMargin};
        const PairQuery q = queryPair(ia, ib, {});
        ++c.samples;
        c.max_support_calls = std::max(c.max_support_calls, q.support_calls);
        c.fcl_contacts += f.distance_m <= kThreshold ? 1 : 0;
        c.ours += q.within_margin ? 1 : 0;
        if (f.distance_m < kThreshold - kBand && !q.within_margin) ++c.missed;
        if (q.within_margin && f.distance_m > kThreshold + kBand) ++c.phantom;
        if (!q.within_margin || f.distance_m > kThreshold) continue;
        const double err = std::abs(q.distance_m - f.distance_m);
        if (f.distance_m >= -kShallow) {
          ++c.shallow;
          if (err > kDistTol) {
            ++c.shallow_dist_err;
            c.dist_err_ours += fclDistanceRefuted(ia, ib, q, f.distance_m) ? 0 : 1;
          }
          c.max_shallow_err = std::max(c.max_shallow_err, err);
          if (std::abs(f.distance_m) >= 5e-4) {
            ++c.normal_checked;
            const double ang = std::acos(std::clamp(q.normal.dot(f.normal), -1.0, 1.0));
            if (ang > kNormalTol) {
              ++c.normal_err;
              c.normal_err_ours += fclNormalRefuted(ia, ib, q, f.normal) ? 0 : 1;
            }
          }
        } else {
          ++c.deep;
          if (err > kDistTol) {
            ++c.deep_dist_err;
            c.deep_err_ours += fclDistanceRefuted(ia, ib, q, f.distance_m) ? 0 : 1;
          }
          c.max_deep_err = std::max(c.max_deep_err, err);
        }
      }
      char name[32];
      std::snprintf(name, sizeof name, "%s-%s", shapeKindName(sh[ka].kind),
                    shapeKindName(sh[kb].kind));
      std::printf(
          "%-18s %8ld %8ld %7ld %7ld %8ld %8ld %6ld %9.3f %8ld %8ld %6ld %7ld/%6ld/%-7ld %7u\n",
          name, c.fcl_contacts, c.ours, c.missed, c.phantom, c.shallow, c.shallow_dist_err,
          c.dist_err_ours, 1e3 * c.max_shallow_err, c.normal_checked, c.normal_err,
          c.normal_err_ours, c.deep_dist_err, c.deep_err_ours, c.deep, c.max_support_calls);
      // per pair: no missed or phantom contact beyond 0.01 % of the samples; distance
      // errors > 0.5 mm and normal errors > 0.1 rad each on at most 1/4 of the shallow
      // contacts. Loose, and measured (10^5 samples per pair): libccd's MPR with the
      // normal search is not exact (at worst 13 % distance errors, box-cylinder, and
      // 20 % normal errors, capsule-hull; MPR alone: 25 % and more); FCL is not
      // exact either: on capsule-capsule and capsule-box, where our closed forms are
      // (they meet the analytic references in hc_collision_tests), FCL differs on
      // 2 % / 16 % and 1 % / 8 %
      EXPECT_LE(c.missed, c.samples / 10000) << name;
      EXPECT_LE(c.phantom, c.samples / 10000) << name;
      EXPECT_LE(c.shallow_dist_err, c.shallow / 4) << name;
      EXPECT_LE(c.normal_err, c.normal_checked / 4) << name;
      EXPECT_GT(c.shallow, c.samples / 50) << name << ": too few shallow contacts sampled";
      // the closed forms are exact: where FCL differs, a certificate must refute FCL
      // (measured: none left; FCL is off on capsule-capsule and capsule-box, its
      // GJK / EPA path, with deeper depths and narrower-gap normals)
      if (closedFormPair(sh[ka].kind, sh[kb].kind)) {
        EXPECT_LE(c.dist_err_ours, c.samples / 10000) << name;
        EXPECT_LE(c.normal_err_ours, c.samples / 10000) << name;
        EXPECT_LE(c.deep_err_ours, c.samples / 10000) << name;
      }
      total.samples += c.samples;
      total.missed += c.missed;
      total.phantom += c.phantom;
      total.shallow += c.shallow;
      total.shallow_dist_err += c.shallow_dist_err;
      total.normal_checked += c.normal_checked;
      total.normal_err += c.normal_err;
      total.dist_err_ours += c.dist_err_ours;
      total.normal_err_ours += c.normal_err_ours;
      total.deep += c.deep;
      total.deep_dist_err += c.deep_dist_err;
    }
  }
  std::printf(
      "total: %ld samples, %ld missed, %ld phantom, shallow distance errors > %.1f mm: "
      "%ld of %ld (%ld not refuted as FCL's), normal errors > %.2f rad: %ld of %ld (%ld not "
      "refuted); deep (> %.0f mm) distance errors: %ld of %ld (not judged: MPR's depth is not "
      "the minimal one)\n",
      total.samples, total.missed, total.phantom, 1e3 * kDistTol, total.shallow_dist_err,
      total.shallow, total.dist_err_ours, kNormalTol, total.normal_err, total.normal_checked,
      total.normal_err_ours, 1e3 * kShallow, total.deep_dist_err, total.deep);
}

}  // namespace
