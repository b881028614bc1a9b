// hc-model: inspects a URDF model as the library loads it (see cli.cpp for the
// command line). main() is hc::app::runMain, the only place that catches.

#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "config.hpp"
#include "hc/app/args.hpp"
#include "hc/app/main.hpp"
#include "inspect.hpp"

namespace {

constexpr const char* kProgram = "hc-model";

int usageFailure(const std::string& message, const char* help_command) {
  return hc::app::usageFailure(kProgram, message, help_command);
}

int run(const std::vector<std::string>& args) {
  using hc::inspect::CommandKind;
  auto cmd = hc::inspect::parseCommandLine(args);
  if (!cmd) {
    if (args.empty()) std::fputs(hc::inspect::usageText().c_str(), stderr);
    const std::string first = args.empty() ? "" : args.front();
    return usageFailure(cmd.error().message, first == "info" ? "hc-model info"
                                             : first == "fk" ? "hc-model fk"
                                                             : "hc-model");
  }
  switch (cmd->kind) {
    case CommandKind::kUsage:
      std::fputs(hc::inspect::usageText().c_str(), stdout);
      return hc::app::kExitOk;
    case CommandKind::kInfoUsage:
      std::fputs(hc::inspect::infoUsageText().c_str(), stdout);
      return hc::app::kExitOk;
    case CommandKind::kFkUsage:
      std::fputs(hc::inspect::fkUsageText().c_str(), stdout);
      return hc::app::kExitOk;
    case CommandKind::kInfo:
    case CommandKind::kFk:
      break;
  }

  auto model = hc::inspect::loadModel(cmd->load);
  if (!model) {
    return hc::app::errorExit(kProgram, model.error().message, hc::app::kExitFailure);
  }

  if (cmd->kind == CommandKind::kInfo) {
    const std::string out = cmd->json
                                ? hc::inspect::jsonText(hc::inspect::infoJson(*model, cmd->load))
                                : hc::inspect::infoText(*model, cmd->load);
    std::fputs(out.c_str(), stdout);
    return hc::app::kExitOk;
  }

  hc::inspect::Configuration config;
  if (cmd->q) {
    auto c = hc::inspect::parseConfiguration(*model, *cmd->q);
    if (!c) return usageFailure("fk: " + c.error().message, "hc-model fk");
    config = std::move(*c);
  } else {
    model->neutral(config.q);
  }
  auto frames = hc::inspect::resolveFrames(*model, cmd->frames);
  if (!frames) return usageFailure("fk: " + frames.error().message, "hc-model fk");
  for (const std::string& note : config.notes)
    std::fprintf(stderr, "hc-model: note: %s\n", note.c_str());

  const auto kin = hc::inspect::computeFrames(*model, config.q, *frames);
  // the inputs are range-checked so that this cannot happen; if it does, say so
  // rather than print null (JSON has no NaN) or a pose that is not the answer
  for (const hc::inspect::FrameKinematics& f : kin) {
    if (!f.placement.p.allFinite() || !f.placement.R.allFinite() || !f.J.allFinite()) {
      std::fprintf(stderr, "hc-model: error: fk: frame '%s' is not finite at this configuration\n",
                   model->frames[f.frame].name.c_str());
      return hc::app::kExitFailure;
    }
  }
  const std::string out = cmd->json
                              ? hc::inspect::jsonText(hc::inspect::fkJson(*model, config.q, kin))
                              : hc::inspect::fkText(*model, config.q, kin);
  std::fputs(out.c_str(), stdout);
  return hc::app::kExitOk;
}

}  // namespace

int main(int argc, char** argv) { return hc::app::runMain(kProgram, argc, argv, run); }
