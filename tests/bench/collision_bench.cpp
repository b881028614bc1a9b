// Cost of collision detection on the default humanoid's skin (16 shapes) plus 4
// environment objects (floor, table, wall, a kinematic hull), with contacts
// present: the contact phase (update + broad phase + narrow phase + manifolds),
// each broad phase alone, and the narrow-phase queries of the scene's candidate
// pairs through our narrow phase and, when FCL is found, through FCL (collide with
// contacts, then distance when apart: the same answer, a signed distance within the
// margins), with the ratio FCL / ours; and those queries per shape-kind pair (where
// the narrow phase's time goes). Poses: 64 configurations near neutral, the body
// poses precomputed (forward kinematics is not part of the contact phase).
// Nothing is asserted; the figures go to the README.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "../contact/humanoid_scene.hpp"
#include "hc/contact/collision_world.hpp"
#ifdef HC_HAVE_FCL
#include "../contact/fcl_shapes.hpp"
#endif

namespace {

using namespace hc::contact;

struct Bench {
  std::unique_ptr<CollisionWorld> world;
  std::unique_ptr<CollisionData> data;
  std::vector<std::array<Se3, hc::kMaxBodies>> poses;  // oMi per configuration
};

Bench& bench() {
  static Bench b = [] {
    Bench r;
    auto w = CollisionWorld::create(test::humanoid(), test::environment(), {});
    if (!w) std::abort();
    r.world = std::make_unique<CollisionWorld>(std::move(*w));
    r.data = std::make_unique<CollisionData>(*r.world);
    hc::sim::Data kin(test::humanoid());
    for (const auto& q : test::nearNeutral(64, 0.2, 7)) {
      hc::sim::forwardKinematics(test::humanoid(), kin, q);
      r.poses.push_back(kin.oMi);
    }
    return r;
  }();
  return b;
}

void contactPhase(benchmark::State& state, BroadPhase method, int search_evaluations) {
  Bench& b = bench();
  CollisionWorldConfig c;
  c.broad_phase = method;
  c.narrow.search_evaluations = search_evaluations;
  auto w = CollisionWorld::create(test::humanoid(), test::environment(), c);
  if (!w) std::abort();
  auto d = std::make_unique<CollisionData>(*w);
  std::vector<double> ns;
  ns.reserve(1 << 20);
  std::size_t k = 0, contacts = 0;
  for (auto _ : state) {
    const auto& oMi = b.poses[k++ % b.poses.size()];
    const auto t0 = std::chrono::steady_clock::now();
    w->update(*d, std::span<const Se3>(oMi.data(), oMi.size()));
    benchmark::DoNotOptimize(w->detect(*d));
    const auto t1 = std::chrono::steady_clock::now();
    contacts += d->contacts().size();
    if (ns.size() < ns.capacity())
      ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
  }
  std::sort(ns.begin(), ns.end());
  if (!ns.empty()) {
    state.counters["p50_us"] = 1e-3 * ns[ns.size() / 2];
    state.counters["p99_us"] = 1e-3 * ns[ns.size() * 99 / 100];
  }
  state.counters["contacts"] =
      static_cast<double>(contacts) / static_cast<double>(std::max<std::size_t>(1, k));
  state.counters["pairs"] = d->stats().candidate_pairs;
}
const int kSearch = NarrowPhaseConfig{}.search_evaluations;
void BM_ContactPhaseSweepAndPrune(benchmark::State& s) {
  contactPhase(s, BroadPhase::kSweepAndPrune, kSearch);
}
void BM_ContactPhaseAllPairs(benchmark::State& s) {
  contactPhase(s, BroadPhase::kAllPairs, kSearch);
}
// MPR alone (no normal search): what the search costs
void BM_ContactPhaseMprOnly(benchmark::State& s) { contactPhase(s, BroadPhase::kSweepAndPrune, 0); }
BENCHMARK(BM_ContactPhaseSweepAndPrune);
BENCHMARK(BM_ContactPhaseAllPairs);
BENCHMARK(BM_ContactPhaseMprOnly);

// update (poses + AABBs) then a broad phase; BM_Update alone is the difference
void broad(benchmark::State& state, int method) {
  Bench& b = bench();
  std::size_t k = 0;
  for (auto _ : state) {
    const auto& oMi = b.poses[k++ % b.poses.size()];
    b.world->update(*b.data, std::span<const Se3>(oMi.data(), oMi.size()));
    if (method >= 0) b.world->broadPhase(*b.data, static_cast<BroadPhase>(method));
    benchmark::DoNotOptimize(b.data->pairs().size());
  }
}
void BM_Update(benchmark::State& s) { broad(s, -1); }
BENCHMARK(BM_Update);
void BM_UpdateBroadPhaseSweepAndPrune(benchmark::State& s) {
  broad(s, static_cast<int>(BroadPhase::kSweepAndPrune));
}
void BM_UpdateBroadPhaseAllPairs(benchmark::State& s) {
  broad(s, static_cast<int>(BroadPhase::kAllPairs));
}
BENCHMARK(BM_UpdateBroadPhaseSweepAndPrune);
BENCHMARK(BM_UpdateBroadPhaseAllPairs);

// the candidate pairs of every configuration, as shape instances
struct Query {
  ShapeInstance a, b;
};
const std::vector<Query>& queries() {
  static const std::vector<Query> qs = [] {
    Bench& b = bench();
    std::vector<Query> r;
    for (const auto& oMi : b.poses) {
      b.world->update(*b.data, std::span<const Se3>(oMi.data(), oMi.size()));
      b.world->broadPhase(*b.data, BroadPhase::kSweepAndPrune);
      for (const auto& [i, j] : b.data->pairs()) {
        r.push_back({{&b.world->shape(i), b.data->pose(i), b.world->margin(i)},
                     {&b.world->shape(j), b.data->pose(j), b.world->margin(j)}});
      }
    }
    return r;
  }();
  return qs;
}

double oursOnce(const NarrowPhaseConfig& c = {}) {
  double sum = 0.0;
  for (const Query& q : queries()) sum += queryPair(q.a, q.b, c).distance_m;
  return sum;
}
NarrowPhaseConfig mprOnly() {
  NarrowPhaseConfig c;
  c.search_evaluations = 0;
  return c;
}

void BM_NarrowPhaseOurs(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(oursOnce());
  state.counters["queries"] = static_cast<double>(queries().size());
  state.counters["per_query_ns"] = benchmark::Counter(
      static_cast<double>(queries().size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_NarrowPhaseOurs);

void BM_NarrowPhaseOursMprOnly(benchmark::State& state) {
  const NarrowPhaseConfig c = mprOnly();
  for (auto _ : state) benchmark::DoNotOptimize(oursOnce(c));
  state.counters["per_query_ns"] = benchmark::Counter(
      static_cast<double>(queries().size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_NarrowPhaseOursMprOnly);

// where the narrow phase's time goes: the same queries grouped by shape-kind pair,
// each group timed on its own; per group its queries per contact phase (the 64
// configurations' average), how many of them are answered in closed form, and
// the time of one query
void BM_NarrowPhasePerPairKind(benchmark::State& state) {
  struct Group {
    std::vector<Query> q;
    double seconds = 0.0;
    std::size_t closed = 0;
  };
  std::array<Group, kShapeKindCount * kShapeKindCount> groups;
  for (const Query& q : queries()) {
    const auto ka = static_cast<std::size_t>(q.a.shape->kind);
    const auto kb = static_cast<std::size_t>(q.b.shape->kind);
    Group& g = groups[std::min(ka, kb) * kShapeKindCount + std::max(ka, kb)];
    g.q.push_back(q);
    g.closed += queryPair(q.a, q.b, {}).method == QueryMethod::kClosedForm ? 1 : 0;
  }
  double sum = 0.0;
  for (auto _ : state) {
    for (Group& g : groups) {
      if (g.q.empty()) continue;
      const auto t0 = std::chrono::steady_clock::now();
      for (const Query& q : g.q) sum += queryPair(q.a, q.b, {}).distance_m;
      g.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    benchmark::DoNotOptimize(sum);
  }
  const double configs = static_cast<double>(bench().poses.size());
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const Group& g = groups[i];
    if (g.q.empty()) continue;
    const std::string name =
        std::string(shapeKindName(static_cast<ShapeKind>(i / kShapeKindCount))) + "-" +
        shapeKindName(static_cast<ShapeKind>(i % kShapeKindCount));
    const double n = static_cast<double>(g.q.size());
    state.counters[name + "_per_phase"] = n / configs;
    state.counters[name + "_closed"] = static_cast<double>(g.closed) / n;
    state.counters[name + "_ns"] =
        1e9 * g.seconds /
        (n * static_cast<double>(std::max<benchmark::IterationCount>(1, state.iterations())));
  }
}
BENCHMARK(BM_NarrowPhasePerPairKind);

#ifdef HC_HAVE_FCL
struct FclPair {
  std::unique_ptr<fcl::CollisionObjectd> a, b;
};
std::vector<FclPair>& fclPairs() {
  static std::vector<FclPair> ps = [] {
    std::vector<FclPair> r;
    for (const Query& q : queries()) {
      FclPair p;
      p.a = std::make_unique<fcl::CollisionObjectd>(test::fclGeometry(*q.a.shape),
                                                    test::fclPose(q.a.pose));
      p.b = std::make_unique<fcl::CollisionObjectd>(test::fclGeometry(*q.b.shape),
                                                    test::fclPose(q.b.pose));
      p.a->computeAABB();
      p.b->computeAABB();
      r.push_back(std::move(p));
    }
    return r;
  }();
  return ps;
}

double fclOnce() {
  double sum = 0.0;
  for (const FclPair& p : fclPairs()) {
    fcl::CollisionRequestd creq(4, true);
    fcl::CollisionResultd cres;
    fcl::collide(p.a.get(), p.b.get(), creq, cres);
    if (cres.isCollision()) {
      sum -= cres.getContact(0).penetration_depth;
      continue;
    }
    fcl::DistanceRequestd dreq(true);
    fcl::DistanceResultd dres;
    fcl::distance(p.a.get(), p.b.get(), dreq, dres);
    sum += dres.min_distance;
  }
  return sum;
}

void BM_NarrowPhaseFcl(benchmark::State& state) {
  fclPairs();
  for (auto _ : state) benchmark::DoNotOptimize(fclOnce());
  state.counters["queries"] = static_cast<double>(queries().size());
  state.counters["per_query_ns"] = benchmark::Counter(
      static_cast<double>(queries().size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_NarrowPhaseFcl);

// both, alternately, in one loop: the ratio of their times
void BM_NarrowPhaseRatioFclOverOurs(benchmark::State& state) {
  fclPairs();
  double t_ours = 0.0, t_fcl = 0.0, t_mpr = 0.0;
  const NarrowPhaseConfig c = mprOnly();
  for (auto _ : state) {
    const auto tm = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(oursOnce(c));
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(oursOnce());
    const auto t1 = std::chrono::steady_clock::now();
    t_mpr += std::chrono::duration<double>(t0 - tm).count();
    benchmark::DoNotOptimize(fclOnce());
    const auto t2 = std::chrono::steady_clock::now();
    t_ours += std::chrono::duration<double>(t1 - t0).count();
    t_fcl += std::chrono::duration<double>(t2 - t1).count();
  }
  state.counters["fcl_over_ours"] = t_ours > 0.0 ? t_fcl / t_ours : 0.0;
  state.counters["fcl_over_ours_mpr_only"] = t_mpr > 0.0 ? t_fcl / t_mpr : 0.0;
}
BENCHMARK(BM_NarrowPhaseRatioFclOverOurs);
#endif

}  // namespace

BENCHMARK_MAIN();
