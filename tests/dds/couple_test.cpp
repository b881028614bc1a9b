// The coupling loop over DDS (issue 14): a CouplingLoop on the simulated exo4 and
// the humanoid, its network targets from an hc::dds::Bridge, its state published
// after each cycle; the test's side is a separate participant of the plain C API
// with the generated ROS 2 types only (what a ROS 2 node sees). Loopback-only
// (dds_test_env.hpp), a namespace per test.
#include <dds/dds.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "alloc_guard.hpp"
#include "dds_test_env.hpp"
#include "geometry_msgs/msg/PoseStamped.h"
#include "haptic_coupling/msg/LoopTelemetry.h"
#include "hc/coupling/dds_link.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"
#include "sensor_msgs/msg/JointState.h"

namespace hc::coupling {
namespace {

using dds::test::countingQos;
using dds::test::loopbackDomain;
using dds::test::waitFor;

hal::DeviceConfig simExo4() {  // as tests/coupling/loop_test.cpp (apps/devices/sim-exo4.yaml)
  hal::DeviceConfig d;
  d.name = "sim-exo4";
  d.urdf = "exo4";
  d.buses.push_back({.name = "arm", .interface = "virtual", .bitrate = 0});
  const char* names[4] = {"exo_shoulder_abduction", "exo_shoulder_flexion", "exo_shoulder_rotation",
                          "exo_elbow"};
  for (int i = 0; i < 4; ++i) {
    hal::DeviceJointConfig j;
    j.joint = names[i];
    j.bus = "arm";
    j.node_id = static_cast<std::uint8_t>(i + 1);
    j.gear_ratio = 100;
    j.encoder_counts_per_rev = 4096;
    j.torque_limit_nm = 8;
    d.joints.push_back(j);
    hal::SimulatedJointConfig s;
    s.joint = names[i];
    s.inertia_kg_m2 = i == 3 ? 0.05 : 0.15;
    s.offset_rad = 0.3;
    s.amplitude_rad = 0.2;
    s.frequency_hz = 0.2;
    d.simulation.push_back(s);
  }
  return d;
}

struct Peer {  // the ROS 2 side: plain C API, generated types
  dds_entity_t pp = 0;
  explicit Peer(std::uint32_t domain) { pp = dds_create_participant(domain, nullptr, nullptr); }
  ~Peer() {
    if (pp > 0) dds_delete(pp);
  }
  dds_entity_t reader(const dds_topic_descriptor_t* d, const std::string& name) const {
    const dds_entity_t t = dds_create_topic(pp, d, name.c_str(), nullptr, nullptr);
    dds_qos_t* q = countingQos(4);
    const dds_entity_t r = dds_create_reader(pp, t, q, nullptr);
    dds_delete_qos(q);
    return r;
  }
  dds_entity_t writer(const dds_topic_descriptor_t* d, const std::string& name) const {
    const dds_entity_t t = dds_create_topic(pp, d, name.c_str(), nullptr, nullptr);
    dds_qos_t* q = countingQos(64);
    const dds_entity_t w = dds_create_writer(pp, t, q, nullptr);
    dds_delete_qos(q);
    return w;
  }
};

/// The latest sample of a reader (taken), false if none.
template <class Msg>
bool takeLatest(dds_entity_t r, Msg& out) {
  bool got = false;
  for (;;) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    const dds_return_t n = dds_take(r, samples, info, 1, 1);
    if (n <= 0) break;
    if (info[0].valid_data) {
      out = *static_cast<Msg*>(samples[0]);  // shallow: strings/sequences are the loan's
      got = true;
    }
    dds_return_loan(r, samples, n);
  }
  return got;
}

struct Telem {  // the telemetry's counters, copied out of a sample
  std::uint64_t cycles = 0, overruns = 0, nonfinite = 0, rotation = 0, workspace = 0, jump = 0,
                rate = 0, stale = 0, unknown = 0, timeouts = 0;
  bool safe = true;
  std::uint32_t fault_bits = ~0u;
};
bool takeTelemetry(dds_entity_t r, Telem& t) {
  bool got = false;
  for (;;) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    const dds_return_t n = dds_take(r, samples, info, 1, 1);
    if (n <= 0) break;
    if (info[0].valid_data) {
      const auto* m = static_cast<const haptic_coupling_msg_dds__LoopTelemetry_*>(samples[0]);
      t = {m->cycles,           m->overruns,          m->refused_non_finite,
           m->refused_rotation, m->refused_workspace, m->refused_jump,
           m->refused_rate,     m->refused_stale,     m->refused_unknown,
           m->target_timeouts,  m->safe_state,        m->fault_bits};
      got = true;
    }
    dds_return_loan(r, samples, n);
  }
  return got;
}

struct Pose {
  sim::Vec3 p = sim::Vec3::Zero();
  std::array<double, 4> q{0.0, 0.0, 0.0, 1.0};
};
/// A target's pose as a PoseStamped carries it (x, y, z, w).
Pose poseOf(const control::Target& t) {
  const sim::Quat q(t.pose.R);
  return {t.pose.p, {q.x(), q.y(), q.z(), q.w()}};
}

/// The loop, the bridge and the peer.
struct DdsRig {
  std::int64_t t = 1'000'000'000;  // the loop's virtual clock [ns]
  sim::Model human, exo_model;
  std::unique_ptr<sim::DynamicsModel> dyn;
  std::unique_ptr<hal::SimulatedExo> sx;
  std::unique_ptr<dds::Bridge> bridge;
  std::unique_ptr<BridgeTargetSource> source;
  std::unique_ptr<CouplingLoop> loop;
  std::unique_ptr<DdsStatePublisher> pub;
  std::unique_ptr<Peer> peer;
  dds_entity_t w_hand = 0, w_ghost = 0, r_joints = 0, r_telemetry = 0;
  bool ok = false;

  /// gate: the hand point "r_hand"'s limits; the bridge also has a "ghost" point
  /// the gate does not know (an unknown point over the wire).
  DdsRig(const std::string& ns, const TargetPointLimits& hand, double liveness_s = 0.2) {
    human = sim::loadHumanoid().value();
    exo_model = sim::loadExo4().value();
    dyn = std::make_unique<sim::DynamicsModel>(sim::DynamicsModel::create(human, {}).value());
    hal::SimulatedExoOptions so;
    so.now = [this] { return t; };
    so.advance = [this](std::int64_t dt) { t += dt; };
    so.enable = true;
    auto x = hal::SimulatedExo::create(simExo4(), so);
    if (!x) {
      ADD_FAILURE() << x.error().message;
      return;
    }
    sx = std::move(*x);
    CouplingConfig lc;
    lc.clock = {[](void* u) noexcept { return *static_cast<std::int64_t*>(u); }, nullptr, &t};
    NetworkTargetsConfig& nt = lc.network_targets;
    nt.gate.points = {hand};
    nt.gate.liveness_timeout_s = liveness_s;
    nt.hand_from_network = true;

    dds::BridgeConfig bc;
    bc.domain_id = loopbackDomain();
    bc.ns = "couple_" + ns;
    fillBridgeConfig(bc, human, *sx, &nt.gate);
    bc.points.push_back("ghost");
    bc.state_qos = {true, true, 4};
    bc.target_qos = {true, true, 64};
    bc.target_timeout_ns = 0;  // the gate judges liveness
    auto b = dds::Bridge::create(bc);
    if (!b) {
      ADD_FAILURE() << b.error().message;
      return;
    }
    bridge = std::move(*b);
    source = std::make_unique<BridgeTargetSource>(*bridge);
    nt.source = source.get();

    control::ControllerConfig cc;
    cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
    cc.points.push_back(
        control::ControlPointConfig::diagonal("pelvis", "pelvis", 3000, 300, 300, 30));
    sim::ConfigVector q = human.neutral();
    q[human.idx_q[*human.findJoint("r_elbow")]] = 1.0;
    auto l = CouplingLoop::create(human, *dyn, cc, q, exo_model, *sx, lc);
    if (!l) {
      ADD_FAILURE() << l.error().message;
      return;
    }
    loop = std::move(*l);
    auto p = DdsStatePublisher::create(*bridge, human, *sx);
    if (!p) {
      ADD_FAILURE() << p.error().message;
      return;
    }
    pub = std::move(*p);

    peer = std::make_unique<Peer>(bc.domain_id);
    w_hand = peer->writer(&geometry_msgs_msg_dds__PoseStamped__desc, bridge->topicTarget(0));
    w_ghost = peer->writer(&geometry_msgs_msg_dds__PoseStamped__desc, bridge->topicTarget(1));
    r_joints = peer->reader(&sensor_msgs_msg_dds__JointState__desc, bridge->topicManikin());
    r_telemetry =
        peer->reader(&haptic_coupling_msg_dds__LoopTelemetry__desc, bridge->topicTelemetry());
    const auto matched = [](dds_entity_t w) {
      dds_publication_matched_status_t st{};
      return dds_get_publication_matched_status(w, &st) == DDS_RETCODE_OK && st.current_count > 0;
    };
    ok = waitFor([&] { return matched(w_hand) && matched(w_ghost); });
    EXPECT_TRUE(ok) << "the peer's target writers never matched the bridge";
  }

  ~DdsRig() {
    loop.reset();
    pub.reset();
    source.reset();
    peer.reset();
    bridge.reset();
  }

  /// One loop cycle (1 ms of virtual time), then the state out.
  void cycle() {
    t += 1'000'000;
    (void)loop->cycle(t);
    sx->poll(t);
    pub->publish(*loop);
  }

  /// Writes a PoseStamped (stamp: CLOCK_REALTIME + offset) and waits until the
  /// bridge has taken it, then runs a cycle: the loop sees it in that cycle.
  void send(dds_entity_t w, const Pose& pose, std::int64_t stamp_offset_ns = 0) {
    const std::uint64_t before = bridge->stats().targets_received;
    const std::int64_t stamp = realtimeNowNs() + stamp_offset_ns;
    geometry_msgs_msg_dds__PoseStamped_ m{};
    m.header.stamp.sec = static_cast<std::int32_t>(stamp / 1'000'000'000);
    m.header.stamp.nanosec = static_cast<std::uint32_t>(stamp % 1'000'000'000);
    m.header.frame_id = const_cast<char*>("world");
    m.pose.position = {pose.p.x(), pose.p.y(), pose.p.z()};
    m.pose.orientation = {pose.q[0], pose.q[1], pose.q[2], pose.q[3]};
    ASSERT_EQ(dds_write(w, &m), DDS_RETCODE_OK);
    ASSERT_TRUE(waitFor([&] { return bridge->stats().targets_received > before; }))
        << "the bridge never received the target";
    cycle();
  }

  sim::Vec3 hand() const {  // the manikin's hand (at the last world step's start) [m]
    return sim::framePlacement(human, loop->controller().kin,
                               loop->controllerModel().frame(loop->networkPoint(0)))
        .p;
  }
  /// Publishes the last cycle's state again until the bridge's ring takes it (a
  /// burst of cycles can fill it: a publish is then dropped, counted).
  void flush() {
    EXPECT_TRUE(waitFor([&] { return pub->publish(*loop); }));
  }
  Telem telemetry() {  // the latest telemetry received over DDS, after the last cycle
    flush();
    Telem tm;
    const std::uint64_t want = loop->state().cycles;
    EXPECT_TRUE(waitFor([&] {
      Telem x;
      if (takeTelemetry(r_telemetry, x)) tm = x;
      return tm.cycles == want;
    })) << "no telemetry of the last cycle";
    return tm;
  }
};

TargetPointLimits handLimits() {
  TargetPointLimits h;
  h.name = "r_hand";
  h.workspace_min_m = sim::Vec3::Constant(-2.0);
  h.workspace_max_m = sim::Vec3::Constant(2.0);
  h.rate_hz = 100'000.0;  // the test sends as fast as the bridge takes them
  h.rate_burst = 64.0;
  return h;
}

// The done criterion: a participant with the ROS 2 types only receives the
// manikin's JointState and its PoseStamped targets move the manikin's hand.
TEST(DdsCouple, Ros2TargetsMoveTheManikinsHandAndItsJointStatesArrive) {
  DdsRig rig("move", handLimits());
  ASSERT_TRUE(rig.ok);
  for (int k = 0; k < 5; ++k) rig.cycle();
  const sim::Vec3 start = rig.loop->state().hand_target.pose.p;
  const sim::Vec3 h0 = rig.hand();
  const sim::Vec3 goal = start + sim::Vec3(0.05, -0.04, 0.06);  // 8.8 cm away
  Pose pose = poseOf(rig.loop->state().hand_target);            // its orientation kept
  const int steps = 100;  // 0.9 mm per sample: within the gate's and the controller's jump bounds
  for (int k = 1; k <= steps; ++k) {
    pose.p = start + (goal - start) * (static_cast<double>(k) / steps);
    rig.send(rig.w_hand, pose);
    ASSERT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  }
  for (int k = 0; k < 1500; ++k) rig.cycle();  // 1.5 s to settle (the exo keeps moving)
  ASSERT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  const TargetGate& gate = *rig.loop->targetGate();
  EXPECT_EQ(gate.total().accepted(), static_cast<std::uint64_t>(steps));
  EXPECT_EQ(gate.total().refused(), 0u);
  EXPECT_EQ(rig.loop->state().net_setter_refused, 0u);
  EXPECT_LT((rig.loop->state().hand_target.pose.p - goal).norm(), 1e-9);
  const sim::Vec3 h1 = rig.hand();
  const double before = (h0 - goal).norm(), after = (h1 - goal).norm();
  EXPECT_LT(after, 0.3 * before) << "the hand did not follow: " << before << " m -> " << after;
  EXPECT_GT((h1 - h0).norm(), 0.05);
  // the baseline: without network targets the hand would have stayed at its start target;
  // the held point (pelvis) kept its start target
  EXPECT_TRUE(rig.loop->controller().has_target[rig.loop->networkPoint(0)]);

  // the manikin's JointState, as a ROS 2 node reads it: names and the loop's positions
  rig.flush();
  ASSERT_TRUE(waitFor([&] {
    sensor_msgs_msg_dds__JointState_ js{};
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    bool match = false;
    while (dds_take(rig.r_joints, samples, info, 1, 1) > 0) {
      const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(samples[0]);
      if (info[0].valid_data) {
        js = *m;
        const auto& names = rig.bridge->config().manikin_joints;
        match = js.name._length == names.size() && js.position._length == names.size();
        for (std::size_t i = 0; match && i < names.size(); ++i) {
          const auto j = rig.human.findJoint(names[i]);
          match = std::strcmp(js.name._buffer[i], names[i].c_str()) == 0 &&
                  js.position._buffer[i] == rig.loop->manikinConfiguration()[rig.human.idx_q[*j]];
        }
      }
      dds_return_loan(rig.r_joints, samples, 1);
    }
    return match;
  })) << "no JointState with the loop's last configuration arrived";
  const Telem tm = rig.telemetry();
  EXPECT_FALSE(tm.safe);
  EXPECT_EQ(tm.fault_bits, 0u);
}

// Every class of bad input over DDS is refused, counted in the telemetry the
// peer receives, and disturbs nothing: no fault, the target unchanged.
TEST(DdsCouple, EveryBadTargetClassIsRefusedCountedAndHarmless) {
  TargetPointLimits h = handLimits();
  h.rate_hz = 1.0;  // one token a second: the second good sample is over the rate
  h.rate_burst = 1.0;
  h.workspace_min_m = sim::Vec3::Constant(-1.5);
  h.workspace_max_m = sim::Vec3::Constant(1.5);
  DdsRig rig("bad", h, /*liveness_s=*/10.0);
  ASSERT_TRUE(rig.ok);
  for (int k = 0; k < 5; ++k) rig.cycle();
  Pose good = poseOf(rig.loop->state().hand_target);
  rig.send(rig.w_hand, good);
  ASSERT_EQ(rig.loop->targetGate()->total().accepted(), 1u);
  const control::Target held = rig.loop->controller().target[rig.loop->networkPoint(0)];

  const double nan = std::numeric_limits<double>::quiet_NaN();
  Pose p = good;
  rig.send(rig.w_hand, p);  // rate: a fine sample, but no token left
  p.p.x() = nan;
  rig.send(rig.w_hand, p);  // non-finite
  p = good;
  p.q = {0.0, 0.0, 0.0, 2.0};
  rig.send(rig.w_hand, p);  // quaternion
  p = good;
  p.p.z() = 5.0;
  rig.send(rig.w_hand, p);  // workspace
  p = good;
  p.p.x() += 0.5;
  rig.send(rig.w_hand, p);                     // jump: 0.5 m within milliseconds
  rig.send(rig.w_hand, good, -1'000'000'000);  // stale: 1 s old
  rig.send(rig.w_hand, good, +1'000'000'000);  // future: 1 s ahead
  rig.send(rig.w_ghost, good);                 // a topic whose point the gate does not know
  for (int k = 0; k < 20; ++k) rig.cycle();

  const Telem tm = rig.telemetry();
  EXPECT_EQ(tm.rate, 1u);
  EXPECT_EQ(tm.nonfinite, 1u);
  EXPECT_EQ(tm.rotation, 1u);
  EXPECT_EQ(tm.workspace, 1u);
  EXPECT_EQ(tm.jump, 1u);
  EXPECT_EQ(tm.stale, 2u);  // stale and future share the message's field
  EXPECT_EQ(tm.unknown, 1u);
  EXPECT_FALSE(tm.safe);
  EXPECT_EQ(tm.fault_bits, 0u);
  EXPECT_EQ(tm.overruns, 0u);
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  const TargetGate& gate = *rig.loop->targetGate();
  EXPECT_EQ(gate.total().of(TargetVerdict::kRefusedStale), 1u);
  EXPECT_EQ(gate.total().of(TargetVerdict::kRefusedFuture), 1u);
  EXPECT_EQ(gate.total().accepted(), 1u);
  const control::Target& now = rig.loop->controller().target[rig.loop->networkPoint(0)];
  EXPECT_EQ(now.pose.p, held.pose.p);
  EXPECT_EQ(now.pose.R, held.pose.R);
  EXPECT_EQ(rig.loop->state().hand_target.pose.p, good.p);
}

// A publisher that stops: the point holds its last target (kHold) or lets go
// (kRelease), and the timeout reaches the peer's telemetry.
TEST(DdsCouple, ASilentPublisherHoldsOrReleasesAndIsReported) {
  for (const TargetFallback fb : {TargetFallback::kHold, TargetFallback::kRelease}) {
    TargetPointLimits h = handLimits();
    h.fallback = fb;
    DdsRig rig(fb == TargetFallback::kHold ? "hold" : "release", h, /*liveness_s=*/0.05);
    ASSERT_TRUE(rig.ok);
    for (int k = 0; k < 5; ++k) rig.cycle();
    Pose good = poseOf(rig.loop->state().hand_target);
    good.p += sim::Vec3(0.002, 0.0, 0.0);
    rig.send(rig.w_hand, good);
    const std::size_t cp = rig.loop->networkPoint(0);
    ASSERT_TRUE(rig.loop->controller().has_target[cp]);
    for (int k = 0; k < 10; ++k) rig.cycle();  // live: nothing happens
    EXPECT_EQ(rig.loop->targetGate()->total().timeouts, 0u);
    std::this_thread::sleep_for(std::chrono::milliseconds(120));  // > 0.05 s of gate time
    for (int k = 0; k < 10; ++k) rig.cycle();
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    EXPECT_EQ(rig.loop->targetGate()->total().timeouts, 1u);
    EXPECT_EQ(rig.loop->state().net_silent_mask, 1u);
    if (fb == TargetFallback::kHold) {
      EXPECT_TRUE(rig.loop->controller().has_target[cp]);
      EXPECT_EQ(rig.loop->controller().target[cp].pose.p, good.p);
      EXPECT_EQ(rig.loop->state().net_released, 0u);
    } else {
      EXPECT_FALSE(rig.loop->controller().has_target[cp]);
      EXPECT_EQ(rig.loop->state().net_released, 1u);
    }
    const Telem tm = rig.telemetry();
    EXPECT_EQ(tm.timeouts, 1u);
    // it comes back with its next sample
    good.p.x() += 0.001;
    rig.send(rig.w_hand, good);
    rig.cycle();
    EXPECT_EQ(rig.loop->state().net_silent_mask, 0u);
    EXPECT_TRUE(rig.loop->controller().has_target[cp]);
  }
}

// The cycle stays allocation-free with the bridge publishing and targets arriving:
// the loop's cycle, its network targets and the state publish under AllocGuard.
TEST(DdsCouple, TheCycleDoesNotAllocateWithTheBridge) {
  DdsRig rig("alloc", handLimits());
  ASSERT_TRUE(rig.ok);
  for (int k = 0; k < 5; ++k) rig.cycle();
  Pose pose = poseOf(rig.loop->state().hand_target);
  const sim::Vec3 start = pose.p;
  std::uint64_t allocs = 0;
  for (int k = 1; k <= 50; ++k) {
    pose.p = start + sim::Vec3(0.0005 * k, 0.0, 0.0);
    const std::uint64_t before = rig.bridge->stats().targets_received;
    const std::int64_t stamp = realtimeNowNs();
    geometry_msgs_msg_dds__PoseStamped_ m{};
    m.header.stamp.sec = static_cast<std::int32_t>(stamp / 1'000'000'000);
    m.header.stamp.nanosec = static_cast<std::uint32_t>(stamp % 1'000'000'000);
    m.header.frame_id = const_cast<char*>("world");
    m.pose.position = {pose.p.x(), pose.p.y(), pose.p.z()};
    m.pose.orientation = {pose.q[0], pose.q[1], pose.q[2], pose.q[3]};
    ASSERT_EQ(dds_write(rig.w_hand, &m), DDS_RETCODE_OK);
    ASSERT_TRUE(waitFor([&] { return rig.bridge->stats().targets_received > before; }));
    rig.t += 1'000'000;
    {
      const test::AllocGuard g;
      (void)rig.loop->cycle(rig.t);
      rig.pub->publish(*rig.loop);
      allocs += g.allocations();
    }
    rig.sx->poll(rig.t);
  }
  EXPECT_EQ(rig.loop->targetGate()->total().accepted(), 50u);
  EXPECT_EQ(rig.loop->state().net_setter_refused, 0u);
  EXPECT_GT(rig.bridge->stats().state_published, 0u);
  EXPECT_EQ(allocs, 0u);
}

}  // namespace
}  // namespace hc::coupling
