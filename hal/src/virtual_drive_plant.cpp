// The simulated drive's joint: its physics and the scripted operator arm on it.
#include "hc/hal/virtual_drive.hpp"

#include <cmath>
#include <numbers>

#include "virtual_drive_internal.hpp"

namespace hc::hal {

using namespace vdrive;

double VirtualDrive::operatorTargetRad(double t_s) const noexcept {
  const OperatorModel& o = cfg_.operator_arm;
  return o.offset_rad +
         o.amplitude_rad * std::sin(2.0 * std::numbers::pi * o.frequency_hz * t_s + o.phase_rad);
}

void VirtualDrive::advance(std::int64_t now_ns) noexcept {
  if (now_ns <= sim_ns_) return;
  std::int64_t n = (now_ns - sim_ns_) / step_ns_;
  if (n > static_cast<std::int64_t>(kMaxStepsPerCall)) {
    ++counters_.physics_lag_skips;  // a jump of the clock: skip, do not integrate for ever
    sim_ns_ = now_ns - static_cast<std::int64_t>(kMaxStepsPerCall) * step_ns_;
    n = static_cast<std::int64_t>(kMaxStepsPerCall);
  }
  tau_motor_ = commandedTorqueNm();  // the state and target are constant over this call
  const double dt = static_cast<double>(step_ns_) * 1e-9;
  for (std::int64_t i = 0; i < n; ++i) {
    step(dt, static_cast<double>(sim_ns_ - boot_ns_) * 1e-9);
    sim_ns_ += step_ns_;
  }
}

void VirtualDrive::step(double dt, double t_s) noexcept {
  const JointPhysics& ph = cfg_.physics;
  const OperatorModel& o = cfg_.operator_arm;
  const double w = 2.0 * std::numbers::pi * o.frequency_hz;
  const double q_op = operatorTargetRad(t_s);
  const double v_op = o.amplitude_rad * w * std::cos(w * t_s + o.phase_rad);
  tau_op_ = o.stiffness_nm_per_rad * (q_op - pos_) + o.damping_nm_s_per_rad * (v_op - vel_);
  const double p0 = pos_;
  stepJointPhysics(ph, tau_motor_ + tau_op_, dt, pos_, vel_);
  motor_work_j_ += tau_motor_ * (pos_ - p0);  // τ_motor is held over the step
}

void stepJointPhysics(const JointPhysics& ph, double tau_nm, double dt, double& pos_rad,
                      double& vel_rad_s) noexcept {
  const double drive = tau_nm - ph.viscous_nm_s_per_rad * vel_rad_s;
  const double tc = ph.coulomb_nm;
  double v = vel_rad_s;
  if (std::fabs(v) < ph.stiction_band_rad_s) {
    // at rest: static friction holds up to τ_c, beyond it the joint breaks away
    if (std::fabs(drive) <= tc) {
      v = 0.0;
    } else {
      v += dt * (drive - tc * sign(drive)) / ph.inertia_kg_m2;
    }
  } else {
    const double vn = v + dt * (drive - tc * sign(v)) / ph.inertia_kg_m2;
    v = (vn * v < 0.0) ? 0.0 : vn;  // friction stops the joint, it never reverses it
  }
  vel_rad_s = v;
  pos_rad += dt * vel_rad_s;  // semi-implicit Euler
}

}  // namespace hc::hal
