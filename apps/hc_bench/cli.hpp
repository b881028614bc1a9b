#pragma once
/// hc-bench's command line: `hc-bench jitter [options]`, `hc-bench --help`,
/// `hc-bench jitter --help`. Parsing is a pure function so that its validation
/// can be tested; errors are kInvalidArgument and name the option.

#include <string>
#include <vector>

#include "hc/rt/expected.hpp"
#include "jitter.hpp"

namespace hc::bench {

inline constexpr std::int64_t kMinPeriodUs = 10;  // hc::PeriodicExecutor's range
inline constexpr std::int64_t kMaxPeriodUs = 10'000'000;
inline constexpr std::int64_t kMaxDurationS = 86'400;
inline constexpr std::int64_t kMaxPrio = 99;  // SCHED_FIFO
inline constexpr std::int64_t kMaxCpu = 1023;
inline constexpr std::int64_t kMaxLoadUs = 10'000'000;

enum class CommandKind { kUsage, kJitterUsage, kJitter };

struct Command {
  CommandKind kind = CommandKind::kUsage;
  JitterOptions jitter;
};

/// Parses the arguments after the program name.
Expected<Command> parseCommandLine(const std::vector<std::string>& args);

std::string usageText();
std::string jitterUsageText();

}  // namespace hc::bench
