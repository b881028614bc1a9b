// The paper's conflicting-retargeting case: a dwarf given the targets of a giant
// raising his hands. The hands are flagged infeasible, the (stiffer) feet stay
// feasible, and the flags clear when the targets come back within reach.
#include "hc/control/infeasibility.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace hc::control
