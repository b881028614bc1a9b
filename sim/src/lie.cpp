#include "hc/sim/lie.hpp"

#include <algorithm>
#include <cmath>

namespace hc::sim {

namespace {
// Below this angle the closed forms lose digits to cancellation: use Taylor series
// (kept to θ⁴, so the truncation error is O(θ⁶) ≈ 1e-12 relative at the switch).
constexpr double kSmall = 1e-2;
}  // namespace

Mat3 hat(const Vec3& w) noexcept {
  Mat3 m;
  m << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return m;
}

Vec3 vee(const Mat3& m) noexcept {
  return {0.5 * (m(2, 1) - m(1, 2)), 0.5 * (m(0, 2) - m(2, 0)), 0.5 * (m(1, 0) - m(0, 1))};
}

Mat3 expSo3(const Vec3& w) noexcept {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;  // sin θ / θ, (1 − cos θ) / θ²
  if (t < kSmall) {
    a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
    b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
  } else {
    a = std::sin(t) / t;
    b = (1.0 - std::cos(t)) / t2;
  }
  const Mat3 W = hat(w);
  return Mat3::Identity() + a * W + b * W * W;
}

Vec3 logSo3(const Mat3& R) noexcept {
  // sin θ n = vee(R − Rᵀ)/2 ... with vee() halving already: s_vec = sin θ · n
  const Vec3 s_vec = vee(R);
  const double s = s_vec.norm();
  const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  const double theta = std::atan2(s, c);
  if (c > -0.99) {
    // away from π: ω = θ / sin θ · s_vec
    double k;
    if (theta < kSmall) {
      const double t2 = theta * theta;
      k = 1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0;  // θ / sin θ
    } else {
      k = theta / s;
    }
    return k * s_vec;
  }
  // near π the skew part vanishes: read the axis from the symmetric part,
  // (R + Rᵀ)/2 − cos θ I = (1 − cos θ) n nᵀ
  const Mat3 S = 0.5 * (R + R.transpose()) - c * Mat3::Identity();
  const double one_minus_c = 1.0 - c;
  int i = 0;
  S.diagonal().maxCoeff(&i);
  Vec3 n = S.col(i) / std::sqrt(std::max(S(i, i), 0.0) * one_minus_c);
  n.normalize();
  if (n.dot(s_vec) < 0.0) n = -n;  // the skew part, small as it is, fixes the sign
  return theta * n;
}

Mat3 leftJacobianSo3(const Vec3& w) noexcept {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;  // (1 − cos θ)/θ², (θ − sin θ)/θ³
  if (t < kSmall) {
    a = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
    b = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
  } else {
    a = (1.0 - std::cos(t)) / t2;
    b = (t - std::sin(t)) / (t2 * t);
  }
  const Mat3 W = hat(w);
  return Mat3::Identity() + a * W + b * W * W;
}

Mat3 leftJacobianInverseSo3(const Vec3& w) noexcept {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double d;  // 1/θ² − (1 + cos θ)/(2θ sin θ) = 1/θ² − cot(θ/2)/(2θ)
  if (t < kSmall) {
    d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
  } else {
    d = 1.0 / t2 - std::cos(0.5 * t) / (2.0 * t * std::sin(0.5 * t));
  }
  const Mat3 W = hat(w);
  return Mat3::Identity() - 0.5 * W + d * W * W;
}

Quat expQuat(const Vec3& w) noexcept {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double k;  // sin(θ/2)/θ
  if (t < kSmall) {
    k = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0;
  } else {
    k = std::sin(0.5 * t) / t;
  }
  return Quat(std::cos(0.5 * t), k * w.x(), k * w.y(), k * w.z());
}

Eigen::Matrix4d hatSe3(const Vec6& xi) noexcept {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m.topLeftCorner<3, 3>() = hat(xi.tail<3>());
  m.topRightCorner<3, 1>() = xi.head<3>();
  return m;
}

Se3 expSe3(const Vec6& xi) noexcept {
  const Vec3 w = xi.tail<3>();
  return {expSo3(w), leftJacobianSo3(w) * xi.head<3>()};
}

Vec6 logSe3(const Se3& M) noexcept {
  const Vec3 w = logSo3(M.R);
  Vec6 xi;
  xi.head<3>() = leftJacobianInverseSo3(w) * M.p;
  xi.tail<3>() = w;
  return xi;
}

Mat6 adjoint(const Se3& M) noexcept {
  Mat6 A;
  A.topLeftCorner<3, 3>() = M.R;
  A.topRightCorner<3, 3>() = hat(M.p) * M.R;
  A.bottomLeftCorner<3, 3>().setZero();
  A.bottomRightCorner<3, 3>() = M.R;
  return A;
}

Mat6 adSe3(const Vec6& xi) noexcept {
  Mat6 A;
  const Mat3 W = hat(xi.tail<3>());
  A.topLeftCorner<3, 3>() = W;
  A.topRightCorner<3, 3>() = hat(xi.head<3>());
  A.bottomLeftCorner<3, 3>().setZero();
  A.bottomRightCorner<3, 3>() = W;
  return A;
}

namespace {
// Barfoot & Furgale (2014), eq. (102): the coupling block of the SE(3) left Jacobian.
Mat3 qBlock(const Vec3& rho, const Vec3& phi) noexcept {
  const double t2 = phi.squaredNorm();
  const double t = std::sqrt(t2);
  double c1, c2, c3;
  if (t < kSmall) {
    c1 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
    c2 = 1.0 / 24.0 - t2 / 720.0 + t2 * t2 / 40320.0;
    c3 = 1.0 / 120.0 - t2 / 2520.0 + t2 * t2 / 120960.0;
  } else {
    const double s = std::sin(t), c = std::cos(t);
    c1 = (t - s) / (t2 * t);
    c2 = (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2);
    c3 = (2.0 * t - 3.0 * s + t * c) / (2.0 * t2 * t2 * t);
  }
  const Mat3 P = hat(phi);
  const Mat3 Rh = hat(rho);
  const Mat3 PR = P * Rh;
  const Mat3 RP = Rh * P;
  const Mat3 PRP = PR * P;
  return 0.5 * Rh + c1 * (PR + RP + PRP) + c2 * (P * PR + RP * P - 3.0 * PRP) +
         c3 * (PRP * P + P * PRP);
}
}  // namespace

Mat6 leftJacobianSe3(const Vec6& xi) noexcept {
  const Vec3 w = xi.tail<3>();
  const Mat3 J = leftJacobianSo3(w);
  Mat6 out;
  out.topLeftCorner<3, 3>() = J;
  out.topRightCorner<3, 3>() = qBlock(xi.head<3>(), w);
  out.bottomLeftCorner<3, 3>().setZero();
  out.bottomRightCorner<3, 3>() = J;
  return out;
}

Mat6 leftJacobianInverseSe3(const Vec6& xi) noexcept {
  const Vec3 w = xi.tail<3>();
  const Mat3 Ji = leftJacobianInverseSo3(w);
  Mat6 out;
  out.topLeftCorner<3, 3>() = Ji;
  out.topRightCorner<3, 3>() = -Ji * qBlock(xi.head<3>(), w) * Ji;
  out.bottomLeftCorner<3, 3>().setZero();
  out.bottomRightCorner<3, 3>() = Ji;
  return out;
}

}  // namespace hc::sim
