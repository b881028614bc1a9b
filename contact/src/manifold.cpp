// Contact manifolds by feature clipping: the face (or edge) of each shape that
// faces the other across the query's normal, the incident feature clipped against
// the reference face's side planes, ≤ 4 points kept. Chosen over perturbed MPR
// sampling because it is exact for flat faces (box on a table: the 4 corners at
// their own depths) and costs no further libccd calls.
#include <algorithm>
#include <array>
#include <cmath>

#include "hc/contact/narrow_phase.hpp"

namespace hc::contact {
namespace {

constexpr std::size_t kMaxFeature = 16;  // points of one face feature
constexpr std::size_t kMaxClip = kMaxFeature * 2 + 4;

struct Feature {
  std::array<Vec3, kMaxFeature> p{};
  std::size_t n = 0;
};

// 2D convex hull (monotone chain) of pts (≤ kMaxHullPoints) in the plane ⟂ d:
// writes the hull, in order, into f (subsampled to kMaxFeature points).
void planarHull(const std::array<Vec3, kMaxHullPoints>& pts, std::size_t count, const Vec3& d,
                Feature& f) noexcept {
  const Vec3 u = std::abs(d.x()) < 0.9 ? Vec3(d.cross(Vec3::UnitX()).normalized())
                                       : Vec3(d.cross(Vec3::UnitY()).normalized());
  const Vec3 v = d.cross(u);
  std::array<std::size_t, kMaxHullPoints> idx{};
  std::array<double, kMaxHullPoints> x{}, y{};
  for (std::size_t i = 0; i < count; ++i) {
    idx[i] = i;
    x[i] = pts[i].dot(u);
    y[i] = pts[i].dot(v);
  }
  // insertion sort by (x, y): count ≤ 64
  for (std::size_t i = 1; i < count; ++i) {
    const std::size_t k = idx[i];
    std::size_t j = i;
    while (j > 0 && (x[idx[j - 1]] > x[k] || (x[idx[j - 1]] == x[k] && y[idx[j - 1]] > y[k]))) {
      idx[j] = idx[j - 1];
      --j;
    }
    idx[j] = k;
  }
  std::array<std::size_t, 2 * kMaxHullPoints + 1> h{};
  std::size_t m = 0;
  const auto cross = [&](std::size_t o, std::size_t a, std::size_t b) {
    return (x[a] - x[o]) * (y[b] - y[o]) - (y[a] - y[o]) * (x[b] - x[o]);
  };
  for (std::size_t i = 0; i < count; ++i) {
    while (m >= 2 && cross(h[m - 2], h[m - 1], idx[i]) <= 0) --m;
    h[m++] = idx[i];
  }
  for (std::size_t i = count - 1, lo = m + 1; i-- > 0;) {
    while (m >= lo && cross(h[m - 2], h[m - 1], idx[i]) <= 0) --m;
    h[m++] = idx[i];
  }
  if (m > 1) --m;  // the last point repeats the first
  const std::size_t keep = std::min(m, kMaxFeature);
  for (std::size_t i = 0; i < keep; ++i) f.p[i] = pts[h[i * m / keep]];
  f.n = keep;
}

// The feature of s facing along d (unit, world), on the real surface, in order.
Feature facingFeature(const ShapeInstance& si, const Vec3& d, double tol_rad) noexcept {
  Feature f;
  const Shape& s = *si.shape;
  const Se3& X = si.pose;
  const Vec3 dl = X.R.transpose() * d;
  const double cos_tol = std::cos(tol_rad), sin_tol = std::sin(tol_rad);
  switch (s.kind) {
    case ShapeKind::kSphere:
      break;
    case ShapeKind::kCapsule:
      if (std::abs(dl.z()) <= sin_tol) {
        Vec3 side = dl;
        side.z() = 0.0;
        side = side.normalized() * s.radius_m;
        f.p[0] = X.act(side + Vec3(0, 0, -0.5 * s.length_m));
        f.p[1] = X.act(side + Vec3(0, 0, 0.5 * s.length_m));
        f.n = 2;
      }
      break;
    case ShapeKind::kBox: {
      int k = 0;
      for (int i = 1; i < 3; ++i) {
        if (std::abs(dl[i]) > std::abs(dl[k])) k = i;
      }
      const Vec3& h = s.half_extents_m;
      if (std::abs(dl[k]) >= cos_tol) {
        const int i = (k + 1) % 3, j = (k + 2) % 3;
        const double sk = dl[k] >= 0 ? 1.0 : -1.0;
        const double si_[4] = {1, -1, -1, 1}, sj[4] = {1, 1, -1, -1};
        for (int c = 0; c < 4; ++c) {
          Vec3 p;
          p[k] = sk * h[k];
          p[i] = si_[c] * h[i];
          p[j] = sj[c] * h[j];
          f.p[static_cast<std::size_t>(c)] = X.act(p);
        }
        f.n = 4;
        break;
      }
      int e = 0;  // the edge direction: the axis most across d
      for (int i = 1; i < 3; ++i) {
        if (std::abs(dl[i]) < std::abs(dl[e])) e = i;
      }
      if (std::abs(dl[e]) <= sin_tol) {
        Vec3 p = supportLocal(s, dl);
        p[e] = -h[e];
        f.p[0] = X.act(p);
        p[e] = h[e];
        f.p[1] = X.act(p);
        f.n = 2;
      }
      break;
    }
    case ShapeKind::kCylinder: {
      const double hz = 0.5 * s.length_m;
      if (std::abs(dl.z()) >= cos_tol) {
        const double z = dl.z() >= 0 ? hz : -hz;
        constexpr int kRim = 8;
        for (int c = 0; c < kRim; ++c) {
          const double t = 2.0 * M_PI * c / kRim;
          f.p[static_cast<std::size_t>(c)] =
              X.act(Vec3(s.radius_m * std::cos(t), s.radius_m * std::sin(t), z));
        }
        f.n = kRim;
      } else if (std::abs(dl.z()) <= sin_tol) {
        Vec3 side = dl;
        side.z() = 0.0;
        side = side.normalized() * s.radius_m;
        f.p[0] = X.act(side + Vec3(0, 0, -hz));
        f.p[1] = X.act(side + Vec3(0, 0, hz));
        f.n = 2;
      }
      break;
    }
    case ShapeKind::kHull: {
      double smax = -1e300;
      for (std::size_t i = 0; i < s.hull_count; ++i) smax = std::max(smax, s.hull[i].dot(dl));
      // a face within tol_rad of d spreads its vertices by at most 2 R sin(tol) along d
      const double band = 2.0 * s.bounding_radius_m * sin_tol;
      std::array<Vec3, kMaxHullPoints> cand{};
      std::size_t nc = 0;
      for (std::size_t i = 0; i < s.hull_count; ++i) {
        if (s.hull[i].dot(dl) >= smax - band) cand[nc++] = s.hull[i];
      }
      if (nc == 2) {
        f.p[0] = X.act(cand[0]);
        f.p[1] = X.act(cand[1]);
        f.n = 2;
      } else if (nc >= 3) {
        planarHull(cand, nc, dl, f);
        for (std::size_t i = 0; i < f.n; ++i) f.p[i] = X.act(f.p[i]);
        if (f.n < 3) f.n = 0;  // collinear: treat as a point
      }
      break;
    }
  }
  return f;
}

// keeps ≤ 4 of n candidate points: the deepest, the farthest from it, the one that
// spans the largest triangle with both, and the one farthest from those three
void reduce(std::array<ManifoldPoint, kMaxClip>& c, std::size_t n, Manifold& m) noexcept {
  if (n <= kMaxManifoldPoints) {
    for (std::size_t i = 0; i < n; ++i) m.points[i] = c[i];
    m.count = n;
    return;
  }
  std::array<bool, kMaxClip> used{};
  std::size_t k0 = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (c[i].distance_m < c[k0].distance_m) k0 = i;
  }
  used[k0] = true;
  const auto pick = [&](auto score) {
    std::size_t best = n;
    double bs = -1.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (used[i]) continue;
      const double sc = score(c[i].point_b);
      if (sc > bs) bs = sc, best = i;
    }
    used[best] = true;
    return best;
  };
  const Vec3 p0 = c[k0].point_b;
  const std::size_t k1 = pick([&](const Vec3& p) { return (p - p0).squaredNorm(); });
  const Vec3 p1 = c[k1].point_b;
  const std::size_t k2 = pick([&](const Vec3& p) { return (p1 - p0).cross(p - p0).squaredNorm(); });
  const Vec3 p2 = c[k2].point_b;
  const std::size_t k3 = pick([&](const Vec3& p) {
    return std::min({(p - p0).squaredNorm(), (p - p1).squaredNorm(), (p - p2).squaredNorm()});
  });
  m.points[0] = c[k0];
  m.points[1] = c[k1];
  m.points[2] = c[k2];
  m.points[3] = c[k3];
  m.count = 4;
}

}  // namespace

Manifold buildManifold(const ShapeInstance& a, const ShapeInstance& b, const PairQuery& q,
                       const NarrowPhaseConfig& config) noexcept {
  Manifold m;
  m.normal = q.normal;
  m.points[0] = {q.point_a, q.point_b, q.distance_m};
  m.count = 1;
  if (!q.within_margin) {
    m.count = 0;
    return m;
  }
  const Vec3& n = q.normal;
  const Feature fa = facingFeature(a, n, config.face_angle_tol_rad);
  const Feature fb = facingFeature(b, -n, config.face_angle_tol_rad);
  if (fa.n < 2 || fb.n < 2) return m;
  const double limit = a.margin_m + b.margin_m;
  std::array<ManifoldPoint, kMaxClip> cand{};
  std::size_t nc = 0;

  if (fa.n == 2 && fb.n == 2) {
    // edge against edge: two points only when they are parallel and overlap
    const Vec3 ua = fa.p[1] - fa.p[0], ub = fb.p[1] - fb.p[0];
    const double la = ua.norm(), lb = ub.norm();
    if (la <= 0.0 || lb <= 0.0) return m;
    const Vec3 u = ua / la;
    if (u.cross(ub / lb).norm() > std::sin(config.face_angle_tol_rad)) return m;
    double t0 = (fb.p[0] - fa.p[0]).dot(u), t1 = (fb.p[1] - fa.p[0]).dot(u);
    const bool flip = t0 > t1;
    if (flip) std::swap(t0, t1);
    const double lo = std::max(0.0, t0), hi = std::min(la, t1);
    if (hi - lo <= 1e-9) return m;
    for (const double t : {lo, hi}) {
      const double s = (t - t0) / std::max(t1 - t0, 1e-300);
      const Vec3 pb =
          flip ? Vec3(fb.p[1] + (fb.p[0] - fb.p[1]) * s) : Vec3(fb.p[0] + (fb.p[1] - fb.p[0]) * s);
      const Vec3 pa = fa.p[0] + u * t;
      const double dist = (pb - pa).dot(n);
      if (dist <= limit) cand[nc++] = {pb - n * dist, pb, dist};
    }
  } else {
    // reference face: A's when it has one, else B's
    const bool ref_is_a = fa.n >= 3;
    const Feature& ref = ref_is_a ? fa : fb;
    const Feature& inc = ref_is_a ? fb : fa;
    Vec3 centre = Vec3::Zero();
    for (std::size_t i = 0; i < ref.n; ++i) centre += ref.p[i];
    centre /= static_cast<double>(ref.n);
    std::array<Vec3, kMaxClip> poly{}, next{};
    std::size_t np = inc.n;
    for (std::size_t i = 0; i < np; ++i) poly[i] = inc.p[i];
    const bool closed = np >= 3;
    for (std::size_t e = 0; e < ref.n && np > 0; ++e) {
      const Vec3& v0 = ref.p[e];
      const Vec3& v1 = ref.p[(e + 1) % ref.n];
      Vec3 side = n.cross(v1 - v0);  // in the face plane, across the edge
      if ((centre - v0).dot(side) < 0.0) side = -side;
      std::size_t nn = 0;
      const std::size_t edges = closed ? np : np - 1;
      if (!closed && np == 1) {
        if ((poly[0] - v0).dot(side) >= 0.0) next[nn++] = poly[0];
      }
      for (std::size_t i = 0; i < edges; ++i) {
        const Vec3& p = poly[i];
        const Vec3& r = poly[(i + 1) % np];
        const double dp = (p - v0).dot(side), dr = (r - v0).dot(side);
        if (dp >= 0.0 && (closed || i == 0)) next[nn++] = p;
        if ((dp >= 0.0) != (dr >= 0.0)) next[nn++] = p + (r - p) * (dp / (dp - dr));
        if (!closed && dr >= 0.0) next[nn++] = r;
      }
      np = std::min(nn, kMaxClip);
      for (std::size_t i = 0; i < np; ++i) poly[i] = next[i];
    }
    for (std::size_t i = 0; i < np && nc < kMaxClip; ++i) {
      const Vec3& p = poly[i];
      // the reference face faces +n (A's) or −n (B's)
      const double dist = ref_is_a ? (p - centre).dot(n) : (centre - p).dot(n);
      if (dist > limit) continue;
      cand[nc++] =
          ref_is_a ? ManifoldPoint{p - n * dist, p, dist} : ManifoldPoint{p, p + n * dist, dist};
    }
  }
  if (nc == 0) return m;  // nothing survived the clip: keep the query's point
  reduce(cand, nc, m);
  return m;
}

}  // namespace hc::contact
