#pragma once
/// hc-exo-sim's run: the drives on a CanTransport, polled periodically until the
/// duration ends or a stop is requested, and the summary. Setup and reporting
/// allocate; the poll loop does not.

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "cli.hpp"
#include "hc/hal/can.hpp"
#include "hc/hal/drive_bus.hpp"
#include "hc/rt/expected.hpp"

namespace hc::exosim {

struct DriveReport {
  std::uint8_t node_id = 0;
  hal::VirtualDrive::Counters counters;
  hal::canopen::NmtState nmt = hal::canopen::NmtState::kUnknown;
  hal::cia402::State state = hal::cia402::State::kUnknown;
  bool silent = false;
  double position_rad = 0.0;
  double velocity_rad_s = 0.0;
  double torque_nm = 0.0;
  std::uint32_t consumer_entry = 0;          ///< 0x1016:01 at the end (who it watched, ms)
  bool heartbeat_error = false;              ///< a heartbeat loss was present at the end
  std::int64_t last_heartbeat_event_ns = 0;  ///< monotonic time of the latest (0: none)
};

struct RunReport {
  std::string iface;
  std::string model;
  double elapsed_s = 0.0;
  double poll_period_us = 0.0;
  std::uint64_t polls = 0;
  std::uint64_t late_polls = 0;  ///< polls that started more than one period late
  hal::DriveBusStats bus;
  hal::CanStats transport;
  std::vector<DriveReport> drives;
};

/// Runs until o.duration_s (0: no limit) or `stop` becomes true.
Expected<RunReport> run(const Options& o, hal::CanTransport& bus, const std::atomic<bool>& stop);

std::string reportText(const RunReport& r);
std::string reportJson(const RunReport& r);

}  // namespace hc::exosim
