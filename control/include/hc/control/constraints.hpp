#pragma once
/// Unilateral constraints of the controller (paper section II.B.2): rows
/// j_k q̇ + gap_k / dt ≥ 0 (a gap that must stay ≥ 0 after the step), solved with
/// the eq. 10 matrix H as the LCP  w = Wλ + b, W = J_c H⁻¹ J_cᵀ (the Delassus
/// operator), b = J_c q̇_free + gap/dt, λ ≥ 0, w ≥ 0, λᵀw = 0; the constrained
/// velocity is q̇ = q̇_free + H⁻¹ J_cᵀ λ. Joint limits are the first source of
/// rows; contacts will add theirs through the same ConstraintRows. RT-safe.

#include <array>
#include <cstddef>
#include <cstdint>

#include "hc/contact/lcp.hpp"
#include "hc/sim/model.hpp"

namespace hc::control {

/// What a row constrains. With the joint (or, later, the contact pair) it names
/// the row across cycles: the controller's warm start carries λ from one cycle
/// to the next only between rows with the same key, never by position alone.
enum class RowKind : std::uint8_t {
  kLowerLimit = 0,  ///< q − lower ≥ 0 of a revolute/prismatic joint
  kUpperLimit = 1,  ///< upper − q ≥ 0 of a revolute/prismatic joint
  kConeLimit = 2,   ///< max_angle − |log R| ≥ 0 of a spherical joint
  kContact = 3,     ///< signed distance ≥ 0 along a contact normal (contact_rows.cpp)
  kFriction = 4,    ///< a tangent direction of a contact, |λ| ≤ μ λ_normal
};

/// The key of a row: (joint index, kind), ascending in the order addJointLimitRows
/// produces the rows. RT-safe.
constexpr std::uint32_t constraintRowKey(RowKind kind, std::size_t joint) noexcept {
  return (static_cast<std::uint32_t>(joint) << 2U) | static_cast<std::uint32_t>(kind);
}

/// The key of a contact row: the pair of collision objects (a < b) and the point's
/// place in the pair's manifold. Above every joint-limit key, ascending in (a, b,
/// point), the order the controller pushes contact rows in. RT-safe.
constexpr std::uint32_t contactRowKey(std::size_t object_a, std::size_t object_b,
                                      std::size_t point) noexcept {
  return (1U << 31U) | (static_cast<std::uint32_t>(object_a & 0xFFU) << 19U) |
         (static_cast<std::uint32_t>(object_b & 0xFFU) << 8U) |
         (static_cast<std::uint32_t>(point & 0x3U) << 2U) |
         static_cast<std::uint32_t>(RowKind::kContact);
}

/// The key of a contact point's friction row `tangent` (0 or 1): above every
/// normal row's key (friction rows come after all the others). RT-safe.
constexpr std::uint32_t frictionRowKey(std::size_t object_a, std::size_t object_b,
                                       std::size_t point, std::size_t tangent) noexcept {
  return contactRowKey(object_a, object_b, point) | (1U << 30U) |
         (static_cast<std::uint32_t>(tangent & 0x1U) << 16U);
}

/// Rows of the constraint Jacobian (m × nv) and their gaps. Bounded: never allocates.
struct ConstraintRows {
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor,
                               static_cast<int>(kMaxConstraintRows), static_cast<int>(kMaxDof)>;
  Matrix J;                ///< row k < rows: j_k (kMaxConstraintRows × nv, rows used)
  contact::LcpVector gap;  ///< [rad] or [m] (≥ 0 when satisfied; < 0 when violated)
  /// joint index (limits), or the contact's index in the collision data's list (contacts)
  std::array<std::uint16_t, kMaxConstraintRows> source{};
  std::array<RowKind, kMaxConstraintRows> kind{};       ///< what row k constrains
  std::array<std::uint32_t, kMaxConstraintRows> key{};  ///< constraintRowKey of row k
  int rows = 0;
  std::uint64_t dropped = 0;  ///< rows that did not fit (counted, never silent)

  /// Empties the set (keeps the storage, sized kMaxConstraintRows × nv once).
  void clear(int nv) noexcept {
    rows = 0;
    if (J.cols() != nv || J.rows() != static_cast<Eigen::Index>(kMaxConstraintRows)) {
      J.resize(static_cast<Eigen::Index>(kMaxConstraintRows), nv);
      gap.resize(static_cast<Eigen::Index>(kMaxConstraintRows));
    }
  }
};

/// The most rows addJointLimitRows can produce at once for this model and margin
/// (one per limited revolute/prismatic joint, two if its range is below 2·margin,
/// one per spherical joint with a max_angle), at most kMaxConstraintRows. Setup
/// and RT-safe.
int maxJointLimitRows(const sim::Model& model, double margin) noexcept;

/// Adds a row for every joint limit within `margin` of being reached at q:
/// revolute/prismatic lower (q − lower ≥ 0) and upper (upper − q ≥ 0); spherical
/// max_angle (max − |log R| ≥ 0, along the current rotation axis). RT-safe.
void addJointLimitRows(const sim::Model& model, const sim::ConfigVector& q, double margin,
                       ConstraintRows& rows) noexcept;

}  // namespace hc::control
