#include "hc/rt/rt_setup.hpp"

#include <fcntl.h>
#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>

namespace hc {

namespace {

std::string limitText(int resource) {
  rlimit rl{};
  if (getrlimit(resource, &rl) != 0) return "unknown";
  if (rl.rlim_cur == RLIM_INFINITY) return "unlimited";
  return std::to_string(static_cast<unsigned long long>(rl.rlim_cur));
}

std::string cpuListText(const std::vector<int>& cpus) {
  std::string s;
  for (std::size_t i = 0; i < cpus.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(cpus[i]);
  }
  return s.empty() ? "none" : s;
}

std::string readFirstLine(const char* path) {
  std::ifstream f(path);
  std::string line;
  if (f) std::getline(f, line);
  return line;
}

// Records a step. Under kEnforce a failed step ends the set-up with its message.
struct Recorder {
  RtPolicy policy;
  RtReport report;
  bool failed = false;
  std::string failure;

  void ok(const std::string& name, const std::string& detail) {
    report.items.push_back({name, true, detail});
  }
  void no(const std::string& name, const std::string& detail) {
    report.items.push_back({name, false, detail});
    if (policy == RtPolicy::kEnforce && !failed) {
      failed = true;
      failure = "real-time set-up (policy enforce): " + name + ": " + detail;
    }
  }
};

__attribute__((noinline)) std::size_t touchStack(std::size_t bytes) noexcept {
  // alloca: the pages must be below this frame, on this thread's stack
  auto* p = static_cast<volatile unsigned char*>(__builtin_alloca(bytes));
  const long page = sysconf(_SC_PAGESIZE) > 0 ? sysconf(_SC_PAGESIZE) : 4096;
  for (std::size_t i = 0; i < bytes; i += static_cast<std::size_t>(page)) p[i] = 0;
  if (bytes > 0) p[bytes - 1] = 0;
  return bytes;
}

// The PM QoS request lasts as long as the file stays open: for the process.
int g_dma_latency_fd = -1;

}  // namespace

bool holdsCpuDmaLatency() noexcept { return g_dma_latency_fd >= 0; }

std::size_t prefaultStack(std::size_t bytes) noexcept {
  if (bytes == 0) return 0;
  pthread_attr_t attr;
  std::size_t stack_size = 0;
  if (pthread_getattr_np(pthread_self(), &attr) == 0) {
    void* addr = nullptr;
    pthread_attr_getstack(&attr, &addr, &stack_size);
    pthread_attr_destroy(&attr);
  }
  constexpr std::size_t kKeep = 64u << 10;
  if (stack_size > kKeep && bytes > stack_size - kKeep) bytes = stack_size - kKeep;
  if (stack_size != 0 && stack_size <= kKeep) return 0;
  return touchStack(bytes);
}

std::vector<int> allowedCpus() {
  std::vector<int> cpus;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return cpus;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &set)) cpus.push_back(c);
  }
  return cpus;
}

bool RtReport::allApplied() const {
  for (const auto& it : items) {
    if (!it.applied) return false;
  }
  return true;
}

std::string RtReport::summary() const {
  std::string s;
  for (const auto& it : items) {
    s += it.applied ? "  ok  " : "  NO  ";
    s += it.name + ": " + it.detail + "\n";
  }
  s +=
      std::string("  --  kernel: ") + (preempt_rt ? "PREEMPT_RT" : "not PREEMPT_RT") +
      ", sched_rt_runtime_us = " +
      (rt_runtime_us == -2 ? std::string("unknown") : std::to_string(rt_runtime_us)) +
      (rt_runtime_us >= 0 ? " (RT throttling on: a runaway RT thread is paused each second)" : "") +
      "\n";
  return s;
}

namespace {
std::string jsonEscape(const std::string& in) {
  std::string out;
  for (char c : in) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out;
}
}  // namespace

std::string RtReport::toJson() const {
  std::string s = std::string("{\"preempt_rt\":") + (preempt_rt ? "true" : "false") +
                  ",\"rt_runtime_us\":" + std::to_string(rt_runtime_us) + ",\"items\":[";
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) s += ',';
    s += "{\"name\":\"" + jsonEscape(items[i].name) +
         "\",\"applied\":" + (items[i].applied ? "true" : "false") + ",\"detail\":\"" +
         jsonEscape(items[i].detail) + "\"}";
  }
  return s + "]}";
}

Expected<RtReport> configureRealtime(const RtConfig& c) {
  // configuration errors first: they fail whatever the policy
  if (c.sched_priority != 0) {
    const int lo = sched_get_priority_min(SCHED_FIFO);
    const int hi = sched_get_priority_max(SCHED_FIFO);
    if (c.sched_priority < lo || c.sched_priority > hi) {
      return fail(StatusCode::kInvalidArgument,
                  "real-time set-up: sched_priority " + std::to_string(c.sched_priority) +
                      " is outside SCHED_FIFO's range " + std::to_string(lo) + ".." +
                      std::to_string(hi) + " (0 leaves the scheduling policy alone)");
    }
  }
  const std::vector<int> allowed = allowedCpus();
  for (int cpu : c.cpus) {
    bool ok = false;
    for (int a : allowed) ok = ok || a == cpu;
    if (!ok) {
      return fail(StatusCode::kInvalidArgument,
                  "real-time set-up: CPU " + std::to_string(cpu) +
                      " is not available to this process (allowed: " + cpuListText(allowed) + ", " +
                      std::to_string(sysconf(_SC_NPROCESSORS_ONLN)) + " online)");
    }
  }

  Recorder r{c.policy, {}, false, {}};

  if (c.tune_malloc) {
    const int a = mallopt(M_TRIM_THRESHOLD, -1);
    const int b = mallopt(M_MMAP_MAX, 0);
    if (a == 1 && b == 1) {
      r.ok("malloc_tuning", "M_TRIM_THRESHOLD = -1, M_MMAP_MAX = 0");
    } else {
      r.no("malloc_tuning",
           "mallopt refused: the process does not use glibc's malloc (a sanitizer's or a "
           "replacement allocator)");
    }
  }
  if (r.failed) return fail(StatusCode::kUnavailable, r.failure);

  if (c.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.ok("mlockall", "MCL_CURRENT | MCL_FUTURE");
    } else {
      const int e = errno;
      r.no("mlockall",
           std::string(std::strerror(e)) + " (memlock limit " + limitText(RLIMIT_MEMLOCK) +
               " bytes): run as root or with CAP_IPC_LOCK, or raise the limit: 'ulimit -l "
               "unlimited', or '@realtime - memlock unlimited' in /etc/security/limits.conf "
               "(LimitMEMLOCK=infinity under systemd)");
    }
  }
  if (r.failed) return fail(StatusCode::kPermissionDenied, r.failure);

  if (c.heap_reserve_bytes > 0) {
    auto* p = static_cast<unsigned char*>(std::malloc(c.heap_reserve_bytes));
    if (p == nullptr) {
      r.no("heap_reserve", "could not allocate " + std::to_string(c.heap_reserve_bytes) + " bytes");
    } else {
      const long page = sysconf(_SC_PAGESIZE) > 0 ? sysconf(_SC_PAGESIZE) : 4096;
      for (std::size_t i = 0; i < c.heap_reserve_bytes; i += static_cast<std::size_t>(page)) {
        static_cast<volatile unsigned char*>(p)[i] = 1;
      }
      std::free(p);
      r.ok("heap_reserve",
           std::to_string(c.heap_reserve_bytes >> 10) + " KiB touched" +
               (c.tune_malloc ? " and kept in the heap"
                              : " (may be returned to the OS: tune_malloc is off)"));
    }
  }
  if (r.failed) return fail(StatusCode::kUnavailable, r.failure);

  if (!c.cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int cpu : c.cpus) CPU_SET(cpu, &set);
    const int e = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (e == 0) {
      r.ok("affinity", "calling thread pinned to CPU " + cpuListText(c.cpus));
    } else {
      r.no("affinity", std::string(std::strerror(e)) + " pinning to CPU " + cpuListText(c.cpus) +
                           " (a cpuset/cgroup may exclude it)");
    }
  }
  if (r.failed) return fail(StatusCode::kPermissionDenied, r.failure);

  if (c.sched_priority != 0) {
    sched_param sp{};
    sp.sched_priority = c.sched_priority;
    const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (e == 0) {
      r.ok("sched_fifo",
           "calling thread at SCHED_FIFO priority " + std::to_string(c.sched_priority));
    } else {
      r.no(
          "sched_fifo",
          std::string(std::strerror(e)) + " setting SCHED_FIFO " +
              std::to_string(c.sched_priority) + " (rtprio limit " + limitText(RLIMIT_RTPRIO) +
              "): run as root or with CAP_SYS_NICE, or raise the limit: '@realtime - rtprio 98' in "
              "/etc/security/limits.conf (LimitRTPRIO=98 under systemd; in a container "
              "--cap-add SYS_NICE)");
    }
  }
  if (r.failed) return fail(StatusCode::kPermissionDenied, r.failure);

  if (c.stack_prefault_bytes > 0) {
    const std::size_t done = prefaultStack(c.stack_prefault_bytes);
    if (done == c.stack_prefault_bytes) {
      r.ok("stack_prefault", std::to_string(done >> 10) + " KiB of the calling thread's stack");
    } else {
      r.no("stack_prefault", "only " + std::to_string(done >> 10) + " KiB of " +
                                 std::to_string(c.stack_prefault_bytes >> 10) +
                                 " KiB: the thread's stack is smaller; give it a larger stack");
    }
  }
  if (r.failed) return fail(StatusCode::kUnavailable, r.failure);

  if (c.hold_cpu_dma_latency) {
    if (g_dma_latency_fd >= 0) {
      r.ok("cpu_dma_latency", "already held at 0 us by this process");
    } else {
      const int fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
      const std::int32_t zero = 0;
      if (fd >= 0 && write(fd, &zero, sizeof zero) == static_cast<ssize_t>(sizeof zero)) {
        g_dma_latency_fd = fd;
        r.ok("cpu_dma_latency", "held at 0 us (no deep idle states) while the process runs");
      } else {
        const int e = errno;
        if (fd >= 0) close(fd);
        r.no("cpu_dma_latency", std::string(std::strerror(e)) +
                                    " opening /dev/cpu_dma_latency: it needs root (or write "
                                    "access to the device); wake-ups from deep idle states "
                                    "stay slower");
      }
    }
  }
  if (r.failed) return fail(StatusCode::kPermissionDenied, r.failure);

  r.report.preempt_rt = readFirstLine("/sys/kernel/realtime") == "1";
  const std::string rt_runtime = readFirstLine("/proc/sys/kernel/sched_rt_runtime_us");
  if (!rt_runtime.empty()) r.report.rt_runtime_us = std::strtol(rt_runtime.c_str(), nullptr, 10);
  return std::move(r.report);
}

}  // namespace hc
