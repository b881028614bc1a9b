#pragma once
/// Reporting what the coupling loop (hc::coupling::CouplingLoop) hands over, alike
/// in the programs that run it (hc-couple, hc-exo): its fault log — the cycles up
/// to and including the first fault, CouplingLoop::faultLog() — as JSON and as
/// the text lines of a report. Setup side only (allocates).

#include <cstddef>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "hc/coupling/loop.hpp"

namespace hc::app {

/// One object per cycle, oldest first: cycle, t_s, the device joints' position_rad,
/// velocity_rad_s and torque_nm (the command written), with a manikin its
/// hand_target_m and force_n, and the loop's fault after the cycle (loopFaultName).
nlohmann::json faultLogJson(std::span<const coupling::CycleRecord> log, std::size_t joints,
                            bool manikin);

/// "the last cycles before the fault (of N in the JSON):" and one line for each of
/// the last `last` cycles ("  cycle 1936 t 3.0019 s  q [...] rad  tau [...] N·m
/// device_safe_state"); "" for an empty log.
std::string faultLogText(std::span<const coupling::CycleRecord> log, std::size_t joints,
                         std::size_t last = 4);

}  // namespace hc::app
