// SocketCAN backend against a real kernel CAN interface: vcan0 with mtu 72 (or
// $HC_CAN_IFACE). These tests FAIL, never skip, when the interface is missing:
// run them where `ip link add dev vcan0 type vcan && ip link set vcan0 up` works,
// or in the VM of toolchain/vcan-vm.sh (ctest label `socketcan`).
//
// The mtu-16 test needs an mtu-16 interface: $HC_CAN_CLASSIC_IFACE, else vcan1
// if it has mtu 16, else it switches vcan0 to mtu 16 and back, which needs
// CAP_NET_ADMIN (root in the VM). The stopped-interface part runs only then.
// All tests run in one process (one ctest test, RUN_SERIAL) because they count
// frames on a shared interface; each uses its own id range and filters.

#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/socketcan.hpp"
#include "hc/rt/clock.hpp"

namespace hc::hal {
namespace {

std::string iface() {
  const char* e = std::getenv("HC_CAN_IFACE");
  return e != nullptr && *e != '\0' ? e : "vcan0";
}

const char* kHowTo =
    "\nThese tests need a CAN interface with mtu 72: ip link add dev vcan0 type vcan && ip "
    "link set vcan0 up (as root), or run them in toolchain/vcan-vm.sh (ctest -L socketcan).";

std::unique_ptr<SocketCanTransport> openOrFail(SocketCanConfig c) {
  auto t = SocketCanTransport::open(c);
  EXPECT_TRUE(t.hasValue()) << (t ? "" : t.error().message) << kHowTo;
  return t ? std::move(t).value() : nullptr;
}

SocketCanConfig named(const std::string& name) {
  SocketCanConfig c;
  c.interface = name;
  return c;
}

SocketCanConfig config(std::vector<SocketCanFilter> filters = {}, bool fd = false) {
  SocketCanConfig c;
  c.interface = iface();
  c.fd = fd;
  c.filters = std::move(filters);
  return c;
}

// one filter for the 16 ids base..base+15 (11-bit)
std::vector<SocketCanFilter> range16(std::uint32_t base) {
  return {SocketCanFilter{.id = base, .mask = 0x7F0, .extended = false}};
}

CanFrame frame(std::uint32_t id, std::size_t len, std::uint8_t seed) {
  CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(len);
  for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(seed + 7 * i);
  return f;
}

// Reads until `want` frames arrived or timeout_ms passed without one.
std::vector<CanFrame> receiveN(SocketCanTransport& t, std::size_t want, int timeout_ms = 2000) {
  std::vector<CanFrame> got;
  std::array<CanFrame, 64> buf{};
  while (got.size() < want) {
    const std::size_t n = t.receive(buf);
    got.insert(got.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
    if (n == 0) {
      pollfd p{t.nativeHandle(), POLLIN, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) break;
    }
  }
  return got;
}

void drain(SocketCanTransport& t) { (void)receiveN(t, 1'000'000, 50); }

// A raw socket of our own, for what the transport refuses to do (send error frames).
struct RawSocket {
  int fd = -1;
  explicit RawSocket(const std::string& name) {
    fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) return;
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(if_nametoindex(name.c_str()));
    if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
      ::close(fd);
      fd = -1;
    }
  }
  ~RawSocket() {
    if (fd >= 0) ::close(fd);
  }
  bool sendError(std::uint32_t classes, std::array<std::uint8_t, 8> data = {}) const {
    can_frame f{};
    f.can_id = CAN_ERR_FLAG | classes;
    f.len = 8;
    std::memcpy(f.data, data.data(), 8);
    return ::write(fd, &f, sizeof(f)) == static_cast<ssize_t>(sizeof(f));
  }
};

// Every test first needs the interface: one clear failure per test if it is missing.
class SocketCanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static const std::string problem = [] {
      auto t = SocketCanTransport::open(config());
      return t ? std::string() : t.error().message;
    }();
    ASSERT_TRUE(problem.empty()) << problem << kHowTo;
  }
};

TEST_F(SocketCanTest, OpensClassicAndFd) {
  auto classic = openOrFail(config());
  ASSERT_NE(classic, nullptr);
  EXPECT_FALSE(classic->fdCapable());
  EXPECT_EQ(classic->interfaceName(), iface());
  EXPECT_GT(classic->rcvbufBytes(), 0);
  auto fd = openOrFail(config({}, true));
  ASSERT_NE(fd, nullptr) << iface() << " must have mtu 72 (CAN FD) for this test";
  EXPECT_TRUE(fd->fdCapable());
  EXPECT_EQ(fd->mtu(), 72);
  EXPECT_EQ(fd->state(), BusState::kErrorActive);
}

TEST_F(SocketCanTest, MissingOrWrongInterfacesSayWhatToDo) {
  auto t = SocketCanTransport::open(named("vcannosuch9"));
  ASSERT_FALSE(t.hasValue());
  EXPECT_NE(t.error().message.find("no CAN interface 'vcannosuch9': ip link add dev vcannosuch9 "
                                   "type vcan"),
            std::string::npos)
      << t.error().message << kHowTo;
  auto lo = SocketCanTransport::open(named("lo"));
  ASSERT_FALSE(lo.hasValue());
  EXPECT_NE(lo.error().message.find("'lo' is not a CAN interface"), std::string::npos)
      << lo.error().message << kHowTo;
  auto longname = SocketCanTransport::open(named("a-name-of-16-chr"));
  ASSERT_FALSE(longname.hasValue());
  EXPECT_EQ(longname.error().code, StatusCode::kInvalidArgument);
}

TEST_F(SocketCanTest, RoundTripBetweenTwoSocketsWithMonotonicTimestamps) {
  auto a = openOrFail(config(range16(0x100)));
  auto b = openOrFail(config(range16(0x100)));
  ASSERT_TRUE(a && b);
  drain(*b);
  std::vector<CanFrame> tx;
  for (std::uint32_t i = 0; i < 100; ++i) tx.push_back(frame(0x100 + (i % 16), i % 9, i & 0xFF));
  tx[5].rtr = true;
  tx[5].len = 4;
  const std::int64_t before = monotonicNs();
  ASSERT_EQ(a->send(tx), tx.size());
  const auto rx = receiveN(*b, tx.size());
  const std::int64_t after = monotonicNs();
  ASSERT_EQ(rx.size(), tx.size());
  std::int64_t last = 0;
  for (std::size_t i = 0; i < tx.size(); ++i) {
    EXPECT_TRUE(sameFrame(rx[i], tx[i])) << i;
    // SO_TIMESTAMPNS (CLOCK_REALTIME) converted to CLOCK_MONOTONIC; 2 ms for the conversion
    EXPECT_GE(rx[i].t_ns, before - 2'000'000) << i;
    EXPECT_LE(rx[i].t_ns, after + 2'000'000) << i;
    EXPECT_GE(rx[i].t_ns, last);
    last = rx[i].t_ns;
  }
  EXPECT_EQ(a->stats().tx_frames, tx.size());
  EXPECT_EQ(b->stats().rx_frames, tx.size());
  EXPECT_EQ(b->stats().rx_dropped, 0u);
  // not back to the sender (CAN_RAW_RECV_OWN_MSGS off) ...
  EXPECT_TRUE(receiveN(*a, 1, 50).empty());
  // ... unless asked
  SocketCanConfig own = config(range16(0x100));
  own.receive_own = true;
  auto c = openOrFail(own);
  ASSERT_NE(c, nullptr);
  ASSERT_EQ(c->send(std::span(tx).first(3)), 3u);
  EXPECT_EQ(receiveN(*c, 3).size(), 3u);
  EXPECT_EQ(receiveN(*b, 3).size(), 3u);
}

TEST_F(SocketCanTest, FdRoundTripKeepsFlagsAndLength) {
  auto a = openOrFail(config(range16(0x110), true));
  auto b = openOrFail(config(range16(0x110), true));
  auto classic = openOrFail(config(range16(0x110), false));
  ASSERT_TRUE(a && b && classic);
  std::vector<CanFrame> tx;
  const std::size_t lens[] = {0, 1, 8, 12, 16, 20, 24, 32, 48, 64};
  for (std::size_t i = 0; i < 10; ++i) {
    CanFrame f =
        frame(0x110 + static_cast<std::uint32_t>(i), lens[i], static_cast<std::uint8_t>(i));
    f.fd = true;
    f.brs = (i % 2) == 0;
    f.esi = (i % 3) == 0;
    tx.push_back(f);
  }
  CanFrame ext = frame(0x110, 64, 9);
  ext.fd = true;
  ext.extended = true;  // a 29-bit id: not in the 11-bit filter
  tx.push_back(ext);
  tx.push_back(frame(0x11F, 8, 1));  // a classic frame on the FD socket
  ASSERT_EQ(a->send(tx), tx.size());
  const auto rx = receiveN(*b, tx.size() - 1);
  ASSERT_EQ(rx.size(), tx.size() - 1);
  for (std::size_t i = 0; i < 10; ++i) EXPECT_TRUE(sameFrame(rx[i], tx[i])) << i;
  EXPECT_TRUE(sameFrame(rx[10], tx[11]));
  EXPECT_TRUE(receiveN(*b, 1, 50).empty());
  // a classic socket gets the classic frame only (the kernel does not hand it FD frames)
  const auto rx_classic = receiveN(*classic, 1);
  ASSERT_EQ(rx_classic.size(), 1u);
  EXPECT_TRUE(sameFrame(rx_classic[0], tx[11]));
  EXPECT_TRUE(receiveN(*classic, 1, 50).empty());
  // and cannot send FD
  EXPECT_EQ(classic->send(std::span(tx).first(1)), 0u);
  EXPECT_EQ(classic->stats().tx_errors, 1u);
}

TEST_F(SocketCanTest, IdFilters) {
  auto a = openOrFail(config());
  std::vector<SocketCanFilter> f = {
      {.id = 0x120, .mask = 0x7F8, .extended = false},          // 0x120..0x127
      {.id = 0x1ABC000, .mask = 0x1FFFF000, .extended = true},  // 0x1ABC000..0x1ABCFFF
  };
  auto b = openOrFail(config(f));
  auto inv = openOrFail(config({{.id = 0x120, .mask = 0x7F0, .invert = true}}));
  ASSERT_TRUE(a && b && inv);
  drain(*b);
  drain(*inv);
  std::vector<CanFrame> tx = {frame(0x121, 1, 1), frame(0x128, 1, 2), frame(0x127, 1, 3)};
  CanFrame e1 = frame(0x1ABC123, 2, 4);
  e1.extended = true;
  CanFrame e2 = frame(0x1ABD123, 2, 5);
  e2.extended = true;
  CanFrame e3 = frame(0x121, 2, 6);  // 29-bit 0x121: not the 11-bit filter
  e3.extended = true;
  tx.push_back(e1);
  tx.push_back(e2);
  tx.push_back(e3);
  ASSERT_EQ(a->send(tx), tx.size());
  const auto rx = receiveN(*b, 3);
  ASSERT_EQ(rx.size(), 3u);
  EXPECT_TRUE(sameFrame(rx[0], tx[0]));
  EXPECT_TRUE(sameFrame(rx[1], tx[2]));
  EXPECT_TRUE(sameFrame(rx[2], e1));
  EXPECT_TRUE(receiveN(*b, 1, 50).empty());
  // inverted 0x120..0x12F (11-bit): passes every other frame, 29-bit ones included
  std::vector<CanFrame> rx_inv = receiveN(*inv, 1'000'000, 100);
  std::size_t ours = 0;
  for (const CanFrame& r : rx_inv) {
    EXPECT_FALSE(!r.extended && r.id >= 0x120 && r.id <= 0x12F) << std::hex << r.id;
    for (const CanFrame& t : tx) ours += sameFrame(r, t) ? 1 : 0;
  }
  EXPECT_EQ(ours, 3u);  // e1, e2, e3
}

TEST_F(SocketCanTest, ErrorFramesSetStateAndCounters) {
  SocketCanConfig c = config({{.id = 0, .mask = 0x7FF}});  // data: id 0 only
  auto t = openOrFail(c);
  ASSERT_NE(t, nullptr);
  RawSocket raw(iface());
  ASSERT_GE(raw.fd, 0) << std::strerror(errno);
  std::array<std::uint8_t, 8> d{};
  d[1] = CAN_ERR_CRTL_TX_PASSIVE;
  ASSERT_TRUE(raw.sendError(CAN_ERR_CRTL, d));
  auto rx = receiveN(*t, 1);
  ASSERT_EQ(rx.size(), 1u) << "an error frame written on vcan must reach CAN_RAW_ERR_FILTER";
  EXPECT_TRUE(rx[0].error);
  EXPECT_EQ(rx[0].id, can_err::kCrtl);
  EXPECT_EQ(t->state(), BusState::kErrorPassive);
  ASSERT_TRUE(raw.sendError(CAN_ERR_BUSOFF));
  ASSERT_TRUE(raw.sendError(CAN_ERR_TX_TIMEOUT));
  rx = receiveN(*t, 2);
  ASSERT_EQ(rx.size(), 2u);
  EXPECT_EQ(t->state(), BusState::kBusOff);
  ASSERT_TRUE(raw.sendError(CAN_ERR_RESTARTED));
  rx = receiveN(*t, 1);
  ASSERT_EQ(rx.size(), 1u);
  EXPECT_EQ(t->state(), BusState::kErrorActive);
  const CanStats& s = t->stats();
  EXPECT_EQ(s.error_frames, 4u);
  EXPECT_EQ(s.bus_off_events, 1u);
  EXPECT_EQ(s.tx_timeouts, 1u);
  EXPECT_EQ(s.controller_problems, 1u);
  EXPECT_EQ(s.rx_frames, 0u);
  // classes outside the mask are not delivered
  ASSERT_TRUE(raw.sendError(CAN_ERR_BUSERROR | CAN_ERR_PROT));
  EXPECT_TRUE(receiveN(*t, 1, 50).empty());
  SocketCanConfig none = c;
  none.error_mask = 0;
  auto quiet = openOrFail(none);
  ASSERT_NE(quiet, nullptr);
  ASSERT_TRUE(raw.sendError(CAN_ERR_BUSOFF));
  EXPECT_TRUE(receiveN(*quiet, 1, 50).empty());
  EXPECT_EQ(receiveN(*t, 1).size(), 1u);
}

TEST_F(SocketCanTest, UnpacedFramesOverflowASmallBufferAndTheDropsAreCounted) {
  constexpr std::uint32_t kBase = 0x130;
  SocketCanConfig small = config(range16(kBase));
  small.rcvbuf_bytes = 1;  // the kernel's minimum: a few frames
  auto reader = openOrFail(small);
  SocketCanConfig big = config(range16(kBase));
  big.rcvbuf_bytes = 16 << 20;
  auto big_reader = openOrFail(big);
  auto writer = openOrFail(config(range16(kBase)));
  ASSERT_TRUE(reader && big_reader && writer);
  drain(*reader);
  drain(*big_reader);
  constexpr std::size_t kFrames = 5000;
  std::vector<CanFrame> tx;
  for (std::size_t i = 0; i < kFrames; ++i) {
    tx.push_back(
        frame(kBase + static_cast<std::uint32_t>(i % 16), 8, static_cast<std::uint8_t>(i)));
  }
  std::size_t sent = 0;
  for (int attempt = 0; attempt < 100000 && sent < kFrames; ++attempt) {
    sent += writer->send(std::span(tx).subspan(sent));
  }
  ASSERT_EQ(sent, kFrames);
  std::vector<CanFrame> got = receiveN(*reader, kFrames, 200);
  // SO_RXQ_OVFL rides on the next frame queued: one more frame carries the last drops
  const CanFrame marker = frame(kBase, 1, 0xEE);
  ASSERT_EQ(writer->send(std::span(&marker, 1)), 1u);
  const auto tail = receiveN(*reader, 1);
  ASSERT_EQ(tail.size(), 1u);
  EXPECT_TRUE(sameFrame(tail.back(), marker));
  const CanStats& s = reader->stats();
  EXPECT_GT(s.rx_dropped, 0u) << "rcvbuf " << reader->rcvbufBytes() << " bytes kept all " << kFrames
                              << " frames";
  EXPECT_EQ(s.rx_frames + s.rx_dropped, kFrames + 1) << "received " << s.rx_frames;
  EXPECT_EQ(got.size() + 1, s.rx_frames);
  std::printf("note: rcvbuf %d bytes: %llu of %zu frames kept, %llu dropped (SO_RXQ_OVFL)\n",
              reader->rcvbufBytes(), static_cast<unsigned long long>(s.rx_frames), kFrames + 1,
              static_cast<unsigned long long>(s.rx_dropped));
  // frames kept are in order (none repeated, none reordered)
  for (std::size_t i = 1; i < got.size(); ++i) EXPECT_GE(got[i].t_ns, got[i - 1].t_ns);

  // a large buffer (SO_RCVBUFFORCE needs CAP_NET_ADMIN) keeps them all
  const auto all = receiveN(*big_reader, kFrames + 1);
  if (big_reader->rcvbufBytes() >= 16 << 20) {
    EXPECT_EQ(all.size(), kFrames + 1);
    EXPECT_EQ(big_reader->stats().rx_dropped, 0u);
  } else {
    std::printf(
        "note: SO_RCVBUFFORCE refused (no CAP_NET_ADMIN), rcvbuf %d bytes: %zu frames "
        "kept, %llu dropped\n",
        big_reader->rcvbufBytes(), all.size(),
        static_cast<unsigned long long>(big_reader->stats().rx_dropped));
    EXPECT_EQ(all.size() + big_reader->stats().rx_dropped, kFrames + 1);
  }
}

TEST_F(SocketCanTest, SendNeverBlocksAndCountsRefusals) {
  constexpr std::uint32_t kBase = 0x140;
  SocketCanConfig c = config(range16(kBase));
  c.sndbuf_bytes = 1;  // the kernel's minimum
  auto writer = openOrFail(c);
  ASSERT_NE(writer, nullptr);
  std::vector<CanFrame> tx(20000, frame(kBase, 8, 1));
  const std::int64_t t0 = monotonicNs();
  const std::size_t n = writer->send(tx);
  const std::int64_t dt = monotonicNs() - t0;
  const CanStats& s = writer->stats();
  EXPECT_EQ(s.tx_frames, n);
  if (n < tx.size()) {
    EXPECT_EQ(s.tx_no_buffer + s.tx_errors, 1u) << "a refused frame ends the batch, counted once";
  } else {
    EXPECT_EQ(s.tx_no_buffer + s.tx_errors, 0u);
  }
  EXPECT_LT(dt, 5 * kNsPerS) << "send() must not block";
  std::printf(
      "note: sndbuf %d bytes: %zu of %zu frames accepted in one call (%.1f ms), "
      "tx_no_buffer %llu\n",
      writer->sndbufBytes(), n, tx.size(), static_cast<double>(dt) / 1e6,
      static_cast<unsigned long long>(s.tx_no_buffer));
  // invalid frames stop the batch and count tx_errors without reaching the kernel
  std::vector<CanFrame> bad = {frame(kBase, 1, 0), frame(kBase, 1, 0)};
  bad[1].len = 9;
  const std::uint64_t errors = s.tx_errors;
  EXPECT_EQ(writer->send(bad), 1u);
  EXPECT_EQ(s.tx_errors, errors + 1);
}

TEST_F(SocketCanTest, ReceiveAndSendDoNotAllocate) {
  auto a = openOrFail(config(range16(0x150), true));
  auto b = openOrFail(config(range16(0x150), true));
  ASSERT_TRUE(a && b);
  std::array<CanFrame, 4> tx{frame(0x150, 8, 1), frame(0x151, 2, 2), frame(0x152, 0, 3),
                             frame(0x153, 8, 4)};
  tx[3].fd = true;
  tx[3].len = 64;
  std::array<CanFrame, 16> rx{};
  for (int i = 0; i < 10; ++i) {
    (void)a->send(tx);
    (void)b->receive(rx);
  }
  hc::test::AllocGuard guard;
  std::size_t got = 0;
  for (int i = 0; i < 1000; ++i) {
    (void)a->send(tx);
    got += b->receive(rx);
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_GT(got, 0u);
}

// ioctl SIOCSIFFLAGS / SIOCSIFMTU (CAP_NET_ADMIN); false with *error set on failure.
bool setLink(const std::string& name, bool up, int mtu, std::string* error) {
  const int sock = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (sock < 0) {
    *error = std::string("socket: ") + std::strerror(errno);
    return false;
  }
  const auto done = [&](const char* what) {
    if (what != nullptr) *error = std::string(what) + " on " + name + ": " + std::strerror(errno);
    ::close(sock);
    return what == nullptr;
  };
  ifreq r{};
  std::strncpy(r.ifr_name, name.c_str(), IFNAMSIZ - 1);
  if (::ioctl(sock, SIOCGIFFLAGS, &r) != 0) return done("SIOCGIFFLAGS");
  if (mtu > 0) {
    r.ifr_flags = static_cast<short>(r.ifr_flags & ~IFF_UP);  // vcan changes mtu only when down
    if (::ioctl(sock, SIOCSIFFLAGS, &r) != 0) return done("SIOCSIFFLAGS");
    ifreq m{};
    std::strncpy(m.ifr_name, name.c_str(), IFNAMSIZ - 1);
    m.ifr_mtu = mtu;
    if (::ioctl(sock, SIOCSIFMTU, &m) != 0) return done("SIOCSIFMTU");
  }
  r.ifr_flags = static_cast<short>(up ? (r.ifr_flags | IFF_UP) : (r.ifr_flags & ~IFF_UP));
  if (::ioctl(sock, SIOCSIFFLAGS, &r) != 0) return done("SIOCSIFFLAGS");
  return done(nullptr);
}

// Sets an interface's mtu for a scope and puts the old one back.
class MtuSwitch {
 public:
  MtuSwitch(std::string name, int mtu, int old_mtu) : name_(std::move(name)), old_mtu_(old_mtu) {
    ok_ = setLink(name_, true, mtu, &error_);
  }
  ~MtuSwitch() {
    std::string ignored;
    if (!setLink(name_, true, old_mtu_, &ignored)) std::printf("note: %s\n", ignored.c_str());
  }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }

 private:
  std::string name_;
  int old_mtu_;
  bool ok_ = false;
  std::string error_;
};

TEST_F(SocketCanTest, FdOnAnMtu16InterfaceIsRefused) {
  // $HC_CAN_CLASSIC_IFACE, else vcan1 if it is a classic vcan (toolchain/vcan-vm.sh makes
  // one), else vcan0 switched to mtu 16 for the test
  const char* classic_env = std::getenv("HC_CAN_CLASSIC_IFACE");
  std::string name = classic_env != nullptr && *classic_env != '\0' ? classic_env : iface();
  if (classic_env == nullptr || *classic_env == '\0') {
    auto vcan1 = SocketCanTransport::open(named("vcan1"));
    if (vcan1 && (*vcan1)->mtu() == 16) name = "vcan1";
  }
  std::unique_ptr<MtuSwitch> sw;
  if (name == iface()) {
    sw = std::make_unique<MtuSwitch>(name, 16, 72);
    ASSERT_TRUE(sw->ok()) << "cannot set " << name << " to mtu 16 (" << sw->error()
                          << "): run as root (CAP_NET_ADMIN) or set HC_CAN_CLASSIC_IFACE to an "
                             "mtu-16 vcan"
                          << kHowTo;
  }
  SocketCanConfig c = config({}, true);
  c.interface = name;
  auto fd = SocketCanTransport::open(c);
  ASSERT_FALSE(fd.hasValue());
  EXPECT_NE(fd.error().message.find("CAN FD requested but " + name + " has mtu 16"),
            std::string::npos)
      << fd.error().message;
  c.fd = false;
  auto classic = SocketCanTransport::open(c);
  ASSERT_TRUE(classic.hasValue()) << classic.error().message;
  EXPECT_FALSE((*classic)->fdCapable());
  EXPECT_EQ((*classic)->mtu(), 16);

  // a stopped interface (CAP_NET_ADMIN to stop it): open says so, send() fails fast, counted
  std::unique_ptr<SocketCanTransport>& open_before = *classic;
  std::string error;
  if (!setLink(name, false, 0, &error)) {
    ASSERT_NE(::geteuid(), 0u) << error;
    std::printf("note: not root, the stopped-interface part did not run: %s\n", error.c_str());
    return;
  }
  auto down = SocketCanTransport::open(named(name));
  const CanFrame f = frame(0x160, 1, 1);
  const std::uint64_t errors = open_before->stats().tx_errors;
  const std::size_t sent = open_before->send(std::span(&f, 1));
  const std::uint64_t errors_after = open_before->stats().tx_errors;
  ASSERT_TRUE(setLink(name, true, 0, &error)) << error;
  ASSERT_FALSE(down.hasValue());
  EXPECT_NE(down.error().message.find(name + "' is down: ip link set " + name + " up"),
            std::string::npos)
      << down.error().message;
  EXPECT_EQ(sent, 0u);
  EXPECT_EQ(errors_after, errors + 1);
}

}  // namespace
}  // namespace hc::hal
