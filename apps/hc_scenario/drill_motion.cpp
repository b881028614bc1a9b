#include "drill_motion.hpp"

#include <cmath>
#include <random>

namespace hc::scenario {

using sim::Mat3;
using sim::Se3;
using sim::Vec3;

double SineSum::value(double t) const noexcept {
  double v = 0.0;
  for (int i = 0; i < n; ++i) v += a[i] * std::sin(2.0 * M_PI * f[i] * t + phi[i]);
  return v;
}

double SineSum::rate(double t) const noexcept {
  double v = 0.0;
  for (int i = 0; i < n; ++i) {
    v += a[i] * 2.0 * M_PI * f[i] * std::cos(2.0 * M_PI * f[i] * t + phi[i]);
  }
  return v;
}

namespace {

// k sines with frequencies in [lo, hi] Hz (log-uniform), random phases, and
// amplitudes ∝ f^-slope, scaled so the sum's rms is `rms` (Σ aᵢ²/2 = rms²).
SineSum band(std::mt19937& rng, int k, double lo, double hi, double slope, double rms) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  SineSum s;
  s.n = k;
  double power = 0.0;
  for (int i = 0; i < k; ++i) {
    s.f[i] = lo * std::pow(hi / lo, u(rng));
    s.phi[i] = 2.0 * M_PI * u(rng);
    s.a[i] = std::pow(s.f[i], -slope);
    power += 0.5 * s.a[i] * s.a[i];
  }
  const double g = power > 0.0 ? rms / std::sqrt(power) : 0.0;
  for (int i = 0; i < k; ++i) s.a[i] *= g;
  return s;
}

// drift (5 sines, 0.2–2 Hz, 1/f) plus tremor (3 sines, 8–12 Hz, flat) on one
// coordinate: a position one [m] or a rotation one [rad]
SineSum driftAndTremor(std::mt19937& rng, double drift_rms, double tremor_rms) {
  const SineSum d = band(rng, 5, 0.2, 2.0, 1.0, drift_rms);
  const SineSum t = band(rng, 3, 8.0, 12.0, 0.0, tremor_rms);
  SineSum s = d;
  for (int i = 0; i < t.n; ++i) {
    s.a[s.n] = t.a[i];
    s.f[s.n] = t.f[i];
    s.phi[s.n] = t.phi[i];
    ++s.n;
  }
  return s;
}

// the rotation taking unit a onto unit b by the smallest angle
Mat3 minimalRotation(const Vec3& a, const Vec3& b) noexcept {
  const Vec3 c = a.cross(b);
  const double s = c.norm(), co = a.dot(b);
  if (s < 1e-12) {
    if (co > 0.0) return Mat3::Identity();
    // opposite: half a turn about any axis perpendicular to a
    Vec3 p = a.cross(std::abs(a.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).normalized();
    return sim::expSo3(p * M_PI);
  }
  return sim::expSo3(c / s * std::atan2(s, co));
}

// the pose with the noise's 6 coordinates on top: p + n_{0..2}, exp(n_{3..5}) R
Se3 perturbed(const Se3& x, const std::array<SineSum, 6>& n, double t) noexcept {
  Se3 y = x;
  y.p += Vec3(n[0].value(t), n[1].value(t), n[2].value(t));
  y.R = sim::expSo3(Vec3(n[3].value(t), n[4].value(t), n[5].value(t))) * x.R;
  return y;
}

constexpr double kDiffStep_s = 1e-5;

// the target at t with its twist by central differences of pose(t)
template <class Pose>
control::Target withTwist(const Pose& pose, double t) noexcept {
  control::Target tg;
  tg.pose = pose(t);
  const Se3 a = pose(t - kDiffStep_s), b = pose(t + kDiffStep_s);
  tg.twist.head<3>() = (b.p - a.p) / (2.0 * kDiffStep_s);
  tg.twist.tail<3>() = sim::logSo3(b.R * a.R.transpose()) / (2.0 * kDiffStep_s);
  return tg;
}

}  // namespace

DrillMotion::DrillMotion(const DrillMotionConfig& c, const Se3& right0, const Se3& left0,
                         const Vec3& axis, const Vec3& right_tool, const Vec3& left_tool)
    : c_(c),
      right0_(right0),
      left0_(left0),
      axis_(axis.normalized()),
      right_tool_(right_tool.normalized()),
      left_tool_(left_tool.normalized()) {
  right_aligned_ = minimalRotation(right0.R * right_tool_, axis_) * right0.R;
  std::mt19937 rng(c.seed);
  for (auto* hand : {&right_noise_, &left_noise_}) {
    for (int k = 0; k < 3; ++k) (*hand)[k] = driftAndTremor(rng, c.drift_m, c.tremor_m);
    for (int k = 3; k < 6; ++k) (*hand)[k] = driftAndTremor(rng, c.wobble_rad, c.tremor_rad);
  }
}

control::Target DrillMotion::intendedRight(double t) const noexcept {
  return withTwist(
      [this](double s) {
        Se3 x;
        const double d = 0.5 * c_.feed_m * (1.0 - std::cos(2.0 * M_PI * s / c_.feed_period_s));
        x.p = right0_.p + axis_ * d;
        x.R = right_aligned_;
        return x;
      },
      t);
}

Vec3 DrillMotion::intendedTip(double t) const noexcept {
  return intendedRight(t).pose.p + axis_ * c_.tip_offset_m;
}

control::Target DrillMotion::right(double t) const noexcept {
  return withTwist([this](double s) { return perturbed(intendedRight(s).pose, right_noise_, s); },
                   t);
}

control::Target DrillMotion::left(double t) const noexcept {
  return withTwist(
      [this](double s) {
        // intended: where it is, its beam turned onto the intended tip
        Se3 x = left0_;
        const Vec3 beam0 = left0_.R * left_tool_;
        const Vec3 to_tip = intendedTip(s) - left0_.p;
        const double r = to_tip.norm();
        if (r > 1e-9) x.R = minimalRotation(beam0, to_tip / r) * left0_.R;
        return perturbed(x, left_noise_, s);
      },
      t);
}

}  // namespace hc::scenario
