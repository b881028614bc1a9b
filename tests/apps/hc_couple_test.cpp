// hc-couple: the coupling loop runs end to end on the simulated exoskeleton, on
// a simulated clock. Behaviour only (timing is for the benchmarks and the main
// job): the loop
// runs its cycles, the exoskeleton stays enabled, the manikin's hand follows the
// operator's, the force goes back, and the controller is passive at its ports.
#include "couple.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <regex>
#include <string>
#include <vector>

namespace hc::couple {
namespace {

TEST(HcCouple, ParsesAndRefusesWithTheOption) {
  bool help = false;
  auto o =
      parseCommandLine({"--duration-s", "2", "--rate-hz", "500", "--feedback-gain", "0.5"}, &help);
  ASSERT_TRUE(o) << o.error().message;
  EXPECT_FALSE(help);
  EXPECT_DOUBLE_EQ(o->duration_s, 2.0);
  EXPECT_DOUBLE_EQ(o->rate_hz, 500.0);
  EXPECT_DOUBLE_EQ(*o->feedback_gain, 0.5);
  auto msg = [](std::vector<std::string> a) {
    bool h = false;
    auto r = parseCommandLine(a, &h);
    return r ? std::string("accepted") : r.error().message;
  };
  EXPECT_NE(msg({"--rate-hz", "50"}).find("--rate-hz"), std::string::npos);
  EXPECT_NE(msg({"--feedback-gain", "2"}).find("outside"), std::string::npos);
  EXPECT_NE(msg({"--prio", "x"}).find("--prio"), std::string::npos);
  EXPECT_NE(msg({"--nope"}).find("--nope"), std::string::npos);
  EXPECT_NE(msg({"--gravity=1"}).find("--gravity"), std::string::npos);
}

TEST(HcCouple, LoopCouplesTheManikinToTheSimulatedExoskeleton) {
  CoupleOptions o;
  o.duration_s = 3.0;
  o.rate_hz = 500.0;
  o.virtual_time = true;  // behaviour, the same on any build and load
  auto r = runCouple(o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->cycles, 1500u);
  EXPECT_FALSE(r->exo_safe) << r->exo_safe_reason;
  EXPECT_FALSE(r->loop_safe) << r->loop_safe_reason;
  EXPECT_EQ(r->refused_targets, 0u);
  EXPECT_EQ(r->safe_cycles, 0u);
  EXPECT_GT(r->hand_travel_mm, 50.0);                      // the operator did move
  EXPECT_LT(r->tracking_mm.p50, 0.5 * r->hand_travel_mm);  // and the manikin followed
  EXPECT_GT(r->force_n.max, 0.1);                          // a force went back
  EXPECT_GE(
      r->external_min_j,
      -r->initial_storage_j - 1e-3 * std::max(1.0, std::abs(r->external_final_j) +
                                                       r->dissipated_j));  // passive at its ports
  EXPECT_NE(r->external_final_j, 0.0);  // energy did flow through the port
  const nlohmann::json j = toJson(o, *r);
  for (const char* k : {"cycles", "wake_latency_us", "cycle_us", "phase_us", "tracking_mm",
                        "feedback_force_n", "energy_j", "exo_safe_state", "loop_safe_state",
                        "loop_safe_reason", "refused_targets", "goal_met", "verdict"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  for (const char* k : {"read", "targets", "world", "haptic", "write", "plant"})
    EXPECT_TRUE(j["phase_us"].contains(k));
  // no feedback: the operator feels nothing
  o.feedback_gain = 0.0;
  o.duration_s = 1.0;
  auto r0 = runCouple(o);
  ASSERT_TRUE(r0);
  EXPECT_FALSE(r0->exo_safe);
  // the simulated clock is deterministic: the same run gives the same figures
  auto r1 = runCouple(o);
  ASSERT_TRUE(r1);
  EXPECT_EQ(r1->tracking_mm.max, r0->tracking_mm.max);
  EXPECT_EQ(r1->external_final_j, r0->external_final_j);
}

}  // namespace
}  // namespace hc::couple

namespace hc::couple {
namespace {

std::string tmp(const char* name) {
  return ::testing::TempDir() + "hc_couple_" + std::to_string(::getpid()) + "_" + name;
}

// Recording, then replay without any device: the same figures, every frame sent
// the same bit for bit; a tampered recording is caught as a divergence.
// The shipped couple-drill.yaml: the hand on an axis guide along world x. The
// scripted operator leaves the line by centimetres; the manikin's hand stays on
// it and the report names the guide. Baseline: couple.yaml, the same operator,
// no guide: nothing is reported as guided.
TEST(HcCouple, TheDrillSceneRunsAndReportsItsGuide) {
  CoupleOptions o;
  o.duration_s = 3.0;
  o.virtual_time = true;
  o.quiet = true;
  o.scene_path = std::string(HC_SOURCE_DIR) + "/apps/hc_couple/scenes/couple-drill.yaml";
  auto r = runCouple(o);
  ASSERT_TRUE(r) << r.error().message;
  std::string why;
  EXPECT_TRUE(goalMet(*r, &why)) << why;
  EXPECT_FALSE(r->loop_safe) << r->loop_safe_reason;
  EXPECT_EQ(r->guides, 1u);
  ASSERT_TRUE(r->hand_guided);
  EXPECT_EQ(r->hand_guide, "drill");
  EXPECT_EQ(r->hand_guide_type, "axis");
  EXPECT_EQ(r->guide_w_final, 1.0);
  EXPECT_GT(r->guide_engaged_cycles, 2000u);
  EXPECT_GT(r->guide_operator_off_mm.p99, 50.0) << "the operator must leave the line";
  EXPECT_LT(r->guide_hand_off_mm.max, 10.0);  // measured 6.9 mm (operator 360 mm) over 5 s
  EXPECT_GT(r->guide_force_n.max, 1.0);
  const nlohmann::json j = toJson(o, *r);
  ASSERT_TRUE(j.contains("guides"));
  for (const char* k : {"count", "hand_guided", "hand_guide", "w_final", "hand_off_guide_mm",
                        "operator_off_guide_mm", "guide_force_n"}) {
    EXPECT_TRUE(j["guides"].contains(k)) << k;
  }
  const std::string text = report(o, *r);
  EXPECT_NE(text.find("guide on the hand: drill (axis)"), std::string::npos) << text;
  o.scene_path.clear();  // the baseline: the shipped couple.yaml
  auto b = runCouple(o);
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_FALSE(b->hand_guided);
  EXPECT_EQ(b->guides, 0u);
  EXPECT_EQ(report(o, *b).find("guide on the hand"), std::string::npos);
}

TEST(HcCouple, RecordThenReplayIsBitExact) {
  CoupleOptions o;
  o.duration_s = 1.0;
  o.virtual_time = true;
  o.quiet = true;
  o.record_path = tmp("rec.hcrec");
  auto r = runCouple(o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_GT(r->recorded_records, 10000u);
  CoupleOptions p;
  p.replay_path = o.record_path;
  p.quiet = true;
  auto q = runCouple(p);
  ASSERT_TRUE(q) << q.error().message;
  EXPECT_TRUE(q->replay_exact) << q->replay_first_divergence;
  EXPECT_EQ(q->replay_consumed, q->replay_records);
  nlohmann::json a = toJson(o, *r), b = toJson(p, *q);
  for (nlohmann::json* j : {&a, &b}) {
    j->erase("replay");
    j->erase("recorded_records");
    j->erase("virtual_time");
    j->erase("goal_met");
    j->erase("verdict");
  }
  EXPECT_EQ(a.dump(), b.dump()) << "the replay computed other figures";
  EXPECT_TRUE(goalMet(*q));

  // a tampered recording: one payload byte of a frame sent late in the run
  std::string bytes;
  {
    std::ifstream in(o.record_path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  constexpr std::size_t kRec = 96;
  const std::size_t header = 12 + bytes[8] + (static_cast<unsigned char>(bytes[9]) << 8) +
                             (static_cast<unsigned char>(bytes[10]) << 16);
  std::size_t tampered = 0;
  for (std::size_t off = bytes.size() - kRec; off > header; off -= kRec) {
    if (bytes[off] == 5 /* kTxFrame */ && bytes[off + 20] == 4 /* 4-byte RPDO */) {
      bytes[off + 32] = static_cast<char>(bytes[off + 32] ^ 0x01);  // the controlword's bit 0
      tampered = off;
      break;
    }
  }
  ASSERT_GT(tampered, 0u);
  const std::string bad = tmp("tampered.hcrec");
  std::ofstream(bad, std::ios::binary) << bytes;
  p.replay_path = bad;
  auto t = runCouple(p);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_FALSE(t->replay_exact);
  EXPECT_GT(t->replay_divergences, 0u);
  EXPECT_NE(t->replay_first_divergence.find("a frame sent differs"), std::string::npos)
      << t->replay_first_divergence;
  std::string why;
  EXPECT_FALSE(goalMet(*t, &why));
  EXPECT_NE(why.find("diverged"), std::string::npos) << why;
  std::remove(o.record_path.c_str());
  std::remove(bad.c_str());
}

std::vector<std::string> linesOf(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

// --candump: the recording's bus traffic as a candump -l log, the same from the
// run that recorded it and from its replay; every line in candump's format.
TEST(HcCouple, CandumpLogOfARecording) {
  CoupleOptions o;
  o.duration_s = 0.2;
  o.rate_hz = 500.0;
  o.virtual_time = true;
  o.quiet = true;
  o.record_path = tmp("dump.hcrec");
  o.candump_path = tmp("dump-run.log");
  auto r = runCouple(o);
  ASSERT_TRUE(r) << r.error().message;
  const std::vector<std::string> run = linesOf(o.candump_path);
  ASSERT_EQ(run.size(), r->candump_frames_received + r->candump_frames_sent);
  EXPECT_GT(r->candump_frames_received, 0u);
  const std::regex line(
      R"(^\((\d+)\.(\d{6})\) (\S+) ([0-9A-F]{3}|[0-9A-F]{8})#(R\d?|([0-9A-F]{2}){0,8})$)");
  std::size_t syncs = 0, rpdos = 0, tpdos = 0;
  for (const std::string& l : run) {
    std::smatch m;
    ASSERT_TRUE(std::regex_match(l, m, line)) << l;
    EXPECT_EQ(m[3], "virtual") << l;  // the shipped sim-exo4's bus
    const unsigned id = static_cast<unsigned>(std::stoul(m[4], nullptr, 16));
    syncs += id == 0x080;
    rpdos += id >= 0x201 && id <= 0x204 && m[5].length() == 8;  // 4 bytes: control + torque
    tpdos += id >= 0x181 && id <= 0x184;
  }
  EXPECT_GE(syncs, r->cycles);            // one SYNC a cycle on the one bus (and the boot's)
  EXPECT_GE(rpdos, 4 * r->cycles);        // every drive commanded every cycle
  EXPECT_GE(tpdos, 4 * (r->cycles - 2));  // and heard from (a cycle's answer comes the next)

  CoupleOptions p;
  p.replay_path = o.record_path;
  p.candump_path = tmp("dump-replay.log");
  p.quiet = true;
  auto q = runCouple(p);
  ASSERT_TRUE(q) << q.error().message;
  EXPECT_TRUE(q->replay_exact);
  EXPECT_EQ(linesOf(p.candump_path), run) << "the replay's log differs from the run's";

  bool help = false;
  auto alone = parseCommandLine({"--candump", "x.log"}, &help);
  ASSERT_FALSE(alone);
  EXPECT_NE(alone.error().message.find("--record"), std::string::npos) << alone.error().message;
  for (const std::string& f : {o.record_path, o.candump_path, p.candump_path})
    std::remove(f.c_str());
}

// The issue's criterion: the device-port observer never goes below its bound
// in hc-couple with the passivity controller on, on the shipped scenes (10 s,
// the simulated clock). couple.yaml with Hannaford–Ryu; couple-drill.yaml,
// whose guide pulls the operator with up to 70 N: without the controller the
// device port gives out more than it took (the baseline: min < bound), with
// the tank it stays at its bound; with Hannaford–Ryu there the damper is held
// by the drives' torque limits and the verdict says so (the check bites).
TEST(HcCouple, TheDevicePortIsPassiveWithItsControllerOn) {
  auto withPort = [](const char* scene, const char* controller) {
    std::ifstream in(std::string(HC_SOURCE_DIR) + "/apps/hc_couple/scenes/" + scene);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_FALSE(text.empty()) << scene;
    // the shipped scene's own device_port section (a tank) is replaced by the case's
    if (const auto at = text.find("\ndevice_port:"); at != std::string::npos) {
      auto end = at + 1;
      do {
        end = text.find('\n', end);
        end = end == std::string::npos ? text.size() : end + 1;
      } while (end < text.size() && (text[end] == ' ' || text[end] == '#'));
      text.erase(at + 1, end - at - 1);
    }
    const std::string path = tmp((std::string(controller) + "-" + scene).c_str());
    std::ofstream(path) << text << "\ndevice_port:\n  controller: " << controller << "\n";
    return path;
  };
  auto run = [](const std::string& scene) {
    CoupleOptions o;
    o.duration_s = 10.0;
    o.virtual_time = true;
    o.quiet = true;
    o.scene_path = scene;
    auto r = runCouple(o);
    EXPECT_TRUE(r) << r.error().message;
    return r ? *r : CoupleResult{};
  };
  struct Case {
    const char* scene;
    const char* controller;
  };
  for (const Case c : {Case{"couple.yaml", "hannaford_ryu"}, Case{"couple.yaml", "tank"},
                       Case{"couple-drill.yaml", "tank"}}) {
    SCOPED_TRACE(std::string(c.scene) + " " + c.controller);
    const CoupleResult r = run(withPort(c.scene, c.controller));
    std::string why;
    EXPECT_TRUE(goalMet(r, &why)) << why;
    EXPECT_EQ(r.device_port_controller, c.controller);
    EXPECT_GE(r.device_port_min_j, r.device_port_bound_j);
    EXPECT_NE(why.find("passive at the device"), std::string::npos) << why;
    std::printf(
        "%s, %s: device port min %.4f J (bound %.4f J), final %.4f J, dissipated %.4f J, "
        "active %llu, saturated %llu\n",
        c.scene, c.controller, r.device_port_min_j, r.device_port_bound_j, r.device_port_final_j,
        r.device_port_dissipated_j, static_cast<unsigned long long>(r.device_port_active),
        static_cast<unsigned long long>(r.device_port_saturated));
    const nlohmann::json j = toJson(CoupleOptions{}, r);
    ASSERT_TRUE(j.contains("device_port"));
    for (const char* k : {"controller", "delay_cycles", "energy_final_j", "energy_min_j", "bound_j",
                          "tank_j", "dissipated_j", "active", "saturated", "below_speed"}) {
      EXPECT_TRUE(j["device_port"].contains(k)) << k;
    }
    EXPECT_NE(report(CoupleOptions{}, r).find(std::string("device port (") + c.controller),
              std::string::npos);
  }
  // the baseline: the drill without the controller is not passive at the device
  const CoupleResult off = run(withPort("couple-drill.yaml", "off"));
  EXPECT_EQ(off.device_port_controller, "off");
  EXPECT_LT(off.device_port_min_j, off.device_port_bound_j - 0.1);
  std::printf("couple-drill.yaml, off: device port min %.4f J\n", off.device_port_min_j);
  // ... and with Hannaford-Ryu the verdict names the device port
  const CoupleResult hr = run(withPort("couple-drill.yaml", "hannaford_ryu"));
  std::string why;
  EXPECT_FALSE(goalMet(hr, &why));
  EXPECT_NE(why.find("device port's observer went below its bound"), std::string::npos) << why;
  EXPECT_GT(hr.device_port_saturated, 0u);
}

// coupling.feedback: wrench feeds the hand spring's torque back too: the device
// port then books what the manikin's ports book (12.16 J against 11.98 J over
// 10 s of couple.yaml); with the force only (the default, the baseline) the
// rotational spring's energy never reaches the device (8.80 J against 12.46 J).
// The report gives what the exo cannot render and the gain's share.
TEST(HcCouple, WrenchFeedbackBringsTheDevicePortToTheManikinsPorts) {
  std::ifstream in(std::string(HC_SOURCE_DIR) + "/apps/hc_couple/scenes/couple.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = text.find("  feedback_gain: 1.0");
  ASSERT_NE(at, std::string::npos);
  text.insert(at, "  feedback: wrench\n");
  const std::string path = tmp("wrench-couple.yaml");
  std::ofstream(path) << text;
  CoupleOptions o;
  o.duration_s = 10.0;
  o.virtual_time = true;
  o.quiet = true;
  o.scene_path = path;
  auto w = runCouple(o);
  ASSERT_TRUE(w) << w.error().message;
  o.scene_path.clear();
  auto f = runCouple(o);
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(w->feedback, "wrench");
  EXPECT_EQ(f->feedback, "force");
  const double gap_w = std::fabs(w->device_port_final_j - w->external_final_j);
  const double gap_f = std::fabs(f->device_port_final_j - f->external_final_j);
  std::printf("wrench: device port %.4f J, manikin's ports %.4f J; force: %.4f J, %.4f J\n",
              w->device_port_final_j, w->external_final_j, f->device_port_final_j,
              f->external_final_j);
  EXPECT_LT(gap_w, 0.03 * w->external_final_j);
  EXPECT_GT(gap_f, 0.2 * f->external_final_j);
  EXPECT_GT(w->unrendered_torque_nm.max, 0.0);
  EXPECT_EQ(w->gain_hidden_j, 0.0);
  const nlohmann::json j = toJson(o, *w);
  ASSERT_TRUE(j.contains("feedback"));
  for (const char* k : {"mode", "unrendered_force_n", "unrendered_torque_nm", "gain_hidden_j"}) {
    EXPECT_TRUE(j["feedback"].contains(k)) << k;
  }
  EXPECT_NE(report(o, *w).find("feedback: wrench; what the exo cannot render"), std::string::npos);
  // g = 0.5: the gain's share is booked
  o.feedback_gain = 0.5;
  auto h = runCouple(o);
  ASSERT_TRUE(h) << h.error().message;
  EXPECT_NEAR(h->gain_hidden_j, 0.5 * h->external_final_j, 1e-6 * h->external_final_j);
}

TEST(HcCouple, DeviceAndSceneFilesAndTheirErrors) {
  bool help = false;
  auto both = parseCommandLine({"--replay", "x.hcrec", "--device", "d.yaml"}, &help);
  ASSERT_FALSE(both);
  EXPECT_NE(both.error().message.find("--replay"), std::string::npos);
  // a device file with a bad field: the error names the file, the line and the field
  const std::string dev = tmp("bad-device.yaml");
  {
    // the shipped simulated exoskeleton with one bad number in it
    std::ifstream in(std::string(HC_SOURCE_DIR) + "/apps/devices/sim-exo4.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t at = text.find("rate_hz: 1000");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 13, "rate_hz: -5");
    std::ofstream(dev) << text;
  }
  CoupleOptions o;
  o.device_path = dev;
  o.virtual_time = true;
  o.quiet = true;
  auto r = runCouple(o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find(dev), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("rate_hz"), std::string::npos) << r.error().message;
  std::remove(dev.c_str());
}

}  // namespace
}  // namespace hc::couple
