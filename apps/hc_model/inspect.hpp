#pragma once
/// What `hc-model info` and `hc-model fk` report, built by pure functions from a
/// loaded Model so that it can be tested without running the program: the model's
/// structure (bodies, joints, frames, shapes) and the forward kinematics of frames,
/// each as JSON and as text for a person. Setup only (allocates).

#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/model.hpp"

namespace hc::inspect {

/// The library's Jacobian convention, as both reports state it.
inline constexpr const char* kJacobianConvention =
    "J (6 x nv) maps v to [linear; angular] velocity of the frame origin, in world-aligned axes";

/// Loads `load.path` with hc::sim::loadUrdfFile (free_floating_root, scale). The
/// errors are the loader's (they name the file, the line and the element).
Expected<sim::Model> loadModel(const LoadOptions& load);

/// {"model", "file", "options", "nq", "nv", "nbodies", "total_mass_kg", "gravity_m_s2",
///  "jacobian_convention", "bodies": [...], "joints": [...], "frames": [...],
///  "shapes": [...]}. Joints are 1 .. nbodies−1 (joint i moves body i), each with
/// "name", "type", "q_index", "v_index" (null when the joint has no coordinates),
/// "nq", "nv", "parent", "child" (body names), "axis", "origin" and "limits" (keys
/// carry their units; null = unlimited).
nlohmann::ordered_json infoJson(const sim::Model& model, const LoadOptions& load);

/// The same as tables.
std::string infoText(const sim::Model& model, const LoadOptions& load);

/// One frame at a configuration: its world placement and Jacobian.
struct FrameKinematics {
  std::size_t frame = 0;
  sim::Se3 placement;  ///< oMf
  sim::Jacobian J;     ///< 6 x nv, kJacobianConvention
};

/// forwardKinematics, framePlacement and computeFrameJacobian for `frames`.
std::vector<FrameKinematics> computeFrames(const sim::Model& model, const sim::ConfigVector& q,
                                           const std::vector<std::size_t>& frames);

/// {"nq", "nv", "q": [...], "frames": {"<name>": {"p": [3], "R": [3 rows of 3],
/// "J": [6 rows of nv]}}}, frames in the order given.
nlohmann::ordered_json fkJson(const sim::Model& model, const sim::ConfigVector& q,
                              const std::vector<FrameKinematics>& frames);

/// q, then p and R of each frame (no Jacobians).
std::string fkText(const sim::Model& model, const sim::ConfigVector& q,
                   const std::vector<FrameKinematics>& frames);

/// `j` as indented JSON text ending in a newline, but with every array of numbers,
/// strings, booleans or nulls on one line (a J row, p, a row of R), so that a
/// matrix reads as one. Invalid UTF-8 in strings is replaced, never thrown about.
std::string jsonText(const nlohmann::ordered_json& j);

}  // namespace hc::inspect
