#pragma once
/// hc-busload's command line: `hc-busload [--drives N] [--rate-hz R] [--bitrate B]
/// [--fd [--data-bitrate D] [--one-tpdo]] [--packed-torque] [--first-node ID]
/// [--heartbeat-ms P] [--max-load PCT] [--json]`. Parsing is a pure function so
/// that its validation can be tested; errors are kInvalidArgument and name the
/// option.

#include <string>
#include <string_view>
#include <vector>

#include "hc/hal/bus_load.hpp"
#include "hc/rt/expected.hpp"

namespace hc::busload {

struct Command {
  bool help = false;      ///< --help: print usageText()
  bool json = false;      ///< --json: a JSON object on stdout instead of text
  hal::BusConfig config;  ///< validated (hal::validateBusConfig)
};

/// Parses the arguments after the program name.
Expected<Command> parseCommandLine(const std::vector<std::string>& args);

std::string usageText();

}  // namespace hc::busload
