#include "hc/hal/socketcan.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <net/if_arp.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <utility>

#include "hc/rt/clock.hpp"

namespace hc::hal {

// our error classes are the kernel's
static_assert(can_err::kTxTimeout == CAN_ERR_TX_TIMEOUT && can_err::kLostArb == CAN_ERR_LOSTARB &&
              can_err::kCrtl == CAN_ERR_CRTL && can_err::kProt == CAN_ERR_PROT &&
              can_err::kTrx == CAN_ERR_TRX && can_err::kAck == CAN_ERR_ACK &&
              can_err::kBusOff == CAN_ERR_BUSOFF && can_err::kBusError == CAN_ERR_BUSERROR &&
              can_err::kRestarted == CAN_ERR_RESTARTED && can_err::kCnt == CAN_ERR_CNT);
static_assert(can_err::kCrtlRxOverflow == CAN_ERR_CRTL_RX_OVERFLOW &&
              can_err::kCrtlTxOverflow == CAN_ERR_CRTL_TX_OVERFLOW &&
              can_err::kCrtlRxWarning == CAN_ERR_CRTL_RX_WARNING &&
              can_err::kCrtlTxWarning == CAN_ERR_CRTL_TX_WARNING &&
              can_err::kCrtlRxPassive == CAN_ERR_CRTL_RX_PASSIVE &&
              can_err::kCrtlTxPassive == CAN_ERR_CRTL_TX_PASSIVE &&
              can_err::kCrtlActive == CAN_ERR_CRTL_ACTIVE);
static_assert(can_err::kProtBit == CAN_ERR_PROT_BIT && can_err::kProtForm == CAN_ERR_PROT_FORM &&
              can_err::kProtStuff == CAN_ERR_PROT_STUFF &&
              can_err::kProtLocId == CAN_ERR_PROT_LOC_ID28_21 &&
              can_err::kProtLocData == CAN_ERR_PROT_LOC_DATA);
static_assert(kCanSffMask == CAN_SFF_MASK && kCanEffMask == CAN_EFF_MASK);
static_assert(kCanFdMaxData == CANFD_MAX_DLEN && kCanMaxData == CAN_MAX_DLEN);

namespace {

constexpr std::size_t kCtrlBytes =
    CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64;

// The socket during open(): closed unless released to the transport.
class SocketGuard {
 public:
  explicit SocketGuard(int fd) : fd_(fd) {}
  ~SocketGuard() {
    if (fd_ >= 0) ::close(fd_);
  }
  SocketGuard(const SocketGuard&) = delete;
  SocketGuard& operator=(const SocketGuard&) = delete;
  int get() const { return fd_; }
  int release() { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

bool isVcanName(const std::string& name) { return name.rfind("vcan", 0) == 0; }

std::string createHint(const std::string& name) {
  if (isVcanName(name)) {
    return "ip link add dev " + name + " type vcan && ip link set " + name + " up";
  }
  return "'ip link show' lists the interfaces; a real adapter needs its driver loaded, a "
         "virtual bus is: ip link add dev " +
         name + " type vcan && ip link set " + name + " up";
}

Unexpected<Error> osError(StatusCode code, const std::string& what, int err) {
  return fail(code, what + ": " + std::strerror(err));
}

Expected<void> setIntOption(int fd, int level, int name, int value, const char* what,
                            const std::string& iface) {
  if (::setsockopt(fd, level, name, &value, sizeof(value)) != 0) {
    return osError(StatusCode::kIoError, "CAN interface '" + iface + "': setsockopt(" + what + ")",
                   errno);
  }
  return {};
}

// SO_RCVBUFFORCE / SO_SNDBUFFORCE need CAP_NET_ADMIN; else the capped plain option
Expected<int> setBuffer(int fd, int force_name, int name, int bytes, const char* what,
                        const std::string& iface) {
  if (bytes > 0 && ::setsockopt(fd, SOL_SOCKET, force_name, &bytes, sizeof(bytes)) != 0) {
    if (::setsockopt(fd, SOL_SOCKET, name, &bytes, sizeof(bytes)) != 0) {
      return osError(StatusCode::kIoError,
                     "CAN interface '" + iface + "': setsockopt(" + what + ")", errno);
    }
  }
  int granted = 0;
  socklen_t len = sizeof(granted);
  if (::getsockopt(fd, SOL_SOCKET, name, &granted, &len) != 0) {
    return osError(StatusCode::kIoError, "CAN interface '" + iface + "': getsockopt(" + what + ")",
                   errno);
  }
  return granted;
}

}  // namespace

struct SocketCanTransport::Buffers {
  std::array<canfd_frame, kBatch> rx_frames{};
  std::array<iovec, kBatch> rx_iov{};
  std::array<mmsghdr, kBatch> rx_msgs{};
  struct alignas(cmsghdr) Ctrl {
    unsigned char bytes[kCtrlBytes];
  };
  std::array<Ctrl, kBatch> rx_ctrl{};
  std::array<canfd_frame, kBatch> tx_frames{};
  std::array<iovec, kBatch> tx_iov{};
  std::array<mmsghdr, kBatch> tx_msgs{};
};

Expected<std::unique_ptr<SocketCanTransport>> SocketCanTransport::open(
    const SocketCanConfig& config) {
  const std::string& name = config.interface;
  if (name.empty() || name.size() >= IFNAMSIZ) {
    return fail(StatusCode::kInvalidArgument, "CAN interface name '" + name + "' must be 1 to " +
                                                  std::to_string(IFNAMSIZ - 1) + " characters");
  }
  if (config.filters.size() > CAN_RAW_FILTER_MAX) {
    return fail(StatusCode::kInvalidArgument, "CAN interface '" + name +
                                                  "': " + std::to_string(config.filters.size()) +
                                                  " receive filters, the kernel takes at most " +
                                                  std::to_string(CAN_RAW_FILTER_MAX));
  }
  if (config.rcvbuf_bytes < 0 || config.sndbuf_bytes < 0) {
    return fail(StatusCode::kInvalidArgument,
                "CAN interface '" + name + "': rcvbuf_bytes and sndbuf_bytes must be >= 0");
  }

  SocketGuard sock(::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW));
  if (sock.get() < 0) {
    const int err = errno;
    if (err == EAFNOSUPPORT) {
      return fail(StatusCode::kUnavailable,
                  std::string("the kernel has no CAN support (socket(PF_CAN): ") +
                      std::strerror(err) +
                      "): load it with 'modprobe can-raw'; a kernel built without CONFIG_CAN "
                      "cannot, run the socketcan tests in toolchain/vcan-vm.sh");
    }
    if (err == EPROTONOSUPPORT) {
      return fail(StatusCode::kUnavailable,
                  std::string("the kernel has CAN but no raw CAN sockets (socket(PF_CAN, "
                              "CAN_RAW): ") +
                      std::strerror(err) + "): modprobe can-raw");
    }
    return osError(StatusCode::kIoError, "socket(PF_CAN, SOCK_RAW, CAN_RAW)", err);
  }
  const int fd = sock.get();

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, name.c_str(), name.size() + 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) != 0) {
    const int err = errno;
    if (err == ENODEV) {
      return fail(StatusCode::kUnavailable, "no CAN interface '" + name + "': " + createHint(name));
    }
    return osError(StatusCode::kIoError, "CAN interface '" + name + "': ioctl(SIOCGIFINDEX)", err);
  }
  const int ifindex = ifr.ifr_ifindex;

  if (::ioctl(fd, SIOCGIFHWADDR, &ifr) != 0) {
    return osError(StatusCode::kIoError, "CAN interface '" + name + "': ioctl(SIOCGIFHWADDR)",
                   errno);
  }
  if (ifr.ifr_hwaddr.sa_family != ARPHRD_CAN) {
    return fail(StatusCode::kInvalidArgument, "'" + name + "' is not a CAN interface (link type " +
                                                  std::to_string(ifr.ifr_hwaddr.sa_family) +
                                                  ", CAN is " + std::to_string(ARPHRD_CAN) + "); " +
                                                  createHint(name));
  }

  if (::ioctl(fd, SIOCGIFFLAGS, &ifr) != 0) {
    return osError(StatusCode::kIoError, "CAN interface '" + name + "': ioctl(SIOCGIFFLAGS)",
                   errno);
  }
  if ((ifr.ifr_flags & IFF_UP) == 0) {
    return fail(StatusCode::kUnavailable,
                "CAN interface '" + name + "' is down: " +
                    (isVcanName(name)
                         ? "ip link set " + name + " up"
                         : "ip link set " + name + " up type can bitrate 1000000 (your bit rate)"));
  }

  if (::ioctl(fd, SIOCGIFMTU, &ifr) != 0) {
    return osError(StatusCode::kIoError, "CAN interface '" + name + "': ioctl(SIOCGIFMTU)", errno);
  }
  const int mtu = ifr.ifr_mtu;
  if (config.fd && mtu < static_cast<int>(CANFD_MTU)) {
    return fail(StatusCode::kUnavailable,
                "CAN FD requested but " + name + " has mtu " + std::to_string(mtu) + ": " +
                    (isVcanName(name)
                         ? "ip link set " + name + " down && ip link set " + name + " mtu 72 up"
                         : "ip link set " + name +
                               " type can bitrate 1000000 dbitrate 5000000 fd on (your bit "
                               "rates), or open it without fd"));
  }

  if (config.fd) {
    if (auto r = setIntOption(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, 1, "CAN_RAW_FD_FRAMES", name);
        !r) {
      return fail(r.error());
    }
  }
  if (!config.filters.empty()) {
    std::vector<can_filter> filters;
    filters.reserve(config.filters.size());
    for (const SocketCanFilter& f : config.filters) {
      can_filter k{};
      if (f.extended) {
        k.can_id = (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
        k.can_mask = (f.mask & CAN_EFF_MASK) | CAN_EFF_FLAG;
      } else {
        k.can_id = f.id & CAN_SFF_MASK;
        k.can_mask = (f.mask & CAN_SFF_MASK) | CAN_EFF_FLAG;
      }
      if (f.invert) k.can_id |= CAN_INV_FILTER;
      filters.push_back(k);
    }
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                     static_cast<socklen_t>(filters.size() * sizeof(can_filter))) != 0) {
      return osError(StatusCode::kIoError,
                     "CAN interface '" + name + "': setsockopt(CAN_RAW_FILTER)", errno);
    }
  }
  const can_err_mask_t err_mask = config.error_mask & CAN_ERR_MASK;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
    return osError(StatusCode::kIoError,
                   "CAN interface '" + name + "': setsockopt(CAN_RAW_ERR_FILTER)", errno);
  }
  if (auto r = setIntOption(fd, SOL_CAN_RAW, CAN_RAW_LOOPBACK, config.loopback ? 1 : 0,
                            "CAN_RAW_LOOPBACK", name);
      !r) {
    return fail(r.error());
  }
  if (auto r = setIntOption(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, config.receive_own ? 1 : 0,
                            "CAN_RAW_RECV_OWN_MSGS", name);
      !r) {
    return fail(r.error());
  }
  if (auto r = setIntOption(fd, SOL_SOCKET, SO_TIMESTAMPNS, 1, "SO_TIMESTAMPNS", name); !r) {
    return fail(r.error());
  }
  if (auto r = setIntOption(fd, SOL_SOCKET, SO_RXQ_OVFL, 1, "SO_RXQ_OVFL", name); !r) {
    return fail(r.error());
  }
  auto rcvbuf = setBuffer(fd, SO_RCVBUFFORCE, SO_RCVBUF, config.rcvbuf_bytes, "SO_RCVBUF", name);
  if (!rcvbuf) return fail(rcvbuf.error());
  auto sndbuf = setBuffer(fd, SO_SNDBUFFORCE, SO_SNDBUF, config.sndbuf_bytes, "SO_SNDBUF", name);
  if (!sndbuf) return fail(sndbuf.error());

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    return osError(StatusCode::kIoError, "CAN interface '" + name + "': bind", errno);
  }

  std::unique_ptr<SocketCanTransport> t(
      new SocketCanTransport(sock.release(), name, config.fd, mtu));
  t->rcvbuf_bytes_ = *rcvbuf;
  t->sndbuf_bytes_ = *sndbuf;
  return t;
}

Expected<std::unique_ptr<SocketCanTransport>> SocketCanTransport::adopt(int socket_fd,
                                                                        std::string interface,
                                                                        bool fd) {
  if (socket_fd < 0) {
    return fail(StatusCode::kInvalidArgument,
                "adopt: socket descriptor " + std::to_string(socket_fd) + " is not open");
  }
  int type = 0;
  socklen_t len = sizeof(type);
  if (::getsockopt(socket_fd, SOL_SOCKET, SO_TYPE, &type, &len) != 0) {
    return osError(StatusCode::kInvalidArgument,
                   "adopt: descriptor " + std::to_string(socket_fd) + " is not a socket", errno);
  }
  const int flags = ::fcntl(socket_fd, F_GETFL);
  if (flags < 0 || (flags & O_NONBLOCK) == 0) {
    return fail(StatusCode::kInvalidArgument,
                "adopt: socket " + std::to_string(socket_fd) +
                    " must be non-blocking (SOCK_NONBLOCK or fcntl O_NONBLOCK): the cycle "
                    "never waits");
  }
  std::unique_ptr<SocketCanTransport> t(new SocketCanTransport(
      socket_fd, std::move(interface), fd, fd ? static_cast<int>(CANFD_MTU) : CAN_MTU));
  return t;
}

SocketCanTransport::SocketCanTransport(int socket_fd, std::string interface, bool fd, int mtu)
    : fd_socket_(socket_fd),
      interface_(std::move(interface)),
      fd_(fd),
      mtu_(mtu),
      buf_(std::make_unique<Buffers>()) {
  for (std::size_t i = 0; i < kBatch; ++i) {
    buf_->rx_iov[i].iov_base = &buf_->rx_frames[i];
    buf_->rx_iov[i].iov_len = sizeof(canfd_frame);
    buf_->tx_iov[i].iov_base = &buf_->tx_frames[i];
    buf_->tx_msgs[i].msg_hdr.msg_iov = &buf_->tx_iov[i];
    buf_->tx_msgs[i].msg_hdr.msg_iovlen = 1;
  }
}

SocketCanTransport::~SocketCanTransport() {
  if (fd_socket_ >= 0) ::close(fd_socket_);
}

std::size_t SocketCanTransport::receive(std::span<CanFrame> out) noexcept {
  Buffers& b = *buf_;
  std::size_t n = 0;     // frames returned
  std::size_t read = 0;  // datagrams read, good or malformed: the call's bound is out.size()
  bool have_offset = false;
  std::int64_t realtime_minus_mono_ns = 0;
  // each round reads up to kBatch; a short round means the queue is empty. A
  // malformed datagram counts against the bound too: a flood of them cannot make
  // one call read more than out.size() datagrams.
  while (read < out.size()) {
    const std::size_t want = out.size() - read < kBatch ? out.size() - read : kBatch;
    for (std::size_t i = 0; i < want; ++i) {
      msghdr& h = b.rx_msgs[i].msg_hdr;
      h.msg_name = nullptr;
      h.msg_namelen = 0;
      h.msg_iov = &b.rx_iov[i];
      h.msg_iovlen = 1;
      h.msg_control = b.rx_ctrl[i].bytes;
      h.msg_controllen = sizeof(b.rx_ctrl[i].bytes);
      h.msg_flags = 0;
      b.rx_msgs[i].msg_len = 0;
    }
    const int r = ::recvmmsg(fd_socket_, b.rx_msgs.data(), static_cast<unsigned>(want),
                             MSG_DONTWAIT, nullptr);
    if (r <= 0) {
      if (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) ++stats_.rx_errors;
      break;
    }
    read += static_cast<std::size_t>(r);
    if (!have_offset) {
      timespec rt{};
      const std::int64_t m0 = monotonicNs();
      clock_gettime(CLOCK_REALTIME, &rt);
      const std::int64_t m1 = monotonicNs();
      realtime_minus_mono_ns =
          static_cast<std::int64_t>(rt.tv_sec) * kNsPerS + rt.tv_nsec - (m0 + m1) / 2;
      have_offset = true;
    }
    for (int i = 0; i < r; ++i) {
      const mmsghdr& m = b.rx_msgs[static_cast<std::size_t>(i)];
      const canfd_frame& k = b.rx_frames[static_cast<std::size_t>(i)];
      std::int64_t t_ns = -1;
      for (cmsghdr* c = CMSG_FIRSTHDR(&m.msg_hdr); c != nullptr;
           c = CMSG_NXTHDR(const_cast<msghdr*>(&m.msg_hdr), c)) {
        if (c->cmsg_level != SOL_SOCKET) continue;
        if (c->cmsg_type == SO_TIMESTAMPNS) {
          timespec ts{};
          std::memcpy(&ts, CMSG_DATA(c), sizeof(ts));
          t_ns =
              static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec - realtime_minus_mono_ns;
        } else if (c->cmsg_type == SO_RXQ_OVFL) {
          std::uint32_t drops = 0;
          std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
          stats_.rx_dropped += static_cast<std::uint32_t>(drops - last_drop_count_);
          last_drop_count_ = drops;
        }
      }
      const bool is_fd = m.msg_len == CANFD_MTU;
      if ((m.msg_len != CAN_MTU && !is_fd) || (m.msg_hdr.msg_flags & MSG_TRUNC) != 0) {
        ++stats_.rx_errors;
        ++rx_malformed_;
        continue;
      }
      CanFrame& f = out[n];
      f = CanFrame{};
      f.t_ns = t_ns >= 0 ? t_ns : monotonicNs();
      // the kernel stamps the frames of one socket in order; the clock conversion
      // (sampled once per call) must not make them go back across calls
      if (f.t_ns < last_rx_t_ns_) f.t_ns = last_rx_t_ns_;
      last_rx_t_ns_ = f.t_ns;
      const std::size_t max_len = is_fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN;
      f.len = static_cast<std::uint8_t>(k.len <= max_len ? k.len : max_len);
      std::memcpy(f.data.data(), k.data, f.len);
      if (k.can_id & CAN_ERR_FLAG) {
        f.error = true;
        f.id = k.can_id & CAN_ERR_MASK;
        applyErrorFrame(f, state_, stats_);
      } else {
        f.extended = (k.can_id & CAN_EFF_FLAG) != 0;
        f.id = k.can_id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
        f.rtr = !is_fd && (k.can_id & CAN_RTR_FLAG) != 0;
        if (is_fd) {
          // kernels >= 6.0 also set CANFD_FDF here: look at BRS and ESI only
          f.fd = true;
          f.brs = (k.flags & CANFD_BRS) != 0;
          f.esi = (k.flags & CANFD_ESI) != 0;
        }
        ++stats_.rx_frames;
      }
      ++n;
    }
    if (static_cast<std::size_t>(r) < want) break;
  }
  return n;
}

std::size_t SocketCanTransport::send(std::span<const CanFrame> frames) noexcept {
  Buffers& b = *buf_;
  std::size_t sent = 0;
  // every round sends >= 1 frame or ends the call: at most frames.size() rounds
  while (sent < frames.size()) {
    std::size_t k = 0;
    bool invalid_next = false;
    while (k < kBatch && sent + k < frames.size()) {
      const CanFrame& f = frames[sent + k];
      if (!isValidFrame(f) || (f.fd && !fd_)) {
        invalid_next = true;
        break;
      }
      canfd_frame& c = b.tx_frames[k];
      std::memset(&c, 0, sizeof(c));
      c.can_id = f.extended ? (f.id | CAN_EFF_FLAG) : f.id;
      if (f.rtr) c.can_id |= CAN_RTR_FLAG;
      c.len = f.len;
      if (f.fd)
        c.flags = static_cast<std::uint8_t>((f.brs ? CANFD_BRS : 0) | (f.esi ? CANFD_ESI : 0));
      std::memcpy(c.data, f.data.data(), f.len);
      b.tx_iov[k].iov_len = f.fd ? CANFD_MTU : CAN_MTU;
      msghdr& h = b.tx_msgs[k].msg_hdr;
      h.msg_name = nullptr;
      h.msg_namelen = 0;
      h.msg_control = nullptr;
      h.msg_controllen = 0;
      h.msg_flags = 0;
      ++k;
    }
    if (k == 0) {
      ++stats_.tx_errors;  // frames[sent] is invalid
      break;
    }
    const int r = ::sendmmsg(fd_socket_, b.tx_msgs.data(), static_cast<unsigned>(k), MSG_DONTWAIT);
    if (r <= 0) {
      if (r < 0 && (errno == ENOBUFS || errno == EAGAIN || errno == EWOULDBLOCK)) {
        ++stats_.tx_no_buffer;
      } else {
        ++stats_.tx_errors;
      }
      break;
    }
    sent += static_cast<std::size_t>(r);
    stats_.tx_frames += static_cast<std::uint64_t>(r);
    // a short count: the next round reports the refused frame's error (or sends it)
    if (static_cast<std::size_t>(r) == k && invalid_next) {
      ++stats_.tx_errors;
      break;
    }
  }
  return sent;
}

}  // namespace hc::hal
