// Exact closed forms: segment (capsule core, sphere centre) against a box, point
// against a cylinder, segment against segment; see closed_forms.hpp.
#include "closed_forms.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace hc::contact::detail {
namespace {

// below this the segment touches the box: the penetration branch answers (its
// depth is then ~0 as well, so the answer is continuous across the switch) [m]
constexpr double kTouch_m = 1e-12;
// an edge axis must beat the best face by this much: a face normal keeps the
// manifold's reference face when the two are equal up to rounding [m]
constexpr double kFaceBias_m = 1e-10;

double clampedDistance2(const Vec3& p, const Vec3& h) noexcept {
  return (p - p.cwiseMax(-h).cwiseMin(h)).squaredNorm();
}

}  // namespace

SegmentBox segmentBox(const Vec3& p0, const Vec3& p1, const Vec3& h) noexcept {
  const Vec3 d = p1 - p0;
  const double dd = d.squaredNorm();
  // the breakpoints of dist²(t): where p0_i + t·d_i crosses ±h_i, t in (0, 1)
  std::array<double, 8> ts{};
  std::size_t nt = 0;
  ts[nt++] = 0.0;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) continue;
    for (const double s : {-1.0, 1.0}) {
      const double t = (s * h[i] - p0[i]) / d[i];
      if (t > 0.0 && t < 1.0) ts[nt++] = t;
    }
  }
  ts[nt++] = 1.0;
  for (std::size_t i = 1; i < nt; ++i) {
    const double v = ts[i];
    std::size_t j = i;
    for (; j > 0 && ts[j - 1] > v; --j) ts[j] = ts[j - 1];
    ts[j] = v;
  }
  // on each piece every coordinate stays below, inside or above its slab, so
  // dist²(t) = Σ_active (p0_i + t d_i − s_i h_i)²: its minimiser in closed form,
  // clamped to the piece; the best of the pieces is the global minimum (convex)
  double best_f = std::numeric_limits<double>::infinity(), best_t = 0.0;
  for (std::size_t k = 0; k + 1 < nt; ++k) {
    const double lo = ts[k], hi = ts[k + 1], mid = 0.5 * (lo + hi);
    double a = 0.0, b = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double x = p0[i] + d[i] * mid;
      if (x > h[i]) {
        a += d[i] * d[i];
        b += (p0[i] - h[i]) * d[i];
      } else if (x < -h[i]) {
        a += d[i] * d[i];
        b += (p0[i] + h[i]) * d[i];
      }
    }
    // a = 0: dist² is constant on the piece (inside, or parallel to the slabs it
    // is outside of): its middle, away from the breakpoints' rounding. A segment
    // parallel up to rounding (a ~ 1e-34 |d|²) counts as parallel: dist² then
    // differs from its minimum by less than 1e-24 |d|² along the piece
    const double t = a > 1e-24 * dd ? std::clamp(-b / a, lo, hi) : mid;
    const double f = clampedDistance2(p0 + d * t, h);
    if (f < best_f) best_f = f, best_t = t;
  }
  SegmentBox r;
  {
    const Vec3 p = p0 + d * best_t;
    const Vec3 q = p.cwiseMax(-h).cwiseMin(h);
    const double dist = (p - q).norm();
    if (dist > kTouch_m) {
      r.distance_m = dist;
      r.normal = (p - q) / dist;
      r.point_box = q;
      r.point_segment = p;
      return r;
    }
  }

  // intersecting: the least overlap over the separating axes. Along a box axis k
  // the segment spans [min, max] of its ends' coordinates, the box [−h_k, h_k].
  double depth = std::numeric_limits<double>::infinity();
  Vec3 n = Vec3::UnitZ();
  int face = -1, edge = -1;
  for (int k = 0; k < 3; ++k) {
    const double up = h[k] - std::min(p0[k], p1[k]);    // push the segment along +e_k
    const double down = std::max(p0[k], p1[k]) + h[k];  // along −e_k
    const double o = std::min(up, down);
    if (o < depth) {
      depth = o;
      face = k;
      n = Vec3::Unit(k) * (up <= down ? 1.0 : -1.0);
    }
  }
  // along d × e_k the whole segment projects to one value s; the box to [−R, R]
  const double dn = d.norm();
  for (int k = 0; k < 3; ++k) {
    const Vec3 c = d.cross(Vec3::Unit(k));
    const double cn = c.norm();
    if (!(cn > 1e-9 * dn)) continue;  // parallel to the edges: the faces cover it
    const Vec3 u = c / cn;
    const double s = p0.dot(u);
    const double rr = h.dot(u.cwiseAbs());
    const double up = rr - s, down = s + rr;
    const double o = std::min(up, down);
    if (o < depth - kFaceBias_m) {
      depth = o;
      edge = k;
      face = -1;
      n = up <= down ? u : Vec3(-u);
    }
  }
  r.distance_m = -depth;
  r.normal = n;
  if (face >= 0) {
    // the segment's deepest point along −n; parallel to the face, the middle of
    // its part over the face (clipped to the other two slabs)
    const double v0 = p0.dot(n), v1 = p1.dot(n);
    double t = v0 <= v1 ? 0.0 : 1.0;
    if (std::abs(v0 - v1) <= 1e-12) {
      double lo = 0.0, hi = 1.0;
      for (int i = 0; i < 3; ++i) {
        if (i == face) continue;
        if (d[i] == 0.0) continue;
        double ta = (-h[i] - p0[i]) / d[i], tb = (h[i] - p0[i]) / d[i];
        if (ta > tb) std::swap(ta, tb);
        lo = std::max(lo, ta);
        hi = std::min(hi, tb);
      }
      t = lo <= hi ? 0.5 * (lo + hi) : 0.5;
    }
    r.point_segment = p0 + d * t;
    r.point_box = r.point_segment + n * depth;
  } else {
    // the box's edge along e_edge that supports it along n, against the segment
    Vec3 v0, v1;
    for (int i = 0; i < 3; ++i) v0[i] = n[i] >= 0.0 ? h[i] : -h[i];
    v1 = v0;
    v0[edge] = -h[edge];
    v1[edge] = h[edge];
    closestSegmentSegment(p0, p1, v0, v1, r.point_segment, r.point_box);
    r.edge_axis = true;
  }
  return r;
}

SegmentBox pointCylinder(const Vec3& c, double radius_m, double half_length_m) noexcept {
  SegmentBox r;
  r.point_segment = c;
  const double rho = std::hypot(c.x(), c.y());
  // the radial unit vector (any one on the axis)
  const Vec3 radial = rho > 0.0 ? Vec3(c.x() / rho, c.y() / rho, 0.0) : Vec3::UnitX();
  const double side = rho - radius_m, cap = std::abs(c.z()) - half_length_m;  // > 0: outside
  const double zs = c.z() >= 0.0 ? 1.0 : -1.0;
  if (side > 0.0 || cap > 0.0) {
    const Vec3 q = radial * std::min(rho, radius_m) +
                   Vec3(0.0, 0.0, std::clamp(c.z(), -half_length_m, half_length_m));
    const Vec3 d = c - q;
    const double dist = d.norm();
    r.distance_m = dist;
    r.point_box = q;
    // on the surface up to rounding: the region's own normal
    r.normal = dist > kTouch_m ? Vec3(d / dist) : (side > cap ? radial : Vec3(0.0, 0.0, zs));
    return r;
  }
  // inside: out through the side or through the nearer cap, whichever is shorter
  if (side >= cap) {
    r.distance_m = side;
    r.normal = radial;
    r.point_box = radial * radius_m + Vec3(0.0, 0.0, c.z());
  } else {
    r.distance_m = cap;
    r.normal = Vec3(0.0, 0.0, zs);
    r.point_box = Vec3(c.x(), c.y(), zs * half_length_m);
  }
  return r;
}

namespace {

// the vertex of the box |x_i| <= h_i that supports it along v (ties: +)
Vec3 supportVertex(const Vec3& v, const Vec3& h) noexcept {
  return {v.x() >= 0.0 ? h.x() : -h.x(), v.y() >= 0.0 ? h.y() : -h.y(),
          v.z() >= 0.0 ? h.z() : -h.z()};
}

// an edge axis must beat the best face axis by this much [m]: nearly parallel
// faces keep the face normal, and so a face manifold, across rounding
constexpr double kBoxFaceBias_m = 1e-6;
// a witness pair certifies the widest gap when its distance exceeds it by less [m]
constexpr double kCertify_m = 1e-9;

}  // namespace

// Everything in A's frame: B's axes are the columns of R, its centre t.
BoxBox boxBox(const Se3& Xa, const Vec3& ha, const Se3& Xb, const Vec3& hb) noexcept {
  const Mat3 R = Xa.R.transpose() * Xb.R;
  const Vec3 t = Xa.R.transpose() * (Xb.p - Xa.p);
  const Mat3 absR = R.cwiseAbs();
  double best = -std::numeric_limits<double>::infinity();
  Vec3 n = Vec3::UnitZ();
  int kind = 0, ia = 0, jb = 0;  // 0: a face of A (ia), 1: of B (jb), 2: edges ia × jb
  for (int i = 0; i < 3; ++i) {
    const double rb = hb.dot(absR.row(i).transpose());
    const double s = std::abs(t[i]) - ha[i] - rb;
    if (s > best) {
      best = s;
      n = Vec3::Unit(i) * (t[i] >= 0.0 ? 1.0 : -1.0);
      kind = 0;
      ia = i;
    }
  }
  for (int j = 0; j < 3; ++j) {
    const double ra = ha.dot(absR.col(j));
    const double p = t.dot(R.col(j));
    const double s = std::abs(p) - ra - hb[j];
    if (s > best) {
      best = s;
      n = R.col(j) * (p >= 0.0 ? 1.0 : -1.0);
      kind = 1;
      jb = j;
    }
  }
  const double best_face = best;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const Vec3 c = Vec3::Unit(i).cross(R.col(j));
      const double cn = c.norm();
      if (!(cn > 1e-6)) continue;  // parallel edges: the face axes cover them
      const Vec3 L = c / cn;
      const double ra = ha.dot(L.cwiseAbs());
      const double rb = hb.dot((R.transpose() * L).cwiseAbs());
      const double p = t.dot(L);
      const double s = std::abs(p) - ra - rb;
      if (s > best && s > best_face + kBoxFaceBias_m) {
        best = s;
        n = p >= 0.0 ? L : Vec3(-L);
        kind = 2;
        ia = i;
        jb = j;
      }
    }
  }
  // the witnesses of the best axis (A's frame)
  const Vec3 nb = R.transpose() * n;               // n in B's frame
  const Vec3 vb = t + R * supportVertex(-nb, hb);  // B's vertex deepest along −n
  const Vec3 va = supportVertex(n, ha);            // A's vertex furthest along n
  Vec3 pa, pb;
  if (kind == 0) {
    pb = vb;
    pa = pb - n * best;
  } else if (kind == 1) {
    pa = va;
    pb = pa + n * best;
  } else {
    Vec3 a0 = va, a1 = va;
    a0[ia] = -ha[ia];
    a1[ia] = ha[ia];
    const Vec3 bj = R.col(jb) * (2.0 * hb[jb]);
    const bool at_plus = nb[jb] <= 0.0;  // vb's own coordinate along b_j is +hb_j
    const Vec3 b0 = at_plus ? Vec3(vb - bj) : vb, b1 = at_plus ? vb : Vec3(vb + bj);
    closestSegmentSegment(a0, a1, b0, b1, pa, pb);
  }
  BoxBox r;
  r.distance_m = best;
  r.normal = n;
  if (best > 0.0) {
    // separated: certify the widest gap with a real pair of points (the support
    // edges' closest points; a support vertex and its clamp into the other box),
    // else search
    double dist = kind == 2 ? (pb - pa).norm() : std::numeric_limits<double>::infinity();
    const Vec3 qa = vb.cwiseMax(-ha).cwiseMin(ha);  // B's vertex clamped into A
    const double d1 = (vb - qa).norm();
    const Vec3 va_b = R.transpose() * (va - t);  // A's vertex in B's frame
    const Vec3 qb = R * va_b.cwiseMax(-hb).cwiseMin(hb) + t;
    const double d2 = (va - qb).norm();
    if (d1 < dist) dist = d1, pa = qa, pb = vb;
    if (d2 < dist) dist = d2, pa = va, pb = qb;
    if (!(dist <= best + kCertify_m)) {
      // the 12 edges of each box against the other box: the least is the distance
      r.edge_search = true;
      dist = std::numeric_limits<double>::infinity();
      for (int side = 0; side < 2; ++side) {
        const Vec3& he = side == 0 ? hb : ha;  // the edges' box
        const Vec3& hx = side == 0 ? ha : hb;  // the box they are tested against
        for (int axis = 0; axis < 3; ++axis) {
          const int u = (axis + 1) % 3, w = (axis + 2) % 3;
          for (int k = 0; k < 4; ++k) {
            Vec3 e0;
            e0[axis] = -he[axis];
            e0[u] = (k & 1) != 0 ? he[u] : -he[u];
            e0[w] = (k & 2) != 0 ? he[w] : -he[w];
            Vec3 e1 = e0;
            e1[axis] = he[axis];
            // into the other box's frame: B's edges into A's, A's into B's
            const Vec3 l0 = side == 0 ? Vec3(R * e0 + t) : Vec3(R.transpose() * (e0 - t));
            const Vec3 l1 = side == 0 ? Vec3(R * e1 + t) : Vec3(R.transpose() * (e1 - t));
            const SegmentBox sb = segmentBox(l0, l1, hx);
            if (sb.distance_m < dist) {
              dist = sb.distance_m;
              if (side == 0) {
                pa = sb.point_box, pb = sb.point_segment;
              } else {
                pa = R * sb.point_segment + t, pb = R * sb.point_box + t;
              }
            }
          }
        }
      }
    }
    r.distance_m = dist;
    if (dist > kTouch_m) r.normal = (pb - pa) / dist;
  }
  r.point_a = Xa.act(pa);
  r.point_b = Xa.act(pb);
  r.normal = Xa.R * r.normal;
  return r;
}

void closestSegmentSegment(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2, Vec3& c1,
                           Vec3& c2) noexcept {
  constexpr double kEps = 1e-14;
  const Vec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= kEps && e <= kEps) {
    c1 = p1;
    c2 = p2;
    return;
  }
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > kEps * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + d1 * s;
  c2 = p2 + d2 * t;
}

}  // namespace hc::contact::detail
