#pragma once
/// First-order dynamics of the manikin (paper eq. 2, weight optional as in its
/// footnote 2):  B_a q̇ = Γ − G(q).  B_a is the joint damping matrix, symmetric
/// positive definite, block-diagonal by joint (a scalar for revolute/prismatic,
/// 3 × 3 for spherical, 6 × 6 for free joints). DynamicsModel::create() is setup
/// only; the solves are RT-safe (bounded-size LDLT held in DynamicsData).
///
/// Eq. 10's H = B_a + Σ JᵀB_cJ has the tree's branch-induced sparsity (see
/// tree_factor.hpp); solveSpd factors it with TreeFactor when it has, and with
/// Eigen's dense LDLT otherwise or when asked (SpdMethod::kDense, the reference).

#include <Eigen/Cholesky>
#include <cstdint>
#include <string>
#include <vector>

#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/model.hpp"
#include "hc/sim/tree_factor.hpp"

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

/// How solveSpd factors H.
enum class SpdMethod : std::uint8_t {
  kTree,   ///< TreeFactor when H has the model's branch pattern, else the dense LDLT
  kDense,  ///< Eigen's dense LDLT always: the reference
};

/// What solveSpd may assume of H's sparsity.
enum class SpdPattern : std::uint8_t {
  kCheck,   ///< nothing: H goes to the tree factor only if it is zero off the pattern
  kOnTree,  ///< H was built on the tree pattern (a DynamicsModel's B_a plus blocks on
            ///< chains to the root, as eq. 10): not checked (it costs nv² reads)
};

/// Workspace of the solves. Setup only (sizes everything once).
struct DynamicsData {
  DynamicsData(const Model& model, const DynamicsModel& dyn);

  Eigen::LDLT<TangentMatrix> ldlt_damping;  ///< B_a, factored once at setup
  Eigen::LDLT<TangentMatrix> ldlt;          ///< H of the last dense solveSpd
  TreeFactor tree;                          ///< H of the last tree solveSpd
  /// kTree if the model's DOF numbering gives a tree factor and B_a has its
  /// pattern (both checked at setup), else kDense. A caller may set kDense.
  SpdMethod method = SpdMethod::kDense;
  bool last_was_tree = false;  ///< which of tree / ldlt holds the last H
  TangentVector G;             ///< last gravity torque [N·m, N]
  TangentVector rhs;

  /// x ← H⁻¹ x with the H of the last successful solveSpd. RT-safe.
  void solveFactoredInPlace(TangentVector& x) const noexcept;
  /// X ← H⁻¹ X column by column (X: nv × m). RT-safe.
  void solveFactoredInPlace(TangentColumns& X) const noexcept;
  /// x = H⁻¹ b with the H of the last successful solveSpd. RT-safe.
  void solveFactored(const TangentVector& b, TangentVector& x) const noexcept {
    x = b;
    solveFactoredInPlace(x);
  }
  /// X = H⁻¹ B for an nv × m expression B, m <= kMaxConstraintRows (e.g. J_cᵀ). RT-safe.
  template <class Derived>
  void solveFactored(const Eigen::MatrixBase<Derived>& B, TangentColumns& X) const noexcept {
    X = B;
    solveFactoredInPlace(X);
  }
};

/// q̇ = B_a⁻¹ (Γ − G(q)), G only when the model enables gravity (data: kinematics
/// workspace, FK is run at q). RT-safe.
Status solveVelocity(const Model& model, const DynamicsModel& dyn, Data& data, DynamicsData& dd,
                     const ConfigVector& q, const TangentVector& tau, TangentVector& qdot) noexcept;

/// Solves H x = b for a symmetric positive definite H (e.g. B_a + Σ JᵀB_cJ),
/// factoring H into dd.tree if dd.method is kTree and H is exactly zero off the
/// tree pattern (checked on each call unless the caller says kOnTree: with
/// kCheck any H is solved right), else into dd.ldlt; dd.solveFactored() then
/// reuses that factor. Returns kInvalidArgument (x untouched) if H is not
/// positive definite or not finite. RT-safe.
Status solveSpd(DynamicsData& dd, const TangentMatrix& H, const TangentVector& b, TangentVector& x,
                SpdPattern pattern = SpdPattern::kCheck) noexcept;

}  // namespace hc::sim
