#include "hc/rt/deadline_monitor.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace hc {

const char* safeStateReasonName(SafeStateReason r) noexcept {
  switch (r) {
    case SafeStateReason::kNone:
      return "none";
    case SafeStateReason::kHardLimit:
      return "hard_limit";
    case SafeStateReason::kConsecutiveOverruns:
      return "consecutive_overruns";
  }
  return "unknown";
}

namespace {
std::string us(std::int64_t ns) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.3f µs", static_cast<double>(ns) * 1e-3);
  return buf;
}
}  // namespace

Expected<DeadlineMonitorModel> DeadlineMonitorModel::create(const DeadlineMonitorConfig& c) {
  const std::string where = "deadline monitor: ";
  if (c.cycle_budget_ns <= 0) {
    return fail(StatusCode::kInvalidArgument, where + "cycle_budget_ns must be > 0 (got " +
                                                  std::to_string(c.cycle_budget_ns) + ")");
  }
  if (c.hard_limit_ns < 0 || (c.hard_limit_ns > 0 && c.hard_limit_ns < c.cycle_budget_ns)) {
    return fail(StatusCode::kInvalidArgument,
                where + "hard_limit_ns (" + us(c.hard_limit_ns) +
                    ") must be 0 (off) or at least the cycle budget (" + us(c.cycle_budget_ns) +
                    ")");
  }
  if (c.phases.size() > kMaxPhases) {
    return fail(StatusCode::kCapacityExceeded, where + std::to_string(c.phases.size()) +
                                                   " phases given, at most kMaxPhases = " +
                                                   std::to_string(kMaxPhases) + " are supported");
  }
  DeadlineMonitorModel m;
  m.cycle_budget_ns_ = c.cycle_budget_ns;
  m.hard_limit_ns_ = c.hard_limit_ns;
  m.max_consecutive_ = c.max_consecutive_overruns;
  std::int64_t sum = 0;
  for (std::size_t i = 0; i < c.phases.size(); ++i) {
    const PhaseConfig& p = c.phases[i];
    const std::string at = where + "phase " + std::to_string(i) + " ('" + p.name + "'): ";
    if (p.name.empty() || p.name.size() >= kPhaseNameLen) {
      return fail(StatusCode::kInvalidArgument,
                  at + "name must have 1 to " + std::to_string(kPhaseNameLen - 1) + " characters");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (c.phases[j].name == p.name) {
        return fail(StatusCode::kInvalidArgument,
                    at + "name already used by phase " + std::to_string(j));
      }
    }
    if (p.budget_ns <= 0) {
      return fail(StatusCode::kInvalidArgument,
                  at + "budget_ns must be > 0 (got " + std::to_string(p.budget_ns) + ")");
    }
    sum += p.budget_ns;
    std::memcpy(m.phase_names_[i].data(), p.name.data(), p.name.size());
    m.phase_names_[i][p.name.size()] = '\0';
    m.phase_budget_ns_[i] = p.budget_ns;
  }
  if (sum > c.cycle_budget_ns) {
    return fail(StatusCode::kInvalidArgument,
                where + "phase budgets add up to " + us(sum) + ", more than the cycle budget " +
                    us(c.cycle_budget_ns) + ": lower a phase budget or raise cycle_budget_ns");
  }
  m.phase_count_ = c.phases.size();
  return m;
}

std::optional<std::size_t> DeadlineMonitorModel::findPhase(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < phase_count_; ++i) {
    if (name == std::string_view(phase_names_[i].data())) return i;
  }
  return std::nullopt;
}

DeadlineMonitorData::DeadlineMonitorData(const DeadlineMonitorModel& /*model*/) noexcept {}

namespace {
void raiseSafeState(DeadlineMonitorData& d, SafeStateReason why, std::int64_t now_ns,
                    EventRing* events) noexcept {
  if (d.safe_state_requested) return;  // first reason wins until cleared
  d.safe_state_requested = true;
  d.safe_state_reason = why;
  d.safe_state_since_ns = now_ns;
  ++d.safe_state_requests;
  if (events != nullptr) {
    events->push(now_ns, EventCode::kSafeStateRequested, static_cast<std::uint16_t>(why), 0);
  }
}

// elapsed_ns: cycle time so far (at a phase end) or in all (at the cycle end)
void checkHardLimit(const DeadlineMonitorModel& m, DeadlineMonitorData& d, std::int64_t elapsed_ns,
                    std::int64_t now_ns, EventRing* events) noexcept {
  if (m.hardLimitNs() <= 0 || elapsed_ns <= m.hardLimitNs()) return;
  if (d.faults.raise(kFaultHardLimit, now_ns) && events != nullptr) {
    events->push(now_ns, EventCode::kHardLimitExceeded, 0, elapsed_ns);
  }
  raiseSafeState(d, SafeStateReason::kHardLimit, now_ns, events);
}
}  // namespace

void beginCycle(const DeadlineMonitorModel& /*model*/, DeadlineMonitorData& data,
                std::int64_t now_ns) noexcept {
  data.in_cycle = true;
  data.cycle_start_ns = now_ns;
  data.phase_open.fill(false);
}

void beginPhase(const DeadlineMonitorModel& model, DeadlineMonitorData& data, std::size_t phase,
                std::int64_t now_ns) noexcept {
  if (phase >= model.phaseCount()) return;
  data.phase_start_ns[phase] = now_ns;
  data.phase_open[phase] = true;
}

Status endPhase(const DeadlineMonitorModel& model, DeadlineMonitorData& data, std::size_t phase,
                std::int64_t now_ns, EventRing* events) noexcept {
  if (phase >= model.phaseCount() || !data.phase_open[phase]) {
    return {StatusCode::kNotReady, "endPhase without a matching beginPhase"};
  }
  data.phase_open[phase] = false;
  const std::int64_t t = now_ns - data.phase_start_ns[phase];
  data.phase_hist[phase].record(t);
  bool phase_overrun = false;
  if (t > model.phaseBudgetNs(phase)) {
    phase_overrun = true;
    ++data.phase_overruns[phase];
    data.faults.raise(kFaultPhaseOverrun, now_ns);
    if (data.phase_consecutive[phase]++ == 0 && events != nullptr) {
      events->push(now_ns, EventCode::kPhaseOverrun, static_cast<std::uint16_t>(phase), t);
    }
  } else {
    data.phase_consecutive[phase] = 0;
  }
  if (data.in_cycle) checkHardLimit(model, data, now_ns - data.cycle_start_ns, now_ns, events);
  if (data.safe_state_requested)
    return {StatusCode::kSafeState, "deadline monitor requests the safe state"};
  if (phase_overrun) return {StatusCode::kOverrun, "phase exceeded its budget"};
  return Status::ok();
}

CycleVerdict endCycle(const DeadlineMonitorModel& model, DeadlineMonitorData& data,
                      std::int64_t now_ns, EventRing* events) noexcept {
  CycleVerdict v;
  if (!data.in_cycle) {
    v.safe_state_request = data.safe_state_requested;
    v.reason = data.safe_state_reason;
    return v;
  }
  for (std::size_t i = 0; i < model.phaseCount(); ++i) {
    if (data.phase_open[i]) {
      data.phase_open[i] = false;
      if (data.faults.raise(kFaultPhaseNotClosed, now_ns) && events != nullptr) {
        events->push(now_ns, EventCode::kPhaseNotClosed, static_cast<std::uint16_t>(i), 0);
      }
    }
  }
  data.in_cycle = false;
  v.cycle_ns = now_ns - data.cycle_start_ns;
  data.cycle_hist.record(v.cycle_ns);
  ++data.cycles;

  if (v.cycle_ns > model.cycleBudgetNs()) {
    v.overrun = true;
    ++data.cycle_overruns;
    data.faults.raise(kFaultCycleOverrun, now_ns);
    ++data.consecutive_overruns;
    if (data.consecutive_overruns > data.max_consecutive_seen) {
      data.max_consecutive_seen = data.consecutive_overruns;
    }
    if (data.consecutive_overruns == 1 && events != nullptr) {
      events->push(now_ns, EventCode::kCycleOverrun, 0, v.cycle_ns);
    }
    if (model.maxConsecutiveOverruns() > 0 &&
        data.consecutive_overruns == model.maxConsecutiveOverruns()) {
      data.faults.raise(kFaultConsecutiveOverruns, now_ns);
      if (events != nullptr) {
        events->push(now_ns, EventCode::kConsecutiveOverruns, 0, data.consecutive_overruns);
      }
      raiseSafeState(data, SafeStateReason::kConsecutiveOverruns, now_ns, events);
    }
  } else {
    data.consecutive_overruns = 0;
  }
  // the hard limit is checked here too, for cycles without phases
  checkHardLimit(model, data, v.cycle_ns, now_ns, events);

  v.safe_state_request = data.safe_state_requested;
  v.reason = data.safe_state_reason;
  return v;
}

void clearSafeStateRequest(DeadlineMonitorData& data) noexcept {
  data.safe_state_requested = false;
  data.safe_state_reason = SafeStateReason::kNone;
  data.safe_state_since_ns = 0;
  data.consecutive_overruns = 0;
  data.faults.clear(kFaultHardLimit);
  data.faults.clear(kFaultConsecutiveOverruns);
}

std::string monitorReportJson(const DeadlineMonitorModel& model, const DeadlineMonitorData& data) {
  std::string out =
      "{\"cycle\":" + data.cycle_hist.toJson() + ",\"cycles\":" + std::to_string(data.cycles) +
      ",\"cycle_overruns\":" + std::to_string(data.cycle_overruns) +
      ",\"max_consecutive_overruns\":" + std::to_string(data.max_consecutive_seen) +
      ",\"safe_state_requests\":" + std::to_string(data.safe_state_requests) +
      ",\"safe_state_reason\":\"" + safeStateReasonName(data.safe_state_reason) + "\",\"phases\":[";
  for (std::size_t i = 0; i < model.phaseCount(); ++i) {
    if (i) out += ',';
    out += "{\"name\":\"" + std::string(model.phaseName(i)) + "\",\"budget_us\":" +
           std::to_string(static_cast<double>(model.phaseBudgetNs(i)) * 1e-3) +
           ",\"overruns\":" + std::to_string(data.phase_overruns[i]) +
           ",\"time\":" + data.phase_hist[i].toJson() + "}";
  }
  out += "]}";
  return out;
}

}  // namespace hc
