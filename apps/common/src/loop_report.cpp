#include "hc/app/loop_report.hpp"

#include "hc/app/text.hpp"

namespace hc::app {

nlohmann::json faultLogJson(std::span<const coupling::CycleRecord> log, std::size_t joints,
                            bool manikin) {
  nlohmann::json a = nlohmann::json::array();
  for (const coupling::CycleRecord& c : log) {
    nlohmann::json q = nlohmann::json::array(), v = nlohmann::json::array(),
                   t = nlohmann::json::array();
    for (std::size_t i = 0; i < joints; ++i) {
      q.push_back(c.position_rad[i]);
      v.push_back(c.velocity_rad_s[i]);
      t.push_back(c.torque_nm[i]);
    }
    nlohmann::json e = {{"cycle", c.cycle},
                        {"t_s", static_cast<double>(c.wake_ns) * 1e-9},
                        {"position_rad", q},
                        {"velocity_rad_s", v},
                        {"torque_nm", t}};
    if (manikin) {
      e["hand_target_m"] = {c.hand_target_m.x(), c.hand_target_m.y(), c.hand_target_m.z()};
      e["force_n"] = {c.force_n.x(), c.force_n.y(), c.force_n.z()};
    }
    e["fault"] = coupling::loopFaultName(c.fault);
    a.push_back(e);
  }
  return a;
}

std::string faultLogText(std::span<const coupling::CycleRecord> log, std::size_t joints,
                         std::size_t last) {
  if (log.empty()) return {};
  std::string s =
      "the last cycles before the fault (of " + std::to_string(log.size()) + " in the JSON):\n";
  for (std::size_t k = log.size() > last ? log.size() - last : 0; k < log.size(); ++k) {
    const coupling::CycleRecord& c = log[k];
    s += strPrintf("  cycle %llu t %.4f s  q [", static_cast<unsigned long long>(c.cycle),
                   static_cast<double>(c.wake_ns) * 1e-9);
    for (std::size_t i = 0; i < joints; ++i)
      s += strPrintf(i ? " %.4f" : "%.4f", c.position_rad[i]);
    s += "] rad  tau [";
    for (std::size_t i = 0; i < joints; ++i) s += strPrintf(i ? " %.2f" : "%.2f", c.torque_nm[i]);
    s += std::string("] N·m  ") + coupling::loopFaultName(c.fault) + "\n";
  }
  return s;
}

}  // namespace hc::app
