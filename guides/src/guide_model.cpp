#include <cmath>
#include <numbers>
#include <utility>

#include "hc/control/controller.hpp"
#include "hc/guides/guides.hpp"

// Setup: every field checked with a message naming the guide and the field,
// directions normalised, and what the cycle reads precomputed (path arc
// lengths, the plane's basis, the gains as diagonals, the degrees of freedom).

namespace hc::guides {

namespace {

Unexpected<Error> bad(const GuideConfig& c, const std::string& what) {
  return fail(StatusCode::kInvalidArgument, "guide '" + c.name + "': " + what);
}

bool finite(const Vec3& v) { return v.allFinite(); }

// A direction: finite and non-zero, then of unit length.
Expected<void> normalise(const GuideConfig& c, Vec3& v, const char* field) {
  if (!finite(v)) return bad(c, std::string(field) + " is not finite");
  const double n = v.norm();
  if (!(n > 1e-12)) return bad(c, std::string(field) + " is zero (a direction needs a length)");
  v /= n;
  return {};
}

Expected<void> positiveGain(const GuideConfig& c, double v, const char* field) {
  if (!std::isfinite(v) || !(v > 0.0)) {
    return bad(c, std::string(field) + " must be > 0 and finite (got " + std::to_string(v) + ")");
  }
  return {};
}

int dofOf(GuideType t) {
  switch (t) {
    case GuideType::kAxis:
      return 2;
    case GuideType::kPlane:
      return 3;
    case GuideType::kPointAt:
      return 4;
    case GuideType::kPath:
      return 1;
    case GuideType::kCone:
      return 6;
  }
  return 0;
}

}  // namespace

struct Access {
  static Expected<GuideModel> create(std::vector<GuideConfig> guides,
                                     std::span<const std::string> point_names, double dt_s,
                                     std::span<const Mat6> cp_stiffness,
                                     std::span<const Mat6> cp_damping);
};

Expected<GuideModel> GuideModel::create(std::vector<GuideConfig> guides,
                                        std::span<const std::string> point_names, double dt_s,
                                        std::span<const Mat6> cp_stiffness,
                                        std::span<const Mat6> cp_damping) {
  return Access::create(std::move(guides), point_names, dt_s, cp_stiffness, cp_damping);
}

Expected<GuideModel> Access::create(std::vector<GuideConfig> guides,
                                    std::span<const std::string> point_names, double dt_s,
                                    std::span<const Mat6> cp_stiffness,
                                    std::span<const Mat6> cp_damping) {
  if (!cp_stiffness.empty() && cp_stiffness.size() != point_names.size()) {
    return fail(StatusCode::kInvalidArgument,
                "guides: cp_stiffness must be empty or hold one K per control point");
  }
  if (!cp_damping.empty() && cp_damping.size() != point_names.size()) {
    return fail(StatusCode::kInvalidArgument,
                "guides: cp_damping must be empty or hold one B_c per control point");
  }
  for (const Mat6& k : cp_stiffness) {
    if (!k.allFinite()) {
      return fail(StatusCode::kInvalidArgument, "guides: a control point's K is not finite");
    }
  }
  for (const Mat6& b : cp_damping) {
    if (!b.allFinite()) {
      return fail(StatusCode::kInvalidArgument, "guides: a control point's B_c is not finite");
    }
  }
  if (!std::isfinite(dt_s) || !(dt_s > 0.0)) {
    return fail(StatusCode::kInvalidArgument, "guides: the cycle dt must be > 0 and finite");
  }
  if (guides.size() > kMaxGuides) {
    return fail(StatusCode::kCapacityExceeded, "guides: " + std::to_string(guides.size()) +
                                                   " guides, at most " +
                                                   std::to_string(kMaxGuides));
  }
  GuideModel m;
  m.dt_s_ = dt_s;
  m.point_count_ = point_names.size();
  auto pointOf = [&](const std::string& name) {
    for (std::size_t i = 0; i < point_names.size(); ++i) {
      if (point_names[i] == name) return i;
    }
    return GuideModel::kNoPoint;
  };
  for (std::size_t g = 0; g < guides.size(); ++g) {
    GuideConfig& c = guides[g];
    if (c.name.empty()) {
      return fail(StatusCode::kInvalidArgument,
                  "guides: guide " + std::to_string(g) + " has an empty name");
    }
    for (std::size_t h = 0; h < g; ++h) {
      if (guides[h].name == c.name) return bad(c, "name is used by another guide");
    }
    const std::size_t p = pointOf(c.point);
    if (p == GuideModel::kNoPoint) {
      return bad(c, "point '" + c.point + "' is not a control point of the controller");
    }
    for (std::size_t h = 0; h < g; ++h) {
      if (m.point_[h] == p) {
        return bad(c, "point '" + c.point + "' already has guide '" + guides[h].name +
                          "' (at most one guide per point)");
      }
    }
    m.point_[g] = p;
    m.k_cp_[g] = cp_stiffness.empty() ? Mat6::Zero() : cp_stiffness[p];
    m.d_cp_[g] = cp_damping.empty() ? Mat6::Zero() : cp_damping[p];
    m.aim_[g] = GuideModel::kNoPoint;
    m.dof_[g] = dofOf(c.type);

    if (!finite(c.origin)) return bad(c, "origin is not finite");
    if (!finite(c.target_point)) return bad(c, "target_point is not finite");
    if (!finite(c.aim_offset)) return bad(c, "aim_offset is not finite");
    if (auto r = normalise(c, c.tool_axis, "tool_axis"); !r) return fail(r.error());
    if (c.type == GuideType::kAxis || c.type == GuideType::kPlane || c.type == GuideType::kCone) {
      if (auto r = normalise(c, c.direction, "direction"); !r) return fail(r.error());
    }
    if (c.type == GuideType::kPlane) {
      // e1: the world axis least aligned with the normal, made orthogonal to it
      const Vec3& n = c.direction;
      Eigen::Index k = 0;
      n.cwiseAbs().minCoeff(&k);
      Vec3 e = Vec3::Unit(k);
      e -= n.dot(e) * n;
      m.e1_[g] = e.normalized();
      m.e2_[g] = n.cross(m.e1_[g]);
    }
    if (c.type == GuideType::kPath) {
      if (c.path.size() < 2) return bad(c, "path needs at least 2 points");
      if (c.path.size() > kMaxPathPoints) {
        return bad(c, "path has " + std::to_string(c.path.size()) + " points, at most " +
                          std::to_string(kMaxPathPoints));
      }
      m.path_s_[g][0] = 0.0;
      for (std::size_t i = 0; i < c.path.size(); ++i) {
        if (!finite(c.path[i])) return bad(c, "path point " + std::to_string(i) + " is not finite");
        if (i == 0) continue;
        const double len = (c.path[i] - c.path[i - 1]).norm();
        if (!(len > 1e-9)) {
          return bad(c, "path points " + std::to_string(i - 1) + " and " + std::to_string(i) +
                            " coincide (consecutive points must be distinct)");
        }
        m.path_s_[g][i] = m.path_s_[g][i - 1] + len;
      }
    } else if (!c.path.empty()) {
      return bad(c, "path is only for a path guide");
    }
    if (c.type == GuideType::kCone) {
      if (!std::isfinite(c.cone_half_angle_rad) || !(c.cone_half_angle_rad > 0.0) ||
          !(c.cone_half_angle_rad <= std::numbers::pi / 2)) {
        return bad(c, "cone_half_angle_rad must be in (0, pi/2] (got " +
                          std::to_string(c.cone_half_angle_rad) + ")");
      }
    }
    if (!c.aim_at.empty()) {
      if (c.type != GuideType::kPointAt) return bad(c, "aim_at is only for a point_at guide");
      const std::size_t a = pointOf(c.aim_at);
      if (a == GuideModel::kNoPoint) {
        return bad(c, "aim_at '" + c.aim_at + "' is not a control point of the controller");
      }
      if (a == p) return bad(c, "aim_at '" + c.aim_at + "' is the guide's own point");
      m.aim_[g] = a;
    }

    if (auto r = positiveGain(c, c.stiffness_n_per_m, "stiffness_n_per_m"); !r)
      return fail(r.error());
    if (auto r = positiveGain(c, c.damping_n_s_per_m, "damping_n_s_per_m"); !r)
      return fail(r.error());
    if (auto r = positiveGain(c, c.stiffness_nm_per_rad, "stiffness_nm_per_rad"); !r) {
      return fail(r.error());
    }
    if (auto r = positiveGain(c, c.damping_nm_s_per_rad, "damping_nm_s_per_rad"); !r) {
      return fail(r.error());
    }
    if (auto r = positiveGain(c, c.mechanism_damping_n_s_per_m, "mechanism_damping_n_s_per_m");
        !r) {
      return fail(r.error());
    }
    if (auto r =
            positiveGain(c, c.mechanism_damping_nm_s_per_rad, "mechanism_damping_nm_s_per_rad");
        !r) {
      return fail(r.error());
    }

    if (!std::isfinite(c.engage_at_s)) return bad(c, "engage_at_s is not finite");
    if (std::isnan(c.release_at_s) || !(c.release_at_s > c.engage_at_s)) {
      return bad(c, "release_at_s must be later than engage_at_s");
    }
    if (!std::isfinite(c.ramp_s) || !(c.ramp_s >= 0.0)) {
      return bad(c, "ramp_s must be >= 0 and finite");
    }
    if (!std::isfinite(c.tank_initial_j) || !(c.tank_initial_j >= 0.0)) {
      return bad(c, "tank_initial_j must be >= 0 and finite");
    }
    if (!std::isfinite(c.tank_max_j) || !(c.tank_max_j >= c.tank_initial_j)) {
      return bad(c, "tank_max_j must be finite and >= tank_initial_j");
    }
    if (c.ramp_s == 0.0 && !(c.tank_initial_j > 0.0)) {
      return bad(c, "ramp_s = 0 (a step of the engagement) needs tank_initial_j > 0 to pay for it");
    }

    const double kl = c.stiffness_n_per_m, kr = c.stiffness_nm_per_rad;
    const double dl = c.damping_n_s_per_m, dr = c.damping_nm_s_per_rad;
    const double bl = c.mechanism_damping_n_s_per_m, br = c.mechanism_damping_nm_s_per_rad;
    m.k_op_[g] << kl, kl, kl, kr, kr, kr;
    m.d_op_[g] << dl, dl, dl, dr, dr, dr;
    switch (c.type) {
      case GuideType::kAxis:
        m.b_v_[g] << bl, br, 0, 0, 0, 0;
        break;
      case GuideType::kPlane:
        m.b_v_[g] << bl, bl, br, 0, 0, 0;
        break;
      case GuideType::kPointAt:
        m.b_v_[g] << bl, bl, bl, br, 0, 0;
        break;
      case GuideType::kPath:
        m.b_v_[g] << bl, 0, 0, 0, 0, 0;
        break;
      case GuideType::kCone:
        m.b_v_[g] << bl, bl, bl, br, br, br;
        break;
    }
  }
  m.configs_ = std::move(guides);
  return m;
}

GuideData::GuideData(const GuideModel& gm) {
  for (std::size_t g = 0; g < gm.size(); ++g) state[g] = GuideState{};
}

Expected<GuideModel> GuideModel::createFor(std::vector<GuideConfig> guides,
                                           const control::ControllerModel& cm) {
  std::vector<std::string> names;
  std::vector<Mat6> stiffness, damping;
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    names.push_back(cm.name(i));
    stiffness.push_back(cm.stiffness(i));
    damping.push_back(cm.damping(i));
  }
  return create(std::move(guides), names, cm.dt(), stiffness, damping);
}

double GuideModel::tanksInitialJ() const noexcept {
  double e = 0.0;
  for (const GuideConfig& c : configs_) e += c.tank_initial_j;
  return e;
}

}  // namespace hc::guides
