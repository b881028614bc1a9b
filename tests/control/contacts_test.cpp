// Contacts as rows of the controller's LCP (control/src/contact_rows.cpp): the
// row against a finite difference of the contact point's motion, the hand
// pressed on a table with 100 N of target pull (with its baseline: the same run
// with contacts off goes through), a self-collision, a kinematic object carrying
// the hand, the LCP with contact rows against Lemke, the extended projection
// covering the contact rows, and the setup's refusals.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>

#include "hc/contact/collision_world.hpp"
#include "hc/control/controller.hpp"
#include "hc/sim/models.hpp"

namespace hc::control {
namespace {

using sim::ConfigVector;
using sim::Model;

const Model& humanoid() {
  static const Model m = sim::loadHumanoid().value();
  return m;
}

std::size_t shapeIndex(const Model& m, const std::string& name) {
  for (std::size_t i = 0; i < m.shapes.size(); ++i) {
    if (m.shapes[i].name == name) return i;
  }
  ADD_FAILURE() << "no shape " << name;
  return 0;
}

// the world AABB of a skin shape at q
contact::Aabb skinAabb(const Model& m, const ConfigVector& q, const std::string& name) {
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  const auto& s = m.shapes[shapeIndex(m, name)];
  return contact::worldAabb(*contact::shapeFromUrdf(s), d.oMi[s.body] * s.placement, 0.0);
}

// The right elbow bent (the forearm forward), so the hand can go down.
ConfigVector bentArm(const Model& m) {
  ConfigVector q = m.neutral();
  q[m.idx_q[*m.findJoint("r_elbow")]] = 1.3;
  return q;
}

// A table (24 × 16 cm, clear of the pelvis) whose top is `clearance` below the
// right hand's lowest point at q.
contact::EnvironmentObject tableUnderHand(const Model& m, const ConfigVector& q, double clearance) {
  const contact::Aabb h = skinAabb(m, q, "r_hand");
  contact::EnvironmentObject t{"table", contact::Shape::box({0.12, 0.08, 0.02}), {}, 0.002, false};
  t.pose.p = {0.5 * (h.lo.x() + h.hi.x()), 0.5 * (h.lo.y() + h.hi.y()),
              h.lo.z() - clearance - 0.02};
  return t;
}

struct Rig {
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
  ConfigVector q;
};

// Points: the right hand (1000 N/m), the pelvis and the head held stiffly; no
// gravity. Targets at the frames' poses at q, the hand's `pull_m` lower.
Rig makeRig(ControllerConfig c, const ConfigVector& q, double pull_m) {
  const Model& m = humanoid();
  auto dyn = sim::DynamicsModel::create(m, {}).value();
  c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 1000.0, 50.0, 200.0, 20.0));
  c.points.push_back(ControlPointConfig::diagonal("pelvis", "pelvis", 5000.0, 500.0, 500.0, 50.0));
  c.points.push_back(ControlPointConfig::diagonal("head", "head", 2000.0, 200.0, 200.0, 20.0));
  auto cm = ControllerModel::create(m, c);
  EXPECT_TRUE(cm) << cm.error().message;
  auto cd = std::make_unique<ControllerData>(m, dyn, *cm);
  Rig r{std::move(dyn), std::move(*cm), std::move(cd), q};
  sim::forwardKinematics(m, r.cd->kin, q);
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, r.cd->kin, r.cm.frame(i));
    if (i == 0) t.pose.p.z() -= pull_m;
    EXPECT_TRUE(setTarget(r.cm, *r.cd, i, t, 0).isOk());
  }
  return r;
}

ControllerConfig withTable(const ConfigVector& q, double clearance) {
  ControllerConfig c;
  c.contacts.enabled = true;
  c.contacts.environment.push_back(tableUnderHand(humanoid(), q, clearance));
  return c;
}

// An independent watcher: its own world and data, the signed distance between
// two named objects at q (+inf if they are further apart than the margins).
struct Watcher {
  contact::CollisionWorld world;
  std::unique_ptr<contact::CollisionData> data;
  sim::Data kin;

  Watcher(std::vector<contact::EnvironmentObject> env, contact::CollisionWorldConfig cfg = {})
      : world(contact::CollisionWorld::create(humanoid(), env, cfg).value()),
        data(std::make_unique<contact::CollisionData>(world)),
        kin(humanoid()) {}

  double distance(const ConfigVector& q, std::size_t a, std::size_t b) {
    sim::forwardKinematics(humanoid(), kin, q);
    world.update(*data, kin);
    (void)world.detect(*data);
    double d = INFINITY;
    for (const contact::Contact& c : data->contacts()) {
      if ((c.object_a == a && c.object_b == b) || (c.object_a == b && c.object_b == a)) {
        d = std::min(d, c.distance_m);
      }
    }
    return d;
  }
};

struct PressResult {
  double worst_penetration_m = 0.0;  // after the first 50 steps
  double final_pull_n = 0.0;         // |f_z| of the hand's spring at the end
  int contact_rows = 0;
  double hand_drop_m = 0.0;  // how far the hand's frame went down
};

PressResult press(bool contacts) {
  const Model& m = humanoid();
  const ConfigVector q0 = bentArm(m);
  ControllerConfig c = withTable(q0, 0.002);
  auto env = c.contacts.environment;
  c.contacts.enabled = contacts;
  Rig r = makeRig(c, q0, 0.1);  // 0.1 m at 1000 N/m: 100 N
  Watcher w(env);
  const std::size_t hand = shapeIndex(m, "r_hand");
  const std::size_t table = w.world.environmentObject(0);
  sim::forwardKinematics(m, r.cd->kin, r.q);
  const double z0 = sim::framePlacement(m, r.cd->kin, r.cm.frame(0)).p.z();
  PressResult out;
  for (int k = 0; k < 2000; ++k) {
    EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk()) << k;
    const double d = w.distance(r.q, hand, table);
    if (k >= 50 && std::isfinite(d))
      out.worst_penetration_m = std::max(out.worst_penetration_m, -d);
    if (!std::isfinite(d)) {
      // the watcher sees nothing within its margins: either clear above or fully through
      const contact::Aabb h = skinAabb(m, r.q, "r_hand");
      const double top = env[0].pose.p.z() + 0.02;
      if (k >= 50 && h.hi.z() < top)
        out.worst_penetration_m = std::max(out.worst_penetration_m, top - h.lo.z());
    }
  }
  out.final_pull_n = std::abs(r.cd->wrench[0][2]);
  out.contact_rows = r.cd->contact_rows;
  sim::forwardKinematics(m, r.cd->kin, r.q);
  out.hand_drop_m = z0 - sim::framePlacement(m, r.cd->kin, r.cm.frame(0)).p.z();
  return out;
}

TEST(ControllerContacts, HandPressedOnTableWith100NStaysWithin1mm) {
  const PressResult on = press(true);
  const PressResult off = press(false);
  EXPECT_LE(on.worst_penetration_m, 1e-3);
  EXPECT_GE(on.final_pull_n, 90.0) << "the spring still pulls: the table holds the hand";
  EXPECT_GT(on.contact_rows, 0);
  // the baseline: the same pull without the contact rows takes the hand through
  EXPECT_GT(off.worst_penetration_m, 0.02);
  EXPECT_GT(off.hand_drop_m, on.hand_drop_m + 0.02);
  std::printf("hand on table: penetration %.3g mm with contacts, %.3g mm without; pull %.1f N\n",
              on.worst_penetration_m * 1e3, off.worst_penetration_m * 1e3, on.final_pull_n);
}

// The row is nᵀ(v_B(p_B) − v_A(p_A)): against the finite difference of the
// contact points held fixed on their bodies, for random velocities.
TEST(ControllerContacts, RowIsTheNormalRateOfTheBodyFixedPoints) {
  const Model& m = humanoid();
  const ConfigVector q0 = bentArm(m);
  ControllerConfig c = withTable(q0, -0.001);  // 1 mm in: rows at q0
  c.contacts.collision.self_collision = true;
  Rig r = makeRig(c, q0, 0.0);
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 0).isOk());
  // the rows of the step are those at q0 (the step's start): recompute them there
  r.q = q0;
  ASSERT_TRUE(computeVelocity(m, r.dyn, r.cm, *r.cd, r.q, 0).isOk());
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1).isOk());
  ASSERT_GT(r.cd->contact_rows, 0);
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  sim::Data d0(m), d1(m);
  sim::forwardKinematics(m, d0, q0);
  const auto contacts = r.cd->collision->contacts();
  int checked = 0;
  for (int trial = 0; trial < 20; ++trial) {
    sim::TangentVector v(m.nv);
    for (int i = 0; i < m.nv; ++i) v[i] = g(rng);
    const double eps = 1e-7;
    ConfigVector q1(m.nq);
    sim::integrate(m, q0, v, eps, q1);
    sim::forwardKinematics(m, d1, q1);
    for (int k = 0; k < r.cd->rows.rows; ++k) {
      if (r.cd->rows.kind[static_cast<std::size_t>(k)] != RowKind::kContact) continue;
      const contact::Contact& ct = contacts[r.cd->rows.source[static_cast<std::size_t>(k)]];
      auto moved = [&](std::size_t body, const sim::Vec3& p) -> sim::Vec3 {
        if (body == 0) return sim::Vec3::Zero();
        const sim::Vec3 local = d0.oMi[body].R.transpose() * (p - d0.oMi[body].p);
        return (d1.oMi[body].act(local) - p) / eps;
      };
      const double fd = ct.normal.dot(moved(ct.body_b, ct.point_b) - moved(ct.body_a, ct.point_a));
      const double row = r.cd->rows.J.row(k).dot(v);
      EXPECT_NEAR(row, fd, 1e-5 * (1.0 + std::abs(fd))) << "row " << k << " trial " << trial;
      ++checked;
    }
  }
  EXPECT_GT(checked, 20);
}

// The hand driven into the chest: the self-collision rows stop it; with
// self-collision off (the baseline) the same target goes in.
double chestPenetration(bool self_collision) {
  const Model& m = humanoid();
  ConfigVector q = m.neutral();
  q[m.idx_q[*m.findJoint("r_elbow")]] = 1.5;
  ControllerConfig c;
  c.contacts.enabled = true;
  c.contacts.collision.self_collision = self_collision;
  c.contacts.collision.skin_environment = false;
  c.max_first_target_distance_m = 1.0;
  Rig r = makeRig(c, q, 0.0);
  // the hand's target: the chest's centre (0.15 m or so away)
  const contact::Aabb chest = skinAabb(m, q, "torso_chest");
  Target t;
  sim::forwardKinematics(m, r.cd->kin, q);
  t.pose = sim::framePlacement(m, r.cd->kin, r.cm.frame(0));
  t.pose.p = 0.5 * (chest.lo + chest.hi);
  r.cd->has_target[0] = false;
  EXPECT_TRUE(setTarget(r.cm, *r.cd, 0, t, 0).isOk());
  contact::CollisionWorldConfig wc;
  wc.skin_environment = false;
  Watcher w({}, wc);
  const std::size_t hand = shapeIndex(m, "r_hand");
  const std::size_t torso = shapeIndex(m, "torso_chest");
  double worst = 0.0;
  for (int k = 0; k < 1500; ++k) {
    EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk());
    const double d = w.distance(r.q, hand, torso);
    if (std::isfinite(d)) worst = std::max(worst, -d);
  }
  return worst;
}

TEST(ControllerContacts, SelfCollisionStopsTheHandAtTheChest) {
  const double on = chestPenetration(true);
  const double off = chestPenetration(false);
  EXPECT_LE(on, 1e-3);
  EXPECT_GT(off, 0.01);
  std::printf("hand into chest: penetration %.3g mm with self-collision, %.3g mm without\n",
              on * 1e3, off * 1e3);
}

// A kinematic plate under the hand rises at 0.2 m/s: the hand, pulled down by
// 100 N, rides on it (its height follows the plate's), within 1 mm.
TEST(ControllerContacts, KinematicPlateCarriesTheHand) {
  const Model& m = humanoid();
  const ConfigVector q0 = bentArm(m);
  ControllerConfig c = withTable(q0, 0.001);
  c.contacts.environment[0].kinematic = true;
  c.contacts.environment[0].name = "plate";
  Rig r = makeRig(c, q0, 0.1);
  ASSERT_TRUE(r.cm.findEnvironmentObject("plate").has_value());
  contact::Aabb h0 = skinAabb(m, q0, "r_hand");
  sim::Se3 pose = c.contacts.environment[0].pose;
  const double v = 0.2;  // [m/s]
  Vec6 twist = Vec6::Zero();
  twist[2] = v;
  double worst = 0.0;
  for (int k = 0; k < 500; ++k) {
    pose.p.z() = c.contacts.environment[0].pose.p.z() + v * 1e-3 * (k + 1);
    ASSERT_TRUE(setEnvironmentPose(r.cm, *r.cd, 0, pose, twist).isOk());
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk());
    const contact::Aabb h = skinAabb(m, r.q, "r_hand");
    const double top = pose.p.z() + 0.02;
    if (k > 20) worst = std::max(worst, top - h.lo.z());
  }
  const contact::Aabb h1 = skinAabb(m, r.q, "r_hand");
  EXPECT_NEAR(h1.lo.z() - h0.lo.z(), v * 0.5, 0.01) << "the hand rose with the plate";
  EXPECT_LE(worst, 1e-3);
  // a static object refuses a pose; a NaN twist too
  ControllerConfig cs = withTable(q0, 0.001);
  Rig s = makeRig(cs, q0, 0.0);
  EXPECT_FALSE(setEnvironmentPose(s.cm, *s.cd, 0, pose).isOk());
  Vec6 bad = Vec6::Zero();
  bad[0] = NAN;
  EXPECT_FALSE(setEnvironmentPose(r.cm, *r.cd, 0, pose, bad).isOk());
  EXPECT_FALSE(setEnvironmentPose(r.cm, *r.cd, 5, pose).isOk());
}

// The LCP with contact rows (hand on the table, random postures and pulls, the
// left hand against a wall too): PGS's constrained velocity against Lemke's on
// the same W and b. λ need not be unique (a face's 4 points on one body); the
// velocity correction H⁻¹J_cᵀλ is.
TEST(ControllerContacts, LcpWithContactRowsAgreesWithLemke) {
  const Model& m = humanoid();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int solved = 0;
  double worst = 0.0;
  for (int scene = 0; scene < 30; ++scene) {
    ConfigVector q0 = bentArm(m);
    q0[m.idx_q[*m.findJoint("r_elbow")]] = 1.0 + 0.5 * u(rng) + 0.5;
    ControllerConfig c = withTable(q0, -0.002 * (1.0 + u(rng)));
    const contact::Aabb lh = skinAabb(m, q0, "l_hand");
    contact::EnvironmentObject wall{
        "wall", contact::Shape::box({0.3, 0.02, 0.2}), {}, 0.002, false};
    wall.pose.p = {0.5 * (lh.lo.x() + lh.hi.x()), lh.hi.y() + 0.02 - 0.001,
                   0.5 * (lh.lo.z() + lh.hi.z())};
    c.contacts.environment.push_back(wall);
    c.lcp.max_iterations = 200;
    c.lcp_budget_fraction = 1.0;
    Rig r = makeRig(c, q0, 0.05 + 0.05 * (1.0 + u(rng)));
    for (int k = 0; k < 5; ++k) {
      ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk());
      const int n = r.cd->rows.rows;
      if (r.cd->contact_rows == 0) continue;
      contact::LcpData data(n);
      contact::LcpVector lemke;
      const auto res = contact::solveLemke(r.cm.lcp(), data, r.cd->W, r.cd->b, lemke);
      ASSERT_EQ(res.status, contact::LcpStatus::kConverged) << scene;
      const sim::TangentVector dv = r.cd->X.leftCols(n) * (r.cd->lambda - lemke);
      const double scale = 1e-6 + (r.cd->X.leftCols(n) * lemke).norm();
      worst = std::max(worst, dv.norm() / scale);
      ++solved;
    }
  }
  EXPECT_GE(solved, 50);
  EXPECT_LE(worst, 1e-4);
  std::printf("LCP with contact rows: %d solves, worst |dq_pgs - dq_lemke| / |dq| = %.2g\n", solved,
              worst);
}

// Kernel of the extended projection: J_c B_a⁻¹ Γ_int = 0 on the contact rows
// with kAllPorts; projected on the control points only (kPorts, the baseline),
// the posture task pushes the left hand, which has no control point, through
// the wall it touches.
double internalPushOnContacts(InternalProjection p) {
  const Model& m = humanoid();
  const ConfigVector q0 = bentArm(m);
  ControllerConfig c;
  c.contacts.enabled = true;
  // the left hand (no control point of its own) 1 mm into a wall beside it
  const contact::Aabb lh = skinAabb(m, q0, "l_hand");
  contact::EnvironmentObject wall{"wall", contact::Shape::box({0.3, 0.02, 0.2}), {}, 0.002, false};
  wall.pose.p = {0.5 * (lh.lo.x() + lh.hi.x()), lh.hi.y() + 0.02 - 0.001,
                 0.5 * (lh.lo.z() + lh.hi.z())};
  c.contacts.environment.push_back(wall);
  c.internal.enabled = true;
  c.internal.rest_stiffness = 20.0;
  c.internal.rest_posture = {{"l_elbow", {1.0}}, {"l_shoulder", {0.3, 0.0, 0.0, 0.9539}}};
  c.internal.projection = p;
  if (p == InternalProjection::kPorts) c.internal.project_on = {"r_hand", "pelvis", "head"};
  Rig r = makeRig(c, q0, 0.0);
  EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 0).isOk());
  EXPECT_GT(r.cd->contact_rows, 0);
  const sim::TangentVector push = r.cd->Ba_inv * r.cd->internal.torque;
  double worst = 0.0;
  for (int k = 0; k < r.cd->rows.rows; ++k) {
    if (r.cd->rows.kind[static_cast<std::size_t>(k)] != RowKind::kContact) continue;
    worst = std::max(worst, std::abs(r.cd->rows.J.row(k).dot(push)));
  }
  EXPECT_GT(r.cd->internal.torque.norm(), 1e-3);
  return worst;
}

TEST(ControllerContacts, ExtendedProjectionCoversContactRows) {
  const double all = internalPushOnContacts(InternalProjection::kAllPorts);
  const double points_only = internalPushOnContacts(InternalProjection::kPorts);
  EXPECT_LE(all, 1e-6);
  EXPECT_GT(points_only, 1e-3);
}

TEST(ControllerContacts, SetupRefusesBadContactConfig) {
  const Model& m = humanoid();
  ControllerConfig c = withTable(m.neutral(), 0.01);
  c.contacts.max_rows = 0;
  auto r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("contacts.max_rows"), std::string::npos) << r.error().message;
  c.contacts.max_rows = 8;
  c.contacts.bias_fraction = 0.0;
  r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("bias_fraction"), std::string::npos) << r.error().message;
  c.contacts.bias_fraction = 1.0;
  c.contacts.environment[0].margin_m = -1.0;
  r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("contacts"), std::string::npos) << r.error().message;
  // the budget counts the contact rows: 64 rows at 1 kHz do not fit a 1 % share
  c.contacts.environment[0].margin_m = 0.002;
  c.contacts.max_rows = 64;
  c.lcp_budget_fraction = 0.01;
  r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("joint limits and contacts"), std::string::npos)
      << r.error().message;
}

// More contacts than max_rows: the deepest kept, the rest counted, the fault named.
TEST(ControllerContacts, RowsBeyondMaxRowsAreCountedNotSilent) {
  const Model& m = humanoid();
  const ConfigVector q0 = bentArm(m);
  ControllerConfig c = withTable(q0, -0.002);
  c.contacts.max_rows = 1;
  Rig r = makeRig(c, q0, 0.0);
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 0).isOk());
  EXPECT_EQ(r.cd->contact_rows, 1);
  EXPECT_GT(r.cd->contact_rows_dropped, 0u);
  EXPECT_TRUE(r.cd->faults.isSet(kFaultContactsDropped));
  // the kept row is the deepest contact
  const auto contacts = r.cd->collision->contacts();
  double deepest = INFINITY;
  for (const auto& ct : contacts) deepest = std::min(deepest, ct.distance_m);
  int row = -1;
  for (int k = 0; k < r.cd->rows.rows; ++k) {
    if (r.cd->rows.kind[static_cast<std::size_t>(k)] == RowKind::kContact) row = k;
  }
  ASSERT_GE(row, 0);
  EXPECT_EQ(contacts[r.cd->rows.source[static_cast<std::size_t>(row)]].distance_m, deepest);
}

// Coulomb friction (off by default): the hand pressed on the table with ~100 N,
// then pulled sideways by 30 N (3 cm at 1000 N/m). With μ = 0.5 the force stays
// inside the cone and the hand sticks; with μ = 0.1 (10 N) and without friction
// it slides. The hand's box centre is watched along x.
double slide(bool friction, double mu) {
  const Model& m = humanoid();
  const ConfigVector q0 = bentArm(m);
  ControllerConfig c = withTable(q0, 0.002);
  c.contacts.friction.enabled = friction;
  c.contacts.friction.mu = mu;
  c.contacts.max_rows = 8;
  Rig r = makeRig(c, q0, 0.1);
  for (int k = 0; k < 500; ++k) {
    EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk());
  }
  const contact::Aabb h0 = skinAabb(m, r.q, "r_hand");
  Target t = r.cd->target[0];
  t.pose.p.x() += 0.03;
  EXPECT_TRUE(setTarget(r.cm, *r.cd, 0, t, 500'000'000LL).isOk());
  for (int k = 500; k < 1500; ++k) {
    EXPECT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk());
  }
  const contact::Aabb h1 = skinAabb(m, r.q, "r_hand");
  if (friction) {
    EXPECT_GT(r.cd->friction_rows, 0);
  } else {
    EXPECT_EQ(r.cd->friction_rows, 0);
  }
  // still on the table, whatever the friction; friction dropped (the Lemke
  // fallback) in few of the 1500 steps: at most 4 on x86-64, 35 on aarch64 (its
  // fused multiply-adds change PGS's path), the motions the same to 0.01 mm
  EXPECT_LE(r.cd->max_penetration_m, 1e-3);
  EXPECT_LE(r.cd->friction_dropped, 100u);
  return 0.5 * (h1.lo.x() + h1.hi.x()) - 0.5 * (h0.lo.x() + h0.hi.x());
}

TEST(ControllerContacts, FrictionSticksInsideTheConeAndSlidesOutside) {
  const double stick = slide(true, 0.5);
  const double weak = slide(true, 0.1);
  const double none = slide(false, 0.0);
  std::printf(
      "pulled sideways by 30 N on 100 N: moved %.3g mm (mu 0.5), %.3g mm (mu 0.1), "
      "%.3g mm (no friction)\n",
      stick * 1e3, weak * 1e3, none * 1e3);
  EXPECT_LE(std::abs(stick), 1e-3);
  EXPECT_GT(weak, 5e-3);
  EXPECT_GT(none, 1e-2);
  EXPECT_GT(none, weak);
}

TEST(ControllerContacts, FrictionRefusesABadCoefficientAndCountsItsRows) {
  const Model& m = humanoid();
  ControllerConfig c = withTable(m.neutral(), 0.01);
  c.contacts.friction.enabled = true;
  c.contacts.friction.mu = -0.1;
  auto r = ControllerModel::create(m, c);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("friction.mu"), std::string::npos) << r.error().message;
  c.contacts.friction.mu = 0.5;
  c.contacts.max_rows = 8;
  auto with = ControllerModel::create(m, c);
  c.contacts.friction.enabled = false;
  auto without = ControllerModel::create(m, c);
  ASSERT_TRUE(with && without);
  EXPECT_EQ(with->maxConstraintRows(), without->maxConstraintRows() + 2 * 8);
}

}  // namespace
}  // namespace hc::control
