#include <gtest/gtest.h>

#include <array>
#include <string>

#include "alloc_guard.hpp"
#include "hc/rt/fixed_vector.hpp"

namespace hc {
namespace {

int sumAll(const FixedVectorBase<int>& v) {
  int s = 0;
  for (int x : v) s += x;
  return s;
}

bool appendSquares(FixedVectorBase<int>& v, int n) {
  for (int i = 1; i <= n; ++i) {
    if (!v.push_back(i * i)) return false;
  }
  return true;
}

TEST(FixedVector, RefusesWhenFullAndKeepsContents) {
  FixedVector<int, 3> v;
  EXPECT_TRUE(v.push_back(1));
  EXPECT_TRUE(v.push_back(2));
  EXPECT_TRUE(v.push_back(3));
  EXPECT_TRUE(v.full());
  EXPECT_FALSE(v.push_back(4));
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0], 1);
  EXPECT_EQ(v[2], 3);
}

TEST(FixedVector, CapacityErasedViewWorksForAnyCapacity) {
  FixedVector<int, 4> small;
  FixedVector<int, 64> big;
  EXPECT_FALSE(appendSquares(small, 5));  // 1 4 9 16 then refused
  EXPECT_TRUE(appendSquares(big, 5));
  EXPECT_EQ(small.size(), 4u);
  EXPECT_EQ(sumAll(small), 1 + 4 + 9 + 16);
  EXPECT_EQ(sumAll(big.view()), 1 + 4 + 9 + 16 + 25);
  EXPECT_EQ(big.view().capacity(), 64u);
}

struct Counted {
  static int alive;
  int v = 0;
  Counted() noexcept { ++alive; }
  explicit Counted(int x) noexcept : v(x) { ++alive; }
  Counted(const Counted& o) noexcept : v(o.v) { ++alive; }
  Counted& operator=(const Counted&) noexcept = default;
  Counted& operator=(Counted&&) noexcept = default;
  ~Counted() { --alive; }
};
int Counted::alive = 0;

TEST(FixedVector, ConstructsAndDestroysElementsExactly) {
  {
    FixedVector<Counted, 8> v;
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(v.emplace_back(i));
    EXPECT_EQ(Counted::alive, 5);
    v.pop_back();
    EXPECT_EQ(Counted::alive, 4);
    v.swapRemove(0);  // the last (3) moves to slot 0
    EXPECT_EQ(Counted::alive, 3);
    EXPECT_EQ(v[0].v, 3);
    FixedVector<Counted, 8> copy = v;
    EXPECT_EQ(Counted::alive, 6);
    EXPECT_EQ(copy[0].v, 3);
    ASSERT_TRUE(v.resize(7));
    EXPECT_EQ(Counted::alive, 10);
    ASSERT_FALSE(v.resize(9));
  }
  EXPECT_EQ(Counted::alive, 0);
}

TEST(FixedVector, InitializerListTruncatesToCapacity) {
  FixedVector<int, 2> v{1, 2, 3};
  EXPECT_EQ(v.size(), 2u);
}

TEST(FixedVector, NoAllocationOverManyCycles) {
  FixedVector<std::array<double, 6>, 32> v;
  test::AllocGuard guard;
  for (int cycle = 0; cycle < 2000; ++cycle) {
    v.clear();
    for (int i = 0; i < 40; ++i) (void)v.push_back({1.0 * i, 0, 0, 0, 0, 0});
    if (v.size() != 32u) break;
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.frees(), 0u);
  EXPECT_EQ(v.size(), 32u);
}

}  // namespace
}  // namespace hc
