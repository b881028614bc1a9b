#include "hc/rt/event_ring.hpp"

#include <cinttypes>
#include <cstdio>

namespace hc {

const char* eventCodeName(EventCode code) noexcept {
  switch (code) {
    case EventCode::kNone:
      return "none";
    case EventCode::kCycleOverrun:
      return "cycle_overrun";
    case EventCode::kPhaseOverrun:
      return "phase_overrun";
    case EventCode::kHardLimitExceeded:
      return "hard_limit_exceeded";
    case EventCode::kConsecutiveOverruns:
      return "consecutive_overruns";
    case EventCode::kSafeStateRequested:
      return "safe_state_requested";
    case EventCode::kMissedCycles:
      return "missed_cycles";
    case EventCode::kPhaseNotClosed:
      return "phase_not_closed";
    case EventCode::kEventsDropped:
      return "events_dropped";
    case EventCode::kInfeasibleTarget:
      return "infeasible_target";
    case EventCode::kTargetFeasibleAgain:
      return "target_feasible_again";
    case EventCode::kHalSafeState:
      return "hal_safe_state";
    case EventCode::kHalEmergency:
      return "hal_emergency";
    case EventCode::kHalHeartbeatLost:
      return "hal_heartbeat_lost";
    case EventCode::kHalBusOff:
      return "hal_bus_off";
    case EventCode::kLoopSafeState:
      return "loop_safe_state";
    case EventCode::kPointDisplaced:
      return "point_displaced";
  }
  return "unknown_event";
}

std::string describe(const Event& e) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "t=%.6f s %s source=%u value=%" PRId64,
                static_cast<double>(e.t_ns) * 1e-9, eventCodeName(e.code),
                static_cast<unsigned>(e.source), e.value);
  return buf;
}

}  // namespace hc
