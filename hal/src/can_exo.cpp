#include "hc/hal/can_exo.hpp"

#include <cmath>
#include <utility>

namespace hc::hal {

ExoDriverConfig exoDriverConfigFor(const DeviceConfig& d, std::size_t bus,
                                   const CanExoOptions& options) {
  const DeviceBusConfig& bc = d.buses[bus];
  ExoDriverConfig ec;
  ec.cycle_hz = d.rate_hz;
  ec.heartbeat_producer_ms = d.heartbeat_producer_ms;
  ec.heartbeat_timeout_ms = d.heartbeat_timeout_ms;
  ec.max_feedback_age_periods = d.max_feedback_age_periods;
  ec.master_node_id = d.master_node_id;
  ec.master_heartbeat_ms = d.master_heartbeat_ms;
  ec.consumer_timeout_ms = d.consumer_timeout_ms;
  ec.comm_error_reaction = d.comm_error_reaction;
  ec.sdo_timeout_ns = options.sdo_timeout_ns;
  ec.boot_timeout_ns = options.boot_timeout_ns;
  ec.bitrate = bc.bitrate;
  ec.max_bus_load = bc.max_load;
  ec.check_bus_load = bc.bitrate > 0;
  for (const DeviceJointConfig& j : d.joints) {
    if (j.bus != bc.name) continue;
    DriveConfig dc;
    dc.node_id = j.node_id;
    dc.joint = j.joint;
    dc.scaling.counts_per_rev = j.encoder_counts_per_rev;
    dc.scaling.gear_ratio = j.gear_ratio;
    dc.scaling.velocity_counts_per_s = j.velocity_counts_per_s;
    dc.scaling.direction = j.direction;
    dc.scaling.zero_offset_rad = j.zero_offset_rad;
    // the file's gear and encoder are checked against the drive (0x6091, 0x608F);
    // its rated torque too when it gives one, else the drive's is taken (0x6076)
    dc.encoder_source = DriveValue::kConfigured;
    dc.gear_source = DriveValue::kConfigured;
    if (j.rated_torque_nm > 0.0) {
      dc.scaling.rated_torque_mnm = j.rated_torque_nm * 1e3;
      dc.rated_torque_source = DriveValue::kConfigured;
    } else {
      dc.rated_torque_source = DriveValue::kFromDrive;
    }
    dc.torque_limit_nm = j.torque_limit_nm;
    dc.torque_rate_nm_s = j.torque_rate_nm_s;
    ec.drives.push_back(dc);
  }
  return ec;
}

Expected<CanExo> CanExo::create(const DeviceConfig& config,
                                std::span<const BusTransport> transports,
                                const CanExoOptions& options) {
  if (auto v = validateDeviceConfig(config); !v) return fail(v.error().withContext("device"));
  auto busLabel = [&](std::size_t b) {
    return "bus '" + config.buses[b].name + "' (" + config.buses[b].interface + ")";
  };
  CanExo x;
  x.config_ = config;
  const std::size_t nb = config.buses.size();
  x.buses_.assign(nb, nullptr);
  for (const BusTransport& t : transports) {
    std::size_t b = nb;
    for (std::size_t k = 0; k < nb; ++k) {
      if (config.buses[k].name == t.bus) b = k;
    }
    if (b == nb) {
      return fail(StatusCode::kInvalidArgument,
                  "device: a transport for bus '" + t.bus + "', which the device does not have");
    }
    if (t.transport == nullptr) {
      return fail(StatusCode::kInvalidArgument, "device: " + busLabel(b) + ": no transport");
    }
    if (x.buses_[b] != nullptr) {
      return fail(StatusCode::kInvalidArgument, "device: " + busLabel(b) + ": two transports");
    }
    x.buses_[b] = t.transport;
  }
  for (std::size_t b = 0; b < nb; ++b) {
    if (x.buses_[b] == nullptr) {
      return fail(StatusCode::kInvalidArgument,
                  "device: " + busLabel(b) + ": no transport given for it");
    }
    if (config.buses[b].fd) {
      return fail(StatusCode::kInvalidArgument,
                  "device: " + busLabel(b) +
                      ": fd: CAN FD PDOs are not implemented yet; set fd: false (classic PDOs, "
                      "and split the joints over more buses if the budget needs it)");
    }
    auto d = ExoDriver::create(exoDriverConfigFor(config, b, options));
    if (!d) return fail(d.error().withContext("device: " + busLabel(b)));
    x.drivers_.push_back(std::move(*d));
    x.bus_names_.push_back(config.buses[b].name);
  }
  x.n_ = config.joints.size();
  std::array<std::size_t, kMaxBuses> on_bus{};
  for (std::size_t i = 0; i < x.n_; ++i) {
    const DeviceJointConfig& j = config.joints[i];
    for (std::size_t b = 0; b < nb; ++b) {
      if (config.buses[b].name == j.bus) {
        x.map_[i] = JointRef{b, on_bus[b]++};
      }
    }
    x.names_.push_back(j.joint);
  }
  x.safe_ = SafeReason::kNotBooted;
  return x;
}

Expected<void> CanExo::boot(const std::function<void()>& pump,
                            const std::function<std::int64_t()>& now) {
  booted_ = false;
  safe_ = SafeReason::kNotBooted;
  for (std::size_t b = 0; b < drivers_.size(); ++b) {
    if (auto r = drivers_[b].boot(*buses_[b], pump, now); !r) {
      return fail(r.error().withContext("bus '" + config_.buses[b].name + "' (" +
                                        config_.buses[b].interface + ")"));
    }
  }
  booted_ = true;
  safe_ = SafeReason::kNone;
  safe_bus_ = kNoBus;
  refreshJoints();
  return {};
}

void CanExo::latch(SafeReason r, std::size_t bus, std::int64_t now_ns) noexcept {
  if (safe_ != SafeReason::kNone) return;  // the first cause is kept
  safe_ = r;
  safe_bus_ = bus;
  safe_since_ns_ = now_ns;
  if (events_ != nullptr) {
    const auto source = static_cast<std::uint16_t>(0x100 + (bus == kNoBus ? 0xFF : bus));
    events_->push(now_ns, EventCode::kHalSafeState, source, static_cast<std::int64_t>(r));
  }
}

// A bus in its safe state puts every other bus in its own before the next write.
void CanExo::propagate(std::int64_t now_ns) noexcept {
  if (!booted_) return;
  std::size_t first = kNoBus;
  for (std::size_t b = 0; b < drivers_.size(); ++b) {
    if (drivers_[b].inSafeState()) {
      first = b;
      break;
    }
  }
  if (first == kNoBus) return;
  latch(drivers_[first].safeReason(), first, now_ns);
  for (ExoDriver& d : drivers_) {
    if (!d.inSafeState()) d.requestSafeState(SafeReason::kRequested, now_ns);
  }
}

void CanExo::refreshJoints() noexcept {
  for (std::size_t i = 0; i < n_; ++i) {
    const JointState& j = drivers_[map_[i].bus].joint(map_[i].drive);
    DeviceJointState& o = joints_[i];
    o.position_rad = j.position_rad;
    o.velocity_rad_s = j.velocity_rad_s;
    o.torque_nm = j.torque_nm;
    o.commanded_nm = j.commanded_nm;
    o.sent_nm = j.sent_nm;
    o.valid = j.feedback_age_ns != ExoDriver::kNoFeedback;
    o.fresh = j.fresh;
    o.age_ns = j.feedback_age_ns;
    o.enabled = j.state == cia402::State::kOperationEnabled;
  }
}

void CanExo::read(std::int64_t now_ns) noexcept {
  for (std::size_t b = 0; b < drivers_.size(); ++b) drivers_[b].receive(*buses_[b], now_ns);
  propagate(now_ns);
  refreshJoints();
}

Status CanExo::write(std::span<const double> torque_nm, std::int64_t now_ns) noexcept {
  if (!booted_) return {StatusCode::kUnavailable, "the device is not booted"};
  propagate(now_ns);
  Status result = Status::ok();
  bool finite = torque_nm.size() == n_;
  for (std::size_t i = 0; finite && i < n_; ++i) finite = std::isfinite(torque_nm[i]);
  if (!finite) {
    latch(SafeReason::kNonFiniteCommand, kNoBus, now_ns);
    for (ExoDriver& d : drivers_) d.requestSafeState(SafeReason::kNonFiniteCommand, now_ns);
    result = {StatusCode::kInvalidArgument,
              "torque command not finite (or wrong size): every bus in its safe state, torque 0"};
  }
  for (std::size_t i = 0; i < n_; ++i) {
    bus_tau_[map_[i].bus][map_[i].drive] = finite ? torque_nm[i] : 0.0;
  }
  for (std::size_t b = 0; b < drivers_.size(); ++b) {
    const Status s = drivers_[b].send(
        *buses_[b], std::span<const double>(bus_tau_[b].data(), drivers_[b].driveCount()), now_ns);
    if (result.isOk() && !s.isOk()) result = s;
  }
  refreshJoints();
  return result;
}

void CanExo::requestSafeState(std::int64_t now_ns) noexcept {
  if (booted_) latch(SafeReason::kRequested, kNoBus, now_ns);
  for (ExoDriver& d : drivers_) d.requestSafeState(SafeReason::kRequested, now_ns);
}

Status CanExo::requestEnable(std::int64_t now_ns) noexcept {
  if (!booted_) return {StatusCode::kUnavailable, "the device is not booted"};
  // every bus first: a refusal on one changes nothing on any
  for (const ExoDriver& d : drivers_) {
    if (const Status why = d.enableRefusal(now_ns); !why.isOk()) return why;
  }
  for (ExoDriver& d : drivers_) {
    if (const Status s = d.requestEnable(now_ns); !s.isOk()) return s;  // not reached
  }
  safe_ = SafeReason::kNone;
  safe_bus_ = kNoBus;
  return Status::ok();
}

void CanExo::requestFaultReset() noexcept {
  for (ExoDriver& d : drivers_) d.requestFaultReset();
}

bool CanExo::inSafeState() const noexcept {
  if (safe_ != SafeReason::kNone) return true;
  for (const ExoDriver& d : drivers_) {
    if (d.inSafeState()) return true;
  }
  return false;
}

bool CanExo::allEnabled() const noexcept {
  for (const ExoDriver& d : drivers_) {
    if (!d.allEnabled()) return false;
  }
  return !drivers_.empty();
}

std::optional<std::size_t> CanExo::findJoint(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < n_; ++i) {
    if (names_[i] == name) return i;
  }
  return std::nullopt;
}

void CanExo::setEvents(EventRing* events) noexcept {
  events_ = events;
  for (ExoDriver& d : drivers_) d.setEvents(events);
}

std::string CanExo::describeSafeState() const {
  if (!inSafeState()) return "not in the safe state";
  const std::string all = drivers_.size() > 1 ? "; every bus in its safe state" : "";
  if (safe_bus_ != kNoBus) {
    return "bus '" + config_.buses[safe_bus_].name + "' (" + config_.buses[safe_bus_].interface +
           "): " + drivers_[safe_bus_].describeSafeState() + all;
  }
  switch (safe_) {
    case SafeReason::kRequested:
      return "safe state requested (a stop button, the deadline monitor)" + all;
    case SafeReason::kNonFiniteCommand:
      return "a torque command was NaN/Inf (or had the wrong size): torque 0" + all;
    case SafeReason::kNotBooted:
      return "the device is not booted";
    default:
      break;
  }
  // not latched here yet (no read() or write() since a bus entered it)
  for (std::size_t b = 0; b < drivers_.size(); ++b) {
    if (drivers_[b].inSafeState()) {
      return "bus '" + config_.buses[b].name + "' (" + config_.buses[b].interface +
             "): " + drivers_[b].describeSafeState();
    }
  }
  return safeReasonName(safe_);
}

std::string CanExo::describeScaling() const {
  std::string s;
  for (std::size_t i = 0; i < n_; ++i) {
    s += "bus '" + bus_names_[map_[i].bus] +
         "': " + drivers_[map_[i].bus].describeScaling(map_[i].drive) + "\n";
  }
  return s;
}

}  // namespace hc::hal
