#include "hc/sim/dynamics.hpp"

#include <cmath>

#include <Eigen/Eigenvalues>

namespace hc::sim {

Expected<DynamicsModel> DynamicsModel::create(const Model& model, const DynamicsConfig& c) {
  for (double d : {c.revolute_nm_s_per_rad, c.prismatic_n_s_per_m, c.spherical_nm_s_per_rad,
                   c.free_linear_n_s_per_m, c.free_angular_nm_s_per_rad}) {
    if (!std::isfinite(d) || d <= 0.0) {
      return fail(StatusCode::kInvalidArgument,
                  "dynamics: default dampings must be finite and > 0 (B_a must be definite)");
    }
  }
  DynamicsModel dm;
  dm.gravity_ = c.gravity;
  TangentMatrix& B = dm.B_a_;
  B.setZero(model.nv, model.nv);
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    const int iv = model.idx_v[i];
    switch (model.joint_type[i]) {
      case JointType::kFixed:
        break;
      case JointType::kRevolute:
        B(iv, iv) = c.revolute_nm_s_per_rad;
        break;
      case JointType::kPrismatic:
        B(iv, iv) = c.prismatic_n_s_per_m;
        break;
      case JointType::kSpherical:
        B.block(iv, iv, 3, 3) = c.spherical_nm_s_per_rad * Mat3::Identity();
        break;
      case JointType::kFree:
        B.block(iv, iv, 3, 3) = c.free_linear_n_s_per_m * Mat3::Identity();
        B.block(iv + 3, iv + 3, 3, 3) = c.free_angular_nm_s_per_rad * Mat3::Identity();
        break;
    }
  }
  for (const JointDamping& o : c.overrides) {
    const auto j = model.findJoint(o.joint);
    const std::string where = "dynamics: damping of joint '" + o.joint + "': ";
    if (!j || *j == 0) return fail(StatusCode::kInvalidArgument, where + "no such joint");
    const int n = jointNv(model.joint_type[*j]);
    if (n == 0) return fail(StatusCode::kInvalidArgument, where + "a fixed joint has no damping");
    const int iv = model.idx_v[*j];
    if (o.block.empty()) {
      if (!std::isfinite(o.scalar) || o.scalar <= 0.0) {
        return fail(StatusCode::kInvalidArgument, where + "must be finite and > 0");
      }
      B.block(iv, iv, n, n) = o.scalar * TangentMatrix::Identity(n, n);
    } else {
      if (static_cast<int>(o.block.size()) != n * n) {
        return fail(StatusCode::kInvalidArgument, where + "block needs " + std::to_string(n * n) +
                                                      " values (" + std::to_string(n) + " x " +
                                                      std::to_string(n) + "), got " +
                                                      std::to_string(o.block.size()));
      }
      TangentMatrix blk(n, n);
      for (int r = 0; r < n; ++r) {
        for (int col = 0; col < n; ++col)
          blk(r, col) = o.block[static_cast<std::size_t>(r * n + col)];
      }
      if (!blk.allFinite() || (blk - blk.transpose()).cwiseAbs().maxCoeff() >
                                  1e-12 * (1.0 + blk.cwiseAbs().maxCoeff())) {
        return fail(StatusCode::kInvalidArgument, where + "block must be finite and symmetric");
      }
      if (Eigen::SelfAdjointEigenSolver<TangentMatrix>(blk).eigenvalues().minCoeff() <= 0.0) {
        return fail(StatusCode::kInvalidArgument, where + "block must be positive definite");
      }
      B.block(iv, iv, n, n) = blk;
    }
  }
  return dm;
}

DynamicsData::DynamicsData(const Model& model, const DynamicsModel& dyn)
    : ldlt_damping(model.nv), ldlt(model.nv) {
  G.setZero(model.nv);
  rhs.setZero(model.nv);
  ldlt_damping.compute(dyn.dampingMatrix());
  // B_a is block diagonal by joint (create() builds it so), which keeps the
  // pattern; checked anyway, as a B_a that broke it would send every solve dense
  if (auto t = TreeFactor::create(model); t && t->hasPattern(dyn.dampingMatrix())) {
    tree = *t;
    method = SpdMethod::kTree;
  }
}

void DynamicsData::solveFactoredInPlace(TangentVector& x) const noexcept {
  if (last_was_tree) {
    tree.solveInPlace(x);
  } else {
    ldlt.solveInPlace(x);
  }
}

void DynamicsData::solveFactoredInPlace(TangentColumns& X) const noexcept {
  if (last_was_tree) {
    tree.solveInPlace(X);
  } else {
    ldlt.solveInPlace(X);
  }
}

Status solveVelocity(const Model& model, const DynamicsModel& dyn, Data& data, DynamicsData& dd,
                     const ConfigVector& q, const TangentVector& tau,
                     TangentVector& qdot) noexcept {
  if (!tau.allFinite()) return {StatusCode::kInvalidArgument, "torque is not finite"};
  dd.rhs = tau;
  if (dyn.gravity()) {
    computeGeneralizedGravity(model, data, q, dd.G);
    dd.rhs -= dd.G;
  }
  qdot = dd.ldlt_damping.solve(dd.rhs);
  return Status::ok();
}

Status solveSpd(DynamicsData& dd, const TangentMatrix& H, const TangentVector& b, TangentVector& x,
                SpdPattern pattern) noexcept {
  if (!H.allFinite() || !b.allFinite()) {
    return {StatusCode::kInvalidArgument, "matrix or right-hand side is not finite"};
  }
  if (dd.method == SpdMethod::kTree && (pattern == SpdPattern::kOnTree || dd.tree.hasPattern(H))) {
    dd.last_was_tree = true;
    if (const Status s = dd.tree.factor(H); !s.isOk()) return s;
    x = b;
    dd.tree.solveInPlace(x);
    return Status::ok();
  }
  dd.last_was_tree = false;
  dd.ldlt.compute(H);
  if (dd.ldlt.info() != Eigen::Success || !dd.ldlt.isPositive() ||
      dd.ldlt.vectorD().minCoeff() <= 1e-14 * dd.ldlt.vectorD().cwiseAbs().maxCoeff()) {
    return {StatusCode::kInvalidArgument, "matrix is not positive definite"};
  }
  x = dd.ldlt.solve(b);
  return Status::ok();
}

}  // namespace hc::sim
