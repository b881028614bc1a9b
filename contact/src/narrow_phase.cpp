#include "hc/contact/narrow_phase.hpp"

#include <ccd/ccd.h>

#include <algorithm>
#include <cmath>
#include <csetjmp>

#include "closed_forms.hpp"

namespace hc::contact {
namespace {

// ---- libccd adapter -------------------------------------------------------

// What libccd's callbacks see: the shape, its world pose and the inflation. The
// counter is mutable because libccd passes the object as const void*.
// A hard bound on one libccd query. libccd 2.1 caps only MPR's refinement loop by
// max_iterations; its portal discovery loops until it succeeds, and a degenerate
// configuration can keep it going. The support callback counts the calls of both
// shapes and, past the budget, jumps back to the query (longjmp out of libccd's C
// frames: its MPR holds no resource, and the jump happens before the callback
// builds any object).
struct QueryBudget {
  std::uint32_t calls = 0;
  std::uint32_t limit = 0;
  std::jmp_buf bail;
};

struct CcdObject {
  const Shape* shape;
  const Se3* pose;
  double inflate_m;
  QueryBudget* budget;
  const Vec3* centre = nullptr;  // an interior point other than the shape's own
};

void ccdSupport(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
  const auto* o = static_cast<const CcdObject*>(obj);
  if (++o->budget->calls > o->budget->limit) std::longjmp(o->budget->bail, 1);
  const Vec3 d(dir->v[0], dir->v[1], dir->v[2]);
  Vec3 w = o->pose->act(supportLocal(*o->shape, o->pose->R.transpose() * d));
  if (o->inflate_m > 0.0) {
    const double n = d.norm();
    if (n > 0.0) w += d * (o->inflate_m / n);
  }
  out->v[0] = w.x();
  out->v[1] = w.y();
  out->v[2] = w.z();
}

void ccdCenter(const void* obj, ccd_vec3_t* out) {
  const auto* o = static_cast<const CcdObject*>(obj);
  if (o->centre != nullptr) {
    out->v[0] = o->centre->x();
    out->v[1] = o->centre->y();
    out->v[2] = o->centre->z();
    return;
  }
  const Vec3 c =
      o->shape->kind == ShapeKind::kHull ? o->pose->act(o->shape->hull_center_m) : o->pose->p;
  out->v[0] = c.x();
  out->v[1] = c.y();
  out->v[2] = c.z();
}

// ccdMPRPenetration / ccdMPRIntersect / ccdGJKIntersect under the budget; -2 when
// the budget ran out (the caller keeps a safe answer)
int boundedPenetration(const CcdObject& a, const CcdObject& b, const ccd_t& ccd, ccd_real_t& depth,
                       ccd_vec3_t& dir, ccd_vec3_t& pos) noexcept {
  QueryBudget& q = *a.budget;
  q.limit = q.calls + 8u * static_cast<std::uint32_t>(ccd.max_iterations) + 32u;
  if (setjmp(q.bail) != 0) return -2;
  return ccdMPRPenetration(&a, &b, &ccd, &depth, &dir, &pos);
}

int boundedIntersect(const CcdObject& a, const CcdObject& b, const ccd_t& ccd, bool gjk) noexcept {
  QueryBudget& q = *a.budget;
  q.limit = q.calls + 8u * static_cast<std::uint32_t>(ccd.max_iterations) + 32u;
  if (setjmp(q.bail) != 0) return -2;
  return gjk ? ccdGJKIntersect(&a, &b, &ccd) : ccdMPRIntersect(&a, &b, &ccd);
}

ccd_t makeCcd(const NarrowPhaseConfig& c) noexcept {
  ccd_t ccd;
  CCD_INIT(&ccd);
  ccd.support1 = ccdSupport;
  ccd.support2 = ccdSupport;
  ccd.center1 = ccdCenter;
  ccd.center2 = ccdCenter;
  ccd.max_iterations = static_cast<unsigned long>(std::max(1, c.max_iterations));
  ccd.mpr_tolerance = c.mpr_tolerance_m;
  return ccd;
}

// ---- closed forms ---------------------------------------------------------

bool isRound(ShapeKind k) noexcept { return k == ShapeKind::kSphere || k == ShapeKind::kCapsule; }

// the core segment of a sphere (a point) or a capsule, in the world
void coreSegment(const ShapeInstance& s, Vec3& p0, Vec3& p1) noexcept {
  if (s.shape->kind == ShapeKind::kSphere) {
    p0 = p1 = s.pose.p;
    return;
  }
  const Vec3 h = s.pose.R.col(2) * (0.5 * s.shape->length_m);
  p0 = s.pose.p - h;
  p1 = s.pose.p + h;
}

// any unit vector perpendicular to v (unit or zero)
Vec3 anyPerpendicular(const Vec3& v) noexcept {
  const Vec3 t = std::abs(v.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 p = v.cross(t);
  const double n = p.norm();
  return n > 0.0 ? Vec3(p / n) : Vec3::UnitZ();
}

PairQuery closedForm(const ShapeInstance& a, const ShapeInstance& b) noexcept {
  Vec3 a0, a1, b0, b1, ca, cb;
  coreSegment(a, a0, a1);
  coreSegment(b, b0, b1);
  detail::closestSegmentSegment(a0, a1, b0, b1, ca, cb);
  PairQuery q;
  q.method = QueryMethod::kClosedForm;
  const Vec3 d = cb - ca;
  const double core = d.norm();
  if (core > 1e-12) {
    q.normal = d / core;
  } else {
    // the core segments cross: any direction across both axes separates
    const Vec3 ua = a1 - a0, ub = b1 - b0;
    Vec3 n = ua.cross(ub);
    if (n.norm() <= 1e-12) n = anyPerpendicular(ua.norm() > 0 ? Vec3(ua.normalized()) : ub);
    q.normal = n.norm() > 0.0 ? Vec3(n.normalized()) : Vec3::UnitZ();
  }
  const double ra = a.shape->radius_m, rb = b.shape->radius_m;
  q.distance_m = core - ra - rb;
  q.point_a = ca + q.normal * ra;
  q.point_b = cb - q.normal * rb;
  q.within_margin = q.distance_m <= a.margin_m + b.margin_m;
  return q;
}

// a sphere or capsule against a box, a sphere against a cylinder: the core
// segment or point in the other shape's frame (closed_forms.cpp), then grown by
// the radius
PairQuery roundAgainst(const ShapeInstance& round, const ShapeInstance& box,
                       bool round_is_a) noexcept {
  Vec3 c0, c1;
  coreSegment(round, c0, c1);
  const Mat3& R = box.pose.R;
  const Vec3 l0 = R.transpose() * (c0 - box.pose.p);
  const detail::SegmentBox sb =
      box.shape->kind == ShapeKind::kBox
          ? detail::segmentBox(l0, R.transpose() * (c1 - box.pose.p), box.shape->half_extents_m)
          : detail::pointCylinder(l0, box.shape->radius_m, 0.5 * box.shape->length_m);
  const double r = round.shape->radius_m;
  const Vec3 n = R * sb.normal;  // box → round
  const Vec3 on_box = box.pose.act(sb.point_box);
  const Vec3 on_round = box.pose.act(sb.point_segment) - n * r;
  PairQuery q;
  q.method = QueryMethod::kClosedForm;
  q.distance_m = sb.distance_m - r;
  q.normal = round_is_a ? Vec3(-n) : n;
  q.point_a = round_is_a ? on_round : on_box;
  q.point_b = round_is_a ? on_box : on_round;
  q.within_margin = q.distance_m <= round.margin_m + box.margin_m;
  return q;
}

PairQuery boxAgainstBox(const ShapeInstance& a, const ShapeInstance& b) noexcept {
  const detail::BoxBox bb =
      detail::boxBox(a.pose, a.shape->half_extents_m, b.pose, b.shape->half_extents_m);
  PairQuery q;
  q.method = QueryMethod::kClosedForm;
  q.distance_m = bb.distance_m;
  q.normal = bb.normal;
  q.point_a = bb.point_a;
  q.point_b = bb.point_b;
  q.within_margin = q.distance_m <= a.margin_m + b.margin_m;
  return q;
}

}  // namespace

PairQuery queryPair(const ShapeInstance& a, const ShapeInstance& b,
                    const NarrowPhaseConfig& config) noexcept {
  if (config.closed_forms && isRound(a.shape->kind) && isRound(b.shape->kind)) {
    return closedForm(a, b);
  }
  if (config.closed_forms && isRound(a.shape->kind) && b.shape->kind == ShapeKind::kBox) {
    return roundAgainst(a, b, true);
  }
  if (config.closed_forms && a.shape->kind == ShapeKind::kBox && isRound(b.shape->kind)) {
    return roundAgainst(b, a, false);
  }
  if (config.closed_forms && a.shape->kind == ShapeKind::kBox && b.shape->kind == ShapeKind::kBox) {
    return boxAgainstBox(a, b);
  }
  if (config.closed_forms && a.shape->kind == ShapeKind::kSphere &&
      b.shape->kind == ShapeKind::kCylinder) {
    return roundAgainst(a, b, true);
  }
  if (config.closed_forms && a.shape->kind == ShapeKind::kCylinder &&
      b.shape->kind == ShapeKind::kSphere) {
    return roundAgainst(b, a, false);
  }
  PairQuery q;
  q.method = QueryMethod::kMpr;
  QueryBudget budget;
  CcdObject oa{a.shape, &a.pose, a.margin_m, &budget};
  CcdObject ob{b.shape, &b.pose, b.margin_m, &budget};
  const ccd_t ccd = makeCcd(config);
  ccd_real_t depth = 0.0;
  ccd_vec3_t dir, pos;
  const double sum_margin = a.margin_m + b.margin_m;
  const int first = boundedPenetration(oa, ob, ccd, depth, dir, pos);
  if (first != 0) {
    q.support_calls = budget.calls;
    q.budget_exhausted = first == -2;
    q.within_margin = false;
    q.distance_m = sum_margin;  // only known to be more than this
    return q;
  }
  const auto toVec = [](const ccd_vec3_t& v) { return Vec3(v.v[0], v.v[1], v.v[2]); };
  // the separation of the real shapes' projections on n: h_B(−n) and h_A(n) are
  // their support values; for MPR's converged portal this equals margins − depth
  // also gives w = s_B(−n) − s_A(n): g(n) = min_B b·n − max_A a·n is concave in n
  // over R³ and w is a supergradient of it
  Vec3 w = Vec3::Zero();
  const auto gapAlong = [&](const Vec3& n) {
    budget.calls += 2;  // counted as support calls too
    const Vec3 sa = a.pose.act(supportLocal(*a.shape, a.pose.R.transpose() * n));
    const Vec3 sb = b.pose.act(supportLocal(*b.shape, b.pose.R.transpose() * -n));
    w = sb - sa;
    return w.dot(n);
  };
  Vec3 n = toVec(dir);
  n = n.norm() > 0.0 ? Vec3(n.normalized()) : Vec3::UnitZ();
  Vec3 p = toVec(pos);
  double gap = gapAlong(n);
  // MPR's depth is measured along the ray from the shapes' centres through the
  // origin of the Minkowski difference: it overestimates the penetration when that
  // ray is not along the normal (long shapes, crossed). Refine: shoot again from
  // interior points set across the contact along the current normal (c_a below,
  // c_b above the witnesses), keep the answer when the gap along its normal closes
  // less (every supporting plane's gap bounds the true one from below).
  for (int r = 0; r < config.mpr_refinements; ++r) {
    const double d_infl = sum_margin - gap;  // inflated depth along n
    const double s = 0.5 * std::max(d_infl, 0.0) + config.refine_offset_m;
    const Vec3 ca = p - n * s, cb = p + n * s;
    oa.centre = &ca;
    ob.centre = &cb;
    const int r2 = boundedPenetration(oa, ob, ccd, depth, dir, pos);
    if (r2 == -2) q.budget_exhausted = true;
    if (r2 != 0) break;
    Vec3 n2 = toVec(dir);
    if (!(n2.norm() > 0.0)) break;
    n2.normalize();
    const double gap2 = gapAlong(n2);
    if (!(gap2 > gap + 1e-12)) break;  // no better: stop
    n = n2;
    gap = gap2;
    p = toVec(pos);
  }
  // Then a compass search on the sphere of normals: every gap along a direction is a
  // lower bound of the signed distance (separating-axis theorem, for convex shapes),
  // equal to it at the true normal, so any direction that widens the gap is a better
  // answer. Steps from search_step_rad, halved when no neighbour improves.
  // Supergradient ascent on the sphere: rotate n towards the tangential part of w,
  // by the angle that would align n with w, halved until the gap widens; then a
  // compass polish (alternating by 45° so that ridges do not trap it) at small steps.
  int evals = 0;
  gap = gapAlong(n);
  Vec3 w_n = w;
  while (evals < config.search_evaluations) {
    const Vec3 wt = w_n - n * w_n.dot(n);
    const double wt_norm = wt.norm();
    if (wt_norm <= 1e-12) break;
    const Vec3 u = wt / wt_norm;
    double theta = std::min(std::atan2(wt_norm, std::abs(w_n.dot(n))), config.search_step_rad * 4);
    bool improved = false;
    while (theta >= config.search_min_step_rad && evals < config.search_evaluations) {
      // renormalised: u is orthogonal to n only up to rounding, which compounds
      const Vec3 m = (n * std::cos(theta) + u * std::sin(theta)).normalized();
      const double g = gapAlong(m);
      ++evals;
      if (g > gap + 1e-12) {
        gap = g;
        n = m;
        w_n = w;
        improved = true;
        break;
      }
      theta *= 0.25;
    }
    if (!improved) break;
  }
  double step = config.search_step_rad;
  bool diagonal = false;
  while (evals < config.search_evaluations && step >= config.search_min_step_rad) {
    Vec3 t1 = anyPerpendicular(n), t2 = n.cross(t1);
    if (diagonal) {
      const Vec3 d = (t1 + t2) * M_SQRT1_2;
      t2 = (t1 - t2) * M_SQRT1_2;
      t1 = d;
    }
    const double tan_step = std::tan(step);
    bool improved = false;
    for (const Vec3& t : {t1, Vec3(-t1), t2, Vec3(-t2)}) {
      const Vec3 m = (n + t * tan_step).normalized();
      const double g = gapAlong(m);
      ++evals;
      if (g > gap + 1e-12) {
        gap = g;
        n = m;
        improved = true;
        break;
      }
    }
    if (!improved) {
      if (diagonal) step *= 0.25;
      diagonal = !diagonal;
    }
  }
  q.support_calls = budget.calls;
  q.normal = n;
  q.distance_m = gap;
  q.within_margin = gap <= sum_margin;
  // pos lies between the witnesses: put it on each real surface along n
  const double ha = a.pose.act(supportLocal(*a.shape, a.pose.R.transpose() * n)).dot(n);
  const double hb = b.pose.act(supportLocal(*b.shape, b.pose.R.transpose() * -n)).dot(n);
  q.point_a = p + n * (ha - p.dot(n));
  q.point_b = p + n * (hb - p.dot(n));
  return q;
}

bool intersect(const ShapeInstance& a, const ShapeInstance& b, const NarrowPhaseConfig& config,
               std::uint32_t* support_calls) noexcept {
  QueryBudget budget;
  const CcdObject oa{a.shape, &a.pose, 0.0, &budget};
  const CcdObject ob{b.shape, &b.pose, 0.0, &budget};
  const int hit = boundedIntersect(oa, ob, makeCcd(config), false);
  if (support_calls != nullptr) *support_calls = budget.calls;
  return hit == 1;
}

bool intersectGjk(const ShapeInstance& a, const ShapeInstance& b, const NarrowPhaseConfig& config,
                  std::uint32_t* support_calls) noexcept {
  QueryBudget budget;
  const CcdObject oa{a.shape, &a.pose, 0.0, &budget};
  const CcdObject ob{b.shape, &b.pose, 0.0, &budget};
  const int hit = boundedIntersect(oa, ob, makeCcd(config), true);
  if (support_calls != nullptr) *support_calls = budget.calls;
  return hit == 1;
}

}  // namespace hc::contact
