// The coupling loop as code: every loop-level fault class reaches the bus as
// torque 0 + quick stop within its bound, measured from the cycle the fault
// happens in, on the frames the master sends (a sniffer on the in-process
// bus), not on the loop's own latch; nothing re-enables the drives but an
// explicit resume; the cycle allocates nothing, fault branches included.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <ostream>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/hal/canopen.hpp"
#include "hc/hal/cia402.hpp"
#include "hc/hal/device_config.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/lie.hpp"
#include "hc/sim/model.hpp"
#include "hc/sim/models.hpp"

namespace hc::coupling {
namespace {

constexpr std::int64_t kPeriod = 1'000'000;  // 1 kHz

// what the sniffer decoded from one cycle's RPDO1s (node 1..4)
struct CycleFrames {
  std::array<std::uint16_t, 4> cw{};
  std::array<std::int16_t, 4> torque{};  // per mille of the rated torque
  std::array<bool, 4> seen{};
  bool allSafe() const {
    for (std::size_t i = 0; i < 4; ++i) {
      const bool stop =
          cw[i] == hal::cia402::kCwQuickStop || cw[i] == hal::cia402::kCwDisableVoltage;
      if (!seen[i] || torque[i] != 0 || !stop) return false;
    }
    return true;
  }
  bool anyTorque() const {
    for (std::size_t i = 0; i < 4; ++i) {
      if (seen[i] && torque[i] != 0) return true;
    }
    return false;
  }
  bool anyEnable() const {
    for (std::size_t i = 0; i < 4; ++i) {
      if (seen[i] && (cw[i] & 0x0F) == hal::cia402::kCwEnableOperation) return true;
    }
    return false;
  }
};

// test hook: stalls the (simulated) clock or poisons the command at chosen cycles
struct HookPlan {
  std::int64_t* clock = nullptr;
  std::uint64_t stall_from = ~0ULL, stall_cycles = 0;
  std::int64_t stall_ns = 0;
  std::uint64_t nan_at = ~0ULL;
  /// an active hook: τ += c θ̇ on every joint, a negative damper [N·m·s/rad]
  double push_along_motion = 0.0;
  /// ± this on every joint, alternating each cycle [N·m] (a command that
  /// changes fast, so the pairing of command and interval matters)
  double dither_nm = 0.0;
};
void testHook(const CycleView& v, Command& c, void* user) noexcept {
  auto* p = static_cast<HookPlan*>(user);
  if (p->dither_nm != 0.0 && !v.safe) {
    for (std::size_t i = 0; i < c.joints; ++i)
      c.torque_nm[i] += v.index % 2 ? p->dither_nm : -p->dither_nm;
  }
  if (p->push_along_motion != 0.0 && !v.safe) {
    for (std::size_t i = 0; i < c.joints; ++i) {
      c.torque_nm[i] += p->push_along_motion * v.device->joint(i).velocity_rad_s;
    }
  }
  if (v.index >= p->stall_from && v.index < p->stall_from + p->stall_cycles) {
    *p->clock += p->stall_ns;  // this phase took stall_ns
  }
  if (v.index == p->nan_at) c.torque_nm[1] = std::numeric_limits<double>::quiet_NaN();
}

// The shipped sim-exo4 (apps/devices/sim-exo4.yaml) written out: 4 simulated
// drives on one in-process bus, a scripted operator on each joint.
hal::DeviceConfig simExo4() {
  hal::DeviceConfig d;
  d.name = "sim-exo4";
  d.urdf = "exo4";
  d.buses.push_back({.name = "arm", .interface = "virtual", .bitrate = 0});
  const char* names[4] = {"exo_shoulder_abduction", "exo_shoulder_flexion", "exo_shoulder_rotation",
                          "exo_elbow"};
  const double script[4][4] = {{0.35, 0.20, 0.21, 0.0},
                               {0.50, 0.40, 0.17, 1.0},
                               {0.0, 0.30, 0.29, 2.0},
                               {1.00, 0.45, 0.23, 0.5}};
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
    s.offset_rad = script[i][0];
    s.amplitude_rad = script[i][1];
    s.frequency_hz = script[i][2];
    s.phase_rad = script[i][3];
    d.simulation.push_back(s);
  }
  return d;
}

struct Rig {
  std::int64_t t = 1'000'000'000;
  HookPlan plan;
  sim::Model human, exo_model;
  std::unique_ptr<sim::DynamicsModel> dyn;
  std::unique_ptr<hal::SimulatedExo> sx;
  hal::VirtualBusPort* sniffer = nullptr;
  std::unique_ptr<CouplingLoop> loop;
  std::vector<CycleFrames> frames;  // per loop cycle
  std::vector<hal::CanFrame> sniffed;

  explicit Rig(double max_operator_speed_m_s = 2.0, std::uint32_t warmup_cycles = 1,
               std::vector<guides::GuideConfig> guides = {},
               const control::DevicePortConfig& device_port = {},
               FeedbackMode feedback = FeedbackMode::kForce, double feedback_gain = 1.0,
               bool reverse_device_order = false, const VirtualCouplingConfig& vc = {}) {
    human = sim::loadHumanoid().value();
    exo_model = sim::loadExo4().value();
    dyn = std::make_unique<sim::DynamicsModel>(sim::DynamicsModel::create(human, {}).value());
    LoopClock clock{[](void* u) noexcept { return *static_cast<std::int64_t*>(u); }, nullptr, &t};
    hal::SimulatedExoOptions so;
    so.now = [this] { return t; };
    so.advance = [this](std::int64_t dt) { t += dt; };
    so.enable = true;
    hal::DeviceConfig dc = simExo4();
    if (reverse_device_order) {  // the device lists its joints unlike the model
      std::reverse(dc.joints.begin(), dc.joints.end());
      std::reverse(dc.simulation.begin(), dc.simulation.end());
    }
    auto x = hal::SimulatedExo::create(dc, so);
    if (!x) {
      ADD_FAILURE() << x.error().message;
      return;
    }
    sx = std::move(*x);
    sniffer = sx->attachSniffer(0).value();
    control::ControllerConfig cc;
    cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
    cc.points.push_back(
        control::ControlPointConfig::diagonal("pelvis", "pelvis", 3000, 300, 300, 30));
    sim::ConfigVector q = human.neutral();
    q[human.idx_q[*human.findJoint("r_elbow")]] = 1.0;
    CouplingConfig lc;
    lc.clock = clock;
    lc.max_operator_speed_m_s = max_operator_speed_m_s;
    lc.warmup_cycles = warmup_cycles;
    plan.clock = &t;
    lc.hook = &testHook;
    lc.hook_user = &plan;
    lc.guides = std::move(guides);
    lc.device_port = device_port;
    lc.feedback = feedback;
    lc.feedback_gain = feedback_gain;
    lc.virtual_coupling = vc;
    auto l = CouplingLoop::create(human, *dyn, cc, q, exo_model, *sx, lc);
    if (!l) {
      ADD_FAILURE() << l.error().message;
      return;
    }
    loop = std::move(*l);
    frames.reserve(8192);
    sniffed.resize(256);
  }

  std::int64_t late_next_ns = 0;  // the next cycle wakes this much late (off the grid)

  // one loop cycle at the next release, then the drives answer
  Status cycle() {
    t += late_next_ns;
    late_next_ns = 0;
    const Status s = loop->cycle(t);
    CycleFrames f;
    const std::size_t got = sniffer->receive(sniffed);
    for (std::size_t k = 0; k < got; ++k) {
      const hal::CanFrame& fr = sniffed[k];
      for (std::uint8_t node = 1; node <= 4; ++node) {
        if (fr.id == hal::canopen::defaultRpdo1(node).cob_id && fr.len >= 4) {
          // RPDO1: controlword (16 bits), target torque (16 bits), little endian
          f.cw[node - 1] = static_cast<std::uint16_t>(fr.data[0] | (fr.data[1] << 8));
          f.torque[node - 1] = static_cast<std::int16_t>(fr.data[2] | (fr.data[3] << 8));
          f.seen[node - 1] = true;
        }
      }
    }
    frames.push_back(f);
    sx->poll(t);
    // the next release (a stalled cycle is late: the executor skips to the grid)
    t = ((t / kPeriod) + 1) * kPeriod;
    return s;
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) (void)cycle();
  }
  void drainSniffer() {
    while (sniffer->receive(sniffed) == sniffed.size()) {
    }
  }
};

enum class Inject {
  kHardLimit,
  kOverruns,
  kSolveFailure,
  kTargetJump,
  kNanTorque,
  kRequested,
  kEmcy,
  kBusOff
};

struct Case {
  const char* name;
  Inject inject;
  LoopFault expected;
  int bound;  // the safe frames go out in cycle k + bound at the latest
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class LoopFaults : public ::testing::TestWithParam<Case> {};

TEST_P(LoopFaults, SafeFramesWithinBoundFromTheFault) {
  const Case c = GetParam();
  Rig rig;
  ASSERT_TRUE(rig.loop) << "setup failed";
  rig.drainSniffer();
  rig.run(600);  // enabled, coupled, the operator moving
  ASSERT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  bool coupled = false;
  for (std::size_t i = 500; i < 600; ++i)
    coupled = coupled || (rig.frames[i].anyTorque() && rig.frames[i].anyEnable());
  ASSERT_TRUE(coupled) << "no torque was being sent before the fault: the test proves nothing";
  const auto k = static_cast<std::uint64_t>(rig.frames.size());  // the fault's cycle
  int cycles_in_fault = 1;
  switch (c.inject) {
    case Inject::kHardLimit:  // the hook phase of cycle k takes 3.5 periods
      rig.plan.stall_from = k;
      rig.plan.stall_cycles = 1;
      rig.plan.stall_ns = 3 * kPeriod + kPeriod / 2;
      break;
    case Inject::kOverruns:  // 5 cycles in a row over the 80 % budget, under the hard limit
      rig.plan.stall_from = k;
      rig.plan.stall_cycles = 5;
      rig.plan.stall_ns = kPeriod * 85 / 100;
      cycles_in_fault = 5;
      break;
    case Inject::kSolveFailure:  // the manikin's state is corrupted before cycle k
      rig.loop->manikinConfiguration()[0] = std::numeric_limits<double>::quiet_NaN();
      break;
    case Inject::kTargetJump: {  // an encoder glitch: node 2 reports +0.5 rad once
      hal::VirtualBusPort* forger = rig.sx->bus(0).port(2);  // the sniffer's bus slot is 2
      ASSERT_NE(forger, nullptr);
      hal::canopen::PdoMapping m = hal::canopen::defaultTpdo1(2);
      hal::canopen::ProcessImage img;
      ASSERT_TRUE(img.declare(hal::canopen::kStatusword, 0));
      ASSERT_TRUE(img.declare(hal::canopen::kPositionActual, 0));
      const hal::JointState& j = rig.sx->exo().driver(0).joint(1);
      const auto& sc = rig.sx->exo().driver(0).drive(1).scaling;
      img.setRaw(hal::canopen::kStatusword, 0, 0x0027);  // operation enabled
      img.setRaw(hal::canopen::kPositionActual, 0,
                 static_cast<std::uint32_t>(sc.positionCounts(j.position_rad + 0.5)));
      const hal::CanFrame f = hal::canopen::encodePdo(m, img);
      ASSERT_EQ(forger->send(std::span<const hal::CanFrame>(&f, 1)), 1u);
      break;
    }
    case Inject::kNanTorque:
      rig.plan.nan_at = k;
      break;
    case Inject::kRequested:
      rig.loop->requestSafeState(rig.t);
      break;
    case Inject::kEmcy: {  // the drive's EMCY is on the bus before cycle k reads
      FixedVector<hal::CanFrame, 8> out;
      rig.sx->drive(2).injectFault(0x4310, rig.t, out);
      ASSERT_GT(out.size(), 0u);
      ASSERT_EQ(rig.sx->drive(2).nodeId(), 3);
      hal::VirtualBusPort* field = rig.sx->bus(0).port(1);
      ASSERT_EQ(field->send(std::span<const hal::CanFrame>(out.data(), out.size())), out.size());
      break;
    }
    case Inject::kBusOff:
      rig.sx->master(0).forceBusOff();
      break;
  }
  rig.run(60);
  // the first cycle from k on whose RPDOs all carry torque 0 + quick stop / disable
  std::uint64_t first = ~0ULL;
  for (std::uint64_t i = k; i < rig.frames.size(); ++i) {
    if (rig.frames[i].allSafe()) {
      first = i;
      break;
    }
  }
  const std::uint64_t bound = k + static_cast<std::uint64_t>(cycles_in_fault - 1 + c.bound);
  if (c.inject == Inject::kBusOff) {
    // a bus-off controller sends nothing: the bus carries no torque from cycle k on
    for (std::uint64_t i = k; i < rig.frames.size(); ++i) {
      EXPECT_FALSE(rig.frames[i].anyTorque()) << "cycle " << i;
    }
    rig.sx->master(0).recover();
    rig.run(5);
    first = ~0ULL;
    for (std::uint64_t i = k; i < rig.frames.size(); ++i) {
      if (rig.frames[i].allSafe()) {
        first = i;
        break;
      }
    }
    EXPECT_NE(first, ~0ULL) << "after recovery the first frames must be the safe command";
    for (std::uint64_t i = k; i < first && first != ~0ULL; ++i) {
      EXPECT_FALSE(rig.frames[i].anyTorque());
    }
  } else {
    ASSERT_NE(first, ~0ULL) << c.name << ": no safe frames at all";
    EXPECT_LE(first, bound) << c.name << ": safe frames in cycle " << first - k
                            << " after the fault";
    std::printf(
        "[ fault    ] %-14s fault in cycle k, torque 0 + quick stop on the bus in cycle k+%llu "
        "(bound k+%llu)\n",
        c.name, static_cast<unsigned long long>(first - k),
        static_cast<unsigned long long>(bound - k));
  }
  EXPECT_TRUE(rig.loop->inSafeState());
  EXPECT_EQ(rig.loop->state().fault, c.expected) << rig.loop->describeSafeState();
  EXPECT_FALSE(rig.loop->describeSafeState().empty());
  if (c.expected == LoopFault::kWorldStepFailed) {  // the controller's own reason is named
    EXPECT_NE(rig.loop->describeSafeState().find("non_finite_state"), std::string::npos)
        << rig.loop->describeSafeState();
  }
  // nothing re-enables: no torque, no enable-operation controlword afterwards
  for (std::uint64_t i = first; i < rig.frames.size() && first != ~0ULL; ++i) {
    EXPECT_FALSE(rig.frames[i].anyTorque()) << "cycle " << i;
    EXPECT_FALSE(rig.frames[i].anyEnable()) << "cycle " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Classes, LoopFaults,
    ::testing::Values(Case{"hard_limit", Inject::kHardLimit, LoopFault::kMonitor, 0},
                      // the 5th overrun is known at its endCycle, after its write
                      Case{"overruns", Inject::kOverruns, LoopFault::kMonitor, 1},
                      Case{"solve_failure", Inject::kSolveFailure, LoopFault::kWorldStepFailed, 0},
                      Case{"target_jump", Inject::kTargetJump, LoopFault::kTargetTooFast, 0},
                      Case{"nan_torque", Inject::kNanTorque, LoopFault::kNonFiniteCommand, 0},
                      Case{"requested", Inject::kRequested, LoopFault::kRequested, 0},
                      Case{"emcy", Inject::kEmcy, LoopFault::kDeviceSafeState, 0},
                      Case{"bus_off", Inject::kBusOff, LoopFault::kDeviceSafeState, 0}),
    [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.name); });

// The manikin's start configuration of the Rig, and a frame's pose there.
sim::Se3 rigStartPose(const char* frame) {
  const sim::Model human = sim::loadHumanoid().value();
  sim::ConfigVector q = human.neutral();
  q[human.idx_q[*human.findJoint("r_elbow")]] = 1.0;
  sim::Data d(human);
  sim::forwardKinematics(human, d, q);
  return sim::framePlacement(human, d, *human.findFrame(frame));
}

// The drill of the paper's Fig. 7 on the Rig's hand: an axis guide on a line
// along `direction` through the hand's start position, the tool axis (in the
// hand's frame) along the line at the start, so that engaging turns nothing.
guides::GuideConfig handAxis(const sim::Vec3& direction) {
  const sim::Se3 x0 = rigStartPose("r_hand");
  guides::GuideConfig g;
  g.name = "drill";
  g.type = guides::GuideType::kAxis;
  g.point = "r_hand";
  g.origin = x0.p;
  g.direction = direction.normalized();
  g.tool_axis = x0.R.transpose() * g.direction;
  g.engage_at_s = 0.0;
  g.ramp_s = 0.5;
  return g;
}

// A plane guide on the pelvis (horizontal, through its start): a second guided
// point, whose operator target is the loop's held start target.
guides::GuideConfig pelvisPlane() {
  const sim::Se3 x0 = rigStartPose("pelvis");
  guides::GuideConfig g;
  g.name = "seat";
  g.type = guides::GuideType::kPlane;
  g.point = "pelvis";
  g.origin = x0.p;
  g.direction = sim::Vec3::UnitZ();
  g.tool_axis = x0.R.transpose() * g.direction;
  return g;
}

// The baseline for the gate: without a fault the same rig keeps coupling (so the
// safe frames above come from the faults, not from the rig).
TEST(CouplingLoop, NoFaultKeepsCoupling) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  rig.drainSniffer();
  rig.run(2000);
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  std::size_t torque_cycles = 0;
  for (std::size_t i = 100; i < rig.frames.size(); ++i) torque_cycles += rig.frames[i].anyTorque();
  EXPECT_GT(torque_cycles, 1800u);
  EXPECT_EQ(rig.loop->state().refused_targets, 0u);
  EXPECT_LT(rig.loop->state().tracking_error_m, 0.03);
  EXPECT_EQ(rig.loop->state().hook_calls, 2000u);
  // energy flowed through the hand's port, and the controller stayed passive there
  const auto& L = rig.loop->controller().ledger;
  EXPECT_GT(L.external.energy_j, 0.1);
  EXPECT_GE(L.external.min_energy_j, -1e-3);
}

// The drives sample at the previous cycle's SYNC: after a late cycle, a prompt
// one reads a position that moved over the late interval. That is a person
// moving, not a sensor fault: the speed bound must not trip (it did, under load).
TEST(CouplingLoop, ALateCycleThenAPromptOneIsNotAFastTarget) {
  Rig rig(0.8);  // a bound the operator's 0.3–0.5 m/s stays under, but not over 3.5 ms in 1
  ASSERT_TRUE(rig.loop);
  rig.run(400);
  for (int late = 0; late < 20; ++late) {
    // a wake-up 4.5 ms late (the VM's spikes), then the next release 0.5 ms after it:
    // the prompt cycle reads positions sampled 5.5 ms after the previous ones
    rig.late_next_ns = 4 * kPeriod + kPeriod / 2;
    rig.run(60);
  }
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  EXPECT_EQ(rig.loop->state().refused_targets, 0u);
  // and a real glitch still trips it at that bound
  hal::VirtualBusPort* forger = rig.sx->bus(0).port(2);
  hal::canopen::ProcessImage img;
  ASSERT_TRUE(img.declare(hal::canopen::kStatusword, 0));
  ASSERT_TRUE(img.declare(hal::canopen::kPositionActual, 0));
  img.setRaw(hal::canopen::kStatusword, 0, 0x0027);
  img.setRaw(hal::canopen::kPositionActual, 0,
             static_cast<std::uint32_t>(rig.sx->exo().driver(0).drive(1).scaling.positionCounts(
                 rig.sx->exo().driver(0).joint(1).position_rad + 0.05)));
  const hal::CanFrame f = hal::canopen::encodePdo(hal::canopen::defaultTpdo1(2), img);
  ASSERT_EQ(forger->send(std::span<const hal::CanFrame>(&f, 1)), 1u);
  rig.run(3);
  EXPECT_EQ(rig.loop->state().fault, LoopFault::kTargetTooFast) << rig.loop->describeSafeState();
}

// A stall longer than the hard limit: the hand's real motion over the gap would
// reach the manikin as one step. The loop refuses it itself and names the gap
// (before, the controller's jump backstop refused it as "target_refused:
// target_jump", which read like a bad target; seen under load in hc-couple).
TEST(CouplingLoop, AStallLongerThanTheHardLimitIsNamedForTheGap) {
  Rig rig(0.8);
  ASSERT_TRUE(rig.loop);
  rig.run(400);
  for (int stall = 0; stall < 20 && !rig.loop->inSafeState(); ++stall) {
    rig.late_next_ns = 30 * kPeriod;  // 30 ms late: the hard limit is 3 periods
    rig.run(40);
  }
  ASSERT_TRUE(rig.loop->inSafeState());
  EXPECT_EQ(rig.loop->state().fault, LoopFault::kTargetTooFast) << rig.loop->describeSafeState();
  const std::string why = rig.loop->describeSafeState();
  EXPECT_NE(why.find("the loop was late"), std::string::npos) << why;
  EXPECT_NE(why.find("hard limit (3.0 ms)"), std::string::npos) << why;
  EXPECT_EQ(rig.loop->controller().faults.bits(), 0u) << "the controller never saw the step";
}

// The first cycle is slow everywhere (cold caches, first-touch page faults; under
// qemu's TCG its code is translated: 100+ ms). It writes no torque and is not
// judged by the deadline monitor; the same stall in a later cycle is the hard limit.
TEST(CouplingLoop, TheWarmUpCycleWritesNoTorqueAndIsNotJudged) {
  for (const std::uint32_t warmup : {1u, 0u}) {
    Rig rig(2.0, warmup);
    ASSERT_TRUE(rig.loop);
    rig.plan.stall_from = 0;  // cycle 0's hook phase takes 100 periods
    rig.plan.stall_cycles = 1;
    rig.plan.stall_ns = 100 * kPeriod;
    rig.run(1);
    if (warmup == 0) {  // the baseline: judged like any cycle, it is the hard limit
      EXPECT_EQ(rig.loop->state().fault, LoopFault::kMonitor) << rig.loop->describeSafeState();
      continue;
    }
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    ASSERT_EQ(rig.frames.size(), 1u);
    for (std::size_t d = 0; d < 4; ++d) {
      EXPECT_TRUE(rig.frames[0].seen[d]) << d;
      EXPECT_EQ(rig.frames[0].torque[d], 0) << "the warm-up cycle commanded torque on " << d;
    }
    rig.run(400);
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    bool torque = false;
    for (const CycleFrames& f : rig.frames) torque = torque || f.anyTorque();
    EXPECT_TRUE(torque) << "the coupling never started after the warm-up";
    rig.plan.stall_from = rig.frames.size();  // the same stall later: the hard limit
    rig.run(2);
    EXPECT_EQ(rig.loop->state().fault, LoopFault::kMonitor) << rig.loop->describeSafeState();
  }
}

TEST(CouplingLoop, ResumeOnlyOnRequestAndAfterTheCause) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  rig.drainSniffer();
  rig.run(300);
  rig.plan.nan_at = rig.frames.size();
  rig.run(200);
  ASSERT_TRUE(rig.loop->inSafeState());
  for (std::size_t i = 301; i < rig.frames.size(); ++i) ASSERT_FALSE(rig.frames[i].anyTorque());
  // the drives are disabled by now; resume: the driver walks them back on
  ASSERT_TRUE(rig.loop->requestResume(rig.t).isOk());
  rig.run(300);
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  bool torque = false;
  for (std::size_t i = 700; i < rig.frames.size(); ++i)
    torque = torque || rig.frames[i].anyTorque();
  EXPECT_TRUE(torque) << "coupling did not come back after the resume";
  EXPECT_EQ(rig.loop->state().refused_targets, 0u) << "the hand mapping re-anchors: no jump";
}

TEST(CouplingLoop, ResumeRefusedWhileTheDriveIsInFault) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  rig.run(300);
  FixedVector<hal::CanFrame, 8> out;
  rig.sx->drive(0).injectFault(0x2310, rig.t, out);
  ASSERT_EQ(rig.sx->bus(0).port(1)->send(std::span<const hal::CanFrame>(out.data(), out.size())),
            out.size());
  rig.run(50);
  ASSERT_TRUE(rig.loop->inSafeState());
  EXPECT_FALSE(rig.loop->requestResume(rig.t).isOk());
  EXPECT_TRUE(rig.loop->inSafeState());
}

// With the device port's passivity controller on too (and an active hook, so
// its damper acts inside the guarded run), the whole wrench fed back and the
// virtual coupling on, the cycle still allocates nothing.
TEST(CouplingLoop, CycleDoesNotAllocateFaultsIncluded) {
  for (const bool controller : {false, true}) {
    SCOPED_TRACE(controller ? "hannaford_ryu, wrench, virtual coupling"
                            : "device port: off, force");
    control::DevicePortConfig dp;
    if (controller) dp.controller = control::DevicePassivityMode::kHannafordRyu;
    // the second run also feeds the whole wrench back (the Ker(Jᵀ) split's solve)
    VirtualCouplingConfig vc;
    vc.enabled = controller;  // and the virtual coupling
    Rig rig(2.0, 1, {}, dp, controller ? FeedbackMode::kWrench : FeedbackMode::kForce, 1.0, false,
            vc);
    ASSERT_TRUE(rig.loop);
    if (controller) rig.plan.push_along_motion = 2.0;
    rig.run(200);  // warm-up
    std::uint64_t allocs = 0, frees = 0;
    const std::uint64_t start = rig.frames.size();
    rig.plan.nan_at = start + 1200;      // a fault inside the guarded run
    rig.plan.stall_from = start + 2400;  // and a monitor hard limit
    rig.plan.stall_cycles = 1;
    rig.plan.stall_ns = 4 * kPeriod;
    bool acted = false;
    for (int i = 0; i < 3000; ++i) {
      const test::AllocGuard g;
      (void)rig.loop->cycle(rig.t);
      rig.sx->poll(rig.t);
      if (i == 1800) (void)rig.loop->requestResume(rig.t);
      if (i == 2000) rig.loop->requestSafeState(rig.t);
      if (i == 2200) (void)rig.loop->requestResume(rig.t);
      allocs += g.allocations();
      frees += g.frees();
      rig.t += kPeriod;
      acted = acted || rig.loop->state().device_port_active > 0;  // counts restart on resume
    }
    EXPECT_EQ(allocs, 0u);
    EXPECT_EQ(frees, 0u);
    EXPECT_TRUE(
        rig.loop->state().faults.count(static_cast<std::size_t>(LoopFault::kNonFiniteCommand)) > 0);
    EXPECT_TRUE(rig.loop->state().faults.count(static_cast<std::size_t>(LoopFault::kMonitor)) > 0);
    EXPECT_TRUE(acted || !controller) << "the damper never acted";
  }
}

// The device port's observer against the simulated joints' own physics: the
// loop's device-port energy is the operator's work into the virtual side,
// −Σ_joints (the motor's work on its joint, VirtualDrive::motorWorkJ). The
// observer pairs each interval the loop reads with the command held over it:
// on the bus that is the command of delay_cycles = 1 cycle before the last
// (the drives sample at the previous SYNC). Checked per interval (the motor's
// work read after each poll, i.e. at each SYNC: the interval the loop observes
// in cycle k is [SYNC k−2, SYNC k−1]) and in total. A dither of ±0.5 N·m
// alternating each cycle on top of the coupling makes the command change fast:
// the baseline, delay_cycles = 0, charges each interval the neighbouring
// command and misses by far more. The run ends in the safe state (torque 0,
// observed until no command is in flight), so the totals cover the same motion.
TEST(DevicePortLoop, TheObserverIsTheMotorsWorkWithTheBusDelay) {
  double rms[2] = {0.0, 0.0}, total_err[2] = {0.0, 0.0}, work[2] = {0.0, 0.0};
  double mean_work[2] = {0.0, 0.0};
  for (const std::uint32_t delay : {1u, 0u}) {
    control::DevicePortConfig dp;
    dp.delay_cycles = delay;
    Rig rig(2.0, 1, {}, dp);
    ASSERT_TRUE(rig.loop);
    rig.plan.dither_nm = 0.5;
    std::vector<double> e, w;  // after each cycle (and its poll)
    auto motorWork = [&] {
      double sum = 0.0;
      for (std::size_t i = 0; i < 4; ++i) sum += rig.sx->drive(i).motorWorkJ();
      return sum;
    };
    for (int k = 0; k < 4000; ++k) {
      (void)rig.cycle();
      e.push_back(rig.loop->state().device_port_j);
      w.push_back(motorWork());
    }
    ASSERT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    double sq = 0.0, gross = 0.0;
    std::size_t n = 0;
    for (std::size_t k = 100; k < e.size(); ++k) {
      const double de = e[k] - e[k - 1];
      const double truth = -(w[k - 1] - w[k - 2]);
      sq += (de - truth) * (de - truth);
      gross += std::fabs(truth);
      ++n;
    }
    rms[delay] = std::sqrt(sq / static_cast<double>(n));
    mean_work[delay] = gross / static_cast<double>(n);
    rig.loop->requestSafeState(rig.t);
    rig.run(20);
    work[delay] = motorWork();
    total_err[delay] = std::fabs(rig.loop->state().device_port_j + work[delay]);
    std::printf(
        "delay_cycles %u: device port %.6f J, -motor work %.6f J, |total error| %.3e J; per "
        "interval: rms error %.3e J, mean |work| %.3e J\n",
        delay, rig.loop->state().device_port_j, -work[delay], total_err[delay], rms[delay],
        gross / static_cast<double>(n));
    EXPECT_GT(std::fabs(work[delay]), 0.05) << "the run must move energy through the device";
  }
  EXPECT_NEAR(work[0], work[1], 1e-9) << "the observer only watches: the same motion";
  // what is left with the right pairing is the position encoders' resolution,
  // δθ = 2π / (4096 counts · gear 100) = 1.5e-5 rad: per interval |τ|·δθ ≈
  // 1e-5 J at the torques here (1.4 % of an interval's work); in total it
  // telescopes but for the command's changes, Σ Δτ·e_k, a random walk of
  // 1 N·m · 7e-6 rad over √4000 steps ≈ 5e-4 J
  EXPECT_LT(rms[1], 0.03 * mean_work[1]);
  EXPECT_LT(total_err[1], 1e-3 * std::fabs(work[1]));
  EXPECT_GT(rms[0], 20.0 * rms[1]);
  EXPECT_GT(total_err[0], 5.0 * total_err[1]);
}

// An active hook (τ += c θ̇, a negative damper at the device) makes the
// coupling put energy into the operator: with the controller off the
// device-port observer goes well below its bound; with Hannaford–Ryu's
// controller it stays at the bound less a small margin. The margin: the
// controller keeps its forecast above floor_j = 1 mJ, but the forecast takes
// the commands in flight at the current velocity and the drives' rate limit
// and torque quantization change what is applied; the observer (the truth)
// then misses by the forecast's error of a cycle or two, which is well under
// the floor here. 2 mJ is the margin asserted (measured figure in the output).
TEST(DevicePortLoop, TheControllerKeepsAnActiveHookPassiveAtTheDevice) {
  double min_e[2] = {0.0, 0.0};
  for (const bool on : {false, true}) {
    control::DevicePortConfig dp;
    dp.controller =
        on ? control::DevicePassivityMode::kHannafordRyu : control::DevicePassivityMode::kOff;
    Rig rig(2.0, 1, {}, dp);
    ASSERT_TRUE(rig.loop);
    rig.plan.push_along_motion = 2.0;  // [N·m·s/rad]
    double worst = 0.0;
    for (int k = 0; k < 4000; ++k) {
      (void)rig.cycle();
      worst =
          std::min(worst, rig.loop->state().device_port_j - rig.loop->state().device_port_bound_j);
    }
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    const CouplingState& st = rig.loop->state();
    min_e[on] = st.device_port_min_j;
    EXPECT_DOUBLE_EQ(worst, st.device_port_min_j - st.device_port_bound_j);
    std::printf(
        "controller %s: device port %.4f J, min %.4f J (bound %.4f), dissipated %.4f J, "
        "active %llu, saturated %llu, below speed %llu\n",
        on ? "hannaford_ryu" : "off", st.device_port_j, st.device_port_min_j,
        st.device_port_bound_j, st.device_port_dissipated_j,
        static_cast<unsigned long long>(st.device_port_active),
        static_cast<unsigned long long>(st.device_port_saturated),
        static_cast<unsigned long long>(st.device_port_below_speed));
    if (on) {
      EXPECT_GE(st.device_port_min_j, st.device_port_bound_j - 2e-3);
      EXPECT_GT(st.device_port_active, 0u);
      EXPECT_GT(st.device_port_dissipated_j, 0.0);
    } else {
      EXPECT_EQ(st.device_port_active, 0u);
      EXPECT_DOUBLE_EQ(st.device_port_dissipated_j, 0.0);
    }
  }
  EXPECT_LT(min_e[0], -0.1) << "the baseline must not be passive, or the test proves nothing";
}

// In the safe state the controller adds nothing: the frames carry torque 0
// while the operator still moves the joints (the damper would act on that
// motion if filter() ran there).
TEST(DevicePortLoop, TheSafeStateSendsZeroWithTheControllerOn) {
  control::DevicePortConfig dp;
  dp.controller = control::DevicePassivityMode::kHannafordRyu;
  Rig rig(2.0, 1, {}, dp);
  ASSERT_TRUE(rig.loop);
  rig.plan.push_along_motion = 2.0;
  rig.drainSniffer();
  rig.run(500);
  const std::uint64_t active = rig.loop->state().device_port_active;
  EXPECT_GT(active, 0u);
  rig.loop->requestSafeState(rig.t);
  const std::size_t from = rig.frames.size();
  rig.run(200);
  for (std::size_t i = from; i < rig.frames.size(); ++i) {
    ASSERT_FALSE(rig.frames[i].anyTorque()) << "torque in the safe state, cycle " << i;
  }
  EXPECT_EQ(rig.loop->state().device_port_active, active) << "filter() ran in the safe state";
  // a resume starts the port again at the joints' positions
  ASSERT_TRUE(rig.loop->requestResume(rig.t).isOk());
  rig.run(300);
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
  EXPECT_GE(rig.loop->state().device_port_min_j, rig.loop->state().device_port_bound_j - 2e-3);
}

TEST(CouplingLoop, SetupErrorsNameTheField) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  CouplingConfig bad;
  bad.hand_point = "nope";
  control::ControllerConfig cc;
  cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
  auto l = CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model,
                                *rig.sx, bad);
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().message.find("'nope'"), std::string::npos) << l.error().message;
  CouplingConfig nan_gain;
  nan_gain.feedback_gain = std::numeric_limits<double>::quiet_NaN();
  l = CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model, *rig.sx,
                           nan_gain);
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().message.find("feedback_gain"), std::string::npos) << l.error().message;
}

}  // namespace
}  // namespace hc::coupling

namespace hc::coupling {
namespace {

// run() on a VirtualClock: the loop owns the timing; the cycles between the
// first and the last after_cycle allocate nothing; the run ends with the
// drives brought to their safe state.
struct RunProbe {
  std::uint64_t calls = 0;
  test::AllocCounts first{}, last{};
  std::uint64_t stop_at = ~0ULL;
  std::atomic<bool>* stop = nullptr;
  std::uint64_t nan_at = ~0ULL;
  HookPlan* plan = nullptr;
};
void probeAfterCycle(const CycleInfo&, const CouplingLoop&, void* u) noexcept {
  auto* p = static_cast<RunProbe*>(u);
  if (p->calls == 0) p->first = test::threadAllocCounts();
  p->last = test::threadAllocCounts();
  ++p->calls;
  if (p->calls == p->stop_at && p->stop) p->stop->store(true);
}

TEST(CouplingLoopRun, OwnsTheTimingAllocatesNothingAndStopsTheDrives) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  rig.drainSniffer();
  RunProbe probe;
  RunConfig rc;
  rc.duration_s = 2.0;
  rc.after_cycle = &probeAfterCycle;
  rc.after_cycle_user = &probe;
  auto r = rig.loop->run(rc);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->fault_at_end, LoopFault::kNone) << r->fault_description;
  EXPECT_EQ(probe.calls, 2000u);
  EXPECT_EQ(probe.last.allocations() - probe.first.allocations(), 0u);
  EXPECT_EQ(probe.last.free + probe.last.deletes - probe.first.free - probe.first.deletes, 0u);
  EXPECT_EQ(rig.loop->executorStats().cycles, 2000u + rc.shutdown_cycles + 1);
  // after run(): the loop and the drives are in the safe state, no drive enabled
  EXPECT_TRUE(rig.loop->inSafeState());
  EXPECT_EQ(rig.loop->state().fault, LoopFault::kShutdown);
  EXPECT_FALSE(rig.sx->allEnabled());
  std::vector<hal::CanFrame> frames(256);
  std::size_t got = 0, safe = 0, torque = 0;
  while ((got = rig.sniffer->receive(frames)) > 0) {
    for (std::size_t k = 0; k < got; ++k) {
      if (frames[k].id >= 0x201 && frames[k].id <= 0x204) {
        const auto cw = static_cast<std::uint16_t>(frames[k].data[0] | (frames[k].data[1] << 8));
        const auto tq = static_cast<std::int16_t>(frames[k].data[2] | (frames[k].data[3] << 8));
        safe += (cw == hal::cia402::kCwQuickStop || cw == hal::cia402::kCwDisableVoltage) ? 1 : 0;
        torque += tq != 0 ? 1 : 0;
      }
    }
    if (got < frames.size()) break;
  }
  EXPECT_GT(safe, 0u) << "the shutdown sent no quick stop / disable voltage";
}

TEST(CouplingLoopRun, StopRequestAndStopOnSafeState) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  std::atomic<bool> stop{false};
  RunProbe probe;
  probe.stop = &stop;
  probe.stop_at = 700;
  RunConfig rc;
  rc.stop = &stop;
  rc.after_cycle = &probeAfterCycle;
  rc.after_cycle_user = &probe;
  auto r = rig.loop->run(rc);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->stopped_by_request);
  EXPECT_EQ(probe.calls, 700u);
  EXPECT_EQ(r->fault_at_end, LoopFault::kNone);

  Rig rig2;
  ASSERT_TRUE(rig2.loop);
  rig2.plan.nan_at = 300;  // the hook poisons the command at cycle 300
  RunConfig rs;
  rs.stop_on_safe_state = true;
  auto r2 = rig2.loop->run(rs);
  ASSERT_TRUE(r2) << r2.error().message;
  EXPECT_TRUE(r2->stopped_by_safe_state);
  EXPECT_EQ(r2->fault_at_end, LoopFault::kNonFiniteCommand);
  EXPECT_NE(r2->fault_description.find("non_finite_command"), std::string::npos);
  RunConfig never;
  EXPECT_FALSE(rig2.loop->run(never)) << "a run that cannot end is refused";
}

TEST(CouplingLoop, FaultLogHandsOverTheCyclesBeforeTheFault) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  EXPECT_TRUE(rig.loop->faultLog().empty());
  rig.run(400);
  rig.plan.nan_at = rig.frames.size();
  const std::uint64_t k = rig.frames.size();
  rig.run(100);
  const auto log = rig.loop->faultLog();
  ASSERT_EQ(log.size(), kFaultLogCycles);
  EXPECT_EQ(log.back().cycle, k);
  EXPECT_EQ(log.back().fault, LoopFault::kNonFiniteCommand);
  for (std::size_t i = 0; i + 1 < log.size(); ++i) {
    EXPECT_EQ(log[i].cycle + 1, log[i + 1].cycle);
    EXPECT_EQ(log[i].fault, LoopFault::kNone) << i;
  }
  bool moving = false;  // the log holds the real state: the operator was moving
  for (std::size_t i = 1; i < log.size(); ++i) {
    moving = moving || log[i].position_rad[1] != log[0].position_rad[1];
  }
  EXPECT_TRUE(moving);
  EXPECT_EQ(log.back().torque_nm[1], 0.0) << "the command the gate wrote";
}

TEST(CouplingLoop, DeviceJointsAreMappedByName) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  // a model whose joint names are not the device's is refused, naming the joint
  sim::ModelBuilder b("other");
  std::size_t parent = 0;
  for (int j = 0; j < 4; ++j) {
    sim::Inertial in;
    in.mass_kg = 1.0;
    in.inertia_kg_m2 = sim::Mat3::Identity() * 0.01;
    auto body =
        b.addJoint("j" + std::to_string(j), sim::JointType::kRevolute, parent, sim::Se3::identity(),
                   sim::Vec3::UnitZ(), "l" + std::to_string(j), {}, in);
    ASSERT_TRUE(body) << body.error().message;
    parent = *body;
  }
  ASSERT_TRUE(b.addFrame("exo_hand", parent, sim::Se3::identity()));
  auto other = std::move(b).build();
  ASSERT_TRUE(other) << other.error().message;
  control::ControllerConfig cc;
  cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
  auto l = CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), *other, *rig.sx, {});
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().message.find("device joint"), std::string::npos) << l.error().message;
}

}  // namespace
}  // namespace hc::coupling

namespace hc::coupling {
namespace {

// A device loop (no manikin): the hook commands the torques (a commissioning
// profile), under the same monitor, gate and run().
struct Profile {
  double amplitude_nm = 0.3;
  std::uint64_t nan_at = ~0ULL;
  std::uint64_t calls = 0;
};
void profileHook(const CycleView& v, Command& c, void* u) noexcept {
  auto* p = static_cast<Profile*>(u);
  ++p->calls;
  for (std::size_t i = 0; i < c.joints; ++i) {
    c.torque_nm[i] = p->amplitude_nm * std::sin(static_cast<double>(v.index) * 1e-2 + i);
  }
  if (v.index == p->nan_at) c.torque_nm[0] = std::numeric_limits<double>::quiet_NaN();
}

TEST(DeviceLoop, TheHookCommandsAndTheGateStillHolds) {
  Rig rig;  // its coupling loop is not used here; the device is
  ASSERT_TRUE(rig.loop);
  rig.drainSniffer();
  Profile prof;
  CouplingConfig dc;
  dc.clock =
      LoopClock{[](void* u) noexcept { return *static_cast<std::int64_t*>(u); }, nullptr, &rig.t};
  CouplingConfig no_hook = dc;
  EXPECT_FALSE(CouplingLoop::createDeviceLoop(*rig.sx, no_hook)) << "a device loop needs a hook";
  dc.hook = &profileHook;
  dc.hook_user = &prof;
  auto l = CouplingLoop::createDeviceLoop(*rig.sx, dc);
  ASSERT_TRUE(l) << l.error().message;
  EXPECT_FALSE((*l)->hasManikin());
  std::size_t torque = 0;
  std::vector<hal::CanFrame> frames(256);
  for (int k = 0; k < 500; ++k) {
    ASSERT_TRUE((*l)->cycle(rig.t).isOk()) << (*l)->describeSafeState();
    const std::size_t got = rig.sniffer->receive(frames);  // this cycle's frames
    for (std::size_t f = 0; f < got; ++f) {
      const hal::CanFrame& x = frames[f];
      if (x.id >= 0x201 && x.id <= 0x204 && (x.data[2] | x.data[3]) != 0) ++torque;
    }
    rig.sx->poll(rig.t);
    rig.t += kPeriod;
  }
  EXPECT_GT(torque, 1000u) << "the profile reached the drives";
  prof.nan_at = (*l)->state().cycles;
  for (int k = 0; k < 5; ++k) {
    (void)(*l)->cycle(rig.t);
    rig.sx->poll(rig.t);
    rig.t += kPeriod;
  }
  EXPECT_TRUE((*l)->inSafeState());
  EXPECT_EQ((*l)->state().fault, LoopFault::kNonFiniteCommand);
  EXPECT_TRUE(rig.sx->inSafeState());
}

}  // namespace
}  // namespace hc::coupling

namespace hc::coupling {
namespace {

// Passive virtual guides in the loop (loop.hpp, file comment). An axis guide on
// the hand along world x through its start; the shipped sim-exo4's scripted
// operator moves the exoskeleton's hand in 3-D, off that line. Baseline: the same
// rig without the guide.
struct GuideRun {
  double manikin_off_max_m = 0.0;   // the manikin's hand from the line (FK of its q)
  double operator_off_max_m = 0.0;  // the operator's target from the line
  double operator_off_mean_m = 0.0;
  std::size_t offset_cycles = 0;   // cycles with the operator more than 5 mm off the line
  double along_max_n = -INFINITY;  // (force on the operator) · (unit offset), its largest
  double along_mean_n = 0.0;
  double work_max_j = -INFINITY;  // τ · δq for the hand's unit move along the offset, its largest
  std::size_t force_not_spring = 0;  // cycles where f differs from the hand spring's
  double w_min = 1.0;                // the guide's engagement over the measured cycles
};

GuideRun runAndMeasure(Rig& rig, const sim::Vec3& origin, const sim::Vec3& dir, int cycles,
                       int from) {
  GuideRun r;
  sim::Data hd(rig.human);
  sim::Data ed(rig.exo_model);
  const std::size_t hand_frame = *rig.human.findFrame("r_hand");
  const std::size_t exo_hand = *rig.exo_model.findFrame("exo_hand");
  sim::Jacobian J = sim::Jacobian::Zero(6, rig.exo_model.nv);
  auto off = [&](const sim::Vec3& p) {
    const sim::Vec3 rel = p - origin;
    return sim::Vec3(rel - dir * dir.dot(rel));
  };
  double along_sum = 0.0, op_sum = 0.0;
  std::size_t n = 0;
  for (int k = 0; k < cycles; ++k) {
    (void)rig.cycle();
    if (k < from) continue;
    const CouplingState& s = rig.loop->state();
    sim::forwardKinematics(rig.human, hd, rig.loop->manikinConfiguration());
    const sim::Vec3 hand = sim::framePlacement(rig.human, hd, hand_frame).p;
    r.manikin_off_max_m = std::max(r.manikin_off_max_m, off(hand).norm());
    const sim::Vec3 o = off(s.operator_target.pose.p);
    r.operator_off_max_m = std::max(r.operator_off_max_m, o.norm());
    op_sum += o.norm();
    ++n;
    if (s.haptic_force_n != s.force_n) ++r.force_not_spring;
    r.w_min = std::min(r.w_min, s.guide_w);
    if (o.norm() < 5e-3) continue;
    const sim::Vec3 u = o.normalized();
    const double along = -s.haptic_force_n.dot(u);  // the operator gets −g f (g = 1)
    r.along_max_n = std::max(r.along_max_n, along);
    along_sum += along;
    ++r.offset_cycles;
    // in joint space, on the torques written: for the exoskeleton's joint move
    // δq = J⁺ u that moves its hand by u, τᵀ δq = F · u (τ = Jᵀ F)
    sim::ConfigVector qe = rig.exo_model.neutral();
    std::array<int, 4> col{};
    for (std::size_t i = 0; i < 4; ++i) {
      const auto j = *rig.exo_model.findJoint(rig.sx->jointName(i));
      qe[rig.exo_model.idx_q[j]] = rig.sx->joint(i).position_rad;
      col[i] = rig.exo_model.idx_v[j];
    }
    sim::forwardKinematics(rig.exo_model, ed, qe);
    sim::computeFrameJacobian(rig.exo_model, ed, exo_hand, J);
    Eigen::Matrix<double, 3, 4> Jl;
    for (std::size_t i = 0; i < 4; ++i) Jl.col(static_cast<int>(i)) = J.col(col[i]).head<3>();
    const Eigen::Vector4d dq = Jl.completeOrthogonalDecomposition().solve(u);
    double work = 0.0;
    for (std::size_t i = 0; i < 4; ++i) work += s.command.torque_nm[i] * dq[static_cast<int>(i)];
    r.work_max_j = std::max(r.work_max_j, work);
  }
  r.along_mean_n = r.offset_cycles ? along_sum / static_cast<double>(r.offset_cycles) : 0.0;
  r.operator_off_mean_m = n ? op_sum / static_cast<double>(n) : 0.0;
  return r;
}

TEST(GuidedLoop, TheHandStaysOnTheAxisAndTheOperatorIsPulledBackOntoIt) {
  const sim::Vec3 dir = sim::Vec3::UnitX();
  const guides::GuideConfig axis = handAxis(dir);
  Rig free_rig;
  Rig guided(2.0, 1, {axis});
  ASSERT_TRUE(free_rig.loop && guided.loop);
  EXPECT_FALSE(free_rig.loop->hasGuides());
  ASSERT_TRUE(guided.loop->hasGuides());
  EXPECT_TRUE(guided.loop->state().hand_guided);
  // 5 s; measured from 1 s (the ramp: 0.5 s from t = 0)
  const GuideRun f = runAndMeasure(free_rig, axis.origin, dir, 5000, 1000);
  const GuideRun g = runAndMeasure(guided, axis.origin, dir, 5000, 1000);
  std::printf(
      "[ guide    ] free:   manikin's hand off the line max %.1f mm; operator off max %.1f mm, "
      "mean %.1f mm; force on the operator along the offset max %+.2f N, mean %+.2f N\n",
      f.manikin_off_max_m * 1e3, f.operator_off_max_m * 1e3, f.operator_off_mean_m * 1e3,
      f.along_max_n, f.along_mean_n);
  std::printf(
      "[ guide    ] guided: manikin's hand off the line max %.2f mm; operator off max %.1f mm, "
      "mean %.1f mm; force on the operator along the offset max %+.2f N, mean %+.2f N; "
      "tau.dq max %+.3f J; w min %.3f\n",
      g.manikin_off_max_m * 1e3, g.operator_off_max_m * 1e3, g.operator_off_mean_m * 1e3,
      g.along_max_n, g.along_mean_n, g.work_max_j, g.w_min);
  ASSERT_FALSE(free_rig.loop->inSafeState()) << free_rig.loop->describeSafeState();
  ASSERT_FALSE(guided.loop->inSafeState()) << guided.loop->describeSafeState();
  // the baseline: the manikin follows the operator off the line, and what the
  // operator feels is the hand spring's force, as without guides
  EXPECT_GT(f.operator_off_max_m, 0.03) << "the operator must leave the line";
  EXPECT_GT(f.manikin_off_max_m, 0.5 * f.operator_off_max_m);
  EXPECT_EQ(f.force_not_spring, 0u);
  // (a) guided: the operator still leaves the line, the manikin's hand stays on it
  EXPECT_EQ(g.w_min, 1.0);
  EXPECT_GT(g.operator_off_max_m, 0.01) << "the operator must leave the line";
  EXPECT_LT(g.manikin_off_max_m, 5e-3);  // measured 3.9 mm, the operator up to 354 mm off
  // (b) the force on the operator points back onto the line whenever he is off it
  ASSERT_GT(g.offset_cycles, 500u);
  EXPECT_LT(g.along_max_n, 0.0);
  EXPECT_LT(g.work_max_j, 0.0) << "the torques written push the exoskeleton back";
  // the observer, the operator's view, stays above −(S(0) + the tanks)
  const double bound = -(guided.loop->controller().ledger.initial_storage_j +
                         guided.loop->state().guide_tanks_initial_j);
  EXPECT_GE(guided.loop->state().observer_min_j, bound - 1e-3);
  EXPECT_EQ(guided.loop->state().refused_targets, 0u);
}

TEST(GuidedLoop, ABadGuideFailsCreateWithItsMessage) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  guides::GuideConfig g = handAxis(sim::Vec3::UnitX());
  g.name = "bad_drill";
  g.point = "nope";
  CouplingConfig c;
  c.guides = {g};
  control::ControllerConfig cc;
  cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
  auto l =
      CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model, *rig.sx, c);
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().message.find("bad_drill"), std::string::npos) << l.error().message;
  EXPECT_NE(l.error().message.find("guides"), std::string::npos) << l.error().message;
  c.guides[0].point = "r_hand";  // the baseline: the same guide on a point that exists
  l = CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model, *rig.sx, c);
  EXPECT_TRUE(l) << l.error().message;
}

// (c) a non-finite input of the guides' step is the safe state, named: the
// pelvis's held target (the operator's target of a point the exoskeleton does
// not drive) corrupted. Baseline: without guides that target is not used.
TEST(GuidedLoop, ANonFiniteGuideInputIsTheSafeStateNamed) {
  for (const bool with_guides : {false, true}) {
    std::vector<guides::GuideConfig> gs;
    if (with_guides) gs = {handAxis(sim::Vec3::UnitX()), pelvisPlane()};
    Rig rig(2.0, 1, gs);
    ASSERT_TRUE(rig.loop);
    rig.drainSniffer();
    rig.run(600);
    ASSERT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    bool coupled = false;
    for (std::size_t i = 500; i < 600; ++i) coupled = coupled || rig.frames[i].anyTorque();
    ASSERT_TRUE(coupled);
    const std::size_t pelvis = *rig.loop->controllerModel().findPoint("pelvis");
    rig.loop->heldTargets()[pelvis].pose.p.x() = std::numeric_limits<double>::quiet_NaN();
    const std::size_t k = rig.frames.size();
    rig.run(20);
    if (!with_guides) {
      EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
      continue;
    }
    std::size_t first = ~std::size_t{0};
    for (std::size_t i = k; i < rig.frames.size(); ++i) {
      if (rig.frames[i].allSafe()) {
        first = i;
        break;
      }
    }
    ASSERT_NE(first, ~std::size_t{0}) << "no safe frames";
    EXPECT_EQ(first, k) << "the safe command goes out in the cycle of the fault";
    EXPECT_EQ(rig.loop->state().fault, LoopFault::kGuideRefused);
    const std::string why = rig.loop->describeSafeState();
    EXPECT_NE(why.find("guide_refused"), std::string::npos) << why;
    EXPECT_NE(why.find("not finite"), std::string::npos) << why;
    std::printf("[ guide    ] %s\n", why.c_str());
    for (std::size_t i = first; i < rig.frames.size(); ++i) {
      EXPECT_FALSE(rig.frames[i].anyTorque()) << i;
    }
  }
}

// (d) the cycle with guides allocates nothing, their fault, its resume and a
// requested safe state included.
TEST(GuidedLoop, CycleDoesNotAllocateWithGuides) {
  Rig rig(2.0, 1, {handAxis(sim::Vec3::UnitX()), pelvisPlane()});
  ASSERT_TRUE(rig.loop);
  rig.run(200);
  const std::size_t pelvis = *rig.loop->controllerModel().findPoint("pelvis");
  const control::Target held = rig.loop->heldTargets()[pelvis];
  const std::uint64_t steps0 = rig.loop->guideData()->steps;
  std::uint64_t allocs = 0, frees = 0;
  for (int i = 0; i < 3000; ++i) {
    const test::AllocGuard g;
    if (i == 1000) rig.loop->heldTargets()[pelvis].pose.p.x() = std::nan("");
    if (i == 1500) {
      rig.loop->heldTargets()[pelvis] = held;
      (void)rig.loop->requestResume(rig.t);
    }
    if (i == 2000) rig.loop->requestSafeState(rig.t);
    if (i == 2200) (void)rig.loop->requestResume(rig.t);
    (void)rig.loop->cycle(rig.t);
    rig.sx->poll(rig.t);
    allocs += g.allocations();
    frees += g.frees();
    rig.t += kPeriod;
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_GT(rig.loop->state().faults.count(static_cast<std::size_t>(LoopFault::kGuideRefused)), 0u);
  EXPECT_GT(rig.loop->guideData()->steps - steps0, 2000u) << "the guides stepped in the run";
  EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
}

}  // namespace
}  // namespace hc::coupling

namespace hc::coupling {
namespace {

// The exo hand's Jacobian and a configuration of the shipped exo4 (4 revolute
// joints: shoulder abduction, flexion, rotation, elbow), model order.
struct Exo4 {
  sim::Model m = sim::loadExo4().value();
  std::unique_ptr<sim::Data> d = std::make_unique<sim::Data>(m);
  std::size_t hand = *m.findFrame("exo_hand");
  sim::Se3 pose(const sim::ConfigVector& q) {
    sim::forwardKinematics(m, *d, q);
    return sim::framePlacement(m, *d, hand);
  }
  sim::Jacobian jacobian(const sim::ConfigVector& q) {
    sim::forwardKinematics(m, *d, q);
    sim::Jacobian J = sim::Jacobian::Zero(6, m.nv);
    sim::computeFrameJacobian(m, *d, hand, J);
    return J;
  }
};
constexpr std::array<int, 4> kIdentity{0, 1, 2, 3};

// Virtual work: the torques τ = −Jᵀ W on the joints do, over a small joint
// motion δθ, the work −τᵀδθ = Wᵀ (δp; δφ) that W does on the hand's motion,
// with (δp; δφ) taken from the exo's forward kinematics by finite differences
// (δφ = log(R(θ+δθ) R(θ)ᵀ): world-aligned). Checks the Jacobian's ordering
// (linear, then angular) and its axes against the wrench's.
TEST(FeedbackMapping, VirtualWorkAgainstFiniteDifferencesOfTheExoKinematics) {
  Exo4 e;
  ASSERT_EQ(e.m.nv, 4);
  const double qs[3][4] = {{0.35, 0.5, 0.0, 1.0}, {0.1, -0.3, 0.6, 0.4}, {0.6, 0.9, -0.4, 1.4}};
  const sim::Vec6 Ws[2] = {(sim::Vec6() << 3.0, -2.0, 5.0, 0.0, 0.0, 0.0).finished(),
                           (sim::Vec6() << -1.0, 4.0, 2.0, 0.7, -0.3, 0.5).finished()};
  for (const auto& qa : qs) {
    sim::ConfigVector q(4);
    for (int i = 0; i < 4; ++i) q[i] = qa[i];
    const sim::Jacobian J = e.jacobian(q);
    for (const sim::Vec6& W : Ws) {
      std::array<double, 4> tau{};
      mapWrenchToJoints(J, kIdentity, W, 1.0, tau, nullptr);
      for (int k = 0; k < 4; ++k) {
        const double h = 1e-6;
        sim::ConfigVector qp = q, qm = q;
        qp[k] += h;
        qm[k] -= h;
        const sim::Se3 xp = e.pose(qp), xm = e.pose(qm);
        sim::Vec6 dx;
        dx.head<3>() = (xp.p - xm.p) / (2 * h);
        dx.tail<3>() = sim::logSo3(xp.R * xm.R.transpose()) / (2 * h);
        const double work_hand = W.dot(dx);  // per unit δθ_k
        EXPECT_NEAR(-tau[static_cast<std::size_t>(k)], work_hand,
                    1e-6 * (1.0 + std::fabs(work_hand)))
            << "joint " << k;
      }
    }
  }
}

// A pure torque the exo can render: about the axis its joints turn the hand
// about without moving it (J_lin z = 0, 4 joints for 3 positions: the arm's
// swivel), [0; J_ang z] is in J's range: fed back whole, nothing missing. A
// pure torque across it can only be rendered together with a force: the part
// in Ker(Jᵀ) is reported, it does no work on any motion of the device (Jᵀ W_n
// = 0), and what is fed back is the same as for W_r alone.
TEST(FeedbackMapping, ARenderableTorqueIsFedBackAnotherIsReportedMissing) {
  Exo4 e;
  sim::ConfigVector q(4);
  q << 0.35, 0.5, 0.2, 1.0;
  const sim::Jacobian J = e.jacobian(q);
  // z: the joint motion that keeps the hand where it is
  const Eigen::Matrix<double, 3, 4> Jl = J.topRows<3>();
  Eigen::FullPivLU<Eigen::Matrix<double, 3, 4>> lu(Jl);
  ASSERT_EQ(lu.dimensionOfKernel(), 1);
  const Eigen::Vector4d z = lu.kernel().col(0);
  const sim::Vec3 a = (J.bottomRows<3>() * z).normalized();  // the renderable torque's axis
  sim::Vec6 Wa = sim::Vec6::Zero();
  Wa.tail<3>() = 2.0 * a;  // 2 N·m about it
  std::array<double, 4> tau{};
  sim::Vec6 Wn;
  mapWrenchToJoints(J, kIdentity, Wa, 1.0, tau, &Wn);
  const double missing_a = Wn.norm();
  // zero up to the split's damping (λ² x, λ² = 1e-8 m²)
  EXPECT_LT(missing_a, 1e-5 * Wa.norm()) << "a torque the exo can render was reported missing";
  double tn = 0.0;
  for (double t : tau) tn += t * t;
  EXPECT_GT(std::sqrt(tn), 0.1) << "a renderable torque must reach the joints";
  // across it: b ⟂ a
  const sim::Vec3 b = a.unitOrthogonal();
  sim::Vec6 Wb = sim::Vec6::Zero();
  Wb.tail<3>() = 2.0 * b;
  std::array<double, 4> tau_b{};
  mapWrenchToJoints(J, kIdentity, Wb, 1.0, tau_b, &Wn);
  std::printf(
      "pure torque 2 N·m about the swivel axis: |W_n| %.2e; across it: |W_n| force %.3f N, "
      "torque %.3f N·m\n",
      missing_a, Wn.head<3>().norm(), Wn.tail<3>().norm());
  EXPECT_GT(Wn.tail<3>().norm(), 0.2) << "a torque the exo cannot render must be reported";
  // in Ker(Jᵀ) up to the split's damping (Jᵀ W_n = λ² x)
  EXPECT_LT((J.transpose() * Wn).norm(), 1e-6 * Wb.norm()) << "W_n must be in Ker(J^T)";
  std::array<double, 4> tau_r{};
  mapWrenchToJoints(J, kIdentity, Wb - Wn, 1.0, tau_r, nullptr);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(tau_r[i], tau_b[i], 1e-6) << i;
  // a device that lists its joints in another order gets each joint's own torque
  const std::array<int, 4> reversed{3, 2, 1, 0};
  std::array<double, 4> tau_rev{};
  mapWrenchToJoints(J, reversed, Wb, 1.0, tau_rev, nullptr);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(tau_rev[i], tau_b[3 - i]) << i;
}

// In the loop: the command is −g J_devᵀ W of the cycle's haptic wrench (the
// Jacobian recomputed here from the device's reading, in device order), with
// W's torque zero in force mode and not in wrench mode; and with the device's
// joints listed in reverse the torques still go to the joints they belong to.
TEST(FeedbackLoop, TheCommandIsTheWrenchMappedByTheExosJacobian) {
  Exo4 e;
  for (const bool reversed : {false, true}) {
    for (const FeedbackMode mode : {FeedbackMode::kForce, FeedbackMode::kWrench}) {
      SCOPED_TRACE(std::string(feedbackModeName(mode)) + (reversed ? ", reversed device" : ""));
      Rig rig(2.0, 1, {}, {}, mode, 0.8, reversed);
      ASSERT_TRUE(rig.loop);
      double worst = 0.0, torque_seen = 0.0, tau_max = 0.0;
      for (int k = 0; k < 1500; ++k) {
        (void)rig.cycle();
        if (k < 10) continue;
        const CouplingState& st = rig.loop->state();
        sim::ConfigVector q(4);
        std::array<int, 4> col{};
        for (std::size_t i = 0; i < 4; ++i) {
          const std::size_t j = *e.m.findJoint(std::string(rig.sx->jointName(i)));
          col[i] = e.m.idx_v[j];
          q[e.m.idx_q[j]] = rig.sx->joint(i).position_rad;
        }
        const sim::Jacobian J = e.jacobian(q);
        for (std::size_t i = 0; i < 4; ++i) {
          const double expect = -0.8 * J.col(col[i]).dot(st.haptic_wrench);
          worst = std::max(worst, std::fabs(st.command.torque_nm[i] - expect));
          tau_max = std::max(tau_max, std::fabs(expect));
        }
        torque_seen = std::max(torque_seen, st.haptic_wrench.tail<3>().norm());
      }
      EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
      EXPECT_LT(worst, 1e-9 * (1.0 + tau_max));
      EXPECT_GT(tau_max, 0.1);
      if (mode == FeedbackMode::kForce) {
        EXPECT_EQ(torque_seen, 0.0);
      } else {
        EXPECT_GT(torque_seen, 1e-3) << "the hand spring's torque must be fed back";
      }
      EXPECT_GT(
          rig.loop->state().worst_unrendered_force_n + rig.loop->state().worst_unrendered_torque_nm,
          0.0);
    }
  }
}

// With the whole wrench fed back, the device port books what the manikin's
// port books, up to the two observers' sampling (2.4 % here: the device's
// observer charges each interval the command held over it, two cycles after
// the reading the manikin's rectangle rule used with the drives' velocity);
// with the force only, the rotational spring's energy never reaches the
// device (a residual ~10x larger). And the gain: with g, the device port gets
// about g of it, gain_hidden_j books (1 − g) of every increment of the
// observer (to rounding: no cycle here went out with torque 0 but the warm-up,
// which booked nothing), so device port + gain term tracks the manikin-side
// observer with the sampling residual of the share that was rendered (about g
// times g = 1's); without the term (the baseline) it misses by (1 − g) of it.
TEST(FeedbackLoop, TheGainsShareIsBookedBesideTheDevicePort) {
  struct Run {
    double dev, gain, obs;
  };
  auto run = [](FeedbackMode mode, double g) {
    Rig rig(2.0, 1, {}, {}, mode, g);
    EXPECT_TRUE(rig.loop);
    if (!rig.loop) return Run{};
    rig.run(5000);
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    const CouplingState& st = rig.loop->state();
    std::printf(
        "%s, g = %.1f: device port %.4f J, gain term %.4f J, observer %.4f J, "
        "device + gain - observer %.2e J; worst |W_n| %.3f N, %.4f N·m\n",
        feedbackModeName(mode), g, st.device_port_j, st.gain_hidden_j, st.observer_j,
        st.device_port_j + st.gain_hidden_j - st.observer_j, st.worst_unrendered_force_n,
        st.worst_unrendered_torque_nm);
    return Run{st.device_port_j, st.gain_hidden_j, st.observer_j};
  };
  const Run w1 = run(FeedbackMode::kWrench, 1.0);
  const Run w05 = run(FeedbackMode::kWrench, 0.5);
  const Run f1 = run(FeedbackMode::kForce, 1.0);
  ASSERT_GT(w1.obs, 0.1);
  // the whole wrench: the device port is the manikin's port but for the sampling
  EXPECT_LT(std::fabs(w1.gain), 1e-3 * w1.obs) << "g = 1: nothing hidden but the warm-up";
  const double resid_w1 = std::fabs(w1.dev + w1.gain - w1.obs);
  const double resid_f1 = std::fabs(f1.dev + f1.gain - f1.obs);
  EXPECT_LT(resid_w1, 0.04 * w1.obs);
  EXPECT_GT(resid_f1, 5.0 * resid_w1) << "force only: the spring's torque is not rendered";
  // g = 0.5: device + gain term = observer, the baseline (no term) misses by half
  EXPECT_NEAR(w05.gain, 0.5 * w05.obs, 1e-9 * w05.obs) << "the term's bookkeeping";
  const double resid_w05 = std::fabs(w05.dev + w05.gain - w05.obs);
  EXPECT_LT(resid_w05, 0.04 * w05.obs);
  EXPECT_GT(resid_w05, 0.3 * resid_w1);
  EXPECT_LT(resid_w05, 0.7 * resid_w1) << "the residual is the rendered share's sampling";
  EXPECT_GT(std::fabs(w05.dev - w05.obs), 0.4 * w05.obs);
}

}  // namespace
}  // namespace hc::coupling

namespace hc::coupling {
namespace {

// Virtual coupling (Colgate & Adams): a spring-damper between the operator's
// hand and the manikin's, acting on both (the manikin through its wrench port,
// the device by J_exoᵀ), the hand point's spring at rest on the manikin's
// hand (only its damper towards the operator's velocity acts). The manikin's hand
// follows the operator's (the baseline: the same coupling 300x softer leaves
// it behind), the device port stays at or above −(the coupling's storage at
// the start: 0), and so does the manikin-side observer, which now books the
// coupling's port; its storage and dissipation are booked.
TEST(VirtualCoupling, TheManikinFollowsAndTheDevicePortStaysPassive) {
  double worst[2] = {0.0, 0.0};
  for (const bool soft : {false, true}) {
    SCOPED_TRACE(soft ? "soft coupling (baseline)" : "virtual coupling");
    VirtualCouplingConfig vc;
    vc.enabled = true;
    if (soft) {
      vc.stiffness_n_m = 1.0;
      vc.stiffness_nm_rad = 0.01;
      vc.damping_n_s_m = 0.1;
      vc.damping_nm_s_rad = 0.001;
    }
    Rig rig(2.0, 1, {}, {}, FeedbackMode::kWrench, 1.0, false, vc);
    ASSERT_TRUE(rig.loop);
    double min_dev = 0.0;
    for (int k = 0; k < 5000; ++k) {
      (void)rig.cycle();
      const CouplingState& st = rig.loop->state();
      if (k > 1000) worst[soft] = std::max(worst[soft], st.tracking_error_m);
      min_dev = std::min(min_dev, st.device_port_j);
    }
    const CouplingState& st = rig.loop->state();
    EXPECT_FALSE(rig.loop->inSafeState()) << rig.loop->describeSafeState();
    std::printf(
        "%s: worst tracking %.1f mm, device port %.4f J (min %.4f J), observer %.4f J "
        "(min %.4f J), stored %.4f J, dissipated %.4f J\n",
        soft ? "soft" : "coupled", worst[soft] * 1e3, st.device_port_j, min_dev, st.observer_j,
        st.observer_min_j, st.vc_stored_j, st.vc_dissipated_j);
    if (soft) continue;
    EXPECT_GE(min_dev, 0.0) << "the device port gave out energy the coupling never stored";
    EXPECT_GE(st.observer_min_j, 0.0);
    EXPECT_GT(st.observer_j, 0.05) << "energy flowed through the coupling's port";
    EXPECT_GT(st.vc_dissipated_j, 0.0);
    EXPECT_GT(st.haptic_wrench.head<3>().norm() + st.haptic_wrench.tail<3>().norm(), 0.0);
    // the safe state: the coupling lets go of the manikin's hand
    const std::size_t port = *rig.loop->controllerModel().findWrenchPort("virtual_coupling");
    EXPECT_GT(rig.loop->controller().port_wrench[port].norm(), 0.0);
    rig.loop->requestSafeState(rig.t);
    rig.run(3);
    EXPECT_EQ(rig.loop->controller().port_wrench[port].norm(), 0.0);
  }
  EXPECT_LT(worst[0], 0.03) << "the manikin must follow the operator within 30 mm";
  EXPECT_GT(worst[1], 3.0 * worst[0]) << "the baseline must not follow: the coupling drives it";
}

TEST(VirtualCoupling, SetupErrorsNameTheField) {
  Rig rig;
  ASSERT_TRUE(rig.loop);
  control::ControllerConfig cc;
  cc.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 600, 30, 10, 1));
  CouplingConfig c;
  c.virtual_coupling.enabled = true;
  c.virtual_coupling.stiffness_n_m = 0.0;
  auto l =
      CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model, *rig.sx, c);
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().message.find("virtual_coupling: the stiffnesses"), std::string::npos)
      << l.error().message;
  c.virtual_coupling.stiffness_n_m = 300.0;
  c.virtual_coupling.damping_nm_s_rad = -1.0;
  l = CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model, *rig.sx, c);
  ASSERT_FALSE(l);
  EXPECT_NE(l.error().message.find("virtual_coupling: the dampings"), std::string::npos)
      << l.error().message;
  c.virtual_coupling.damping_nm_s_rad = 0.3;
  l = CouplingLoop::create(rig.human, *rig.dyn, cc, rig.human.neutral(), rig.exo_model, *rig.sx, c);
  EXPECT_TRUE(l) << l.error().message;
}

}  // namespace
}  // namespace hc::coupling
