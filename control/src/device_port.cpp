#include "hc/control/device_port.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace hc::control {

const char* devicePassivityModeName(DevicePassivityMode m) noexcept {
  switch (m) {
    case DevicePassivityMode::kOff:
      return "off";
    case DevicePassivityMode::kHannafordRyu:
      return "hannaford_ryu";
    case DevicePassivityMode::kTank:
      return "tank";
  }
  return "unknown";
}

Expected<DevicePort> DevicePort::create(const DevicePortConfig& c, std::size_t joints) {
  auto bad = [](const std::string& what) {
    return fail(StatusCode::kInvalidArgument, "device port: " + what);
  };
  if (joints == 0 || joints > kMaxDrives) {
    return bad("joints = " + std::to_string(joints) + ": 1.." + std::to_string(kMaxDrives));
  }
  if (!(std::isfinite(c.period_s) && c.period_s > 0.0 && c.period_s <= 0.1)) {
    return bad("period_s must be in (0, 0.1] s");
  }
  if (c.delay_cycles > kMaxDevicePortDelay) {
    return bad("delay_cycles = " + std::to_string(c.delay_cycles) + ": at most " +
               std::to_string(kMaxDevicePortDelay));
  }
  for (const double v : {c.floor_j, c.initial_j, c.max_damping, c.min_speed_rad_s}) {
    if (!std::isfinite(v) || v < 0.0) {
      return bad("floor_j, initial_j, max_damping and min_speed_rad_s must be finite and >= 0");
    }
  }
  if (!(c.max_damping > 0.0)) return bad("max_damping must be > 0 N·m·s/rad");
  if (!(std::isfinite(c.max_j) && c.max_j >= c.initial_j)) {
    return bad("max_j must be finite and >= initial_j");
  }
  if (c.controller == DevicePassivityMode::kTank && !(c.initial_j > c.floor_j)) {
    return bad("tank: initial_j must be above floor_j");
  }
  for (std::size_t i = 0; i < joints; ++i) {
    if (!std::isfinite(c.torque_limit_nm[i]) || c.torque_limit_nm[i] < 0.0) {
      return bad("torque_limit_nm[" + std::to_string(i) + "] must be finite and >= 0");
    }
  }
  DevicePort p;
  p.cfg_ = c;
  p.st_.joints = joints;
  p.reset(std::span<const double>(p.st_.last_position.data(), joints));
  p.st_.started = false;
  return p;
}

void DevicePort::reset(std::span<const double> position_rad) noexcept {
  const std::size_t n = st_.joints;
  const DevicePortState fresh{};
  const bool tank = cfg_.controller == DevicePassivityMode::kTank;
  st_ = fresh;
  st_.joints = n;
  st_.bound_j = tank ? -cfg_.initial_j : 0.0;
  st_.tank_j = tank ? cfg_.initial_j : 0.0;
  for (std::size_t i = 0; i < n && i < position_rad.size(); ++i) {
    st_.last_position[i] = position_rad[i];
  }
  st_.started = true;
}

const std::array<double, kMaxDrives>& DevicePort::heldOver(std::size_t ago) const noexcept {
  const std::size_t size = cfg_.delay_cycles + 1;
  return st_.sent[(st_.head + size - (ago % size)) % size];
}

double DevicePort::observe(std::span<const double> position_rad) noexcept {
  const std::size_t n = std::min(st_.joints, position_rad.size());
  if (!st_.started) {
    reset(position_rad);
    return 0.0;
  }
  // the interval observed now was under the command sent delay_cycles before the last
  const auto& tau = heldOver(cfg_.delay_cycles);
  double de = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    de -= tau[i] * (position_rad[i] - st_.last_position[i]);
    st_.last_position[i] = position_rad[i];
  }
  st_.energy_j += de;
  st_.min_energy_j = std::min(st_.min_energy_j, st_.energy_j);
  st_.tank_j += de;
  if (cfg_.controller == DevicePassivityMode::kTank && st_.tank_j > cfg_.max_j) {
    st_.spilled_j += st_.tank_j - cfg_.max_j;
    st_.tank_j = cfg_.max_j;
  }
  ++st_.observed;
  return de;
}

void DevicePort::recordSent(std::span<const double> torque_nm) noexcept {
  const std::size_t size = cfg_.delay_cycles + 1;
  st_.head = (st_.head + 1) % size;
  auto& slot = st_.sent[st_.head];
  slot.fill(0.0);
  for (std::size_t i = 0; i < st_.joints && i < torque_nm.size(); ++i) slot[i] = torque_nm[i];
}

void DevicePort::amendSent(std::span<const double> torque_nm) noexcept {
  auto& slot = st_.sent[st_.head];
  for (std::size_t i = 0; i < st_.joints && i < torque_nm.size(); ++i) slot[i] = torque_nm[i];
}

double DevicePort::filter(std::span<double> torque_nm,
                          std::span<const double> velocity_rad_s) noexcept {
  const std::size_t n = std::min({st_.joints, torque_nm.size(), velocity_rad_s.size()});
  double alpha = 0.0;
  if (cfg_.controller != DevicePassivityMode::kOff) {
    const double T = cfg_.period_s;
    double v2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) v2 += velocity_rad_s[i] * velocity_rad_s[i];
    // the tank now, plus the commands in flight and this one at the current velocity
    double forecast = st_.tank_j;
    for (std::size_t ago = 0; ago < cfg_.delay_cycles; ++ago) {
      const auto& tau = heldOver(ago);
      for (std::size_t i = 0; i < n; ++i) forecast -= tau[i] * velocity_rad_s[i] * T;
    }
    for (std::size_t i = 0; i < n; ++i) forecast -= torque_nm[i] * velocity_rad_s[i] * T;
    st_.forecast_j = forecast;
    if (std::isfinite(forecast) && forecast < cfg_.floor_j) {
      const double speed = std::sqrt(v2);
      if (!(speed >= cfg_.min_speed_rad_s) || !(speed > 0.0)) {
        ++st_.below_speed;
      } else {
        alpha = (cfg_.floor_j - forecast) / (v2 * T);
        bool saturated = false;
        if (alpha > cfg_.max_damping) {
          alpha = cfg_.max_damping;
          saturated = true;
        }
        // the damper scaled down so that no joint leaves its limit (the
        // operator's torque is already within it: scale ∈ [0, 1] exists)
        double scale = 1.0;
        for (std::size_t i = 0; i < n; ++i) {
          const double lim = cfg_.torque_limit_nm[i];
          if (lim <= 0.0) continue;
          const double d = -alpha * velocity_rad_s[i];
          const double to = torque_nm[i] + d;
          if (d > 0.0 && to > lim) scale = std::min(scale, std::max(0.0, (lim - torque_nm[i]) / d));
          if (d < 0.0 && to < -lim) {
            scale = std::min(scale, std::max(0.0, (-lim - torque_nm[i]) / d));
          }
        }
        if (scale < 1.0) {
          alpha *= scale;
          saturated = true;
        }
        for (std::size_t i = 0; i < n; ++i) torque_nm[i] -= alpha * velocity_rad_s[i];
        st_.dissipated_j += alpha * v2 * T;
        ++st_.active;
        if (saturated) ++st_.saturated;
      }
    }
  }
  st_.last_damping = alpha;
  recordSent(std::span<const double>(torque_nm.data(), n));
  return alpha;
}

}  // namespace hc::control
