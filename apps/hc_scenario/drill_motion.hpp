#pragma once
/// The operator of `hc-scenario drill` (the paper's Fig. 7): what a person's two
/// hands do while drilling along an axis with the right hand and holding a
/// spotlight on the drill's tip with the left, as targets for the manikin's
/// r_hand and l_hand. Deterministic for a seed; every part is smooth (sums of
/// sines), each target's twist the central difference of its exact pose over
/// ±10 µs (error O(h²), far below the feed-forward's own use).
///
/// The parts and why these amplitudes and spectra:
///  - the feed: the right hand advances `feed_m` along the axis and back,
///    raised-cosine, one cycle per `feed_period_s` (a slow, deliberate drilling
///    stroke);
///  - drift: slow postural sway of each hand, off the axis and in orientation,
///    5 sines per coordinate with random phases and frequencies in 0.2–2 Hz,
///    amplitude ∝ 1/f (postural sway and voluntary correction are low-pass; its
///    spectrum falls with frequency), scaled to `drift_m` and `wobble_rad` rms per
///    coordinate: a person does not hold a drill's angle better than a few degrees
///    free-hand;
///  - tremor: physiological tremor, 3 sines per coordinate in 8–12 Hz (its band
///    in healthy adults), `tremor_m` and `tremor_rad` rms per coordinate (tenths
///    of a millimetre and of a degree at the hand).
/// The left hand aims: its intended orientation points its tool axis at the
/// intended drill tip (the right hand's intended pose plus `tip_offset_m` along
/// the drill's axis), with its own drift and tremor on top.
/// Setup-side code (allocates); evaluation is cheap and allocation-free.

#include <array>
#include <cstdint>

#include "hc/control/control_point.hpp"

namespace hc::scenario {

struct DrillMotionConfig {
  std::uint32_t seed = 1;
  double feed_m = 0.04;        ///< stroke along the axis [m]
  double feed_period_s = 4.0;  ///< one stroke in and out [s]
  double drift_m = 0.003;      ///< rms per coordinate [m]
  double wobble_rad = 0.05;    ///< rms per coordinate (≈ 2.9°) [rad]
  double tremor_m = 0.0003;    ///< rms per coordinate [m]
  double tremor_rad = 0.004;   ///< rms per coordinate (≈ 0.23°) [rad]
  double tip_offset_m = 0.10;  ///< the drill's tip from the hand's frame, along the axis [m]
};

/// One coordinate's sum of sines: Σ a sin(2π f t + φ).
struct SineSum {
  static constexpr int kMax = 8;
  std::array<double, kMax> a{}, f{}, phi{};
  int n = 0;
  double value(double t) const noexcept;
  double rate(double t) const noexcept;  ///< d/dt
};

class DrillMotion {
 public:
  /// right0 / left0: the hands' poses at t = 0 (world); axis: the drill's wanted
  /// axis (unit, world) through right0's position; right_tool / left_tool: the
  /// tool axes in the hands' frames (the drill bit, the beam).
  DrillMotion(const DrillMotionConfig& c, const sim::Se3& right0, const sim::Se3& left0,
              const sim::Vec3& axis, const sim::Vec3& right_tool, const sim::Vec3& left_tool);

  /// The operator's intended (perfect) drill pose at t: on the axis, aligned.
  control::Target intendedRight(double t) const noexcept;
  /// The targets the operator's hands actually give at t (intended + drift +
  /// tremor). RT-safe.
  control::Target right(double t) const noexcept;
  control::Target left(double t) const noexcept;
  /// The intended drill tip at t [m, world].
  sim::Vec3 intendedTip(double t) const noexcept;

  const sim::Vec3& axis() const noexcept { return axis_; }
  const sim::Vec3& origin() const noexcept { return right0_.p; }

 private:
  DrillMotionConfig c_;
  sim::Se3 right0_, left0_;
  sim::Vec3 axis_, right_tool_, left_tool_;
  sim::Mat3 right_aligned_;  // right0's orientation with its tool axis turned onto the axis
  // per hand: 3 position and 3 rotation coordinates of drift + tremor
  std::array<SineSum, 6> right_noise_, left_noise_;
};

}  // namespace hc::scenario
