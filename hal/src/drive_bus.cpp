#include "hc/hal/drive_bus.hpp"

#include <string>

namespace hc::hal {

Expected<DriveBus> DriveBus::create(CanTransport& bus, std::span<const VirtualDriveConfig> drives) {
  if (drives.empty() || drives.size() > kMaxDrives) {
    return fail(StatusCode::kInvalidArgument, "drive bus: " + std::to_string(drives.size()) +
                                                  " drives, need 1.." + std::to_string(kMaxDrives));
  }
  std::vector<VirtualDrive> v;
  v.reserve(drives.size());
  for (std::size_t i = 0; i < drives.size(); ++i) {
    if (const char* why = validateDriveConfig(drives[i]); why != nullptr) {
      return fail(StatusCode::kInvalidArgument, "drive " + std::to_string(i) + " (node " +
                                                    std::to_string(drives[i].node_id) +
                                                    "): " + why);
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (drives[j].node_id == drives[i].node_id) {
        return fail(StatusCode::kInvalidArgument,
                    "drive bus: node id " + std::to_string(drives[i].node_id) + " used twice");
      }
    }
    v.emplace_back(drives[i]);
  }
  return DriveBus(bus, std::move(v));
}

void DriveBus::flush() noexcept {
  if (out_.empty()) return;
  const std::size_t sent = bus_->send(std::span<const CanFrame>(out_.data(), out_.size()));
  stats_.tx_frames += sent;
  const std::size_t left = out_.size() - sent;
  if (left == 0) {
    out_.clear();
    return;
  }
  stats_.tx_retried += left;
  for (std::size_t i = 0; i < left; ++i) out_[i] = out_[sent + i];
  while (out_.size() > left) out_.pop_back();
}

void DriveBus::poll(std::int64_t now_ns) noexcept {
  ++stats_.polls;
  for (std::size_t batch = 0; batch < kMaxRxBatches; ++batch) {
    const std::size_t n = bus_->receive(std::span<CanFrame>(rx_.data(), rx_.size()));
    stats_.rx_frames += n;
    for (std::size_t k = 0; k < n; ++k) {
      if (filter_ != nullptr && filter_(rx_[k], now_ns, filter_user_)) continue;
      for (VirtualDrive& d : drives_) d.handle(rx_[k], now_ns, out_);
    }
    if (n < rx_.size()) break;
  }
  for (VirtualDrive& d : drives_) d.tick(now_ns, out_);
  flush();
}

}  // namespace hc::hal
