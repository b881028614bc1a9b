#include "hc/control/controller.hpp"

// The names of the controller's enums and fault bits, for logs and reports.

namespace hc::control {

const char* internalProjectionName(InternalProjection p) noexcept {
  switch (p) {
    case InternalProjection::kNone:
      return "none";
    case InternalProjection::kPorts:
      return "ports";
    case InternalProjection::kAllPorts:
      return "all";
  }
  return "?";
}

const char* internalProjectorName(InternalProjector p) noexcept {
  switch (p) {
    case InternalProjector::kWeighted:
      return "weighted";
    case InternalProjector::kEuclidean:
      return "euclidean";
  }
  return "?";
}

const char* internalSafeguardName(InternalSafeguard s) noexcept {
  switch (s) {
    case InternalSafeguard::kNone:
      return "none";
    case InternalSafeguard::kTank:
      return "tank";
    case InternalSafeguard::kSelfProjectiveOnly:
      return "self_projective";
    case InternalSafeguard::kSelfProjectiveSwitch:
      return "self_projective_switch";
  }
  return "?";
}

const char* controllerFaultName(std::size_t bit) noexcept {
  switch (bit) {
    case kFaultNonFiniteTarget:
      return "non_finite_target";
    case kFaultTargetJump:
      return "target_jump";
    case kFaultSolve:
      return "solve";
    case kFaultNonFiniteState:
      return "non_finite_state";
    case kFaultNonFiniteWrench:
      return "non_finite_wrench";
    case kFaultTargetNotRotation:
      return "target_not_rotation";
    case kFaultTargetTwist:
      return "target_twist";
    case kFaultFirstTargetFar:
      return "first_target_far";
    case kFaultLcpNotConverged:
      return "lcp_not_converged";
    case kFaultLcpFailed:
      return "lcp_failed";
    case kFaultContactsDropped:
      return "contacts_dropped";
    default:
      return "unknown";
  }
}

}  // namespace hc::control
