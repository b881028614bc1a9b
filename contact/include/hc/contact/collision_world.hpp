#pragma once
/// CollisionWorld: the manikin's convex skin (sim::Model::shapes) plus environment
/// objects (static or kinematic), the collision filters, a broad phase and the
/// narrow phase, filling a bounded contact list each cycle.
///
///   auto world = CollisionWorld::create(model, environment, config);  // setup: may fail
///   CollisionData data(*world);                                       // setup: sized once
///   // each cycle (RT-safe: noexcept, no allocation, loops bounded by the capacities):
///   world->setEnvironmentPose(data, tool, X_world_tool);  // kinematic objects only
///   world->update(data, kinematics);   // world poses and AABBs from sim::Data::oMi
///   Status s = world->detect(data);    // broad phase, narrow phase, manifolds
///   for (const Contact& c : data.contacts()) { ... }
///
/// Objects: the skin's shapes first (object i = model.shapes[i], on body
/// model.shapes[i].body), then the environment objects (on body 0, the world). A pair
/// is (a, b) with a < b, so in a skin–environment contact A is the skin.
/// Filters, all decided at setup except the per-object enable flag:
///  - the pair class (self, skin–environment, environment–environment) on/off;
///  - shapes on the same body, and on adjacent bodies (one is the nearest
///    shape-carrying ancestor of the other: massless links of spherical joints and
///    fixed links are skipped), never collide (`skip_adjacent`);
///  - groups and masks (bitwise, Bullet's rule): a and b may collide when
///    (group_a & mask_b) != 0 and (group_b & mask_a) != 0;
///  - named pairs excluded, and optionally every skin pair that already touches at
///    the neutral configuration (`exclude_touching_at_neutral`);
///  - the per-object enable flag in the data (setEnabled), which the cycle may change.
/// Broad phase: sweep-and-prune on x over world AABBs grown by the margins (order
/// kept from cycle to cycle, an insertion sort), or a plain all-pairs pass; the pair
/// list is bounded (kMaxBroadPhasePairs), its overflow counted. Narrow phase and
/// manifolds: narrow_phase.hpp. A full contact list (kMaxContacts) is counted and
/// returned as kCapacityExceeded; the contacts kept are valid.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "hc/contact/narrow_phase.hpp"
#include "hc/contact/shapes.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/model.hpp"

namespace hc::contact {

inline constexpr std::size_t kMaxEnvironmentObjects = 16;
inline constexpr std::size_t kMaxCollisionObjects = kMaxShapes + kMaxEnvironmentObjects;
/// Candidate pairs one broad phase may hand to the narrow phase.
inline constexpr std::size_t kMaxBroadPhasePairs = 512;

/// Every group bit.
inline constexpr std::uint32_t kAllGroups = 0xFFFFFFFFu;

/// An object of the scene. Setup only (owns a std::string).
struct EnvironmentObject {
  std::string name;
  Shape shape;
  Se3 pose;                 ///< shape frame in the world (initial pose if kinematic)
  double margin_m = 0.0;    ///< >= 0
  bool kinematic = false;   ///< its pose may be set each cycle
  std::uint32_t group = 2;  ///< environment by default
  std::uint32_t mask = kAllGroups;
};

enum class PairClass : std::uint8_t { kSelf, kSkinEnvironment, kEnvironmentEnvironment };

enum class BroadPhase : std::uint8_t { kSweepAndPrune, kAllPairs };

/// How the world is built. Setup only.
struct CollisionWorldConfig {
  double skin_margin_m = 0.005;  ///< margin of every skin shape [m], >= 0
  std::uint32_t skin_group = 1;
  std::uint32_t skin_mask = kAllGroups;
  bool self_collision = true;               ///< pair class kSelf
  bool skin_environment = true;             ///< pair class kSkinEnvironment
  bool environment_environment = false;     ///< pair class kEnvironmentEnvironment
  bool skip_adjacent = true;                ///< shapes on adjacent bodies never collide
  bool exclude_touching_at_neutral = true;  ///< skin pairs within margin at q = neutral
  std::vector<std::pair<std::string, std::string>> excluded_pairs;  ///< by object name
  std::vector<std::string> disabled;  ///< objects disabled at start, by name
  BroadPhase broad_phase = BroadPhase::kSweepAndPrune;
  NarrowPhaseConfig narrow;
};

/// One contact point. A pair with a face contact gives up to kMaxManifoldPoints of
/// them, with the same pair and normal.
struct Contact {
  std::uint16_t object_a = 0;  ///< object index (skin shape i, then environment)
  std::uint16_t object_b = 0;
  std::uint16_t body_a = 0;  ///< model body of A (0: the world / environment)
  std::uint16_t body_b = 0;
  Vec3 point_a = Vec3::Zero();     ///< on A [m, world]
  Vec3 point_b = Vec3::Zero();     ///< on B [m, world]
  Vec3 normal = Vec3::UnitZ();     ///< unit, from A to B
  double distance_m = 0.0;         ///< signed, < 0: penetration depth; <= margin_a + margin_b
  std::uint8_t manifold_size = 1;  ///< points of this pair's manifold
  QueryMethod method = QueryMethod::kClosedForm;
};

/// Counters of the last detect() and since construction. RT-safe to read.
struct CollisionStats {
  std::uint32_t candidate_pairs = 0;      ///< last cycle: pairs from the broad phase
  std::uint32_t touching_pairs = 0;       ///< last cycle: pairs within margin
  std::uint32_t mpr_queries = 0;          ///< last cycle
  std::uint32_t closed_form_queries = 0;  ///< last cycle
  std::uint32_t support_calls = 0;        ///< last cycle: libccd support calls, both shapes
  std::uint32_t max_support_calls = 0;    ///< since construction, one query's most
  std::uint64_t pair_overflows = 0;       ///< since construction: pairs dropped (list full)
  std::uint64_t contact_overflows = 0;    ///< since construction: contacts dropped
  std::uint64_t cycles = 0;
};

class CollisionWorld;

/// Everything the cycle writes. CollisionData(world) sizes it (setup only).
class CollisionData {
 public:
  explicit CollisionData(const CollisionWorld& world);

  std::span<const Contact> contacts() const noexcept { return {contacts_.data(), ncontacts_}; }
  /// The broad phase's candidate pairs of the last detect().
  std::span<const std::pair<std::uint16_t, std::uint16_t>> pairs() const noexcept {
    return {pairs_.data(), npairs_};
  }
  const CollisionStats& stats() const noexcept { return stats_; }
  const Se3& pose(std::size_t object) const noexcept { return poses_[object]; }
  const Aabb& aabb(std::size_t object) const noexcept { return aabbs_[object]; }
  bool enabled(std::size_t object) const noexcept { return enabled_[object]; }

 private:
  friend class CollisionWorld;
  std::array<Se3, kMaxCollisionObjects> poses_{};
  std::array<Aabb, kMaxCollisionObjects> aabbs_{};
  std::array<bool, kMaxCollisionObjects> enabled_{};
  std::array<std::uint16_t, kMaxCollisionObjects> order_{};  // sweep-and-prune, by aabb lo.x
  std::array<std::pair<std::uint16_t, std::uint16_t>, kMaxBroadPhasePairs> pairs_{};
  std::size_t npairs_ = 0;
  std::array<Contact, kMaxContacts> contacts_{};
  std::size_t ncontacts_ = 0;
  CollisionStats stats_;
};

/// The immutable collision model. create() is setup only; the rest is RT-safe.
class CollisionWorld {
 public:
  /// Builds the world from the model's skin and `environment`; names the first
  /// bad shape, object, name or capacity. Setup only.
  static Expected<CollisionWorld> create(const sim::Model& model,
                                         std::span<const EnvironmentObject> environment,
                                         const CollisionWorldConfig& config = {});

  std::size_t objectCount() const noexcept { return tables_->count; }
  std::size_t skinCount() const noexcept { return tables_->nskin; }
  /// Object index of environment object e.
  std::size_t environmentObject(std::size_t e) const noexcept { return tables_->nskin + e; }
  const Shape& shape(std::size_t object) const noexcept { return tables_->shapes[object]; }
  double margin(std::size_t object) const noexcept { return tables_->margin_m[object]; }
  std::size_t body(std::size_t object) const noexcept { return tables_->body[object]; }
  /// May objects a and b collide (every setup filter; not the enable flags)?
  bool pairAllowed(std::size_t a, std::size_t b) const noexcept;
  /// Names (setup only: reports, tests).
  const std::string& name(std::size_t object) const { return names_[object]; }
  /// The skin pairs excluded because they touch at the neutral configuration.
  const std::vector<std::pair<std::string, std::string>>& excludedAtNeutral() const {
    return excluded_at_neutral_;
  }
  const CollisionWorldConfig& config() const noexcept { return config_; }

  // ---- the cycle (RT-safe) ----

  /// Enables or disables one object (a disabled object is in no pair).
  void setEnabled(CollisionData& data, std::size_t object, bool on) const noexcept;
  /// Sets a kinematic environment object's pose; kInvalidArgument (and no change)
  /// for a static or unknown object or a non-finite pose.
  Status setEnvironmentPose(CollisionData& data, std::size_t environment_index,
                            const Se3& pose_world) const noexcept;
  /// World poses and AABBs of the skin from the body poses (sim::Data::oMi after
  /// forwardKinematics), and of the environment from its current poses.
  void update(CollisionData& data, const sim::Data& kinematics) const noexcept;
  void update(CollisionData& data, std::span<const Se3> body_poses) const noexcept;
  /// Broad phase, narrow phase and manifolds into data.contacts().
  /// kCapacityExceeded when pairs or contacts were dropped (counted in the stats).
  Status detect(CollisionData& data) const noexcept;
  /// Only the broad phase (for benchmarks and tests), with either method.
  void broadPhase(CollisionData& data, BroadPhase method) const noexcept;

 private:
  struct Tables {
    std::size_t count = 0;
    std::size_t nskin = 0;
    std::array<Shape, kMaxCollisionObjects> shapes{};
    std::array<Se3, kMaxCollisionObjects> placement{};  // skin: in its body; env: in the world
    std::array<double, kMaxCollisionObjects> margin_m{};
    std::array<std::uint16_t, kMaxCollisionObjects> body{};
    std::array<bool, kMaxCollisionObjects> kinematic{};
    std::array<bool, kMaxCollisionObjects> enabled_at_start{};
    // allowed pairs, one bit per (a, b)
    std::array<std::uint64_t, (kMaxCollisionObjects * kMaxCollisionObjects + 63) / 64> allowed{};
  };
  CollisionWorld() = default;
  void allow(std::size_t a, std::size_t b, bool on) noexcept;

  std::unique_ptr<Tables> tables_;  // large (shapes hold their hull storage): on the heap
  std::vector<std::string> names_;
  std::vector<std::pair<std::string, std::string>> excluded_at_neutral_;
  CollisionWorldConfig config_;

  friend class CollisionData;
};

}  // namespace hc::contact
