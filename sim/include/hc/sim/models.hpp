#pragma once
/// The shipped models (sim/models/*.urdf), found at run time. Setup only.
///
/// Where they are looked for, first existing directory wins (modelsDir()):
///  1. $HC_MODELS_DIR, if set and non-empty (an override, e.g. for a relocated install);
///  2. the source tree's sim/models (compiled in as HC_MODELS_DIR_BUILD);
///  3. the installed ${CMAKE_INSTALL_DATADIR}/haptic_coupling/models (HC_MODELS_DIR_INSTALL).
///
/// humanoid.urdf: the default manikin, adult male 1.75 m / 75 kg, 36 velocity DOF with
/// its free-floating pelvis; frames pelvis, torso, head, l_hand, r_hand, l_foot, r_foot.
/// exo4.urdf: a 4-DOF right-arm exoskeleton fixed to the world at the user's right
/// shoulder (world origin = glenohumeral joint centre); end frame exo_hand at the handle.
/// See sim/models/README.md.

#include <string>
#include <string_view>

#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::sim {

inline constexpr const char* kHumanoidUrdf = "humanoid.urdf";
inline constexpr const char* kExo4Urdf = "exo4.urdf";

/// The first existing directory of $HC_MODELS_DIR, the source tree's models and the
/// installed ones; empty if none exists.
std::string modelsDir();

/// The full path of a shipped model file, or an error listing where it looked.
Expected<std::string> modelPath(std::string_view file_name);

/// The humanoid manikin, free-floating (the pelvis hangs from the world by the free
/// joint "root_joint"), geometrically scaled by `scale` (see UrdfOptions::scale):
/// e.g. 1.3 for a giant (mass x 2.2), 0.7 for a dwarf (mass x 0.34).
Expected<Model> loadHumanoid(double scale = 1.0);

/// The 4-DOF arm exoskeleton, its base fixed to the world.
Expected<Model> loadExo4();

}  // namespace hc::sim
