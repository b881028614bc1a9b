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
/// Targets are checked before they can pull: setTarget refuses a target that is
/// not finite, whose rotation is not one (RᵀR = I and det R = +1 within
/// rotation_tolerance), whose twist is faster than max_target_speed_m_s /
/// max_target_rate_rad_s, or that jumps further than max_target_jump_m/_rad from
/// the last valid one; the last valid target is held, the fault is latched with
/// its own bit (bit, count, first time), and the call returns kInvalidArgument.
/// A point's *first* target (it had none, or it was cleared) is also checked
/// against where its frame is: setTarget has no q, so that check runs at the
/// next computeVelocity/controllerStep, at its q, before the target exerts any
/// force; refused there (further than max_first_target_distance_m/_rad), the
/// point stays without a target (its spring slack: there is no valid one to
/// hold), kFaultFirstTargetFar is latched, and the step goes on with the others.
///
/// A step that returns a non-OK Status outputs no force: every control point's
/// wrench (cd.wrench, which a coupling loop sends to the operator) and velocity
/// is zero for that step, q̇ = 0, and controllerStep leaves q where it was. The
/// fault is latched with the step's now_ns.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/contact/collision_world.hpp"
#include "hc/contact/lcp.hpp"
#include "hc/control/constraints.hpp"
#include "hc/control/control_point.hpp"
#include "hc/control/passivity.hpp"
#include "hc/rt/capacities.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/fixed_vector.hpp"
#include "hc/sim/dynamics.hpp"
#include "hc/sim/integrator.hpp"
#include "hc/sim/kinematics.hpp"

namespace hc::control {

/// ∂U/∂q of a user internal potential at q, in the tangent coordinates of the
/// model [N·m per rad, N per m]. Called in the cycle: must be noexcept, bounded
/// and allocation-free. `user` is ControllerConfig::internal.user.
using PotentialGradientFn = void (*)(const sim::Model& model, const sim::ConfigVector& q,
                                     sim::TangentVector& gradient, void* user);
/// U(q) of the same user potential [J], for the self-projective gate, which books
/// the gated potential's energy s·α·U (and so must know U). Same cycle rules.
using PotentialValueFn = double (*)(const sim::Model& model, const sim::ConfigVector& q,
                                    void* user);

/// A joint's value by name (setup only): nq_j numbers (a quaternion [x,y,z,w] for
/// spherical joints; [x,y,z, qx,qy,qz,qw] for the free root).
struct NamedJointValue {
  std::string joint;
  std::vector<double> q;
};

/// Where the internal torque is projected (paper eq. 14).
enum class InternalProjection : std::uint8_t {
  kNone,      ///< Γ_int = −α ∂Uᵀ: a pure gradient, passive, but disturbs the ports
  kPorts,     ///< into Ker(J_P B_a⁻¹), J_P the stacked Jacobians of `project_on`
  kAllPorts,  ///< the extended projection: the null space of every control point
};
/// The paper's safeguards against the energy a projection injects (section II.B.3).
enum class InternalSafeguard : std::uint8_t {
  kNone,  ///< α only (the paper's first safeguard: keep α small)
  kTank,  ///< the internal action spends only what an energy tank holds
  /// A passive gate on eq. 15: Γ_int = −s α Πᵀ∂Uᵀ with s in [0, 1] moving toward 1
  /// while Πᵀ∂Uᵀ = ∂Uᵀ holds within self_projective_tolerance and toward 0 once the
  /// residual exceeds gate_hysteresis × that tolerance, at most gate_rate_per_s. The
  /// gated potential s·α·U is stored energy: a rise of s costs α·U·Δs, paid from the
  /// internal task's tank (s rises only as far as the tank pays), a fall refunds it
  /// (up to the cap); what the action does beyond −d(s α U) (the projection residual,
  /// the step's discretisation) is charged to the tank too, one step late. So
  /// ∫Γ_intᵀq̇ ≤ T(0) + s(0)αU(0) + the tank's refills (U ≥ 0 assumed).
  kSelfProjectiveOnly,
  /// The non-passive baseline: s = 1 while eq. 15 holds within the tolerance, 0 when
  /// it does not, decided afresh every step. A potential switched off while other
  /// ports raise U and on while U falls does work nobody paid for: kept to show it.
  kSelfProjectiveSwitch,
};
/// Which projector onto Ker(J_P B_a⁻¹) eq. 14 uses.
enum class InternalProjector : std::uint8_t {
  /// Πᵀ = I − J_Pᵀ (J_P B_a⁻¹ J_Pᵀ)⁻¹ J_P B_a⁻¹ (dynamically consistent): B_a⁻¹Πᵀ is
  /// symmetric PSD for every SPD B_a, so the internal task never climbs its own
  /// potential (dU/dt = −α ∂U B_a⁻¹Πᵀ ∂Uᵀ ≤ 0, eq. 13). The default.
  kWeighted,
  /// Πᵀ = I − (J_P B_a⁻¹)⁺ (J_P B_a⁻¹), the orthogonal projector, as the paper's
  /// eq. 14 writes it. Its proof (B_a⁻¹Πᵀ = √B_a⁻¹ Πᵀ √B_a⁻¹) holds only for a
  /// scalar B_a: with per-joint damping it can make dU/dt > 0. Kept as the
  /// baseline that shows it.
  kEuclidean,
};

const char* internalProjectionName(InternalProjection p) noexcept;
const char* internalProjectorName(InternalProjector p) noexcept;
const char* internalSafeguardName(InternalSafeguard s) noexcept;

struct TankConfig {
  double initial_j = 1.0;      ///< T(0) [J]
  double min_j = 0.01;         ///< never spend below this [J]
  double max_j = 2.0;          ///< cap [J]
  double fill_fraction = 0.0;  ///< share of the power B_a dissipates put back in the tank, [0, 1]
};

/// Internal (null-space) control, paper section II.B.3: Γ_int = −α Πᵀ ∂U/∂qᵀ
/// with U = U_rest + U_user.
struct InternalConfig {
  bool enabled = false;
  /// Rest-posture potential U = ½ Σ k_j |q_j ⊖ q_rest,j|² over the non-root
  /// joints (the free root is never pulled). k [N·m/rad] or [N/m]; 0: off.
  double rest_stiffness = 0.0;
  std::vector<NamedJointValue> rest_posture;  ///< joints not named rest at neutral
  PotentialGradientFn gradient = nullptr;     ///< optional user potential
  PotentialValueFn potential = nullptr;       ///< its value; required by the gate
  void* user = nullptr;
  double alpha = 1.0;  ///< scaling α >= 0 (dimensionless)
  InternalProjection projection = InternalProjection::kAllPorts;
  InternalProjector projector = InternalProjector::kWeighted;
  std::vector<std::string> project_on;  ///< control point names, for kPorts
  double projection_damping = 1e-8;     ///< ε in (A J_Pᵀ + ε I)⁻¹ (or A Aᵀ), > 0
  InternalSafeguard safeguard = InternalSafeguard::kNone;
  double self_projective_tolerance = 1e-3;  ///< |Πᵀg − g| / |g| accepted as eq. 15
  /// kSelfProjectiveOnly: the gate closes once the residual exceeds this many
  /// tolerances (>= 1; 1: no hysteresis), and opens again at the tolerance
  double gate_hysteresis = 2.0;
  double gate_rate_per_s = 2.0;  ///< the largest |ds/dt| of the gate [1/s], > 0
  TankConfig tank;               ///< kTank and kSelfProjectiveOnly (which pays its gate from it)
};

/// An external wrench port: the environment (or the operator, through the
/// exoskeleton) applies a wrench at a frame; setPortWrench() sets it in the cycle.
struct WrenchPortConfig {
  std::string name;
  std::string frame;
};

/// Contacts of the manikin's convex skin with the environment and with itself
/// (contact/collision_world.hpp) as rows of the constraint LCP, beside the joint
/// limits: each contact point within the margins gives the row
///   nᵀ (v_B(p_B) − v_A(p_A)) + gap / dt ≥ 0,
/// n the unit normal from A to B, so the signed distance stays ≥ 0 after the step
/// (a velocity-level bias without restitution: the first-order dynamics have no
/// momentum to bounce with). gap is the signed distance when positive (the row
/// lets the surfaces close the gap in one step, no further) and bias_fraction ×
/// distance when they penetrate. Coulomb friction (beyond the paper, off by
/// default): two tangent rows per contact point, each bounded by μ times the
/// normal row's λ (a pyramid; contact::solvePgsFriction), which keep the
/// tangential velocity at zero while the force stays inside the cone.
struct ContactFrictionConfig {
  bool enabled = false;
  double mu = 0.5;  ///< friction coefficient, >= 0 (dimensionless)
  /// The residual a solve with friction rows is accepted at (in place of
  /// lcp.accept_residual; contact::solvePgsFriction's natural residual, N and m/s
  /// mixed as in any), > 0. PGS on the friction box has no convergence proof and
  /// on an edge's two points (nearly parallel rows) gains slowly: at 1e-5 the
  /// table's sticking hand fell back to Lemke (losing its friction) in half the
  /// steps and slid; at 1e-3 it sticks (tests/control/contacts_test.cpp). The
  /// rows' bias corrects what a looser λ lets through at the next step.
  double accept_residual = 1e-3;
};

struct ContactConfig {
  bool enabled = false;
  /// static (table, wall) and kinematic (a tool: setEnvironmentPose) objects
  std::vector<contact::EnvironmentObject> environment;
  /// margins (the distance under which a pair gives rows [m]), filters, narrow phase
  contact::CollisionWorldConfig collision;
  /// The most contact rows one step may have, in [1, kMaxContacts]: with more
  /// contacts the deepest are kept, the others counted
  /// (ControllerData::contact_rows_dropped). The constraint solve's budget
  /// (lcp_budget_fraction) is checked at the joint-limit rows plus these.
  int max_rows = 16;
  /// Share of a penetration a step removes, in (0, 1] (dimensionless)
  double bias_fraction = 1.0;
  /// With friction a contact point gives 3 rows; the budget counts them. A step
  /// whose PGS is not accepted falls back to Lemke on the rows without friction
  /// (the friction of that step dropped, counted in ControllerData::friction_dropped).
  ContactFrictionConfig friction;
};

struct ControllerConfig {
  std::vector<ControlPointConfig> points;
  std::vector<WrenchPortConfig> wrench_ports;  ///< at most kMaxControlPoints
  InternalConfig internal;
  sim::IntegratorKind integrator = sim::IntegratorKind::kLieEuler;
  double dt_s = 1e-3;  ///< integration step [s]
  /// Refuse a target further than this from the last valid one [m]. A coupling
  /// loop derives it from the fastest the operator's hand moves: v_max · dt with
  /// a margin for late cycles, a few cm per cycle (5 m/s at 1 kHz is 5 mm a
  /// cycle; 2–3 cm lets a few missed releases through). Larger only lets a
  /// glitch through as a force step of K · jump.
  double max_target_jump_m = 0.25;
  double max_target_jump_rad = 1.0;  ///< ... or rotated further than this [rad] (ω_max · dt)
  /// ‖RᵀR − I‖ (Frobenius) accepted for a target's rotation, which must also have
  /// det R > 0; in (0, 0.01]
  double rotation_tolerance = 1e-6;
  double max_target_speed_m_s = 5.0;    ///< refuse a twist whose |v_d| is above this [m/s]
  double max_target_rate_rad_s = 20.0;  ///< ... or whose |ω_d| is above this [rad/s]
  /// A point's first target is refused if further than this from the frame's
  /// pose at the next step [m] (its spring would start at K · distance)
  double max_first_target_distance_m = 0.25;
  double max_first_target_distance_rad = 1.0;  ///< ... or rotated further than this [rad]
  bool joint_limits = true;                    ///< enforce the model's joint limits (LCP rows)
  double limit_margin = 0.05;                  ///< rows for limits closer than this [rad] or [m]
  /// The constraint solve: PGS (iteration cap, tolerance; warm-started row by
  /// row from the last step's λ of the same rows); when it ends at its cap above
  /// lcp.accept_residual, Lemke (pivot-capped) from scratch. 50 sweeps: the
  /// humanoid's limit rows took at most 10 in 5000 steps of the benchmark's rig
  /// with moving hands, and 50 leave room for the fallback at 4 kHz.
  /// accept_residual 1e-5 (m/s or rad/s: 10 nm or 10 µrad a step at 1 kHz): the
  /// points of one face or edge on a table give nearly parallel rows (a 2 × 2
  /// block of W with condition ~1e4 in the table scene), on which PGS gains
  /// slowly; at 1e-6 half the steps in contact fell back to Lemke. PGS stops at
  /// tolerance 1e-7 (0.1 nm a step at 1 kHz): at LcpConfig's 1e-9 most steps in
  /// contact ran all 50 sweeps for digits no one feels (17 µs in the benchmark).
  contact::LcpConfig lcp{.max_iterations = 50, .tolerance = 1e-7, .accept_residual = 1e-5};
  /// Share of the cycle (dt_s) the constraint solve may take in the worst case,
  /// in (0, 1]: create() refuses caps whose worst case (contact::pgsWorstCaseNs +
  /// lemkeWorstCaseNs at the most rows the model's limits can give) exceeds it;
  /// with lcp.max_pivots = kAutoPivots the Lemke cap is the most pivots that fit
  /// (at most Drake's min(1000, 50 n)), and at least n + 1 must fit.
  double lcp_budget_fraction = 0.25;
  ContactConfig contacts;  ///< off by default
};

/// Fault bits latched in ControllerData::faults (names: controllerFaultName).
enum ControllerFault : std::size_t {
  kFaultNonFiniteTarget = 0,    ///< a target with NaN/Inf: refused (last valid one held)
  kFaultTargetJump = 1,         ///< a target beyond max_target_jump_m/_rad: refused
  kFaultSolve = 2,              ///< the eq. 10 matrix was not SPD or not finite: q̇ = 0
  kFaultNonFiniteState = 3,     ///< q was or became non-finite: the step was not taken
  kFaultNonFiniteWrench = 4,    ///< a port wrench was not finite: refused (zero held)
  kFaultTargetNotRotation = 5,  ///< a target's R is not a rotation within rotation_tolerance
  kFaultTargetTwist = 6,        ///< a target's twist beyond max_target_speed/rate: refused
  kFaultFirstTargetFar = 7,     ///< a first target too far from the frame: refused at the step
  /// the PGS solve ended at its cap with a residual above lcp.accept_residual
  /// (ControllerData::lcp_fallback_residual): Lemke was tried
  kFaultLcpNotConverged = 8,
  /// neither PGS nor Lemke reached lcp.accept_residual (or the LCP input was not
  /// finite): the step was not taken, no force output
  kFaultLcpFailed = 9,
  /// more contacts than contacts.max_rows, or than the collision lists hold: the
  /// shallowest were left out of the step (counted in contact_rows_dropped)
  kFaultContactsDropped = 10,
};
inline constexpr std::size_t kControllerFaultCount = 11;

/// "non_finite_target", "target_jump", ... for a ControllerFault bit; "unknown"
/// otherwise. RT-safe.
const char* controllerFaultName(std::size_t bit) noexcept;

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
  double rotationTolerance() const noexcept { return rotation_tolerance_; }
  double maxTargetSpeed() const noexcept { return max_speed_m_s_; }
  double maxTargetRate() const noexcept { return max_rate_rad_s_; }
  double maxFirstTargetM() const noexcept { return max_first_m_; }
  double maxFirstTargetRad() const noexcept { return max_first_rad_; }
  bool jointLimits() const noexcept { return joint_limits_; }
  double limitMargin() const noexcept { return limit_margin_; }
  /// The constraint solver's limits (the Lemke cap resolved against the budget).
  const contact::LcpModel& lcp() const noexcept { return lcp_; }
  /// The most constraint rows a step can have (0 without joint limits).
  int maxConstraintRows() const noexcept { return max_rows_; }
  /// The constraint solve's worst case at maxConstraintRows(), PGS + Lemke [ns].
  double lcpWorstCaseNs() const noexcept { return lcp_worst_ns_; }

  // contacts
  bool contactsEnabled() const noexcept { return world_ != nullptr; }
  /// The collision world (null without contacts).
  const contact::CollisionWorld* collisionWorld() const noexcept { return world_.get(); }
  int maxContactRows() const noexcept { return max_contact_rows_; }
  double contactBiasFraction() const noexcept { return contact_bias_; }
  bool frictionEnabled() const noexcept { return friction_; }
  double frictionCoefficient() const noexcept { return mu_; }
  double frictionAcceptResidual() const noexcept { return friction_accept_; }
  /// Index of the environment object called `name` (ContactConfig::environment order).
  std::optional<std::size_t> findEnvironmentObject(std::string_view name) const noexcept;

  /// Columns (velocity coordinates) point i's Jacobian can be non-zero in: the
  /// joints on its frame's chain to the root, ascending.
  const FixedVector<int, kMaxDof>& chain(std::size_t i) const noexcept { return chain_[i]; }

  std::size_t wrenchPortCount() const noexcept { return wrench_count_; }
  std::size_t wrenchFrame(std::size_t k) const noexcept { return wrench_frame_[k]; }
  const std::string& wrenchName(std::size_t k) const noexcept { return wrench_names_[k]; }
  std::optional<std::size_t> findWrenchPort(std::string_view n) const noexcept;

  // internal control
  bool internalEnabled() const noexcept { return internal_enabled_; }
  const InternalConfig& internal() const noexcept { return internal_; }
  const sim::ConfigVector& restPosture() const noexcept { return rest_q_; }
  const sim::TangentVector& restStiffness() const noexcept { return rest_k_; }
  /// Points whose null space the internal torque is projected into (bit i = point i).
  bool projectsOn(std::size_t i) const noexcept { return project_mask_[i]; }

 private:
  static Expected<void> setupContacts(const sim::Model& model, const ContactConfig& c,
                                      ControllerModel& cm);

  std::size_t count_ = 0;
  std::array<std::size_t, kMaxControlPoints> frame_{};
  std::array<Mat6, kMaxControlPoints> K_{};
  std::array<Mat6, kMaxControlPoints> B_{};
  std::vector<std::string> names_;
  sim::IntegratorKind integrator_ = sim::IntegratorKind::kLieEuler;
  double dt_ = 1e-3;
  double max_jump_m_ = 0.25;
  double max_jump_rad_ = 1.0;
  double rotation_tolerance_ = 1e-6;
  double max_speed_m_s_ = 5.0;
  double max_rate_rad_s_ = 20.0;
  double max_first_m_ = 0.25;
  double max_first_rad_ = 1.0;
  bool joint_limits_ = true;
  double limit_margin_ = 0.05;
  contact::LcpModel lcp_;
  int max_rows_ = 0;
  double lcp_worst_ns_ = 0.0;
  std::shared_ptr<const contact::CollisionWorld> world_;  // immutable, shared by copies
  std::size_t environment_count_ = 0;
  int max_contact_rows_ = 0;
  double contact_bias_ = 1.0;
  bool friction_ = false;
  double mu_ = 0.0;
  double friction_accept_ = 1e-3;
  std::array<FixedVector<int, kMaxDof>, kMaxControlPoints> chain_{};
  std::size_t wrench_count_ = 0;
  std::array<std::size_t, kMaxControlPoints> wrench_frame_{};
  std::vector<std::string> wrench_names_;
  bool internal_enabled_ = false;
  InternalConfig internal_;
  sim::ConfigVector rest_q_;
  sim::TangentVector rest_k_;
  std::array<bool, kMaxControlPoints> project_mask_{};
};

/// The internal task's state at the last step.
struct InternalState {
  sim::TangentVector gradient;   ///< ∂U/∂qᵀ
  sim::TangentVector projected;  ///< Πᵀ ∂U/∂qᵀ
  sim::TangentVector torque;     ///< Γ_int as applied (after α and the safeguard) [N·m, N]
  sim::TangentVector qdot;       ///< H⁻¹ Γ_int: the velocity it causes [rad/s, m/s]
  /// U at q [J]: U_rest plus the user part when InternalConfig::potential is given
  double potential_j = 0.0;
  double projection_residual = 0.0;  ///< |Πᵀg − g| / |g| (eq. 15), 0 without projection
  bool self_projective = true;       ///< residual within the tolerance
  double scale = 1.0;                ///< what the safeguard let through, [0, 1]
  std::uint64_t dropped_steps = 0;   ///< steps the safeguard scaled to 0
  EnergyTank tank;
  double refilled_j = 0.0;  ///< what the tank took of B_a's dissipation (fill_fraction) [J]
  // the self-projective gate (kSelfProjectiveOnly); `scale` is its s
  bool gate_open = false;              ///< the hysteresis latch: s moves toward 1
  std::uint64_t gate_transitions = 0;  ///< times the latch changed
  double gate_energy_j = 0.0;    ///< s·α·U at the last step: stored in the gated potential [J]
  double gate_paid_j = 0.0;      ///< ∫ α U ds over the rises of s, paid by the tank [J]
  double gate_refunded_j = 0.0;  ///< ∫ α U |ds| over the falls, offered back to the tank [J]
  /// Σ over the steps of Γ_intᵀq̇ dt + s α ΔU: what the action did beyond the gated
  /// potential's own energy (residual, discretisation), charged to the tank [J]
  double gate_mismatch_j = 0.0;
  double alpha_potential_j = 0.0;  ///< α·U at the last step [J]
  double booked_power_w = 0.0;     ///< Γ_intᵀq̇ of the last booked step, not yet charged [W]
  bool power_booked = false;       ///< booked_power_w waits for the next step's U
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
  /// a first target waiting for its distance check at the next step (see the top)
  std::array<bool, kMaxControlPoints> first_pending{};
  std::array<sim::Jacobian, kMaxControlPoints> J;
  /// J restricted to the point's chain columns (6 × chain size), and B_c times it
  std::array<sim::Jacobian, kMaxControlPoints> Jg, BJ;
  sim::TangentMatrix M;                              ///< Jgᵀ B_c Jg workspace
  sim::TangentVector r;                              ///< Jgᵀ u workspace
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
  /// the rows λ belongs to (ConstraintRows::key), for the next step's warm start
  std::array<std::uint32_t, kMaxConstraintRows> lambda_key{};
  int lambda_rows = 0;
  contact::LcpVector lambda_prev;  ///< warm start workspace
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(kMaxDof),
                static_cast<int>(kMaxConstraintRows)>
      X;                                 ///< H⁻¹ J_cᵀ
  sim::TangentVector tau_c;              ///< J_cᵀ λ, held over the step [N·m, N]
  contact::LcpResult lcp_result;         ///< of the last step (the solve used: PGS or Lemke)
  contact::LcpResult lcp_pgs_result;     ///< the last step's PGS solve, before any fallback
  std::uint64_t lcp_iteration_caps = 0;  ///< steps whose PGS hit its cap (normal, counted)
  std::uint64_t lcp_fallbacks = 0;       ///< steps whose PGS ended above accept_residual: Lemke ran
  std::uint64_t lcp_failures = 0;        ///< steps no solve reached accept_residual: not taken
  /// PGS's residual at the last fallback, and the largest one seen (units of b)
  double lcp_fallback_residual = 0.0;
  double lcp_worst_fallback_residual = 0.0;

  // contacts (contactsEnabled() only; collision is null otherwise)
  std::unique_ptr<contact::CollisionData> collision;
  /// the twist of each kinematic environment object [m/s; rad/s], world-aligned,
  /// at its frame's origin (setEnvironmentPose)
  std::array<Vec6, contact::kMaxEnvironmentObjects> environment_twist{};
  int contact_rows = 0;  ///< contact rows of the last step
  /// deepest penetration among the last step's contacts, before its solve [m] (≥ 0)
  double max_penetration_m = 0.0;
  std::uint64_t contact_rows_dropped = 0;  ///< since construction (kFaultContactsDropped)
  /// what the last step's contact phase took (collision detection and the rows),
  /// monotonic clock [ns]; a coupling loop judges it against its own budget
  std::int64_t contact_phase_ns = 0;
  std::array<std::uint8_t, kMaxContacts> contact_order{};  ///< workspace: contacts kept
  /// the friction rows of the last step (after every unilateral row) and their coupling
  int friction_rows = 0;
  contact::LcpFriction friction;
  std::uint64_t friction_dropped = 0;  ///< steps whose Lemke fallback left friction out

  // external wrench ports
  std::array<Vec6, kMaxControlPoints> port_wrench{};  ///< [N; N·m], world-aligned, at the frame
  std::array<Vec6, kMaxControlPoints> port_velocity{};
  std::array<sim::Jacobian, kMaxControlPoints> Jw;

  // internal task
  InternalState internal;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(6 * kMaxControlPoints),
                static_cast<int>(kMaxDof)>
      A;  ///< stacked J_P B_a⁻¹
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(6 * kMaxControlPoints),
                static_cast<int>(kMaxDof)>
      Jp;  ///< stacked J_P (the weighted projector)
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, static_cast<int>(6 * kMaxControlPoints),
                static_cast<int>(6 * kMaxControlPoints)>
      AAt;
  Eigen::LDLT<decltype(AAt)> AAt_ldlt;
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, static_cast<int>(6 * kMaxControlPoints), 1> y;
  sim::TangentVector tau_int;  ///< Γ_int held over the step
  sim::TangentMatrix Ba_inv;   ///< B_a⁻¹, formed at setup
  sim::TangentVector qdot_saved;

  /// Energy through every port, booked once per step, and what the dampers
  /// dissipated. A control point's port books the work the target's motion did
  /// on its spring since the last step, (f − ½KΔ)ᵀΔ with Δ = [p_d − p_d⁻; log(R_d R_d⁻ᵀ)]
  /// (f evaluated with the new target: the midpoint force, exact for the linear
  /// spring), so the observer stays right when the target moves by more than
  /// v_d·dt (a late or skipped cycle); the other ports use the state at the step's
  /// start (rectangle rule).
  EnergyLedger ledger;
  std::array<Target, kMaxControlPoints> booked_target{};  ///< the targets of the last booked step
  std::array<bool, kMaxControlPoints> booked_has_target{};

  FaultLatch faults;
  std::uint64_t refused_targets = 0;
  std::uint64_t refused_wrenches = 0;
  std::uint64_t steps = 0;
};

/// Sets the target of point i (refused as described at the top: not finite, not
/// a rotation, too fast, a jump; a first target is checked at the next step). RT-safe.
Status setTarget(const ControllerModel& cm, ControllerData& cd, std::size_t point,
                 const Target& target, std::int64_t now_ns) noexcept;

/// Drops the target of point i: its spring goes slack. RT-safe.
void clearTarget(ControllerData& cd, std::size_t point) noexcept;

/// Sets the wrench [N; N·m] (world-aligned, at the frame origin) the environment
/// applies at port k, held until changed. A non-finite wrench is refused (the
/// port goes to zero wrench, kFaultNonFiniteWrench is latched). RT-safe.
Status setPortWrench(const ControllerModel& cm, ControllerData& cd, std::size_t port,
                     const Vec6& wrench, std::int64_t now_ns) noexcept;

/// Moves kinematic environment object `environment_index` (ContactConfig::environment
/// order) to `pose` (its shape frame in the world) with `twist` [m/s; rad/s]
/// (world-aligned, at the frame's origin; the contact rows' bias uses it), for
/// the next step. kInvalidArgument and no change without contacts, for a static or
/// unknown object, or a non-finite pose or twist. RT-safe.
Status setEnvironmentPose(const ControllerModel& cm, ControllerData& cd,
                          std::size_t environment_index, const Se3& pose,
                          const Vec6& twist = Vec6::Zero()) noexcept;

/// q̇ of eq. 10 at q, into cd.qdot; also fills errors, energies, wrenches and
/// point velocities, and runs the pending first-target checks. On a non-finite q
/// (kFaultNonFiniteState) or a non-SPD or non-finite system (kFaultSolve) q̇ = 0,
/// every wrench and velocity is zero, and the fault is latched at now_ns. RT-safe.
Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd, const sim::ConfigVector& q,
                       std::int64_t now_ns) noexcept;
/// The same without a time: faults are latched with t = 0 (prefer the one above). RT-safe.
Status computeVelocity(const sim::Model& model, const sim::DynamicsModel& dyn,
                       const ControllerModel& cm, ControllerData& cd,
                       const sim::ConfigVector& q) noexcept;

/// One control cycle at q: evaluates eq. 10 once (errors, wrenches, velocities,
/// energies in cd describe the state at the q the step starts from), solves the
/// constraint LCP and the internal task with their torques held over the step,
/// books the energy ledger, then moves q over dt with the model's integrator
/// (Lie–Euler reuses the velocity already computed: one eq. 10 assembly per
/// step; RKMK2/RKMK4 evaluate the field at their stages). A non-OK return
/// outputs no force (see the top): zero wrenches, q unchanged. RT-safe.
Status controllerStep(const sim::Model& model, const sim::DynamicsModel& dyn,
                      const ControllerModel& cm, ControllerData& cd, sim::ConfigVector& q,
                      std::int64_t now_ns) noexcept;

/// Σ ½ eᵀ K e over the points with a target [J] (at the last computeVelocity). RT-safe.
double totalSpringEnergy(const ControllerModel& cm, const ControllerData& cd) noexcept;

}  // namespace hc::control
