// Tests of the hc-scenario scenes (apps/hc_scenario/scene.hpp, SCENES.md): the
// shipped example loads and fits the humanoid, every key maps onto the structs,
// every error names the source, the line and the field, and the initial
// configuration. (The targets' evaluation: tests/control/trajectory_test.cpp.)

#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "hc/app/file.hpp"
#include "hc/control/controller.hpp"
#include "hc/guides/guide_config.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"
#include "scene.hpp"

namespace hc::scenario {
namespace {

const std::string kScenesDir = HC_SCENARIO_SCENES_DIR;
const std::string kModelsDir = HC_SOURCE_MODELS_DIR;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

/// The error message of loading `yaml` (fails the test if it loads).
std::string errorOf(const std::string& yaml, const std::string& source = "test.yaml") {
  Expected<Scene> s = loadSceneString(yaml, source);
  EXPECT_FALSE(s) << "loaded, expected an error:\n" << yaml;
  if (s) return {};
  EXPECT_EQ(s.error().code, StatusCode::kInvalidArgument) << s.error().message;
  return s.error().message;
}

/// Checks the message has the source, ":<line>:", the field path and `what`.
void expectError(const std::string& yaml, int line, const std::string& path,
                 const std::string& what) {
  const std::string msg = errorOf(yaml);
  const std::string where = "test.yaml:" + std::to_string(line) + ": ";
  EXPECT_TRUE(contains(msg, where)) << "want '" << where << "' in: " << msg;
  EXPECT_TRUE(contains(msg, path + ": ")) << "want '" << path << "' in: " << msg;
  EXPECT_TRUE(contains(msg, what)) << "want '" << what << "' in: " << msg;
}

// A valid minimal scene: 7 lines, one control point.
const std::string kMinimal =
    "model:\n"                                     // 1
    "  file: humanoid.urdf\n"                      // 2
    "control_points:\n"                            // 3
    "  - name: r_hand\n"                           // 4
    "    frame: r_hand\n"                          // 5
    "    stiffness: {linear: 400, angular: 20}\n"  // 6
    "    damping: {linear: 40, angular: 2}\n";     // 7

sim::Model humanoid() {
  auto m = sim::loadHumanoid();
  EXPECT_TRUE(m) << m.error().message;
  return m ? std::move(*m) : sim::Model();
}

// ---- environment: ----

TEST(Scene, EnvironmentMapsOntoTheContactConfig) {
  const std::string yaml =
      kMinimal +
      "environment:\n"
      "  skin_margin: 0.004\n"
      "  self_collision: false\n"
      "  max_rows: 8\n"
      "  bias_fraction: 0.5\n"
      "  excluded_pairs: [[r_hand, table]]\n"
      "  objects:\n"
      "    - name: table\n"
      "      shape: {box: {size: [0.4, 0.2, 0.04]}}\n"
      "      position: [0.4, -0.2, 0.0]\n"
      "      rpy: [0.0, 0.0, 1.5707963267948966]\n"
      "      margin: 0.003\n"
      "      group: 4\n"
      "      mask: 1\n"
      "    - {name: ball, shape: {sphere: {radius: 0.05}}, position: [0, 0, 1],"
      " kinematic: true}\n"
      "    - {name: bar, shape: {capsule: {radius: 0.02, length: 0.3}},"
      " position: [0, 0, 1]}\n"
      "    - {name: can, shape: {cylinder: {radius: 0.03, length: 0.1}},"
      " position: [0, 0, 1]}\n"
      "    - name: wedge\n"
      "      shape: {hull: {points: [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0],"
      " [0, 0, 0.1]]}}\n"
      "      position: [0, 0, 1]\n";
  Expected<Scene> s = loadSceneString(yaml);
  ASSERT_TRUE(s) << s.error().message;
  const control::ContactConfig& c = s->controller.contacts;
  EXPECT_TRUE(c.enabled);
  EXPECT_DOUBLE_EQ(c.collision.skin_margin_m, 0.004);
  EXPECT_FALSE(c.collision.self_collision);
  EXPECT_EQ(c.max_rows, 8);
  EXPECT_DOUBLE_EQ(c.bias_fraction, 0.5);
  ASSERT_EQ(c.collision.excluded_pairs.size(), 1u);
  EXPECT_EQ(c.collision.excluded_pairs[0].second, "table");
  ASSERT_EQ(c.environment.size(), 5u);
  const contact::EnvironmentObject& t = c.environment[0];
  EXPECT_EQ(t.shape.kind, contact::ShapeKind::kBox);
  EXPECT_TRUE(t.shape.half_extents_m.isApprox(sim::Vec3(0.2, 0.1, 0.02)));  // size halved
  EXPECT_NEAR(t.pose.R(0, 1), -1.0, 1e-12);                                 // yaw pi/2: x -> y
  EXPECT_DOUBLE_EQ(t.margin_m, 0.003);
  EXPECT_EQ(t.group, 4u);
  EXPECT_EQ(t.mask, 1u);
  EXPECT_TRUE(c.environment[1].kinematic);
  EXPECT_EQ(c.environment[1].shape.kind, contact::ShapeKind::kSphere);
  EXPECT_EQ(c.environment[2].shape.kind, contact::ShapeKind::kCapsule);
  EXPECT_EQ(c.environment[3].shape.kind, contact::ShapeKind::kCylinder);
  EXPECT_EQ(c.environment[4].shape.kind, contact::ShapeKind::kHull);
  // and the controller takes it
  const sim::Model m = humanoid();
  auto cm = control::ControllerModel::create(m, s->controller);
  ASSERT_TRUE(cm) << cm.error().message;
  EXPECT_TRUE(cm->contactsEnabled());
  EXPECT_EQ(cm->findEnvironmentObject("wedge"), std::optional<std::size_t>(4));
}

TEST(SceneErrors, EnvironmentNamesLineAndField) {
  auto env = [](const std::string& object) {
    return kMinimal + "environment:\n  objects:\n    - " + object + "\n";  // line 10
  };
  expectError(env("{name: t, shape: {box: {size: [0.4, -0.2, 0.04]}}, position: [0, 0, 0]}"), 10,
              "environment.objects[0].shape.box.size[1]", "must be in (0, 1000]");
  expectError(env("{name: t, shape: {sphere: {radius: 0.1}, box: {size: [1, 1, 1]}},"
                  " position: [0, 0, 0]}"),
              10, "environment.objects[0].shape.sphere", "exactly one of");
  expectError(env("{name: t, shape: {cone: {radius: 1}}, position: [0, 0, 0]}"), 10,
              "environment.objects[0].shape.cone", "");
  expectError(env("{name: t, shape: {sphere: {radius: 0.1}}}"), 10,
              "environment.objects[0].position", "required but missing");
  expectError(env("{name: t, shape: {sphere: {radius: 0.1}}, position: [0, 0, 0], margin: -1}"), 10,
              "environment.objects[0].margin", "must be in [0, 0.1]");
  expectError(env("{name: 't t', shape: {sphere: {radius: 0.1}}, position: [0, 0, 0]}"), 10,
              "environment.objects[0].name", "not a name");
  expectError(env("{name: t, shape: {hull: {points: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}},"
                  " position: [0, 0, 0]}"),
              10, "environment.objects[0].shape.hull.points", "");
  expectError(kMinimal + "environment:\n  max_rows: 0\n", 9, "environment.max_rows", "");
  expectError(kMinimal + "environment:\n  bias_fraction: 0\n", 9, "environment.bias_fraction", "");
  expectError(kMinimal + "environment:\n  objectz: []\n", 9, "environment.objectz", "");
  expectError(kMinimal +
                  "environment:\n  objects:\n"
                  "    - {name: t, shape: {sphere: {radius: 0.1}}, position: [0, 0, 0]}\n"
                  "    - {name: t, shape: {sphere: {radius: 0.1}}, position: [0, 0, 1]}\n",
              11, "environment.objects[1].name", "used twice");
}

// ---- guides: ----

// kMinimal with a second control point: guides start on line 12, the first entry
// (written on one line) on 13, the second on 14.
const std::string kTwoPoints = kMinimal +
                               "  - name: l_hand\n"                           // 8
                               "    frame: l_hand\n"                          // 9
                               "    stiffness: {linear: 400, angular: 20}\n"  // 10
                               "    damping: {linear: 40, angular: 2}\n"      // 11
                               "guides:\n";                                   // 12

/// kTwoPoints with `entries`, one per line from line 13.
std::string withGuides(const std::vector<std::string>& entries) {
  std::string yaml = kTwoPoints;
  for (const std::string& e : entries) yaml += "  - " + e + "\n";
  return yaml;
}

// a valid axis guide on r_hand, to be spoiled one key at a time
const std::string kAxis =
    "{name: drill, type: axis, point: r_hand, origin: [0.4, -0.2, 0.9], "
    "direction: [0, 0, -1]";

TEST(Scene, GuidesMapOntoTheirConfigs) {
  const std::string yaml =
      "model: {file: humanoid.urdf}\n"
      "control_points:\n"
      "  - {name: r_hand, frame: r_hand, stiffness: {linear: 400, angular: 20},\n"
      "     damping: {linear: 40, angular: 2}}\n"
      "  - {name: l_hand, frame: l_hand, stiffness: {linear: 400, angular: 20},\n"
      "     damping: {linear: 40, angular: 2}}\n"
      "  - {name: pelvis, frame: pelvis, stiffness: {linear: 400, angular: 20},\n"
      "     damping: {linear: 40, angular: 2}}\n"
      "  - {name: l_foot, frame: l_foot, stiffness: {linear: 400, angular: 20},\n"
      "     damping: {linear: 40, angular: 2}}\n"
      "  - {name: r_foot, frame: r_foot, stiffness: {linear: 400, angular: 20},\n"
      "     damping: {linear: 40, angular: 2}}\n"
      "guides:\n"
      "  - name: drill\n"
      "    type: axis\n"
      "    point: r_hand\n"
      "    origin: [0.45, -0.2, 0.95]\n"
      "    direction: [0, 0, -2]\n"
      "    tool_axis: [1, 0, 0]\n"
      "    stiffness: {linear: 800, angular: 20}\n"
      "    damping: {linear: 40, angular: 1.5}\n"
      "    mechanism_damping: {linear: 25, angular: 0.75}\n"
      "    engage_at_s: 1.0\n"
      "    release_at_s: 4.5\n"
      "    ramp_s: 0.25\n"
      "    tank: {initial_j: 1.0, max_j: 3.0}\n"
      "  - name: spotlight\n"
      "    type: point_at\n"
      "    point: l_hand\n"
      "    aim_at: r_hand\n"
      "    aim_offset: [0.12, 0, 0]\n"
      "  - {name: table-top, type: plane, point: pelvis, origin: [0, 0, 0.8],"
      " direction: [0, 0, 1]}\n"
      "  - {name: rail, type: path, point: l_foot, path: [[0, 0, 0], [0.1, 0, 0],"
      " [0.1, 0.1, 0]], stiffness: {linear: 300}}\n"
      "  - {name: cone, type: cone, point: r_foot, direction: [1, 0, 0],"
      " cone_half_angle_deg: 30}\n";
  Expected<Scene> s = loadSceneString(yaml);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->guides.size(), 5u);
  const guides::GuideConfig defaults;

  const guides::GuideConfig& d = s->guides[0];
  EXPECT_EQ(d.name, "drill");
  EXPECT_EQ(d.type, guides::GuideType::kAxis);
  EXPECT_EQ(d.point, "r_hand");
  EXPECT_EQ(d.origin, sim::Vec3(0.45, -0.2, 0.95));
  EXPECT_EQ(d.direction, sim::Vec3(0, 0, -2));  // as written: create() normalises
  EXPECT_EQ(d.tool_axis, sim::Vec3(1, 0, 0));
  EXPECT_EQ(d.stiffness_n_per_m, 800.0);
  EXPECT_EQ(d.stiffness_nm_per_rad, 20.0);
  EXPECT_EQ(d.damping_n_s_per_m, 40.0);
  EXPECT_EQ(d.damping_nm_s_per_rad, 1.5);
  EXPECT_EQ(d.mechanism_damping_n_s_per_m, 25.0);
  EXPECT_EQ(d.mechanism_damping_nm_s_per_rad, 0.75);
  EXPECT_EQ(d.engage_at_s, 1.0);
  EXPECT_EQ(d.release_at_s, 4.5);
  EXPECT_EQ(d.ramp_s, 0.25);
  EXPECT_EQ(d.tank_initial_j, 1.0);
  EXPECT_EQ(d.tank_max_j, 3.0);

  const guides::GuideConfig& l = s->guides[1];
  EXPECT_EQ(l.type, guides::GuideType::kPointAt);
  EXPECT_EQ(l.point, "l_hand");
  EXPECT_EQ(l.aim_at, "r_hand");
  EXPECT_EQ(l.aim_offset, sim::Vec3(0.12, 0, 0));
  EXPECT_EQ(l.target_point, defaults.target_point);
  EXPECT_EQ(l.tool_axis, defaults.tool_axis);
  // everything left out keeps GuideConfig's defaults
  EXPECT_EQ(l.stiffness_n_per_m, defaults.stiffness_n_per_m);
  EXPECT_EQ(l.damping_nm_s_per_rad, defaults.damping_nm_s_per_rad);
  EXPECT_EQ(l.mechanism_damping_n_s_per_m, defaults.mechanism_damping_n_s_per_m);
  EXPECT_EQ(l.engage_at_s, 0.0);
  EXPECT_TRUE(std::isinf(l.release_at_s));  // never released
  EXPECT_EQ(l.ramp_s, defaults.ramp_s);
  EXPECT_EQ(l.tank_initial_j, defaults.tank_initial_j);
  EXPECT_EQ(l.tank_max_j, defaults.tank_max_j);

  EXPECT_EQ(s->guides[2].type, guides::GuideType::kPlane);
  EXPECT_EQ(s->guides[2].origin, sim::Vec3(0, 0, 0.8));
  EXPECT_EQ(s->guides[2].direction, sim::Vec3(0, 0, 1));

  const guides::GuideConfig& r = s->guides[3];
  EXPECT_EQ(r.type, guides::GuideType::kPath);
  ASSERT_EQ(r.path.size(), 3u);
  EXPECT_EQ(r.path[2], sim::Vec3(0.1, 0.1, 0));
  EXPECT_EQ(r.stiffness_n_per_m, 300.0);                             // given
  EXPECT_EQ(r.stiffness_nm_per_rad, defaults.stiffness_nm_per_rad);  // left out

  const guides::GuideConfig& c = s->guides[4];
  EXPECT_EQ(c.type, guides::GuideType::kCone);
  EXPECT_EQ(c.direction, sim::Vec3(1, 0, 0));
  EXPECT_DOUBLE_EQ(c.cone_half_angle_rad, std::numbers::pi / 6.0);  // 30° in the file

  // no guides: none
  Expected<Scene> none = loadSceneString(kMinimal);
  ASSERT_TRUE(none) << none.error().message;
  EXPECT_TRUE(none->guides.empty());
}

TEST(SceneErrors, GuidesNameLineAndField) {
  // a missing required key: the entry's line
  expectError(withGuides({"{name: drill, type: axis, point: r_hand, origin: [0, 0, 1]}"}), 13,
              "guides[0].direction", "required but missing");
  expectError(withGuides({"{type: axis, point: r_hand, origin: [0, 0, 1], direction: [0, 0, 1]}"}),
              13, "guides[0].name", "required but missing");
  expectError(withGuides({"{name: d, point: r_hand, origin: [0, 0, 1], direction: [0, 0, 1]}"}), 13,
              "guides[0].type", "required but missing");
  expectError(withGuides({"{name: d, type: axis, origin: [0, 0, 1], direction: [0, 0, 1]}"}), 13,
              "guides[0].point", "required but missing");
  expectError(withGuides({"{name: d, type: path, point: r_hand}"}), 13, "guides[0].path",
              "required but missing");
  expectError(withGuides({"{name: d, type: cone, point: r_hand, direction: [0, 0, 1]}"}), 13,
              "guides[0].cone_half_angle_deg", "required but missing");
  // an unknown key, and a key of another type
  expectError(withGuides({kAxis + ", colour: red}"}), 13, "guides[0].colour",
              "unknown key 'colour' (allowed here: name, type, point,");
  expectError(withGuides({kAxis + ", path: [[0, 0, 0], [1, 0, 0]]}"}), 13, "guides[0].path",
              "not a key of an axis guide (its keys: origin, direction, tool_axis)");
  expectError(withGuides({"{name: d, type: path, point: r_hand, path: [[0, 0, 0], [1, 0, 0]],"
                          " tool_axis: [1, 0, 0]}"}),
              13, "guides[0].tool_axis", "not a key of a path guide (its keys: path)");
  expectError(withGuides({"{name: d, type: point_at, point: r_hand, target_point: [1, 0, 0],"
                          " cone_half_angle_deg: 10}"}),
              13, "guides[0].cone_half_angle_deg", "not a key of a point_at guide");
  // a bad type name
  expectError(withGuides({"{name: d, type: line, point: r_hand}"}), 13, "guides[0].type",
              "must be one of axis, plane, point_at, path, cone, got 'line'");
  // vectors: wrong length, zero, out of range
  expectError(withGuides({kAxis + ", tool_axis: [0, 1]}"}), 13, "guides[0].tool_axis",
              "expected 3 numbers [x, y, z], got 2");
  expectError(withGuides({"{name: d, type: axis, point: r_hand, origin: [0, 0], "
                          "direction: [0, 0, 1]}"}),
              13, "guides[0].origin", "expected 3 numbers [x, y, z] in m, got 2");
  expectError(withGuides({"{name: d, type: plane, point: r_hand, origin: [0, 0, 1], "
                          "direction: [0, 0, 0]}"}),
              13, "guides[0].direction", "must be a non-zero vector");
  expectError(withGuides({kAxis + ", tool_axis: [0, 1e300, 0]}"}), 13, "guides[0].tool_axis[1]",
              "must be in [-1000, 1000]");
  // paths: one point, too few to be a polyline; a repeated point
  expectError(withGuides({"{name: d, type: path, point: r_hand, path: [[0, 0, 0]]}"}), 13,
              "guides[0].path", "a path needs at least 2 points, got 1");
  expectError(withGuides({"{name: d, type: path, point: r_hand, path: [[0, 0, 0], [0, 0, 0]]}"}),
              13, "guides[0].path[1]", "the same point as path[0]");
  expectError(withGuides({"{name: d, type: path, point: r_hand, path: [[0, 0, 0], [1, 0]]}"}), 13,
              "guides[0].path[1]", "expected 3 numbers [x, y, z] in m, got 2");
  // point_at: exactly one of target_point and aim_at; aim_offset only with aim_at
  expectError(withGuides({"{name: d, type: point_at, point: r_hand, target_point: [1, 0, 0],"
                          " aim_at: l_hand}"}),
              13, "guides[0].aim_at", "give either target_point or aim_at, not both");
  expectError(withGuides({"{name: d, type: point_at, point: r_hand}"}), 13, "guides[0]",
              "needs exactly one of target_point");
  expectError(withGuides({"{name: d, type: point_at, point: r_hand, target_point: [1, 0, 0],"
                          " aim_offset: [0, 0, 0.1]}"}),
              13, "guides[0].aim_offset", "only with aim_at");
  // bad numbers
  expectError(withGuides({kAxis + ", stiffness: {linear: stiff}}"}), 13,
              "guides[0].stiffness.linear", "expected a number, got 'stiff'");
  expectError(withGuides({kAxis + ", damping: {angular: -1}}"}), 13, "guides[0].damping.angular",
              "must be in (0, 1e+09], got -1");
  expectError(withGuides({kAxis + ", mechanism_damping: {linear: 0}}"}), 13,
              "guides[0].mechanism_damping.linear", "must be in (0, 1e+09], got 0");
  expectError(withGuides({kAxis + ", stiffness: {linear: 1, rotation: 2}}"}), 13,
              "guides[0].stiffness.rotation", "unknown key 'rotation'");
  expectError(withGuides({kAxis + ", ramp_s: .inf}"}), 13, "guides[0].ramp_s",
              "must be a finite number");
  expectError(withGuides({kAxis + ", engage_at_s: \"1\"}"}), 13, "guides[0].engage_at_s",
              "expected a number, got the quoted string");
  expectError(withGuides({kAxis + ", engage_at_s: 2, release_at_s: 2}"}), 13,
              "guides[0].release_at_s", "must be > engage_at_s (2 s), got 2");
  expectError(withGuides({"{name: d, type: cone, point: r_hand, direction: [0, 0, 1],"
                          " cone_half_angle_deg: 120}"}),
              13, "guides[0].cone_half_angle_deg", "must be in (0, 90], got 120");
  expectError(withGuides({kAxis + ", tank: {initial_j: 3}}"}), 13, "guides[0].tank.initial_j",
              "initial_j <= max_j is required, got initial_j = 3 J, max_j = 2 J");
  expectError(withGuides({kAxis + ", tank: {max_j: 0}}"}), 13, "guides[0].tank.max_j",
              "must be > 0");
  // names: control points that exist, guide names unique, one guide per point
  expectError(withGuides({"{name: d, type: axis, point: nose, origin: [0, 0, 1],"
                          " direction: [0, 0, 1]}"}),
              13, "guides[0].point",
              "'nose' is not a control point of this scene (control points: r_hand, l_hand)");
  expectError(withGuides({"{name: d, type: point_at, point: r_hand, aim_at: drill}"}), 13,
              "guides[0].aim_at", "'drill' is not a control point of this scene");
  expectError(withGuides({kAxis + "}",
                          "{name: drill, type: point_at, point: l_hand,"
                          " aim_at: r_hand}"}),
              14, "guides[1].name", "'drill' is already the name of guides[0]");
  expectError(withGuides({kAxis + "}",
                          "{name: lamp, type: point_at, point: r_hand,"
                          " aim_at: l_hand}"}),
              14, "guides[1].point", "'r_hand' is already guided by guides[0] ('drill')");
  expectError(withGuides({"{name: 'a b', type: axis, point: r_hand}"}), 13, "guides[0].name",
              "not a name");
  // the list itself
  expectError(kTwoPoints.substr(0, kTwoPoints.size() - 1) + " {name: d}\n", 12, "guides",
              "expected a list");
  expectError(kTwoPoints + "  - [drill]\n", 13, "guides[0]", "expected a map");
  std::string nine = kTwoPoints.substr(0, kTwoPoints.size() - 1) + " [";
  for (int i = 0; i < 9; ++i) nine += std::string(i ? ", " : "") + "{}";
  expectError(nine + "]\n", 12, "guides", "at most 8 guides (guides::kMaxGuides), got 9");
  // block style: the offending value's own line
  expectError(kTwoPoints + "  - " + kAxis +
                  "}\n"                                // 13
                  "  - name: lamp\n"                   // 14
                  "    type: axis\n"                   // 15
                  "    point: l_hand\n"                // 16
                  "    origin: [0, 0, 1]\n"            // 17
                  "    direction: [0.0, 0.0, 0.0]\n",  // 18
              18, "guides[1].direction", "must be a non-zero vector");
}

// ---- loading ----

TEST(Scene, ExampleReachLoadsAndFitsTheHumanoid) {
  const std::string path = kScenesDir + "/reach.yaml";
  Expected<Scene> s = loadSceneFile(path);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->source, path);
  EXPECT_EQ(s->name, "reach");
  EXPECT_FALSE(s->description.empty());
  EXPECT_DOUBLE_EQ(s->duration_s, 5.0);
  EXPECT_TRUE(s->free_floating);
  EXPECT_TRUE(std::filesystem::is_regular_file(s->model_file)) << s->model_file;
  EXPECT_EQ(std::filesystem::path(s->model_file).filename(), "humanoid.urdf");

  const auto& pts = s->controller.points;
  ASSERT_GE(pts.size(), 5u);
  ASSERT_LE(pts.size(), 6u);
  ASSERT_EQ(s->targets.size(), pts.size());
  bool has_waypoints = false;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (s->targets[i].kind == TargetSpec::Kind::kWaypoints) {
      has_waypoints = true;
      EXPECT_GE(s->targets[i].waypoints.size(), 2u);
      for (const Waypoint& w : s->targets[i].waypoints) {
        EXPECT_LT(w.position_m.norm(), 0.2) << pts[i].name << ": a few cm, reachable";
      }
    }
  }
  EXPECT_TRUE(has_waypoints);

  // The scene fits the model: frames, damping overrides, initial joints.
  sim::UrdfOptions o;
  o.free_floating_root = s->free_floating;
  o.scale = s->model_scale;
  Expected<sim::Model> model = sim::loadUrdfFile(s->model_file, o);
  ASSERT_TRUE(model) << model.error().message;
  Expected<sim::DynamicsModel> dyn = sim::DynamicsModel::create(*model, s->dynamics);
  EXPECT_TRUE(dyn) << dyn.error().message;
  Expected<control::ControllerModel> cm = control::ControllerModel::create(*model, s->controller);
  ASSERT_TRUE(cm) << cm.error().message;
  EXPECT_EQ(cm->pointCount(), pts.size());
  Expected<sim::ConfigVector> q = initialConfiguration(*s, *model);
  ASSERT_TRUE(q) << q.error().message;
  EXPECT_EQ(q->size(), model->nq);
}

TEST(Scene, EveryShippedSceneLoadsAndFitsItsModel) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kScenesDir)) {
    if (entry.path().extension() != ".yaml") continue;
    ++n;
    Expected<Scene> s = loadSceneFile(entry.path().string());
    ASSERT_TRUE(s) << s.error().message;
    sim::UrdfOptions o;
    o.free_floating_root = s->free_floating;
    o.scale = s->model_scale;
    Expected<sim::Model> model = sim::loadUrdfFile(s->model_file, o);
    ASSERT_TRUE(model) << entry.path() << ": " << model.error().message;
    Expected<control::ControllerModel> cm = control::ControllerModel::create(*model, s->controller);
    EXPECT_TRUE(cm) << entry.path() << ": " << cm.error().message;
    Expected<sim::ConfigVector> q = initialConfiguration(*s, *model);
    EXPECT_TRUE(q) << entry.path() << ": " << q.error().message;
  }
  EXPECT_GE(n, 1);
}

TEST(Scene, MinimalSceneHasTheDefaults) {
  Expected<Scene> s = loadSceneString(kMinimal);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->source, "<string>");
  EXPECT_EQ(s->name, "scene");
  EXPECT_DOUBLE_EQ(s->duration_s, 5.0);
  EXPECT_DOUBLE_EQ(s->model_scale, 1.0);
  EXPECT_TRUE(s->free_floating);
  EXPECT_EQ(s->model_file, sim::modelPath("humanoid.urdf").value());
  const sim::DynamicsConfig dd;
  EXPECT_EQ(s->dynamics.revolute_nm_s_per_rad, dd.revolute_nm_s_per_rad);
  EXPECT_FALSE(s->dynamics.gravity);
  EXPECT_EQ(s->controller.dt_s, control::ControllerConfig{}.dt_s);
  EXPECT_FALSE(s->controller.internal.enabled);
  ASSERT_EQ(s->targets.size(), 1u);
  EXPECT_EQ(s->targets[0].kind, TargetSpec::Kind::kHold);
  EXPECT_TRUE(s->targets[0].relative);
  EXPECT_TRUE(s->initial_q.empty());
  // Another source name: the stem is the default name.
  Expected<Scene> named = loadSceneString(kMinimal, "dir/my_scene.yaml");
  ASSERT_TRUE(named) << named.error().message;
  EXPECT_EQ(named->name, "my_scene");
}

TEST(Scene, EveryKeyMapsOntoTheStructs) {
  const std::string yaml = R"(name: full
description: "all the keys"
duration: 7.5
model:
  file: humanoid.urdf
  scale: 1.3
  free_floating: false
dynamics:
  gravity: true
  revolute: 3.0
  prismatic: 60.0
  spherical: 4.0
  free_linear: 250.0
  free_angular: 25.0
  joints:
    r_elbow: 1.5
    l_shoulder: [1, 0, 0, 0, 2, 0, 0, 0, 3]
controller:
  integrator: rkmk4
  dt: 0.002
  joint_limits: false
  limit_margin: 0.1
  max_target_jump_m: 0.5
  max_target_jump_rad: 2.0
  lcp: {max_iterations: 50, tolerance: 1.0e-8, sor: 1.2, max_pivots: 300}
control_points:
  - name: r_hand
    frame: r_hand
    stiffness: {linear: 400, angular: 20}
    damping: {linear: 40, angular: 2}
    target:
      relative: false
      start: 0.5
      pose: {position: [0.3, -0.2, 0.1], rpy: [0.1, 0.2, 0.3]}
  - name: l_hand
    frame: l_hand
    stiffness: {diagonal: [1, 2, 3, 4, 5, 6]}
    damping:
      - [2, 1, 0, 0, 0, 0]
      - [1, 2, 0, 0, 0, 0]
      - [0, 0, 2, 0, 0, 0]
      - [0, 0, 0, 2, 0, 0]
      - [0, 0, 0, 0, 2, 0]
      - [0, 0, 0, 0, 0, 2]
    target:
      waypoints:
        - {t: 0.0, position: [0, 0, 0]}
        - {t: 1.0, position: [0.05, 0, 0.02], rpy: [0, 0, 0.2]}
  - name: head
    frame: head
    stiffness: {linear: 100, angular: 10}
    damping: {linear: 10, angular: 1}
    target:
      sine: {amplitude: [0, 0.02, 0], frequency_hz: 0.5, phase: 0.25, offset: [0, 0, 0.01]}
  - name: pelvis
    frame: pelvis
    stiffness: {linear: 1000, angular: 100}
    damping: {linear: 100, angular: 10}
    target: {hold: true}
wrench_ports:
  - {name: push, frame: l_hand}
  - name: pull
    frame: r_foot
internal:
  rest_stiffness: 5.0
  rest_posture: {r_elbow: 0.5, l_shoulder: [0, 0, 0.38, 0.92]}
  alpha: 0.5
  projection: [r_hand, head]
  projection_damping: 1.0e-6
  safeguard: tank
  self_projective_tolerance: 1.0e-2
  tank: {initial: 1.5, min: 0.1, max: 3.0, fill_fraction: 0.25}
infeasibility:
  position_tolerance_m: 0.03
  rotation_tolerance_rad: 0.2
  stall_speed_m_s: 0.01
  stall_rate_rad_s: 0.05
  persist_s: 0.5
  energy_progress: 0.02
initial:
  r_elbow: 0.3
  l_shoulder: [0, 0, 0.6, 0.8]
)";
  Expected<Scene> r = loadSceneString(yaml, "full.yaml");
  ASSERT_TRUE(r) << r.error().message;
  const Scene& s = *r;
  EXPECT_EQ(s.name, "full");
  EXPECT_EQ(s.description, "all the keys");
  EXPECT_DOUBLE_EQ(s.duration_s, 7.5);
  EXPECT_DOUBLE_EQ(s.model_scale, 1.3);
  EXPECT_FALSE(s.free_floating);

  // dynamics
  EXPECT_TRUE(s.dynamics.gravity);
  EXPECT_DOUBLE_EQ(s.dynamics.revolute_nm_s_per_rad, 3.0);
  EXPECT_DOUBLE_EQ(s.dynamics.prismatic_n_s_per_m, 60.0);
  EXPECT_DOUBLE_EQ(s.dynamics.spherical_nm_s_per_rad, 4.0);
  EXPECT_DOUBLE_EQ(s.dynamics.free_linear_n_s_per_m, 250.0);
  EXPECT_DOUBLE_EQ(s.dynamics.free_angular_nm_s_per_rad, 25.0);
  ASSERT_EQ(s.dynamics.overrides.size(), 2u);
  EXPECT_EQ(s.dynamics.overrides[0].joint, "r_elbow");
  EXPECT_DOUBLE_EQ(s.dynamics.overrides[0].scalar, 1.5);
  EXPECT_TRUE(s.dynamics.overrides[0].block.empty());
  EXPECT_EQ(s.dynamics.overrides[1].joint, "l_shoulder");
  ASSERT_EQ(s.dynamics.overrides[1].block.size(), 9u);
  EXPECT_DOUBLE_EQ(s.dynamics.overrides[1].block[4], 2.0);
  EXPECT_DOUBLE_EQ(s.dynamics.overrides[1].block[8], 3.0);

  // controller
  const control::ControllerConfig& c = s.controller;
  EXPECT_EQ(c.integrator, sim::IntegratorKind::kRkmk4);
  EXPECT_DOUBLE_EQ(c.dt_s, 0.002);
  EXPECT_FALSE(c.joint_limits);
  EXPECT_DOUBLE_EQ(c.limit_margin, 0.1);
  EXPECT_DOUBLE_EQ(c.max_target_jump_m, 0.5);
  EXPECT_DOUBLE_EQ(c.max_target_jump_rad, 2.0);
  EXPECT_EQ(c.lcp.max_iterations, 50);
  EXPECT_DOUBLE_EQ(c.lcp.tolerance, 1e-8);
  EXPECT_DOUBLE_EQ(c.lcp.sor, 1.2);
  EXPECT_EQ(c.lcp.max_pivots, 300);

  // control points and their gains: linear on the first 3, angular on the last 3
  ASSERT_EQ(c.points.size(), 4u);
  EXPECT_EQ(c.points[0].name, "r_hand");
  EXPECT_EQ(c.points[0].frame, "r_hand");
  sim::Mat6 k0 = sim::Mat6::Zero();
  k0.diagonal() << 400, 400, 400, 20, 20, 20;
  EXPECT_EQ(c.points[0].stiffness, k0);
  EXPECT_DOUBLE_EQ(c.points[0].damping(2, 2), 40.0);
  EXPECT_DOUBLE_EQ(c.points[0].damping(3, 3), 2.0);
  EXPECT_DOUBLE_EQ(c.points[0].damping(0, 3), 0.0);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(c.points[1].stiffness(i, i), i + 1.0);
  EXPECT_DOUBLE_EQ(c.points[1].stiffness(0, 1), 0.0);
  EXPECT_DOUBLE_EQ(c.points[1].damping(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(c.points[1].damping(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(c.points[1].damping(5, 5), 2.0);

  // targets
  ASSERT_EQ(s.targets.size(), 4u);
  const TargetSpec& t0 = s.targets[0];
  EXPECT_EQ(t0.kind, TargetSpec::Kind::kPose);
  EXPECT_FALSE(t0.relative);
  EXPECT_DOUBLE_EQ(t0.start_s, 0.5);
  ASSERT_EQ(t0.waypoints.size(), 1u);
  EXPECT_EQ(t0.waypoints[0].position_m, sim::Vec3(0.3, -0.2, 0.1));
  EXPECT_TRUE(t0.waypoints[0].has_rpy);
  EXPECT_EQ(t0.waypoints[0].rpy_rad, sim::Vec3(0.1, 0.2, 0.3));
  const TargetSpec& t1 = s.targets[1];
  EXPECT_EQ(t1.kind, TargetSpec::Kind::kWaypoints);
  EXPECT_TRUE(t1.relative);
  ASSERT_EQ(t1.waypoints.size(), 2u);
  EXPECT_FALSE(t1.waypoints[0].has_rpy);
  EXPECT_DOUBLE_EQ(t1.waypoints[1].t_s, 1.0);
  EXPECT_EQ(t1.waypoints[1].position_m, sim::Vec3(0.05, 0, 0.02));
  EXPECT_DOUBLE_EQ(t1.waypoints[1].rpy_rad.z(), 0.2);
  const TargetSpec& t2 = s.targets[2];
  EXPECT_EQ(t2.kind, TargetSpec::Kind::kSine);
  EXPECT_EQ(t2.amplitude_m, sim::Vec3(0, 0.02, 0));
  EXPECT_DOUBLE_EQ(t2.frequency_hz, 0.5);
  EXPECT_DOUBLE_EQ(t2.phase_rad, 0.25);
  EXPECT_EQ(t2.offset_m, sim::Vec3(0, 0, 0.01));
  EXPECT_EQ(s.targets[3].kind, TargetSpec::Kind::kHold);

  // wrench ports
  ASSERT_EQ(c.wrench_ports.size(), 2u);
  EXPECT_EQ(c.wrench_ports[0].name, "push");
  EXPECT_EQ(c.wrench_ports[0].frame, "l_hand");
  EXPECT_EQ(c.wrench_ports[1].frame, "r_foot");

  // internal
  const control::InternalConfig& in = c.internal;
  EXPECT_TRUE(in.enabled);
  EXPECT_DOUBLE_EQ(in.rest_stiffness, 5.0);
  ASSERT_EQ(in.rest_posture.size(), 2u);
  EXPECT_EQ(in.rest_posture[0].joint, "r_elbow");
  EXPECT_EQ(in.rest_posture[0].q, std::vector<double>{0.5});
  EXPECT_EQ(in.rest_posture[1].joint, "l_shoulder");
  EXPECT_EQ(in.rest_posture[1].q, (std::vector<double>{0, 0, 0.38, 0.92}));
  EXPECT_DOUBLE_EQ(in.alpha, 0.5);
  EXPECT_EQ(in.projection, control::InternalProjection::kPorts);
  EXPECT_EQ(in.project_on, (std::vector<std::string>{"r_hand", "head"}));
  EXPECT_DOUBLE_EQ(in.projection_damping, 1e-6);
  EXPECT_EQ(in.safeguard, control::InternalSafeguard::kTank);
  EXPECT_DOUBLE_EQ(in.self_projective_tolerance, 1e-2);
  EXPECT_DOUBLE_EQ(in.tank.initial_j, 1.5);
  EXPECT_DOUBLE_EQ(in.tank.min_j, 0.1);
  EXPECT_DOUBLE_EQ(in.tank.max_j, 3.0);
  EXPECT_DOUBLE_EQ(in.tank.fill_fraction, 0.25);

  // infeasibility
  EXPECT_DOUBLE_EQ(s.infeasibility.position_tolerance_m, 0.03);
  EXPECT_DOUBLE_EQ(s.infeasibility.rotation_tolerance_rad, 0.2);
  EXPECT_DOUBLE_EQ(s.infeasibility.stall_speed_m_s, 0.01);
  EXPECT_DOUBLE_EQ(s.infeasibility.stall_rate_rad_s, 0.05);
  EXPECT_DOUBLE_EQ(s.infeasibility.persist_s, 0.5);
  EXPECT_DOUBLE_EQ(s.infeasibility.energy_progress, 0.02);

  // initial
  ASSERT_EQ(s.initial_q.size(), 2u);
  EXPECT_EQ(s.initial_q[0].joint, "r_elbow");
  EXPECT_EQ(s.initial_q[0].q, std::vector<double>{0.3});
  EXPECT_EQ(s.initial_q[1].q, (std::vector<double>{0, 0, 0.6, 0.8}));
}

TEST(Scene, EnumsAndProjectionForms) {
  const auto with = [](const std::string& extra) { return kMinimal + extra; };
  for (const auto& [text, kind] : {std::pair{"lie_euler", sim::IntegratorKind::kLieEuler},
                                   std::pair{"rkmk2", sim::IntegratorKind::kRkmk2}}) {
    auto s = loadSceneString(with(std::string("controller: {integrator: ") + text + "}\n"));
    ASSERT_TRUE(s) << s.error().message;
    EXPECT_EQ(s->controller.integrator, kind);
  }
  auto none = loadSceneString(with("internal: {projection: none, safeguard: self_projective}\n"));
  ASSERT_TRUE(none) << none.error().message;
  EXPECT_EQ(none->controller.internal.projection, control::InternalProjection::kNone);
  EXPECT_EQ(none->controller.internal.safeguard, control::InternalSafeguard::kSelfProjectiveOnly);
  auto gate = loadSceneString(
      with("internal: {safeguard: self_projective, gate_rate: 8, gate_hysteresis: 1.5}\n"));
  ASSERT_TRUE(gate) << gate.error().message;
  EXPECT_DOUBLE_EQ(gate->controller.internal.gate_rate_per_s, 8.0);
  EXPECT_DOUBLE_EQ(gate->controller.internal.gate_hysteresis, 1.5);
  auto sw = loadSceneString(with("internal: {safeguard: self_projective_switch}\n"));
  ASSERT_TRUE(sw) << sw.error().message;
  EXPECT_EQ(sw->controller.internal.safeguard, control::InternalSafeguard::kSelfProjectiveSwitch);
  auto all = loadSceneString(with("internal: {projection: all}\n"));
  ASSERT_TRUE(all) << all.error().message;
  EXPECT_TRUE(all->controller.internal.enabled);
  EXPECT_EQ(all->controller.internal.projection, control::InternalProjection::kAllPorts);
  EXPECT_EQ(all->controller.internal.safeguard, control::InternalSafeguard::kNone);
}

TEST(Scene, ModelFileResolution) {
  auto tmp = app::TempDir::create("hc_scene_test_");
  ASSERT_TRUE(tmp) << tmp.error().message;
  // Next to the scene: found there first, even under a shipped model's name.
  auto urdf = app::readFile(kModelsDir + "/exo4.urdf");
  ASSERT_TRUE(urdf) << urdf.error().message;
  ASSERT_TRUE(app::writeFile(tmp->file("humanoid.urdf"), *urdf));
  const std::string body =
      "control_points:\n"
      "  - {name: hand, frame: exo_hand, stiffness: {linear: 1, angular: 1},"
      " damping: {linear: 1, angular: 1}}\n";
  ASSERT_TRUE(app::writeFile(tmp->file("local.yaml"), "model: {file: humanoid.urdf}\n" + body));
  auto local = loadSceneFile(tmp->file("local.yaml"));
  ASSERT_TRUE(local) << local.error().message;
  EXPECT_TRUE(std::filesystem::equivalent(local->model_file, tmp->file("humanoid.urdf")));
  EXPECT_EQ(local->name, "local");

  // Not next to the scene: the shipped model.
  ASSERT_TRUE(app::writeFile(tmp->file("shipped.yaml"), "model: {file: exo4.urdf}\n" + body));
  auto shipped = loadSceneFile(tmp->file("shipped.yaml"));
  ASSERT_TRUE(shipped) << shipped.error().message;
  EXPECT_EQ(shipped->model_file, sim::modelPath("exo4.urdf").value());

  // Absolute: as is.
  const std::string abs = tmp->file("humanoid.urdf");
  auto absolute = loadSceneString("model:\n  file: " + abs + "\n" + body);
  ASSERT_TRUE(absolute) << absolute.error().message;
  EXPECT_EQ(absolute->model_file, abs);

  // Nowhere: names model.file, the line and where it looked.
  ASSERT_TRUE(app::writeFile(tmp->file("missing.yaml"),
                             "duration: 1\nmodel:\n  file: no_such_model.urdf\n" + body));
  auto missing = loadSceneFile(tmp->file("missing.yaml"));
  ASSERT_FALSE(missing);
  const std::string& msg = missing.error().message;
  EXPECT_TRUE(contains(msg, tmp->file("missing.yaml") + ":3: model.file: ")) << msg;
  EXPECT_TRUE(contains(msg, "no_such_model.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "scene's directory")) << msg;
  EXPECT_TRUE(contains(msg, "shipped model")) << msg;

  auto missing_abs = loadSceneString("model:\n  file: " + tmp->file("nope.urdf") + "\n" + body);
  ASSERT_FALSE(missing_abs);
  EXPECT_TRUE(contains(missing_abs.error().message, "<string>:2: model.file: "))
      << missing_abs.error().message;
}

// ---- errors ----

TEST(SceneErrors, NegativeStiffnessNamesLineAndField) {
  const std::string yaml =
      "name: reach\n"                             // 1
      "duration: 2\n"                             // 2
      "model:\n"                                  // 3
      "  file: humanoid.urdf\n"                   // 4
      "control_points:\n"                         // 5
      "  - name: r_hand\n"                        // 6
      "    frame: r_hand\n"                       // 7
      "    stiffness:\n"                          // 8
      "      linear: -3\n"                        // 9
      "      angular: 20\n"                       // 10
      "    damping: {linear: 40, angular: 2}\n";  // 11
  expectError(yaml, 9, "control_points[0].stiffness.linear", "must be in (0, 1e+09], got -3");
  EXPECT_EQ(errorOf(yaml),
            "test.yaml:9: control_points[0].stiffness.linear: must be in (0, 1e+09], got -3");
}

TEST(SceneErrors, Syntax) {
  const std::string msg = errorOf("model:\n  file: [humanoid.urdf\ncontrol_points: 3\n");
  EXPECT_TRUE(contains(msg, "test.yaml:")) << msg;
  EXPECT_TRUE(contains(msg, "syntax error")) << msg;
  expectError("model:\n  file: x\n   bad: indent: here\n", 3, "", "syntax error");
}

TEST(SceneErrors, UnreadableFile) {
  auto tmp = app::TempDir::create("hc_scene_test_");
  ASSERT_TRUE(tmp) << tmp.error().message;
  const std::string path = tmp->file("absent.yaml");
  auto s = loadSceneFile(path);
  ASSERT_FALSE(s);
  EXPECT_TRUE(contains(s.error().message, path)) << s.error().message;
  EXPECT_TRUE(contains(s.error().message, "cannot read")) << s.error().message;
}

TEST(SceneErrors, EmptyOrNotAMap) {
  EXPECT_TRUE(contains(errorOf(""), "test.yaml: the scene is empty"));
  expectError("- 1\n- 2\n", 1, "", "expected a map, got a list");
}

TEST(SceneErrors, MissingRequiredKeys) {
  expectError("name: x\nmodel: {file: humanoid.urdf}\n", 1, "control_points",
              "required but missing");
  expectError("control_points: []\n", 1, "model", "required but missing");
  expectError("model:\n  scale: 1\n" + kMinimal.substr(kMinimal.find("control_points")), 2,
              "model.file", "required but missing");
  expectError(
      "model: {file: humanoid.urdf}\n"
      "control_points:\n"
      "  - name: a\n"
      "    stiffness: {linear: 1, angular: 1}\n"
      "    damping: {linear: 1, angular: 1}\n",
      3, "control_points[0].frame", "required but missing");
  expectError(
      "model: {file: humanoid.urdf}\n"
      "control_points:\n"
      "  - name: a\n"
      "    frame: a\n"
      "    stiffness: {linear: 1}\n"
      "    damping: {linear: 1, angular: 1}\n",
      5, "control_points[0].stiffness.angular", "required but missing");
  expectError(kMinimal + "    target:\n      pose: {rpy: [0, 0, 1]}\n", 9,
              "control_points[0].target.pose.position", "required but missing");
}

TEST(SceneErrors, UnknownKeys) {
  expectError(kMinimal + "contol_points: []\n", 8, "contol_points",
              "unknown key 'contol_points' (allowed here: name, description, duration, model");
  const std::string typo =
      "model: {file: humanoid.urdf}\n"              // 1
      "control_points:\n"                           // 2
      "  - name: r_hand\n"                          // 3
      "    frame: r_hand\n"                         // 4
      "    stifness: {linear: 400, angular: 20}\n"  // 5
      "    damping: {linear: 40, angular: 2}\n";    // 6
  expectError(typo, 5, "control_points[0].stifness",
              "allowed here: name, frame, stiffness, damping, target");
  expectError(kMinimal + "infeasibility:\n  persist: 0.3\n", 9, "infeasibility.persist",
              "persist_s");
  expectError(kMinimal + "controller:\n  lcp: {iterations: 3}\n", 9, "controller.lcp.iterations",
              "max_iterations");
  expectError(kMinimal + "internal:\n  tank: {capacity: 3}\n", 9, "internal.tank.capacity",
              "fill_fraction");
}

TEST(SceneErrors, DuplicateKey) {
  expectError(kMinimal + "duration: 1\nduration: 2\n", 9, "duration",
              "given twice (first on line 8)");
  expectError(kMinimal + "control_points: 3\n", 8, "control_points",
              "given twice (first on line 3)");
  expectError(kMinimal + "initial: {r_elbow: 1, r_elbow: 2}\n", 8, "initial.r_elbow",
              "given twice");
}

TEST(SceneErrors, WrongTypes) {
  const std::string yaml =
      "model: {file: humanoid.urdf}\n"                  // 1
      "control_points:\n"                               // 2
      "  - name: r_hand\n"                              // 3
      "    frame: r_hand\n"                             // 4
      "    stiffness: {linear: {a: 1}, angular: 20}\n"  // 5
      "    damping: {linear: 40, angular: 2}\n";        // 6
  expectError(yaml, 5, "control_points[0].stiffness.linear", "expected a number, got a map");
  expectError(kMinimal + "duration: \"5\"\n", 8, "duration",
              "expected a number, got the quoted string \"5\"");
  expectError(kMinimal + "duration: fast\n", 8, "duration", "expected a number, got 'fast'");
  expectError(kMinimal + "duration:\n", 8, "duration", "expected a number, got nothing (null)");
  expectError(kMinimal + "dynamics:\n  gravity: maybe\n", 9, "dynamics.gravity",
              "expected true or false, got 'maybe'");
  expectError(kMinimal + "controller:\n  lcp: {max_iterations: 2.5}\n", 9,
              "controller.lcp.max_iterations", "expected an integer, got '2.5'");
  expectError("model: {file: humanoid.urdf}\ncontrol_points: {a: 1}\n", 2, "control_points",
              "expected a list, got a map");
  expectError("model: humanoid.urdf\ncontrol_points: []\n", 1, "model",
              "expected a map, got 'humanoid.urdf'");
  expectError(kMinimal + "    target: {hold: true, relative: [1]}\n", 8,
              "control_points[0].target.relative", "expected true or false, got a list");
}

TEST(SceneErrors, NonFiniteAndOutOfRange) {
  expectError(kMinimal + "duration: .inf\n", 8, "duration", "must be a finite number, got .inf");
  expectError(kMinimal + "duration: .nan\n", 8, "duration", "finite");
  expectError(kMinimal + "duration: 0\n", 8, "duration", "must be in (0, 3600], got 0");
  expectError(kMinimal + "controller:\n  dt: 0.5\n", 9, "controller.dt",
              "must be in [1e-05, 0.1], got 0.5");
  expectError(kMinimal + "controller:\n  lcp: {sor: 2}\n", 9, "controller.lcp.sor",
              "must be in (0, 2), got 2");
  expectError(kMinimal + "controller:\n  lcp: {max_iterations: 0}\n", 9,
              "controller.lcp.max_iterations", "must be in [1, 100000], got 0");
  expectError(kMinimal + "controller:\n  limit_margin: -0.1\n", 9, "controller.limit_margin",
              "must be >= 0, got -0.1");
  expectError("model: {file: humanoid.urdf, scale: -1}\ncontrol_points: []\n", 1, "model.scale",
              "must be in [0.001, 1000], got -1");
  expectError(kMinimal + "dynamics:\n  joints: {r_elbow: 0}\n", 9, "dynamics.joints.r_elbow",
              "must be in [1e-06, 1e+09], got 0");
  expectError(kMinimal + "dynamics:\n  joints: {r_elbow: [1, 2]}\n", 9, "dynamics.joints.r_elbow",
              "expected 1, 9 or 36 numbers");
  expectError(kMinimal + "internal:\n  tank: {fill_fraction: 1.5}\n", 9,
              "internal.tank.fill_fraction", "must be in [0, 1], got 1.5");
  expectError(kMinimal +
                  "internal:\n"       // 8
                  "  tank:\n"         // 9
                  "    initial: 1\n"  // 10
                  "    min: 2\n"      // 11
                  "    max: 3\n",     // 12
              11, "internal.tank.min", "min <= initial");
  expectError(kMinimal + "internal:\n  tank:\n    max: 0.5\n", 10, "internal.tank.max",
              "initial <= max");
  expectError(kMinimal + "infeasibility:\n  persist_s: 0\n", 9, "infeasibility.persist_s",
              "must be > 0, got 0");
  expectError(kMinimal + "internal:\n  alpha: -1\n", 9, "internal.alpha", "must be >= 0, got -1");
  expectError(kMinimal + "internal:\n  gate_rate: 0\n", 9, "internal.gate_rate",
              "must be > 0, got 0");
  expectError(kMinimal + "internal:\n  gate_hysteresis: 0.5\n", 9, "internal.gate_hysteresis",
              "must be >= 1, got 0.5");
}

TEST(SceneErrors, BadEnums) {
  expectError(kMinimal + "controller:\n  integrator: euler\n", 9, "controller.integrator",
              "must be one of lie_euler, rkmk2, rkmk4, got 'euler'");
  expectError(kMinimal + "internal:\n  safeguard: battery\n", 9, "internal.safeguard",
              "none, tank, self_projective, self_projective_switch");
  expectError(kMinimal + "internal:\n  projection: some\n", 9, "internal.projection",
              "must be one of none, all, got 'some'");
}

TEST(SceneErrors, ControlPointNamesAndCounts) {
  expectError(kMinimal +
                  "  - name: r_hand\n"  // 8
                  "    frame: l_hand\n"
                  "    stiffness: {linear: 1, angular: 1}\n"
                  "    damping: {linear: 1, angular: 1}\n",
              8, "control_points[1].name", "'r_hand' is already the name of control_points[0]");
  expectError("model: {file: humanoid.urdf}\ncontrol_points: []\n", 2, "control_points",
              "needs at least one control point");
  std::string many = "model: {file: humanoid.urdf}\ncontrol_points:\n";
  for (int i = 0; i < 17; ++i) {
    many += "  - {name: p" + std::to_string(i) +
            ", frame: r_hand, stiffness: {linear: 1, angular: 1}, damping: {linear: 1, "
            "angular: 1}}\n";
  }
  expectError(many, 3, "control_points", "at most 16 control points");
  expectError(kMinimal + "wrench_ports:\n  - {name: w, frame: a}\n  - {name: w, frame: b}\n", 10,
              "wrench_ports[1].name", "already the name of wrench_ports[0]");
}

TEST(SceneErrors, ProjectionNamesAnUnknownPoint) {
  expectError(kMinimal +
                  "internal:\n"      // 8
                  "  projection:\n"  // 9
                  "    - r_hand\n"   // 10
                  "    - l_hnd\n",   // 11
              11, "internal.projection[1]",
              "'l_hnd' is not a control point of this scene (control points: r_hand)");
  expectError(kMinimal + "internal:\n  projection: [r_hand, r_hand]\n", 9, "internal.projection[1]",
              "listed twice");
}

TEST(SceneErrors, VectorsOfTheWrongLength) {
  expectError(kMinimal + "    target:\n      pose: {position: [1, 2]}\n", 9,
              "control_points[0].target.pose.position", "expected 3 numbers [x, y, z] in m, got 2");
  expectError(kMinimal + "    target:\n      sine: {amplitude: 0.1, frequency_hz: 1}\n", 9,
              "control_points[0].target.sine.amplitude", "expected a list of 3 numbers");
  const std::string diag =
      "model: {file: humanoid.urdf}\n"
      "control_points:\n"
      "  - name: r_hand\n"
      "    frame: r_hand\n"
      "    stiffness: {linear: 1, angular: 1}\n"
      "    damping: {diagonal: [1, 2, 3]}\n";
  expectError(diag, 6, "control_points[0].damping.diagonal", "expected a list of 6 numbers");
  const std::string rows =
      "model: {file: humanoid.urdf}\n"            // 1
      "control_points:\n"                         // 2
      "  - name: r_hand\n"                        // 3
      "    frame: r_hand\n"                       // 4
      "    stiffness: {linear: 1, angular: 1}\n"  // 5
      "    damping:\n"                            // 6
      "      - [1, 0, 0, 0, 0, 0]\n"              // 7
      "      - [0, 1, 0, 0, 0]\n"                 // 8
      "      - [0, 0, 1, 0, 0, 0]\n"
      "      - [0, 0, 0, 1, 0, 0]\n"
      "      - [0, 0, 0, 0, 1, 0]\n"
      "      - [0, 0, 0, 0, 0, 1]\n";
  expectError(rows, 8, "control_points[0].damping[1]", "expected a row of 6 numbers, got 5");
}

TEST(SceneErrors, GainsMustBeSymmetricPositiveDefinite) {
  const std::string yaml =
      "model: {file: humanoid.urdf}\n"  // 1
      "control_points:\n"               // 2
      "  - name: r_hand\n"              // 3
      "    frame: r_hand\n"             // 4
      "    stiffness:\n"                // 5
      "      - [1, 0.5, 0, 0, 0, 0]\n"  // 6
      "      - [0, 1, 0, 0, 0, 0]\n"
      "      - [0, 0, 1, 0, 0, 0]\n"
      "      - [0, 0, 0, 1, 0, 0]\n"
      "      - [0, 0, 0, 0, 1, 0]\n"
      "      - [0, 0, 0, 0, 0, 1]\n"
      "    damping: {linear: 1, angular: 1}\n";
  expectError(yaml, 6, "control_points[0].stiffness", "not symmetric");
  std::string indefinite = yaml;
  indefinite.replace(indefinite.find("[1, 0.5,"), 8, "[-1, 0,");
  expectError(indefinite, 6, "control_points[0].stiffness", "not positive definite");
  expectError(kMinimal.substr(0, kMinimal.find("    damping")) +
                  "    damping: {linear: 1, angular: 1, diagonal: [1, 1, 1, 1, 1, 1]}\n",
              7, "control_points[0].damping", "either linear and angular, or diagonal");
}

TEST(SceneErrors, Targets) {
  expectError(kMinimal +
                  "    target:\n"                                 // 8
                  "      waypoints:\n"                            // 9
                  "        - {t: 1.0, position: [0, 0, 0]}\n"     // 10
                  "        - {t: 1.0, position: [0, 0, 0.1]}\n",  // 11
              11, "control_points[0].target.waypoints[1].t",
              "must be > the previous waypoint's t (1), got 1.0");
  expectError(kMinimal + "    target: {hold: true, pose: {position: [0, 0, 0]}}\n", 8,
              "control_points[0].target.pose", "exactly one of hold, pose, waypoints, sine");
  expectError(kMinimal + "    target: {relative: false}\n", 8, "control_points[0].target",
              "give exactly one of hold, pose, waypoints, sine");
  expectError(kMinimal + "    target: {hold: false}\n", 8, "control_points[0].target.hold",
              "must be true");
  expectError(kMinimal + "    target: {start: -1, hold: true}\n", 8,
              "control_points[0].target.start", "must be >= 0, got -1");
  expectError(kMinimal + "    target: {sine: {amplitude: [0, 0, 1], frequency_hz: 0}}\n", 8,
              "control_points[0].target.sine.frequency_hz", "must be > 0, got 0");
  expectError(kMinimal + "    target: {waypoints: []}\n", 8, "control_points[0].target.waypoints",
              "needs at least one waypoint");
}

TEST(SceneErrors, NothingThrows) {
  // Odd inputs: errors, never exceptions.
  for (const char* yaml : {"{", "[", "? [a, b]\n: 1\n", "*alias\n", "model: &a {file: x}\nb: *a\n",
                           "\t\tmodel:\n", "---\n---\n", "!!binary x\n"}) {
    Expected<Scene> s = loadSceneString(yaml);
    EXPECT_FALSE(s) << yaml;
  }
  expectError("? [a, b]\n: 1\n", 1, "", "keys must be names");
}

// The targets are evaluated in the cycle from fixed storage: more waypoints than
// it holds are refused at load, naming the line and the field.
TEST(SceneHostile, WaypointsFitTheirFixedStorage) {
  const auto scene = [](std::size_t n) {
    std::string yaml = kMinimal + "    target:\n      waypoints:\n";
    for (std::size_t i = 0; i < n; ++i) {
      yaml += "        - {t: " + std::to_string(i) + ", position: [0, 0, 0]}\n";
    }
    return yaml;
  };
  Expected<Scene> ok = loadSceneString(scene(control::kMaxWaypoints), "test.yaml");
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->targets[0].waypoints.size(), control::kMaxWaypoints);
  expectError(scene(control::kMaxWaypoints + 1), 10, "control_points[0].target.waypoints",
              "at most 64 waypoints");
}

// ---- initialConfiguration ----

TEST(InitialConfiguration, ValuesLandAtTheirCoordinates) {
  const sim::Model model = humanoid();
  Expected<Scene> s = loadSceneString(kMinimal +
                                          "initial:\n"
                                          "  r_elbow: 0.3\n"
                                          "  l_shoulder: [0, 0, 1.2, 1.6]\n"
                                          "  root_joint: [0.1, -0.2, 0.9, 0, 0, 0, 2]\n",
                                      "init.yaml");
  ASSERT_TRUE(s) << s.error().message;
  Expected<sim::ConfigVector> q = initialConfiguration(*s, model);
  ASSERT_TRUE(q) << q.error().message;
  ASSERT_EQ(q->size(), model.nq);

  sim::ConfigVector expected = model.neutral();
  const std::size_t elbow = model.findJoint("r_elbow").value();
  const std::size_t shoulder = model.findJoint("l_shoulder").value();
  const std::size_t root = model.findJoint("root_joint").value();
  ASSERT_EQ(model.joint_type[shoulder], sim::JointType::kSpherical);
  ASSERT_EQ(model.joint_type[root], sim::JointType::kFree);
  expected[model.idx_q[elbow]] = 0.3;
  expected.segment<4>(model.idx_q[shoulder]) << 0, 0, 0.6, 0.8;  // normalised
  expected.segment<7>(model.idx_q[root]) << 0.1, -0.2, 0.9, 0, 0, 0, 1;
  EXPECT_TRUE(q->isApprox(expected, 1e-15)) << q->transpose() << "\n" << expected.transpose();
}

TEST(InitialConfiguration, Errors) {
  const sim::Model model = humanoid();
  Scene s;
  s.source = "init.yaml";
  const auto errorFor = [&](const std::string& joint, std::vector<double> values) {
    s.initial_q = {control::NamedJointValue{joint, std::move(values)}};
    Expected<sim::ConfigVector> q = initialConfiguration(s, model);
    EXPECT_FALSE(q) << joint;
    return q ? std::string() : q.error().message;
  };
  std::string msg = errorFor("r_elbw", {0.1});
  EXPECT_TRUE(contains(msg, "init.yaml: initial.r_elbw: no joint 'r_elbw'")) << msg;
  msg = errorFor("r_elbow", {0.1, 0.2});
  EXPECT_TRUE(contains(msg, "init.yaml: initial.r_elbow: a revolute joint takes 1 value")) << msg;
  EXPECT_TRUE(contains(msg, "got 2")) << msg;
  msg = errorFor("l_shoulder", {0.0, 0.0, 1.0});
  EXPECT_TRUE(contains(msg, "initial.l_shoulder: a spherical joint takes 4 values")) << msg;
  msg = errorFor("root_joint", {0, 0, 0, 0, 0, 0});
  EXPECT_TRUE(contains(msg, "initial.root_joint: a free joint takes 7 values")) << msg;
  msg = errorFor("l_shoulder", {0, 0, 0, 0});
  EXPECT_TRUE(contains(msg, "initial.l_shoulder: the quaternion")) << msg;
  msg = errorFor("r_hand_joint", {});
  EXPECT_TRUE(contains(msg, "initial.r_hand_joint: 'r_hand_joint' is a fixed joint")) << msg;
  msg = errorFor("r_elbow", {std::nan("")});
  EXPECT_TRUE(contains(msg, "initial.r_elbow: the values must be finite")) << msg;
}

// ---- hostile and careless scenes: refused at load, naming the line and the field ----

TEST(SceneHostile, NamesAreLettersDigitsAndDashes) {
  // a name reaches gnuplot's titles: one that could close a quote is refused
  std::string yaml = kMinimal;
  yaml.replace(yaml.find("name: r_hand"), 12, "name: \"x' ; system(\\\"touch F\\\") ; print '\"");
  const std::string msg = errorOf(yaml);
  EXPECT_TRUE(contains(msg, "test.yaml:4: control_points[0].name: ")) << msg;
  EXPECT_TRUE(contains(msg, "letters, digits")) << msg;
  yaml = kMinimal;
  yaml.replace(yaml.find("name: r_hand"), 12, "name: \"a\\nb\"");
  const std::string nl = errorOf(yaml);
  EXPECT_TRUE(contains(nl, "'a\\x0ab'")) << nl;  // shown escaped, on one line
  EXPECT_FALSE(contains(nl, "\n")) << nl;
  expectError(kMinimal + "wrench_ports:\n  - {name: \"a b\", frame: head}\n", 9,
              "wrench_ports[0].name", "is not a name");
  expectError(kMinimal + "wrench_ports:\n  - {name: " + std::string(65, 'a') + ", frame: head}\n",
              9, "wrench_ports[0].name", "at most 64 characters");
  EXPECT_TRUE(isSafeName("r_hand.tip-2"));
  EXPECT_FALSE(isSafeName(""));
  EXPECT_FALSE(isSafeName("it's"));
  EXPECT_FALSE(isSafeName("a`b`"));
}

TEST(SceneHostile, ExplicitTagsAreRespected) {
  expectError(kMinimal + "duration: !!str 0.2\n", 8, "duration",
              "expected a number, got '0.2' tagged !!str");
  expectError(kMinimal + "controller:\n  joint_limits: !!str true\n", 9, "controller.joint_limits",
              "expected true or false, got 'true' tagged !!str");
  expectError(kMinimal + "controller:\n  lcp: {max_iterations: !!float 5}\n", 9,
              "controller.lcp.max_iterations", "expected an integer");
  expectError(kMinimal + "controller:\n  integrator: !custom lie_euler\n", 9,
              "controller.integrator", "tagged !custom");
  expectError(kMinimal + "description: !!int 5\n", 8, "description", "expected a string");
  // the tag of the type itself is fine
  auto ok = loadSceneString(kMinimal + "duration: !!float 0.5\ndescription: !!str x\n");
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->duration_s, 0.5);
}

TEST(SceneHostile, OneDocumentPerFile) {
  EXPECT_EQ(errorOf(kMinimal + "duration: 0.1\n---\nduration: 7\n"),
            "test.yaml:9: a second YAML document: a scene file holds one (remove the '---' and "
            "what follows, or split the file)");
  EXPECT_TRUE(contains(errorOf(kMinimal + "---\n"), "test.yaml:8: a second YAML document"));
  // an explicit start and end of the one document are fine
  EXPECT_TRUE(loadSceneString("---\n" + kMinimal + "...\n"));
}

TEST(SceneHostile, NestingIsLimited) {
  for (const int depth : {kMaxSceneDepth + 1, 500}) {
    const std::string yaml = kMinimal + "description: " + std::string(std::size_t(depth), '[') +
                             std::string(std::size_t(depth), ']') + "\n";
    const std::string msg = errorOf(yaml);
    EXPECT_TRUE(contains(msg, "test.yaml:8: nested deeper than 32 levels")) << depth << ": " << msg;
  }
  std::string block = kMinimal + "description:";
  for (int i = 1; i < 300; ++i) block += "\n" + std::string(std::size_t(i), ' ') + "a:";
  block += " 1\n";
  const std::string msg = errorOf(block);
  EXPECT_TRUE(contains(msg, "test.yaml:")) << msg;
  EXPECT_TRUE(contains(msg, "nested deeper than 32 levels")) << msg;
  // an alias is one node, not its expansion: a laughs bomb stays cheap and is refused
  // for what it is (a description must be a string), not for its size
  std::string bomb = kMinimal + "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 12; ++i) {
    bomb += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [";
    for (int k = 0; k < 10; ++k) bomb += std::string(k ? ", " : "") + "*a" + std::to_string(i - 1);
    bomb += "]\n";
  }
  EXPECT_TRUE(contains(errorOf(bomb), "unknown key 'a0'"));
}

TEST(SceneHostile, DurationAndStepDoTheWorkTheyClaim) {
  expectError(kMinimal + "duration: 1e308\n", 8, "duration", "must be in (0, 3600], got 1e308");
  expectError(kMinimal + "duration: 1e16\n", 8, "duration", "must be in (0, 3600], got 1e16");
  expectError(kMinimal + "duration: 1e9\n", 8, "duration", "must be in (0, 3600], got 1e9");
  expectError(kMinimal + "controller: {dt: 1e-300}\n", 8, "controller.dt",
              "must be in [1e-05, 0.1], got 1e-300");
  expectError(kMinimal + "duration: 0.0004\n", 8, "duration", "less than one step");
  expectError(kMinimal + "duration: 3600\ncontroller: {dt: 1e-5}\n", 8, "duration",
              "more than 10000000 (kMaxSteps)");
  // the step's own default duration against a dt given: blames controller
  expectError(kMinimal + "controller: {dt: 0.0001}\nduration: 2000\n", 9, "duration",
              "more than 10000000");
  auto n = runSteps(5.0, 1e-3, "duration", "controller.dt");
  ASSERT_TRUE(n);
  EXPECT_EQ(*n, 5000);
  EXPECT_TRUE(contains(runSteps(1e-300, 1e-3, "--duration", "controller.dt").error().message,
                       "--duration = 1e-300 s at controller.dt = 0.001 s: less than one step"));
  EXPECT_FALSE(runSteps(1e16, 1e-3, "d", "dt"));  // beyond an int64's range: refused, not wrapped
  EXPECT_FALSE(runSteps(std::nan(""), 1e-3, "d", "dt"));
  EXPECT_FALSE(runSteps(1.0, 0.0, "d", "dt"));
}

TEST(SceneHostile, GainsAndDampingInRange) {
  std::string yaml = kMinimal;
  yaml.replace(yaml.find("linear: 40,"), 10, "linear: 1e300");
  expectError(yaml, 7, "control_points[0].damping.linear", "must be in (0, 1e+09], got 1e300");
  // a spring faster than the step diverges (K = 1e6 N/m on B_c = 40 N·s/m: 40 us < 1 ms)
  yaml = kMinimal;
  yaml.replace(yaml.find("linear: 400"), 11, "linear: 1e6");
  expectError(yaml, 6, "control_points[0].stiffness", "shorter than one step");
  expectError(kMinimal + "dynamics: {revolute: 1e-300}\n", 8, "dynamics.revolute",
              "must be in [1e-06, 1e+09], got 1e-300");
  expectError(kMinimal + "dynamics: {joints: {l_shoulder: [1e300, 0, 0, 0, 1, 0, 0, 0, 1]}}\n", 8,
              "dynamics.joints.l_shoulder[0]", "must be in [-1e+09, 1e+09]");
  expectError(kMinimal + "controller: {lcp: {max_iterations: 2000000000}}\n", 8,
              "controller.lcp.max_iterations", "must be in [1, 100000]");
  expectError("model: {file: humanoid.urdf, scale: 1e9}\ncontrol_points: []\n", 1, "model.scale",
              "must be in [0.001, 1000], got 1e9");
}

TEST(SceneHostile, TargetsTheControllerCanFollow) {
  expectError(kMinimal + "    target: {sine: {amplitude: [0.01, 0, 0], frequency_hz: 1e308}}\n", 8,
              "control_points[0].target.sine.frequency_hz",
              "must be <= 500 Hz, half the step rate 1/controller.dt (dt = 0.001 s), got 1e308");
  expectError(kMinimal + "    target: {pose: {position: [1e308, 0, 0]}}\n", 8,
              "control_points[0].target.pose.position[0]", "must be in [-1000, 1000] m, got 1e308");
  expectError(kMinimal +
                  "    target: {sine: {amplitude: [0, 0, 0], frequency_hz: 1, offset: [0, "
                  "-2e3, 0]}}\n",
              8, "control_points[0].target.sine.offset[1]", "must be in [-1000, 1000] m");
}

TEST(SceneHostile, FilesThatAreNotSceneFiles) {
  for (const char* path : {"/dev/zero", "/dev/null", "/"}) {
    const Expected<Scene> s = loadSceneFile(path);
    ASSERT_FALSE(s) << path;
    EXPECT_TRUE(contains(s.error().message, std::string("'") + path + "'")) << s.error().message;
    EXPECT_TRUE(contains(s.error().message, "not a regular file")) << s.error().message;
  }
}

}  // namespace
}  // namespace hc::scenario
