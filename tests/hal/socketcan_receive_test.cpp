// SocketCanTransport::receive() without a CAN interface: the transport adopts one
// end of a unix datagram socket pair, and the test writes datagrams into the
// other end, well-formed ones (the size of a struct can_frame / canfd_frame) and
// malformed ones (any other size, or too large: truncated). Runs anywhere (no
// vcan, no label): the receive loop's bound and its counting, which a real CAN
// socket can hardly be made to exercise.
#include <fcntl.h>
#include <linux/can.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <memory>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/socketcan.hpp"

namespace hc::hal {
namespace {

struct Pair {
  int writer = -1;
  std::unique_ptr<SocketCanTransport> t;

  Pair() {
    int sv[2] = {-1, -1};
    if (::socketpair(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0, sv) != 0) return;
    // room for a flood: the default unix datagram queue holds few datagrams
    int big = 1 << 20;
    (void)::setsockopt(sv[1], SOL_SOCKET, SO_SNDBUF, &big, sizeof big);
    (void)::setsockopt(sv[0], SOL_SOCKET, SO_RCVBUF, &big, sizeof big);
    writer = sv[1];
    auto a = SocketCanTransport::adopt(sv[0], "pair0", true);
    if (a) t = std::move(a).value();
  }
  ~Pair() {
    if (writer >= 0) ::close(writer);
  }
  bool good(std::uint32_t id, std::uint8_t seed) const {
    can_frame f{};
    f.can_id = id;
    f.len = 2;
    f.data[0] = seed;
    f.data[1] = static_cast<std::uint8_t>(seed + 1);
    return ::send(writer, &f, sizeof f, 0) == static_cast<ssize_t>(sizeof f);
  }
  bool bad(std::size_t bytes) const {
    std::vector<std::uint8_t> junk(bytes, 0xA5);
    return ::send(writer, junk.data(), junk.size(), 0) == static_cast<ssize_t>(bytes);
  }
};

TEST(SocketCanReceive, AdoptRefusesABlockingOrClosedDescriptor) {
  EXPECT_FALSE(SocketCanTransport::adopt(-1, "x", false));
  int sv[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_DGRAM, 0, sv), 0);
  auto blocking = SocketCanTransport::adopt(sv[0], "x", false);
  ASSERT_FALSE(blocking);
  EXPECT_NE(blocking.error().message.find("non-blocking"), std::string::npos)
      << blocking.error().message;
  ::close(sv[0]);
  ::close(sv[1]);
}

TEST(SocketCanReceive, ReadsWellFormedFrames) {
  Pair p;
  ASSERT_NE(p.t, nullptr);
  ASSERT_TRUE(p.good(0x181, 7));
  ASSERT_TRUE(p.good(0x182, 9));
  std::array<CanFrame, 8> out{};
  ASSERT_EQ(p.t->receive(out), 2u);
  EXPECT_EQ(out[0].id, 0x181u);
  EXPECT_EQ(out[0].len, 2u);
  EXPECT_EQ(out[0].data[1], 8u);
  EXPECT_EQ(out[1].id, 0x182u);
  EXPECT_EQ(p.t->rxMalformed(), 0u);
  EXPECT_EQ(p.t->stats().rx_frames, 2u);
}

// A flood of malformed datagrams: one call reads at most out.size() datagrams
// (malformed ones included), counts them, and the good frames come out in order
// over the following calls.
TEST(SocketCanReceive, MalformedFramesCountAgainstTheBoundOfOneCall) {
  Pair p;
  ASSERT_NE(p.t, nullptr);
  constexpr std::size_t kBad = 200;
  for (std::size_t k = 0; k < kBad; ++k) {
    ASSERT_TRUE(p.bad(k % 3 == 0 ? 5 : k % 3 == 1 ? 17 : 100)) << k;  // 100: truncated
  }
  ASSERT_TRUE(p.good(0x201, 1));
  ASSERT_TRUE(p.good(0x202, 2));
  std::array<CanFrame, 4> out{};
  // one call: 4 datagrams read, all malformed, nothing returned
  EXPECT_EQ(p.t->receive(out), 0u);
  EXPECT_EQ(p.t->rxMalformed(), 4u) << "one receive() read past its bound of 4 datagrams";
  EXPECT_EQ(p.t->stats().rx_errors, 4u);
  // the rest, 4 datagrams a call
  std::vector<std::uint32_t> ids;
  std::size_t calls = 1;  // calls that read something
  for (int k = 0; k < 100; ++k) {
    const std::uint64_t before = p.t->rxMalformed();
    const std::size_t got = p.t->receive(out);
    EXPECT_LE(p.t->rxMalformed() - before + got, out.size());
    for (std::size_t i = 0; i < got; ++i) ids.push_back(out[i].id);
    if (got == 0 && p.t->rxMalformed() == before) break;  // empty
    ++calls;
  }
  EXPECT_EQ(p.t->rxMalformed(), kBad);
  ASSERT_EQ(ids.size(), 2u);
  EXPECT_EQ(ids[0], 0x201u);
  EXPECT_EQ(ids[1], 0x202u);
  EXPECT_EQ(calls, (kBad + 2 + out.size() - 1) / out.size()) << "4 datagrams a call";
}

// receive() with malformed datagrams allocates nothing
TEST(SocketCanReceive, MalformedFramesAllocateNothing) {
  Pair p;
  ASSERT_NE(p.t, nullptr);
  std::array<CanFrame, 8> out{};
  std::uint64_t allocs = 0, frees = 0;
  for (int k = 0; k < 1000; ++k) {
    ASSERT_TRUE(p.bad(9));
    ASSERT_TRUE(p.good(0x300, static_cast<std::uint8_t>(k)));
    ::hc::test::AllocGuard g;
    (void)p.t->receive(out);
    allocs += g.allocations();
    frees += g.frees();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_EQ(p.t->rxMalformed(), 1000u);
  EXPECT_EQ(p.t->stats().rx_frames, 1000u);
}

}  // namespace
}  // namespace hc::hal
