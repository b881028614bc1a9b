#pragma once
/// The passive controller of the paper's section II.B: any number of control
/// points (up to kMaxControlPoints), all active at once, none prioritised, on the
/// first-order dynamics of sim/ (eq. 2). The velocity solves the generalisation
/// of eq. 10,
///   (B_a + Σ Jᵢᵀ B_cᵢ Jᵢ) q̇ = Σ Jᵢᵀ (Kᵢ eᵢ + B_cᵢ v_dᵢ) − G(q),
/// with bounded-size matrices and an LDLT held in ControllerData, and the
/// configuration moves with the sim/ integrators (Lie–Euler by default).
///
/// ControllerModel::create() and ControllerData(...) are setup only; setTarget,
/// computeVelocity and controllerStep are RT-safe (noexcept, no allocation,
/// bounded by the number of points and the model).
///
/// Targets that are NaN/Inf, or that jump further than the configured bound from
/// the last valid one, are refused: the last valid target is held, the fault is
/// latched (bit, count, first time) and the call returns kInvalidArgument.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/contact/lcp.hpp"
#include "hc/control/constraints.hpp"
#include "hc/control/control_point.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/integrator.hpp"
#include "hc/sim/kinematics.hpp"

namespace hc::control {

struct ControllerConfig {
  std::vector<ControlPointConfig> points;
  sim::IntegratorKind integrator = sim::IntegratorKind::kLieEuler;
  double dt_s = 1e-3;                ///< integration step [s]
  double max_target_jump_m = 0.25;   ///< refuse a target further than this from the last [m]
  double max_target_jump_rad = 1.0;  ///< ... or rotated further than this [rad]
  bool joint_limits = true;          ///< enforce the model's joint limits (LCP rows)
  double limit_margin = 0.05;        ///< rows for limits closer than this [rad] or [m]
  contact::LcpConfig lcp;            ///< iteration cap and tolerance of the PGS solve
};

/// Fault bits latched in ControllerData::faults.
enum ControllerFault : std::size_t {
  kFaultNonFiniteTarget = 0,
  kFaultTargetJump = 1,
  kFaultSolve = 2,           ///< the eq. 10 matrix was not SPD or not finite: q̇ = 0
  kFaultNonFiniteState = 3,  ///< q became non-finite: the step was not taken
};

class ControllerModel {
 public:
  /// Resolves frames, checks the gains (SPD), the counts and the step. Setup only.
  static Expected<ControllerModel> create(const sim::Model& model, const ControllerConfig& config);

  std::size_t pointCount() const noexcept { return count_; }
  std::size_t frame(std::size_t i) const noexcept { return frame_[i]; }
  const Mat6& stiffness(std::size_t i) const noexcept { return K_[i]; }
  const Mat6& damping(std::size_t i) const noexcept { return B_[i]; }
  const std::string& name(std::size_t i) const noexcept { return names_[i]; }
  std::optional<std::size_t> findPoint(std::string_view n) const noexcept;
  sim::IntegratorKind integrator() const noexcept { return integrator_; }
  double dt() const noexcept { return dt_; }
  double maxJumpM() const noexcept { return max_jump_m_; }
  double maxJumpRad() const noexcept { return max_jump_rad_; }
  bool jointLimits() const noexcept { return joint_limits_; }
  double limitMargin() const noexcept { return limit_margin_; }
  const contact::LcpModel& lcp() const noexcept { return lcp_; }

 private:
  std::size_t count_ = 0;
  std::array<std::size_t, kMaxControlPoints> frame_{};
  std::array<Mat6, kMaxControlPoints> K_{};
  std::array<Mat6, kMaxControlPoints> B_{};
  std::vector<std::string> names_;
  sim::IntegratorKind integrator_ = sim::IntegratorKind::kLieEuler;
  double dt_ = 1e-3;
  double max_jump_m_ = 0.25;
  double max_jump_rad_ = 1.0;
  bool joint_limits_ = true;
  double limit_margin_ = 0.05;
  contact::LcpModel lcp_;
};

/// All mutable state of the controller. Sized at setup (large: allocate it once,
/// e.g. with std::make_unique).
struct ControllerData {
  ControllerData(const sim::Model& model, const sim::DynamicsModel& dyn, const ControllerModel& cm);

  sim::Data kin;
  sim::DynamicsData dyn;
  sim::IntegratorData integ;

  std::array<Target, kMaxControlPoints> target{};  ///< the last valid targets
  std::array<bool, kMaxControlPoints> has_target{};
  std::array<sim::Jacobian, kMaxControlPoints> J;
  std::array<sim::Jacobian, kMaxControlPoints> BJ;   ///< B_c J workspace
  std::array<Vec6, kMaxControlPoints> error{};       ///< e at the last computeVelocity
  std::array<Vec6, kMaxControlPoints> wrench{};      ///< K e + B_c (v_d − v) [N; N·m]
  std::array<Vec6, kMaxControlPoints> velocity{};    ///< v = J q̇ [m/s; rad/s]
  std::array<double, kMaxControlPoints> energy_j{};  ///< ½ eᵀ K e per point [J]

  sim::TangentMatrix H;
  sim::TangentVector rhs, qdot;
  sim::ConfigVector q_next;  ///< controllerStep's workspace

  // unilateral constraints (joint limits; contacts later)
  ConstraintRows rows;
  contact::LcpData lcp;
  contact::LcpMatrix W;          ///< J_c H⁻¹ J_cᵀ
  contact::LcpVector b, lambda;  ///< λ: the constraint multipliers of the last step
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(kMaxDof),
                static_cast<int>(kMaxConstraintRows)>
      X;                                 ///< H⁻¹ J_cᵀ
  sim::TangentVector tau_c;              ///< J_cᵀ λ, held over the step [N·m, N]
  contact::LcpResult lcp_result;         ///< of the last step
  std::uint64_t lcp_iteration_caps = 0;  ///< steps whose PGS hit its cap (normal, counted)

  FaultLatch faults;
  std::uint64_t refused_targets = 0;
  std::uint64_t steps = 0;
};

/// Sets the target of point i (refused as described above). RT-safe.
Status setTarget(const ControllerModel& cm, ControllerData& cd, std::size_t point,
                 const Target& target, std::int64_t now_ns) noexcept;

/// Drops the target of point i: its spring goes slack. RT-safe.
void clearTarget(ControllerData& cd, std::size_t point) noexcept;

/// q̇ of eq. 10 at q, into cd.qdot; also fills errors, energies, wrenches and
/// point velocities. On a non-SPD system q̇ = 0 and kFaultSolve is latched. RT-safe.
Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd,
                       const sim::ConfigVector& q) noexcept;

/// One control cycle: integrates q over dt with the model's integrator (targets
/// held over the step), then evaluates the state at the new q. RT-safe.
Status controllerStep(const sim::Model& model, const sim::DynamicsModel& dyn,
                      const ControllerModel& cm, ControllerData& cd, sim::ConfigVector& q,
                      std::int64_t now_ns) noexcept;

/// Σ ½ eᵀ K e over the points with a target [J] (at the last computeVelocity). RT-safe.
double totalSpringEnergy(const ControllerModel& cm, const ControllerData& cd) noexcept;

}  // namespace hc::control
