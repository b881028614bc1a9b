#pragma once
/// hc-scenario's command line and outputs:
///   hc-scenario reach|retarget|passivity [--scene FILE] [--duration S] [--json]
///               [--csv FILE] [--plot FILE.png] [--seed N]
/// Parsing and the JSON/CSV writers are pure functions (tested); run() does the rest.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hc/rt/expected.hpp"
#include "scenarios.hpp"

namespace hc::scenario {

struct Command {
  bool help = false;
  std::string name;          ///< reach | retarget | table | collision | passivity
  std::string scene;         ///< --scene (empty: the shipped scene of that name)
  double duration_s = -1.0;  ///< --duration (< 0: the scene's own; passivity: 10 s)
  bool json = false;
  std::string csv;    ///< --csv FILE
  std::string plot;   ///< --plot FILE.png
  unsigned seed = 1;  ///< --seed (passivity)
};

Expected<Command> parseCommandLine(const std::vector<std::string>& args);
std::string usageText();

/// The first existing of $HC_SCENES_DIR, the source tree's apps/hc_scenario/scenes
/// and the installed share/haptic_coupling/scenes; empty if none.
std::string scenesDir();

nlohmann::json toJson(const RunResult& r, bool with_flags);
nlohmann::json toJson(const PassivityResult& r);
nlohmann::json toJson(const TableResult& r);
nlohmann::json toJson(const DrillResult& r);
nlohmann::json toJson(const CollisionResult& r);
std::string toCsv(const Series& s);

/// Whether the run shows what the paper claims, and a line saying why.
struct Verdict {
  bool ok = false;
  std::string why;
};
Verdict verdictReach(const RunResult& r);
Verdict verdictRetarget(const RunResult& r);
/// table: the hand touched the table (within 1 mm), never went more than 1 mm
/// in, and its target went at least 5 cm below the surface.
Verdict verdictTable(const TableResult& r);
Verdict verdictDrill(const DrillResult& r);
/// collision: every case within 1 mm, the double contact touched both objects at
/// once, the self-collision saw the hand and the chest, no LCP failure.
Verdict verdictCollision(const CollisionResult& r);
inline constexpr double kContactTolerance_m = 1e-3;  ///< the verdicts' penetration bound [m]
Verdict verdictPassivity(const PassivityResult& r);

/// The whole program after parsing: exit 0 when the verdict holds, 1 when it does
/// not (or an output could not be written), 2 on a bad command line or scene.
int run(const Command& cmd);

}  // namespace hc::scenario
