#include "hc/hal/simulated_exo.hpp"

#include <cmath>
#include <utility>

namespace hc::hal {

VirtualDriveConfig virtualDriveConfigFor(const DeviceJointConfig& j,
                                         const SimulatedJointConfig& m) {
  VirtualDriveConfig v;
  v.node_id = j.node_id;
  cia402::Scaling& s = v.scaling;
  // the drive as the file describes it, unless the simulation gives it other
  // mechanics (a drive unlike its file, for the boot's check)
  s.counts_per_rev = m.drive_encoder_counts_per_rev > 0.0 ? m.drive_encoder_counts_per_rev
                                                          : j.encoder_counts_per_rev;
  s.gear_ratio = m.drive_gear_ratio > 0.0 ? m.drive_gear_ratio : j.gear_ratio;
  const double rated_nm = m.drive_rated_torque_nm > 0.0 ? m.drive_rated_torque_nm
                          : j.rated_torque_nm > 0.0     ? j.rated_torque_nm
                                                        : 1.0;
  s.rated_torque_mnm = std::round(rated_nm * 1e3);
  s.velocity_counts_per_s = j.velocity_counts_per_s;
  s.direction = j.direction;
  s.zero_offset_rad = j.zero_offset_rad;
  v.encoder_resolution_object = m.drive_has_scaling_objects;
  v.gear_ratio_object = m.drive_has_scaling_objects;
  v.physics.inertia_kg_m2 = m.inertia_kg_m2;
  v.physics.viscous_nm_s_per_rad = m.viscous_nm_s_per_rad;
  v.physics.coulomb_nm = m.coulomb_nm;
  v.physics.torque_limit_nm = j.torque_limit_nm;  // the drive limits as the file's joint does
  v.physics.initial_position_rad = m.initial_position_rad;
  OperatorModel& o = v.operator_arm;
  o.stiffness_nm_per_rad = m.operator_stiffness_nm_per_rad;
  o.damping_nm_s_per_rad = m.operator_damping_nm_s_per_rad;
  o.offset_rad = m.offset_rad;
  o.amplitude_rad = m.amplitude_rad;
  o.frequency_hz = m.frequency_hz;
  o.phase_rad = m.phase_rad;
  if (o.stiffness_nm_per_rad > 0.0) {
    // the exoskeleton starts where the operator's arm is at t = 0
    v.physics.initial_position_rad = m.offset_rad + m.amplitude_rad * std::sin(m.phase_rad);
  }
  return v;
}

Expected<std::unique_ptr<SimulatedExo>> SimulatedExo::create(const DeviceConfig& config,
                                                             const SimulatedExoOptions& options) {
  if (auto v = validateDeviceConfig(config); !v) return fail(v.error().withContext("device"));
  if (config.simulation.empty()) {
    return fail(StatusCode::kInvalidArgument,
                "device: simulation: no entries; a simulated exoskeleton needs one per joint "
                "(its mechanics and operator)");
  }
  std::unique_ptr<SimulatedExo> x(new SimulatedExo());
  SimulatedExo* self = x.get();
  std::function<std::int64_t()> now = options.now;
  std::function<void(std::int64_t)> advance = options.advance;
  if (!now) {
    x->now_ns_ = options.start_ns;
    now = [self] { return self->now_ns_; };
    advance = [self](std::int64_t dt) { self->now_ns_ += dt; };
  }
  const std::int64_t t0 = now();
  x->now_ns_ = t0;

  std::vector<BusTransport> transports;
  for (std::size_t b = 0; b < config.buses.size(); ++b) {
    const DeviceBusConfig& bc = config.buses[b];
    const std::string label = "device: bus '" + bc.name + "' (simulated)";
    Bus bus;
    auto vb = VirtualBus::create({.start_ns = t0});
    if (!vb) return fail(vb.error().withContext(label));
    bus.bus = std::move(*vb);
    auto master = bus.bus->attach("master");
    auto field = bus.bus->attach("drives");
    if (!master || !field) return fail(StatusCode::kInternal, label + ": cannot attach the ports");
    bus.master = *master;
    bus.field = *field;
    std::vector<VirtualDriveConfig> drives;
    for (std::size_t i = 0; i < config.joints.size(); ++i) {
      const DeviceJointConfig& j = config.joints[i];
      if (j.bus != bc.name) continue;
      const SimulatedJointConfig* m = nullptr;
      for (const SimulatedJointConfig& s : config.simulation) {
        if (s.joint == j.joint) m = &s;
      }
      VirtualDriveConfig v = virtualDriveConfigFor(j, *m);  // validated: every joint has one
      x->initial_[i] = v.physics.initial_position_rad;
      if (options.drive_setup) options.drive_setup(v, i);
      drives.push_back(v);
    }
    auto db = DriveBus::create(*bus.field, drives);
    if (!db) return fail(db.error().withContext(label));
    bus.drives = std::make_unique<DriveBus>(std::move(*db));
    // the loop's transport on this bus: the master port, or what the caller puts
    // between them (a recorder)
    CanTransport* t = bus.master;
    if (options.transport) t = &options.transport(b, *bus.master);
    transports.push_back({bc.name, t});
    x->buses_.push_back(std::move(bus));
  }
  auto exo = CanExo::create(config, transports, options.can);
  if (!exo) return fail(exo.error());
  x->exo_ = std::move(*exo);

  x->boot_now_ = now;
  x->boot_advance_ = advance;
  x->boot_step_ns_ = options.boot_step_ns;
  x->enable_ = options.enable;
  if (options.boot) {
    if (auto b = x->boot(); !b) return fail(b.error());
  }
  return x;
}

Expected<void> SimulatedExo::boot() {
  auto pump = [this] {
    if (boot_advance_) boot_advance_(boot_step_ns_);
    poll(boot_now_());
  };
  if (auto b = exo_.boot(pump, boot_now_); !b) return fail(b.error().withContext("simulated exo"));
  if (boot_now_() > now_ns_) now_ns_ = boot_now_();
  if (enable_) {
    if (const Status e = exo_.requestEnable(now_ns_); !e.isOk()) {
      return fail(StatusCode::kUnavailable,
                  std::string("simulated exo: enable after boot refused: ") + e.what());
    }
  }
  return {};
}

void SimulatedExo::read(std::int64_t now_ns) noexcept { exo_.read(now_ns); }

Status SimulatedExo::write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept {
  return exo_.write(torque_nm, now_ns);
}

void SimulatedExo::poll(std::int64_t now_ns) noexcept {
  if (now_ns > now_ns_) now_ns_ = now_ns;
  for (Bus& b : buses_) {
    b.bus->setTime(now_ns);
    b.drives->poll(b.bus->now());
  }
}

std::optional<std::size_t> SimulatedExo::findBus(std::string_view name) const noexcept {
  for (std::size_t b = 0; b < exo_.busCount(); ++b) {
    if (exo_.busName(b) == name) return b;
  }
  return std::nullopt;
}

VirtualDrive& SimulatedExo::drive(std::size_t i) noexcept {
  return buses_[exo_.jointBus(i)].drives->drive(exo_.jointDrive(i));
}

Expected<VirtualBusPort*> SimulatedExo::attachSniffer(std::size_t b, const std::string& name) {
  if (b >= buses_.size()) {
    return fail(StatusCode::kInvalidArgument, "simulated exo: no bus " + std::to_string(b) + " (" +
                                                  std::to_string(buses_.size()) + " buses)");
  }
  return buses_[b].bus->attach(name);
}

}  // namespace hc::hal
