#pragma once
/// Text formatting for the hc-* programs (g++ 12 has no std::format). Setup only.

#include <string>

namespace hc::app {

/// printf into a std::string.
std::string strPrintf(const char* format, ...) __attribute__((format(printf, 1, 2)));

}  // namespace hc::app
