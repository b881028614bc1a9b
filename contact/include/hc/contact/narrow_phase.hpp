#pragma once
/// Narrow phase: one pair of convex shapes in the world → signed distance, normal,
/// witness points, and a contact manifold of up to kMaxManifoldPoints points.
/// Everything here is RT-safe (noexcept, no allocation, bounded).
///
/// Queries, per pair (QueryMethod says which one answered):
///  - closed forms, exact, for sphere–sphere, sphere–capsule, capsule–capsule
///    (segment–segment closest points), sphere–box, capsule–box (the core point
///    or segment against the box: closest points when apart, the least-overlap
///    separating axis when they intersect) and sphere–cylinder; they also give the
///    distance of separated shapes, at any range;
///  - otherwise libccd's MPR (ccdMPRPenetration) on the margin-inflated shapes
///    A⊕m_a, B⊕m_b: for convex shapes their depth is (m_a + m_b) − distance, so one
///    non-allocating query gives the penetration depth (distance < 0) and the
///    separation distance up to m_a + m_b. Beyond that range the pair is "apart"
///    and its distance is only known to be > m_a + m_b.
///    MPR measures the depth along the ray from the shapes' centres, which
///    overestimates it when that ray is not along the normal (long or crossed
///    shapes). So its normal is then improved by a bounded search (a supergradient
///    ascent, then a compass polish) of the direction that maximises the gap between
///    the real shapes' projections, a lower bound of the signed distance that is
///    exact at the true normal: the answer never claims more separation than there
///    is; it is exact in the face-contact tests (box on a table). Against FCL
///    (tests/contact, 10^5 poses per pair): distance errors > 0.5 mm on 7 % of the
///    shallow contacts of the pairs MPR answers (at worst 13 %, box–cylinder); MPR
///    alone: 25 %. Where the closed forms and FCL differ, FCL is provably off.
/// libccd's EPA (ccdGJKPenetration) and ccdGJKSeparate allocate: never used here.
/// libccd reports no iteration count: the support calls of each query are counted
/// in the support callbacks (`support_calls`); ccd.max_iterations is always set,
/// and each libccd call is abandoned past 8 max_iterations + 32 support calls (its
/// portal discovery is not capped by max_iterations), see `budget_exhausted`.
///
/// Conventions: the normal points from A to B (moving B by −distance·n along n
/// separates penetrating shapes); distance_m < 0 is a penetration depth;
/// point_a / point_b are on the real (not inflated) surfaces, point_b − point_a ≈
/// distance_m · normal.

#include <array>
#include <cstddef>
#include <cstdint>

#include "hc/contact/shapes.hpp"

namespace hc::contact {

/// A shape placed in the world, with its margin [m]: contacts are reported from a
/// distance of m_a + m_b on. RT-safe value.
struct ShapeInstance {
  const Shape* shape = nullptr;
  Se3 pose;               ///< shape frame in the world
  double margin_m = 0.0;  ///< >= 0
};

/// Narrow-phase limits. Validated by CollisionWorld::create (or by the caller).
struct NarrowPhaseConfig {
  int max_iterations = 100;       ///< libccd's cap (its default is unbounded), >= 1
  double mpr_tolerance_m = 1e-7;  ///< libccd's MPR boundary tolerance [m], > 0
  /// sphere/capsule pairs, either against a box, sphere–cylinder and box–box in
  /// closed form
  bool closed_forms = true;
  /// Extra MPR queries from interior points across the contact along the current
  /// normal (MPR alone overestimates the depth of crossed long shapes), >= 0.
  int mpr_refinements = 0;
  double refine_offset_m = 1e-3;  ///< how far inside each shape those points start [m], > 0
  /// After MPR, a compass search of the normal that maximises the gap between the
  /// shapes' projections (a lower bound of the signed distance, exact at the true
  /// normal): first step [rad], smallest step [rad], and a cap on gap evaluations
  /// (2 support calls each). search_evaluations = 0 turns it off.
  double search_step_rad = 0.05;
  double search_min_step_rad = 1e-3;
  int search_evaluations = 64;
  /// Manifold: a face of a box, cylinder cap or hull counts as a face against the
  /// normal when its normal is within this angle of it [rad].
  double face_angle_tol_rad = 0.1;
};

enum class QueryMethod : std::uint8_t { kClosedForm, kMpr };

/// One pair's answer (the deepest / closest point). RT-safe value.
struct PairQuery {
  bool within_margin = false;   ///< distance_m <= m_a + m_b (a contact is reported)
  double distance_m = 0.0;      ///< signed: < 0 penetration (valid when within_margin
                                ///< or method == kClosedForm)
  Vec3 normal = Vec3::UnitZ();  ///< unit, from A to B
  Vec3 point_a = Vec3::Zero();  ///< on A's surface [m, world]
  Vec3 point_b = Vec3::Zero();  ///< on B's surface [m, world]
  QueryMethod method = QueryMethod::kClosedForm;
  std::uint32_t support_calls = 0;  ///< libccd's work (0 for closed forms)
  /// A libccd call ran past 8 max_iterations + 32 support calls and was abandoned
  /// (libccd caps only part of MPR by max_iterations): the answer is the last good
  /// one, or "apart" when the first call was abandoned.
  bool budget_exhausted = false;
};

/// Distance, normal and points of one pair (see the file comment). RT-safe.
PairQuery queryPair(const ShapeInstance& a, const ShapeInstance& b,
                    const NarrowPhaseConfig& config) noexcept;

/// Yes/no: do the real shapes (margins ignored) intersect? libccd MPR. RT-safe.
bool intersect(const ShapeInstance& a, const ShapeInstance& b, const NarrowPhaseConfig& config,
               std::uint32_t* support_calls = nullptr) noexcept;
/// The same with GJK (ccdGJKIntersect; no allocation). RT-safe.
bool intersectGjk(const ShapeInstance& a, const ShapeInstance& b, const NarrowPhaseConfig& config,
                  std::uint32_t* support_calls = nullptr) noexcept;

/// Points of one contact manifold.
inline constexpr std::size_t kMaxManifoldPoints = 4;

struct ManifoldPoint {
  Vec3 point_a = Vec3::Zero();  ///< on A [m, world]
  Vec3 point_b = Vec3::Zero();  ///< on B [m, world]
  double distance_m = 0.0;      ///< signed along the pair's normal, < 0 penetration
};

struct Manifold {
  Vec3 normal = Vec3::UnitZ();  ///< from A to B (the query's)
  std::array<ManifoldPoint, kMaxManifoldPoints> points{};
  std::size_t count = 0;
};

/// The manifold of a pair whose query is within its margin: 1 point (the query's)
/// unless both sides offer a face or an edge across the normal, then the incident
/// feature clipped against the reference face (Sutherland–Hodgman), ≤ 4 points kept
/// (the deepest, then the ones that span the largest area), each within the margin.
/// Faces: box faces, cylinder caps, hull vertex sets within face_angle_tol_rad of the
/// normal; edges: capsule and cylinder sides, box edges. RT-safe.
Manifold buildManifold(const ShapeInstance& a, const ShapeInstance& b, const PairQuery& q,
                       const NarrowPhaseConfig& config) noexcept;

}  // namespace hc::contact
