#include "hc/app/targets_section.hpp"

#include <algorithm>

#include "hc/app/scene_schema.hpp"

namespace hc::app::scene {

namespace {

namespace y = yaml;
using y::At;
using y::MapView;
using y::Reader;

// The limit keys, at the section's top (every point's default) and per point.
const std::vector<const char*> kLimitKeys = {
    "max_speed_m_s", "max_rate_rad_s", "jump_tolerance_m", "jump_tolerance_rad",
    "rate_hz",       "rate_burst",     "on_silence"};

// the gate's own bounds (TargetGate::create checks the same)
constexpr double kMaxSeconds = 1e6;  // [s]
constexpr double kMaxRateHz = 1e9;   // [1/s]
constexpr double kMaxBurst = 1e6;    // [samples]

void limits(const Reader& r, const MapView& m, coupling::TargetPointLimits& l) {
  if (auto a = m.get("max_speed_m_s")) l.max_speed_m_s = y::numberIn(r, *a, y::kPositive);
  if (auto a = m.get("max_rate_rad_s")) l.max_rate_rad_s = y::numberIn(r, *a, y::kPositive);
  if (auto a = m.get("jump_tolerance_m")) {
    l.jump_tolerance_m = y::numberIn(r, *a, y::closed(0.0, kMaxPositionM));
  }
  if (auto a = m.get("jump_tolerance_rad")) {
    l.jump_tolerance_rad = y::numberIn(r, *a, y::kNonNegative);
  }
  if (auto a = m.get("rate_hz"))
    l.rate_hz = y::numberIn(r, *a, y::Range{0.0, true, kMaxRateHz, false});
  if (auto a = m.get("rate_burst")) l.rate_burst = y::numberIn(r, *a, y::closed(1.0, kMaxBurst));
  if (auto a = m.get("on_silence")) {
    l.fallback =
        y::choice<coupling::TargetFallback>(r, *a,
                                            {{"hold", coupling::TargetFallback::kHold},
                                             {"release", coupling::TargetFallback::kRelease}});
  }
}

}  // namespace

coupling::TargetGateConfig targets(const Reader& r, const At& at,
                                   const std::vector<std::string>& control_points) {
  std::vector<const char*> keys = {"max_age_s", "max_future_skew_s", "quaternion_tolerance",
                                   "liveness_timeout_s", "points"};
  keys.insert(keys.end(), kLimitKeys.begin(), kLimitKeys.end());
  const MapView m(r, at, keys);
  coupling::TargetGateConfig c;
  const y::Range seconds{0.0, true, kMaxSeconds, false};
  if (auto a = m.get("max_age_s")) c.max_age_s = y::numberIn(r, *a, seconds);
  if (auto a = m.get("max_future_skew_s")) {
    c.max_future_skew_s = y::numberIn(r, *a, y::closed(0.0, kMaxSeconds));
  }
  if (auto a = m.get("quaternion_tolerance")) {
    c.quaternion_tolerance = y::numberIn(r, *a, y::Range{0.0, true, 1.0, true});
  }
  if (auto a = m.get("liveness_timeout_s")) c.liveness_timeout_s = y::numberIn(r, *a, seconds);
  coupling::TargetPointLimits defaults;
  limits(r, m, defaults);

  const At points_at = m.require("points");
  const std::vector<At> list = y::items(r, points_at);
  if (list.empty() || list.size() > kMaxControlPoints) {
    r.fail(points_at, "expected 1 to " + std::to_string(kMaxControlPoints) + " points, got " +
                          std::to_string(list.size()));
  }
  std::vector<const char*> point_keys = {"name", "workspace"};
  point_keys.insert(point_keys.end(), kLimitKeys.begin(), kLimitKeys.end());
  for (const At& item : list) {
    const MapView p(r, item, point_keys);
    coupling::TargetPointLimits l = defaults;
    const At name_at = p.require("name");
    l.name = y::nonEmptyText(r, name_at);
    if (std::find(control_points.begin(), control_points.end(), l.name) == control_points.end()) {
      r.fail(name_at, "'" + y::printable(l.name) +
                          "' is not a control point of this scene (control points: " +
                          y::joinNames(control_points) + ")");
    }
    for (const coupling::TargetPointLimits& other : c.points) {
      if (other.name == l.name) r.fail(name_at, "'" + y::printable(l.name) + "' is listed twice");
    }
    // the box has no meaningful default: required, world frame
    const MapView w(r, p.require("workspace"), {"min", "max"});
    const At min_at = w.require("min"), max_at = w.require("max");
    l.workspace_min_m = position3(r, min_at);
    l.workspace_max_m = position3(r, max_at);
    for (int k = 0; k < 3; ++k) {
      if (l.workspace_max_m[k] < l.workspace_min_m[k]) {
        r.fail(max_at, "must be >= min on every axis, but " + std::string(1, "xyz"[k]) + " is " +
                           y::num(l.workspace_max_m[k]) + " < " + y::num(l.workspace_min_m[k]));
      }
    }
    limits(r, p, l);
    c.points.push_back(l);
  }
  // what the reader has not caught is a bug here, but say it with the section's line
  Expected<coupling::TargetGate> gate = coupling::TargetGate::create(c);
  if (!gate) r.fail(at, gate.error().message);
  return c;
}

}  // namespace hc::app::scene
