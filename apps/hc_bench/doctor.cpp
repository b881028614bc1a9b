#include "doctor.hpp"

#include <fcntl.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "hc/app/args.hpp"
#include "hc/app/can_args.hpp"
#include "hc/app/file.hpp"
#include "hc/app/main.hpp"
#include "hc/app/process.hpp"

namespace hc::bench {

namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxHostFileBytes = std::size_t{4} << 20;
constexpr int kArphrdCan = 280;  // /sys/class/net/*/type of a CAN interface
constexpr unsigned kIffUp = 0x1;
constexpr int kCapIpcLock = 14;
constexpr int kCapSysNice = 23;
// Kernel default timer slack of a task [ns].
constexpr std::int64_t kDefaultTimerSlackNs = 50'000;
// A transmit queue this long holds several cycles of frames: after a bus stall
// (no ACK, a drive off), stale commands would go out late, one after the other.
constexpr std::int64_t kMaxTxQueueLen = 64;
constexpr std::int64_t kMinTxQueueLen = 4;

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return std::string(s.substr(b, e - b + 1));
}

std::vector<std::string> words(std::string_view s) {
  std::vector<std::string> out;
  std::istringstream in{std::string(s)};
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

std::optional<std::int64_t> toInt(std::string_view s) {
  std::int64_t v = 0;
  const auto* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v);
  if (r.ec != std::errc() || r.ptr != end || s.empty()) return std::nullopt;
  return v;
}

std::string cpuListText(const std::vector<int>& cpus) {
  if (cpus.empty()) return "none";
  std::string s;
  for (std::size_t i = 0; i < cpus.size();) {
    std::size_t j = i;
    while (j + 1 < cpus.size() && cpus[j + 1] == cpus[j] + 1) ++j;
    if (!s.empty()) s += ',';
    s += std::to_string(cpus[i]);
    if (j > i) s += '-' + std::to_string(cpus[j]);
    i = j + 1;
  }
  return s;
}

bool contains(const std::vector<int>& v, int x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

DoctorItem item(std::string name, Verdict v, std::string detail, std::string fix = {}) {
  return DoctorItem{std::move(name), v, std::move(detail), v == Verdict::kOk ? "" : std::move(fix)};
}

// The CPUs an item judges: the loop's if given, else the isolated ones.
std::vector<int> judgedCpus(const HostTree& host, int cpu) {
  if (cpu >= 0) return {cpu};
  const auto iso = host.firstLine("/sys/devices/system/cpu/isolated");
  if (!iso) return {};
  return parseCpuList(*iso).value_or(std::vector<int>{});
}

std::optional<std::vector<int>> onlineCpus(const HostTree& host) {
  const auto line = host.firstLine("/sys/devices/system/cpu/online");
  if (!line) return std::nullopt;
  return parseCpuList(*line);
}

// One limit of /proc/self/limits: {soft, hard}; -1 = unlimited.
struct Limit {
  std::int64_t soft = 0;
  std::int64_t hard = 0;
};

std::optional<Limit> readLimit(const HostTree& host, std::string_view label) {
  const auto text = host.read("/proc/self/limits");
  if (!text) return std::nullopt;
  std::istringstream in(*text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(label, 0) != 0) continue;
    const auto w = words(std::string_view(line).substr(label.size()));
    if (w.size() < 2) return std::nullopt;
    const auto value = [](const std::string& s) -> std::optional<std::int64_t> {
      if (s == "unlimited") return -1;
      return toInt(s);
    };
    const auto soft = value(w[0]);
    const auto hard = value(w[1]);
    if (!soft || !hard) return std::nullopt;
    return Limit{*soft, *hard};
  }
  return std::nullopt;
}

// Whether the effective capability set of this process holds `cap`.
bool hasCapability(const HostTree& host, int cap) {
  const auto text = host.read("/proc/self/status");
  if (!text) return false;
  std::istringstream in(*text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("CapEff:", 0) != 0) continue;
    const std::string hex = trim(std::string_view(line).substr(7));
    std::uint64_t bits = 0;
    const auto r = std::from_chars(hex.data(), hex.data() + hex.size(), bits, 16);
    if (r.ec != std::errc()) return false;
    return ((bits >> cap) & 1u) != 0;
  }
  return false;
}

std::string limitText(std::int64_t v, const char* unit) {
  if (v < 0) return "unlimited";
  return std::to_string(v) + unit;
}

const char* const kLimitsNote =
    " (limits of this process; a systemd service gets its own from its unit)";

}  // namespace

const char* verdictName(Verdict v) noexcept {
  switch (v) {
    case Verdict::kOk:
      return "OK";
    case Verdict::kWarn:
      return "WARN";
    case Verdict::kFail:
      return "FAIL";
  }
  return "?";
}

// ---- the host's files -------------------------------------------------------

HostTree::HostTree(std::string root) : root_(std::move(root)) {
  while (!root_.empty() && root_.back() == '/') root_.pop_back();
}

std::string HostTree::path(std::string_view absolute) const {
  return root_ + std::string(absolute);
}

std::optional<std::string> HostTree::read(std::string_view absolute) const {
  // /proc and /sys files report size 0: read to the end, capped. O_NONBLOCK: a
  // FIFO in a fixture tree cannot hang the report.
  const std::string p = path(absolute);
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return std::nullopt;
  std::string out;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      ::close(fd);
      return std::nullopt;
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    if (out.size() > kMaxHostFileBytes) break;
  }
  ::close(fd);
  return out;
}

std::optional<std::string> HostTree::firstLine(std::string_view absolute) const {
  auto text = read(absolute);
  if (!text) return std::nullopt;
  const auto nl = text->find('\n');
  return trim(std::string_view(*text).substr(0, nl));
}

bool HostTree::exists(std::string_view absolute) const {
  std::error_code ec;
  return fs::exists(path(absolute), ec);
}

bool HostTree::writable(std::string_view absolute) const {
  return ::access(path(absolute).c_str(), W_OK) == 0;
}

std::optional<std::string> HostTree::resolve(std::string_view absolute) const {
  std::error_code ec;
  const fs::path real = fs::canonical(path(absolute), ec);
  if (ec) return std::nullopt;
  std::string s = real.string();
  if (!root_.empty()) {
    std::error_code ec2;
    const std::string base = fs::canonical(root_, ec2).string();
    if (ec2 || s.rfind(base, 0) != 0) return std::nullopt;
    s = s.substr(base.size());
  }
  return s;
}

std::optional<std::string> HostTree::linkName(std::string_view absolute) const {
  std::error_code ec;
  const fs::path target = fs::read_symlink(path(absolute), ec);
  if (ec) return std::nullopt;
  return target.filename().string();
}

// ---- parsing ------------------------------------------------------------------

std::optional<std::vector<int>> parseCpuList(std::string_view text) {
  const std::string t = trim(text);
  std::vector<int> cpus;
  if (t.empty() || t == "(null)") return cpus;
  std::set<int> set;
  std::size_t pos = 0;
  while (pos <= t.size()) {
    const auto comma = t.find(',', pos);
    const std::string part =
        t.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    const auto dash = part.find('-');
    const auto lo = toInt(part.substr(0, dash));
    const auto hi = dash == std::string::npos ? lo : toInt(part.substr(dash + 1));
    if (!lo || !hi || *lo < 0 || *hi < *lo || *hi > 65535) return std::nullopt;
    for (auto c = *lo; c <= *hi; ++c) set.insert(static_cast<int>(c));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  cpus.assign(set.begin(), set.end());
  return cpus;
}

IpLinkInfo parseIpDetails(std::string_view text) {
  // ip -details link show dev can0 (iproute2's iplink_can.c):
  //   3: can0: <NOARP,UP,LOWER_UP,ECHO> mtu 16 qdisc pfifo_fast state UP ... qlen 10
  //       link/can  promiscuity 0 minmtu 0 maxmtu 0
  //       can <FD> state ERROR-ACTIVE (berr-counter tx 0 rx 0) restart-ms 0
  //         bitrate 1000000 sample-point 0.875
  //         ...
  //         dbitrate 5000000 dsample-point 0.750
  // A vcan's kind line is "vcan ...". The first line's "state" is the link's, not the bus's.
  IpLinkInfo info;
  std::istringstream in{std::string(text)};
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    const auto w = words(line);
    if (first) {
      first = false;
      continue;
    }
    if (w.empty()) continue;
    const bool kind_line = info.kind.empty() && w[0].find('/') == std::string::npos &&
                           (w[0] == "can" || w[0] == "vcan" || w[0] == "vxcan");
    if (kind_line) info.kind = w[0];
    for (std::size_t i = 0; i + 1 < w.size(); ++i) {
      if (kind_line && w[i] == "state") info.can_state = w[i + 1];
      if (w[i] == "restart-ms") info.restart_ms = toInt(w[i + 1]).value_or(-1);
      if (w[i] == "bitrate") info.bitrate = toInt(w[i + 1]).value_or(0);
      if (w[i] == "dbitrate") info.dbitrate = toInt(w[i + 1]).value_or(0);
    }
  }
  return info;
}

// ---- the items ----------------------------------------------------------------

DoctorItem checkKernel(const HostTree& host) {
  const auto version = host.firstLine("/proc/sys/kernel/version");  // = uname -v
  const auto release = host.firstLine("/proc/sys/kernel/osrelease");
  const auto realtime = host.firstLine("/sys/kernel/realtime");
  const bool rt_flag = realtime && *realtime == "1";
  const bool rt_version = version && version->find("PREEMPT_RT") != std::string::npos;
  std::string detail = "uname -v '" + version.value_or("?") + "', release " +
                       release.value_or("?") + ", /sys/kernel/realtime " +
                       (realtime ? "'" + *realtime + "'" : std::string("missing"));
  if (rt_flag || rt_version) return item("kernel", Verdict::kOk, "PREEMPT_RT: " + detail);
  return item("kernel", Verdict::kFail, "not a PREEMPT_RT kernel: " + detail,
              "apt-get install linux-image-rt-amd64 (or linux-image-rt-arm64), reboot into it, "
              "check that uname -v says PREEMPT_RT");
}

DoctorItem checkLoopCpu(const HostTree& host, int cpu) {
  const auto online = onlineCpus(host);
  if (!online) {
    return item("cpu", Verdict::kWarn, "/sys/devices/system/cpu/online unreadable",
                "check that /sys is mounted");
  }
  if (cpu < 0) {
    return item("cpu", Verdict::kOk,
                "online CPUs " + cpuListText(*online) + "; no loop CPU given (--cpu N)");
  }
  if (!contains(*online, cpu)) {
    return item(
        "cpu", Verdict::kFail,
        "CPU " + std::to_string(cpu) + " is not online (online: " + cpuListText(*online) + ")",
        "pin the loop to an online CPU (--cpu), or bring it up: echo 1 > "
        "/sys/devices/system/cpu/cpu" +
            std::to_string(cpu) + "/online");
  }
  return item("cpu", Verdict::kOk,
              "CPU " + std::to_string(cpu) + " online (online: " + cpuListText(*online) + ")");
}

DoctorItem checkIsolatedCpus(const HostTree& host, int cpu) {
  const auto line = host.firstLine("/sys/devices/system/cpu/isolated");
  const auto iso = line ? parseCpuList(*line) : std::nullopt;
  const std::string example = std::to_string(cpu >= 0 ? cpu : 3);
  const std::string fix = "add isolcpus=" + example + " nohz_full=" + example +
                          " rcu_nocbs=" + example +
                          " irqaffinity=<the other CPUs> to the kernel command line, reboot";
  if (!iso) {
    return item("isolcpus", Verdict::kWarn, "/sys/devices/system/cpu/isolated unreadable", fix);
  }
  if (iso->empty()) {
    return item("isolcpus", Verdict::kWarn,
                "no isolated CPU: the scheduler may place any task on the loop's CPU", fix);
  }
  if (cpu >= 0 && !contains(*iso, cpu)) {
    return item(
        "isolcpus", Verdict::kWarn,
        "CPU " + std::to_string(cpu) + " is not isolated (isolated: " + cpuListText(*iso) + ")",
        "pin the loop to an isolated CPU (--cpu " + std::to_string(iso->back()) + "), or " + fix);
  }
  return item("isolcpus", Verdict::kOk,
              "isolated CPUs " + cpuListText(*iso) +
                  (cpu >= 0 ? ", the loop's CPU " + std::to_string(cpu) + " among them"
                            : std::string("; pass --cpu N to check the loop's")));
}

DoctorItem checkNohzFull(const HostTree& host, int cpu) {
  const auto line = host.firstLine("/sys/devices/system/cpu/nohz_full");
  const auto nohz =
      line ? parseCpuList(*line) : std::optional<std::vector<int>>(std::vector<int>{});
  const auto cpus = judgedCpus(host, cpu);
  const std::string list = cpuListText(cpus.empty() ? std::vector<int>{3} : cpus);
  const std::string fix = "add nohz_full=" + list + " rcu_nocbs=" + list +
                          " to the kernel command line (CONFIG_NO_HZ_FULL), reboot";
  if (!nohz) return item("nohz_full", Verdict::kWarn, "unreadable: '" + *line + "'", fix);
  std::vector<int> ticking;
  for (int c : cpus) {
    if (!contains(*nohz, c)) ticking.push_back(c);
  }
  if (nohz->empty()) {
    return item("nohz_full", Verdict::kWarn,
                "no nohz_full CPU: the periodic tick interrupts the loop every 1-4 ms", fix);
  }
  if (!ticking.empty()) {
    return item(
        "nohz_full", Verdict::kWarn,
        "CPU " + cpuListText(ticking) + " keeps its tick (nohz_full: " + cpuListText(*nohz) + ")",
        fix);
  }
  return item("nohz_full", Verdict::kOk, "nohz_full CPUs " + cpuListText(*nohz));
}

DoctorItem checkSmt(const HostTree& host, int cpu) {
  const auto active = host.firstLine("/sys/devices/system/cpu/smt/active");
  const auto cpus = judgedCpus(host, cpu);
  const auto iso_line = host.firstLine("/sys/devices/system/cpu/isolated");
  const auto iso =
      iso_line ? parseCpuList(*iso_line).value_or(std::vector<int>{}) : std::vector<int>{};
  if (!active || *active != "1") {
    return item("smt", Verdict::kOk,
                active ? "SMT off (smt/active " + *active + ")"
                       : std::string("no SMT control (/sys/devices/system/cpu/smt)"));
  }
  // with SMT on, the loop's core is shared unless its siblings are isolated too
  std::vector<int> busy;
  for (int c : cpus) {
    const auto sib_line = host.firstLine("/sys/devices/system/cpu/cpu" + std::to_string(c) +
                                         "/topology/thread_siblings_list");
    const auto sib = sib_line ? parseCpuList(*sib_line) : std::nullopt;
    if (!sib) continue;
    for (int s : *sib) {
      if (s != c && !contains(iso, s)) busy.push_back(s);
    }
  }
  std::sort(busy.begin(), busy.end());
  busy.erase(std::unique(busy.begin(), busy.end()), busy.end());
  if (cpus.empty()) {
    return item("smt", Verdict::kWarn,
                "SMT on, and no loop CPU to check (--cpu N, or isolated CPUs)",
                "isolate the loop's CPU and its siblings (thread_siblings_list), or boot with "
                "nosmt");
  }
  if (!busy.empty()) {
    return item("smt", Verdict::kWarn,
                "SMT on: CPU " + cpuListText(busy) + " shares a core with the loop's CPU " +
                    cpuListText(cpus) + " and is not isolated",
                "isolate the siblings too (isolcpus=" + cpuListText(cpus) + "," +
                    cpuListText(busy) + "), or boot with nosmt");
  }
  return item("smt", Verdict::kOk,
              "SMT on; the siblings of CPU " + cpuListText(cpus) + " are isolated too");
}

DoctorItem checkGovernor(const HostTree& host, int cpu) {
  std::vector<int> cpus;
  if (cpu >= 0) {
    cpus = {cpu};
  } else {
    cpus = onlineCpus(host).value_or(std::vector<int>{});
  }
  std::vector<int> slow;
  std::string governors;
  int with_cpufreq = 0;
  for (int c : cpus) {
    const auto g = host.firstLine("/sys/devices/system/cpu/cpu" + std::to_string(c) +
                                  "/cpufreq/scaling_governor");
    if (!g) continue;
    ++with_cpufreq;
    if (*g != "performance") {
      slow.push_back(c);
      if (governors.find(*g) == std::string::npos)
        governors += (governors.empty() ? "" : ", ") + *g;
    }
  }
  if (with_cpufreq == 0) {
    return item(
        "governor", Verdict::kOk,
        "no cpufreq on CPU " + cpuListText(cpus) + " (a fixed clock, or a virtual machine)");
  }
  if (!slow.empty()) {
    return item("governor", Verdict::kWarn,
                "CPU " + cpuListText(slow) + " governor " + governors +
                    ": frequency changes add wake-up latency",
                "cpupower frequency-set -g performance (linux-cpupower), or echo performance > "
                "/sys/devices/system/cpu/cpuN/cpufreq/scaling_governor");
  }
  return item("governor", Verdict::kOk, "performance on CPU " + cpuListText(cpus));
}

DoctorItem checkRtThrottling(const HostTree& host) {
  const auto runtime_line = host.firstLine("/proc/sys/kernel/sched_rt_runtime_us");
  const auto period_line = host.firstLine("/proc/sys/kernel/sched_rt_period_us");
  const auto runtime = runtime_line ? toInt(*runtime_line) : std::nullopt;
  const auto period = period_line ? toInt(*period_line) : std::nullopt;
  if (!runtime || !period || *period <= 0) {
    return item("rt_throttling", Verdict::kWarn,
                "sched_rt_runtime_us / sched_rt_period_us unreadable",
                "check that /proc is mounted");
  }
  if (*runtime < 0) {
    return item("rt_throttling", Verdict::kWarn,
                "off (sched_rt_runtime_us -1): a runaway RT thread can starve its CPU for good",
                "keep it on while commissioning: sysctl kernel.sched_rt_runtime_us=950000; turn it "
                "off only with a watchdog outside the loop");
  }
  const double share = static_cast<double>(*runtime) / static_cast<double>(*period);
  char buf[160];
  std::snprintf(buf, sizeof buf, "on: RT threads get %.0f %% of every %lld us (%lld us)",
                share * 100.0, static_cast<long long>(*period), static_cast<long long>(*runtime));
  if (share < 0.9) {
    return item("rt_throttling", Verdict::kWarn,
                std::string(buf) + ": a busy loop would be paused every period",
                "sysctl kernel.sched_rt_runtime_us=950000 (the default)");
  }
  return item("rt_throttling", Verdict::kOk, std::string(buf) + ", a safety net");
}

DoctorItem checkMemlock(const HostTree& host) {
  const std::string fix =
      "LimitMEMLOCK=infinity in the systemd unit, or '@realtime - memlock unlimited' in "
      "/etc/security/limits.d/ (log in again)";
  if (hasCapability(host, kCapIpcLock)) {
    return item("memlock", Verdict::kOk,
                std::string("CAP_IPC_LOCK: mlockall is not limited") + kLimitsNote);
  }
  const auto l = readLimit(host, "Max locked memory");
  if (!l) return item("memlock", Verdict::kWarn, "/proc/self/limits unreadable", fix);
  if (l->soft < 0) {
    return item("memlock", Verdict::kOk, std::string("RLIMIT_MEMLOCK unlimited") + kLimitsNote);
  }
  return item("memlock", Verdict::kFail,
              "RLIMIT_MEMLOCK " + limitText(l->soft, " bytes") + " (hard " +
                  limitText(l->hard, " bytes") +
                  "): mlockall(MCL_FUTURE) makes allocations beyond it fail" + kLimitsNote,
              fix);
}

DoctorItem checkRtprio(const HostTree& host, int prio) {
  const std::string want = std::to_string(std::max(prio, 1));
  const std::string fix = "LimitRTPRIO=" + want +
                          " (or more) in the systemd unit, or '@realtime - rtprio 98' in "
                          "/etc/security/limits.d/ (log in again)";
  if (hasCapability(host, kCapSysNice)) {
    return item("rtprio", Verdict::kOk,
                std::string("CAP_SYS_NICE: any SCHED_FIFO priority") + kLimitsNote);
  }
  const auto l = readLimit(host, "Max realtime priority");
  if (!l) return item("rtprio", Verdict::kWarn, "/proc/self/limits unreadable", fix);
  if (l->soft < 0 || l->soft >= prio) {
    return item(
        "rtprio", Verdict::kOk,
        "RLIMIT_RTPRIO " + limitText(l->soft, "") + " >= " + std::to_string(prio) + kLimitsNote);
  }
  return item("rtprio", Verdict::kFail,
              "RLIMIT_RTPRIO " + limitText(l->soft, "") + " < the loop's priority " +
                  std::to_string(prio) + ": SCHED_FIFO is refused" + kLimitsNote,
              fix);
}

DoctorItem checkTimerSlack(const HostTree& host) {
  auto line = host.firstLine("/proc/self/timerslack_ns");
  std::optional<std::int64_t> slack = line ? toInt(*line) : std::nullopt;
  if (!slack && host.isHost()) {
    const int v = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0);
    if (v >= 0) slack = v;
  }
  if (!slack) {
    return item("timer_slack", Verdict::kWarn, "unknown (/proc/self/timerslack_ns unreadable)",
                "check that /proc is mounted");
  }
  const std::string detail = std::to_string(*slack) +
                             " ns: ignored for SCHED_FIFO threads; a loop without a priority "
                             "may wake up that much late";
  if (*slack > kDefaultTimerSlackNs) {
    return item("timer_slack", Verdict::kWarn, detail + " (above the kernel's 50000 ns)",
                "remove TimerSlackNSec= from the unit (or set it to 1000), or run the loop with "
                "--prio");
  }
  return item("timer_slack", Verdict::kOk, detail);
}

DoctorItem checkIdleStates(const HostTree& host) {
  const auto driver = host.firstLine("/sys/devices/system/cpu/cpuidle/current_driver");
  const bool dev = host.exists("/dev/cpu_dma_latency");
  const std::string fix =
      "run the loop as root (it holds /dev/cpu_dma_latency at 0 us), or add "
      "processor.max_cstate=1 intel_idle.max_cstate=0 (x86) to the kernel command line";
  if (!driver || *driver == "none") {
    return item("idle_states", Verdict::kOk,
                "no cpuidle driver: no idle state to wake up from" +
                    std::string(dev ? "; /dev/cpu_dma_latency present" : ""));
  }
  if (const auto cmdline = host.firstLine("/proc/cmdline");
      cmdline && (cmdline->find("max_cstate=") != std::string::npos ||
                  cmdline->find("idle=poll") != std::string::npos ||
                  cmdline->find("cpuidle.off=1") != std::string::npos)) {
    return item("idle_states", Verdict::kOk,
                "cpuidle driver " + *driver + ", limited on the kernel command line");
  }
  if (!dev) {
    return item("idle_states", Verdict::kWarn,
                "cpuidle driver " + *driver + " and no /dev/cpu_dma_latency to hold it off",
                "add processor.max_cstate=1 intel_idle.max_cstate=0 (x86) or cpuidle.off=1 to the "
                "kernel command line");
  }
  if (!host.writable("/dev/cpu_dma_latency")) {
    return item("idle_states", Verdict::kWarn,
                "cpuidle driver " + *driver +
                    "; /dev/cpu_dma_latency is not writable by this user, so deep idle states "
                    "stay on",
                fix);
  }
  return item("idle_states", Verdict::kOk,
              "cpuidle driver " + *driver +
                  "; /dev/cpu_dma_latency writable: a process holding 0 us keeps the CPUs out "
                  "of deep idle states (cyclictest -m, hc-bench jitter)");
}

DoctorItem checkSwap(const HostTree& host) {
  const auto text = host.read("/proc/swaps");
  if (!text) return item("swap", Verdict::kOk, "no /proc/swaps (no swap support)");
  std::istringstream in(*text);
  std::string line;
  std::getline(in, line);  // Filename Type Size Used Priority
  std::vector<std::string> areas;
  while (std::getline(in, line)) {
    const auto w = words(line);
    if (!w.empty()) areas.push_back(w[0] + (w.size() > 2 ? " (" + w[2] + " KiB)" : ""));
  }
  if (areas.empty()) return item("swap", Verdict::kOk, "no swap");
  std::string list;
  for (const auto& a : areas) list += (list.empty() ? "" : ", ") + a;
  return item("swap", Verdict::kWarn,
              "swap on: " + list +
                  "; the loop's memory is locked, but other processes paging cost I/O and "
                  "latency",
              "swapoff -a, and remove the swap lines from /etc/fstab");
}

std::vector<DoctorItem> checkCanInterface(const HostTree& host, const std::string& iface, int cpu,
                                          std::int64_t bitrate,
                                          const std::optional<std::string>& ip_details) {
  std::vector<DoctorItem> out;
  const std::string sys = "/sys/class/net/" + iface;
  if (!host.exists(sys)) {
    out.push_back(item("can.link", Verdict::kFail, "no interface " + iface + " (/sys/class/net)",
                       "load the adapter's driver (dmesg | grep -i can), or pass the right "
                       "--iface (ip -br link)"));
    return out;
  }

  // the link: type, up, and what ip says about the bus
  const auto type = host.firstLine(sys + "/type");
  const auto flags_line = host.firstLine(sys + "/flags");
  const auto mtu = host.firstLine(sys + "/mtu");
  unsigned long flags = 0;
  if (flags_line) flags = std::strtoul(flags_line->c_str(), nullptr, 16);
  const IpLinkInfo ip = ip_details ? parseIpDetails(*ip_details) : IpLinkInfo{};
  const bool virtual_can = ip.kind == "vcan" || ip.kind == "vxcan";
  const std::string up_fix = "ip link set " + iface + " up type can bitrate " +
                             std::to_string(bitrate > 0 ? bitrate : 1'000'000) + " restart-ms 0";
  std::string detail = "type " + type.value_or("?") + ", mtu " + mtu.value_or("?") +
                       (mtu && *mtu == "72" ? " (CAN FD)" : "");
  if (!type || toInt(*type).value_or(-1) != kArphrdCan) {
    out.push_back(item("can.link", Verdict::kFail, iface + " is not a CAN interface: " + detail,
                       "pass the CAN interface (--iface; ip -br link shows link/can)"));
  } else if ((flags & kIffUp) == 0) {
    out.push_back(item("can.link", Verdict::kFail, iface + " is down: " + detail, up_fix));
  } else if (!ip_details) {
    out.push_back(item(
        "can.link", bitrate > 0 ? Verdict::kWarn : Verdict::kOk,
        iface + " up, " + detail + "; bit rate and bus state not read (no `ip -details` output)",
        "install iproute2 and run doctor on the host itself"));
  } else if (virtual_can) {
    out.push_back(item("can.link", Verdict::kWarn,
                       iface + " up, " + detail + ", virtual (" + ip.kind +
                           "): no bus, no bit rate; for tests only",
                       "pass the interface of the CAN adapter the drives are on (--iface)"));
  } else {
    detail += ", bus state " + (ip.can_state.empty() ? std::string("?") : ip.can_state) +
              ", bit rate " + (ip.bitrate > 0 ? std::to_string(ip.bitrate) : std::string("?")) +
              (ip.dbitrate > 0 ? ", data bit rate " + std::to_string(ip.dbitrate) : "") +
              (ip.restart_ms >= 0 ? ", restart-ms " + std::to_string(ip.restart_ms) : "");
    const std::string bus_fix =
        "check the wiring, 120 Ohm termination at both ends and that every node uses the same "
        "bit rate; then ip link set " +
        iface + " type can restart";
    if (ip.can_state == "BUS-OFF" || ip.can_state == "STOPPED") {
      out.push_back(item("can.link", Verdict::kFail, iface + " " + detail, bus_fix));
    } else if (bitrate > 0 && ip.bitrate != bitrate) {
      out.push_back(item("can.link", Verdict::kFail,
                         iface + " " + detail + ", expected " + std::to_string(bitrate),
                         "ip link set " + iface + " down; " + up_fix));
    } else if (ip.can_state == "ERROR-WARNING" || ip.can_state == "ERROR-PASSIVE") {
      out.push_back(
          item("can.link", Verdict::kWarn, iface + " " + detail + ": errors on the bus", bus_fix));
    } else if (ip.can_state != "ERROR-ACTIVE") {
      out.push_back(item("can.link", Verdict::kWarn,
                         iface + " " + detail + ": not a CAN controller ip knows",
                         "check with ip -details link show " + iface));
    } else {
      out.push_back(item("can.link", Verdict::kOk, iface + " up, " + detail));
    }
  }

  // the transmit queue
  const auto qlen_line = host.firstLine(sys + "/tx_queue_len");
  const std::int64_t qlen = qlen_line ? toInt(*qlen_line).value_or(-1) : -1;
  const std::string q_fix = "ip link set " + iface + " txqueuelen 10";
  if (qlen < 0) {
    out.push_back(item("can.txqueuelen", Verdict::kWarn, "tx_queue_len unreadable", q_fix));
  } else if (qlen > kMaxTxQueueLen) {
    out.push_back(item("can.txqueuelen", Verdict::kWarn,
                       std::to_string(qlen) +
                           " frames: after a bus stall, stale commands of many cycles would go "
                           "out late, one after the other",
                       q_fix + " (up to 64)"));
  } else if (qlen < kMinTxQueueLen) {
    out.push_back(item("can.txqueuelen", Verdict::kWarn,
                       std::to_string(qlen) + " frames: less than one cycle's frames (ENOBUFS)",
                       q_fix));
  } else {
    out.push_back(item("can.txqueuelen", Verdict::kOk, std::to_string(qlen) + " frames"));
  }

  // the IRQ: /proc/interrupts lines naming the interface, its device or its driver
  if (virtual_can) {
    out.push_back(item("can.irq", Verdict::kOk, "virtual interface: no IRQ"));
    return out;
  }
  std::vector<std::string> names = {iface};
  if (auto dev = host.linkName(sys + "/device")) names.push_back(*dev);
  if (auto drv = host.linkName(sys + "/device/driver")) names.push_back(*drv);
  const auto real = host.resolve(sys);
  const bool usb = real && real->find("/usb") != std::string::npos;
  std::vector<std::pair<int, std::string>> irqs;  // number, affinity
  if (const auto interrupts = host.read("/proc/interrupts")) {
    std::istringstream in(*interrupts);
    std::string line;
    while (std::getline(in, line)) {
      const auto w = words(line);
      if (w.empty() || w[0].back() != ':') continue;
      const auto n = toInt(std::string_view(w[0]).substr(0, w[0].size() - 1));
      if (!n) continue;  // NMI:, LOC:, ...
      bool match = false;
      for (std::size_t i = 1; i < w.size() && !match; ++i) {
        for (const auto& name : names) {
          // device fields may be "can0," or "spi0.0" or "mcp251xfd"
          std::string token = w[i];
          while (!token.empty() && token.back() == ',') token.pop_back();
          if (token == name) match = true;
        }
      }
      if (!match) continue;
      const auto aff = host.firstLine("/proc/irq/" + std::to_string(*n) + "/smp_affinity_list");
      irqs.emplace_back(static_cast<int>(*n), aff.value_or("?"));
    }
  }
  std::string named;
  for (const auto& n : names) named += (named.empty() ? "" : ", ") + n;
  if (irqs.empty()) {
    if (usb) {
      out.push_back(item("can.irq", Verdict::kWarn,
                         iface + " is a USB adapter: its frames come through the USB host "
                                 "controller's IRQ and polling, with more latency and jitter",
                         "prefer an SPI, PCIe or on-chip CAN controller for the loop; else put "
                         "the USB host controller's IRQ near the loop's CPU"));
    } else {
      out.push_back(item("can.irq", Verdict::kWarn, "no /proc/interrupts line names " + named,
                         "find it: grep -i can /proc/interrupts; then echo <loop CPU> > "
                         "/proc/irq/<N>/smp_affinity_list"));
    }
    return out;
  }
  const auto loop_cpus = judgedCpus(host, cpu);
  std::string list;
  std::vector<int> off;
  for (const auto& [n, aff] : irqs) {
    list += (list.empty() ? "" : "; ") + std::string("IRQ ") + std::to_string(n) +
            " smp_affinity_list " + aff;
    const auto cpus = parseCpuList(aff);
    bool near = false;
    for (int c : loop_cpus) near = near || (cpus && contains(*cpus, c));
    if (!near) off.push_back(n);
  }
  if (loop_cpus.empty()) {
    out.push_back(
        item("can.irq", Verdict::kOk, list + "; no loop CPU to judge it against (--cpu N)"));
  } else if (!off.empty()) {
    out.push_back(item("can.irq", Verdict::kWarn,
                       list + ": not on the loop's CPU " + cpuListText(loop_cpus) +
                           ", so its frames wait for another CPU",
                       "echo " + std::to_string(loop_cpus.front()) + " > /proc/irq/" +
                           std::to_string(off.front()) +
                           "/smp_affinity_list (the loop's CPU or a neighbour sharing its "
                           "cache); on PREEMPT_RT give its irq/" +
                           std::to_string(off.front()) +
                           "-* thread a priority above the loop's (chrt -f -p)"));
  } else {
    out.push_back(item("can.irq", Verdict::kOk, list + ", on the loop's CPU"));
  }
  return out;
}

DoctorReport runDoctor(const DoctorOptions& o) {
  const HostTree host(o.root);
  DoctorReport r;
  r.root = o.root;
  r.items.push_back(checkKernel(host));
  r.items.push_back(checkLoopCpu(host, o.cpu));
  r.items.push_back(checkIsolatedCpus(host, o.cpu));
  r.items.push_back(checkNohzFull(host, o.cpu));
  r.items.push_back(checkSmt(host, o.cpu));
  r.items.push_back(checkGovernor(host, o.cpu));
  r.items.push_back(checkRtThrottling(host));
  r.items.push_back(checkMemlock(host));
  r.items.push_back(checkRtprio(host, o.prio));
  r.items.push_back(checkTimerSlack(host));
  r.items.push_back(checkIdleStates(host));
  r.items.push_back(checkSwap(host));
  if (!o.iface.empty()) {
    std::optional<std::string> ip = o.ip_details;
    if (!ip && host.isHost() && app::findExecutable("ip")) {
      if (auto dir = app::TempDir::create("hc-doctor-")) {
        app::ProcessOptions po;
        po.stdout_path = dir->file("ip.txt");
        po.stderr_path = dir->file("ip.err");
        auto run = app::runProcess({"ip", "-details", "link", "show", "dev", o.iface}, po);
        if (run && run->success()) {
          if (auto text = app::readFile(po.stdout_path)) ip = std::move(*text);
        }
      }
    }
    for (auto& it : checkCanInterface(host, o.iface, o.cpu, o.bitrate, ip)) {
      r.items.push_back(std::move(it));
    }
  }
  return r;
}

int DoctorReport::count(Verdict v) const noexcept {
  return static_cast<int>(std::count_if(items.begin(), items.end(),
                                        [v](const DoctorItem& i) { return i.verdict == v; }));
}

std::string DoctorReport::text() const {
  std::string s = "hc-bench doctor: is this host ready for the real-time loop?" +
                  (root == "/" ? std::string() : " (root " + root + ")") + "\n";
  for (const auto& i : items) {
    char head[64];
    std::snprintf(head, sizeof head, "  %-4s  %-15s ", verdictName(i.verdict), i.name.c_str());
    s += head + i.detail + "\n";
    if (!i.fix.empty()) s += "        fix: " + i.fix + "\n";
  }
  const int fails = count(Verdict::kFail);
  s += "summary: " + std::to_string(count(Verdict::kOk)) + " OK, " +
       std::to_string(count(Verdict::kWarn)) + " WARN, " + std::to_string(fails) + " FAIL";
  s += fails > 0 ? ": not ready for the loop, fix the FAILs first\n"
                 : (count(Verdict::kWarn) > 0 ? ": ready, with the WARNs to weigh\n" : ": ready\n");
  return s;
}

std::string DoctorReport::json() const {
  nlohmann::json j;
  j["root"] = root;
  j["items"] = nlohmann::json::array();
  for (const auto& i : items) {
    j["items"].push_back({{"name", i.name},
                          {"verdict", verdictName(i.verdict)},
                          {"detail", i.detail},
                          {"fix", i.fix}});
  }
  j["ok"] = count(Verdict::kOk);
  j["warn"] = count(Verdict::kWarn);
  j["fail"] = count(Verdict::kFail);
  return j.dump(2) + "\n";
}

// ---- command line -------------------------------------------------------------

Expected<DoctorOptions> parseDoctorArgs(const std::vector<std::string>& args, bool& help) {
  DoctorOptions o;
  app::ArgReader in(args);
  while (!in.done()) {
    const app::Arg a = in.next();
    if (!a.isOption()) return fail(app::usageError("unexpected argument '" + a.text + "'"));
    const auto integer = [&](std::int64_t lo, std::int64_t hi) -> Expected<std::int64_t> {
      auto text = in.value(a);
      if (!text) return fail(text.error());
      return app::parseInteger(a.name, *text, lo, hi);
    };
    if (a.name == "--help" || a.name == "-h") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      help = true;
    } else if (a.name == "--iface") {
      auto v = in.value(a);
      if (!v) return fail(v.error());
      // also a path component under /sys/class/net: Linux's name rule keeps it one
      auto name = app::parseInterfaceName(a.name, *v);
      if (!name) return fail(name.error());
      o.iface = *name;
    } else if (a.name == "--cpu") {
      auto v = integer(0, 1023);
      if (!v) return fail(v.error());
      o.cpu = static_cast<int>(*v);
    } else if (a.name == "--prio") {
      auto v = integer(1, 99);
      if (!v) return fail(v.error());
      o.prio = static_cast<int>(*v);
    } else if (a.name == "--bitrate") {
      auto v = integer(1'000, 1'000'000);
      if (!v) return fail(v.error());
      o.bitrate = *v;
    } else if (a.name == "--root") {
      auto v = in.value(a);
      if (!v) return fail(v.error());
      std::error_code ec;
      if (!fs::is_directory(*v, ec)) {
        return fail(app::usageError("option --root: '" + *v + "' is not a directory"));
      }
      o.root = *v;
    } else if (a.name == "--json") {
      auto v = in.value(a);
      if (!v) return fail(v.error());
      o.json_path = *v;
    } else if (a.name == "--strict") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      o.strict = true;
    } else {
      return fail(app::usageError("unknown option " + a.name));
    }
  }
  return o;
}

std::string doctorUsageText() {
  return "usage: hc-bench doctor [OPTIONS]\n"
         "\n"
         "Checks that this host is ready to run the loop under PREEMPT_RT: the kernel,\n"
         "isolated CPUs, nohz_full, SMT, the frequency governor, RT throttling, the\n"
         "memlock and rtprio limits, timer slack, idle states, swap, and with --iface\n"
         "the CAN interface (link, bus state, bit rate, txqueuelen, IRQ affinity).\n"
         "Each item is OK, WARN or FAIL; every item that is not OK has its fix.\n"
         "The limits are those of this process: run it as the user (or with the\n"
         "limits) the loop will have.\n"
         "\n"
         "options:\n"
         "  --cpu N                the loop's CPU (default: judge the isolated CPUs)\n"
         "  --prio N               the loop's SCHED_FIFO priority 1 .. 99 (default 80)\n"
         "  --iface NAME           also check this CAN interface (e.g. can0)\n"
         "  --bitrate N            the bit rate the bus must run at [bit/s]\n"
         "  --json FILE            write the report as JSON ('-': to stdout, no text)\n"
         "  --strict               exit 1 if an item FAILs\n"
         "  --root DIR             read /proc, /sys and /dev under DIR (for tests)\n"
         "  -h, --help             this text\n"
         "\n"
         "Exit code: 0 (also with FAILs, unless --strict), 1 = a FAIL under --strict or\n"
         "the JSON not written, 2 = bad command line.\n";
}

int doctorMain(const std::vector<std::string>& args) {
  bool help = false;
  auto o = parseDoctorArgs(args, help);
  if (!o) return app::usageFailure("hc-bench", "doctor: " + o.error().message, "hc-bench doctor");
  if (help) {
    std::fputs(doctorUsageText().c_str(), stdout);
    return app::kExitOk;
  }
  const DoctorReport r = runDoctor(*o);
  if (o->json_path == "-") {
    std::fputs(r.json().c_str(), stdout);
  } else {
    std::fputs(r.text().c_str(), stdout);
    if (!o->json_path.empty()) {
      if (auto w = app::writeFile(o->json_path, r.json()); !w) {
        std::fflush(stdout);
        return app::errorExit("hc-bench", w.error().message, app::kExitFailure);
      }
    }
  }
  return o->strict && r.count(Verdict::kFail) > 0 ? app::kExitFailure : app::kExitOk;
}

}  // namespace hc::bench
