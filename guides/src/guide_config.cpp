#include "hc/guides/guide_config.hpp"

#include <array>
#include <utility>

namespace hc::guides {

namespace {
constexpr std::array<std::pair<GuideType, const char*>, 5> kNames{{
    {GuideType::kAxis, "axis"},
    {GuideType::kPlane, "plane"},
    {GuideType::kPointAt, "point_at"},
    {GuideType::kPath, "path"},
    {GuideType::kCone, "cone"},
}};
}  // namespace

const char* guideTypeName(GuideType t) noexcept {
  for (const auto& [k, n] : kNames) {
    if (k == t) return n;
  }
  return "?";
}

bool guideTypeFromName(std::string_view name, GuideType& t) noexcept {
  for (const auto& [k, n] : kNames) {
    if (name == n) {
      t = k;
      return true;
    }
  }
  return false;
}

}  // namespace hc::guides
