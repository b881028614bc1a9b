// The CAN transport without a kernel: frame helpers, the virtual bus (delivery,
// time, faults, bus-off, no allocation) and candump logs (format, parse, logger).

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/can.hpp"
#include "hc/hal/candump.hpp"
#include "hc/hal/virtual_bus.hpp"
#include "hc/rt/clock.hpp"

namespace hc::hal {
namespace {

CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> data, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.len = static_cast<std::uint8_t>(data.size());
  std::size_t i = 0;
  for (std::uint8_t b : data) f.data[i++] = b;
  return f;
}

CanFrame fdFrame(std::uint32_t id, std::size_t len, std::uint8_t seed, bool brs = true) {
  CanFrame f;
  f.id = id;
  f.fd = true;
  f.brs = brs;
  f.len = static_cast<std::uint8_t>(len);
  for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(seed + i);
  return f;
}

std::unique_ptr<VirtualBus> makeBus(VirtualBusConfig config = {}) {
  auto bus = VirtualBus::create(config);
  EXPECT_TRUE(bus.hasValue());
  return std::move(bus).value();
}

VirtualBusPort* attach(VirtualBus& bus, const std::string& name, VirtualPortOptions o = {}) {
  auto p = bus.attach(name, o);
  EXPECT_TRUE(p.hasValue()) << (p ? "" : p.error().message);
  return p ? *p : nullptr;
}

// ---- frame helpers ----------------------------------------------------------------------

TEST(CanFrameTest, FdLengthsAndValidity) {
  for (std::size_t len = 0; len <= 64; ++len) {
    const bool valid = len <= 8 || len == 12 || len == 16 || len == 20 || len == 24 || len == 32 ||
                       len == 48 || len == 64;
    EXPECT_EQ(isCanFdLength(len), valid) << len;
    const std::uint8_t up = canFdRoundUp(len);
    EXPECT_TRUE(isCanFdLength(up));
    EXPECT_GE(up, len);
    for (std::size_t l = len; l < up; ++l) EXPECT_FALSE(isCanFdLength(l)) << l;
  }
  EXPECT_TRUE(isValidFrame(frame(0x7FF, {1, 2})));
  EXPECT_FALSE(isValidFrame(frame(0x800, {})));
  EXPECT_TRUE(isValidFrame(frame(0x800, {}, true)));
  EXPECT_FALSE(isValidFrame(frame(0x20000000, {}, true)));
  CanFrame nine = frame(1, {1, 2, 3, 4, 5, 6, 7, 8});
  nine.len = 9;
  EXPECT_FALSE(isValidFrame(nine));
  EXPECT_TRUE(isValidFrame(fdFrame(1, 12, 0)));
  EXPECT_FALSE(isValidFrame(fdFrame(1, 13, 0)));
  CanFrame rtr_fd = fdFrame(1, 0, 0);
  rtr_fd.rtr = true;
  EXPECT_FALSE(isValidFrame(rtr_fd));
  CanFrame brs_classic = frame(1, {});
  brs_classic.brs = true;
  EXPECT_FALSE(isValidFrame(brs_classic));
  EXPECT_FALSE(isValidFrame(makeErrorFrame(can_err::kBusOff)));
}

TEST(CanFrameTest, SameFrameIgnoresTimeAndBytesPastLen) {
  CanFrame a = frame(0x123, {1, 2, 3});
  CanFrame b = a;
  b.t_ns = 42;
  b.data[5] = 0xFF;
  EXPECT_TRUE(sameFrame(a, b));
  b.data[2] = 4;
  EXPECT_FALSE(sameFrame(a, b));
  b = a;
  b.extended = true;
  EXPECT_FALSE(sameFrame(a, b));
}

TEST(CanErrorTest, DecodesStatesAndCounts) {
  BusState s = BusState::kErrorActive;
  CanStats st;
  std::array<std::uint8_t, 8> d{};
  d[1] = can_err::kCrtlRxWarning;
  applyErrorFrame(makeErrorFrame(can_err::kCrtl, d), s, st);
  EXPECT_EQ(s, BusState::kErrorWarning);
  d[1] = can_err::kCrtlTxPassive;
  applyErrorFrame(makeErrorFrame(can_err::kCrtl, d), s, st);
  EXPECT_EQ(s, BusState::kErrorPassive);
  applyErrorFrame(makeErrorFrame(can_err::kBusOff), s, st);
  EXPECT_EQ(s, BusState::kBusOff);
  applyErrorFrame(makeErrorFrame(can_err::kBusOff), s, st);  // still off: one event
  applyErrorFrame(makeErrorFrame(can_err::kTxTimeout), s, st);
  EXPECT_EQ(s, BusState::kBusOff);  // says nothing about the state
  applyErrorFrame(makeErrorFrame(can_err::kRestarted), s, st);
  EXPECT_EQ(s, BusState::kErrorActive);
  EXPECT_EQ(st.error_frames, 6u);
  EXPECT_EQ(st.bus_off_events, 1u);
  EXPECT_EQ(st.tx_timeouts, 1u);
  EXPECT_EQ(st.controller_problems, 2u);
  // error counters alone
  std::array<std::uint8_t, 8> c{};
  c[6] = 130;
  applyErrorFrame(makeErrorFrame(can_err::kCnt | can_err::kProt, c), s, st);
  EXPECT_EQ(s, BusState::kErrorPassive);
  c[6] = 100;
  applyErrorFrame(makeErrorFrame(can_err::kCnt, c), s, st);
  EXPECT_EQ(s, BusState::kErrorWarning);
  // not an error frame: nothing
  applyErrorFrame(frame(0x40, {}), s, st);
  EXPECT_EQ(st.error_frames, 8u);
}

// ---- virtual bus ------------------------------------------------------------------------

TEST(VirtualBusTest, DeliversToEveryOtherPortInSendOrder) {
  auto bus = makeBus();
  auto* a = attach(*bus, "a");
  auto* b = attach(*bus, "b");
  auto* c = attach(*bus, "c");
  std::array<CanFrame, 3> tx{frame(0x101, {1}), frame(0x102, {2, 2}), frame(0x1234567, {3}, true)};
  ASSERT_EQ(a->send(tx), 3u);
  for (VirtualBusPort* p : {b, c}) {
    std::array<CanFrame, 8> rx{};
    ASSERT_EQ(p->receive(rx), 3u) << p->name();
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_TRUE(sameFrame(rx[i], tx[i])) << i;
      EXPECT_EQ(rx[i].t_ns, 0);
    }
    EXPECT_EQ(p->stats().rx_frames, 3u);
    EXPECT_EQ(p->receive(rx), 0u);
  }
  std::array<CanFrame, 8> rx{};
  EXPECT_EQ(a->receive(rx), 0u);  // not back to the sender
  EXPECT_EQ(a->stats().tx_frames, 3u);
  EXPECT_EQ(bus->framesOnBus(), 3u);
}

TEST(VirtualBusTest, LoopbackDeliversToTheSenderToo) {
  auto bus = makeBus();
  auto* a = attach(*bus, "a", {.loopback = true});
  auto* b = attach(*bus, "b");
  const CanFrame f = frame(0x10, {9});
  ASSERT_EQ(a->send(std::span(&f, 1)), 1u);
  std::array<CanFrame, 2> rx{};
  EXPECT_EQ(a->receive(rx), 1u);
  EXPECT_EQ(b->receive(rx), 1u);
}

TEST(VirtualBusTest, TimeIsExplicitAndDelaysHoldLaterFramesBack) {
  auto bus = makeBus({.start_ns = 1000});
  auto* a = attach(*bus, "a");
  auto* b = attach(*bus, "b");
  ASSERT_TRUE(b->setFaults({.delay_ns = 500}).isOk());
  const CanFrame f1 = frame(1, {1});
  ASSERT_EQ(a->send(std::span(&f1, 1)), 1u);
  ASSERT_TRUE(b->setFaults({}).isOk());
  const CanFrame f2 = frame(2, {2});
  ASSERT_EQ(a->send(std::span(&f2, 1)), 1u);  // no delay, but behind f1
  std::array<CanFrame, 4> rx{};
  EXPECT_EQ(b->receive(rx), 0u);
  EXPECT_EQ(b->pending(), 2u);
  bus->advance(499);
  EXPECT_EQ(b->receive(rx), 0u);
  bus->advance(1);
  ASSERT_EQ(b->receive(rx), 2u);
  EXPECT_EQ(rx[0].id, 1u);
  EXPECT_EQ(rx[0].t_ns, 1500);
  EXPECT_EQ(rx[1].id, 2u);
  EXPECT_EQ(rx[1].t_ns, 1500);
  EXPECT_EQ(bus->faultStats().delayed, 1u);
  // the clock never goes back
  bus->setTime(10);
  EXPECT_EQ(bus->now(), 1500);
  bus->setTime(2000);
  EXPECT_EQ(bus->now(), 2000);
  bus->advance(-5);
  EXPECT_EQ(bus->now(), 2000);
  // a bus-wide delay applies to every receiver
  auto* c = attach(*bus, "c");
  ASSERT_TRUE(bus->setFaults({.delay_ns = 100}).isOk());
  ASSERT_EQ(a->send(std::span(&f1, 1)), 1u);
  EXPECT_EQ(b->receive(rx), 0u);
  EXPECT_EQ(c->receive(rx), 0u);
  bus->advance(100);
  ASSERT_EQ(b->receive(rx), 1u);
  EXPECT_EQ(rx[0].t_ns, 2100);
  EXPECT_EQ(c->receive(rx), 1u);
}

TEST(VirtualBusTest, DropsTheNextNFramesOnTheBusOrOnePort) {
  auto bus = makeBus();
  auto* a = attach(*bus, "a");
  auto* b = attach(*bus, "b");
  auto* c = attach(*bus, "c");
  ASSERT_TRUE(bus->setFaults({.drop_next = 2}).isOk());
  std::array<CanFrame, 5> tx{};
  for (std::size_t i = 0; i < tx.size(); ++i) tx[i] = frame(static_cast<std::uint32_t>(i), {});
  ASSERT_EQ(a->send(tx), 5u);  // the sender cannot tell
  std::array<CanFrame, 8> rx{};
  ASSERT_EQ(b->receive(rx), 3u);
  EXPECT_EQ(rx[0].id, 2u);
  ASSERT_EQ(c->receive(rx), 3u);
  EXPECT_EQ(bus->faults().drop_next, 0u);
  EXPECT_EQ(bus->framesOnBus(), 3u);
  // on one port only
  ASSERT_TRUE(c->setFaults({.drop_next = 1}).isOk());
  ASSERT_EQ(a->send(std::span(tx).first(2)), 2u);
  EXPECT_EQ(b->receive(rx), 2u);
  ASSERT_EQ(c->receive(rx), 1u);
  EXPECT_EQ(rx[0].id, 1u);
  EXPECT_EQ(bus->faultStats().dropped, 3u);
}

TEST(VirtualBusTest, RandomDropsAreSeededAndNearTheirProbability) {
  const auto run = [](std::uint64_t seed) {
    auto bus = makeBus({.rx_queue_capacity = 20000, .seed = seed});
    auto* a = attach(*bus, "a");
    auto* b = attach(*bus, "b");
    EXPECT_TRUE(b->setFaults({.drop_probability = 0.25}).isOk());
    std::vector<std::uint32_t> got;
    std::array<CanFrame, 64> rx{};
    for (std::uint32_t i = 0; i < 10000; ++i) {
      const CanFrame f = frame(i & 0x7FF, {static_cast<std::uint8_t>(i)});
      EXPECT_EQ(a->send(std::span(&f, 1)), 1u);
      const std::size_t n = b->receive(rx);
      for (std::size_t k = 0; k < n; ++k) got.push_back(i);
    }
    return got;
  };
  const auto r1 = run(7);
  const auto r2 = run(7);
  const auto r3 = run(8);
  EXPECT_EQ(r1, r2);
  EXPECT_NE(r1, r3);
  const double kept = static_cast<double>(r1.size()) / 10000.0;
  EXPECT_NEAR(kept, 0.75, 0.02);  // binomial sd ~0.0043
}

TEST(VirtualBusTest, CorruptionFlipsOneDataBitOrBecomesAnErrorFrame) {
  auto bus = makeBus({.seed = 3});
  auto* a = attach(*bus, "a");
  auto* b = attach(*bus, "b");
  auto* c = attach(*bus, "c");
  ASSERT_TRUE(bus->setFaults({.corrupt_next = 50}).isOk());
  std::array<CanFrame, 8> rx_b{};
  std::array<CanFrame, 8> rx_c{};
  for (int i = 0; i < 50; ++i) {
    const CanFrame f = frame(0x55, {0x00, 0xFF, 0xA5, 0x5A, 1, 2, 3, 4});
    ASSERT_EQ(a->send(std::span(&f, 1)), 1u);
    ASSERT_EQ(b->receive(rx_b), 1u);
    ASSERT_EQ(c->receive(rx_c), 1u);
    EXPECT_TRUE(sameFrame(rx_b[0], rx_c[0]));  // a bus fault: everyone sees the same
    int flipped = 0;
    for (std::size_t k = 0; k < 8; ++k) {
      flipped += __builtin_popcount(static_cast<unsigned>(rx_b[0].data[k] ^ f.data[k]));
    }
    EXPECT_EQ(flipped, 1);
    EXPECT_EQ(rx_b[0].id, f.id);
  }
  EXPECT_EQ(bus->faultStats().corrupted, 50u);
  // as error frames, on one port
  ASSERT_TRUE(c->setFaults({.corrupt_next = 1, .corrupt_as_error_frame = true}).isOk());
  const CanFrame f = frame(0x56, {1, 2});
  ASSERT_EQ(a->send(std::span(&f, 1)), 1u);
  ASSERT_EQ(b->receive(rx_b), 1u);
  EXPECT_TRUE(sameFrame(rx_b[0], f));
  ASSERT_EQ(c->receive(rx_c), 1u);
  EXPECT_TRUE(rx_c[0].error);
  EXPECT_EQ(rx_c[0].id, can_err::kProt | can_err::kBusError);
  EXPECT_EQ(rx_c[0].data[2], can_err::kProtBit);
  EXPECT_EQ(c->stats().error_frames, 1u);
  EXPECT_EQ(c->state(), BusState::kErrorActive);
  // a frame without data cannot have a data bit flipped
  ASSERT_TRUE(b->setFaults({.corrupt_next = 1}).isOk());
  const CanFrame empty = frame(0x57, {});
  ASSERT_EQ(a->send(std::span(&empty, 1)), 1u);
  ASSERT_EQ(b->receive(rx_b), 1u);
  EXPECT_TRUE(rx_b[0].error);
}

TEST(VirtualBusTest, BusOffAndRecovery) {
  auto bus = makeBus();
  auto* a = attach(*bus, "a");
  auto* b = attach(*bus, "b");
  std::array<CanFrame, 8> rx{};
  a->forceBusOff();
  EXPECT_EQ(a->state(), BusState::kBusOff);
  EXPECT_EQ(a->stats().bus_off_events, 1u);
  const CanFrame f = frame(0x1, {1});
  EXPECT_EQ(a->send(std::span(&f, 1)), 0u);
  EXPECT_EQ(a->stats().tx_errors, 1u);
  EXPECT_EQ(b->receive(rx), 0u);
  ASSERT_EQ(a->receive(rx), 1u);
  EXPECT_TRUE(rx[0].error);
  EXPECT_TRUE(decodeErrorFrame(rx[0]).bus_off);
  EXPECT_EQ(a->stats().bus_off_events, 1u);  // the error frame does not count it twice
  EXPECT_EQ(a->stats().error_frames, 1u);
  // a bus-off node hears nothing
  ASSERT_EQ(b->send(std::span(&f, 1)), 1u);
  EXPECT_EQ(a->receive(rx), 0u);
  a->recover();
  EXPECT_EQ(a->state(), BusState::kErrorActive);
  ASSERT_EQ(a->receive(rx), 1u);
  EXPECT_TRUE(decodeErrorFrame(rx[0]).restarted);
  EXPECT_EQ(a->state(), BusState::kErrorActive);
  EXPECT_EQ(a->send(std::span(&f, 1)), 1u);
  EXPECT_EQ(b->receive(rx), 1u);
  // warning and passive
  b->forceState(BusState::kErrorPassive);
  EXPECT_EQ(b->state(), BusState::kErrorPassive);
  ASSERT_EQ(b->receive(rx), 1u);
  EXPECT_EQ(b->state(), BusState::kErrorPassive);
  EXPECT_EQ(b->stats().controller_problems, 1u);
  b->forceState(BusState::kErrorWarning);
  ASSERT_EQ(b->receive(rx), 1u);
  EXPECT_EQ(b->state(), BusState::kErrorWarning);
  b->forceState(BusState::kErrorActive);
  ASSERT_EQ(b->receive(rx), 1u);
  EXPECT_EQ(b->state(), BusState::kErrorActive);
}

TEST(VirtualBusTest, FullQueuesDropAndCount) {
  auto bus = makeBus({.rx_queue_capacity = 4});
  auto* a = attach(*bus, "a");
  auto* b = attach(*bus, "b");
  std::array<CanFrame, 10> tx{};
  for (std::size_t i = 0; i < tx.size(); ++i) tx[i] = frame(static_cast<std::uint32_t>(i), {});
  ASSERT_EQ(a->send(tx), 10u);
  std::array<CanFrame, 16> rx{};
  ASSERT_EQ(b->receive(rx), 4u);
  EXPECT_EQ(rx[3].id, 3u);
  EXPECT_EQ(b->stats().rx_dropped, 6u);
  // and the ring wraps correctly
  ASSERT_EQ(a->send(std::span(tx).first(3)), 3u);
  ASSERT_EQ(b->receive(std::span(rx).first(2)), 2u);
  ASSERT_EQ(a->send(std::span(tx).subspan(3, 3)), 3u);
  ASSERT_EQ(b->receive(rx), 4u);
  EXPECT_EQ(rx[0].id, 2u);
  EXPECT_EQ(rx[3].id, 5u);
}

TEST(VirtualBusTest, RefusedAndInvalidSendsStopTheBatch) {
  auto bus = makeBus();
  auto* a = attach(*bus, "a");
  auto* classic = attach(*bus, "classic", {.fd_capable = false});
  std::array<CanFrame, 4> tx{frame(1, {}), frame(2, {}), frame(3, {}), frame(4, {})};
  a->refuseNextSends(1);
  EXPECT_EQ(a->send(tx), 0u);
  EXPECT_EQ(a->stats().tx_no_buffer, 1u);
  EXPECT_EQ(a->send(tx), 4u);
  tx[2].len = 9;  // invalid
  EXPECT_EQ(a->send(tx), 2u);
  EXPECT_EQ(a->stats().tx_errors, 1u);
  // FD on a classic port: refused; an FD frame reaching a classic port: a form error
  const CanFrame fd = fdFrame(0x10, 16, 1);
  EXPECT_EQ(classic->send(std::span(&fd, 1)), 0u);
  EXPECT_EQ(classic->stats().tx_errors, 1u);
  EXPECT_FALSE(classic->fdCapable());
  std::array<CanFrame, 8> rx{};
  ASSERT_EQ(classic->receive(rx), 6u);
  ASSERT_EQ(a->send(std::span(&fd, 1)), 1u);
  ASSERT_EQ(classic->receive(rx), 1u);
  EXPECT_TRUE(rx[0].error);
  EXPECT_EQ(rx[0].data[2], can_err::kProtForm);
}

TEST(VirtualBusTest, SetupErrorsSayWhatToDo) {
  EXPECT_FALSE(VirtualBus::create({.max_ports = 0}).hasValue());
  EXPECT_FALSE(VirtualBus::create({.rx_queue_capacity = 0}).hasValue());
  auto bus = makeBus({.max_ports = 2});
  ASSERT_TRUE(bus->attach("a").hasValue());
  auto dup = bus->attach("a");
  ASSERT_FALSE(dup.hasValue());
  EXPECT_NE(dup.error().message.find("already attached"), std::string::npos);
  ASSERT_TRUE(bus->attach("b").hasValue());
  auto full = bus->attach("c");
  ASSERT_FALSE(full.hasValue());
  EXPECT_NE(full.error().message.find("max_ports"), std::string::npos);
  EXPECT_EQ(bus->setFaults({.drop_probability = 1.5}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bus->port(0)->setFaults({.delay_ns = -1}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bus->port(2), nullptr);
}

TEST(VirtualBusTest, TheCyclePathDoesNotAllocate) {
  auto bus = makeBus({.rx_queue_capacity = 64});
  auto* master = attach(*bus, "master");
  auto* drive = attach(*bus, "drive");
  auto* sniffer = attach(*bus, "sniffer", {.loopback = true});
  std::array<CanFrame, 4> tx{frame(0x201, {1, 2, 3, 4}), frame(0x301, {5, 6}),
                             fdFrame(0x401, 64, 3), frame(0x80, {})};
  std::array<CanFrame, 16> rx{};
  const auto cycle = [&](int i) {
    tx[0].data[0] = static_cast<std::uint8_t>(i);
    (void)master->send(tx);
    const CanFrame reply = frame(0x181, {static_cast<std::uint8_t>(i)});
    (void)drive->send(std::span(&reply, 1));
    bus->advance(1'000'000);
    (void)master->receive(rx);
    (void)drive->receive(rx);
    while (sniffer->receive(rx) > 0) {
    }
    switch (i % 50) {
      case 10:
        (void)bus->setFaults({.drop_next = 2, .delay_ns = 2'000'000, .corrupt_probability = 0.3});
        break;
      case 20:
        (void)drive->setFaults(
            {.drop_probability = 0.2, .corrupt_next = 3, .corrupt_as_error_frame = true});
        break;
      case 30:
        drive->forceBusOff();
        break;
      case 35:
        drive->recover();
        drive->refuseNextSends(2);
        break;
      case 40:
        (void)bus->setFaults({});
        (void)drive->setFaults({});
        master->forceState(BusState::kErrorPassive);
        break;
      case 45:
        master->forceState(BusState::kErrorActive);
        break;
      default:
        break;
    }
  };
  for (int i = 0; i < 100; ++i) cycle(i);  // warm-up
  const std::uint64_t rx_before = master->stats().rx_frames;
  hc::test::AllocGuard guard;
  for (int i = 0; i < 2000; ++i) cycle(i);
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_GT(master->stats().rx_frames, rx_before);
  EXPECT_GT(drive->stats().error_frames, 0u);
  EXPECT_GT(bus->faultStats().dropped, 0u);
}

// ---- candump ----------------------------------------------------------------------------

CandumpRecord parseOk(std::string_view line) {
  auto r = parseCandumpLine(line);
  EXPECT_TRUE(r.hasValue()) << line << ": " << (r ? "" : r.error().message);
  return r ? *r : CandumpRecord{};
}

TEST(CandumpTest, ParsesLinesAsCandumpPrintsThem) {
  auto r = parseOk("(1700000000.123456) vcan0 123#DEADBEEF");
  EXPECT_EQ(r.iface, "vcan0");
  EXPECT_EQ(r.frame.t_ns, 1'700'000'000'123'456'000);
  EXPECT_TRUE(sameFrame(r.frame, frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF})));

  r = parseOk("(1700000000.123456) vcan0 12345678#");
  EXPECT_TRUE(sameFrame(r.frame, frame(0x12345678, {}, true)));

  r = parseOk("(1700000000.123456) vcan0 123##1112233");
  CanFrame fd = fdFrame(0x123, 3, 0, true);
  fd.data = {0x11, 0x22, 0x33};
  EXPECT_TRUE(sameFrame(r.frame, fd));

  r = parseOk("(1700000000.123456) vcan0 123##5112233");  // with FDF, as kernels >= 6.0 report
  EXPECT_TRUE(sameFrame(r.frame, fd));
  r = parseOk("(1700000000.123456) vcan0 123##3112233");
  EXPECT_TRUE(r.frame.brs && r.frame.esi);
  r = parseOk("(1700000000.123456) vcan0 123##0");
  EXPECT_TRUE(r.frame.fd && !r.frame.brs && r.frame.len == 0);

  r = parseOk("(1700000000.123456) vcan0 123#R");
  EXPECT_TRUE(r.frame.rtr);
  EXPECT_EQ(r.frame.len, 0);
  r = parseOk("(1700000000.123456) vcan0 1ABCDEF0#R8");
  EXPECT_TRUE(r.frame.rtr && r.frame.extended);
  EXPECT_EQ(r.frame.len, 8);

  r = parseOk("(1700000000.000001) can1 20000044#0004000000000000");
  EXPECT_TRUE(r.frame.error);
  EXPECT_EQ(r.frame.id, can_err::kBusOff | can_err::kCrtl);
  EXPECT_EQ(r.frame.len, 8);
  EXPECT_EQ(r.frame.t_ns, 1'700'000'000'000'001'000);
  EXPECT_TRUE(decodeErrorFrame(r.frame).bus_off);

  r = parseOk("(1700000000.123456) vcan0 123#de.ad.be.ef\r\n");
  EXPECT_TRUE(sameFrame(r.frame, frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF})));
  r = parseOk("(1700000000.123456) vcan0 123#1122334455667788_C");
  EXPECT_EQ(r.frame.len, 8);
  r = parseOk("(0.5) x 7FF#");
  EXPECT_EQ(r.frame.t_ns, 500'000'000);
  r = parseOk("(1700000000.123456) vcan0 7FF##4" + std::string(128, 'A'));
  EXPECT_EQ(r.frame.len, 64);
}

TEST(CandumpTest, FormatsLikeCandump) {
  CanFrame f = frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF});
  f.t_ns = 1'700'000'000'123'456'789;
  EXPECT_EQ(formatCandump(f, "vcan0"), "(1700000000.123456) vcan0 123#DEADBEEF");
  CanFrame e = frame(0x12345678, {}, true);
  e.t_ns = 5'000;
  EXPECT_EQ(formatCandump(e, "can0"), "(0.000005) can0 12345678#");
  CanFrame r = frame(0x1, {});
  r.rtr = true;
  EXPECT_EQ(formatCandump(r, "can0"), "(0.000000) can0 001#R");
  r.len = 3;
  EXPECT_EQ(formatCandump(r, "can0"), "(0.000000) can0 001#R3");
  CanFrame fd = fdFrame(0x123, 3, 0x11, true);
  EXPECT_EQ(formatCandump(fd, "vcan0"), "(0.000000) vcan0 123##5111213");
  fd.brs = false;
  EXPECT_EQ(formatCandump(fd, "vcan0"), "(0.000000) vcan0 123##4111213");
  const CanFrame err = makeErrorFrame(can_err::kBusOff, {0, 0, 0, 0, 0, 0, 0x80, 0});
  EXPECT_EQ(formatCandump(err, "can0"), "(0.000000) can0 20000040#0000000000008000");
  CanFrame neg = frame(0x7FF, {});
  neg.t_ns = -5;
  EXPECT_EQ(formatCandump(neg, "c"), "(0.000000) c 7FF#");
  // a buffer too small: 0, nothing overrun
  std::array<char, 12> small{};
  EXPECT_EQ(formatCandump(f, "vcan0", std::span<char>(small)), 0u);
  // the longest line fits kCandumpMaxLine
  CanFrame big = fdFrame(0x1FFFFFFF, 64, 0xF0);
  big.extended = true;
  big.esi = true;
  big.t_ns = std::numeric_limits<std::int64_t>::max();
  std::array<char, kCandumpMaxLine + 1> line{};
  EXPECT_GT(formatCandump(big, "fifteen-chars-x", std::span<char>(line)), 0u);
}

TEST(CandumpTest, RejectsMalformedLinesWithAReason) {
  const char* bad[] = {
      "",
      "1700000000.123456 vcan0 123#00",                      // no parentheses
      "(1700000000.123456)vcan0 123#00",                     // no space
      "(1700000000) vcan0 123#00",                           // no fraction
      "(1700000000.123456) vcan0",                           // no frame
      "(1700000000.123456) vcan0 1234#00",                   // 4-digit id
      "(1700000000.123456) vcan0 800#00",                    // 11-bit id too big
      "(1700000000.123456) vcan0 5FFFFFFF#00",               // RTR/EFF flag bits are not id bits
      "(1700000000.123456) vcan0 123#0",                     // half a byte
      "(1700000000.123456) vcan0 123#0G",                    // not hex
      "(1700000000.123456) vcan0 123#112233445566778899",    // 9 classic bytes
      "(1700000000.123456) vcan0 123##1112233445566778899",  // 9 bytes: no FD length
      "(1700000000.123456) vcan0 123##",                     // no flags
      "(1700000000.123456) vcan0 123#R9",
      "(1700000000.123456) vcan0 123#RX",
      "(1700000000.123456) vcan0 123",
  };
  for (const char* line : bad) {
    auto r = parseCandumpLine(line);
    ASSERT_FALSE(r.hasValue()) << "accepted: " << line;
    EXPECT_NE(r.error().message.find("column"), std::string::npos) << r.error().message;
  }
  auto r = parseCandumpLine("(1700000000.123456) vcan0 123##1112233445566778899");
  ASSERT_FALSE(r.hasValue());
  EXPECT_NE(r.error().message.find("not a CAN FD length"), std::string::npos);
}

CanFrame randomFrame(std::mt19937_64& rng) {
  CanFrame f;
  const unsigned kind = static_cast<unsigned>(rng() % 10);
  f.t_ns = static_cast<std::int64_t>(rng() % 4'000'000'000'000'000'000ull) / 1000 * 1000;
  if (kind == 0) {  // error frame
    f.error = true;
    f.id = static_cast<std::uint32_t>(rng()) & 0x3FF;
    f.len = 8;
  } else {
    f.extended = (rng() & 1) != 0;
    f.id = static_cast<std::uint32_t>(rng()) & (f.extended ? kCanEffMask : kCanSffMask);
    if (kind <= 4) {
      f.fd = true;
      f.brs = (rng() & 1) != 0;
      f.esi = (rng() & 1) != 0;
      f.len = canFdRoundUp(rng() % 65);
    } else {
      f.rtr = kind == 5;
      f.len = static_cast<std::uint8_t>(rng() % 9);
    }
  }
  if (!f.rtr) {
    for (std::size_t i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(rng());
  }
  return f;
}

TEST(CandumpTest, ParseOfFormatIsTheIdentityOnRandomFrames) {
  std::mt19937_64 rng(20240611);
  const char* ifaces[] = {"can0", "vcan0", "slcan12", "x"};
  for (int i = 0; i < 20000; ++i) {
    const CanFrame f = randomFrame(rng);
    const char* iface = ifaces[i % 4];
    const std::string line = formatCandump(f, iface);
    auto r = parseCandumpLine(line);
    ASSERT_TRUE(r.hasValue()) << line << ": " << r.error().message;
    ASSERT_TRUE(sameFrame(r->frame, f)) << line;
    ASSERT_EQ(r->frame.t_ns, f.t_ns) << line;
    ASSERT_EQ(r->iface, iface);
    ASSERT_EQ(formatCandump(r->frame, r->iface), line);
  }
}

std::vector<std::string> readLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

std::string tempPath(const std::string& name) {
  return ::testing::TempDir() + "hc_candump_" + std::to_string(::getpid()) + "_" + name + ".log";
}

TEST(CandumpLoggerTest, WritesWhatThePushedFramesAre) {
  const std::string path = tempPath("frames");
  auto logger = CandumpLogger::start(
      {.path = path, .ifaces = {"can0", "vcan1"}, .wall_clock = false, .poll_period_ns = 200'000});
  ASSERT_TRUE(logger.hasValue()) << logger.error().message;
  std::mt19937_64 rng(5);
  std::vector<std::pair<CanFrame, int>> pushed;
  for (int i = 0; i < 3000; ++i) {
    const CanFrame f = randomFrame(rng);
    const int iface = i % 2;
    if ((*logger)->push(f, static_cast<std::uint8_t>(iface))) pushed.emplace_back(f, iface);
    if (i % 500 == 0) sleepUntilNs(monotonicNs() + 1'000'000);
  }
  EXPECT_FALSE((*logger)->push(pushed[0].first, 2));  // no such interface index
  (*logger)->stop();
  EXPECT_EQ((*logger)->written(), pushed.size());
  EXPECT_EQ((*logger)->dropped() + pushed.size(), 3001u);
  EXPECT_EQ((*logger)->writeErrors(), 0u);
  const auto lines = readLines(path);
  ASSERT_EQ(lines.size(), pushed.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    auto r = parseCandumpLine(lines[i]);
    ASSERT_TRUE(r.hasValue()) << r.error().message;
    EXPECT_TRUE(sameFrame(r->frame, pushed[i].first)) << lines[i];
    EXPECT_EQ(r->frame.t_ns, pushed[i].first.t_ns / 1000 * 1000);
    EXPECT_EQ(r->iface, pushed[i].second == 0 ? "can0" : "vcan1");
  }
  std::remove(path.c_str());
}

TEST(CandumpLoggerTest, WallClockStampsLikeCandump) {
  const std::string path = tempPath("wall");
  auto logger = CandumpLogger::start({.path = path});
  ASSERT_TRUE(logger.hasValue()) << logger.error().message;
  CanFrame f = frame(0x100, {1});
  f.t_ns = monotonicNs();
  ASSERT_TRUE((*logger)->push(f));
  (*logger)->flush();
  EXPECT_EQ((*logger)->written(), 1u);
  timespec rt{};
  clock_gettime(CLOCK_REALTIME, &rt);
  const std::int64_t wall_ns = static_cast<std::int64_t>(rt.tv_sec) * kNsPerS + rt.tv_nsec;
  const auto lines = readLines(path);
  ASSERT_EQ(lines.size(), 1u);
  auto r = parseCandumpLine(lines[0]);
  ASSERT_TRUE(r.hasValue());
  EXPECT_NEAR(static_cast<double>(r->frame.t_ns), static_cast<double>(wall_ns), 5e9);
  (*logger)->stop();
  std::remove(path.c_str());
}

TEST(CandumpLoggerTest, PushIsAllocationFreeAndCountsDrops) {
  const std::string path = tempPath("drops");
  // a slow poll: the ring fills before the thread looks
  auto logger = CandumpLogger::start({.path = path, .poll_period_ns = 10'000'000'000});
  ASSERT_TRUE(logger.hasValue()) << logger.error().message;
  CandumpLogger& log = **logger;
  CanFrame f = frame(0x181, {1, 2, 3});
  std::array<CanFrame, 4> batch{f, f, f, f};
  sleepUntilNs(monotonicNs() + 20'000'000);  // let the thread start and go to sleep
  std::size_t queued = 0;
  {
    hc::test::AllocGuard guard;
    for (std::size_t i = 0; i < 1000; ++i) {
      f.data[0] = static_cast<std::uint8_t>(i);
      queued += log.push(f) ? 1 : 0;
    }
    for (std::size_t i = 0; i < 1000; ++i) queued += log.push(batch);
    EXPECT_EQ(guard.allocations(), 0u);
    EXPECT_EQ(guard.frees(), 0u);
  }
  EXPECT_EQ(queued, CandumpLogger::kRingCapacity);
  EXPECT_EQ(log.dropped(), 5000u - CandumpLogger::kRingCapacity);
  log.stop();
  EXPECT_EQ(log.written(), CandumpLogger::kRingCapacity);
  EXPECT_EQ(readLines(path).size(), CandumpLogger::kRingCapacity);
  std::remove(path.c_str());
}

TEST(CandumpLoggerTest, SetupErrors) {
  EXPECT_FALSE(CandumpLogger::start({.path = ""}).hasValue());
  EXPECT_FALSE(CandumpLogger::start({.path = tempPath("x"), .ifaces = {}}).hasValue());
  EXPECT_FALSE(CandumpLogger::start({.path = tempPath("x"), .ifaces = {"has space"}}).hasValue());
  EXPECT_FALSE(CandumpLogger::start({.path = tempPath("x"), .poll_period_ns = 1}).hasValue());
  auto r = CandumpLogger::start({.path = ::testing::TempDir() + "no/such/dir/x.log"});
  ASSERT_FALSE(r.hasValue());
  EXPECT_NE(r.error().message.find("cannot open"), std::string::npos);
}

#ifdef HC_LOG2LONG
// can-utils' own parser (log2long reads candump -L lines from stdin) reads our log
TEST(CandumpLoggerTest, CanUtilsLog2LongReadsOurLog) {
  const std::string path = tempPath("log2long");
  {
    auto logger = CandumpLogger::start({.path = path, .ifaces = {"vcan0"}});
    ASSERT_TRUE(logger.hasValue());
    ASSERT_TRUE((*logger)->push(frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF})));
    ASSERT_TRUE((*logger)->push(frame(0x1ABCDE, {0x01}, true)));
    CanFrame fd = fdFrame(0x321, 12, 0xA0);
    ASSERT_TRUE((*logger)->push(fd));
    CanFrame r = frame(0x7FF, {});
    r.rtr = true;
    ASSERT_TRUE((*logger)->push(r));
    (*logger)->stop();
  }
  const std::string cmd = std::string(HC_LOG2LONG) + " < " + path;
  std::FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof(buf), p) != nullptr) out += buf;
  EXPECT_EQ(::pclose(p), 0) << out;
  std::istringstream lines(out);
  std::vector<std::string> got;
  for (std::string l; std::getline(lines, l);) got.push_back(l);
  ASSERT_EQ(got.size(), 4u) << out;
  EXPECT_NE(got[0].find("123"), std::string::npos) << got[0];
  EXPECT_NE(got[0].find("DE AD BE EF"), std::string::npos) << got[0];
  EXPECT_NE(got[1].find("001ABCDE"), std::string::npos) << got[1];
  EXPECT_NE(got[2].find("A0 A1 A2 A3 A4 A5 A6 A7 A8 A9 AA AB"), std::string::npos) << got[2];
  EXPECT_NE(got[3].find("remote request"), std::string::npos) << got[3];
  std::remove(path.c_str());
}
#endif

}  // namespace
}  // namespace hc::hal
