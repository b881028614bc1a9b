#include "exo.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <utility>

#include "hc/app/device_file.hpp"
#include "hc/app/text.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/hal/sdo_client.hpp"
#include "hc/hal/socketcan.hpp"
#include "hc/rt/clock.hpp"
#include "hc/rt/deadline_monitor.hpp"
#include "hc/rt/executor.hpp"
#include "hc/rt/histogram.hpp"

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

hal::DeviceConfig optionsDeviceConfig(const Options& o) {
  hal::DeviceConfig d;
  d.name = "hc-exo --iface " + o.iface;
  d.rate_hz = o.rate_hz;
  hal::DeviceBusConfig bus;
  bus.name = "bus";
  bus.interface = o.iface;
  bus.bitrate = o.bus_check ? static_cast<std::uint32_t>(o.bitrate) : 0;
  d.buses.push_back(bus);
  const std::vector<std::uint8_t> ids = runNodeIds(o);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    hal::DeviceJointConfig j;
    j.joint = "joint" + std::to_string(i);
    j.bus = bus.name;
    j.node_id = ids[i];
    j.gear_ratio = o.gear_ratio;                  // 0: the drive's (readDriveScaling)
    j.encoder_counts_per_rev = o.encoder_counts;  // 0: the drive's
    d.joints.push_back(j);
  }
  d.heartbeat_producer_ms = static_cast<std::uint16_t>(o.heartbeat_ms);
  d.heartbeat_timeout_ms = o.heartbeat_timeout_ms;
  d.max_feedback_age_periods = o.max_feedback_age_periods;
  d.master_node_id = o.master_node_id;
  d.master_heartbeat_ms = static_cast<std::uint16_t>(o.master_heartbeat_ms);
  d.consumer_timeout_ms = static_cast<std::uint16_t>(o.consumer_timeout_ms);
  d.comm_error_reaction = o.comm_error_reaction;
  return d;
}

Expected<std::vector<std::string>> readDriveScaling(hal::DeviceConfig& device,
                                                    hal::CanTransport& bus,
                                                    std::int64_t sdo_timeout_ns,
                                                    std::function<void()> pump,
                                                    std::function<std::int64_t()> now) {
  hal::SdoClientConfig sc;
  sc.timeout_ns = sdo_timeout_ns;
  hal::SdoClient sdo(bus, sc, std::move(pump), {}, std::move(now));
  std::vector<std::string> notes;
  for (hal::DeviceJointConfig& j : device.joints) {
    std::string note;
    struct Value {
      double* value;
      std::uint16_t index;
      const char* what;
      const char* option;
    };
    for (const Value& v :
         {Value{&j.gear_ratio, hal::canopen::kGearRatio, "gear ratio", "--gear-ratio"},
          Value{&j.encoder_counts_per_rev, hal::canopen::kEncoderResolution,
                "position encoder resolution", "--encoder-counts"}}) {
      if (*v.value > 0.0) continue;
      const std::string who = "node " + std::to_string(j.node_id) + " (" + j.joint +
                              "): reading its " + v.what + " " + hex4(v.index) + " (no " +
                              v.option + ")";
      auto num = sdo.readU32(j.node_id, v.index, 1);
      Expected<std::uint32_t> den = std::uint32_t{1};
      if (num) den = sdo.readU32(j.node_id, v.index, 2);
      if (!num || !den) {
        const Error& e = num ? den.error() : num.error();
        if (hal::isNoObjectAbort(sdo.lastAbort())) {
          return fail(StatusCode::kInvalidArgument,
                      who + ": the drive does not have it (" + e.message + "): give " + v.option);
        }
        return fail(e.withContext(who));
      }
      if (*num == 0 || *den == 0) {
        return fail(StatusCode::kInvalidArgument,
                    who + ": the drive reports " + std::to_string(*num) + "/" +
                        std::to_string(*den) + ", which is no scaling: give " + v.option);
      }
      *v.value = static_cast<double>(*num) / static_cast<double>(*den);
      note += std::string(note.empty() ? "" : "; ") + v.what + " read from the drive (" +
              hex4(v.index) + " = " + std::to_string(*num) + "/" + std::to_string(*den) + ", no " +
              v.option + ")";
    }
    notes.push_back(note);
  }
  return notes;
}

// the profile's fence: the driver never sends more than the amplitude, nor faster
// than 20 N*m/s
constexpr double kProfileTorqueRateNmS = 20.0;

Expected<hal::DeviceConfig> runDeviceConfig(const Options& o) {
  if (o.device_path.empty()) {
    hal::DeviceConfig d = optionsDeviceConfig(o);
    for (hal::DeviceJointConfig& j : d.joints) {
      j.torque_limit_nm = std::max(o.torque_nm, 0.01);
      j.torque_rate_nm_s = kProfileTorqueRateNmS;
    }
    return d;
  }
  auto d = app::loadDeviceFile(o.device_path);
  if (!d) return fail(d.error());
  if (o.wasGiven("--rate-hz")) d->rate_hz = o.rate_hz;
  for (hal::DeviceJointConfig& j : d->joints) {
    if (o.torque_nm > j.torque_limit_nm) {
      return fail(
          StatusCode::kInvalidArgument,
          app::strPrintf("option --torque-nm: %g N*m is above joint %s's torque_limit_nm "
                         "(%g N*m) in %s",
                         o.torque_nm, j.joint.c_str(), j.torque_limit_nm, o.device_path.c_str()));
    }
    j.torque_limit_nm = std::max(o.torque_nm, 0.01);
    j.torque_rate_nm_s = std::min(j.torque_rate_nm_s, kProfileTorqueRateNmS);
  }
  if (auto v = hal::validateDeviceConfig(*d); !v) {
    return fail(v.error().withContext(o.device_path));
  }
  return d;
}

namespace {

/// A joint's ranges while the loop ran (plain data: the cycle writes it).
struct Range {
  bool seen = false;
  double position_min = 0.0, position_max = 0.0;
  double velocity_min = 0.0, velocity_max = 0.0;
  double torque_max = 0.0;
  double age_max_ms = 0.0;
};

/// What the hook and the after-cycle callback share; sized at setup, plain data
/// in the cycle (no allocation, no lock).
struct ProfileRun {
  const Options* o = nullptr;
  hal::CanExo* exo = nullptr;
  std::size_t joints = 0;
  std::int64_t period_ns = 1'000'000;
  const std::atomic<bool>* signal = nullptr;  ///< SIGINT / SIGTERM
  std::atomic<bool> end{false};               ///< RunConfig::stop: the profile has ended
  bool started = false;
  std::int64_t enable_deadline_ns = 0;
  std::int64_t profile_start_ns = -1;
  std::int64_t enabled_after_cycles = -1;
  bool ended = false;
  RunEnd how = RunEnd::kCompleted;
  bool enable_timeout = false;
  std::int64_t end_ns = 0;
  std::array<hal::cia402::State, kMaxDrives> states_at_timeout{};
  std::array<Range, kMaxDrives> range{};
  std::uint64_t late_cycles = 0;

  const hal::JointState& joint(std::size_t i) const noexcept {
    return exo->driver(exo->jointBus(i)).joint(exo->jointDrive(i));
  }
  void finish(RunEnd e, std::int64_t t_ns) noexcept {
    ended = true;
    how = e;
    end_ns = t_ns;
    end.store(true, std::memory_order_relaxed);
  }
};

constexpr std::int64_t kEnableTimeoutNs = 2 * kNsPerS;

// The loop's hook: the torque sinusoid per joint once every drive is enabled,
// and the end of the profile (RT: noexcept, no allocation).
void profileHook(const coupling::CycleView& v, coupling::Command& c, void* user) noexcept {
  auto& p = *static_cast<ProfileRun*>(user);
  for (std::size_t i = 0; i < c.joints; ++i) c.torque_nm[i] = 0.0;
  if (!p.started) {
    p.started = true;
    p.enable_deadline_ns = v.wake_ns + kEnableTimeoutNs;
  }
  if (p.ended) return;
  if (v.safe) {  // the loop saw a fault in this cycle (or before): the gate zeroes anyway
    p.finish(RunEnd::kFault, v.wake_ns);
    return;
  }
  if (p.signal != nullptr && p.signal->load(std::memory_order_relaxed)) {
    p.finish(RunEnd::kInterrupted, v.wake_ns);
    return;
  }
  if (p.profile_start_ns < 0) {
    if (v.device->allEnabled()) {
      p.profile_start_ns = v.wake_ns;
      p.enabled_after_cycles = static_cast<std::int64_t>(v.index);
    } else {
      if (v.wake_ns > p.enable_deadline_ns) {
        for (std::size_t i = 0; i < p.joints; ++i) p.states_at_timeout[i] = p.joint(i).state;
        p.enable_timeout = true;
        p.finish(RunEnd::kFault, v.wake_ns);
      }
      return;
    }
  }
  const double t = static_cast<double>(v.wake_ns - p.profile_start_ns) * 1e-9;
  if (t >= p.o->duration_s) {
    p.finish(RunEnd::kCompleted, v.wake_ns);
    return;
  }
  for (std::size_t i = 0; i < c.joints; ++i) c.torque_nm[i] = profileTorque(*p.o, i, t);
}

// After each cycle: a fault the write phase saw ends the profile too; the ranges,
// the torque sent, the feedback age, late wake-ups (RT: noexcept, no allocation).
void afterCycle(const CycleInfo& info, const coupling::CouplingLoop& loop, void* user) noexcept {
  auto& p = *static_cast<ProfileRun*>(user);
  if (info.wake_latency_ns > p.period_ns) ++p.late_cycles;
  if (!p.ended && loop.inSafeState()) p.finish(RunEnd::kFault, info.wake_ns);
  const bool running = !p.ended || p.end_ns == info.wake_ns;  // the last cycle counts
  for (std::size_t i = 0; i < p.joints; ++i) {
    const hal::JointState& j = p.joint(i);
    Range& r = p.range[i];
    if (running && j.feedback_age_ns != hal::ExoDriver::kNoFeedback) {
      r.age_max_ms = std::max(r.age_max_ms, static_cast<double>(j.feedback_age_ns) * 1e-6);
    }
    r.torque_max = std::max(r.torque_max, std::abs(j.commanded_nm));
    if (j.tpdos == 0) continue;
    if (!r.seen) {
      r.seen = true;
      r.position_min = r.position_max = j.position_rad;
      r.velocity_min = r.velocity_max = j.velocity_rad_s;
    }
    r.position_min = std::min(r.position_min, j.position_rad);
    r.position_max = std::max(r.position_max, j.position_rad);
    r.velocity_min = std::min(r.velocity_min, j.velocity_rad_s);
    r.velocity_max = std::max(r.velocity_max, j.velocity_rad_s);
  }
}

Percentiles pct(const LatencyHistogram& h) {
  return {static_cast<double>(h.percentileNs(0.5)) * 1e-3,
          static_cast<double>(h.percentileNs(0.99)) * 1e-3, static_cast<double>(h.maxNs()) * 1e-3};
}

bool globalReason(hal::SafeReason r) {
  return r == hal::SafeReason::kNonFiniteCommand || r == hal::SafeReason::kBusOff ||
         r == hal::SafeReason::kRequested;
}

// The report's per-drive, per-bus and device-wide figures from the device (setup side).
void fillDevice(RunReport& r, const RunSetup& setup, hal::CanExo& exo, const ProfileRun* p) {
  r.drives.clear();
  r.buses.clear();
  r.bus = {};
  r.master_heartbeats = 0;
  hal::BusState worst = hal::BusState::kErrorActive;
  for (std::size_t b = 0; b < exo.busCount(); ++b) {
    const hal::CanTransport& t = exo.transport(b);
    RunBus rb;
    rb.name = exo.busName(b);
    rb.iface = setup.device.buses[b].interface;
    rb.state = hal::busStateName(t.state());
    rb.stats = t.stats();
    r.bus.rx_frames += rb.stats.rx_frames;
    r.bus.tx_frames += rb.stats.tx_frames;
    r.bus.rx_dropped += rb.stats.rx_dropped;
    r.bus.tx_no_buffer += rb.stats.tx_no_buffer;
    r.bus.tx_errors += rb.stats.tx_errors;
    r.bus.error_frames += rb.stats.error_frames;
    r.bus.bus_off_events += rb.stats.bus_off_events;
    if (static_cast<int>(t.state()) > static_cast<int>(worst)) worst = t.state();
    r.buses.push_back(rb);
    r.master_heartbeats += exo.driver(b).masterHeartbeats();
  }
  r.bus_state = hal::busStateName(worst);
  const bool fault = r.ended == RunEnd::kFault || r.ended == RunEnd::kBootFailed;
  for (std::size_t i = 0; i < exo.jointCount(); ++i) {
    const std::size_t b = exo.jointBus(i), k = exo.jointDrive(i);
    const hal::ExoDriver& drv = exo.driver(b);
    const hal::JointState& j = drv.joint(k);
    RunDrive d;
    d.node_id = setup.device.joints[i].node_id;
    d.joint = std::string(exo.jointName(i));
    d.bus = exo.busName(b);
    d.state = hal::cia402::stateName(j.state);
    d.nmt = hal::canopen::nmtStateName(j.nmt);
    d.tpdos = j.tpdos;
    d.missed_pdos = j.missed_pdos;
    d.emcys = j.emcys;
    d.last_emcy_code = j.last_emcy_code;
    d.identity = drv.identity(k);
    d.scaling = drv.describeScaling(k);
    if (i < setup.scaling_notes.size() && !setup.scaling_notes[i].empty()) {
      d.scaling += "; " + setup.scaling_notes[i];
    }
    if (p != nullptr) {
      const Range& g = p->range[i];
      d.seen = g.seen;
      d.position_min_rad = g.position_min;
      d.position_max_rad = g.position_max;
      d.velocity_min_rad_s = g.velocity_min;
      d.velocity_max_rad_s = g.velocity_max;
      d.torque_max_nm = g.torque_max;
      d.feedback_age_max_ms = g.age_max_ms;
    }
    // the drive that caused the device's safe state (not a device-wide cause)
    if (fault && drv.inSafeState() && !globalReason(drv.safeReason()) && exo.safeBus() == b &&
        drv.safeDrive() == k) {
      d.faults.push_back(drv.describeSafeState());
    }
    if (j.emcys > 0 && j.last_emcy_code != 0) {
      d.faults.push_back("EMCY " + hex4(j.last_emcy_code) + " (" +
                         hal::canopen::emcyClassName(j.last_emcy_code) + "), " +
                         std::to_string(j.emcys) + " EMCY frame(s)");
    }
    if (j.state == hal::cia402::State::kFault) d.faults.push_back("CiA 402 fault at the end");
    r.drives.push_back(d);
  }
}

// The run's header fields from the options and the device.
RunReport reportHeader(const Options& o, const hal::DeviceConfig* device) {
  RunReport r;
  r.device_file = o.device_path;
  r.duration_s = o.duration_s;
  r.torque_nm = o.torque_nm;
  r.frequency_hz = o.frequency_hz;
  r.rate_hz = device ? device->rate_hz : o.rate_hz;
  // no device yet (a device file that did not load names none)
  const hal::DeviceConfig fallback =
      o.device_path.empty() ? optionsDeviceConfig(o) : hal::DeviceConfig{};
  const hal::DeviceConfig& d = device ? *device : fallback;
  r.device = d.name;
  for (const hal::DeviceBusConfig& b : d.buses) {
    r.iface += (r.iface.empty() ? "" : ",") + b.interface;
  }
  r.max_feedback_age_periods = d.max_feedback_age_periods;
  r.max_feedback_age_ms = static_cast<double>(d.max_feedback_age_periods) * 1e3 / r.rate_hz;
  r.drives_watch_master = d.master_heartbeat_ms > 0;
  r.master_node_id = d.master_node_id;
  r.master_heartbeat_ms = d.master_heartbeat_ms;
  r.consumer_timeout_ms = d.consumer_timeout_ms;
  r.comm_error_reaction = hal::canopen::commErrorReactionName(d.comm_error_reaction);
  for (const hal::DeviceJointConfig& j : d.joints) {  // as configured, until the device says
    RunDrive rd;
    rd.node_id = j.node_id;
    rd.joint = j.joint;
    rd.bus = j.bus;
    r.drives.push_back(rd);
  }
  return r;
}

RunReport bootFailed(RunReport r, const std::string& message) {
  r.ended = RunEnd::kBootFailed;
  r.message = message;
  return r;
}

}  // namespace

RunReport run(const Options& o, const RunSetup& setup, app::OpenedDevice& device,
              const std::atomic<bool>& stop, const coupling::LoopClock& clock) {
  RunReport r = reportHeader(o, &setup.device);
  hal::CanExo& exo = device.exo();
  r.max_feedback_age_ms = static_cast<double>(exo.driver(0).maxFeedbackAgeNs()) * 1e-6;
  if (auto b = device.boot(); !b) {
    r = bootFailed(r, b.error().message);
    fillDevice(r, setup, exo, nullptr);
    return r;
  }
  hal::HapticDevice& dev = device.device();
  // the loop: read -> hook (the profile) -> write, under the deadline monitor
  auto p = std::make_unique<ProfileRun>();
  p->o = &o;
  p->exo = &exo;
  p->joints = dev.jointCount();
  p->period_ns = std::llround(1e9 / setup.device.rate_hz);
  p->signal = &stop;
  coupling::CouplingConfig lc;
  lc.rate_hz = setup.device.rate_hz;
  lc.hard_limit_periods = o.hard_limit_periods;
  lc.max_consecutive_overruns = o.max_consecutive_overruns;
  lc.hook = &profileHook;
  lc.hook_user = p.get();
  lc.clock = clock;
  auto loop = coupling::CouplingLoop::createDeviceLoop(dev, lc);
  if (!loop) {
    r = bootFailed(r, loop.error().message);
    fillDevice(r, setup, exo, nullptr);
    return r;
  }
  // the drives step through the CiA 402 sequence over the loop's first cycles
  if (const Status e = dev.requestEnable(clock.now()); !e.isOk()) {
    r = bootFailed(r, std::string("enable refused after boot: ") + e.what());
    fillDevice(r, setup, exo, nullptr);
    return r;
  }
  coupling::CouplingLoop& l = **loop;
  coupling::RunConfig rc;
  rc.stop = &p->end;
  rc.after_cycle = &afterCycle;
  rc.after_cycle_user = p.get();
  // after the end: the safe command (quick stop, then disable voltage) long enough
  // for every drive to reach switch on disabled (a drive's quick stop takes tens
  // of ms, its TPDO saying so one more cycle)
  rc.shutdown_cycles = static_cast<std::uint32_t>(std::max(50.0, 0.3 * setup.device.rate_hz));
  auto ran = l.run(rc);
  if (!ran) {  // refused before any cycle (the configuration)
    dev.requestSafeState(clock.now());
    r = bootFailed(r, ran.error().message);
    fillDevice(r, setup, exo, p.get());
    return r;
  }

  // ---- the report (setup side) ----
  r.cycles = l.state().cycles;
  r.late_cycles = p->late_cycles;
  r.missed_cycles = l.executorStats().missed_cycles;
  r.enabled_after_cycles = p->enabled_after_cycles;
  r.ended = p->ended ? p->how : RunEnd::kFault;  // (the loop only returns after an end)
  if (p->profile_start_ns >= 0) {
    r.elapsed_s = static_cast<double>(p->end_ns - p->profile_start_ns) * 1e-9;
  }
  LoopFigures& f = r.loop;
  const ExecutorStats& xs = l.executorStats();
  const DeadlineMonitorData& md = l.monitor();
  f.overruns = xs.overruns;
  f.monitor_requests = l.state().monitor_requests;
  f.safe_cycles = l.state().safe_cycles;
  f.budget_us = static_cast<double>(l.monitorModel().cycleBudgetNs()) * 1e-3;
  f.hard_limit_us = static_cast<double>(l.monitorModel().hardLimitNs()) * 1e-3;
  f.max_consecutive_overruns = l.monitorModel().maxConsecutiveOverruns();
  f.wake_us = pct(xs.wake_latency);
  f.cycle_us = pct(md.cycle_hist);
  f.read_us = pct(md.phase_hist[coupling::kPhaseRead]);
  f.hook_us = pct(md.phase_hist[coupling::kPhaseHook]);
  f.write_us = pct(md.phase_hist[coupling::kPhaseWrite]);
  f.fault = coupling::loopFaultName(ran->fault_at_end);
  f.fault_description = ran->fault_description;
  if (ran->fault_at_end != coupling::LoopFault::kNone) {
    const auto log = l.faultLog();
    f.fault_log.assign(log.begin(), log.end());
  }
  if (r.ended == RunEnd::kFault) {
    if (p->enable_timeout) {
      r.reason = "enable_timeout";
      std::string who;
      for (std::size_t i = 0; i < p->joints; ++i) {
        if (p->states_at_timeout[i] != hal::cia402::State::kOperationEnabled) {
          who += (who.empty() ? "" : ", ") + std::string("node ") +
                 std::to_string(setup.device.joints[i].node_id) + " in " +
                 hal::cia402::stateName(p->states_at_timeout[i]);
        }
      }
      r.message = "the drives did not reach operation enabled within 2 s: " + who;
    } else if (ran->fault_at_end == coupling::LoopFault::kDeviceSafeState) {
      r.reason = hal::safeReasonName(exo.safeReason());
      r.message = exo.describeSafeState();
    } else {
      r.reason = f.fault;
      r.message = f.fault_description;
    }
  } else if (r.ended == RunEnd::kCompleted) {
    r.message = "the profile ran " + std::to_string(o.duration_s) + " s; drives disabled";
  } else if (r.ended == RunEnd::kInterrupted) {
    r.message = "stopped by a signal; drives quick-stopped and disabled";
  }
  fillDevice(r, setup, exo, p.get());
  return r;
}

RunReport runCommand(const Options& o, const std::atomic<bool>& stop) {
  auto device = runDeviceConfig(o);
  if (!device) return bootFailed(reportHeader(o, nullptr), device.error().message);
  RunSetup setup;
  setup.device = std::move(*device);
  const bool from_drive = std::any_of(
      setup.device.joints.begin(), setup.device.joints.end(), [](const hal::DeviceJointConfig& j) {
        return !(j.gear_ratio > 0.0) || !(j.encoder_counts_per_rev > 0.0);
      });
  if (from_drive) {  // the bus options left the scaling to the drives: ask them first
    hal::SocketCanConfig sc;
    sc.interface = setup.device.buses[0].interface;
    auto sock = hal::SocketCanTransport::open(sc);
    if (!sock) return bootFailed(reportHeader(o, &setup.device), sock.error().message);
    auto notes =
        readDriveScaling(setup.device, **sock, static_cast<std::int64_t>(o.sdo_timeout_ms * 1e6));
    if (!notes) return bootFailed(reportHeader(o, &setup.device), notes.error().message);
    setup.scaling_notes = std::move(*notes);
  }
  if (auto v = hal::validateDeviceConfig(setup.device); !v) {
    return bootFailed(reportHeader(o, &setup.device), v.error().message);
  }
  app::DeviceOpenOptions oo;
  oo.can.sdo_timeout_ns = static_cast<std::int64_t>(o.sdo_timeout_ms * 1e6);
  auto opened = app::OpenedDevice::open(setup.device, oo);
  if (!opened) return bootFailed(reportHeader(o, &setup.device), opened.error().message);
  return run(o, setup, **opened, stop);
}

}  // namespace hc::exo
