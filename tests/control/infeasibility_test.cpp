// The paper's conflicting-retargeting case: a dwarf given the targets of a giant
// raising his hands. The hands are flagged infeasible, the (stiffer) feet stay
// feasible, and the flags clear when the targets come back within reach. Lag is
// not infeasibility (a reachable target moving away faster than the spring
// follows), and the cause is named: one hand's target out of reach drags the
// body, the points it drags are displaced by it, not infeasible.
#include "hc/control/infeasibility.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/sim/models.hpp"

namespace hc::control {
namespace {

using sim::ConfigVector;
using sim::Model;

struct Retarget {
  Model giant = sim::loadHumanoid(1.3).value();
  Model dwarf = sim::loadHumanoid(0.7).value();
  sim::DynamicsModel dyn = sim::DynamicsModel::create(dwarf, {}).value();
  ControllerModel cm = [&] {
    ControllerConfig c;
    c.max_target_jump_m = 5.0;
    c.max_target_jump_rad = 3.2;
    c.max_first_target_distance_m = 5.0;  // the giant's targets are far from the dwarf on purpose
    c.max_first_target_distance_rad = 3.2;
    for (const char* f : {"l_hand", "r_hand"}) {
      c.points.push_back(ControlPointConfig::diagonal(f, f, 100.0, 20.0, 5.0, 1.0));
    }
    for (const char* f : {"l_foot", "r_foot"}) {
      c.points.push_back(ControlPointConfig::diagonal(f, f, 20000.0, 2000.0, 500.0, 50.0));
    }
    return ControllerModel::create(dwarf, c).value();
  }();
  std::unique_ptr<ControllerData> cd = std::make_unique<ControllerData>(dwarf, dyn, cm);
  InfeasibilityConfig icfg;
  InfeasibilityData inf;
  EventRing events;
  ConfigVector q = dwarf.neutral();
  std::int64_t t_ns = 0;

  // the giant with both arms raised overhead (shoulder flexion of ~170°)
  std::vector<Target> giantTargets() {
    ConfigVector qg = giant.neutral();
    for (const char* s : {"l_shoulder", "r_shoulder"}) {
      const auto j = *giant.findJoint(s);
      const Eigen::Quaterniond r(sim::expSo3(Vec3(0, -2.9, 0)));  // about y: arm forward-up
      qg.segment<4>(giant.idx_q[j]) << r.x(), r.y(), r.z(), r.w();
    }
    sim::Data d(giant);
    sim::forwardKinematics(giant, d, qg);
    std::vector<Target> t(cm.pointCount());
    for (std::size_t i = 0; i < cm.pointCount(); ++i) {
      t[i].pose = sim::framePlacement(giant, d, *giant.findFrame(cm.name(i)));
    }
    return t;
  }

  void run(double seconds) {
    const int steps = static_cast<int>(seconds / cm.dt());
    for (int i = 0; i < steps; ++i) {
      t_ns += static_cast<std::int64_t>(cm.dt() * 1e9);
      ASSERT_TRUE(controllerStep(dwarf, dyn, cm, *cd, q, t_ns).isOk());
      updateInfeasibility(icfg, cm, *cd, inf, t_ns, &events);
    }
  }
};

TEST(Infeasibility, DwarfWithTheGiantsRaisedHandsFlagsTheHandsNotTheFeet) {
  Retarget r;
  const std::vector<Target> targets = r.giantTargets();
  for (std::size_t i = 0; i < targets.size(); ++i)
    ASSERT_TRUE(setTarget(r.cm, *r.cd, i, targets[i], 0).isOk());
  r.run(4.0);
  for (std::size_t i : {0u, 1u}) {
    EXPECT_TRUE(r.inf.infeasible[i])
        << r.cm.name(i) << " error " << r.cd->error[i].head<3>().norm();
    EXPECT_NE(r.inf.reason[i], InfeasibleReason::kNone);
    EXPECT_GT(r.inf.since_ns[i], 0);
    EXPECT_GT(r.cd->error[i].head<3>().norm(), 0.3);  // far out of reach
  }
  for (std::size_t i : {2u, 3u}) {
    EXPECT_FALSE(r.inf.infeasible[i])
        << r.cm.name(i) << " error " << r.cd->error[i].head<3>().norm();
    EXPECT_LT(r.cd->error[i].head<3>().norm(), r.icfg.position_tolerance_m);
  }
  // the targets come back within reach: the hands' own place beside the thighs
  sim::Data d(r.dwarf);
  sim::forwardKinematics(r.dwarf, d, r.q);
  ConfigVector arms_down = r.q;
  for (const char* s : {"l_shoulder", "r_shoulder"}) {
    arms_down.segment<4>(r.dwarf.idx_q[*r.dwarf.findJoint(s)]) << 0, 0, 0, 1;
  }
  sim::forwardKinematics(r.dwarf, d, arms_down);
  for (std::size_t i : {0u, 1u}) {
    Target t;
    t.pose = sim::framePlacement(r.dwarf, d, r.cm.frame(i));
    ASSERT_TRUE(setTarget(r.cm, *r.cd, i, t, r.t_ns).isOk());
  }
  r.run(4.0);
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    EXPECT_FALSE(r.inf.infeasible[i])
        << r.cm.name(i) << " error " << r.cd->error[i].head<3>().norm();
  }
  int raised = 0, cleared = 0;
  r.events.drain([&](const Event& e) {
    raised += e.code == EventCode::kInfeasibleTarget;
    cleared += e.code == EventCode::kTargetFeasibleAgain;
  });
  EXPECT_EQ(raised, 2);
  EXPECT_EQ(cleared, 2);
}

TEST(Infeasibility, ConfigIsValidatedAndUpdateDoesNotAllocate) {
  InfeasibilityConfig bad;
  bad.persist_s = 0.0;
  EXPECT_FALSE(validateInfeasibilityConfig(bad));
  InfeasibilityConfig lag;
  lag.lag_time_factor = 0.5;  // less lag than the spring's own B_c/K
  EXPECT_FALSE(validateInfeasibilityConfig(lag));
  lag.lag_time_factor = 0.0;  // no allowance: accepted (the baseline)
  EXPECT_TRUE(validateInfeasibilityConfig(lag));
  EXPECT_TRUE(validateInfeasibilityConfig({}));
  Retarget r;
  const std::vector<Target> targets = r.giantTargets();
  for (std::size_t i = 0; i < targets.size(); ++i) (void)setTarget(r.cm, *r.cd, i, targets[i], 0);
  r.run(0.01);  // warm-up
  ::hc::test::AllocGuard guard;
  r.run(1.0);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

// The humanoid (scale 1, no gravity) held by its pelvis, feet and hands, with the
// gains of scenes/out-of-reach.yaml; one point's target moves by `offset` over
// [0.5, 1.5] s (no twist given: the spring follows without feed-forward, its lag
// largest), the others hold their start poses.
struct Body {
  Model m = sim::loadHumanoid(1.0).value();
  sim::DynamicsModel dyn = sim::DynamicsModel::create(m, {}).value();
  ControllerModel cm = [&] {
    ControllerConfig c;
    c.points.push_back(ControlPointConfig::diagonal("pelvis", "pelvis", 2000, 200, 200, 20));
    for (const char* f : {"l_foot", "r_foot"})
      c.points.push_back(ControlPointConfig::diagonal(f, f, 1000, 100, 50, 5));
    for (const char* f : {"l_hand", "r_hand"})
      c.points.push_back(ControlPointConfig::diagonal(f, f, 400, 40, 20, 2));
    return ControllerModel::create(m, c).value();
  }();
  std::unique_ptr<ControllerData> cd = std::make_unique<ControllerData>(m, dyn, cm);
  InfeasibilityConfig icfg;
  InfeasibilityData inf;
  EventRing events;
  ConfigVector q = m.neutral();
  std::vector<sim::Se3> start;
  // what each point's flags were over the run
  std::array<bool, kMaxControlPoints> ever_infeasible{}, ever_displaced{};
  std::array<std::int16_t, kMaxControlPoints> displaced_by{};

  Body() {
    sim::forwardKinematics(m, cd->kin, q);
    for (std::size_t i = 0; i < cm.pointCount(); ++i)
      start.push_back(sim::framePlacement(m, cd->kin, cm.frame(i)));
    displaced_by.fill(kNoPoint);
  }
  std::int64_t steps = 0;  // since the start: run() goes on from where it stopped

  // moves point `moving`'s target by s·offset, s = clamp(t − 0.5, 0, 1)
  void run(std::size_t moving, const Vec3& offset, double seconds) {
    run(seconds, [&](std::size_t i, double s) {
      sim::Se3 p = start[i];
      if (i == moving) p.p += s * offset;
      return p;
    });
  }
  // every target from `pose(i, s)`, s = clamp(t − 0.5, 0, 1)
  template <class Pose>
  void run(double seconds, Pose&& pose) {
    const double dt = cm.dt();
    for (int n = 0; n < static_cast<int>(std::lround(seconds / dt)); ++n) {
      const std::int64_t k = steps++;
      const double t = static_cast<double>(k) * dt;
      const double s = std::clamp(t - 0.5, 0.0, 1.0);
      for (std::size_t i = 0; i < cm.pointCount(); ++i) {
        Target tg;
        tg.pose = pose(i, s);
        ASSERT_TRUE(setTarget(cm, *cd, i, tg, k).isOk());
      }
      const auto now = static_cast<std::int64_t>(std::llround((t + dt) * 1e9));
      ASSERT_TRUE(controllerStep(m, dyn, cm, *cd, q, now).isOk());
      updateInfeasibility(icfg, cm, *cd, inf, now, &events);
      for (std::size_t i = 0; i < cm.pointCount(); ++i) {
        ever_infeasible[i] = ever_infeasible[i] || inf.infeasible[i];
        ever_displaced[i] = ever_displaced[i] || inf.displaced[i];
        if (inf.displaced[i]) displaced_by[i] = inf.displaced_by[i];
        EXPECT_FALSE(inf.infeasible[i] && inf.displaced[i]);
      }
    }
  }
};

// The right hand's pose with the right arm moved by s of the way to shoulder
// flexion 0.8 rad (forward-up) and elbow 1.2 rad: reachable by construction.
struct ArmPath {
  const Model& m;
  std::size_t frame;
  sim::Data d{m};
  sim::Se3 operator()(double s) {
    ConfigVector q = m.neutral();
    const Eigen::Quaterniond r(sim::expSo3(Vec3(0, -0.8 * s, 0)));
    q.segment<4>(m.idx_q[*m.findJoint("r_shoulder")]) << r.x(), r.y(), r.z(), r.w();
    q[m.idx_q[*m.findJoint("r_elbow")]] = 1.2 * s;
    sim::forwardKinematics(m, d, q);
    return sim::framePlacement(m, d, frame);
  }
};

TEST(Infeasibility, LagBehindAReachableMovingTargetIsNotFlagged) {
  // the right hand's target follows the arm's own motion over 1 s (a pose the
  // body takes, so within reach); without feed-forward the hand trails it by
  // about v (B_c + B_body)/K, several cm, for the whole second
  Body lag;
  ArmPath arm{lag.m, lag.cm.frame(4)};
  auto pose = [&](std::size_t i, double s) { return i == 4 ? arm(s) : lag.start[i]; };
  lag.run(1.45, pose);
  EXPECT_GT(lag.cd->error[4].head<3>().norm(),
            2 * lag.icfg.position_tolerance_m);  // a real lag, beyond tolerance
  lag.run(2.0, pose);                            // the target has stopped: the hand gets there
  EXPECT_LT(lag.cd->error[4].head<3>().norm(), lag.icfg.position_tolerance_m);
  for (std::size_t i = 0; i < lag.cm.pointCount(); ++i) {
    EXPECT_FALSE(lag.ever_infeasible[i] || lag.ever_displaced[i]) << lag.cm.name(i);
  }
  // the baseline: without the lag allowance the same run flags the hand while it follows
  Body old;
  old.icfg.lag_time_factor = 0.0;
  ArmPath arm2{old.m, old.cm.frame(4)};
  auto pose2 = [&](std::size_t i, double s) { return i == 4 ? arm2(s) : old.start[i]; };
  old.run(3.45, pose2);
  EXPECT_TRUE(old.ever_infeasible[4]);
  EXPECT_EQ(old.inf.raised[4], 1u);
  EXPECT_FALSE(old.inf.flagged(4));  // and clears it once the hand has caught up
}

// The lag model, checked on the analytic case: one prismatic joint (damping b_a)
// carrying a point (k, b_c) whose target moves at v without feed-forward:
// eq. 10 is (b_a + b_c) q̇ = k (x_d − q), so the point trails by
// v (b_a + b_c)/k in the steady state. The allowance covers it when
// lag_time_factor >= (b_a + b_c)/b_c (here 4), and not below.
TEST(Infeasibility, LagAllowanceBoundsTheAnalyticLagOfASlider) {
  constexpr double b_a = 30.0, k = 200.0, b_c = 10.0, v = 0.2;  // N·s/m, N/m, N·s/m, m/s
  sim::ModelBuilder mb("slider");
  (void)mb.addJoint("x", sim::JointType::kPrismatic, 0, sim::Se3::identity(), Vec3::UnitX(),
                    "cart");
  const Model m = std::move(mb).build().value();
  sim::DynamicsConfig dc;
  dc.prismatic_n_s_per_m = b_a;
  const sim::DynamicsModel dyn = sim::DynamicsModel::create(m, dc).value();
  ControllerConfig c;
  c.points.push_back(ControlPointConfig::diagonal("cart", "cart", k, b_c, 1.0, 1.0));
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto run = [&](double factor, double& lag_err) {
    auto cd = std::make_unique<ControllerData>(m, dyn, cm);
    InfeasibilityConfig icfg;
    icfg.position_tolerance_m = 0.005;  // below the lag, so only the allowance can excuse it
    icfg.lag_time_factor = factor;
    InfeasibilityData inf;
    ConfigVector q = m.neutral();
    bool flagged = false;
    for (int i = 0; i < 2000; ++i) {  // 2 s at 1 kHz, the target at v throughout
      Target t;
      t.pose.p = Vec3(v * i * 1e-3, 0, 0);
      EXPECT_TRUE(setTarget(cm, *cd, 0, t, i).isOk());
      EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, (i + 1) * 1'000'000LL).isOk());
      updateInfeasibility(icfg, cm, *cd, inf, (i + 1) * 1'000'000LL);
      flagged = flagged || inf.flagged(0);
    }
    lag_err = cd->error[0][0];
    return flagged;
  };
  double e5 = 0.0, e3 = 0.0;
  EXPECT_FALSE(run(5.0, e5));  // 5 >= 4: the allowance covers the lag
  EXPECT_TRUE(run(3.0, e3));   // 3 < 4: it does not, and the lag is flagged
  // the steady lag is the analytic one (Lie–Euler at 1 kHz: within 1 %)
  EXPECT_NEAR(e5, v * (b_a + b_c) / k, 0.01 * v * (b_a + b_c) / k);
  EXPECT_DOUBLE_EQ(e3, e5);  // the monitor only watches
}

TEST(Infeasibility, OneHandOutOfReachIsInfeasibleTheBodyItDragsIsDisplacedByIt) {
  // the left hand's target goes 2 m to the left (+y): out of any reach with the
  // pelvis and feet held; its spring drags the body after it
  Body b;
  b.run(3, Vec3(0.0, 2.0, 0.0), 4.0);
  const std::size_t pelvis = 0, l_hand = 3;
  EXPECT_TRUE(b.inf.infeasible[l_hand]);
  EXPECT_FALSE(b.ever_displaced[l_hand]);
  EXPECT_GT(b.cd->error[l_hand].head<3>().norm(), 0.5);  // far out of reach
  // the pelvis is pulled well past its tolerance, and flagged: displaced by the left hand
  EXPECT_GT(b.cd->error[pelvis].head<3>().norm(), 2 * b.icfg.position_tolerance_m);
  EXPECT_TRUE(b.inf.displaced[pelvis]);
  EXPECT_EQ(b.inf.displaced_by[pelvis], static_cast<std::int16_t>(l_hand));
  for (std::size_t i = 0; i < b.cm.pointCount(); ++i) {
    if (i == l_hand) continue;
    EXPECT_FALSE(b.ever_infeasible[i]) << b.cm.name(i);
    if (b.ever_displaced[i]) {
      EXPECT_EQ(b.displaced_by[i], static_cast<std::int16_t>(l_hand));
    }
  }
  // the energy book says why: the hand's spring energy came from its target's motion,
  // the pelvis's from being dragged
  EXPECT_GT(b.inf.target_work_j[l_hand], b.inf.drag_work_j[l_hand]);
  EXPECT_GT(b.inf.drag_work_j[pelvis], b.inf.target_work_j[pelvis]);
  int infeasible_events = 0, displaced_events = 0;
  b.events.drain([&](const Event& e) {
    if (e.code == EventCode::kInfeasibleTarget) {
      ++infeasible_events;
      EXPECT_EQ(e.source, l_hand);
    }
    if (e.code == EventCode::kPointDisplaced) {
      ++displaced_events;
      EXPECT_EQ(e.value, static_cast<std::int64_t>(l_hand));
    }
  });
  EXPECT_EQ(infeasible_events, 1);
  EXPECT_GE(displaced_events, 1);
}

TEST(Infeasibility, APelvisTargetOutOfReachIsInfeasibleTheFeetDisplacedByIt) {
  // the robust case: the target out of reach is the pelvis's own (1.5 m up, the
  // feet held): the pelvis is infeasible, what it drags is displaced by it
  Body b;
  b.run(0, Vec3(0.0, 0.0, 1.5), 4.0);
  EXPECT_TRUE(b.inf.infeasible[0]);
  EXPECT_FALSE(b.ever_displaced[0]);
  bool a_foot_displaced = false;
  for (std::size_t i = 1; i < b.cm.pointCount(); ++i) {
    EXPECT_FALSE(b.ever_infeasible[i]) << b.cm.name(i);
    if (b.ever_displaced[i]) {
      EXPECT_EQ(b.displaced_by[i], 0) << b.cm.name(i);
    }
  }
  for (std::size_t i : {1u, 2u}) a_foot_displaced = a_foot_displaced || b.inf.displaced[i];
  EXPECT_TRUE(a_foot_displaced);
}

}  // namespace
}  // namespace hc::control
