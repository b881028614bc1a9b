// Tests of the coupling scene (apps/common/include/hc/app/couple_scene.hpp,
// apps/hc_couple/SCENE.md): the shipped scenes/couple.yaml is hc-couple's
// hard-wired set-up and fits the humanoid; every key lands in its field (the
// guides' too); bad files name the file, the line and the field; the springs are
// checked against the loop's period; the start posture goes through
// control::applyJointValues.

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "hc/app/couple_scene.hpp"
#include "hc/control/controller.hpp"
#include "hc/guides/guide_config.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::app {
namespace {

const std::string kScenesDir = HC_COUPLE_SCENES_DIR;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::string errorOf(const std::string& yaml) {
  Expected<CoupleScene> s = loadCoupleSceneString(yaml, "c.yaml");
  EXPECT_FALSE(s) << "loaded, expected an error:\n" << yaml;
  if (s) return {};
  EXPECT_EQ(s.error().code, StatusCode::kInvalidArgument) << s.error().message;
  return s.error().message;
}

void expectError(const std::string& yaml, int line, const std::string& field,
                 const std::string& what) {
  const std::string msg = errorOf(yaml);
  const std::string where = "c.yaml:" + std::to_string(line) + ": ";
  EXPECT_TRUE(contains(msg, where)) << "want '" << where << "' in: " << msg;
  EXPECT_TRUE(contains(msg, field)) << "want '" << field << "' in: " << msg;
  EXPECT_TRUE(contains(msg, what)) << "want '" << what << "' in: " << msg;
}

// A valid minimal coupling scene: 8 lines.
const std::string kMinimal =
    "model:\n"                                     // 1
    "  file: humanoid.urdf\n"                      // 2
    "control_points:\n"                            // 3
    "  - name: r_hand\n"                           // 4
    "    frame: r_hand\n"                          // 5
    "    stiffness: {linear: 600, angular: 10}\n"  // 6
    "    damping: {linear: 30, angular: 1}\n"      // 7
    "hand: r_hand\n";                              // 8

TEST(CoupleScene, TheShippedSceneIsHcCouplesSetUp) {
  Expected<CoupleScene> s = loadCoupleSceneFile(kScenesDir + "/couple.yaml");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->name, "couple");
  Expected<std::string> humanoid = sim::modelPath(sim::kHumanoidUrdf);
  ASSERT_TRUE(humanoid) << humanoid.error().message;
  EXPECT_EQ(s->model.file, *humanoid);
  EXPECT_EQ(s->model.scale, 1.0);
  EXPECT_TRUE(s->model.free_floating);
  EXPECT_FALSE(s->dynamics.gravity);
  // apps/hc_couple/couple.cpp: the hand, pelvis and feet, the left hand
  std::vector<control::ControlPointConfig> want = {
      control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1)};
  for (const char* f : {"pelvis", "l_foot", "r_foot"}) {
    want.push_back(control::ControlPointConfig::diagonal(f, f, 3000, 300, 300, 30));
  }
  want.push_back(control::ControlPointConfig::diagonal("l_hand", "l_hand", 100, 10, 5, 0.5));
  ASSERT_EQ(s->controller.points.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    const control::ControlPointConfig& p = s->controller.points[i];
    EXPECT_EQ(p.name, want[i].name);
    EXPECT_EQ(p.frame, want[i].frame);
    EXPECT_EQ(p.stiffness, want[i].stiffness) << p.name;
    EXPECT_EQ(p.damping, want[i].damping) << p.name;
  }
  EXPECT_EQ(s->hand_point, "r_hand");
  EXPECT_EQ(s->feedback_gain, 1.0);
  EXPECT_EQ(s->max_operator_speed_m_s, 2.0);
  EXPECT_EQ(s->max_operator_rate_rad_s, 20.0);
  const control::ControllerConfig defaults;
  EXPECT_EQ(s->controller.integrator, defaults.integrator);
  EXPECT_TRUE(s->controller.joint_limits);

  // it fits the humanoid, at the loop's rates
  Expected<sim::Model> m = sim::loadHumanoid(s->model.scale);
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_TRUE(sim::DynamicsModel::create(*m, s->dynamics));
  Expected<control::ControllerModel> cm = control::ControllerModel::create(*m, s->controller);
  EXPECT_TRUE(cm) << cm.error().message;
  for (double rate : {100.0, 900.0, 1000.0, 4000.0}) {
    EXPECT_TRUE(checkCoupleSceneRate(*s, rate)) << rate;
  }
  // the elbow bent as the operator's, the rest neutral
  Expected<sim::ConfigVector> q = coupleStartConfiguration(*s, *m);
  ASSERT_TRUE(q) << q.error().message;
  sim::ConfigVector expected = m->neutral();
  expected[m->idx_q[*m->findJoint("r_elbow")]] = 1.0;
  EXPECT_EQ(*q, expected);
}

TEST(CoupleScene, EveryKeyLandsInItsField) {
  Expected<CoupleScene> s = loadCoupleSceneString(
      "name: giant-pull\n"
      "description: a test\n"
      "model: {file: humanoid.urdf, scale: 1.3, free_floating: false}\n"
      "dynamics: {gravity: true, revolute: 3}\n"
      "controller: {integrator: rkmk2, joint_limits: false, limit_margin: 0.01,\n"
      "             lcp: {max_iterations: 20}}\n"
      "control_points:\n"
      "  - {name: a, frame: l_hand, stiffness: {linear: 100, angular: 5},\n"
      "     damping: {linear: 10, angular: 0.5}}\n"
      "  - {name: b, frame: r_hand, stiffness: {diagonal: [1, 2, 3, 4, 5, 6]},\n"
      "     damping: {diagonal: [1, 1, 1, 1, 1, 1]}}\n"
      "hand: b\n"
      "initial: {r_elbow: 0.5, l_elbow: [0.25]}\n"
      "coupling: {feedback_gain: 0.25, max_operator_speed_m_s: 1.5,\n"
      "           max_operator_rate_rad_s: 10}\n",
      "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->source, "c.yaml");
  EXPECT_EQ(s->name, "giant-pull");
  EXPECT_EQ(s->description, "a test");
  EXPECT_EQ(s->model.scale, 1.3);
  EXPECT_FALSE(s->model.free_floating);
  EXPECT_TRUE(s->dynamics.gravity);
  EXPECT_EQ(s->dynamics.revolute_nm_s_per_rad, 3.0);
  EXPECT_EQ(s->controller.integrator, sim::IntegratorKind::kRkmk2);
  EXPECT_FALSE(s->controller.joint_limits);
  EXPECT_EQ(s->controller.limit_margin, 0.01);
  EXPECT_EQ(s->controller.lcp.max_iterations, 20);
  ASSERT_EQ(s->controller.points.size(), 2u);
  EXPECT_EQ(s->controller.points[1].stiffness(2, 2), 3.0);
  EXPECT_EQ(s->hand_point, "b");
  ASSERT_EQ(s->initial_q.size(), 2u);
  EXPECT_EQ(s->initial_q[1].joint, "l_elbow");
  EXPECT_EQ(s->initial_q[1].q, std::vector<double>{0.25});
  EXPECT_EQ(s->feedback_gain, 0.25);
  EXPECT_EQ(s->max_operator_speed_m_s, 1.5);
  EXPECT_EQ(s->max_operator_rate_rad_s, 10.0);
  ASSERT_EQ(s->stiffness_lines.size(), 2u);
  EXPECT_EQ(s->stiffness_lines[0], 8);
  EXPECT_EQ(s->stiffness_lines[1], 10);
  // defaults
  Expected<CoupleScene> d = loadCoupleSceneString(kMinimal, "c.yaml");
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->name, "c");
  EXPECT_EQ(d->feedback_gain, 1.0);
  EXPECT_EQ(d->max_operator_speed_m_s, 2.0);
  EXPECT_EQ(d->max_operator_rate_rad_s, 20.0);
  EXPECT_TRUE(d->initial_q.empty());
}

TEST(CoupleScene, GuidesAreParsedWithTheSharedSchema) {
  // the drill on an axis in the right hand, the spotlight in the left hand aimed at
  // the drill's tip (12 cm along the right hand's x)
  const std::string yaml =
      "model: {file: humanoid.urdf}\n"                                              // 1
      "control_points:\n"                                                           // 2
      "  - {name: r_hand, frame: r_hand, stiffness: {linear: 600, angular: 10},\n"  // 3
      "     damping: {linear: 30, angular: 1}}\n"                                   // 4
      "  - {name: l_hand, frame: l_hand, stiffness: {linear: 100, angular: 5},\n"   // 5
      "     damping: {linear: 10, angular: 0.5}}\n"                                 // 6
      "hand: r_hand\n"                                                              // 7
      "guides:\n"                                                                   // 8
      "  - {name: drill, type: axis, point: r_hand, origin: [0.45, -0.2, 0.95],\n"  // 9
      "     direction: [0, 0, -1], engage_at_s: 1, ramp_s: 0.5}\n"                  // 10
      "  - {name: spotlight, type: point_at, point: l_hand, aim_at: r_hand,\n"      // 11
      "     aim_offset: [0.12, 0, 0]}\n";                                           // 12
  Expected<CoupleScene> s = loadCoupleSceneString(yaml, "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->guides.size(), 2u);
  EXPECT_EQ(s->guides[0].name, "drill");
  EXPECT_EQ(s->guides[0].type, guides::GuideType::kAxis);
  EXPECT_EQ(s->guides[0].origin, sim::Vec3(0.45, -0.2, 0.95));
  EXPECT_EQ(s->guides[0].engage_at_s, 1.0);
  EXPECT_EQ(s->guides[1].type, guides::GuideType::kPointAt);
  EXPECT_EQ(s->guides[1].aim_at, "r_hand");
  EXPECT_EQ(s->guides[1].aim_offset, sim::Vec3(0.12, 0, 0));
  Expected<CoupleScene> d = loadCoupleSceneString(kMinimal, "c.yaml");
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_TRUE(d->guides.empty());

  // the same errors as hc-scenario's scenes (tests/apps/scene_test.cpp has them all)
  std::string bad = yaml;
  bad.replace(bad.find("aim_at: r_hand"), 14, "aim_at: r_hnd");
  expectError(bad, 11, "guides[1].aim_at: ",
              "'r_hnd' is not a control point of this scene (control points: r_hand, l_hand)");
  bad = yaml;
  bad.replace(bad.find("direction: [0, 0, -1]"), 21, "direction: [0, 0, 0]");
  expectError(bad, 10, "guides[0].direction: ", "must be a non-zero vector");
  bad = yaml;
  bad.replace(bad.find("type: axis"), 10, "type: drill");
  expectError(bad, 9, "guides[0].type: ", "must be one of axis, plane, point_at, path, cone");
}

TEST(CoupleSceneErrors, NameTheLineAndTheField) {
  expectError(kMinimal + "controller: {dt: 0.002}\n", 9, "controller.dt",
              "the coupling loop steps the controller once per period of the device");
  expectError(kMinimal + "controller: {max_target_jump_m: 0.1}\n", 9,
              "controller.max_target_jump_m", "max_operator_speed_m_s");
  std::string yaml = kMinimal;
  yaml.replace(yaml.find("hand: r_hand"), 12, "hand: l_hand");
  expectError(yaml, 8, "hand",
              "'l_hand' is not a control point of this scene (control points: "
              "r_hand)");
  yaml = kMinimal;
  yaml.erase(yaml.find("hand: r_hand"));
  expectError(yaml, 1, "hand", "required but missing");
  expectError(kMinimal + "coupling: {feedback_gain: 1.5}\n", 9, "coupling.feedback_gain",
              "must be in [0, 1], got 1.5");
  expectError(kMinimal + "coupling: {max_operator_speed_m_s: 0}\n", 9,
              "coupling.max_operator_speed_m_s", "must be in [0.001, 100]");
  expectError(kMinimal + "coupling: {max_operator_rate_rad_s: 2000}\n", 9,
              "coupling.max_operator_rate_rad_s", "must be in [0.001, 1000]");
  expectError(kMinimal + "coupling: {gain: 1}\n", 9, "coupling.gain", "unknown key 'gain'");
  expectError(kMinimal + "duration: 5\n", 9, "duration", "unknown key 'duration'");
  yaml = kMinimal;
  yaml.replace(yaml.find("    damping"), 0, "    target: {hold: true}\n");
  expectError(yaml, 7, "control_points[0].target", "unknown key 'target'");
  yaml = kMinimal;
  yaml.replace(yaml.find("linear: 600"), 11, "linear: -600");
  expectError(yaml, 6, "control_points[0].stiffness.linear", "must be in (0, 1e+09]");
  expectError(kMinimal + "initial: {r_elbow: fast}\n", 9, "initial.r_elbow", "expected a number");
  expectError("model:\n  file: no-such-manikin.urdf\n", 2, "model.file",
              "'no-such-manikin.urdf' not found");
  std::string msg = errorOf("");
  EXPECT_TRUE(contains(msg, "c.yaml: the coupling scene is empty")) << msg;
  msg = errorOf(kMinimal + "---\n");
  EXPECT_TRUE(contains(msg, "c.yaml:9: a second YAML document: a coupling scene file holds one"))
      << msg;
  Expected<CoupleScene> f = loadCoupleSceneFile("/no/such/couple.yaml");
  ASSERT_FALSE(f);
  EXPECT_TRUE(contains(f.error().message, "coupling scene file: cannot read")) << f.error().message;
}

// device_port: every key in its field, the defaults without it, and each
// range and cross-field check named by line and field.
TEST(CoupleScene, TheDevicePortSection) {
  Expected<CoupleScene> s = loadCoupleSceneString(
      kMinimal +
          "device_port: {controller: tank, floor_j: 0.002, initial_j: 0.1, max_j: 0.5,\n"
          "              max_damping: 20, min_speed_rad_s: 0.05, delay_cycles: 2}\n",
      "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  const control::DevicePortConfig& c = s->device_port;
  EXPECT_EQ(c.controller, control::DevicePassivityMode::kTank);
  EXPECT_EQ(c.floor_j, 0.002);
  EXPECT_EQ(c.initial_j, 0.1);
  EXPECT_EQ(c.max_j, 0.5);
  EXPECT_EQ(c.max_damping, 20.0);
  EXPECT_EQ(c.min_speed_rad_s, 0.05);
  EXPECT_EQ(c.delay_cycles, 2u);
  Expected<CoupleScene> h =
      loadCoupleSceneString(kMinimal + "device_port: {controller: hannaford_ryu}\n", "c.yaml");
  ASSERT_TRUE(h) << h.error().message;
  EXPECT_EQ(h->device_port.controller, control::DevicePassivityMode::kHannafordRyu);
  Expected<CoupleScene> d = loadCoupleSceneString(kMinimal, "c.yaml");
  ASSERT_TRUE(d) << d.error().message;
  const control::DevicePortConfig def;
  EXPECT_EQ(d->device_port.controller, control::DevicePassivityMode::kOff);
  EXPECT_EQ(d->device_port.delay_cycles, def.delay_cycles);
  EXPECT_EQ(d->device_port.floor_j, def.floor_j);
}

TEST(CoupleScene, TheFeedbackMode) {
  Expected<CoupleScene> w =
      loadCoupleSceneString(kMinimal + "coupling: {feedback: wrench}\n", "c.yaml");
  ASSERT_TRUE(w) << w.error().message;
  EXPECT_TRUE(w->feedback_wrench);
  Expected<CoupleScene> f =
      loadCoupleSceneString(kMinimal + "coupling: {feedback: force}\n", "c.yaml");
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_FALSE(f->feedback_wrench);
  Expected<CoupleScene> d = loadCoupleSceneString(kMinimal, "c.yaml");
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_FALSE(d->feedback_wrench) << "the default is the force, as before";
  expectError(kMinimal + "coupling: {feedback: torque}\n", 9, "coupling.feedback",
              "must be one of force, wrench, got 'torque'");
}

TEST(CoupleSceneErrors, TheDevicePortSectionNamesTheLineAndTheField) {
  expectError(kMinimal + "device_port: {controller: passive}\n", 9, "device_port.controller",
              "must be one of off, hannaford_ryu, tank, got 'passive'");
  expectError(kMinimal + "device_port: {floor_j: -1}\n", 9, "device_port.floor_j",
              "must be in [0, 10]");
  expectError(kMinimal + "device_port: {max_damping: 0}\n", 9, "device_port.max_damping",
              "must be in (0, 10000]");
  expectError(kMinimal + "device_port: {min_speed_rad_s: 1000}\n", 9, "device_port.min_speed_rad_s",
              "must be in [0, 100]");
  expectError(kMinimal + "device_port: {delay_cycles: 5}\n", 9, "device_port.delay_cycles", "5");
  expectError(kMinimal + "device_port: {delay_cycles: 1.5}\n", 9, "device_port.delay_cycles", "");
  expectError(kMinimal + "device_port:\n  initial_j: 0.3\n  max_j: 0.1\n", 11, "device_port.max_j",
              "max_j (0.1 J) must be >= initial_j (0.3 J)");
  expectError(kMinimal + "device_port:\n  controller: tank\n  initial_j: 0.001\n", 11,
              "device_port.initial_j", "tank: initial_j (0.001 J) must be above floor_j");
  expectError(kMinimal + "device_port: {gain: 1}\n", 9, "device_port.gain", "unknown key 'gain'");
}

TEST(CoupleSceneErrors, SpringsFasterThanTheLoopAreNamed) {
  // λ = K / B = 600 / 0.3 = 2000 /s: fine at 4 kHz, diverging at 1 kHz
  std::string yaml = kMinimal;
  yaml.replace(yaml.find("damping: {linear: 30"), 20, "damping: {linear: 0.3");
  Expected<CoupleScene> s = loadCoupleSceneString(yaml, "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_TRUE(checkCoupleSceneRate(*s, 4000.0));
  auto bad = checkCoupleSceneRate(*s, 1000.0);
  ASSERT_FALSE(bad);
  EXPECT_TRUE(contains(bad.error().message, "c.yaml:6: control_points[0].stiffness: "))
      << bad.error().message;
  EXPECT_TRUE(contains(bad.error().message, "shorter than one period of the loop (0.001 s"))
      << bad.error().message;
  EXPECT_FALSE(checkCoupleSceneRate(*s, 0.0));
}

TEST(CoupleSceneErrors, StartPostureNamesTheJoint) {
  Expected<CoupleScene> s = loadCoupleSceneString(kMinimal + "initial: {r_elbw: 1.0}\n", "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  Expected<sim::Model> m = sim::loadHumanoid();
  ASSERT_TRUE(m) << m.error().message;
  Expected<sim::ConfigVector> q = coupleStartConfiguration(*s, *m);
  ASSERT_FALSE(q);
  EXPECT_TRUE(contains(q.error().message, "c.yaml: initial.r_elbw: no joint 'r_elbw'"))
      << q.error().message;
}

}  // namespace
}  // namespace hc::app
