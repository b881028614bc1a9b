#pragma once
/// Lie-group integrators for q̇ = f(q) on the configuration manifold of a Model:
/// Lie–Euler (order 1), RKMK2 (Heun, order 2) and RKMK4 (classical RK4, order 4),
/// after Munthe-Kaas (1998) and Iserles et al. (2000). RT-safe: the field is any
/// callable `void f(const ConfigVector& q, TangentVector& qdot) noexcept`
/// returning the tangent velocity (body-frame for spherical/free joints), and
/// the stages live in IntegratorData.
///
/// With configurations moved on the right, q = q₀ ⊕ u, the algebra coordinate u
/// obeys u̇ = dexp₋ᵤ⁻¹(f(q₀ ⊕ u)) = J_r(u)⁻¹ f: per joint the identity for
/// revolute/prismatic, J_r⁻¹ of SO(3) for spherical, of SE(3) for free joints
/// (closed forms, see lie.hpp). RKMK4 applies it at every stage; RKMK2 does not
/// need it for its order (Iserles et al., §5); Lie–Euler is q₀ ⊕ h f(q₀).

#include <cstdint>
#include <string_view>
#include <type_traits>

#include "hc/rt/expected.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/model.hpp"

namespace hc::sim {

enum class IntegratorKind : std::uint8_t { kLieEuler, kRkmk2, kRkmk4 };

/// "lie_euler", "rkmk2", "rkmk4". RT-safe.
const char* integratorName(IntegratorKind k) noexcept;
/// The inverse of integratorName. Setup only.
Expected<IntegratorKind> parseIntegrator(std::string_view name);

/// Stage workspace, sized once. Setup only.
struct IntegratorData {
  explicit IntegratorData(const Model& model);
  ConfigVector q_stage;
  TangentVector k1, k2, k3, k4, f, u;
};

/// out = J_r(u)⁻¹ w, block by joint (u, w, out: size nv; out must not alias w). RT-safe.
void dexpInvRight(const Model& model, const TangentVector& u, const TangentVector& w,
                  TangentVector& out) noexcept;

/// One step of size dt [s] from q0 to q1 (q1 may alias q0). RT-safe.
template <class Field>
void integratorStep(const Model& model, IntegratorKind kind, IntegratorData& d, Field&& field,
                    const ConfigVector& q0, double dt, ConfigVector& q1) noexcept {
  static_assert(std::is_nothrow_invocable_v<Field&, const ConfigVector&, TangentVector&>,
                "the field must be callable as f(q, qdot) and noexcept");
  switch (kind) {
    case IntegratorKind::kLieEuler:
      field(q0, d.k1);
      integrate(model, q0, d.k1, dt, q1);
      return;
    case IntegratorKind::kRkmk2:
      field(q0, d.k1);
      integrate(model, q0, d.k1, dt, d.q_stage);
      field(d.q_stage, d.k2);
      d.u = 0.5 * (d.k1 + d.k2);
      integrate(model, q0, d.u, dt, q1);
      return;
    case IntegratorKind::kRkmk4:
      field(q0, d.k1);
      d.u = (0.5 * dt) * d.k1;
      integrate(model, q0, d.u, 1.0, d.q_stage);
      field(d.q_stage, d.f);
      dexpInvRight(model, d.u, d.f, d.k2);
      d.u = (0.5 * dt) * d.k2;
      integrate(model, q0, d.u, 1.0, d.q_stage);
      field(d.q_stage, d.f);
      dexpInvRight(model, d.u, d.f, d.k3);
      d.u = dt * d.k3;
      integrate(model, q0, d.u, 1.0, d.q_stage);
      field(d.q_stage, d.f);
      dexpInvRight(model, d.u, d.f, d.k4);
      d.u = (dt / 6.0) * (d.k1 + 2.0 * d.k2 + 2.0 * d.k3 + d.k4);
      integrate(model, q0, d.u, 1.0, q1);
      return;
  }
}

}  // namespace hc::sim
