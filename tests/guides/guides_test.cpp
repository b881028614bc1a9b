// guides/: the virtual mechanisms against independent computations: setup
// errors, projections (closed forms, a densely sampled polyline), Jacobians by
// central differences, convergence, pointing, the cone's limit, the energy
// ledger and the tank, allocation and non-finite inputs.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/guides/guides.hpp"

namespace {

using hc::control::Target;
using hc::guides::GuideConfig;
using hc::guides::GuideData;
using hc::guides::GuideModel;
using hc::guides::GuideType;
using hc::sim::Mat3;
using hc::sim::Se3;
using hc::sim::Vec3;
using hc::sim::Vec6;

constexpr double kDt = 1e-3;
const std::vector<std::string> kPoints{"hand", "head", "foot", "elbow", "pelvis", "wrist"};

GuideConfig axisGuide() {
  GuideConfig c;
  c.name = "drill";
  c.type = GuideType::kAxis;
  c.point = "hand";
  c.origin = {0.3, 0.1, 0.9};
  c.direction = {0.2, -0.3, 1.0};
  c.tool_axis = {0.0, 0.0, 1.0};
  return c;
}
GuideConfig planeGuide() {
  GuideConfig c;
  c.name = "table";
  c.type = GuideType::kPlane;
  c.point = "head";
  c.origin = {0.0, 0.2, 0.8};
  c.direction = {0.1, 0.2, 1.0};
  c.tool_axis = {1.0, 0.0, 0.0};
  return c;
}
GuideConfig pointAtGuide() {
  GuideConfig c;
  c.name = "spotlight";
  c.type = GuideType::kPointAt;
  c.point = "foot";
  c.target_point = {1.0, 1.0, 2.0};
  c.tool_axis = {0.0, 1.0, 0.0};
  return c;
}
GuideConfig pathGuide() {
  GuideConfig c;
  c.name = "seam";
  c.type = GuideType::kPath;
  c.point = "elbow";
  c.path = {{0.0, 0.0, 1.0}, {0.3, 0.0, 1.0}, {0.4, 0.2, 1.1}, {0.4, 0.5, 1.0}};
  return c;
}
GuideConfig coneGuide() {
  GuideConfig c;
  c.name = "cone";
  c.type = GuideType::kCone;
  c.point = "pelvis";
  c.direction = {0.0, 0.3, 1.0};
  c.tool_axis = {0.0, 0.0, 1.0};
  c.cone_half_angle_rad = 0.2;
  return c;
}

GuideModel model(std::vector<GuideConfig> g) {
  auto m = GuideModel::create(std::move(g), kPoints, kDt);
  if (!m) ADD_FAILURE() << m.error().message;
  return std::move(m).value();
}

Mat3 rotation(const Vec3& w) { return hc::sim::expSo3(w); }

Se3 pose(const Vec3& p, const Vec3& w) {
  Se3 x;
  x.p = p;
  x.R = rotation(w);
  return x;
}

Se3 randomPose(std::mt19937& rng, double spread) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Vec3 p(u(rng), u(rng), u(rng));
  const Vec3 w(u(rng), u(rng), u(rng));
  return pose(Vec3(0.2, 0.2, 1.0) + spread * p, 1.5 * w);
}

// ---- setup ----

struct BadField {
  const char* what;  // the field the message must name
  void (*mutate)(std::vector<GuideConfig>&);
};

TEST(GuideSetup, EveryBadFieldIsNamedWithTheGuide) {
  const BadField cases[] = {
      {"direction", [](auto& g) { g[0].direction = Vec3::Zero(); }},
      {"direction", [](auto& g) { g[0].direction.x() = NAN; }},
      {"tool_axis", [](auto& g) { g[1].tool_axis = Vec3::Zero(); }},
      {"origin", [](auto& g) { g[0].origin.y() = INFINITY; }},
      {"path", [](auto& g) { g[3].path.resize(1); }},
      {"path", [](auto& g) { g[3].path.assign(hc::guides::kMaxPathPoints + 1, Vec3::Zero()); }},
      {"coincide", [](auto& g) { g[3].path[2] = g[3].path[1]; }},
      {"path",
       [](auto& g) {
         g[0].path = {Vec3::Zero(), Vec3::UnitX()};
       }},
      {"cone_half_angle_rad", [](auto& g) { g[4].cone_half_angle_rad = 0.0; }},
      {"cone_half_angle_rad", [](auto& g) { g[4].cone_half_angle_rad = 1.6; }},
      {"stiffness_n_per_m", [](auto& g) { g[0].stiffness_n_per_m = 0.0; }},
      {"damping_n_s_per_m", [](auto& g) { g[1].damping_n_s_per_m = -1.0; }},
      {"stiffness_nm_per_rad", [](auto& g) { g[2].stiffness_nm_per_rad = NAN; }},
      {"damping_nm_s_per_rad", [](auto& g) { g[3].damping_nm_s_per_rad = INFINITY; }},
      {"mechanism_damping_n_s_per_m", [](auto& g) { g[4].mechanism_damping_n_s_per_m = 0.0; }},
      {"mechanism_damping_nm_s_per_rad",
       [](auto& g) { g[0].mechanism_damping_nm_s_per_rad = 0.0; }},
      {"release_at_s", [](auto& g) { g[1].release_at_s = g[1].engage_at_s; }},
      {"ramp_s", [](auto& g) { g[2].ramp_s = -0.1; }},
      {"ramp_s = 0", [](auto& g) { g[2].ramp_s = 0.0, g[2].tank_initial_j = 0.0; }},
      {"tank_max_j", [](auto& g) { g[3].tank_initial_j = 3.0, g[3].tank_max_j = 2.0; }},
      {"point 'nose'", [](auto& g) { g[0].point = "nose"; }},
      {"already has guide", [](auto& g) { g[1].point = g[0].point; }},
      {"aim_at 'nose'", [](auto& g) { g[2].aim_at = "nose"; }},
      {"own point", [](auto& g) { g[2].aim_at = g[2].point; }},
      {"aim_at is only", [](auto& g) { g[4].aim_at = "hand"; }},
      {"name is used", [](auto& g) { g[1].name = g[0].name; }},
  };
  for (const BadField& bf : cases) {
    std::vector<GuideConfig> g{axisGuide(), planeGuide(), pointAtGuide(), pathGuide(), coneGuide()};
    const std::vector<std::string> names0 = [&] {
      std::vector<std::string> n;
      for (const auto& c : g) n.push_back(c.name);
      return n;
    }();
    bf.mutate(g);
    auto m = GuideModel::create(g, kPoints, kDt);
    ASSERT_FALSE(m) << bf.what;
    const std::string& msg = m.error().message;
    EXPECT_NE(msg.find(bf.what), std::string::npos) << msg;
    bool names_guide = false;
    for (const auto& n : names0) names_guide |= msg.find("guide '" + n + "'") != std::string::npos;
    EXPECT_TRUE(names_guide) << msg;
  }
  // the whole set is valid, and a ninth guide is refused
  std::vector<GuideConfig> ok{axisGuide(), planeGuide(), pointAtGuide(), pathGuide(), coneGuide()};
  ASSERT_TRUE(GuideModel::create(ok, kPoints, kDt));
  std::vector<GuideConfig> many(hc::guides::kMaxGuides + 1, axisGuide());
  auto m = GuideModel::create(many, kPoints, kDt);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("at most 8"), std::string::npos) << m.error().message;
  EXPECT_FALSE(GuideModel::create(ok, kPoints, 0.0));
}

TEST(GuideSetup, DirectionsAreNormalisedAndPathLengthsComputed) {
  const GuideModel gm = model({axisGuide(), pathGuide()});
  EXPECT_NEAR(gm.config(0).direction.norm(), 1.0, 1e-15);
  const auto& p = pathGuide().path;
  const double len = (p[1] - p[0]).norm() + (p[2] - p[1]).norm() + (p[3] - p[2]).norm();
  EXPECT_NEAR(gm.pathLength(1), len, 1e-15);
  EXPECT_EQ(gm.dof(0), 2);
  EXPECT_EQ(gm.dof(1), 1);
}

// ---- projections, against closed forms ----

double angle(const Vec3& a, const Vec3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

TEST(GuideProjection, AxisAndPlaneAgainstClosedForms) {
  const GuideModel gm = model({axisGuide(), planeGuide()});
  std::mt19937 rng(7);
  for (int k = 0; k < 500; ++k) {
    const Se3 x = randomPose(rng, 0.5);
    {  // point to line: the foot of the perpendicular, at |r × a| from x
      const GuideConfig& c = gm.config(0);
      const Vec3 a = axisGuide().direction.normalized();
      const Se3 y = hc::guides::project(gm, 0, x);
      const Vec3 r = x.p - axisGuide().origin;
      EXPECT_LT((y.p - axisGuide().origin).cross(a).norm(), 1e-12);
      EXPECT_NEAR((x.p - y.p).norm(), r.cross(a).norm(), 1e-12);
      EXPECT_LT((y.R * c.tool_axis - a).norm(), 1e-12);
      // the minimal rotation: turned by exactly the tool axis's angle to a
      EXPECT_NEAR(hc::sim::logSo3(y.R * x.R.transpose()).norm(), angle(x.R * c.tool_axis, a), 1e-9);
    }
    {  // point to plane: x − ((x − o)·n) n
      const GuideConfig& c = gm.config(1);
      const Vec3 n = planeGuide().direction.normalized();
      const Se3 y = hc::guides::project(gm, 1, x);
      EXPECT_NEAR((y.p - planeGuide().origin).dot(n), 0.0, 1e-12);
      EXPECT_NEAR((x.p - y.p).norm(), std::abs((x.p - planeGuide().origin).dot(n)), 1e-12);
      EXPECT_LT((x.p - y.p).cross(n).norm(), 1e-12);
      EXPECT_LT((y.R * c.tool_axis - n).norm(), 1e-12);
    }
  }
}

TEST(GuideProjection, PathAgainstDenseSampling) {
  const GuideModel gm = model({pathGuide()});
  const auto& pts = pathGuide().path;
  std::vector<Vec3> samples;  // 20000 points a segment: spacing under 20 µm
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    for (int j = 0; j <= 20000; ++j) samples.push_back(pts[i] + (pts[i + 1] - pts[i]) * (j / 2e4));
  }
  std::mt19937 rng(8);
  for (int k = 0; k < 200; ++k) {
    const Se3 x = randomPose(rng, 0.4);
    double best = 1e9;
    Vec3 best_p = Vec3::Zero();
    for (const Vec3& s : samples) {
      if ((x.p - s).norm() < best) best = (x.p - s).norm(), best_p = s;
    }
    const Se3 y = hc::guides::project(gm, 0, x);
    EXPECT_LE((x.p - y.p).norm(), best + 1e-12);
    EXPECT_GE((x.p - y.p).norm(), best - 2e-5);
    EXPECT_LT((y.p - best_p).norm(), 1e-3);  // the same branch of the polyline
    EXPECT_TRUE(y.R.isApprox(x.R, 1e-15));
  }
}

TEST(GuideProjection, PointAtAimsAndConeLimits) {
  const GuideModel gm = model({pointAtGuide(), coneGuide()});
  std::mt19937 rng(9);
  const double limit = coneGuide().cone_half_angle_rad;
  const Vec3 a = coneGuide().direction.normalized();
  int outside = 0;
  for (int k = 0; k < 500; ++k) {
    const Se3 x = randomPose(rng, 0.5);
    const Se3 y = hc::guides::project(gm, 0, x);
    const Vec3 u = (pointAtGuide().target_point - x.p).normalized();
    EXPECT_LE(angle(y.R * pointAtGuide().tool_axis, u), 1e-9);
    EXPECT_TRUE(y.p.isApprox(x.p, 0.0));
    const Vec3 other(0.5, -0.5, 0.0);
    const Se3 y2 = hc::guides::project(gm, 0, x, &other);
    EXPECT_LE(angle(y2.R * pointAtGuide().tool_axis, (other - x.p).normalized()), 1e-9);

    const Se3 c = hc::guides::project(gm, 1, x);
    const double before = angle(x.R * coneGuide().tool_axis, a);
    const double after = angle(c.R * coneGuide().tool_axis, a);
    if (before > limit) {
      ++outside;
      EXPECT_NEAR(after, limit, 1e-12);
      EXPECT_NEAR(hc::sim::logSo3(c.R * x.R.transpose()).norm(), before - limit, 1e-9);
    } else {
      EXPECT_TRUE(c.R.isApprox(x.R, 0.0));
    }
  }
  EXPECT_GT(outside, 100);
  // the tool axis exactly opposite the cone's axis: turned back onto the limit all the same
  Se3 x;
  x.R = Eigen::AngleAxisd(std::numbers::pi, a.unitOrthogonal()).toRotationMatrix() *
        Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), a).toRotationMatrix();
  ASSERT_NEAR(angle(x.R * Vec3::UnitZ(), a), std::numbers::pi, 1e-12);
  const Se3 c = hc::guides::project(gm, 1, x);
  EXPECT_NEAR(angle(c.R * Vec3::UnitZ(), a), limit, 1e-9);
}

// ---- Jacobians by central differences ----

Vec6 poseDiff(const Se3& a, const Se3& b) {  // a ⊖ b
  Vec6 d;
  d.head<3>() = a.p - b.p;
  d.tail<3>() = hc::sim::logSo3(a.R * b.R.transpose());
  return d;
}

TEST(GuideJacobian, CentralDifferencesOfTheEndPose) {
  const GuideModel gm =
      model({axisGuide(), planeGuide(), pointAtGuide(), pathGuide(), coneGuide()});
  GuideData gd(gm);
  std::mt19937 rng(10);
  std::vector<Target> op(kPoints.size());
  for (auto& t : op) t.pose = randomPose(rng, 0.3);
  ASSERT_TRUE(hc::guides::initialize(gm, gd, op).isOk());
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h = 1e-6;
  double worst = 0.0;
  for (std::size_t g = 0; g < gm.size(); ++g) {
    for (int trial = 0; trial < 20; ++trial) {
      const auto& st = gd.state[g];
      Vec6 s = st.s;
      switch (gm.config(g).type) {
        case GuideType::kAxis:
          s << u(rng), 3 * u(rng), 0, 0, 0, 0;
          break;
        case GuideType::kPlane:
          s << u(rng), u(rng), 3 * u(rng), 0, 0, 0;
          break;
        case GuideType::kPointAt:
          break;                  // at the chart's origin, where step uses it
        case GuideType::kPath: {  // inside a segment (a vertex has two one-sided derivatives)
          const std::size_t i = trial % 3;
          const double s0 = gm.pathArcLength(g, i), s1 = gm.pathArcLength(g, i + 1);
          s(0) = s0 + (0.1 + 0.8 * (u(rng) + 1) / 2) * (s1 - s0);
          break;
        }
        case GuideType::kCone:
          s.tail<3>() = Vec3(u(rng), u(rng), u(rng));
          break;
      }
      const hc::sim::Mat6 J = hc::guides::jacobian(gm, g, st, s);
      for (int j = 0; j < gm.dof(g); ++j) {
        Vec6 sp = s, sm = s;
        sp(j) += h;
        sm(j) -= h;
        const Vec6 fd =
            poseDiff(hc::guides::endPose(gm, g, st, sp), hc::guides::endPose(gm, g, st, sm)) /
            (2 * h);
        worst = std::max(worst, (fd - J.col(j)).norm());
        EXPECT_LT((fd - J.col(j)).norm(), 1e-7)
            << gm.config(g).name << " column " << j << "\nfd " << fd.transpose() << "\nJ  "
            << J.col(j).transpose();
      }
      for (int j = gm.dof(g); j < 6; ++j) EXPECT_EQ(J.col(j).norm(), 0.0);
    }
  }
  std::printf("Jacobians: largest |central difference - J column| %.2e (h = %g)\n", worst, h);
}

// ---- the cycle ----

// A manikin stand-in for the controller: a frame on a spring K_cp to the control
// point's target, moving by first order towards it; F_cp is that spring's wrench
// on the frame.
struct Manikin {
  std::vector<Se3> x;
  double k_lin = 600.0, k_rot = 15.0, rate = 0.0;  // rate [1/s]: how fast the frame follows
  Vec6 wrench(std::size_t i, const Target& t) const {
    Vec6 e = poseDiff(t.pose, x[i]);
    e.head<3>() *= k_lin;
    e.tail<3>() *= k_rot;
    return e;
  }
  double energy(std::size_t i, const Target& t) const {
    const Vec6 e = poseDiff(t.pose, x[i]);
    return 0.5 * (k_lin * e.head<3>().squaredNorm() + k_rot * e.tail<3>().squaredNorm());
  }
  void follow(const std::vector<Target>& t, double dt) {
    for (std::size_t i = 0; i < x.size(); ++i) {
      const Vec6 d = poseDiff(t[i].pose, x[i]) * (rate * dt);
      x[i].p += d.head<3>();
      x[i].R = rotation(d.tail<3>()) * x[i].R;
    }
  }
};

struct Loop {
  GuideModel gm;
  GuideData gd;
  std::vector<Target> op, cp;
  std::vector<Vec6> wrench;
  explicit Loop(GuideModel m)
      : gm(std::move(m)),
        gd(gm),
        op(kPoints.size()),
        cp(kPoints.size()),
        wrench(kPoints.size(), Vec6::Zero()) {}
  hc::Status step(double t) { return hc::guides::step(gm, gd, t, op, wrench, cp); }
};

GuideConfig engagedNow(GuideConfig c) {
  c.engage_at_s = -1.0;
  c.ramp_s = 0.0;
  c.tank_initial_j = 1.0;
  return c;
}

TEST(GuideCycle, TheMechanismConvergesToTheProjectionOfAStaticTarget) {
  Loop L(model({engagedNow(axisGuide()), engagedNow(planeGuide()), engagedNow(pathGuide())}));
  const Se3 start = pose({0.25, 0.15, 0.95}, {0.1, 0.2, 0.3});
  for (auto& t : L.op) t.pose = start;
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  const Se3 goal = pose({0.35, 0.05, 1.05}, {0.2, -0.1, 0.5});
  for (auto& t : L.op) t.pose = goal;
  for (int n = 0; n < 5000; ++n) ASSERT_TRUE(L.step(n * kDt).isOk());
  for (std::size_t g = 0; g < L.gm.size(); ++g) {
    const auto& st = L.gd.state[g];
    EXPECT_EQ(st.w, 1.0);
    Se3 want = hc::guides::project(L.gm, g, goal);
    if (L.gm.config(g).type == GuideType::kPath) want.R = start.R;  // held since it engaged
    EXPECT_LT((st.end.p - want.p).norm(), 1e-6) << L.gm.config(g).name;
    EXPECT_LT(hc::sim::logSo3(st.end.R * want.R.transpose()).norm(), 1e-6) << L.gm.config(g).name;
    EXPECT_LT(st.set_distance_m, 1e-12) << L.gm.config(g).name;
    EXPECT_TRUE(L.cp[L.gm.pointIndex(g)].pose.isApprox(st.end, 1e-15));
  }
  // the drill reaches the target's projection on its line (closed form)
  const Vec3 a = axisGuide().direction.normalized();
  const Vec3 foot = axisGuide().origin + (goal.p - axisGuide().origin).dot(a) * a;
  EXPECT_LT((L.gd.state[0].end.p - foot).norm(), 1e-6);
  EXPECT_LT(L.gd.state[0].axis_error_rad, 1e-12);
  EXPECT_LT(L.gd.state[1].axis_error_rad, 1e-12);
}

// The control point's damper in the loop: a first-order stand-in for the
// manikin's frame (B_m ẋ = K_cp e + B_c (v_t − v), solved for v, as eq. 2 does
// for one body) tracks the guide's target and returns the spring wrench the
// controller would. Given B_c (create's cp_damping), the guide takes the damper
// at its new velocity and the loop is still; without it (the baseline), the
// damper's share of the last wrench feeds the mechanism's velocity back a step
// late with gain ~ B_c / B_v > 1 and the roll about the drill's axis grows
// until the wrench is thousands of times larger.
double closedLoopPeakWrench(bool give_damping) {
  GuideConfig c = engagedNow(axisGuide());
  const Vec6 kcp = (Vec6() << 1000, 1000, 1000, 100, 100, 100).finished();
  const Vec6 bcp = (Vec6() << 50, 50, 50, 5, 5, 5).finished();
  const Vec6 bm = (Vec6() << 200, 200, 200, 2, 2, 2).finished();  // the frame's own damping
  std::vector<hc::sim::Mat6> K(kPoints.size(), hc::sim::Mat6(kcp.asDiagonal()));
  std::vector<hc::sim::Mat6> B(kPoints.size(), hc::sim::Mat6(bcp.asDiagonal()));
  auto gm = GuideModel::create(
      {c}, kPoints, kDt, K,
      give_damping ? std::span<const hc::sim::Mat6>(B) : std::span<const hc::sim::Mat6>());
  EXPECT_TRUE(gm) << gm.error().message;
  GuideData gd(*gm);
  std::vector<Target> op(kPoints.size()), cp(kPoints.size());
  std::vector<Vec6> wrench(kPoints.size(), Vec6::Zero());
  op[0].pose = pose({0.31, 0.12, 0.95}, {0.05, -0.04, 0.1});
  EXPECT_TRUE(hc::guides::initialize(*gm, gd, op).isOk());
  Se3 x = op[0].pose;  // the stand-in frame
  double peak = 0.0;
  for (int n = 0; n < 3000; ++n) {
    const double t = n * kDt;
    op[0].pose.R = hc::sim::expSo3(Vec3(0.0, 0.0, 0.02 * std::sin(3.0 * t))) * op[0].pose.R;
    if (!hc::guides::step(*gm, gd, t, op, wrench, cp).isOk()) return 1e300;
    // the frame's step: v = (K e + B_c v_t) / (B_m + B_c), then the spring's wrench
    const Vec6 e = hc::control::poseError(x, cp[0].pose);
    Vec6 v;
    for (int j = 0; j < 6; ++j) v(j) = (kcp(j) * e(j) + bcp(j) * cp[0].twist(j)) / (bm(j) + bcp(j));
    wrench[0] = kcp.cwiseProduct(e) + bcp.cwiseProduct(cp[0].twist - v);
    x.p += kDt * v.head<3>();
    x.R = hc::sim::expSo3(kDt * v.tail<3>()) * x.R;
    if (!wrench[0].allFinite()) return 1e300;
    peak = std::max(peak, wrench[0].norm());
  }
  return peak;
}

TEST(GuideCycle, TheControlPointsDamperIsTakenImplicitly) {
  const double with = closedLoopPeakWrench(true);
  const double without = closedLoopPeakWrench(false);
  std::printf("closed loop over 3 s: peak |F_cp| %.3g with B_c given, %.3g without\n", with,
              without);
  EXPECT_LT(with, 50.0);
  EXPECT_GT(without, 100.0 * with) << "the baseline should show the delayed damper's instability";
}

TEST(GuideCycle, PointAtFollowsAMovingAimPoint) {
  GuideConfig c = engagedNow(pointAtGuide());
  c.aim_at = "hand";  // the drill's tip, 10 cm along the hand's z
  c.aim_offset = {0.0, 0.0, 0.1};
  GuideConfig d = engagedNow(axisGuide());  // the hand has its own guide, stepped first
  Loop L(model({d, c}));
  for (auto& t : L.op) t.pose = pose({0.3, 0.1, 1.0}, {0.0, 0.0, 0.0});
  L.op[2].pose = pose({0.0, -0.5, 0.4}, {0.3, 0.0, 0.0});
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  double worst = 0.0;
  for (int n = 0; n < 3000; ++n) {
    const double t = n * kDt;
    // the hand's target moves along the drill's line and beside it, the spotlight's too
    L.op[0].pose =
        pose(Vec3(0.3, 0.1, 1.0) + 0.1 * Vec3(std::sin(3 * t), std::cos(2 * t), std::sin(t)),
             Vec3(0.2 * std::sin(t), 0.0, 0.0));
    L.op[2].pose = pose(Vec3(0.0, -0.5, 0.4) + 0.05 * Vec3(std::cos(t), 0.0, std::sin(2 * t)),
                        Vec3(0.3, 0.0, 0.0));
    ASSERT_TRUE(L.step(t).isOk());
    const auto& st = L.gd.state[1];
    const Vec3 aim = L.cp[0].pose.act(c.aim_offset);  // the hand's target after its guide
    worst = std::max(worst, angle(st.end.R * c.tool_axis, (aim - st.end.p).normalized()));
    EXPECT_NEAR(st.axis_error_rad, angle(st.end.R * c.tool_axis, (aim - st.end.p).normalized()),
                1e-12);
  }
  std::printf("point_at, moving aim point: largest pointing error after a step %.3g rad\n", worst);
  EXPECT_LE(worst, 1e-9);
}

// A rotation turning unit a onto unit b by the least angle (test-local).
Mat3 turn(const Vec3& a, const Vec3& b) {
  const Vec3 k = a.cross(b);
  if (k.norm() < 1e-15) return Mat3::Identity();
  return Eigen::AngleAxisd(std::atan2(k.norm(), a.dot(b)), k.normalized()).toRotationMatrix();
}

TEST(GuideCycle, TheConeNeverExceedsItsLimit) {
  Loop L(model({engagedNow(coneGuide())}));
  const std::size_t i = 4;
  const Vec3 a = coneGuide().direction.normalized();
  const Vec3 m = a.cross(Vec3::UnitX()).normalized();
  const Mat3 base = turn(Vec3::UnitZ(), a);  // the tool axis (z) along the cone's axis
  // the target's tool axis 0.5 rad off the axis (the limit is 0.2), circling it at 1 rad/s
  auto target = [&](double t) {
    Se3 x;
    x.p = Vec3(0.1 * std::sin(t), 0.0, 1.0);
    x.R = Eigen::AngleAxisd(t, a).toRotationMatrix() *
          Eigen::AngleAxisd(0.5, m).toRotationMatrix() * base;
    return x;
  };
  L.op[i].pose = target(0.0);
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  double worst = 0.0;
  for (int n = 0; n < 4000; ++n) {
    L.op[i].pose = target(n * kDt);
    ASSERT_TRUE(L.step(n * kDt).isOk());
    const double th = angle(L.gd.state[0].end.R * Vec3::UnitZ(), a);
    worst = std::max(worst, th);
    ASSERT_LE(th, 0.2 + 1e-9) << n;
  }
  std::printf("cone: largest angle %.15f rad (limit 0.2)\n", worst);
  EXPECT_GT(worst, 0.2 - 1e-6);  // it was pulled onto the limit
  EXPECT_GT(L.gd.state[0].ledger.dissipated_j, 0.0);
}

// ---- energy ----

// every type at w = 1, F_cp = 0, the operator's target static after one jump:
// the stored energy never rises (the mechanism is passive)
TEST(GuideEnergy, AtFixedEngagementTheStoredEnergyNeverRises) {
  Loop L(model({engagedNow(axisGuide()), engagedNow(planeGuide()), engagedNow(pointAtGuide()),
                engagedNow(pathGuide()), engagedNow(coneGuide())}));
  std::mt19937 rng(11);
  for (auto& t : L.op) t.pose = randomPose(rng, 0.2);
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  for (auto& t : L.op) t.pose = randomPose(rng, 0.2);
  ASSERT_TRUE(L.step(0.0).isOk());  // the jump: the operator's port pays it
  std::vector<double> last(L.gm.size()), first(L.gm.size()), rise(L.gm.size(), -1e9);
  for (std::size_t g = 0; g < L.gm.size(); ++g) first[g] = last[g] = L.gd.state[g].ledger.stored_j;
  for (int n = 1; n < 3000; ++n) {
    ASSERT_TRUE(L.step(n * kDt).isOk());
    for (std::size_t g = 0; g < L.gm.size(); ++g) {
      const double e = L.gd.state[g].ledger.stored_j;
      rise[g] = std::max(rise[g], e - last[g]);
      last[g] = e;
    }
  }
  for (std::size_t g = 0; g < L.gm.size(); ++g) {
    std::printf("%-9s stored %.4g -> %.4g J, largest rise in a step %.3g J\n",
                L.gm.config(g).name.c_str(), first[g], last[g], rise[g]);
    EXPECT_LE(rise[g], 1e-15 * first[g]) << L.gm.config(g).name;  // rounding on ~50 J
    EXPECT_LT(last[g], first[g]) << L.gm.config(g).name;
  }
}

// The balance stored(n) − stored(0) = operator_port − out_port − dissipated +
// kinematic over 1000 steps, all five types moving, ramps engaging and
// releasing, the control points' wrenches from the stand-in manikin; and the
// tanks' balance.
TEST(GuideEnergy, TheLedgerBalances) {
  std::vector<GuideConfig> cfg{axisGuide(), planeGuide(), pointAtGuide(), pathGuide(), coneGuide()};
  for (std::size_t g = 0; g < cfg.size(); ++g) {
    cfg[g].engage_at_s = 0.05 * g;
    cfg[g].ramp_s = 0.3;
    cfg[g].release_at_s = 0.7;
  }
  cfg[2].aim_at = "wrist";  // a point without a guide, moving, a metre above the wrist
  cfg[2].aim_offset = {0.0, 0.0, 1.0};
  Loop L(model(cfg));
  Manikin man;
  man.rate = 20.0;
  auto targets = [&](double t) {
    for (std::size_t i = 0; i < L.op.size(); ++i) {
      const double f = 1.0 + 0.3 * i;
      L.op[i].pose = pose(Vec3(0.2 + 0.1 * std::sin(f * t), 0.1 * std::cos(2 * f * t),
                               1.0 + 0.05 * std::sin(3 * t + i)),
                          Vec3(0.4 * std::sin(t + i), 0.3 * std::cos(f * t), 0.2 * i));
      L.op[i].twist << 0.1 * f * std::cos(f * t), -0.2 * f * std::sin(2 * f * t),
          0.15 * std::cos(3 * t + i), 0.4 * std::cos(t + i), -0.3 * f * std::sin(f * t), 0.0;
    }
  };
  targets(0.0);
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  L.cp = L.op;
  for (const auto& t : L.op) man.x.push_back(t.pose);
  std::vector<double> stored0(L.gm.size());
  for (std::size_t g = 0; g < L.gm.size(); ++g) stored0[g] = L.gd.state[g].ledger.stored_j;
  for (int n = 1; n <= 1000; ++n) {
    targets(n * kDt);
    for (std::size_t i = 0; i < L.op.size(); ++i) L.wrench[i] = man.wrench(i, L.cp[i]);
    ASSERT_TRUE(L.step(n * kDt).isOk());
    man.follow(L.cp, kDt);
  }
  for (std::size_t g = 0; g < L.gm.size(); ++g) {
    const auto& l = L.gd.state[g].ledger;
    const double balance = l.stored_j - stored0[g] -
                           (l.operator_port_j - l.out_port_j - l.dissipated_j + l.kinematic_j);
    const double tank = l.tank_j - L.gm.config(g).tank_initial_j -
                        (l.dissipated_j - l.numerical_j - l.engagement_j - l.spilled_j);
    std::printf(
        "%-9s residual %.2e J, tank residual %.2e J | op %.4f out %.4f dissipated %.4f "
        "(numerical %.2e) kinematic %.2e engagement %.4f J\n",
        L.gm.config(g).name.c_str(), balance, tank, l.operator_port_j, l.out_port_j, l.dissipated_j,
        l.numerical_j, l.kinematic_j, l.engagement_j);
    EXPECT_LT(std::abs(balance), 1e-6) << L.gm.config(g).name;
    EXPECT_LT(std::abs(tank), 1e-9) << L.gm.config(g).name;
    EXPECT_GT(std::abs(l.operator_port_j), 1e-3) << L.gm.config(g).name;
    EXPECT_GT(l.dissipated_j - l.numerical_j, 0.0) << L.gm.config(g).name;
    EXPECT_NE(l.engagement_j, 0.0) << L.gm.config(g).name;
    // the integration's own share stays small next to the dampers'
    EXPECT_LT(std::abs(l.numerical_j), 1e-3 * (l.dissipated_j - l.numerical_j))
        << L.gm.config(g).name;
  }
}

// Engaging with the control point's spring stretched: the energy the ramp puts
// into that spring is paid by the tank, to the joule the tank lost; with a
// tiny tank the ramp waits where the tank is spent, and never drives it below 0.
struct EngageRun {
  double w = 0.0, tank = 0.0, min_tank = 1e9, spring_rise = 0.0, engagement = 0.0, sum = 0.0;
  bool waited = false;
};

EngageRun engage(double tank_j, bool with_k_cp, double ramp_s = 0.2) {
  GuideConfig c = axisGuide();
  c.engage_at_s = 0.0;
  c.ramp_s = ramp_s;
  c.tank_initial_j = tank_j;
  c.tank_max_j = std::max(2.0, tank_j);
  Manikin man;
  std::vector<hc::sim::Mat6> k_cp(kPoints.size(), hc::sim::Mat6::Zero());
  for (auto& k : k_cp) k.diagonal() << 600, 600, 600, 15, 15, 15;
  auto gm = GuideModel::create({c}, kPoints, kDt, with_k_cp ? k_cp : decltype(k_cp){});
  if (!gm) return {};
  Loop L(std::move(gm).value());
  // the operator's target (and the manikin's frame) 5 cm off the line, normal to
  // it, the tool axis along it: the engagement moves the target 5 cm, no turn
  const Vec3 a = c.direction.normalized();
  const Vec3 off = a.cross(Vec3::UnitX()).normalized();
  Se3 x_op;
  x_op.p = c.origin + 0.2 * a + 0.05 * off;
  x_op.R = turn(Vec3::UnitZ(), a);
  L.op[0].pose = x_op;
  man.x.assign(kPoints.size(), x_op);
  EngageRun r;
  if (!hc::guides::initialize(L.gm, L.gd, L.op).isOk()) return r;
  L.cp = L.op;  // the controller's targets before the first guided cycle
  const double e0 = man.energy(0, L.op[0]);
  for (int n = 0; n < 1000; ++n) {
    L.wrench[0] = man.wrench(0, L.cp[0]);
    // the engagement's work, independently: F_cpᵀ Δw (x_v ⊖ x_op) from the state before
    const Se3 end = L.gd.state[0].end;
    const double w0 = L.gd.state[0].w;
    if (!L.step(n * kDt).isOk()) return r;
    r.sum += L.wrench[0].dot(poseDiff(end, x_op)) * (L.gd.state[0].w - w0);
    r.min_tank = std::min(r.min_tank, L.gd.state[0].ledger.tank_j);
    r.waited |= L.gd.state[0].waiting_for_tank;
  }
  r.w = L.gd.state[0].w;
  r.tank = L.gd.state[0].ledger.tank_j;
  r.engagement = L.gd.state[0].ledger.engagement_j;
  r.spring_rise = man.energy(0, L.cp[0]) - e0;
  const auto& l = L.gd.state[0].ledger;
  EXPECT_NEAR(l.dissipated_j, 0.0, 1e-12);  // the pull is normal to the line: nothing moves
  return r;
}

TEST(GuideEnergy, EngagementIsPaidByTheTankAndWaitsForIt) {
  const double k_cp = 600.0, gap = 0.05;
  const double rise = 0.5 * k_cp * gap * gap;  // the control point's spring at w = 1 [J]
  for (const bool with_k : {true, false}) {
    const EngageRun r = engage(2.0, with_k);
    EXPECT_EQ(r.w, 1.0);
    EXPECT_FALSE(r.waited);
    EXPECT_NEAR(2.0 - r.tank, r.engagement, 1e-15);  // the tank lost exactly the work
    EXPECT_NEAR(r.spring_rise, rise, 1e-12);
    std::printf("engaging (K_cp %s): tank paid %.9f J, the control point's spring rose %.9f J\n",
                with_k ? "given" : "unknown", r.engagement, r.spring_rise);
    if (with_k) {
      EXPECT_NEAR(r.engagement, r.spring_rise, 1e-12);  // exact against a still frame
    } else {
      EXPECT_NEAR(r.engagement, r.sum, 1e-15);  // first order: Σ F_cpᵀ Δw Δ
      EXPECT_LT(r.engagement, r.spring_rise);   // short by ½ Σ Δw² ΔᵀK_cpΔ
      EXPECT_NEAR(r.engagement, r.spring_rise, 0.01 * r.spring_rise);
    }
  }
  {
    // a step of w (ramp 0) from F_cp = 0: with K_cp the whole ½ ΔᵀK_cpΔ is paid
    const EngageRun r = engage(2.0, true, 0.0);
    EXPECT_EQ(r.w, 1.0);
    EXPECT_NEAR(r.engagement, rise, 1e-12);
  }
  {
    const double tank = 0.01;
    const EngageRun r = engage(tank, true);
    // ½ K_cp (w gap)² = tank: the ramp stops where the tank is spent
    const double w_star = std::sqrt(2 * tank / (k_cp * gap * gap));
    std::printf(
        "tiny tank %.3f J: w waits at %.6f (closed form %.6f), tank %.2e J, spring +%.9f J\n", tank,
        r.w, w_star, r.tank, r.spring_rise);
    EXPECT_TRUE(r.waited);
    EXPECT_GE(r.min_tank, 0.0);
    EXPECT_NEAR(r.w, w_star, 1e-9);
    EXPECT_NEAR(r.spring_rise, tank, 1e-12);
    // the baseline without the gate: w stepped 0 -> 1 at once puts ½ K_cp gap² into the
    // control point's spring in one cycle (0.75 J), 75 times what the tank held
    EXPECT_GT(rise, 50 * r.spring_rise);
  }
}

// ---- RT ----

TEST(GuideCycle, DoesNotAllocate) {
  std::vector<GuideConfig> cfg{axisGuide(), planeGuide(), pointAtGuide(), pathGuide(), coneGuide()};
  for (auto& c : cfg) c.ramp_s = 0.2;
  cfg[2].aim_at = "hand";
  Loop L(model(cfg));
  std::mt19937 rng(12);
  for (auto& t : L.op) t.pose = randomPose(rng, 0.2);
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  std::vector<std::vector<Target>> ops(1000, L.op);
  for (int n = 0; n < 1000; ++n) {
    for (std::size_t i = 0; i < L.op.size(); ++i) {
      ops[n][i].pose.p += 0.05 * Vec3(std::sin(0.01 * n + i), std::cos(0.02 * n), 0.0);
    }
  }
  int ok = 0;
  hc::test::AllocGuard guard;
  for (int n = 0; n < 1000; ++n) {
    ok += hc::guides::step(L.gm, L.gd, n * kDt, ops[n], L.wrench, L.cp).isOk();
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(ok, 1000);
  for (std::size_t g = 0; g < L.gm.size(); ++g) EXPECT_GT(L.gd.state[g].w, 0.99);
}

TEST(GuideCycle, NonFiniteInputsAreRefusedAndTheStateHeld) {
  Loop L(model({engagedNow(axisGuide()), engagedNow(coneGuide())}));
  std::mt19937 rng(13);
  for (auto& t : L.op) t.pose = randomPose(rng, 0.2);
  ASSERT_TRUE(hc::guides::initialize(L.gm, L.gd, L.op).isOk());
  for (int n = 0; n < 10; ++n) ASSERT_TRUE(L.step(n * kDt).isOk());
  const auto held = L.gd.state[0];
  const auto last = L.cp[0];
  const Vec6 cone_before = L.gd.state[1].s;
  L.op[0].pose.p.x() = NAN;
  L.op[4].pose.p.x() += 0.01;  // the cone's target moves: it steps
  hc::Status s = L.step(10 * kDt);
  EXPECT_EQ(s.code(), hc::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(s.what()).find("operator target"), std::string::npos) << s.what();
  EXPECT_EQ(L.gd.state[0].s, held.s);
  EXPECT_TRUE(L.gd.state[0].end.isApprox(held.end, 0.0));
  EXPECT_EQ(L.gd.state[0].ledger.stored_j, held.ledger.stored_j);
  EXPECT_EQ(L.gd.state[0].ledger.operator_port_j, held.ledger.operator_port_j);
  EXPECT_TRUE(L.cp[0].pose.isApprox(last.pose, 0.0));
  EXPECT_NE(L.gd.state[1].s, cone_before);  // the other guide stepped
  L.op[0].pose.p.x() = 0.2;
  L.wrench[4](3) = INFINITY;
  s = L.step(11 * kDt);
  EXPECT_NE(std::string(s.what()).find("wrench"), std::string::npos) << s.what();
  L.wrench[4](3) = 0.0;
  EXPECT_TRUE(L.step(12 * kDt).isOk());
  EXPECT_FALSE(L.step(NAN).isOk());
  L.op[0].pose.R(0, 0) = INFINITY;
  GuideData fresh(L.gm);
  EXPECT_FALSE(hc::guides::initialize(L.gm, fresh, L.op).isOk());
  EXPECT_FALSE(fresh.initialized);
  EXPECT_EQ(hc::guides::step(L.gm, fresh, 0.0, L.op, L.wrench, L.cp).code(),
            hc::StatusCode::kNotReady);
}

}  // namespace
