// URDF loading: the shipped models, a hand-checked tiny URDF, the hc_spherical
// extension, scaling, and one test per error class (file, line, element, no Model).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace {

using namespace hc;
using namespace hc::sim;

constexpr double kTol = 1e-12;

// ---- helpers ----

/// 1-based line of the first occurrence of `marker` in `text`.
int lineOf(const std::string& text, const std::string& marker) {
  const std::size_t pos = text.find(marker);
  EXPECT_NE(pos, std::string::npos) << "marker not in the XML: " << marker;
  if (pos == std::string::npos) return -1;
  return 1 +
         static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(pos), '\n'));
}

/// Loads `xml` as "test.urdf" and expects an error that starts with
/// "test.urdf:LINE:" (LINE: the line of `marker`) and contains every fragment.
void expectError(const std::string& xml, const std::string& marker,
                 std::initializer_list<std::string> fragments, const UrdfOptions& options = {}) {
  SCOPED_TRACE("marker: " + marker);
  const Expected<Model> r = loadUrdfString(xml, "test.urdf", options);
  ASSERT_FALSE(r.hasValue()) << "loaded although the URDF is wrong";
  const std::string& msg = r.error().message;
  const std::string where = "test.urdf:" + std::to_string(lineOf(xml, marker)) + ": ";
  EXPECT_EQ(msg.rfind(where, 0), 0u) << msg << "\n  expected the prefix " << where;
  for (const std::string& f : fragments) {
    EXPECT_NE(msg.find(f), std::string::npos) << msg << "\n  expected to contain: " << f;
  }
}

Mat3 rotX(double a) {
  Mat3 m;
  m << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return m;
}
Mat3 rotY(double a) {
  Mat3 m;
  m << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return m;
}
Mat3 rotZ(double a) {
  Mat3 m;
  m << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return m;
}
/// URDF rpy by hand: fixed axes x, then y, then z.
Mat3 rpy(double r, double p, double y) { return rotZ(y) * rotY(p) * rotX(r); }

Model load(const std::string& xml, const UrdfOptions& options = {}) {
  Expected<Model> m = loadUrdfString(xml, "test.urdf", options);
  EXPECT_TRUE(m.hasValue()) << m.error().message;
  return std::move(m).value();
}

std::size_t body(const Model& m, const std::string& name) {
  const std::optional<std::size_t> b = m.findBody(name);
  EXPECT_TRUE(b.has_value()) << "no body " << name;
  return b.value_or(0);
}

std::vector<const CollisionShape*> shapesOf(const Model& m, std::size_t b) {
  std::vector<const CollisionShape*> out;
  for (const CollisionShape& s : m.shapes) {
    if (s.body == b) out.push_back(&s);
  }
  return out;
}

/// World placement of a frame at configuration q.
Se3 frameAt(const Model& m, const ConfigVector& q, const std::string& frame) {
  Data d(m);
  forwardKinematics(m, d, q);
  const std::optional<std::size_t> f = m.findFrame(frame);
  EXPECT_TRUE(f.has_value()) << "no frame " << frame;
  return framePlacement(m, d, f.value_or(0));
}

/// Sets HC_MODELS_DIR for a scope, restoring it afterwards.
class ScopedModelsDir {
 public:
  explicit ScopedModelsDir(const std::string& dir) {
    if (const char* old = std::getenv("HC_MODELS_DIR")) old_ = old;
    ::setenv("HC_MODELS_DIR", dir.c_str(), 1);
  }
  ~ScopedModelsDir() {
    if (old_) {
      ::setenv("HC_MODELS_DIR", old_->c_str(), 1);
    } else {
      ::unsetenv("HC_MODELS_DIR");
    }
  }
  ScopedModelsDir(const ScopedModelsDir&) = delete;
  ScopedModelsDir& operator=(const ScopedModelsDir&) = delete;

 private:
  std::optional<std::string> old_;
};

std::filesystem::path scratchDir(const std::string& name) {
  const std::filesystem::path p = std::filesystem::path(::testing::TempDir()) /
                                  ("hc_urdf_test_" + std::to_string(::getpid()) + "_" + name);
  std::filesystem::create_directories(p);
  return p;
}

void writeFile(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p);
  out << text;
}

// ---- a tiny hand-written URDF ----

const std::string kTwoLinks = R"(<?xml version="1.0"?>
<robot name="two">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="2"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/>
    </inertial>
    <visual><geometry><mesh filename="ignored.stl"/></geometry></visual>
    <collision name="base_box">
      <origin xyz="0 0 0.05"/>
      <geometry><box size="0.2 0.3 0.1"/></geometry>
    </collision>
  </link>
  <link name="arm">
    <inertial>
      <origin xyz="0.1 0.02 -0.3" rpy="0.3 -0.4 0.5"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.003" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0.1 0.2 0.3"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
    </collision>
    <collision name="arm_capsule">
      <origin xyz="0 0 -0.25"/>
      <geometry><capsule radius="0.05" length="0.3"/></geometry>
    </collision>
    <collision name="arm_tip">
      <origin xyz="0 0 -0.5"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.2 0.3 -0.4"/>
    <axis xyz="0 2 0"/>
    <limit lower="-1.5" upper="2.0" velocity="3" effort="40"/>
    <dynamics damping="0.1"/>
  </joint>
</robot>
)";

TEST(UrdfTiny, StructureAndJoint) {
  const Model m = load(kTwoLinks);
  EXPECT_EQ(m.name, "two");
  ASSERT_EQ(m.nbodies, 3u);  // world, base, arm
  EXPECT_EQ(m.nq, 1);
  EXPECT_EQ(m.nv, 1);
  EXPECT_EQ(m.body_names[1], "base");
  EXPECT_EQ(m.joint_names[1], "root_joint");
  EXPECT_EQ(m.joint_type[1], JointType::kFixed);  // fixed base by default
  EXPECT_TRUE(m.joint_placement[1].isApprox(Se3::identity()));

  const std::size_t arm = body(m, "arm");
  ASSERT_EQ(arm, 2u);
  EXPECT_EQ(m.joint_names[arm], "shoulder");
  EXPECT_EQ(m.joint_type[arm], JointType::kRevolute);
  EXPECT_EQ(m.parent[arm], 1u);
  EXPECT_TRUE(m.joint_placement[arm].R.isApprox(rpy(0.2, 0.3, -0.4), kTol));
  EXPECT_TRUE(m.joint_placement[arm].p.isApprox(Vec3(0.1, -0.2, 0.3), kTol));
  EXPECT_TRUE(m.axis[arm].isApprox(Vec3(0, 1, 0), kTol));  // normalised
  const JointLimits& l = m.limits[arm];
  EXPECT_TRUE(l.has_position);
  EXPECT_DOUBLE_EQ(l.lower, -1.5);
  EXPECT_DOUBLE_EQ(l.upper, 2.0);
  EXPECT_DOUBLE_EQ(l.velocity, 3.0);
  EXPECT_DOUBLE_EQ(l.effort, 40.0);
}

TEST(UrdfTiny, InertiaRotatedIntoTheLinkFrame) {
  const Model m = load(kTwoLinks);
  const Inertial& base = m.inertial[body(m, "base")];
  EXPECT_DOUBLE_EQ(base.mass_kg, 2.0);
  EXPECT_TRUE(base.com_m.isApprox(Vec3(0, 0, 0.1), kTol));
  EXPECT_TRUE(base.inertia_kg_m2.isApprox(Vec3(0.1, 0.2, 0.3).asDiagonal().toDenseMatrix(), kTol));

  const Inertial& arm = m.inertial[body(m, "arm")];
  EXPECT_DOUBLE_EQ(arm.mass_kg, 1.5);
  EXPECT_TRUE(arm.com_m.isApprox(Vec3(0.1, 0.02, -0.3), kTol));
  Mat3 I;
  I << 0.02, 0.001, -0.002, 0.001, 0.03, 0.003, -0.002, 0.003, 0.01;
  const Mat3 R = rpy(0.3, -0.4, 0.5);
  const Mat3 expected = R * I * R.transpose();
  EXPECT_LT((arm.inertia_kg_m2 - expected).cwiseAbs().maxCoeff(), 1e-15);
  // Rotation preserves the trace and the eigenvalues.
  EXPECT_NEAR(arm.inertia_kg_m2.trace(), 0.06, 1e-15);
}

TEST(UrdfTiny, InertiaYaw90SwapsXAndY) {
  const std::string xml = R"(<robot name="r">
  <link name="a">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
      <mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/>
    </inertial>
  </link>
</robot>)";
  const Model m = load(xml);
  const Mat3& I = m.inertial[1].inertia_kg_m2;
  EXPECT_NEAR(I(0, 0), 2.0, 1e-12);
  EXPECT_NEAR(I(1, 1), 1.0, 1e-12);
  EXPECT_NEAR(I(2, 2), 3.0, 1e-12);
  EXPECT_NEAR(I(0, 1), 0.0, 1e-12);
}

TEST(UrdfTiny, CollisionShapes) {
  const Model m = load(kTwoLinks);
  ASSERT_EQ(m.shapes.size(), 4u);
  const std::size_t base = body(m, "base");
  const std::size_t arm = body(m, "arm");

  const CollisionShape& box = m.shapes[0];
  EXPECT_EQ(box.name, "base_box");
  EXPECT_EQ(box.body, base);
  EXPECT_EQ(box.type, ShapeType::kBox);
  EXPECT_TRUE(box.box_size_m.isApprox(Vec3(0.2, 0.3, 0.1), kTol));
  EXPECT_TRUE(box.placement.p.isApprox(Vec3(0, 0, 0.05), kTol));

  const CollisionShape& cyl = m.shapes[1];
  EXPECT_EQ(cyl.name, "arm_0");  // unnamed: <link>_<index>
  EXPECT_EQ(cyl.body, arm);
  EXPECT_EQ(cyl.type, ShapeType::kCylinder);
  EXPECT_DOUBLE_EQ(cyl.radius_m, 0.04);
  EXPECT_DOUBLE_EQ(cyl.length_m, 0.4);
  EXPECT_TRUE(cyl.placement.R.isApprox(rpy(0.1, 0.2, 0.3), kTol));
  EXPECT_TRUE(cyl.placement.p.isApprox(Vec3(0, 0, -0.2), kTol));

  const CollisionShape& cap = m.shapes[2];
  EXPECT_EQ(cap.name, "arm_capsule");
  EXPECT_EQ(cap.type, ShapeType::kCapsule);
  EXPECT_DOUBLE_EQ(cap.radius_m, 0.05);
  EXPECT_DOUBLE_EQ(cap.length_m, 0.3);  // between the cap centres

  const CollisionShape& sph = m.shapes[3];
  EXPECT_EQ(sph.type, ShapeType::kSphere);
  EXPECT_DOUBLE_EQ(sph.radius_m, 0.06);
  EXPECT_TRUE(sph.placement.p.isApprox(Vec3(0, 0, -0.5), kTol));
}

TEST(UrdfTiny, FreeFloatingRoot) {
  UrdfOptions o;
  o.free_floating_root = true;
  const Model m = load(kTwoLinks, o);
  EXPECT_EQ(m.joint_names[1], "root_joint");
  EXPECT_EQ(m.joint_type[1], JointType::kFree);
  EXPECT_EQ(m.nq, 8);
  EXPECT_EQ(m.nv, 7);
}

TEST(UrdfTiny, ScaleIsGeometric) {
  const double s = 2.0;
  UrdfOptions o;
  o.scale = s;
  const Model a = load(kTwoLinks);
  const Model b = load(kTwoLinks, o);
  const std::size_t arm = body(a, "arm");
  EXPECT_TRUE(b.joint_placement[arm].p.isApprox(s * a.joint_placement[arm].p, kTol));
  EXPECT_TRUE(b.joint_placement[arm].R.isApprox(a.joint_placement[arm].R, kTol));
  EXPECT_DOUBLE_EQ(b.inertial[arm].mass_kg, s * s * s * a.inertial[arm].mass_kg);
  EXPECT_TRUE(b.inertial[arm].com_m.isApprox(s * a.inertial[arm].com_m, kTol));
  EXPECT_TRUE(
      b.inertial[arm].inertia_kg_m2.isApprox(std::pow(s, 5) * a.inertial[arm].inertia_kg_m2, kTol));
  EXPECT_DOUBLE_EQ(b.limits[arm].lower, a.limits[arm].lower);  // angles unchanged
  EXPECT_DOUBLE_EQ(b.limits[arm].upper, a.limits[arm].upper);
  EXPECT_DOUBLE_EQ(b.limits[arm].velocity, a.limits[arm].velocity);
  EXPECT_DOUBLE_EQ(b.limits[arm].effort, std::pow(s, 4) * a.limits[arm].effort);  // torque
  ASSERT_EQ(b.shapes.size(), a.shapes.size());
  EXPECT_TRUE(b.shapes[0].box_size_m.isApprox(s * a.shapes[0].box_size_m, kTol));
  EXPECT_DOUBLE_EQ(b.shapes[2].radius_m, s * a.shapes[2].radius_m);
  EXPECT_DOUBLE_EQ(b.shapes[2].length_m, s * a.shapes[2].length_m);
  EXPECT_TRUE(b.shapes[3].placement.p.isApprox(s * a.shapes[3].placement.p, kTol));
}

const std::string kJointTypes = R"(<robot name="types">
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <link name="d"/>
  <link name="e"/>
  <joint name="cont" type="continuous">
    <parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/>
    <limit velocity="5" effort="7"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="b"/><child link="c"/>
    <axis xyz="1 1 0"/>
    <limit lower="-0.1" upper="0.2" velocity="0.5" effort="100"/>
  </joint>
  <joint name="weld" type="fixed">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0 1"/>
  </joint>
  <joint name="float" type="floating">
    <parent link="a"/><child link="e"/>
  </joint>
</robot>)";

TEST(UrdfTypes, EveryJointType) {
  const Model m = load(kJointTypes);
  ASSERT_EQ(m.nbodies, 6u);
  // depth first from the root, children in file order: a, b, c, d, then e
  EXPECT_EQ(m.body_names, (std::vector<std::string>{"world", "a", "b", "c", "d", "e"}));
  EXPECT_EQ(m.joint_type[body(m, "b")], JointType::kRevolute);
  EXPECT_FALSE(m.limits[body(m, "b")].has_position);  // continuous
  EXPECT_DOUBLE_EQ(m.limits[body(m, "b")].velocity, 5.0);
  EXPECT_EQ(m.joint_type[body(m, "c")], JointType::kPrismatic);
  EXPECT_TRUE(m.axis[body(m, "c")].isApprox(Vec3(1, 1, 0).normalized(), kTol));
  EXPECT_TRUE(m.limits[body(m, "c")].has_position);
  EXPECT_EQ(m.joint_type[body(m, "d")], JointType::kFixed);
  EXPECT_EQ(m.joint_type[body(m, "e")], JointType::kFree);
  EXPECT_EQ(m.parent[body(m, "e")], body(m, "a"));
  EXPECT_EQ(m.nq, 1 + 1 + 0 + 7);
  EXPECT_EQ(m.nv, 1 + 1 + 0 + 6);
}

TEST(UrdfTypes, PrismaticScaling) {
  UrdfOptions o;
  o.scale = 0.5;
  const Model m = load(kJointTypes, o);
  const JointLimits& l = m.limits[body(m, "c")];
  EXPECT_DOUBLE_EQ(l.lower, -0.05);
  EXPECT_DOUBLE_EQ(l.upper, 0.1);
  EXPECT_DOUBLE_EQ(l.velocity, 0.25);                      // x s
  EXPECT_DOUBLE_EQ(l.effort, 100.0 * 0.125);               // force x s³
  EXPECT_DOUBLE_EQ(m.limits[body(m, "b")].velocity, 5.0);  // angular: unchanged
}

TEST(UrdfTypes, WorldLinkIsBodyZero) {
  const std::string xml = R"(<robot name="w">
  <link name="world">
    <collision><geometry><box size="4 4 0.1"/></geometry></collision>
  </link>
  <link name="base"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 0.5"/>
  </joint>
</robot>)";
  const Model m = load(xml);
  ASSERT_EQ(m.nbodies, 2u);
  EXPECT_EQ(m.joint_names[1], "mount");
  EXPECT_EQ(m.parent[1], 0u);
  EXPECT_TRUE(m.joint_placement[1].p.isApprox(Vec3(0, 0, 0.5), kTol));
  ASSERT_EQ(m.shapes.size(), 1u);
  EXPECT_EQ(m.shapes[0].body, 0u);  // static geometry
  UrdfOptions o;
  o.free_floating_root = true;
  expectError(xml, "<link name=\"world\">", {"<link name=\"world\">", "free-floating"}, o);
}

// ---- hc_spherical ----

const std::string kBallBody = R"(
  <link name="torso">
    <inertial>
      <mass value="10"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <link name="sh_a"/>
  <link name="sh_b">
    <inertial>
      <mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 -0.15"/>
      <mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.004"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.15"/><geometry><capsule radius="0.04" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="fore">
    <inertial>
      <mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="sh_x" type="revolute">
    <parent link="torso"/><child link="sh_a"/>
    <origin xyz="0 0.2 0.4" rpy="0 0 0.3"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="4" effort="50"/>
  </joint>
  <joint name="sh_y" type="continuous">
    <parent link="sh_a"/><child link="sh_b"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit velocity="2" effort="0"/>
  </joint>
  <joint name="sh_z" type="revolute">
    <parent link="sh_b"/><child link="upper"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2" upper="2" effort="30"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 -0.3"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.5"/>
  </joint>
</robot>)";

const std::string kBall = R"(<robot name="ball">
  <hc_spherical name="shoulder" joints="sh_x sh_y sh_z" max_angle="1.5"/>)" +
                          kBallBody;
const std::string kBallRevolute = R"(<robot name="ball">)" + kBallBody;

TEST(UrdfSpherical, MergesThreeRevoluteJoints) {
  const Model m = load(kBall);
  ASSERT_EQ(m.nbodies, 4u);  // world, torso, upper, fore
  EXPECT_EQ(m.nq, 4 + 1);
  EXPECT_EQ(m.nv, 3 + 1);
  EXPECT_FALSE(m.findBody("sh_a").has_value());
  EXPECT_FALSE(m.findBody("sh_b").has_value());
  EXPECT_FALSE(m.findJoint("sh_x").has_value());
  EXPECT_FALSE(m.findJoint("sh_z").has_value());

  const std::size_t upper = body(m, "upper");
  EXPECT_EQ(m.joint_names[upper], "shoulder");
  EXPECT_EQ(m.joint_type[upper], JointType::kSpherical);
  EXPECT_EQ(m.parent[upper], body(m, "torso"));
  EXPECT_TRUE(m.joint_placement[upper].p.isApprox(Vec3(0, 0.2, 0.4), kTol));
  EXPECT_TRUE(m.joint_placement[upper].R.isApprox(rotZ(0.3), kTol));
  EXPECT_EQ(m.idx_q[upper], 0);
  EXPECT_EQ(m.idx_v[upper], 0);
  const JointLimits& l = m.limits[upper];
  EXPECT_FALSE(l.has_position);
  EXPECT_DOUBLE_EQ(l.max_angle_rad, 1.5);
  EXPECT_DOUBLE_EQ(l.velocity, 2.0);  // min of 4, 2 (0 = unlimited is skipped)
  EXPECT_DOUBLE_EQ(l.effort, 30.0);   // min of 50, 30
  EXPECT_DOUBLE_EQ(m.inertial[upper].mass_kg, 2.0);
  ASSERT_EQ(m.shapes.size(), 1u);
  EXPECT_EQ(m.shapes[0].body, upper);
  EXPECT_EQ(m.parent[body(m, "fore")], upper);
  EXPECT_EQ(m.joint_names[body(m, "fore")], "elbow");
}

TEST(UrdfSpherical, SameKinematicsAsTheThreeRevoluteJoints) {
  const Model ball = load(kBall);
  const Model rev = load(kBallRevolute);  // other tools' view: three revolute joints
  ASSERT_EQ(rev.nbodies, 6u);
  ASSERT_EQ(rev.nv, 4);
  const double q1 = 0.4;
  const double q2 = -0.7;
  const double q3 = 1.1;
  const double qe = 0.9;

  ConfigVector qr = rev.neutral();
  qr[rev.idx_q[*rev.findJoint("sh_x")]] = q1;
  qr[rev.idx_q[*rev.findJoint("sh_y")]] = q2;
  qr[rev.idx_q[*rev.findJoint("sh_z")]] = q3;
  qr[rev.idx_q[*rev.findJoint("elbow")]] = qe;

  const Quat r(Eigen::AngleAxisd(q1, Vec3::UnitX()) * Eigen::AngleAxisd(q2, Vec3::UnitY()) *
               Eigen::AngleAxisd(q3, -Vec3::UnitZ()));
  ConfigVector qb = ball.neutral();
  const int i = ball.idx_q[*ball.findJoint("shoulder")];
  qb[i] = r.x();
  qb[i + 1] = r.y();
  qb[i + 2] = r.z();
  qb[i + 3] = r.w();
  qb[ball.idx_q[*ball.findJoint("elbow")]] = qe;

  for (const char* f : {"upper", "fore"}) {
    EXPECT_TRUE(frameAt(ball, qb, f).isApprox(frameAt(rev, qr, f), 1e-12)) << f;
  }
  EXPECT_NEAR(ball.totalMass(), rev.totalMass(), 1e-12);
}

// ---- shipped models ----

TEST(ShippedModels, ModelsDirExists) {
  const std::string dir = modelsDir();
  ASSERT_FALSE(dir.empty());
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir) / kHumanoidUrdf));
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir) / kExo4Urdf));
}

TEST(ShippedModels, HumanoidLoadsFreeFloating) {
  const Expected<Model> r = loadHumanoid();
  ASSERT_TRUE(r.hasValue()) << r.error().message;
  const Model& m = *r;
  EXPECT_EQ(m.name, "humanoid");
  EXPECT_GE(m.nv, 30);
  EXPECT_EQ(m.nv, 36);
  int multi = 0;  // spherical and free joints: one extra q coordinate each
  int spherical = 0;
  for (std::size_t i = 1; i < m.nbodies; ++i) {
    if (m.joint_type[i] == JointType::kSpherical) ++spherical;
    if (m.joint_type[i] == JointType::kSpherical || m.joint_type[i] == JointType::kFree) ++multi;
  }
  EXPECT_EQ(spherical, 6);  // lumbar, neck, shoulders, hips
  EXPECT_EQ(m.nq, m.nv + multi);
  EXPECT_EQ(m.joint_type[1], JointType::kFree);
  EXPECT_EQ(m.joint_names[1], "root_joint");
  EXPECT_EQ(m.body_names[1], "pelvis");
  for (const char* f : {"pelvis", "torso", "head", "l_hand", "r_hand", "l_foot", "r_foot"}) {
    EXPECT_TRUE(m.findFrame(f).has_value()) << f;
  }
  for (const char* j : {"lumbar", "neck", "l_shoulder", "r_shoulder", "l_hip", "r_hip"}) {
    const std::optional<std::size_t> i = m.findJoint(j);
    ASSERT_TRUE(i.has_value()) << j;
    EXPECT_EQ(m.joint_type[*i], JointType::kSpherical) << j;
    EXPECT_GT(m.limits[*i].max_angle_rad, 0.0) << j;
  }
  // no hc_spherical intermediate link is left
  for (const std::string& b : m.body_names) EXPECT_EQ(b.find("_link"), std::string::npos) << b;
}

TEST(ShippedModels, HumanoidMassAndSkin) {
  const Expected<Model> r = loadHumanoid();
  ASSERT_TRUE(r.hasValue()) << r.error().message;
  const Model& m = *r;
  EXPECT_GE(m.totalMass(), 70.0);
  EXPECT_LE(m.totalMass(), 80.0);
  for (const char* limb : {"pelvis", "torso", "head", "l_upper_arm", "r_upper_arm", "l_forearm",
                           "r_forearm", "l_hand_segment", "r_hand_segment", "l_thigh", "r_thigh",
                           "l_shank", "r_shank", "l_foot_segment", "r_foot_segment"}) {
    const std::size_t b = body(m, limb);
    EXPECT_FALSE(shapesOf(m, b).empty()) << limb << " has no collision shape";
    EXPECT_GT(m.inertial[b].mass_kg, 0.0) << limb;
  }
  // every body with mass has a skin
  for (std::size_t b = 1; b < m.nbodies; ++b) {
    if (m.inertial[b].mass_kg > 0) {
      EXPECT_FALSE(shapesOf(m, b).empty()) << m.body_names[b];
    }
  }
  EXPECT_EQ(shapesOf(m, body(m, "head"))[0]->type, ShapeType::kSphere);
  EXPECT_EQ(shapesOf(m, body(m, "l_thigh"))[0]->type, ShapeType::kCapsule);
  EXPECT_EQ(shapesOf(m, body(m, "l_foot_segment"))[0]->type, ShapeType::kBox);
  EXPECT_EQ(shapesOf(m, body(m, "r_hand_segment"))[0]->type, ShapeType::kBox);
}

TEST(ShippedModels, HumanoidLimits) {
  const Expected<Model> r = loadHumanoid();
  ASSERT_TRUE(r.hasValue()) << r.error().message;
  const Model& m = *r;
  for (const char* j : {"l_knee", "r_knee"}) {
    const JointLimits& l = m.limits[*m.findJoint(j)];
    EXPECT_TRUE(l.has_position);
    EXPECT_DOUBLE_EQ(l.lower, 0.0);
    EXPECT_NEAR(l.upper, 2.4, 1e-9);
  }
  for (const char* j : {"l_elbow", "r_elbow"}) {
    const JointLimits& l = m.limits[*m.findJoint(j)];
    EXPECT_DOUBLE_EQ(l.lower, 0.0);
    EXPECT_NEAR(l.upper, 2.6, 0.05);
  }
  for (std::size_t i = 2; i < m.nbodies; ++i) {
    if (m.joint_type[i] == JointType::kRevolute) {
      EXPECT_TRUE(m.limits[i].has_position) << m.joint_names[i];
      EXPECT_LT(m.limits[i].lower, m.limits[i].upper) << m.joint_names[i];
    }
  }
}

TEST(ShippedModels, HumanoidNeutralPose) {
  const Expected<Model> r = loadHumanoid();
  ASSERT_TRUE(r.hasValue()) << r.error().message;
  const Model& m = *r;
  const ConfigVector q = m.neutral();
  // pelvis frame (hip centres' midpoint) at the origin, 0.925 m above the soles
  EXPECT_TRUE(frameAt(m, q, "pelvis").isApprox(Se3::identity(), 1e-12));
  EXPECT_TRUE(frameAt(m, q, "l_foot").p.isApprox(Vec3(0.08, 0.09, -0.925), 1e-12));
  EXPECT_TRUE(frameAt(m, q, "r_foot").p.isApprox(Vec3(0.08, -0.09, -0.925), 1e-12));
  EXPECT_TRUE(frameAt(m, q, "torso").p.isApprox(Vec3(0, 0, 0.145), 1e-12));
  EXPECT_TRUE(frameAt(m, q, "head").p.isApprox(Vec3(0, 0, 0.585), 1e-12));
  // hands hanging: shoulder 0.515 m above the pelvis, arm 0.30 + 0.27, palm 0.05
  EXPECT_TRUE(frameAt(m, q, "l_hand").p.isApprox(Vec3(0, 0.19, -0.105), 1e-12));
  EXPECT_TRUE(frameAt(m, q, "r_hand").p.isApprox(Vec3(0, -0.19, -0.105), 1e-12));
  // feet boxes stand on the sole plane; the head's top is 1.75 m above it
  Data d(m);
  forwardKinematics(m, d, q);
  for (const char* foot : {"l_foot_segment", "r_foot_segment"}) {
    const CollisionShape& s = *shapesOf(m, body(m, foot))[0];
    const Se3 w = d.oMi[s.body] * s.placement;
    EXPECT_NEAR(w.p.z() - 0.5 * s.box_size_m.z(), -0.925, 1e-12) << foot;
  }
  const CollisionShape& head = *shapesOf(m, body(m, "head"))[0];
  EXPECT_NEAR((d.oMi[head.body] * head.placement).p.z() + head.radius_m + 0.925, 1.75, 0.02);
}

TEST(ShippedModels, GiantAndDwarfAreScaledHumanoids) {
  const Expected<Model> base = loadHumanoid();
  ASSERT_TRUE(base.hasValue()) << base.error().message;
  for (const double s : {1.3, 0.7}) {
    SCOPED_TRACE("scale " + std::to_string(s));
    const Expected<Model> r = loadHumanoid(s);
    ASSERT_TRUE(r.hasValue()) << r.error().message;
    const Model& a = *base;
    const Model& b = *r;
    ASSERT_EQ(b.nbodies, a.nbodies);
    EXPECT_EQ(b.nq, a.nq);
    EXPECT_EQ(b.nv, a.nv);
    EXPECT_EQ(b.body_names, a.body_names);
    EXPECT_EQ(b.joint_names, a.joint_names);
    EXPECT_NEAR(b.totalMass(), s * s * s * a.totalMass(), 1e-9);
    for (std::size_t i = 1; i < a.nbodies; ++i) {
      EXPECT_EQ(b.parent[i], a.parent[i]);
      EXPECT_EQ(b.joint_type[i], a.joint_type[i]);
      EXPECT_NEAR(b.inertial[i].mass_kg, s * s * s * a.inertial[i].mass_kg, 1e-12);
      EXPECT_TRUE(b.inertial[i].com_m.isApprox(s * a.inertial[i].com_m, 1e-12));
      EXPECT_LT((b.inertial[i].inertia_kg_m2 - std::pow(s, 5) * a.inertial[i].inertia_kg_m2)
                    .cwiseAbs()
                    .maxCoeff(),
                1e-12);
      EXPECT_TRUE(b.joint_placement[i].p.isApprox(s * a.joint_placement[i].p, 1e-12));
      EXPECT_DOUBLE_EQ(b.limits[i].lower, a.limits[i].lower);
      EXPECT_DOUBLE_EQ(b.limits[i].upper, a.limits[i].upper);
      EXPECT_DOUBLE_EQ(b.limits[i].max_angle_rad, a.limits[i].max_angle_rad);
    }
    ASSERT_EQ(b.shapes.size(), a.shapes.size());
    for (std::size_t k = 0; k < a.shapes.size(); ++k) {
      EXPECT_EQ(b.shapes[k].body, a.shapes[k].body);
      EXPECT_NEAR(b.shapes[k].radius_m, s * a.shapes[k].radius_m, 1e-12);
      EXPECT_NEAR(b.shapes[k].length_m, s * a.shapes[k].length_m, 1e-12);
      EXPECT_TRUE(b.shapes[k].box_size_m.isApprox(s * a.shapes[k].box_size_m, 1e-12));
    }
    EXPECT_NEAR(frameAt(b, b.neutral(), "l_foot").p.z(), -0.925 * s, 1e-12);
  }
}

TEST(ShippedModels, Exo4) {
  const Expected<Model> r = loadExo4();
  ASSERT_TRUE(r.hasValue()) << r.error().message;
  const Model& m = *r;
  EXPECT_EQ(m.name, "exo4");
  EXPECT_EQ(m.nv, 4);
  EXPECT_EQ(m.nq, 4);
  EXPECT_EQ(m.joint_type[1], JointType::kFixed);  // base fixed to the world
  ASSERT_TRUE(m.findFrame("exo_hand").has_value());
  int revolute = 0;
  for (std::size_t i = 1; i < m.nbodies; ++i) {
    if (m.joint_type[i] != JointType::kRevolute) continue;
    ++revolute;
    EXPECT_TRUE(m.limits[i].has_position) << m.joint_names[i];
    EXPECT_GT(m.limits[i].effort, 0.0) << m.joint_names[i];
    EXPECT_GE(m.inertial[i].mass_kg, 0.9) << m.body_names[i];
    EXPECT_LE(m.inertial[i].mass_kg, 2.0) << m.body_names[i];
    EXPECT_FALSE(shapesOf(m, i).empty()) << m.body_names[i];
  }
  EXPECT_EQ(revolute, 4);
  // the three shoulder axes meet at the world origin (the user's shoulder centre)
  Data d(m);
  const ConfigVector q = m.neutral();
  forwardKinematics(m, d, q);
  for (const char* j :
       {"exo_shoulder_abduction", "exo_shoulder_flexion", "exo_shoulder_rotation"}) {
    const std::size_t i = *m.findJoint(j);
    const Se3 w = d.oMi[m.parent[i]] * m.joint_placement[i];
    EXPECT_LT((-w.p).cross(w.R * m.axis[i]).norm(), 1e-12) << j;
  }
  EXPECT_TRUE(frameAt(m, q, "exo_hand").p.isApprox(Vec3(0, 0, -0.62), 1e-12));
}

TEST(ShippedModels, Exo4MatchesTheHumanoidsRightArm) {
  const Expected<Model> h = loadHumanoid();
  const Expected<Model> e = loadExo4();
  ASSERT_TRUE(h.hasValue() && e.hasValue());
  const ConfigVector qh = h->neutral();
  const Vec3 shoulder = frameAt(*h, qh, "r_upper_arm").p;
  const Vec3 hand = frameAt(*h, qh, "r_hand").p;
  EXPECT_TRUE((hand - shoulder).isApprox(frameAt(*e, e->neutral(), "exo_hand").p, 1e-12));
}

TEST(ShippedModels, EnvironmentOverrideAndMissingFile) {
  const std::filesystem::path dir = scratchDir("models");
  writeFile(dir / "humanoid.urdf", "<robot name=\"tiny\"><link name=\"pelvis\"/></robot>");
  {
    ScopedModelsDir env(dir.string());
    EXPECT_EQ(modelsDir(), dir.string());
    const Expected<Model> m = loadHumanoid();
    ASSERT_TRUE(m.hasValue()) << m.error().message;
    EXPECT_EQ(m->name, "tiny");
    const Expected<Model> exo = loadExo4();  // not in the override directory
    ASSERT_FALSE(exo.hasValue());
    EXPECT_NE(exo.error().message.find("exo4.urdf"), std::string::npos) << exo.error().message;
    EXPECT_NE(exo.error().message.find(dir.string()), std::string::npos) << exo.error().message;
    EXPECT_NE(exo.error().message.find("HC_MODELS_DIR"), std::string::npos);
  }
  {
    // a missing override directory falls back to the shipped models
    ScopedModelsDir env((dir / "does_not_exist").string());
    EXPECT_NE(modelsDir(), (dir / "does_not_exist").string());
    EXPECT_TRUE(loadExo4().hasValue());
  }
  std::filesystem::remove_all(dir);
}

// ---- files ----

TEST(UrdfFile, LoadsAFileAndNamesItInErrors) {
  const std::filesystem::path dir = scratchDir("file");
  writeFile(dir / "good.urdf", kTwoLinks);
  const Expected<Model> good = loadUrdfFile((dir / "good.urdf").string());
  ASSERT_TRUE(good.hasValue()) << good.error().message;
  EXPECT_EQ(good->nv, 1);

  std::string bad = kTwoLinks;
  bad.replace(bad.find("<axis xyz=\"0 2 0\"/>"), 19, "<axis xyz=\"0 0 0\"/>");
  writeFile(dir / "bad.urdf", bad);
  const Expected<Model> r = loadUrdfFile((dir / "bad.urdf").string());
  ASSERT_FALSE(r.hasValue());
  const std::string where =
      (dir / "bad.urdf").string() + ":" + std::to_string(lineOf(bad, "<axis")) + ": ";
  EXPECT_EQ(r.error().message.rfind(where, 0), 0u) << r.error().message;

  const Expected<Model> missing = loadUrdfFile((dir / "missing.urdf").string());
  ASSERT_FALSE(missing.hasValue());
  EXPECT_NE(missing.error().message.find("missing.urdf"), std::string::npos);
  EXPECT_NE(missing.error().message.find("No such file"), std::string::npos)
      << missing.error().message;

  const Expected<Model> directory = loadUrdfFile(dir.string());
  ASSERT_FALSE(directory.hasValue());
  EXPECT_NE(directory.error().message.find(dir.string()), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(UrdfFile, OnlyRegularFilesOfBoundedSize) {
  // /dev/zero grew the text to 8 GB before anything stopped it; a FIFO blocked the
  // open forever: both are refused before they are read, naming the file
  for (const char* path : {"/dev/zero", "/dev/null"}) {
    const Expected<Model> r = loadUrdfFile(path);
    ASSERT_FALSE(r.hasValue()) << path;
    EXPECT_EQ(r.error().message,
              std::string(path) + ": cannot read the URDF file: it is a character device");
  }
  const std::filesystem::path dir = scratchDir("fifo");
  const std::string fifo = (dir / "model.urdf").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const Expected<Model> f = loadUrdfFile(fifo);  // returns: no writer is needed
  ASSERT_FALSE(f.hasValue());
  EXPECT_NE(f.error().message.find(fifo + ": cannot read the URDF file: it is a FIFO"),
            std::string::npos)
      << f.error().message;
  // one byte more than the cap (a sparse file: no 16 MiB written)
  const std::string big = (dir / "big.urdf").string();
  std::filesystem::resize_file((writeFile(big, kTwoLinks), big), kUrdfMaxFileBytes + 1);
  const Expected<Model> b = loadUrdfFile(big);
  ASSERT_FALSE(b.hasValue());
  EXPECT_NE(b.error().message.find(big + ": cannot read the URDF file: it has 16777217 bytes, "
                                         "more than the 16 MiB"),
            std::string::npos)
      << b.error().message;
  EXPECT_FALSE(loadUrdfFile("").hasValue());
  std::filesystem::remove_all(dir);
}

TEST(UrdfFile, BadScale) {
  // the range is checked on the scale given: 1e-300 made every mass 0, 1e9 the
  // inertias (x s^5) infinite
  for (const double s : {1e-300, 1e9, 0.0009, 1001.0}) {
    UrdfOptions o;
    o.scale = s;
    const Expected<Model> r = loadUrdfString(kTwoLinks, "test.urdf", o);
    ASSERT_FALSE(r.hasValue()) << s;
    EXPECT_NE(r.error().message.find("must be in [0.001, 1000]"), std::string::npos)
        << r.error().message;
  }
  for (const double s : {kUrdfMinScale, kUrdfMaxScale}) {
    UrdfOptions o;
    o.scale = s;
    const Expected<Model> r = loadUrdfString(kTwoLinks, "test.urdf", o);
    ASSERT_TRUE(r.hasValue()) << r.error().message;
    EXPECT_GT(r->inertial[r->nbodies - 1].mass_kg, 0.0) << s;
  }
  for (const double s : {0.0, -1.0, std::nan("")}) {
    UrdfOptions o;
    o.scale = s;
    const Expected<Model> r = loadUrdfString(kTwoLinks, "test.urdf", o);
    ASSERT_FALSE(r.hasValue());
    EXPECT_NE(r.error().message.find("scale"), std::string::npos) << r.error().message;
  }
}

// ---- errors: one per class ----

TEST(UrdfErrors, MalformedXml) {
  const std::string xml = "<robot name=\"r\">\n  <link name=\"a\">\n</robot>\n";
  const Expected<Model> r = loadUrdfString(xml, "test.urdf");
  ASSERT_FALSE(r.hasValue());
  // tinyxml2 reports the line of the element left open
  EXPECT_EQ(r.error().message.rfind("test.urdf:2: malformed XML", 0), 0u) << r.error().message;
  EXPECT_NE(r.error().message.find("not closed"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("link"), std::string::npos) << r.error().message;
  const Expected<Model> empty = loadUrdfString("", "test.urdf");
  ASSERT_FALSE(empty.hasValue());
  EXPECT_NE(empty.error().message.find("test.urdf"), std::string::npos);
}

TEST(UrdfErrors, NoRobot) {
  expectError("<?xml version=\"1.0\"?>\n<sdf version=\"1.6\"/>\n", "<sdf", {"<sdf>", "<robot>"});
  expectError("<robot>\n  <link name=\"a\"/>\n</robot>", "<robot>", {"<robot>", "name"});
  expectError("<robot name=\"r\">\n</robot>", "<robot", {"no <link>"});
}

TEST(UrdfErrors, MissingParentOrChildLink) {
  const std::string xml = R"(<robot name="r">
  <link name="a"/>
  <link name="b"/>
  <joint name="j" type="fixed">
    <parent link="nope"/>
    <child link="b"/>
  </joint>
</robot>)";
  expectError(xml, "<parent link=\"nope\"", {"<joint name=\"j\">", "\"nope\"", "no <link"});
  std::string child = xml;
  child.replace(child.find("nope"), 4, "a");
  child.replace(child.find("link=\"b\"/>\n  </joint>"), 8, "link=\"zz\"");
  expectError(child, "<child link=\"zz\"", {"<joint name=\"j\">", "\"zz\""});
  expectError(R"(<robot name="r">
  <link name="a"/>
  <joint name="j" type="fixed">
    <child link="a"/>
  </joint>
</robot>)",
              "<joint name", {"<joint name=\"j\">", "<parent"});
}

TEST(UrdfErrors, LinkWithTwoParents) {
  const std::string xml = R"(<robot name="r">
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint>
  <joint name="j2" type="fixed">
    <parent link="b"/>
    <child link="c"/>
  </joint>
</robot>)";
  expectError(xml, "<child link=\"c\"/>\n  </joint>",
              {"<joint name=\"j2\">", "already the child of <joint name=\"j1\">", "line 5"});
}

TEST(UrdfErrors, Cycle) {
  const std::string cycle = R"(<robot name="r">
  <link name="root"/>
  <link name="a"/>
  <link name="b"/>
  <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
  <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>
</robot>)";
  expectError(cycle, "<joint name=\"ab\"", {"<joint name=\"ab\">", "cycle", "a -> b -> a"});
  const std::string self = R"(<robot name="r">
  <link name="root"/>
  <link name="a"/>
  <joint name="aa" type="fixed"><parent link="a"/><child link="a"/></joint>
</robot>)";
  expectError(self, "<joint name=\"aa\"", {"cycle", "a -> a"});
}

TEST(UrdfErrors, NoRoot) {
  const std::string xml = R"(<robot name="r">
  <link name="a"/>
  <link name="b"/>
  <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
  <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>
</robot>)";
  expectError(xml, "<joint name=\"ab\"", {"cycle", "no link is left as the root"});
}

TEST(UrdfErrors, SeveralRoots) {
  const std::string xml = R"(<robot name="r">
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>)";
  expectError(xml, "<link name=\"c\"", {"<link name=\"c\">", "2 root links", "\"a\"", "\"c\""});
}

TEST(UrdfErrors, DuplicateNames) {
  expectError(R"(<robot name="r">
  <link name="a"/>
  <link name="a"/>
</robot>)",
              "<link name=\"a\"/>\n</robot>", {"<link name=\"a\">", "already exists", "line 2"});
  expectError(R"(<robot name="r">
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
  <joint name="j" type="fixed"><parent link="a"/><child link="c"/></joint>
</robot>)",
              "<joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"c\"",
              {"<joint name=\"j\">", "already exists"});
}

TEST(UrdfErrors, NamesTheModelBuilderRejects) {
  // "world" is body 0's name, "root_joint" the name of the root's joint
  expectError(R"(<robot name="r">
  <link name="a"/>
  <link name="world"/>
  <joint name="j" type="fixed"><parent link="a"/><child link="world"/></joint>
</robot>)",
              "<joint name=\"j\"", {"<joint name=\"j\">", "'world' already exists"});
  expectError(R"(<robot name="r">
  <link name="a"/>
  <link name="b"/>
  <joint name="root_joint" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>)",
              "<joint name=\"root_joint\"", {"<joint name=\"root_joint\">", "already exists"});
}

/// A robot a -> b with one joint of `type`; `inner` goes inside <joint>, `child_link`
/// replaces the plain <link name="b"/>.
std::string oneJoint(const std::string& type, const std::string& inner,
                     const std::string& child_link = "<link name=\"b\"/>") {
  return "<robot name=\"r\">\n  <link name=\"a\"/>\n  " + child_link +
         "\n  <joint name=\"j\" type=\"" + type +
         "\">\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n" + inner +
         "  </joint>\n</robot>\n";
}
const std::string kLimit = "    <limit lower=\"-1\" upper=\"1\"/>\n";

TEST(UrdfErrors, AxisOfZeroLength) {
  const std::string xml = oneJoint("revolute", "    <axis xyz=\"0 0 0\"/>\n" + kLimit);
  expectError(xml, "<axis", {"<joint name=\"j\">", "axis", "zero length"});
  expectError(oneJoint("prismatic", "    <axis xyz=\"0 0 1e-12\"/>\n" + kLimit), "<axis",
              {"zero length"});
  EXPECT_TRUE(loadUrdfString(oneJoint("fixed", "    <axis xyz=\"0 0 0\"/>\n"), "t").hasValue());
}

TEST(UrdfErrors, NonNumericOrNonFinite) {
  expectError(oneJoint("revolute", "    <origin xyz=\"1.0 abc 0\"/>\n" + kLimit), "<origin",
              {"<joint name=\"j\">", "<origin> xyz", "\"abc\" is not a number"});
  expectError(oneJoint("revolute", "    <origin xyz=\"1.0abc 0 0\"/>\n" + kLimit), "<origin",
              {"\"1.0abc\" is not a number"});
  expectError(oneJoint("revolute", "    <origin xyz=\"0 0 0\" rpy=\"nan 0 0\"/>\n" + kLimit),
              "<origin", {"rpy", "\"nan\" is not a finite number"});
  expectError(oneJoint("revolute", "    <origin xyz=\"0 0\"/>\n" + kLimit), "<origin",
              {"expects 3 numbers, got 2"});
  expectError(oneJoint("revolute", "    <origin xyz=\"0 0 0 0\"/>\n" + kLimit), "<origin",
              {"expects 3 numbers, got 4"});
  expectError(oneJoint("revolute", "    <axis xyz=\"1.0 abc 0\"/>\n" + kLimit), "<axis",
              {"<axis> xyz", "\"abc\""});
  expectError(oneJoint("revolute", "    <limit lower=\"-1\" upper=\"inf\"/>\n"), "<limit",
              {"<limit> upper", "\"inf\" is not a finite number"});
  expectError(oneJoint("revolute", "    <limit lower=\"-1\" upper=\"1\" effort=\"1e999\"/>\n"),
              "<limit", {"effort", "out of the range"});
  expectError(oneJoint("revolute", kLimit,
                       "<link name=\"b\">\n    <inertial>\n      <mass value=\"heavy\"/>\n"
                       "      <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" "
                       "izz=\"1\"/>\n    </inertial>\n  </link>"),
              "<mass", {"<link name=\"b\">", "<mass> value", "\"heavy\" is not a number"});
  expectError(oneJoint("revolute", kLimit,
                       "<link name=\"b\">\n    <inertial>\n      <mass value=\"1\"/>\n"
                       "      <inertia ixx=\"1\" ixy=\"NaN\" ixz=\"0\" iyy=\"1\" iyz=\"0\" "
                       "izz=\"1\"/>\n    </inertial>\n  </link>"),
              "<inertia ", {"<inertia> ixy", "\"NaN\""});
  // numbers are read strictly but accept a leading '+' and exponents
  EXPECT_TRUE(
      loadUrdfString(oneJoint("revolute", "    <origin xyz=\"+1 -2.5e-1 .5\"/>\n" + kLimit), "t")
          .hasValue());
}

TEST(UrdfErrors, ValuesBeyondWhatStaysFinite) {
  // checked as written, before scaling or forward kinematics derive sums and
  // products of them (an origin of 1e308 gave a finite-looking but infinite pose)
  expectError(oneJoint("revolute", "    <origin xyz=\"1e308 0 0\"/>\n" + kLimit), "<origin",
              {"<joint name=\"j\">", "<origin> xyz=\"1e308 0 0\"", "beyond ±10000 m"});
  expectError(oneJoint("revolute", "    <origin rpy=\"0 0 1e300\"/>\n" + kLimit), "<origin",
              {"rpy", "beyond ±1000000 rad"});
  expectError(oneJoint("revolute", "    <limit lower=\"-1e300\" upper=\"1\"/>\n"), "<limit",
              {"<limit> lower", "beyond ±1e+09 rad"});
  expectError(oneJoint("prismatic", "    <limit lower=\"-1\" upper=\"1\" effort=\"1e300\"/>\n"),
              "<limit", {"effort", "beyond ±1e+09 N"});
  expectError(oneJoint("revolute", kLimit,
                       "<link name=\"b\">\n    <inertial>\n      <mass value=\"1e300\"/>\n"
                       "      <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" "
                       "izz=\"1\"/>\n    </inertial>\n  </link>"),
              "<mass", {"<mass> value", "beyond ±1000000 kg"});
  expectError(oneJoint("revolute", kLimit,
                       "<link name=\"b\">\n    <inertial>\n      <mass value=\"1\"/>\n"
                       "      <inertia ixx=\"1e200\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" "
                       "izz=\"1\"/>\n    </inertial>\n  </link>"),
              "<inertia ", {"<inertia> ixx", "beyond ±1000000 kg·m²"});
  expectError(
      oneJoint("revolute", kLimit,
               "<link name=\"b\">\n    <collision>\n      <geometry>\n        "
               "<sphere radius=\"1e300\"/>\n      </geometry>\n    </collision>\n  </link>"),
      "<sphere", {"radius", "beyond ±10000 m"});
  // an axis is a direction: huge or tiny, normalised without overflow
  const Expected<Model> huge =
      loadUrdfString(oneJoint("revolute", "    <axis xyz=\"0 0 1e200\"/>\n" + kLimit), "t");
  ASSERT_TRUE(huge.hasValue()) << huge.error().message;
  EXPECT_NEAR(huge->axis[*huge->findJoint("j")].z(), 1.0, kTol);
}

TEST(UrdfErrors, UnknownOrUnsupportedJointType) {
  expectError(oneJoint("hinge", kLimit), "<joint name",
              {"<joint name=\"j\">", "unknown joint type", "\"hinge\""});
  expectError(oneJoint("planar", kLimit), "<joint name", {"\"planar\" is not supported"});
  expectError(
      "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\"/>\n  <joint "
      "name=\"j\">\n    <parent link=\"a\"/><child link=\"b\"/>\n  </joint>\n</robot>",
      "<joint", {"type is missing"});
}

TEST(UrdfErrors, RevoluteWithoutPositionLimits) {
  expectError(oneJoint("revolute", ""), "<joint name",
              {"<joint name=\"j\">", "<limit lower", "continuous"});
  expectError(oneJoint("revolute", "    <limit lower=\"-1\" velocity=\"2\"/>\n"), "<limit",
              {"<limit lower"});
  expectError(oneJoint("prismatic", ""), "<joint name", {"prismatic joint needs <limit"});
  EXPECT_TRUE(loadUrdfString(oneJoint("continuous", ""), "t").hasValue());
}

TEST(UrdfErrors, LowerAboveUpper) {
  expectError(oneJoint("revolute", "    <limit lower=\"1\" upper=\"-1\"/>\n"), "<limit",
              {"<joint name=\"j\">", "lower is greater than upper"});
}

TEST(UrdfErrors, NegativeVelocityOrEffort) {
  expectError(oneJoint("revolute", "    <limit lower=\"-1\" upper=\"1\" velocity=\"-2\"/>\n"),
              "<limit", {"velocity", ">= 0"});
}

TEST(UrdfErrors, NegativeMass) {
  const std::string link =
      "<link name=\"b\">\n    <inertial>\n      <mass value=\"-1\"/>\n"
      "      <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/>\n"
      "    </inertial>\n  </link>";
  expectError(oneJoint("revolute", kLimit, link), "<mass",
              {"<link name=\"b\">", "<mass value=\"-1\">", "mass must be >= 0"});
  expectError(oneJoint("revolute", kLimit,
                       "<link name=\"b\">\n    <inertial>\n      <inertia ixx=\"1\" ixy=\"0\" "
                       "ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/>\n    </inertial>\n  </link>"),
              "<inertial", {"<inertial> has no <mass"});
}

TEST(UrdfErrors, InertiaNotPositiveSemiDefinite) {
  const std::string link =
      "<link name=\"b\">\n    <inertial>\n      <mass value=\"1\"/>\n"
      "      <inertia ixx=\"1\" ixy=\"2\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/>\n"
      "    </inertial>\n  </link>";
  expectError(oneJoint("revolute", kLimit, link), "<inertia ",
              {"<link name=\"b\">", "<inertia>", "not positive semi-definite"});
  expectError(oneJoint("revolute", kLimit,
                       "<link name=\"b\">\n    <inertial>\n      <mass value=\"1\"/>\n"
                       "      <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\"/>\n"
                       "    </inertial>\n  </link>"),
              "<inertia ", {"<inertia>: attribute izz is missing"});
}

TEST(UrdfErrors, BadCollisionGeometry) {
  const auto withGeometry = [](const std::string& geometry) {
    return oneJoint("revolute", kLimit,
                    "<link name=\"b\">\n    <collision>\n      <geometry>\n        " + geometry +
                        "\n      </geometry>\n    </collision>\n  </link>");
  };
  expectError(withGeometry("<box size=\"1 0 1\"/>"), "<box", {"<link name=\"b\">", "> 0"});
  expectError(withGeometry("<sphere radius=\"-1\"/>"), "<sphere", {"radius", "> 0"});
  expectError(withGeometry("<cylinder radius=\"0.1\"/>"), "<cylinder", {"length is missing"});
  expectError(withGeometry("<mesh filename=\"a.stl\"/>"), "<mesh", {"<mesh>", "not supported"});
  expectError(withGeometry("<cone radius=\"1\"/>"), "<cone", {"unknown geometry <cone>"});
  expectError(withGeometry(""), "<geometry>", {"<geometry> is empty"});
  // a capsule may degenerate to a sphere (length 0)
  EXPECT_TRUE(
      loadUrdfString(withGeometry("<capsule radius=\"0.1\" length=\"0\"/>"), "t").hasValue());
  EXPECT_TRUE(
      loadUrdfString(withGeometry("<drake:capsule radius=\"0.1\" length=\"1\"/>"), "t").hasValue());
}

TEST(UrdfErrors, MoreBodiesThanCapacity) {
  // a chain of kMaxBodies + 5 links: the world plus kMaxBodies - 1 bodies fit
  std::string xml = "<robot name=\"long\">\n";
  const std::size_t n = kMaxBodies + 5;
  for (std::size_t k = 0; k < n; ++k) xml += "  <link name=\"l" + std::to_string(k) + "\"/>\n";
  for (std::size_t k = 1; k < n; ++k) {
    xml += "  <joint name=\"j" + std::to_string(k) +
           "\" type=\"continuous\">\n    <parent link=\"l" + std::to_string(k - 1) +
           "\"/>\n    <child link=\"l" + std::to_string(k) + "\"/>\n  </joint>\n";
  }
  xml += "</robot>\n";
  const std::string first_too_many = "j" + std::to_string(kMaxBodies - 1);
  expectError(xml, "<joint name=\"" + first_too_many + "\"",
              {"<joint name=\"" + first_too_many + "\">", "kMaxBodies"});
  const Expected<Model> r = loadUrdfString(xml, "test.urdf");
  ASSERT_FALSE(r.hasValue());
  EXPECT_EQ(r.error().code, StatusCode::kCapacityExceeded);
}

TEST(UrdfErrors, MoreDofThanCapacity) {
  // 11 floating joints = 66 velocity coordinates > kMaxDof = 64
  std::string xml = "<robot name=\"many\">\n  <link name=\"base\"/>\n";
  for (int k = 0; k < 11; ++k) {
    const std::string n = std::to_string(k);
    xml += "  <link name=\"b" + n + "\"/>\n  <joint name=\"f" + n +
           "\" type=\"floating\"><parent link=\"base\"/><child link=\"b" + n + "\"/></joint>\n";
  }
  xml += "</robot>\n";
  expectError(xml, "<joint name=\"f10\"", {"<joint name=\"f10\">", "kMaxDof"});
}

// ---- hc_spherical errors ----

std::string ballWith(const std::string& from, const std::string& to) {
  std::string xml = kBall;
  const std::size_t pos = xml.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) xml.replace(pos, from.size(), to);
  return xml;
}

TEST(UrdfSphericalErrors, UnknownJoint) {
  expectError(ballWith("sh_x sh_y sh_z", "sh_x sh_q sh_z"), "<hc_spherical",
              {"<hc_spherical name=\"shoulder\">", "no <joint name=\"sh_q\">"});
  expectError(ballWith("sh_x sh_y sh_z", "sh_x sh_y"), "<hc_spherical", {"exactly three"});
  expectError(ballWith("sh_x sh_y sh_z", "sh_x elbow sh_z"), "<hc_spherical", {"not a chain"});
  expectError(ballWith("joints=\"sh_x sh_y sh_z\"", ""), "<hc_spherical", {"joints is missing"});
}

TEST(UrdfSphericalErrors, NotAChain) {
  expectError(ballWith("sh_x sh_y sh_z", "sh_y sh_x sh_z"), "<hc_spherical",
              {"<hc_spherical name=\"shoulder\">", "not a chain", "parent to child"});
}

TEST(UrdfSphericalErrors, NonIdentityIntermediateOrigin) {
  const std::string xml = ballWith(
      "<parent link=\"sh_a\"/><child link=\"sh_b\"/>\n    <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>",
      "<parent link=\"sh_a\"/><child link=\"sh_b\"/>\n    <origin xyz=\"0 0 0\" rpy=\"0 0.01 "
      "0\"/>");
  expectError(xml, "<hc_spherical", {"<joint name=\"sh_y\">", "non-identity <origin>"});
}

TEST(UrdfSphericalErrors, NonOrthogonalAxes) {
  expectError(ballWith("<axis xyz=\"0 1 0\"/>\n    <limit velocity",
                       "<axis xyz=\"0.1 1 0\"/>\n"
                       "    <limit velocity"),
              "<hc_spherical",
              {"not orthogonal", "<joint name=\"sh_x\">", "<joint name=\"sh_y\">"});
}

TEST(UrdfSphericalErrors, IntermediateLinkWithMassOrCollision) {
  expectError(ballWith("<link name=\"sh_a\"/>",
                       "<link name=\"sh_a\"><inertial><mass value=\"0.1\"/><inertia ixx=\"0\" "
                       "ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/></inertial></link>"),
              "<hc_spherical", {"<link name=\"sh_a\">", "massless"});
  expectError(ballWith("<link name=\"sh_a\"/>",
                       "<link name=\"sh_a\"><collision><geometry><sphere radius=\"0.1\"/>"
                       "</geometry></collision></link>"),
              "<hc_spherical", {"<link name=\"sh_a\">", "<collision>"});
}

TEST(UrdfSphericalErrors, BadMaxAngleAndJointType) {
  expectError(ballWith("max_angle=\"1.5\"", "max_angle=\"-1\""), "<hc_spherical", {"max_angle"});
  expectError(ballWith("max_angle=\"1.5\"", "max_angle=\"wide\""), "<hc_spherical",
              {"\"wide\" is not a number"});
  expectError(
      ballWith("<joint name=\"sh_y\" type=\"continuous\">", "<joint name=\"sh_y\" type=\"fixed\">"),
      "<hc_spherical", {"<joint name=\"sh_y\">", "not revolute"});
}

}  // namespace
