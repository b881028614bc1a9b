// libccd: which queries allocate. The guard must catch ccdGJKPenetration (EPA
// reallocs its polytope) and see none in the MPR queries the contact module uses.
#include <ccd/ccd.h>
#include <ccd/quat.h>
#include <gtest/gtest.h>

#include <cmath>

#include "alloc_guard.hpp"

namespace {

struct Sphere {
  ccd_vec3_t c;
  double r;
};

void support(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
  const auto* s = static_cast<const Sphere*>(obj);
  ccd_vec3_t d;
  ccdVec3Copy(&d, dir);
  ccdVec3Normalize(&d);
  ccdVec3Copy(out, &s->c);
  ccdVec3Scale(&d, s->r);
  ccdVec3Add(out, &d);
}

void center(const void* obj, ccd_vec3_t* out) {
  ccdVec3Copy(out, &static_cast<const Sphere*>(obj)->c);
}

ccd_t makeCcd() {
  ccd_t ccd;
  CCD_INIT(&ccd);
  ccd.support1 = support;
  ccd.support2 = support;
  ccd.center1 = center;
  ccd.center2 = center;
  ccd.max_iterations = 100;  // CCD_INIT leaves it unbounded
  ccd.epa_tolerance = 1e-6;
  ccd.mpr_tolerance = 1e-6;
  return ccd;
}

TEST(AllocGuardLibccd, CatchesGjkPenetrationAllocating) {
  Sphere a{{{0, 0, 0}}, 1.0};
  Sphere b{{{1.5, 0.1, 0.0}}, 1.0};  // overlap of 0.5 - a bit
  ccd_t ccd = makeCcd();
  ccd_real_t depth = 0;
  ccd_vec3_t dir, pos;
  hc::test::AllocGuard g;
  const int hit = ccdGJKPenetration(&a, &b, &ccd, &depth, &dir, &pos);
  const auto allocs = g.allocations();
  EXPECT_EQ(hit, 0);
  EXPECT_GT(allocs, 0u) << "ccdGJKPenetration is known to allocate (EPA); the guard missed it";
  EXPECT_NEAR(depth, 2.0 - std::sqrt(1.5 * 1.5 + 0.1 * 0.1), 1e-3);
}

TEST(AllocGuardLibccd, MprQueriesDoNotAllocate) {
  Sphere a{{{0, 0, 0}}, 1.0};
  Sphere b{{{1.5, 0.1, 0.0}}, 1.0};
  ccd_t ccd = makeCcd();
  ccd_real_t depth = 0;
  ccd_vec3_t dir, pos;
  (void)ccdMPRPenetration(&a, &b, &ccd, &depth, &dir, &pos);  // warm-up
  hc::test::AllocGuard g;
  int hits = 0;
  for (int i = 0; i < 1000; ++i) {
    hits += ccdMPRIntersect(&a, &b, &ccd);
    hits += ccdMPRPenetration(&a, &b, &ccd, &depth, &dir, &pos) == 0 ? 1 : 0;
    hits += ccdGJKIntersect(&a, &b, &ccd);
  }
  EXPECT_EQ(g.allocations(), 0u);
  EXPECT_EQ(hits, 3000);
  EXPECT_NEAR(depth, 2.0 - std::sqrt(1.5 * 1.5 + 0.1 * 0.1), 1e-4);
}

}  // namespace
