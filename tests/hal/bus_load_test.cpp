// Tests of the CAN bus-load budget (hc/hal/bus_load.hpp): frame lengths against
// hand-worked tables and published figures, the stuffing bounds against an
// exhaustive bit-level stuffer, the frames and load of known configurations, and
// the refusal with suggestions that, applied, fit.

#include "hc/hal/bus_load.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "alloc_guard.hpp"

namespace hc::hal {
namespace {

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

constexpr FrameFormat classic(std::uint8_t n, bool extended = false) {
  FrameFormat f;
  f.bytes = n;
  f.extended = extended;
  return f;
}

constexpr FrameFormat fd(std::uint8_t n, bool extended = false, bool brs = true) {
  FrameFormat f;
  f.bytes = n;
  f.extended = extended;
  f.fd = true;
  f.brs = brs;
  return f;
}

// ---- frame lengths -----------------------------------------------------------

// Compile-time use, as the cycle side may want it.
static_assert(frameBits(classic(8)).worst() == 135);
static_assert(frameBits(classic(8, true)).worst() == 160);
static_assert(noexcept(frameBits(FrameFormat{})));
static_assert(noexcept(frameBits(CanFrame{})));

TEST(FrameBits, ClassicStandardHandTable) {
  // n: 47 + 8n without stuffing; worst 47 + 8n + floor((33 + 8n) / 4) = 55 + 10n.
  struct Row {
    std::uint8_t n;
    std::uint32_t nominal, worst;
  };
  const Row rows[] = {{0, 47, 55},  {1, 55, 65},  {2, 63, 75},   {3, 71, 85},  {4, 79, 95},
                      {5, 87, 105}, {6, 95, 115}, {7, 103, 125}, {8, 111, 135}};
  for (const Row& r : rows) {
    const FrameBits b = frameBits(classic(r.n));
    ASSERT_TRUE(b.valid);
    EXPECT_EQ(b.nominal(), r.nominal) << int(r.n);
    EXPECT_EQ(b.worst(), r.worst) << int(r.n);
    EXPECT_EQ(b.data.nominal, 0u) << "classic frames are all at the nominal rate";
  }
}

TEST(FrameBits, ClassicExtendedHandTable) {
  // 67 + 8n; worst 67 + 8n + floor((53 + 8n) / 4) = 80 + 10n.
  for (std::uint8_t n = 0; n <= 8; ++n) {
    const FrameBits b = frameBits(classic(n, true));
    EXPECT_EQ(b.nominal(), 67u + 8u * n) << int(n);
    EXPECT_EQ(b.worst(), 80u + 10u * n) << int(n);
  }
}

TEST(FrameBits, ClassicMatchesPublishedFigures) {
  // Davis et al. 2007 / DESIGN.md: 8 bytes, 11-bit id: 111 bits, 135 worst case.
  // Linux include/linux/can/length.h table: SFF 111 / 135, EFF 131 / 160.
  EXPECT_EQ(frameBits(classic(8)).nominal(), 111u);
  EXPECT_EQ(frameBits(classic(8)).worst(), 135u);
  EXPECT_EQ(frameBits(classic(8, true)).nominal(), 131u);
  EXPECT_EQ(frameBits(classic(8, true)).worst(), 160u);
}

TEST(FrameBits, FdStandardHandTable) {
  // Arbitration: SOF 1 + id 11 + RRS + IDE + FDF + res + BRS = 17, + ACK 2 + EOF 7 +
  // intermission 3 = 29; worst + floor((17 - 2) / 4) = 3 stuff bits before the switch.
  // Data: ESI 1 + DLC 4 + 8n + stuff count 4 + CRC 17 | 21 + fixed stuff 6 | 7 + CRC
  // delimiter 1; worst + floor((22 + 8n - 2) / 4) - 3 dynamic stuff bits.
  struct Row {
    std::uint8_t n;
    std::uint32_t data_nominal, data_worst;
  };
  const Row rows[] = {
      {0, 33, 35},     // 5 + 0 + 4 + 17 + 6 + 1; stuff 5 - 3
      {1, 41, 45},     // stuff floor(28/4) = 7 - 3
      {8, 97, 115},    // stuff floor(84/4) = 21 - 3
      {12, 129, 155},  // stuff 29 - 3
      {16, 161, 195},  // stuff 37 - 3 (last CRC-17 length)
      {20, 198, 240},  // 5 + 160 + 4 + 21 + 7 + 1; stuff 45 - 3
      {64, 550, 680},  // stuff 133 - 3
  };
  for (const Row& r : rows) {
    const FrameBits b = frameBits(fd(r.n));
    ASSERT_TRUE(b.valid) << int(r.n);
    EXPECT_EQ(b.arbitration.nominal, 29u) << int(r.n);
    EXPECT_EQ(b.arbitration.worst, 32u) << int(r.n);
    EXPECT_EQ(b.data.nominal, r.data_nominal) << int(r.n);
    EXPECT_EQ(b.data.worst, r.data_worst) << int(r.n);
  }
}

TEST(FrameBits, FdExtendedHandTable) {
  // Arbitration: 36 bits to BRS + 12 = 48; 8 stuff bits before the switch.
  // 0 bytes: data 33, dynamic stuff floor((41 - 2) / 4) = 9, 1 of them in the data phase.
  FrameBits b = frameBits(fd(0, true));
  EXPECT_EQ(b.arbitration.nominal, 48u);
  EXPECT_EQ(b.arbitration.worst, 56u);
  EXPECT_EQ(b.data.nominal, 33u);
  EXPECT_EQ(b.data.worst, 34u);
  // 64 bytes: data 550, stuff floor((553 - 2) / 4) = 137 - 8.
  b = frameBits(fd(64, true));
  EXPECT_EQ(b.data.nominal, 550u);
  EXPECT_EQ(b.data.worst, 679u);
}

TEST(FrameBits, FdMatchesLinuxKernelTable) {
  // include/linux/can/length.h (v6.5): CAN-FD SFF 579 / 712, EFF 598 / 736 bits
  // for 64 bytes with intermission. The kernel counts a stuff bit after the last
  // data bit even where it merges with the first fixed stuff bit
  // (floor((L - 1) / 4)); for SFF that bit can never come last, for EFF it can,
  // so this count is the kernel's minus one there (ISO 11898-1:2015 10.5).
  EXPECT_EQ(frameBits(fd(64)).nominal(), 579u);
  EXPECT_EQ(frameBits(fd(64)).worst(), 712u);
  EXPECT_EQ(frameBits(fd(64, true)).nominal(), 598u);
  EXPECT_EQ(frameBits(fd(64, true)).worst(), 736u - 1u);
  // The kernel's formula for the other lengths, SFF: bitstuffing_len(22 + 8n) +
  // CRC field (28 | 33) + footer 9 + intermission 3.
  for (std::uint8_t n : {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64}) {
    const std::uint32_t h = 22u + 8u * n;
    const std::uint32_t linux_worst = h + (h - 1) / 4 + (n <= 16 ? 28u : 33u) + 9u + 3u;
    EXPECT_EQ(frameBits(fd(n)).worst(), linux_worst) << int(n);
  }
}

TEST(FrameBits, BrsDoesNotChangeTheBitCount) {
  for (std::uint8_t n : {0, 8, 64}) {
    EXPECT_EQ(frameBits(fd(n, false, false)).worst(), frameBits(fd(n, false, true)).worst());
  }
}

TEST(FrameBits, InvalidLengths) {
  EXPECT_FALSE(frameBits(classic(9)).valid);
  EXPECT_EQ(frameBits(classic(9)).worst(), 0u);
  for (std::uint8_t n : {9, 10, 11, 13, 17, 33, 63, 65})
    EXPECT_FALSE(frameBits(fd(n)).valid) << int(n);
  FrameFormat brs_classic = classic(4);
  brs_classic.brs = true;
  EXPECT_FALSE(frameBits(brs_classic).valid);
  EXPECT_EQ(fdLengthFor(9), 12);
  EXPECT_EQ(fdLengthFor(16), 16);
  EXPECT_EQ(fdLengthFor(33), 48);
  EXPECT_EQ(fdLengthFor(65), 0);
}

TEST(FrameBits, FromCanFrame) {
  CanFrame f;
  f.len = 8;
  EXPECT_EQ(frameBits(f).worst(), 135u);
  f.rtr = true;  // a remote frame has no data field
  EXPECT_EQ(frameBits(f).worst(), 55u);
  f.rtr = false;
  f.fd = true;
  f.brs = true;
  f.len = 64;
  EXPECT_EQ(frameBits(f).worst(), 712u);
}

// ---- the stuffing bounds, against an exhaustive bit-level stuffer -------------

// Stuff bits a transmitter inserts into `bits` (a stuff bit after every 5 equal
// bits, counting stuff bits themselves); positions[k] = the stuffed bit index it
// follows (1-based).
std::vector<int> stuffPositions(std::uint32_t pattern, int length) {
  std::vector<int> after;
  int run = 0;
  int last = -1;
  for (int i = 0; i < length; ++i) {
    const int bit = (pattern >> i) & 1;
    run = bit == last ? run + 1 : 1;
    last = bit;
    if (run == 5) {
      after.push_back(i + 1);
      last = 1 - bit;  // the stuff bit
      run = 1;
    }
  }
  return after;
}

TEST(Stuffing, WorstCaseBoundIsExactForEveryLength) {
  for (int length = 1; length <= 18; ++length) {
    std::size_t most = 0;
    for (std::uint32_t p = 0; p < (1u << length); ++p) {
      most = std::max(most, stuffPositions(p, length).size());
    }
    EXPECT_EQ(most, worstStuffBits(static_cast<std::uint32_t>(length))) << length;
  }
}

// A small FD-like frame: `to_brs` bits at the slow rate (weight 2), the rest of the
// `length` dynamically stuffed bits at the fast rate (weight 1); a stuff bit after
// the last bit merges with the first fixed stuff bit (not counted); a stuff bit
// after the BRS bit is sent at the fast rate.
TEST(Stuffing, FdSplitAndMergeMatchTheFormula) {
  const int length = 18;
  for (int to_brs : {6, 9, 10, 13}) {
    int worst_time = 0;
    int worst_total = 0;
    for (std::uint32_t p = 0; p < (1u << length); ++p) {
      int arb = 0, data = 0;
      for (int after : stuffPositions(p, length)) {
        if (after == length) continue;  // merged with the fixed stuff bit
        (after < to_brs ? arb : data) += 1;
      }
      worst_time = std::max(worst_time, 2 * arb + data);
      worst_total = std::max(worst_total, arb + data);
    }
    const int arb_max = static_cast<int>(worstStuffBits(static_cast<std::uint32_t>(to_brs - 1)));
    const int all_max = static_cast<int>(worstStuffBits(length - 1));
    EXPECT_EQ(worst_total, all_max) << to_brs;
    EXPECT_EQ(worst_time, 2 * arb_max + (all_max - arb_max)) << to_brs;
  }
}

// ---- frame time ---------------------------------------------------------------

TEST(FrameTime, PhasesAtTheirRates) {
  const FrameBits b = frameBits(fd(64));
  const FrameTime t = frameTime(b, true, 1'000'000, 5'000'000);
  EXPECT_DOUBLE_EQ(t.nominal_s, 29e-6 + 550 / 5e6);
  EXPECT_DOUBLE_EQ(t.worst_s, 32e-6 + 680 / 5e6);
  const FrameTime no_brs = frameTime(b, false, 1'000'000, 5'000'000);
  EXPECT_DOUBLE_EQ(no_brs.worst_s, 712e-6);
  test::AllocGuard g;
  volatile double sink = frameTime(frameBits(classic(8)), false, 500'000, 0).worst_s;
  EXPECT_DOUBLE_EQ(sink, 270e-6);
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_EQ(g.frees(), 0u);
}

// ---- the cycle's frames ---------------------------------------------------------

TEST(CycleFrames, DefaultMappingFourDrives) {
  BusConfig c;
  const std::vector<CycleFrame> f = cycleFrames(c);
  ASSERT_EQ(f.size(), 13u);
  EXPECT_EQ(f[0].cob_id, 0x080u);
  EXPECT_EQ(f[0].format.bytes, 0);
  EXPECT_TRUE(f[0].mapping.empty());
  std::vector<std::uint32_t> rpdo, tpdo;
  for (const CycleFrame& x : f) {
    std::uint32_t bits = 0;
    for (const MappedObject& o : x.mapping) bits += o.bits;
    EXPECT_EQ(x.format.bytes * 8u, bits) << x.name;
    if (x.kind == CycleFrameKind::kRpdo) rpdo.push_back(x.cob_id);
    if (x.kind == CycleFrameKind::kTpdo) tpdo.push_back(x.cob_id);
  }
  EXPECT_EQ(rpdo, (std::vector<std::uint32_t>{0x201, 0x202, 0x203, 0x204}));
  EXPECT_EQ(tpdo,
            (std::vector<std::uint32_t>{0x181, 0x281, 0x182, 0x282, 0x183, 0x283, 0x184, 0x284}));
  EXPECT_EQ(f[1].format.bytes, 4);  // controlword + target torque
  EXPECT_EQ(f[1].mapping[0].index, 0x6040);
  EXPECT_EQ(f[1].mapping[1].index, 0x6071);
  EXPECT_EQ(f[5].format.bytes, 6);  // statusword + position actual
  EXPECT_EQ(f[5].mapping[1].index, 0x6064);
  EXPECT_EQ(f[6].format.bytes, 6);  // velocity actual + torque actual
  EXPECT_EQ(f[6].mapping[1].index, 0x6077);
}

TEST(CycleFrames, NodeIdsFollowTheFirst) {
  BusConfig c;
  c.drives = 2;
  c.first_node_id = 10;
  const std::vector<CycleFrame> f = cycleFrames(c);
  ASSERT_EQ(f.size(), 7u);
  EXPECT_EQ(f[1].cob_id, 0x20Au);
  EXPECT_EQ(f[2].cob_id, 0x20Bu);
  EXPECT_EQ(f[6].cob_id, 0x28Bu);
  const std::vector<CycleFrame> hb = heartbeatFrames(c);
  ASSERT_EQ(hb.size(), 2u);
  EXPECT_EQ(hb[1].cob_id, 0x70Bu);
}

TEST(CycleFrames, OneTpdoPerDriveIsTwelveFdBytes) {
  BusConfig c;
  c.drives = 3;
  c.fd = true;
  c.data_bitrate = 2'000'000;
  c.one_tpdo = true;
  const std::vector<CycleFrame> f = cycleFrames(c);
  ASSERT_EQ(f.size(), 1u + 3u + 3u);
  for (std::size_t i = 4; i < f.size(); ++i) {
    EXPECT_EQ(f[i].format.bytes, 12) << f[i].name;
    EXPECT_EQ(f[i].mapping.size(), 4u);
    EXPECT_TRUE(f[i].format.fd && f[i].format.brs);
  }
}

TEST(CycleFrames, PackedTorqueGroupsOfFourClassic) {
  BusConfig c;
  c.drives = 6;
  c.packed_torque = true;
  const std::vector<CycleFrame> f = cycleFrames(c);
  ASSERT_EQ(f.size(), 1u + 2u + 12u);
  EXPECT_EQ(f[1].cob_id, 0x201u);
  EXPECT_EQ(f[1].format.bytes, 8);  // nodes 1-4
  EXPECT_EQ(f[1].mapping.size(), 4u);
  EXPECT_EQ(f[1].mapping[3].node, 4);
  EXPECT_EQ(f[1].mapping[3].index, 0x6071);
  EXPECT_EQ(f[2].cob_id, 0x205u);
  EXPECT_EQ(f[2].format.bytes, 4);  // nodes 5-6
}

TEST(CycleFrames, PackedTorqueFdPadsToAnFdLength) {
  BusConfig c;
  c.drives = 5;
  c.fd = true;
  c.packed_torque = true;
  const std::vector<CycleFrame> f = cycleFrames(c);
  ASSERT_EQ(f.size(), 1u + 1u + 10u);
  EXPECT_EQ(f[1].mapped_bytes, 10);
  EXPECT_EQ(f[1].format.bytes, 12);
  EXPECT_FALSE(f[1].format.brs);  // no data bit rate: no switch
}

// ---- load of known configurations -------------------------------------------------

TEST(BusLoad, FourDrivesClassicOneMbitByHand) {
  BusConfig c;  // 4 drives, 1000 Hz, 1 Mbit/s, heartbeats every 100 ms
  auto r = computeBusLoad(c);
  ASSERT_TRUE(r) << r.error().message;
  // SYNC 47/55 + 4 RPDO 79/95 + 8 TPDO 95/115 + 4 heartbeats 55/65 x 1 ms / 100 ms.
  const double nominal = 47 + 4 * 79 + 8 * 95 + 4 * 55 * 0.01;
  const double worst = 55 + 4 * 95 + 8 * 115 + 4 * 65 * 0.01;
  EXPECT_NEAR(r->bits_per_cycle.nominal, nominal, 1e-9);
  EXPECT_NEAR(r->bits_per_cycle.worst, worst, 1e-9);
  EXPECT_NEAR(r->bits_per_cycle.worst, 1357.6, 1e-9);
  EXPECT_NEAR(r->busy_us.worst, 1357.6, 1e-9);
  EXPECT_NEAR(r->load.nominal, nominal / 1000.0, 1e-12);
  EXPECT_NEAR(r->load.worst, worst / 1000.0, 1e-12);
  EXPECT_DOUBLE_EQ(r->heartbeat_share, 0.01);
  EXPECT_EQ(r->frames.size(), 13u);
  EXPECT_EQ(r->heartbeats.size(), 4u);
  EXPECT_FALSE(r->fits);
}

TEST(BusLoad, FourDrivesFdFiveMbitByHand) {
  BusConfig c;
  c.fd = true;
  c.data_bitrate = 5'000'000;
  auto r = computeBusLoad(c);
  ASSERT_TRUE(r) << r.error().message;
  // In µs = nominal-rate bit times at 1 Mbit/s: arbitration bits + data bits / 5.
  const double sync = 29 + 33 / 5.0, rpdo = 29 + 65 / 5.0, tpdo = 29 + 81 / 5.0;
  const double sync_w = 32 + 35 / 5.0, rpdo_w = 32 + 75 / 5.0, tpdo_w = 32 + 95 / 5.0;
  const double nominal = sync + 4 * rpdo + 8 * tpdo + 4 * 55 * 0.01;
  const double worst = sync_w + 4 * rpdo_w + 8 * tpdo_w + 4 * 65 * 0.01;
  EXPECT_NEAR(r->bits_per_cycle.nominal, nominal, 1e-9);
  EXPECT_NEAR(r->bits_per_cycle.worst, worst, 1e-9);
  EXPECT_NEAR(r->bits_per_cycle.worst, 637.6, 1e-9);
  EXPECT_NEAR(r->load.worst, 0.6376, 1e-12);
  EXPECT_TRUE(r->fits);
  EXPECT_TRUE(checkBusLoad(c));
}

TEST(BusLoad, HalfMegabitDoublesTheTime) {
  BusConfig c;
  c.drives = 1;
  c.heartbeat_period_s = 0.0;
  c.rate_hz = 500.0;
  c.bitrate = 500'000;
  auto r = computeBusLoad(c);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->bits_per_cycle.worst, 55 + 95 + 2 * 115, 1e-9);
  EXPECT_NEAR(r->busy_us.worst, 2.0 * (55 + 95 + 2 * 115), 1e-9);
  EXPECT_NEAR(r->load.worst, 760e-6 / 2e-3, 1e-12);
  EXPECT_TRUE(r->heartbeats.empty());
}

// ---- the check and what would fit --------------------------------------------------

void expectEverySuggestionFits(const BusConfig& c, const std::vector<FitSuggestion>& s) {
  for (const FitSuggestion& x : s) {
    auto r = computeBusLoad(x.config);
    ASSERT_TRUE(r) << x.text << ": " << r.error().message;
    EXPECT_TRUE(r->fits) << x.text << ": " << r->load.worst;
    EXPECT_TRUE(checkBusLoad(x.config)) << x.text;
    EXPECT_DOUBLE_EQ(x.config.max_load, c.max_load) << x.text;
  }
}

TEST(CheckBusLoad, RefusesFourClassicDrivesAndSaysWhatFits) {
  BusConfig c;
  auto r = checkBusLoad(c);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StatusCode::kCapacityExceeded);
  const std::string& m = r.error().message;
  EXPECT_TRUE(contains(m, "bus load 135.8 % (worst case) > 70 %: would fit: ")) << m;
  EXPECT_TRUE(contains(m, "1 drive at 1000 Hz")) << m;
  EXPECT_TRUE(contains(m, "4 drives at 514 Hz")) << m;
  EXPECT_TRUE(contains(m, "CAN FD at 4 Mbit/s data")) << m;

  const std::vector<FitSuggestion> s = suggestFits(c);
  ASSERT_EQ(s.size(), 3u);
  expectEverySuggestionFits(c, s);
  // Each is the most that fits: one more drive, 1 Hz more, the next lower data rate do not.
  EXPECT_EQ(s[0].config.drives, 1u);
  BusConfig more = s[0].config;
  more.drives = 2;
  EXPECT_FALSE(computeBusLoad(more)->fits);
  EXPECT_DOUBLE_EQ(s[1].config.rate_hz, 514.0);
  more = s[1].config;
  more.rate_hz = 515.0;
  EXPECT_FALSE(computeBusLoad(more)->fits);
  EXPECT_TRUE(s[2].config.fd);
  EXPECT_EQ(s[2].config.data_bitrate, 4'000'000u);
  EXPECT_FALSE(s[2].config.one_tpdo);
  more = s[2].config;
  more.data_bitrate = 2'000'000;
  EXPECT_FALSE(computeBusLoad(more)->fits);
  more.one_tpdo = true;
  EXPECT_FALSE(computeBusLoad(more)->fits);
  // A packed torque RPDO alone does not fit (and is not suggested).
  more = c;
  more.packed_torque = true;
  EXPECT_FALSE(computeBusLoad(more)->fits);
}

TEST(CheckBusLoad, TwoDrivesJustOverSuggestPackedTorque) {
  BusConfig c;
  c.drives = 2;
  auto r = checkBusLoad(c);
  ASSERT_FALSE(r);
  // 55 + 2 x (95 + 2 x 115) + 2 x 65 x 0.01 = 706.3 bits per ms.
  EXPECT_TRUE(contains(r.error().message, "bus load 70.6 % (worst case) > 70 %"))
      << r.error().message;
  const std::vector<FitSuggestion> s = suggestFits(c);
  expectEverySuggestionFits(c, s);
  std::vector<std::string> texts;
  for (const FitSuggestion& x : s) texts.push_back(x.text);
  // (0.70 - 2 x 65 µs / 100 ms) / 705 µs = 991.06 Hz.
  EXPECT_EQ(texts, (std::vector<std::string>{"1 drive at 1000 Hz", "2 drives at 991 Hz",
                                             "CAN FD at 2 Mbit/s data", "a packed torque RPDO"}));
  EXPECT_TRUE(s[3].config.packed_torque);
  EXPECT_FALSE(s[3].config.fd);
  // 55 + packed 4-byte RPDO 95 + 4 x 115 + 1.3.
  EXPECT_NEAR(computeBusLoad(s[3].config)->bits_per_cycle.worst, 611.3, 1e-9);
}

TEST(CheckBusLoad, AlreadyFdSuggestsOneTpdoOrAFasterDataPhase) {
  BusConfig c;
  c.drives = 6;
  c.fd = true;
  c.data_bitrate = 2'000'000;
  ASSERT_FALSE(checkBusLoad(c));
  const std::vector<FitSuggestion> s = suggestFits(c);
  ASSERT_FALSE(s.empty());
  expectEverySuggestionFits(c, s);
  bool faster_or_one = false;
  for (const FitSuggestion& x : s) {
    if (x.config.fd && (x.config.one_tpdo || x.config.data_bitrate > c.data_bitrate)) {
      faster_or_one = true;
    }
  }
  EXPECT_TRUE(faster_or_one);
}

TEST(CheckBusLoad, EightDrivesGetTheCombination) {
  BusConfig c;
  c.drives = 8;
  auto r = checkBusLoad(c);
  ASSERT_FALSE(r);
  const std::vector<FitSuggestion> s = suggestFits(c);
  expectEverySuggestionFits(c, s);
  for (const FitSuggestion& x : s) EXPECT_TRUE(contains(r.error().message, x.text)) << x.text;
  ASSERT_FALSE(s.empty());
  // No single protocol change fits; all of them at 4 Mbit/s do: SYNC 32 + 35/4,
  // one packed 16-byte RPDO 32 + 195/4, 8 TPDOs of 12 bytes 32 + 155/4, heartbeats
  // 8 x 65 x 0.01 = 692.45 µs.
  const FitSuggestion& all = s.back();
  EXPECT_EQ(all.text,
            "CAN FD at 4 Mbit/s data with one 12-byte TPDO per drive and a packed torque RPDO");
  EXPECT_TRUE(all.config.fd && all.config.one_tpdo && all.config.packed_torque);
  EXPECT_NEAR(computeBusLoad(all.config)->busy_us.worst,
              32 + 35 / 4.0 + 32 + 195 / 4.0 + 8 * (32 + 155 / 4.0) + 8 * 65 * 0.01, 1e-9);
  for (const FitSuggestion& x : s) {
    if (&x == &all) continue;
    EXPECT_FALSE(x.config.packed_torque && x.config.fd) << x.text;
  }
}

TEST(CheckBusLoad, EightDrivesAtFourKilohertzOnlyALowerRate) {
  BusConfig c;
  c.drives = 8;
  c.rate_hz = 4000.0;
  ASSERT_FALSE(checkBusLoad(c));
  const std::vector<FitSuggestion> s = suggestFits(c);
  ASSERT_EQ(s.size(), 1u);
  expectEverySuggestionFits(c, s);
  // (0.70 - 8 x 65 µs / 100 ms) / (55 + 8 x 325) µs = 261.7 Hz.
  EXPECT_EQ(s[0].text, "8 drives at 261 Hz");
}

TEST(CheckBusLoad, MaxLoadIsConfigurable) {
  BusConfig c;
  c.fd = true;
  c.data_bitrate = 5'000'000;  // 63.76 %
  c.max_load = 0.60;
  auto r = checkBusLoad(c);
  ASSERT_FALSE(r);
  EXPECT_TRUE(contains(r.error().message, "63.8 % (worst case) > 60 %")) << r.error().message;
  expectEverySuggestionFits(c, suggestFits(c));
  c.max_load = 0.64;
  EXPECT_TRUE(checkBusLoad(c));
}

TEST(CheckBusLoad, BadConfigurations) {
  const auto bad = [](BusConfig c, const std::string& part) {
    auto r = checkBusLoad(c);
    ASSERT_FALSE(r) << part;
    EXPECT_EQ(r.error().code, StatusCode::kInvalidArgument) << r.error().message;
    EXPECT_TRUE(contains(r.error().message, part)) << r.error().message;
  };
  BusConfig c;
  c.bitrate = 0;
  bad(c, "bit rate 0");
  c.bitrate = 2'000'000;
  bad(c, "bit rate 2000000");
  c = BusConfig{};
  c.data_bitrate = 2'000'000;
  bad(c, "needs CAN FD");
  c.fd = true;
  c.data_bitrate = 500'000;
  bad(c, "data bit rate 500000");
  c.data_bitrate = 10'000'000;
  bad(c, "data bit rate 10000000");
  c = BusConfig{};
  c.one_tpdo = true;
  bad(c, "needs CAN FD");
  c = BusConfig{};
  c.drives = 0;
  bad(c, "drives: 0");
  c.drives = 9;
  bad(c, "drives: 9");
  c = BusConfig{};
  c.first_node_id = 126;
  bad(c, "126..129");
  c.first_node_id = 0;
  bad(c, "0..3");
  c = BusConfig{};
  c.rate_hz = 0.0;
  bad(c, "cycle rate");
  c.rate_hz = std::nan("");
  bad(c, "cycle rate");
  c.rate_hz = 1e-308;  // a cycle of 1e308 s: the heartbeats per cycle would be infinite
  bad(c, "cycle rate 1e-308 Hz is not in [1, 100000] Hz");
  c.rate_hz = 1.0;  // the slowest accepted: every figure finite
  {
    auto r = computeBusLoad(c);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_TRUE(std::isfinite(r->load.worst));
    EXPECT_TRUE(std::isfinite(r->heartbeat_share));
  }
  c = BusConfig{};
  c.max_load = 0.0;
  bad(c, "maximum load");
  c.max_load = 1.5;
  bad(c, "maximum load");
  c = BusConfig{};
  c.heartbeat_period_s = -1.0;
  bad(c, "heartbeat period");
  c.heartbeat_period_s = 1e-300;  // 1e297 heartbeats per cycle
  bad(c, "heartbeat period 1e-300 s is not in [0.001, 65.535] s");
  c.heartbeat_period_s = 100.0;  // beyond CiA 301's UNSIGNED16 ms
  bad(c, "heartbeat period 100 s");
  c.heartbeat_period_s = std::numeric_limits<double>::infinity();
  bad(c, "heartbeat period");
  c.heartbeat_period_s = 0.0;  // none
  EXPECT_TRUE(validateBusConfig(c));
}

}  // namespace
}  // namespace hc::hal
