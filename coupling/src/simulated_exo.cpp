#include "hc/coupling/simulated_exo.hpp"

#include <cmath>
#include <string>

namespace hc::coupling {

Expected<std::unique_ptr<SimulatedExo>> SimulatedExo::create(const sim::Model& em,
                                                             const SimulatedExoConfig& c,
                                                             LoopClock clock,
                                                             void (*advance)(void*, std::int64_t),
                                                             void* advance_user) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "simulated exoskeleton: " + m);
  };
  const auto n = static_cast<std::size_t>(em.nv);
  if (n == 0 || n > kMaxDrives) {
    return bad("the model has " + std::to_string(n) + " joints, need 1.." +
               std::to_string(kMaxDrives));
  }
  if (c.script.size() != n) {
    return bad(std::to_string(c.script.size()) + " joint scripts for " + std::to_string(n) +
               " joints");
  }
  if (!c.inertia_kg_m2.empty() && c.inertia_kg_m2.size() != n) {
    return bad("inertia_kg_m2 needs one value per joint");
  }
  std::unique_ptr<SimulatedExo> x(new SimulatedExo());
  x->n_ = n;
  auto bus = hal::VirtualBus::create({.start_ns = clock()});
  if (!bus) return fail(bus.error());
  x->bus_ = std::move(*bus);
  auto master = x->bus_->attach("master");
  auto field = x->bus_->attach("drives");
  if (!master || !field) return bad("cannot attach the bus ports");
  x->master_ = *master;
  x->field_ = *field;

  std::vector<hal::VirtualDriveConfig> vdc(n);
  hal::ExoDriverConfig ec = c.driver;
  ec.cycle_hz = c.rate_hz;
  ec.check_bus_load = false;  // the in-process bus has no bit rate (a real one: see hc-busload)
  ec.drives.clear();
  for (std::size_t i = 0; i < n; ++i) {
    const JointScript& s = c.script[i];
    hal::VirtualDriveConfig& v = vdc[i];
    v.node_id = static_cast<std::uint8_t>(i + 1);
    v.physics.inertia_kg_m2 = c.inertia_kg_m2.empty() ? 0.15 : c.inertia_kg_m2[i];
    // the exoskeleton starts where the operator's arm is at t = 0
    x->initial_[i] = s.offset_rad + s.amplitude_rad * std::sin(s.phase_rad);
    v.physics.initial_position_rad = x->initial_[i];
    v.operator_arm.stiffness_n_m_per_rad = c.operator_stiffness_n_m_per_rad;
    v.operator_arm.damping_n_m_s_per_rad = c.operator_damping_n_m_s_per_rad;
    v.operator_arm.offset_rad = s.offset_rad;
    v.operator_arm.amplitude_rad = s.amplitude_rad;
    v.operator_arm.frequency_hz = s.frequency_hz;
    v.operator_arm.phase_rad = s.phase_rad;
    hal::DriveConfig d;
    d.node_id = v.node_id;
    for (std::size_t j = 1; j < em.njoints(); ++j) {
      if (sim::jointNv(em.joint_type[j]) == 1 && em.idx_v[j] == static_cast<int>(i)) {
        d.joint = em.joint_names[j];
      }
    }
    x->names_.push_back(d.joint);
    d.torque_limit_nm = c.torque_limit_nm;
    d.torque_rate_nm_s = c.torque_rate_nm_s;
    ec.drives.push_back(d);
  }
  auto drives = hal::DriveBus::create(*x->field_, vdc);
  if (!drives) return fail(drives.error());
  x->drives_ = std::make_unique<hal::DriveBus>(std::move(*drives));
  auto driver = hal::ExoDriver::create(ec);
  if (!driver) return fail(driver.error());
  x->driver_ = std::make_unique<hal::ExoDriver>(std::move(*driver));

  SimulatedExo* self = x.get();
  auto now = [clock] { return clock(); };
  auto pump = [self, clock, advance, advance_user, step = c.boot_step_ns] {
    if (advance) advance(advance_user, step);
    self->poll(clock());
  };
  if (auto b = x->driver_->boot(*x->master_, pump, now); !b) return fail(b.error());
  if (c.enable) {
    if (const Status e = x->driver_->requestEnable(clock()); !e.isOk()) {
      return bad(std::string("enable: ") + e.what());
    }
  }
  return x;
}

void SimulatedExo::read(std::int64_t now_ns) noexcept {
  driver_->receive(*master_, now_ns);
  for (std::size_t i = 0; i < n_; ++i) {
    const hal::JointState& j = driver_->joint(i);
    hal::DeviceJointState& d = joints_[i];
    d.position_rad = j.position_rad;
    d.velocity_rad_s = j.velocity_rad_s;
    d.torque_nm = j.torque_nm;
    d.commanded_nm = j.commanded_nm;
    d.valid = j.tpdos > 0;
    d.fresh = j.fresh;
    d.age_ns = j.feedback_age_ns;
    d.enabled = j.state == hal::cia402::State::kOperationEnabled;
  }
}

Status SimulatedExo::write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept {
  return driver_->send(*master_, torque_nm, now_ns);
}

void SimulatedExo::poll(std::int64_t now_ns) noexcept {
  bus_->setTime(now_ns);
  drives_->poll(bus_->now());
}

}  // namespace hc::coupling
