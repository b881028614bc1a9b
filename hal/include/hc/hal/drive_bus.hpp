#pragma once
/// DriveBus: N simulated CiA 402 drives (VirtualDrive) on one CanTransport —
/// SocketCAN for hc-exo-sim, the in-process virtual bus for unit tests.
/// poll(now) receives what is waiting, hands every frame to every drive (each
/// keeps what is addressed to it), ticks the drives and sends their frames.
/// create() is setup (allocates); poll() is RT-safe: noexcept, no allocation,
/// bounded by kMaxRxBatches × kRxBatch frames per call.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "hc/hal/can.hpp"
#include "hc/hal/virtual_drive.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/fixed_vector.hpp"

namespace hc::hal {

struct DriveBusStats {
  std::uint64_t polls = 0;
  std::uint64_t rx_frames = 0;   ///< frames received from the transport
  std::uint64_t tx_frames = 0;   ///< frames the transport accepted
  std::uint64_t tx_retried = 0;  ///< frames the transport refused once, kept for the next poll
};

/// A test's filter on what reaches the drives: true keeps the frame from every
/// drive (the master's heartbeat lost on the way, ...). RT-safe by contract.
using DriveBusFilter = bool (*)(const CanFrame& frame, std::int64_t now_ns, void* user) noexcept;

class DriveBus {
 public:
  static constexpr std::size_t kRxBatch = 64;
  static constexpr std::size_t kMaxRxBatches = 8;
  /// Frames pending transmission; a drive whose frame does not fit counts it
  /// (VirtualDrive::Counters::outbox_full).
  static constexpr std::size_t kOutCapacity = 32 * kMaxDrives;

  /// 1..kMaxDrives drives with distinct, valid node ids (each checked by
  /// validateDriveConfig). `bus` must outlive the DriveBus.
  static Expected<DriveBus> create(CanTransport& bus, std::span<const VirtualDriveConfig> drives);

  /// One round: receive (bounded), dispatch, tick every drive, send. RT-safe.
  void poll(std::int64_t now_ns) noexcept;

  std::size_t size() const noexcept { return drives_.size(); }
  VirtualDrive& drive(std::size_t i) noexcept { return drives_[i]; }
  const VirtualDrive& drive(std::size_t i) const noexcept { return drives_[i]; }
  const DriveBusStats& stats() const noexcept { return stats_; }
  /// Frames waiting for the transport (it refused them for lack of buffer).
  std::size_t pendingTx() const noexcept { return out_.size(); }
  /// Every received frame goes through `filter` first (nullptr: none). Setup.
  void setFilter(DriveBusFilter filter, void* user) noexcept {
    filter_ = filter;
    filter_user_ = user;
  }

 private:
  DriveBus(CanTransport& bus, std::vector<VirtualDrive> drives) noexcept
      : bus_(&bus), drives_(std::move(drives)) {}
  void flush() noexcept;

  CanTransport* bus_;
  std::vector<VirtualDrive> drives_;  // sized at setup, never grows
  std::array<CanFrame, kRxBatch> rx_{};
  FixedVector<CanFrame, kOutCapacity> out_;
  DriveBusStats stats_;
  DriveBusFilter filter_ = nullptr;
  void* filter_user_ = nullptr;
};

}  // namespace hc::hal
