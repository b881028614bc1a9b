#pragma once
/// The `targets:` section of a coupling scene (apps/hc_couple/SCENE.md): the
/// limits of coupling::TargetGate for the control points that take targets from
/// the network (hc-couple's DDS targets). A schema function over the strict reader
/// (hc/app/yaml.hpp); errors name the file, the line and the field. Setup only.

#include <string>
#include <vector>

#include "hc/app/yaml.hpp"
#include "hc/coupling/target_gate.hpp"

namespace hc::app::scene {

/// `targets:` → the gate's config. `control_points` are the scene's point names:
/// every `targets.points[i].name` must be one of them, once. The result has
/// passed coupling::TargetGate::create.
coupling::TargetGateConfig targets(const yaml::Reader& r, const yaml::At& at,
                                   const std::vector<std::string>& control_points);

}  // namespace hc::app::scene
