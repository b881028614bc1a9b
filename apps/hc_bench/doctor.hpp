#pragma once
/// hc-bench doctor: is this host ready to run the coupling loop under PREEMPT_RT?
/// One verdict per item (kernel, isolated CPUs, nohz_full, SMT, frequency
/// governor, RT throttling, memlock and rtprio limits, timer slack, idle states,
/// swap, and with --iface the CAN interface: link, bit rate, txqueuelen, IRQ
/// affinity), each OK, WARN or FAIL, and for every item that is not OK the fix in
/// one line. Everything is read from /proc, /sys and /dev under a root prefix (a
/// fixture tree in the tests) and from `ip -details link show`. Setup only.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::bench {

enum class Verdict { kOk, kWarn, kFail };

/// "OK", "WARN", "FAIL".
const char* verdictName(Verdict v) noexcept;

struct DoctorItem {
  std::string name;  ///< "kernel", "isolcpus", "can.irq", ...
  Verdict verdict = Verdict::kOk;
  std::string detail;  ///< what was found
  std::string fix;     ///< one line; empty when OK
};

struct DoctorOptions {
  std::string root = "/";    ///< prefix of /proc, /sys and /dev (a fixture tree in the tests)
  std::string iface;         ///< the CAN interface to check; empty: no CAN items
  int cpu = -1;              ///< the loop's CPU; -1: not given (judged on the isolated CPUs)
  int prio = 80;             ///< the loop's SCHED_FIFO priority, checked against RLIMIT_RTPRIO
  std::int64_t bitrate = 0;  ///< the bus's bit rate [bit/s] the interface must have; 0: any
  std::string json_path;     ///< write the report as JSON here; "-": stdout, instead of the text
  bool strict = false;       ///< exit 1 when an item FAILs
  /// The output of `ip -details link show dev IFACE`; unset: doctor runs ip itself
  /// when the root is "/" (with another root there is no such output to read).
  std::optional<std::string> ip_details;
};

struct DoctorReport {
  std::string root;
  std::vector<DoctorItem> items;

  int count(Verdict v) const noexcept;
  /// One line per item ("  FAIL  memlock   ..."), its fix below it, then a summary.
  std::string text() const;
  /// {"root":..,"items":[{"name","verdict","detail","fix"}],"ok":n,"warn":n,"fail":n}.
  std::string json() const;
};

/// The host's files seen under a root prefix: path("/proc/swaps") is
/// "<root>/proc/swaps". Setup only.
class HostTree {
 public:
  explicit HostTree(std::string root);

  const std::string& root() const noexcept { return root_; }
  /// True when the root is "/" (the real host).
  bool isHost() const noexcept { return root_.empty(); }
  std::string path(std::string_view absolute) const;
  /// The whole file (at most 4 MiB), or nullopt if it is missing or unreadable.
  std::optional<std::string> read(std::string_view absolute) const;
  /// The first line, without surrounding white space.
  std::optional<std::string> firstLine(std::string_view absolute) const;
  bool exists(std::string_view absolute) const;
  /// This process may open it for writing (access(W_OK)).
  bool writable(std::string_view absolute) const;
  /// The path it resolves to, relative to the root ("/sys/devices/.../net/can0").
  std::optional<std::string> resolve(std::string_view absolute) const;
  /// The last component of the symlink's target ("mcp251xfd" for .../driver).
  std::optional<std::string> linkName(std::string_view absolute) const;

 private:
  std::string root_;  ///< "" for "/", else without a trailing '/'
};

/// "0-2,5" -> {0, 1, 2, 5}; "" and "(null)" -> {}; nullopt if malformed.
std::optional<std::vector<int>> parseCpuList(std::string_view text);

/// What `ip -details link show` says about a CAN interface.
struct IpLinkInfo {
  std::string kind;           ///< "can", "vcan", ... (the line after link/can); empty: unknown
  std::string can_state;      ///< "ERROR-ACTIVE", "ERROR-WARNING", "ERROR-PASSIVE", "BUS-OFF", ...
  std::int64_t bitrate = 0;   ///< [bit/s]; 0: not shown
  std::int64_t dbitrate = 0;  ///< CAN FD data phase [bit/s]; 0: not shown
  std::int64_t restart_ms = -1;  ///< -1: not shown
};
IpLinkInfo parseIpDetails(std::string_view text);

// The items, each on its own so that the tests can judge them on fixture trees.
DoctorItem checkKernel(const HostTree& host);
DoctorItem checkLoopCpu(const HostTree& host, int cpu);
DoctorItem checkIsolatedCpus(const HostTree& host, int cpu);
DoctorItem checkNohzFull(const HostTree& host, int cpu);
DoctorItem checkSmt(const HostTree& host, int cpu);
DoctorItem checkGovernor(const HostTree& host, int cpu);
DoctorItem checkRtThrottling(const HostTree& host);
DoctorItem checkMemlock(const HostTree& host);
DoctorItem checkRtprio(const HostTree& host, int prio);
DoctorItem checkTimerSlack(const HostTree& host);
DoctorItem checkIdleStates(const HostTree& host);
DoctorItem checkSwap(const HostTree& host);
/// can.link, can.txqueuelen and can.irq for `iface`.
std::vector<DoctorItem> checkCanInterface(const HostTree& host, const std::string& iface, int cpu,
                                          std::int64_t bitrate,
                                          const std::optional<std::string>& ip_details);

/// Every item for the options (ip is run here when needed, see ip_details).
DoctorReport runDoctor(const DoctorOptions& options);

/// `hc-bench doctor [OPTIONS]`: the arguments after "doctor". Errors are
/// kInvalidArgument and name the option; `help` is set by -h / --help.
Expected<DoctorOptions> parseDoctorArgs(const std::vector<std::string>& args, bool& help);
std::string doctorUsageText();

/// The whole subcommand: parse, check, print (or write JSON); returns the exit
/// code (0, or 1 with --strict and a FAIL, 2 for a bad command line).
int doctorMain(const std::vector<std::string>& args);

}  // namespace hc::bench
