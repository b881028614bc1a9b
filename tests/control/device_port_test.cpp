// The device port (control/device_port.hpp): the observer against the joint's
// own physics, the bus delay's pairing, the passivity controller on a delayed
// stiff wall next to the same wall without it, the tank's cap, the limits.
#include "hc/control/device_port.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "alloc_guard.hpp"
#include "hc/hal/virtual_drive.hpp"

namespace hc::control {
namespace {

// The simulated exo's elbow (apps/devices/sim-exo4.yaml): I, b, τ_c.
hal::JointPhysics elbow() {
  hal::JointPhysics p;
  p.inertia_kg_m2 = 0.05;
  p.viscous_nm_s_per_rad = 0.5;
  p.coulomb_nm = 0.2;
  p.torque_limit_nm = 20.0;
  return p;
}

// One joint under a sampled controller: every period T the loop reads θ (the
// sample of `delay` cycles' age is what the bus gives: here the sample at the
// cycle's start), computes τ, and τ is applied from `delay` periods later for
// one period (ZOH). The plant is integrated at 10 µs with the simulated drive's
// physics; `true_work_j` is the motor's work on the joint, −∫τθ̇ dt summed over
// the substeps (its sign: into the virtual side).
struct JointRun {
  std::vector<double> theta, omega;
  double true_work_j = 0.0;
  double last_period_work_j = 0.0;  // the work of the last period alone
  double naive_j = 0.0;             // Σ −τ θ̇ T at the samples (no ZOH, no delay)
};

template <class Law, class Filter>
JointRun simulate(double T, std::uint32_t delay, double seconds, double theta0, double omega0,
                  double push_nm, Law law, Filter filter) {
  const hal::JointPhysics ph = elbow();
  const int sub = static_cast<int>(std::lround(T / 1e-5));
  const double h = T / sub;
  double pos = theta0, vel = omega0;
  std::vector<double> pending(delay, 0.0);  // pending[0] is applied over the next period
  JointRun r;
  const auto n = static_cast<std::int64_t>(std::llround(seconds / T));
  for (std::int64_t k = 0; k < n; ++k) {
    r.theta.push_back(pos);
    r.omega.push_back(vel);
    double tau = law(pos, vel);
    tau = std::clamp(tau, -ph.torque_limit_nm, ph.torque_limit_nm);
    tau = filter(tau, pos, vel);
    r.naive_j -= tau * vel * T;
    pending.push_back(tau);
    const double held = pending.front();
    pending.erase(pending.begin());
    r.last_period_work_j = 0.0;
    for (int s = 0; s < sub; ++s) {
      const double before = pos;
      hal::stepJointPhysics(ph, held + push_nm, h, pos, vel);
      r.last_period_work_j -= held * (pos - before);
    }
    r.true_work_j += r.last_period_work_j;
  }
  return r;
}

DevicePort makePort(DevicePassivityMode mode, double T, std::uint32_t delay) {
  DevicePortConfig c;
  c.controller = mode;
  c.period_s = T;
  c.delay_cycles = delay;
  c.torque_limit_nm[0] = 20.0;
  auto p = DevicePort::create(c, 1);
  EXPECT_TRUE(p) << (p ? "" : p.error().message);
  return *p;
}

// a stiff virtual wall at θ = 0 (θ > 0 inside): τ = −K θ − B θ̇ inside, 0 outside
auto wall(double K, double B) {
  return [K, B](double th, double om) { return th > 0.0 ? -K * th - B * om : 0.0; };
}

TEST(DevicePort, ObserverChargesEachIntervalTheCommandHeldOverIt) {
  const double T = 1e-3;
  for (const std::uint32_t delay : {0u, 1u, 2u}) {
    DevicePort port = makePort(DevicePassivityMode::kOff, T, delay);
    DevicePort wrong = makePort(DevicePassivityMode::kOff, T, delay == 0 ? 1 : delay - 1);
    double observed_at_end = 0.0;
    auto filter = [&](double tau, double th, double om) {
      const double x[1] = {th};
      (void)port.observe(x);
      (void)wrong.observe(x);
      double t1[1] = {tau}, t2[1] = {tau};
      const double v[1] = {om};
      (void)port.filter(t1, v);
      (void)wrong.filter(t2, v);
      observed_at_end = port.state().energy_j;
      return t1[0];
    };
    // a soft spring-damper at a moving set point: a smooth, non-trivial flow both ways
    double t = 0.0;
    auto law = [&](double th, double om) {
      t += T;
      return -30.0 * (th - 0.3 * std::sin(6.0 * t)) - 0.2 * om;
    };
    const JointRun r = simulate(T, delay, 2.0, 0.0, 0.0, 0.0, law, filter);
    // the last period's work is observed at the next sample, which never comes
    const double truth = r.true_work_j - r.last_period_work_j;
    const double flow = std::abs(r.true_work_j) + 1.0;
    EXPECT_NEAR(observed_at_end, truth, 1e-9 * flow) << "delay " << delay;
    // the same observer paired with the wrong command, and the naive τθ̇T sum
    const double err_wrong = std::abs(wrong.state().energy_j - truth);
    const double err_naive = std::abs(r.naive_j - truth);
    EXPECT_GT(err_wrong, 1e3 * std::abs(observed_at_end - truth) + 1e-6) << "delay " << delay;
    EXPECT_GT(err_naive, 1e-4) << "delay " << delay;
    std::printf(
        "delay %u: truth %.6f J, observer %.6f J, wrong pairing off by %.2e J, "
        "naive tau*omega*T off by %.2e J\n",
        delay, truth, observed_at_end, err_wrong, err_naive);
  }
}

struct WallOutcome {
  double min_energy_j = 0.0;
  double bound_j = 0.0;
  double late_amplitude_rad = 0.0;  // max |θ − mean| over the last 0.5 s
  double dissipated_j = 0.0;
  std::uint64_t active = 0;
};

WallOutcome runWall(DevicePassivityMode mode, double K, double B, double T, std::uint32_t delay,
                    double seconds = 3.0) {
  DevicePort port = makePort(mode, T, delay);
  auto filter = [&](double tau, double th, double om) {
    const double x[1] = {th};
    (void)port.observe(x);
    double t[1] = {tau};
    const double v[1] = {om};
    (void)port.filter(t, v);
    return t[0];
  };
  // the operator leans on the wall with 1 N·m; the device arrives at 0.5 rad/s
  const JointRun r = simulate(T, delay, seconds, -0.01, 0.5, 1.0, wall(K, B), filter);
  WallOutcome o;
  o.min_energy_j = port.state().min_energy_j;
  o.bound_j = port.state().bound_j;
  o.dissipated_j = port.state().dissipated_j;
  o.active = port.state().active;
  const auto from = r.theta.size() - static_cast<std::size_t>(0.5 / T);
  double mean = 0.0;
  for (std::size_t i = from; i < r.theta.size(); ++i) mean += r.theta[i];
  mean /= static_cast<double>(r.theta.size() - from);
  for (std::size_t i = from; i < r.theta.size(); ++i) {
    o.late_amplitude_rad = std::max(o.late_amplitude_rad, std::abs(r.theta[i] - mean));
  }
  return o;
}

TEST(DevicePort, HannafordRyuKeepsADelayedStiffWallPassiveAndStill) {
  // Colgate's bound for this joint at 1 kHz: K < 2 b / T = 1000 N·m/rad without
  // delay; with one cycle of delay the wall goes unstable well below it.
  const double T = 1e-3;
  const double K = 2000.0;  // [N·m/rad]
  const WallOutcome off = runWall(DevicePassivityMode::kOff, K, 0.0, T, 1);
  const WallOutcome hr = runWall(DevicePassivityMode::kHannafordRyu, K, 0.0, T, 1);
  const WallOutcome tank = runWall(DevicePassivityMode::kTank, K, 0.0, T, 1);
  std::printf(
      "K = %.0f N·m/rad, 1 kHz, 1 cycle delay: min energy off %.4f J (late amplitude "
      "%.2e rad), H-R %.4f J >= %.4f (%.2e rad, %llu active, %.3f J dissipated), tank "
      "%.4f J >= %.4f (%.2e rad)\n",
      K, off.min_energy_j, off.late_amplitude_rad, hr.min_energy_j, hr.bound_j,
      hr.late_amplitude_rad, static_cast<unsigned long long>(hr.active), hr.dissipated_j,
      tank.min_energy_j, tank.bound_j, tank.late_amplitude_rad);
  // without the controller the wall is active: it gives the operator energy and rings
  EXPECT_LT(off.min_energy_j, -0.05);
  EXPECT_GT(off.late_amplitude_rad, 1e-3);
  // with it the port never gives back more than it took (within the floor's margin), and is still
  EXPECT_GE(hr.min_energy_j, hr.bound_j - 1e-3);
  EXPECT_LT(hr.late_amplitude_rad, 0.1 * off.late_amplitude_rad);
  EXPECT_GT(hr.active, 0u);
  EXPECT_GE(tank.min_energy_j, tank.bound_j - 1e-3);
  EXPECT_LT(tank.late_amplitude_rad, 0.1 * off.late_amplitude_rad);
}

TEST(DevicePort, TankSpillsAboveItsCapSoOldEnergyCannotBeSpentAtOnce) {
  DevicePortConfig c;
  c.controller = DevicePassivityMode::kTank;
  c.delay_cycles = 0;
  c.initial_j = 0.05;
  c.max_j = 0.1;
  auto p = DevicePort::create(c, 1);
  ASSERT_TRUE(p);
  DevicePort& port = *p;
  double th[1] = {0.0};
  (void)port.observe(th);
  // the operator pushes against a 5 N·m resisting torque for 1 rad: 5 J in
  double tau[1] = {-5.0};
  const double v[1] = {1.0};
  for (int k = 0; k < 1000; ++k) {
    (void)port.filter(tau, v);
    tau[0] = -5.0;
    th[0] += 1e-3;
    (void)port.observe(th);
  }
  EXPECT_NEAR(port.state().energy_j, 5.0, 1e-9);
  EXPECT_NEAR(port.state().tank_j, 0.1, 1e-12);
  EXPECT_NEAR(port.state().spilled_j, 5.0 + 0.05 - 0.1, 1e-9);
  // now the virtual side pushes the hand back with 5 N·m: the tank pays 0.1 J,
  // then the damper takes the rest
  tau[0] = 5.0;
  double alpha_max = 0.0;
  for (int k = 0; k < 200; ++k) {
    tau[0] = 5.0;
    alpha_max = std::max(alpha_max, port.filter(tau, v));
    th[0] += 1e-3;
    (void)port.observe(th);
  }
  EXPECT_GT(alpha_max, 0.0);
  EXPECT_GE(port.state().tank_j, c.floor_j - 1e-12);
  // the plain observer (no cap) would have let 5 J come back undamped
  EXPECT_GT(port.state().energy_j, 5.0 - 0.1 - 0.05 - 1e-9);
}

TEST(DevicePort, DamperRespectsTheTorqueLimitsAndTheSpeedFloor) {
  DevicePortConfig c;
  c.controller = DevicePassivityMode::kHannafordRyu;
  c.delay_cycles = 0;
  c.torque_limit_nm = {2.0, 2.0};
  c.min_speed_rad_s = 0.01;
  auto p = DevicePort::create(c, 2);
  ASSERT_TRUE(p);
  DevicePort& port = *p;
  const double th[2] = {0.0, 0.0};
  (void)port.observe(th);
  // joint 1 pushes along the motion as much as joint 0 resists it: the forecast
  // (0 J) is below the floor, the damper acts; joint 0 is 0.1 N·m from its
  // limit, so the damper is scaled down to fit it
  double tau[2] = {-1.9, -1.9};
  const double v[2] = {1.0, -1.0};
  const double alpha = port.filter(tau, v);
  const double wanted = c.floor_j / (2.0 * c.period_s);  // (floor − 0) / (|θ̇|² T)
  EXPECT_GT(alpha, 0.0);
  EXPECT_NEAR(wanted, 0.5, 1e-12);
  EXPECT_NEAR(alpha, 0.1, 1e-12);    // the room left on joint 0 (0.1 N·m) at 1 rad/s
  EXPECT_NEAR(tau[0], -2.0, 1e-12);  // at its limit, not past it
  EXPECT_LE(std::abs(tau[1]), 2.0 + 1e-12);
  EXPECT_EQ(port.state().saturated, 1u);
  // the damper opposes the motion on both joints
  EXPECT_LT(tau[0], -1.9);
  EXPECT_GT(tau[1], -1.9);
  // below the speed floor it does not act (and says so)
  double tau2[2] = {1.5, 0.0};
  const double slow[2] = {0.001, 0.0};
  EXPECT_EQ(port.filter(tau2, slow), 0.0);
  EXPECT_EQ(tau2[0], 1.5);
  EXPECT_EQ(port.state().below_speed, 1u);
}

TEST(DevicePort, CreateRefusesBadConfigurationsWithAMessage) {
  DevicePortConfig c;
  EXPECT_FALSE(DevicePort::create(c, 0));
  EXPECT_FALSE(DevicePort::create(c, kMaxDrives + 1));
  c.delay_cycles = kMaxDevicePortDelay + 1;
  auto e = DevicePort::create(c, 1);
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().message.find("delay_cycles"), std::string::npos);
  c = DevicePortConfig{};
  c.max_j = 0.01;  // below initial_j
  EXPECT_FALSE(DevicePort::create(c, 1));
  c = DevicePortConfig{};
  c.period_s = 0.0;
  EXPECT_FALSE(DevicePort::create(c, 1));
  c = DevicePortConfig{};
  c.torque_limit_nm[0] = -1.0;
  EXPECT_FALSE(DevicePort::create(c, 1));
}

TEST(DevicePort, ObserveAndFilterDoNotAllocate) {
  DevicePort port = makePort(DevicePassivityMode::kTank, 1e-3, 1);
  double th[1] = {0.0}, tau[1] = {0.0};
  const double v[1] = {0.3};
  std::uint64_t allocations = 0;
  {
    ::hc::test::AllocGuard guard;
    for (int k = 0; k < 1000; ++k) {
      th[0] += 3e-4;
      (void)port.observe(th);
      tau[0] = 3.0 * std::sin(0.01 * k);
      (void)port.filter(tau, v);
      if (k % 100 == 0) port.reset(th);
    }
    allocations = guard.allocations();
  }
  EXPECT_EQ(allocations, 0u);
}

}  // namespace
}  // namespace hc::control
