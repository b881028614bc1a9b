#pragma once
// Exact closed forms of the narrow phase (private to it), each in the frame of its
// second shape: a segment (a capsule's core; a point for a sphere) against a box
// centred at the origin, a point against a cylinder, and segment–segment closest
// points. RT-safe (noexcept, no allocation, bounded loops).
#include "hc/contact/shapes.hpp"

namespace hc::contact::detail {

/// The segment [p0, p1] against the box |x_i| <= half_i (box frame, [m]).
struct SegmentBox {
  /// Signed: > 0 the distance between the segment and the box; <= 0 minus the
  /// segment's penetration depth (the shortest translation that separates them).
  double distance_m = 0.0;
  Vec3 normal = Vec3::UnitZ();        ///< unit, from the box towards the segment
  Vec3 point_box = Vec3::Zero();      ///< on the box's surface
  Vec3 point_segment = Vec3::Zero();  ///< on the segment: point_box + distance_m · normal
  bool edge_axis = false;             ///< penetration along a segment × box-edge axis
};

/// Exact: separated, the closest points (the distance² to the box is convex and
/// piecewise quadratic in the segment's parameter, with at most 6 breakpoints where
/// a coordinate enters or leaves the box's slab: minimised piece by piece);
/// intersecting, the least-overlap axis among the box's 3 face normals and the 3
/// segment × box-edge directions (for a segment and a box these are all the face
/// normals of their Minkowski difference, so the least overlap among them is the
/// penetration depth). RT-safe.
SegmentBox segmentBox(const Vec3& p0, const Vec3& p1, const Vec3& half) noexcept;

/// The point c against the cylinder ρ <= radius, |z| <= half_length (its frame,
/// [m]), the same fields (point_segment = c): apart, the clamped point; inside, the
/// nearer of the side and the cap. RT-safe.
SegmentBox pointCylinder(const Vec3& c, double radius_m, double half_length_m) noexcept;

/// Two boxes |x_i| <= ha_i in frame Xa and |x_i| <= hb_i in frame Xb (world, [m]).
struct BoxBox {
  /// Signed: > 0 the distance; <= 0 minus the penetration depth.
  double distance_m = 0.0;
  Vec3 normal = Vec3::UnitZ();  ///< unit, from A to B (world)
  Vec3 point_a = Vec3::Zero();  ///< on A's surface (world)
  Vec3 point_b = Vec3::Zero();  ///< on B's surface: point_a + distance_m · normal
  /// Separated, and the best separating axis's witnesses did not certify the
  /// distance: it came from the 24 edge–box queries instead.
  bool edge_search = false;
};

/// Exact, by the separating-axis theorem over the 15 axes (3 + 3 face normals, 9
/// edge × edge directions: every face normal of the Minkowski difference of two
/// boxes is among them). Intersecting: the least overlap is the penetration depth.
/// Separated: the widest gap is a lower bound of the distance, equal to it when a
/// support vertex of one box (clamped into the other) or the two support edges
/// realise it, which is checked; otherwise (vertex–vertex, vertex–edge or parallel
/// edges closest) the distance is the least of the 24 segment–box distances of each
/// box's edges against the other box (a closest pair always has a point on an edge).
/// An edge axis must beat the best face axis by 1e-6 m, so nearly parallel faces
/// keep a face normal (and a face manifold). RT-safe.
BoxBox boxBox(const Se3& Xa, const Vec3& ha, const Se3& Xb, const Vec3& hb) noexcept;

/// Closest points c1 on [p1, q1] and c2 on [p2, q2] (Ericson, Real-Time Collision
/// Detection, 5.1.9), degenerate segments included. RT-safe.
void closestSegmentSegment(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2, Vec3& c1,
                           Vec3& c2) noexcept;

}  // namespace hc::contact::detail
