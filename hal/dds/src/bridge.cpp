// hc::dds::Bridge: the bridge thread, the conversions to and from the idlc C types,
// and the cycle side's ring operations. See hc/dds/bridge.hpp.
#include "hc/dds/bridge.hpp"

#include <dds/dds.h>
#include <sched.h>
#include <sys/syscall.h>
#include <sys/sysinfo.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <ctime>
#include <mutex>

#include "geometry_msgs/msg/PoseStamped.h"
#include "geometry_msgs/msg/WrenchStamped.h"
#include "haptic_coupling/msg/LoopTelemetry.h"
#include "sensor_msgs/msg/JointState.h"

namespace hc::dds {

std::int64_t wallClockNs() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::int64_t monotonicNs() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

namespace {

bool validName(const std::string& s, bool allow_slash) noexcept {
  if (s.empty()) return false;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || (allow_slash && c == '/');
    if (!ok) return false;
  }
  if (allow_slash && (s.front() == '/' || s.back() == '/' || s.find("//") != std::string::npos))
    return false;
  return true;
}

void toRosTime(std::int64_t ns, builtin_interfaces_msg_dds__Time_& t) noexcept {
  std::int64_t sec = ns / 1'000'000'000;
  std::int64_t rem = ns % 1'000'000'000;
  if (rem < 0) {
    rem += 1'000'000'000;
    --sec;
  }
  t.sec = static_cast<std::int32_t>(sec);
  t.nanosec = static_cast<std::uint32_t>(rem);
}

dds_qos_t* makeQos(const QosConfig& q) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, q.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_MSECS(100));
  dds_qset_durability(qos,
                      q.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
  return qos;
}

std::string ddsError(const char* what, dds_return_t rc) {
  return std::string("hc::dds::Bridge: ") + what + ": " + dds_strretcode(rc);
}

}  // namespace

std::string topicName(const std::string& ns, const std::string& relative) {
  return ns.empty() ? "rt/" + relative : "rt/" + ns + "/" + relative;
}

bool validNamespace(const std::string& ns) noexcept { return ns.empty() || validName(ns, true); }

struct Bridge::Impl {
  // setup handshake with create()
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  std::string error;

  dds_entity_t domain = 0;  // only with cfg.cyclone_config
  dds_entity_t participant = 0;
  dds_entity_t waitset = 0;
  dds_entity_t wake = 0;  // guard condition: the destructor's stop request
  dds_entity_t w_manikin = 0, w_exo = 0, w_wrench = 0, w_telemetry = 0;
  std::vector<dds_entity_t> readers;  // per point

  std::vector<char*> manikin_names, exo_names;  // into the Bridge's cfg_ strings
  StateSample s{};                              // the sample being written
  TargetLiveness live{};
  std::vector<bool> fresh;  // per point, for the timeout transitions

  std::string setup(Bridge& b);
  void teardown() noexcept;
  void writeState(Bridge& b);
  void takeTargets(Bridge& b);
  void evaluateLiveness(Bridge& b);
};

std::string Bridge::Impl::setup(Bridge& b) {
  const BridgeConfig& c = b.cfg_;
  if (!c.cyclone_config.empty()) {
    domain = dds_create_domain(c.domain_id, c.cyclone_config.c_str());
    if (domain == DDS_RETCODE_PRECONDITION_NOT_MET)
      return "hc::dds::Bridge: dds_create_domain: domain " + std::to_string(c.domain_id) +
             " already exists in this process: give cyclone_config to its first participant";
    if (domain < 0) return ddsError("dds_create_domain (cyclone_config)", domain);
  }
  participant = dds_create_participant(c.domain_id, nullptr, nullptr);
  if (participant < 0) return ddsError("dds_create_participant", participant);

  auto topic = [&](const dds_topic_descriptor_t* desc, const std::string& name,
                   dds_entity_t& out) -> std::string {
    out = dds_create_topic(participant, desc, name.c_str(), nullptr, nullptr);
    return out < 0 ? ddsError(("dds_create_topic " + name).c_str(), out) : std::string();
  };
  dds_entity_t t_manikin = 0, t_exo = 0, t_wrench = 0, t_tele = 0;
  std::string err;
  if (!(err = topic(&sensor_msgs_msg_dds__JointState__desc, b.topicManikin(), t_manikin)).empty())
    return err;
  if (!(err = topic(&sensor_msgs_msg_dds__JointState__desc, b.topicExo(), t_exo)).empty())
    return err;
  if (!(err = topic(&geometry_msgs_msg_dds__WrenchStamped__desc, b.topicWrench(), t_wrench))
           .empty())
    return err;
  if (!(err = topic(&haptic_coupling_msg_dds__LoopTelemetry__desc, b.topicTelemetry(), t_tele))
           .empty())
    return err;

  dds_qos_t* sq = makeQos(c.state_qos);
  w_manikin = dds_create_writer(participant, t_manikin, sq, nullptr);
  w_exo = dds_create_writer(participant, t_exo, sq, nullptr);
  w_wrench = dds_create_writer(participant, t_wrench, sq, nullptr);
  w_telemetry = dds_create_writer(participant, t_tele, sq, nullptr);
  dds_delete_qos(sq);
  for (dds_entity_t w : {w_manikin, w_exo, w_wrench, w_telemetry})
    if (w < 0) return ddsError("dds_create_writer", w);

  waitset = dds_create_waitset(participant);
  if (waitset < 0) return ddsError("dds_create_waitset", waitset);
  wake = dds_create_guardcondition(participant);
  if (wake < 0) return ddsError("dds_create_guardcondition", wake);
  if (dds_return_t rc = dds_waitset_attach(waitset, wake, 0); rc < 0)
    return ddsError("dds_waitset_attach", rc);

  dds_qos_t* tq = makeQos(c.target_qos);
  for (std::uint32_t i = 0; i < c.points.size(); ++i) {
    dds_entity_t t = 0;
    if (!(err = topic(&geometry_msgs_msg_dds__PoseStamped__desc, b.topicTarget(i), t)).empty()) {
      dds_delete_qos(tq);
      return err;
    }
    const dds_entity_t r = dds_create_reader(participant, t, tq, nullptr);
    if (r < 0) {
      dds_delete_qos(tq);
      return ddsError("dds_create_reader", r);
    }
    dds_set_status_mask(r, DDS_DATA_AVAILABLE_STATUS);
    if (dds_return_t rc = dds_waitset_attach(waitset, r, static_cast<dds_attach_t>(i + 1));
        rc < 0) {
      dds_delete_qos(tq);
      return ddsError("dds_waitset_attach", rc);
    }
    readers.push_back(r);
  }
  dds_delete_qos(tq);

  for (const std::string& n : c.manikin_joints)
    manikin_names.push_back(const_cast<char*>(n.c_str()));
  for (const std::string& n : c.exo_joints) exo_names.push_back(const_cast<char*>(n.c_str()));
  live.points = static_cast<std::uint32_t>(c.points.size());
  fresh.assign(c.points.size(), false);
  return {};
}

void Bridge::Impl::teardown() noexcept {
  if (participant > 0) dds_delete(participant);  // deletes every child entity
  participant = 0;
  if (domain > 0) dds_delete(domain);
  domain = 0;
}

void Bridge::Impl::writeState(Bridge& b) {
  const BridgeConfig& c = b.cfg_;
  builtin_interfaces_msg_dds__Time_ stamp{};
  toRosTime(s.stamp_ns != 0 ? s.stamp_ns : wallClockNs(), stamp);
  bool ok = true;

  auto joints = [&](dds_entity_t w, std::vector<char*>& names, JointValues& v) {
    sensor_msgs_msg_dds__JointState_ m{};
    m.header.stamp = stamp;
    m.header.frame_id = const_cast<char*>(c.joint_frame.c_str());
    const auto n = static_cast<std::uint32_t>(names.size());
    m.name._maximum = m.name._length = n;
    m.name._buffer = names.data();
    m.name._release = false;
    for (auto [seq, arr] : {std::pair{&m.position, &v.position},
                            std::pair{&m.velocity, &v.velocity}, std::pair{&m.effort, &v.effort}}) {
      seq->_maximum = seq->_length = n;
      seq->_buffer = arr->data();
      seq->_release = false;
    }
    ok = dds_write(w, &m) >= 0 && ok;
  };
  if (s.has_manikin) joints(w_manikin, manikin_names, s.manikin);
  if (s.has_exo) joints(w_exo, exo_names, s.exo);

  if (s.has_wrench) {
    geometry_msgs_msg_dds__WrenchStamped_ m{};
    m.header.stamp = stamp;
    m.header.frame_id = const_cast<char*>(c.wrench_frame.c_str());
    m.wrench.force = {s.hand_force[0], s.hand_force[1], s.hand_force[2]};
    m.wrench.torque = {s.hand_torque[0], s.hand_torque[1], s.hand_torque[2]};
    ok = dds_write(w_wrench, &m) >= 0 && ok;
  }

  if (s.has_telemetry) {
    const Telemetry& t = s.telemetry;
    haptic_coupling_msg_dds__LoopTelemetry_ m{};
    m.header.stamp = stamp;
    m.header.frame_id = const_cast<char*>(c.telemetry_frame.c_str());
    m.cycles = t.cycles;
    m.cycle_p50_ns = t.cycle_p50_ns;
    m.cycle_p99_ns = t.cycle_p99_ns;
    m.cycle_max_ns = t.cycle_max_ns;
    m.overruns = t.overruns;
    m.energy_manikin_j = t.energy_manikin_j;
    m.energy_device_j = t.energy_device_j;
    m.energy_guides_j = t.energy_guides_j;
    m.fault_bits = t.fault_bits;
    m.safe_state = t.safe_state;
    s.telemetry.safe_reason.back() = '\0';
    m.safe_reason = s.telemetry.safe_reason.data();
    m.refused_non_finite = t.refused[static_cast<std::size_t>(Refusal::kNonFinite)];
    m.refused_rotation = t.refused[static_cast<std::size_t>(Refusal::kRotation)];
    m.refused_workspace = t.refused[static_cast<std::size_t>(Refusal::kWorkspace)];
    m.refused_jump = t.refused[static_cast<std::size_t>(Refusal::kJump)];
    m.refused_rate = t.refused[static_cast<std::size_t>(Refusal::kRate)];
    m.refused_stale = t.refused[static_cast<std::size_t>(Refusal::kStale)];
    m.refused_unknown = t.refused[static_cast<std::size_t>(Refusal::kUnknownPoint)];
    m.target_timeouts = t.target_timeouts;
    m.state_dropped = b.state_dropped_.load(std::memory_order_relaxed);
    ok = dds_write(w_telemetry, &m) >= 0 && ok;
  }
  if (ok)
    b.state_published_.fetch_add(1, std::memory_order_relaxed);
  else
    b.write_errors_.fetch_add(1, std::memory_order_relaxed);
}

void Bridge::Impl::takeTargets(Bridge& b) {
  constexpr int kBatch = 16;
  for (std::uint32_t p = 0; p < readers.size(); ++p) {
    for (;;) {
      void* samples[kBatch] = {};
      dds_sample_info_t infos[kBatch];
      const dds_return_t n = dds_take(readers[p], samples, infos, kBatch, kBatch);
      if (n <= 0) break;
      const std::int64_t now = monotonicNs();
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* m = static_cast<const geometry_msgs_msg_dds__PoseStamped_*>(samples[i]);
        TargetSample t{};
        t.point = p;
        t.stamp_ns = static_cast<std::int64_t>(m->header.stamp.sec) * 1'000'000'000 +
                     static_cast<std::int64_t>(m->header.stamp.nanosec);
        t.received_ns = now;
        t.position = {m->pose.position.x, m->pose.position.y, m->pose.position.z};
        t.orientation = {m->pose.orientation.x, m->pose.orientation.y, m->pose.orientation.z,
                         m->pose.orientation.w};
        if (m->header.frame_id != nullptr)
          std::strncpy(t.frame_id.data(), m->header.frame_id, t.frame_id.size() - 1);
        b.targets_received_.fetch_add(1, std::memory_order_relaxed);
        live.last_received_ns[p] = now;
        ++live.received[p];
        if (!b.target_ring_.tryPush(t)) b.targets_dropped_.fetch_add(1, std::memory_order_relaxed);
      }
      dds_return_loan(readers[p], samples, n);
      if (n < kBatch) break;
    }
  }
}

void Bridge::Impl::evaluateLiveness(Bridge& b) {
  const std::int64_t now = monotonicNs();
  const std::int64_t timeout = b.cfg_.target_timeout_ns;
  std::uint32_t mask = 0;
  for (std::uint32_t p = 0; p < live.points; ++p) {
    const std::int64_t last = live.last_received_ns[p];
    const bool stale = last == 0 || (timeout > 0 && now - last > timeout);
    if (stale && fresh[p]) ++live.timeouts;
    fresh[p] = !stale;
    if (stale) mask |= 1u << p;
  }
  live.stale_mask = mask;
  live.checked_ns = now;
  b.liveness_.write(live);
}

void* Bridge::threadMain(void* self_v) noexcept {
  auto& b = *static_cast<Bridge*>(self_v);
  Impl& im = *b.impl_;
  b.tid_.store(static_cast<int>(syscall(SYS_gettid)), std::memory_order_release);
  pthread_setname_np(pthread_self(), "hc-dds");

  std::string err;
  try {
    err = im.setup(b);
  } catch (const std::exception& e) {
    err = std::string("hc::dds::Bridge: setup: ") + e.what();
  }
  {
    std::lock_guard<std::mutex> lk(im.mu);
    im.error = err;
    im.done = true;
  }
  im.cv.notify_all();
  if (!err.empty()) {
    im.teardown();
    return nullptr;
  }

  dds_attach_t triggered[kMaxPoints + 1];
  while (!b.stop_.load(std::memory_order_acquire)) {
    dds_waitset_wait(im.waitset, triggered, kMaxPoints + 1, b.cfg_.poll_period_ns);
    while (b.state_ring_.tryPop(im.s)) im.writeState(b);
    im.takeTargets(b);
    im.evaluateLiveness(b);
  }
  im.teardown();
  return nullptr;
}

Bridge::Bridge(const BridgeConfig& cfg) : cfg_(cfg), impl_(std::make_unique<Impl>()) {}

Expected<std::unique_ptr<Bridge>> Bridge::create(const BridgeConfig& cfg) {
  auto bad = [](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "hc::dds::Bridge: " + m);
  };
  if (cfg.domain_id > 232) return bad("domain_id " + std::to_string(cfg.domain_id) + " > 232");
  if (!validNamespace(cfg.ns))
    return bad("namespace '" + cfg.ns + "': use [A-Za-z0-9_] separated by single '/'");
  if (cfg.points.size() > kMaxPoints)
    return bad(std::to_string(cfg.points.size()) + " points > kMaxPoints " +
               std::to_string(kMaxPoints));
  for (std::size_t i = 0; i < cfg.points.size(); ++i) {
    if (!validName(cfg.points[i], false))
      return bad("point name '" + cfg.points[i] + "': use [A-Za-z0-9_]");
    for (std::size_t j = 0; j < i; ++j)
      if (cfg.points[j] == cfg.points[i]) return bad("point '" + cfg.points[i] + "' twice");
  }
  for (const auto* joints : {&cfg.manikin_joints, &cfg.exo_joints}) {
    if (joints->size() > kMaxJoints)
      return bad(std::to_string(joints->size()) + " joints > kMaxJoints " +
                 std::to_string(kMaxJoints));
    for (const std::string& n : *joints)
      if (n.empty()) return bad("empty joint name");
  }
  for (const QosConfig* q : {&cfg.state_qos, &cfg.target_qos})
    if (q->depth < 1) return bad("QoS depth < 1");
  if (cfg.poll_period_ns <= 0) return bad("poll_period_ns <= 0");
  if (cfg.target_timeout_ns < 0) return bad("target_timeout_ns < 0");
  if (cfg.stack_bytes < 64 * 1024) return bad("stack_bytes < 64 KiB");

  std::unique_ptr<Bridge> b(new Bridge(cfg));

  // Explicit scheduling: the bridge (and, through it, the participant's threads)
  // never inherits the caller's policy, priority or affinity.
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
  pthread_attr_setschedpolicy(&attr, SCHED_OTHER);
  sched_param sp{};
  sp.sched_priority = 0;
  pthread_attr_setschedparam(&attr, &sp);
  pthread_attr_setstacksize(&attr, cfg.stack_bytes);
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  if (cfg.cpus.empty()) {
    const int n = std::min(get_nprocs_conf(), CPU_SETSIZE);
    for (int i = 0; i < n; ++i) CPU_SET(i, &cpus);
  } else {
    for (int c : cfg.cpus) {
      if (c < 0 || c >= CPU_SETSIZE) {
        pthread_attr_destroy(&attr);
        return bad("cpu " + std::to_string(c) + " out of range");
      }
      CPU_SET(c, &cpus);
    }
  }
  pthread_attr_setaffinity_np(&attr, sizeof(cpus), &cpus);
  const int rc = pthread_create(&b->thread_, &attr, &Bridge::threadMain, b.get());
  pthread_attr_destroy(&attr);
  if (rc != 0)
    return fail(StatusCode::kInternal,
                std::string("hc::dds::Bridge: pthread_create: ") + std::strerror(rc));
  b->thread_started_ = true;

  std::string err;
  {
    std::unique_lock<std::mutex> lk(b->impl_->mu);
    b->impl_->cv.wait(lk, [&] { return b->impl_->done; });
    err = b->impl_->error;
  }
  if (!err.empty()) return fail(StatusCode::kInternal, err);  // ~Bridge joins the thread
  return b;
}

Bridge::~Bridge() {
  if (!thread_started_) return;
  stop_.store(true, std::memory_order_release);
  if (impl_->wake > 0) dds_set_guardcondition(impl_->wake, true);
  pthread_join(thread_, nullptr);
}

bool Bridge::publishState(const StateSample& s) noexcept {
  if (state_ring_.tryPush(s)) return true;
  state_dropped_.fetch_add(1, std::memory_order_relaxed);
  return false;
}

bool Bridge::pollTarget(TargetSample& out) noexcept { return target_ring_.tryPop(out); }

bool Bridge::pollLiveness(TargetLiveness& out) noexcept { return liveness_.readLatest(out); }

BridgeStats Bridge::stats() const noexcept {
  BridgeStats s;
  s.state_published = state_published_.load(std::memory_order_relaxed);
  s.state_dropped = state_dropped_.load(std::memory_order_relaxed);
  s.write_errors = write_errors_.load(std::memory_order_relaxed);
  s.targets_received = targets_received_.load(std::memory_order_relaxed);
  s.targets_dropped = targets_dropped_.load(std::memory_order_relaxed);
  return s;
}

const char* Bridge::pointName(std::uint32_t point) const noexcept {
  return point < cfg_.points.size() ? cfg_.points[point].c_str() : nullptr;
}

int Bridge::pointIndex(const std::string& name) const noexcept {
  for (std::size_t i = 0; i < cfg_.points.size(); ++i)
    if (cfg_.points[i] == name) return static_cast<int>(i);
  return -1;
}

std::string Bridge::topicManikin() const { return topicName(cfg_.ns, "manikin/joint_states"); }
std::string Bridge::topicExo() const { return topicName(cfg_.ns, "exo/joint_states"); }
std::string Bridge::topicWrench() const { return topicName(cfg_.ns, "feedback/wrench"); }
std::string Bridge::topicTelemetry() const { return topicName(cfg_.ns, "telemetry"); }
std::string Bridge::topicTarget(std::uint32_t point) const {
  return topicName(cfg_.ns, "targets/" + cfg_.points.at(point));
}

}  // namespace hc::dds
