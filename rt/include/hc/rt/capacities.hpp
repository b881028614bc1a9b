#pragma once
/// The project's compile-time capacities, in one place. Every fixed-size
/// container, Eigen bound and ring in the cycle is sized from these. RT-safe
/// (constants only). Raising one costs memory in every Data that uses it.

#include <cstddef>

namespace hc {

// rt/
inline constexpr std::size_t kMaxPhases = 8;        ///< named phases per deadline monitor
inline constexpr std::size_t kPhaseNameLen = 24;    ///< bytes per phase name, NUL included
inline constexpr std::size_t kEventRingSize = 256;  ///< events buffered RT -> non-RT (power of 2)
inline constexpr std::size_t kMaxCpus = 64;         ///< CPUs an affinity set may name

// sim/, control/, contact/, hal/ (used by the modules as they land)
inline constexpr std::size_t kMaxDof = 64;       ///< velocity DOF of one model (nv)
inline constexpr std::size_t kMaxBodies = 64;    ///< bodies (= joints) of one kinematic tree
inline constexpr std::size_t kMaxNq = 96;        ///< configuration size of one model (nq)
inline constexpr std::size_t kMaxFrames = 128;   ///< named frames of one model (bodies included)
inline constexpr std::size_t kMaxShapes = 128;   ///< collision shapes of one model
inline constexpr std::size_t kMaxContacts = 64;  ///< contact points per cycle
inline constexpr std::size_t kMaxControlPoints = 16;    ///< task-space springs per manikin
inline constexpr std::size_t kMaxConstraintRows = 128;  ///< rows of one LCP (limits + contacts)
inline constexpr std::size_t kMaxDrives = 8;            ///< CAN drives on one exoskeleton

}  // namespace hc
