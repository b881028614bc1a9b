// The exoskeleton driver against hc-exo-sim over a real (virtual) CAN interface,
// each in its own process: boot (NMT, SDO configuration, PDO mapping, enable),
// >= 1000 cycles of SYNC/PDO exchange at 1 kHz with the commanded torques moving
// the simulated joints as physics says, and every injected fault reaching the
// safe state within one cycle, checked on the bus by a second socket: the RPDOs
// of the cycle in which receive() sees the cause carry torque 0 and quick stop.
// can-utils are the independent peers: `cansend` an EMCY the driver must react
// to, and `candump -L` a session whose log our candump parser reads.
//
// Needs vcan0 (or $HC_CAN_IFACE) and can-utils; FAILS, never skips, without them.
// ctest label `socketcan` (RUN_SERIAL: the tests share vcan0); toolchain/vcan-vm.sh
// runs them in a VM where the kernel has no CAN. The VM's timing is poor (late
// wake-ups, slow process start), so the tests check behaviour, not latency, and
// use generous heartbeat timeouts.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "hc/hal/candump.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/socketcan.hpp"
#include "hc/hal/virtual_drive.hpp"
#include "hc/rt/clock.hpp"

#ifndef HC_EXO_SIM_EXE
#error "HC_EXO_SIM_EXE (the path of hc-exo-sim) must be defined"
#endif

extern char** environ;

namespace hc::hal {
namespace {

constexpr std::size_t kDrives = 4;
constexpr std::int64_t kPeriodNs = 1'000'000;  // 1 kHz
constexpr double kFaultAtS = 3.0;              // injected faults, from the sim's power-on [s]
// generous, as the heartbeat timeout (600 ms): the VM's scheduling delays the
// sim's answers; still shorter than the heartbeat timeout, so a silent drive
// shows as stale feedback first
constexpr std::uint32_t kFeedbackAgePeriods = 400;
// the drives' watch on the master, as generous as the heartbeat timeout (600 ms)
constexpr std::uint16_t kMasterHeartbeatMs = 100;
constexpr std::uint16_t kConsumerTimeoutMs = 600;

const char* kHowTo =
    "\nThese tests need a CAN interface with mtu 72 and can-utils: ip link add dev vcan0 type "
    "vcan && ip link set vcan0 up (as root), or run them in toolchain/vcan-vm.sh (ctest -L "
    "socketcan).";

std::string iface() {
  const char* e = std::getenv("HC_CAN_IFACE");
  return e != nullptr && *e != '\0' ? e : "vcan0";
}

double secondsSince(std::int64_t t0) { return static_cast<double>(monotonicNs() - t0) * 1e-9; }

std::string readAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// ---- a background child process, ended by its PID --------------------------------

class Child {
 public:
  /// Starts argv[0] (a path) with stdin from /dev/null and stdout/stderr to files.
  static std::optional<Child> spawn(const std::vector<std::string>& argv, const std::string& out,
                                    const std::string& err, std::string& why) {
    posix_spawn_file_actions_t fa;
    posix_spawnattr_t attr;
    posix_spawn_file_actions_init(&fa);
    posix_spawnattr_init(&attr);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    sigset_t none, dflt;
    sigemptyset(&none);
    sigemptyset(&dflt);
    sigaddset(&dflt, SIGINT);
    sigaddset(&dflt, SIGTERM);
    sigaddset(&dflt, SIGPIPE);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &dflt);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, argv[0].c_str(), &fa, &attr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    if (rc != 0) {
      why = "cannot start " + app::commandLine(argv) + ": " + std::strerror(rc);
      return std::nullopt;
    }
    return Child(pid);
  }

  Child(Child&& o) noexcept : pid_(o.pid_), status_(o.status_), reaped_(o.reaped_) { o.pid_ = -1; }
  Child& operator=(Child&&) = delete;
  Child(const Child&) = delete;
  ~Child() { (void)stop(SIGKILL, 2000); }

  pid_t pid() const noexcept { return pid_; }
  /// Whether it still runs (reaps it if it ended).
  bool running() {
    if (pid_ <= 0 || reaped_) return false;
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      status_ = st;
      reaped_ = true;
      return false;
    }
    return r == 0;
  }
  /// Waits up to timeout_ms for it to end; true if it did.
  bool wait(int timeout_ms) {
    const std::int64_t end = monotonicNs() + std::int64_t{timeout_ms} * kNsPerMs;
    while (running()) {
      if (monotonicNs() > end) return false;
      ::usleep(5000);
    }
    return pid_ > 0;
  }
  /// Sends `sig` (to this PID only), waits up to timeout_ms, then SIGKILL.
  /// Returns the exit code if it exited, -1 if a signal ended it.
  int stop(int sig, int timeout_ms) {
    if (pid_ <= 0) return -1;
    if (running()) {
      ::kill(pid_, sig);
      if (!wait(timeout_ms)) {
        ::kill(pid_, SIGKILL);
        (void)wait(5000);
      }
    }
    return exitCode();
  }
  int exitCode() const noexcept {
    return reaped_ && WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  }

 private:
  explicit Child(pid_t pid) : pid_(pid) {}
  pid_t pid_ = -1;
  int status_ = 0;
  bool reaped_ = false;
};

// ---- what a second socket sees of the driver's cycles ------------------------------

struct Rpdo {
  bool seen = false;
  std::uint16_t cw = 0;
  std::int16_t torque = 0;  ///< per mille of the rated torque
};
/// The RPDO1s sent before one SYNC: one send() of the driver.
struct Group {
  std::array<Rpdo, kDrives> rpdo{};
};

/// A timeout's bound in the driver's cycles: the driver reads a frame stamped
/// t_frame_ns in the first cycle whose receive() time is >= it (cycle r), or,
/// racing the socket, the next one, or the one before: a cycle takes its time
/// before it reads, so a frame arriving in between is read by r − 1 (seen under
/// TCG); the timeout expires in the first cycle c after the reading cycle whose
/// receive() time is more than limit_ns after the reading cycle's. Returns {k for
/// r − 1, k for r + 1} (-1: not within the recorded cycles).
std::pair<long, long> timeoutBound(const std::vector<std::int64_t>& cycle_now,
                                   std::int64_t t_frame_ns, std::int64_t limit_ns) {
  auto expiry = [&](std::size_t r) -> long {
    for (std::size_t c = r + 1; c < cycle_now.size(); ++c) {
      if (cycle_now[c] - cycle_now[r] > limit_ns) return static_cast<long>(c);
    }
    return -1;
  };
  for (std::size_t r = 0; r < cycle_now.size(); ++r) {
    if (cycle_now[r] >= t_frame_ns) {
      return {expiry(r > 0 ? r - 1 : r), r + 1 < cycle_now.size() ? expiry(r + 1) : -1};
    }
  }
  return {-1, -1};
}

class ExoSocketCan : public ::testing::Test {
 protected:
  void SetUp() override {
    auto dir = app::TempDir::create("hc-exo-socketcan-");
    ASSERT_TRUE(dir) << dir.error().message;
    tmp_.emplace(std::move(dir).value());
    SocketCanConfig c;
    c.interface = iface();
    c.rcvbuf_bytes = 1 << 20;
    auto bus = SocketCanTransport::open(c);
    ASSERT_TRUE(bus) << bus.error().message << kHowTo;
    bus_ = std::move(bus).value();
    // the monitor: SYNC + EMCY of nodes 1..7 (0x080..0x087), RPDO1s (0x200..0x20F),
    // TPDO1s, TPDO2s and heartbeats of nodes 1..15 (0x180.., 0x280.., 0x700..)
    c.filters = {
        SocketCanFilter{.id = 0x080, .mask = 0x7F8}, SocketCanFilter{.id = 0x200, .mask = 0x7F0},
        SocketCanFilter{.id = 0x180, .mask = 0x7F0}, SocketCanFilter{.id = 0x280, .mask = 0x7F0},
        SocketCanFilter{.id = 0x700, .mask = 0x7F0}};
    auto mon = SocketCanTransport::open(c);
    ASSERT_TRUE(mon) << mon.error().message << kHowTo;
    mon_ = std::move(mon).value();
  }

  void TearDown() override {
    // end what this test started, by PID: the next test starts from a quiet bus
    if (sim_) {
      (void)sim_->stop(SIGTERM, 3000);
      sim_.reset();
    }
    if (dump_) {
      (void)dump_->stop(SIGINT, 3000);
      dump_.reset();
    }
  }

  std::string tool(const char* name) {
    auto p = app::findExecutable(name);
    EXPECT_TRUE(p.has_value()) << "'" << name << "' not found: install can-utils" << kHowTo;
    return p.value_or(name);
  }

  /// Starts hc-exo-sim with 4 drives and waits for their boot-up frames.
  void startSim(const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {HC_EXO_SIM_EXE, "--iface", iface(), "--drives", "4",
                                     "--duration-s", "90",      "--json"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    std::string why;
    sim_out_ = tmp_->file("sim.json");
    sim_err_ = tmp_->file("sim.err");
    auto child = Child::spawn(argv, sim_out_, sim_err_, why);
    ASSERT_TRUE(child) << why;
    sim_.emplace(std::move(*child));
    const std::int64_t t0 = monotonicNs();
    std::array<bool, kDrives> booted{};
    std::size_t count = 0;
    std::array<CanFrame, 32> batch;
    while (count < kDrives) {
      ASSERT_TRUE(sim_->running()) << "hc-exo-sim ended: " << readAll(sim_err_);
      ASSERT_LT(secondsSince(t0), 20.0) << "no boot-up of 4 drives from hc-exo-sim";
      const std::size_t got = bus_->receive(batch);
      for (std::size_t k = 0; k < got; ++k) {
        const CanFrame& f = batch[k];
        if (f.id > 0x700 && f.id <= 0x700 + kDrives && f.len == 1 && f.data[0] == 0x00 &&
            !booted[f.id - 0x701]) {
          if (count == 0) sim_boot_ns_ = f.t_ns;
          booted[f.id - 0x701] = true;
          ++count;
        }
      }
      if (got == 0) ::usleep(1000);
    }
    std::printf("hc-exo-sim (pid %d) booted its drives %.3f s after the spawn\n",
                static_cast<int>(sim_->pid()), secondsSince(t0));
  }

  /// Creates the driver, boots the drives over vcan0 and enables them.
  void bootAndEnable() {
    ExoDriverConfig c;
    c.check_bus_load = false;  // vcan has no bit rate
    const char* names[kDrives] = {"shoulder_abduction", "shoulder_flexion", "shoulder_rotation",
                                  "elbow"};
    for (std::size_t i = 0; i < kDrives; ++i) {
      DriveConfig d;
      d.node_id = static_cast<std::uint8_t>(i + 1);
      d.joint = names[i];
      c.drives.push_back(d);
    }
    c.heartbeat_producer_ms = 100;
    c.heartbeat_timeout_ms = 600.0;  // generous: the VM's scheduling
    // the drives watch us as generously: a stall of this process must not stop them
    c.master_heartbeat_ms = kMasterHeartbeatMs;
    c.consumer_timeout_ms = kConsumerTimeoutMs;
    c.max_feedback_age_periods = kFeedbackAgePeriods;
    c.sdo_timeout_ns = 1'000'000'000;
    c.boot_timeout_ns = 5'000'000'000;
    auto d = ExoDriver::create(c);
    ASSERT_TRUE(d) << d.error().message;
    drv_.emplace(std::move(d).value());
    const std::int64_t t0 = monotonicNs();
    auto r = drv_->boot(*bus_);
    ASSERT_TRUE(r) << r.error().message;
    std::printf("booted 4 drives over %s in %.3f s (%.3f s after their power-on)\n",
                iface().c_str(), secondsSince(t0),
                static_cast<double>(monotonicNs() - sim_boot_ns_) * 1e-9);
    for (std::size_t i = 0; i < kDrives; ++i) {
      EXPECT_EQ(drv_->identity(i).device_type, canopen::kDeviceTypeCia402Servo) << i;
      EXPECT_EQ(drv_->identity(i).serial, i + 1) << i;  // 0x1018:4 = node id in the sim
      EXPECT_EQ(drv_->joint(i).nmt, canopen::NmtState::kOperational) << i;
    }
    ASSERT_TRUE(drv_->requestEnable(monotonicNs()).isOk());
    next_ns_ = monotonicNs();
    const std::vector<double> zero(kDrives, 0.0);
    for (int k = 0; k < 1000 && !drv_->allEnabled(); ++k) cycle(zero);
    ASSERT_TRUE(drv_->allEnabled()) << "not every drive reached operation enabled";
    ASSERT_FALSE(drv_->inSafeState()) << drv_->describeSafeState();
    std::printf("enabled after %llu cycles\n", static_cast<unsigned long long>(drv_->cycles()));
  }

  /// One control cycle at the next period boundary: receive, send, then read what
  /// the monitor saw. Notes the send() index in which the safe state took effect.
  void cycle(std::span<const double> tau) {
    sleepUntilNs(next_ns_);
    const std::int64_t now = monotonicNs();
    cycle_now_.push_back(now);  // index = the send() index of this cycle
    drv_->receive(*bus_, now);
    if (drv_->inSafeState() && safe_cycle_ < 0) safe_cycle_ = static_cast<long>(drv_->cycles());
    last_status_ = drv_->send(*bus_, tau, now);
    if (drv_->inSafeState() && safe_cycle_ < 0) safe_cycle_ = static_cast<long>(drv_->cycles()) - 1;
    drainMonitor();
    next_ns_ += kPeriodNs;
    if (now - next_ns_ > 20 * kPeriodNs) {  // a stall (the VM): no burst of catch-up cycles
      next_ns_ = now + kPeriodNs;
      ++stalls_;
    }
  }

  /// Cycles with `tau` until the safe state, at most max_cycles; the count.
  long runUntilSafe(std::span<const double> tau, long max_cycles) {
    long k = 0;
    while (k < max_cycles && !drv_->inSafeState()) {
      cycle(tau);
      ++k;
    }
    return k;
  }

  void drainMonitor() {
    std::array<CanFrame, 64> batch;
    while (true) {
      const std::size_t got = mon_->receive(batch);
      for (std::size_t k = 0; k < got; ++k) {
        const CanFrame& f = batch[k];
        if (f.error || f.extended) continue;
        if (f.id == canopen::kSyncId && f.len == 0) {
          groups_.push_back(current_);
          current_ = Group{};
        } else if (f.id > 0x080 && f.id < 0x088) {
          emcy_group_.push_back(static_cast<long>(groups_.size()));
        } else if (f.id > 0x700 && f.id <= 0x700 + kDrives && f.len == 1) {
          last_heartbeat_ns_[f.id - 0x701] = f.t_ns;
        } else if (f.id > 0x180 && f.id <= 0x180 + kDrives && f.len == 6) {
          const std::size_t i = f.id - 0x181;
          last_tpdo1_ns_[i] = f.t_ns;
          const auto sw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
          const bool on = cia402::decodeStatusword(sw) == cia402::State::kOperationEnabled;
          if (on) seen_enabled_[i] = true;
          if (!on && seen_enabled_[i] && first_off_ns_[i] == 0) first_off_ns_[i] = f.t_ns;
        } else if (f.id > 0x280 && f.id <= 0x280 + kDrives && f.len == 6) {
          last_tpdo2_ns_[f.id - 0x281] = f.t_ns;
        } else if (f.id > 0x200 && f.id <= 0x200 + kDrives && f.len == 4) {
          Rpdo& r = current_.rpdo[f.id - 0x201];
          r.seen = true;
          r.cw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
          r.torque = static_cast<std::int16_t>(f.data[2] | f.data[3] << 8);
        }
      }
      if (got < batch.size()) break;
    }
  }

  /// After the safe state: a few more cycles, then on the bus (the monitor) the
  /// send() of the detection cycle carries torque 0 and quick stop for every
  /// drive, the one before it still torque; the drives end disabled.
  void expectSafeOnTheBus(std::span<const double> tau, SafeReason want, long faulty) {
    ASSERT_TRUE(drv_->inSafeState());
    EXPECT_EQ(drv_->safeReason(), want)
        << safeReasonName(drv_->safeReason()) << ": " << drv_->describeSafeState();
    std::printf("safe state: %s (cycle %ld, %.3f s after the drives' power-on)\n",
                drv_->describeSafeState().c_str(), safe_cycle_,
                static_cast<double>(drv_->safeSinceNs() - sim_boot_ns_) * 1e-9);
    for (int k = 0; k < 100; ++k) cycle(tau);  // quick stop takes 20 ms in the sim
    ::usleep(20'000);
    drainMonitor();
    EXPECT_EQ(mon_->stats().rx_dropped, 0u) << "the monitor lost frames: group indices unreliable";
    ASSERT_GE(safe_cycle_, 1);
    ASSERT_LT(static_cast<std::size_t>(safe_cycle_), groups_.size())
        << "the monitor saw " << groups_.size() << " SYNCs of " << drv_->cycles() << " cycles";
    EXPECT_EQ(groups_.size(), drv_->cycles()) << "one SYNC per cycle on the bus";
    const Group& before = groups_[static_cast<std::size_t>(safe_cycle_) - 1];
    const Group& at = groups_[static_cast<std::size_t>(safe_cycle_)];
    for (std::size_t i = 0; i < kDrives; ++i) {
      ASSERT_TRUE(at.rpdo[i].seen) << "drive " << i;
      EXPECT_EQ(at.rpdo[i].torque, 0) << "drive " << i << ": torque 0 in the detection cycle";
      if (static_cast<long>(i) == faulty && at.rpdo[i].cw == cia402::kCwDisableVoltage) {
        // its own TPDO already said fault (reaction): disable voltage, also safe
        std::printf("drive %zu (faulty) got disable voltage 0x0000 in the detection cycle\n", i);
      } else {
        EXPECT_EQ(at.rpdo[i].cw, cia402::kCwQuickStop)
            << "drive " << i << ": quick stop in the detection cycle";
      }
      EXPECT_EQ(before.rpdo[i].cw, cia402::kCwEnableOperation)
          << "drive " << i << ": still enabled the cycle before";
      if (tau[i] != 0.0 && want != SafeReason::kNonFiniteCommand) {
        EXPECT_NE(before.rpdo[i].torque, 0) << "drive " << i << ": torque the cycle before";
      }
    }
    // every later cycle: torque 0; the healthy drives leave operation (quick stop →
    // switch on disabled) and NMT stays operational
    for (std::size_t g = static_cast<std::size_t>(safe_cycle_); g < groups_.size(); ++g) {
      for (std::size_t i = 0; i < kDrives; ++i) {
        EXPECT_EQ(groups_[g].rpdo[i].torque, 0) << "group " << g << " drive " << i;
      }
    }
    for (std::size_t i = 0; i < kDrives; ++i) {
      EXPECT_EQ(drv_->joint(i).commanded_nm, 0.0) << i;
      if (static_cast<long>(i) == faulty) continue;
      EXPECT_EQ(drv_->joint(i).state, cia402::State::kSwitchOnDisabled) << i;
      EXPECT_EQ(drv_->joint(i).nmt, canopen::NmtState::kOperational) << i;
    }
    if (faulty >= 0) {
      EXPECT_EQ(drv_->safeDrive(), static_cast<std::size_t>(faulty));
    }
  }

  /// For an EMCY cause: the cycles between the EMCY on the bus and torque 0 on the
  /// bus (0: the very next send; 1: the send in progress when it arrived went out
  /// with torque, the next one safe).
  void expectEmcyWithinOneCycle() {
    ASSERT_FALSE(emcy_group_.empty()) << "the monitor saw no EMCY";
    const long e = emcy_group_.front();
    const long lag = safe_cycle_ - e;
    std::printf("EMCY on the bus in cycle %ld, torque 0 on the bus in cycle %ld: %ld cycle(s)\n", e,
                safe_cycle_, lag);
    EXPECT_GE(lag, 0);
    EXPECT_LE(lag, 1) << "more than one cycle with torque after the EMCY";
  }

  /// Checks that the fault was injected after the drives were enabled.
  void expectEnabledBeforeFault() {
    const double enabled_at = static_cast<double>(monotonicNs() - sim_boot_ns_) * 1e-9;
    ASSERT_LT(enabled_at, kFaultAtS - 0.2)
        << "boot + enable took longer than the fault's injection time: raise kFaultAtS";
  }

  std::optional<app::TempDir> tmp_;
  std::unique_ptr<SocketCanTransport> bus_, mon_;
  std::optional<Child> sim_, dump_;
  std::string sim_out_, sim_err_;
  std::optional<ExoDriver> drv_;
  std::int64_t sim_boot_ns_ = 0;
  std::int64_t next_ns_ = 0;
  long safe_cycle_ = -1;
  long stalls_ = 0;
  Status last_status_ = Status::ok();
  std::vector<Group> groups_;
  Group current_;
  std::vector<long> emcy_group_;
  std::vector<std::int64_t> cycle_now_;  // receive() time of each cycle, by send() index
  std::array<std::int64_t, kDrives> last_heartbeat_ns_{}, last_tpdo1_ns_{}, last_tpdo2_ns_{};
  // the first TPDO1 saying "not operation enabled" after one that said it
  std::array<bool, kDrives> seen_enabled_{};
  std::array<std::int64_t, kDrives> first_off_ns_{};
};

std::string seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3f", s);
  return b;
}

// Boot, 1200 cycles with +1 N·m on joint 0 and −0.5 N·m on joint 2: they move as
// I θ̈ = τ − b θ̇ − τ_c (the sim's default joint) says, joints 1 and 3 stay put;
// candump -L logs the session and our parser reads the log.
TEST_F(ExoSocketCan, BootThousandCyclesPhysicsAndCandumpLog) {
  const std::string candump = tool("candump");
  if (HasFailure()) return;
  std::string why;
  const std::string log = tmp_->file("session.log");
  // an independent peer: can-utils' candump, with a large receive buffer (-r) and
  // its drop monitor (-d: "DROPCOUNT" lines)
  auto dump = Child::spawn({candump, "-L", "-d", "-r", "8388608", iface()}, log,
                           tmp_->file("candump.err"), why);  // an independent peer
  ASSERT_TRUE(dump) << why;
  dump_.emplace(std::move(*dump));
  // wait until candump's socket exists, then a little for its bind()
  const std::string fds = "/proc/" + std::to_string(dump_->pid()) + "/fd";
  bool has_socket = false;
  for (int k = 0; k < 200 && !has_socket; ++k) {
    ASSERT_TRUE(dump_->running()) << "candump ended: " << readAll(tmp_->file("candump.err"));
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(fds, ec)) {
      std::error_code ec2;
      const auto target = std::filesystem::read_symlink(e.path(), ec2).string();
      if (target.rfind("socket:", 0) == 0) has_socket = true;
    }
    if (!has_socket) ::usleep(20'000);
  }
  ASSERT_TRUE(has_socket) << "candump opened no socket";
  ::usleep(200'000);

  startSim({});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  const std::uint64_t enabled_cycles = drv_->cycles();

  const std::vector<double> tau = {1.0, 0.0, -0.5, 0.0};
  constexpr std::size_t kCycles = 1200;
  const std::int64_t t0 = monotonicNs();
  for (std::size_t k = 0; k < kCycles; ++k) {
    cycle(tau);
    ASSERT_TRUE(last_status_.isOk()) << k << ": " << last_status_.what();
    ASSERT_FALSE(drv_->inSafeState()) << k << ": " << drv_->describeSafeState();
  }
  // the TPDOs answering the last SYNC
  ::usleep(5000);
  drv_->receive(*bus_, monotonicNs());
  const double T = static_cast<double>(monotonicNs() - t0) * 1e-9;

  // I θ̈ = τ − b θ̇ − τ_c from rest: v = v∞ (1 − e^{−t/τ}), θ = v∞ (t − τ (1 − e^{−t/τ})),
  // v∞ = (τ − τ_c)/b, τ = I/b (the sim's default joint, JointPhysics{})
  const JointPhysics ph;
  const double tc = ph.inertia_kg_m2 / ph.viscous_nm_s_per_rad;
  for (std::size_t i : {std::size_t{0}, std::size_t{2}}) {
    const double sign = tau[i] > 0 ? 1.0 : -1.0;
    const double v_inf = sign * (std::abs(tau[i]) - ph.coulomb_nm) / ph.viscous_nm_s_per_rad;
    const double v = v_inf * (1.0 - std::exp(-T / tc));
    const double p = v_inf * (T - tc * (1.0 - std::exp(-T / tc)));
    const JointState& j = drv_->joint(i);
    std::printf(
        "joint %zu: tau %+.2f N*m for %zu cycles (%.3f s): position %+.4f rad (physics %+.4f), "
        "velocity %+.4f rad/s (physics %+.4f), torque actual %+.3f N*m\n",
        i, tau[i], kCycles, T, j.position_rad, p, j.velocity_rad_s, v, j.torque_nm);
    EXPECT_GT(j.position_rad * sign, 0.0) << "joint " << i << " moved the wrong way";
    EXPECT_NEAR(j.velocity_rad_s, v, 0.15 * std::abs(v)) << "joint " << i;
    EXPECT_NEAR(j.position_rad, p, 0.20 * std::abs(p)) << "joint " << i;
    EXPECT_NEAR(j.torque_nm, tau[i], 0.051) << "joint " << i;
  }
  for (std::size_t i : {std::size_t{1}, std::size_t{3}}) {
    EXPECT_NEAR(drv_->joint(i).position_rad, 0.0, 1e-3) << "joint " << i << " (no torque) moved";
    EXPECT_NEAR(drv_->joint(i).velocity_rad_s, 0.0, 1e-3) << "joint " << i;
  }
  std::uint64_t missed = 0;
  for (std::size_t i = 0; i < kDrives; ++i) {
    EXPECT_GE(drv_->joint(i).tpdos, static_cast<std::uint64_t>(kCycles) * 9 / 10) << i;
    missed += drv_->joint(i).missed_pdos;
  }
  std::printf(
      "%llu cycles in all, %llu missed TPDOs over 4 drives, %ld stalls, "
      "%llu send failures\n",
      static_cast<unsigned long long>(drv_->cycles()), static_cast<unsigned long long>(missed),
      stalls_, static_cast<unsigned long long>(drv_->sendFailures()));
  // missed_pdos counts TPDOs later than one period: in the VM that is most of them
  // (the sim's polls are late), so it is reported, not asserted
  EXPECT_EQ(drv_->sendFailures(), 0u);

  // disable, then the drives report switch on disabled (NMT stays operational)
  drv_->requestDisable();
  const std::vector<double> zero(kDrives, 0.0);
  for (int k = 0; k < 50; ++k) cycle(zero);
  for (std::size_t i = 0; i < kDrives; ++i) {
    EXPECT_EQ(drv_->joint(i).state, cia402::State::kSwitchOnDisabled) << i;
  }
  drainMonitor();
  EXPECT_EQ(groups_.size(), drv_->cycles()) << "the monitor socket saw every SYNC";

  // the sim's own account (its --json summary on SIGTERM)
  EXPECT_EQ(sim_->stop(SIGTERM, 5000), 0) << readAll(sim_err_);
  const auto report = nlohmann::json::parse(readAll(sim_out_), nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << readAll(sim_out_);
  ASSERT_EQ(report["drives"].size(), kDrives);
  for (std::size_t i = 0; i < kDrives; ++i) {
    const auto& d = report["drives"][i];
    EXPECT_EQ(d["node_id"].get<int>(), static_cast<int>(i + 1));
    EXPECT_GE(d["syncs"].get<std::uint64_t>(), drv_->cycles() * 9 / 10) << i;
    EXPECT_GE(d["rpdos"].get<std::uint64_t>(), drv_->cycles() * 9 / 10) << i;
    EXPECT_EQ(d["sdo_aborts"].get<std::uint64_t>(), 0u) << i;
    EXPECT_EQ(d["cia402"].get<std::string>(), "switch_on_disabled") << i;
  }
  sim_.reset();

  // candump's log, read by our parser
  EXPECT_EQ(dump_->stop(SIGINT, 5000), 0) << readAll(tmp_->file("candump.err"));
  dump_.reset();
  std::ifstream in(log);
  std::string line;
  std::size_t lines = 0, syncs = 0, nmt_reset = 0, nmt_start = 0, sdo_req = 0, sdo_resp = 0;
  std::array<std::size_t, kDrives> rpdos{}, tpdo1{}, tpdo2{}, torque_rpdos{};
  std::array<std::optional<std::int32_t>, kDrives> first_pos, last_pos;
  std::size_t drop_lines = 0;
  for (; std::getline(in, line); ++lines) {
    if (line.rfind("DROPCOUNT", 0) == 0) {
      ++drop_lines;
      std::printf("candump: %s\n", line.c_str());
      continue;
    }
    auto rec = parseCandumpLine(line);
    ASSERT_TRUE(rec) << "line " << lines + 1 << ": " << rec.error().message << "\n" << line;
    const CanFrame& f = rec->frame;
    EXPECT_EQ(rec->iface, iface());
    if (f.id == 0x000 && f.len == 2) {
      nmt_reset += f.data[0] == 0x82;
      nmt_start += f.data[0] == 0x01;
    } else if (f.id == 0x080 && f.len == 0) {
      ++syncs;
    } else if (f.id > 0x600 && f.id <= 0x600 + kDrives) {
      ++sdo_req;
    } else if (f.id > 0x580 && f.id <= 0x580 + kDrives) {
      ++sdo_resp;
    } else if (f.id > 0x200 && f.id <= 0x200 + kDrives && f.len == 4) {
      const std::size_t i = f.id - 0x201;
      ++rpdos[i];
      const auto permille = static_cast<std::int16_t>(f.data[2] | f.data[3] << 8);
      // rated 1000 mN·m at the motor × gear 100: 0.1 N·m per mille at the joint
      if (permille != 0) {
        ++torque_rpdos[i];
        EXPECT_EQ(permille, static_cast<std::int16_t>(std::lround(tau[i] * 10))) << "drive " << i;
      }
    } else if (f.id > 0x180 && f.id <= 0x180 + kDrives && f.len == 6) {
      const std::size_t i = f.id - 0x181;
      ++tpdo1[i];
      const auto pos = static_cast<std::int32_t>(static_cast<std::uint32_t>(f.data[2]) |
                                                 static_cast<std::uint32_t>(f.data[3]) << 8 |
                                                 static_cast<std::uint32_t>(f.data[4]) << 16 |
                                                 static_cast<std::uint32_t>(f.data[5]) << 24);
      if (!first_pos[i]) first_pos[i] = pos;
      last_pos[i] = pos;
    } else if (f.id > 0x280 && f.id <= 0x280 + kDrives) {
      ++tpdo2[f.id - 0x281];
    }
  }
  std::printf(
      "candump -L: %zu lines, %zu SYNC, NMT reset comm %zu / start %zu, SDO %zu/%zu, "
      "RPDO1 %zu %zu %zu %zu, TPDO1 %zu %zu %zu %zu, TPDO2 %zu %zu %zu %zu\n",
      lines, syncs, nmt_reset, nmt_start, sdo_req, sdo_resp, rpdos[0], rpdos[1], rpdos[2], rpdos[3],
      tpdo1[0], tpdo1[1], tpdo1[2], tpdo1[3], tpdo2[0], tpdo2[1], tpdo2[2], tpdo2[3]);
  // every frame, unless candump itself says it lost some (then most of them)
  const std::size_t want = drop_lines == 0 ? drv_->cycles() : drv_->cycles() * 9 / 10;
  const auto seenAll = [&](std::size_t n) { return drop_lines == 0 ? n == want : n >= want; };
  EXPECT_TRUE(seenAll(syncs)) << syncs << " SYNCs of " << drv_->cycles() << " cycles";
  EXPECT_EQ(nmt_reset, kDrives);
  EXPECT_EQ(nmt_start, kDrives);
  EXPECT_GT(sdo_req, 20 * kDrives);
  EXPECT_EQ(sdo_req, sdo_resp);
  for (std::size_t i = 0; i < kDrives; ++i) {
    EXPECT_TRUE(seenAll(rpdos[i])) << i << ": " << rpdos[i] << " RPDO1s";
    EXPECT_GE(tpdo1[i], drv_->cycles() * 9 / 10) << i;
    EXPECT_GE(tpdo2[i], drv_->cycles() * 9 / 10) << i;
    ASSERT_TRUE(first_pos[i] && last_pos[i]) << i;
  }
  EXPECT_GE(torque_rpdos[0],
            drop_lines == 0 ? std::size_t{kCycles} : std::size_t{kCycles} * 9 / 10);
  EXPECT_GE(torque_rpdos[2],
            drop_lines == 0 ? std::size_t{kCycles} : std::size_t{kCycles} * 9 / 10);
  EXPECT_EQ(torque_rpdos[1], 0u);
  EXPECT_GT(*last_pos[0], *first_pos[0] + 1000);  // counts: forward
  EXPECT_LT(*last_pos[2], *first_pos[2] - 1000);  // backward
  EXPECT_EQ(*last_pos[1], *first_pos[1]);
  EXPECT_EQ(*last_pos[3], *first_pos[3]);
  (void)enabled_cycles;
  std::printf("session: %s s of cycles\n", seconds(T).c_str());
}

// --stop-heartbeat-at: drive 2's heartbeats stop; the driver's timeout fires
TEST_F(ExoSocketCan, HeartbeatLossReachesTheSafeStateWhenItsTimeoutExpires) {
  startSim({"--stop-heartbeat-at", seconds(kFaultAtS), "--fault-drive", "2"});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  expectEnabledBeforeFault();
  if (HasFatalFailure()) return;
  const std::vector<double> tau = {0.5, 0.5, 0.5, 0.5};
  const long k = runUntilSafe(tau, 8000);
  std::printf("safe after %ld torque cycles\n", k);
  expectSafeOnTheBus(tau, SafeReason::kHeartbeatLost, 2);
  EXPECT_NE(drv_->describeSafeState().find("node 3"), std::string::npos)
      << drv_->describeSafeState();
  // the bound: the timeout counted from the cycle that read the last heartbeat
  // the monitor saw (by the cycles' own clock: the VM's are irregular)
  ASSERT_NE(last_heartbeat_ns_[2], 0) << "the monitor saw no heartbeat of drive 2";
  const auto [lo, hi] = timeoutBound(cycle_now_, last_heartbeat_ns_[2], 600'000'000);
  std::printf("heartbeat: last one at %.3f s, safe in cycle %ld, bound [%ld, %ld]\n",
              static_cast<double>(last_heartbeat_ns_[2] - sim_boot_ns_) * 1e-9, safe_cycle_, lo,
              hi);
  EXPECT_GE(safe_cycle_, lo);
  EXPECT_LE(safe_cycle_, hi);
  EXPECT_FALSE(drv_->requestEnable(monotonicNs()).isOk()) << "re-enabled with a silent drive";
}

// --emcy-at: drive 1 sends EMCY 0x2310 and faults
TEST_F(ExoSocketCan, SimulatedEmcyReachesTheSafeStateWithinOneCycle) {
  startSim({"--emcy-at", seconds(kFaultAtS), "--fault-drive", "1"});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  expectEnabledBeforeFault();
  if (HasFatalFailure()) return;
  const std::vector<double> tau = {0.5, 0.5, 0.5, 0.5};
  const long k = runUntilSafe(tau, 8000);
  std::printf("safe after %ld torque cycles\n", k);
  expectSafeOnTheBus(tau, SafeReason::kEmergency, 1);
  expectEmcyWithinOneCycle();
  const std::string why = drv_->describeSafeState();
  EXPECT_NE(why.find("0x2310"), std::string::npos) << why;
  EXPECT_NE(why.find("node 2"), std::string::npos) << why;
  EXPECT_EQ(drv_->joint(1).state, cia402::State::kFault);
  EXPECT_GE(drv_->joint(1).emcys, 1u);
}

// --silent-at: drive 3 sends and answers nothing (heartbeats and TPDOs stop)
TEST_F(ExoSocketCan, SilentDriveReachesTheSafeStateAtTheFeedbackAgeLimit) {
  startSim({"--silent-at", seconds(kFaultAtS), "--fault-drive", "3"});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  expectEnabledBeforeFault();
  if (HasFatalFailure()) return;
  const std::vector<double> tau = {0.5, 0.5, 0.5, 0.5};
  const long k = runUntilSafe(tau, 8000);
  std::printf("safe after %ld torque cycles; drive 3 missed %llu TPDOs\n", k,
              static_cast<unsigned long long>(drv_->joint(3).missed_pdos));
  // its TPDOs stop with it: the feedback-age limit trips before the heartbeat timeout
  expectSafeOnTheBus(tau, SafeReason::kStaleFeedback, 3);
  EXPECT_NE(drv_->describeSafeState().find("node 4"), std::string::npos)
      << drv_->describeSafeState();
  // the bound: the limit counted from the cycle that read the drive's last TPDO
  // pair the monitor saw (the older of TPDO1 and TPDO2)
  const std::int64_t last = std::min(last_tpdo1_ns_[3], last_tpdo2_ns_[3]);
  ASSERT_NE(last, 0) << "the monitor saw no TPDO pair of drive 3";
  const auto [lo, hi] =
      timeoutBound(cycle_now_, last, static_cast<std::int64_t>(kFeedbackAgePeriods) * kPeriodNs);
  std::printf("silent: last TPDO pair at %.3f s, safe in cycle %ld, bound [%ld, %ld]\n",
              static_cast<double>(last - sim_boot_ns_) * 1e-9, safe_cycle_, lo, hi);
  EXPECT_GE(safe_cycle_, lo);
  EXPECT_LE(safe_cycle_, hi);
}

// --drop-out-at: drive 1 leaves operation enabled by itself (to switch on
// disabled); the driver must not walk it back on: the safe state in the cycle
// that reads the TPDO1 saying so, and no enable operation goes out after it
TEST_F(ExoSocketCan, DropOutReachesTheSafeStateAndNothingReEnables) {
  startSim({"--drop-out-at", seconds(kFaultAtS), "--fault-drive", "1"});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  expectEnabledBeforeFault();
  if (HasFatalFailure()) return;
  const std::vector<double> tau = {0.5, 0.5, 0.5, 0.5};
  const long k = runUntilSafe(tau, 8000);
  std::printf("safe after %ld torque cycles\n", k);
  expectSafeOnTheBus(tau, SafeReason::kDriveDroppedOut, 1);
  const std::string why = drv_->describeSafeState();
  EXPECT_NE(why.find("node 2"), std::string::npos) << why;
  EXPECT_NE(why.find("switch_on_disabled"), std::string::npos) << why;
  ASSERT_NE(first_off_ns_[1], 0) << "the monitor saw no TPDO1 of the drop-out";
  // r: the first cycle stamped at or after the frame's arrival. The frame is read
  // in r, or in the next (the socket race), or in r − 1: a cycle is stamped
  // before it reads, so a frame arriving between r − 1's stamp and its read is
  // read there (seen once under TCG: arrival 3.000 s, safe in r − 1)
  long r = -1;
  for (std::size_t c = 0; c < cycle_now_.size() && r < 0; ++c) {
    if (cycle_now_[c] >= first_off_ns_[1]) r = static_cast<long>(c);
  }
  std::printf("drop-out: TPDO1 at %.3f s, read in cycle %ld, safe in cycle %ld\n",
              static_cast<double>(first_off_ns_[1] - sim_boot_ns_) * 1e-9, r, safe_cycle_);
  EXPECT_GE(safe_cycle_, r - 1);
  EXPECT_LE(safe_cycle_, r + 1);
  for (std::size_t g = static_cast<std::size_t>(safe_cycle_); g < groups_.size(); ++g) {
    for (std::size_t i = 0; i < kDrives; ++i) {
      EXPECT_NE(groups_[g].rpdo[i].cw, cia402::kCwEnableOperation) << "group " << g << " " << i;
      EXPECT_NE(groups_[g].rpdo[i].cw, cia402::kCwShutdown) << "group " << g << " " << i;
    }
  }
}

// --delay-pdo-us from --delay-pdo-at: drive 0's TPDOs come 600 ms late (more
// than the 400-period limit): stale feedback, bounded from its last TPDO in time
TEST_F(ExoSocketCan, LateTpdosReachTheSafeStateAtTheFeedbackAgeLimit) {
  startSim(
      {"--delay-pdo-us", "600000", "--delay-pdo-at", seconds(kFaultAtS), "--fault-drive", "0"});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  expectEnabledBeforeFault();
  if (HasFatalFailure()) return;
  const std::vector<double> tau = {0.5, 0.5, 0.5, 0.5};
  const long k = runUntilSafe(tau, 8000);
  // before the late ones arrive (600 ms after the gap began)
  const std::int64_t last = std::min(last_tpdo1_ns_[0], last_tpdo2_ns_[0]);
  ASSERT_NE(last, 0) << "the monitor saw no TPDO pair of drive 0";
  std::printf("safe after %ld torque cycles\n", k);
  expectSafeOnTheBus(tau, SafeReason::kStaleFeedback, 0);
  EXPECT_NE(drv_->describeSafeState().find("node 1"), std::string::npos)
      << drv_->describeSafeState();
  const auto [lo, hi] =
      timeoutBound(cycle_now_, last, static_cast<std::int64_t>(kFeedbackAgePeriods) * kPeriodNs);
  std::printf("late TPDOs: last in time at %.3f s, safe in cycle %ld, bound [%ld, %ld]\n",
              static_cast<double>(last - sim_boot_ns_) * 1e-9, safe_cycle_, lo, hi);
  EXPECT_GE(safe_cycle_, lo);
  EXPECT_LE(safe_cycle_, hi);
}

// a NaN command: the safe state in the very send() that gets it
TEST_F(ExoSocketCan, NanCommandReachesTheSafeStateInTheSameCycle) {
  startSim({});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  const std::vector<double> ok = {0.5, 0.5, 0.5, 0.5};
  for (int k = 0; k < 300; ++k) cycle(ok);
  ASSERT_FALSE(drv_->inSafeState()) << drv_->describeSafeState();
  const long nan_cycle = static_cast<long>(drv_->cycles());
  const std::vector<double> bad = {0.5, std::nan(""), 0.5, 0.5};
  cycle(bad);
  EXPECT_EQ(last_status_.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(safe_cycle_, nan_cycle);
  expectSafeOnTheBus(ok, SafeReason::kNonFiniteCommand, -1);
}

// an EMCY from node 1 sent by can-utils' cansend (a peer that is not ours)
TEST_F(ExoSocketCan, CansendEmcyReachesTheSafeStateWithinOneCycle) {
  const std::string cansend = tool("cansend");
  if (HasFailure()) return;
  startSim({});
  if (HasFatalFailure()) return;
  bootAndEnable();
  if (HasFatalFailure()) return;
  const std::vector<double> tau = {0.5, 0.5, 0.5, 0.5};
  for (int k = 0; k < 300; ++k) cycle(tau);
  ASSERT_FALSE(drv_->inSafeState()) << drv_->describeSafeState();
  std::string why;
  auto peer = Child::spawn({cansend, iface(), "081#1023010000000000"}, tmp_->file("cansend.out"),
                           tmp_->file("cansend.err"), why);
  ASSERT_TRUE(peer) << why;
  const long k = runUntilSafe(tau, 10000);  // the process start is slow in the VM
  std::printf("safe %ld cycles after spawning cansend\n", k);
  EXPECT_TRUE(peer->wait(5000));
  EXPECT_EQ(peer->exitCode(), 0) << readAll(tmp_->file("cansend.err"));
  expectSafeOnTheBus(tau, SafeReason::kEmergency, -1);
  expectEmcyWithinOneCycle();
  EXPECT_EQ(drv_->safeDrive(), 0u);
  const std::string text = drv_->describeSafeState();
  EXPECT_NE(text.find("0x2310"), std::string::npos) << text;
  EXPECT_NE(text.find("node 1"), std::string::npos) << text;
  EXPECT_EQ(drv_->joint(0).last_emcy_code, 0x2310);
}

#ifdef HC_EXO_EXE
// ---- hc-exo, the commissioning tool, against the simulated drives --------------------

/// Under qemu's TCG (an emulated CPU, about 100 times slower; toolchain/vcan-vm.sh
/// says so on the guest's kernel command line).
bool underTcg() {
  std::string cmdline;
  if (auto t = app::readFile("/proc/cmdline")) cmdline = *t;
  return cmdline.find("hc_accel=tcg") != std::string::npos;
}

/// hc-exo's run is a coupling loop under the deadline monitor. Under TCG single
/// cycles take tens of ms, and more than 100 ms now and then (seen at cycles 3
/// and 41 of a 1 kHz run, against a hard limit of 100 periods = 100 ms): there
/// these tests, which check behaviour, not timing, run at 200 Hz with the
/// monitor at its widest (a hard limit of 500 ms).
std::vector<std::string> withVmMonitor(std::vector<std::string> argv) {
  if (underTcg()) {
    argv.insert(argv.end(),
                {"--rate-hz", "200", "--hard-limit-periods", "100", "--max-overruns", "1000"});
  }
  return argv;
}

nlohmann::json runHcExo(const std::vector<std::string>& args, const std::string& dir, int& code) {
  std::vector<std::string> argv = {HC_EXO_EXE, "--iface", iface()};
  argv.insert(argv.end(), args.begin(), args.end());
  if (!args.empty() && args[0] == "run") argv = withVmMonitor(argv);
  app::ProcessOptions po;
  po.stdout_path = dir + "/hc-exo.out";
  po.stderr_path = dir + "/hc-exo.err";
  auto r = app::runProcess(argv, po);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  code = r && r->exited ? r->exit_code : -1;
  const std::string out = readAll(po.stdout_path);
  std::printf("%s: %s\n", app::commandLine(argv).c_str(),
              r ? r->describe().c_str() : "not started");
  auto j = nlohmann::json::parse(out, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << out << readAll(po.stderr_path);
  return j.is_discarded() ? nlohmann::json::object() : j;
}

// scan (no state change: the drives stay pre-operational), then a 1 s run
TEST_F(ExoSocketCan, HcExoScanThenRun) {
  startSim({});
  if (HasFatalFailure()) return;
  int code = -1;
  const auto scan = runHcExo({"scan", "--json", "--sdo-timeout-ms", "1000"}, tmp_->path(), code);
  EXPECT_EQ(code, 0) << scan.dump(2);
  ASSERT_EQ(scan.value("drives", nlohmann::json::array()).size(), kDrives) << scan.dump(2);
  for (std::size_t i = 0; i < kDrives; ++i) {
    const auto& d = scan["drives"][i];
    EXPECT_EQ(d["node_id"].get<int>(), static_cast<int>(i + 1));
    EXPECT_TRUE(d["heard"].get<bool>());
    EXPECT_EQ(d["nmt"], "pre-operational") << "a scan must not start the drives";
    EXPECT_EQ(d["state"], "switch_on_disabled");
    EXPECT_EQ(d["device_type"].get<std::uint32_t>(), canopen::kDeviceTypeCia402Servo);
    EXPECT_TRUE(d["cia402"].get<bool>());
    EXPECT_EQ(d["serial"].get<std::uint32_t>(), i + 1);
    EXPECT_EQ(d["error"], "");
  }
  const auto run = runHcExo({"run",
                             "--no-bus-check",
                             "--duration-s",
                             "1",
                             "--torque-nm",
                             "1",
                             "--frequency-hz",
                             "0.5",
                             "--heartbeat-ms",
                             "100",
                             "--heartbeat-timeout-ms",
                             "600",
                             "--master-heartbeat-ms",
                             "100",
                             "--consumer-timeout-ms",
                             "600",
                             "--max-feedback-age-periods",
                             "400",
                             "--sdo-timeout-ms",
                             "1000",
                             "--json"},
                            tmp_->path(), code);
  EXPECT_EQ(code, 0) << run.dump(2);
  EXPECT_EQ(run["ended"], "completed") << run.dump(2);
  // the VM's wake-ups are late: hc-exo skips the missed releases (its grid stays), so
  // a 1 s run has fewer than 1000 cycles there; behaviour, not latency, is checked
  const auto cycles = run["cycles"].get<std::uint64_t>();
  std::printf("hc-exo run: %llu cycles (%llu late, %llu releases skipped), enabled after %lld\n",
              static_cast<unsigned long long>(cycles),
              static_cast<unsigned long long>(run["late_cycles"].get<std::uint64_t>()),
              static_cast<unsigned long long>(run["missed_cycles"].get<std::uint64_t>()),
              static_cast<long long>(run["enabled_after_cycles"].get<std::int64_t>()));
  EXPECT_GE(cycles, underTcg() ? 50u : 100u);  // of 200 (TCG) or 1000 releases
  ASSERT_EQ(run.value("drives", nlohmann::json::array()).size(), kDrives) << run.dump(2);
  for (std::size_t i = 0; i < kDrives; ++i) {
    const auto& d = run["drives"][i];
    EXPECT_EQ(d["state"], "switch_on_disabled") << i << ": disabled at the end";
    EXPECT_EQ(d["nmt"], "operational") << i;
    EXPECT_TRUE(d["faults"].empty()) << d.dump();
    EXPECT_GE(d["tpdos"].get<std::uint64_t>(), cycles * 8 / 10) << i;
    EXPECT_NEAR(d["torque_max_nm"].get<double>(), 1.0, 0.051) << i;
  }
  // joint 0: 1 N*m sin(pi t) for 1 s pushes it forward (0.8 N*m above friction at the peak)
  const auto& p0 = run["drives"][0]["position_rad"];
  std::printf("hc-exo run: joint 0 position %+.4f .. %+.4f rad, velocity %+.4f .. %+.4f rad/s\n",
              p0["min"].get<double>(), p0["max"].get<double>(),
              run["drives"][0]["velocity_rad_s"]["min"].get<double>(),
              run["drives"][0]["velocity_rad_s"]["max"].get<double>());
  EXPECT_GT(p0["max"].get<double>(), 0.2);
  EXPECT_GT(run["drives"][0]["velocity_rad_s"]["max"].get<double>(), 0.5);
}

// an EMCY during the run: exit 1, the reason named, the drives disabled
TEST_F(ExoSocketCan, HcExoRunEndsOnAFault) {
  startSim({"--emcy-at", seconds(kFaultAtS), "--fault-drive", "1"});
  if (HasFatalFailure()) return;
  int code = -1;
  const auto run = runHcExo(
      {"run", "--no-bus-check", "--duration-s", "20", "--heartbeat-ms", "100",
       "--heartbeat-timeout-ms", "600", "--master-heartbeat-ms", "100", "--consumer-timeout-ms",
       "600", "--max-feedback-age-periods", "400", "--sdo-timeout-ms", "1000", "--json"},
      tmp_->path(), code);
  EXPECT_EQ(code, 1) << run.dump(2);
  EXPECT_EQ(run["ended"], "fault");
  EXPECT_EQ(run["reason"], "emergency");
  EXPECT_NE(run["message"].get<std::string>().find("0x2310"), std::string::npos) << run.dump(2);
  ASSERT_EQ(run.value("drives", nlohmann::json::array()).size(), kDrives) << run.dump(2);
  EXPECT_FALSE(run["drives"][1]["faults"].empty()) << run.dump(2);
  EXPECT_EQ(run["drives"][1]["last_emcy_code"].get<int>(), 0x2310);
  for (std::size_t i : {std::size_t{0}, std::size_t{2}, std::size_t{3}}) {
    EXPECT_EQ(run["drives"][i]["state"], "switch_on_disabled") << i;
    EXPECT_TRUE(run["drives"][i]["faults"].empty()) << i;
  }
}

// run --device: a device file (the shipped vcan-exo4's joints and scaling, with the
// VM's generous watches) instead of the bus options; the joints by their URDF names
TEST_F(ExoSocketCan, HcExoRunsADeviceFile) {
  startSim({});
  if (HasFatalFailure()) return;
  const std::string file = tmp_->file("vcan-exo4-vm.yaml");
  std::string yaml =
      "name: vcan-exo4-vm\nurdf: exo4\nrate_hz: 1000\nbuses:\n  - {name: arm, "
      "interface: " +
      iface() + ", bitrate: 0}\njoints:\n";
  const char* joints[kDrives] = {"exo_shoulder_abduction", "exo_shoulder_flexion",
                                 "exo_shoulder_rotation", "exo_elbow"};
  for (std::size_t i = 0; i < kDrives; ++i) {
    yaml += "  - {joint: " + std::string(joints[i]) +
            ", bus: arm, node_id: " + std::to_string(i + 1) +
            ", gear_ratio: 100, encoder_counts_per_rev: 4096, torque_limit_nm: 8}\n";
  }
  yaml +=
      "heartbeat_producer_ms: 100\nheartbeat_timeout_ms: 600\nmax_feedback_age_periods: "
      "400\nmaster_heartbeat_ms: 100\nconsumer_timeout_ms: 600\n";
  ASSERT_TRUE(app::writeFile(file, yaml));
  const std::vector<std::string> argv =
      withVmMonitor({HC_EXO_EXE, "--device", file, "run", "--duration-s", "1", "--torque-nm", "1",
                     "--sdo-timeout-ms", "1000", "--json"});
  app::ProcessOptions po;
  po.stdout_path = tmp_->file("exo-device.out");
  po.stderr_path = tmp_->file("exo-device.err");
  auto r = app::runProcess(argv, po);
  ASSERT_TRUE(r) << r.error().message;
  const auto run = nlohmann::json::parse(readAll(po.stdout_path), nullptr, false);
  ASSERT_FALSE(run.is_discarded()) << readAll(po.stdout_path) << readAll(po.stderr_path);
  EXPECT_EQ(r->exit_code, 0) << run.dump(2) << readAll(po.stderr_path);
  EXPECT_EQ(run["ended"], "completed") << run.dump(2);
  EXPECT_EQ(run["device"], "vcan-exo4-vm");
  EXPECT_EQ(run["iface"], iface());
  EXPECT_EQ(run["loop"]["safe_state"], "none");
  std::printf(
      "hc-exo --device: %llu cycles, %llu overruns, wake-up p99 %.1f us, cycle p99 %.1f us\n",
      static_cast<unsigned long long>(run["cycles"].get<std::uint64_t>()),
      static_cast<unsigned long long>(run["loop"]["overruns"].get<std::uint64_t>()),
      run["loop"]["wake_latency_us"]["p99"].get<double>(),
      run["loop"]["cycle_us"]["p99"].get<double>());
  ASSERT_EQ(run.value("drives", nlohmann::json::array()).size(), kDrives) << run.dump(2);
  EXPECT_EQ(run["drives"][3]["joint"], "exo_elbow");
  for (std::size_t i = 0; i < kDrives; ++i) {
    const auto& d = run["drives"][i];
    EXPECT_EQ(d["state"], "switch_on_disabled") << i;
    EXPECT_TRUE(d["faults"].empty()) << d.dump();
    EXPECT_NEAR(d["torque_max_nm"].get<double>(), 1.0, 0.051) << i;
    EXPECT_NE(d["scaling"].get<std::string>().find("0x6091"), std::string::npos) << d.dump();
  }
}

// SIGINT during the run: the drives are quick-stopped and disabled, exit 0
TEST_F(ExoSocketCan, HcExoSigintDisablesTheDrives) {
  startSim({});
  if (HasFatalFailure()) return;
  std::string why;
  auto exo = Child::spawn(withVmMonitor({HC_EXO_EXE,
                                         "--iface",
                                         iface(),
                                         "run",
                                         "--no-bus-check",
                                         "--duration-s",
                                         "60",
                                         "--heartbeat-ms",
                                         "100",
                                         "--heartbeat-timeout-ms",
                                         "600",
                                         "--master-heartbeat-ms",
                                         "100",
                                         "--consumer-timeout-ms",
                                         "600",
                                         "--max-feedback-age-periods",
                                         "400",
                                         "--sdo-timeout-ms",
                                         "1000",
                                         "--json"}),
                          tmp_->file("exo.json"), tmp_->file("exo.err"), why);
  ASSERT_TRUE(exo) << why;
  // until the drives are enabled: their TPDO1 statusword says operation enabled
  std::array<bool, kDrives> enabled{};
  const std::int64_t t0 = monotonicNs();
  std::array<CanFrame, 64> batch;
  while (!(enabled[0] && enabled[1] && enabled[2] && enabled[3])) {
    ASSERT_TRUE(exo->running()) << readAll(tmp_->file("exo.err"));
    ASSERT_LT(secondsSince(t0), 20.0) << "hc-exo did not enable the drives";
    const std::size_t got = bus_->receive(batch);
    for (std::size_t k = 0; k < got; ++k) {
      const CanFrame& f = batch[k];
      if (f.id > 0x180 && f.id <= 0x180 + kDrives && f.len >= 2) {
        const auto sw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
        enabled[f.id - 0x181] = cia402::decodeStatusword(sw) == cia402::State::kOperationEnabled;
      }
    }
    if (got == 0) ::usleep(1000);
  }
  ::usleep(300'000);
  const int code = exo->stop(SIGINT, 10'000);
  const auto run = nlohmann::json::parse(readAll(tmp_->file("exo.json")), nullptr, false);
  ASSERT_FALSE(run.is_discarded())
      << readAll(tmp_->file("exo.json")) << readAll(tmp_->file("exo.err"));
  EXPECT_EQ(code, 0) << run.dump(2);
  EXPECT_EQ(run["ended"], "interrupted") << run.dump(2);
  ASSERT_EQ(run.value("drives", nlohmann::json::array()).size(), kDrives) << run.dump(2);
  for (std::size_t i = 0; i < kDrives; ++i) {
    EXPECT_EQ(run["drives"][i]["state"], "switch_on_disabled") << i;
    EXPECT_EQ(run["drives"][i]["nmt"], "operational") << i << ": NMT stays as it is";
  }
  std::printf("hc-exo stopped by SIGINT after %.3f s of profile, %llu cycles\n",
              run["elapsed_s"].get<double>(),
              static_cast<unsigned long long>(run["cycles"].get<std::uint64_t>()));
}
// ---- hc-exo killed: the drives stop by themselves ------------------------------------

/// What the test's socket saw of hc-exo's heartbeat and the drives around a kill.
struct KillWatch {
  std::array<bool, kDrives> enabled{};          ///< TPDO1 said operation enabled
  std::array<bool, kDrives> torque_seen{};      ///< a TPDO2 with torque actual != 0
  std::array<std::int64_t, kDrives> emcy_ns{};  ///< the first EMCY 0x8130 [socket time]
  std::array<bool, kDrives> pre_operational{};  ///< a heartbeat 0x7F after the kill
  std::int64_t last_master_hb_ns = 0;           ///< hc-exo's last heartbeat (0x77F)
  std::uint64_t master_hbs = 0;
  bool killed = false;
};

class ExoSocketCanKill : public ExoSocketCan {
 protected:
  // reads everything bus_ has (it hears every other socket on the interface)
  void drain(KillWatch& w) {
    std::array<CanFrame, 64> batch;
    while (true) {
      const std::size_t got = bus_->receive(batch);
      for (std::size_t k = 0; k < got; ++k) {
        const CanFrame& f = batch[k];
        if (f.error || f.extended) continue;
        if (f.id == 0x77F && f.len == 1) {
          w.last_master_hb_ns = f.t_ns;
          ++w.master_hbs;
        } else if (f.id > 0x180 && f.id <= 0x180 + kDrives && f.len == 6) {
          const auto sw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
          if (cia402::decodeStatusword(sw) == cia402::State::kOperationEnabled) {
            w.enabled[f.id - 0x181] = true;
          }
        } else if (f.id > 0x280 && f.id <= 0x280 + kDrives && f.len == 6) {
          if ((f.data[4] | f.data[5] << 8) != 0) w.torque_seen[f.id - 0x281] = true;
        } else if (f.id > 0x080 && f.id <= 0x080 + kDrives && f.len == 8) {
          const auto code = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
          std::int64_t& e = w.emcy_ns[f.id - 0x081];
          if (code == canopen::kEmcyHeartbeatError && e == 0) e = f.t_ns;
        } else if (f.id > 0x700 && f.id <= 0x700 + kDrives && f.len == 1 && w.killed &&
                   f.data[0] == 0x7F) {
          w.pre_operational[f.id - 0x701] = true;
        }
      }
      if (got < batch.size()) break;
    }
  }

  /// hc-exo run with a 1 N*m profile and `extra` options, until every drive applies
  /// torque, then SIGKILL; watches the bus for `after_ms` more. Returns the watch.
  KillWatch runAndKill(const std::vector<std::string>& extra, int after_ms) {
    KillWatch w;
    std::vector<std::string> argv = {HC_EXO_EXE,
                                     "--iface",
                                     iface(),
                                     "run",
                                     "--no-bus-check",
                                     "--duration-s",
                                     "60",
                                     "--torque-nm",
                                     "1",
                                     "--heartbeat-ms",
                                     "100",
                                     "--heartbeat-timeout-ms",
                                     "600",
                                     "--max-feedback-age-periods",
                                     "400",
                                     "--sdo-timeout-ms",
                                     "1000",
                                     "--json"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    argv = withVmMonitor(argv);
    std::string why;
    auto exo = Child::spawn(argv, tmp_->file("exo.json"), tmp_->file("exo.err"), why);
    EXPECT_TRUE(exo) << why;
    if (!exo) return w;
    const std::int64_t t0 = monotonicNs();
    auto all = [](const std::array<bool, kDrives>& a) {
      return std::all_of(a.begin(), a.end(), [](bool b) { return b; });
    };
    while (!(all(w.enabled) && all(w.torque_seen))) {
      if (!exo->running() || secondsSince(t0) > 30.0) {
        ADD_FAILURE() << "hc-exo did not get every drive to apply torque: "
                      << readAll(tmp_->file("exo.err"));
        return w;
      }
      drain(w);
      ::usleep(1000);
    }
    for (int k = 0; k < 200; ++k) {  // 200 ms more of torque
      drain(w);
      ::usleep(1000);
    }
    for (std::size_t i = 0; i < kDrives; ++i) {
      EXPECT_EQ(w.emcy_ns[i], 0) << "drive " << i << " stopped before hc-exo was killed";
    }
    EXPECT_TRUE(exo->running()) << readAll(tmp_->file("exo.err"));
    drain(w);
    w.killed = true;
    ::kill(exo->pid(), SIGKILL);  // this child only, by its PID
    EXPECT_TRUE(exo->wait(5000));
    const std::int64_t until = monotonicNs() + std::int64_t{after_ms} * kNsPerMs;
    while (monotonicNs() < until) {
      drain(w);
      ::usleep(1000);
    }
    drain(w);
    return w;
  }

  /// Stops hc-exo-sim (SIGTERM) and returns its JSON summary.
  nlohmann::json simSummary() {
    EXPECT_EQ(sim_->stop(SIGTERM, 5000), 0) << readAll(sim_err_);
    sim_.reset();
    auto j = nlohmann::json::parse(readAll(sim_out_), nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << readAll(sim_out_) << readAll(sim_err_);
    return j.is_discarded() ? nlohmann::json::object() : j;
  }
};

// SIGKILL hc-exo while the drives apply its torque: nothing of hc-exo can act.
// The drives stop by themselves: each one's EMCY 0x8130 comes more than the
// consumer time after hc-exo's last heartbeat on the bus (within a margin for the
// VM's late polls), their heartbeats say pre-operational, and hc-exo-sim's summary
// has each in switch on disabled with torque 0 after one heartbeat event.
TEST_F(ExoSocketCanKill, HcExoSigkillTheDrivesStopByThemselves) {
  constexpr std::int64_t kConsumerMs = 400;
  startSim({});
  if (HasFatalFailure()) return;
  const KillWatch w =
      runAndKill({"--master-heartbeat-ms", "50", "--consumer-timeout-ms", "400"}, 2500);
  if (HasFailure()) return;
  ASSERT_GT(w.master_hbs, 5u) << "no heartbeat of hc-exo on the bus";
  std::int64_t lo = INT64_MAX, hi = 0;
  for (std::size_t i = 0; i < kDrives; ++i) {
    ASSERT_NE(w.emcy_ns[i], 0) << "drive " << i << ": no EMCY 0x8130 after the kill";
    const std::int64_t dt = w.emcy_ns[i] - w.last_master_hb_ns;
    lo = std::min(lo, dt);
    hi = std::max(hi, dt);
    EXPECT_GT(dt, kConsumerMs * kNsPerMs) << "drive " << i << " stopped early";
    EXPECT_LT(dt, (kConsumerMs + 300) * kNsPerMs) << "drive " << i << " (VM margin 300 ms)";
    EXPECT_TRUE(w.pre_operational[i]) << "drive " << i;
  }
  std::printf(
      "hc-exo SIGKILLed: %llu heartbeats of it seen; the drives' EMCY 0x8130 %.1f .. %.1f ms "
      "after its last one (consumer %lld ms)\n",
      static_cast<unsigned long long>(w.master_hbs), static_cast<double>(lo) * 1e-6,
      static_cast<double>(hi) * 1e-6, static_cast<long long>(kConsumerMs));
  const auto j = simSummary();
  ASSERT_EQ(j.value("drives", nlohmann::json::array()).size(), kDrives) << j.dump(2);
  for (std::size_t i = 0; i < kDrives; ++i) {
    const auto& d = j["drives"][i];
    EXPECT_EQ(d["cia402"], "switch_on_disabled") << d.dump();
    EXPECT_EQ(d["nmt"], "pre-operational") << d.dump();
    EXPECT_EQ(d["torque_nm"].get<double>(), 0.0) << d.dump();
    EXPECT_EQ(d["heartbeat_events"].get<int>(), 1) << d.dump();
    EXPECT_EQ(d["consumer_entry"].get<std::uint32_t>(), (127u << 16) | 400u) << d.dump();
  }
}

// The baseline: the same kill with the watch off (--master-heartbeat-ms 0): no
// heartbeat, no EMCY, the drives go on applying the last torque.
TEST_F(ExoSocketCanKill, HcExoSigkillWithoutTheWatchLeavesTheTorqueOn) {
  startSim({});
  if (HasFatalFailure()) return;
  const KillWatch w = runAndKill({"--master-heartbeat-ms", "0"}, 1500);
  if (HasFailure()) return;
  EXPECT_EQ(w.master_hbs, 0u);
  for (std::size_t i = 0; i < kDrives; ++i) EXPECT_EQ(w.emcy_ns[i], 0) << i;
  const auto j = simSummary();
  ASSERT_EQ(j.value("drives", nlohmann::json::array()).size(), kDrives) << j.dump(2);
  int with_torque = 0;
  std::array<bool, kDrives> on{};
  for (std::size_t i = 0; i < kDrives; ++i) {
    const auto& d = j["drives"][i];
    EXPECT_EQ(d["cia402"], "operation_enabled") << d.dump();
    EXPECT_EQ(d["nmt"], "operational") << d.dump();
    EXPECT_EQ(d["heartbeat_events"].get<int>(), 0) << d.dump();
    EXPECT_EQ(d["consumer_entry"].get<std::uint32_t>(), 0u) << d.dump();
    on[i] = d["torque_nm"].get<double>() != 0.0;
    with_torque += on[i];
  }
  // the profile's joint i has phase i·π/2: joints 0 and 2 are sin and −sin, 1 and
  // 3 cos and −cos, so a pair crosses 0 together (and rounds to 0 N·m at the RPDO's
  // resolution near it), but sin and cos never do: one pair at least is on
  static_assert(kDrives == 4);
  EXPECT_TRUE((on[0] && on[2]) || (on[1] && on[3])) << j.dump(2);
  EXPECT_GE(with_torque, 2) << j.dump(2);
  std::printf("hc-exo SIGKILLed without the watch: %d of 4 drives still apply torque 1.5 s on\n",
              with_torque);
}
#endif  // HC_EXO_EXE

}  // namespace
}  // namespace hc::hal
