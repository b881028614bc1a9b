#pragma once
/// Target trajectories for a control point: the frame's own pose held, one pose,
/// waypoints (piecewise linear in position, geodesic in rotation) or a sine,
/// each relative to the frame's pose at t = 0 or absolute, from a start time on.
/// validateTrajectory() is setup only; rpyMatrix() and evaluateTrajectory() are
/// RT-safe (noexcept, no allocation, bounded by kMaxWaypoints: a binary search).

#include <cstddef>

#include "hc/control/control_point.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/fixed_vector.hpp"
#include "hc/sim/lie.hpp"

namespace hc::control {

/// Waypoints per trajectory, at most.
inline constexpr std::size_t kMaxWaypoints = 64;

/// A pose of the trajectory at a time.
struct Waypoint {
  double t_s = 0.0;  ///< [s] (kWaypoints: ascending; kPose: ignored)
  sim::Vec3 position_m = sim::Vec3::Zero();
  bool has_rpy = false;                   ///< false: the frame's rotation at t = 0
  sim::Vec3 rpy_rad = sim::Vec3::Zero();  ///< roll, pitch, yaw (URDF convention: R = Rz Ry Rx)
};

struct TargetTrajectory {
  enum class Kind {
    kHold,       ///< the frame's own pose at t = 0 (a still target)
    kPose,       ///< one pose (position, optional rpy)
    kWaypoints,  ///< piecewise linear in position, slerp in rotation, held after the last
    kSine,       ///< p(t) = p_0 + offset + amplitude ∘ sin(2π f t + phase)
  };
  Kind kind = Kind::kHold;
  bool relative = true;  ///< positions are offsets from the frame's pose at t = 0 (world axes)
  FixedVector<Waypoint, kMaxWaypoints> waypoints;  ///< kPose: exactly one; kWaypoints: >= 1
  sim::Vec3 amplitude_m = sim::Vec3::Zero();       ///< kSine [m]
  double frequency_hz = 0.0;                       ///< kSine, > 0 [Hz]
  double phase_rad = 0.0;                          ///< kSine [rad]
  sim::Vec3 offset_m = sim::Vec3::Zero();  ///< kSine: centre of the oscillation (absolute: the
                                           ///< centre itself; relative: from p_0) [m]
  double start_s = 0.0;  ///< the target moves from this time on (before: held at its start) [s]
};

/// Every number finite; kPose: one waypoint; kWaypoints: at least one, t >= 0 and
/// strictly ascending; kSine: frequency > 0; start >= 0. The error names the field
/// ("waypoints[2].t_s: ..."). Setup only.
Expected<void> validateTrajectory(const TargetTrajectory& trajectory);

/// R = Rz(yaw) Ry(pitch) Rx(roll) of rpy = [roll, pitch, yaw] [rad] (URDF's fixed-axis
/// convention). RT-safe.
sim::Mat3 rpyMatrix(const sim::Vec3& rpy_rad) noexcept;

/// The target at time t [s] given the frame's pose at t = 0: pose and twist (the
/// twist is the exact time derivative of the pose, world-aligned [m/s; rad/s]; 0
/// while held). Before start_s (or for a NaN t) the target is the one at start_s.
/// RT-safe.
Target evaluateTrajectory(const TargetTrajectory& trajectory, const sim::Se3& initial,
                          double t_s) noexcept;

}  // namespace hc::control
