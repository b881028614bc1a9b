#pragma once
// The contact tests' and benchmark's scene: the default humanoid (16 skin shapes)
// standing on a floor, its right hand 2 mm into a table, its left hand flat 1 mm
// into a wall, and a kinematic hull (a tool) touching the chest. Setup only.
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "hc/contact/collision_world.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"

namespace hc::contact::test {

inline const sim::Model& humanoid() {
  static const sim::Model m = [] {
    auto r = sim::loadHumanoid();
    if (!r) {
      std::fprintf(stderr, "humanoid_scene: %s\n", r.error().message.c_str());
      std::exit(1);
    }
    return std::move(r).value();
  }();
  return m;
}

inline std::size_t shapeIndex(const sim::Model& m, const char* name) {
  for (std::size_t i = 0; i < m.shapes.size(); ++i) {
    if (m.shapes[i].name == name) return i;
  }
  std::fprintf(stderr, "humanoid_scene: no shape %s\n", name);
  std::exit(1);
}

// the world AABB of one skin shape at q
inline Aabb skinAabb(const sim::Model& m, const sim::ConfigVector& q, const char* name) {
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  const auto& s = m.shapes[shapeIndex(m, name)];
  return worldAabb(*shapeFromUrdf(s), d.oMi[s.body] * s.placement, 0.0);
}

inline Shape tetraTool() {
  const std::vector<Vec3> pts = {{0.04, 0.0, 0.0},  {-0.04, 0.0, 0.0}, {0.0, 0.04, 0.0},
                                 {0.0, -0.04, 0.0}, {0.0, 0.0, 0.06},  {0.0, 0.0, -0.06}};
  return *makeHull(pts);  // an octahedron
}

/// The four environment objects, placed against the humanoid at the neutral pose.
inline std::vector<EnvironmentObject> environment() {
  const sim::Model& m = humanoid();
  const sim::ConfigVector q = m.neutral();
  std::vector<EnvironmentObject> env;
  const Aabb lf = skinAabb(m, q, "l_foot");
  EnvironmentObject floor{"floor", Shape::box({2.0, 2.0, 0.05}), {}, 0.002, false};
  floor.pose.p = {0.0, 0.0, lf.lo.z() - 0.05 + 0.001};  // feet 1 mm into the floor
  env.push_back(floor);
  const Aabb rh = skinAabb(m, q, "r_hand");
  // a small table under the right hand, reaching outwards (away from the thigh)
  EnvironmentObject table{"table", Shape::box({0.2, 0.15, 0.02}), {}, 0.002, false};
  table.pose.p = {0.5 * (rh.lo.x() + rh.hi.x()), rh.hi.y() - 0.15,
                  rh.lo.z() - 0.02 + 0.002};  // the hand's end 2 mm into the table top
  env.push_back(table);
  const Aabb lh = skinAabb(m, q, "l_hand");
  // the hand's flat side (its thin y extent) against a wall across y, no higher
  // than the hand (the forearm stays clear)
  EnvironmentObject wall{"wall", Shape::box({0.3, 0.02, 0.08}), {}, 0.002, false};
  wall.pose.p = {0.5 * (lh.lo.x() + lh.hi.x()), lh.hi.y() + 0.02 - 0.001,
                 0.5 * (lh.lo.z() + lh.hi.z())};
  env.push_back(wall);
  const Aabb ch = skinAabb(m, q, "torso_chest");
  EnvironmentObject tool{"tool", tetraTool(), {}, 0.002, true};
  tool.pose.p = {ch.hi.x() + 0.04 - 0.003, 0.5 * (ch.lo.y() + ch.hi.y()),
                 0.5 * (ch.lo.z() + ch.hi.z())};
  env.push_back(tool);
  return env;
}

/// Configurations near neutral: every coordinate moved by up to ±amp (quaternions
/// renormalised by forwardKinematics); the free joint's position kept.
inline std::vector<sim::ConfigVector> nearNeutral(int n, double amp, unsigned seed) {
  const sim::Model& m = humanoid();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amp, amp);
  std::vector<sim::ConfigVector> qs;
  for (int k = 0; k < n; ++k) {
    sim::ConfigVector q = m.neutral();
    for (int i = 7; i < m.nq; ++i) q[i] += u(rng);
    qs.push_back(q);
  }
  return qs;
}

}  // namespace hc::contact::test
