#pragma once
/// Real-time process and thread set-up. Setup only: call once, before the loop.
///
/// configureRealtime() applies, in this order:
///  1. malloc tuning (process): mallopt(M_TRIM_THRESHOLD, -1) and
///     mallopt(M_MMAP_MAX, 0), so freed memory stays in the heap and no
///     allocation is served by a fresh mmap (which would page-fault later);
///  2. mlockall(MCL_CURRENT | MCL_FUTURE) (process);
///  3. a heap reserve (process): allocate, touch and free `heap_reserve_bytes`,
///     so later setup allocations reuse locked, already-faulted pages;
///  4. CPU affinity of the calling thread;
///  5. SCHED_FIFO at `sched_priority` for the calling thread;
///  6. stack prefault of the calling thread (`stack_prefault_bytes`);
///  7. optionally, /dev/cpu_dma_latency held at 0 µs for the rest of the process
///     (keeps CPUs out of deep idle states, as cyclictest does; needs root).
/// It also reports, without acting, whether the kernel is PREEMPT_RT and whether
/// RT throttling (sched_rt_runtime_us) is on.
///
/// Policy: kEnforce fails at the first step that cannot be applied, with the
/// reason and the fix (limits.conf, capabilities, ...); kBestEffort applies what
/// it can and reports exactly what it could not. A configuration that is wrong
/// in itself (priority 150, a CPU that does not exist) fails under both.

#include <cstddef>
#include <string>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc {

enum class RtPolicy { kEnforce, kBestEffort };

struct RtConfig {
  RtPolicy policy = RtPolicy::kBestEffort;
  bool tune_malloc = true;                        ///< M_TRIM_THRESHOLD = -1, M_MMAP_MAX = 0
  bool lock_memory = true;                        ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t heap_reserve_bytes = 32u << 20;     ///< heap touched and kept [bytes]; 0 = none
  std::size_t stack_prefault_bytes = 256u << 10;  ///< stack touched [bytes]; 0 = none
  int sched_priority = 0;                         ///< SCHED_FIFO 1..99; 0 = leave the policy alone
  std::vector<int> cpus;                          ///< pin the calling thread; empty = leave alone
  bool hold_cpu_dma_latency = false;  ///< write 0 to /dev/cpu_dma_latency and keep it open
};

/// One step of the set-up and what became of it.
struct RtItem {
  std::string name;  ///< e.g. "mlockall", "sched_fifo", "affinity"
  bool applied = false;
  std::string detail;  ///< what was done, or why not and how to fix it
};

struct RtReport {
  std::vector<RtItem> items;
  bool preempt_rt = false;  ///< /sys/kernel/realtime reads 1
  long rt_runtime_us =
      -2;  ///< /proc/sys/kernel/sched_rt_runtime_us (-1 = no throttling, -2 = unknown)

  /// True when every requested step was applied.
  bool allApplied() const;
  /// Human summary, one line per step ("ok  mlockall: ..." / "NO  sched_fifo: ...").
  std::string summary() const;
  /// JSON: {"preempt_rt":..,"rt_runtime_us":..,"items":[{"name","applied","detail"}]}.
  std::string toJson() const;
};

/// Applies the configuration to the process and the calling thread. Setup only.
Expected<RtReport> configureRealtime(const RtConfig& config);

/// The CPUs this process may run on (sched_getaffinity). Setup only.
std::vector<int> allowedCpus();

/// Touches `bytes` of the calling thread's stack (page by page), so the loop does
/// not take page faults on its first deep call. Returns the bytes touched (capped
/// to leave 64 KiB of the stack untouched). Setup only.
std::size_t prefaultStack(std::size_t bytes) noexcept;

/// Whether this process holds /dev/cpu_dma_latency at 0 (see hold_cpu_dma_latency).
bool holdsCpuDmaLatency() noexcept;

}  // namespace hc
