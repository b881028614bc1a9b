#pragma once
/// SocketCanTransport: a CanTransport on a Linux SocketCAN raw socket (CAN_RAW),
/// classic CAN and optionally CAN FD.
///
/// - receive(): recvmmsg(MSG_DONTWAIT) in batches of kBatch into storage of the
///   transport; error frames (CAN_RAW_ERR_FILTER) are decoded into state() and
///   stats(); drops of the socket's receive queue come from SO_RXQ_OVFL (the
///   kernel's count rides on the next frame read, so a drop shows up at the read
///   after it happened).
/// - send(): sendmmsg(MSG_DONTWAIT) in batches; ENOBUFS / EAGAIN (the qdisc or
///   the socket's send buffer is full) stops the batch and counts tx_no_buffer,
///   other errors (ENETDOWN on a stopped or bus-off controller, EINVAL) tx_errors.
/// - Timestamps: SO_TIMESTAMPNS, the kernel's software receive stamp, which is
///   CLOCK_REALTIME. receive() converts it to CLOCK_MONOTONIC with the offset
///   between the two clocks sampled once per call, so t_ns compares with
///   monotonicNs(); a step of the wall clock between a frame's arrival and its
///   read shifts that frame's stamp by the step. A frame without a stamp gets the
///   read time. Stamps never go back from one frame to the next (the offset's
///   sampling jitter, a few µs, could otherwise reorder frames read by two calls).
///
/// open() is setup (allocates, may fail with an actionable Error); receive(),
/// send(), state(), stats() are RT-safe: noexcept, no allocation, non-blocking,
/// bounded by the span sizes: receive() reads at most out.size() datagrams, the
/// malformed ones (counted, dropped) included. One thread at a time per transport.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "hc/hal/can.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

/// A receive filter: a frame passes if (frame id & mask) == (id & mask) and its
/// id kind (11/29-bit) matches `extended`; `invert` passes the others instead.
struct SocketCanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = kCanEffMask;
  bool extended = false;
  bool invert = false;
};

/// The error classes reported by default: bus-off, controller problems
/// (warning / passive / overflows), TX timeout, restarts, transceiver.
inline constexpr std::uint32_t kDefaultCanErrorMask =
    can_err::kTxTimeout | can_err::kCrtl | can_err::kBusOff | can_err::kRestarted | can_err::kTrx;

struct SocketCanConfig {
  std::string interface = "can0";
  bool fd = false;  ///< CAN_RAW_FD_FRAMES; refused unless the interface's mtu is 72
  /// Receive filters (CAN_RAW_FILTER, at most 512); empty: every frame.
  std::vector<SocketCanFilter> filters;
  /// Error classes to receive (CAN_RAW_ERR_FILTER, can_err::k*); 0: none.
  std::uint32_t error_mask = kDefaultCanErrorMask;
  /// Receive buffer [bytes] (0: the kernel default, ~280 frames). SO_RCVBUFFORCE
  /// where permitted (CAP_NET_ADMIN), else SO_RCVBUF, capped by net.core.rmem_max:
  /// rcvbufBytes() tells what the kernel granted.
  int rcvbuf_bytes = 0;
  int sndbuf_bytes = 0;      ///< send buffer [bytes] (0: the kernel default); as rcvbuf_bytes
  bool loopback = true;      ///< CAN_RAW_LOOPBACK: other sockets of this host see our frames
  bool receive_own = false;  ///< CAN_RAW_RECV_OWN_MSGS: we see our own frames
};

class SocketCanTransport final : public CanTransport {
 public:
  static constexpr std::size_t kBatch = 32;  ///< frames per recvmmsg / sendmmsg call

  /// Opens, configures and binds the socket. Errors say what to do, e.g. "no CAN
  /// interface 'vcan0': ip link add dev vcan0 type vcan && ip link set vcan0 up".
  static Expected<std::unique_ptr<SocketCanTransport>> open(const SocketCanConfig& config);
  /// Takes an already open, configured and bound socket (e.g. a CAN_RAW socket a
  /// privileged helper opened and passed over a unix socket); the transport owns
  /// it from then on. It must be non-blocking; `fd` says whether CAN FD frames are
  /// enabled on it. Nothing else is checked or set: the socket options are the
  /// caller's (open() does all of it for an interface name). Setup.
  static Expected<std::unique_ptr<SocketCanTransport>> adopt(int socket_fd, std::string interface,
                                                             bool fd);

  ~SocketCanTransport() override;
  SocketCanTransport(const SocketCanTransport&) = delete;
  SocketCanTransport& operator=(const SocketCanTransport&) = delete;

  std::size_t receive(std::span<CanFrame> out) noexcept override;
  std::size_t send(std::span<const CanFrame> frames) noexcept override;
  BusState state() const noexcept override { return state_; }
  const CanStats& stats() const noexcept override { return stats_; }
  bool fdCapable() const noexcept override { return fd_; }

  const std::string& interfaceName() const noexcept { return interface_; }
  int mtu() const noexcept { return mtu_; }
  /// SO_RCVBUF as the kernel reports it (twice the bytes asked for: it counts its overhead).
  int rcvbufBytes() const noexcept { return rcvbuf_bytes_; }
  int sndbufBytes() const noexcept { return sndbuf_bytes_; }
  /// The socket, for poll()/epoll in a non-RT thread; the transport owns it.
  int nativeHandle() const noexcept { return fd_socket_; }
  /// Datagrams receive() read and dropped as malformed (neither a CAN nor a CAN FD
  /// frame's size, or truncated); also counted in stats().rx_errors. Each counts
  /// against receive()'s bound like a frame.
  std::uint64_t rxMalformed() const noexcept { return rx_malformed_; }

 private:
  struct Buffers;  // recvmmsg/sendmmsg storage, preallocated at open()
  SocketCanTransport(int socket_fd, std::string interface, bool fd, int mtu);

  int fd_socket_;
  std::string interface_;
  bool fd_;
  int mtu_;
  int rcvbuf_bytes_ = 0;
  int sndbuf_bytes_ = 0;
  std::uint32_t last_drop_count_ = 0;  // the kernel's SO_RXQ_OVFL counter (wraps at 2^32)
  std::int64_t last_rx_t_ns_ = 0;      // receive timestamps never go back
  std::uint64_t rx_malformed_ = 0;
  BusState state_ = BusState::kErrorActive;
  CanStats stats_;
  std::unique_ptr<Buffers> buf_;
};

}  // namespace hc::hal
