// hc::dds::Bridge through a second participant created here with the plain C API:
// targets in, state out, a silent publisher detected, bad configurations refused,
// and the cycle-side calls allocation-free while the bridge thread works.
#include "hc/dds/bridge.hpp"

#include <dds/dds.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "alloc_guard.hpp"
#include "dds_test_env.hpp"
#include "geometry_msgs/msg/PoseStamped.h"
#include "geometry_msgs/msg/WrenchStamped.h"
#include "haptic_coupling/msg/LoopTelemetry.h"
#include "sensor_msgs/msg/JointState.h"

namespace {

using hc::dds::test::countingQos;
using hc::dds::test::loopbackDomain;
using hc::dds::test::waitFor;

hc::dds::BridgeConfig baseConfig(const char* ns) {
  hc::dds::BridgeConfig cfg;
  cfg.domain_id = loopbackDomain();
  cfg.ns = std::string("bridge_") + ns;
  cfg.points = {"hand_r", "hand_l"};
  cfg.manikin_joints = {"shoulder", "elbow", "wrist"};
  cfg.exo_joints = {"j1", "j2"};
  cfg.state_qos = {true, true, 64};
  cfg.target_qos = {true, true, 64};
  return cfg;
}

/// The test's side: a participant and endpoints of the plain C API.
struct Peer {
  dds_entity_t pp = 0;
  explicit Peer(std::uint32_t domain) { pp = dds_create_participant(domain, nullptr, nullptr); }
  ~Peer() {
    if (pp > 0) dds_delete(pp);
  }
  dds_entity_t reader(const dds_topic_descriptor_t* d, const std::string& name) const {
    const dds_entity_t t = dds_create_topic(pp, d, name.c_str(), nullptr, nullptr);
    dds_qos_t* q = countingQos();
    const dds_entity_t r = dds_create_reader(pp, t, q, nullptr);
    dds_delete_qos(q);
    return r;
  }
  dds_entity_t writer(const dds_topic_descriptor_t* d, const std::string& name) const {
    const dds_entity_t t = dds_create_topic(pp, d, name.c_str(), nullptr, nullptr);
    dds_qos_t* q = countingQos();
    const dds_entity_t w = dds_create_writer(pp, t, q, nullptr);
    dds_delete_qos(q);
    return w;
  }
};

void writePose(dds_entity_t w, std::int32_t sec, double x) {
  geometry_msgs_msg_dds__PoseStamped_ m{};
  m.header.stamp.sec = sec;
  m.header.stamp.nanosec = 500;
  m.header.frame_id = const_cast<char*>("world");
  m.pose.position = {x, 2.0 * x, -x};
  m.pose.orientation = {0.0, 0.0, 0.0, 1.0};
  ASSERT_EQ(dds_write(w, &m), DDS_RETCODE_OK);
}

TEST(DdsBridge, TopicNamesFollowRos2sMapping) {
  auto cfg = baseConfig("names");
  cfg.ns = "lab/rig1";
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_EQ((*b)->topicManikin(), "rt/lab/rig1/manikin/joint_states");
  EXPECT_EQ((*b)->topicExo(), "rt/lab/rig1/exo/joint_states");
  EXPECT_EQ((*b)->topicWrench(), "rt/lab/rig1/feedback/wrench");
  EXPECT_EQ((*b)->topicTelemetry(), "rt/lab/rig1/telemetry");
  EXPECT_EQ((*b)->topicTarget(1), "rt/lab/rig1/targets/hand_l");
  EXPECT_EQ((*b)->pointIndex("hand_l"), 1);
  EXPECT_EQ((*b)->pointIndex("foot"), -1);
  EXPECT_STREQ((*b)->pointName(0), "hand_r");
  EXPECT_EQ(hc::dds::topicName("", "telemetry"), "rt/telemetry");
  EXPECT_TRUE(hc::dds::validNamespace(""));
  EXPECT_FALSE(hc::dds::validNamespace("a//b"));
  EXPECT_FALSE(hc::dds::validNamespace("a/"));
  EXPECT_EQ((*b)->pointName(2), nullptr);
}

TEST(DdsBridge, TargetsFromAPlainParticipantReachPollTarget) {
  const auto cfg = baseConfig("targets");
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  Peer peer(cfg.domain_id);
  const dds_entity_t w_r =
      peer.writer(&geometry_msgs_msg_dds__PoseStamped__desc, (*b)->topicTarget(0));
  const dds_entity_t w_l =
      peer.writer(&geometry_msgs_msg_dds__PoseStamped__desc, (*b)->topicTarget(1));
  ASSERT_GT(w_r, 0);
  ASSERT_GT(w_l, 0);
  for (int i = 0; i < 5; ++i) writePose(w_r, 100 + i, 0.1 * i);
  writePose(w_l, 7, -4.0);

  std::vector<hc::dds::TargetSample> got;
  ASSERT_TRUE(waitFor([&] {
    hc::dds::TargetSample t;
    while ((*b)->pollTarget(t)) got.push_back(t);
    return got.size() >= 6;
  }));
  ASSERT_EQ(got.size(), 6u);
  std::vector<hc::dds::TargetSample> right;
  int left = 0;
  for (const auto& t : got) {
    if (t.point == 0) right.push_back(t);
    if (t.point == 1) {
      ++left;
      EXPECT_EQ(t.position[0], -4.0);
      EXPECT_EQ(t.stamp_ns, 7LL * 1'000'000'000 + 500);
    }
  }
  ASSERT_EQ(right.size(), 5u);
  EXPECT_EQ(left, 1);
  for (int i = 0; i < 5; ++i) {  // in order, values intact
    const auto& t = right[static_cast<std::size_t>(i)];
    EXPECT_EQ(t.stamp_ns, (100LL + i) * 1'000'000'000 + 500);
    EXPECT_EQ(t.position[0], 0.1 * i);
    EXPECT_EQ(t.position[1], 0.2 * i);
    EXPECT_EQ(t.position[2], -0.1 * i);
    EXPECT_EQ(t.orientation[3], 1.0);
    EXPECT_STREQ(t.frame_id.data(), "world");
    EXPECT_GT(t.received_ns, 0);
  }
  EXPECT_EQ((*b)->stats().targets_received, 6u);
  EXPECT_EQ((*b)->stats().targets_dropped, 0u);
}

TEST(DdsBridge, PublishStateReachesAPlainReaderWithNamesAndValues) {
  const auto cfg = baseConfig("state");
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  Peer peer(cfg.domain_id);
  const dds_entity_t r_man =
      peer.reader(&sensor_msgs_msg_dds__JointState__desc, (*b)->topicManikin());
  const dds_entity_t r_exo = peer.reader(&sensor_msgs_msg_dds__JointState__desc, (*b)->topicExo());
  const dds_entity_t r_wr =
      peer.reader(&geometry_msgs_msg_dds__WrenchStamped__desc, (*b)->topicWrench());
  const dds_entity_t r_tel =
      peer.reader(&haptic_coupling_msg_dds__LoopTelemetry__desc, (*b)->topicTelemetry());
  for (dds_entity_t r : {r_man, r_exo, r_wr, r_tel}) ASSERT_GT(r, 0);

  constexpr int kN = 4;
  for (int k = 0; k < kN; ++k) {
    hc::dds::StateSample s;
    s.stamp_ns = 5'000'000'000LL + k;
    s.has_manikin = s.has_exo = s.has_wrench = s.has_telemetry = true;
    for (std::size_t i = 0; i < 3; ++i) {
      s.manikin.position[i] = k + 0.1 * static_cast<double>(i);
      s.manikin.velocity[i] = -static_cast<double>(i);
      s.manikin.effort[i] = 100.0 + k;
    }
    s.exo.position[0] = 1.0 * k;
    s.exo.position[1] = -1.0 * k;
    s.hand_force = {1.0, 2.0, 3.0 + k};
    s.hand_torque = {-0.5, 0.0, 0.25};
    s.telemetry.cycles = 1000u + static_cast<unsigned>(k);
    s.telemetry.energy_device_j = -0.125;
    s.telemetry.safe_state = k == kN - 1;
    std::strcpy(s.telemetry.safe_reason.data(), k == kN - 1 ? "operator stop" : "");
    s.telemetry.refused[static_cast<std::size_t>(hc::dds::Refusal::kJump)] = 3;
    s.telemetry.refused[static_cast<std::size_t>(hc::dds::Refusal::kUnknownPoint)] = 9;
    ASSERT_TRUE((*b)->publishState(s));
  }

  auto takeAll = [](dds_entity_t r, auto onSample, int want) {
    int n = 0;
    const bool ok = waitFor([&] {
      void* samples[8] = {};
      dds_sample_info_t infos[8];
      const dds_return_t got = dds_take(r, samples, infos, 8, 8);
      for (int i = 0; i < got; ++i)
        if (infos[i].valid_data) onSample(samples[i], n++);
      if (got > 0) dds_return_loan(r, samples, got);
      return n >= want;
    });
    EXPECT_TRUE(ok);
    EXPECT_EQ(n, want);
  };
  takeAll(
      r_man,
      [](void* p, int k) {
        const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(p);
        EXPECT_EQ(m->header.stamp.sec, 5);
        EXPECT_EQ(m->header.stamp.nanosec, static_cast<std::uint32_t>(k));
        ASSERT_EQ(m->name._length, 3u);
        EXPECT_STREQ(m->name._buffer[0], "shoulder");
        EXPECT_STREQ(m->name._buffer[1], "elbow");
        EXPECT_STREQ(m->name._buffer[2], "wrist");
        ASSERT_EQ(m->position._length, 3u);
        ASSERT_EQ(m->velocity._length, 3u);
        ASSERT_EQ(m->effort._length, 3u);
        for (std::uint32_t i = 0; i < 3; ++i) {
          EXPECT_EQ(m->position._buffer[i], k + 0.1 * i);
          EXPECT_EQ(m->velocity._buffer[i], -static_cast<double>(i));
          EXPECT_EQ(m->effort._buffer[i], 100.0 + k);
        }
      },
      kN);
  takeAll(
      r_exo,
      [](void* p, int k) {
        const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(p);
        ASSERT_EQ(m->name._length, 2u);
        EXPECT_STREQ(m->name._buffer[1], "j2");
        EXPECT_EQ(m->position._buffer[1], -1.0 * k);
      },
      kN);
  takeAll(
      r_wr,
      [](void* p, int k) {
        const auto* m = static_cast<const geometry_msgs_msg_dds__WrenchStamped_*>(p);
        EXPECT_STREQ(m->header.frame_id, "hand");
        EXPECT_EQ(m->wrench.force.z, 3.0 + k);
        EXPECT_EQ(m->wrench.torque.x, -0.5);
      },
      kN);
  takeAll(
      r_tel,
      [](void* p, int k) {
        const auto* m = static_cast<const haptic_coupling_msg_dds__LoopTelemetry_*>(p);
        EXPECT_EQ(m->cycles, 1000u + static_cast<unsigned>(k));
        EXPECT_EQ(m->energy_device_j, -0.125);
        EXPECT_EQ(m->safe_state, k == kN - 1);
        EXPECT_STREQ(m->safe_reason, k == kN - 1 ? "operator stop" : "");
        EXPECT_EQ(m->refused_jump, 3u);
        EXPECT_EQ(m->refused_unknown, 9u);
        EXPECT_EQ(m->refused_rate, 0u);
      },
      kN);
  EXPECT_EQ((*b)->stats().state_published, static_cast<std::uint64_t>(kN));
  EXPECT_EQ((*b)->stats().write_errors, 0u);
}

TEST(DdsBridge, ASilentPublisherMakesItsPointStaleAndCountsATimeout) {
  auto cfg = baseConfig("liveness");
  cfg.target_timeout_ns = 100'000'000;  // [ns] 100 ms
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  Peer peer(cfg.domain_id);
  const dds_entity_t w =
      peer.writer(&geometry_msgs_msg_dds__PoseStamped__desc, (*b)->topicTarget(0));
  ASSERT_GT(w, 0);

  hc::dds::TargetLiveness live;
  // never heard of: both stale, no timeout counted
  ASSERT_TRUE(waitFor([&] { return (*b)->pollLiveness(live); }));
  EXPECT_EQ(live.points, 2u);
  EXPECT_EQ(live.stale_mask, 0x3u);
  EXPECT_EQ(live.timeouts, 0u);

  // publishing every 10 ms (10x inside the timeout): point 0 is fresh
  std::atomic<bool> run{true};
  std::thread pub([&] {
    for (int i = 0; run.load(); ++i) {
      writePose(w, i, 0.0);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  const bool fresh = waitFor([&] {
    (*b)->pollLiveness(live);
    return (live.stale_mask & 1u) == 0;
  });
  // fresh for a while: 300 ms of polls never see point 0 stale
  bool stayed_fresh = fresh;
  for (int i = 0; i < 30 && stayed_fresh; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    (*b)->pollLiveness(live);
    stayed_fresh = (live.stale_mask & 1u) == 0;
  }
  run = false;
  pub.join();
  EXPECT_TRUE(fresh);
  EXPECT_TRUE(stayed_fresh);
  EXPECT_EQ(live.timeouts, 0u);
  EXPECT_NE(live.stale_mask & 2u, 0u);  // point 1 still never heard of
  EXPECT_GT(live.received[0], 0u);

  // silent: stale after the timeout, one timeout counted
  EXPECT_TRUE(waitFor([&] {
    (*b)->pollLiveness(live);
    return (live.stale_mask & 1u) != 0;
  }));
  EXPECT_EQ(live.timeouts, 1u);
  EXPECT_GT(live.checked_ns - live.last_received_ns[0], cfg.target_timeout_ns);
  hc::dds::TargetSample t;
  while ((*b)->pollTarget(t)) {
  }
}

TEST(DdsBridge, BadConfigurationsAreRefusedWithAMessage) {
  auto expectRefused = [](hc::dds::BridgeConfig c, const char* what) {
    auto b = hc::dds::Bridge::create(c);
    ASSERT_FALSE(b) << what;
    EXPECT_NE(b.error().message.find(what), std::string::npos) << b.error().message;
  };
  auto c = baseConfig("bad");
  c.points.assign(hc::dds::kMaxPoints + 1, "p");
  for (std::size_t i = 0; i < c.points.size(); ++i) c.points[i] += std::to_string(i);
  expectRefused(c, "kMaxPoints");
  c = baseConfig("bad");
  c.points = {"hand", "hand"};
  expectRefused(c, "twice");
  c = baseConfig("bad");
  c.points = {"ha nd"};
  expectRefused(c, "point name");
  c = baseConfig("bad");
  c.ns = "/abs";
  expectRefused(c, "namespace");
  c = baseConfig("bad");
  c.manikin_joints.assign(hc::dds::kMaxJoints + 1, "j");
  expectRefused(c, "kMaxJoints");
  c = baseConfig("bad");
  c.domain_id = 233;
  expectRefused(c, "domain_id");
  c = baseConfig("bad");
  c.state_qos.depth = 0;
  expectRefused(c, "depth");
  // the baseline: the same configuration with the fields intact is accepted
  auto ok = hc::dds::Bridge::create(baseConfig("bad"));
  EXPECT_TRUE(ok);
}

dds_qos_t* ros2Qos(bool reliable) {  // ROS 2's default profile, or its sensor-data one
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_MSECS(100));
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, reliable ? 10 : 5);
  return q;
}

// The default QoS against ROS 2's: a default-profile reader gets the state, and the
// target readers match both a default-profile (reliable) and a sensor-data
// (best-effort) publisher. Baseline: a RELIABLE reader, ROS 2's default for a
// subscription, would not match the sensor-data publisher (incompatible QoS seen).
TEST(DdsBridge, DefaultQosInteroperatesWithRos2Profiles) {
  auto cfg = baseConfig("default_qos");
  cfg.state_qos = hc::dds::QosConfig{};
  cfg.target_qos = hc::dds::BridgeConfig{}.target_qos;
  ASSERT_FALSE(cfg.target_qos.reliable);
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  Peer peer(cfg.domain_id);
  auto endpoint = [&](const std::string& name, bool reliable, bool writer) {
    const dds_entity_t t = dds_create_topic(peer.pp, &geometry_msgs_msg_dds__PoseStamped__desc,
                                            name.c_str(), nullptr, nullptr);
    dds_qos_t* q = ros2Qos(reliable);
    const dds_entity_t e = writer ? dds_create_writer(peer.pp, t, q, nullptr)
                                  : dds_create_reader(peer.pp, t, q, nullptr);
    dds_delete_qos(q);
    return e;
  };
  const dds_entity_t w_default = endpoint((*b)->topicTarget(0), true, true);
  const dds_entity_t w_sensor = endpoint((*b)->topicTarget(1), false, true);
  const dds_entity_t r_reliable = endpoint((*b)->topicTarget(1), true, false);  // baseline
  const dds_entity_t t_js = dds_create_topic(peer.pp, &sensor_msgs_msg_dds__JointState__desc,
                                             (*b)->topicManikin().c_str(), nullptr, nullptr);
  dds_qos_t* q = ros2Qos(true);
  const dds_entity_t r_state = dds_create_reader(peer.pp, t_js, q, nullptr);
  dds_delete_qos(q);
  for (dds_entity_t e : {w_default, w_sensor, r_reliable, r_state}) ASSERT_GT(e, 0);

  // VOLATILE everywhere: keep sending until each side has seen something
  bool got_point[2] = {false, false}, got_state = false;
  hc::dds::StateSample s;
  s.has_manikin = true;
  s.manikin.position[2] = 0.75;
  const bool all = waitFor([&] {
    writePose(w_default, 1, 1.0);
    writePose(w_sensor, 2, 2.0);
    (void)(*b)->publishState(s);
    hc::dds::TargetSample t;
    while ((*b)->pollTarget(t)) {
      if (t.point < 2) got_point[t.point] = true;
      EXPECT_EQ(t.position[0], t.point == 0 ? 1.0 : 2.0);
    }
    void* samples[4] = {};
    dds_sample_info_t infos[4];
    const dds_return_t n = dds_take(r_state, samples, infos, 4, 4);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(samples[i]);
      got_state = m->name._length == 3 && m->position._buffer[2] == 0.75;
    }
    if (n > 0) dds_return_loan(r_state, samples, n);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return got_point[0] && got_point[1] && got_state;
  });
  EXPECT_TRUE(all) << got_point[0] << got_point[1] << got_state;
  dds_requested_incompatible_qos_status_t inc{};
  EXPECT_TRUE(waitFor([&] {
    dds_get_requested_incompatible_qos_status(r_reliable, &inc);
    return inc.total_count > 0;
  }));
  EXPECT_EQ(inc.last_policy_id, DDS_RELIABILITY_QOS_POLICY_ID);
}

// cyclone_config reaches Cyclone: a malformed one is refused with Cyclone's verdict,
// a valid one (loopback, a tag of its own) gives a working bridge, and a domain the
// process already has is refused with the reason.
TEST(DdsBridge, AnExplicitCycloneConfigIsUsed) {
  auto cfg = baseConfig("explicit_config");
  cfg.domain_id = (loopbackDomain() + 1) % 233;  // a domain no other test here creates
  cfg.cyclone_config = "<CycloneDDS><Domain><General><NoSuchElement>1</NoSuchElement>";
  auto bad = hc::dds::Bridge::create(cfg);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("dds_create_domain"), std::string::npos)
      << bad.error().message;

  cfg.cyclone_config =
      "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/>"
      "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
      "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>100"
      "</MaxAutoParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers>"
      "<Tag>hc_dds_explicit_" +
      std::to_string(getpid()) + "</Tag></Discovery></Domain></CycloneDDS>";
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  auto again = hc::dds::Bridge::create(cfg);  // the domain exists now
  ASSERT_FALSE(again);
  EXPECT_NE(again.error().message.find("already exists"), std::string::npos)
      << again.error().message;

  Peer peer(cfg.domain_id);  // joins the bridge's domain (same process)
  const dds_entity_t w =
      peer.writer(&geometry_msgs_msg_dds__PoseStamped__desc, (*b)->topicTarget(0));
  ASSERT_GT(w, 0);
  writePose(w, 3, 1.0);
  hc::dds::TargetSample t;
  ASSERT_TRUE(waitFor([&] { return (*b)->pollTarget(t); }));
  EXPECT_EQ(t.position[0], 1.0);
}

// The cycle-side calls allocate nothing, while the bridge thread takes targets and
// writes states (dds_write allocates, on its own thread: the guard is per thread).
TEST(DdsBridge, CycleSideCallsDoNotAllocateWhileTheBridgeWorks) {
  const auto cfg = baseConfig("alloc");
  auto b = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(b) << b.error().message;
  Peer peer(cfg.domain_id);
  const dds_entity_t w =
      peer.writer(&geometry_msgs_msg_dds__PoseStamped__desc, (*b)->topicTarget(0));
  const dds_entity_t r = peer.reader(&sensor_msgs_msg_dds__JointState__desc, (*b)->topicManikin());
  ASSERT_GT(w, 0);
  ASSERT_GT(r, 0);
  std::atomic<bool> run{true};
  std::thread pub([&] {
    for (int i = 0; run.load(); ++i) {
      writePose(w, i, 0.001 * i);
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  });

  hc::dds::StateSample s;
  s.has_manikin = s.has_exo = s.has_wrench = s.has_telemetry = true;
  hc::dds::TargetSample t;
  hc::dds::TargetLiveness live;
  std::uint64_t targets = 0, published = 0;
  hc::test::AllocCounts counts;
  {
    hc::test::AllocGuard guard;
    for (int k = 0; k < 2000; ++k) {  // ~1 kHz for 2 s
      s.stamp_ns = hc::dds::wallClockNs();
      s.manikin.position[0] = k;
      published += (*b)->publishState(s) ? 1 : 0;
      while ((*b)->pollTarget(t)) ++targets;
      (*b)->pollLiveness(live);
      (void)(*b)->stats();
      timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
    }
    counts = guard.counts();
  }
  run = false;
  pub.join();
  EXPECT_EQ(counts.allocations(), 0u);
  EXPECT_EQ(counts.free + counts.deletes, 0u);
  // and the bridge did work meanwhile (the guard saw a busy bridge, not an idle one)
  EXPECT_GT(targets, 100u);
  EXPECT_GT(published, 1000u);
  EXPECT_TRUE(waitFor([&] { return (*b)->stats().state_published >= published; }));
}

// The guard's baseline: the same kind of call the bridge thread makes, dds_write,
// allocates on the calling thread, so the guard above would catch a cycle that wrote.
TEST(DdsBridge, DdsWriteOnTheCallingThreadAllocatesBaseline) {
  Peer peer(loopbackDomain());
  const dds_entity_t w =
      peer.writer(&geometry_msgs_msg_dds__PoseStamped__desc, "rt/bridge_alloc_base/x");
  ASSERT_GT(w, 0);
  std::uint64_t allocs = 0;
  {
    hc::test::AllocGuard guard;
    for (int i = 0; i < 10; ++i) writePose(w, i, 1.0);
    allocs = guard.allocations();
  }
  EXPECT_GT(allocs, 0u);
}

}  // namespace
