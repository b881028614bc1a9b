#pragma once
/// SDO client (CiA 301) for configuration at boot: expedited transfers for up
/// to 4 bytes, segmented for anything longer, on any CanTransport. Setup only:
/// it waits (polling, with a deadline) for each response, so it never runs in
/// the cycle. Every failure names the node, the object and what happened (the
/// drive's abort code and its meaning, or a timeout).

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "hc/hal/can.hpp"
#include "hc/rt/expected.hpp"

namespace hc::hal {

struct SdoClientConfig {
  std::int64_t timeout_ns = 200'000'000;  ///< per response [ns]
  std::int64_t poll_ns = 100'000;         ///< sleep between receive polls [ns]
};

class SdoClient {
 public:
  /// `pump` runs on every poll (in-process tests pump the simulated drives and
  /// the virtual bus there); `other` receives every frame that is not the awaited
  /// response (heartbeats, EMCYs during boot). `now` is the clock [ns].
  SdoClient(CanTransport& bus, SdoClientConfig config, std::function<void()> pump = {},
            std::function<void(const CanFrame&)> other = {},
            std::function<std::int64_t()> now = {});

  Expected<void> download(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                          std::span<const std::uint8_t> data);
  Expected<std::vector<std::uint8_t>> upload(std::uint8_t node, std::uint16_t index,
                                             std::uint8_t sub);

  Expected<void> writeU8(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint8_t v);
  Expected<void> writeU16(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                          std::uint16_t v);
  Expected<void> writeU32(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                          std::uint32_t v);
  Expected<std::uint32_t> readU32(std::uint8_t node, std::uint16_t index, std::uint8_t sub);
  Expected<std::string> readString(std::uint8_t node, std::uint16_t index, std::uint8_t sub);

  /// Frames exchanged so far (for reports).
  std::uint64_t requests() const noexcept { return requests_; }
  /// The abort code of the latest transfer when the drive aborted it, else 0
  /// (success, timeout, send failure): tells "the drive has no such object"
  /// (0x06020000, 0x06090011) from other failures.
  std::uint32_t lastAbort() const noexcept { return last_abort_; }

 private:
  Expected<CanFrame> transact(const CanFrame& request, std::uint8_t node, std::uint16_t index,
                              std::uint8_t sub, const char* what);

  CanTransport& bus_;
  SdoClientConfig config_;
  std::function<void()> pump_;
  std::function<void(const CanFrame&)> other_;
  std::function<std::int64_t()> now_;
  std::uint64_t requests_ = 0;
  std::uint32_t last_abort_ = 0;
};

/// Whether an SDO abort code says the object or sub-index does not exist
/// (0x06020000, 0x06090011).
constexpr bool isNoObjectAbort(std::uint32_t code) noexcept {
  return code == 0x06020000u || code == 0x06090011u;
}

/// "0x6060:00".
std::string objectName(std::uint16_t index, std::uint8_t sub);

}  // namespace hc::hal
