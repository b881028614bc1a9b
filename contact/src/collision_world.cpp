#include "hc/contact/collision_world.hpp"

#include <algorithm>
#include <cmath>

namespace hc::contact {
namespace {

bool finitePose(const Se3& X) noexcept { return X.R.allFinite() && X.p.allFinite(); }

bool rigid(const Se3& X) noexcept {
  return finitePose(X) && (X.R.transpose() * X.R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
         X.R.determinant() > 0.0;
}

}  // namespace

CollisionData::CollisionData(const CollisionWorld& world) {
  const auto& t = *world.tables_;
  for (std::size_t i = 0; i < t.count; ++i) {
    enabled_[i] = t.enabled_at_start[i];
    order_[i] = static_cast<std::uint16_t>(i);
    poses_[i] = t.placement[i];
    aabbs_[i] = worldAabb(t.shapes[i], poses_[i], t.margin_m[i]);
  }
}

void CollisionWorld::allow(std::size_t a, std::size_t b, bool on) noexcept {
  const std::size_t k1 = a * kMaxCollisionObjects + b, k2 = b * kMaxCollisionObjects + a;
  for (const std::size_t k : {k1, k2}) {
    if (on) {
      tables_->allowed[k / 64] |= std::uint64_t{1} << (k % 64);
    } else {
      tables_->allowed[k / 64] &= ~(std::uint64_t{1} << (k % 64));
    }
  }
}

bool CollisionWorld::pairAllowed(std::size_t a, std::size_t b) const noexcept {
  const std::size_t k = a * kMaxCollisionObjects + b;
  return ((tables_->allowed[k / 64] >> (k % 64)) & 1u) != 0;
}

Expected<CollisionWorld> CollisionWorld::create(const sim::Model& model,
                                                std::span<const EnvironmentObject> environment,
                                                const CollisionWorldConfig& config) {
  const auto err = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "collision world: " + m);
  };
  if (!(std::isfinite(config.skin_margin_m) && config.skin_margin_m >= 0.0)) {
    return err("skin_margin_m must be finite and >= 0 [m]");
  }
  if (config.narrow.max_iterations < 1) return err("narrow.max_iterations must be >= 1");
  if (!(config.narrow.mpr_tolerance_m > 0.0 && std::isfinite(config.narrow.mpr_tolerance_m))) {
    return err("narrow.mpr_tolerance_m must be > 0 [m]");
  }
  if (!(config.narrow.face_angle_tol_rad >= 0.0 && config.narrow.face_angle_tol_rad < 0.5)) {
    return err("narrow.face_angle_tol_rad must be in [0, 0.5) [rad]");
  }
  if (model.shapes.size() > kMaxShapes) {
    return fail(StatusCode::kCapacityExceeded,
                "collision world: the model has " + std::to_string(model.shapes.size()) +
                    " shapes, more than kMaxShapes = " + std::to_string(kMaxShapes));
  }
  if (environment.size() > kMaxEnvironmentObjects) {
    return fail(StatusCode::kCapacityExceeded,
                "collision world: " + std::to_string(environment.size()) +
                    " environment objects, more than kMaxEnvironmentObjects = " +
                    std::to_string(kMaxEnvironmentObjects));
  }
  CollisionWorld w;
  w.config_ = config;
  w.tables_ = std::make_unique<Tables>();
  Tables& t = *w.tables_;
  std::array<std::uint32_t, kMaxCollisionObjects> group{}, mask{};
  for (const auto& s : model.shapes) {
    auto shape = shapeFromUrdf(s);
    if (!shape) return fail(shape.error().withContext("collision world"));
    if (s.body >= model.nbodies) return err("shape '" + s.name + "' is on no body of the model");
    const std::size_t i = t.count++;
    t.shapes[i] = *shape;
    t.placement[i] = s.placement;
    t.margin_m[i] = config.skin_margin_m;
    t.body[i] = static_cast<std::uint16_t>(s.body);
    t.enabled_at_start[i] = true;
    group[i] = config.skin_group;
    mask[i] = config.skin_mask;
    w.names_.push_back(s.name);
  }
  t.nskin = t.count;
  for (const auto& e : environment) {
    if (!(std::isfinite(e.margin_m) && e.margin_m >= 0.0)) {
      return err("environment object '" + e.name + "': margin_m must be finite and >= 0 [m]");
    }
    if (!rigid(e.pose)) {
      return err("environment object '" + e.name + "': pose is not a finite rigid transform");
    }
    const Shape& sh = e.shape;
    const bool ok = sh.kind == ShapeKind::kHull
                        ? sh.hull_count >= 4 && sh.hull_count <= kMaxHullPoints
                        : (sh.kind == ShapeKind::kBox ? sh.half_extents_m.minCoeff() > 0.0
                                                      : sh.radius_m > 0.0 && sh.length_m >= 0.0);
    if (!ok) {
      return err("environment object '" + e.name + "': bad " + shapeKindName(sh.kind) +
                 " sizes (build it with Shape::sphere/capsule/box/cylinder or makeHull)");
    }
    const std::size_t i = t.count++;
    t.shapes[i] = sh;
    t.placement[i] = e.pose;
    t.margin_m[i] = e.margin_m;
    t.body[i] = 0;
    t.kinematic[i] = e.kinematic;
    t.enabled_at_start[i] = true;
    group[i] = e.group;
    mask[i] = e.mask;
    w.names_.push_back(e.name);
  }
  for (std::size_t i = 0; i < t.count; ++i) {
    for (std::size_t j = i + 1; j < t.count; ++j) {
      if (w.names_[i] == w.names_[j]) return err("two objects are named '" + w.names_[i] + "'");
    }
  }
  const auto find = [&](const std::string& n) -> std::optional<std::size_t> {
    for (std::size_t i = 0; i < t.count; ++i) {
      if (w.names_[i] == n) return i;
    }
    return std::nullopt;
  };

  // the nearest shape-carrying strict ancestor of each body (0: none / the world)
  std::array<bool, kMaxBodies> has_shape{};
  for (std::size_t i = 0; i < t.nskin; ++i) has_shape[t.body[i]] = true;
  std::array<std::size_t, kMaxBodies> shape_parent{};
  for (std::size_t b = 1; b < model.nbodies; ++b) {
    std::size_t p = model.parent[b];
    while (p != 0 && !has_shape[p]) p = model.parent[p];
    shape_parent[b] = p;
  }

  for (std::size_t i = 0; i < t.count; ++i) {
    for (std::size_t j = i + 1; j < t.count; ++j) {
      const bool skin_i = i < t.nskin, skin_j = j < t.nskin;
      const PairClass pc = skin_i && skin_j   ? PairClass::kSelf
                           : skin_i || skin_j ? PairClass::kSkinEnvironment
                                              : PairClass::kEnvironmentEnvironment;
      bool on = pc == PairClass::kSelf              ? config.self_collision
                : pc == PairClass::kSkinEnvironment ? config.skin_environment
                                                    : config.environment_environment;
      if (pc == PairClass::kSelf) {
        const std::size_t bi = t.body[i], bj = t.body[j];
        if (bi == bj) on = false;
        if (config.skip_adjacent && (shape_parent[bi] == bj || shape_parent[bj] == bi)) on = false;
      }
      if (pc == PairClass::kEnvironmentEnvironment && !t.kinematic[i] && !t.kinematic[j]) {
        on = false;  // two static objects never move
      }
      if ((group[i] & mask[j]) == 0 || (group[j] & mask[i]) == 0) on = false;
      w.allow(i, j, on);
    }
  }
  for (const auto& [na, nb] : config.excluded_pairs) {
    const auto a = find(na), b = find(nb);
    if (!a || !b) {
      return err("excluded pair ('" + na + "', '" + nb + "'): no object named '" + (a ? nb : na) +
                 "'");
    }
    w.allow(*a, *b, false);
  }
  for (const auto& n : config.disabled) {
    const auto a = find(n);
    if (!a) return err("disabled object '" + n + "': no object of that name");
    t.enabled_at_start[*a] = false;
  }

  if (config.exclude_touching_at_neutral && t.nskin > 1) {
    sim::Data kin(model);
    sim::forwardKinematics(model, kin, model.neutral());
    CollisionData d(w);
    w.update(d, kin);
    for (std::size_t i = 0; i < t.nskin; ++i) {
      for (std::size_t j = i + 1; j < t.nskin; ++j) {
        if (!w.pairAllowed(i, j) || !d.aabbs_[i].overlaps(d.aabbs_[j])) continue;
        const ShapeInstance a{&t.shapes[i], d.poses_[i], t.margin_m[i]};
        const ShapeInstance b{&t.shapes[j], d.poses_[j], t.margin_m[j]};
        if (queryPair(a, b, config.narrow).within_margin) {
          w.allow(i, j, false);
          w.excluded_at_neutral_.emplace_back(w.names_[i], w.names_[j]);
        }
      }
    }
  }
  return w;
}

void CollisionWorld::setEnabled(CollisionData& data, std::size_t object, bool on) const noexcept {
  if (object < tables_->count) data.enabled_[object] = on;
}

Status CollisionWorld::setEnvironmentPose(CollisionData& data, std::size_t e,
                                          const Se3& pose) const noexcept {
  const std::size_t i = tables_->nskin + e;
  if (i >= tables_->count || !tables_->kinematic[i]) {
    return {StatusCode::kInvalidArgument, "setEnvironmentPose: not a kinematic object"};
  }
  if (!finitePose(pose)) {
    return {StatusCode::kInvalidArgument, "setEnvironmentPose: pose not finite"};
  }
  data.poses_[i] = pose;
  return Status::ok();
}

void CollisionWorld::update(CollisionData& data, const sim::Data& kin) const noexcept {
  update(data, std::span<const Se3>(kin.oMi.data(), kin.oMi.size()));
}

void CollisionWorld::update(CollisionData& data, std::span<const Se3> oMi) const noexcept {
  const Tables& t = *tables_;
  for (std::size_t i = 0; i < t.nskin; ++i) {
    const std::size_t b = t.body[i];
    data.poses_[i] = b < oMi.size() ? oMi[b] * t.placement[i] : t.placement[i];
  }
  for (std::size_t i = 0; i < t.count; ++i) {
    data.aabbs_[i] = worldAabb(t.shapes[i], data.poses_[i], t.margin_m[i]);
  }
}

void CollisionWorld::broadPhase(CollisionData& data, BroadPhase method) const noexcept {
  const Tables& t = *tables_;
  const std::size_t n = t.count;
  data.npairs_ = 0;
  std::uint64_t dropped = 0;
  const auto consider = [&](std::size_t a, std::size_t b) noexcept {
    if (a > b) std::swap(a, b);
    if (!data.enabled_[a] || !data.enabled_[b] || !pairAllowed(a, b)) return;
    if (!data.aabbs_[a].overlaps(data.aabbs_[b])) return;
    if (data.npairs_ == kMaxBroadPhasePairs) {
      ++dropped;
      return;
    }
    data.pairs_[data.npairs_++] = {static_cast<std::uint16_t>(a), static_cast<std::uint16_t>(b)};
  };
  if (method == BroadPhase::kAllPairs) {
    for (std::size_t a = 0; a < n; ++a) {
      for (std::size_t b = a + 1; b < n; ++b) consider(a, b);
    }
  } else {
    // insertion sort of last cycle's order: O(n) when little moved
    auto& o = data.order_;
    for (std::size_t i = 1; i < n; ++i) {
      const std::uint16_t k = o[i];
      const double x = data.aabbs_[k].lo.x();
      std::size_t j = i;
      while (j > 0 && data.aabbs_[o[j - 1]].lo.x() > x) {
        o[j] = o[j - 1];
        --j;
      }
      o[j] = k;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double hi = data.aabbs_[o[i]].hi.x();
      for (std::size_t j = i + 1; j < n && data.aabbs_[o[j]].lo.x() <= hi; ++j)
        consider(o[i], o[j]);
    }
  }
  data.stats_.pair_overflows += dropped;
  data.stats_.candidate_pairs = static_cast<std::uint32_t>(data.npairs_);
}

Status CollisionWorld::detect(CollisionData& data) const noexcept {
  const Tables& t = *tables_;
  const std::uint64_t pair_overflows = data.stats_.pair_overflows;
  broadPhase(data, config_.broad_phase);
  CollisionStats& st = data.stats_;
  st.touching_pairs = st.mpr_queries = st.closed_form_queries = st.support_calls = 0;
  ++st.cycles;
  data.ncontacts_ = 0;
  std::uint64_t dropped = 0;
  for (std::size_t k = 0; k < data.npairs_; ++k) {
    const auto [a, b] = data.pairs_[k];
    const ShapeInstance sa{&t.shapes[a], data.poses_[a], t.margin_m[a]};
    const ShapeInstance sb{&t.shapes[b], data.poses_[b], t.margin_m[b]};
    const PairQuery q = queryPair(sa, sb, config_.narrow);
    if (q.method == QueryMethod::kMpr) {
      ++st.mpr_queries;
    } else {
      ++st.closed_form_queries;
    }
    st.support_calls += q.support_calls;
    st.max_support_calls = std::max(st.max_support_calls, q.support_calls);
    if (!q.within_margin) continue;
    ++st.touching_pairs;
    const Manifold m = buildManifold(sa, sb, q, config_.narrow);
    for (std::size_t p = 0; p < m.count; ++p) {
      if (data.ncontacts_ == kMaxContacts) {
        ++dropped;
        continue;
      }
      Contact& c = data.contacts_[data.ncontacts_++];
      c.object_a = a;
      c.object_b = b;
      c.body_a = t.body[a];
      c.body_b = t.body[b];
      c.point_a = m.points[p].point_a;
      c.point_b = m.points[p].point_b;
      c.normal = m.normal;
      c.distance_m = m.points[p].distance_m;
      c.manifold_size = static_cast<std::uint8_t>(m.count);
      c.method = q.method;
    }
  }
  st.contact_overflows += dropped;
  if (dropped > 0) return {StatusCode::kCapacityExceeded, "contact list full: contacts dropped"};
  if (st.pair_overflows != pair_overflows) {
    return {StatusCode::kCapacityExceeded, "broad phase pair list full: pairs dropped"};
  }
  return Status::ok();
}

}  // namespace hc::contact
