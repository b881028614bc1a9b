// Cost of one controller step (control/controller.hpp) on the default humanoid
// with 6 control points (hands, feet, head, pelvis), gravity on, the joint limits
// as LCP rows. Issue goal on this machine: p50 <= 25 µs per Lie–Euler step with
// 6 points and limits. Nothing is asserted; the figures go to the README.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "hc/control/controller.hpp"
#include "hc/rt/clock.hpp"
#include "hc/sim/models.hpp"

namespace {

using namespace hc;
using namespace hc::control;

const sim::Model& humanoid() {
  static const sim::Model m = [] {
    auto r = sim::loadHumanoid();
    if (!r) {
      std::fprintf(stderr, "control_bench: %s\n", r.error().message.c_str());
      std::exit(1);
    }
    return std::move(r).value();
  }();
  return m;
}

struct Setup {
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
  sim::ConfigVector q;
};

Setup make(sim::IntegratorKind kind, bool limits, bool internal, int pgs_cap) {
  const sim::Model& m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  auto dyn = sim::DynamicsModel::create(m, dc).value();
  ControllerConfig c;
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  c.integrator = kind;
  c.joint_limits = limits;
  if (pgs_cap > 0) c.lcp.max_iterations = pgs_cap;
  if (internal) {
    c.internal.enabled = true;
    c.internal.rest_stiffness = 5.0;
    c.internal.projection = InternalProjection::kPorts;
    c.internal.project_on = {"r_hand", "l_foot", "r_foot"};
    c.internal.safeguard = InternalSafeguard::kTank;
  }
  auto cm = ControllerModel::create(m, c).value();
  auto cd = std::make_unique<ControllerData>(m, dyn, cm);
  sim::ConfigVector q = m.neutral();
  // targets: the frames' neutral poses, the hands 10 cm higher (the elbows and
  // knees start at their limits, so limit rows are active throughout)
  sim::forwardKinematics(m, cd->kin, q);
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, cd->kin, cm.frame(i));
    if (i < 2) t.pose.p.z() += 0.10;
    (void)setTarget(cm, *cd, i, t, 0);
  }
  return {std::move(dyn), std::move(cm), std::move(cd), q};
}

// pgs_cap > 0 overrides the PGS sweep cap (1: most steps fall back to Lemke);
// dense: eq. 10 on Eigen's dense LDLT (the reference) instead of the tree factor.
void BM_ControllerStep(benchmark::State& st, sim::IntegratorKind kind, bool limits, bool internal,
                       int pgs_cap = 0, bool dense = false) {
  const sim::Model& m = humanoid();
  Setup s = make(kind, limits, internal, pgs_cap);
  if (dense) s.cd->dyn.method = sim::SpdMethod::kDense;
  std::int64_t n = 0;
  double rows = 0.0;
  for (auto _ : st) {
    const Status r = controllerStep(m, s.dyn, s.cm, *s.cd, s.q, n++);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(s.q.data());
    rows += s.cd->rows.rows;
  }
  st.counters["points"] = static_cast<double>(s.cm.pointCount());
  st.counters["nv"] = m.nv;
  st.counters["rows"] = rows / static_cast<double>(st.iterations());
  st.counters["lemke_fallbacks"] =
      static_cast<double>(s.cd->lcp_fallbacks) / static_cast<double>(s.cd->steps);
  st.counters["tree"] = s.cd->dyn.last_was_tree ? 1.0 : 0.0;
}

BENCHMARK_CAPTURE(BM_ControllerStep, lie_euler_6pts_limits, sim::IntegratorKind::kLieEuler, true,
                  false);
BENCHMARK_CAPTURE(BM_ControllerStep, lie_euler_6pts_limits_dense, sim::IntegratorKind::kLieEuler,
                  true, false, 0, true);
BENCHMARK_CAPTURE(BM_ControllerStep, lie_euler_6pts, sim::IntegratorKind::kLieEuler, false, false);
BENCHMARK_CAPTURE(BM_ControllerStep, rkmk2_6pts_limits, sim::IntegratorKind::kRkmk2, true, false);
BENCHMARK_CAPTURE(BM_ControllerStep, rkmk4_6pts_limits, sim::IntegratorKind::kRkmk4, true, false);
BENCHMARK_CAPTURE(BM_ControllerStep, lie_euler_6pts_limits_internal_tank,
                  sim::IntegratorKind::kLieEuler, true, true);
// the cost of the Lemke fallback: one PGS sweep, so most steps fall back
BENCHMARK_CAPTURE(BM_ControllerStep, lie_euler_6pts_limits_pgs1_lemke,
                  sim::IntegratorKind::kLieEuler, true, false, 1);

// The full step with limits and contacts: the 6 points with the right forearm
// forward (elbow 1.3 rad) and its hand's target 10 cm into a table 1 cm under
// it, the left hand 1 mm into a wall beside it, self-collision on. Each step is
// timed on the monotonic clock for its percentiles (the goal: p99.9 <=
// 50 µs, the 10 kHz budget); the manual time is the step alone.
void BM_ControllerStepContacts(benchmark::State& st) {
  const sim::Model& m = humanoid();
  sim::DynamicsConfig dc;
  dc.gravity = true;
  auto dyn = sim::DynamicsModel::create(m, dc).value();
  sim::ConfigVector q = m.neutral();
  q[m.idx_q[*m.findJoint("r_elbow")]] = 1.3;
  sim::Data d(m);
  sim::forwardKinematics(m, d, q);
  auto aabbOf = [&](const char* name) {
    for (const auto& sh : m.shapes) {
      if (sh.name == name) {
        return contact::worldAabb(*contact::shapeFromUrdf(sh), d.oMi[sh.body] * sh.placement, 0.0);
      }
    }
    std::fprintf(stderr, "control_bench: no shape %s\n", name);
    std::exit(1);
  };
  const contact::Aabb rh = aabbOf("r_hand"), lh = aabbOf("l_hand");
  ControllerConfig c;
  for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot", "head", "pelvis"}) {
    c.points.push_back(ControlPointConfig::diagonal(f, f, 400.0, 20.0, 40.0, 2.0));
  }
  c.contacts.enabled = true;
  contact::EnvironmentObject table{
      "table", contact::Shape::box({0.12, 0.08, 0.02}), {}, 0.002, false};
  table.pose.p = {0.5 * (rh.lo.x() + rh.hi.x()), 0.5 * (rh.lo.y() + rh.hi.y()),
                  rh.lo.z() - 0.01 - 0.02};
  contact::EnvironmentObject wall{"wall", contact::Shape::box({0.1, 0.02, 0.1}), {}, 0.002, false};
  wall.pose.p = {0.5 * (lh.lo.x() + lh.hi.x()), lh.hi.y() + 0.02 - 0.001,
                 0.5 * (lh.lo.z() + lh.hi.z())};
  c.contacts.environment = {table, wall};
  auto cm = ControllerModel::create(m, c);
  if (!cm) {
    st.SkipWithError(cm.error().message.c_str());
    return;
  }
  auto cd = std::make_unique<ControllerData>(m, dyn, *cm);
  for (std::size_t i = 0; i < cm->pointCount(); ++i) {
    Target t;
    t.pose = sim::framePlacement(m, d, cm->frame(i));
    if (i == 1) t.pose.p.z() -= 0.10;
    (void)setTarget(*cm, *cd, i, t, 0);
  }
  // into contact before timing
  std::int64_t n = 0;
  for (; n < 500; ++n) (void)controllerStep(m, dyn, *cm, *cd, q, n);
  // every step's time, and split: steps whose solve fell back to Lemke, the
  // others, and the contact phase alone (where the tail comes from)
  std::vector<std::int64_t> ns, ns_fallback, ns_pgs, ns_contact;
  for (auto* v : {&ns, &ns_fallback, &ns_pgs, &ns_contact}) v->reserve(1 << 20);
  double rows = 0.0, contact_rows = 0.0;
  for (auto _ : st) {
    const auto fallbacks = cd->lcp_fallbacks;
    const std::int64_t t0 = hc::monotonicNs();
    const Status r = controllerStep(m, dyn, *cm, *cd, q, n++);
    const std::int64_t dt = hc::monotonicNs() - t0;
    benchmark::DoNotOptimize(r);
    st.SetIterationTime(static_cast<double>(dt) * 1e-9);
    if (ns.size() < ns.capacity()) {
      ns.push_back(dt);
      (cd->lcp_fallbacks != fallbacks ? ns_fallback : ns_pgs).push_back(dt);
      ns_contact.push_back(cd->contact_phase_ns);
    }
    rows += cd->rows.rows;
    contact_rows += cd->contact_rows;
  }
  for (auto* v : {&ns, &ns_fallback, &ns_pgs, &ns_contact}) std::sort(v->begin(), v->end());
  auto pctOf = [](const std::vector<std::int64_t>& v, double p) {
    return v.empty() ? 0.0
                     : static_cast<double>(v[static_cast<std::size_t>(p * (v.size() - 1))]) * 1e-3;
  };
  auto pct = [&](double p) { return pctOf(ns, p); };
  st.counters["no_fallback_p99_us"] = pctOf(ns_pgs, 0.99);
  st.counters["no_fallback_p999_us"] = pctOf(ns_pgs, 0.999);
  st.counters["fallback_p50_us"] = pctOf(ns_fallback, 0.5);
  st.counters["contact_phase_p99_us"] = pctOf(ns_contact, 0.99);
  const auto iters = static_cast<double>(st.iterations());
  st.counters["p50_us"] = pct(0.5);
  st.counters["p99_us"] = pct(0.99);
  st.counters["p999_us"] = pct(0.999);
  st.counters["rows"] = rows / iters;
  st.counters["contact_rows"] = contact_rows / iters;
  st.counters["lemke_fallbacks"] =
      static_cast<double>(cd->lcp_fallbacks) / static_cast<double>(cd->steps);
}
BENCHMARK(BM_ControllerStepContacts)->UseManualTime()->Iterations(20000);

// The machine's own tail, for reading the step's: a fixed chain of dependent
// multiply-adds (no memory traffic, no branches that vary), 3600 of them (about
// the step's p50 on this machine; its p50 is reported so the two can be
// compared), timed and summarised the same way. Its p99 and p99.9 are what the
// host's interruptions add to any computation of that length: a step whose tail
// matches it has no tail of its own.
void BM_FixedWorkNoiseFloor(benchmark::State& st) {
  std::vector<std::int64_t> ns;
  ns.reserve(1 << 20);
  double x = 1.0;
  for (auto _ : st) {
    const std::int64_t t0 = hc::monotonicNs();
    for (int i = 0; i < 3600; ++i) {
      x = x * 1.0000001 + 1e-9;
      benchmark::DoNotOptimize(x);
    }
    const std::int64_t dt = hc::monotonicNs() - t0;
    st.SetIterationTime(static_cast<double>(dt) * 1e-9);
    if (ns.size() < ns.capacity()) ns.push_back(dt);
  }
  std::sort(ns.begin(), ns.end());
  auto pct = [&](double p) {
    return ns.empty()
               ? 0.0
               : static_cast<double>(ns[static_cast<std::size_t>(p * (ns.size() - 1))]) * 1e-3;
  };
  st.counters["p50_us"] = pct(0.5);
  st.counters["p99_us"] = pct(0.99);
  st.counters["p999_us"] = pct(0.999);
}
BENCHMARK(BM_FixedWorkNoiseFloor)->UseManualTime()->Iterations(20000);

// setTarget with all its checks (finite, rotation, twist, jump), the target
// moving 1 mm and back, so every call is accepted.
void BM_SetTarget(benchmark::State& st) {
  Setup s = make(sim::IntegratorKind::kLieEuler, true, false, 0);
  Target t = s.cd->target[1];
  t.twist << 0.1, 0.0, 0.0, 0.0, 0.2, 0.0;
  const double z = t.pose.p.z();
  std::int64_t n = 0;
  for (auto _ : st) {
    t.pose.p.z() = z + ((n & 1) != 0 ? 1e-3 : 0.0);
    const Status r = setTarget(s.cm, *s.cd, 1, t, n++);
    benchmark::DoNotOptimize(r);
  }
  st.counters["refused"] = static_cast<double>(s.cd->refused_targets);
}
BENCHMARK(BM_SetTarget);

}  // namespace

BENCHMARK_MAIN();
