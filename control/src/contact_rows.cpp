#include "controller_internal.hpp"

#include <algorithm>
#include <cmath>

#include "hc/rt/clock.hpp"

// Contacts as constraint rows: the collision world at q (FK done), the contacts
// kept (the deepest, at most contacts.max_rows), and for each the row
//   j = nᵀ (J_B(p_B) − J_A(p_A)),   gap = d (d > 0) or bias_fraction · d (d ≤ 0),
// so that j q̇ + gap / dt ≥ 0 keeps the signed distance d ≥ 0 after the step,
// to first order. A kinematic environment object's own velocity moves the row's
// bias: its part of d's rate, nᵀ v_obj(p), does not depend on q̇.

namespace hc::control::detail {

namespace {

static_assert(contact::kMaxCollisionObjects <= 256, "contactRowKey packs object indices in 8 bits");
static_assert(kMaxContacts <= 256, "contact_order holds contact indices in 8 bits");

// row += sign · nᵀ J_lin(p): the linear velocity of the point p (world) fixed on
// `body`, along n, per velocity coordinate. A chain walk to the root, as
// sim::computeFrameJacobian does, projected on n on the fly: nᵀ(a × r) = aᵀ(r × n).
template <typename Row>
void addPointRow(const sim::Model& model, const sim::Data& kin, std::size_t body, const Vec3& p,
                 const Vec3& n, double sign, Row&& row) noexcept {
  for (std::size_t j = body, steps = 0; j != 0 && steps < model.nbodies;
       j = model.parent[j], ++steps) {
    const int iv = model.idx_v[j];
    const sim::Se3& M = kin.oMi[j];
    const Vec3 rxn = (p - M.p).cross(n);
    switch (model.joint_type[j]) {
      case sim::JointType::kFixed:
        break;
      case sim::JointType::kRevolute:
        row(iv) += sign * (M.R * model.axis[j]).dot(rxn);
        break;
      case sim::JointType::kPrismatic:
        row(iv) += sign * (M.R * model.axis[j]).dot(n);
        break;
      case sim::JointType::kSpherical:
        for (int k = 0; k < 3; ++k) row(iv + k) += sign * M.R.col(k).dot(rxn);
        break;
      case sim::JointType::kFree:
        for (int k = 0; k < 3; ++k) {
          row(iv + k) += sign * M.R.col(k).dot(n);
          row(iv + 3 + k) += sign * M.R.col(k).dot(rxn);
        }
        break;
    }
  }
}

// nᵀ v(p) of a kinematic environment object (zero for the skin and static objects).
double objectNormalSpeed(const contact::CollisionWorld& w, const ControllerData& cd,
                         std::size_t object, const Vec3& p, const Vec3& n) noexcept {
  if (object < w.skinCount()) return 0.0;
  const Vec6& t = cd.environment_twist[object - w.skinCount()];
  const Vec3 r = p - cd.collision->pose(object).p;
  return n.dot(t.head<3>() + t.tail<3>().cross(r));
}

// Two tangent rows per contact row, after every unilateral row (limits and
// normals are rows [0, first)), each coupled to its normal row.
void addFrictionRows(const sim::Model& model, const ControllerModel& cm,
                     ControllerData& cd) noexcept {
  ConstraintRows& rows = cd.rows;
  cd.friction_rows = 0;
  const int first = rows.rows;
  for (int k = 0; k < first; ++k) cd.friction.normal[static_cast<std::size_t>(k)] = -1;
  if (!cm.frictionEnabled()) return;
  const contact::CollisionWorld& w = *cm.collisionWorld();
  const auto contacts = cd.collision->contacts();
  for (int k = 0; k < first; ++k) {
    if (rows.kind[static_cast<std::size_t>(k)] != RowKind::kContact) continue;
    const contact::Contact& c = contacts[rows.source[static_cast<std::size_t>(k)]];
    // a tangent basis: the axis least aligned with n, made orthogonal to it
    const Vec3& n = c.normal;
    Eigen::Index axis = 0;
    n.cwiseAbs().minCoeff(&axis);
    const Vec3 t1 = n.cross(Vec3::Unit(axis)).normalized();
    const Vec3 t2 = n.cross(t1);
    const std::uint32_t key = rows.key[static_cast<std::size_t>(k)];
    for (int j = 0; j < 2; ++j) {
      if (rows.rows >= static_cast<int>(kMaxConstraintRows)) {
        ++rows.dropped;
        return;
      }
      const Vec3& t = j == 0 ? t1 : t2;
      const int r = rows.rows++;
      auto row = rows.J.row(r);
      row.setZero();
      auto at = [&row](int v) -> double& { return row(v); };
      addPointRow(model, cd.kin, c.body_b, c.point_b, t, 1.0, at);
      addPointRow(model, cd.kin, c.body_a, c.point_a, t, -1.0, at);
      const double drift = objectNormalSpeed(w, cd, c.object_b, c.point_b, t) -
                           objectNormalSpeed(w, cd, c.object_a, c.point_a, t);
      rows.gap[r] = drift * cm.dt();  // no position to restore along a tangent
      rows.source[static_cast<std::size_t>(r)] = rows.source[static_cast<std::size_t>(k)];
      rows.kind[static_cast<std::size_t>(r)] = RowKind::kFriction;
      rows.key[static_cast<std::size_t>(r)] =
          key | (1U << 30U) | (static_cast<std::uint32_t>(j) << 16U);
      cd.friction.normal[static_cast<std::size_t>(r)] = static_cast<std::int16_t>(k);
      cd.friction.mu[static_cast<std::size_t>(r)] = cm.frictionCoefficient();
      ++cd.friction_rows;
    }
  }
}

}  // namespace

void addContactRows(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                    std::int64_t now_ns) noexcept {
  cd.contact_rows = 0;
  cd.max_penetration_m = 0.0;
  const contact::CollisionWorld* w = cm.collisionWorld();
  if (w == nullptr) return;
  const std::int64_t t0 = monotonicNs();
  contact::CollisionData& col = *cd.collision;
  w->update(col, cd.kin);
  // kCapacityExceeded: pairs or contacts dropped (counted in the stats); the ones kept are valid
  const bool lost = !w->detect(col).isOk();
  const auto contacts = col.contacts();
  // the contacts that can give a row: at least one side moves with q
  std::size_t n = 0;
  for (std::size_t i = 0; i < contacts.size(); ++i) {
    const contact::Contact& c = contacts[i];
    if (c.body_a == 0 && c.body_b == 0) continue;
    cd.contact_order[n++] = static_cast<std::uint8_t>(i);
    cd.max_penetration_m = std::max(cd.max_penetration_m, -c.distance_m);
  }
  // the deepest max_rows of them (a partial selection: n <= kMaxContacts)
  const auto keep = std::min<std::size_t>(n, static_cast<std::size_t>(cm.maxContactRows()));
  for (std::size_t k = 0; k < keep; ++k) {
    std::size_t best = k;
    for (std::size_t i = k + 1; i < n; ++i) {
      if (contacts[cd.contact_order[i]].distance_m < contacts[cd.contact_order[best]].distance_m) {
        best = i;
      }
    }
    std::swap(cd.contact_order[k], cd.contact_order[best]);
  }
  bool dropped = lost || n > keep;
  cd.contact_rows_dropped += n - keep;
  // ascending keys (pair, then the point's place in its manifold): the warm start's order
  auto key = [&](std::size_t k) {
    const contact::Contact& c = contacts[cd.contact_order[k]];
    std::size_t point = 0;  // its place among the pair's contacts, which detect() lists together
    for (std::size_t i = cd.contact_order[k]; i > 0; --i) {
      const contact::Contact& prev = contacts[i - 1];
      if (prev.object_a != c.object_a || prev.object_b != c.object_b) break;
      ++point;
    }
    return contactRowKey(c.object_a, c.object_b, point);
  };
  for (std::size_t k = 1; k < keep; ++k) {  // insertion sort, keep <= kMaxContacts
    const std::uint8_t v = cd.contact_order[k];
    const std::uint32_t kv = key(k);
    std::size_t i = k;
    while (i > 0 && key(i - 1) > kv) {
      cd.contact_order[i] = cd.contact_order[i - 1];
      --i;
    }
    cd.contact_order[i] = v;
  }
  ConstraintRows& rows = cd.rows;
  for (std::size_t k = 0; k < keep; ++k) {
    const std::size_t ci = cd.contact_order[k];
    const contact::Contact& c = contacts[ci];
    if (rows.rows >= static_cast<int>(kMaxConstraintRows)) {
      ++rows.dropped;
      dropped = true;
      continue;
    }
    const int r = rows.rows++;
    auto row = rows.J.row(r);
    row.setZero();
    auto at = [&row](int v) -> double& { return row(v); };
    addPointRow(model, cd.kin, c.body_b, c.point_b, c.normal, 1.0, at);
    addPointRow(model, cd.kin, c.body_a, c.point_a, c.normal, -1.0, at);
    const double d = c.distance_m;
    const double gap = d > 0.0 ? d : cm.contactBiasFraction() * d;
    // d's rate from the objects' own motion, independent of q̇: in the gap, per dt
    const double drift = objectNormalSpeed(*w, cd, c.object_b, c.point_b, c.normal) -
                         objectNormalSpeed(*w, cd, c.object_a, c.point_a, c.normal);
    rows.gap[r] = gap + drift * cm.dt();
    rows.source[static_cast<std::size_t>(r)] = static_cast<std::uint16_t>(ci);
    rows.kind[static_cast<std::size_t>(r)] = RowKind::kContact;
    rows.key[static_cast<std::size_t>(r)] = key(k);
    ++cd.contact_rows;
  }
  addFrictionRows(model, cm, cd);
  if (dropped) cd.faults.raise(kFaultContactsDropped, now_ns);
  cd.contact_phase_ns = monotonicNs() - t0;
}

}  // namespace hc::control::detail

namespace hc::control {

Status setEnvironmentPose(const ControllerModel& cm, ControllerData& cd,
                          std::size_t environment_index, const Se3& pose,
                          const Vec6& twist) noexcept {
  const contact::CollisionWorld* w = cm.collisionWorld();
  if (w == nullptr || cd.collision == nullptr) {
    return {StatusCode::kInvalidArgument, "setEnvironmentPose: the controller has no contacts"};
  }
  if (environment_index >= contact::kMaxEnvironmentObjects || !twist.allFinite()) {
    return {StatusCode::kInvalidArgument,
            "setEnvironmentPose: unknown object or non-finite twist: not moved"};
  }
  const Status s = w->setEnvironmentPose(*cd.collision, environment_index, pose);
  if (!s.isOk()) return s;
  cd.environment_twist[environment_index] = twist;
  return Status::ok();
}

}  // namespace hc::control
