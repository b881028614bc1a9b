#pragma once
/// hc::dds::Bridge: the loop's network side over Cyclone DDS, with ROS 2-compatible
/// types and topic names. The cycle never calls DDS: it exchanges fixed-size PODs
/// with the bridge's own (non-RT) thread through an SpscRing each way and a
/// TripleBuffer for the targets' liveness.
///
/// Topics (DDS names; a ROS 2 tool sees them without the "rt" prefix, e.g.
/// `ros2 topic echo /<ns>/manikin/joint_states`), <ns> = BridgeConfig::ns:
///
///   rt/<ns>/manikin/joint_states  sensor_msgs/msg/JointState      out, state_qos
///   rt/<ns>/exo/joint_states      sensor_msgs/msg/JointState      out, state_qos
///   rt/<ns>/feedback/wrench       geometry_msgs/msg/WrenchStamped out, state_qos
///   rt/<ns>/telemetry             haptic_coupling/msg/LoopTelemetry out, state_qos
///   rt/<ns>/targets/<point>       geometry_msgs/msg/PoseStamped   in,  target_qos
///
/// DDS type names `<pkg>::msg::dds_::<Msg>_`, final, XCDR1 (hal/dds/idl/), as
/// rmw_cyclonedds uses them. An empty namespace gives `rt/manikin/joint_states`, ...
///
/// QoS: state_qos defaults to ROS 2's default profile (RELIABLE, VOLATILE, KEEP_LAST
/// 10). target_qos defaults to BEST_EFFORT, VOLATILE, KEEP_LAST 10: different from
/// ROS 2's default so that both a reliable publisher (the default) and a best-effort
/// one (ROS 2's sensor-data profile, common for motion capture) match. A silent
/// publisher is found by a timeout on the bridge thread (target_timeout_ns), not by
/// the deadline QoS: a reader's deadline would not match ROS 2 publishers, which
/// offer an infinite deadline by default.
///
/// Use (setup, then the cycle):
///
///   hc::dds::BridgeConfig cfg;  cfg.ns = "hc"; cfg.points = {"hand_r", "hand_l"};
///   cfg.manikin_joints = {...}; cfg.exo_joints = {...};
///   auto bridge = hc::dds::Bridge::create(cfg);   // Expected<unique_ptr<Bridge>>
///   // per cycle (RT-safe, noexcept, no allocation):
///   hc::dds::StateSample& s = ...;  fill s.manikin.position[i] ... (index i = joint
///   bridge->publishState(s);        //   cfg.manikin_joints[i])
///   hc::dds::TargetSample t;
///   while (bridge->pollTarget(t)) { validate (coupling/), then use t }
///   hc::dds::TargetLiveness live;  bridge->pollLiveness(live);   // stale points
///
/// Thread: create() starts the bridge thread with explicit attributes (SCHED_OTHER,
/// priority 0, affinity BridgeConfig::cpus or all CPUs, stack_bytes) whatever the
/// calling thread's scheduling is, and that thread creates the DDS participant, so
/// the participant's threads (which inherit their creator's policy, priority and
/// affinity) never run with the loop's SCHED_FIFO or CPU. A nice value the caller
/// raised is inherited all the same (lowering it back needs CAP_SYS_NICE).
/// create() returns once the participant, topics, readers and writers exist.
///
/// Tools and tests that talk DDS directly (e.g. an echo / publish tool) use the
/// generated C types: link the CMake target hc_dds_types and include
/// "sensor_msgs/msg/JointState.h", "geometry_msgs/msg/PoseStamped.h",
/// "geometry_msgs/msg/WrenchStamped.h", "haptic_coupling/msg/LoopTelemetry.h"
/// (descriptors `<pkg>_msg_dds__<Msg>__desc`), with the topic names of topicName().

#include <pthread.h>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hc/rt/expected.hpp"
#include "hc/rt/spsc_ring.hpp"
#include "hc/rt/triple_buffer.hpp"

namespace hc::dds {

inline constexpr std::size_t kMaxJoints = 32;  ///< joints per JointState (manikin or exo)
inline constexpr std::size_t kMaxPoints = 16;  ///< control points with a target topic
inline constexpr std::size_t kFrameIdLen =
    32;  ///< frame_id bytes kept in a TargetSample (NUL incl.)
inline constexpr std::size_t kReasonLen = 64;   ///< safe-state reason bytes (NUL included)
inline constexpr std::size_t kStateRing = 64;   ///< state samples buffered cycle -> bridge
inline constexpr std::size_t kTargetRing = 64;  ///< targets buffered bridge -> cycle

/// The target refusal classes counted in telemetry (LoopTelemetry's refused_* fields,
/// in this order). The validator (coupling/) maps its refusals onto these.
enum class Refusal : std::uint8_t {
  kNonFinite = 0,  ///< NaN / Inf in the pose or the stamp
  kRotation,       ///< quaternion not normalised
  kWorkspace,      ///< position outside the workspace box
  kJump,           ///< step from the last accepted target above the jump bound
  kRate,           ///< over the per-topic rate limit
  kStale,          ///< stamp too old or in the future
  kUnknownPoint,   ///< control point name not configured
  kCount
};
inline constexpr std::size_t kRefusalClasses = static_cast<std::size_t>(Refusal::kCount);

/// One JointState's values; names come from the configuration, by index.
struct JointValues {
  std::array<double, kMaxJoints> position{};  ///< [rad] (or [m] for a prismatic joint)
  std::array<double, kMaxJoints> velocity{};  ///< [rad/s] (or [m/s])
  std::array<double, kMaxJoints> effort{};    ///< [N·m] (or [N])
};

/// The loop's health (published as haptic_coupling/msg/LoopTelemetry).
struct Telemetry {
  std::uint64_t cycles = 0;                    ///< cycles run since start
  std::int64_t cycle_p50_ns = 0;               ///< [ns] cycle compute time, median
  std::int64_t cycle_p99_ns = 0;               ///< [ns] 99th percentile
  std::int64_t cycle_max_ns = 0;               ///< [ns] maximum
  std::uint64_t overruns = 0;                  ///< deadline overruns since start
  double energy_manikin_j = 0.0;               ///< [J] manikin port's passivity observer
  double energy_device_j = 0.0;                ///< [J] device port's passivity observer
  double energy_guides_j = 0.0;                ///< [J] virtual guides' port
  std::uint32_t fault_bits = 0;                ///< the loop's fault bits
  bool safe_state = false;                     ///< the loop is in its safe state
  std::array<char, kReasonLen> safe_reason{};  ///< NUL-terminated, why (empty while running)
  std::array<std::uint64_t, kRefusalClasses> refused{};  ///< per Refusal class
  std::uint64_t target_timeouts = 0;  ///< fresh -> stale transitions (TargetLiveness::timeouts)
  // state_dropped is filled in by the bridge (BridgeStats::state_dropped).
};

/// What the cycle hands over per publish. Fixed size, copied into the ring.
struct StateSample {
  /// Header stamp [ns] since the Unix epoch (ROS time); 0: the bridge stamps it with
  /// CLOCK_REALTIME when it writes.
  std::int64_t stamp_ns = 0;
  bool has_manikin = false;  ///< publish manikin (cfg.manikin_joints.size() values)
  bool has_exo = false;      ///< publish exo (cfg.exo_joints.size() values)
  bool has_wrench = false;   ///< publish hand_force / hand_torque
  bool has_telemetry = false;
  JointValues manikin;
  JointValues exo;
  std::array<double, 3> hand_force{};   ///< [N] the force fed back, in cfg.wrench_frame
  std::array<double, 3> hand_torque{};  ///< [N·m]
  Telemetry telemetry;
};

/// A target as received, decoded but not validated (the caller validates).
struct TargetSample {
  std::uint32_t point = 0;                   ///< index into BridgeConfig::points
  std::int64_t stamp_ns = 0;                 ///< header stamp [ns] (sec * 1e9 + nanosec, as sent)
  std::int64_t received_ns = 0;              ///< CLOCK_MONOTONIC [ns] when the bridge took it
  std::array<double, 3> position{};          ///< [m]
  std::array<double, 4> orientation{};       ///< quaternion x, y, z, w, as sent (not normalised)
  std::array<char, kFrameIdLen> frame_id{};  ///< header.frame_id, NUL-terminated, truncated
};

/// Per point: when its last sample arrived and whether its publisher went silent.
struct TargetLiveness {
  std::uint32_t points = 0;                                 ///< number of configured points
  std::array<std::int64_t, kMaxPoints> last_received_ns{};  ///< CLOCK_MONOTONIC [ns], 0 = never
  std::array<std::uint64_t, kMaxPoints> received{};         ///< samples taken per point
  /// bit i: point i has had no sample for target_timeout_ns (or never had one).
  std::uint32_t stale_mask = 0;
  std::uint64_t timeouts = 0;   ///< fresh -> stale transitions, all points
  std::int64_t checked_ns = 0;  ///< CLOCK_MONOTONIC [ns] of this evaluation
};

/// The bridge's counters (relaxed atomics, readable from any thread).
struct BridgeStats {
  std::uint64_t state_published = 0;   ///< StateSamples written (all their topics)
  std::uint64_t state_dropped = 0;     ///< publishState calls refused: ring full
  std::uint64_t write_errors = 0;      ///< dds_write calls that failed
  std::uint64_t targets_received = 0;  ///< valid PoseStamped samples taken
  std::uint64_t targets_dropped = 0;   ///< targets lost: ring to the cycle full
};

struct QosConfig {
  bool reliable = true;          ///< RELIABLE (else BEST_EFFORT)
  bool transient_local = false;  ///< TRANSIENT_LOCAL (else VOLATILE)
  std::int32_t depth = 10;       ///< KEEP_LAST depth
};

struct BridgeConfig {
  std::uint32_t domain_id = 0;  ///< DDS domain (ROS_DOMAIN_ID)
  /// Cyclone DDS configuration (XML, or a file URI) for the domain, created by the
  /// bridge thread with dds_create_domain; empty: CYCLONEDDS_URI or Cyclone's
  /// defaults. Refused if the process already has this domain (another
  /// participant): give the configuration to the first one.
  std::string cyclone_config;
  /// Topic namespace, ROS 2 style without leading/trailing '/' (e.g. "hc" or
  /// "lab/rig1"); empty: no namespace. Characters: [A-Za-z0-9_/].
  std::string ns = "hc";
  std::vector<std::string> points;               ///< control points: one target topic each
  std::vector<std::string> manikin_joints;       ///< JointState names, by index
  std::vector<std::string> exo_joints;           ///< JointState names, by index
  std::string joint_frame;                       ///< header.frame_id of the JointStates
  std::string wrench_frame = "hand";             ///< header.frame_id of the WrenchStamped
  std::string telemetry_frame;                   ///< header.frame_id of the telemetry
  QosConfig state_qos{};                         ///< the four output topics
  QosConfig target_qos{false, false, 10};        ///< the target topics (see the file comment)
  std::int64_t target_timeout_ns = 200'000'000;  ///< [ns] silence before a point is stale; 0: never
  std::int64_t poll_period_ns =
      200'000;            ///< [ns] bridge thread's longest sleep (state latency bound)
  std::vector<int> cpus;  ///< bridge (and DDS) threads' CPUs; empty: all
  std::size_t stack_bytes = 256 * 1024;  ///< bridge thread stack [bytes]
};

class Bridge {
 public:
  /// Checks cfg, starts the bridge thread and waits until it has created the
  /// participant, topics, readers and writers (or failed: the error says why).
  /// Setup only (allocates, blocks for milliseconds).
  static Expected<std::unique_ptr<Bridge>> create(const BridgeConfig& cfg);

  /// Stops the thread, which deletes the participant (takes milliseconds).
  ~Bridge();
  Bridge(const Bridge&) = delete;
  Bridge& operator=(const Bridge&) = delete;

  // ---- cycle side: one thread (the loop), RT-safe, noexcept, no allocation ----

  /// Hands s to the bridge thread; false if its ring is full (s is dropped, counted).
  bool publishState(const StateSample& s) noexcept;
  /// The next received target, oldest first; false if none.
  bool pollTarget(TargetSample& out) noexcept;
  /// The latest liveness evaluation; returns whether it is newer than the last poll.
  bool pollLiveness(TargetLiveness& out) noexcept;

  // ---- any thread ----
  BridgeStats stats() const noexcept;
  const BridgeConfig& config() const noexcept { return cfg_; }
  /// Point name of TargetSample::point (nullptr when out of range).
  const char* pointName(std::uint32_t point) const noexcept;
  /// Index of a point name, or -1 (setup: string compare).
  int pointIndex(const std::string& name) const noexcept;
  /// The DDS topic names, as created (for tools and tests).
  std::string topicManikin() const;
  std::string topicExo() const;
  std::string topicWrench() const;
  std::string topicTelemetry() const;
  std::string topicTarget(std::uint32_t point) const;
  /// The kernel thread id of the bridge thread.
  int threadId() const noexcept { return tid_.load(std::memory_order_acquire); }

  struct Impl;  // the DDS side, on the bridge thread (bridge.cpp)

 private:
  explicit Bridge(const BridgeConfig& cfg);

  BridgeConfig cfg_;
  SpscRing<StateSample, kStateRing> state_ring_;
  SpscRing<TargetSample, kTargetRing> target_ring_;
  TripleBuffer<TargetLiveness> liveness_;
  std::atomic<bool> stop_{false};
  std::atomic<int> tid_{0};
  std::atomic<std::uint64_t> state_dropped_{0};
  std::atomic<std::uint64_t> state_published_{0};
  std::atomic<std::uint64_t> write_errors_{0};
  std::atomic<std::uint64_t> targets_received_{0};
  std::atomic<std::uint64_t> targets_dropped_{0};
  std::unique_ptr<Impl> impl_;
  pthread_t thread_{};
  bool thread_started_ = false;

  friend struct Impl;
  static void* threadMain(void* self) noexcept;
};

/// The DDS topic name of a ROS 2 topic relative to the namespace: topicName("hc",
/// "manikin/joint_states") = "rt/hc/manikin/joint_states"; an empty ns: "rt/<relative>".
std::string topicName(const std::string& ns, const std::string& relative);
/// Whether ns is a valid namespace for BridgeConfig::ns (empty is valid).
bool validNamespace(const std::string& ns) noexcept;

/// CLOCK_REALTIME now [ns] (ROS stamps); RT-safe (vDSO).
std::int64_t wallClockNs() noexcept;
/// CLOCK_MONOTONIC now [ns]; RT-safe.
std::int64_t monotonicNs() noexcept;

}  // namespace hc::dds
