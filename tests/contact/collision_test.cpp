// contact/: shapes, narrow phase (closed forms against analytic references and
// against libccd), manifolds, the CollisionWorld's filters and broad phases, the
// allocation guard over the whole contact phase.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/contact/collision_world.hpp"
#include "hc/contact/narrow_phase.hpp"
#include "humanoid_scene.hpp"

namespace {

using namespace hc::contact;
using hc::StatusCode;

Se3 randomPose(std::mt19937& rng, double box_m) {
  std::uniform_real_distribution<double> u(-box_m, box_m);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  Se3 X;
  X.R = q.toRotationMatrix();
  X.p = {u(rng), u(rng), u(rng)};
  return X;
}

Se3 at(double x, double y, double z) {
  Se3 X;
  X.p = {x, y, z};
  return X;
}

// ---- closed forms: analytic references ----

TEST(ClosedForm, SphereSphereIsTheCentreDistanceMinusTheRadii) {
  std::mt19937 rng(1);
  const Shape a = Shape::sphere(0.1), b = Shape::sphere(0.05);
  int checked = 0;
  for (int k = 0; k < 2000; ++k) {
    const ShapeInstance ia{&a, randomPose(rng, 0.2), 0.01};
    const ShapeInstance ib{&b, randomPose(rng, 0.2), 0.02};
    const PairQuery q = queryPair(ia, ib, {});
    const double ref = (ib.pose.p - ia.pose.p).norm() - 0.15;
    ASSERT_EQ(q.method, QueryMethod::kClosedForm);
    ASSERT_NEAR(q.distance_m, ref, 1e-12);
    ASSERT_EQ(q.within_margin, ref <= 0.03);
    ASSERT_NEAR((q.point_b - q.point_a).dot(q.normal), ref, 1e-12);
    ASSERT_NEAR(q.normal.dot((ib.pose.p - ia.pose.p).normalized()), 1.0, 1e-12);
    ++checked;
  }
  EXPECT_EQ(checked, 2000);
}

TEST(ClosedForm, CapsuleCasesWithKnownDistances) {
  const Shape cap = Shape::capsule(0.05, 0.4);  // segment z in [-0.2, 0.2]
  const Shape sph = Shape::sphere(0.03);
  // sphere beside the capsule's middle: distance = 0.2 - 0.05 - 0.03
  PairQuery q = queryPair({&cap, at(0, 0, 0)}, {&sph, at(0.2, 0, 0.1)}, {});
  EXPECT_NEAR(q.distance_m, 0.12, 1e-12);
  EXPECT_NEAR(q.normal.x(), 1.0, 1e-12);
  // beyond the cap: from the cap centre (0, 0, 0.2)
  q = queryPair({&cap, at(0, 0, 0)}, {&sph, at(0, 0.1, 0.3)}, {});
  EXPECT_NEAR(q.distance_m, std::sqrt(0.02) - 0.08, 1e-12);
  // two crossed capsules 0.07 apart on z: distance 0.07 - 0.1 = -0.03
  Se3 rot = at(0, 0, 0.07);
  rot.R = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitX()).toRotationMatrix();
  Se3 lay = at(0, 0, 0);
  lay.R = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitY()).toRotationMatrix();
  q = queryPair({&cap, lay}, {&cap, rot}, {});
  EXPECT_NEAR(q.distance_m, -0.03, 1e-12);
  EXPECT_NEAR(std::abs(q.normal.z()), 1.0, 1e-12);
  // parallel capsules side by side, offset along their axis
  q = queryPair({&cap, at(0, 0, 0)}, {&cap, at(0, 0.12, 0.3)}, {});
  EXPECT_NEAR(q.distance_m, 0.02, 1e-12);
}

// The closed forms agree with libccd's margin-inflated MPR where MPR answers.
TEST(ClosedForm, AgreesWithLibccdOnRandomPoses) {
  std::mt19937 rng(2);
  const Shape shapes[] = {Shape::sphere(0.06), Shape::capsule(0.04, 0.2)};
  NarrowPhaseConfig ccd_only;
  ccd_only.closed_forms = false;
  int compared = 0, off = 0;
  double worst_depth = 0.0, worst_normal = 0.0;
  for (int k = 0; k < 20000; ++k) {
    const Shape& a = shapes[k % 2];
    const Shape& b = shapes[(k / 2) % 2];
    const ShapeInstance ia{&a, randomPose(rng, 0.12), 0.005};
    const ShapeInstance ib{&b, randomPose(rng, 0.12), 0.005};
    const PairQuery cf = queryPair(ia, ib, {});
    const PairQuery mp = queryPair(ia, ib, ccd_only);
    ASSERT_EQ(mp.method, QueryMethod::kMpr);
    // away from the margin's boundary both must say the same
    if (std::abs(cf.distance_m - 0.01) > 1e-4) {
      ASSERT_EQ(cf.within_margin, mp.within_margin) << cf.distance_m;
    }
    // libccd's answer is a lower bound of the exact signed distance (a gap along a
    // direction), never above it
    if (mp.within_margin) {
      ASSERT_LE(mp.distance_m, cf.distance_m + 1e-9);
    }
    if (cf.within_margin && mp.within_margin && cf.distance_m > -0.01) {
      ++compared;
      const double e = std::abs(cf.distance_m - mp.distance_m);
      off += e > 5e-4 ? 1 : 0;
      worst_depth = std::max(worst_depth, e);
      worst_normal =
          std::max(worst_normal, std::acos(std::clamp(cf.normal.dot(mp.normal), -1.0, 1.0)));
    }
  }
  std::printf(
      "closed forms vs libccd MPR + normal search: %d pairs compared, %d off by > 0.5 mm, "
      "worst |distance| error %.2e m, worst normal angle %.2e rad\n",
      compared, off, worst_depth, worst_normal);
  EXPECT_GT(compared, 1000);
  // why the closed forms exist: MPR (even with the normal search) is off on crossed
  // capsules; bound how often
  EXPECT_LE(off, compared / 10);  // measured: 196 of 2303 (MPR alone: 860)
}

// ---- sphere–box and capsule–box closed forms ----

// the gap between the real shapes' projections on n (unit): a lower bound of the
// signed distance for every n, equal to it at the true normal (max over n)
double gapAlong(const ShapeInstance& a, const ShapeInstance& b, const Vec3& n) {
  const Vec3 sa = a.pose.act(supportLocal(*a.shape, a.pose.R.transpose() * n));
  const Vec3 sb = b.pose.act(supportLocal(*b.shape, b.pose.R.transpose() * -n));
  return (sb - sa).dot(n);
}

// the expected answer of one hand-built case, in the box's frame (box as B here:
// the normal from the round shape to the box)
struct BoxCase {
  const char* what;
  Vec3 p0, p1;  // the core segment (p0 == p1: a sphere)
  double radius_m;
  double distance_m;
  Vec3 normal;                  // from the round shape towards the box
  Vec3 on_box;                  // the witness on the box
  double on_box_tol_m = 1e-12;  // > 0 where the witness may be any point of a set
};

// A placed as `round` (sphere or capsule along p0 → p1), the box B at X; the
// expected figures are mapped through X, and both orders (box as A, box as B) checked
ShapeInstance roundAt(const Shape& s, const Se3& X, const Vec3& p0, const Vec3& p1) {
  Se3 P;
  P.p = X.act(0.5 * (p0 + p1));
  const Vec3 axis = X.R * (p1 - p0);
  if (axis.norm() > 0.0) {
    P.R = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), axis).toRotationMatrix();
  }
  return {&s, P, 0.0};
}

void checkBoxCase(const BoxCase& c, const Se3& X) {
  SCOPED_TRACE(c.what);
  const Shape box = Shape::box({0.1, 0.2, 0.3});
  const double len = (c.p1 - c.p0).norm();
  const Shape round = len > 0.0 ? Shape::capsule(c.radius_m, len) : Shape::sphere(c.radius_m);
  const ShapeInstance r = roundAt(round, X, c.p0, c.p1);
  const ShapeInstance b{&box, X, 0.0};
  const Vec3 n = X.R * c.normal.normalized();
  const Vec3 on_box = X.act(c.on_box);
  // round as A
  PairQuery q = queryPair(r, b, {});
  EXPECT_EQ(q.method, QueryMethod::kClosedForm);
  EXPECT_NEAR(q.distance_m, c.distance_m, 1e-12);
  EXPECT_NEAR((q.normal - n).norm(), 0.0, 1e-9);
  EXPECT_NEAR((q.point_b - on_box).norm(), 0.0, c.on_box_tol_m);
  EXPECT_NEAR((q.point_b - q.point_a - q.distance_m * q.normal).norm(), 0.0, 1e-12);
  // box as A: the same contact seen from the other side
  q = queryPair(b, r, {});
  EXPECT_NEAR(q.distance_m, c.distance_m, 1e-12);
  EXPECT_NEAR((q.normal + n).norm(), 0.0, 1e-9);
  EXPECT_NEAR((q.point_a - on_box).norm(), 0.0, c.on_box_tol_m);
  EXPECT_NEAR((q.point_b - q.point_a - q.distance_m * q.normal).norm(), 0.0, 1e-12);
}

// box half extents (0.1, 0.2, 0.3): cases with their distance, normal and witness
// on the box worked out by hand
std::vector<BoxCase> boxCases() {
  const double r = 0.05, rc = 0.02;
  const Vec3 v(0.1, 0.2, 0.3);  // a vertex
  const Vec3 u = Vec3(1, 1, 1).normalized();
  const Vec3 w = Vec3(1, -1, 0).normalized();
  return {
      // spheres: face, edge, vertex regions; inside (least-penetration face)
      {"sphere, face", {0.2, 0.05, 0.1}, {0.2, 0.05, 0.1}, r, 0.05, {-1, 0, 0}, {0.1, 0.05, 0.1}},
      {"sphere, edge",
       {0.2, 0.3, 0.0},
       {0.2, 0.3, 0.0},
       r,
       std::sqrt(0.02) - r,
       {-1, -1, 0},
       {0.1, 0.2, 0.0}},
      {"sphere, vertex", {0.2, 0.3, 0.4}, {0.2, 0.3, 0.4}, r, std::sqrt(0.03) - r, {-1, -1, -1}, v},
      {"sphere, centre inside near +x",
       {0.08, 0.0, 0.0},
       {0.08, 0.0, 0.0},
       r,
       -0.07,
       {-1, 0, 0},
       {0.1, 0.0, 0.0}},
      {"sphere, centre inside near -y",
       {0.0, -0.19, 0.1},
       {0.0, -0.19, 0.1},
       r,
       -0.06,
       {0, 1, 0},
       {0.0, -0.2, 0.1}},
      {"sphere, centre on the face",
       {0.1, 0.0, 0.0},
       {0.1, 0.0, 0.0},
       r,
       -0.05,
       {-1, 0, 0},
       {0.1, 0.0, 0.0}},
      // capsules apart: over a face (parallel: any point of the overlap), edge, vertex
      {"capsule parallel over the top face",
       {-0.05, 0, 0.35},
       {0.05, 0, 0.35},
       rc,
       0.03,
       {0, 0, -1},
       {0.0, 0.0, 0.3},
       0.05 + 1e-12},
      {"capsule parallel, half over the top face",
       {0.05, 0, 0.35},
       {0.25, 0, 0.35},
       rc,
       0.03,
       {0, 0, -1},
       {0.075, 0.0, 0.3},
       0.025 + 1e-12},
      {"capsule across the x-z edge",
       {0.2, -0.1, 0.4},
       {0.2, 0.1, 0.4},
       rc,
       std::sqrt(0.02) - rc,
       {-1, 0, -1},
       {0.1, 0.0, 0.3}},
      {"capsule skew past a vertex", v + 0.1 * u - 0.08 * w, v + 0.1 * u + 0.08 * w, rc, 0.1 - rc,
       -u, v},
      {"capsule end towards a face",
       {0.0, 0.0, 0.34},
       {0.0, 0.1, 0.6},
       rc,
       0.02,
       {0, 0, -1},
       {0.0, 0.0, 0.3}},
      // capsules into the box: endpoint inside, parallel inside, a long one through
      // an edge (the least overlap is across the edge, not along a face normal)
      {"capsule end inside, into the top face",
       {0.0, 0.0, 0.28},
       {0.0, 0.0, 0.6},
       rc,
       -0.04,
       {0, 0, -1},
       {0.0, 0.0, 0.3}},
      {"capsule parallel inside under the top face",
       {-0.05, 0, 0.29},
       {0.05, 0, 0.29},
       rc,
       -0.03,
       {0, 0, -1},
       {0.0, 0.0, 0.3}},
      {"capsule through the y-z edge",
       {0.0, 0.0, 0.49},
       {0.0, 0.45, 0.04},
       rc,
       -(0.01 / std::sqrt(2.0) + rc),
       {0, -1, -1},
       {0.0, 0.2, 0.3}},
      {"capsule core on the face",
       {0.1, -0.1, 0.0},
       {0.1, 0.1, 0.0},
       rc,
       -rc,
       {-1, 0, 0},
       {0.1, 0.0, 0.0}},
  };
}

TEST(BoxClosedForm, HandBuiltCasesInTheBoxFrameAndPlaced) {
  std::mt19937 rng(21);
  for (const BoxCase& c : boxCases()) {
    checkBoxCase(c, Se3{});
    for (int k = 0; k < 4; ++k) checkBoxCase(c, randomPose(rng, 1.0));
  }
}

// An independent reference for a round shape (a sphere's centre, a capsule's
// segment, grown by its radius) and a box: the signed distance of the cores is
// the signed distance from the origin to the hull of their Minkowski difference
// B − A (the pairwise differences of their vertices: ≤ 16 points), found by brute
// force over the hull's faces (every triple of points with all the others on one
// side): origin inside, the nearest face plane; outside, the nearest point of the
// face triangles (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closestOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  const double den = 1.0 / (va + vb + vc);
  return a + ab * (vb * den) + ac * (vc * den);
}

struct HullReference {
  double distance;  // signed, from the origin to the hull
  Vec3 nearest;     // outside: the hull's nearest point
};

HullReference originToHull(const std::vector<Vec3>& pts) {
  const std::size_t n = pts.size();
  double scale = 0.0;
  for (const Vec3& p : pts) scale = std::max(scale, p.norm());
  const double tol = 1e-12 * std::max(scale, 1e-3);
  double max_plane = -1e300, nearest = 1e300;
  Vec3 nearest_p = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      for (std::size_t k = j + 1; k < n; ++k) {
        Vec3 nrm = (pts[j] - pts[i]).cross(pts[k] - pts[i]);
        if (nrm.norm() <= 1e-9 * scale * scale) continue;  // collinear
        nrm.normalize();
        int above = 0, below = 0;
        for (const Vec3& p : pts) {
          const double h = nrm.dot(p - pts[i]);
          above += h > tol ? 1 : 0;
          below += h < -tol ? 1 : 0;
        }
        if (above > 0 && below > 0) continue;  // not a face
        if (above > 0) nrm = -nrm;             // outward
        max_plane = std::max(max_plane, -nrm.dot(pts[i]));
        const Vec3 c = closestOnTriangle(Vec3::Zero(), pts[i], pts[j], pts[k]);
        if (c.norm() < nearest) nearest = c.norm(), nearest_p = c;
      }
    }
  }
  if (max_plane <= 0.0) return {max_plane, Vec3::Zero()};
  return {nearest, nearest_p};
}

// the core vertices (box corners; a capsule's segment ends; a sphere's centre) in
// the world, and the radius the core is grown by
std::pair<std::vector<Vec3>, double> coreVertices(const ShapeInstance& s) {
  std::vector<Vec3> v;
  if (s.shape->kind == ShapeKind::kBox) {
    for (int c = 0; c < 8; ++c) {
      const Vec3& h = s.shape->half_extents_m;
      v.push_back(
          s.pose.act(Vec3(c & 1 ? h.x() : -h.x(), c & 2 ? h.y() : -h.y(), c & 4 ? h.z() : -h.z())));
    }
    return {v, 0.0};
  }
  const Vec3 half = s.pose.R.col(2) * (0.5 * s.shape->length_m);
  v.push_back(s.pose.p - half);
  if (s.shape->kind == ShapeKind::kCapsule) v.push_back(s.pose.p + half);
  return {v, s.shape->radius_m};
}

HullReference roundBoxReference(const ShapeInstance& a, const ShapeInstance& b) {
  const auto [va, ra] = coreVertices(a);
  const auto [vb, rb] = coreVertices(b);
  std::vector<Vec3> diff;
  for (const Vec3& x : vb) {
    for (const Vec3& y : va) diff.push_back(x - y);
  }
  HullReference r = originToHull(diff);
  r.distance -= ra + rb;
  return r;
}

// On random poses against that reference: the distance, the normal when apart,
// and the answer's own consistency (the gap between the shapes' projections on
// its normal is its distance; the witnesses are the support points along ±n).
TEST(BoxClosedForm, ExactAgainstTheMinkowskiHullOnRandomPoses) {
  std::mt19937 rng(22);
  const Shape box = Shape::box({0.06, 0.03, 0.09});
  const Shape rounds[] = {Shape::sphere(0.05), Shape::capsule(0.04, 0.15),
                          Shape::capsule(0.01, 0.3)};
  int apart = 0, inside = 0, edges = 0;
  double worst = 0.0;
  for (int k = 0; k < 3000; ++k) {
    const Shape& rs = rounds[k % 3];
    const ShapeInstance b{&box, randomPose(rng, 0.1), 0.0};
    const ShapeInstance r{&rs, randomPose(rng, 0.1), 0.0};
    const bool box_first = k % 2 == 0;
    const ShapeInstance& a = box_first ? b : r;
    const ShapeInstance& c = box_first ? r : b;
    const PairQuery q = queryPair(a, c, {});
    ASSERT_EQ(q.method, QueryMethod::kClosedForm);
    const HullReference ref = roundBoxReference(a, c);
    ASSERT_NEAR(q.distance_m, ref.distance, 1e-9) << k;
    worst = std::max(worst, std::abs(q.distance_m - ref.distance));
    ASSERT_NEAR(q.normal.norm(), 1.0, 1e-12);
    if (ref.distance + rs.radius_m > 1e-6) {  // the cores apart: one normal
      ASSERT_NEAR((q.normal - ref.nearest.normalized()).norm(), 0.0, 1e-6) << k;
    }
    ASSERT_NEAR(gapAlong(a, c, q.normal), q.distance_m, 1e-9) << k;
    ASSERT_NEAR((q.point_b - q.point_a - q.distance_m * q.normal).norm(), 0.0, 1e-9) << k;
    ASSERT_NEAR(q.point_a.dot(q.normal),
                a.pose.act(supportLocal(*a.shape, a.pose.R.transpose() * q.normal)).dot(q.normal),
                1e-9);
    ASSERT_NEAR(q.point_b.dot(q.normal),
                c.pose.act(supportLocal(*c.shape, c.pose.R.transpose() * -q.normal)).dot(q.normal),
                1e-9);
    (q.distance_m > 0 ? apart : inside)++;
    // an edge axis: the core inside the box, the normal along no face normal of it
    const Vec3 nl = (b.pose.R.transpose() * q.normal).cwiseAbs();
    edges += q.distance_m < -rs.radius_m && nl.maxCoeff() < 1.0 - 1e-6 ? 1 : 0;
  }
  std::printf(
      "box closed forms against the Minkowski hull on 3000 poses: %d apart, %d penetrating "
      "(%d across a box edge); worst |distance error| %.2e m\n",
      apart, inside, edges, worst);
  EXPECT_GT(apart, 300);
  EXPECT_GT(inside, 300);
  EXPECT_GT(edges, 10);
}

// Box against box: hand-built cases with known answers (face, parallel edges,
// corner to corner, crossed edges), in the world and placed by a random pose
TEST(BoxBoxClosedForm, HandBuiltCases) {
  const Shape a = Shape::box({0.1, 0.1, 0.1}), b = Shape::box({0.05, 0.05, 0.05});
  struct Case {
    const char* what;
    Se3 Xb;
    double distance_m;
    Vec3 normal;
  };
  Se3 crossed = at(0.0, 0.0, 0.1 + 0.05 * std::sqrt(2.0) + 0.004);
  // B's edge along y, rotated 45 deg about x: its edge (along x) 4 mm above A's top
  crossed.R = Eigen::AngleAxisd(M_PI / 4, Vec3::UnitX()).toRotationMatrix();
  Se3 diag_edges = at(0.2, 0.0, 0.0);
  diag_edges.R = Eigen::AngleAxisd(M_PI / 4, Vec3::UnitZ()).toRotationMatrix();
  diag_edges.p.x() = 0.1 + 0.05 * std::sqrt(2.0) + 0.003;
  const double c = 0.003 / std::sqrt(3.0);
  const Case cases[] = {
      {"face, 4 mm apart", at(0.02, 0.03, 0.154), 0.004, Vec3::UnitZ()},
      {"face, 3 mm deep", at(0.02, 0.03, 0.147), -0.003, Vec3::UnitZ()},
      {"parallel edges, 3 and 4 mm apart", at(0.153, 0.154, 0.0), 0.005, Vec3(0.6, 0.8, 0.0)},
      {"corner to corner", at(0.15 + c, 0.15 + c, 0.15 + c), 0.003,
       Vec3(1.0, 1.0, 1.0).normalized()},
      {"B's edge on A's face, 4 mm apart", crossed, 0.004, Vec3::UnitZ()},
      {"B's vertical edge against A's face", diag_edges, 0.003, Vec3::UnitX()},
  };
  std::mt19937 rng(31);
  for (const Case& k : cases) {
    SCOPED_TRACE(k.what);
    for (int placed = 0; placed < 4; ++placed) {
      const Se3 X = placed == 0 ? Se3{} : randomPose(rng, 0.2);
      Se3 Xb = k.Xb;
      Xb.R = X.R * k.Xb.R;
      Xb.p = X.act(k.Xb.p);
      for (const bool swap : {false, true}) {
        const ShapeInstance ia{&a, X, 0.01}, ib{&b, Xb, 0.01};
        const PairQuery q = swap ? queryPair(ib, ia, {}) : queryPair(ia, ib, {});
        EXPECT_EQ(q.method, QueryMethod::kClosedForm);
        EXPECT_TRUE(q.within_margin);
        EXPECT_NEAR(q.distance_m, k.distance_m, 1e-12);
        const Vec3 n = X.R * k.normal * (swap ? -1.0 : 1.0);
        EXPECT_NEAR((q.normal - n).norm(), 0.0, 1e-9) << q.normal.transpose();
        EXPECT_NEAR((q.point_b - q.point_a - q.distance_m * q.normal).norm(), 0.0, 1e-12);
      }
    }
  }
}

// box-box against the Minkowski-hull reference (64 vertex differences) on random
// poses: distance, normal when apart, the witnesses on the shapes; counted by
// the kind of answer, so each branch is shown to be exercised: penetration across
// an edge axis, and apart with a normal along no face nor edge-cross axis (corner
// or edge closest: the edge-box search)
TEST(BoxBoxClosedForm, ExactAgainstTheMinkowskiHullOnRandomPoses) {
  std::mt19937 rng(32);
  const Shape s1 = Shape::box({0.06, 0.03, 0.09}), s2 = Shape::box({0.12, 0.08, 0.02});
  int apart = 0, inside = 0, edge_axis = 0, off_axes = 0;
  double worst = 0.0;
  // the reference is brute force (every triple of the 64 points, each checked
  // against all of them): 250 poses take about 1 s optimised and over 300 s in
  // the ASan build's -O0, which checks memory, not the statistics: there the
  // first 12 poses of the same sequence, and no branch counts
#if defined(__SANITIZE_ADDRESS__)
  constexpr int kPoses = 12;
#else
  constexpr int kPoses = 250;
#endif
  for (int k = 0; k < kPoses; ++k) {
    const ShapeInstance a{&s1, randomPose(rng, 0.12), 0.0}, b{&s2, randomPose(rng, 0.12), 0.0};
    const PairQuery q = queryPair(a, b, {});
    ASSERT_EQ(q.method, QueryMethod::kClosedForm);
    const HullReference ref = roundBoxReference(a, b);
    ASSERT_NEAR(q.distance_m, ref.distance, 1e-9) << k;
    worst = std::max(worst, std::abs(q.distance_m - ref.distance));
    ASSERT_NEAR(q.normal.norm(), 1.0, 1e-12);
    if (ref.distance > 1e-6) {
      ASSERT_NEAR((q.normal - ref.nearest.normalized()).norm(), 0.0, 1e-6) << k;
    }
    ASSERT_NEAR(gapAlong(a, b, q.normal), q.distance_m, 1e-9) << k;
    ASSERT_NEAR((q.point_b - q.point_a - q.distance_m * q.normal).norm(), 0.0, 1e-9) << k;
    for (const auto& [s, p] : {std::pair{a, q.point_a}, std::pair{b, q.point_b}}) {
      const Vec3 l = s.pose.R.transpose() * (p - s.pose.p);
      ASSERT_LE((l.cwiseAbs() - s.shape->half_extents_m).maxCoeff(), 1e-9) << k;
    }
    // the normal against the 15 axes
    const Vec3 na = (a.pose.R.transpose() * q.normal).cwiseAbs();
    const Vec3 nb = (b.pose.R.transpose() * q.normal).cwiseAbs();
    const bool face = na.maxCoeff() > 1.0 - 1e-9 || nb.maxCoeff() > 1.0 - 1e-9;
    bool cross = false;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        const Vec3 c = a.pose.R.col(i).cross(b.pose.R.col(j));
        cross = cross || (c.norm() > 1e-6 && std::abs(c.normalized().dot(q.normal)) > 1.0 - 1e-9);
      }
    }
    (q.distance_m > 0 ? apart : inside)++;
    edge_axis += q.distance_m < 0 && !face && cross ? 1 : 0;
    off_axes += q.distance_m > 0 && !face && !cross ? 1 : 0;
  }
  std::printf(
      "box-box against the Minkowski hull on %d poses: %d apart (%d along none of the 15 "
      "axes), %d penetrating (%d along an edge axis); worst |distance error| %.2e m\n",
      kPoses, apart, off_axes, inside, edge_axis, worst);
  if (kPoses >= 250) {
    EXPECT_GT(apart, 50);
    EXPECT_GT(inside, 50);
    EXPECT_GT(edge_axis, 5);
    EXPECT_GT(off_axes, 5);
  }
}

// Against libccd's MPR (closed_forms = false, the path these pairs took before):
// the same contacts away from the margin's boundary, MPR's answer never more than
// the exact one (it is a gap along a direction), and close on shallow contacts.
TEST(BoxClosedForm, AgreesWithLibccdOnRandomPoses) {
  std::mt19937 rng(23);
  const Shape box = Shape::box({0.06, 0.03, 0.09});
  const Shape rounds[] = {Shape::sphere(0.05), Shape::capsule(0.04, 0.15)};
  NarrowPhaseConfig ccd_only;
  ccd_only.closed_forms = false;
  int compared[2] = {0, 0}, off[2] = {0, 0};
  for (int k = 0; k < 20000; ++k) {
    const int kind = k % 2;
    const ShapeInstance r{&rounds[kind], randomPose(rng, 0.12), 0.005};
    const ShapeInstance b{&box, randomPose(rng, 0.12), 0.005};
    const ShapeInstance& a = k % 4 < 2 ? r : b;
    const ShapeInstance& c = k % 4 < 2 ? b : r;
    const PairQuery cf = queryPair(a, c, {});
    const PairQuery mp = queryPair(a, c, ccd_only);
    ASSERT_EQ(cf.method, QueryMethod::kClosedForm);
    ASSERT_EQ(mp.method, QueryMethod::kMpr);
    if (std::abs(cf.distance_m - 0.01) > 1e-4) {
      ASSERT_EQ(cf.within_margin, mp.within_margin) << k << " " << cf.distance_m;
    }
    if (!mp.within_margin) continue;
    ASSERT_LE(mp.distance_m, cf.distance_m + 1e-9) << k;
    if (cf.distance_m > -0.01) {
      ++compared[kind];
      off[kind] += std::abs(cf.distance_m - mp.distance_m) > 5e-4 ? 1 : 0;
    }
  }
  std::printf(
      "box closed forms vs libccd MPR + normal search: sphere-box %d of %d off by > 0.5 mm, "
      "capsule-box %d of %d\n",
      off[0], compared[0], off[1], compared[1]);
  EXPECT_GT(compared[0], 1000);
  EXPECT_GT(compared[1], 1000);
  // MPR's overestimated depths (the reason for the closed forms); bounded so that
  // a broken closed form (off everywhere) fails
  EXPECT_LE(off[0], compared[0] / 4);
  EXPECT_LE(off[1], compared[1] / 4);
}

TEST(BoxClosedForm, CapsuleLyingOnABoxGivesBothEnds) {
  // the capsule's core parallel to the table top: 2 mm into it, 3 mm apart (within
  // the margins), and 50 mm into it (the core itself 10 mm under the top face)
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const Shape cap = Shape::capsule(0.04, 0.3);
  for (const double depth : {0.002, -0.003, 0.05}) {
    Se3 X = at(0.1, 0.05, 0.02 + 0.04 - depth);
    X.R = Eigen::AngleAxisd(0.7, Vec3::UnitZ()).toRotationMatrix() *
          Eigen::AngleAxisd(M_PI / 2, Vec3::UnitX()).toRotationMatrix();
    const ShapeInstance a{&cap, X, 0.002}, b{&table, at(0, 0, 0), 0.002};
    const PairQuery q = queryPair(a, b, {});
    ASSERT_EQ(q.method, QueryMethod::kClosedForm);
    EXPECT_NEAR(q.distance_m, -depth, 1e-12);
    EXPECT_NEAR(q.normal.z(), -1.0, 1e-12);
    const Manifold m = buildManifold(a, b, q, {});
    ASSERT_EQ(m.count, 2u) << depth;
    EXPECT_NEAR((m.points[0].point_a - m.points[1].point_a).norm(), 0.3, 1e-9);
    for (std::size_t i = 0; i < m.count; ++i) {
      EXPECT_NEAR(m.points[i].distance_m, -depth, 1e-9);
      EXPECT_NEAR(m.points[i].point_b.z(), 0.02, 1e-9);
    }
  }
}

// ---- sphere–cylinder closed form ----

TEST(CylinderClosedForm, HandBuiltCasesAndRandomPosesAgainstTheDiscTimesInterval) {
  const Shape cyl = Shape::cylinder(0.05, 0.2);  // ρ <= 0.05, |z| <= 0.1
  const Shape sph = Shape::sphere(0.02);
  struct Case {
    const char* what;
    Vec3 c;  // the sphere's centre in the cylinder's frame
    double distance_m;
    Vec3 normal;  // cylinder → sphere
    Vec3 on_cylinder;
  };
  const double s2 = std::sqrt(0.5);
  const Case cases[] = {
      {"side", {0.0, 0.09, 0.03}, 0.02, {0, 1, 0}, {0.0, 0.05, 0.03}},
      {"cap", {0.01, -0.02, -0.15}, 0.03, {0, 0, -1}, {0.01, -0.02, -0.1}},
      {"rim",
       {0.08 * s2, 0.08 * s2, 0.13},
       std::sqrt(0.03 * 0.03 + 0.03 * 0.03) - 0.02,
       {s2 * s2, s2 * s2, s2},
       {0.05 * s2, 0.05 * s2, 0.1}},
      {"inside near the side", {0.04, 0.0, 0.0}, -0.03, {1, 0, 0}, {0.05, 0.0, 0.0}},
      {"inside near the cap", {0.0, 0.01, 0.095}, -0.025, {0, 0, 1}, {0.0, 0.01, 0.1}},
      {"on the axis, at the middle", {0.0, 0.0, 0.0}, -0.07, {1, 0, 0}, {0.05, 0.0, 0.0}},
  };
  std::mt19937 rng(25);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    for (int k = 0; k < 5; ++k) {
      const Se3 X = k == 0 ? Se3{} : randomPose(rng, 1.0);
      const ShapeInstance a{&cyl, X, 0.0}, b{&sph, at(0, 0, 0), 0.0};
      ShapeInstance s = b;
      s.pose.p = X.act(c.c);
      PairQuery q = queryPair(a, s, {});
      EXPECT_EQ(q.method, QueryMethod::kClosedForm);
      EXPECT_NEAR(q.distance_m, c.distance_m, 1e-12);
      EXPECT_NEAR((q.normal - X.R * c.normal.normalized()).norm(), 0.0, 1e-9);
      EXPECT_NEAR((q.point_a - X.act(c.on_cylinder)).norm(), 0.0, 1e-12);
      EXPECT_NEAR((q.point_b - q.point_a - q.distance_m * q.normal).norm(), 0.0, 1e-12);
      q = queryPair(s, a, {});  // the other order
      EXPECT_NEAR(q.distance_m, c.distance_m, 1e-12);
      EXPECT_NEAR((q.normal + X.R * c.normal.normalized()).norm(), 0.0, 1e-9);
      EXPECT_NEAR((q.point_b - X.act(c.on_cylinder)).norm(), 0.0, 1e-12);
    }
  }
  // random poses: the signed distance of a point to a disc × interval (outside:
  // the hypotenuse of the radial and axial excesses; inside: the smaller margin),
  // minus the radius; the gap along the normal; MPR never above it
  NarrowPhaseConfig ccd_only;
  ccd_only.closed_forms = false;
  int inside = 0, mpr_off = 0, compared = 0;
  for (int k = 0; k < 5000; ++k) {
    const ShapeInstance a{&cyl, randomPose(rng, 0.1), 0.005};
    const ShapeInstance b{&sph, randomPose(rng, 0.1), 0.005};
    const Vec3 l = a.pose.R.transpose() * (b.pose.p - a.pose.p);
    const double er = std::hypot(l.x(), l.y()) - 0.05, ez = std::abs(l.z()) - 0.1;
    const double ref =
        (er > 0 || ez > 0 ? std::hypot(std::max(er, 0.0), std::max(ez, 0.0)) : std::max(er, ez)) -
        0.02;
    const PairQuery q = k % 2 == 0 ? queryPair(a, b, {}) : queryPair(b, a, {});
    ASSERT_NEAR(q.distance_m, ref, 1e-12) << k;
    ASSERT_NEAR(k % 2 == 0 ? gapAlong(a, b, q.normal) : gapAlong(b, a, q.normal), ref, 1e-9);
    inside += ref < -0.02 ? 1 : 0;
    const PairQuery m = queryPair(a, b, ccd_only);
    if (std::abs(ref - 0.01) > 1e-4) {
      ASSERT_EQ(m.within_margin, q.within_margin) << k;
    }
    if (m.within_margin) {
      ASSERT_LE(m.distance_m, ref + 1e-9);
      ++compared;
      mpr_off += std::abs(m.distance_m - ref) > 5e-4 ? 1 : 0;
    }
  }
  std::printf("sphere-cylinder: %d of 5000 centres inside; MPR off by > 0.5 mm on %d of %d\n",
              inside, mpr_off, compared);
  EXPECT_GT(inside, 100);
  EXPECT_GT(compared, 1000);
}

// queryPair and buildManifold on the closed forms against a box or a cylinder, and
// box-box (the humanoid scene, in TheContactPhaseDoesNotAllocate, has no sphere-box
// pair)
TEST(BoxClosedForm, DoesNotAllocate) {
  std::mt19937 rng(24);
  const Shape box = Shape::box({0.06, 0.03, 0.09});
  const Shape cyl = Shape::cylinder(0.05, 0.12);
  const Shape rounds[] = {Shape::sphere(0.05), Shape::capsule(0.04, 0.15)};
  std::vector<std::pair<ShapeInstance, ShapeInstance>> pairs;
  for (int k = 0; k < 3000; ++k) {
    const ShapeInstance r{&rounds[k % 3 == 2 ? 0 : k % 2], randomPose(rng, 0.1), 0.005};
    const ShapeInstance b{k % 3 == 2 ? &cyl : &box, randomPose(rng, 0.1), 0.005};
    pairs.emplace_back(k % 4 < 2 ? r : b, k % 4 < 2 ? b : r);
  }
  for (int k = 0; k < 1000; ++k) {  // box-box, every branch (see the hull test)
    pairs.emplace_back(ShapeInstance{&box, randomPose(rng, 0.1), 0.005},
                       ShapeInstance{&box, randomPose(rng, 0.1), 0.005});
  }
  std::size_t points = 0;
  hc::test::AllocGuard g;
  for (const auto& [a, b] : pairs) {
    const PairQuery q = queryPair(a, b, {});
    if (q.within_margin) points += buildManifold(a, b, q, {}).count;
  }
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_GT(points, 500u);
}

// ---- libccd on the other shapes: references ----

TEST(Mpr, BoxOnBoxDepthNormalAndMarginDistance) {
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const Shape box = Shape::box({0.1, 0.1, 0.1});
  // the box's bottom 3 mm into the table top (z = 0.02)
  NarrowPhaseConfig mpr;  // box-box has a closed form: MPR only when it is off
  mpr.closed_forms = false;
  PairQuery q = queryPair({&table, at(0, 0, 0), 0.0}, {&box, at(0.05, 0.02, 0.117), 0.0}, mpr);
  ASSERT_TRUE(q.within_margin);
  EXPECT_EQ(q.method, QueryMethod::kMpr);
  EXPECT_NEAR(q.distance_m, -0.003, 1e-6);
  EXPECT_NEAR(q.normal.z(), 1.0, 1e-6);  // from A (table) to B (box)
  EXPECT_GT(q.support_calls, 0u);
  // 4 mm apart, margins 3 + 2 mm: within the margin, distance +4 mm
  q = queryPair({&table, at(0, 0, 0), 0.003}, {&box, at(0.05, 0.02, 0.124), 0.002}, mpr);
  ASSERT_TRUE(q.within_margin);
  EXPECT_NEAR(q.distance_m, 0.004, 1e-6);
  EXPECT_NEAR(q.point_a.z(), 0.02, 1e-6);
  EXPECT_NEAR(q.point_b.z(), 0.024, 1e-6);
  // 6 mm apart: beyond the margins
  q = queryPair({&table, at(0, 0, 0), 0.003}, {&box, at(0.05, 0.02, 0.126), 0.002}, mpr);
  EXPECT_FALSE(q.within_margin);
  EXPECT_FALSE(intersect({&table, at(0, 0, 0)}, {&box, at(0.05, 0.02, 0.126)}, {}));
  EXPECT_TRUE(intersect({&table, at(0, 0, 0)}, {&box, at(0.05, 0.02, 0.11)}, {}));
  EXPECT_TRUE(intersectGjk({&table, at(0, 0, 0)}, {&box, at(0.05, 0.02, 0.11)}, {}));
  EXPECT_FALSE(intersectGjk({&table, at(0, 0, 0)}, {&box, at(0.05, 0.02, 0.13)}, {}));
}

TEST(Mpr, CylinderAndHullSupportAndDistance) {
  const Shape cyl = Shape::cylinder(0.05, 0.2);
  const Shape hull = test::tetraTool();  // octahedron, x/y tips at 0.04, z tips at 0.06
  // cylinder standing at the origin; the hull's −x tip 2 mm from its side
  PairQuery q = queryPair({&cyl, at(0, 0, 0), 0.005}, {&hull, at(0.092, 0, 0), 0.0}, {});
  ASSERT_TRUE(q.within_margin);
  EXPECT_NEAR(q.distance_m, 0.002, 1e-5);
  EXPECT_NEAR(q.normal.x(), 1.0, 1e-3);
  // the hull's top z tip 1 mm into the cylinder's bottom cap
  q = queryPair({&hull, at(0, 0, -0.159), 0.0}, {&cyl, at(0, 0, 0), 0.0}, {});
  ASSERT_TRUE(q.within_margin);
  EXPECT_NEAR(q.distance_m, -0.001, 1e-5);
  EXPECT_NEAR(q.normal.z(), 1.0, 1e-3);
}

TEST(Mpr, IterationCapIsHonoured) {
  const Shape a = Shape::cylinder(0.05, 0.2), b = Shape::box({0.1, 0.02, 0.03});
  NarrowPhaseConfig c;
  std::mt19937 rng(3);
  std::uint32_t worst = 0;
  for (int k = 0; k < 2000; ++k) {
    const PairQuery q =
        queryPair({&a, randomPose(rng, 0.1), 0.003}, {&b, randomPose(rng, 0.1), 0.003}, c);
    worst = std::max(worst, q.support_calls);
  }
  c.max_iterations = 2;
  std::uint32_t capped = 0;
  for (int k = 0; k < 2000; ++k) {
    const PairQuery q =
        queryPair({&a, randomPose(rng, 0.1), 0.003}, {&b, randomPose(rng, 0.1), 0.003}, c);
    capped = std::max(capped, q.support_calls);
  }
  std::printf("support calls per MPR query: max %u (cap 100), %u (cap 2)\n", worst, capped);
  EXPECT_LT(capped, worst);
}

// ---- manifolds ----

TEST(Manifold, BoxFlatOnATableHasItsFourCorners) {
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const Shape box = Shape::box({0.1, 0.05, 0.1});
  const ShapeInstance a{&table, at(0, 0, 0), 0.002}, b{&box, at(0.1, 0.1, 0.119), 0.002};
  const PairQuery q = queryPair(a, b, {});
  const Manifold m = buildManifold(a, b, q, {});
  ASSERT_EQ(m.count, 4u);
  std::set<std::pair<int, int>> corners;
  for (std::size_t i = 0; i < m.count; ++i) {
    EXPECT_NEAR(m.points[i].distance_m, -0.001, 1e-9);
    EXPECT_NEAR(m.points[i].point_a.z(), 0.02, 1e-9);
    EXPECT_NEAR(m.points[i].point_b.z(), 0.019, 1e-9);
    corners.insert({m.points[i].point_b.x() > 0.1 ? 1 : 0, m.points[i].point_b.y() > 0.1 ? 1 : 0});
  }
  EXPECT_EQ(corners.size(), 4u);
}

TEST(Manifold, TiltedBoxKeepsOnlyTheCornersWithinTheMargin) {
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const Shape box = Shape::box({0.1, 0.1, 0.1});
  Se3 X = at(0, 0, 0.119);
  X.R = Eigen::AngleAxisd(0.05, Vec3::UnitY()).toRotationMatrix();  // one side 10 mm up
  X.p.z() = 0.02 + 0.1 * std::cos(0.05) + 0.1 * std::sin(0.05) - 0.001;
  const ShapeInstance a{&table, at(0, 0, 0), 0.001}, b{&box, X, 0.001};
  const Manifold m = buildManifold(a, b, queryPair(a, b, {}), {});
  ASSERT_EQ(m.count, 2u);  // the low edge's two corners
  for (std::size_t i = 0; i < m.count; ++i) EXPECT_NEAR(m.points[i].distance_m, -0.001, 1e-6);
}

TEST(Manifold, CapsuleLyingOnATableTouchesAlongALine) {
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const Shape cap = Shape::capsule(0.04, 0.3);
  Se3 X = at(0, 0, 0.02 + 0.04 - 0.002);
  X.R = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitX()).toRotationMatrix();
  const ShapeInstance a{&table, at(0, 0, 0), 0.0}, b{&cap, X, 0.0};
  const Manifold m = buildManifold(a, b, queryPair(a, b, {}), {});
  ASSERT_EQ(m.count, 2u);
  EXPECT_NEAR(std::abs(m.points[0].point_b.y() - m.points[1].point_b.y()), 0.3, 1e-6);
  for (std::size_t i = 0; i < m.count; ++i) EXPECT_NEAR(m.points[i].distance_m, -0.002, 1e-6);
}

TEST(Manifold, CylinderOnItsCapAndSphereOnATable) {
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const Shape cyl = Shape::cylinder(0.05, 0.2);
  const ShapeInstance a{&table, at(0, 0, 0), 0.0}, b{&cyl, at(0, 0, 0.119), 0.0};
  Manifold m = buildManifold(a, b, queryPair(a, b, {}), {});
  ASSERT_EQ(m.count, 4u);  // 4 of the cap's 8 rim points, spread
  double span = 0.0;
  for (std::size_t i = 0; i < m.count; ++i) {
    EXPECT_NEAR(m.points[i].distance_m, -0.001, 1e-6);
    span = std::max(span, (m.points[i].point_b - m.points[0].point_b).norm());
  }
  EXPECT_NEAR(span, 0.1, 1e-6);  // a diameter
  const Shape sph = Shape::sphere(0.05);
  const ShapeInstance s{&sph, at(0, 0, 0.069), 0.0};
  m = buildManifold(a, s, queryPair(a, s, {}), {});
  EXPECT_EQ(m.count, 1u);
}

TEST(Manifold, HullFaceOnABoxFace) {
  // a cube as a hull (8 corners) on a table, and a table as a hull under a box
  std::vector<Vec3> cube;
  for (int i = 0; i < 8; ++i)
    cube.emplace_back(i & 1 ? 0.05 : -0.05, i & 2 ? 0.05 : -0.05, i & 4 ? 0.05 : -0.05);
  const Shape hull = *makeHull(cube);
  const Shape table = Shape::box({0.5, 0.5, 0.02});
  const ShapeInstance a{&table, at(0, 0, 0), 0.0}, b{&hull, at(0, 0, 0.069), 0.0};
  Manifold m = buildManifold(a, b, queryPair(a, b, {}), {});
  ASSERT_EQ(m.count, 4u);
  for (std::size_t i = 0; i < m.count; ++i) EXPECT_NEAR(m.points[i].distance_m, -0.001, 1e-6);
  // reference face on B (the hull above), incident box below
  const Shape small = Shape::box({0.02, 0.02, 0.02});
  const ShapeInstance c{&small, at(0, 0, -0.069), 0.0}, d{&hull, at(0, 0, 0), 0.0};
  m = buildManifold(c, d, queryPair(c, d, {}), {});
  ASSERT_EQ(m.count, 4u);
  for (std::size_t i = 0; i < m.count; ++i) EXPECT_NEAR(m.points[i].distance_m, -0.001, 1e-6);
}

// ---- setup errors ----

TEST(Shapes, SetupErrorsNameTheProblem) {
  std::vector<Vec3> flat = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  auto h = makeHull(flat);
  ASSERT_FALSE(h);
  EXPECT_NE(h.error().message.find("coplanar"), std::string::npos);
  EXPECT_FALSE(makeHull(std::vector<Vec3>(3, Vec3::Zero())));
  EXPECT_FALSE(makeHull(std::vector<Vec3>(kMaxHullPoints + 1, Vec3::Zero())));
  hc::sim::CollisionShape bad;
  bad.name = "bad";
  bad.type = hc::sim::ShapeType::kBox;
  auto s = shapeFromUrdf(bad);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("'bad'"), std::string::npos);
}

TEST(Shapes, AabbContainsSupportPoints) {
  std::mt19937 rng(4);
  const Shape shapes[] = {Shape::sphere(0.05), Shape::capsule(0.03, 0.2),
                          Shape::box({0.1, 0.02, 0.05}), Shape::cylinder(0.04, 0.15),
                          test::tetraTool()};
  std::normal_distribution<double> g(0.0, 1.0);
  for (const Shape& s : shapes) {
    for (int k = 0; k < 500; ++k) {
      const Se3 X = randomPose(rng, 1.0);
      const Aabb b = worldAabb(s, X, 0.0);
      Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
      for (int i = 0; i < 3; ++i) {
        lo[i] = X.act(supportLocal(s, X.R.transpose() * -Vec3::Unit(i)))[i];
        hi[i] = X.act(supportLocal(s, X.R.transpose() * Vec3::Unit(i)))[i];
      }
      // tight: the box's faces are the support points along the axes
      ASSERT_NEAR((b.lo - lo).cwiseAbs().maxCoeff(), 0.0, 1e-9) << shapeKindName(s.kind);
      ASSERT_NEAR((b.hi - hi).cwiseAbs().maxCoeff(), 0.0, 1e-9) << shapeKindName(s.kind);
    }
  }
}

// ---- the world ----

struct Scene {
  std::unique_ptr<CollisionWorld> world;
  std::unique_ptr<CollisionData> data;
};

Scene makeScene(const CollisionWorldConfig& c = {}) {
  auto w = CollisionWorld::create(test::humanoid(), test::environment(), c);
  if (!w) {
    ADD_FAILURE() << w.error().message;
    std::abort();
  }
  Scene s;
  s.world = std::make_unique<CollisionWorld>(std::move(*w));
  s.data = std::make_unique<CollisionData>(*s.world);
  return s;
}

std::size_t objectNamed(const CollisionWorld& w, const std::string& n) {
  for (std::size_t i = 0; i < w.objectCount(); ++i) {
    if (w.name(i) == n) return i;
  }
  ADD_FAILURE() << "no object " << n;
  return 0;
}

TEST(CollisionWorld, FiltersAdjacentLinksGroupsAndClasses) {
  Scene s = makeScene();
  const CollisionWorld& w = *s.world;
  EXPECT_EQ(w.skinCount(), test::humanoid().shapes.size());
  EXPECT_EQ(w.objectCount(), w.skinCount() + 4);
  const auto id = [&](const char* n) { return objectNamed(w, n); };
  // adjacent through massless / fixed links
  EXPECT_FALSE(w.pairAllowed(id("l_forearm"), id("l_hand")));
  EXPECT_FALSE(w.pairAllowed(id("l_upper_arm"), id("l_forearm")));
  EXPECT_FALSE(w.pairAllowed(id("torso_chest"), id("head")));
  EXPECT_FALSE(w.pairAllowed(id("torso_abdomen"), id("torso_chest")));  // same body
  EXPECT_FALSE(w.pairAllowed(id("l_thigh"), id("pelvis")));
  // not adjacent
  EXPECT_TRUE(w.pairAllowed(id("l_hand"), id("torso_chest")));
  EXPECT_TRUE(w.pairAllowed(id("r_hand"), id("l_hand")));
  EXPECT_TRUE(w.pairAllowed(id("l_upper_arm"), id("head")));
  // environment: skin against it yes, static against static no
  EXPECT_TRUE(w.pairAllowed(id("r_hand"), id("table")));
  EXPECT_FALSE(w.pairAllowed(id("table"), id("floor")));
  for (const auto& [a, b] : w.excludedAtNeutral())
    std::printf("excluded at neutral: %s / %s\n", a.c_str(), b.c_str());

  CollisionWorldConfig c;
  c.self_collision = false;
  c.skin_mask = ~std::uint32_t{2};  // the skin ignores group 2 (the environment's)
  c.excluded_pairs = {{"l_hand", "r_hand"}};
  Scene t = makeScene(c);
  EXPECT_FALSE(t.world->pairAllowed(id("l_hand"), id("torso_chest")));
  EXPECT_FALSE(t.world->pairAllowed(id("r_hand"), id("table")));
  CollisionWorldConfig c2;
  c2.excluded_pairs = {{"l_hand", "r_hand"}};
  c2.skip_adjacent = false;
  c2.exclude_touching_at_neutral = false;
  Scene u = makeScene(c2);
  EXPECT_FALSE(u.world->pairAllowed(id("l_hand"), id("r_hand")));
  EXPECT_TRUE(u.world->pairAllowed(id("l_forearm"), id("l_hand")));
  c2.excluded_pairs = {{"l_hand", "nose"}};
  auto bad = CollisionWorld::create(test::humanoid(), test::environment(), c2);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("'nose'"), std::string::npos);
  auto env = test::environment();
  env[1].name = "floor";
  bad = CollisionWorld::create(test::humanoid(), env, {});
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("two objects are named 'floor'"), std::string::npos);
}

TEST(CollisionWorld, TheSceneHasItsContacts) {
  Scene s = makeScene();
  const CollisionWorld& w = *s.world;
  CollisionData& d = *s.data;
  hc::sim::Data kin(test::humanoid());
  hc::sim::forwardKinematics(test::humanoid(), kin, test::humanoid().neutral());
  w.update(d, kin);
  ASSERT_TRUE(w.detect(d).isOk());
  std::map<std::string, std::size_t> per_pair;
  for (const Contact& c : d.contacts()) {
    per_pair[w.name(c.object_a) + "/" + w.name(c.object_b)]++;
    EXPECT_LE(c.distance_m, w.margin(c.object_a) + w.margin(c.object_b) + 1e-12);
    EXPECT_NEAR(c.normal.norm(), 1.0, 1e-9);
  }
  for (const auto& [k, n] : per_pair) std::printf("  %s: %zu points\n", k.c_str(), n);
  EXPECT_EQ(per_pair["l_foot/floor"], 4u);
  EXPECT_EQ(per_pair["r_foot/floor"], 4u);
  EXPECT_EQ(per_pair["r_hand/table"], 4u);  // the hand's end face on the table
  EXPECT_EQ(per_pair["l_hand/wall"], 4u);   // flat on the wall
  EXPECT_EQ(per_pair["torso_chest/tool"], 1u);
  // the table contact's depth: 2 mm
  for (const Contact& c : d.contacts()) {
    if (w.name(c.object_b) == "table") {
      EXPECT_NEAR(c.distance_m, -0.002, 1e-6);
      EXPECT_NEAR(c.normal.z(), -1.0, 1e-6);  // hand → table: down
    }
    if (w.name(c.object_b) == "wall") {
      EXPECT_NEAR(c.distance_m, -0.001, 1e-6);
    }
  }
  EXPECT_EQ(d.stats().contact_overflows, 0u);

  // a kinematic object moves; a static one refuses
  const std::size_t tool = 3;
  Se3 away = d.pose(w.environmentObject(tool));
  away.p.x() += 1.0;
  EXPECT_TRUE(w.setEnvironmentPose(d, tool, away).isOk());
  EXPECT_EQ(w.setEnvironmentPose(d, 1, away).code(), StatusCode::kInvalidArgument);
  w.update(d, kin);
  ASSERT_TRUE(w.detect(d).isOk());
  for (const Contact& c : d.contacts()) EXPECT_NE(w.name(c.object_b), "tool");
  // disabling the left hand removes the wall contact
  w.setEnabled(d, objectNamed(w, "l_hand"), false);
  ASSERT_TRUE(w.detect(d).isOk());
  for (const Contact& c : d.contacts()) EXPECT_NE(w.name(c.object_b), "wall");
}

TEST(CollisionWorld, SweepAndPruneFindsTheSamePairsAsAllPairs) {
  Scene s = makeScene();
  hc::sim::Data kin(test::humanoid());
  std::size_t total = 0;
  for (const auto& q : test::nearNeutral(300, 0.6, 5)) {
    hc::sim::forwardKinematics(test::humanoid(), kin, q);
    s.world->update(*s.data, kin);
    s.world->broadPhase(*s.data, BroadPhase::kAllPairs);
    std::set<std::pair<int, int>> all(s.data->pairs().begin(), s.data->pairs().end());
    s.world->broadPhase(*s.data, BroadPhase::kSweepAndPrune);
    std::set<std::pair<int, int>> sap(s.data->pairs().begin(), s.data->pairs().end());
    ASSERT_EQ(all, sap);
    ASSERT_EQ(sap.size(), s.data->pairs().size());  // no duplicates
    total += all.size();
  }
  std::printf("300 configurations: %zu candidate pairs\n", total);
  EXPECT_GT(total, 300u * 4);
}

TEST(CollisionWorld, FullListsAreCountedNotSilent) {
  // 16 kinematic boxes piled on one another, environment pairs on: 120 face
  // contacts of 4 points each, more than kMaxContacts
  std::vector<EnvironmentObject> env;
  for (int i = 0; i < 16; ++i) {
    EnvironmentObject o{"box" + std::to_string(i), Shape::box({0.1, 0.1, 0.1}),
                        at(5.0, 0, 0.001 * i), 0.001, true};
    env.push_back(o);
  }
  CollisionWorldConfig c;
  c.environment_environment = true;
  auto w = CollisionWorld::create(test::humanoid(), env, c);
  ASSERT_TRUE(w) << w.error().message;
  auto d = std::make_unique<CollisionData>(*w);
  hc::sim::Data kin(test::humanoid());
  hc::sim::forwardKinematics(test::humanoid(), kin, test::humanoid().neutral());
  w->update(*d, kin);
  const hc::Status st = w->detect(*d);
  EXPECT_EQ(st.code(), StatusCode::kCapacityExceeded);
  EXPECT_EQ(d->contacts().size(), hc::kMaxContacts);
  EXPECT_GT(d->stats().contact_overflows, 0u);
  std::printf("pile of 16 boxes: %u touching pairs, %zu contacts kept, %llu dropped\n",
              d->stats().touching_pairs, d->contacts().size(),
              static_cast<unsigned long long>(d->stats().contact_overflows));
}

TEST(CollisionWorld, TheContactPhaseDoesNotAllocate) {
  Scene s = makeScene();
  const auto qs = test::nearNeutral(64, 0.2, 6);
  hc::sim::Data kin(test::humanoid());
  hc::sim::forwardKinematics(test::humanoid(), kin, qs[0]);
  s.world->update(*s.data, kin);
  (void)s.world->detect(*s.data);  // warm-up
  std::size_t contacts = 0, mpr = 0;
  Se3 tool = s.data->pose(s.world->environmentObject(3));
  hc::test::AllocGuard g;
  for (int k = 0; k < 2000; ++k) {
    hc::sim::forwardKinematics(test::humanoid(), kin, qs[static_cast<std::size_t>(k) % qs.size()]);
    tool.p.y() += k % 2 == 0 ? 1e-4 : -1e-4;
    (void)s.world->setEnvironmentPose(*s.data, 3, tool);
    s.world->update(*s.data, kin);
    (void)s.world->detect(*s.data);
    contacts += s.data->contacts().size();
    mpr += s.data->stats().mpr_queries;
  }
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_GT(contacts, 2000u * 5);
  EXPECT_GT(mpr, 2000u);
  std::printf("2000 cycles: %zu contacts, %zu MPR queries, max %u support calls in one query\n",
              contacts, mpr, s.data->stats().max_support_calls);
}

}  // namespace
