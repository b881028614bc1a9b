#pragma once
/// Network targets: control-point targets from outside the process (DDS
/// PoseStamped, hc::dds::Bridge) into the coupling loop's targets phase, without
/// coupling depending on DDS. The loop only sees a NetworkTargetSource (an
/// RT-safe poll of fixed-size samples, implemented e.g. over the bridge's
/// pollTarget in the optional target hc_coupling_dds) and checks every sample
/// with its own TargetGate before control::setTarget.
///
/// Per cycle (targets phase, after the exoskeleton's hand target):
///   up to max_per_cycle samples: source.pollTarget → gate.check(sample, gate now)
///     accepted → control::setTarget of the gate point's controller point
///     refused  → counted (by class), nothing else changes: no fault
///   gate.poll(gate now): a silent point holds its last target (kHold) or is
///     released (kRelease: control::clearTarget), counted as a timeout
/// A target the controller's own checks refuse (its jump bound) is counted in
/// CouplingState::net_setter_refused, not a fault: the network is not the operator.
///
/// Clock: the gate compares the samples' header stamps with `gate_now`, which by
/// default reads CLOCK_REALTIME (ROS time: what a ROS 2 publisher and hc-dds
/// stamp with), whatever the loop's own clock is (a VirtualClock under
/// --virtual-time). Publisher and loop hosts must be synchronised (PTP/NTP)
/// within TargetGateConfig::max_future_skew_s / max_age_s.

#include <cstdint>

#include "hc/coupling/target_gate.hpp"

namespace hc::coupling {

/// Where network targets come from (RT context: noexcept, no allocation, bounded).
class NetworkTargetSource {
 public:
  virtual ~NetworkTargetSource() = default;
  /// The next received target, oldest first (its point: the gate's index, or
  /// kUnknownPoint); false if none.
  virtual bool pollTarget(TargetSample& out) noexcept = 0;
};

struct NetworkTargetsConfig {
  NetworkTargetSource* source = nullptr;  ///< null: no network targets (the default)
  /// the gate's points name controller control points (create() refuses others)
  TargetGateConfig gate;
  /// The hand point (CouplingConfig::hand_point) follows the network instead of
  /// the exoskeleton (it must then be one of the gate's points; not with guides
  /// or the virtual coupling). false: the hand may not be a gate point.
  bool hand_from_network = false;
  std::uint32_t max_per_cycle = 16;  ///< samples taken per cycle at most, 1..1024
  /// the gate's clock [ns]; null: CLOCK_REALTIME (file comment). RT-safe.
  std::int64_t (*gate_now)(void* user) noexcept = nullptr;
  void* gate_now_user = nullptr;
};

/// CLOCK_REALTIME now [ns] (the gate's default clock). RT-safe (vDSO).
std::int64_t realtimeNowNs() noexcept;

}  // namespace hc::coupling
