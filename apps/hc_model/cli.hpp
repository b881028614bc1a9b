#pragma once
/// hc-model's command line: `hc-model info FILE [options]`, `hc-model fk FILE
/// [options]`, and their --help. Parsing is a pure function so that its validation
/// can be tested; errors are kInvalidArgument and name the option. What needs the
/// model (joint and frame names, the values of --q) is checked later, by
/// parseConfiguration() and resolveFrames() (config.hpp).

#include <optional>
#include <string>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::inspect {

enum class CommandKind { kUsage, kInfoUsage, kFkUsage, kInfo, kFk };

/// How to load the URDF (hc::sim::UrdfOptions, plus the file).
struct LoadOptions {
  std::string path;
  bool free_floating = false;  ///< --free-floating
  double scale = 1.0;          ///< --scale S
};

struct Command {
  CommandKind kind = CommandKind::kUsage;
  LoadOptions load;
  bool json = false;                ///< --json: JSON on stdout instead of tables
  std::optional<std::string> q;     ///< fk --q: a JSON object {"joint": value, ...}
  std::vector<std::string> frames;  ///< fk --frames a,b; empty: every frame
};

/// Parses the arguments after the program name.
Expected<Command> parseCommandLine(const std::vector<std::string>& args);

std::string usageText();
std::string infoUsageText();
std::string fkUsageText();

}  // namespace hc::inspect
