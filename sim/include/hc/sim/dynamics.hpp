#pragma once
/// First-order dynamics of the manikin (paper eq. 2, weight optional as in its
/// footnote 2):  B_a q̇ = Γ − G(q).  B_a is the joint damping matrix, symmetric
/// positive definite, block-diagonal by joint (a scalar for revolute/prismatic,
/// 3 × 3 for spherical, 6 × 6 for free joints). DynamicsModel::create() is setup
/// only; the solves are RT-safe (bounded-size LDLT held in DynamicsData).

#include <Eigen/Cholesky>
#include <string>
#include <vector>

#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/model.hpp"

namespace hc::sim {

/// Damping of one joint by name: a scalar (isotropic) or its full nv_j × nv_j block.
struct JointDamping {
  std::string joint;
  double scalar = 0.0;        ///< used when block is empty
  std::vector<double> block;  ///< row-major nv_j × nv_j, symmetric positive definite
};

struct DynamicsConfig {
  double revolute_nm_s_per_rad = 2.0;       ///< damping of revolute joints [N·m·s/rad]
  double prismatic_n_s_per_m = 50.0;        ///< damping of prismatic joints [N·s/m]
  double spherical_nm_s_per_rad = 2.0;      ///< isotropic damping of spherical joints [N·m·s/rad]
  double free_linear_n_s_per_m = 200.0;     ///< free joint, translation [N·s/m]
  double free_angular_nm_s_per_rad = 20.0;  ///< free joint, rotation [N·m·s/rad]
  std::vector<JointDamping> overrides;      ///< per joint, by name
  bool gravity = false;                     ///< include G(q) (the weight)
};

class DynamicsModel {
 public:
  /// Builds B_a and checks it is symmetric positive definite. Setup only.
  static Expected<DynamicsModel> create(const Model& model, const DynamicsConfig& config);

  const TangentMatrix& dampingMatrix() const noexcept { return B_a_; }
  bool gravity() const noexcept { return gravity_; }

 private:
  TangentMatrix B_a_;
  bool gravity_ = false;
};

/// Workspace of the solves. Setup only (sizes everything once).
struct DynamicsData {
  DynamicsData(const Model& model, const DynamicsModel& dyn);

  Eigen::LDLT<TangentMatrix> ldlt_damping;  ///< B_a, factored once at setup
  Eigen::LDLT<TangentMatrix> ldlt;          ///< H of the last solveSpd
  TangentVector G;                          ///< last gravity torque [N·m, N]
  TangentVector rhs;
};

/// q̇ = B_a⁻¹ (Γ − G(q)), G only when the model enables gravity (data: kinematics
/// workspace, FK is run at q). RT-safe.
Status solveVelocity(const Model& model, const DynamicsModel& dyn, Data& data, DynamicsData& dd,
                     const ConfigVector& q, const TangentVector& tau, TangentVector& qdot) noexcept;

/// Solves H x = b for a symmetric positive definite H (e.g. B_a + Σ JᵀB_cJ),
/// factoring H into dd.ldlt. Returns kInvalidArgument (x untouched) if H is not
/// positive definite or not finite. RT-safe.
Status solveSpd(DynamicsData& dd, const TangentMatrix& H, const TangentVector& b,
                TangentVector& x) noexcept;

}  // namespace hc::sim
