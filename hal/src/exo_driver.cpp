#include "hc/hal/exo_driver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "hc/hal/bus_load.hpp"
#include "hc/hal/sdo_client.hpp"
#include "hc/rt/clock.hpp"

namespace hc::hal {

using namespace canopen;

const char* driveValueName(DriveValue v) noexcept {
  switch (v) {
    case DriveValue::kConfigured:
      return "configured";
    case DriveValue::kFromDrive:
      return "from_drive";
  }
  return "unknown";
}

const char* safeReasonName(SafeReason r) noexcept {
  switch (r) {
    case SafeReason::kNone:
      return "none";
    case SafeReason::kHeartbeatLost:
      return "heartbeat_lost";
    case SafeReason::kEmergency:
      return "emergency";
    case SafeReason::kBusOff:
      return "bus_off";
    case SafeReason::kNonFiniteCommand:
      return "non_finite_command";
    case SafeReason::kDriveFault:
      return "drive_fault";
    case SafeReason::kRequested:
      return "requested";
    case SafeReason::kNotBooted:
      return "not_booted";
    case SafeReason::kDriveDroppedOut:
      return "drive_dropped_out";
    case SafeReason::kStaleFeedback:
      return "stale_feedback";
  }
  return "unknown";
}

Expected<ExoDriver> ExoDriver::create(const ExoDriverConfig& c) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "exo driver: " + m);
  };
  if (c.drives.empty() || c.drives.size() > kMaxDrives) {
    return bad(std::to_string(c.drives.size()) +
               " drives, need 1 to kMaxDrives = " + std::to_string(kMaxDrives));
  }
  if (!(c.cycle_hz > 0.0) || c.cycle_hz > 10000.0) return bad("cycle_hz must be in (0, 10000]");
  if (c.heartbeat_producer_ms == 0) return bad("heartbeat_producer_ms must be > 0");
  if (!(c.heartbeat_timeout_ms > 1.5 * c.heartbeat_producer_ms)) {
    return bad("heartbeat_timeout_ms must exceed 1.5 x heartbeat_producer_ms");
  }
  if (c.max_feedback_age_periods < 1 || c.max_feedback_age_periods > 100000) {
    return bad("max_feedback_age_periods is " + std::to_string(c.max_feedback_age_periods) +
               ", must be 1..100000 (cycle periods a drive's TPDOs may be late before the safe "
               "state; 3 tolerates three late cycles in a row)");
  }
  const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / c.cycle_hz));
  if (!validNodeId(c.master_node_id)) {
    return bad("master_node_id is " + std::to_string(c.master_node_id) +
               ", must be 1..127 (the master's heartbeat is 0x700 + it)");
  }
  if (c.master_heartbeat_ms > 0) {
    const std::int64_t hb_ns = std::int64_t{c.master_heartbeat_ms} * 1'000'000;
    if (hb_ns < period_ns) {
      return bad("master_heartbeat_ms is " + std::to_string(c.master_heartbeat_ms) +
                 " ms, shorter than the cycle period (" + std::to_string(period_ns / 1000) +
                 " us): the heartbeat leaves with a cycle");
    }
    const std::int64_t min_consumer_ns = std::max(2 * hb_ns, hb_ns + 2 * period_ns);
    if (std::int64_t{c.consumer_timeout_ms} * 1'000'000 < min_consumer_ns) {
      return bad("consumer_timeout_ms is " + std::to_string(c.consumer_timeout_ms) +
                 " ms, must be at least " +
                 std::to_string((min_consumer_ns + 999'999) / 1'000'000) +
                 " ms (2 x master_heartbeat_ms and master_heartbeat_ms + 2 cycle periods: a "
                 "late cycle must not stop the drives)");
    }
    const auto r = static_cast<std::int16_t>(c.comm_error_reaction);
    if (r < 0 || r > 3) {
      return bad("comm_error_reaction " + std::to_string(r) +
                 " is none of no_action (0), fault_signal (1), disable_voltage (2), "
                 "quick_stop (3)");
    }
  }
  ExoDriver d;
  d.cfg_ = c;
  d.n_ = c.drives.size();
  d.period_ns_ = period_ns;
  d.master_hb_period_ns_ = std::int64_t{c.master_heartbeat_ms} * 1'000'000;
  d.hb_timeout_ns_ = static_cast<std::int64_t>(c.heartbeat_timeout_ms * 1e6);
  d.max_age_ns_ = static_cast<std::int64_t>(c.max_feedback_age_periods) * d.period_ns_;
  for (std::size_t i = 0; i < d.n_; ++i) {
    const DriveConfig& dc = c.drives[i];
    const std::string who =
        "drive " + std::to_string(i) + " (node " + std::to_string(dc.node_id) + ")";
    if (!validNodeId(dc.node_id)) return bad(who + ": node id must be 1..127");
    if (dc.node_id == c.master_node_id) {
      return bad(who + ": node id is the master's (master_node_id " +
                 std::to_string(c.master_node_id) + "): their heartbeats would collide");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (c.drives[j].node_id == dc.node_id) return bad(who + ": node id used twice");
    }
    if (!(dc.torque_limit_nm > 0.0) || !std::isfinite(dc.torque_limit_nm)) {
      return bad(who + ": torque_limit_nm must be finite and > 0");
    }
    if (!(dc.torque_rate_nm_s > 0.0) || !std::isfinite(dc.torque_rate_nm_s)) {
      return bad(who + ": torque_rate_nm_s must be finite and > 0");
    }
    const cia402::Scaling& s = dc.scaling;
    if (!(s.counts_per_rev > 0) || !(s.gear_ratio > 0) || !(s.rated_torque_mnm > 0) ||
        !(s.velocity_counts_per_s > 0) || !std::isfinite(s.counts_per_rev) ||
        !std::isfinite(s.gear_ratio) || !std::isfinite(s.rated_torque_mnm) ||
        !std::isfinite(s.velocity_counts_per_s)) {
      return bad(who + ": scaling factors must be finite and > 0");
    }
    if (s.direction != 1 && s.direction != -1) {
      return bad(who + ": scaling direction is " + std::to_string(s.direction) +
                 ", must be +1 or -1");
    }
    if (!std::isfinite(s.zero_offset_rad)) return bad(who + ": scaling zero offset not finite");
    d.rpdo_[i] = defaultRpdo1(dc.node_id);
    d.tpdo1_[i] = defaultTpdo1(dc.node_id);
    d.tpdo2_[i] = defaultTpdo2(dc.node_id);
    for (std::uint16_t obj : {kControlword, kTargetTorque, kStatusword, kPositionActual,
                              kVelocityActual, kTorqueActual}) {
      (void)d.image_[i].declare(obj, 0);  // 6 < kMaxObjects
    }
  }
  if (c.check_bus_load) {
    BusConfig bc;
    bc.drives = d.n_;
    bc.first_node_id = 1;  // the frame lengths do not depend on the ids
    bc.rate_hz = c.cycle_hz;
    bc.bitrate = c.bitrate;
    bc.heartbeat_period_s = c.heartbeat_producer_ms * 1e-3;
    bc.max_load = c.max_bus_load;
    auto load = checkBusLoad(bc);
    if (!load) return fail(load.error().withContext("exo driver"));
    d.bus_load_worst_ = load->load.worst;
    if (c.master_heartbeat_ms > 0) {
      // the master's heartbeat: one classic 1-byte frame per period, averaged
      // like the drives' (the budget of bus_load.hpp has no term for it)
      FrameFormat hb;
      hb.bytes = 1;
      const FrameTime t = frameTime(frameBits(hb), false, c.bitrate, 0);
      d.master_hb_load_ = t.worst_s / (c.master_heartbeat_ms * 1e-3);
      d.bus_load_worst_ += d.master_hb_load_;
      if (d.bus_load_worst_ > c.max_bus_load) {
        char b[256];
        std::snprintf(b, sizeof b,
                      "exo driver: bus load %.1f %% (worst case) > %.0f %% with the master's "
                      "heartbeat (%.2f %%, every %u ms; %.1f %% without it): a longer "
                      "master_heartbeat_ms, or see hc-busload for what fits",
                      100.0 * d.bus_load_worst_, 100.0 * c.max_bus_load, 100.0 * d.master_hb_load_,
                      c.master_heartbeat_ms, 100.0 * load->load.worst);
        return fail(StatusCode::kCapacityExceeded, b);
      }
    }
  }
  d.safe_ = SafeReason::kNotBooted;
  return d;
}

namespace {

std::string nodeName(const DriveConfig& d) {
  return "node " + std::to_string(d.node_id) + (d.joint.empty() ? "" : " (" + d.joint + ")");
}

// The CiA 301 remap procedure for one PDO: invalidate, clear the mapping,
// write the entries, set the count, then the COB-ID valid.
Expected<void> mapPdo(SdoClient& sdo, std::uint8_t node, std::uint16_t comm, std::uint16_t map,
                      const PdoMapping& m, std::uint8_t transmission) {
  if (auto r = sdo.writeU32(node, comm, 1, 0x80000000u | m.cob_id); !r) return r;
  if (auto r = sdo.writeU8(node, comm, 2, transmission); !r) return r;
  if (auto r = sdo.writeU8(node, map, 0, 0); !r) return r;
  std::uint8_t k = 1;
  for (const PdoEntry& e : m.entries) {
    if (auto r = sdo.writeU32(node, map, k++, e.mappingValue()); !r) return r;
  }
  if (auto r = sdo.writeU8(node, map, 0, static_cast<std::uint8_t>(m.entries.size())); !r) return r;
  return sdo.writeU32(node, comm, 1, m.cob_id);
}

}  // namespace

Expected<void> ExoDriver::boot(CanTransport& bus, std::function<void()> pump,
                               std::function<std::int64_t()> now) {
  if (!now) now = [] { return monotonicNs(); };
  booted_ = false;
  // every frame seen during boot: heartbeats matter
  auto seen = [&](const CanFrame& f) {
    if (const auto h = parseHeartbeat(f)) {
      for (std::size_t i = 0; i < n_; ++i) {
        if (cfg_.drives[i].node_id == h->node) {
          joints_[i].nmt = h->state;
          joints_[i].last_heartbeat_ns = now();
        }
      }
    }
  };
  auto drain = [&] {
    std::array<CanFrame, 32> batch;
    for (int k = 0; k < 64; ++k) {
      const std::size_t got = bus.receive(batch);
      for (std::size_t i = 0; i < got; ++i) seen(batch[i]);
      if (got < batch.size()) break;
    }
  };
  auto waitFor = [&](NmtState want, const char* what) -> Expected<void> {
    const std::int64_t deadline = now() + cfg_.boot_timeout_ns;
    while (true) {
      if (pump) pump();
      drain();
      bool all = true;
      for (std::size_t i = 0; i < n_; ++i) all = all && joints_[i].nmt == want;
      if (all) return {};
      if (now() > deadline) {
        std::string missing;
        for (std::size_t i = 0; i < n_; ++i) {
          if (joints_[i].nmt != want) {
            missing += (missing.empty() ? "" : ", ") + nodeName(cfg_.drives[i]) +
                       " (last heard: " + nmtStateName(joints_[i].nmt) + ")";
          }
        }
        return fail(StatusCode::kTimeout, std::string("exo driver boot: no ") + what + " within " +
                                              std::to_string(cfg_.boot_timeout_ns / 1'000'000) +
                                              " ms from " + missing);
      }
      if (!pump) {
        timespec ts{0, 200'000};
        ::nanosleep(&ts, nullptr);
      }
    }
  };
  auto sendOne = [&](const CanFrame& f) -> Expected<void> {
    if (bus.send(std::span<const CanFrame>(&f, 1)) != 1) {
      return fail(StatusCode::kUnavailable, std::string("exo driver boot: cannot send (bus ") +
                                                busStateName(bus.state()) + ")");
    }
    return {};
  };
  // 1. reset communication, wait for every boot-up
  for (std::size_t i = 0; i < n_; ++i) joints_[i].nmt = NmtState::kUnknown;
  drain();
  for (std::size_t i = 0; i < n_; ++i) {
    if (auto r = sendOne(nmtFrame(NmtCommand::kResetCommunication, cfg_.drives[i].node_id)); !r) {
      return r;
    }
  }
  if (auto r = waitFor(NmtState::kBootUp, "boot-up message"); !r) {
    // a node may already report pre-operational after its boot-up: accept that
    bool all = true;
    for (std::size_t i = 0; i < n_; ++i) {
      all = all &&
            (joints_[i].nmt == NmtState::kBootUp || joints_[i].nmt == NmtState::kPreOperational);
    }
    if (!all) return r;
  }
  // 2. configure each drive
  SdoClientConfig sc;
  sc.timeout_ns = cfg_.sdo_timeout_ns;
  SdoClient sdo(bus, sc, pump, seen, now);
  for (std::size_t i = 0; i < n_; ++i) {
    DriveConfig& dc = cfg_.drives[i];
    const std::uint8_t id = dc.node_id;
    auto type = sdo.readU32(id, kDeviceType, 0);
    if (!type) return fail(type.error().withContext("exo driver boot"));
    ids_[i].device_type = *type;
    if ((*type & 0xFFFF) != (kDeviceTypeCia402Servo & 0xFFFF)) {
      char b[96];
      std::snprintf(b, sizeof b, "device type 0x%08X is not a CiA 402 drive (0x%08X)", *type,
                    kDeviceTypeCia402Servo);
      return fail(StatusCode::kInvalidArgument, "exo driver boot: " + nodeName(dc) + ": " + b);
    }
    std::uint32_t* idf[4] = {&ids_[i].vendor, &ids_[i].product, &ids_[i].revision, &ids_[i].serial};
    for (std::uint8_t s = 1; s <= 4; ++s) {
      auto v = sdo.readU32(id, kIdentity, s);
      if (!v) {
        if (s == 1)
          return fail(v.error().withContext("exo driver boot"));  // vendor id is mandatory
        continue;
      }
      *idf[s - 1] = *v;
    }
    if (auto r =
            sdo.writeU8(id, kModesOfOperation, 0, static_cast<std::uint8_t>(kModeCyclicSyncTorque));
        !r) {
      return fail(r.error().withContext("exo driver boot (cyclic synchronous torque, mode 10)"));
    }
    auto mode = sdo.readU32(id, kModesOfOperationDisplay, 0);
    if (!mode) return fail(mode.error().withContext("exo driver boot"));
    if (static_cast<std::int8_t>(*mode & 0xFF) != kModeCyclicSyncTorque) {
      return fail(StatusCode::kInvalidArgument,
                  "exo driver boot: " + nodeName(dc) + ": mode display 0x6061 reads " +
                      std::to_string(static_cast<std::int8_t>(*mode & 0xFF)) + ", not 10");
    }
    if (auto r = checkScaling(sdo, i); !r) return r;
    for (auto [comm, map, m, tt] :
         {std::tuple{std::uint16_t{0x1400}, std::uint16_t{0x1600}, &rpdo_[i], std::uint8_t{1}},
          std::tuple{std::uint16_t{0x1800}, std::uint16_t{0x1A00}, &tpdo1_[i], std::uint8_t{1}},
          std::tuple{std::uint16_t{0x1801}, std::uint16_t{0x1A01}, &tpdo2_[i], std::uint8_t{1}}}) {
      if (auto r = mapPdo(sdo, id, comm, map, *m, tt); !r) {
        return fail(r.error().withContext("exo driver boot (PDO mapping)"));
      }
    }
    if (auto r = sdo.writeU16(id, kHeartbeatProducerTime, 0, cfg_.heartbeat_producer_ms); !r) {
      return fail(r.error().withContext("exo driver boot"));
    }
    if (auto r = watchMaster(sdo, dc); !r) return r;
  }
  // 3. start them; wait until each reports operational
  for (std::size_t i = 0; i < n_; ++i) {
    if (auto r = sendOne(nmtFrame(NmtCommand::kStart, cfg_.drives[i].node_id)); !r) return r;
  }
  if (auto r = waitFor(NmtState::kOperational, "operational heartbeat"); !r) return r;
  const std::int64_t t = now();
  for (std::size_t i = 0; i < n_; ++i) {
    joints_[i].last_heartbeat_ns = t;
    cw_[i] = cia402::kCwDisableVoltage;
    joints_[i].commanded_nm = 0.0;
    joints_[i].sent_nm = 0.0;
    joints_[i].fresh = false;
    joints_[i].feedback_age_ns = kNoFeedback;
    joints_[i].last_emcy_code = 0;  // booted afresh: a fault that stays shows in the statusword
    have_tpdo1_[i] = have_tpdo2_[i] = false;
  }
  booted_ = true;
  synced_once_ = false;
  sync_started_ = false;
  master_hb_started_ = false;  // the first send() produces the first heartbeat
  bus_state_ = bus.state();
  setGoalDisabled();
  safe_ = SafeReason::kNone;
  return {};
}

namespace {

// One scaling value of a drive: reads (index, sub 1[, sub 2]), then takes or
// checks it by `source`. `rel_tol` is the relative difference accepted.
Expected<void> driveValue(SdoClient& sdo, const DriveConfig& dc, std::uint16_t index, bool ratio,
                          DriveValue source, double& value, DriveValueSeen& seen, double rel_tol,
                          const char* what, const char* unit) {
  char obj[8];
  std::snprintf(obj, sizeof obj, "0x%04X", index);
  const std::string who = "exo driver boot: " + nodeName(dc) + ": " + what + " " + obj;
  seen = DriveValueSeen{};
  seen.read = true;
  auto num = sdo.readU32(dc.node_id, index, ratio ? 1 : 0);
  Expected<std::uint32_t> den = std::uint32_t{1};
  if (num && ratio) den = sdo.readU32(dc.node_id, index, 2);
  if (!num || !den) {
    const bool absent = isNoObjectAbort(sdo.lastAbort());
    if (!absent) return fail((num ? den : num).error().withContext("exo driver boot"));
    if (source == DriveValue::kFromDrive) {
      return fail(StatusCode::kInvalidArgument,
                  who + ": the drive does not have it (" + (num ? den : num).error().message +
                      ") and no value is configured: give it in the device file");
    }
    return {};  // the drive does not say: the configured value stays
  }
  seen.on_drive = true;
  seen.num = *num;
  seen.den = *den;
  if (*num == 0 || *den == 0) {
    return fail(StatusCode::kInvalidArgument,
                who + ": the drive reports " + std::to_string(*num) +
                    (ratio ? "/" + std::to_string(*den) : std::string()) +
                    ", which is no scaling (a zero)");
  }
  seen.value = static_cast<double>(*num) / static_cast<double>(*den);
  if (source == DriveValue::kFromDrive) {
    value = seen.value;
    return {};
  }
  if (std::fabs(seen.value - value) > rel_tol * std::fabs(value)) {
    char b[320];
    if (ratio) {
      std::snprintf(b, sizeof b,
                    ": the file says %.9g %s, the drive %.9g (%u/%u): the drive's mechanics are "
                    "not the file's (fix the file, or the drive's parameters)",
                    value, unit, seen.value, *num, *den);
    } else {
      std::snprintf(b, sizeof b,
                    ": the file says %.9g %s, the drive %u (more than %.1f %% apart): the "
                    "drive's mechanics are not the file's (fix the file, or the drive's "
                    "parameters)",
                    value, unit, *num, 100.0 * rel_tol);
    }
    return fail(StatusCode::kInvalidArgument, who + b);
  }
  return {};
}

}  // namespace

// The drive's scaling objects where it has them (0x6076 rated torque, 0x608F
// position encoder resolution, 0x6091 gear ratio), each taken or checked by the
// drive's configured source: a drive geared other than the file says would
// move the joint by another angle than the one reported (the gear-100 default
// made a drive of another gearing move 1000x less than predicted).
Expected<void> ExoDriver::checkScaling(SdoClient& sdo, std::size_t i) {
  DriveConfig& dc = cfg_.drives[i];
  cia402::Scaling& sc = dc.scaling;
  if (cfg_.read_rated_torque) {
    if (auto r =
            driveValue(sdo, dc, kRatedTorque, false, dc.rated_torque_source, sc.rated_torque_mnm,
                       ids_[i].rated_torque, 1e-3, "rated torque", "mN*m");
        !r) {
      return r;
    }
    if (ids_[i].rated_torque.on_drive) ids_[i].rated_torque_mnm = ids_[i].rated_torque.num;
  }
  if (auto r = driveValue(sdo, dc, kEncoderResolution, true, dc.encoder_source, sc.counts_per_rev,
                          ids_[i].encoder, 1e-9, "position encoder resolution",
                          "increments per motor revolution");
      !r) {
    return r;
  }
  return driveValue(sdo, dc, kGearRatio, true, dc.gear_source, sc.gear_ratio, ids_[i].gear, 1e-9,
                    "gear ratio", "motor revolutions per joint revolution");
}

// The drive as a heartbeat consumer of the master (0x1016:01) and its reaction
// to losing it (0x6007), each written and read back. An abort fails the boot: a
// drive that cannot watch the master would hold its last torque if we died.
Expected<void> ExoDriver::watchMaster(SdoClient& sdo, const DriveConfig& dc) {
  if (cfg_.master_heartbeat_ms == 0) return {};  // opted out: nothing written
  const std::uint8_t id = dc.node_id;
  char what[320];
  std::snprintf(what, sizeof what,
                "exo driver boot (the drive as heartbeat consumer of the master: 0x1016:01 = "
                "node %u, %u ms; master_heartbeat_ms = 0 only for drives without a heartbeat "
                "consumer: they then hold their last command if the master dies)",
                cfg_.master_node_id, cfg_.consumer_timeout_ms);
  const std::uint32_t entry = consumerHeartbeatEntry(cfg_.master_node_id, cfg_.consumer_timeout_ms);
  if (auto r = sdo.writeU32(id, kConsumerHeartbeatTime, 1, entry); !r) {
    return fail(r.error().withContext(what));
  }
  auto back = sdo.readU32(id, kConsumerHeartbeatTime, 1);
  if (!back) return fail(back.error().withContext(what));
  if (*back != entry) {
    char b[160];
    std::snprintf(b, sizeof b, "%s: 0x1016:01 reads back 0x%08X, 0x%08X was written",
                  nodeName(dc).c_str(), *back, entry);
    return fail(StatusCode::kInvalidArgument, std::string(what) + ": " + b);
  }
  const auto code = static_cast<std::int16_t>(cfg_.comm_error_reaction);
  std::snprintf(what, sizeof what,
                "exo driver boot (the drive's reaction to losing the master: 0x6007 abort "
                "connection option code = %d, %s)",
                code, commErrorReactionName(cfg_.comm_error_reaction));
  if (auto r = sdo.writeU16(id, kAbortConnectionOption, 0, static_cast<std::uint16_t>(code)); !r) {
    return fail(r.error().withContext(what));
  }
  auto reaction = sdo.readU32(id, kAbortConnectionOption, 0);
  if (!reaction) return fail(reaction.error().withContext(what));
  if (static_cast<std::int16_t>(*reaction & 0xFFFF) != code) {
    return fail(StatusCode::kInvalidArgument,
                std::string(what) + ": " + nodeName(dc) + ": 0x6007 reads back " +
                    std::to_string(static_cast<std::int16_t>(*reaction & 0xFFFF)));
  }
  return {};
}

void ExoDriver::setGoalDisabled() noexcept {
  goal_ = cia402::Goal::kDisabled;
  for (std::size_t i = 0; i < n_; ++i) reached_enabled_[i] = false;
}

void ExoDriver::enterSafe(SafeReason r, std::size_t drive, std::int64_t now_ns) noexcept {
  setGoalDisabled();
  if (safe_ != SafeReason::kNone) return;  // the first cause is kept
  safe_ = r;
  safe_drive_ = drive;
  safe_since_ns_ = now_ns;
  if (events_) {
    events_->push(now_ns, EventCode::kHalSafeState, static_cast<std::uint16_t>(drive),
                  static_cast<std::int64_t>(r));
  }
}

void ExoDriver::receive(CanTransport& bus, std::int64_t now_ns) noexcept {
  for (std::size_t i = 0; i < n_; ++i) got_tpdo1_[i] = got_tpdo2_[i] = false;
  std::array<CanFrame, 32> batch;
  for (int round = 0; round < 8; ++round) {  // bounded: at most 256 frames per cycle
    const std::size_t got = bus.receive(batch);
    for (std::size_t k = 0; k < got; ++k) {
      const CanFrame& f = batch[k];
      if (f.error || f.extended) continue;  // error frames: the state is read below
      for (std::size_t i = 0; i < n_; ++i) {
        JointState& j = joints_[i];
        const std::uint8_t node = cfg_.drives[i].node_id;
        if (f.id == tpdo1_[i].cob_id) {
          if (decodePdo(tpdo1_[i], f, image_[i])) {
            j.state = cia402::decodeStatusword(image_[i].u16(kStatusword));
            j.position_rad = cfg_.drives[i].scaling.positionRad(image_[i].i32(kPositionActual));
            j.last_tpdo_ns = now_ns;
            ++j.tpdos;
            tpdo_since_sync_[i] = true;
            got_tpdo1_[i] = true;
          }
        } else if (f.id == tpdo2_[i].cob_id) {
          if (decodePdo(tpdo2_[i], f, image_[i])) {
            j.velocity_rad_s = cfg_.drives[i].scaling.velocityRadS(image_[i].i32(kVelocityActual));
            j.torque_nm = cfg_.drives[i].scaling.torqueNm(image_[i].i16(kTorqueActual));
            j.last_tpdo2_ns = now_ns;
            got_tpdo2_[i] = true;
          }
        } else if (f.id == kHeartbeatBase + node) {
          if (const auto h = parseHeartbeat(f)) {
            j.last_heartbeat_ns = now_ns;
            j.nmt = h->state;
            if (booted_ && h->state != NmtState::kOperational) {
              enterSafe(SafeReason::kDriveFault, i, now_ns);  // rebooted or stopped under us
            }
          }
        } else if (f.id == kEmcyBase + node) {
          if (const auto e = parseEmcy(f)) {
            ++j.emcys;
            j.last_emcy_code = e->error_code;
            if (events_) {
              events_->push(now_ns, EventCode::kHalEmergency, static_cast<std::uint16_t>(i),
                            e->error_code);
            }
            if (e->error_code != 0 && booted_) {
              if (safe_ == SafeReason::kNone) safe_emcy_code_ = e->error_code;
              enterSafe(SafeReason::kEmergency, i, now_ns);
            }
          }
        }
      }
    }
    if (got < batch.size()) break;
  }
  bus_state_ = bus.state();
  if (!booted_) return;
  if (bus_state_ == BusState::kBusOff) {
    if (safe_ == SafeReason::kNone && events_) {
      events_->push(now_ns, EventCode::kHalBusOff, 0, 0);
    }
    enterSafe(SafeReason::kBusOff, 0, now_ns);
  }
  for (std::size_t i = 0; i < n_; ++i) checkDrive(i, now_ns);
}

// The per-drive checks of one receive(), after its frames: heartbeat, CiA 402
// fault, drop-out from operation enabled, feedback age.
void ExoDriver::checkDrive(std::size_t i, std::int64_t now_ns) noexcept {
  JointState& j = joints_[i];
  const std::int64_t silent = now_ns - j.last_heartbeat_ns;
  if (silent > hb_timeout_ns_) {
    if (safe_ == SafeReason::kNone) {
      safe_silence_ns_ = silent;
      if (events_) {
        events_->push(now_ns, EventCode::kHalHeartbeatLost, static_cast<std::uint16_t>(i), silent);
      }
    }
    enterSafe(SafeReason::kHeartbeatLost, i, now_ns);
  }
  if (j.state == cia402::State::kFault || j.state == cia402::State::kFaultReactionActive) {
    enterSafe(SafeReason::kDriveFault, i, now_ns);
  }
  // Operation enabled reached under the goal "enabled" and left again without a
  // request (a request sets the goal to disabled first): the drive dropped out by
  // itself. Sending the enable sequence again would switch it back on.
  if (goal_ == cia402::Goal::kEnabled) {
    if (j.state == cia402::State::kOperationEnabled) {
      reached_enabled_[i] = true;
    } else if (reached_enabled_[i]) {
      if (safe_ == SafeReason::kNone) safe_state_seen_ = j.state;
      enterSafe(SafeReason::kDriveDroppedOut, i, now_ns);
    }
  }
  // feedback age: both TPDOs (each may come in its own receive()), stamped with
  // the receive() that read them
  have_tpdo1_[i] = have_tpdo1_[i] || got_tpdo1_[i];
  have_tpdo2_[i] = have_tpdo2_[i] || got_tpdo2_[i];
  const bool have = have_tpdo1_[i] && have_tpdo2_[i];
  j.fresh = got_tpdo1_[i] && got_tpdo2_[i];
  const std::int64_t last = std::min(j.last_tpdo_ns, j.last_tpdo2_ns);
  j.feedback_age_ns = have ? now_ns - last : kNoFeedback;
  if (sync_started_) {
    // no TPDO is due before the first SYNC: age from it while nothing came since
    const std::int64_t ref = have ? std::max(last, sync_start_ns_) : sync_start_ns_;
    const std::int64_t age = now_ns - ref;
    if (age > max_age_ns_) {
      if (safe_ == SafeReason::kNone) {
        safe_age_ns_ = age;
        safe_never_heard_ = !have;
      }
      enterSafe(SafeReason::kStaleFeedback, i, now_ns);
    }
  }
  if (synced_once_ && !tpdo_since_sync_[i]) ++j.missed_pdos;
}

Status ExoDriver::send(CanTransport& bus, std::span<const double> torque_nm,
                       std::int64_t now_ns) noexcept {
  if (!booted_) return {StatusCode::kUnavailable, "the drives are not booted"};
  Status result = Status::ok();
  bool finite = torque_nm.size() == n_;
  for (std::size_t i = 0; finite && i < n_; ++i) finite = std::isfinite(torque_nm[i]);
  if (!finite) {
    enterSafe(SafeReason::kNonFiniteCommand, 0, now_ns);
    result = {StatusCode::kInvalidArgument,
              "torque command not finite (or wrong size): safe state, torque 0"};
  }
  const double dt = static_cast<double>(period_ns_) * 1e-9;
  std::array<CanFrame, kMaxDrives + 2> out;  // RPDOs, SYNC, the master's heartbeat
  bool any_fault = false;
  for (std::size_t i = 0; i < n_; ++i) {
    JointState& j = joints_[i];
    const DriveConfig& dc = cfg_.drives[i];
    const bool safe = safe_ != SafeReason::kNone;
    cia402::Goal goal = goal_;
    if (safe) {
      goal = (j.state == cia402::State::kOperationEnabled ||
              j.state == cia402::State::kQuickStopActive)
                 ? cia402::Goal::kQuickStop
                 : cia402::Goal::kDisabled;
      if (j.state == cia402::State::kQuickStopActive) goal = cia402::Goal::kDisabled;
    }
    double tau = 0.0;
    if (!safe && j.state == cia402::State::kOperationEnabled) {
      tau = std::clamp(torque_nm[i], -dc.torque_limit_nm, dc.torque_limit_nm);
      const double step = dc.torque_rate_nm_s * dt;
      tau = std::clamp(tau, j.commanded_nm - step, j.commanded_nm + step);
    }
    j.commanded_nm = tau;
    any_fault = any_fault || j.state == cia402::State::kFault;
    const std::uint16_t cw = cia402::nextControlword(j.state, goal, fault_reset_, cw_[i]);
    cw_[i] = cw;
    image_[i].setRaw(kControlword, 0, cw);
    const std::int16_t permille = dc.scaling.torquePermille(tau);
    j.sent_nm = dc.scaling.torqueNm(permille);
    image_[i].setRaw(kTargetTorque, 0, static_cast<std::uint16_t>(permille));
    out[i] = encodePdo(rpdo_[i], image_[i]);
    tpdo_since_sync_[i] = false;
  }
  if (!any_fault) fault_reset_ = false;
  out[n_] = syncFrame();
  std::size_t count = n_ + 1;
  // the master's heartbeat, last: the lowest priority, after the cycle's frames
  const bool heartbeat =
      master_hb_period_ns_ > 0 && (!master_hb_started_ || now_ns >= master_hb_next_ns_);
  if (heartbeat) out[count++] = heartbeatFrame(cfg_.master_node_id, NmtState::kOperational);
  const std::size_t sent = bus.send(std::span<const CanFrame>(out.data(), count));
  if (heartbeat && sent == count) {  // else due again in the next send()
    ++master_heartbeats_;
    // on a grid: the average period is exact, a late cycle does not shift the rest
    master_hb_next_ns_ = master_hb_started_ ? master_hb_next_ns_ + master_hb_period_ns_
                                            : now_ns + master_hb_period_ns_;
    if (master_hb_next_ns_ <= now_ns) master_hb_next_ns_ = now_ns + master_hb_period_ns_;
    master_hb_started_ = true;
  }
  if (sent < n_ + 1) {
    ++send_failures_;
    if (result.isOk()) result = {StatusCode::kUnavailable, "not every frame could be queued"};
  } else if (!sync_started_) {
    sync_started_ = true;  // from now on the drives owe us TPDOs
    sync_start_ns_ = now_ns;
  }
  synced_once_ = true;
  ++cycles_;
  return result;
}

Status ExoDriver::requestEnable(std::int64_t now_ns) noexcept {
  if (const Status why = enableRefusal(now_ns); !why.isOk()) return why;
  safe_ = SafeReason::kNone;
  goal_ = cia402::Goal::kEnabled;  // reached_enabled_ stays: set while the goal stays enabled
  return Status::ok();
}

Status ExoDriver::enableRefusal(std::int64_t now_ns) const noexcept {
  if (!booted_) return {StatusCode::kUnavailable, "the drives are not booted"};
  // every cause that can persist, latched or not: nothing changes when refused
  if (bus_state_ == BusState::kBusOff) {
    return {StatusCode::kUnavailable,
            "bus-off: our CAN controller is off the bus; enable refused until it recovers"};
  }
  for (std::size_t i = 0; i < n_; ++i) {
    const JointState& j = joints_[i];
    if (now_ns - j.last_heartbeat_ns > hb_timeout_ns_ || j.nmt != NmtState::kOperational) {
      return {StatusCode::kUnavailable, "a drive is still silent or not operational"};
    }
    if (j.state == cia402::State::kFault || j.state == cia402::State::kFaultReactionActive) {
      return {StatusCode::kUnavailable, "a drive is in fault: requestFaultReset() first"};
    }
    if (j.last_emcy_code != 0) {
      return {StatusCode::kUnavailable,
              "a drive's EMCY is not cleared (no EMCY 0x0000 since): requestFaultReset() first"};
    }
    if (j.state == cia402::State::kQuickStopActive) {
      return {StatusCode::kUnavailable, "a drive is still in quick stop active"};
    }
    if (sync_started_) {
      const bool have = have_tpdo1_[i] && have_tpdo2_[i];
      const std::int64_t ref =
          have ? std::max(std::min(j.last_tpdo_ns, j.last_tpdo2_ns), sync_start_ns_)
               : sync_start_ns_;
      if (now_ns - ref > max_age_ns_) {
        return {StatusCode::kUnavailable,
                "a drive's feedback is stale (no TPDO within max_feedback_age_periods)"};
      }
    }
  }
  return Status::ok();
}

void ExoDriver::requestDisable() noexcept { setGoalDisabled(); }

void ExoDriver::requestSafeState(SafeReason reason, std::int64_t now_ns) noexcept {
  enterSafe(reason == SafeReason::kNone ? SafeReason::kRequested : reason, 0, now_ns);
}

bool ExoDriver::allFresh() const noexcept {
  for (std::size_t i = 0; i < n_; ++i) {
    if (!joints_[i].fresh) return false;
  }
  return n_ > 0;
}

bool ExoDriver::allEnabled() const noexcept {
  for (std::size_t i = 0; i < n_; ++i) {
    if (joints_[i].state != cia402::State::kOperationEnabled) return false;
  }
  return n_ > 0;
}

std::string ExoDriver::describeScaling(std::size_t i) const {
  const DriveConfig& dc = cfg_.drives[i];
  const cia402::Scaling& s = dc.scaling;
  const DriveIdentity& id = ids_[i];
  auto said = [](const DriveValueSeen& v, DriveValue src, const char* obj) {
    char b[96];
    if (!v.read) {
      std::snprintf(b, sizeof b, "configured; %s not read", obj);
    } else if (!v.on_drive) {
      std::snprintf(b, sizeof b, "configured; the drive has no %s", obj);
    } else if (src == DriveValue::kFromDrive) {
      std::snprintf(b, sizeof b, "from the drive's %s", obj);
    } else {
      std::snprintf(b, sizeof b, "%s agrees", obj);
    }
    return std::string(b);
  };
  char b[320];
  std::snprintf(b, sizeof b,
                "%s: encoder %.9g counts/rev (%s), gear %.9g (%s), rated torque %.9g mN*m (%s), "
                "direction %+d, zero offset %.6g rad",
                nodeName(dc).c_str(), s.counts_per_rev,
                said(id.encoder, dc.encoder_source, "0x608F").c_str(), s.gear_ratio,
                said(id.gear, dc.gear_source, "0x6091").c_str(), s.rated_torque_mnm,
                said(id.rated_torque, dc.rated_torque_source, "0x6076").c_str(), s.direction,
                s.zero_offset_rad);
  return b;
}

std::string ExoDriver::describeSafeState() const {
  if (safe_ == SafeReason::kNone) return "not in the safe state";
  const std::string who = n_ > 0 ? nodeName(cfg_.drives[safe_drive_]) : std::string("?");
  char b[160];
  switch (safe_) {
    case SafeReason::kHeartbeatLost:
      std::snprintf(b, sizeof b, "heartbeat lost: %s silent for %.0f ms", who.c_str(),
                    static_cast<double>(safe_silence_ns_) * 1e-6);
      return b;
    case SafeReason::kEmergency:
      std::snprintf(b, sizeof b, "emergency from %s: error code 0x%04X (%s)", who.c_str(),
                    safe_emcy_code_, emcyClassName(safe_emcy_code_));
      if (safe_emcy_code_ == kEmcyHeartbeatError && cfg_.master_heartbeat_ms > 0) {
        char m[160];
        std::snprintf(m, sizeof m,
                      ": the drive heard no heartbeat of the master (node %u) for %u ms and "
                      "applied its reaction (%s)",
                      cfg_.master_node_id, cfg_.consumer_timeout_ms,
                      commErrorReactionName(cfg_.comm_error_reaction));
        return std::string(b) + m;
      }
      return b;
    case SafeReason::kBusOff:
      return "bus-off: our CAN controller left the bus";
    case SafeReason::kNonFiniteCommand:
      return "a torque command was NaN/Inf (or had the wrong size)";
    case SafeReason::kDriveFault:
      return "drive fault: " + who + " reports " + cia402::stateName(joints_[safe_drive_].state) +
             " / NMT " + nmtStateName(joints_[safe_drive_].nmt);
    case SafeReason::kRequested:
      return "safe state requested (e.g. by the deadline monitor)";
    case SafeReason::kNotBooted:
      return "the drives are not booted";
    case SafeReason::kDriveDroppedOut:
      return "drive dropped out of operation enabled: " + who + " reports " +
             cia402::stateName(safe_state_seen_) +
             " without being asked (its own stop input, a quick stop or a disable); "
             "requestEnable() to switch it on again";
    case SafeReason::kStaleFeedback:
      std::snprintf(b, sizeof b, "stale feedback: %s: %s for %.1f ms (limit %.1f ms = %u periods)",
                    who.c_str(), safe_never_heard_ ? "no TPDO1/TPDO2 ever" : "no TPDO1/TPDO2",
                    static_cast<double>(safe_age_ns_) * 1e-6,
                    static_cast<double>(max_age_ns_) * 1e-6, cfg_.max_feedback_age_periods);
      return b;
    case SafeReason::kNone:
      break;
  }
  return "unknown";
}

}  // namespace hc::hal
