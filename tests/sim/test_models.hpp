#pragma once
// Small models built in code, with every joint type, for the sim tests.
#include <random>

#include "hc/sim/kinematics.hpp"
#include "hc/sim/model.hpp"

namespace hc::simtest {
using namespace hc::sim;

inline Se3 pose(double x, double y, double z, double rx = 0, double ry = 0, double rz = 0) {
  return {expSo3(Vec3(rx, ry, rz)), Vec3(x, y, z)};
}

inline Inertial mass(double m, Vec3 com) {
  Inertial in;
  in.mass_kg = m;
  in.com_m = com;
  in.inertia_kg_m2 = 0.01 * m * Mat3::Identity();
  return in;
}

// free root → spherical → revolute → prismatic → fixed → tip frame, plus a second
// branch (revolute → spherical) from the root: nq = 7+4+1+1+1+4 = 18, nv = 6+3+1+1+1+3 = 15
inline Model makeTree() {
  ModelBuilder b("tree");
  auto root = b.addJoint("root", JointType::kFree, 0, Se3::identity(), {}, "base", {},
                         mass(10, {0, 0, 0.1}));
  auto sph = b.addJoint("ball", JointType::kSpherical, *root, pose(0, 0.2, 0.3, 0.1, 0, 0.2), {},
                        "upper", {}, mass(2, {0, 0, -0.15}));
  auto rev = b.addJoint("hinge", JointType::kRevolute, *sph, pose(0, 0, -0.3, 0, 0.3, 0), {1, 1, 0},
                        "lower", {}, mass(1.5, {0.02, 0, -0.12}));
  auto pri = b.addJoint("slide", JointType::kPrismatic, *rev, pose(0, 0.05, -0.25), {0, 0.3, 1},
                        "tool", {}, mass(0.5, {0, 0, -0.05}));
  auto fix = b.addJoint("weld", JointType::kFixed, *pri, pose(0.1, 0, -0.1, 0.5, 0, 0), {},
                        "tip_body", {}, mass(0.2, {0.01, 0.01, 0}));
  (void)b.addFrame("tip", *fix, pose(0.02, -0.03, 0.05, 0, 0.4, 0));
  auto rev2 = b.addJoint("hinge2", JointType::kRevolute, *root, pose(0, -0.2, 0.3), {0, 1, 0},
                         "arm2", {}, mass(1.0, {0, 0, -0.1}));
  (void)b.addJoint("ball2", JointType::kSpherical, *rev2, pose(0, 0, -0.3), {}, "hand2", {},
                   mass(0.4, {0.03, 0, -0.05}));
  return std::move(b).build().value();
}

// a random configuration: angles/displacements in [-1.5, 1.5], random unit quaternions
inline ConfigVector randomConfig(const Model& m, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  ConfigVector q(m.nq);
  for (int i = 0; i < m.nq; ++i) q[i] = u(rng);
  normalizeConfiguration(m, q);
  return q;
}

inline TangentVector randomTangent(const Model& m, std::mt19937_64& rng, double scale = 1.0) {
  std::uniform_real_distribution<double> u(-scale, scale);
  TangentVector v(m.nv);
  for (int i = 0; i < m.nv; ++i) v[i] = u(rng);
  return v;
}

}  // namespace hc::simtest
