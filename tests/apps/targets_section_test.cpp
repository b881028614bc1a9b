// The coupling scene's `targets:` section (apps/hc_couple/SCENE.md,
// hc/app/targets_section.hpp): every key lands in coupling::TargetGateConfig,
// the section's top keys are every point's defaults and a point's own override
// them; without the section there is no gate; bad values name the file, the line
// and the field.

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include "hc/app/couple_scene.hpp"
#include "hc/coupling/target_gate.hpp"

namespace hc::app {
namespace {

bool has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// two control points, lines 1-12; the targets section starts at line 13
const std::string kScene =
    "model:\n"                                     // 1
    "  file: humanoid.urdf\n"                      // 2
    "control_points:\n"                            // 3
    "  - name: r_hand\n"                           // 4
    "    frame: r_hand\n"                          // 5
    "    stiffness: {linear: 600, angular: 10}\n"  // 6
    "    damping: {linear: 30, angular: 1}\n"      // 7
    "  - name: l_hand\n"                           // 8
    "    frame: l_hand\n"                          // 9
    "    stiffness: {linear: 100, angular: 5}\n"   // 10
    "    damping: {linear: 10, angular: 0.5}\n"    // 11
    "hand: r_hand\n";                              // 12

const std::string kTargets =
    "targets:\n"                                                        // 13
    "  max_age_s: 0.04\n"                                               // 14
    "  max_future_skew_s: 0.002\n"                                      // 15
    "  quaternion_tolerance: 0.05\n"                                    // 16
    "  liveness_timeout_s: 0.3\n"                                       // 17
    "  max_speed_m_s: 1.5\n"                                            // 18
    "  rate_hz: 250\n"                                                  // 19
    "  points:\n"                                                       // 20
    "    - name: l_hand\n"                                              // 21
    "      workspace: {min: [0.1, -0.2, 0.5], max: [0.6, 0.4, 1.4]}\n"  // 22
    "      max_rate_rad_s: 4\n"                                         // 23
    "      jump_tolerance_m: 0.01\n"                                    // 24
    "      jump_tolerance_rad: 0.03\n"                                  // 25
    "      rate_burst: 8\n"                                             // 26
    "      on_silence: release\n"                                       // 27
    "    - name: r_hand\n"                                              // 28
    "      workspace: {min: [0, -0.6, 0.5], max: [0.7, 0, 1.5]}\n"      // 29
    "      rate_hz: 500\n";                                             // 30

TEST(TargetsSection, EveryKeyLandsInTheGatesConfig) {
  Expected<CoupleScene> s = loadCoupleSceneString(kScene + kTargets, "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE(s->targets.has_value());
  const coupling::TargetGateConfig& c = *s->targets;
  EXPECT_EQ(c.max_age_s, 0.04);
  EXPECT_EQ(c.max_future_skew_s, 0.002);
  EXPECT_EQ(c.quaternion_tolerance, 0.05);
  EXPECT_EQ(c.liveness_timeout_s, 0.3);
  ASSERT_EQ(c.points.size(), 2u);
  const coupling::TargetPointLimits& l = c.points[0];  // file order, not the scene's
  EXPECT_EQ(l.name, "l_hand");
  EXPECT_EQ(l.workspace_min_m, sim::Vec3(0.1, -0.2, 0.5));
  EXPECT_EQ(l.workspace_max_m, sim::Vec3(0.6, 0.4, 1.4));
  EXPECT_EQ(l.max_speed_m_s, 1.5);  // the section's default
  EXPECT_EQ(l.max_rate_rad_s, 4.0);
  EXPECT_EQ(l.jump_tolerance_m, 0.01);
  EXPECT_EQ(l.jump_tolerance_rad, 0.03);
  EXPECT_EQ(l.rate_hz, 250.0);  // the section's default
  EXPECT_EQ(l.rate_burst, 8.0);
  EXPECT_EQ(l.fallback, coupling::TargetFallback::kRelease);
  const coupling::TargetPointLimits& r = c.points[1];
  EXPECT_EQ(r.name, "r_hand");
  EXPECT_EQ(r.rate_hz, 500.0);  // its own overrides the section's
  EXPECT_EQ(r.max_speed_m_s, 1.5);
  // the library's defaults where neither says
  const coupling::TargetPointLimits lib;
  EXPECT_EQ(r.max_rate_rad_s, lib.max_rate_rad_s);
  EXPECT_EQ(r.rate_burst, lib.rate_burst);
  EXPECT_EQ(r.fallback, coupling::TargetFallback::kHold);
  // and it makes a gate
  Expected<coupling::TargetGate> g = coupling::TargetGate::create(c);
  ASSERT_TRUE(g) << g.error().message;
  EXPECT_EQ(g->indexOf("r_hand"), 1);
}

TEST(TargetsSection, TheExampleInSceneMdReads) {
  // the yaml block after SCENE.md's "## `targets`" heading, on this file's scene
  std::ifstream f(std::string(HC_COUPLE_SCENES_DIR) + "/../SCENE.md");
  ASSERT_TRUE(f) << "SCENE.md not found";
  std::stringstream text;
  text << f.rdbuf();
  const std::string md = text.str();
  const std::size_t section = md.find("## `targets`");
  ASSERT_NE(section, std::string::npos);
  const std::size_t open = md.find("```yaml\n", section);
  ASSERT_NE(open, std::string::npos);
  const std::size_t close = md.find("```", open + 8);
  ASSERT_NE(close, std::string::npos);
  const std::string example = md.substr(open + 8, close - open - 8);
  Expected<CoupleScene> s = loadCoupleSceneString(kScene + example, "SCENE.md");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE(s->targets.has_value());
  ASSERT_EQ(s->targets->points.size(), 2u);
  EXPECT_EQ(s->targets->points[1].fallback, coupling::TargetFallback::kRelease);
  EXPECT_EQ(s->targets->points[1].rate_hz, 250.0);
}

TEST(TargetsSection, NoSectionNoGate) {
  Expected<CoupleScene> s = loadCoupleSceneString(kScene, "c.yaml");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_FALSE(s->targets.has_value());
}

void expectError(const std::string& targets, int line, const std::string& field,
                 const std::string& what) {
  Expected<CoupleScene> s = loadCoupleSceneString(kScene + targets, "c.yaml");
  ASSERT_FALSE(s) << targets;
  const std::string& msg = s.error().message;
  const std::string where = "c.yaml:" + std::to_string(line) + ": ";
  EXPECT_TRUE(has(msg, where)) << "want '" << where << "' in: " << msg;
  EXPECT_TRUE(has(msg, field)) << "want '" << field << "' in: " << msg;
  EXPECT_TRUE(has(msg, what)) << "want '" << what << "' in: " << msg;
}

TEST(TargetsSection, ErrorsNameTheLineAndTheField) {
  const std::string box = "      workspace: {min: [0, 0, 0], max: [1, 1, 1]}\n";
  expectError("targets:\n  points:\n    - name: pelvis\n" + box, 15, "targets.points[0].name",
              "'pelvis' is not a control point of this scene (control points: r_hand, l_hand)");
  expectError("targets:\n  points:\n    - name: r_hand\n" + box + "    - name: r_hand\n" + box, 17,
              "targets.points[1].name", "listed twice");
  expectError("targets:\n  points:\n    - name: r_hand\n", 15, "workspace", "required");
  expectError(
      "targets:\n  points:\n    - name: r_hand\n"
      "      workspace: {min: [0, 0, 0], max: [1, -1, 1]}\n",
      16, "targets.points[0].workspace.max", "y is -1 < 0");
  expectError("targets:\n  max_age_s: 0\n  points:\n    - name: r_hand\n" + box, 14,
              "targets.max_age_s", "must be in (0, 1e+06], got 0");
  expectError("targets:\n  quaternion_tolerance: 1\n  points:\n    - name: r_hand\n" + box, 14,
              "targets.quaternion_tolerance", "must be in (0, 1), got 1");
  expectError("targets:\n  rate_burst: 0.5\n  points:\n    - name: r_hand\n" + box, 14,
              "targets.rate_burst", "must be in [1, 1e+06], got 0.5");
  expectError("targets:\n  points:\n    - name: r_hand\n" + box + "      max_speed_m_s: -1\n", 17,
              "targets.points[0].max_speed_m_s", "must be > 0, got -1");
  expectError("targets:\n  points:\n    - name: r_hand\n" + box + "      on_silence: drop\n", 17,
              "targets.points[0].on_silence", "hold, release");
  expectError("targets:\n  points:\n    - name: r_hand\n" + box + "      frame: world\n", 17,
              "targets.points[0].frame", "unknown key 'frame'");
  expectError("targets:\n  points: []\n", 14, "targets.points", "1 to 16");
  expectError("targets:\n  max_age_s: 0.05\n", 14, "targets.points", "required");
}

}  // namespace
}  // namespace hc::app
