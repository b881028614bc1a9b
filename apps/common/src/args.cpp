#include "hc/app/args.hpp"

#include <charconv>
#include <cmath>

#include "hc/app/text.hpp"

namespace hc::app {

namespace {

bool looksLikeOption(std::string_view s) noexcept {
  if (s.size() < 2 || s[0] != '-') return false;
  // "-5" is a (negative) value, "--x" and "-h" are options
  return !(s[1] >= '0' && s[1] <= '9');
}

}  // namespace

Error usageError(std::string message) {
  return Error(StatusCode::kInvalidArgument, std::move(message));
}

Arg ArgReader::next() {
  Arg a;
  a.text = args_[pos_++];
  if (!looksLikeOption(a.text)) return a;
  const std::size_t eq = a.text.find('=');
  if (eq == std::string::npos) {
    a.name = a.text;
  } else {
    a.name = a.text.substr(0, eq);
    a.inline_value = a.text.substr(eq + 1);
  }
  return a;
}

Expected<void> ArgReader::takeOnce(const Arg& arg) {
  for (const std::string& t : taken_) {
    if (t == arg.name) {
      // the last one winning silently would hide a typo or a script's stale default
      return fail(usageError("option " + arg.name + " is given twice: give it once"));
    }
  }
  taken_.push_back(arg.name);
  return {};
}

Expected<std::string> ArgReader::value(const Arg& arg) {
  if (auto once = takeOnce(arg); !once) return fail(once.error());
  const auto empty = [&] {
    return fail(usageError("option " + arg.name + " needs a value (it is empty)"));
  };
  if (arg.inline_value) {
    if (arg.inline_value->empty()) return empty();
    return *arg.inline_value;
  }
  if (done() || (args_[pos_].size() > 2 && args_[pos_].starts_with("--"))) {
    return fail(usageError("option " + arg.name + " needs a value"));
  }
  if (args_[pos_].empty()) return empty();
  return args_[pos_++];
}

Expected<void> ArgReader::flag(const Arg& arg) {
  if (arg.inline_value) {
    return fail(usageError("option " + arg.name + " takes no value (got '" + arg.text + "')"));
  }
  return takeOnce(arg);
}

Expected<void> ArgReader::flag(const Arg& arg, bool& out, bool value) {
  if (auto f = flag(arg); !f) return f;
  out = value;
  return {};
}

Expected<std::int64_t> parseInteger(std::string_view option, std::string_view text, std::int64_t lo,
                                    std::int64_t hi) {
  const std::string range = std::to_string(lo) + " .. " + std::to_string(hi);
  std::int64_t v = 0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, v);
  if (text.empty() || ec == std::errc::invalid_argument || ptr != last) {
    return fail(usageError("option " + std::string(option) + ": '" + std::string(text) +
                           "' is not an integer (expected " + range + ")"));
  }
  if (ec == std::errc::result_out_of_range || v < lo || v > hi) {
    return fail(usageError("option " + std::string(option) + ": " + std::string(text) +
                           " is out of range (expected " + range + ")"));
  }
  return v;
}

Expected<double> parseReal(std::string_view option, std::string_view text) {
  double v = 0.0;
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), last, v, std::chars_format::general);
  if (text.empty() || ec == std::errc::invalid_argument || ptr != last) {
    return fail(usageError("option " + std::string(option) + ": '" + std::string(text) +
                           "' is not a number"));
  }
  if (ec == std::errc::result_out_of_range || !std::isfinite(v)) {
    return fail(usageError("option " + std::string(option) + ": '" + std::string(text) +
                           "' is not a finite number"));
  }
  return v;
}

Expected<double> parseReal(std::string_view option, std::string_view text, double lo, double hi) {
  auto v = parseReal(option, text);
  if (!v) return v;
  if (*v < lo || *v > hi) {
    return fail(usageError("option " + std::string(option) + ": " + std::string(text) +
                           " is out of range [" + strPrintf("%g", lo) + ", " + strPrintf("%g", hi) +
                           "]"));
  }
  return v;
}

Expected<void> parseRealInto(std::string_view option, std::string_view text, double lo, double hi,
                             double& out) {
  auto v = parseReal(option, text, lo, hi);
  if (!v) return fail(v.error());
  out = *v;
  return {};
}

Expected<std::string> parseChoice(std::string_view option, std::string_view text,
                                  const std::vector<std::string_view>& choices) {
  std::string list;
  for (std::string_view c : choices) {
    if (c == text) return std::string(text);
    if (!list.empty()) list += ", ";
    list += c;
  }
  return fail(usageError("option " + std::string(option) + ": '" + std::string(text) +
                         "' is not one of " + list));
}

}  // namespace hc::app
