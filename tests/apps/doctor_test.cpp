// Tests of hc-bench doctor: every item's verdicts (OK / WARN / FAIL) judged on
// fixture trees (a fake /proc, /sys and /dev under a temporary directory), so
// nothing depends on the machine the tests run on; then the program itself on a
// fixture root: text, JSON, --strict and the exit codes.

#include "doctor.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hc/app/args.hpp"
#include "hc/app/file.hpp"
#include "hc/app/process.hpp"

namespace hc::bench {
namespace {

namespace fs = std::filesystem;

bool has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// A fake host: files written under a temporary root.
class FakeHost {
 public:
  FakeHost() : dir_(app::TempDir::create("hc-doctor-test-").value()) {}

  // a healthy PREEMPT_RT host with CPU 3 isolated (the defaults every test edits)
  static FakeHost ready() {
    FakeHost h;
    h.put("/proc/sys/kernel/version", "#1 SMP PREEMPT_RT Debian 6.1.90-1 (2024-05-03)\n");
    h.put("/proc/sys/kernel/osrelease", "6.1.0-21-rt-amd64\n");
    h.put("/sys/kernel/realtime", "1\n");
    h.put("/sys/devices/system/cpu/online", "0-3\n");
    h.put("/sys/devices/system/cpu/isolated", "3\n");
    h.put("/sys/devices/system/cpu/nohz_full", "3\n");
    h.put("/sys/devices/system/cpu/smt/active", "0\n");
    for (int c = 0; c < 4; ++c) {
      h.put("/sys/devices/system/cpu/cpu" + std::to_string(c) + "/cpufreq/scaling_governor",
            "performance\n");
    }
    h.put("/proc/sys/kernel/sched_rt_runtime_us", "950000\n");
    h.put("/proc/sys/kernel/sched_rt_period_us", "1000000\n");
    h.limits("unlimited", "98");
    h.put("/proc/self/status", "Name:\thc-bench\nCapEff:\t0000000000000000\n");
    h.put("/proc/self/timerslack_ns", "50000\n");
    h.put("/sys/devices/system/cpu/cpuidle/current_driver", "intel_idle\n");
    h.put("/dev/cpu_dma_latency", std::string("\0\0\0\0", 4));
    h.put("/proc/cmdline", "BOOT_IMAGE=/vmlinuz root=/dev/sda1 isolcpus=3 nohz_full=3\n");
    h.put("/proc/swaps", "Filename\t\t\t\tType\t\tSize\t\tUsed\t\tPriority\n");
    return h;
  }

  void put(const std::string& path, const std::string& content) {
    const fs::path p = dir_.path() + path;
    fs::create_directories(p.parent_path());
    ASSERT_TRUE(app::writeFile(p.string(), content)) << p;
  }
  void remove(const std::string& path) { fs::remove_all(dir_.path() + path); }
  void link(const std::string& path, const std::string& target) {
    const fs::path p = dir_.path() + path;
    fs::create_directories(p.parent_path());
    fs::remove(p);
    fs::create_symlink(target, p);
  }
  void limits(const std::string& memlock, const std::string& rtprio) {
    put("/proc/self/limits",
        "Limit                     Soft Limit           Hard Limit           Units     \n"
        "Max cpu time              unlimited            unlimited            seconds   \n"
        "Max locked memory         " +
            memlock + "              " + memlock +
            "              bytes     \n"
            "Max realtime priority     " +
            rtprio + "                    " + rtprio + "                    \n");
  }
  // can0 as an SPI controller (mcp251xfd on spi0.0, IRQ 45 on CPU `irq_cpus`)
  void spiCan(const std::string& irq_cpus, const std::string& qlen = "10") {
    const std::string dev = "/sys/devices/platform/soc/spi0/spi0.0";
    put(dev + "/net/can0/type", "280\n");
    put(dev + "/net/can0/flags", "0x40c1\n");
    put(dev + "/net/can0/mtu", "16\n");
    put(dev + "/net/can0/tx_queue_len", qlen + "\n");
    put("/sys/bus/spi/drivers/mcp251xfd/.keep", "");
    link(dev + "/driver", "../../../../../bus/spi/drivers/mcp251xfd");
    link(dev + "/net/can0/device", "../../../spi0.0");
    link("/sys/class/net/can0", "../../devices/platform/soc/spi0/spi0.0/net/can0");
    put("/proc/interrupts",
        "           CPU0       CPU1       CPU2       CPU3       \n"
        "  0:         22          0          0          0   IO-APIC   2-edge      timer\n"
        " 45:      12345          0          0          0  pinctrl-bcm2835  24 Level     spi0.0\n"
        "NMI:          0          0          0          0   Non-maskable interrupts\n");
    put("/proc/irq/45/smp_affinity_list", irq_cpus + "\n");
  }

  HostTree host() const { return HostTree(dir_.path()); }
  const std::string& root() const { return dir_.path(); }

 private:
  app::TempDir dir_;
};

constexpr const char* kIpCan =
    "3: can0: <NOARP,UP,LOWER_UP,ECHO> mtu 16 qdisc pfifo_fast state UP mode DEFAULT group "
    "default qlen 10\n"
    "    link/can  promiscuity 0 minmtu 0 maxmtu 0 \n"
    "    can state ERROR-ACTIVE (berr-counter tx 0 rx 0) restart-ms 0 \n"
    "\t  bitrate 1000000 sample-point 0.750 \n"
    "\t  tq 125 prop-seg 2 phase-seg1 3 phase-seg2 2 sjw 1\n"
    "\t  mcp251xfd: tseg1 2..256 tseg2 1..128 sjw 1..128 brp 1..256 brp-inc 1\n"
    "\t  clock 40000000 numtxqueues 1 numrxqueues 1 gso_max_size 65536 gso_max_segs 65535 \n";

std::string ipWithState(const std::string& state) {
  std::string s = kIpCan;
  const auto at = s.find("ERROR-ACTIVE");
  return s.replace(at, 12, state);
}

// ---- parsing ------------------------------------------------------------------

TEST(DoctorParse, CpuLists) {
  EXPECT_EQ(parseCpuList("0-2,5\n"), (std::vector<int>{0, 1, 2, 5}));
  EXPECT_EQ(parseCpuList("3"), (std::vector<int>{3}));
  EXPECT_EQ(parseCpuList(""), std::vector<int>{});
  EXPECT_EQ(parseCpuList("(null)\n"), std::vector<int>{});
  EXPECT_EQ(parseCpuList("1,1,0"), (std::vector<int>{0, 1}));
  EXPECT_FALSE(parseCpuList("3-1"));
  EXPECT_FALSE(parseCpuList("a"));
  EXPECT_FALSE(parseCpuList("1,"));
  EXPECT_FALSE(parseCpuList("-1"));
}

TEST(DoctorParse, IpDetailsOfACanController) {
  const IpLinkInfo i = parseIpDetails(kIpCan);
  EXPECT_EQ(i.kind, "can");
  EXPECT_EQ(i.can_state, "ERROR-ACTIVE");  // the bus's, not the first line's "state UP"
  EXPECT_EQ(i.bitrate, 1'000'000);
  EXPECT_EQ(i.dbitrate, 0);
  EXPECT_EQ(i.restart_ms, 0);

  const IpLinkInfo fd = parseIpDetails(
      "4: can1: <NOARP,UP,LOWER_UP,ECHO> mtu 72 qdisc pfifo_fast state UP qlen 10\n"
      "    link/can  promiscuity 0 \n"
      "    can <FD> state ERROR-PASSIVE (berr-counter tx 128 rx 0) restart-ms 100 \n"
      "\t  bitrate 500000 sample-point 0.875 \n"
      "\t  dbitrate 2000000 dsample-point 0.750 \n");
  EXPECT_EQ(fd.can_state, "ERROR-PASSIVE");
  EXPECT_EQ(fd.bitrate, 500'000);
  EXPECT_EQ(fd.dbitrate, 2'000'000);
  EXPECT_EQ(fd.restart_ms, 100);

  const IpLinkInfo v = parseIpDetails(
      "5: vcan0: <NOARP,UP,LOWER_UP> mtu 72 qdisc noqueue state UNKNOWN qlen 1000\n"
      "    link/can  promiscuity 0 \n"
      "    vcan numtxqueues 1 numrxqueues 1 \n");
  EXPECT_EQ(v.kind, "vcan");
  EXPECT_EQ(v.can_state, "");
  EXPECT_EQ(v.bitrate, 0);
}

// ---- each item's verdicts -----------------------------------------------------

TEST(DoctorItems, Kernel) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkKernel(h.host()).verdict, Verdict::kOk);
  // the flag alone (mainline PREEMPT_RT whose uname -v says PREEMPT_DYNAMIC)
  h.put("/proc/sys/kernel/version", "#1 SMP PREEMPT_DYNAMIC Debian 6.12.1\n");
  EXPECT_EQ(checkKernel(h.host()).verdict, Verdict::kOk);
  // neither
  h.remove("/sys/kernel/realtime");
  const DoctorItem no = checkKernel(h.host());
  EXPECT_EQ(no.verdict, Verdict::kFail);
  EXPECT_TRUE(has(no.detail, "PREEMPT_DYNAMIC")) << no.detail;
  EXPECT_TRUE(has(no.fix, "linux-image-rt")) << no.fix;
  // uname -v alone
  h.put("/proc/sys/kernel/version", "#1 SMP PREEMPT_RT Debian 6.1.90-1\n");
  EXPECT_EQ(checkKernel(h.host()).verdict, Verdict::kOk);
  h.put("/sys/kernel/realtime", "0\n");
  h.put("/proc/sys/kernel/version", "#1 SMP PREEMPT Debian\n");
  EXPECT_EQ(checkKernel(h.host()).verdict, Verdict::kFail);
}

TEST(DoctorItems, LoopCpuMustBeOnline) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkLoopCpu(h.host(), 3).verdict, Verdict::kOk);
  EXPECT_EQ(checkLoopCpu(h.host(), -1).verdict, Verdict::kOk);
  const DoctorItem off = checkLoopCpu(h.host(), 7);
  EXPECT_EQ(off.verdict, Verdict::kFail);
  EXPECT_TRUE(has(off.detail, "online: 0-3")) << off.detail;
  h.remove("/sys/devices/system/cpu/online");
  EXPECT_EQ(checkLoopCpu(h.host(), 3).verdict, Verdict::kWarn);
}

TEST(DoctorItems, IsolatedCpus) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkIsolatedCpus(h.host(), 3).verdict, Verdict::kOk);
  EXPECT_EQ(checkIsolatedCpus(h.host(), -1).verdict, Verdict::kOk);
  const DoctorItem other = checkIsolatedCpus(h.host(), 1);
  EXPECT_EQ(other.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(other.fix, "--cpu 3")) << other.fix;
  h.put("/sys/devices/system/cpu/isolated", "\n");
  const DoctorItem none = checkIsolatedCpus(h.host(), 2);
  EXPECT_EQ(none.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(none.fix, "isolcpus=2 nohz_full=2 rcu_nocbs=2")) << none.fix;
  h.remove("/sys/devices/system/cpu/isolated");
  EXPECT_EQ(checkIsolatedCpus(h.host(), 2).verdict, Verdict::kWarn);
}

TEST(DoctorItems, NohzFull) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkNohzFull(h.host(), 3).verdict, Verdict::kOk);
  EXPECT_EQ(checkNohzFull(h.host(), -1).verdict, Verdict::kOk);  // judged on the isolated CPU 3
  const DoctorItem ticking = checkNohzFull(h.host(), 2);
  EXPECT_EQ(ticking.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(ticking.detail, "CPU 2 keeps its tick")) << ticking.detail;
  h.put("/sys/devices/system/cpu/nohz_full", "(null)\n");  // older kernels' "none"
  EXPECT_EQ(checkNohzFull(h.host(), 3).verdict, Verdict::kWarn);
  h.put("/sys/devices/system/cpu/nohz_full", "\n");
  EXPECT_EQ(checkNohzFull(h.host(), -1).verdict, Verdict::kWarn);
  h.put("/sys/devices/system/cpu/nohz_full", "2-3\n");
  h.put("/sys/devices/system/cpu/isolated", "2-3\n");
  EXPECT_EQ(checkNohzFull(h.host(), -1).verdict, Verdict::kOk);
}

TEST(DoctorItems, Smt) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkSmt(h.host(), 3).verdict, Verdict::kOk);  // smt/active 0
  h.put("/sys/devices/system/cpu/smt/active", "1\n");
  h.put("/sys/devices/system/cpu/cpu3/topology/thread_siblings_list", "1,3\n");
  const DoctorItem shared = checkSmt(h.host(), 3);
  EXPECT_EQ(shared.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(shared.detail, "CPU 1 shares a core")) << shared.detail;
  h.put("/sys/devices/system/cpu/isolated", "1,3\n");
  EXPECT_EQ(checkSmt(h.host(), 3).verdict, Verdict::kOk);
  h.put("/sys/devices/system/cpu/isolated", "\n");
  EXPECT_EQ(checkSmt(h.host(), -1).verdict, Verdict::kWarn);  // nothing to judge with SMT on
  h.remove("/sys/devices/system/cpu/smt");
  EXPECT_EQ(checkSmt(h.host(), 3).verdict, Verdict::kOk);
}

TEST(DoctorItems, Governor) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkGovernor(h.host(), 3).verdict, Verdict::kOk);
  EXPECT_EQ(checkGovernor(h.host(), -1).verdict, Verdict::kOk);
  h.put("/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor", "schedutil\n");
  EXPECT_EQ(checkGovernor(h.host(), 3).verdict, Verdict::kOk);  // only the loop's CPU counts
  const DoctorItem all = checkGovernor(h.host(), -1);
  EXPECT_EQ(all.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(all.detail, "CPU 1 governor schedutil")) << all.detail;
  EXPECT_TRUE(has(all.fix, "performance")) << all.fix;
  for (int c = 0; c < 4; ++c) h.remove("/sys/devices/system/cpu/cpu" + std::to_string(c));
  const DoctorItem none = checkGovernor(h.host(), -1);
  EXPECT_EQ(none.verdict, Verdict::kOk);
  EXPECT_TRUE(has(none.detail, "no cpufreq")) << none.detail;
}

TEST(DoctorItems, RtThrottling) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkRtThrottling(h.host()).verdict, Verdict::kOk);
  h.put("/proc/sys/kernel/sched_rt_runtime_us", "-1\n");
  const DoctorItem off = checkRtThrottling(h.host());
  EXPECT_EQ(off.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(off.fix, "950000")) << off.fix;
  h.put("/proc/sys/kernel/sched_rt_runtime_us", "500000\n");
  EXPECT_EQ(checkRtThrottling(h.host()).verdict, Verdict::kWarn);
  h.remove("/proc/sys/kernel/sched_rt_period_us");
  EXPECT_EQ(checkRtThrottling(h.host()).verdict, Verdict::kWarn);
}

TEST(DoctorItems, Memlock) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkMemlock(h.host()).verdict, Verdict::kOk);
  h.limits("8388608", "98");
  const DoctorItem low = checkMemlock(h.host());
  EXPECT_EQ(low.verdict, Verdict::kFail);
  EXPECT_TRUE(has(low.detail, "8388608 bytes")) << low.detail;
  EXPECT_TRUE(has(low.fix, "LimitMEMLOCK=infinity")) << low.fix;
  // CAP_IPC_LOCK (bit 14) lifts the limit
  h.put("/proc/self/status", "CapEff:\t0000000000004000\n");
  EXPECT_EQ(checkMemlock(h.host()).verdict, Verdict::kOk);
  h.put("/proc/self/status", "CapEff:\t0000000000800000\n");  // CAP_SYS_NICE only
  EXPECT_EQ(checkMemlock(h.host()).verdict, Verdict::kFail);
  h.remove("/proc/self/limits");
  EXPECT_EQ(checkMemlock(h.host()).verdict, Verdict::kWarn);
}

TEST(DoctorItems, Rtprio) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkRtprio(h.host(), 80).verdict, Verdict::kOk);
  EXPECT_EQ(checkRtprio(h.host(), 98).verdict, Verdict::kOk);
  const DoctorItem above = checkRtprio(h.host(), 99);
  EXPECT_EQ(above.verdict, Verdict::kFail);
  EXPECT_TRUE(has(above.fix, "LimitRTPRIO=99")) << above.fix;
  h.limits("unlimited", "0");
  EXPECT_EQ(checkRtprio(h.host(), 80).verdict, Verdict::kFail);
  h.put("/proc/self/status", "CapEff:\t0000000000800000\n");  // CAP_SYS_NICE (bit 23)
  EXPECT_EQ(checkRtprio(h.host(), 80).verdict, Verdict::kOk);
  h.put("/proc/self/status", "CapEff:\t000001ffffffffff\n");  // root
  EXPECT_EQ(checkRtprio(h.host(), 99).verdict, Verdict::kOk);
}

TEST(DoctorItems, TimerSlack) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkTimerSlack(h.host()).verdict, Verdict::kOk);
  h.put("/proc/self/timerslack_ns", "1\n");
  EXPECT_EQ(checkTimerSlack(h.host()).verdict, Verdict::kOk);
  h.put("/proc/self/timerslack_ns", "5000000\n");
  const DoctorItem big = checkTimerSlack(h.host());
  EXPECT_EQ(big.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(big.fix, "TimerSlackNSec")) << big.fix;
  h.remove("/proc/self/timerslack_ns");  // not the host: no prctl fallback
  EXPECT_EQ(checkTimerSlack(h.host()).verdict, Verdict::kWarn);
}

TEST(DoctorItems, IdleStates) {
  FakeHost h = FakeHost::ready();
  // limited on the command line
  h.put("/proc/cmdline", "root=/dev/sda1 processor.max_cstate=1 intel_idle.max_cstate=0\n");
  EXPECT_EQ(checkIdleStates(h.host()).verdict, Verdict::kOk);
  h.put("/proc/cmdline", "root=/dev/sda1\n");
  // /dev/cpu_dma_latency writable (a fixture file: writable by the test's user)
  EXPECT_EQ(checkIdleStates(h.host()).verdict, Verdict::kOk);
  h.remove("/dev/cpu_dma_latency");
  const DoctorItem none = checkIdleStates(h.host());
  EXPECT_EQ(none.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(none.fix, "max_cstate")) << none.fix;
  // a VM: no cpuidle driver, nothing to limit
  h.put("/sys/devices/system/cpu/cpuidle/current_driver", "none\n");
  EXPECT_EQ(checkIdleStates(h.host()).verdict, Verdict::kOk);
  h.remove("/sys/devices/system/cpu/cpuidle");
  EXPECT_EQ(checkIdleStates(h.host()).verdict, Verdict::kOk);
}

// /dev/cpu_dma_latency present but not writable by this user. Root writes any
// file, so as root (CI) the check runs in a child that became `nobody`.
TEST(DoctorItems, IdleStatesNotWritable) {
  FakeHost h = FakeHost::ready();
  h.put("/proc/cmdline", "root=/dev/sda1\n");
  ASSERT_EQ(::chmod((h.root() + "/dev/cpu_dma_latency").c_str(), 0444), 0);
  const auto judged = [&h] {
    const DoctorItem i = checkIdleStates(h.host());
    return i.verdict == Verdict::kWarn && has(i.detail, "not writable by this user");
  };
  if (geteuid() != 0) {
    EXPECT_TRUE(judged()) << checkIdleStates(h.host()).detail;
    return;
  }
  ASSERT_EQ(::chmod(h.root().c_str(), 0755), 0);  // the temporary directory is 0700
  ASSERT_EQ(::chmod((h.root() + "/dev").c_str(), 0755), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(3);
    ::_exit(judged() ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: not judged WARN / not writable, 3: setuid failed";
}

TEST(DoctorItems, Swap) {
  FakeHost h = FakeHost::ready();
  EXPECT_EQ(checkSwap(h.host()).verdict, Verdict::kOk);
  h.put("/proc/swaps",
        "Filename\t\t\t\tType\t\tSize\t\tUsed\t\tPriority\n"
        "/dev/sda2                               partition\t2097148\t\t0\t\t-2\n");
  const DoctorItem on = checkSwap(h.host());
  EXPECT_EQ(on.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(on.detail, "/dev/sda2 (2097148 KiB)")) << on.detail;
  EXPECT_TRUE(has(on.fix, "swapoff -a")) << on.fix;
  h.remove("/proc/swaps");
  EXPECT_EQ(checkSwap(h.host()).verdict, Verdict::kOk);
}

// ---- the CAN interface ----------------------------------------------------------

const DoctorItem& find(const std::vector<DoctorItem>& items, const std::string& name) {
  for (const auto& i : items) {
    if (i.name == name) return i;
  }
  static const DoctorItem missing{"missing", Verdict::kFail, "no item " + name, ""};
  ADD_FAILURE() << "no item " << name;
  return missing;
}

TEST(DoctorCan, MissingInterfaceFails) {
  FakeHost h = FakeHost::ready();
  const auto items = checkCanInterface(h.host(), "can0", 3, 0, std::nullopt);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_EQ(items[0].name, "can.link");
  EXPECT_EQ(items[0].verdict, Verdict::kFail);
  EXPECT_TRUE(has(items[0].detail, "no interface can0")) << items[0].detail;
}

TEST(DoctorCan, AHealthyControllerOnTheLoopsCpu) {
  FakeHost h = FakeHost::ready();
  h.spiCan("3");
  const auto items = checkCanInterface(h.host(), "can0", 3, 1'000'000, kIpCan);
  ASSERT_EQ(items.size(), 3u);
  for (const auto& i : items) EXPECT_EQ(i.verdict, Verdict::kOk) << i.name << ": " << i.detail;
  EXPECT_TRUE(has(find(items, "can.link").detail, "bit rate 1000000"))
      << find(items, "can.link").detail;
  EXPECT_TRUE(has(find(items, "can.irq").detail, "IRQ 45 smp_affinity_list 3"))
      << find(items, "can.irq").detail;
  // no --cpu: judged on the isolated CPU 3
  EXPECT_EQ(find(checkCanInterface(h.host(), "can0", -1, 0, kIpCan), "can.irq").verdict,
            Verdict::kOk);
}

TEST(DoctorCan, IrqElsewhereWarnsWithTheCommand) {
  FakeHost h = FakeHost::ready();
  h.spiCan("0-2");
  const DoctorItem irq = find(checkCanInterface(h.host(), "can0", 3, 0, kIpCan), "can.irq");
  EXPECT_EQ(irq.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(irq.fix, "echo 3 > /proc/irq/45/smp_affinity_list")) << irq.fix;
  // the IRQ found by the driver's name when the device's is not in /proc/interrupts
  h.put("/proc/interrupts",
        "           CPU0       CPU1\n"
        " 52:          3          0  GICv2 153 Level     mcp251xfd\n");
  h.put("/proc/irq/52/smp_affinity_list", "3\n");
  const DoctorItem by_driver = find(checkCanInterface(h.host(), "can0", 3, 0, kIpCan), "can.irq");
  EXPECT_EQ(by_driver.verdict, Verdict::kOk) << by_driver.detail;
  EXPECT_TRUE(has(by_driver.detail, "IRQ 52")) << by_driver.detail;
  // no line at all
  h.put("/proc/interrupts", "           CPU0\n  0:  22  IO-APIC 2-edge timer\n");
  const DoctorItem none = find(checkCanInterface(h.host(), "can0", 3, 0, kIpCan), "can.irq");
  EXPECT_EQ(none.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(none.detail, "can0, spi0.0, mcp251xfd")) << none.detail;
}

TEST(DoctorCan, UsbAdapterWarns) {
  FakeHost h = FakeHost::ready();
  const std::string dev = "/sys/devices/pci0000:00/0000:00:14.0/usb1/1-1/1-1:1.0";
  h.put(dev + "/net/can0/type", "280\n");
  h.put(dev + "/net/can0/flags", "0x40c1\n");
  h.put(dev + "/net/can0/tx_queue_len", "10\n");
  h.link("/sys/class/net/can0", "../../devices/pci0000:00/0000:00:14.0/usb1/1-1/1-1:1.0/net/can0");
  h.put("/proc/interrupts", "           CPU0\n 16:  9  IO-APIC 16-fasteoi   xhci_hcd\n");
  const DoctorItem irq = find(checkCanInterface(h.host(), "can0", 3, 0, kIpCan), "can.irq");
  EXPECT_EQ(irq.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(irq.detail, "USB adapter")) << irq.detail;
}

TEST(DoctorCan, LinkStates) {
  FakeHost h = FakeHost::ready();
  h.spiCan("3");
  const auto link = [&](const std::optional<std::string>& ip, std::int64_t bitrate = 0) {
    return find(checkCanInterface(h.host(), "can0", 3, bitrate, ip), "can.link");
  };
  EXPECT_EQ(link(ipWithState("ERROR-WARNING")).verdict, Verdict::kWarn);
  EXPECT_EQ(link(ipWithState("ERROR-PASSIVE")).verdict, Verdict::kWarn);
  const DoctorItem off = link(ipWithState("BUS-OFF"));
  EXPECT_EQ(off.verdict, Verdict::kFail);
  EXPECT_TRUE(has(off.fix, "termination")) << off.fix;
  EXPECT_EQ(link(ipWithState("STOPPED")).verdict, Verdict::kFail);
  // the bit rate the bus needs
  const DoctorItem rate = link(std::string(kIpCan), 500'000);
  EXPECT_EQ(rate.verdict, Verdict::kFail);
  EXPECT_TRUE(has(rate.fix, "bitrate 500000")) << rate.fix;
  EXPECT_EQ(link(std::string(kIpCan), 1'000'000).verdict, Verdict::kOk);
  // no ip output: judged on sysfs, a required bit rate cannot be checked
  EXPECT_EQ(link(std::nullopt).verdict, Verdict::kOk);
  EXPECT_EQ(link(std::nullopt, 1'000'000).verdict, Verdict::kWarn);
  // down
  h.put("/sys/devices/platform/soc/spi0/spi0.0/net/can0/flags", "0x1080\n");
  const DoctorItem down = link(std::string(kIpCan));
  EXPECT_EQ(down.verdict, Verdict::kFail);
  EXPECT_TRUE(has(down.fix, "ip link set can0 up type can bitrate")) << down.fix;
  // not CAN at all
  h.put("/sys/devices/platform/soc/spi0/spi0.0/net/can0/type", "1\n");
  EXPECT_EQ(link(std::string(kIpCan)).verdict, Verdict::kFail);
}

TEST(DoctorCan, VirtualCanWarnsAndHasNoIrq) {
  FakeHost h = FakeHost::ready();
  h.put("/sys/devices/virtual/net/vcan0/type", "280\n");
  h.put("/sys/devices/virtual/net/vcan0/flags", "0xc1\n");
  h.put("/sys/devices/virtual/net/vcan0/mtu", "72\n");
  h.put("/sys/devices/virtual/net/vcan0/tx_queue_len", "1000\n");
  h.link("/sys/class/net/vcan0", "../../devices/virtual/net/vcan0");
  const auto items = checkCanInterface(
      h.host(), "vcan0", 3, 0,
      std::string("5: vcan0: <NOARP,UP,LOWER_UP> mtu 72 qdisc noqueue state UNKNOWN qlen 1000\n"
                  "    link/can  promiscuity 0 \n    vcan numtxqueues 1 \n"));
  EXPECT_EQ(find(items, "can.link").verdict, Verdict::kWarn);
  EXPECT_TRUE(has(find(items, "can.link").detail, "CAN FD")) << find(items, "can.link").detail;
  EXPECT_EQ(find(items, "can.irq").verdict, Verdict::kOk);
  EXPECT_EQ(find(items, "can.txqueuelen").verdict, Verdict::kWarn);  // 1000 frames
}

TEST(DoctorCan, TxQueueLen) {
  FakeHost h = FakeHost::ready();
  const auto qlen = [&](const std::string& n) {
    h.spiCan("3", n);
    return find(checkCanInterface(h.host(), "can0", 3, 0, kIpCan), "can.txqueuelen");
  };
  EXPECT_EQ(qlen("10").verdict, Verdict::kOk);
  EXPECT_EQ(qlen("64").verdict, Verdict::kOk);
  const DoctorItem long_queue = qlen("65536");
  EXPECT_EQ(long_queue.verdict, Verdict::kWarn);
  EXPECT_TRUE(has(long_queue.fix, "txqueuelen 10")) << long_queue.fix;
  EXPECT_EQ(qlen("2").verdict, Verdict::kWarn);
}

// ---- the whole report and the command line --------------------------------------

TEST(DoctorReport, ReadyHostHasNoFailAndTheTextNamesEveryItem) {
  FakeHost h = FakeHost::ready();
  h.spiCan("3");
  DoctorOptions o;
  o.root = h.root();
  o.cpu = 3;
  o.iface = "can0";
  o.ip_details = kIpCan;
  const DoctorReport r = runDoctor(o);
  EXPECT_EQ(r.count(Verdict::kFail), 0) << r.text();
  EXPECT_EQ(r.count(Verdict::kWarn), 0) << r.text();
  EXPECT_EQ(r.items.size(), 15u);
  const std::string text = r.text();
  for (const auto& i : r.items) EXPECT_TRUE(has(text, i.name)) << i.name;
  EXPECT_TRUE(has(text, "summary: 15 OK, 0 WARN, 0 FAIL: ready")) << text;

  const auto j = nlohmann::json::parse(r.json());
  EXPECT_EQ(j["ok"], 15);
  EXPECT_EQ(j["items"].size(), 15u);
  EXPECT_EQ(j["items"][0]["name"], "kernel");
  EXPECT_EQ(j["items"][0]["verdict"], "OK");
}

TEST(DoctorReport, EveryItemThatIsNotOkHasAFix) {
  FakeHost h;  // an empty tree: nothing readable
  h.put("/sys/devices/system/cpu/online", "0-1\n");
  h.limits("65536", "0");
  h.put("/proc/sys/kernel/sched_rt_runtime_us", "-1\n");
  h.put("/proc/sys/kernel/sched_rt_period_us", "1000000\n");
  h.put("/proc/swaps", "Filename Type Size Used Priority\n/swapfile file 1024 0 -2\n");
  DoctorOptions o;
  o.root = h.root();
  o.cpu = 1;
  o.iface = "can0";
  const DoctorReport r = runDoctor(o);
  EXPECT_GE(r.count(Verdict::kFail), 4) << r.text();  // kernel, memlock, rtprio, can.link
  for (const auto& i : r.items) {
    if (i.verdict != Verdict::kOk) {
      EXPECT_FALSE(i.fix.empty()) << i.name << ": " << i.detail;
    } else {
      EXPECT_TRUE(i.fix.empty()) << i.name;
    }
  }
  EXPECT_TRUE(has(r.text(), "not ready for the loop")) << r.text();
}

TEST(DoctorCli, ParsesAndRefuses) {
  bool help = false;
  auto o = parseDoctorArgs({"--cpu", "3", "--prio", "90", "--iface", "can0", "--bitrate", "1000000",
                            "--strict", "--json", "-"},
                           help);
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_FALSE(help);
  EXPECT_EQ(o->cpu, 3);
  EXPECT_EQ(o->prio, 90);
  EXPECT_EQ(o->iface, "can0");
  EXPECT_EQ(o->bitrate, 1'000'000);
  EXPECT_TRUE(o->strict);
  EXPECT_EQ(o->json_path, "-");
  EXPECT_EQ(o->root, "/");

  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--cpu", "-1"}, "--cpu"},
      {{"--prio", "0"}, "--prio"},
      {{"--prio", "100"}, "--prio"},
      {{"--iface", "../../etc"}, "--iface: '../../etc' may hold no '/'"},
      {{"--iface", "a-name-far-too-long"}, "longer than 15 characters"},
      {{"--iface", ".."}, "is not an interface name"},
      {{"--bitrate", "2000000"}, "--bitrate"},
      {{"--root", "/no/such/dir"}, "not a directory"},
      {{"--frobnicate"}, "unknown option --frobnicate"},
      {{"extra"}, "unexpected argument 'extra'"},
      {{"--strict", "--strict"}, "--strict"},
  };
  for (const auto& [args, msg] : bad) {
    bool h = false;
    auto r = parseDoctorArgs(args, h);
    ASSERT_FALSE(r) << args.front();
    EXPECT_EQ(r.error().code, StatusCode::kInvalidArgument);
    EXPECT_TRUE(has(r.error().message, msg)) << r.error().message;
  }
}

// the built program on a fixture root
struct BenchRun {
  int code = -1;
  std::string out;
  std::string err;
};

BenchRun runBench(const std::vector<std::string>& args) {
  auto dir = app::TempDir::create("hc-doctor-run-");
  EXPECT_TRUE(dir);
  std::vector<std::string> argv = {HC_BENCH_EXE};
  argv.insert(argv.end(), args.begin(), args.end());
  app::ProcessOptions po;
  po.stdout_path = dir->file("out");
  po.stderr_path = dir->file("err");
  auto r = app::runProcess(argv, po);
  EXPECT_TRUE(r) << r.error().message;
  BenchRun run;
  if (r && r->exited) run.code = r->exit_code;
  if (auto out = app::readFile(po.stdout_path)) run.out = *out;
  if (auto err = app::readFile(po.stderr_path)) run.err = *err;
  return run;
}

TEST(DoctorProgram, ExitCodesTextAndJson) {
  FakeHost ready = FakeHost::ready();
  const BenchRun ok = runBench({"doctor", "--root", ready.root(), "--cpu", "3", "--strict"});
  EXPECT_EQ(ok.code, 0) << ok.out << ok.err;
  EXPECT_TRUE(has(ok.out, "0 FAIL")) << ok.out;

  FakeHost bad = FakeHost::ready();
  bad.limits("8388608", "0");
  const BenchRun lenient = runBench({"doctor", "--root", bad.root(), "--cpu", "3"});
  EXPECT_EQ(lenient.code, 0) << lenient.err;  // FAILs are reported, not judged by the exit code
  EXPECT_TRUE(has(lenient.out, "FAIL  memlock")) << lenient.out;
  EXPECT_TRUE(has(lenient.out, "fix: LimitMEMLOCK=infinity")) << lenient.out;
  const BenchRun strict = runBench({"doctor", "--root", bad.root(), "--cpu", "3", "--strict"});
  EXPECT_EQ(strict.code, app::kExitFailure);

  const BenchRun json = runBench({"doctor", "--root", bad.root(), "--json", "-"});
  EXPECT_EQ(json.code, 0) << json.err;
  const auto j = nlohmann::json::parse(json.out);  // stdout is the JSON alone
  EXPECT_EQ(j["fail"], 2);
  EXPECT_EQ(j["root"], bad.root());

  FakeHost out_dir;
  const std::string file = out_dir.root() + "/report.json";
  const BenchRun to_file = runBench({"doctor", "--root", bad.root(), "--json", file});
  EXPECT_EQ(to_file.code, 0) << to_file.err;
  EXPECT_TRUE(has(to_file.out, "summary:")) << to_file.out;
  auto written = app::readFile(file);
  ASSERT_TRUE(written) << written.error().message;
  EXPECT_EQ(nlohmann::json::parse(*written)["fail"], 2);
  const BenchRun unwritable =
      runBench({"doctor", "--root", bad.root(), "--json", "/no/such/dir/r.json"});
  EXPECT_EQ(unwritable.code, app::kExitFailure);
  EXPECT_TRUE(has(unwritable.err, "/no/such/dir/r.json")) << unwritable.err;

  const BenchRun usage = runBench({"doctor", "--cpu", "x"});
  EXPECT_EQ(usage.code, app::kExitUsage);
  EXPECT_TRUE(has(usage.err, "hc-bench doctor --help")) << usage.err;
  const BenchRun help = runBench({"doctor", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_TRUE(has(help.out, "usage: hc-bench doctor")) << help.out;
  EXPECT_TRUE(has(runBench({"--help"}).out, "doctor"));
}

// this machine, whatever it is: the report is complete and the exit code 0
TEST(DoctorProgram, RunsOnThisHost) {
  const BenchRun here = runBench({"doctor", "--json", "-"});
  EXPECT_EQ(here.code, 0) << here.err;
  const auto j = nlohmann::json::parse(here.out);
  EXPECT_EQ(j["items"].size(), 12u);
  EXPECT_EQ(j["ok"].get<int>() + j["warn"].get<int>() + j["fail"].get<int>(), 12);
}

}  // namespace
}  // namespace hc::bench
