#include "hc/app/couple_scene.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>

#include "hc/app/targets_section.hpp"
#include "hc/app/yaml.hpp"
#include "hc/control/joint_values.hpp"

namespace hc::app {

namespace {

namespace fs = std::filesystem;
namespace y = yaml;
using y::At;
using y::MapView;
using y::Reader;

const y::DocumentKind kCoupleDocument{"coupling scene", 6};

// device_port: (control::DevicePortConfig; control/device_port.hpp's checks, by field)
control::DevicePortConfig devicePort(const Reader& r, const At& at) {
  using control::DevicePassivityMode;
  const MapView m(r, at,
                  {"controller", "floor_j", "initial_j", "max_j", "max_damping", "min_speed_rad_s",
                   "delay_cycles"});
  control::DevicePortConfig c;
  if (auto a = m.get("controller")) {
    c.controller =
        y::choice<DevicePassivityMode>(r, *a,
                                       {{"off", DevicePassivityMode::kOff},
                                        {"hannaford_ryu", DevicePassivityMode::kHannafordRyu},
                                        {"tank", DevicePassivityMode::kTank}});
  }
  if (auto a = m.get("floor_j")) c.floor_j = y::numberIn(r, *a, y::closed(0.0, 10.0));
  std::optional<At> initial_at = m.get("initial_j");
  if (initial_at) c.initial_j = y::numberIn(r, *initial_at, y::closed(0.0, 1000.0));
  std::optional<At> max_at = m.get("max_j");
  if (max_at) c.max_j = y::numberIn(r, *max_at, y::closed(0.0, 1000.0));
  if (auto a = m.get("max_damping")) {
    c.max_damping = y::numberIn(r, *a, y::Range{0.0, true, 1e4, false});
  }
  if (auto a = m.get("min_speed_rad_s"))
    c.min_speed_rad_s = y::numberIn(r, *a, y::closed(0.0, 100.0));
  if (auto a = m.get("delay_cycles")) {
    c.delay_cycles = static_cast<std::uint32_t>(
        y::integerIn(r, *a, 0, static_cast<std::int64_t>(control::kMaxDevicePortDelay)));
  }
  if (!(c.max_j >= c.initial_j)) {
    r.fail(max_at       ? *max_at
           : initial_at ? *initial_at
                        : at,
           "max_j (" + y::num(c.max_j) + " J) must be >= initial_j (" + y::num(c.initial_j) +
               " J): the tank starts at initial_j and is capped at max_j");
  }
  if (c.controller == DevicePassivityMode::kTank && !(c.initial_j > c.floor_j)) {
    r.fail(initial_at ? *initial_at : at, "tank: initial_j (" + y::num(c.initial_j) +
                                              " J) must be above floor_j (" + y::num(c.floor_j) +
                                              " J): the controller keeps the tank above the floor");
  }
  return c;
}

CoupleScene coupleScene(const Reader& r, const At& root, const fs::path& base_dir,
                        const char* base_what) {
  if (!root.node.IsDefined() || root.node.IsNull()) {
    r.fail(root, "the coupling scene is empty (it needs at least model, control_points and hand)");
  }
  const MapView m(
      r, root,
      {"name", "description", "model", "dynamics", "controller", "control_points", "hand",
       "initial", "coupling", "environment", "guides", "device_port", "targets"});
  CoupleScene s;
  s.source = r.source();
  if (auto a = m.get("name")) {
    s.name = scene::safeName(r, *a);
  } else {
    s.name = r.source() == "<string>" ? "couple" : fs::path(r.source()).stem().string();
  }
  if (auto a = m.get("description")) s.description = y::text(r, *a);
  s.model = scene::model(r, m.require("model"), base_dir, base_what);
  if (auto a = m.get("dynamics")) s.dynamics = scene::dynamics(r, *a);
  if (auto a = m.get("controller")) {
    scene::ControllerKeys keys;
    keys.dt = false;
    keys.max_target_jumps = false;
    keys.refused_why =
        "the coupling loop steps the controller once per period of the device (its rate_hz) "
        "and bounds the hand's target by coupling.max_operator_speed_m_s / "
        "max_operator_rate_rad_s";
    scene::controller(r, *a, s.controller, keys);
  }
  scene::controlPoints(r, m.require("control_points"), s.controller, {},
                       [&](const MapView&, const control::ControlPointConfig&, const At& k_at) {
                         s.stiffness_lines.push_back(k_at.line);
                       });
  const At hand_at = m.require("hand");
  s.hand_point = y::nonEmptyText(r, hand_at);
  std::vector<std::string> names;
  for (const control::ControlPointConfig& cp : s.controller.points) names.push_back(cp.name);
  if (std::find(names.begin(), names.end(), s.hand_point) == names.end()) {
    r.fail(hand_at, "'" + y::printable(s.hand_point) +
                        "' is not a control point of this scene (control points: " +
                        y::joinNames(names) + ")");
  }
  if (auto a = m.get("initial")) s.initial_q = scene::jointValues(r, *a);
  if (auto a = m.get("environment")) scene::environment(r, *a, s.controller.contacts);
  if (auto a = m.get("guides")) s.guides = scene::guides(r, *a, names);
  if (auto a = m.get("targets")) s.targets = scene::targets(r, *a, names);
  if (auto a = m.get("coupling")) {
    const MapView c(
        r, *a, {"feedback_gain", "feedback", "max_operator_speed_m_s", "max_operator_rate_rad_s"});
    if (auto b = c.get("feedback_gain")) s.feedback_gain = y::numberIn(r, *b, y::closed(0.0, 1.0));
    if (auto b = c.get("feedback")) {
      s.feedback_wrench = y::choice<bool>(r, *b, {{"force", false}, {"wrench", true}});
    }
    if (auto b = c.get("max_operator_speed_m_s")) {
      s.max_operator_speed_m_s =
          y::numberIn(r, *b, y::closed(kMinOperatorSpeedMS, kMaxOperatorSpeedMS));
    }
    if (auto b = c.get("max_operator_rate_rad_s")) {
      s.max_operator_rate_rad_s =
          y::numberIn(r, *b, y::closed(kMinOperatorRateRadS, kMaxOperatorRateRadS));
    }
  }
  if (auto a = m.get("device_port")) s.device_port = devicePort(r, *a);
  return s;
}

Expected<CoupleScene> parse(std::string_view text, const std::string& source,
                            const fs::path& base_dir, const char* base_what, bool from_file) {
  CoupleScene s;
  auto schema = [&](const Reader& r, const At& root) {
    s = coupleScene(r, root, base_dir, base_what);
  };
  Expected<void> ok = from_file ? y::parseFile(source, kCoupleDocument, schema)
                                : y::parseDocument(text, source, kCoupleDocument, schema);
  if (!ok) return fail(ok.error());
  return s;
}

}  // namespace

Expected<CoupleScene> loadCoupleSceneFile(const std::string& path) {
  try {
    return parse({}, path, fs::path(path).parent_path(), "the scene's directory", true);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, path + ": " + e.what());
  }
}

Expected<CoupleScene> loadCoupleSceneString(std::string_view yaml, const std::string& source) {
  try {
    return parse(yaml, source, fs::path(), "the current directory", false);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, source + ": " + e.what());
  }
}

Expected<void> checkCoupleSceneRate(const CoupleScene& s, double rate_hz) {
  if (!std::isfinite(rate_hz) || !(rate_hz > 0.0)) {
    return fail(StatusCode::kInvalidArgument,
                s.source + ": the loop's rate must be finite and > 0, got " + y::num(rate_hz));
  }
  const double period_s = 1.0 / rate_hz;
  for (std::size_t i = 0; i < s.controller.points.size(); ++i) {
    const control::ControlPointConfig& cp = s.controller.points[i];
    const double rate = scene::springRate(cp);
    if (rate * period_s <= 1.0) continue;
    const int line = i < s.stiffness_lines.size() ? s.stiffness_lines[i] : 0;
    return fail(StatusCode::kInvalidArgument,
                s.source + (line > 0 ? ":" + std::to_string(line) : std::string()) +
                    ": control_points[" + std::to_string(i) + "].stiffness: with this damping " +
                    "the spring's time constant (the least B_c/K) is " + y::num(1.0 / rate) +
                    " s, shorter than one period of the loop (" + y::num(period_s) + " s at " +
                    y::num(rate_hz) +
                    " Hz): the manikin would diverge; lower the stiffness, raise the damping or "
                    "run the device faster");
  }
  return {};
}

Expected<sim::ConfigVector> coupleStartConfiguration(const CoupleScene& s,
                                                     const sim::Model& model) {
  try {
    return control::applyJointValues(model, s.initial_q, model.neutral(), s.source + ": initial");
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, s.source + ": " + e.what());
  }
}

}  // namespace hc::app
