// The simulated CiA 402 drive (VirtualDrive) and DriveBus: NMT, SDO server
// (the client side written out frame by frame here, independent of the master's
// SDO client), PDO mapping rules, the CiA 402 state machine, the joint physics
// against the analytic solution, fault injection, no allocation in the cycle.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <ostream>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/hal/drive_bus.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/hal/virtual_drive.hpp"

namespace hc::hal {
namespace {

using canopen::NmtCommand;
using canopen::NmtState;
using cia402::State;

constexpr std::uint8_t kNode = 3;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kT0 = 5'000 * kMs;  // the test clock at power-on (not 0)

VirtualDriveConfig baseConfig() {
  VirtualDriveConfig c;
  c.node_id = kNode;
  return c;
}

// One drive, a clock and an outbox; helpers speak the protocol frame by frame.
struct Rig {
  explicit Rig(const VirtualDriveConfig& c = baseConfig()) : drive(c) {}

  VirtualDrive drive;
  FixedVector<CanFrame, 64> out;
  std::int64_t now = kT0;

  void powerOn() {
    drive.tick(now, out);
    out.clear();
  }
  void tick(std::int64_t dt_ns) {
    now += dt_ns;
    drive.tick(now, out);
  }
  void send(const CanFrame& f) { drive.handle(f, now, out); }
  std::vector<CanFrame> take() {
    std::vector<CanFrame> v(out.begin(), out.end());
    out.clear();
    return v;
  }
  std::vector<CanFrame> takeId(std::uint32_t id) {
    std::vector<CanFrame> v;
    for (const CanFrame& f : out) {
      if (f.id == id) v.push_back(f);
    }
    out.clear();
    return v;
  }

  // one SDO request → exactly one response (asserted), returned
  CanFrame sdo(const CanFrame& req) {
    out.clear();
    send(req);
    std::vector<CanFrame> r = take();
    EXPECT_EQ(r.size(), 1u);
    if (r.empty()) return CanFrame{};
    EXPECT_EQ(r[0].id, canopen::kSdoTxBase + kNode);
    EXPECT_EQ(r[0].len, 8);
    return r[0];
  }
  static std::uint32_t abortCode(const CanFrame& r) {
    if (r.data[0] != 0x80) return 0;
    return static_cast<std::uint32_t>(r.data[4] | r.data[5] << 8 | r.data[6] << 16 |
                                      r.data[7] << 24);
  }
  // expedited download of len bytes of v; returns 0 on success, else the abort code
  std::uint32_t write(std::uint16_t index, std::uint8_t sub, std::uint32_t v, std::size_t len) {
    std::uint8_t b[4];
    for (int i = 0; i < 4; ++i) b[i] = static_cast<std::uint8_t>(v >> (8 * i));
    const CanFrame r = sdo(canopen::sdoExpeditedDownload(kNode, index, sub, b, len));
    if (r.data[0] == 0x60) {
      EXPECT_EQ(r.data[1] | r.data[2] << 8, index);
      EXPECT_EQ(r.data[3], sub);
      return 0;
    }
    const std::uint32_t ac = abortCode(r);
    EXPECT_NE(ac, 0u) << "neither a download response nor an abort";
    return ac;
  }
  // expedited upload; returns 0 and the value and its length, else the abort code
  std::uint32_t read(std::uint16_t index, std::uint8_t sub, std::uint32_t& v, std::size_t& len) {
    const CanFrame r = sdo(canopen::sdoInitiateUpload(kNode, index, sub));
    if (r.data[0] == 0x80) return abortCode(r);
    EXPECT_EQ(r.data[0] & 0xF3, 0x43) << "not an expedited upload response";
    len = 4 - ((r.data[0] >> 2) & 3);
    v = 0;
    for (std::size_t i = 0; i < len; ++i) v |= static_cast<std::uint32_t>(r.data[4 + i]) << (8 * i);
    return 0;
  }
  std::uint32_t readValue(std::uint16_t index, std::uint8_t sub = 0) {
    std::uint32_t v = 0;
    std::size_t len = 0;
    EXPECT_EQ(read(index, sub, v, len), 0u) << std::hex << index << ":" << int(sub);
    return v;
  }
  void nmt(NmtCommand c, std::uint8_t node = kNode) { send(canopen::nmtFrame(c, node)); }
  // RPDO1 (default mapping: controlword, target torque) then SYNC; returns what followed
  std::vector<CanFrame> cycle(std::uint16_t cw, std::int16_t torque, std::int64_t dt = kMs) {
    now += dt;
    drive.tick(now, out);
    CanFrame r;
    r.id = canopen::kRpdoBase[0] + kNode;
    r.len = 4;
    r.data[0] = static_cast<std::uint8_t>(cw);
    r.data[1] = static_cast<std::uint8_t>(cw >> 8);
    r.data[2] = static_cast<std::uint8_t>(torque);
    r.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(torque) >> 8);
    send(r);
    send(canopen::syncFrame());
    return take();
  }
  void enable() {
    nmt(NmtCommand::kStart);
    cycle(cia402::kCwShutdown, 0);
    cycle(cia402::kCwSwitchOn, 0);
    cycle(cia402::kCwEnableOperation, 0);
    out.clear();
    ASSERT_EQ(drive.driveState(), State::kOperationEnabled);
  }
};

std::uint16_t le16(const CanFrame& f, std::size_t at) {
  return static_cast<std::uint16_t>(f.data[at] | f.data[at + 1] << 8);
}
std::int32_t le32s(const CanFrame& f, std::size_t at) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(f.data[at]) |
                                   static_cast<std::uint32_t>(f.data[at + 1]) << 8 |
                                   static_cast<std::uint32_t>(f.data[at + 2]) << 16 |
                                   static_cast<std::uint32_t>(f.data[at + 3]) << 24);
}
const CanFrame* findId(const std::vector<CanFrame>& v, std::uint32_t id) {
  for (const CanFrame& f : v) {
    if (f.id == id) return &f;
  }
  return nullptr;
}

// ---- NMT ------------------------------------------------------------------------------

TEST(VirtualDrive, BootUpFrameThenPreOperationalAndHeartbeats) {
  Rig rig;
  EXPECT_FALSE(rig.drive.poweredOn());
  rig.drive.tick(rig.now, rig.out);
  std::vector<CanFrame> f = rig.take();
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].id, 0x700u + kNode);
  EXPECT_EQ(f[0].len, 1);
  EXPECT_EQ(f[0].data[0], 0x00);  // boot-up
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kPreOperational);
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);

  // heartbeat producer 100 ms by default: one at +100 ms, one at +200 ms
  for (int i = 0; i < 99; ++i) rig.tick(kMs);
  EXPECT_TRUE(rig.take().empty());
  rig.tick(kMs);
  f = rig.take();
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].id, 0x700u + kNode);
  EXPECT_EQ(f[0].data[0], 0x7F);
  for (int i = 0; i < 100; ++i) rig.tick(kMs);
  EXPECT_EQ(rig.takeId(0x700u + kNode).size(), 1u);
}

TEST(VirtualDrive, NmtTransitions) {
  Rig rig;
  rig.powerOn();
  auto heartbeatState = [&] {
    EXPECT_EQ(rig.write(canopen::kHeartbeatProducerTime, 0, 1, 2), 0u);  // 1 ms
    rig.tick(kMs);
    const std::vector<CanFrame> hb = rig.takeId(0x700u + kNode);
    EXPECT_EQ(hb.size(), 1u);
    return hb.empty() ? 0xFF : hb[0].data[0];
  };
  // another node's command is ignored, ours and broadcast (0) are obeyed
  rig.nmt(NmtCommand::kStart, kNode + 1);
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kPreOperational);
  rig.nmt(NmtCommand::kStart);
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kOperational);
  EXPECT_EQ(heartbeatState(), 0x05);
  rig.nmt(NmtCommand::kPreOperational, 0);
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kPreOperational);
  EXPECT_EQ(heartbeatState(), 0x7F);
  rig.nmt(NmtCommand::kStop);
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kStopped);
  rig.tick(kMs);
  const std::vector<CanFrame> hb = rig.takeId(0x700u + kNode);
  ASSERT_EQ(hb.size(), 1u);
  EXPECT_EQ(hb[0].data[0], 0x04);
  // stopped: no SDO answer, no PDO
  rig.send(canopen::sdoInitiateUpload(kNode, canopen::kDeviceType, 0));
  rig.send(canopen::syncFrame());
  EXPECT_TRUE(rig.take().empty());

  // pre-operational: SDO yes, PDOs no
  rig.nmt(NmtCommand::kPreOperational);
  EXPECT_EQ(rig.readValue(canopen::kDeviceType), canopen::kDeviceTypeCia402Servo);
  rig.send(canopen::syncFrame());
  EXPECT_TRUE(rig.take().empty());
  // operational: TPDO1 and TPDO2 at SYNC
  rig.nmt(NmtCommand::kStart);
  rig.send(canopen::syncFrame());
  std::vector<CanFrame> pdo = rig.take();
  EXPECT_NE(findId(pdo, 0x180u + kNode), nullptr);
  EXPECT_NE(findId(pdo, 0x280u + kNode), nullptr);

  // reset communication: boot-up, pre-operational, 0x1017 back to 100, 0x2000 kept
  const std::uint8_t s[3] = {'a', 'b', 'c'};
  EXPECT_EQ(rig.sdo(canopen::sdoExpeditedDownload(kNode, 0x2000, 0, s, 3)).data[0], 0x60);
  rig.nmt(NmtCommand::kResetCommunication);
  std::vector<CanFrame> boot = rig.take();
  ASSERT_EQ(boot.size(), 1u);
  EXPECT_EQ(boot[0].id, 0x700u + kNode);
  EXPECT_EQ(boot[0].data[0], 0x00);
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kPreOperational);
  EXPECT_EQ(rig.readValue(canopen::kHeartbeatProducerTime), 100u);
  EXPECT_EQ(rig.readValue(0x2000), 0x00636261u);

  // reset node: the application objects too
  rig.nmt(NmtCommand::kResetNode, 0);
  boot = rig.take();
  ASSERT_EQ(boot.size(), 1u);
  EXPECT_EQ(boot[0].data[0], 0x00);
  const CanFrame r = rig.sdo(canopen::sdoInitiateUpload(kNode, 0x2000, 0));
  EXPECT_EQ(r.data[0], 0x41);  // empty string: a segmented upload of size 0
  EXPECT_EQ(le32s(r, 4), 0);
}

TEST(VirtualDrive, ResetNodeRestoresPdoMappingAndDriveState) {
  Rig rig;
  rig.powerOn();
  rig.enable();
  EXPECT_EQ(rig.write(0x1800, 1, 0x80000000u | (0x180 + kNode), 4), 0u);
  EXPECT_EQ(rig.write(0x1A00, 0, 0, 1), 0u);
  rig.nmt(NmtCommand::kResetNode);
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);
  EXPECT_EQ(rig.readValue(0x1800, 1), 0x180u + kNode);
  EXPECT_EQ(rig.readValue(0x1A00, 0), 2u);
  EXPECT_EQ(rig.readValue(0x1A00, 1), 0x60410010u);
  EXPECT_EQ(rig.readValue(0x1A00, 2), 0x60640020u);
}

// ---- SDO --------------------------------------------------------------------------

TEST(VirtualDrive, SdoExpeditedReadOfEachType) {
  Rig rig;
  rig.powerOn();
  std::uint32_t v = 0;
  std::size_t len = 0;
  ASSERT_EQ(rig.read(canopen::kDeviceType, 0, v, len), 0u);  // u32
  EXPECT_EQ(len, 4u);
  EXPECT_EQ(v, 0x00020192u);
  ASSERT_EQ(rig.read(canopen::kErrorRegister, 0, v, len), 0u);  // u8
  EXPECT_EQ(len, 1u);
  EXPECT_EQ(v, 0u);
  ASSERT_EQ(rig.read(canopen::kHeartbeatProducerTime, 0, v, len), 0u);  // u16
  EXPECT_EQ(len, 2u);
  EXPECT_EQ(v, 100u);
  ASSERT_EQ(rig.read(canopen::kModesOfOperationDisplay, 0, v, len), 0u);  // i8
  EXPECT_EQ(len, 1u);
  EXPECT_EQ(v, 10u);
  ASSERT_EQ(rig.read(canopen::kTorqueActual, 0, v, len), 0u);  // i16
  EXPECT_EQ(len, 2u);
  ASSERT_EQ(rig.read(canopen::kPositionActual, 0, v, len), 0u);  // i32
  EXPECT_EQ(len, 4u);
  EXPECT_EQ(v, 0u);
  ASSERT_EQ(rig.read(canopen::kStatusword, 0, v, len), 0u);
  EXPECT_EQ(cia402::decodeStatusword(static_cast<std::uint16_t>(v)), State::kSwitchOnDisabled);
  EXPECT_EQ(rig.readValue(canopen::kIdentity, 0), 4u);
  EXPECT_EQ(rig.readValue(canopen::kIdentity, 4), kNode);  // serial = node id
  EXPECT_EQ(rig.readValue(canopen::kIdentity, 1), baseConfig().vendor_id);
  EXPECT_EQ(rig.readValue(canopen::kRatedTorque), 1000u);
  EXPECT_EQ(rig.readValue(0x1400, 0), 2u);
  EXPECT_EQ(rig.readValue(0x1400, 1), 0x200u + kNode);
  EXPECT_EQ(rig.readValue(0x1401, 1), 0x80000300u + kNode);
  EXPECT_EQ(rig.readValue(0x1800, 2), 1u);
  EXPECT_EQ(rig.readValue(0x1600, 0), 2u);
  EXPECT_EQ(rig.readValue(0x1600, 1), 0x60400010u);
  EXPECT_EQ(rig.readValue(0x1600, 2), 0x60710010u);
  EXPECT_EQ(rig.readValue(0x1A01, 1), 0x606C0020u);
  EXPECT_EQ(rig.readValue(0x1A01, 2), 0x60770010u);
}

TEST(VirtualDrive, SdoExpeditedWriteOfEachType) {
  Rig rig;
  rig.powerOn();
  EXPECT_EQ(rig.write(canopen::kHeartbeatProducerTime, 0, 50, 2), 0u);  // u16
  EXPECT_EQ(rig.readValue(canopen::kHeartbeatProducerTime), 50u);
  EXPECT_EQ(rig.write(0x1800, 2, 2, 1), 0u);  // u8
  EXPECT_EQ(rig.readValue(0x1800, 2), 2u);
  EXPECT_EQ(rig.write(0x1801, 1, 0x80000281u, 4), 0u);  // u32
  EXPECT_EQ(rig.readValue(0x1801, 1), 0x80000281u);
  EXPECT_EQ(rig.write(canopen::kModesOfOperation, 0, 10, 1), 0u);                            // i8
  EXPECT_EQ(rig.write(canopen::kTargetTorque, 0, static_cast<std::uint16_t>(-123), 2), 0u);  // i16
  EXPECT_EQ(static_cast<std::int16_t>(rig.readValue(canopen::kTargetTorque)), -123);
  EXPECT_EQ(rig.write(canopen::kControlword, 0, cia402::kCwShutdown, 2), 0u);
  EXPECT_EQ(rig.drive.driveState(), State::kReadyToSwitchOn);  // an SDO controlword acts at once
  // a visible string, expedited (4 bytes)
  EXPECT_EQ(rig.write(0x2000, 0, 0x74736574u, 4), 0u);
  EXPECT_EQ(rig.readValue(0x2000), 0x74736574u);
  // the heartbeat period written is the one used: next heartbeat 50 ms after the write
  rig.out.clear();
  for (int i = 0; i < 49; ++i) rig.tick(kMs);
  EXPECT_TRUE(rig.takeId(0x700u + kNode).empty());
  rig.tick(kMs);
  EXPECT_EQ(rig.takeId(0x700u + kNode).size(), 1u);
}

// 0x6076, 0x608F and 0x6091 say the drive's scaling: from its config (a
// fractional gear as a ratio), read-only, each optional.
TEST(VirtualDrive, ScalingObjectsFromItsConfigOrAbsent) {
  VirtualDriveConfig c = baseConfig();
  c.scaling.counts_per_rev = 2048.0;
  c.scaling.gear_ratio = 50.5;
  c.scaling.rated_torque_mnm = 350.0;
  Rig rig(c);
  rig.powerOn();
  EXPECT_EQ(rig.readValue(canopen::kEncoderResolution, 0), 2u);
  EXPECT_EQ(rig.readValue(canopen::kEncoderResolution, 1), 2048u);
  EXPECT_EQ(rig.readValue(canopen::kEncoderResolution, 2), 1u);
  EXPECT_EQ(rig.readValue(canopen::kGearRatio, 0), 2u);
  EXPECT_EQ(rig.readValue(canopen::kGearRatio, 1), 101u);
  EXPECT_EQ(rig.readValue(canopen::kGearRatio, 2), 2u);
  EXPECT_EQ(rig.readValue(canopen::kRatedTorque), 350u);
  std::uint32_t v = 0;
  std::size_t len = 0;
  EXPECT_EQ(rig.read(canopen::kGearRatio, 3, v, len), VirtualDrive::kAbortNoSub);
  EXPECT_EQ(rig.write(canopen::kGearRatio, 1, 100, 4), VirtualDrive::kAbortReadOnly);
  EXPECT_EQ(rig.write(canopen::kEncoderResolution, 1, 4096, 4), VirtualDrive::kAbortReadOnly);
  // given values are reported as they are
  c.gear_ratio = {7, 3};
  Rig given(c);
  given.powerOn();
  EXPECT_EQ(given.readValue(canopen::kGearRatio, 1), 7u);
  EXPECT_EQ(given.readValue(canopen::kGearRatio, 2), 3u);
  // a drive without them
  c.encoder_resolution_object = false;
  c.gear_ratio_object = false;
  c.rated_torque_object = false;
  Rig none(c);
  none.powerOn();
  EXPECT_EQ(none.read(canopen::kEncoderResolution, 1, v, len), VirtualDrive::kAbortNoObject);
  EXPECT_EQ(none.read(canopen::kGearRatio, 1, v, len), VirtualDrive::kAbortNoObject);
  EXPECT_EQ(none.read(canopen::kRatedTorque, 0, v, len), VirtualDrive::kAbortNoObject);
}

// Direction and zero offset: the physics is the joint's angle, the drive counts it
// the other way round from its own zero.
TEST(VirtualDrive, ReportsCountsByItsDirectionAndZeroOffset) {
  VirtualDriveConfig c = baseConfig();
  c.scaling.direction = -1;
  c.scaling.zero_offset_rad = 0.5;
  c.physics.initial_position_rad = 0.7;
  Rig rig(c);
  rig.powerOn();
  const double counts = -(0.7 - 0.5) / (2.0 * std::numbers::pi) * 4096.0 * 100.0;
  EXPECT_EQ(static_cast<std::int32_t>(rig.readValue(canopen::kPositionActual)),
            static_cast<std::int32_t>(std::lround(counts)));
  c.scaling.direction = 0;
  EXPECT_NE(validateDriveConfig(c), nullptr);
}

TEST(VirtualDrive, SegmentedUploadOfDeviceName) {
  Rig rig;
  rig.powerOn();
  CanFrame r = rig.sdo(canopen::sdoInitiateUpload(kNode, 0x1008, 0));
  ASSERT_EQ(r.data[0], 0x41);  // segmented, size indicated
  EXPECT_EQ(r.data[1] | r.data[2] << 8, 0x1008);
  EXPECT_EQ(r.data[3], 0);
  const std::uint32_t size = static_cast<std::uint32_t>(le32s(r, 4));
  EXPECT_EQ(size, 16u);
  std::string name;
  bool toggle = false;
  for (int seg = 0; seg < 10; ++seg) {
    CanFrame q;
    q.id = 0x600 + kNode;
    q.len = 8;
    q.data[0] = toggle ? 0x70 : 0x60;
    r = rig.sdo(q);
    ASSERT_EQ(r.data[0] & 0xE0, 0x00) << "an upload segment response";
    EXPECT_EQ((r.data[0] & 0x10) != 0, toggle);
    const int n = 7 - ((r.data[0] >> 1) & 7);
    for (int i = 0; i < n; ++i) name.push_back(static_cast<char>(r.data[1 + i]));
    toggle = !toggle;
    if (r.data[0] & 0x01) break;
  }
  EXPECT_EQ(name, "hc-exo-sim drive");
  EXPECT_EQ(name.size(), size);
  // the last segment carried 2 bytes: 0x00 | (5 << 1) | 1
  EXPECT_EQ(r.data[0], 0x0B);
}

TEST(VirtualDrive, SegmentedDownloadIntoManufacturerString) {
  Rig rig;
  rig.powerOn();
  const std::string text = "exoskeleton right arm";  // 21 bytes: 7 + 7 + 7
  CanFrame r = rig.sdo(canopen::sdoInitiateSegmentedDownload(
      kNode, 0x2000, 0, static_cast<std::uint32_t>(text.size())));
  ASSERT_EQ(r.data[0], 0x60);
  EXPECT_EQ(r.data[1] | r.data[2] << 8, 0x2000);
  bool toggle = false;
  for (std::size_t at = 0; at < text.size(); at += 7) {
    const std::size_t n = std::min<std::size_t>(7, text.size() - at);
    const bool last = at + n >= text.size();
    CanFrame q;
    q.id = 0x600 + kNode;
    q.len = 8;
    q.data[0] = static_cast<std::uint8_t>((toggle ? 0x10 : 0) | (7 - n) << 1 | (last ? 1 : 0));
    std::memcpy(&q.data[1], text.data() + at, n);
    r = rig.sdo(q);
    EXPECT_EQ(r.data[0], toggle ? 0x30 : 0x20);
    toggle = !toggle;
  }
  // read back (segmented upload, written out as well)
  r = rig.sdo(canopen::sdoInitiateUpload(kNode, 0x2000, 0));
  ASSERT_EQ(r.data[0], 0x41);
  EXPECT_EQ(le32s(r, 4), 21);
  std::string back;
  toggle = false;
  for (int seg = 0; seg < 5; ++seg) {
    r = rig.sdo(canopen::sdoUploadSegmentRequest(kNode, toggle));
    const int n = 7 - ((r.data[0] >> 1) & 7);
    for (int i = 0; i < n; ++i) back.push_back(static_cast<char>(r.data[1 + i]));
    toggle = !toggle;
    if (r.data[0] & 1) break;
  }
  EXPECT_EQ(back, text);

  // a short last segment: "abcdefghij" = 7 + 3, with the unused-byte count
  const std::string s2 = "abcdefghij";
  EXPECT_EQ(rig.sdo(canopen::sdoInitiateSegmentedDownload(kNode, 0x2000, 0, 10)).data[0], 0x60);
  EXPECT_EQ(rig.sdo(canopen::sdoDownloadSegment(
                        kNode, false, reinterpret_cast<const std::uint8_t*>(s2.data()), 7, false))
                .data[0],
            0x20);
  EXPECT_EQ(rig.sdo(canopen::sdoDownloadSegment(
                        kNode, true, reinterpret_cast<const std::uint8_t*>(s2.data() + 7), 3, true))
                .data[0],
            0x30);
  r = rig.sdo(canopen::sdoInitiateUpload(kNode, 0x2000, 0));
  EXPECT_EQ(le32s(r, 4), 10);
}

TEST(VirtualDrive, SdoAbortCodes) {
  Rig rig;
  rig.powerOn();
  std::uint32_t v = 0;
  std::size_t len = 0;
  EXPECT_EQ(rig.read(0x1234, 0, v, len), 0x06020000u);                // unknown object
  EXPECT_EQ(rig.read(canopen::kIdentity, 5, v, len), 0x06090011u);    // unknown sub
  EXPECT_EQ(rig.read(canopen::kDeviceType, 1, v, len), 0x06090011u);  // unknown sub
  EXPECT_EQ(rig.write(canopen::kDeviceType, 0, 1, 4), 0x06010002u);   // read-only
  EXPECT_EQ(rig.write(canopen::kStatusword, 0, 1, 2), 0x06010002u);
  EXPECT_EQ(rig.write(canopen::kIdentity, 0, 4, 1), 0x06010002u);
  EXPECT_EQ(rig.write(0x1400, 0, 2, 1), 0x06010002u);
  EXPECT_EQ(rig.write(0x1234, 0, 1, 4), 0x06020000u);
  EXPECT_EQ(rig.write(canopen::kHeartbeatProducerTime, 0, 100, 4), 0x06070010u);  // length
  EXPECT_EQ(rig.write(canopen::kControlword, 0, 6, 1), 0x06070010u);
  EXPECT_EQ(rig.write(canopen::kModesOfOperation, 0, 8, 1), 0x06090030u);  // CSP: not supported
  // the abort names the object
  CanFrame bad;
  bad.id = 0x600 + kNode;
  bad.len = 8;
  bad.data[0] = 0xE0;  // ccs 7
  bad.data[1] = 0x00;
  bad.data[2] = 0x10;
  CanFrame r = rig.sdo(bad);
  EXPECT_EQ(Rig::abortCode(r), 0x05040001u);  // bad command specifier
  EXPECT_EQ(r.data[1] | r.data[2] << 8, 0x1000);
  bad.data[0] = 0xC0;  // block download: not supported
  EXPECT_EQ(Rig::abortCode(rig.sdo(bad)), 0x05040001u);
  // a segment with no transfer in progress
  EXPECT_EQ(Rig::abortCode(rig.sdo(canopen::sdoUploadSegmentRequest(kNode, false))), 0x05040001u);
  // toggle errors, upload and download
  ASSERT_EQ(rig.sdo(canopen::sdoInitiateUpload(kNode, 0x1008, 0)).data[0], 0x41);
  EXPECT_EQ(rig.sdo(canopen::sdoUploadSegmentRequest(kNode, false)).data[0] & 0x10, 0);
  r = rig.sdo(canopen::sdoUploadSegmentRequest(kNode, false));  // toggle should be 1
  EXPECT_EQ(Rig::abortCode(r), 0x05030000u);
  EXPECT_EQ(r.data[1] | r.data[2] << 8, 0x1008);
  const std::uint8_t d[7] = {1, 2, 3, 4, 5, 6, 7};
  ASSERT_EQ(rig.sdo(canopen::sdoInitiateSegmentedDownload(kNode, 0x2000, 0, 14)).data[0], 0x60);
  EXPECT_EQ(Rig::abortCode(rig.sdo(canopen::sdoDownloadSegment(kNode, true, d, 7, false))),
            0x05030000u);
  // the transfer is over after an abort
  EXPECT_EQ(Rig::abortCode(rig.sdo(canopen::sdoDownloadSegment(kNode, false, d, 7, false))),
            0x05040001u);
  // segmented download whose total differs from the indicated size
  ASSERT_EQ(rig.sdo(canopen::sdoInitiateSegmentedDownload(kNode, 0x2000, 0, 10)).data[0], 0x60);
  EXPECT_EQ(Rig::abortCode(rig.sdo(canopen::sdoDownloadSegment(kNode, false, d, 7, true))),
            0x06070010u);
  // too long for the string
  EXPECT_EQ(Rig::abortCode(rig.sdo(canopen::sdoInitiateSegmentedDownload(kNode, 0x2000, 0, 200))),
            0x06070012u);
  // a client abort ends a transfer silently
  ASSERT_EQ(rig.sdo(canopen::sdoInitiateUpload(kNode, 0x1008, 0)).data[0], 0x41);
  rig.send(canopen::sdoAbort(0x600 + kNode, 0x1008, 0, 0x05040000));
  EXPECT_TRUE(rig.take().empty());
  EXPECT_EQ(Rig::abortCode(rig.sdo(canopen::sdoUploadSegmentRequest(kNode, false))), 0x05040001u);
  EXPECT_GE(rig.drive.counters().sdo_aborts, 18u);
}

// ---- PDO mapping ------------------------------------------------------------------------

TEST(VirtualDrive, PdoRemapInTheRightOrderIsAccepted) {
  Rig rig;
  rig.powerOn();
  // TPDO1 := statusword + torque actual (4 bytes), transmitted every 2nd SYNC
  EXPECT_EQ(rig.write(0x1800, 1, 0x80000000u | (0x180 + kNode), 4), 0u);  // 1. invalidate
  EXPECT_EQ(rig.write(0x1A00, 0, 0, 1), 0u);                              // 2. sub0 = 0
  EXPECT_EQ(rig.write(0x1A00, 1, 0x60410010u, 4), 0u);                    // 3. entries
  EXPECT_EQ(rig.write(0x1A00, 2, 0x60770010u, 4), 0u);
  EXPECT_EQ(rig.write(0x1A00, 0, 2, 1), 0u);               // 4. sub0 = N
  EXPECT_EQ(rig.write(0x1800, 2, 2, 1), 0u);               // transmission type 2
  EXPECT_EQ(rig.write(0x1800, 1, 0x180u + kNode, 4), 0u);  // 5. valid
  // RPDO2 := modes of operation (1 byte)
  EXPECT_EQ(rig.write(0x1601, 0, 0, 1), 0u);  // already invalid, sub0 already 0
  EXPECT_EQ(rig.write(0x1601, 1, 0x60600008u, 4), 0u);
  EXPECT_EQ(rig.write(0x1601, 0, 1, 1), 0u);
  EXPECT_EQ(rig.write(0x1401, 1, 0x300u + kNode, 4), 0u);
  EXPECT_TRUE(rig.drive.rpdoValid(1));
  EXPECT_EQ(rig.drive.rpdo(1).bytes(), 1u);

  rig.nmt(NmtCommand::kStart);
  rig.send(canopen::syncFrame());
  std::vector<CanFrame> f = rig.take();
  EXPECT_EQ(findId(f, 0x180u + kNode), nullptr);  // every 2nd SYNC
  ASSERT_NE(findId(f, 0x280u + kNode), nullptr);
  rig.send(canopen::syncFrame());
  f = rig.take();
  const CanFrame* t1 = findId(f, 0x180u + kNode);
  ASSERT_NE(t1, nullptr);
  EXPECT_EQ(t1->len, 4);
  EXPECT_EQ(cia402::decodeStatusword(le16(*t1, 0)), State::kSwitchOnDisabled);
  EXPECT_EQ(le16(*t1, 2), 0);
  // the new RPDO2 is received (mode 10 is taken; the drive keeps 10 for anything else)
  CanFrame r2;
  r2.id = 0x300 + kNode;
  r2.len = 1;
  r2.data[0] = 10;
  rig.send(r2);
  EXPECT_EQ(rig.drive.counters().rpdos, 1u);
}

TEST(VirtualDrive, PdoRemapInTheWrongOrderIsRefused) {
  Rig rig;
  rig.powerOn();
  // the PDO is valid: neither sub0 nor entries may change (0x08000022)
  EXPECT_EQ(rig.write(0x1A00, 0, 0, 1), 0x08000022u);
  EXPECT_EQ(rig.write(0x1A00, 1, 0x60410010u, 4), 0x08000022u);
  EXPECT_EQ(rig.write(0x1600, 1, 0x60400010u, 4), 0x08000022u);
  // its COB-ID may not change while valid (0x06090030)
  EXPECT_EQ(rig.write(0x1800, 1, 0x190u + kNode, 4), 0x06090030u);
  // invalid, but sub0 != 0: entries refused (0x06040043)
  EXPECT_EQ(rig.write(0x1800, 1, 0x80000000u | (0x180 + kNode), 4), 0u);
  EXPECT_EQ(rig.write(0x1A00, 1, 0x60410010u, 4), 0x06040043u);
  EXPECT_EQ(rig.write(0x1A00, 0, 0, 1), 0u);
  // entries that cannot be mapped
  EXPECT_EQ(rig.write(0x1A00, 1, 0x12340010u, 4), 0x06020000u);  // no such object
  EXPECT_EQ(rig.write(0x1A00, 1, 0x10000020u, 4), 0x06040041u);  // 0x1000 is not mappable
  EXPECT_EQ(rig.write(0x1A00, 1, 0x60410020u, 4), 0x06040041u);  // statusword is 16 bits
  EXPECT_EQ(rig.write(0x1600, 1, 0x60410010u, 4), 0x08000022u);  // RPDO1 still valid
  EXPECT_EQ(rig.write(0x1400, 1, 0x80000200u + kNode, 4), 0u);
  EXPECT_EQ(rig.write(0x1600, 0, 0, 1), 0u);
  EXPECT_EQ(rig.write(0x1600, 1, 0x60410010u, 4), 0x06040041u);  // read-only into an RPDO
  // too many, too long
  EXPECT_EQ(rig.write(0x1A00, 0, 9, 1), 0x06040042u);
  EXPECT_EQ(rig.write(0x1A00, 1, 0x60640020u, 4), 0u);
  EXPECT_EQ(rig.write(0x1A00, 2, 0x606C0020u, 4), 0u);
  EXPECT_EQ(rig.write(0x1A00, 3, 0x60410010u, 4), 0u);
  EXPECT_EQ(rig.write(0x1A00, 0, 3, 1), 0x06040042u);  // 80 bits > 64
  EXPECT_EQ(rig.write(0x1A00, 0, 2, 1), 0u);
  // TPDO transmission types other than 1..240 are not supported
  EXPECT_EQ(rig.write(0x1800, 2, 0, 1), 0x06090030u);
  EXPECT_EQ(rig.write(0x1800, 2, 255, 1), 0x06090030u);
  EXPECT_EQ(rig.write(0x1800, 1, 0x180u + kNode, 4), 0u);
  EXPECT_EQ(rig.drive.tpdo(0).bytes(), 8u);
}

TEST(VirtualDrive, RpdoTakesEffectAtTheNextSyncAndWrongLengthIsReported) {
  Rig rig;
  rig.powerOn();
  rig.nmt(NmtCommand::kStart);
  CanFrame r;
  r.id = 0x200 + kNode;
  r.len = 4;
  r.data[0] = 0x06;
  rig.send(r);
  rig.tick(kMs);
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);  // not yet
  rig.send(canopen::syncFrame());
  EXPECT_EQ(rig.drive.driveState(), State::kReadyToSwitchOn);
  // TPDO1 at that SYNC reports the new state
  const std::vector<CanFrame> f = rig.take();
  const CanFrame* t1 = findId(f, 0x180u + kNode);
  ASSERT_NE(t1, nullptr);
  EXPECT_EQ(cia402::decodeStatusword(le16(*t1, 0)), State::kReadyToSwitchOn);
  // a 3-byte RPDO1: not processed, EMCY 0x8210
  r.len = 3;
  rig.send(r);
  const std::vector<CanFrame> e = rig.takeId(0x80u + kNode);
  ASSERT_EQ(e.size(), 1u);
  const auto emcy = canopen::parseEmcy(e[0]);
  ASSERT_TRUE(emcy);
  EXPECT_EQ(emcy->error_code, 0x8210);
  EXPECT_EQ(rig.drive.counters().rpdo_length_errors, 1u);
}

// ---- CiA 402 ----------------------------------------------------------------------------

TEST(VirtualDrive, StateMachineToOperationEnabledAndQuickStop) {
  Rig rig;
  rig.powerOn();
  rig.nmt(NmtCommand::kStart);
  auto stateOf = [&](const std::vector<CanFrame>& f) {
    const CanFrame* t1 = findId(f, 0x180u + kNode);
    EXPECT_NE(t1, nullptr);
    return t1 == nullptr ? State::kUnknown : cia402::decodeStatusword(le16(*t1, 0));
  };
  EXPECT_EQ(stateOf(rig.cycle(0x00, 0)), State::kSwitchOnDisabled);
  EXPECT_EQ(stateOf(rig.cycle(0x06, 0)), State::kReadyToSwitchOn);
  EXPECT_EQ(stateOf(rig.cycle(0x07, 0)), State::kSwitchedOn);
  EXPECT_EQ(stateOf(rig.cycle(0x0F, 0)), State::kOperationEnabled);
  EXPECT_EQ(rig.readValue(canopen::kStatusword) & 0x6F, 0x27u);
  // torque only in operation enabled
  rig.cycle(0x0F, 30);  // 30 ‰ = 3 N·m
  EXPECT_NEAR(rig.drive.motorTorqueNm(), 3.0, 1e-12);
  rig.cycle(0x0F, 30);
  EXPECT_GT(rig.drive.velocityRadS(), 0.0);
  // quick stop: torque 0 at once, then switch on disabled (after quick_stop_ns)
  std::vector<CanFrame> f = rig.cycle(cia402::kCwQuickStop, 30);
  EXPECT_EQ(stateOf(f), State::kQuickStopActive);
  const CanFrame* t2 = findId(f, 0x280u + kNode);
  ASSERT_NE(t2, nullptr);
  EXPECT_EQ(static_cast<std::int16_t>(le16(*t2, 4)), 0);  // torque actual 0
  rig.tick(kMs);
  EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
  for (int i = 0; i < 25; ++i) f = rig.cycle(cia402::kCwQuickStop, 30);
  EXPECT_EQ(stateOf(f), State::kSwitchOnDisabled);
  // and back up, then disable voltage from operation enabled
  rig.cycle(0x06, 0);
  rig.cycle(0x07, 0);
  EXPECT_EQ(stateOf(rig.cycle(0x0F, 0)), State::kOperationEnabled);
  EXPECT_EQ(stateOf(rig.cycle(0x07, 0)), State::kSwitchedOn);  // disable operation
  EXPECT_EQ(stateOf(rig.cycle(0x00, 0)), State::kSwitchOnDisabled);
}

TEST(VirtualDrive, FaultAndFaultReset) {
  Rig rig;
  rig.powerOn();
  rig.enable();
  rig.cycle(0x0F, 50);
  rig.drive.injectFault(0x2310, rig.now, rig.out);
  std::vector<CanFrame> e = rig.takeId(0x80u + kNode);
  ASSERT_EQ(e.size(), 1u);
  auto emcy = canopen::parseEmcy(e[0]);
  ASSERT_TRUE(emcy);
  EXPECT_EQ(emcy->error_code, 0x2310);
  EXPECT_EQ(emcy->error_register, 0x03);  // generic + current
  EXPECT_EQ(rig.drive.driveState(), State::kFaultReactionActive);
  EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
  EXPECT_EQ(rig.readValue(canopen::kErrorRegister), 0x03u);
  EXPECT_EQ(rig.readValue(0x603F), 0x2310u);
  // fault reaction done after 1 ms; the enable command is ignored in fault
  std::vector<CanFrame> f = rig.cycle(0x0F, 50, 2 * kMs);
  EXPECT_EQ(rig.drive.driveState(), State::kFault);
  const CanFrame* t1 = findId(f, 0x180u + kNode);
  ASSERT_NE(t1, nullptr);
  EXPECT_EQ(cia402::decodeStatusword(le16(*t1, 0)), State::kFault);
  rig.tick(kMs);
  EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
  // fault reset: the rising edge of bit 7
  f = rig.cycle(0x80, 0);
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);
  const CanFrame* reset = findId(f, 0x80u + kNode);
  ASSERT_NE(reset, nullptr);
  emcy = canopen::parseEmcy(*reset);
  ASSERT_TRUE(emcy);
  EXPECT_EQ(emcy->error_code, 0x0000);
  EXPECT_EQ(emcy->error_register, 0x00);
  EXPECT_EQ(rig.readValue(canopen::kErrorRegister), 0u);
  // held bit 7 is no new edge; the sequence enables again
  rig.cycle(0x80, 0);
  rig.cycle(0x06, 0);
  rig.cycle(0x07, 0);
  rig.cycle(0x0F, 0);
  EXPECT_EQ(rig.drive.driveState(), State::kOperationEnabled);
}

TEST(VirtualDrive, LeavingOperationalQuickStopsAnEnabledDrive) {
  Rig rig;
  rig.powerOn();
  rig.enable();
  rig.cycle(cia402::kCwEnableOperation, 200);
  ASSERT_GT(rig.drive.motorTorqueNm(), 0.0);
  rig.nmt(NmtCommand::kPreOperational);
  EXPECT_EQ(rig.drive.driveState(), State::kQuickStopActive);
  EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
  // the enable operation it still holds does not take it back (quick stop active
  // + 0x000F is transition 16): torque 0 to switch on disabled (quick stop 20 ms)
  for (int k = 0; k < 30; ++k) {
    rig.tick(kMs);
    EXPECT_NE(rig.drive.driveState(), State::kOperationEnabled) << k << " ms";
    EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0) << k << " ms";
  }
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);
}

// ---- physics -----------------------------------------------------------------------------

TEST(VirtualDrive, TpdosCarryTheActualValues) {
  Rig rig;
  rig.powerOn();
  rig.enable();
  std::vector<CanFrame> f;
  for (int i = 0; i < 100; ++i) f = rig.cycle(0x0F, 25);
  const cia402::Scaling& s = rig.drive.config().scaling;
  const CanFrame* t1 = findId(f, 0x180u + kNode);
  const CanFrame* t2 = findId(f, 0x280u + kNode);
  ASSERT_NE(t1, nullptr);
  ASSERT_NE(t2, nullptr);
  EXPECT_EQ(t1->len, 6);
  EXPECT_EQ(t2->len, 6);
  EXPECT_EQ(le32s(*t1, 2), s.positionCounts(rig.drive.positionRad()));
  EXPECT_GT(le32s(*t1, 2), 0);
  EXPECT_EQ(le32s(*t2, 0), s.velocityUnits(rig.drive.velocityRadS()));
  EXPECT_EQ(static_cast<std::int16_t>(le16(*t2, 4)), 25);
  EXPECT_NEAR(s.torqueNm(25), 2.5, 1e-12);
  // and the SDO view agrees
  EXPECT_EQ(static_cast<std::int32_t>(rig.readValue(canopen::kPositionActual)), le32s(*t1, 2));
}

// One run of a constant torque from rest for 0.5 s; the position and velocity the
// TPDOs report minus the analytic solution.
struct TorqueRun {
  double t = 0, q = 0, q_exact = 0, v = 0, v_exact = 0, vinf = 0, count = 0;
};
TorqueRun constantTorqueRun(Rig& rig, std::int16_t permille) {
  // I θ̈ = τ − b θ̇ − τ_c (θ̇ > 0): θ̇ = v∞ (1 − e^(−t/T)), θ = v∞ (t − T (1 − e^(−t/T))),
  // v∞ = (τ − τ_c) / b, T = I / b
  TorqueRun r;
  rig.powerOn();
  rig.enable();
  const JointPhysics& ph = rig.drive.config().physics;
  const cia402::Scaling& s = rig.drive.config().scaling;
  const double tau = s.torqueNm(permille);
  rig.cycle(0x0F, permille);  // takes effect at this SYNC
  const std::int64_t t0 = rig.drive.physicsTimeNs();
  EXPECT_EQ(rig.drive.positionRad(), 0.0);
  std::vector<CanFrame> f;
  for (int i = 0; i < 500; ++i) f = rig.cycle(0x0F, permille);
  r.t = static_cast<double>(rig.drive.physicsTimeNs() - t0) * 1e-9;
  const double T = ph.inertia_kg_m2 / ph.viscous_nm_s_per_rad;
  r.vinf = (tau - ph.coulomb_nm) / ph.viscous_nm_s_per_rad;
  r.v_exact = r.vinf * (1.0 - std::exp(-r.t / T));
  r.q_exact = r.vinf * (r.t - T * (1.0 - std::exp(-r.t / T)));
  const CanFrame* t1 = findId(f, 0x180u + kNode);
  const CanFrame* t2 = findId(f, 0x280u + kNode);
  EXPECT_NE(t1, nullptr);
  EXPECT_NE(t2, nullptr);
  if (t1 == nullptr || t2 == nullptr) return r;
  r.q = s.positionRad(le32s(*t1, 2));
  r.v = s.velocityRadS(le32s(*t2, 0));
  r.count = s.positionRad(1);
  std::printf(
      "constant torque %.3f N*m, step %.3f ms, t = %.4f s: position %.6f rad (analytic %.6f, "
      "error %.2e rad = %.1f counts), velocity %.5f rad/s (analytic %.5f, error %.2e)\n",
      tau, ph.step_s * 1e3, r.t, r.q, r.q_exact, r.q - r.q_exact, (r.q - r.q_exact) / r.count, r.v,
      r.v_exact, r.v - r.v_exact);
  return r;
}

TEST(VirtualDrive, ConstantTorqueMatchesTheAnalyticSolution) {
  Rig rig;
  const JointPhysics& ph = rig.drive.config().physics;
  const std::int16_t permille = 20;  // 2 N·m at the joint
  ASSERT_NEAR(rig.drive.config().scaling.torqueNm(permille), 2.0, 1e-12);
  const TorqueRun r = constantTorqueRun(rig, permille);
  EXPECT_NEAR(r.t, 0.5, 1e-9);
  // semi-implicit Euler is first order: the position leads the exact solution by about
  // v∞ h (h/2 from the right-endpoint sum, h/2 from the faster discrete velocity rise),
  // 0.72 mrad at h = 0.2 ms; one count is 15 µrad
  EXPECT_GT(r.q - r.q_exact, 0.0);
  EXPECT_LT(r.q - r.q_exact, 1.1 * r.vinf * ph.step_s + r.count);
  EXPECT_NEAR(r.v, r.v_exact, 1e-3);
  // ... and converges: ten times the step, a tenth of the error (down to the counts)
  VirtualDriveConfig fine = baseConfig();
  fine.physics.step_s = 0.02e-3;
  Rig rig_fine(fine);
  const TorqueRun rf = constantTorqueRun(rig_fine, permille);
  EXPECT_LT(std::fabs(rf.q - rf.q_exact), 1.1 * rf.vinf * fine.physics.step_s + 2 * rf.count);
  EXPECT_LT(std::fabs(rf.q - rf.q_exact), 0.2 * (r.q - r.q_exact));
  EXPECT_NEAR(rf.v, rf.v_exact, 1e-3);

  // released: friction stops the joint, it does not reverse
  for (int i = 0; i < 1000; ++i) rig.cycle(0x0F, 0);
  EXPECT_EQ(rig.drive.velocityRadS(), 0.0);
  const double stopped = rig.drive.positionRad();
  for (int i = 0; i < 100; ++i) rig.cycle(0x0F, 0);
  EXPECT_EQ(rig.drive.positionRad(), stopped);
  // below the breakaway torque nothing moves (τ = 0.1 N·m < τ_c = 0.2 N·m)
  for (int i = 0; i < 100; ++i) rig.cycle(0x0F, 1);
  EXPECT_EQ(rig.drive.positionRad(), stopped);
  // the torque limit clamps (limit 20 N·m; 500 ‰ = 50 N·m)
  rig.cycle(0x0F, 500);
  rig.tick(kMs);
  EXPECT_EQ(rig.drive.motorTorqueNm(), ph.torque_limit_nm);
}

TEST(VirtualDrive, OperatorImpedancePullsTheJointTowardItsTarget) {
  VirtualDriveConfig c = baseConfig();
  c.operator_arm.stiffness_nm_per_rad = 50.0;
  c.operator_arm.damping_nm_s_per_rad = 2.0;
  c.operator_arm.offset_rad = 0.3;
  Rig rig(c);
  rig.powerOn();
  for (int i = 0; i < 3000; ++i) rig.tick(kMs);  // drive disabled: only the operator acts
  const double band = c.physics.coulomb_nm / c.operator_arm.stiffness_nm_per_rad;  // 4 mrad
  std::printf("static operator target 0.3 rad: joint at %.5f rad after 3 s (stiction band %.4f)\n",
              rig.drive.positionRad(), band);
  EXPECT_NEAR(rig.drive.positionRad(), 0.3, band + 1e-4);
  EXPECT_GT(rig.drive.positionRad(), 0.25);

  // a sinusoid through a stiff impedance is tracked
  c.operator_arm = OperatorModel{};
  c.operator_arm.stiffness_nm_per_rad = 200.0;
  c.operator_arm.damping_nm_s_per_rad = 5.0;
  c.operator_arm.amplitude_rad = 0.2;
  c.operator_arm.frequency_hz = 0.5;
  Rig rig2(c);
  rig2.powerOn();
  double worst = 0.0;
  for (int i = 0; i < 4000; ++i) {
    rig2.tick(kMs);
    if (i > 1000) {
      const double t = static_cast<double>(rig2.drive.physicsTimeNs()) * 1e-9;
      worst =
          std::max(worst, std::fabs(rig2.drive.positionRad() - rig2.drive.operatorTargetRad(t)));
    }
  }
  std::printf("operator sinusoid 0.2 rad at 0.5 Hz, K = 200: worst tracking error %.5f rad\n",
              worst);
  EXPECT_LT(worst, 0.01);
  EXPECT_GT(worst, 0.0);
  // and the drive's torque opposes it: holding 0 against the operator needs K θ_op
}

// ---- fault injection -----------------------------------------------------------------

TEST(VirtualDrive, InjectedHeartbeatStop) {
  VirtualDriveConfig c = baseConfig();
  c.faults.stop_heartbeat_at_ns = 250 * kMs;
  Rig rig(c);
  rig.powerOn();
  std::vector<std::int64_t> at;
  for (int i = 0; i < 1000; ++i) {
    rig.tick(kMs);
    for (const CanFrame& f : rig.take()) {
      if (f.id == 0x700u + kNode) at.push_back((rig.now - kT0) / kMs);
    }
  }
  EXPECT_EQ(at, (std::vector<std::int64_t>{100, 200}));
  EXPECT_EQ(rig.readValue(canopen::kDeviceType), canopen::kDeviceTypeCia402Servo);  // still alive
}

TEST(VirtualDrive, InjectedEmcy) {
  VirtualDriveConfig c = baseConfig();
  c.faults.emcy_at_ns = 50 * kMs;
  c.faults.emcy_code = 0x4310;  // temperature
  Rig rig(c);
  rig.powerOn();
  rig.enable();
  std::int64_t seen_ms = -1;
  for (int i = 0; i < 100 && seen_ms < 0; ++i) {
    for (const CanFrame& f : rig.cycle(0x0F, 10)) {
      if (f.id == 0x80u + kNode) {
        seen_ms = (rig.now - kT0) / kMs;
        const auto e = canopen::parseEmcy(f);
        ASSERT_TRUE(e);
        EXPECT_EQ(e->error_code, 0x4310);
        EXPECT_EQ(e->error_register, 0x09);  // generic + temperature
      }
    }
  }
  EXPECT_EQ(seen_ms, 50);
  rig.cycle(0x0F, 10);
  rig.cycle(0x0F, 10);
  EXPECT_EQ(rig.drive.driveState(), State::kFault);
  EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
  EXPECT_EQ(rig.drive.counters().emcys, 1u);  // once
}

TEST(VirtualDrive, InjectedSilence) {
  VirtualDriveConfig c = baseConfig();
  c.faults.silent_at_ns = 100 * kMs;
  c.heartbeat_ms = 10;
  Rig rig(c);
  rig.powerOn();
  rig.nmt(NmtCommand::kStart);
  for (int i = 0; i < 99; ++i) rig.cycle(0x00, 0);
  EXPECT_FALSE(rig.drive.silent());
  EXPECT_EQ(rig.readValue(canopen::kDeviceType), canopen::kDeviceTypeCia402Servo);
  std::size_t frames = 0;
  for (int i = 0; i < 200; ++i) {
    frames += rig.cycle(0x00, 0).size();
    rig.send(canopen::sdoInitiateUpload(kNode, canopen::kDeviceType, 0));
    rig.nmt(NmtCommand::kResetNode);
    frames += rig.take().size();
  }
  EXPECT_TRUE(rig.drive.silent());
  EXPECT_EQ(frames, 0u);
  EXPECT_GT(rig.drive.counters().ignored_silent, 0u);
}

TEST(VirtualDrive, InjectedPdoDelay) {
  VirtualDriveConfig c = baseConfig();
  c.faults.pdo_delay_ns = 3 * kMs;
  c.heartbeat_ms = 0;
  Rig rig(c);
  rig.powerOn();
  rig.nmt(NmtCommand::kStart);
  rig.send(canopen::syncFrame());
  const std::int64_t sync_at = rig.now;
  EXPECT_TRUE(rig.take().empty());
  std::vector<std::int64_t> tpdo1_at;
  for (int i = 0; i < 10; ++i) {
    rig.tick(kMs / 2);
    for (const CanFrame& f : rig.take()) {
      if (f.id == 0x180u + kNode || f.id == 0x280u + kNode) tpdo1_at.push_back(rig.now - sync_at);
    }
  }
  EXPECT_EQ(tpdo1_at, (std::vector<std::int64_t>{3 * kMs, 3 * kMs}));
}

// The delay starts at pdo_delay_at_ns: the TPDOs of the SYNCs before it leave
// at the SYNC, the later ones 3 ms after theirs (a gap of 3 cycles at 1 kHz)
TEST(VirtualDrive, InjectedPdoDelayFromATime) {
  VirtualDriveConfig c = baseConfig();
  c.faults.pdo_delay_ns = 3 * kMs;
  c.faults.pdo_delay_at_ns = 10 * kMs;
  c.heartbeat_ms = 0;
  Rig rig(c);
  rig.powerOn();
  rig.nmt(NmtCommand::kStart);
  std::vector<int> per_cycle;  // cycle i: its SYNC at i + 1 ms from power-on
  for (int i = 0; i < 20; ++i) {
    int n = 0;
    for (const CanFrame& f : rig.cycle(0x00, 0)) n += f.id == 0x180u + kNode ? 1 : 0;
    per_cycle.push_back(n);
  }
  EXPECT_EQ(per_cycle,
            (std::vector<int>{1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1}));
}

// A drop-out: the drive leaves operation enabled by itself, once, and does not
// act on the controlword it already holds (0x0F would switch it back on): only a
// new command moves it.
TEST(VirtualDrive, InjectedDropOutHoldsUntilANewCommand) {
  for (const State to : {State::kSwitchOnDisabled, State::kQuickStopActive, State::kSwitchedOn}) {
    VirtualDriveConfig c = baseConfig();
    c.faults.drop_out_at_ns = 30 * kMs;
    c.faults.drop_out_to = to;
    c.quick_stop_ns = 1000 * kMs;  // quick stop active stays for this test
    Rig rig(c);
    rig.powerOn();
    rig.enable();
    for (int i = 0; i < 50; ++i) rig.cycle(cia402::kCwEnableOperation, 10);
    EXPECT_EQ(rig.drive.driveState(), to) << cia402::stateName(to);
    EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
    // a new command moves it on: disable voltage → switch on disabled; then the
    // enable sequence works again and the drop-out does not repeat
    rig.cycle(cia402::kCwDisableVoltage, 0);
    EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled) << cia402::stateName(to);
    rig.cycle(cia402::kCwShutdown, 0);
    rig.cycle(cia402::kCwSwitchOn, 0);
    rig.cycle(cia402::kCwEnableOperation, 0);
    for (int i = 0; i < 20; ++i) rig.cycle(cia402::kCwEnableOperation, 10);
    EXPECT_EQ(rig.drive.driveState(), State::kOperationEnabled) << cia402::stateName(to);
  }
  VirtualDriveConfig bad = baseConfig();
  bad.faults.drop_out_to = State::kFault;
  EXPECT_NE(validateDriveConfig(bad), nullptr);
}

// setFaults() at run time: heartbeats stop, then resume when the schedule is cleared
TEST(VirtualDrive, SetFaultsStartsAndEndsAFault) {
  VirtualDriveConfig c = baseConfig();
  c.heartbeat_ms = 10;
  Rig rig(c);
  rig.powerOn();
  auto heartbeats = [&](int ms) {
    int n = 0;
    for (int i = 0; i < ms; ++i) {
      rig.tick(kMs);
      n += static_cast<int>(rig.takeId(0x700u + kNode).size());
    }
    return n;
  };
  EXPECT_EQ(heartbeats(100), 10);
  FaultInjection f;
  f.stop_heartbeat_at_ns = rig.now - rig.drive.powerOnNs();
  rig.drive.setFaults(f);
  EXPECT_EQ(heartbeats(100), 0);
  rig.drive.setFaults({});
  EXPECT_GE(heartbeats(100), 10);
  EXPECT_EQ(rig.drive.powerOnNs(), kT0);
}

// ---- RT safety ----------------------------------------------------------------------------

TEST(VirtualDrive, NoAllocationInHandleAndTick) {
  VirtualDriveConfig c = baseConfig();
  c.operator_arm.stiffness_nm_per_rad = 20.0;
  c.operator_arm.amplitude_rad = 0.1;
  c.operator_arm.frequency_hz = 1.0;
  c.faults.emcy_at_ns = 300 * kMs;
  c.faults.pdo_delay_ns = 2 * kMs;
  VirtualDrive d(c);
  FixedVector<CanFrame, 64> out;
  std::int64_t now = kT0;
  CanFrame rpdo;
  rpdo.id = 0x200 + kNode;
  rpdo.len = 4;
  const CanFrame sync = canopen::syncFrame();
  const CanFrame start = canopen::nmtFrame(NmtCommand::kStart, 0);
  const CanFrame up = canopen::sdoInitiateUpload(kNode, 0x1008, 0);
  const CanFrame seg0 = canopen::sdoUploadSegmentRequest(kNode, false);
  const CanFrame seg1 = canopen::sdoUploadSegmentRequest(kNode, true);
  const std::uint16_t cws[] = {0x06, 0x07, 0x0F};
  ::hc::test::AllocGuard g;
  d.tick(now, out);
  d.handle(start, now, out);
  for (int i = 0; i < 1000; ++i) {
    now += kMs;
    d.tick(now, out);
    const std::uint16_t cw = i < 3 ? cws[i] : (i > 400 && i < 410 ? 0x80 : 0x0F);
    rpdo.data[0] = static_cast<std::uint8_t>(cw);
    rpdo.data[2] = 30;
    d.handle(rpdo, now, out);
    d.handle(sync, now, out);
    if (i % 100 == 0) {
      d.handle(up, now, out);
      d.handle(seg0, now, out);
      d.handle(seg1, now, out);
      d.handle(seg0, now, out);
    }
    out.clear();
  }
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_EQ(g.frees(), 0u);
  EXPECT_GT(d.counters().tpdos, 1000u);
  EXPECT_EQ(d.counters().emcys, 2u);  // the fault and its reset
}

// ---- the heartbeat consumer (0x1016), 0x6007, 0x1029 -------------------------------------

constexpr std::uint8_t kMaster = 127;

CanFrame masterHeartbeat(NmtState s = NmtState::kOperational) {
  return canopen::heartbeatFrame(kMaster, s);
}

std::vector<CanFrame> emcysIn(const std::vector<CanFrame>& v) {
  std::vector<CanFrame> e;
  for (const CanFrame& f : v) {
    if (f.id == 0x80u + kNode) e.push_back(f);
  }
  return e;
}

TEST(VirtualDriveConsumer, ObjectsAndTheirAborts) {
  using canopen::consumerHeartbeatEntry;
  Rig rig;
  rig.powerOn();
  EXPECT_EQ(rig.readValue(canopen::kConsumerHeartbeatTime, 0), VirtualDrive::kConsumerEntries);
  EXPECT_EQ(rig.readValue(canopen::kConsumerHeartbeatTime, 1), 0u);
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1, consumerHeartbeatEntry(kMaster, 50), 4),
            0u);
  EXPECT_EQ(rig.readValue(canopen::kConsumerHeartbeatTime, 1), 0x007F0032u);
  EXPECT_EQ(rig.drive.consumerEntry(0), 0x007F0032u);
  // bits 31..24 are reserved
  EXPECT_EQ(
      rig.write(canopen::kConsumerHeartbeatTime, 2, 0x01000000u | consumerHeartbeatEntry(5, 10), 4),
      VirtualDrive::kAbortInvalidValue);
  // CiA 301: two entries with a time for one node are refused ...
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 2, consumerHeartbeatEntry(kMaster, 80), 4),
            VirtualDrive::kAbortParamIncompatible);
  // ... an unused one (time 0) is not, nor rewriting the same entry
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 2, consumerHeartbeatEntry(kMaster, 0), 4),
            0u);
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1, consumerHeartbeatEntry(kMaster, 60), 4),
            0u);
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 2, consumerHeartbeatEntry(5, 20), 4), 0u);
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 3, 0, 4), VirtualDrive::kAbortNoSub);
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 0, 1, 1), VirtualDrive::kAbortReadOnly);
  EXPECT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1, 0x32, 2), VirtualDrive::kAbortLength);

  // 0x6007: 0..3 (negative: manufacturer specific, none here)
  EXPECT_EQ(rig.readValue(canopen::kAbortConnectionOption), 3u);
  EXPECT_EQ(rig.write(canopen::kAbortConnectionOption, 0, 2, 2), 0u);
  EXPECT_EQ(rig.readValue(canopen::kAbortConnectionOption), 2u);
  EXPECT_EQ(rig.write(canopen::kAbortConnectionOption, 0, 4, 2), VirtualDrive::kAbortValueTooHigh);
  EXPECT_EQ(rig.write(canopen::kAbortConnectionOption, 0, 0xFFFF, 2),
            VirtualDrive::kAbortValueTooLow);
  EXPECT_EQ(rig.write(canopen::kAbortConnectionOption, 0, 3, 4), VirtualDrive::kAbortLength);
  EXPECT_EQ(rig.drive.abortConnectionOption(), 2);

  // 0x1029: sub0 = 1, sub1 communication error 0..2
  EXPECT_EQ(rig.readValue(canopen::kErrorBehavior, 0), 1u);
  EXPECT_EQ(rig.readValue(canopen::kErrorBehavior, 1), 0u);
  EXPECT_EQ(rig.write(canopen::kErrorBehavior, 1, 3, 1), VirtualDrive::kAbortInvalidValue);
  EXPECT_EQ(rig.write(canopen::kErrorBehavior, 1, 2, 1), 0u);
  EXPECT_EQ(rig.write(canopen::kErrorBehavior, 0, 1, 1), VirtualDrive::kAbortReadOnly);

  // reset communication: 0x1016 and 0x1029 back to their defaults, 0x6007 kept
  rig.nmt(NmtCommand::kResetCommunication);
  rig.out.clear();
  EXPECT_EQ(rig.readValue(canopen::kConsumerHeartbeatTime, 1), 0u);
  EXPECT_EQ(rig.readValue(canopen::kConsumerHeartbeatTime, 2), 0u);
  EXPECT_EQ(rig.readValue(canopen::kErrorBehavior, 1), 0u);
  EXPECT_EQ(rig.readValue(canopen::kAbortConnectionOption), 2u);
  // reset node: 0x6007 too
  rig.nmt(NmtCommand::kResetNode);
  rig.out.clear();
  EXPECT_EQ(rig.readValue(canopen::kAbortConnectionOption), 3u);
}

TEST(VirtualDriveConsumer, ADriveWithoutTheObjectsAbortsThem) {
  VirtualDriveConfig c = baseConfig();
  c.heartbeat_consumer = false;
  c.abort_connection_object = false;
  Rig rig(c);
  rig.powerOn();
  std::uint32_t v = 0;
  std::size_t len = 0;
  EXPECT_EQ(rig.read(canopen::kConsumerHeartbeatTime, 0, v, len), VirtualDrive::kAbortNoObject);
  EXPECT_EQ(
      rig.write(canopen::kConsumerHeartbeatTime, 1, canopen::consumerHeartbeatEntry(1, 50), 4),
      VirtualDrive::kAbortNoObject);
  EXPECT_EQ(rig.read(canopen::kAbortConnectionOption, 0, v, len), VirtualDrive::kAbortNoObject);
  EXPECT_EQ(rig.write(canopen::kAbortConnectionOption, 0, 3, 2), VirtualDrive::kAbortNoObject);
}

// Enabled with torque, the consumer set: nothing before the master's first
// heartbeat (the watch starts with it); T after the last one, in the first tick
// past it: torque 0 (quick stop), EMCY 0x8130, NMT pre-operational; the held
// enable operation does not undo it; one event per loss.
TEST(VirtualDriveConsumer, TimeoutQuickStopsWithEmcyAndPreOperational) {
  Rig rig;
  rig.powerOn();
  ASSERT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1,
                      canopen::consumerHeartbeatEntry(kMaster, 50), 4),
            0u);
  rig.enable();
  if (HasFatalFailure()) return;
  for (int k = 0; k < 100; ++k) rig.cycle(cia402::kCwEnableOperation, 200);
  EXPECT_EQ(rig.drive.driveState(), State::kOperationEnabled) << "tripped without a heartbeat";
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 0u);
  const std::int64_t t_hb = rig.now;
  rig.send(masterHeartbeat());
  EXPECT_EQ(rig.drive.consumerLastHeardNs(0), t_hb);
  for (int k = 0; k < 50; ++k) {  // up to t_hb + 50 ms: not expired yet (> T, not >=)
    rig.cycle(cia402::kCwEnableOperation, 200);
    ASSERT_EQ(rig.drive.driveState(), State::kOperationEnabled) << k;
    ASSERT_GT(rig.drive.motorTorqueNm(), 0.0) << k;
  }
  EXPECT_EQ(rig.now - t_hb, 50 * kMs);
  rig.tick(100'000);
  EXPECT_EQ(rig.drive.driveState(), State::kQuickStopActive);
  EXPECT_EQ(rig.drive.motorTorqueNm(), 0.0);
  EXPECT_EQ(rig.drive.nmtState(), NmtState::kPreOperational);
  EXPECT_TRUE(rig.drive.heartbeatErrorActive());
  EXPECT_EQ(rig.drive.lastHeartbeatEventNs(), rig.now);
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 1u);
  std::vector<CanFrame> e = emcysIn(rig.take());
  ASSERT_EQ(e.size(), 1u);
  const auto emcy = canopen::parseEmcy(e[0]);
  ASSERT_TRUE(emcy);
  EXPECT_EQ(emcy->error_code, canopen::kEmcyHeartbeatError);
  EXPECT_EQ(emcy->error_register, 0x11);  // generic + communication
  EXPECT_EQ(rig.readValue(canopen::kErrorRegister), 0x11u);
  // it stays stopped (held 0x000F in the RPDOs it no longer takes: pre-operational)
  for (int k = 0; k < 150; ++k) {
    rig.cycle(cia402::kCwEnableOperation, 200);
    ASSERT_NE(rig.drive.driveState(), State::kOperationEnabled) << k;
    ASSERT_EQ(rig.drive.motorTorqueNm(), 0.0) << k;
    for (const CanFrame& f : rig.out) {
      EXPECT_NE(f.id, 0x80u + kNode) << "a second EMCY for the same loss";
      if (f.id == 0x700u + kNode) {
        EXPECT_EQ(f.data[0], 0x7F) << "its heartbeat";
      }
    }
    rig.out.clear();
  }
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);  // quick stop: 20 ms
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 1u);
}

// The master's heartbeat again: EMCY 0x0000, the error gone; the state stays; a
// later loss is a new event.
TEST(VirtualDriveConsumer, HeartbeatBackEndsTheErrorAndALaterLossIsANewEvent) {
  Rig rig;
  rig.powerOn();
  ASSERT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1,
                      canopen::consumerHeartbeatEntry(kMaster, 20), 4),
            0u);
  rig.send(masterHeartbeat());
  for (int k = 0; k < 25; ++k) rig.tick(kMs);
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 1u);
  ASSERT_TRUE(rig.drive.heartbeatErrorActive());
  rig.out.clear();
  rig.send(masterHeartbeat());
  EXPECT_FALSE(rig.drive.heartbeatErrorActive());
  std::vector<CanFrame> e = emcysIn(rig.take());
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(canopen::parseEmcy(e[0])->error_code, 0x0000);
  EXPECT_EQ(canopen::parseEmcy(e[0])->error_register, 0x00);
  EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);
  for (int k = 0; k < 19; ++k) rig.tick(kMs);
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 1u);
  for (int k = 0; k < 5; ++k) rig.tick(kMs);
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 2u);
}

// A boot-up message of the master does not start the watch, and stops one.
TEST(VirtualDriveConsumer, BootUpMessageDoesNotStartTheWatch) {
  Rig rig;
  rig.powerOn();
  ASSERT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1,
                      canopen::consumerHeartbeatEntry(kMaster, 20), 4),
            0u);
  rig.send(masterHeartbeat(NmtState::kBootUp));
  for (int k = 0; k < 100; ++k) rig.tick(kMs);
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 0u);
  rig.send(masterHeartbeat());
  rig.tick(kMs);
  rig.send(masterHeartbeat(NmtState::kBootUp));
  for (int k = 0; k < 100; ++k) rig.tick(kMs);
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 0u);
  // another node's heartbeat is not the master's
  rig.send(masterHeartbeat());
  for (int k = 0; k < 100; ++k) {
    rig.tick(kMs);
    rig.send(canopen::heartbeatFrame(kMaster - 1, NmtState::kOperational));
  }
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 1u);
  EXPECT_EQ(rig.drive.counters().heartbeats_consumed, 4u);
}

struct ReactionCase {
  const char* name;
  std::int16_t option;     // 0x6007
  std::uint8_t behaviour;  // 0x1029:01
  State state;             // right after the event
  NmtState nmt;
  bool torque;  // still applies the torque
};
void PrintTo(const ReactionCase& c, std::ostream* os) { *os << c.name; }

class ConsumerReaction : public ::testing::TestWithParam<ReactionCase> {};

TEST_P(ConsumerReaction, Applies0x6007AndThe1029Consequence) {
  const ReactionCase& rc = GetParam();
  Rig rig;
  rig.powerOn();
  ASSERT_EQ(rig.write(canopen::kConsumerHeartbeatTime, 1,
                      canopen::consumerHeartbeatEntry(kMaster, 10), 4),
            0u);
  ASSERT_EQ(rig.write(canopen::kAbortConnectionOption, 0, static_cast<std::uint16_t>(rc.option), 2),
            0u);
  ASSERT_EQ(rig.write(canopen::kErrorBehavior, 1, rc.behaviour, 1), 0u);
  rig.enable();
  if (HasFatalFailure()) return;
  rig.send(masterHeartbeat());
  std::vector<CanFrame> seen;
  for (int k = 0; k < 11; ++k) {
    for (const CanFrame& f : rig.cycle(cia402::kCwEnableOperation, 200)) seen.push_back(f);
  }
  EXPECT_EQ(rig.drive.counters().heartbeat_events, 1u);
  EXPECT_EQ(rig.drive.driveState(), rc.state);
  EXPECT_EQ(rig.drive.nmtState(), rc.nmt);
  EXPECT_EQ(rig.drive.motorTorqueNm() != 0.0, rc.torque);
  // the EMCY went out before a stop silenced the drive's EMCYs
  std::vector<CanFrame> e = emcysIn(seen);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(canopen::parseEmcy(e[0])->error_code, canopen::kEmcyHeartbeatError);
  if (rc.nmt == NmtState::kOperational) {  // still operational: its TPDO1 tells the state
    const std::vector<CanFrame> f = rig.cycle(cia402::kCwEnableOperation, 200);
    const CanFrame* t1 = findId(f, 0x180u + kNode);
    ASSERT_NE(t1, nullptr);
    EXPECT_EQ(cia402::decodeStatusword(le16(*t1, 0)), rig.drive.driveState());
    if (!rc.torque) {
      EXPECT_NE(rig.drive.driveState(), State::kOperationEnabled);
    }
  }
  if (rc.option == 1) {  // fault signal: the cause in 0x603F, a fault reset clears it
    for (int k = 0; k < 5; ++k) rig.tick(kMs);
    EXPECT_EQ(rig.drive.driveState(), State::kFault);
    EXPECT_EQ(rig.drive.errorCode(), canopen::kEmcyHeartbeatError);
    rig.send(masterHeartbeat());  // the communication error ends, the fault stays: no reset EMCY
    EXPECT_TRUE(emcysIn(rig.take()).empty());
    rig.nmt(NmtCommand::kStart);
    e = emcysIn(rig.cycle(0x80, 0));
    EXPECT_EQ(rig.drive.driveState(), State::kSwitchOnDisabled);
    ASSERT_EQ(e.size(), 1u);
    EXPECT_EQ(canopen::parseEmcy(e[0])->error_code, 0x0000);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Codes, ConsumerReaction,
    ::testing::Values(
        ReactionCase{"quick_stop_pre_operational", 3, 0, State::kQuickStopActive,
                     NmtState::kPreOperational, false},
        ReactionCase{"quick_stop_stays_operational", 3, 1, State::kQuickStopActive,
                     NmtState::kOperational, false},
        ReactionCase{"quick_stop_stopped", 3, 2, State::kQuickStopActive, NmtState::kStopped,
                     false},
        ReactionCase{"disable_voltage", 2, 0, State::kSwitchOnDisabled, NmtState::kPreOperational,
                     false},
        ReactionCase{"fault_signal", 1, 1, State::kFaultReactionActive, NmtState::kOperational,
                     false},
        // no action: the drive keeps the torque (in pre-operational too: CiA 402 says so)
        ReactionCase{"no_action", 0, 1, State::kOperationEnabled, NmtState::kOperational, true},
        ReactionCase{"no_action_pre_operational", 0, 0, State::kOperationEnabled,
                     NmtState::kPreOperational, true}),
    [](const ::testing::TestParamInfo<ReactionCase>& p) { return std::string(p.param.name); });

// handle() and tick() through heartbeats, a loss, its event and the heartbeat's
// return allocate nothing.
TEST(VirtualDriveConsumer, NoAllocationThroughALossAndBack) {
  VirtualDrive d(baseConfig());
  FixedVector<CanFrame, 64> out;
  std::int64_t now = kT0;
  d.tick(now, out);
  out.clear();
  const std::uint32_t entry = canopen::consumerHeartbeatEntry(kMaster, 30);
  std::uint8_t b[4];
  for (int i = 0; i < 4; ++i) b[i] = static_cast<std::uint8_t>(entry >> (8 * i));
  const CanFrame set =
      canopen::sdoExpeditedDownload(kNode, canopen::kConsumerHeartbeatTime, 1, b, 4);
  const CanFrame start = canopen::nmtFrame(NmtCommand::kStart, 0);
  const CanFrame sync = canopen::syncFrame();
  const CanFrame hb = masterHeartbeat();
  CanFrame rpdo;
  rpdo.id = 0x200 + kNode;
  rpdo.len = 4;
  const std::uint16_t cws[] = {0x06, 0x07, 0x0F};
  ::hc::test::AllocGuard g;
  d.handle(set, now, out);
  for (int round = 0; round < 3; ++round) {
    d.handle(start, now, out);
    for (int i = 0; i < 1000; ++i) {
      now += kMs;
      d.tick(now, out);
      const bool lost = i >= 500 && i < 600;  // no heartbeat for 100 ms: one event
      if (!lost && i % 10 == 0) d.handle(hb, now, out);
      rpdo.data[0] = static_cast<std::uint8_t>(i < 3 ? cws[i] : 0x0F);
      rpdo.data[2] = 30;
      d.handle(rpdo, now, out);
      d.handle(sync, now, out);
      out.clear();
    }
  }
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_EQ(g.frees(), 0u);
  EXPECT_EQ(d.counters().heartbeat_events, 3u);
  EXPECT_GE(d.counters().heartbeats_consumed, 3u * 90u);
}

// ---- DriveBus --------------------------------------------------------------------------

TEST(DriveBus, CreateRejectsBadConfigurations) {
  auto bus = VirtualBus::create();
  ASSERT_TRUE(bus);
  auto port = (*bus)->attach("drives");
  ASSERT_TRUE(port);
  std::vector<VirtualDriveConfig> none;
  EXPECT_FALSE(DriveBus::create(**port, none));
  std::vector<VirtualDriveConfig> dup(2, baseConfig());
  auto r = DriveBus::create(**port, dup);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("node id 3 used twice"), std::string::npos) << r.error().message;
  std::vector<VirtualDriveConfig> bad(1, baseConfig());
  bad[0].physics.inertia_kg_m2 = 0.0;
  r = DriveBus::create(**port, bad);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("inertia"), std::string::npos) << r.error().message;
}

TEST(DriveBus, FourDrivesOnTheVirtualBusCloseALoop) {
  auto vbus = VirtualBus::create();
  ASSERT_TRUE(vbus);
  VirtualBus& bus = **vbus;
  auto master_port = bus.attach("master");
  auto drive_port = bus.attach("drives");
  ASSERT_TRUE(master_port);
  ASSERT_TRUE(drive_port);
  CanTransport& master = **master_port;
  std::vector<VirtualDriveConfig> cfg;
  for (std::uint8_t id = 1; id <= 4; ++id) {
    VirtualDriveConfig c;
    c.node_id = id;
    cfg.push_back(c);
  }
  auto db = DriveBus::create(**drive_port, cfg);
  ASSERT_TRUE(db) << db.error().message;
  DriveBus& drives = *db;
  EXPECT_EQ(drives.size(), 4u);

  std::array<CanFrame, 64> rx{};
  auto receiveAll = [&] {
    std::vector<CanFrame> v;
    for (;;) {
      const std::size_t n = master.receive(rx);
      v.insert(v.end(), rx.begin(), rx.begin() + static_cast<std::ptrdiff_t>(n));
      if (n < rx.size()) break;
    }
    return v;
  };
  auto step = [&] {
    bus.advance(kMs);
    drives.poll(bus.now());
  };
  step();
  std::vector<CanFrame> boot = receiveAll();
  ASSERT_EQ(boot.size(), 4u);
  for (const CanFrame& f : boot) {
    const auto hb = canopen::parseHeartbeat(f);
    ASSERT_TRUE(hb);
    EXPECT_EQ(hb->state, NmtState::kBootUp);
  }

  // start all, enable all, and a position loop: τ = Kp (0.5 − θ) − Kd θ̇ from the TPDOs
  const CanFrame start = canopen::nmtFrame(NmtCommand::kStart, 0);
  ASSERT_EQ(master.send(std::span<const CanFrame>(&start, 1)), 1u);
  step();
  (void)receiveAll();
  std::array<double, 5> q{}, v{};
  const cia402::Scaling s;
  std::uint64_t tpdos = 0;
  for (int cycle = 0; cycle < 2000; ++cycle) {
    std::vector<CanFrame> tx;
    const std::uint16_t cw = cycle == 0 ? 0x06 : cycle == 1 ? 0x07 : 0x0F;
    for (std::uint8_t id = 1; id <= 4; ++id) {
      const double target = 0.1 * id;
      const double tau = 40.0 * (target - q[id]) - 4.0 * v[id];
      const std::int16_t pm = s.torquePermille(tau);
      CanFrame r;
      r.id = 0x200 + id;
      r.len = 4;
      r.data[0] = static_cast<std::uint8_t>(cw);
      r.data[2] = static_cast<std::uint8_t>(pm);
      r.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(pm) >> 8);
      tx.push_back(r);
    }
    tx.push_back(canopen::syncFrame());
    ASSERT_EQ(master.send(tx), tx.size());
    step();
    for (const CanFrame& f : receiveAll()) {
      if (f.id > 0x180 && f.id <= 0x184) {
        q[f.id - 0x180] = s.positionRad(le32s(f, 2));
        ++tpdos;
      } else if (f.id > 0x280 && f.id <= 0x284) {
        v[f.id - 0x280] = s.velocityRadS(le32s(f, 0));
      }
    }
  }
  EXPECT_EQ(tpdos, 4u * 2000u);
  for (std::uint8_t id = 1; id <= 4; ++id) {
    EXPECT_EQ(drives.drive(id - 1u).driveState(), State::kOperationEnabled);
    // PD with Coulomb friction and 0.1 N·m torque steps: stuck within 0.25 / Kp = 6.25 mrad
    EXPECT_NEAR(q[id], 0.1 * id, 0.007) << "node " << int(id);
  }
  EXPECT_GE(drives.stats().rx_frames, 2000u * 5u);
  EXPECT_GE(drives.stats().tx_frames, tpdos * 2);
  EXPECT_EQ(drives.pendingTx(), 0u);
}

TEST(DriveBus, RefusedSendsAreRetriedNotLost) {
  auto vbus = VirtualBus::create();
  ASSERT_TRUE(vbus);
  auto master = (*vbus)->attach("master");
  auto port = (*vbus)->attach("drives");
  ASSERT_TRUE(master);
  ASSERT_TRUE(port);
  std::vector<VirtualDriveConfig> cfg(1, baseConfig());
  auto db = DriveBus::create(**port, cfg);
  ASSERT_TRUE(db);
  (*port)->refuseNextSends(1);
  (*vbus)->advance(kMs);
  db->poll((*vbus)->now());
  EXPECT_EQ(db->pendingTx(), 1u);  // the boot-up frame waits
  (*vbus)->advance(kMs);
  db->poll((*vbus)->now());
  EXPECT_EQ(db->pendingTx(), 0u);
  std::array<CanFrame, 8> rx{};
  ASSERT_EQ((*master)->receive(rx), 1u);
  EXPECT_EQ(rx[0].id, 0x700u + kNode);
}

TEST(DriveBus, PollDoesNotAllocate) {
  auto vbus = VirtualBus::create();
  ASSERT_TRUE(vbus);
  auto master = (*vbus)->attach("master");
  auto port = (*vbus)->attach("drives");
  ASSERT_TRUE(master);
  ASSERT_TRUE(port);
  std::vector<VirtualDriveConfig> cfg(2, baseConfig());
  cfg[1].node_id = 4;
  auto db = DriveBus::create(**port, cfg);
  ASSERT_TRUE(db);
  std::array<CanFrame, 64> rx{};
  const CanFrame start = canopen::nmtFrame(NmtCommand::kStart, 0);
  const CanFrame sync = canopen::syncFrame();
  ::hc::test::AllocGuard g;
  (void)(*master)->send(std::span<const CanFrame>(&start, 1));
  for (int i = 0; i < 500; ++i) {
    (void)(*master)->send(std::span<const CanFrame>(&sync, 1));
    (*vbus)->advance(kMs);
    db->poll((*vbus)->now());
    while ((*master)->receive(rx) == rx.size()) {
    }
  }
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_EQ(g.frees(), 0u);
  EXPECT_EQ(db->drive(0).counters().tpdos, 1000u);
}

}  // namespace
}  // namespace hc::hal
