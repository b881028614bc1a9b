// CANopen (CiA 301) frames and PDO codec, and the CiA 402 state machine and
// scaling, against the byte layouts of the standard (../shared/notes/canopen.md).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "alloc_guard.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"

namespace hc::hal {
namespace {

using namespace canopen;

TEST(CanOpen, NmtSyncHeartbeatFrames) {
  const CanFrame n = nmtFrame(NmtCommand::kStart, 3);
  EXPECT_EQ(n.id, 0x000u);
  ASSERT_EQ(n.len, 2);
  EXPECT_EQ(n.data[0], 0x01);
  EXPECT_EQ(n.data[1], 3);
  EXPECT_EQ(nmtFrame(NmtCommand::kResetCommunication, 0).data[0], 0x82);
  EXPECT_EQ(syncFrame().id, 0x080u);
  EXPECT_EQ(syncFrame().len, 0);
  const CanFrame hb = heartbeatFrame(5, NmtState::kOperational);
  EXPECT_EQ(hb.id, 0x705u);
  const auto h = parseHeartbeat(hb);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->node, 5);
  EXPECT_EQ(h->state, NmtState::kOperational);
  EXPECT_FALSE(parseHeartbeat(syncFrame()));
  CanFrame boot = heartbeatFrame(127, NmtState::kBootUp);
  EXPECT_EQ(parseHeartbeat(boot)->state, NmtState::kBootUp);
  boot.id = 0x700;  // node 0 is not a node
  EXPECT_FALSE(parseHeartbeat(boot));
}

TEST(CanOpen, EmcyRoundTripAndClasses) {
  Emergency e;
  e.node = 9;
  e.error_code = 0x2310;
  e.error_register = 0x03;
  e.manufacturer = {1, 2, 3, 4, 5};
  const CanFrame f = emcyFrame(e);
  EXPECT_EQ(f.id, 0x089u);
  EXPECT_EQ(f.data[0], 0x10);  // little-endian
  EXPECT_EQ(f.data[1], 0x23);
  const auto p = parseEmcy(f);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->error_code, 0x2310);
  EXPECT_EQ(p->error_register, 0x03);
  EXPECT_EQ(p->manufacturer[4], 5);
  EXPECT_FALSE(parseEmcy(syncFrame()));  // 0x080 is SYNC, not an EMCY
  EXPECT_STREQ(emcyClassName(0x2310), "current");
  EXPECT_STREQ(emcyClassName(0x8130), "communication");
  EXPECT_STREQ(emcyClassName(0x4210), "temperature");
  EXPECT_STREQ(emcyClassName(0x0000), "error reset or no error");
}

TEST(CanOpen, SdoCommandBytesFollowCia301) {
  const std::uint8_t v4[4] = {0x0A, 0, 0, 0};
  // expedited download: 0x2F (1 byte), 0x2B (2), 0x27 (3), 0x23 (4)
  const std::uint8_t want[4] = {0x2F, 0x2B, 0x27, 0x23};
  for (std::size_t len = 1; len <= 4; ++len) {
    const CanFrame f = sdoExpeditedDownload(2, 0x6060, 0, v4, len);
    EXPECT_EQ(f.id, 0x602u);
    EXPECT_EQ(f.len, 8);
    EXPECT_EQ(f.data[0], want[len - 1]) << len;
    EXPECT_EQ(f.data[1], 0x60);  // index LE
    EXPECT_EQ(f.data[2], 0x60);
    EXPECT_EQ(f.data[3], 0x00);
    EXPECT_EQ(f.data[4], 0x0A);
  }
  const CanFrame up = sdoInitiateUpload(1, 0x1018, 2);
  EXPECT_EQ(up.data[0], 0x40);
  EXPECT_EQ(up.data[1], 0x18);
  EXPECT_EQ(up.data[2], 0x10);
  EXPECT_EQ(up.data[3], 2);
  EXPECT_EQ(sdoUploadSegmentRequest(1, false).data[0], 0x60);
  EXPECT_EQ(sdoUploadSegmentRequest(1, true).data[0], 0x70);
  const CanFrame init = sdoInitiateSegmentedDownload(1, 0x2000, 0, 10);
  EXPECT_EQ(init.data[0], 0x21);
  EXPECT_EQ(init.data[4], 10);
  const std::uint8_t seg[3] = {'a', 'b', 'c'};
  // toggle 1, n = 4 unused, last: 0x10 | 4 << 1 | 1 = 0x19
  EXPECT_EQ(sdoDownloadSegment(1, true, seg, 3, true).data[0], 0x19);
  EXPECT_EQ(sdoDownloadSegment(1, false, seg, 3, false).data[0], 0x08);
  const CanFrame ab = sdoAbort(0x601, 0x6060, 0, 0x06090030);
  EXPECT_EQ(ab.data[0], 0x80);
  EXPECT_EQ(ab.data[7], 0x06);
  EXPECT_EQ(ab.data[4], 0x30);
  const auto s = parseSdo(ab);
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->request);
  EXPECT_EQ(s->index, 0x6060);
  EXPECT_STREQ(sdoAbortName(0x06020000), "object does not exist in the object dictionary");
}

TEST(CanOpen, PdoCodecFromMappingTables) {
  EXPECT_EQ((PdoEntry{kControlword, 0, 16}.mappingValue()), 0x60400010u);
  EXPECT_EQ((PdoEntry{kPositionActual, 0, 32}.mappingValue()), 0x60640020u);
  const PdoMapping t1 = defaultTpdo1(4), t2 = defaultTpdo2(4), r1 = defaultRpdo1(4);
  EXPECT_EQ(t1.cob_id, 0x184u);
  EXPECT_EQ(t2.cob_id, 0x284u);
  EXPECT_EQ(r1.cob_id, 0x204u);
  EXPECT_EQ(t1.bytes(), 6u);
  EXPECT_EQ(t2.bytes(), 6u);
  EXPECT_EQ(r1.bytes(), 4u);
  ProcessImage img;
  for (auto [i, s] : {std::pair{kStatusword, 0},
                      {kPositionActual, 0},
                      {kVelocityActual, 0},
                      {kTorqueActual, 0},
                      {kControlword, 0},
                      {kTargetTorque, 0}}) {
    ASSERT_TRUE(img.declare(i, static_cast<std::uint8_t>(s)));
  }
  EXPECT_FALSE(img.declare(kStatusword, 0));  // twice
  img.setRaw(kStatusword, 0, 0x0627);
  img.setRaw(kPositionActual, 0, static_cast<std::uint32_t>(-123456));
  const CanFrame f = encodePdo(t1, img);
  ASSERT_EQ(f.len, 6);
  EXPECT_EQ(f.data[0], 0x27);
  EXPECT_EQ(f.data[1], 0x06);
  const std::int32_t pos = static_cast<std::int32_t>(f.data[2] | f.data[3] << 8 | f.data[4] << 16 |
                                                     static_cast<std::uint32_t>(f.data[5]) << 24);
  EXPECT_EQ(pos, -123456);
  ProcessImage back = img;
  back.setRaw(kStatusword, 0, 0);
  back.setRaw(kPositionActual, 0, 0);
  ASSERT_TRUE(decodePdo(t1, f, back));
  EXPECT_EQ(back.u16(kStatusword), 0x0627);
  EXPECT_EQ(back.i32(kPositionActual), -123456);
  // a 16-bit negative value: raw holds its 16 bits, i16() reads it signed
  img.setRaw(kTorqueActual, 0, static_cast<std::uint16_t>(-250));
  img.setRaw(kVelocityActual, 0, static_cast<std::uint32_t>(-7));
  const CanFrame g = encodePdo(t2, img);
  ASSERT_TRUE(decodePdo(t2, g, back));
  EXPECT_EQ(back.i16(kTorqueActual), -250);
  EXPECT_EQ(back.raw(kTorqueActual, 0), 0xFF06u);
  EXPECT_EQ(back.i32(kVelocityActual), -7);
  CanFrame short_frame = g;
  short_frame.len = 5;
  EXPECT_FALSE(decodePdo(t2, short_frame, back));
  // random round trips; no allocation
  std::mt19937 rng(1);
  ::hc::test::AllocGuard guard;
  for (int k = 0; k < 1000; ++k) {
    const auto sw = static_cast<std::uint16_t>(rng());
    const auto p = static_cast<std::int32_t>(rng());
    img.setRaw(kStatusword, 0, sw);
    img.setRaw(kPositionActual, 0, static_cast<std::uint32_t>(p));
    ASSERT_TRUE(decodePdo(t1, encodePdo(t1, img), back));
    ASSERT_EQ(back.u16(kStatusword), sw);
    ASSERT_EQ(back.i32(kPositionActual), p);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
}

// Entries that are not byte-aligned take the bit-by-bit path: against an
// independent packing into one little-endian 64-bit word.
TEST(CanOpen, PdoCodecPacksUnalignedEntries) {
  PdoMapping m;
  m.cob_id = 0x181;
  ASSERT_TRUE(m.entries.push_back({0x2001, 0, 4}));
  ASSERT_TRUE(m.entries.push_back({0x2002, 0, 16}));
  ASSERT_TRUE(m.entries.push_back({0x2003, 0, 12}));
  ASSERT_TRUE(m.entries.push_back({0x2004, 0, 8}));
  EXPECT_EQ(m.bytes(), 5u);
  ProcessImage img, back;
  for (std::uint16_t i = 0x2001; i <= 0x2004; ++i) {
    ASSERT_TRUE(img.declare(i, 0));
    ASSERT_TRUE(back.declare(i, 0));
  }
  std::mt19937 rng(7);
  for (int k = 0; k < 500; ++k) {
    const std::uint32_t a = rng() & 0xF, b = rng() & 0xFFFF, c = rng() & 0xFFF, d = rng() & 0xFF;
    img.setRaw(0x2001, 0, a);
    img.setRaw(0x2002, 0, b);
    img.setRaw(0x2003, 0, c);
    img.setRaw(0x2004, 0, d);
    const std::uint64_t word = a | static_cast<std::uint64_t>(b) << 4 |
                               static_cast<std::uint64_t>(c) << 20 |
                               static_cast<std::uint64_t>(d) << 32;
    const CanFrame f = encodePdo(m, img);
    for (int byte = 0; byte < 5; ++byte) {
      ASSERT_EQ(f.data[static_cast<std::size_t>(byte)], (word >> (8 * byte)) & 0xFF) << byte;
    }
    ASSERT_TRUE(decodePdo(m, f, back));
    ASSERT_EQ(back.raw(0x2001, 0), a);
    ASSERT_EQ(back.raw(0x2002, 0), b);
    ASSERT_EQ(back.raw(0x2003, 0), c);
    ASSERT_EQ(back.raw(0x2004, 0), d);
  }
}

TEST(Cia402, StatuswordDecodesEveryState) {
  using cia402::State;
  EXPECT_EQ(cia402::decodeStatusword(0x0000), State::kNotReadyToSwitchOn);
  EXPECT_EQ(cia402::decodeStatusword(0x0250), State::kSwitchOnDisabled);
  EXPECT_EQ(cia402::decodeStatusword(0x0231), State::kReadyToSwitchOn);
  EXPECT_EQ(cia402::decodeStatusword(0x0233), State::kSwitchedOn);
  EXPECT_EQ(cia402::decodeStatusword(0x0237), State::kOperationEnabled);
  EXPECT_EQ(cia402::decodeStatusword(0x0217), State::kQuickStopActive);
  EXPECT_EQ(cia402::decodeStatusword(0x021F), State::kFaultReactionActive);
  EXPECT_EQ(cia402::decodeStatusword(0x0218), State::kFault);
  for (State s : {State::kSwitchOnDisabled, State::kReadyToSwitchOn, State::kSwitchedOn,
                  State::kOperationEnabled, State::kQuickStopActive, State::kFault,
                  State::kFaultReactionActive}) {
    EXPECT_EQ(cia402::decodeStatusword(cia402::statuswordFor(s)), s) << cia402::stateName(s);
  }
}

// The master's controlword sequence against the drive-side transitions: from
// switch on disabled to operation enabled in 3 cycles (0x06, 0x07, 0x0F); quick
// stop; a fault is left only by a fault-reset edge.
TEST(Cia402, MasterSequenceDrivesTheDriveStateMachine) {
  using cia402::Goal;
  using cia402::State;
  State s = State::kSwitchOnDisabled;
  std::uint16_t cw = 0;
  std::vector<std::uint16_t> sent;
  for (int k = 0; k < 5 && s != State::kOperationEnabled; ++k) {
    const std::uint16_t next = cia402::nextControlword(s, Goal::kEnabled, false, cw);
    sent.push_back(next);
    s = cia402::applyControlword(s, next, cw);
    cw = next;
  }
  EXPECT_EQ(s, State::kOperationEnabled);
  EXPECT_EQ(sent, (std::vector<std::uint16_t>{0x06, 0x07, 0x0F}));
  std::uint16_t q = cia402::nextControlword(s, Goal::kQuickStop, false, cw);
  EXPECT_EQ(q, 0x02);
  s = cia402::applyControlword(s, q, cw);
  EXPECT_EQ(s, State::kQuickStopActive);
  s = cia402::applyControlword(s, cia402::nextControlword(s, Goal::kDisabled, false, q), q);
  EXPECT_EQ(s, State::kSwitchOnDisabled);
  // fault: no reset requested -> stays; reset -> rising edge of bit 7
  s = State::kFault;
  cw = cia402::nextControlword(s, Goal::kEnabled, false, 0);
  EXPECT_EQ(cia402::applyControlword(s, cw, 0), State::kFault);
  const std::uint16_t r = cia402::nextControlword(s, Goal::kEnabled, true, cw);
  EXPECT_EQ(r, 0x80);
  EXPECT_EQ(cia402::applyControlword(s, r, cw), State::kSwitchOnDisabled);
  // bit 7 already high: no edge, the master first drops it
  EXPECT_EQ(cia402::applyControlword(State::kFault, 0x80, 0x80), State::kFault);
  EXPECT_EQ(cia402::nextControlword(State::kFault, Goal::kEnabled, true, 0x80), 0x00);
}

TEST(CanOpen, MasterHeartbeatConsumerEntryAndReactionNames) {
  // CiA 301 1016h: node id in bits 23..16, time [ms] in bits 15..0
  EXPECT_EQ(canopen::consumerHeartbeatEntry(127, 50), 0x007F0032u);
  EXPECT_EQ(canopen::consumerHeartbeatEntry(1, 0xFFFF), 0x0001FFFFu);
  const CanFrame hb = canopen::heartbeatFrame(127, canopen::NmtState::kOperational);
  EXPECT_EQ(hb.id, 0x77Fu);
  ASSERT_EQ(hb.len, 1);
  EXPECT_EQ(hb.data[0], 0x05);
  EXPECT_STREQ(canopen::emcyClassName(canopen::kEmcyHeartbeatError), "communication");
  for (const auto r :
       {canopen::CommErrorReaction::kNoAction, canopen::CommErrorReaction::kFaultSignal,
        canopen::CommErrorReaction::kDisableVoltage, canopen::CommErrorReaction::kQuickStop}) {
    const auto back = canopen::parseCommErrorReaction(canopen::commErrorReactionName(r));
    ASSERT_TRUE(back) << canopen::commErrorReactionName(r);
    EXPECT_EQ(*back, r);
  }
  EXPECT_EQ(static_cast<int>(canopen::CommErrorReaction::kQuickStop), 3);  // CiA 402 6007h
  EXPECT_FALSE(canopen::parseCommErrorReaction("stop"));
  EXPECT_FALSE(canopen::parseCommErrorReaction(nullptr));
}

TEST(Cia402, ScalingToSiUnits) {
  cia402::Scaling sc;  // 4096 counts/rev, gear 100, rated 1000 mN·m
  const double per_count = 2.0 * std::numbers::pi / (4096.0 * 100.0);
  EXPECT_NEAR(sc.positionRad(409600), 2.0 * std::numbers::pi, 1e-12);
  EXPECT_NEAR(sc.positionRad(1), per_count, 1e-15);
  EXPECT_EQ(sc.positionCounts(sc.positionRad(-12345)), -12345);
  EXPECT_NEAR(sc.velocityRadS(409600), 2.0 * std::numbers::pi, 1e-12);
  // 1 per-mille of 1 N·m at the motor, ×100 at the joint = 0.1 N·m
  EXPECT_NEAR(sc.torqueNm(1), 0.1, 1e-12);
  EXPECT_EQ(sc.torquePermille(2.5), 25);
  EXPECT_EQ(sc.torquePermille(-0.04), 0);
  EXPECT_EQ(sc.torquePermille(1e9), 32767);  // saturated, never wrapped
  EXPECT_EQ(sc.torquePermille(std::nan("")), 0);
}

}  // namespace
}  // namespace hc::hal
