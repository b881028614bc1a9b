#pragma once
/// Forward kinematics, frame Jacobians and velocities, and the configuration
/// manifold (integrate, difference) of a Model. Data is sized at setup; every
/// function here is RT-safe (noexcept, no allocation, loops bounded by the model).
///
/// Jacobian convention (see model.hpp): J (6 × nv) maps v to the [linear; angular]
/// velocity of the frame origin in world-aligned axes.

#include <array>
#include <cstddef>

#include "hc/sim/model.hpp"

namespace hc::sim {

/// Everything the kinematics computes. Data(model) sizes it; setup only.
struct Data {
  explicit Data(const Model& model);

  std::array<Se3, kMaxBodies> oMi{};     ///< body i in the world
  std::array<Se3, kMaxBodies> liMi{};    ///< body i in its parent body (joint motion included)
  std::array<Se3, kMaxFrames> oMf{};     ///< frame f in the world (after updateFramePlacements)
  std::array<Vec3, kMaxBodies> com_w{};  ///< body i's centre of mass in the world [m]

  // workspace of computeGeneralizedGravity
  std::array<double, kMaxBodies> sub_mass{};
  std::array<Vec3, kMaxBodies> sub_mc{};  ///< Σ m c over the subtree [kg·m]
};

/// Body placements oMi (and com_w) for configuration q (size nq). Quaternions in q
/// are normalised on the fly (q itself is not changed). RT-safe.
void forwardKinematics(const Model& model, Data& data, const ConfigVector& q) noexcept;

/// Frame placements oMf from oMi (call after forwardKinematics). RT-safe.
void updateFramePlacements(const Model& model, Data& data) noexcept;

/// Placement of one frame from oMi (call after forwardKinematics). RT-safe.
Se3 framePlacement(const Model& model, const Data& data, std::size_t frame) noexcept;

/// The 6 × nv Jacobian of a frame (call after forwardKinematics), in the library's
/// convention. Columns of joints that do not move the frame are zero. RT-safe.
void computeFrameJacobian(const Model& model, const Data& data, std::size_t frame,
                          Jacobian& J) noexcept;

/// [linear; angular] velocity of a frame origin in world-aligned axes for
/// velocity v (call after forwardKinematics); equals J·v without forming J. RT-safe.
Vec6 frameVelocity(const Model& model, const Data& data, std::size_t frame,
                   const TangentVector& v) noexcept;

/// q_out = q ⊕ (v·dt): revolute/prismatic add, spherical/free multiply on the right
/// by Exp(v·dt) and renormalise the quaternion. q_out may alias q. RT-safe.
void integrate(const Model& model, const ConfigVector& q, const TangentVector& v, double dt,
               ConfigVector& q_out) noexcept;

/// v_out = q1 ⊖ q0, the tangent vector with integrate(q0, v_out, 1) = q1
/// (rotation parts within π). RT-safe.
void difference(const Model& model, const ConfigVector& q0, const ConfigVector& q1,
                TangentVector& v_out) noexcept;

/// Renormalises the quaternions of q in place. RT-safe.
void normalizeConfiguration(const Model& model, ConfigVector& q) noexcept;

/// G(q) = −Σ_i J_com,iᵀ m_i g: the generalised force gravity exerts is −G (the torque
/// that holds the model still is +G). Runs forwardKinematics. RT-safe. [N·m, N]
void computeGeneralizedGravity(const Model& model, Data& data, const ConfigVector& q,
                               TangentVector& G) noexcept;

/// Potential energy of gravity, V(q) = −Σ m_i gᵀ c_i [J] (uses data.com_w:
/// call after forwardKinematics). RT-safe.
double gravityPotential(const Model& model, const Data& data) noexcept;

}  // namespace hc::sim
