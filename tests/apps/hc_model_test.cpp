// Tests of hc-model: the command line, the parsing of --q into a configuration,
// the info and fk reports, and the built program run end to end on the URDF
// fixtures of tests/apps/data (and on the shipped humanoid).

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "config.hpp"
#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "hc/sim/urdf.hpp"
#include "inspect.hpp"
#include "program_runner.hpp"

namespace hc::inspect {
namespace {

using nlohmann::json;

const std::string kDataDir = HC_MODEL_TEST_DATA_DIR;
const std::string kPlanarArm = kDataDir + "/planar_arm.urdf";
const std::string kBallArm = kDataDir + "/ball_arm.urdf";

// planar_arm.urdf: shoulder 0.1 m above the base, links kL1 and kL2, tool yaw kToolYaw.
constexpr double kL1 = 0.5;
constexpr double kL2 = 0.3;
constexpr double kShoulderZ = 0.1;
constexpr double kToolYaw = 0.25;
constexpr double kTol = 1e-12;

sim::Model load(const std::string& path, bool free_floating = false, double scale = 1.0) {
  sim::UrdfOptions o;
  o.free_floating_root = free_floating;
  o.scale = scale;
  auto m = sim::loadUrdfFile(path, o);
  EXPECT_TRUE(m) << m.error().message;
  return m ? std::move(*m) : sim::Model();
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

sim::Mat3 rotZ(double a) { return Eigen::AngleAxisd(a, sim::Vec3::UnitZ()).toRotationMatrix(); }

sim::Vec3 vec3(const json& j) {
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

sim::Mat3 mat3(const json& rows) {
  sim::Mat3 m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = rows.at(r).at(c).get<double>();
  }
  return m;
}

double maxAbs(const Eigen::MatrixXd& m) { return m.size() == 0 ? 0.0 : m.cwiseAbs().maxCoeff(); }

// J of a "frames" entry of `hc-model fk --json`, checked to be 6 x nv.
Eigen::MatrixXd jacobian(const json& rows, int nv) {
  EXPECT_EQ(rows.size(), 6u);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(6, nv);
  for (int r = 0; r < 6 && r < static_cast<int>(rows.size()); ++r) {
    EXPECT_EQ(rows[r].size(), static_cast<std::size_t>(nv)) << "row " << r;
    for (int c = 0; c < nv && c < static_cast<int>(rows[r].size()); ++c) {
      J(r, c) = rows[r][c].get<double>();
    }
  }
  return J;
}

// The tool frame of the planar arm at (q1, q2), by hand.
struct PlanarTool {
  sim::Vec3 p;
  sim::Mat3 R;
  Eigen::MatrixXd J;  // 6 x 2
};

PlanarTool planarTool(double q1, double q2) {
  const double c1 = std::cos(q1), s1 = std::sin(q1);
  const double c12 = std::cos(q1 + q2), s12 = std::sin(q1 + q2);
  PlanarTool t;
  t.p = {kL1 * c1 + kL2 * c12, kL1 * s1 + kL2 * s12, kShoulderZ};
  t.R = rotZ(q1 + q2 + kToolYaw);
  t.J = Eigen::MatrixXd::Zero(6, 2);
  t.J.col(0) << -kL1 * s1 - kL2 * s12, kL1 * c1 + kL2 * c12, 0, 0, 0, 1;
  t.J.col(1) << -kL2 * s12, kL2 * c12, 0, 0, 0, 1;
  return t;
}

// ---- command line ----

Expected<Command> parse(std::vector<std::string> args) { return parseCommandLine(args); }

TEST(HcModelArgs, InfoAndFkWithEveryOption) {
  auto c = parse({"info", "arm.urdf"});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->kind, CommandKind::kInfo);
  EXPECT_EQ(c->load.path, "arm.urdf");
  EXPECT_FALSE(c->load.free_floating);
  EXPECT_EQ(c->load.scale, 1.0);
  EXPECT_FALSE(c->json);

  c = parse({"info", "--json", "arm.urdf", "--free-floating", "--scale=1.3"});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_TRUE(c->json);
  EXPECT_TRUE(c->load.free_floating);
  EXPECT_DOUBLE_EQ(c->load.scale, 1.3);

  c = parse({"fk", "arm.urdf", "--q", R"({"elbow": 0.5})", "--frames", "tool,world", "--json",
             "--scale", "2e-1"});
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->kind, CommandKind::kFk);
  ASSERT_TRUE(c->q);
  EXPECT_EQ(*c->q, R"({"elbow": 0.5})");
  EXPECT_EQ(c->frames, (std::vector<std::string>{"tool", "world"}));
  EXPECT_TRUE(c->json);
  EXPECT_DOUBLE_EQ(c->load.scale, 0.2);

  c = parse({"fk", "arm.urdf"});
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->q);
  EXPECT_TRUE(c->frames.empty());
}

TEST(HcModelArgs, Help) {
  EXPECT_EQ(parse({"--help"})->kind, CommandKind::kUsage);
  EXPECT_EQ(parse({"-h"})->kind, CommandKind::kUsage);
  EXPECT_EQ(parse({"info", "--help"})->kind, CommandKind::kInfoUsage);
  EXPECT_EQ(parse({"fk", "-h"})->kind, CommandKind::kFkUsage);
  EXPECT_EQ(parse({"fk", "arm.urdf", "--help"})->kind, CommandKind::kFkUsage);
  EXPECT_TRUE(contains(usageText(), "info"));
  EXPECT_TRUE(contains(usageText(), "fk"));
  EXPECT_TRUE(contains(infoUsageText(), "--free-floating"));
  EXPECT_TRUE(contains(fkUsageText(), "--frames"));
  EXPECT_TRUE(contains(fkUsageText(), "world-aligned"));
}

TEST(HcModelArgs, ErrorsNameTheOptionAndTheProblem) {
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> expected;  // all in the message
  };
  const std::vector<Case> cases = {
      {{}, {"no command"}},
      {{"frobnicate"}, {"unknown command 'frobnicate'"}},
      {{"--bogus"}, {"unknown option --bogus"}},
      {{"info"}, {"info", "no model file"}},
      {{"info", "a.urdf", "b.urdf"}, {"unexpected argument 'b.urdf'"}},
      {{"info", "a.urdf", "--bogus"}, {"unknown option --bogus"}},
      {{"info", "a.urdf", "--frames", "x"}, {"unknown option --frames"}},
      {{"info", "a.urdf", "--q", "{}"}, {"unknown option --q"}},
      {{"info", "a.urdf", "--json=yes"}, {"--json", "takes no value"}},
      {{"info", "a.urdf", "--scale"}, {"--scale", "needs a value"}},
      {{"info", "a.urdf", "--scale", "big"}, {"--scale", "'big' is not a number"}},
      {{"info", "a.urdf", "--scale", "0"}, {"--scale", "not in [0.001, 1000]"}},
      {{"info", "a.urdf", "--scale", "-1"}, {"--scale", "not in [0.001, 1000]"}},
      // the range is checked on the value given: 1e-300 makes every mass 0, 1e9 the
      // inertias (x s^5) infinite
      {{"info", "a.urdf", "--scale", "1e-300"}, {"--scale", "1e-300 is not in [0.001, 1000]"}},
      {{"info", "a.urdf", "--scale", "1e9"}, {"--scale", "1e9 is not in [0.001, 1000]"}},
      // the argument reader: an option once, never empty
      {{"info", "a.urdf", "--scale", "2", "--scale", "3"}, {"--scale is given twice"}},
      {{"info", "a.urdf", "--json", "--json"}, {"--json is given twice"}},
      {{"fk", "a.urdf", "--q", ""}, {"--q needs a value (it is empty)"}},
      {{"fk", "a.urdf", "--frames="}, {"--frames needs a value"}},
      {{"info", "a.urdf", "--scale", "inf"}, {"--scale", "not a finite number"}},
      {{"info", "a.urdf", "--scale", "1.5x"}, {"--scale", "not a number"}},
      {{"fk", "a.urdf", "--q"}, {"fk", "--q", "needs a value"}},
      {{"fk", "a.urdf", "--frames", "a,,b"}, {"--frames", "empty frame name"}},
      {{"fk", "a.urdf", "--frames", "a,"}, {"--frames", "empty frame name"}},
      {{"fk", "a.urdf", "--frames", "a,b,a"}, {"--frames", "'a' is given twice"}},
  };
  for (const Case& c : cases) {
    auto r = parseCommandLine(c.args);
    std::string joined;
    for (const std::string& a : c.args) joined += a + " ";
    ASSERT_FALSE(r) << joined;
    EXPECT_EQ(r.error().code, StatusCode::kInvalidArgument) << joined;
    for (const std::string& e : c.expected) {
      EXPECT_TRUE(contains(r.error().message, e))
          << joined << "-> '" << r.error().message << "' lacks '" << e << "'";
    }
  }
}

// ---- --q ----

TEST(HcModelConfig, NamedJointsAreSetTheOthersAreZero) {
  const sim::Model m = load(kPlanarArm);
  ASSERT_EQ(m.nq, 2);
  auto c = parseConfiguration(m, R"({"elbow": -1.25})");
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_EQ(c->q.size(), 2);
  EXPECT_EQ(c->q[0], 0.0);
  EXPECT_EQ(c->q[1], -1.25);
  EXPECT_TRUE(c->notes.empty());

  c = parseConfiguration(m, R"({"shoulder": 1, "elbow": 2e-1})");  // an integer is a number
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->q[0], 1.0);
  EXPECT_EQ(c->q[1], 0.2);

  c = parseConfiguration(m, " {} ");
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->q, m.neutral());

  c = parseConfiguration(m, R"({"shoulder": 3.0})");  // beyond [-2.5, 2.5]: said, not refused
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->q[0], 3.0);
  ASSERT_EQ(c->notes.size(), 1u);
  EXPECT_TRUE(contains(c->notes[0], "shoulder")) << c->notes[0];
  EXPECT_TRUE(contains(c->notes[0], "limits")) << c->notes[0];
}

TEST(HcModelConfig, SphericalAndFreeValues) {
  const sim::Model m = load(kBallArm, /*free_floating=*/true);
  const auto root = m.findJoint("root_joint");
  const auto ball = m.findJoint("ball");
  const auto slide = m.findJoint("slide");
  ASSERT_TRUE(root && ball && slide);
  ASSERT_EQ(m.joint_type[*root], sim::JointType::kFree);
  ASSERT_EQ(m.joint_type[*ball], sim::JointType::kSpherical);
  const int iq_root = m.idx_q[*root];
  const int iq_ball = m.idx_q[*ball];

  const sim::Vec3 w(0.3, -0.2, 0.5);
  const sim::Quat expected(Eigen::AngleAxisd(w.norm(), w.normalized()));

  // a rotation vector, and the same rotation as a quaternion scaled by 2
  auto by_vector = parseConfiguration(m, R"({"ball": [0.3, -0.2, 0.5]})");
  ASSERT_TRUE(by_vector) << by_vector.error().message;
  const json quat =
      json::array({2 * expected.x(), 2 * expected.y(), 2 * expected.z(), 2 * expected.w()});
  auto by_quat = parseConfiguration(m, json{{"ball", quat}}.dump());
  ASSERT_TRUE(by_quat) << by_quat.error().message;
  for (const auto* c : {&*by_vector, &*by_quat}) {
    const Eigen::Vector4d got = c->q.segment<4>(iq_ball);
    EXPECT_LE((got - expected.coeffs()).cwiseAbs().maxCoeff(), kTol) << got.transpose();
    EXPECT_TRUE(c->notes.empty());
  }
  // huge or tiny quaternions normalise all the same
  for (const char* text :
       {R"({"ball": [0, 0, 1e300, 1e300]})", R"({"ball": [0, 0, 1e-300, 1e-300]})"}) {
    auto c = parseConfiguration(m, text);
    ASSERT_TRUE(c) << c.error().message;
    const Eigen::Vector4d got = c->q.segment<4>(iq_ball);
    EXPECT_LE((got - Eigen::Vector4d(0, 0, std::sqrt(0.5), std::sqrt(0.5))).cwiseAbs().maxCoeff(),
              kTol)
        << text;
  }
  // beyond <hc_spherical max_angle="1.2">: said, not refused
  auto beyond = parseConfiguration(m, R"({"ball": [0, 1.5, 0]})");
  ASSERT_TRUE(beyond) << beyond.error().message;
  ASSERT_EQ(beyond->notes.size(), 1u);
  EXPECT_TRUE(contains(beyond->notes[0], "'ball' is rotated by 1.5 rad")) << beyond->notes[0];

  // free: 7 (position + quaternion) and 6 (position + rotation vector)
  auto seven = parseConfiguration(
      m, json{{"root_joint",
               json::array({1, 2, 3, expected.x(), expected.y(), expected.z(), expected.w()})}}
             .dump());
  ASSERT_TRUE(seven) << seven.error().message;
  auto six = parseConfiguration(m, R"({"root_joint": [1, 2, 3, 0.3, -0.2, 0.5]})");
  ASSERT_TRUE(six) << six.error().message;
  for (const auto* c : {&*seven, &*six}) {
    EXPECT_EQ(c->q.segment<3>(iq_root), sim::Vec3(1, 2, 3));
    const Eigen::Vector4d got = c->q.segment<4>(iq_root + 3);
    EXPECT_LE((got - expected.coeffs()).cwiseAbs().maxCoeff(), kTol) << got.transpose();
    EXPECT_EQ(c->q.segment<4>(iq_ball), Eigen::Vector4d(0, 0, 0, 1));  // not named: identity
  }
}

TEST(HcModelConfig, ErrorsNameTheCulprit) {
  const sim::Model m = load(kBallArm, /*free_floating=*/true);
  struct Case {
    std::string q;
    std::vector<std::string> expected;
  };
  const std::vector<Case> cases = {
      {R"({"elbo": 1})", {"--q", "unknown joint 'elbo'"}},
      {R"({"universe": 1})", {"unknown joint 'universe'"}},
      {R"({"tip_joint": 0})", {"joint 'tip_joint' (fixed)", "takes no value"}},
      {R"({"slide": [0.1]})", {"joint 'slide' (prismatic)", "a number [m]", "an array of 1"}},
      {R"({"slide": "0.1"})", {"joint 'slide'", "a string"}},
      {R"({"slide": true})", {"joint 'slide'", "a boolean"}},
      {R"({"slide": null})", {"joint 'slide'", "null"}},
      {R"({"slide": 1e999})", {"joint 'slide'", "not a finite number"}},
      {R"({"ball": [1, 2]})", {"joint 'ball' (spherical)", "an array of 4", "got an array of 2"}},
      {R"({"ball": 0.5})", {"joint 'ball'", "got a number"}},
      {R"({"ball": [0, 0, 0, 0]})", {"joint 'ball'", "quaternion", "zero"}},
      {R"({"ball": [0, "x", 0]})", {"joint 'ball'", "element 1", "a string"}},
      {R"({"ball": [0, 0, -1e999]})", {"joint 'ball'", "-1e999", "not a finite number"}},
      {R"({"root_joint": [1, 2, 3]})", {"joint 'root_joint' (free)", "an array of 7", "of 3"}},
      {R"({"root_joint": [1, 2, 3, 0, 0, 0, 0]})", {"joint 'root_joint'", "zero"}},
      // ranges on the values given, before a rotation is derived from them: the
      // squared norm of [1e155, 0, 0] is not finite (the pose came out NaN, printed as
      // null); a norm of 1e-320 normalised to whatever its rounding says
      {R"({"ball": [1e155, 0, 0]})",
       {"joint 'ball'", "rotation vector [1e+155, 0, 0] has norm 1e+155 rad, beyond 1e+06 rad"}},
      {R"({"ball": [0, 0, 0, 1e-320]})", {"joint 'ball'", "below 2.22507e-308", "direction"}},
      {R"({"root_joint": [0, 0, 0, 0, 0, 0, 5e-324]})",
       {"joint 'root_joint'", "below 2.22507e-308"}},
      {R"({"root_joint": [1e308, 0, 0, 0, 0, 0]})", {"joint 'root_joint'", "beyond ±1e+06 m"}},
      {R"({"slide": 1e300})", {"joint 'slide' (prismatic)", "1e+300 m is beyond ±1e+06 m"}},
      {R"({"slide": 0.1, "slide": 0.2})", {"joint 'slide' is given twice"}},
      {R"({"slide": 0.1)", {"malformed JSON", "line 1"}},
      {R"({slide: 0.1})", {"malformed JSON", "column 2"}},
      {R"({"slide": NaN})", {"malformed JSON"}},
      {"", {"malformed JSON"}},
      {"[0.1]", {"expected a JSON object", "an array of 1"}},
      {"0.1", {"expected a JSON object", "a number"}},
  };
  for (const Case& c : cases) {
    auto r = parseConfiguration(m, c.q);
    ASSERT_FALSE(r) << c.q;
    EXPECT_EQ(r.error().code, StatusCode::kInvalidArgument) << c.q;
    for (const std::string& e : c.expected) {
      EXPECT_TRUE(contains(r.error().message, e))
          << c.q << " -> '" << r.error().message << "' lacks '" << e << "'";
    }
  }
}

TEST(HcModelConfig, Frames) {
  const sim::Model m = load(kPlanarArm);
  auto all = resolveFrames(m, {});
  ASSERT_TRUE(all);
  EXPECT_EQ(all->size(), m.nframes());
  auto some = resolveFrames(m, {"tool", "world"});
  ASSERT_TRUE(some) << some.error().message;
  EXPECT_EQ(*some, (std::vector<std::size_t>{*m.findFrame("tool"), 0}));
  auto bad = resolveFrames(m, {"tool", "hand"});
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, StatusCode::kInvalidArgument);
  EXPECT_TRUE(contains(bad.error().message, "unknown frame 'hand'")) << bad.error().message;
}

// ---- reports ----

TEST(HcModelReport, InfoJsonDescribesThePlanarArm) {
  const sim::Model m = load(kPlanarArm);
  LoadOptions lo;
  lo.path = "planar_arm.urdf";
  const json j = json::parse(infoJson(m, lo).dump());
  EXPECT_EQ(j["model"], "planar_arm");
  EXPECT_EQ(j["nq"], 2);
  EXPECT_EQ(j["nv"], 2);
  EXPECT_DOUBLE_EQ(j["total_mass_kg"].get<double>(), 4.5);
  EXPECT_EQ(j["jacobian_convention"], kJacobianConvention);
  EXPECT_TRUE(contains(j["jacobian_convention"].get<std::string>(), "world-aligned"));

  const json& shoulder = j["joints"][1];
  EXPECT_EQ(shoulder["name"], "shoulder");
  EXPECT_EQ(shoulder["parent"], "base");
  EXPECT_EQ(shoulder["child"], "upper");
  EXPECT_EQ(vec3(shoulder["axis"]), sim::Vec3::UnitZ());
  EXPECT_EQ(vec3(shoulder["origin"]["p"]), sim::Vec3(0, 0, kShoulderZ));
  EXPECT_DOUBLE_EQ(shoulder["limits"]["lower_rad"].get<double>(), -2.5);
  EXPECT_DOUBLE_EQ(shoulder["limits"]["upper_rad"].get<double>(), 2.5);
  EXPECT_DOUBLE_EQ(shoulder["limits"]["velocity_rad_s"].get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(shoulder["limits"]["effort_N_m"].get<double>(), 40.0);
  const json& elbow = j["joints"][2];
  EXPECT_TRUE(elbow["limits"]["lower_rad"].is_null());  // continuous
  EXPECT_TRUE(elbow["limits"]["upper_rad"].is_null());

  ASSERT_EQ(j["bodies"].size(), m.nbodies);
  EXPECT_EQ(j["bodies"][0]["name"], "world");
  EXPECT_TRUE(j["bodies"][0]["parent"].is_null());

  ASSERT_EQ(j["shapes"].size(), 3u);
  EXPECT_EQ(j["shapes"][0]["name"], "base_box");
  EXPECT_EQ(j["shapes"][0]["type"], "box");
  EXPECT_EQ(vec3(j["shapes"][0]["dimensions"]["size_m"]), sim::Vec3(0.2, 0.2, 0.1));
  EXPECT_EQ(j["shapes"][1]["type"], "capsule");
  EXPECT_EQ(j["shapes"][1]["body"], "upper");
  EXPECT_DOUBLE_EQ(j["shapes"][1]["dimensions"]["radius_m"].get<double>(), 0.04);
  EXPECT_DOUBLE_EQ(j["shapes"][1]["dimensions"]["length_m"].get<double>(), 0.5);
  EXPECT_EQ(j["shapes"][2]["type"], "sphere");

  bool tool = false;
  for (const json& f : j["frames"]) {
    if (f["name"] == "tool") tool = f["body"] == "tool";
  }
  EXPECT_TRUE(tool) << j["frames"].dump();

  const std::string text = infoText(m, lo);
  for (const char* part :
       {"planar_arm", "nq 2, nv 2", "shoulder", "revolute", "tool_joint", "fixed", "base -> upper",
        "[-2.5, 2.5] rad", "base_box", "capsule", "total mass 4.5 kg", kJacobianConvention}) {
    EXPECT_TRUE(contains(text, part)) << part << " not in\n" << text;
  }
}

TEST(HcModelReport, FkMatchesThePlanarArmByHand) {
  const sim::Model m = load(kPlanarArm);
  const double q1 = 0.7, q2 = -1.1;
  sim::ConfigVector q = m.neutral();
  q << q1, q2;
  const auto tool = m.findFrame("tool");
  ASSERT_TRUE(tool);
  const auto kin = computeFrames(m, q, {*tool});
  ASSERT_EQ(kin.size(), 1u);
  const PlanarTool t = planarTool(q1, q2);
  EXPECT_LE((kin[0].placement.p - t.p).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LE((kin[0].placement.R - t.R).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LE(maxAbs(Eigen::MatrixXd(kin[0].J) - t.J), kTol);

  const json j = json::parse(fkJson(m, q, kin).dump());
  EXPECT_EQ(j["nq"], 2);
  EXPECT_EQ(j["nv"], 2);
  EXPECT_EQ(j["q"], json::array({q1, q2}));
  ASSERT_EQ(j["frames"].size(), 1u);
  EXPECT_LE((vec3(j["frames"]["tool"]["p"]) - t.p).cwiseAbs().maxCoeff(), kTol);

  const std::string text = fkText(m, q, kin);
  EXPECT_TRUE(contains(text, "tool (body tool)")) << text;
  EXPECT_TRUE(contains(text, "p [m]")) << text;
  EXPECT_FALSE(contains(text, "J")) << text;
}

TEST(HcModelReport, JsonTextPutsFlatArraysOnOneLine) {
  const nlohmann::ordered_json j = {
      {"b", 1},
      {"a", nlohmann::ordered_json::array({1.5, -2, "x", nullptr, true})},
      {"m", {{1, 2}, {3, 4}}},
      {"e", nlohmann::ordered_json::array()},
      {"o", nlohmann::ordered_json::object()},
      {"s", "quote \" and \\"}};
  const std::string text = jsonText(j);
  EXPECT_EQ(text,
            "{\n"
            "  \"b\": 1,\n"
            "  \"a\": [1.5, -2, \"x\", null, true],\n"
            "  \"m\": [\n"
            "    [1, 2],\n"
            "    [3, 4]\n"
            "  ],\n"
            "  \"e\": [],\n"
            "  \"o\": {},\n"
            "  \"s\": \"quote \\\" and \\\\\"\n"
            "}\n");
  EXPECT_EQ(nlohmann::ordered_json::parse(text), j);
}

// ---- the program, end to end ----

using ModelRun = test::ProgramRun;

ModelRun runModel(const std::vector<std::string>& args) {
  return test::runProgram(HC_MODEL_EXE, args);
}

json parseOut(const ModelRun& b) {
  json j = json::parse(b.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << b.out;
  return j;
}

TEST(HcModelCli, HelpExitsZero) {
  ModelRun b = runModel({"--help"});
  EXPECT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_TRUE(contains(b.out, "usage: hc-model")) << b.out;
  b = runModel({"fk", "--help"});
  EXPECT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_TRUE(contains(b.out, "--q JSON")) << b.out;
  b = runModel({});
  EXPECT_EQ(b.result.exit_code, 2);
  EXPECT_TRUE(contains(b.err, "usage: hc-model")) << b.err;
}

TEST(HcModelCli, InfoJsonListsEveryJoint) {
  struct Expect {
    const char* name;
    const char* type;
    int q_index;  // -1: null
    int v_index;
  };
  struct Case {
    std::vector<std::string> args;
    int nq, nv;
    std::vector<Expect> joints;
  };
  const std::vector<Case> cases = {
      {{"info", kPlanarArm, "--json"},
       2,
       2,
       {{"root_joint", "fixed", -1, -1},
        {"shoulder", "revolute", 0, 0},
        {"elbow", "revolute", 1, 1},
        {"tool_joint", "fixed", -1, -1}}},
      {{"info", "--free-floating", kPlanarArm, "--json"},
       9,
       8,
       {{"root_joint", "free", 0, 0},
        {"shoulder", "revolute", 7, 6},
        {"elbow", "revolute", 8, 7},
        {"tool_joint", "fixed", -1, -1}}},
      {{"info", kBallArm, "--json"},
       5,
       4,
       {{"root_joint", "fixed", -1, -1},
        {"ball", "spherical", 0, 0},
        {"slide", "prismatic", 4, 3},
        {"tip_joint", "fixed", -1, -1}}},
  };
  for (const Case& c : cases) {
    const ModelRun b = runModel(c.args);
    ASSERT_EQ(b.result.exit_code, 0) << c.args[1] << ": " << b.err;
    EXPECT_TRUE(b.err.empty()) << b.err;
    const json j = parseOut(b);
    ASSERT_TRUE(j.is_object());
    EXPECT_EQ(j["nq"], c.nq);
    EXPECT_EQ(j["nv"], c.nv);
    EXPECT_EQ(j["jacobian_convention"], kJacobianConvention);
    for (const char* k : {"bodies", "frames", "shapes", "total_mass_kg"}) {
      EXPECT_TRUE(j.contains(k)) << k;
    }
    ASSERT_EQ(j["joints"].size(), c.joints.size()) << j["joints"].dump();
    for (std::size_t i = 0; i < c.joints.size(); ++i) {
      const json& jj = j["joints"][i];
      const Expect& e = c.joints[i];
      EXPECT_EQ(jj["name"], e.name) << i;
      EXPECT_EQ(jj["type"], e.type) << e.name;
      EXPECT_EQ(jj["q_index"], e.q_index < 0 ? json() : json(e.q_index)) << e.name;
      EXPECT_EQ(jj["v_index"], e.v_index < 0 ? json() : json(e.v_index)) << e.name;
      for (const char* k : {"nq", "nv", "parent", "child", "limits"}) {
        EXPECT_TRUE(jj.contains(k)) << e.name << " " << k;
      }
    }
  }
  // ball_arm: the ball joint's limits come from <hc_spherical max_angle> and the three
  // merged joints; the prismatic limits are in metres
  const json j = parseOut(runModel({"info", kBallArm, "--json"}));
  EXPECT_DOUBLE_EQ(j["joints"][1]["limits"]["max_angle_rad"].get<double>(), 1.2);
  EXPECT_DOUBLE_EQ(j["joints"][2]["limits"]["upper_m"].get<double>(), 0.1);
  EXPECT_EQ(j["joints"][2]["nq"], 1);
}

TEST(HcModelCli, InfoTextAndScale) {
  ModelRun b = runModel({"info", kPlanarArm});
  ASSERT_EQ(b.result.exit_code, 0) << b.err;
  for (const char* part : {"nq 2, nv 2", "shoulder", "elbow", "tool", "Jacobian convention",
                           kJacobianConvention, "collision shapes (3)"}) {
    EXPECT_TRUE(contains(b.out, part)) << part << " not in\n" << b.out;
  }
  // scale 2: masses x 8, lengths x 2
  const json j = parseOut(runModel({"info", kPlanarArm, "--scale", "2", "--json"}));
  EXPECT_NEAR(j["total_mass_kg"].get<double>(), 4.5 * 8, 1e-12);
  EXPECT_NEAR(j["joints"][2]["origin"]["p"][0].get<double>(), 2 * kL1, 1e-12);
  const json fk =
      parseOut(runModel({"fk", kPlanarArm, "--scale", "2", "--frames", "tool", "--json"}));
  EXPECT_LE((vec3(fk["frames"]["tool"]["p"]) - sim::Vec3(2 * (kL1 + kL2), 0, 2 * kShoulderZ))
                .cwiseAbs()
                .maxCoeff(),
            kTol);
}

TEST(HcModelCli, FkJsonMatchesThePlanarArmByHand) {
  const double q1 = 0.7, q2 = -1.1;
  const ModelRun b =
      runModel({"fk", kPlanarArm, "--q", json{{"shoulder", q1}, {"elbow", q2}}.dump(), "--json"});
  ASSERT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_TRUE(b.err.empty()) << b.err;
  const json j = parseOut(b);
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j["nq"], 2);
  EXPECT_EQ(j["nv"], 2);
  EXPECT_EQ(j["q"], json::array({q1, q2}));

  // every frame by default: world, the bodies (root body first), tool
  const json& frames = j["frames"];
  for (const char* f : {"world", "base", "upper", "fore", "tool"}) {
    EXPECT_TRUE(frames.contains(f)) << f << " not in " << frames.dump();
  }
  const PlanarTool t = planarTool(q1, q2);
  EXPECT_LE((vec3(frames["tool"]["p"]) - t.p).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LE((mat3(frames["tool"]["R"]) - t.R).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LE(maxAbs(jacobian(frames["tool"]["J"], 2) - t.J), kTol);

  // the elbow's body frame "fore": at the end of the first link, rotated by q1 + q2
  const sim::Vec3 p_fore(kL1 * std::cos(q1), kL1 * std::sin(q1), kShoulderZ);
  EXPECT_LE((vec3(frames["fore"]["p"]) - p_fore).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LE((mat3(frames["fore"]["R"]) - rotZ(q1 + q2)).cwiseAbs().maxCoeff(), kTol);
  Eigen::MatrixXd J_fore = Eigen::MatrixXd::Zero(6, 2);
  J_fore.col(0) << -p_fore.y(), p_fore.x(), 0, 0, 0, 1;
  J_fore.col(1) << 0, 0, 0, 0, 0, 1;
  EXPECT_LE(maxAbs(jacobian(frames["fore"]["J"], 2) - J_fore), kTol);

  // the world and the base do not move
  EXPECT_LE((mat3(frames["world"]["R"]) - sim::Mat3::Identity()).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LE(maxAbs(jacobian(frames["base"]["J"], 2)), 0.0);

  // --frames picks, in the order given
  const ModelRun picked = runModel({"fk", kPlanarArm, "--frames", "upper,base", "--json"});
  ASSERT_EQ(picked.result.exit_code, 0) << picked.err;
  const auto some = nlohmann::ordered_json::parse(picked.out, nullptr, false);
  ASSERT_EQ(some["frames"].size(), 2u);
  EXPECT_EQ(some["frames"].begin().key(), "upper");
  EXPECT_EQ(vec3(some["frames"]["upper"]["p"]), sim::Vec3(0, 0, kShoulderZ));
}

TEST(HcModelCli, FkFreeFloatingRoot) {
  // the root at (1, 2, 3) without rotation: the fixed-base results shifted, and the
  // root's columns [I, -(p - p_root)^; 0, I] (body twist, world-aligned frame velocity)
  const double q1 = -0.4, q2 = 0.9;
  const sim::Vec3 root(1, 2, 3);
  const ModelRun b = runModel(
      {"fk", kPlanarArm, "--free-floating", "--frames", "tool", "--json", "--q",
       json{{"root_joint", json::array({1, 2, 3, 0, 0, 0})}, {"shoulder", q1}, {"elbow", q2}}
           .dump()});
  ASSERT_EQ(b.result.exit_code, 0) << b.err;
  const json j = parseOut(b);
  EXPECT_EQ(j["nq"], 9);
  EXPECT_EQ(j["nv"], 8);
  EXPECT_EQ(j["q"], json::array({1, 2, 3, 0, 0, 0, 1, q1, q2}));
  const PlanarTool t = planarTool(q1, q2);
  const json& tool = j["frames"]["tool"];
  EXPECT_LE((vec3(tool["p"]) - (t.p + root)).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LE((mat3(tool["R"]) - t.R).cwiseAbs().maxCoeff(), kTol);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(6, 8);
  J.block<3, 3>(0, 0).setIdentity();
  const sim::Vec3 r = t.p;  // tool - root
  sim::Mat3 r_hat;
  r_hat << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  J.block<3, 3>(0, 3) = -r_hat;
  J.block<3, 3>(3, 3).setIdentity();
  J.block<6, 2>(0, 6) = t.J;
  EXPECT_LE(maxAbs(jacobian(tool["J"], 8) - J), kTol);
}

TEST(HcModelCli, SphericalAsRotationVectorOrQuaternionGivesTheSameR) {
  const sim::Vec3 w(0.3, -0.2, 0.5);
  const sim::Quat quat(Eigen::AngleAxisd(w.norm(), w.normalized()));
  const ModelRun by_vector =
      runModel({"fk", kBallArm, "--json", "--q", json{{"ball", {w.x(), w.y(), w.z()}}}.dump()});
  const ModelRun by_quat =
      runModel({"fk", kBallArm, "--json", "--q",
                json{{"ball", {3 * quat.x(), 3 * quat.y(), 3 * quat.z(), 3 * quat.w()}}}.dump()});
  ASSERT_EQ(by_vector.result.exit_code, 0) << by_vector.err;
  ASSERT_EQ(by_quat.result.exit_code, 0) << by_quat.err;
  const json a = parseOut(by_vector);
  const json b = parseOut(by_quat);
  const sim::Mat3 R = quat.toRotationMatrix();
  for (const char* f : {"arm", "tip"}) {
    EXPECT_LE((mat3(a["frames"][f]["R"]) - R).cwiseAbs().maxCoeff(), kTol) << f;
    EXPECT_LE((mat3(b["frames"][f]["R"]) - R).cwiseAbs().maxCoeff(), kTol) << f;
    EXPECT_LE((vec3(a["frames"][f]["p"]) - vec3(b["frames"][f]["p"])).cwiseAbs().maxCoeff(), kTol);
  }
  // the tip: 0.4 + 0.05 m along the rotated arm, 0.2 m above the base
  EXPECT_LE((vec3(a["frames"]["tip"]["p"]) - (sim::Vec3(0, 0, 0.2) + R * sim::Vec3(0.45, 0, 0)))
                .cwiseAbs()
                .maxCoeff(),
            kTol);
  // q holds the normalised quaternion either way
  for (const json* j : {&a, &b}) {
    ASSERT_EQ((*j)["q"].size(), 5u);
    for (int k = 0; k < 4; ++k) {
      EXPECT_NEAR((*j)["q"][k].get<double>(), quat.coeffs()[k], kTol) << k;
    }
  }
}

TEST(HcModelCli, FkTextHasPAndRButNoJacobian) {
  const ModelRun b = runModel({"fk", kPlanarArm, "--q", R"({"elbow": 0.5})", "--frames", "tool"});
  ASSERT_EQ(b.result.exit_code, 0) << b.err;
  EXPECT_TRUE(contains(b.out, "q = [0, 0.5]")) << b.out;
  EXPECT_TRUE(contains(b.out, "tool (body tool)")) << b.out;
  EXPECT_TRUE(contains(b.out, "p [m]")) << b.out;
  EXPECT_FALSE(contains(b.out, "J")) << b.out;

  // a value beyond the limits: computed, and said on stderr
  const ModelRun beyond = runModel({"fk", kPlanarArm, "--q", R"({"shoulder": 3})", "--json"});
  ASSERT_EQ(beyond.result.exit_code, 0) << beyond.err;
  EXPECT_TRUE(contains(beyond.err, "note: joint 'shoulder'")) << beyond.err;
  EXPECT_TRUE(parseOut(beyond).is_object());
}

TEST(HcModelCli, BadValuesAndNamesExitTwoNamingThem) {
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> named;
  };
  const std::vector<Case> cases = {
      {{"fk", kPlanarArm, "--q", R"({"wrist": 1})", "--json"}, {"--q", "unknown joint 'wrist'"}},
      {{"fk", kPlanarArm, "--frames", "tool,hand", "--json"}, {"--frames", "unknown frame 'hand'"}},
      {{"fk", kPlanarArm, "--q", R"({"elbow": [1, 2]})"}, {"joint 'elbow'", "an array of 2"}},
      {{"fk", kBallArm, "--q", R"({"ball": [1, 2]})"}, {"joint 'ball'", "an array of 2"}},
      {{"fk", kPlanarArm, "--q", R"({"elbow": 1)"}, {"--q", "malformed JSON"}},
      {{"fk", kPlanarArm, "--q", R"({"tool_joint": 0.1})"}, {"joint 'tool_joint' (fixed)"}},
      {{"fk", kPlanarArm, "--q", R"({"elbow": 1e400})"}, {"joint 'elbow'", "not a finite"}},
      {{"fk", kPlanarArm, "--bogus"}, {"unknown option --bogus"}},
      {{"info", kPlanarArm, "--scale", "0"}, {"--scale"}},
      {{"info", kPlanarArm, "--scale", "1e-300"}, {"--scale", "1e-300"}},
      {{"fk", kBallArm, "--q", R"({"ball": [1e155, 0, 0]})", "--json"},
       {"joint 'ball'", "rotation vector"}},
      {{"fk", kBallArm, "--q", R"({"ball": [0, 0, 1e-320, 1e-320]})"}, {"joint 'ball'", "norm"}},
  };
  for (const Case& c : cases) {
    const ModelRun b = runModel(c.args);
    EXPECT_TRUE(b.result.exited);
    EXPECT_EQ(b.result.exit_code, 2) << c.named[0] << ": " << b.err;
    for (const std::string& n : c.named)
      EXPECT_TRUE(contains(b.err, n)) << n << " not in " << b.err;
    EXPECT_TRUE(contains(b.err, "--help")) << b.err;
    EXPECT_TRUE(b.out.empty()) << b.out;
  }
}

TEST(HcModelCli, FileProblemsExitOneNamingTheFile) {
  auto tmp = app::TempDir::create("hc-model-test-");
  ASSERT_TRUE(tmp);
  const std::string missing = tmp->file("no_such_model.urdf");
  ModelRun b = runModel({"info", missing});
  EXPECT_EQ(b.result.exit_code, 1) << b.err;
  EXPECT_TRUE(contains(b.err, missing)) << b.err;
  EXPECT_TRUE(b.out.empty()) << b.out;
  b = runModel({"fk", missing, "--json"});
  EXPECT_EQ(b.result.exit_code, 1) << b.err;
  EXPECT_TRUE(contains(b.err, "no_such_model.urdf")) << b.err;

  // the loader's message as it comes: file, line, element
  const std::string bad = tmp->file("bad.urdf");
  ASSERT_TRUE(app::writeFile(bad,
                             "<robot name=\"r\">\n"
                             "  <link name=\"a\"/>\n"
                             "  <link name=\"b\"/>\n"
                             "  <joint name=\"j\" type=\"revolute\">\n"
                             "    <parent link=\"a\"/><child link=\"b\"/>\n"
                             "    <axis xyz=\"0 0 0\"/>\n"
                             "    <limit lower=\"-1\" upper=\"1\"/>\n"
                             "  </joint>\n"
                             "</robot>\n"));
  b = runModel({"info", bad, "--json"});
  EXPECT_EQ(b.result.exit_code, 1) << b.err;
  EXPECT_TRUE(contains(b.err, "bad.urdf:")) << b.err;
  EXPECT_TRUE(contains(b.err, "joint")) << b.err;
  EXPECT_TRUE(b.out.empty()) << b.out;

  // not a regular file: refused before it is read (/dev/zero grew to the memory's
  // limit, a FIFO blocked forever), naming it
  for (const char* path : {"/dev/zero", "/"}) {
    b = runModel({"info", path});
    EXPECT_EQ(b.result.exit_code, 1) << path << ": " << b.err;
    EXPECT_TRUE(contains(b.err, std::string(path) + ": cannot read the URDF file: it is a"))
        << b.err;
  }
}

TEST(HcModelCli, ShippedHumanoid) {
  const std::string humanoid = std::string(HC_SOURCE_MODELS_DIR) + "/humanoid.urdf";
  if (!app::readFile(humanoid)) GTEST_SKIP() << humanoid << " is not there yet";
  ModelRun b = runModel({"info", humanoid, "--free-floating", "--json"});
  ASSERT_EQ(b.result.exit_code, 0) << b.err;
  const json j = parseOut(b);
  EXPECT_GE(j["nv"].get<int>(), 30);
  EXPECT_EQ(j["joints"][0]["name"], "root_joint");
  EXPECT_EQ(j["joints"][0]["type"], "free");
  EXPECT_GT(j["total_mass_kg"].get<double>(), 0.0);

  b = runModel({"fk", humanoid, "--free-floating", "--json"});
  ASSERT_EQ(b.result.exit_code, 0) << b.err;
  const json fk = parseOut(b);
  EXPECT_EQ(fk["nv"], j["nv"]);
  EXPECT_EQ(fk["frames"].size(), j["frames"].size());
}

}  // namespace
}  // namespace hc::inspect
