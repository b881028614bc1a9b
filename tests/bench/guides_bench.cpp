// guides/: the cost of one guides::step with each guide type alone and with all
// five at once (one guide per control point), the operator's targets moving and
// every guide engaged; the control points' K and B_c given as the loop gives them.
#include <benchmark/benchmark.h>

#include <cmath>
#include <string>
#include <vector>

#include "hc/guides/guides.hpp"

namespace {

using hc::control::Target;
using hc::guides::GuideConfig;
using hc::guides::GuideType;
using hc::sim::Mat6;
using hc::sim::Vec3;
using hc::sim::Vec6;

constexpr double kDt = 1e-3;
const std::vector<std::string> kPoints{"a", "b", "c", "d", "e"};

GuideConfig make(GuideType t, const char* point) {
  GuideConfig c;
  c.name = std::string("g_") + point;
  c.type = t;
  c.point = point;
  c.origin = {0.3, 0.1, 0.9};
  c.direction = {0.2, -0.3, 1.0};
  c.tool_axis = {0.0, 0.0, 1.0};
  c.target_point = {1.0, 1.0, 2.0};
  if (t == GuideType::kPath) {
    c.path = {{0.0, 0.0, 1.0}, {0.3, 0.0, 1.0}, {0.4, 0.2, 1.1}, {0.4, 0.5, 1.0}};
  }
  c.engage_at_s = 0.0;
  c.ramp_s = 0.1;
  return c;
}

void run(benchmark::State& st, const std::vector<GuideConfig>& guides) {
  const Vec6 k = (Vec6() << 1000, 1000, 1000, 100, 100, 100).finished();
  const Vec6 b = (Vec6() << 50, 50, 50, 5, 5, 5).finished();
  const std::vector<Mat6> K(kPoints.size(), Mat6(k.asDiagonal())),
      B(kPoints.size(), Mat6(b.asDiagonal()));
  auto gm = hc::guides::GuideModel::create(guides, kPoints, kDt, K, B);
  if (!gm) {
    st.SkipWithError(gm.error().message.c_str());
    return;
  }
  hc::guides::GuideData gd(*gm);
  std::vector<Target> op(kPoints.size()), cp(kPoints.size());
  std::vector<Vec6> wrench(kPoints.size(), Vec6::Zero());
  for (auto& t : op) t.pose.p = {0.3, 0.1, 1.0};
  (void)hc::guides::initialize(*gm, gd, op);
  double t = 0.0;
  for (auto _ : st) {
    for (std::size_t i = 0; i < op.size(); ++i) {
      op[i].pose.p = Vec3(0.3 + 0.02 * std::sin(3.0 * t), 0.1 + 0.01 * std::cos(2.0 * t), 1.0);
      op[i].twist.head<3>() = Vec3(0.06 * std::cos(3.0 * t), -0.02 * std::sin(2.0 * t), 0.0);
      wrench[i].head<3>() = 5.0 * Vec3(std::sin(t), 0.0, std::cos(t));
    }
    benchmark::DoNotOptimize(hc::guides::step(*gm, gd, t, op, wrench, cp));
    benchmark::ClobberMemory();
    t = t < 10.0 ? t + kDt : 0.5;
  }
}

void BM_GuideStepAxis(benchmark::State& s) { run(s, {make(GuideType::kAxis, "a")}); }
void BM_GuideStepPlane(benchmark::State& s) { run(s, {make(GuideType::kPlane, "a")}); }
void BM_GuideStepPointAt(benchmark::State& s) { run(s, {make(GuideType::kPointAt, "a")}); }
void BM_GuideStepPath(benchmark::State& s) { run(s, {make(GuideType::kPath, "a")}); }
void BM_GuideStepCone(benchmark::State& s) { run(s, {make(GuideType::kCone, "a")}); }
void BM_GuideStepAllFive(benchmark::State& s) {
  run(s, {make(GuideType::kAxis, "a"), make(GuideType::kPlane, "b"), make(GuideType::kPointAt, "c"),
          make(GuideType::kPath, "d"), make(GuideType::kCone, "e")});
}
BENCHMARK(BM_GuideStepAxis);
BENCHMARK(BM_GuideStepPlane);
BENCHMARK(BM_GuideStepPointAt);
BENCHMARK(BM_GuideStepPath);
BENCHMARK(BM_GuideStepCone);
BENCHMARK(BM_GuideStepAllFive);

}  // namespace

BENCHMARK_MAIN();
