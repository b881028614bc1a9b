#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "hc/rt/expected.hpp"
#include "hc/rt/status.hpp"

namespace hc {
namespace {

Expected<int> parsePositive(int v) {
  if (v <= 0)
    return fail(StatusCode::kInvalidArgument, "value must be > 0, got " + std::to_string(v));
  return v;
}

Expected<void> check(bool ok) {
  if (!ok) return fail(StatusCode::kOutOfRange, "not ok");
  return {};
}

TEST(Status, DefaultIsOkAndCarriesStaticText) {
  constexpr Status s;
  static_assert(s.isOk());
  constexpr Status e(StatusCode::kTimeout, "heartbeat lost");
  static_assert(!e.isOk());
  EXPECT_STREQ(e.what(), "heartbeat lost");
  EXPECT_STREQ(statusCodeName(e.code()), "timeout");
  EXPECT_FALSE(static_cast<bool>(e));
}

TEST(Status, EveryCodeHasAName) {
  for (int c = 0; c <= static_cast<int>(StatusCode::kInternal); ++c) {
    EXPECT_STRNE(statusCodeName(static_cast<StatusCode>(c)), "unknown") << c;
  }
}

TEST(Expected, ValueAndError) {
  auto a = parsePositive(3);
  ASSERT_TRUE(a);
  EXPECT_EQ(*a, 3);
  auto b = parsePositive(-2);
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().code, StatusCode::kInvalidArgument);
  EXPECT_EQ(b.error().message, "value must be > 0, got -2");
  EXPECT_EQ(b.error().withContext("scene.yaml").message, "scene.yaml: value must be > 0, got -2");
}

TEST(Expected, VoidSpecialisation) {
  EXPECT_TRUE(check(true));
  auto e = check(false);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().code, StatusCode::kOutOfRange);
}

TEST(Expected, MoveOnlyValue) {
  Expected<std::unique_ptr<int>> p = std::make_unique<int>(7);
  ASSERT_TRUE(p);
  std::unique_ptr<int> q = std::move(p).value();
  EXPECT_EQ(*q, 7);
}

TEST(ExpectedDeathTest, ValueOfAnErrorAbortsWithTheMessage) {
  EXPECT_DEATH((void)parsePositive(0).value(), "value must be > 0, got 0");
}

}  // namespace
}  // namespace hc
