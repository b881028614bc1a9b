// Recording and replay: the exo driver's boot and 2000 cycles against 4 simulated
// drives are recorded on its transport and clock; the same code replayed on the
// recording, without any drive, sends every frame bit for bit the same; a
// changed command is caught as a divergence at the first frame it changes; a
// broken file is refused with its name.

#include "hc/coupling/recording.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/drive_bus.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/virtual_bus.hpp"

namespace hc::coupling {
namespace {

constexpr std::int64_t kPeriod = 1'000'000;

std::string tempPath(const char* name) {
  return ::testing::TempDir() + "hc_rec_" + std::to_string(::getpid()) + "_" + name;
}

hal::ExoDriverConfig driverConfig() {
  hal::ExoDriverConfig ec;
  ec.check_bus_load = false;
  for (std::uint8_t id = 1; id <= 4; ++id) {
    hal::DriveConfig d;
    d.node_id = id;
    d.joint = "j";
    d.joint += std::to_string(id);  // not "j" + ...: GCC 12 warns falsely (-Wrestrict, PR 105329)
    ec.drives.push_back(d);
  }
  return ec;
}

// The code under record and under replay: boot, enable, then cycles of a
// position-feedback torque (so the outputs depend on the inputs).
struct DriverRun {
  double gain = 2.0;
  bool boot(hal::ExoDriver& d, hal::CanTransport& bus, LoopClock clk, std::function<void()> pump) {
    auto b = d.boot(bus, std::move(pump), [clk] { return clk.now(); });
    if (!b) {
      ADD_FAILURE() << b.error().message;
      return false;
    }
    return d.requestEnable(clk.now()).isOk();
  }
  void cycle(hal::ExoDriver& d, hal::CanTransport& bus, LoopClock clk) {
    d.receive(bus, clk.now());
    std::array<double, 4> tau{};
    for (std::size_t i = 0; i < 4; ++i) tau[i] = -gain * (d.joint(i).position_rad - 0.2);
    const Status s = d.send(bus, tau, clk.now());
    if (!s.isOk()) ++send_errors;
  }
  int send_errors = 0;
};

struct Recorded {
  std::string path;
  std::size_t records = 0;
};

Recorded record(const char* name, int cycles) {
  Recorded out;
  out.path = tempPath(name);
  auto rec = Recorder::open(out.path, R"({"test": "recording"})");
  EXPECT_TRUE(rec) << rec.error().message;
  auto bus = hal::VirtualBus::create({}).value();
  hal::VirtualBusPort* master = bus->attach("master").value();
  hal::VirtualBusPort* field = bus->attach("drives").value();
  std::vector<hal::VirtualDriveConfig> vdc(4);
  for (std::size_t i = 0; i < 4; ++i) {
    vdc[i].node_id = static_cast<std::uint8_t>(i + 1);
    vdc[i].operator_arm.stiffness_nm_per_rad = 20.0;
    vdc[i].operator_arm.damping_nm_s_per_rad = 1.0;
    vdc[i].operator_arm.amplitude_rad = 0.3;
    vdc[i].operator_arm.frequency_hz = 0.5 + 0.1 * static_cast<double>(i);
  }
  auto drives = hal::DriveBus::create(*field, vdc).value();
  VirtualClock vc;
  RecordingClock rclk(vc.clock(), **rec);
  const LoopClock clk = rclk.clock();
  RecordingTransport rt(*master, **rec, 0);
  auto driver = hal::ExoDriver::create(driverConfig()).value();
  DriverRun run;
  auto pump = [&] {
    vc.advance(100'000);
    bus->setTime(vc.now());
    drives.poll(bus->now());
  };
  EXPECT_TRUE(run.boot(driver, rt, clk, pump));
  for (int k = 0; k < cycles; ++k) {
    run.cycle(driver, rt, clk);
    vc.advance(kPeriod);
    bus->setTime(vc.now());
    drives.poll(bus->now());
  }
  EXPECT_TRUE(driver.allEnabled());
  out.records = (*rec)->pushed();
  auto closed = (*rec)->close();
  EXPECT_TRUE(closed) << closed.error().message;
  return out;
}

TEST(Recording, ReplayReproducesEveryFrameBitForBit) {
  const Recorded r = record("exact", 2000);
  auto rp = Replay::load(r.path);
  ASSERT_TRUE(rp) << rp.error().message;
  EXPECT_EQ((*rp)->header(), R"({"test": "recording"})");
  EXPECT_EQ((*rp)->records(), r.records);
  EXPECT_GT(r.records, 2000u * 10);  // clock readings, batches, frames
  Replay& replay = **rp;
  auto driver = hal::ExoDriver::create(driverConfig()).value();
  DriverRun run;
  ASSERT_TRUE(run.boot(driver, replay.transport(0), replay.clock(), [] {}));
  for (int k = 0; k < 2000; ++k) run.cycle(driver, replay.transport(0), replay.clock());
  EXPECT_EQ(replay.divergences(), 0u)
      << "first at record " << replay.firstDivergence() << ": " << replay.firstDivergenceWhat();
  EXPECT_TRUE(replay.exact()) << replay.consumed() << " of " << replay.records();
  EXPECT_TRUE(driver.allEnabled());  // without a single drive: the recorded ones answered
  std::remove(r.path.c_str());
}

TEST(Recording, AChangedOutputIsADivergence) {
  const Recorded r = record("diverge", 500);
  auto rp = Replay::load(r.path);
  ASSERT_TRUE(rp) << rp.error().message;
  Replay& replay = **rp;
  auto driver = hal::ExoDriver::create(driverConfig()).value();
  DriverRun run;
  run.gain = 2.5;  // another controller: its torques differ
  ASSERT_TRUE(run.boot(driver, replay.transport(0), replay.clock(), [] {}));
  for (int k = 0; k < 500; ++k) run.cycle(driver, replay.transport(0), replay.clock());
  EXPECT_GT(replay.divergences(), 0u);
  EXPECT_STREQ(replay.firstDivergenceWhat(), "a frame sent differs");
  EXPECT_FALSE(replay.exact());
  std::remove(r.path.c_str());
}

TEST(Recording, RecorderCycleSideAllocatesNothing) {
  const std::string path = tempPath("alloc");
  auto rec = Recorder::open(path, "{}");
  ASSERT_TRUE(rec) << rec.error().message;
  auto bus = hal::VirtualBus::create({}).value();
  hal::VirtualBusPort* a = bus->attach("a").value();
  hal::VirtualBusPort* b = bus->attach("b").value();
  RecordingTransport rt(*a, **rec, 0);
  VirtualClock vc;
  RecordingClock rclk(vc.clock(), **rec);
  const LoopClock clk = rclk.clock();
  std::array<hal::CanFrame, 8> in{};
  hal::CanFrame f;
  f.id = 0x181;
  f.len = 8;
  std::uint64_t allocs = 0, frees = 0;
  for (int k = 0; k < 2000; ++k) {
    (void)b->send(std::span<const hal::CanFrame>(&f, 1));
    const test::AllocGuard g;
    (void)clk.now();
    const std::size_t n = rt.receive(in);
    (void)rt.send(std::span<const hal::CanFrame>(in.data(), n));
    (void)rt.state();
    allocs += g.allocations();
    frees += g.frees();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_TRUE((*rec)->close());
  std::remove(path.c_str());
}

TEST(Recording, BrokenFilesAreRefusedWithTheirName) {
  const std::string path = tempPath("broken");
  { std::ofstream(path) << "not a recording"; }
  auto r = Replay::load(path);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find(path), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("HCREC01"), std::string::npos) << r.error().message;
  // a whole recording cut in the middle of a record
  const Recorded ok = record("cut", 50);
  {
    std::ifstream in(ok.path, std::ios::binary);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(path, std::ios::binary) << all.substr(0, all.size() - 40);
  }
  r = Replay::load(path);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("truncated"), std::string::npos) << r.error().message;
  EXPECT_FALSE(Replay::load("/nonexistent/x.hcrec"));
  EXPECT_FALSE(Replay::load("/dev/zero")) << "not a regular file";
  std::remove(path.c_str());
  std::remove(ok.path.c_str());
}

// The candump log of hand-made records: every frame kind in candump -l's
// format, sent frames at the clock reading before the send (only those the
// transport accepted), received ones at their receive time, error frames left out.
TEST(Recording, CandumpLogWritesEveryKindOfFrame) {
  auto frame = [](std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
    hal::CanFrame f;
    f.id = id;
    f.len = static_cast<std::uint8_t>(bytes.size());
    std::copy(bytes.begin(), bytes.end(), f.data.begin());
    return f;
  };
  std::vector<Record> recs;
  auto add = [&](RecordKind k, std::uint8_t port, std::uint16_t count, std::int64_t value,
                 hal::CanFrame f = {}) {
    recs.push_back(Record{k, port, count, value, f});
  };
  hal::CanFrame boot = frame(0x000, {0x82, 0x01});  // sent before any clock reading
  add(RecordKind::kTxBatch, 0, 1, 1);
  add(RecordKind::kTxFrame, 0, 0, 0, boot);
  add(RecordKind::kClock, 0, 0, 5'000'123'456);
  hal::CanFrame ext = frame(0x1ABCDE01, {0xDE, 0xAD});
  ext.extended = true;
  hal::CanFrame rtr = frame(0x701, {});
  rtr.rtr = true;
  rtr.len = 1;
  add(RecordKind::kTxBatch, 1, 3, 2);  // three offered, two accepted
  add(RecordKind::kTxFrame, 1, 0, 0, ext);
  add(RecordKind::kTxFrame, 1, 0, 0, rtr);
  add(RecordKind::kTxFrame, 1, 0, 0, frame(0x080, {}));  // not accepted: never on the bus
  add(RecordKind::kClock, 0, 0, 5'001'000'000);
  hal::CanFrame fd = frame(0x181, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12});
  fd.fd = true;
  fd.brs = true;
  fd.t_ns = 5'000'999'000;
  hal::CanFrame err = frame(0x004, {0, 0, 0, 0, 0, 0, 0, 0});
  err.error = true;
  hal::CanFrame tpdo = frame(0x182, {0x37, 0x06});  // no receive time: the clock's
  add(RecordKind::kRxBatch, 0, 3, 0);
  add(RecordKind::kRxFrame, 0, 0, 0, fd);
  add(RecordKind::kRxFrame, 0, 0, 0, err);
  add(RecordKind::kRxFrame, 0, 0, 0, tpdo);
  add(RecordKind::kState, 0, 0, 0);
  const std::string path = tempPath("candump.log");
  const std::string names[] = {"can0", "can1"};
  auto sum = writeCandumpLog(recs, names, path);
  ASSERT_TRUE(sum) << sum.error().message;
  EXPECT_EQ(sum->sent, 3u);
  EXPECT_EQ(sum->received, 2u);
  EXPECT_EQ(sum->error_frames, 1u);
  std::ifstream in(path);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(all,
            "(5.000123) can0 000#8201\n"
            "(5.000123) can1 1ABCDE01#DEAD\n"
            "(5.000123) can1 701#R1\n"
            "(5.000999) can0 181##50102030405060708090A0B0C\n"  // FD: FDF | BRS, as hal writes it
            "(5.001000) can0 182#3706\n");
  // a port without a name, and a file that cannot be written
  auto unnamed = writeCandumpLog(recs, {}, path);
  ASSERT_TRUE(unnamed);
  std::ifstream in2(path);
  std::string first;
  std::getline(in2, first);
  EXPECT_EQ(first, "(5.000123) port0 000#8201");
  auto bad = writeCandumpLog(recs, names, "/nonexistent/dir/x.log");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("/nonexistent/dir/x.log"), std::string::npos);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace hc::coupling
