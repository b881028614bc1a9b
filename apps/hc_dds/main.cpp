// hc-dds: a terminal tool for hc-couple's DDS topics (hc/dds/bridge.hpp), with
// the generated ROS 2 types on the plain C API: what any ROS 2 node sees.
//
//   hc-dds echo TOPIC [--count N] [--timeout-s S]
//   hc-dds pub-target POINT x y z [qx qy qz qw] [--rate HZ] [--count N] [--frame F]
//   common: --domain N (default ROS_DOMAIN_ID, else 0), --namespace NS (default hc)
//
// Stamps: pub-target stamps every PoseStamped with CLOCK_REALTIME (ROS time), the
// clock hc-couple's target gate checks them against (max_age_s, max_future_skew_s).
#include <dds/dds.h>
#include <time.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "geometry_msgs/msg/PoseStamped.h"
#include "geometry_msgs/msg/WrenchStamped.h"
#include "haptic_coupling/msg/LoopTelemetry.h"
#include "hc/dds/bridge.hpp"
#include "sensor_msgs/msg/JointState.h"

namespace {

constexpr int kExitOk = 0, kExitFailure = 1, kExitUsage = 2;
std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop.store(true); }

const char* kUsage =
    "usage: hc-dds echo TOPIC [options]\n"
    "       hc-dds pub-target POINT x y z [qx qy qz qw] [options]\n"
    "echo: prints the samples of one of hc-couple's topics as text. TOPIC, relative to\n"
    "  the namespace: manikin/joint_states, exo/joint_states (sensor_msgs/JointState),\n"
    "  feedback/wrench (geometry_msgs/WrenchStamped), telemetry\n"
    "  (haptic_coupling/LoopTelemetry).\n"
    "  --count N         stop after N samples (default: until Ctrl-C)\n"
    "  --timeout-s S     fail if no sample arrives within S s (default: wait forever)\n"
    "pub-target: publishes geometry_msgs/PoseStamped on targets/POINT: position [m] in\n"
    "  the world frame, quaternion x y z w (default 0 0 0 1), stamped with CLOCK_REALTIME\n"
    "  (ROS time: hc-couple's target gate checks the stamps against its CLOCK_REALTIME).\n"
    "  --rate HZ         samples per second (default 100)\n"
    "  --count N         samples to send (default 1)\n"
    "  --frame F         header.frame_id (default world)\n"
    "  --wait-s S        wait at most S s for hc-couple's subscriber (default 5)\n"
    "common:\n"
    "  --domain N        DDS domain 0..232 (default: ROS_DOMAIN_ID if set, else 0)\n"
    "  --namespace NS    topic namespace (default hc): topics rt/<NS>/...\n"
    "exit status: 0 done, 1 failed (no sample, no subscriber, DDS error), 2 bad command line\n";

struct Options {
  std::string command;
  std::vector<std::string> args;  // positional after the command
  std::uint32_t domain = 0;
  std::string ns = "hc";
  std::optional<long> count;
  std::optional<double> timeout_s;
  double rate_hz = 100.0;
  double wait_s = 5.0;
  std::string frame = "world";
};

int usage(const std::string& msg) {
  std::fprintf(stderr, "hc-dds: %s\nTry 'hc-dds --help'.\n", msg.c_str());
  return kExitUsage;
}

bool number(const std::string& s, double& out) {
  char* end = nullptr;
  errno = 0;
  out = std::strtod(s.c_str(), &end);
  return !s.empty() && end == s.c_str() + s.size() && errno == 0 && std::isfinite(out);
}
bool integer(const std::string& s, long lo, long hi, long& out) {
  char* end = nullptr;
  errno = 0;
  out = std::strtol(s.c_str(), &end, 10);
  return !s.empty() && end == s.c_str() + s.size() && errno == 0 && out >= lo && out <= hi;
}

double nowS() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

dds_qos_t* readerQos() {  // what the bridge's state writers offer: ROS 2's default profile
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 10);
  return q;
}

void printStamp(const builtin_interfaces_msg_dds__Time_& t, const char* frame) {
  std::printf("stamp %d.%09u frame '%s'\n", t.sec, t.nanosec, frame ? frame : "");
}

void printSample(int kind, const void* p) {
  if (kind == 0) {
    const auto* m = static_cast<const sensor_msgs_msg_dds__JointState_*>(p);
    printStamp(m->header.stamp, m->header.frame_id);
    for (std::uint32_t i = 0; i < m->name._length; ++i) {
      const double pos = i < m->position._length ? m->position._buffer[i] : NAN;
      const double vel = i < m->velocity._length ? m->velocity._buffer[i] : NAN;
      const double eff = i < m->effort._length ? m->effort._buffer[i] : NAN;
      std::printf("  %-28s position % .6f  velocity % .6f  effort % .6f\n", m->name._buffer[i], pos,
                  vel, eff);
    }
  } else if (kind == 1) {
    const auto* m = static_cast<const geometry_msgs_msg_dds__WrenchStamped_*>(p);
    printStamp(m->header.stamp, m->header.frame_id);
    std::printf("  force [N]    % .6f % .6f % .6f\n  torque [N*m] % .6f % .6f % .6f\n",
                m->wrench.force.x, m->wrench.force.y, m->wrench.force.z, m->wrench.torque.x,
                m->wrench.torque.y, m->wrench.torque.z);
  } else {
    const auto* m = static_cast<const haptic_coupling_msg_dds__LoopTelemetry_*>(p);
    printStamp(m->header.stamp, m->header.frame_id);
    std::printf(
        "  cycles %llu  cycle p50 %lld ns  p99 %lld ns  max %lld ns  overruns %llu\n"
        "  energy [J]: manikin %.6f  device %.6f  guides %.6f\n"
        "  fault bits 0x%x  safe state %s%s%s\n"
        "  refused: non_finite %llu rotation %llu workspace %llu jump %llu rate %llu "
        "stale %llu unknown %llu  timeouts %llu  state dropped %llu\n",
        static_cast<unsigned long long>(m->cycles), static_cast<long long>(m->cycle_p50_ns),
        static_cast<long long>(m->cycle_p99_ns), static_cast<long long>(m->cycle_max_ns),
        static_cast<unsigned long long>(m->overruns), m->energy_manikin_j, m->energy_device_j,
        m->energy_guides_j, m->fault_bits, m->safe_state ? "yes" : "no", m->safe_state ? ": " : "",
        m->safe_state && m->safe_reason ? m->safe_reason : "",
        static_cast<unsigned long long>(m->refused_non_finite),
        static_cast<unsigned long long>(m->refused_rotation),
        static_cast<unsigned long long>(m->refused_workspace),
        static_cast<unsigned long long>(m->refused_jump),
        static_cast<unsigned long long>(m->refused_rate),
        static_cast<unsigned long long>(m->refused_stale),
        static_cast<unsigned long long>(m->refused_unknown),
        static_cast<unsigned long long>(m->target_timeouts),
        static_cast<unsigned long long>(m->state_dropped));
  }
  std::fflush(stdout);
}

int echo(const Options& o) {
  if (o.args.size() != 1) return usage("echo takes one TOPIC");
  const std::string& rel = o.args[0];
  int kind = -1;
  const dds_topic_descriptor_t* desc = nullptr;
  if (rel == "manikin/joint_states" || rel == "exo/joint_states") {
    kind = 0;
    desc = &sensor_msgs_msg_dds__JointState__desc;
  } else if (rel == "feedback/wrench") {
    kind = 1;
    desc = &geometry_msgs_msg_dds__WrenchStamped__desc;
  } else if (rel == "telemetry") {
    kind = 2;
    desc = &haptic_coupling_msg_dds__LoopTelemetry__desc;
  } else {
    return usage("echo: unknown topic '" + rel +
                 "' (manikin/joint_states, exo/joint_states, feedback/wrench, telemetry)");
  }
  const std::string name = hc::dds::topicName(o.ns, rel);
  const dds_entity_t pp = dds_create_participant(o.domain, nullptr, nullptr);
  if (pp < 0) {
    std::fprintf(stderr, "hc-dds: cannot create a participant on domain %u: %s\n", o.domain,
                 dds_strretcode(pp));
    return kExitFailure;
  }
  const dds_entity_t topic = dds_create_topic(pp, desc, name.c_str(), nullptr, nullptr);
  dds_qos_t* q = readerQos();
  const dds_entity_t r = topic < 0 ? topic : dds_create_reader(pp, topic, q, nullptr);
  dds_delete_qos(q);
  if (r < 0) {
    std::fprintf(stderr, "hc-dds: cannot read %s: %s\n", name.c_str(), dds_strretcode(r));
    dds_delete(pp);
    return kExitFailure;
  }
  long got = 0;
  const double start = nowS();
  int rc = kExitOk;
  while (!g_stop.load() && (!o.count || got < *o.count)) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    const dds_return_t n = dds_take(r, samples, info, 1, 1);
    if (n > 0) {
      if (info[0].valid_data) {
        printSample(kind, samples[0]);
        ++got;
      }
      dds_return_loan(r, samples, n);
      continue;
    }
    if (got == 0 && o.timeout_s && nowS() - start > *o.timeout_s) {
      std::fprintf(stderr,
                   "hc-dds: no sample on %s (domain %u) within %g s: is hc-couple running with "
                   "--dds on this domain and namespace?\n",
                   name.c_str(), o.domain, *o.timeout_s);
      rc = kExitFailure;
      break;
    }
    dds_sleepfor(DDS_MSECS(1));
  }
  dds_delete(pp);
  return rc;
}

int pubTarget(const Options& o) {
  if (o.args.size() != 4 && o.args.size() != 8) {
    return usage("pub-target takes POINT x y z [qx qy qz qw]");
  }
  const std::string& point = o.args[0];
  double v[7] = {0, 0, 0, 0, 0, 0, 1};
  for (std::size_t i = 1; i < o.args.size(); ++i) {
    if (!number(o.args[i], v[i - 1])) {
      return usage("pub-target: '" + o.args[i] + "' is not a finite number");
    }
  }
  if (point.empty() || point.find('/') != std::string::npos) {
    return usage("pub-target: '" + point + "' is not a control point name");
  }
  const long count = o.count.value_or(1);
  const std::string name = hc::dds::topicName(o.ns, "targets/" + point);
  const dds_entity_t pp = dds_create_participant(o.domain, nullptr, nullptr);
  if (pp < 0) {
    std::fprintf(stderr, "hc-dds: cannot create a participant on domain %u: %s\n", o.domain,
                 dds_strretcode(pp));
    return kExitFailure;
  }
  const dds_entity_t topic = dds_create_topic(pp, &geometry_msgs_msg_dds__PoseStamped__desc,
                                              name.c_str(), nullptr, nullptr);
  dds_qos_t* q = readerQos();  // RELIABLE, VOLATILE, KEEP_LAST 10: ROS 2's default
  const dds_entity_t w = topic < 0 ? topic : dds_create_writer(pp, topic, q, nullptr);
  dds_delete_qos(q);
  if (w < 0) {
    std::fprintf(stderr, "hc-dds: cannot write %s: %s\n", name.c_str(), dds_strretcode(w));
    dds_delete(pp);
    return kExitFailure;
  }
  // a sample written before discovery is lost (VOLATILE): wait for the subscriber
  const double start = nowS();
  for (;;) {
    dds_publication_matched_status_t st{};
    if (dds_get_publication_matched_status(w, &st) == DDS_RETCODE_OK && st.current_count > 0) {
      break;
    }
    if (g_stop.load() || nowS() - start > o.wait_s) {
      std::fprintf(stderr,
                   "hc-dds: no subscriber on %s (domain %u) within %g s: is hc-couple running "
                   "with --targets dds|both, this point in its scene's targets: section, on this "
                   "domain and namespace?\n",
                   name.c_str(), o.domain, o.wait_s);
      dds_delete(pp);
      return kExitFailure;
    }
    dds_sleepfor(DDS_MSECS(5));
  }
  const auto period_ns = static_cast<std::int64_t>(1e9 / o.rate_hz);
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  int rc = kExitOk;
  for (long k = 0; k < count && !g_stop.load(); ++k) {
    const std::int64_t stamp = hc::dds::wallClockNs();
    geometry_msgs_msg_dds__PoseStamped_ m{};
    m.header.stamp.sec = static_cast<std::int32_t>(stamp / 1'000'000'000);
    m.header.stamp.nanosec = static_cast<std::uint32_t>(stamp % 1'000'000'000);
    m.header.frame_id = const_cast<char*>(o.frame.c_str());
    m.pose.position = {v[0], v[1], v[2]};
    m.pose.orientation = {v[3], v[4], v[5], v[6]};
    if (const dds_return_t e = dds_write(w, &m); e != DDS_RETCODE_OK) {
      std::fprintf(stderr, "hc-dds: write on %s: %s\n", name.c_str(), dds_strretcode(e));
      rc = kExitFailure;
      break;
    }
    if (k + 1 < count) {
      next.tv_nsec += period_ns % 1'000'000'000;
      next.tv_sec += period_ns / 1'000'000'000 + next.tv_nsec / 1'000'000'000;
      next.tv_nsec %= 1'000'000'000;
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    }
  }
  // RELIABLE: let the last samples reach the subscriber before the writer goes
  (void)dds_wait_for_acks(w, DDS_SECS(2));
  dds_delete(pp);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const char* env = std::getenv("ROS_DOMAIN_ID"); env != nullptr && *env != '\0') {
    long d = 0;
    if (!integer(env, 0, 232, d)) {
      return usage(std::string("ROS_DOMAIN_ID: '") + env + "' is not a domain id 0..232");
    }
    o.domain = static_cast<std::uint32_t>(d);
  }
  const std::vector<std::string> a(argv + 1, argv + argc);
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string& s = a[i];
    if (s == "--help" || s == "-h") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    }
    if (s.rfind("--", 0) != 0) {  // positional (a negative number is one too)
      if (o.command.empty()) {
        o.command = s;
      } else {
        o.args.push_back(s);
      }
      continue;
    }
    if (i + 1 >= a.size()) return usage(s + ": needs a value");
    const std::string& val = a[++i];
    long n = 0;
    double x = 0.0;
    if (s == "--domain") {
      if (!integer(val, 0, 232, n)) return usage("--domain: '" + val + "' is not 0..232");
      o.domain = static_cast<std::uint32_t>(n);
    } else if (s == "--namespace") {
      if (!hc::dds::validNamespace(val)) {
        return usage("--namespace: '" + val +
                     "' is not a namespace ([A-Za-z0-9_/], no leading, trailing or double '/')");
      }
      o.ns = val;
    } else if (s == "--count") {
      if (!integer(val, 1, 1'000'000'000, n)) return usage("--count: '" + val + "' is not >= 1");
      o.count = n;
    } else if (s == "--timeout-s") {
      if (!number(val, x) || x <= 0) return usage("--timeout-s: '" + val + "' is not > 0");
      o.timeout_s = x;
    } else if (s == "--rate") {
      if (!number(val, x) || x <= 0 || x > 10000) {
        return usage("--rate: '" + val + "' is not in (0, 10000] Hz");
      }
      o.rate_hz = x;
    } else if (s == "--wait-s") {
      if (!number(val, x) || x < 0) return usage("--wait-s: '" + val + "' is not >= 0");
      o.wait_s = x;
    } else if (s == "--frame") {
      o.frame = val;
    } else {
      return usage("unknown option '" + s + "'");
    }
  }
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  if (o.command == "echo") return echo(o);
  if (o.command == "pub-target") return pubTarget(o);
  if (o.command.empty()) return usage("no command (echo or pub-target)");
  return usage("unknown command '" + o.command + "' (echo or pub-target)");
}
