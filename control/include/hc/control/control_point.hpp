#pragma once
/// Control points: task-space PD "damped springs" between a manikin frame and
/// its target (paper eq. 9):  f = K e + B_c (v_d − v),  with the pose error
/// e = [p_d − p; log(R_d Rᵀ)] in world-aligned axes (orientation through the
/// SO(3) log, never Euler angles) and twists [linear; angular] as everywhere in
/// the library. Models are built and checked at setup; the functions are RT-safe.

#include <string>

#include "hc/rt/expected.hpp"
#include "hc/sim/lie.hpp"

namespace hc::control {

using sim::Mat6;
using sim::Se3;
using sim::Vec3;
using sim::Vec6;

/// A target: pose and twist (feed-forward velocity) in the world.
struct Target {
  Se3 pose;
  Vec6 twist = Vec6::Zero();  ///< [m/s; rad/s], world-aligned
};

struct ControlPointConfig {
  std::string name;   ///< unique
  std::string frame;  ///< a frame of the manikin
  /// K: 6 × 6 SPD, [N/m] on the linear block, [N·m/rad] on the angular one
  Mat6 stiffness = Mat6::Zero();
  /// B_c: 6 × 6 SPD, [N·s/m] and [N·m·s/rad]
  Mat6 damping = Mat6::Zero();

  /// Diagonal gains: translation stiffness/damping and rotation stiffness/damping.
  static ControlPointConfig diagonal(std::string name, std::string frame, double k_n_per_m,
                                     double b_n_s_per_m, double k_nm_per_rad,
                                     double b_nm_s_per_rad);
};

/// Checks K and B_c are finite, symmetric and positive definite; the message
/// names the control point and the matrix. Setup only.
Expected<void> validateGains(const ControlPointConfig& c);

/// e = [p_d − p; log(R_d Rᵀ)]. RT-safe.
Vec6 poseError(const Se3& x, const Se3& x_d) noexcept;

/// Spring energy ½ eᵀ K e [J]. RT-safe.
double springEnergy(const Mat6& K, const Vec6& e) noexcept;

}  // namespace hc::control
