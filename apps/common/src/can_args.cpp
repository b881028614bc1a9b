#include "hc/app/can_args.hpp"

#include "hc/app/args.hpp"

namespace hc::app {

const char* interfaceNameProblem(std::string_view name) noexcept {
  if (name.empty()) return "empty interface name";
  if (name.size() > kMaxInterfaceNameLength) return "is longer than 15 characters";
  if (name == "." || name == "..") return "is not an interface name";
  for (const char c : name) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '/' || c == ':' || u <= 0x20 || u >= 0x7f) {
      return "may hold no '/', ':', white space or control characters";
    }
  }
  return nullptr;
}

Expected<std::string> parseInterfaceName(std::string_view option, std::string_view text) {
  if (const char* why = interfaceNameProblem(text)) {
    // the name itself in the message only when it prints as it is
    bool printable = !text.empty() && text.size() <= 64;
    for (const char c : text) printable = printable && c >= 0x20 && c < 0x7f;
    const std::string shown = printable ? "'" + std::string(text) + "' " : std::string();
    return fail(usageError("option " + std::string(option) + ": " + shown + why));
  }
  return std::string(text);
}

Expected<std::vector<std::uint8_t>> parseNodeIds(std::string_view option, std::string_view text,
                                                 std::size_t max_count) {
  std::vector<std::uint8_t> ids;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string_view piece = text.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    auto id = parseInteger(option, piece, 1, 127);
    if (!id) return fail(id.error());
    for (std::uint8_t n : ids) {
      if (n == *id) {
        return fail(usageError("option " + std::string(option) + ": node id " + std::string(piece) +
                               " is given twice"));
      }
    }
    ids.push_back(static_cast<std::uint8_t>(*id));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (ids.size() > max_count) {
    return fail(usageError("option " + std::string(option) + ": at most " +
                           std::to_string(max_count) + " drives"));
  }
  return ids;
}

}  // namespace hc::app
