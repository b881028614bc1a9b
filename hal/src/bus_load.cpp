#include "hc/hal/bus_load.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "hc/hal/canopen.hpp"
#include "hc/rt/capacities.hpp"

namespace hc::hal {

namespace {

namespace co = canopen;

std::string format(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

std::string formatRate(double hz) {
  if (hz == std::floor(hz)) return format("%.0f Hz", hz);
  return format("%.2f Hz", hz);
}

std::string formatPercent(double fraction) { return format("%.1f %%", fraction * 100.0); }

MappedObject object(std::uint16_t index, std::uint8_t bits, std::uint8_t node, const char* name) {
  MappedObject o;
  o.index = index;
  o.sub = 0;
  o.bits = bits;
  o.node = node;
  o.name = name;
  return o;
}

// A PDO frame from its mapping: the payload is the mapped bits, padded to an FD length.
CycleFrame pdoFrame(const BusConfig& c, CycleFrameKind kind, std::string name, std::uint32_t cob,
                    std::vector<MappedObject> mapping) {
  CycleFrame f;
  f.kind = kind;
  f.name = std::move(name);
  f.cob_id = cob;
  std::uint32_t bits = 0;
  for (const MappedObject& o : mapping) bits += o.bits;
  f.mapped_bytes = static_cast<std::uint8_t>((bits + 7) / 8);
  f.mapping = std::move(mapping);
  f.format.fd = c.fd;
  f.format.brs = c.brs();
  f.format.bytes = c.fd ? fdLengthFor(f.mapped_bytes) : f.mapped_bytes;
  return f;
}

// Drives whose target torques share one packed RPDO.
std::size_t packedGroupSize(const BusConfig& c) {
  const std::size_t max_payload = c.fd ? kCanFdMaxData : kCanMaxData;
  return std::min(c.drives, max_payload / 2);
}

bool fitsAt(const BusConfig& c) {
  if (!validateBusConfig(c)) return false;
  auto r = computeBusLoad(c);
  return r && r->fits;
}

std::string driveCount(std::size_t n) {
  return std::to_string(n) + (n == 1 ? " drive" : " drives");
}

}  // namespace

FrameTime frameTime(const FrameBits& bits, bool brs, std::uint32_t nominal_bitrate,
                    std::uint32_t data_bitrate) noexcept {
  FrameTime t;
  if (nominal_bitrate == 0) return t;
  const double tn = 1.0 / static_cast<double>(nominal_bitrate);
  const double td = (brs && data_bitrate != 0) ? 1.0 / static_cast<double>(data_bitrate) : tn;
  t.nominal_s = bits.arbitration.nominal * tn + bits.data.nominal * td;
  t.worst_s = bits.arbitration.worst * tn + bits.data.worst * td;
  return t;
}

const char* cycleFrameKindName(CycleFrameKind k) noexcept {
  switch (k) {
    case CycleFrameKind::kSync:
      return "sync";
    case CycleFrameKind::kRpdo:
      return "rpdo";
    case CycleFrameKind::kTpdo:
      return "tpdo";
    case CycleFrameKind::kHeartbeat:
      return "heartbeat";
  }
  return "unknown";
}

std::string formatBitrate(std::uint32_t bitrate) {
  if (bitrate >= 1'000'000) return format("%g Mbit/s", bitrate / 1e6);
  if (bitrate >= 1'000) return format("%g kbit/s", bitrate / 1e3);
  return std::to_string(bitrate) + " bit/s";
}

Expected<void> validateBusConfig(const BusConfig& c) {
  if (c.drives < 1 || c.drives > kMaxDrives) {
    return fail(StatusCode::kInvalidArgument, "drives: " + std::to_string(c.drives) +
                                                  " is not in 1.." + std::to_string(kMaxDrives) +
                                                  " (kMaxDrives)");
  }
  const unsigned last = c.first_node_id + static_cast<unsigned>(c.drives) - 1;
  if (!co::validNodeId(c.first_node_id) || !co::validNodeId(last)) {
    return fail(StatusCode::kInvalidArgument, "node ids " + std::to_string(c.first_node_id) + ".." +
                                                  std::to_string(last) + " are not all in 1..127");
  }
  if (!(c.rate_hz >= kMinCycleRateHz) || !(c.rate_hz <= kMaxCycleRateHz)) {
    return fail(StatusCode::kInvalidArgument,
                "cycle rate " + format("%g", c.rate_hz) + " Hz is not in [" +
                    format("%g", kMinCycleRateHz) + ", " + format("%g", kMaxCycleRateHz) + "] Hz");
  }
  if (c.bitrate == 0 || c.bitrate > kMaxNominalBitrate) {
    return fail(StatusCode::kInvalidArgument,
                "bit rate " + std::to_string(c.bitrate) + " bit/s is not in (0, " +
                    formatBitrate(kMaxNominalBitrate) +
                    "] (the nominal rate of classic CAN and of CAN FD's arbitration phase)");
  }
  if (!c.fd) {
    if (c.data_bitrate != 0) {
      return fail(StatusCode::kInvalidArgument,
                  "a data bit rate needs CAN FD (classic frames have one bit rate)");
    }
    if (c.one_tpdo) {
      return fail(StatusCode::kInvalidArgument,
                  "one TPDO per drive (12 bytes) needs CAN FD: a classic frame carries 8 bytes");
    }
  } else if (c.data_bitrate != 0 &&
             (c.data_bitrate < c.bitrate || c.data_bitrate > kMaxDataBitrate)) {
    return fail(StatusCode::kInvalidArgument, "data bit rate " + std::to_string(c.data_bitrate) +
                                                  " bit/s is not in [" + formatBitrate(c.bitrate) +
                                                  " (the nominal rate), " +
                                                  formatBitrate(kMaxDataBitrate) + "]");
  }
  if (c.heartbeat_period_s != 0.0 && !(c.heartbeat_period_s >= kMinHeartbeatPeriodS &&
                                       c.heartbeat_period_s <= kMaxHeartbeatPeriodS)) {
    return fail(StatusCode::kInvalidArgument,
                "heartbeat period " + format("%g", c.heartbeat_period_s) + " s is not in [" +
                    format("%g", kMinHeartbeatPeriodS) + ", " + format("%g", kMaxHeartbeatPeriodS) +
                    "] s (0: no heartbeats; CiA 301 0x1017 is an UNSIGNED16 in ms)");
  }
  if (!(c.max_load > 0.0) || !(c.max_load <= 1.0)) {
    return fail(StatusCode::kInvalidArgument,
                "maximum load " + format("%g", c.max_load * 100.0) + " % is not in (0, 100] %");
  }
  return {};
}

std::vector<CycleFrame> cycleFrames(const BusConfig& c) {
  std::vector<CycleFrame> frames;
  CycleFrame sync;
  sync.kind = CycleFrameKind::kSync;
  sync.name = "SYNC";
  sync.cob_id = co::kSyncId;
  sync.format.fd = c.fd;
  sync.format.brs = c.brs();
  frames.push_back(sync);

  const auto node = [&](std::size_t i) {
    return static_cast<std::uint8_t>(c.first_node_id + static_cast<unsigned>(i));
  };
  if (c.packed_torque) {
    const std::size_t group = packedGroupSize(c);
    for (std::size_t first = 0; first < c.drives; first += group) {
      const std::size_t end = std::min(c.drives, first + group);
      std::vector<MappedObject> m;
      for (std::size_t i = first; i < end; ++i) {
        m.push_back(object(co::kTargetTorque, 16, node(i), "target torque"));
      }
      std::string name = end - first == 1 ? "packed RPDO node " + std::to_string(node(first))
                                          : "packed RPDO nodes " + std::to_string(node(first)) +
                                                "-" + std::to_string(node(end - 1));
      frames.push_back(pdoFrame(c, CycleFrameKind::kRpdo, std::move(name),
                                co::kRpdoBase[0] + node(first), std::move(m)));
    }
  } else {
    for (std::size_t i = 0; i < c.drives; ++i) {
      const std::uint8_t n = node(i);
      frames.push_back(pdoFrame(c, CycleFrameKind::kRpdo, "RPDO1 node " + std::to_string(n),
                                co::kRpdoBase[0] + n,
                                {object(co::kControlword, 16, n, "controlword"),
                                 object(co::kTargetTorque, 16, n, "target torque")}));
    }
  }
  for (std::size_t i = 0; i < c.drives; ++i) {
    const std::uint8_t n = node(i);
    if (c.one_tpdo) {
      frames.push_back(pdoFrame(c, CycleFrameKind::kTpdo, "TPDO1 node " + std::to_string(n),
                                co::kTpdoBase[0] + n,
                                {object(co::kStatusword, 16, n, "statusword"),
                                 object(co::kPositionActual, 32, n, "position actual"),
                                 object(co::kVelocityActual, 32, n, "velocity actual"),
                                 object(co::kTorqueActual, 16, n, "torque actual")}));
    } else {
      frames.push_back(pdoFrame(c, CycleFrameKind::kTpdo, "TPDO1 node " + std::to_string(n),
                                co::kTpdoBase[0] + n,
                                {object(co::kStatusword, 16, n, "statusword"),
                                 object(co::kPositionActual, 32, n, "position actual")}));
      frames.push_back(pdoFrame(c, CycleFrameKind::kTpdo, "TPDO2 node " + std::to_string(n),
                                co::kTpdoBase[1] + n,
                                {object(co::kVelocityActual, 32, n, "velocity actual"),
                                 object(co::kTorqueActual, 16, n, "torque actual")}));
    }
  }
  return frames;
}

std::vector<CycleFrame> heartbeatFrames(const BusConfig& c) {
  std::vector<CycleFrame> frames;
  if (c.heartbeat_period_s <= 0.0) return frames;
  for (std::size_t i = 0; i < c.drives; ++i) {
    const unsigned n = c.first_node_id + static_cast<unsigned>(i);
    CycleFrame f;
    f.kind = CycleFrameKind::kHeartbeat;
    f.name = "heartbeat node " + std::to_string(n);
    f.cob_id = co::kHeartbeatBase + n;
    f.mapped_bytes = 1;
    f.format.bytes = 1;  // classic: CiA 301 heartbeat producer
    frames.push_back(std::move(f));
  }
  return frames;
}

Expected<BusLoadReport> computeBusLoad(const BusConfig& c) {
  if (auto v = validateBusConfig(c); !v) return fail(v.error());
  BusLoadReport r;
  r.config = c;
  const double period_s = 1.0 / c.rate_hz;
  r.cycle_us = period_s * 1e6;
  const std::uint32_t data_rate = c.effectiveDataBitrate();
  LoadFigure busy_s;
  const auto add = [&](std::vector<FrameLoad>& out, CycleFrame f, double share) {
    FrameLoad l;
    l.bits = frameBits(f.format);
    l.time = frameTime(l.bits, f.format.brs, c.bitrate, data_rate);
    l.frame = std::move(f);
    busy_s.nominal += share * l.time.nominal_s;
    busy_s.worst += share * l.time.worst_s;
    out.push_back(std::move(l));
  };
  for (CycleFrame& f : cycleFrames(c)) add(r.frames, std::move(f), 1.0);
  if (c.heartbeat_period_s > 0.0) {
    r.heartbeat_share = period_s / c.heartbeat_period_s;
    for (CycleFrame& f : heartbeatFrames(c)) add(r.heartbeats, std::move(f), r.heartbeat_share);
  }
  r.busy_us = {busy_s.nominal * 1e6, busy_s.worst * 1e6};
  r.bits_per_cycle = {busy_s.nominal * c.bitrate, busy_s.worst * c.bitrate};
  r.load = {busy_s.nominal / period_s, busy_s.worst / period_s};
  if (!std::isfinite(r.load.worst) || !std::isfinite(r.busy_us.worst) ||
      !std::isfinite(r.bits_per_cycle.worst)) {
    return fail(StatusCode::kInternal, "the bus load of this configuration is not finite");
  }
  r.fits = r.load.worst <= c.max_load;
  return r;
}

std::vector<FitSuggestion> suggestFits(const BusConfig& c) {
  std::vector<FitSuggestion> out;
  if (!validateBusConfig(c)) return out;
  const std::string at_rate = " at " + formatRate(c.rate_hz);

  // Fewer drives, everything else the same.
  for (std::size_t n = c.drives; n-- > 1;) {
    BusConfig t = c;
    t.drives = n;
    if (fitsAt(t)) {
      out.push_back({driveCount(n) + at_rate, t});
      break;
    }
  }

  // A lower rate: the load is busy(cycle) * rate + heartbeats/s, so the highest
  // rate follows from the budget; walk down from it to the first integer rate
  // that the same computation accepts.
  if (auto r = computeBusLoad(c)) {
    double cycle_s = 0.0;  // worst-case bus time of one cycle's frames
    for (const FrameLoad& l : r->frames) cycle_s += l.time.worst_s;
    double heartbeat_load = 0.0;  // bus time per second of the heartbeats
    if (c.heartbeat_period_s > 0.0) {
      for (const FrameLoad& l : r->heartbeats) heartbeat_load += l.time.worst_s;
      heartbeat_load /= c.heartbeat_period_s;
    }
    double rate = std::floor((c.max_load - heartbeat_load) / cycle_s);
    rate = std::min(rate, std::ceil(c.rate_hz) - 1.0);
    for (int i = 0; i < 8 && rate >= 1.0; ++i, rate -= 1.0) {
      BusConfig t = c;
      t.rate_hz = rate;
      if (fitsAt(t)) {
        out.push_back({driveCount(c.drives) + " at " + formatRate(rate), t});
        break;
      }
    }
  }

  // CAN FD, or more of it.
  constexpr std::uint32_t kDataRates[] = {2'000'000, 4'000'000, 5'000'000, 8'000'000};
  bool protocol_fits = false;
  if (!c.fd) {
    for (std::uint32_t d : kDataRates) {
      if (d < c.bitrate) continue;
      BusConfig t = c;
      t.fd = true;
      t.data_bitrate = d;
      std::string text = "CAN FD at " + formatBitrate(d) + " data";
      if (!fitsAt(t)) {
        t.one_tpdo = true;
        text += " with one 12-byte TPDO per drive";
      }
      if (fitsAt(t)) {
        out.push_back({text, t});
        protocol_fits = true;
        break;
      }
    }
  } else {
    if (!c.one_tpdo) {
      BusConfig t = c;
      t.one_tpdo = true;
      if (fitsAt(t)) {
        out.push_back({"one 12-byte TPDO per drive", t});
        protocol_fits = true;
      }
    }
    if (!protocol_fits) {
      for (std::uint32_t d : kDataRates) {
        if (d <= c.effectiveDataBitrate() || d < c.bitrate) continue;
        BusConfig t = c;
        t.data_bitrate = d;
        std::string text = "a data bit rate of " + formatBitrate(d);
        if (!fitsAt(t) && !t.one_tpdo) {
          t.one_tpdo = true;
          text += " with one 12-byte TPDO per drive";
        }
        if (fitsAt(t)) {
          out.push_back({text, t});
          protocol_fits = true;
          break;
        }
      }
    }
  }

  // A packed torque RPDO.
  if (!c.packed_torque) {
    BusConfig t = c;
    t.packed_torque = true;
    if (fitsAt(t)) {
      out.push_back({"a packed torque RPDO", t});
      protocol_fits = true;
    }
  }

  // Everything at once, at the lowest data rate that fits.
  if (!protocol_fits) {
    for (std::uint32_t d : kDataRates) {
      if (d < c.bitrate || (c.fd && d < c.effectiveDataBitrate())) continue;
      BusConfig t = c;
      t.fd = true;
      t.data_bitrate = d;
      t.one_tpdo = true;
      t.packed_torque = true;
      if (fitsAt(t)) {
        out.push_back({"CAN FD at " + formatBitrate(d) +
                           " data with one 12-byte TPDO per drive and a packed torque RPDO",
                       t});
        break;
      }
    }
  }
  return out;
}

std::string refusalMessage(const BusLoadReport& r, const std::vector<FitSuggestion>& s) {
  std::string m = "bus load " + formatPercent(r.load.worst) + " (worst case) > " +
                  format("%g %%", r.config.max_load * 100.0) + ": ";
  if (s.empty()) return m + "nothing found that would fit";
  m += "would fit: ";
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (i > 0) m += ", or ";
    m += s[i].text;
  }
  return m;
}

Expected<BusLoadReport> checkBusLoad(const BusConfig& c) {
  auto r = computeBusLoad(c);
  if (!r) return r;
  if (!r->fits) {
    return fail(StatusCode::kCapacityExceeded, refusalMessage(*r, suggestFits(c)));
  }
  return r;
}

}  // namespace hc::hal
