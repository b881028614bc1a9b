#pragma once
// Loopback-only Cyclone DDS for the tests: CYCLONEDDS_URI set by the test (lo only,
// no multicast, unicast peer 127.0.0.1) with a Discovery/Tag unique to the process,
// and a domain id from the pid, so tests run in parallel (ctest -j) never see each
// other. Call before the first participant of the process is created.
#include <dds/dds.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <thread>

namespace hc::dds::test {

/// Sets CYCLONEDDS_URI once per process; returns the process's domain id (1..200).
inline std::uint32_t loopbackDomain() {
  static const std::uint32_t domain = [] {
    const std::string tag =
        "hc_dds_test_" + std::to_string(getpid()) + "_" +
        std::to_string(std::chrono::steady_clock::now().time_since_epoch().count());
    const std::string xml =
        "<CycloneDDS xmlns=\"https://cdds.io/config\"><Domain Id=\"any\">"
        "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>"
        "<Peers><Peer Address=\"127.0.0.1\"/></Peers>"
        "<Tag>" +
        tag +
        "</Tag></Discovery>"
        "</Domain></CycloneDDS>";
    setenv("CYCLONEDDS_URI", xml.c_str(), 1);
    return static_cast<std::uint32_t>(1 + getpid() % 200);
  }();
  return domain;
}

/// Polls pred every 1 ms until it holds or timeout_s passes; returns pred().
template <class Pred>
bool waitFor(Pred pred, double timeout_s = 10.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!pred()) {
    if (std::chrono::steady_clock::now() > end) return pred();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

/// RELIABLE + TRANSIENT_LOCAL, KEEP_LAST depth: what the counting tests use (a late
/// reader still gets every sample; see the notes on VOLATILE's first-sample loss).
inline dds_qos_t* countingQos(int depth = 64) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  return q;
}

}  // namespace hc::dds::test
