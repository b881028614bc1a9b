#pragma once
/// The CAN bus-load budget: exact frame lengths in bits (classic CAN and CAN FD,
/// nominal and worst-case bit stuffing), the frames one control cycle puts on
/// the bus for N CiA 402 drives, and the check that refuses a configuration
/// above a load limit before the loop starts, saying what would fit.
///
/// frameBits() is constexpr and noexcept; everything else here is setup
/// (allocates, returns Expected).
///
/// ## Frame lengths, field by field
///
/// Every count includes the 3-bit intermission (interframe space) that must
/// separate two frames on a busy bus, as the schedulability literature does
/// (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability
/// analysis: Refuted, revisited and revised", Real-Time Systems 35, 2007, eq. 1)
/// and the Linux kernel's can_frame_bits(..., intermission = true)
/// (include/linux/can/length.h). Bus idle beyond the intermission is not counted.
///
/// Classic CAN (Bosch CAN 2.0, ISO 11898-1:2015 clause 10.4), n = 0..8 data bytes:
///
///   field                 standard (11-bit)   extended (29-bit)
///   SOF                   1                   1
///   identifier            11                  11 + SRR 1 + IDE 1 + 18
///   RTR                   1                   1
///   IDE / r1              1                   1
///   r0                    1                   1
///   DLC                   4                   4
///   data                  8n                  8n
///   CRC sequence          15                  15
///   -- stuffed: SOF..CRC  34 + 8n             54 + 8n
///   CRC delimiter         1                   1
///   ACK slot + delimiter  2                   2
///   EOF                   7                   7
///   intermission          3                   3
///   total, no stuffing    47 + 8n             67 + 8n
///
/// Worst-case stuffing: after the first 5 equal bits, a stuff bit can follow
/// every 4 further bits (the stuff bit itself starts the next run), so a
/// stuffed region of L bits carries at most floor((L - 1) / 4) stuff bits
/// (Davis et al. eq. 1; a stuff bit after the last CRC bit counts: classic CAN
/// stuffs through the CRC sequence). Worst totals: 47 + 8n + floor((33 + 8n)/4)
/// (n = 8: 135) and 67 + 8n + floor((53 + 8n)/4) (n = 8: 160).
///
/// CAN FD (ISO 11898-1:2015), n in {0..8, 12, 16, 20, 24, 32, 48, 64}:
///
///   field                          standard   extended    phase
///   SOF                            1          1           arbitration
///   base identifier                11         11          arbitration
///   SRR, IDE, identifier extension -          1 + 1 + 18  arbitration
///   RRS                            1          1           arbitration
///   IDE (standard only)            1          -           arbitration
///   FDF, res, BRS                  3          3           arbitration
///   -- SOF..BRS                    17         36
///   ESI                            1          1           data
///   DLC                            4          4           data
///   data                           8n         8n          data
///   -- dynamically stuffed: SOF..data = 22 + 8n (standard), 41 + 8n (extended)
///   stuff count (3 Gray + parity)  4          4           data
///   CRC sequence                   17 (n <= 16) or 21     data
///   fixed stuff bits               6 (CRC-17) or 7 (CRC-21)  data
///   CRC delimiter                  1          1           data
///   ACK slot + delimiter           2          2           arbitration
///   EOF                            7          7           arbitration
///   intermission                   3          3           arbitration
///
/// Fixed stuff bits: one before the first stuff-count bit and one after every
/// 4 bits of stuff count + CRC, i.e. 1 + floor((4 + crc - 1) / 4). No stuff
/// bit follows the last CRC bit. Arbitration phase without stuffing: 29
/// (standard) / 48 (extended) bits; data phase: 33 + 8n (CRC-17) / 38 + 8n
/// (CRC-21) bits. Totals without dynamic stuffing: 62 + 8n / 67 + 8n
/// (standard), 81 + 8n / 86 + 8n (extended): 64 bytes = 579 / 598 bits, as
/// the Linux kernel's table.
///
/// The bit rate switches at the sample point of BRS and back at the sample
/// point of the CRC delimiter. BRS is counted whole at the nominal rate and the
/// CRC delimiter whole at the data rate: their true times (sp_n * Tn + (1 - sp_d)
/// * Td and sp_d * Td + (1 - sp_n) * Tn) add up to exactly Tn + Td, so the
/// frame's time is exact whatever the sample points.
///
/// Worst-case dynamic stuffing in FD: the same floor((L' - 1) / 4) bound over
/// the bits whose stuff bit is sent before the fixed stuff bits, but a stuff
/// bit due right after the last data bit coincides with the first fixed stuff
/// bit and is sent once (ISO 11898-1:2015 10.5; the CTU CAN FD core, checked
/// against ISO 16845, inserts one bit: bit_stuffing.vhd, issue #297). So
/// L' = L - 1 and the worst count is floor((L - 2) / 4): 5 + 2n (standard,
/// equal to Linux's figure, 64 bytes: 712 bits) and 9 + 2n (extended; Linux
/// counts floor((L - 1) / 4) = 10 + 2n, one bit more: 736 where this says 735).
/// Of those, the stuff bits sent before the rate switch (after bits 1..16 of
/// the 17 bits up to BRS, standard; 1..35 of 36, extended) number at most 3 /
/// 8; a stuff bit right after BRS is sent at the data rate. One bit pattern
/// (5 equal bits, then alternating runs of 4) reaches both maxima at once, so
/// the worst case is arbitration stuff at its maximum and the rest in the data
/// phase. Fixed bit values (IDE, FDF, res, ...) are not used to tighten the
/// bound, as in the literature.
///
/// ## The cycle (CiA 402 cyclic synchronous torque, ../shared/notes/canopen.md)
///
/// One SYNC (0x080, 0 bytes); per drive RPDO1 (0x200 + id: controlword u16 +
/// target torque i16), TPDO1 (0x180 + id: statusword u16 + position actual
/// i32), TPDO2 (0x280 + id: velocity actual i32 + torque actual i16). Options:
/// - one_tpdo (FD only): all four TPDO objects in TPDO1 (12 bytes).
/// - packed_torque: a master-defined multi-axis RPDO: the target torques of up
///   to 4 drives (classic, 8 bytes) or of every drive (FD, up to 32) on one
///   COB-ID, 0x200 + the first node of the group (each drive maps its own slot
///   to 0x6071 and the others to the INTEGER16 dummy 0x0003, CiA 301). The
///   controlword is then not cyclic: it is sent when it changes (state
///   transitions, by SDO or an event RPDO), which this budget does not count.
/// - heartbeats (0x700 + id, 1 byte, classic) are not per cycle: every drive
///   sends one per heartbeat period (default 100 ms), counted as an average
///   load (frame bits x cycle period / heartbeat period per drive).
/// In FD mode every cycle frame (SYNC included) is an FD frame, with BRS when
/// the data bit rate is above the nominal one.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "hc/hal/can.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

inline constexpr std::uint32_t kIntermissionBits = 3;           ///< counted in every frame
inline constexpr std::uint32_t kMaxNominalBitrate = 1'000'000;  ///< ISO 11898: 1 Mbit/s
/// Data-phase limit: CAN FD transceivers are specified up to 8 Mbit/s
/// (ISO 11898-2:2016 up to 5, CiA 601-4 signal improvement up to 8).
inline constexpr std::uint32_t kMaxDataBitrate = 8'000'000;
inline constexpr double kDefaultMaxLoad = 0.70;
inline constexpr double kDefaultHeartbeatPeriodS = 0.100;
inline constexpr double kMaxCycleRateHz = 100'000.0;
/// The slowest cycle the budget is computed for: the heartbeats (averaged per
/// cycle) and the figures stay finite (1e-308 Hz would make a cycle 1e308 s long).
inline constexpr double kMinCycleRateHz = 1.0;
/// A heartbeat period is 0 (none) or in [1 ms, 65.535 s]: CiA 301's producer
/// heartbeat time (0x1017) is an UNSIGNED16 in ms.
inline constexpr double kMinHeartbeatPeriodS = 0.001;
inline constexpr double kMaxHeartbeatPeriodS = 65.535;

/// The properties of a frame that set its length.
struct FrameFormat {
  std::uint8_t bytes = 0;  ///< payload on the wire (0 for a classic remote frame)
  bool extended = false;   ///< 29-bit identifier
  bool fd = false;         ///< CAN FD frame
  bool brs = false;        ///< FD: data phase at the data bit rate
};

/// Bit counts of one phase: without stuff bits, and with worst-case stuffing.
struct PhaseBits {
  std::uint32_t nominal = 0;
  std::uint32_t worst = 0;
};

/// A frame's length in bits, intermission included. Classic frames are all in
/// `arbitration` (sent at the nominal rate); FD frames split at BRS / the CRC
/// delimiter (see the header comment). `valid` is false for a length the
/// format cannot carry (all counts are then 0).
struct FrameBits {
  bool valid = false;
  PhaseBits arbitration;  ///< at the nominal bit rate
  PhaseBits data;         ///< at the data bit rate when BRS, else the nominal one
  constexpr std::uint32_t nominal() const noexcept { return arbitration.nominal + data.nominal; }
  constexpr std::uint32_t worst() const noexcept { return arbitration.worst + data.worst; }
};

/// Whether `bytes` is a payload length the format can carry.
constexpr bool validPayloadLength(bool fd, std::size_t bytes) noexcept {
  if (bytes <= 8) return true;
  if (!fd) return false;
  return bytes == 12 || bytes == 16 || bytes == 20 || bytes == 24 || bytes == 32 || bytes == 48 ||
         bytes == 64;
}

/// The smallest valid FD length >= bytes (the frame is padded to it); 0 if bytes > 64.
constexpr std::uint8_t fdLengthFor(std::size_t bytes) noexcept {
  constexpr std::uint8_t kLengths[] = {12, 16, 20, 24, 32, 48, 64};
  if (bytes <= 8) return static_cast<std::uint8_t>(bytes);
  for (std::uint8_t l : kLengths) {
    if (bytes <= l) return l;
  }
  return 0;
}

/// Worst-case stuff bits in a stuffed region of `bits` bits: floor((bits - 1) / 4).
constexpr std::uint32_t worstStuffBits(std::uint32_t bits) noexcept {
  return bits == 0 ? 0 : (bits - 1) / 4;
}

/// The length of a frame in bits (see the header comment for every field).
constexpr FrameBits frameBits(const FrameFormat& f) noexcept {
  FrameBits b;
  if (!validPayloadLength(f.fd, f.bytes) || (f.brs && !f.fd)) return b;
  b.valid = true;
  const std::uint32_t data_bits = 8u * f.bytes;
  // CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7, intermission.
  constexpr std::uint32_t kTail = 1 + 2 + 7 + kIntermissionBits;
  if (!f.fd) {
    // SOF..CRC sequence, all stuffed.
    const std::uint32_t stuffed = (f.extended ? 54u : 34u) + data_bits;
    b.arbitration.nominal = stuffed + kTail;
    b.arbitration.worst = b.arbitration.nominal + worstStuffBits(stuffed);
    return b;
  }
  // SOF..BRS at the nominal rate; ESI, DLC, data, CRC field, CRC delimiter at the data rate.
  const std::uint32_t to_brs = f.extended ? 36u : 17u;
  const std::uint32_t crc = f.bytes <= 16 ? 17u : 21u;
  const std::uint32_t fixed_stuff = 1 + (4 + crc - 1) / 4;
  const std::uint32_t dynamic = to_brs + 1 + 4 + data_bits;  // SOF..last data bit
  // Stuff bits sent before the rate switch: after bits 1..to_brs-1.
  const std::uint32_t stuff_arb = worstStuffBits(to_brs - 1);
  // A stuff bit after the last data bit merges with the first fixed stuff bit.
  const std::uint32_t stuff_all = worstStuffBits(dynamic - 1);
  b.arbitration.nominal = to_brs + 2 + 7 + kIntermissionBits;
  b.arbitration.worst = b.arbitration.nominal + stuff_arb;
  b.data.nominal = 1 + 4 + data_bits + 4 + crc + fixed_stuff + 1;
  b.data.worst = b.data.nominal + (stuff_all - stuff_arb);
  return b;
}

/// The length of `f` as sent (a classic remote frame carries no data field).
constexpr FrameBits frameBits(const CanFrame& f) noexcept {
  FrameFormat ff;
  ff.bytes = (f.rtr && !f.fd) ? std::uint8_t{0} : f.len;
  ff.extended = f.extended;
  ff.fd = f.fd;
  ff.brs = f.fd && f.brs;
  return frameBits(ff);
}

/// The time one frame holds the bus [s], without / with worst-case stuffing.
struct FrameTime {
  double nominal_s = 0.0;
  double worst_s = 0.0;
};
/// `data_bitrate` is used for the data phase of an FD frame with BRS (0: the nominal rate).
FrameTime frameTime(const FrameBits& bits, bool brs, std::uint32_t nominal_bitrate,
                    std::uint32_t data_bitrate) noexcept;

// ---- the cycle's frames ---------------------------------------------------------

/// One object mapped into a PDO.
struct MappedObject {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t bits = 0;
  std::uint8_t node = 0;  ///< the drive the object belongs to
  std::string name;       ///< "controlword", ...
};

enum class CycleFrameKind : std::uint8_t { kSync, kRpdo, kTpdo, kHeartbeat };
const char* cycleFrameKindName(CycleFrameKind k) noexcept;

/// A frame on the bus, what it carries and its format.
struct CycleFrame {
  CycleFrameKind kind = CycleFrameKind::kSync;
  std::string name;  ///< "SYNC", "RPDO1 node 1", "TPDO1 node 2", "packed RPDO nodes 1-4", ...
  std::uint32_t cob_id = 0;
  std::vector<MappedObject> mapping;  ///< empty: no mapped objects (SYNC, heartbeat)
  std::uint8_t mapped_bytes = 0;      ///< bytes of the mapped objects (heartbeat: the state byte)
  FrameFormat format;                 ///< format.bytes: mapped_bytes, padded to an FD length
};

/// What the budget is checked for.
struct BusConfig {
  std::size_t drives = 4;          ///< 1..kMaxDrives
  std::uint8_t first_node_id = 1;  ///< node ids first_node_id .. first_node_id + drives - 1
  double rate_hz =
      1000.0;  ///< control cycle rate [Hz] (one SYNC per cycle), [kMinCycleRateHz, kMaxCycleRateHz]
  std::uint32_t bitrate = 1'000'000;  ///< nominal (arbitration) bit rate [bit/s]
  bool fd = false;                    ///< CAN FD frames
  std::uint32_t data_bitrate = 0;     ///< FD data-phase rate [bit/s]; 0: the nominal rate (no BRS)
  bool one_tpdo = false;              ///< FD: all of a drive's TPDO objects in one 12-byte TPDO
  bool packed_torque = false;         ///< target torques of several drives in one RPDO
  double heartbeat_period_s =
      kDefaultHeartbeatPeriodS;       ///< 0: no heartbeats; else [1 ms, 65.535 s]
  double max_load = kDefaultMaxLoad;  ///< refused above (worst case), (0, 1]

  /// FD with a data phase faster than the nominal rate.
  bool brs() const noexcept { return fd && data_bitrate > bitrate; }
  /// The data-phase bit rate in effect.
  std::uint32_t effectiveDataBitrate() const noexcept {
    return fd && data_bitrate != 0 ? data_bitrate : bitrate;
  }
};

/// Checks the configuration: counts, node ids, rates ([kMinCycleRateHz,
/// kMaxCycleRateHz]) and bit rates (nominal (0, 1 Mbit/s], data [nominal, 8 Mbit/s]
/// and FD only), the heartbeat period, options. kInvalidArgument.
Expected<void> validateBusConfig(const BusConfig& c);

/// The frames of one cycle, in bus order (SYNC, RPDOs, TPDOs), with their mappings.
/// Precondition: validateBusConfig(c).
std::vector<CycleFrame> cycleFrames(const BusConfig& c);
/// One heartbeat frame per drive (sent every heartbeat period, not every cycle).
std::vector<CycleFrame> heartbeatFrames(const BusConfig& c);

/// A nominal (no stuffing) and a worst-case figure.
struct LoadFigure {
  double nominal = 0.0;
  double worst = 0.0;
};

struct FrameLoad {
  CycleFrame frame;
  FrameBits bits;
  FrameTime time;
};

/// The budget of one configuration.
struct BusLoadReport {
  BusConfig config;
  std::vector<FrameLoad> frames;      ///< every cycle
  std::vector<FrameLoad> heartbeats;  ///< every heartbeat period (empty: none)
  double heartbeat_share =
      0.0;                ///< cycle period / heartbeat period: heartbeats per drive per cycle
  double cycle_us = 0.0;  ///< the cycle period [µs]
  /// Per cycle, heartbeats averaged in, in nominal-rate bit times (data-phase
  /// bits of FD frames with BRS count nominal/data of a bit).
  LoadFigure bits_per_cycle;
  LoadFigure busy_us;  ///< bus time per cycle [µs]
  LoadFigure load;     ///< busy time / cycle period (1 = 100 %)
  bool fits = false;   ///< load.worst <= config.max_load
};

/// Computes the budget; fails (kInvalidArgument) only on a bad configuration (every
/// figure of a valid one is finite; kInternal says if one is not).
Expected<BusLoadReport> computeBusLoad(const BusConfig& c);

/// A change of the configuration that fits, and how to say it.
struct FitSuggestion {
  std::string text;  ///< "3 drives at 1000 Hz", "CAN FD at 2 Mbit/s data", ...
  BusConfig config;  ///< the changed configuration (fits)
};

/// What would fit instead of `c` (which does not): fewer drives, a lower rate,
/// CAN FD (or a faster data phase, or one TPDO per drive), a packed torque RPDO,
/// and when none of the protocol changes fits alone, their combination. Every
/// suggestion was computed and fits. Precondition: validateBusConfig(c).
std::vector<FitSuggestion> suggestFits(const BusConfig& c);

/// "bus load 84.2 % (worst case) > 70 %: would fit: 3 drives at 1000 Hz, or ..."
std::string refusalMessage(const BusLoadReport& r, const std::vector<FitSuggestion>& s);

/// The budget, refused (kCapacityExceeded, with refusalMessage) above
/// c.max_load in the worst case, or kInvalidArgument for a bad configuration.
/// Call before the loop starts.
Expected<BusLoadReport> checkBusLoad(const BusConfig& c);

/// "1 Mbit/s", "500 kbit/s", "2.5 Mbit/s".
std::string formatBitrate(std::uint32_t bitrate);

}  // namespace hc::hal
