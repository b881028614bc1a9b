#pragma once
/// The coupling loop over hc::dds::Bridge (optional target hc_coupling_dds, built
/// only with Cyclone DDS): the bridge as the loop's NetworkTargetSource, and the
/// loop's state published after each cycle (RunConfig::after_cycle).
///
/// Setup: ddsBridgeConfig() fills a BridgeConfig's joint lists from the models
/// (the manikin's 1-DOF joints, the device's joints) and its points from the gate
/// config, in the gate's order (bridge point i = gate point i: the topic names the
/// point; a topic not configured is never subscribed to, a point index out of
/// range arrives as kUnknownPoint and is refused). Then Bridge::create,
/// BridgeTargetSource over it in CouplingConfig::network_targets.source, the loop,
/// and a DdsStatePublisher::create(bridge, loop) whose publish() is RT-safe.
///
/// What is published (hc/dds/bridge.hpp's topics): the manikin's joint positions
/// [rad, m] (velocity and effort 0: the loop keeps no per-joint manikin velocity),
/// the device's joints (position, velocity, the torque written [N·m]), the
/// haptic port's wrench (CouplingState::haptic_wrench, world-aligned, fed back
/// with the gain), telemetry: cycles, the cycle compute time p50/p99/max from the
/// deadline monitor's histogram [ns], its overruns, the energies [J] (manikin:
/// the passivity observer; device: the device port; guides: Σ the guides'
/// operator port), fault bits, safe state and the fault's name (a static
/// string, copied: no allocation), the gate's refusals per class (future-stamped
/// ones are counted with stale: the message has one field for both) and timeouts.

#include <array>
#include <cstddef>
#include <memory>

#include "hc/coupling/loop.hpp"
#include "hc/coupling/network_targets.hpp"
#include "hc/dds/bridge.hpp"

namespace hc::coupling {

/// The bridge's targets as the loop's source. RT-safe pollTarget.
class BridgeTargetSource final : public NetworkTargetSource {
 public:
  explicit BridgeTargetSource(dds::Bridge& bridge) noexcept : bridge_(bridge) {}
  bool pollTarget(TargetSample& out) noexcept override;

 private:
  dds::Bridge& bridge_;
};

/// A BridgeConfig with the manikin's 1-DOF joints, the device's joints and the
/// gate's points (names in the gate's order). Setup only.
void fillBridgeConfig(dds::BridgeConfig& cfg, const sim::Model& manikin,
                      const hal::HapticDevice& device, const TargetGateConfig* gate);

class DdsStatePublisher {
 public:
  /// Resolves the bridge's joint names on the manikin model and the device (the
  /// error names a joint that is not there). Setup only.
  static Expected<std::unique_ptr<DdsStatePublisher>> create(dds::Bridge& bridge,
                                                             const sim::Model& manikin,
                                                             const hal::HapticDevice& device);
  /// Fills the sample from the loop and hands it to the bridge; false when the
  /// bridge's ring was full (dropped, counted by the bridge). RT-safe.
  bool publish(const CouplingLoop& loop) noexcept;
  /// For RunConfig::after_cycle (user: a DdsStatePublisher*).
  static void afterCycle(const CycleInfo& info, const CouplingLoop& loop, void* user) noexcept;
  const dds::StateSample& lastSample() const noexcept { return sample_; }

 private:
  explicit DdsStatePublisher(dds::Bridge& b) noexcept : bridge_(b) {}
  dds::Bridge& bridge_;
  const hal::HapticDevice* device_ = nullptr;
  std::size_t manikin_n_ = 0, exo_n_ = 0;
  std::array<int, dds::kMaxJoints> manikin_q_{};      ///< q index of bridge manikin joint i
  std::array<std::size_t, dds::kMaxJoints> exo_j_{};  ///< device joint of bridge exo joint i
  dds::StateSample sample_;
};

}  // namespace hc::coupling
