#pragma once
/// Deadline monitor: a cycle budget, budgets for a fixed set of named phases
/// (read / control / contact / solve / write, ...), phase and cycle times in
/// histograms, overruns latched and reported as events, and escalation to a
/// *safe-state request* the application sees in the same cycle.
///
/// DeadlineMonitorModel::create() is setup only; DeadlineMonitorData is sized at
/// setup; beginCycle / beginPhase / endPhase / endCycle are RT-safe and take the
/// time as an argument (a real or a fake clock: the monitor never reads one).
///
/// Escalation (all thresholds are configuration):
///  - a cycle longer than `hard_limit_ns` raises the request at once: already at
///    the endPhase() where the elapsed cycle time first crosses it, so the
///    application can still command its safe output before its write phase;
///  - `max_consecutive_overruns` cycles in a row over `cycle_budget_ns` raise it
///    at the endCycle() of the N-th one.
/// The request is latched until the application calls clearSafeStateRequest().

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/capacities.hpp"
#include "hc/rt/event_ring.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/histogram.hpp"

namespace hc {

struct PhaseConfig {
  std::string name;            ///< unique, 1 .. kPhaseNameLen-1 characters
  std::int64_t budget_ns = 0;  ///< the phase's share of the cycle [ns], > 0
};

struct DeadlineMonitorConfig {
  std::int64_t cycle_budget_ns = 800'000;  ///< overrun above this cycle time [ns]
  std::int64_t hard_limit_ns = 2'000'000;  ///< one cycle above this → safe state [ns]; 0 = off
  std::uint32_t max_consecutive_overruns = 3;  ///< N overruns in a row → safe state; 0 = off
  std::vector<PhaseConfig> phases;             ///< at most kMaxPhases; budgets sum <= cycle budget
};

/// Why the monitor asks for the safe state.
enum class SafeStateReason : std::uint8_t { kNone, kHardLimit, kConsecutiveOverruns };
const char* safeStateReasonName(SafeStateReason r) noexcept;

/// Fault bits the monitor latches in its FaultLatch.
enum MonitorFault : std::size_t {
  kFaultCycleOverrun = 0,
  kFaultPhaseOverrun = 1,
  kFaultHardLimit = 2,
  kFaultConsecutiveOverruns = 3,
  kFaultPhaseNotClosed = 4,
};

class DeadlineMonitorModel {
 public:
  /// Validates: budgets positive, hard limit above the budget, phase names unique
  /// and short enough, at most kMaxPhases phases, phase budgets within the cycle
  /// budget. Setup only.
  static Expected<DeadlineMonitorModel> create(const DeadlineMonitorConfig& config);

  std::int64_t cycleBudgetNs() const noexcept { return cycle_budget_ns_; }
  std::int64_t hardLimitNs() const noexcept { return hard_limit_ns_; }
  std::uint32_t maxConsecutiveOverruns() const noexcept { return max_consecutive_; }
  std::size_t phaseCount() const noexcept { return phase_count_; }
  const char* phaseName(std::size_t i) const noexcept {
    return i < phase_count_ ? phase_names_[i].data() : "";
  }
  std::int64_t phaseBudgetNs(std::size_t i) const noexcept {
    return i < phase_count_ ? phase_budget_ns_[i] : 0;
  }
  /// Index of a phase by name. Setup only (string compare).
  std::optional<std::size_t> findPhase(std::string_view name) const noexcept;

 private:
  DeadlineMonitorModel() = default;
  std::int64_t cycle_budget_ns_ = 0;
  std::int64_t hard_limit_ns_ = 0;
  std::uint32_t max_consecutive_ = 0;
  std::size_t phase_count_ = 0;
  std::array<std::array<char, kPhaseNameLen>, kMaxPhases> phase_names_{};
  std::array<std::int64_t, kMaxPhases> phase_budget_ns_{};
};

/// All mutable state of one monitor. About 1 MB (one histogram per phase and one
/// for the cycle): create it at setup, e.g. with std::make_unique.
struct DeadlineMonitorData {
  explicit DeadlineMonitorData(const DeadlineMonitorModel& model) noexcept;

  LatencyHistogram cycle_hist;                          ///< cycle times [ns]
  std::array<LatencyHistogram, kMaxPhases> phase_hist;  ///< per-phase times [ns]

  std::uint64_t cycles = 0;
  std::uint64_t cycle_overruns = 0;
  std::array<std::uint64_t, kMaxPhases> phase_overruns{};
  std::uint32_t consecutive_overruns = 0;
  std::uint32_t max_consecutive_seen = 0;
  std::uint64_t safe_state_requests = 0;  ///< how often a request was raised

  bool safe_state_requested = false;
  SafeStateReason safe_state_reason = SafeStateReason::kNone;
  std::int64_t safe_state_since_ns = 0;
  FaultLatch faults;

  // in-cycle bookkeeping
  bool in_cycle = false;
  std::int64_t cycle_start_ns = 0;
  std::array<std::int64_t, kMaxPhases> phase_start_ns{};
  std::array<bool, kMaxPhases> phase_open{};
  std::array<std::uint32_t, kMaxPhases> phase_consecutive{};
};

/// The outcome of one cycle, as endCycle() reports it.
struct CycleVerdict {
  std::int64_t cycle_ns = 0;        ///< measured cycle time
  bool overrun = false;             ///< cycle_ns > cycle budget
  bool safe_state_request = false;  ///< the latched request (raised now or before)
  SafeStateReason reason = SafeStateReason::kNone;
};

/// Starts a cycle at now_ns. RT-safe.
void beginCycle(const DeadlineMonitorModel& model, DeadlineMonitorData& data,
                std::int64_t now_ns) noexcept;

/// Starts phase `phase` (an index < phaseCount(); others are ignored). RT-safe.
void beginPhase(const DeadlineMonitorModel& model, DeadlineMonitorData& data, std::size_t phase,
                std::int64_t now_ns) noexcept;

/// Ends phase `phase`: records its time, latches a phase overrun (event on the
/// first of a streak), and checks the hard limit against the cycle time so far.
/// Returns kSafeState while a safe-state request is latched, kOverrun on a phase
/// overrun, else ok. RT-safe.
Status endPhase(const DeadlineMonitorModel& model, DeadlineMonitorData& data, std::size_t phase,
                std::int64_t now_ns, EventRing* events = nullptr) noexcept;

/// Ends the cycle: records its time, counts an overrun, escalates. RT-safe.
CycleVerdict endCycle(const DeadlineMonitorModel& model, DeadlineMonitorData& data,
                      std::int64_t now_ns, EventRing* events = nullptr) noexcept;

/// The application acknowledges the safe state (it reached it, and decides to go
/// on); the fault latch keeps the history. RT-safe.
void clearSafeStateRequest(DeadlineMonitorData& data) noexcept;

/// Per-phase and cycle percentiles as JSON. Setup only.
std::string monitorReportJson(const DeadlineMonitorModel& model, const DeadlineMonitorData& data);

}  // namespace hc
