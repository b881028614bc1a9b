#pragma once
/// SO(3) and SE(3): exp, log, hat/vee, left and right Jacobians (dexp) and their
/// inverses, adjoints. All RT-safe (fixed-size Eigen, no allocation, noexcept).
///
/// Conventions, used everywhere in the library:
///  - a twist is ξ = [v; ω] (linear first, then angular), in R^6;
///  - exp maps the algebra to the group: Exp(ξ) = (exp(ω̂), J_l(ω) v);
///  - J_l(x) (left Jacobian, dexp_x) satisfies Exp(x + δ) ≈ Exp(J_l(x) δ) · Exp(x),
///    J_r(x) = J_l(−x) satisfies Exp(x + δ) ≈ Exp(x) · Exp(J_r(x) δ);
///  - configurations move by right multiplication with a body-frame twist:
///    M ← M · Exp(ξ dt) (spherical and free joints), as in Pinocchio.
/// Near θ = |ω| = 0 the formulas switch to Taylor series; log near θ = π uses the
/// symmetric part of R.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hc::sim {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Quat = Eigen::Quaterniond;

/// A rigid transform x ↦ R x + p. RT-safe.
struct Se3 {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();

  static Se3 identity() noexcept { return {}; }
  Se3 operator*(const Se3& b) const noexcept { return {R * b.R, R * b.p + p}; }
  Se3 inverse() const noexcept { return {R.transpose(), -(R.transpose() * p)}; }
  Vec3 act(const Vec3& x) const noexcept { return R * x + p; }
  bool isApprox(const Se3& o, double tol = 1e-12) const noexcept {
    return (R - o.R).cwiseAbs().maxCoeff() <= tol && (p - o.p).cwiseAbs().maxCoeff() <= tol;
  }
};

// ---- SO(3) ----

/// ω̂: the skew matrix with ω̂ x = ω × x.
Mat3 hat(const Vec3& w) noexcept;
/// The inverse of hat (reads the skew part; no check that m is skew).
Vec3 vee(const Mat3& m) noexcept;
/// Rodrigues: exp(ω̂).
Mat3 expSo3(const Vec3& w) noexcept;
/// The rotation vector of R, |ω| in [0, π]. Stable near 0 and near π.
Vec3 logSo3(const Mat3& R) noexcept;
/// Left Jacobian J_l(ω) = I + (1−cos θ)/θ² ω̂ + (θ−sin θ)/θ³ ω̂².
Mat3 leftJacobianSo3(const Vec3& w) noexcept;
/// J_l(ω)⁻¹ = I − ½ω̂ + (1/θ² − (1+cos θ)/(2θ sin θ)) ω̂² (singular at θ = 2π).
Mat3 leftJacobianInverseSo3(const Vec3& w) noexcept;
/// J_r(ω) = J_l(−ω).
inline Mat3 rightJacobianSo3(const Vec3& w) noexcept { return leftJacobianSo3(-w); }
inline Mat3 rightJacobianInverseSo3(const Vec3& w) noexcept { return leftJacobianInverseSo3(-w); }

/// Unit quaternion of exp(ω̂), stable near 0.
Quat expQuat(const Vec3& w) noexcept;

// ---- SE(3) ----

/// ξ̂ as a 4x4 matrix [ω̂ v; 0 0].
Eigen::Matrix4d hatSe3(const Vec6& xi) noexcept;
/// Exp(ξ) = (exp(ω̂), J_l(ω) v).
Se3 expSe3(const Vec6& xi) noexcept;
/// The twist ξ with Exp(ξ) = M, |ω| in [0, π].
Vec6 logSe3(const Se3& M) noexcept;
/// Ad_M, mapping twists: Ad_M ξ = (M ξ̂ M⁻¹)^∨ = [R, p̂R; 0, R] for [v; ω].
Mat6 adjoint(const Se3& M) noexcept;
/// ad_ξ, the Lie bracket as a matrix: [ξ₁, ξ₂] = ad_ξ₁ ξ₂ = [ω̂, v̂; 0, ω̂] ξ₂.
Mat6 adSe3(const Vec6& xi) noexcept;
/// Left Jacobian of SE(3) (Barfoot & Furgale 2014, with [v; ω] order):
/// [J_l(ω), Q(v, ω); 0, J_l(ω)].
Mat6 leftJacobianSe3(const Vec6& xi) noexcept;
/// Its inverse: [J⁻¹, −J⁻¹ Q J⁻¹; 0, J⁻¹].
Mat6 leftJacobianInverseSe3(const Vec6& xi) noexcept;
inline Mat6 rightJacobianSe3(const Vec6& xi) noexcept { return leftJacobianSe3(-xi); }
inline Mat6 rightJacobianInverseSe3(const Vec6& xi) noexcept { return leftJacobianInverseSe3(-xi); }

}  // namespace hc::sim
