// Faults of the controller that used to pass silently: a failed step held its
// last force on the operator, targets that are not poses (or too fast, or too far
// for a first one) were accepted, and a capped LCP, or a warm start taken from
// other rows, went unnoticed. Each test here failed against the code before the fix.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <set>
#include <string>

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

double largestWrench(const ControllerModel& cm, const ControllerData& cd) {
  double w = 0.0;
  for (std::size_t i = 0; i < cm.pointCount(); ++i) w = std::max(w, cd.wrench[i].norm());
  return w;
}

// The controller of the benchmark: 6 points on the humanoid with gravity, the
// hands pulled 10 cm up, elbows and knees at their limits (5-7 limit rows).
struct Rig {
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
  ConfigVector q;
};

Rig benchRig(ControllerConfig c) {
  const Model& m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  auto dyn = sim::DynamicsModel::create(m, dc).value();
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  auto cm = ControllerModel::create(m, c);
  EXPECT_TRUE(cm) << cm.error().message;
  auto cd = std::make_unique<ControllerData>(m, dyn, *cm);
  ConfigVector q = m.neutral();
  sim::forwardKinematics(m, cd->kin, q);
  for (std::size_t i = 0; i < cm->pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, cd->kin, cm->frame(i));
    if (i < 2) t.pose.p.z() += 0.10;
    EXPECT_TRUE(setTarget(*cm, *cd, i, t, 0).isOk());
  }
  return {std::move(dyn), std::move(*cm), std::move(cd), q};
}

// 1. A step that fails outputs no force, and its fault carries the step's time.
TEST(ControllerFaults, FailedSolveZeroesEveryWrenchAndLatchesTheStepsTime) {
  const Model& m = humanoid();
  Rig r = benchRig({});
  for (int k = 0; k < 50; ++k) {
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1'000'000LL * k).isOk());
  }
  ASSERT_GT(largestWrench(r.cm, *r.cd), 1.0);  // the hands' springs pull [N]
  // a q so far away (finite) that the springs' K e overflows: eq. 10 is not finite
  ConfigVector bad = r.q;
  bad[0] = 1e306;
  const ConfigVector before = bad;
  const std::int64_t now = 123'456'789;
  const Status s = controllerStep(m, r.dyn, r.cm, *r.cd, bad, now);
  EXPECT_FALSE(s.isOk());
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    EXPECT_EQ(r.cd->wrench[i].norm(), 0.0) << r.cm.name(i) << ": a stale force is held";
    EXPECT_EQ(r.cd->velocity[i].norm(), 0.0) << r.cm.name(i);
  }
  EXPECT_EQ(r.cd->qdot.norm(), 0.0);
  EXPECT_TRUE(r.cd->faults.isSet(kFaultSolve));
  EXPECT_EQ(r.cd->faults.firstNs(kFaultSolve), now);
  EXPECT_EQ(r.cd->faults.count(kFaultSolve), 1u);
  EXPECT_EQ(bad, before) << "the failed step moved q";
  // the next good step outputs force again
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, now + 1'000'000).isOk());
  EXPECT_GT(largestWrench(r.cm, *r.cd), 1.0);
}

TEST(ControllerFaults, ComputeVelocityWithATimeLatchesItAndZeroesTheWrenches) {
  const Model& m = humanoid();
  Rig r = benchRig({});
  ASSERT_TRUE(computeVelocity(m, r.dyn, r.cm, *r.cd, r.q, 5).isOk());
  ASSERT_GT(largestWrench(r.cm, *r.cd), 1.0);
  ConfigVector bad = r.q;
  bad[0] = 1e306;  // K e overflows
  EXPECT_FALSE(computeVelocity(m, r.dyn, r.cm, *r.cd, bad, 777).isOk());
  EXPECT_EQ(r.cd->faults.firstNs(kFaultSolve), 777);
  EXPECT_EQ(largestWrench(r.cm, *r.cd), 0.0);
  // the signature without a time still works (and latches t = 0 on a new fault)
  r.cd->faults.clearAll();
  ASSERT_TRUE(computeVelocity(m, r.dyn, r.cm, *r.cd, r.q).isOk());
  EXPECT_GT(largestWrench(r.cm, *r.cd), 1.0);
  EXPECT_FALSE(computeVelocity(m, r.dyn, r.cm, *r.cd, bad).isOk());
  EXPECT_TRUE(r.cd->faults.isSet(kFaultSolve));
  EXPECT_EQ(largestWrench(r.cm, *r.cd), 0.0);
}

// A non-finite q (a sensor glitch upstream) is refused before anything reads it:
// a NaN in a quaternion would otherwise read as the identity rotation.
TEST(ControllerFaults, NonFiniteConfigurationIsRefusedWithNoForce) {
  const Model& m = humanoid();
  Rig r = benchRig({});
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 1).isOk());
  ASSERT_GT(largestWrench(r.cm, *r.cd), 1.0);
  for (int at : {m.idx_q[*m.findJoint("r_elbow")], m.idx_q[*m.findJoint("l_shoulder")] + 1}) {
    ConfigVector bad = r.q;
    bad[at] = std::numeric_limits<double>::quiet_NaN();
    const Status s = controllerStep(m, r.dyn, r.cm, *r.cd, bad, 40 + at);
    EXPECT_FALSE(s.isOk()) << "q[" << at << "] = NaN";
    EXPECT_EQ(largestWrench(r.cm, *r.cd), 0.0) << "q[" << at << "] = NaN";
    EXPECT_TRUE(std::isnan(bad[at]));  // not moved, not "repaired"
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, *r.cd, r.q, 50 + at).isOk());
    EXPECT_FALSE(computeVelocity(m, r.dyn, r.cm, *r.cd, bad, 60 + at).isOk());
    EXPECT_EQ(largestWrench(r.cm, *r.cd), 0.0) << "computeVelocity, q[" << at << "] = NaN";
  }
  EXPECT_TRUE(r.cd->faults.isSet(kFaultNonFiniteState));
  EXPECT_EQ(r.cd->faults.count(kFaultNonFiniteState), 4u);
  EXPECT_FALSE(r.cd->faults.isSet(kFaultSolve));
}

// 2. setTarget refuses what is not a pose, or moves faster than allowed.
struct Refusal {
  const char* what;
  Target target;
  ControllerFault bit;
};

TEST(ControllerFaults, TargetsThatAreNotPosesOrTooFastAreRefusedAndTheLastHeld) {
  const Model& m = humanoid();
  Rig r = benchRig({});
  ControllerData& cd = *r.cd;
  ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, cd, r.q, 1).isOk());
  const Target good = cd.target[1];
  auto with = [&](auto change) {
    Target t = good;
    change(t);
    return t;
  };
  const Refusal cases[] = {
      {"zero rotation matrix", with([](Target& t) { t.pose.R.setZero(); }),
       kFaultTargetNotRotation},
      {"twice a rotation", with([](Target& t) { t.pose.R *= 2.0; }), kFaultTargetNotRotation},
      {"a reflection", with([](Target& t) { t.pose.R.col(2) *= -1.0; }), kFaultTargetNotRotation},
      {"not orthonormal by 1e-4", with([](Target& t) { t.pose.R(0, 1) += 1e-4; }),
       kFaultTargetNotRotation},
      {"linear twist 1e300", with([](Target& t) { t.twist[0] = 1e300; }), kFaultTargetTwist},
      {"linear twist 6 m/s", with([](Target& t) { t.twist.head<3>() << 0, 6.0, 0; }),
       kFaultTargetTwist},
      {"angular twist 25 rad/s", with([](Target& t) { t.twist.tail<3>() << 15, 0, 20; }),
       kFaultTargetTwist},
      {"NaN in R", with([](Target& t) { t.pose.R(1, 1) = std::nan(""); }), kFaultNonFiniteTarget},
      {"jump of 0.3 m", with([](Target& t) { t.pose.p.x() += 0.3; }), kFaultTargetJump},
  };
  std::int64_t now = 100;
  for (const Refusal& c : cases) {
    const std::uint64_t refused = cd.refused_targets;
    const std::uint64_t count = cd.faults.count(c.bit);
    const bool was_set = cd.faults.isSet(c.bit);
    const Status s = setTarget(r.cm, cd, 1, c.target, ++now);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.what;
    EXPECT_TRUE(cd.faults.isSet(c.bit)) << c.what << ": " << controllerFaultName(c.bit);
    EXPECT_EQ(cd.faults.count(c.bit), count + 1) << c.what;
    if (!was_set) {
      EXPECT_EQ(cd.faults.firstNs(c.bit), now) << c.what;
    }
    EXPECT_EQ(cd.refused_targets, refused + 1) << c.what;
    EXPECT_TRUE(cd.target[1].pose.R.isApprox(good.pose.R)) << c.what << ": the last one is held";
    EXPECT_TRUE(cd.target[1].pose.p.isApprox(good.pose.p)) << c.what;
    EXPECT_TRUE(cd.target[1].twist.isApprox(good.twist)) << c.what;
    // the step after a refusal still works: the refused target never reached it
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, cd, r.q, now).isOk()) << c.what;
    EXPECT_TRUE(cd.error[1].allFinite()) << c.what;
  }
  EXPECT_FALSE(cd.faults.isSet(kFaultSolve));
  // within the bounds: accepted
  const Target fine[] = {
      with([](Target& t) { t.pose.R(0, 1) += 1e-8; }),  // rounding of a product of rotations
      with([](Target& t) { t.twist << 4.9, 0, 0, 0, 19.9, 0; }),
      with([](Target& t) { t.pose.p.x() += 0.2; }),
  };
  for (const Target& t : fine) EXPECT_TRUE(setTarget(r.cm, cd, 1, t, ++now).isOk());
}

// A first target is checked against the frame's pose at the next step: 100 m away
// would be a 40 kN spring; it is dropped before it pulls.
TEST(ControllerFaults, AFarFirstTargetIsRefusedAtTheNextStepBeforeItPulls) {
  const Model& m = humanoid();
  const auto dyn = sim::DynamicsModel::create(m, {}).value();
  ControllerConfig c;
  c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 400.0, 20.0, 40.0, 2.0));
  c.points.push_back(ControlPointConfig::diagonal("l_hand", "l_hand", 400.0, 20.0, 40.0, 2.0));
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  ConfigVector q = m.neutral();
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  Target far;
  far.pose = sim::framePlacement(m, d, cm.frame(0));
  far.pose.p.x() += 100.0;
  Target near;
  near.pose = sim::framePlacement(m, d, cm.frame(1));
  near.pose.p.z() += 0.05;
  // setTarget has no q: it accepts, the step decides
  ASSERT_TRUE(setTarget(cm, *cd, 0, far, 10).isOk());
  ASSERT_TRUE(setTarget(cm, *cd, 1, near, 10).isOk());
  EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, 20).isOk());  // the other point goes on
  EXPECT_FALSE(cd->has_target[0]);
  EXPECT_EQ(cd->wrench[0].norm(), 0.0) << "the 100 m spring pulled";
  EXPECT_TRUE(cd->faults.isSet(kFaultFirstTargetFar));
  EXPECT_EQ(cd->faults.firstNs(kFaultFirstTargetFar), 20);
  EXPECT_EQ(cd->refused_targets, 1u);
  EXPECT_TRUE(cd->has_target[1]);
  EXPECT_GT(cd->wrench[1].norm(), 1.0);
  EXPECT_LT(q.head<3>().norm(), 1e-3);  // the manikin was not dragged off
  // rotated too far is refused too; a near one is then accepted as a new first target
  Target turned;
  turned.pose = sim::framePlacement(m, cd->kin, cm.frame(0));
  turned.pose.R = sim::expSo3(sim::Vec3(0, 0, 1.5)) * turned.pose.R;
  ASSERT_TRUE(setTarget(cm, *cd, 0, turned, 30).isOk());
  EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, 40).isOk());
  EXPECT_FALSE(cd->has_target[0]);
  EXPECT_EQ(cd->faults.count(kFaultFirstTargetFar), 2u);
  Target ok;
  ok.pose = sim::framePlacement(m, cd->kin, cm.frame(0));
  ok.pose.p.y() += 0.1;
  ASSERT_TRUE(setTarget(cm, *cd, 0, ok, 50).isOk());
  EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, 60).isOk());
  EXPECT_TRUE(cd->has_target[0]);
  EXPECT_GT(cd->wrench[0].norm(), 1.0);
  EXPECT_EQ(cd->faults.count(kFaultFirstTargetFar), 2u);
  // once it has a target, it is a jump that counts; after clearTarget, a first one again
  clearTarget(*cd, 0);
  ASSERT_TRUE(setTarget(cm, *cd, 0, far, 70).isOk());
  EXPECT_TRUE(controllerStep(m, dyn, cm, *cd, q, 80).isOk());
  EXPECT_FALSE(cd->has_target[0]);
  EXPECT_EQ(cd->faults.count(kFaultFirstTargetFar), 3u);
}

TEST(ControllerFaults, EveryBitHasItsOwnName) {
  std::set<std::string> names;
  for (std::size_t b = 0; b < kControllerFaultCount; ++b) {
    const std::string n = controllerFaultName(b);
    EXPECT_NE(n, "unknown") << b;
    names.insert(n);
  }
  EXPECT_EQ(names.size(), kControllerFaultCount);
  EXPECT_STREQ(controllerFaultName(kControllerFaultCount), "unknown");
  EXPECT_STREQ(controllerFaultName(kFaultLcpNotConverged), "lcp_not_converged");
}

TEST(ControllerFaults, SetupRejectsBadBoundsWithTheField) {
  const Model& m = humanoid();
  auto err = [&](auto change) {
    ControllerConfig c;
    c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 400.0, 20.0, 40.0, 2.0));
    change(c);
    auto r = ControllerModel::create(m, c);
    return r ? std::string("accepted") : r.error().message;
  };
  const double nan = std::nan("");
  for (double v : {0.0, -1e-6, 0.1, nan}) {
    EXPECT_NE(
        err([&](ControllerConfig& c) { c.rotation_tolerance = v; }).find("rotation_tolerance"),
        std::string::npos)
        << v;
  }
  for (double v : {0.0, -1.0, nan, std::numeric_limits<double>::infinity()}) {
    EXPECT_NE(
        err([&](ControllerConfig& c) { c.max_target_speed_m_s = v; }).find("max_target_speed"),
        std::string::npos)
        << v;
    EXPECT_NE(
        err([&](ControllerConfig& c) { c.max_target_rate_rad_s = v; }).find("max_target_rate"),
        std::string::npos)
        << v;
    EXPECT_NE(err([&](ControllerConfig& c) {
                c.max_first_target_distance_m = v;
              }).find("max_first_target_distance"),
              std::string::npos)
        << v;
    EXPECT_NE(err([&](ControllerConfig& c) {
                c.max_first_target_distance_rad = v;
              }).find("max_first_target_distance"),
              std::string::npos)
        << v;
  }
  for (double v : {0.0, 1.5, nan}) {
    EXPECT_NE(
        err([&](ControllerConfig& c) { c.lcp_budget_fraction = v; }).find("lcp_budget_fraction"),
        std::string::npos)
        << v;
  }
  EXPECT_NE(err([](ControllerConfig& c) {
              c.lcp.accept_residual = c.lcp.tolerance / 2;
            }).find("accept_residual"),
            std::string::npos);
  EXPECT_EQ(err([](ControllerConfig&) {}), "accepted");
}

// The caps of the constraint solve must fit its share of the cycle, in the worst
// case (the rule of contact/lcp.hpp at the most rows the limits can give).
TEST(ControllerFaults, ConstraintSolveMustFitItsShareOfTheCycle) {
  const Model& m = humanoid();
  auto make = [&](auto change) {
    ControllerConfig c;
    c.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 400.0, 20.0, 40.0, 2.0));
    change(c);
    return ControllerModel::create(m, c);
  };
  // the humanoid: 12 limited revolute joints and 6 spherical ones with a max angle
  const auto def = make([](ControllerConfig&) {});
  ASSERT_TRUE(def) << def.error().message;
  const int n = def->maxConstraintRows();
  EXPECT_EQ(n, 18);
  const double budget_ns = 0.25 * 1e-3 * 1e9;
  EXPECT_LE(def->lcpWorstCaseNs(), budget_ns);
  const int pivots = def->lcp().maxPivots(n);  // kAutoPivots: what fits, Drake's at most
  EXPECT_GE(pivots, n + 1);
  EXPECT_LE(pivots, 50 * n);
  EXPECT_GT(def->lcpWorstCaseNs() + contact::lemkeWorstCaseNs(def->lcp(), n) / pivots,
            budget_ns);  // one pivot more would not fit
  // 4 kHz fits with the defaults
  EXPECT_TRUE(make([](ControllerConfig& c) { c.dt_s = 2.5e-4; }));
  // 10 kHz: 50 sweeps and the fallback do not fit in 25 us; 10 sweeps in half the cycle do
  auto fast = make([](ControllerConfig& c) { c.dt_s = 1e-4; });
  ASSERT_FALSE(fast);
  EXPECT_NE(fast.error().message.find("Lemke pivots fit"), std::string::npos)
      << fast.error().message;
  auto sweeps = make([](ControllerConfig& c) {
    c.dt_s = 1e-4;
    c.lcp.max_iterations = 100;
  });
  ASSERT_FALSE(sweeps);
  EXPECT_NE(sweeps.error().message.find("lcp.max_iterations = 100 PGS sweeps"), std::string::npos)
      << sweeps.error().message;
  EXPECT_TRUE(make([](ControllerConfig& c) {
    c.dt_s = 1e-4;
    c.lcp.max_iterations = 10;
    c.lcp_budget_fraction = 0.5;
  }));
  // an explicit pivot cap that does not fit is refused, one that does is kept
  auto many = make([](ControllerConfig& c) { c.lcp.max_pivots = 1000; });
  ASSERT_FALSE(many);
  EXPECT_NE(many.error().message.find("lcp.max_pivots = 1000"), std::string::npos)
      << many.error().message;
  const auto some = make([](ControllerConfig& c) { c.lcp.max_pivots = 40; });
  ASSERT_TRUE(some);
  EXPECT_EQ(some->lcp().maxPivots(n), 40);
  // no limits, nothing to solve: nothing to budget
  const auto free = make([](ControllerConfig& c) {
    c.joint_limits = false;
    c.dt_s = 1e-5;
  });
  ASSERT_TRUE(free);
  EXPECT_EQ(free->maxConstraintRows(), 0);
}

// 3. The cap of the constraint solve: with 1 PGS sweep most steps end far from a
// solution. Each such step falls back to Lemke, says so, and is then solved.
TEST(ControllerFaults, CappedLcpFallsBackToLemkeAndIsNeverSilent) {
  const Model& m = humanoid();
  ControllerConfig c;
  c.lcp.max_iterations = 1;
  Rig r = benchRig(c);
  ControllerData& cd = *r.cd;
  std::int64_t first_fallback_ns = -1;
  int capped = 0;
  for (int k = 0; k < 2000; ++k) {
    const std::int64_t now = 1'000'000LL * (k + 1);
    const std::uint64_t fallbacks = cd.lcp_fallbacks;
    ASSERT_TRUE(controllerStep(m, r.dyn, r.cm, cd, r.q, now).isOk()) << "step " << k;
    if (cd.lcp_fallbacks > fallbacks) {
      if (first_fallback_ns < 0) first_fallback_ns = now;
      EXPECT_GT(cd.lcp_pgs_result.residual, r.cm.lcp().acceptResidual()) << "step " << k;
      EXPECT_EQ(cd.lcp_fallback_residual, cd.lcp_pgs_result.residual);
    }
    if (cd.lcp_pgs_result.status == contact::LcpStatus::kIterationCap) ++capped;
    // whatever solved it, the λ used is a solution
    EXPECT_LE(cd.lcp_result.residual, r.cm.lcp().acceptResidual()) << "step " << k;
  }
  std::printf(
      "1 PGS sweep: %d of 2000 steps capped, %llu fell back to Lemke (worst PGS residual %.3g)\n",
      capped, static_cast<unsigned long long>(cd.lcp_fallbacks), cd.lcp_worst_fallback_residual);
  EXPECT_GT(cd.lcp_fallbacks, 100u);
  EXPECT_TRUE(cd.faults.isSet(kFaultLcpNotConverged));
  EXPECT_EQ(cd.faults.firstNs(kFaultLcpNotConverged), first_fallback_ns);
  EXPECT_EQ(cd.faults.count(kFaultLcpNotConverged), cd.lcp_fallbacks);
  EXPECT_GT(cd.lcp_worst_fallback_residual, r.cm.lcp().acceptResidual());
  EXPECT_FALSE(cd.faults.isSet(kFaultLcpFailed));
  EXPECT_EQ(cd.lcp_failures, 0u);
}

// ... and when the fallback cannot solve it either (1 pivot), the step is not
// taken and outputs no force.
TEST(ControllerFaults, UnsolvedLcpOutputsNoForceAndDoesNotMove) {
  const Model& m = humanoid();
  ControllerConfig c;
  c.lcp.max_iterations = 1;
  c.lcp.max_pivots = 1;
  Rig r = benchRig(c);
  ControllerData& cd = *r.cd;
  int failed = 0;
  for (int k = 0; k < 300; ++k) {
    const std::int64_t now = 1'000'000LL * (k + 1);
    const ConfigVector before = r.q;
    const Status s = controllerStep(m, r.dyn, r.cm, cd, r.q, now);
    if (s.isOk()) continue;
    if (failed++ == 0) {
      EXPECT_EQ(cd.faults.firstNs(kFaultLcpFailed), now);
    }
    EXPECT_EQ(s.code(), StatusCode::kOutOfRange);
    EXPECT_EQ(largestWrench(r.cm, cd), 0.0) << "step " << k;
    EXPECT_EQ(cd.qdot.norm(), 0.0);
    EXPECT_EQ(r.q, before) << "step " << k << " moved";
    EXPECT_GT(cd.lcp_result.residual, r.cm.lcp().acceptResidual());
  }
  EXPECT_GT(failed, 10);
  EXPECT_EQ(cd.lcp_failures, static_cast<std::uint64_t>(failed));
  EXPECT_TRUE(cd.faults.isSet(kFaultLcpFailed));
  EXPECT_TRUE(cd.faults.isSet(kFaultLcpNotConverged));
}

// The warm start follows the rows, not their count: three sliders along x (the
// third one's axis is -x) under a tip pulled to -x. At A = (0, 0, 0.5) the rows are
// the lower limits of sliders 1 and 2, both pushed (λ > 0); at B = (0.5, 0, 0)
// those of sliders 2 and 3: the same count, but slider 3 moves away from its limit
// (λ = 0) and slider 1's row is gone. Warm-started by position, slider 3's row would
// start from slider 2's λ and one PGS sweep would leave it far off; by key, slider
// 2 keeps its λ, slider 3 starts at 0, and one sweep solves it exactly.
TEST(ControllerFaults, WarmStartFollowsTheRowsNotTheirCount) {
  sim::ModelBuilder b("sliders");
  sim::JointLimits lim;
  lim.has_position = true;
  lim.lower = 0.0;
  lim.upper = 1.0;
  std::size_t body = 0;
  for (int i = 0; i < 3; ++i) {
    const Vec3 axis = i == 2 ? Vec3(-1.0, 0.0, 0.0) : Vec3(1.0, 0.0, 0.0);
    body = *b.addJoint("s" + std::to_string(i), sim::JointType::kPrismatic, body,
                       sim::Se3::identity(), axis, "b" + std::to_string(i), lim);
  }
  (void)b.addFrame("tip", body, sim::Se3::identity());
  const Model m = std::move(b).build().value();
  sim::DynamicsConfig dc;
  dc.prismatic_n_s_per_m = 30.0;
  const auto dyn = sim::DynamicsModel::create(m, dc).value();
  ControllerConfig c;
  c.points.push_back(ControlPointConfig::diagonal("tip", "tip", 200.0, 10.0, 1.0, 1.0));
  c.lcp.max_iterations = 1;     // one sweep: what the warm start leaves shows
  c.lcp.accept_residual = 1e3;  // and no fallback to hide it
  const ControllerModel cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  ConfigVector qa(3), qb(3);
  qa << 0.0, 0.0, 0.5;
  qb << 0.5, 0.0, 0.0;
  Target t;
  t.pose.p = Vec3(-0.6, 0.0, 0.0);  // the tip is at x = q0 + q1 - q2
  ASSERT_TRUE(setTarget(cm, *cd, 0, t, 0).isOk());
  for (int k = 0; k < 3; ++k) {  // settle λ at A
    ConfigVector q = qa;
    ASSERT_TRUE(controllerStep(m, dyn, cm, *cd, q, k).isOk());
  }
  ASSERT_EQ(cd->rows.rows, 2);
  EXPECT_EQ(cd->rows.key[0], constraintRowKey(RowKind::kLowerLimit, 1));
  EXPECT_EQ(cd->rows.key[1], constraintRowKey(RowKind::kLowerLimit, 2));
  ASSERT_GT(cd->lambda[0], 1.0);
  ASSERT_GT(cd->lambda[1], 1.0);
  const double lambda_s1 = cd->lambda[1];
  ConfigVector q = qb;
  ASSERT_TRUE(controllerStep(m, dyn, cm, *cd, q, 10).isOk());
  ASSERT_EQ(cd->rows.rows, 2);
  EXPECT_EQ(cd->rows.key[0], constraintRowKey(RowKind::kLowerLimit, 2));
  EXPECT_EQ(cd->rows.key[1], constraintRowKey(RowKind::kLowerLimit, 3));
  EXPECT_EQ(cd->lambda[1], 0.0) << "slider 3 moves away from its limit";
  EXPECT_LT(cd->lcp_pgs_result.residual, 1e-9)
      << "one sweep from the right warm start solves it (slider 2's λ at A was " << lambda_s1
      << ")";
}

}  // namespace
}  // namespace hc::control
