#include "exo.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/hal/sdo_client.hpp"
#include "hc/rt/clock.hpp"

namespace hc::exo {

namespace {

using hal::canopen::NmtState;

std::string hex4(std::uint16_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%04X", v);
  return b;
}

}  // namespace

// ---- scan ------------------------------------------------------------------------

Expected<ScanReport> scan(const Options& o, hal::CanTransport& bus) {
  ScanReport r;
  r.iface = o.iface;
  r.listen_s = o.listen_s;
  std::array<std::optional<NmtState>, 128> heard{};
  auto note = [&](const hal::CanFrame& f) {
    if (const auto h = hal::canopen::parseHeartbeat(f)) heard[h->node] = h->state;
  };
  // 1. listen only: a scan changes no state
  const std::int64_t end = monotonicNs() + static_cast<std::int64_t>(o.listen_s * 1e9);
  std::array<hal::CanFrame, 32> batch;
  while (monotonicNs() < end) {
    const std::size_t got = bus.receive(batch);
    for (std::size_t k = 0; k < got; ++k) note(batch[k]);
    if (got == 0) sleepUntilNs(monotonicNs() + 1'000'000);
  }
  if (bus.state() == hal::BusState::kBusOff) {
    return fail(StatusCode::kUnavailable, "scan: the CAN controller is bus-off");
  }
  std::vector<std::uint8_t> nodes = o.node_ids;
  if (nodes.empty()) {
    for (std::size_t n = 1; n < heard.size(); ++n) {
      if (heard[n]) nodes.push_back(static_cast<std::uint8_t>(n));
    }
  }
  std::sort(nodes.begin(), nodes.end());
  // 2. SDO reads (0x1000, 0x1018:1..4, 0x6041) of each node
  hal::SdoClientConfig sc;
  sc.timeout_ns = static_cast<std::int64_t>(o.sdo_timeout_ms * 1e6);
  hal::SdoClient sdo(bus, sc, {}, note);
  for (std::uint8_t id : nodes) {
    ScanDrive d;
    d.node_id = id;
    auto failed = [&](const Error& e) {
      if (d.error.empty()) d.error = e.message;
    };
    if (auto t = sdo.readU32(id, hal::canopen::kDeviceType, 0)) {
      d.device_type = *t;
      d.cia402 = (*t & 0xFFFF) == (hal::canopen::kDeviceTypeCia402Servo & 0xFFFF);
      std::uint32_t* fields[4] = {&d.vendor, &d.product, &d.revision, &d.serial};
      for (std::uint8_t s = 1; s <= 4; ++s) {
        if (auto v = sdo.readU32(id, hal::canopen::kIdentity, s)) {
          *fields[s - 1] = *v;
        } else if (s == 1) {
          failed(v.error());  // the vendor id is mandatory; the others are optional
        }
      }
      if (d.cia402) {
        if (auto sw = sdo.readU32(id, hal::canopen::kStatusword, 0)) {
          d.statusword = static_cast<std::uint16_t>(*sw);
          d.state = hal::cia402::stateName(hal::cia402::decodeStatusword(*d.statusword));
        } else {
          failed(sw.error());
        }
      }
    } else {
      failed(t.error());
    }
    r.drives.push_back(d);
  }
  // heartbeats seen during the SDO reads count too
  for (ScanDrive& d : r.drives) {
    if (heard[d.node_id]) {
      d.heard = true;
      d.nmt = hal::canopen::nmtStateName(*heard[d.node_id]);
    }
  }
  return r;
}

int exitCode(const ScanReport& r) {
  if (r.drives.empty()) return 1;
  for (const ScanDrive& d : r.drives) {
    if (!d.error.empty() || !d.heard) return 1;
  }
  return 0;
}

// ---- run -------------------------------------------------------------------------

const char* runEndName(RunEnd e) noexcept {
  switch (e) {
    case RunEnd::kCompleted:
      return "completed";
    case RunEnd::kInterrupted:
      return "interrupted";
    case RunEnd::kFault:
      return "fault";
    case RunEnd::kBootFailed:
      return "boot_failed";
  }
  return "unknown";
}

double profileTorque(const Options& o, std::size_t i, double t_s) noexcept {
  return o.torque_nm * std::sin(2.0 * std::numbers::pi * o.frequency_hz * t_s +
                                0.5 * std::numbers::pi * static_cast<double>(i));
}

int exitCode(const RunReport& r) {
  return r.ended == RunEnd::kCompleted || r.ended == RunEnd::kInterrupted ? 0 : 1;
}

namespace {

void fillDrives(RunReport& r, const hal::ExoDriver& drv, const std::vector<RunDrive>& ranges) {
  r.drives = ranges;
  for (std::size_t i = 0; i < drv.driveCount(); ++i) {
    const hal::JointState& j = drv.joint(i);
    RunDrive& d = r.drives[i];
    d.state = hal::cia402::stateName(j.state);
    d.nmt = hal::canopen::nmtStateName(j.nmt);
    d.tpdos = j.tpdos;
    d.missed_pdos = j.missed_pdos;
    d.emcys = j.emcys;
    d.last_emcy_code = j.last_emcy_code;
    d.identity = drv.identity(i);
    d.scaling = drv.describeScaling(i);
    const bool global = drv.safeReason() == hal::SafeReason::kNonFiniteCommand ||
                        drv.safeReason() == hal::SafeReason::kBusOff ||
                        drv.safeReason() == hal::SafeReason::kRequested;
    if (r.ended == RunEnd::kFault && !global && drv.safeDrive() == i) {
      d.faults.push_back(drv.describeSafeState());
    }
    if (j.emcys > 0 && j.last_emcy_code != 0) {
      d.faults.push_back("EMCY " + hex4(j.last_emcy_code) + " (" +
                         hal::canopen::emcyClassName(j.last_emcy_code) + "), " +
                         std::to_string(j.emcys) + " EMCY frame(s)");
    }
    if (j.state == hal::cia402::State::kFault) d.faults.push_back("CiA 402 fault at the end");
  }
}

}  // namespace

RunReport run(const Options& o, hal::CanTransport& bus, const std::atomic<bool>& stop) {
  RunReport r;
  r.iface = o.iface;
  r.rate_hz = o.rate_hz;
  r.duration_s = o.duration_s;
  r.torque_nm = o.torque_nm;
  r.frequency_hz = o.frequency_hz;
  const std::vector<std::uint8_t> ids = runNodeIds(o);
  hal::ExoDriverConfig c;
  std::vector<RunDrive> ranges;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    hal::DriveConfig d;
    d.node_id = ids[i];
    d.joint = "joint" + std::to_string(i);
    // the driver's limits as a second fence around the profile
    d.torque_limit_nm = std::max(o.torque_nm, 0.01);
    d.torque_rate_nm_s = 20.0;
    // the scaling: the given values checked against the drive, else the drive's
    d.gear_source = o.gear_ratio > 0.0 ? hal::DriveValue::kConfigured : hal::DriveValue::kFromDrive;
    if (o.gear_ratio > 0.0) d.scaling.gear_ratio = o.gear_ratio;
    d.encoder_source =
        o.encoder_counts > 0.0 ? hal::DriveValue::kConfigured : hal::DriveValue::kFromDrive;
    if (o.encoder_counts > 0.0) d.scaling.counts_per_rev = o.encoder_counts;
    c.drives.push_back(d);
    RunDrive rd;
    rd.node_id = ids[i];
    rd.joint = d.joint;
    ranges.push_back(rd);
  }
  r.drives = ranges;
  c.cycle_hz = o.rate_hz;
  c.bitrate = static_cast<std::uint32_t>(o.bitrate);
  c.check_bus_load = o.bus_check;
  c.heartbeat_producer_ms = static_cast<std::uint16_t>(o.heartbeat_ms);
  c.heartbeat_timeout_ms = o.heartbeat_timeout_ms;
  c.max_feedback_age_periods = o.max_feedback_age_periods;
  r.max_feedback_age_periods = o.max_feedback_age_periods;
  c.master_node_id = o.master_node_id;
  c.master_heartbeat_ms = static_cast<std::uint16_t>(o.master_heartbeat_ms);
  c.consumer_timeout_ms = static_cast<std::uint16_t>(o.consumer_timeout_ms);
  c.comm_error_reaction = o.comm_error_reaction;
  r.drives_watch_master = o.master_heartbeat_ms > 0;
  r.master_node_id = o.master_node_id;
  r.master_heartbeat_ms = o.master_heartbeat_ms;
  r.consumer_timeout_ms = o.consumer_timeout_ms;
  r.comm_error_reaction = hal::canopen::commErrorReactionName(o.comm_error_reaction);
  c.sdo_timeout_ns = static_cast<std::int64_t>(o.sdo_timeout_ms * 1e6);
  auto created = hal::ExoDriver::create(c);
  if (!created) {
    r.ended = RunEnd::kBootFailed;
    r.message = created.error().message;
    return r;
  }
  hal::ExoDriver& drv = *created;
  r.max_feedback_age_ms = static_cast<double>(drv.maxFeedbackAgeNs()) * 1e-6;
  if (auto b = drv.boot(bus); !b) {
    r.ended = RunEnd::kBootFailed;
    r.message = b.error().message;
    fillDrives(r, drv, ranges);
    return r;
  }

  const std::int64_t period = std::llround(1e9 / o.rate_hz);
  const std::size_t n = drv.driveCount();
  std::array<double, kMaxDrives> tau{};
  const std::span<const double> torques(tau.data(), n);
  std::int64_t next = monotonicNs();
  const std::int64_t enable_deadline = next + 2 * kNsPerS;
  std::int64_t profile_start = -1;
  bool ended = false;
  (void)drv.requestEnable(next);

  // one cycle: wait for the release, receive, track the ranges, send
  auto tick = [&](bool torque_on) {
    sleepUntilNs(next);
    const std::int64_t now = monotonicNs();
    if (now - next > period) ++r.late_cycles;
    drv.receive(bus, now);
    for (std::size_t i = 0; i < n; ++i) {
      const hal::JointState& j = drv.joint(i);
      RunDrive& d = ranges[i];
      if (torque_on && j.feedback_age_ns != hal::ExoDriver::kNoFeedback) {
        d.feedback_age_max_ms =
            std::max(d.feedback_age_max_ms, static_cast<double>(j.feedback_age_ns) * 1e-6);
      }
      if (j.tpdos == 0) continue;
      if (!d.seen) {
        d.seen = true;
        d.position_min_rad = d.position_max_rad = j.position_rad;
        d.velocity_min_rad_s = d.velocity_max_rad_s = j.velocity_rad_s;
      }
      d.position_min_rad = std::min(d.position_min_rad, j.position_rad);
      d.position_max_rad = std::max(d.position_max_rad, j.position_rad);
      d.velocity_min_rad_s = std::min(d.velocity_min_rad_s, j.velocity_rad_s);
      d.velocity_max_rad_s = std::max(d.velocity_max_rad_s, j.velocity_rad_s);
    }
    if (torque_on && !ended) {
      if (drv.inSafeState()) {
        r.ended = RunEnd::kFault;
        ended = true;
      } else if (stop.load(std::memory_order_relaxed)) {
        r.ended = RunEnd::kInterrupted;
        ended = true;
        drv.requestSafeState(hal::SafeReason::kRequested, now);  // quick stop this cycle
      } else if (profile_start < 0 && drv.allEnabled()) {
        profile_start = now;
        r.enabled_after_cycles = static_cast<std::int64_t>(drv.cycles());
      } else if (profile_start < 0 && now > enable_deadline) {
        r.ended = RunEnd::kFault;
        ended = true;
        std::string who;
        for (std::size_t i = 0; i < n; ++i) {
          if (drv.joint(i).state != hal::cia402::State::kOperationEnabled) {
            who += (who.empty() ? "" : ", ") + std::string("node ") +
                   std::to_string(drv.drive(i).node_id) + " in " +
                   hal::cia402::stateName(drv.joint(i).state);
          }
        }
        r.message = "the drives did not reach operation enabled within 2 s: " + who;
        drv.requestSafeState(hal::SafeReason::kRequested, now);
      } else if (profile_start >= 0 &&
                 static_cast<double>(now - profile_start) * 1e-9 >= o.duration_s) {
        r.ended = RunEnd::kCompleted;
        ended = true;
        r.elapsed_s = static_cast<double>(now - profile_start) * 1e-9;
        drv.requestDisable();
      }
    }
    const double t = profile_start >= 0 ? static_cast<double>(now - profile_start) * 1e-9 : 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      tau[i] = torque_on && !ended && profile_start >= 0 ? profileTorque(o, i, t) : 0.0;
    }
    (void)drv.send(bus, torques, now);
    for (std::size_t i = 0; i < n; ++i) {
      ranges[i].torque_max_nm =
          std::max(ranges[i].torque_max_nm, std::abs(drv.joint(i).commanded_nm));
    }
    next += period;
    if (now - next > period) {  // a stall: skip the missed releases, keep the grid
      const std::int64_t missed = (now - next) / period;
      r.missed_cycles += static_cast<std::uint64_t>(missed);
      next += missed * period;
    }
    return now;
  };

  std::int64_t now = next;
  while (!ended) now = tick(true);
  if (r.ended == RunEnd::kFault && r.message.empty()) {
    r.reason = hal::safeReasonName(drv.safeReason());
    r.message = drv.describeSafeState();
  } else if (r.ended == RunEnd::kFault) {
    r.reason = "enable_timeout";
  }
  if (r.ended != RunEnd::kCompleted && profile_start >= 0) {
    r.elapsed_s = static_cast<double>(now - profile_start) * 1e-9;
  }
  // disable: torque 0 with quick stop / disable voltage until every drive has left
  // operation (or is silent), at least 10 cycles, at most ~0.5 s
  const auto max_cycles = static_cast<long>(std::max(20.0, 0.5 * o.rate_hz));
  for (long k = 0; k < max_cycles; ++k) {
    now = tick(false);
    if (k < 10) continue;
    bool settled = true;
    for (std::size_t i = 0; i < n; ++i) {
      const hal::JointState& j = drv.joint(i);
      const bool silent = now - j.last_tpdo_ns > 100 * kNsPerMs;
      settled = settled && (silent || j.state == hal::cia402::State::kSwitchOnDisabled ||
                            j.state == hal::cia402::State::kFault ||
                            j.state == hal::cia402::State::kReadyToSwitchOn);
    }
    if (settled) break;
  }
  r.cycles = drv.cycles();
  r.master_heartbeats = drv.masterHeartbeats();
  r.bus = bus.stats();
  r.bus_state = hal::busStateName(bus.state());
  if (r.ended == RunEnd::kCompleted) {
    r.message = "the profile ran " + std::to_string(o.duration_s) + " s; drives disabled";
  } else if (r.ended == RunEnd::kInterrupted) {
    r.message = "stopped by a signal; drives quick-stopped and disabled";
  }
  fillDrives(r, drv, ranges);
  return r;
}

}  // namespace hc::exo
