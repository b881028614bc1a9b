// The coupling loop on a scene with an environment (the shipped
// apps/hc_couple/scenes/couple-table.yaml): the operator presses the manikin's
// hand on the table through the simulated exoskeleton. The hand stops on the
// table (within 1 mm, measured by an independent collision world) and the
// operator feels it: the torques the loop writes are the hand spring's stretch
// pushing the operator's hand up, growing with the press. Baseline: the same
// scene without its environment, where the hand goes through the table and the
// feedback stays small. The contact phase has its own budget in the deadline
// monitor, a budget it cannot meet is that phase's overrun, and the cycle with
// contacts allocates nothing.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/app/couple_scene.hpp"
#include "hc/contact/collision_world.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::coupling {
namespace {

constexpr std::int64_t kPeriod = 1'000'000;  // 1 kHz
const std::string kScene = std::string(HC_COUPLE_SCENES_DIR) + "/couple-table.yaml";

app::CoupleScene tableScene() {
  auto s = app::loadCoupleSceneFile(kScene);
  EXPECT_TRUE(s) << s.error().message;
  return s ? *s : app::CoupleScene{};
}

// The operator's press: the elbow extends by `press_rad` (the hand goes down and
// a little back) as a half cosine over `press_s`, then holds; the other joints
// hold where the shipped sim-exo4 starts them. A firm operator (1000 N·m/rad on
// each joint) so that the table's force on the hand bends the operator's arm by
// millimetres, not centimetres; drive torque limits above what the press needs.
hal::DeviceConfig pressingExo(double press_rad, double press_s) {
  hal::DeviceConfig d;
  d.name = "sim-exo4-press";
  d.urdf = "exo4";
  d.buses.push_back({.name = "arm", .interface = "virtual", .bitrate = 0});
  const char* names[4] = {"exo_shoulder_abduction", "exo_shoulder_flexion", "exo_shoulder_rotation",
                          "exo_elbow"};
  const double start[4] = {0.35, 0.50, 0.0, 1.00};
  for (int i = 0; i < 4; ++i) {
    hal::DeviceJointConfig j;
    j.joint = names[i];
    j.bus = "arm";
    j.node_id = static_cast<std::uint8_t>(i + 1);
    j.gear_ratio = 100;
    j.encoder_counts_per_rev = 4096;
    j.torque_limit_nm = 40;
    d.joints.push_back(j);
    hal::SimulatedJointConfig s;
    s.joint = names[i];
    s.inertia_kg_m2 = i == 3 ? 0.05 : 0.15;
    s.operator_stiffness_nm_per_rad = 1000.0;
    s.operator_damping_nm_s_per_rad = 20.0;
    s.offset_rad = start[i];
    if (i == 3) {  // θ = start − p/2 + p/2 · sin(2π f t + π/2): from start down to start − p
      s.offset_rad = start[i] - 0.5 * press_rad;
      s.amplitude_rad = 0.5 * press_rad;
      s.frequency_hz = 0.5 / press_s;
      s.phase_rad = 0.5 * std::numbers::pi;
    }
    d.simulation.push_back(s);
  }
  return d;
}

// An independent watcher of the hand against the table: its own collision world
// over the scene's environment, the signed distance of the r_hand skin shape to
// the table at the manikin's q (+inf beyond the margins).
contact::CollisionWorldConfig watcherConfig() {
  contact::CollisionWorldConfig c;
  c.skin_margin_m = 0.05;  // distances reported from 5 cm
  c.self_collision = false;
  return c;
}

struct Watcher {
  const sim::Model& m;
  contact::CollisionWorld world;
  std::unique_ptr<contact::CollisionData> data;
  sim::Data kin;
  std::size_t hand = 0;

  Watcher(const sim::Model& model, const app::CoupleScene& scene)
      : m(model),
        world(contact::CollisionWorld::create(model, scene.controller.contacts.environment,
                                              watcherConfig())
                  .value()),
        data(std::make_unique<contact::CollisionData>(world)),
        kin(model) {
    for (std::size_t i = 0; i < m.shapes.size(); ++i) {
      if (m.shapes[i].name == "r_hand") hand = i;
    }
  }
  double distance(const sim::ConfigVector& q) {
    sim::forwardKinematics(m, kin, q);
    world.update(*data, kin);
    (void)world.detect(*data);
    double d = INFINITY;
    const std::size_t table = world.skinCount();  // the first environment object
    for (const contact::Contact& c : data->contacts()) {
      if ((c.object_a == hand && c.object_b == table) ||
          (c.object_a == table && c.object_b == hand)) {
        d = std::min(d, c.distance_m);
      }
    }
    return d;
  }
};

struct Rig {
  std::int64_t t = 1'000'000'000;
  app::CoupleScene scene;
  sim::Model human, exo_model;
  std::unique_ptr<sim::DynamicsModel> dyn;
  std::unique_ptr<hal::SimulatedExo> sx;
  std::unique_ptr<CouplingLoop> loop;
  EventRing events;

  // with_environment false: the same scene with its environment taken out
  explicit Rig(bool with_environment, double press_rad = 0.40, double press_s = 1.5,
               double contact_budget_fraction = 0.1) {
    scene = tableScene();
    if (!with_environment) scene.controller.contacts = {};
    human = sim::loadUrdfFile(scene.model.file, {.free_floating_root = scene.model.free_floating,
                                                 .scale = scene.model.scale})
                .value();
    exo_model = sim::loadExo4().value();
    dyn = std::make_unique<sim::DynamicsModel>(
        sim::DynamicsModel::create(human, scene.dynamics).value());
    hal::SimulatedExoOptions so;
    so.now = [this] { return t; };
    so.advance = [this](std::int64_t dt) { t += dt; };
    so.enable = true;
    auto x = hal::SimulatedExo::create(pressingExo(press_rad, press_s), so);
    if (!x) {
      ADD_FAILURE() << x.error().message;
      return;
    }
    sx = std::move(*x);
    CouplingConfig lc;
    lc.clock =
        LoopClock{[](void* u) noexcept { return *static_cast<std::int64_t*>(u); }, nullptr, &t};
    lc.hand_point = scene.hand_point;
    lc.feedback_gain = scene.feedback_gain;
    lc.contact_budget_fraction = contact_budget_fraction;
    lc.events = &events;
    auto l = CouplingLoop::create(human, *dyn, scene.controller,
                                  app::coupleStartConfiguration(scene, human).value(), exo_model,
                                  *sx, lc);
    if (!l) {
      ADD_FAILURE() << l.error().message;
      return;
    }
    loop = std::move(*l);
  }
  Status cycle() {
    const Status s = loop->cycle(t);
    sx->poll(t);
    t += kPeriod;
    return s;
  }
};

// The operator's force from the torques the loop wrote: τ = J_vᵀ f_op at the
// exoskeleton's hand (the loop writes τ = −g J_vᵀ f), f_op = (J_v J_vᵀ)⁻¹ J_v τ,
// with J_v at the joint positions the device reported.
sim::Vec3 operatorForce(const CouplingLoop& l, const hal::HapticDevice& dev,
                        const sim::Model& exo_model) {
  sim::Data d(exo_model);
  sim::ConfigVector qe = exo_model.neutral();
  Eigen::VectorXd tau = Eigen::VectorXd::Zero(exo_model.nv);
  for (std::size_t i = 0; i < dev.jointCount(); ++i) {
    const std::size_t j = exo_model.findJoint(std::string(dev.jointName(i))).value();
    qe[exo_model.idx_q[j]] = dev.joint(i).position_rad;
    tau[exo_model.idx_v[j]] = l.state().command.torque_nm[i];
  }
  sim::forwardKinematics(exo_model, d, qe);
  sim::Jacobian J = sim::Jacobian::Zero(6, exo_model.nv);
  sim::computeFrameJacobian(exo_model, d, exo_model.findFrame("exo_hand").value(), J);
  const Eigen::MatrixXd Jv = J.topRows(3);
  return (Jv * Jv.transpose()).ldlt().solve(Jv * tau);
}

// The shipped scene: the table is under the hand, 1 cm below its lowest point.
TEST(CouplingContact, TheShippedSceneHasItsTableUnderTheHand) {
  const app::CoupleScene s = tableScene();
  ASSERT_TRUE(s.controller.contacts.enabled);
  ASSERT_EQ(s.controller.contacts.environment.size(), 1u);
  EXPECT_EQ(s.controller.contacts.environment[0].name, "table");
  const sim::Model m = sim::loadHumanoid().value();
  Watcher w(m, s);
  const double d = w.distance(app::coupleStartConfiguration(s, m).value());
  EXPECT_GT(d, 0.005) << "the hand must start above the table";
  EXPECT_LT(d, 0.015);
}

struct Press {
  double clearance_m = 0.0;       // hand–table distance at the start
  double deepest_m = 0.0;         // the most negative hand–table distance (watcher)
  double target_depth_m = 0.0;    // the hand target's deepest drop below the surface
  std::vector<double> depth_mm;   // sampled at these target depths ...
  std::vector<sim::Vec3> f_op_n;  // ... the operator's force from the torques written
  double max_force_n = 0.0;       // |f_op| over the run
  int max_rows = 0;
  double worst_penetration_m = 0.0;  // the loop's own figure
  bool safe = false;
  std::string why;
};

Press press(bool with_environment, int cycles = 1600) {
  Press p;
  Rig rig(with_environment);
  if (!rig.loop) return p;
  Watcher w(rig.human, tableScene());
  p.clearance_m = w.distance(rig.loop->manikinConfiguration());
  const double z0 = rig.loop->state().hand_target.pose.p.z();
  const std::vector<double> marks = {20.0, 40.0, 60.0, 80.0};  // mm below the surface
  std::size_t next = 0;
  p.deepest_m = p.clearance_m;
  for (int k = 0; k < cycles; ++k) {
    (void)rig.cycle();
    const double d = w.distance(rig.loop->manikinConfiguration());
    p.deepest_m = std::min(p.deepest_m, d);
    const double depth = (z0 - rig.loop->state().hand_target.pose.p.z()) - p.clearance_m;
    const sim::Vec3 f = operatorForce(*rig.loop, *rig.sx, rig.exo_model);
    if (k > 100) p.max_force_n = std::max(p.max_force_n, f.norm());
    if (next < marks.size() && depth * 1e3 >= marks[next]) {
      p.depth_mm.push_back(depth * 1e3);
      p.f_op_n.push_back(f);
      ++next;
    }
    p.target_depth_m = std::max(p.target_depth_m, depth);
    p.max_rows = std::max(p.max_rows, rig.loop->state().contact_rows);
  }
  p.worst_penetration_m = rig.loop->state().worst_penetration_m;
  p.safe = rig.loop->inSafeState();
  if (p.safe) p.why = rig.loop->describeSafeState();
  return p;
}

// The operator presses the manikin's hand 5–10 cm below the table's surface:
// the hand stops on it and the operator feels the table, pushing up; without
// the environment the same press goes through and the feedback stays small.
TEST(CouplingContact, TheOperatorPressesTheHandOnTheTable) {
  const Press with = press(true);
  const Press without = press(false);
  ASSERT_FALSE(with.safe) << with.why;
  ASSERT_FALSE(without.safe) << without.why;
  std::printf(
      "[ press    ] start clearance %.1f mm, the target down to %.1f mm below the surface\n"
      "[ press    ] with the table: deepest %.3f mm below the surface (the loop's worst "
      "penetration %.3f mm, up to %d contact rows), max |f_op| %.1f N\n"
      "[ press    ] without: deepest %.1f mm below, max |f_op| %.1f N\n",
      with.clearance_m * 1e3, with.target_depth_m * 1e3, -with.deepest_m * 1e3,
      with.worst_penetration_m * 1e3, with.max_rows, with.max_force_n, -without.deepest_m * 1e3,
      without.max_force_n);
  for (std::size_t i = 0; i < with.f_op_n.size(); ++i) {
    const sim::Vec3& f = with.f_op_n[i];
    const sim::Vec3& g = i < without.f_op_n.size() ? without.f_op_n[i] : sim::Vec3::Zero();
    std::printf(
        "[ press    ] target %.0f mm below: f_op = (%.1f, %.1f, %.1f) N with the table, (%.1f, "
        "%.1f, %.1f) N without\n",
        with.depth_mm[i], f.x(), f.y(), f.z(), g.x(), g.y(), g.z());
  }
  // the press: the operator's hand target goes 5–10 cm below the surface
  EXPECT_GT(with.target_depth_m, 0.05);
  EXPECT_LT(with.target_depth_m, 0.10);
  EXPECT_GT(without.target_depth_m, 0.05);
  // the hand stays on the surface, no deeper than 1 mm; and it did reach it
  EXPECT_GT(with.deepest_m, -1e-3);
  EXPECT_LT(with.deepest_m, 1e-3) << "the hand never came down to the table";
  EXPECT_GT(with.max_rows, 0);
  EXPECT_LT(with.worst_penetration_m, 1e-3);
  // the operator feels the table: up, growing with the press, about the spring's
  // stretch (600 N/m × the target's depth)
  ASSERT_EQ(with.f_op_n.size(), 4u);
  for (std::size_t i = 0; i < with.f_op_n.size(); ++i) {
    const sim::Vec3& f = with.f_op_n[i];
    EXPECT_GT(f.z(), 0.8 * f.norm()) << "the feedback points up, at " << with.depth_mm[i] << " mm";
    EXPECT_GT(f.z(), 0.5 * 600.0 * with.depth_mm[i] * 1e-3) << with.depth_mm[i] << " mm";
    if (i > 0) {
      EXPECT_GT(f.z(), with.f_op_n[i - 1].z() + 5.0) << "grows with the press";
    }
  }
  // the baseline: the hand follows the target through the table, the feedback is
  // the tracking lag's only
  EXPECT_LT(without.deepest_m, -0.04);
  EXPECT_EQ(without.max_rows, 0);
  ASSERT_EQ(without.f_op_n.size(), 4u);
  EXPECT_LT(without.max_force_n, 0.2 * with.f_op_n.back().z());
}

// The contact phase is its own phase of the monitor, with its own budget taken
// out of the world phase's; the controller's measurement is what it records.
TEST(CouplingContact, TheContactPhaseHasItsOwnBudget) {
  Rig rig(true);
  ASSERT_TRUE(rig.loop);
  const DeadlineMonitorModel& mm = rig.loop->monitorModel();
  ASSERT_EQ(mm.phaseCount(), static_cast<std::size_t>(kPhaseCount));
  EXPECT_STREQ(mm.phaseName(kPhaseContact), "contact");
  EXPECT_EQ(mm.findPhase("contact"), std::optional<std::size_t>(kPhaseContact));
  EXPECT_EQ(mm.phaseBudgetNs(kPhaseContact), kPeriod / 10);  // 0.1 of the period
  // the world phase keeps the rest of its share (0.4 of the period less 0.1 %, less 0.1)
  EXPECT_NEAR(static_cast<double>(mm.phaseBudgetNs(kPhaseWorld)), 0.2996 * kPeriod, 2.0);
  for (int k = 0; k < 1500; ++k) (void)rig.cycle();
  const DeadlineMonitorData& md = rig.loop->monitor();
  EXPECT_EQ(md.phase_hist[kPhaseContact].count(), 1500u);
  EXPECT_GT(md.phase_hist[kPhaseContact].maxNs(), 0) << "the controller's figure is recorded";
  EXPECT_EQ(rig.loop->state().contact_phase_ns, rig.loop->controller().contact_phase_ns);
  std::printf("[ contact  ] contact phase p50 %.1f us, p99 %.1f us, max %.1f us (budget %.1f us)\n",
              static_cast<double>(md.phase_hist[kPhaseContact].percentileNs(0.5)) * 1e-3,
              static_cast<double>(md.phase_hist[kPhaseContact].percentileNs(0.99)) * 1e-3,
              static_cast<double>(md.phase_hist[kPhaseContact].maxNs()) * 1e-3,
              static_cast<double>(mm.phaseBudgetNs(kPhaseContact)) * 1e-3);
  // without an environment the phase is there and records 0
  Rig none(false);
  ASSERT_TRUE(none.loop);
  for (int k = 0; k < 100; ++k) (void)none.cycle();
  EXPECT_EQ(none.loop->monitor().phase_hist[kPhaseContact].count(), 100u);
  EXPECT_EQ(none.loop->monitor().phase_hist[kPhaseContact].maxNs(), 0);
}

// A budget the contact phase cannot meet (1 ns): every cycle is that phase's
// overrun, as the monitor counts and reports any phase's (an event on the first
// of the streak); it does not escalate by itself (the cycle time does). The same
// budget without an environment: no overrun (the overruns are the contact work's).
TEST(CouplingContact, ATooSmallContactBudgetIsThatPhasesOverrun) {
  for (const bool env : {true, false}) {
    Rig rig(env, 0.40, 1.5, 1e-6);
    ASSERT_TRUE(rig.loop);
    EXPECT_EQ(rig.loop->monitorModel().phaseBudgetNs(kPhaseContact), 1);
    for (int k = 0; k < 500; ++k) (void)rig.cycle();
    const DeadlineMonitorData& md = rig.loop->monitor();
    bool event = false;
    Event e;
    while (rig.events.pop(e)) {
      event = event || (e.code == EventCode::kPhaseOverrun && e.source == kPhaseContact);
    }
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    EXPECT_EQ(md.phase_overruns[kPhaseWorld], 0u);
    if (env) {
      EXPECT_EQ(md.phase_overruns[kPhaseContact], 500u);
      EXPECT_TRUE(md.faults.count(kFaultPhaseOverrun) > 0);
      EXPECT_TRUE(event) << "no phase-overrun event for the contact phase";
    } else {
      EXPECT_EQ(md.phase_overruns[kPhaseContact], 0u);
      EXPECT_FALSE(event);
    }
  }
}

TEST(CouplingContact, TheContactBudgetIsValidatedAtSetup) {
  Rig rig(true);
  ASSERT_TRUE(rig.loop);
  for (const double bad : {0.0, -0.1, 0.25, std::nan("")}) {
    CouplingConfig c;
    c.contact_budget_fraction = bad;
    auto l = CouplingLoop::create(rig.human, *rig.dyn, rig.scene.controller,
                                  app::coupleStartConfiguration(rig.scene, rig.human).value(),
                                  rig.exo_model, *rig.sx, c);
    ASSERT_FALSE(l) << bad;
    EXPECT_NE(l.error().message.find("contact_budget_fraction must be in (0, 0.2]"),
              std::string::npos)
        << l.error().message;
  }
  CouplingConfig ok;
  ok.contact_budget_fraction = 0.2;
  EXPECT_TRUE(CouplingLoop::create(rig.human, *rig.dyn, rig.scene.controller,
                                   app::coupleStartConfiguration(rig.scene, rig.human).value(),
                                   rig.exo_model, *rig.sx, ok));
}

// The cycle with contacts allocates nothing: the hand pressed on the table.
TEST(CouplingContact, TheCycleWithContactsDoesNotAllocate) {
  Rig rig(true);
  ASSERT_TRUE(rig.loop);
  for (int k = 0; k < 200; ++k) (void)rig.cycle();  // warm-up
  std::uint64_t allocs = 0, frees = 0;
  int contact_cycles = 0;
  for (int k = 0; k < 1800; ++k) {
    const test::AllocGuard g;
    (void)rig.loop->cycle(rig.t);
    rig.sx->poll(rig.t);
    allocs += g.allocations();
    frees += g.frees();
    rig.t += kPeriod;
    contact_cycles += rig.loop->state().contact_rows > 0 ? 1 : 0;
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_GT(contact_cycles, 500) << "the guarded cycles must include contacts";
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
}

}  // namespace
}  // namespace hc::coupling
