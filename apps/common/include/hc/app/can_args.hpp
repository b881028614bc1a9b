#pragma once
/// What the CAN programs (hc-exo, hc-exo-sim) and the device file read alike: a
/// SocketCAN interface name and a list of CANopen node ids. Errors are
/// kInvalidArgument naming the option. Setup only.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::app {

/// Longest interface name: Linux's IFNAMSIZ (16) less the terminating NUL.
inline constexpr std::size_t kMaxInterfaceNameLength = 15;

/// What is wrong with `name` as a network interface name, or nullptr if nothing:
/// empty, longer than kMaxInterfaceNameLength, "." or "..", or holding a '/', a
/// ':', white space or a control character (Linux's dev_valid_name, and what a
/// message can print). RT-safe (no allocation).
const char* interfaceNameProblem(std::string_view name) noexcept;

/// `text` as an interface name (interfaceNameProblem), for option `option`.
Expected<std::string> parseInterfaceName(std::string_view option, std::string_view text);

/// "1,2,3,4": node ids 1..127, each once, at most `max_count` of them.
Expected<std::vector<std::uint8_t>> parseNodeIds(std::string_view option, std::string_view text,
                                                 std::size_t max_count);

}  // namespace hc::app
