// hc-scenario: the scenarios reproduce the paper's claims (section II), the JSON
// has the documented shape, and the program's command line fails clearly.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "drill_motion.hpp"
#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"
#include "program_runner.hpp"
#include "scenarios.hpp"

namespace hc::scenario {
namespace {

std::string scenePath(const char* name) { return std::string(HC_SCENES_DIR) + "/" + name; }

TEST(HcScenarioCli, ParsesAndRefusesWithTheOption) {
  auto c = parseCommandLine({"reach", "--duration", "2.5", "--json", "--csv", "x.csv"});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->name, "reach");
  EXPECT_DOUBLE_EQ(c->duration_s, 2.5);
  EXPECT_TRUE(c->json);
  EXPECT_EQ(c->csv, "x.csv");
  auto msg = [](std::vector<std::string> a) {
    auto r = parseCommandLine(a);
    return r ? std::string("accepted") : r.error().message;
  };
  EXPECT_NE(msg({"walk"}).find("scenario"), std::string::npos) << msg({"walk"});
  EXPECT_NE(msg({"reach", "--duration", "-1"}).find("--duration"), std::string::npos);
  EXPECT_NE(msg({"reach", "--duration", "abc"}).find("not a number"), std::string::npos);
  EXPECT_NE(msg({"reach", "--frobnicate"}).find("--frobnicate"), std::string::npos);
  EXPECT_NE(msg({"passivity", "--scene", "a.yaml"}).find("takes no scene"), std::string::npos);
  EXPECT_NE(msg({}).find("which scenario"), std::string::npos);
  EXPECT_NE(msg({"reach", "--json=yes"}).find("--json"), std::string::npos);
}

TEST(HcScenario, PassivityReproducesSectionTwo) {
  auto r = runPassivity(4.0);
  ASSERT_TRUE(r) << r.error().message;
  const nlohmann::json j = toJson(*r);
  for (const char* name : {"non_prioritized", "prioritized_tasks", "unprojected_internal",
                           "projected_internal", "projected_internal_tank"}) {
    ASSERT_TRUE(j["cases"].contains(name)) << name;
    for (const char* key : {"min_energy_j", "final_energy_j", "bound_j", "bound_parts_j", "passive",
                            "internal_passive", "why"}) {
      EXPECT_TRUE(j["cases"][name].contains(key)) << name << "." << key;
    }
    EXPECT_FALSE(j["cases"][name]["why"].get<std::string>().empty()) << name;
  }
  const auto& c = j["cases"];
  // the non-prioritised controller, the check restarted when the adversary starts
  // (t_a = 40 % of the run): a real share of S(t_a) comes out, never more
  const auto& np = c["non_prioritized"];
  EXPECT_TRUE(np["passive"].get<bool>()) << np["why"];
  EXPECT_NEAR(np["from_s"].get<double>(), 1.6, 1e-9);
  const double s_a = np["bound_parts_j"]["storage"].get<double>();
  EXPECT_GT(s_a, 0.1);
  EXPECT_NEAR(np["bound_j"].get<double>(), -s_a, 1e-12);
  EXPECT_GT(np["extracted_share"].get<double>(), 0.2);  // the adversary really takes energy out
  EXPECT_LT(np["extracted_share"].get<double>(), 1.0);
  EXPECT_NEAR(np["extracted_share"].get<double>(), -np["min_energy_j"].get<double>() / s_a, 1e-12);
  // eq. 8 on the controller: −1 W at every step, for 4 s
  const auto& pt = c["prioritized_tasks"];
  EXPECT_FALSE(pt["passive"].get<bool>());
  EXPECT_NEAR(pt["final_energy_j"].get<double>(), -4.0, 1e-3);
  EXPECT_LT(pt["eq8_mismatch_w"].get<double>(), 1e-3);
  // the internal potential under loops of port 1's target (one loop in 4 s):
  // unprojected, its work within αU(0) and the ports within −(S(0) + αU(0)),
  // each loop's port work the dissipation (no circulation); projected, the ports
  // past −(S(0) + αU(0)), the loop's port work ≈ dissipation − α∮λᵀdx₁ < 0 (the
  // lead's derivation, checked against the ledger); with the tank, within
  // −(S(0) + T(0))
  const auto& un = c["unprojected_internal"];
  const auto& pr = c["projected_internal"];
  const auto& tk = c["projected_internal_tank"];
  const double au0 = un["bound_parts_j"]["alpha_u0"].get<double>();
  EXPECT_NEAR(au0, 0.0, 1e-9);  // the rest posture is the start posture
  EXPECT_NEAR(pr["bound_parts_j"]["alpha_u0"].get<double>(), au0, 1e-12);  // the same U(0)
  EXPECT_NEAR(un["bound_j"].get<double>(), -(un["bound_parts_j"]["storage"].get<double>() + au0),
              1e-12);
  EXPECT_TRUE(un["passive"].get<bool>()) << un["why"];
  EXPECT_TRUE(un["internal_passive"].get<bool>()) << un["why"];
  EXPECT_LE(un["internal_work_j"].get<double>(), au0 + 1e-3);
  ASSERT_EQ(un["loops"].get<int>(), 1);
  EXPECT_NEAR(un["loop_circulation_j"].get<double>(), 0.0, 1e-9);
  EXPECT_GT(un["loop_port_work_j"].get<double>(), 0.0);
  EXPECT_FALSE(pr["passive"].get<bool>()) << pr["why"];
  EXPECT_FALSE(pr["internal_passive"].get<bool>()) << pr["why"];
  EXPECT_LT(pr["min_energy_j"].get<double>(), pr["bound_j"].get<double>() - 0.5) << pr["why"];
  ASSERT_EQ(pr["loops"].get<int>(), 1);
  const double circ = pr["loop_circulation_j"].get<double>();
  const double diss = pr["loop_dissipation_j"].get<double>();
  EXPECT_GT(circ, diss);  // the circulation beats the dissipation
  EXPECT_LT(pr["loop_port_work_j"].get<double>(), -0.5);
  EXPECT_NEAR(pr["loop_port_work_j"].get<double>(), diss - circ, 0.02 * circ);
  EXPECT_TRUE(tk["passive"].get<bool>()) << tk["why"];
  EXPECT_NEAR(tk["bound_parts_j"]["tank0"].get<double>(), 0.5, 1e-12);
  EXPECT_GE(tk["min_energy_j"].get<double>(), -0.5 - 1e-3);
  EXPECT_TRUE(verdictPassivity(*r).ok) << verdictPassivity(*r).why;
  // the series: t and the five energies, sampled every 10 ms
  ASSERT_EQ(r->series.columns.size(), 6u);
  EXPECT_EQ(r->series.rows.size(), 400u);
  // twice the time (two loops): eq. 8 twice the deficit; the projected case's
  // ports keep falling by about a loop's extraction, its internal work keeps
  // growing; the unprojected one stays passive, its work within αU(0)
  auto r8 = runPassivity(8.0);
  ASSERT_TRUE(r8);
  EXPECT_NEAR(r8->cases[1].final_energy_j, -8.0, 2e-3);
  EXPECT_EQ(r8->cases[3].loops, 2);
  EXPECT_LT(r8->cases[3].loop_port_work_j, -0.5);
  EXPECT_LT(r8->cases[3].min_energy_j,
            r->cases[3].min_energy_j + 0.5 * r8->cases[3].loop_port_work_j);
  EXPECT_GT(r8->cases[3].internal_work_j, 1.5 * r->cases[3].internal_work_j);
  EXPECT_TRUE(r8->cases[2].passive) << r8->cases[2].why;
  EXPECT_LE(r8->cases[2].internal_work_j, r8->cases[2].alpha_u0_j + 1e-3);
  EXPECT_TRUE(r8->cases[4].passive) << r8->cases[4].why;
}

TEST(HcScenario, ReachGetsEveryPointWithinTolerance) {
  auto scene = loadSceneFile(scenePath("reach.yaml"));
  ASSERT_TRUE(scene) << scene.error().message;
  auto r = runScene(*scene, -1.0);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(verdictReach(*r).ok) << verdictReach(*r).why;
  for (const PointResult& p : r->points) {
    EXPECT_TRUE(p.feasible) << p.name;
    EXPECT_LT(p.pos_err_m, scene->infeasibility.position_tolerance_m) << p.name;
  }
  EXPECT_LT(r->max_limit_violation_rad, 1e-3);
  const nlohmann::json j = toJson(*r, false);
  ASSERT_EQ(j["control_points"].size(), scene->controller.points.size());
  for (const auto& p : j["control_points"]) {
    for (const char* key : {"name", "pos_err_m", "rot_err_rad", "feasible"}) {
      EXPECT_TRUE(p.contains(key)) << key;
    }
  }
  for (const char* key : {"p50", "p99", "max"}) {
    ASSERT_TRUE(j["step_us"].contains(key)) << key;
    EXPECT_GT(j["step_us"][key].get<double>(), 0.0);
  }
  EXPECT_EQ(j["step_us"]["steps"].get<std::uint64_t>(), 5000u);
}

// When the retarget recording's hand target leaves the dwarf's reach and comes
// back, from the models (not from the run): the giant (scale `giant`) raises both
// arms about y by a(t) = 2.9 rad · ramp((t − 0.5)/1.5) and lowers them over
// [3.5, 5] s (scenarios.hpp), the dwarf's target is its hand's pose at t = 0
// moved as the giant's hand moved; the reach is the dwarf's straight arm
// (shoulder to hand frame at neutral) plus the position tolerance, from its
// shoulder at t = 0 (the trunk may lean a little further: this is the earliest
// the target is out of reach and the latest it is back).
struct ReachWindow {
  double out_s = -1.0, back_s = -1.0;
};
ReachWindow retargetReach(double dwarf_scale, double giant_scale, const char* hand,
                          const char* shoulder, double tolerance_m) {
  const sim::Model dwarf = sim::loadHumanoid(dwarf_scale).value();
  const sim::Model giant = sim::loadHumanoid(giant_scale).value();
  sim::Data dd(dwarf), gd(giant);
  sim::forwardKinematics(dwarf, dd, dwarf.neutral());
  const sim::Vec3 hand0 = sim::framePlacement(dwarf, dd, *dwarf.findFrame(hand)).p;
  const sim::Vec3 s0 = dd.oMi[*dwarf.findJoint(shoulder)].p;
  const double reach = (hand0 - s0).norm() + tolerance_m;
  auto giantHand = [&](double t) {
    auto ramp = [](double x) {
      return x <= 0 ? 0.0 : x >= 1 ? 1.0 : 0.5 - 0.5 * std::cos(M_PI * x);
    };
    const double a = 2.9 * (t < 3.5 ? ramp((t - 0.5) / 1.5) : 1.0 - ramp((t - 3.5) / 1.5));
    sim::ConfigVector q = giant.neutral();
    const Eigen::Quaterniond r(sim::expSo3(sim::Vec3(0, -a, 0)));
    for (const char* j : {"l_shoulder", "r_shoulder"})
      q.segment<4>(giant.idx_q[*giant.findJoint(j)]) << r.x(), r.y(), r.z(), r.w();
    sim::forwardKinematics(giant, gd, q);
    return sim::framePlacement(giant, gd, *giant.findFrame(hand)).p;
  };
  const sim::Vec3 g0 = giantHand(0.0);
  ReachWindow w;
  for (int k = 0; k <= 7000; ++k) {
    const double t = k * 1e-3;
    const bool out = (hand0 + giantHand(t) - g0 - s0).norm() > reach;
    if (out && w.out_s < 0.0) w.out_s = t;
    if (out) w.back_s = t + 1e-3;
  }
  return w;
}

TEST(HcScenario, RetargetFlagsTheDwarfsHandsNotItsFeetAndClears) {
  auto scene = loadSceneFile(scenePath("retarget.yaml"));
  ASSERT_TRUE(scene) << scene.error().message;
  auto r = runRetarget(*scene, -1.0);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(verdictRetarget(*r).ok) << verdictRetarget(*r).why;
  for (const PointResult& p : r->points) {
    if (p.name.find("hand") != std::string::npos) {
      const ReachWindow w = retargetReach(scene->model_scale, 1.3, p.name.c_str(),
                                          p.name[0] == 'l' ? "l_shoulder" : "r_shoulder",
                                          scene->infeasibility.position_tolerance_m);
      ASSERT_GT(w.out_s, 0.5);   // the geometry: out after the giant starts ...
      ASSERT_LT(w.back_s, 5.0);  // ... back before his arms are down
      ASSERT_FALSE(p.flags.empty()) << p.name;
      ASSERT_EQ(p.flags.size(), 1u) << p.name;  // one flag, up while out of reach
      const FlagEvent& f = p.flags[0];
      EXPECT_FALSE(f.displaced) << p.name;  // its own target: infeasible
      // lag is not infeasibility: the flag rises once the target is out of reach,
      // and its condition began no earlier than a hand's lag (~50 ms at the
      // target's speed then) before the target crossed the edge
      EXPECT_GT(f.raised_s, w.out_s) << p.name;
      EXPECT_GT(f.since_s, w.out_s - 0.05) << p.name;
      // it clears within 0.5 s of the target coming back within reach, not long before
      EXPECT_LE(f.cleared_s, w.back_s + 0.5) << p.name;
      EXPECT_GE(f.cleared_s, w.back_s - 0.25) << p.name;
      EXPECT_TRUE(p.feasible);
    } else {
      EXPECT_TRUE(p.flags.empty()) << p.name;
      EXPECT_LT(p.pos_err_m, 0.02) << p.name;
    }
  }
  const nlohmann::json j = toJson(*r, true);
  EXPECT_TRUE(j["control_points"][0]["flags"][0].contains("raised_s"));
  EXPECT_EQ(j["control_points"][0]["flags"][0]["cause"], "infeasible");
  // the baseline: without the lag allowance (the rule before) the hands' error
  // counts from the moment it passes the tolerance, while they still follow a
  // target within reach, and the flag stays up long after the target is back
  Scene old = *scene;
  old.infeasibility.lag_time_factor = 0.0;
  auto b = runRetarget(old, -1.0);
  ASSERT_TRUE(b) << b.error().message;
  for (const PointResult& p : b->points) {
    if (p.name.find("hand") == std::string::npos) continue;
    ASSERT_FALSE(p.flags.empty()) << p.name;
    const ReachWindow w = retargetReach(scene->model_scale, 1.3, p.name.c_str(),
                                        p.name[0] == 'l' ? "l_shoulder" : "r_shoulder",
                                        old.infeasibility.position_tolerance_m);
    EXPECT_LT(p.flags[0].since_s, w.out_s - 0.05) << p.name;
    EXPECT_GT(p.flags.back().cleared_s, w.back_s + 0.5) << p.name;
  }
  // the verdict fails when the claim does not hold: the same run, cut before the
  // giant's hands come down, leaves the flags up
  auto cut = runRetarget(*scene, 3.0);
  ASSERT_TRUE(cut);
  EXPECT_FALSE(verdictRetarget(*cut).ok);
}

TEST(HcScenario, OutOfReachNamesTheLeftHandNotThePelvis) {
  auto scene = loadSceneFile(scenePath("out-of-reach.yaml"));
  ASSERT_TRUE(scene) << scene.error().message;
  auto r = runScene(*scene, -1.0);
  ASSERT_TRUE(r) << r.error().message;
  for (const PointResult& p : r->points) {
    if (p.name == "l_hand") {
      ASSERT_FALSE(p.flags.empty());
      EXPECT_FALSE(p.feasible);
      EXPECT_FALSE(p.displaced);
      for (const FlagEvent& f : p.flags) EXPECT_FALSE(f.displaced);
      continue;
    }
    // the others: feasible, or displaced by the left hand; never infeasible
    for (const FlagEvent& f : p.flags) {
      EXPECT_TRUE(f.displaced) << p.name << " flagged infeasible at " << f.raised_s;
      EXPECT_EQ(f.by, "l_hand") << p.name;
    }
    if (!p.feasible) {
      EXPECT_TRUE(p.displaced) << p.name;
      EXPECT_EQ(p.displaced_by, "l_hand") << p.name;
    }
    if (p.name == "pelvis") {  // dragged well off its target, and flagged for it
      EXPECT_GT(p.pos_err_m, 2 * scene->infeasibility.position_tolerance_m);
      EXPECT_TRUE(p.displaced);
    }
  }
  // the verdict names the left hand as the infeasible one, the pelvis as displaced
  const Verdict v = verdictReach(*r);
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.why.find("infeasible: l_hand"), std::string::npos) << v.why;
  EXPECT_EQ(v.why.find("infeasible: pelvis"), std::string::npos) << v.why;
  EXPECT_NE(v.why.find("displaced by it: pelvis"), std::string::npos) << v.why;
  // and the JSON says it per point
  const nlohmann::json j = toJson(*r, true);
  for (const auto& p : j["control_points"]) {
    if (p["name"] == "l_hand") {
      EXPECT_EQ(p["status"], "infeasible");
    }
    if (p["name"] == "pelvis") {
      EXPECT_EQ(p["status"], "displaced");
      EXPECT_EQ(p["displaced_by"], "l_hand");
      ASSERT_FALSE(p["flags"].empty());
      EXPECT_EQ(p["flags"][0]["cause"], "displaced");
      EXPECT_EQ(p["flags"][0]["by"], "l_hand");
      EXPECT_TRUE(p["flags"][0].contains("since_s"));
    }
  }
}

// A scene of one point (the right hand) for the verdict tests; `tail` adds keys.
Scene oneHand(const std::string& target, const std::string& tail) {
  const std::string yaml =
      "duration: 0.3\n"
      "model: {file: humanoid.urdf}\n"
      "controller: {max_target_jump_m: 0.01}\n"
      "control_points:\n"
      "  - name: r_hand\n"
      "    frame: r_hand\n"
      "    stiffness: {linear: 400, angular: 20}\n"
      "    damping: {linear: 40, angular: 2}\n" +
      target + tail;
  auto s = loadSceneString(yaml, "hand.yaml");
  EXPECT_TRUE(s) << s.error().message;
  return s ? *s : Scene{};
}

TEST(HcScenarioVerdict, RefusedTargetsFailIt) {
  // a waypoint 5 cm away 1 ms after the first: a jump beyond max_target_jump_m, so
  // every later target is refused and the hand holds the first one, "feasible"
  const Scene scene = oneHand(
      "    target: {waypoints: [{t: 0.1, position: [0, 0, 0]}, {t: 0.101, position: [0.05, 0, "
      "0]}]}\n",
      "");
  auto r = runScene(scene, -1.0);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_GT(r->refused_targets, 0u);
  EXPECT_TRUE(r->points[0].feasible);
  const Verdict v = verdictReach(*r);
  EXPECT_FALSE(v.ok) << v.why;
  EXPECT_NE(v.why.find("the controller refused"), std::string::npos) << v.why;
  EXPECT_NE(v.why.find("r_hand at t = 0.1"), std::string::npos) << v.why;
  EXPECT_EQ(toJson(*r, false)["refused_targets"].get<std::uint64_t>(), r->refused_targets);
  EXPECT_NE(r->controller_faults.find("target_jump"), std::string::npos) << r->controller_faults;
}

TEST(HcScenarioVerdict, NoStepOrNoArrivalFailsIt) {
  RunResult r;
  r.points.push_back(PointResult{"r_hand", 0.0, 0.0, true, {}, {}, false, {}});
  r.position_tolerance_m = 0.02;
  r.rotation_tolerance_rad = 0.1;
  r.step.steps = 0;  // a run that did nothing
  EXPECT_FALSE(verdictReach(r).ok);
  EXPECT_NE(verdictReach(r).why.find("no step ran"), std::string::npos);
  EXPECT_FALSE(verdictRetarget(r).ok);
  r.step.steps = 100;
  EXPECT_TRUE(verdictReach(r).ok) << verdictReach(r).why;
  r.points[0].pos_err_m = 65.5;  // diverged but not (yet) flagged by the monitor
  EXPECT_FALSE(verdictReach(r).ok);
  EXPECT_NE(verdictReach(r).why.find("r_hand ends 65.5 m"), std::string::npos)
      << verdictReach(r).why;
  r.points[0].pos_err_m = std::numeric_limits<double>::infinity();
  EXPECT_NE(verdictReach(r).why.find("not finite"), std::string::npos) << verdictReach(r).why;
  r.points[0].pos_err_m = 0.0;
  // the controller's latch: a step that did nothing (a failed solve) fails it; an
  // LCP that fell back to Lemke does not
  r.controller_fault_bits = std::uint64_t{1} << control::kFaultLcpNotConverged;
  EXPECT_TRUE(verdictReach(r).ok) << verdictReach(r).why;
  r.controller_fault_bits |= std::uint64_t{1} << control::kFaultSolve;
  r.controller_faults = "solve x1 (first at step 3)";
  EXPECT_FALSE(verdictReach(r).ok);
  EXPECT_NE(verdictReach(r).why.find("latched faults: solve x1"), std::string::npos)
      << verdictReach(r).why;
  EXPECT_FALSE(verdictRetarget(r).ok);
  // and a run refused before it starts: less than one step
  auto none = runScene(oneHand("", ""), 1e-300);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, StatusCode::kInvalidArgument);
  EXPECT_NE(none.error().message.find("--duration = 1e-300 s"), std::string::npos)
      << none.error().message;
  auto passivity = runPassivity(1e-300);
  ASSERT_FALSE(passivity);
  EXPECT_EQ(passivity.error().code, StatusCode::kInvalidArgument);
}

TEST(HcScenario, CsvHasAHeaderAndOneLinePerSample) {
  Series s;
  s.columns = {"t_s", "a"};
  s.rows = {{0.0, 1.5}, {0.01, -2.0}};
  EXPECT_EQ(toCsv(s), "t_s,a\n0,1.5\n0.01,-2\n");
}

// The built program, end to end.
std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(HcScenarioProgram, PassivityJsonAndCsvAndExitCodes) {
  auto tmp = app::TempDir::create("hc-scenario-test-");
  ASSERT_TRUE(tmp);
  const std::string csv = tmp->file("e.csv");
  test::ProgramRun run =
      test::runProgram(HC_SCENARIO_EXE, {"passivity", "--duration", "4", "--json", "--csv", csv});
  EXPECT_TRUE(run.result.success()) << run.result.describe() << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_TRUE(j["cases"]["projected_internal_tank"]["passive"].get<bool>());
  EXPECT_FALSE(j["cases"]["projected_internal"]["why"].get<std::string>().empty());
  EXPECT_TRUE(j["verdict"]["ok"].get<bool>());
  EXPECT_FALSE(j["cases"]["projected_internal"]["passive"].get<bool>());
  const std::string c = slurp(csv);
  EXPECT_EQ(c.rfind("t_s,non_prioritized_j,", 0), 0u) << c.substr(0, 80);

  // a bad scene: exit 2, the message names the file, the line and the field
  const std::string bad = tmp->file("bad.yaml");
  ASSERT_TRUE(app::writeFile(bad,
                             "model:\n  file: humanoid.urdf\ncontrol_points:\n"
                             "  - name: h\n    frame: r_hand\n"
                             "    stiffness: {linear: -3, angular: 1}\n"
                             "    damping: {linear: 1, angular: 1}\n"));
  run = test::runProgram(HC_SCENARIO_EXE, {"reach", "--scene", bad});
  EXPECT_TRUE(run.result.exited);
  EXPECT_EQ(run.result.exit_code, 2);
  EXPECT_NE(run.err.find("bad.yaml:6"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("control_points[0].stiffness.linear"), std::string::npos) << run.err;
  run = test::runProgram(HC_SCENARIO_EXE, {"reach", "--duration", "0"});
  EXPECT_EQ(run.result.exit_code, 2);
  EXPECT_NE(run.err.find("--duration"), std::string::npos) << run.err;
}

// Fig. 9: the hand stops on the table; the JSON has the fields. The
// baseline: the same scene without its environment lets the hand through.
TEST(HcScenario, TableStopsTheHandOnTheSurface) {
  auto scene = loadSceneFile(scenePath("table.yaml"));
  ASSERT_TRUE(scene) << scene.error().message;
  auto r = runTable(*scene, -1.0);
  ASSERT_TRUE(r) << r.error().message;
  const nlohmann::json j = toJson(*r);
  for (const char* key : {"table_height_m", "hand", "target_min_height_m", "step_us"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_TRUE(j["hand"].contains("min_clearance_m"));
  EXPECT_TRUE(j["hand"].contains("max_penetration_m"));
  for (const char* key : {"p50", "p99", "max"}) EXPECT_TRUE(j["step_us"].contains(key)) << key;
  EXPECT_LE(r->max_penetration_m, 1e-3);
  EXPECT_LE(r->min_clearance_m, 1e-3) << "the hand reached the table";
  EXPECT_LE(r->target_min_height_m, r->table_height_m - 0.09);
  EXPECT_GT(r->max_contact_rows, 0);
  const Verdict v = verdictTable(*r);
  EXPECT_TRUE(v.ok) << v.why;
  // the series: t, hand, target, table; the hand never below the table line by 1 mm
  ASSERT_EQ(r->series.columns.size(), 6u);
  for (const auto& row : r->series.rows) EXPECT_GE(row[1], row[3] - 1e-3) << "t = " << row[0];

  // the baseline: the table kept (runTable measures against it) but in a group
  // the skin never meets, so no contact rows
  Scene bare = *scene;
  bare.controller.contacts.environment[0].group = 4;
  bare.controller.contacts.environment[0].mask = 4;  // never meets the skin (group 1)
  auto through = runTable(bare, -1.0);
  ASSERT_TRUE(through) << through.error().message;
  EXPECT_GT(through->max_penetration_m, 0.05) << "without contact rows the hand goes through";
  EXPECT_FALSE(verdictTable(*through).ok);
}

// Fig. 8: the double contact touches both bars at once, the self-collision the
// chest; both within 1 mm.
TEST(HcScenario, CollisionHoldsTheDoubleContactAndTheSelfCollision) {
  auto r = runCollision(2.0);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->cases.size(), 2u);
  const nlohmann::json j = toJson(*r);
  for (const char* name : {"double_contact", "self_collision"}) {
    ASSERT_TRUE(j["cases"].contains(name)) << name;
    for (const char* key : {"max_penetration_m", "contact_rows", "pairs_seen", "lcp"}) {
      EXPECT_TRUE(j["cases"][name].contains(key)) << name << "." << key;
    }
  }
  EXPECT_EQ(r->cases[0].max_objects_touched, 2);
  for (const CollisionCase& c : r->cases) {
    EXPECT_LE(c.max_penetration_m, 1e-3) << c.name;
    EXPECT_EQ(c.lcp_failures, 0u) << c.name;
    EXPECT_GT(c.max_contact_rows, 0) << c.name;
  }
  const Verdict v = verdictCollision(*r);
  EXPECT_TRUE(v.ok) << v.why;
  // the verdict can fail: a case that went in is refused
  CollisionResult deep = *r;
  deep.cases[1].max_penetration_m = 0.01;
  EXPECT_FALSE(verdictCollision(deep).ok);
  deep = *r;
  deep.cases[0].max_objects_touched = 1;
  EXPECT_FALSE(verdictCollision(deep).ok);
}

TEST(HcScenarioProgram, TableAndCollisionJsonAndExitCodes) {
  auto run = test::runProgram(HC_SCENARIO_EXE, {"table", "--json"});
  ASSERT_TRUE(run.result.success()) << run.result.describe() << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_TRUE(j["verdict"]["ok"].get<bool>());
  run = test::runProgram(HC_SCENARIO_EXE, {"collision", "--duration", "1", "--json"});
  ASSERT_TRUE(run.result.success()) << run.result.describe() << run.err;
  EXPECT_TRUE(nlohmann::json::parse(run.out)["verdict"]["ok"].get<bool>());
  run = test::runProgram(HC_SCENARIO_EXE, {"collision", "--scene", scenePath("table.yaml")});
  EXPECT_EQ(run.result.exit_code, 2) << run.err;
  // a scene without a table is refused by `table`, naming what it needs
  run = test::runProgram(HC_SCENARIO_EXE, {"table", "--scene", scenePath("reach.yaml")});
  EXPECT_EQ(run.result.exit_code, 2);
  EXPECT_NE(run.err.find("object 'table'"), std::string::npos) << run.err;
}

// Fig. 7: with the guides the drill's axis is held (rms ≤ 0.5°, ≥ 10× better
// than free) and the spotlight follows the tip; the observer stays above its
// bound in both cases. The free case is the baseline: the same operator, the
// scene's guides left out.
TEST(HcScenario, DrillGuidesTheAxisAndTheSpotlight) {
  auto scene = loadSceneFile(scenePath("drill.yaml"));
  ASSERT_TRUE(scene) << scene.error().message;
  ASSERT_EQ(scene->guides.size(), 2u);
  auto r = runDrill(*scene, -1.0, 1);
  ASSERT_TRUE(r) << r.error().message;
  const nlohmann::json j = toJson(*r);
  for (const char* c : {"free", "guided"}) {
    ASSERT_TRUE(j["cases"].contains(c)) << c;
    for (const char* key : {"angle_err_deg", "off_axis_mm", "spot_err_deg"}) {
      EXPECT_TRUE(j["cases"][c][key].contains("rms")) << c << "." << key;
      EXPECT_TRUE(j["cases"][c][key].contains("max")) << c << "." << key;
    }
    EXPECT_TRUE(j["cases"][c].contains("min_energy_j")) << c;
    EXPECT_TRUE(j["cases"][c]["step_us"].contains("p50")) << c;
    EXPECT_TRUE(j["cases"][c]["step_us"].contains("p99")) << c;
  }
  const DrillCase& f = r->free;
  const DrillCase& g = r->guided;
  EXPECT_LE(g.angle_err_deg.rms, 0.5);
  EXPECT_GE(f.angle_err_deg.rms, 10.0 * g.angle_err_deg.rms);
  EXPECT_GT(f.angle_err_deg.rms, 2.0) << "the operator's wobble reaches the free drill";
  EXPECT_LT(g.off_axis_mm.rms, 0.5 * f.off_axis_mm.rms);
  EXPECT_LT(g.spot_err_deg.rms, 0.2 * f.spot_err_deg.rms);
  for (const DrillCase* c : {&f, &g}) {
    EXPECT_GE(c->min_energy_j, c->bound_j) << c->name;
    EXPECT_EQ(c->refused_targets, 0u) << c->name << ": " << c->first_refusal;
    EXPECT_TRUE(c->controller_faults.empty()) << c->name << ": " << c->controller_faults;
  }
  EXPECT_GE(g.min_tank_j, 0.0);
  const Verdict v = verdictDrill(*r);
  EXPECT_TRUE(v.ok) << v.why;
  // the verdict can fail
  DrillResult worse = *r;
  worse.guided.angle_err_deg.rms = 0.6;
  EXPECT_FALSE(verdictDrill(worse).ok);
  worse = *r;
  worse.free.angle_err_deg.rms = 5.0 * r->guided.angle_err_deg.rms;
  EXPECT_FALSE(verdictDrill(worse).ok);
  worse = *r;
  worse.guided.min_energy_j = worse.guided.bound_j - 1e-3;
  EXPECT_FALSE(verdictDrill(worse).ok);
  // the series: t, then per case angle, spot and off-axis
  ASSERT_EQ(r->series.columns.size(), 7u);
  EXPECT_GT(r->series.rows.size(), 700u);
}

// The operator of `drill`: seeded (the same seed, the same hands), its noise of
// the documented size, and its twists the derivatives of its poses (checked by a
// central difference 100 times wider than the one inside).
TEST(HcScenario, DrillOperatorIsSeededSizedAndConsistent) {
  sim::Se3 right0, left0;
  right0.p = {0.3, -0.19, 0.13};
  left0.p = {0.3, 0.19, 0.13};
  const sim::Vec3 axis = sim::Vec3::UnitX();
  DrillMotionConfig c;
  const DrillMotion a(c, right0, left0, axis, axis, sim::Vec3::UnitY());
  const DrillMotion b(c, right0, left0, axis, axis, sim::Vec3::UnitY());
  c.seed = 2;
  const DrillMotion other(c, right0, left0, axis, axis, sim::Vec3::UnitY());
  EXPECT_EQ((a.right(1.234).pose.p - b.right(1.234).pose.p).norm(), 0.0);
  EXPECT_GT((a.right(1.234).pose.p - other.right(1.234).pose.p).norm(), 1e-5);
  // 200 s sampled at 1 kHz: the lateral position noise (y, off the axis) has the
  // rms of drift and tremor together; the intended drill stays on the axis
  double sum_sq = 0.0, on_axis = 0.0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double t = 1e-3 * k;
    const control::Target tg = a.right(t), in = a.intendedRight(t);
    const double y = tg.pose.p.y() - in.pose.p.y();
    sum_sq += y * y;
    const sim::Vec3 rel = in.pose.p - right0.p;
    on_axis = std::max(on_axis, (rel - axis * axis.dot(rel)).norm());
  }
  const double rms = std::sqrt(sum_sq / n);
  const double want = std::hypot(c.drift_m, c.tremor_m);
  EXPECT_NEAR(rms, want, 0.2 * want) << "rms " << rms << " m";
  EXPECT_LT(on_axis, 1e-12);
  // twists against a wider central difference
  for (const double t : {0.3, 2.7, 5.1}) {
    for (int hand = 0; hand < 2; ++hand) {
      auto pose = [&](double s) { return hand == 0 ? a.right(s).pose : a.left(s).pose; };
      const control::Target tg = hand == 0 ? a.right(t) : a.left(t);
      const double h = 1e-3;
      const sim::Se3 p0 = pose(t - h), p1 = pose(t + h);
      EXPECT_NEAR((tg.twist.head<3>() - (p1.p - p0.p) / (2 * h)).norm(), 0.0, 1e-3) << t;
      EXPECT_NEAR((tg.twist.tail<3>() - sim::logSo3(p1.R * p0.R.transpose()) / (2 * h)).norm(), 0.0,
                  2e-2)
          << t;
    }
  }
}

// A scene's guides act in every scene run, not only in `drill`: the drill's
// scene with the right hand's target moved 5 cm forward and 4 cm up. With its
// axis guide the hand goes forward along the axis and stays on it; without
// (the baseline) it follows the target up.
TEST(HcScenario, SceneGuidesActInEveryRun) {
  std::string text = app::readFile(scenePath("drill.yaml")).value();
  const std::string hand =
      "  - name: r_hand             # the drill (its targets: the scenario's operator)\n"
      "    frame: r_hand\n"
      "    stiffness: {linear: 1000, angular: 100}\n"
      "    damping: {linear: 50, angular: 5}\n";
  const auto at = text.find(hand);
  ASSERT_NE(at, std::string::npos) << "drill.yaml's r_hand entry changed";
  text.insert(at + hand.size(),
              "    target:\n"
              "      waypoints:\n"
              "        - {t: 0.5, position: [0.0, 0.0, 0.0]}\n"
              "        - {t: 2.0, position: [0.05, 0.0, 0.04]}\n");
  auto guided = loadSceneString(text, "drill+target");
  ASSERT_TRUE(guided) << guided.error().message;
  Scene free = *guided;
  free.guides.clear();
  auto rg = runScene(*guided, 3.0);
  auto rf = runScene(free, 3.0);
  ASSERT_TRUE(rg) << rg.error().message;
  ASSERT_TRUE(rf) << rf.error().message;
  // where r_hand ended (it started at x 0.308339, z 0.1294: drill.yaml): guided,
  // 5 cm forward on the axis (z unchanged); free, 4 cm up as well
  std::size_t h = 0;
  for (; h < rg->points.size() && rg->points[h].name != "r_hand"; ++h) {
  }
  ASSERT_LT(h, rg->points.size());
  EXPECT_NEAR(rg->points[h].position_m[0], 0.308339 + 0.05, 5e-3);
  EXPECT_NEAR(rg->points[h].position_m[2], 0.1294, 2e-3);
  EXPECT_NEAR(rf->points[h].position_m[2], 0.1294 + 0.04, 5e-3);
}

TEST(HcScenarioProgram, DrillJsonAndASceneWithoutGuides) {
  auto run = test::runProgram(HC_SCENARIO_EXE, {"drill", "--duration", "3", "--json"});
  ASSERT_TRUE(run.result.success()) << run.result.describe() << run.err;
  const auto j = nlohmann::json::parse(run.out);
  EXPECT_TRUE(j["verdict"]["ok"].get<bool>()) << j["verdict"]["why"];
  run = test::runProgram(HC_SCENARIO_EXE, {"drill", "--scene", scenePath("reach.yaml")});
  EXPECT_EQ(run.result.exit_code, 2);
  EXPECT_NE(run.err.find("axis guide on r_hand"), std::string::npos) << run.err;
}

}  // namespace
}  // namespace hc::scenario
