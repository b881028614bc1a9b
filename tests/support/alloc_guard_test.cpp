// The guard must be able to fail: these tests allocate on purpose and expect the count.
#include "alloc_guard.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#ifdef HC_HAVE_EIGEN
#include <Eigen/Core>
#endif

namespace {

// Keeps the compiler from eliding an allocation/free pair.
template <class T>
void escape(T* p) {
  asm volatile("" : : "g"(p) : "memory");
}

TEST(AllocGuard, CountsMallocAndFree) {
  hc::test::AllocGuard g;
  void* p = std::malloc(100);
  escape(p);
  std::free(p);
  EXPECT_EQ(g.allocations(), 1u);
  EXPECT_EQ(g.counts().free, 1u);
  if (hc::test::kPerKindCounts) {
    EXPECT_EQ(g.counts().malloc, 1u);
  }
}

TEST(AllocGuard, CountsCallocRealloc) {
  hc::test::AllocGuard g;
  void* p = std::calloc(4, 8);
  escape(p);
  p = std::realloc(p, 4096);
  escape(p);
  std::free(p);
  EXPECT_GE(g.allocations(), 2u);
  if (hc::test::kPerKindCounts) {
    EXPECT_EQ(g.counts().calloc, 1u);
    EXPECT_EQ(g.counts().realloc, 1u);
  }
}

TEST(AllocGuard, CountsEveryOperatorNew) {
  hc::test::AllocGuard g;
  auto* a = new int(3);
  escape(a);
  delete a;
  auto* b = new double[8];
  escape(b);
  delete[] b;
  struct alignas(64) Wide {
    double d[8];
  };
  auto* w = new Wide;
  escape(w);
  delete w;
  auto* n = new (std::nothrow) int(1);
  escape(n);
  delete n;
  EXPECT_EQ(g.allocations(), 4u);
  EXPECT_EQ(g.frees(), 4u);
  if (hc::test::kPerKindCounts) {
    EXPECT_EQ(g.counts().news, 4u);
    EXPECT_EQ(g.counts().deletes, 4u);
  }
}

TEST(AllocGuard, CatchesLibraryAllocations) {
  std::vector<int> v;
  std::string s;
  hc::test::AllocGuard g;
  v.push_back(1);      // std::vector grows on the heap
  s.assign(100, 'x');  // beyond the small-string buffer
  auto sp = std::make_shared<int>(4);
  escape(sp.get());
  EXPECT_EQ(g.allocations(), 3u);
}

TEST(AllocGuard, NothingCountedWhenNothingAllocates) {
  int local[16] = {};
  hc::test::AllocGuard g;
  for (int i = 0; i < 16; ++i) local[i] = i * i;
  escape(local);
  EXPECT_EQ(g.allocations(), 0u);
}

TEST(AllocGuard, CountsPerThread) {
  hc::test::AllocGuard g;
  std::vector<int>* other = nullptr;
  std::thread t([&] {
    // allocations on another thread are that thread's business
    hc::test::AllocGuard tg;
    other = new std::vector<int>(1000);
    EXPECT_EQ(tg.allocations(), 2u);  // the vector object and its buffer
  });
  const std::uint64_t before_join = g.allocations();
  t.join();
  delete other;
  // thread creation itself allocates on this thread (its stack, its state): only
  // check that the other thread's two allocations did not land here
  EXPECT_EQ(g.allocations(), before_join);
}

#ifdef HC_HAVE_EIGEN
TEST(AllocGuard, CatchesEigenDynamicMatrices) {
  Eigen::Matrix<double, 6, 6> fixed = Eigen::Matrix<double, 6, 6>::Identity();
  {
    hc::test::AllocGuard g;
    EXPECT_FALSE(Eigen::internal::is_malloc_allowed());
    Eigen::Matrix<double, 6, 6> prod;
    prod.noalias() = fixed * fixed;  // fixed size: no heap
    escape(prod.data());
    EXPECT_EQ(g.allocations(), 0u);
  }
  EXPECT_TRUE(Eigen::internal::is_malloc_allowed());
  Eigen::internal::set_is_malloc_allowed(true);
  // a dynamic matrix allocates: with Eigen's runtime check disabled (NDEBUG) the
  // malloc interposer still sees it
  hc::test::AllocGuard g;
  Eigen::internal::set_is_malloc_allowed(true);
  Eigen::MatrixXd dyn(10, 10);
  escape(dyn.data());
  EXPECT_GE(g.allocations(), 1u);
}

#ifndef NDEBUG
TEST(AllocGuardDeathTest, EigenRuntimeCheckAbortsOnHeapUse) {
  EXPECT_DEATH(
      {
        hc::test::AllocGuard g;
        Eigen::MatrixXd dyn(10, 10);
        escape(dyn.data());
      },
      "heap allocation is forbidden");
}
#endif
#endif

}  // namespace
