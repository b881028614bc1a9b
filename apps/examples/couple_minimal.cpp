// The coupling loop in one main: the manikin of a coupling scene follows the
// operator's hand on the haptic device of a device file, and the hand's force
// goes back to the operator. The library owns the timing, the deadline monitor
// and the safe state; this program only wires the two files to the loop.
//
//   hc-couple-minimal DEVICE.yaml SCENE.yaml [SECONDS]
//
// e.g. apps/devices/sim-exo4.yaml (simulated drives) or vcan-exo4.yaml (hc-exo-sim
// on vcan0), and apps/hc_couple/scenes/couple.yaml. Ctrl-C stops it cleanly.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "hc/app/couple_scene.hpp"
#include "hc/app/device_file.hpp"
#include "hc/app/device_open.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace {
std::atomic<bool> g_stop{false};
[[noreturn]] void die(const std::string& why) {
  std::fprintf(stderr, "hc-couple-minimal: %s\n", why.c_str());
  std::exit(1);
}
template <class T>
T need(hc::Expected<T> e) {  // setup: a clear message (file, line, field), then exit
  if (!e) die(e.error().message);
  return std::move(*e);
}
void need(hc::Expected<void> e) {
  if (!e) die(e.error().message);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3)
    return std::fputs("usage: hc-couple-minimal DEVICE.yaml SCENE.yaml [SECONDS]\n", stderr), 2;
  using namespace hc;
  const hal::DeviceConfig device = need(app::loadDeviceFile(argv[1]));     // buses, drives, joints
  const app::CoupleScene scene = need(app::loadCoupleSceneFile(argv[2]));  // manikin, springs
  need(app::checkCoupleSceneRate(scene, device.rate_hz));
  const sim::Model human =
      need(sim::loadUrdfFile(scene.model.file, {.free_floating_root = scene.model.free_floating,
                                                .scale = scene.model.scale}));
  const sim::Model exo =
      need(device.urdf == app::kShippedExoModel ? sim::loadExo4() : sim::loadUrdfFile(device.urdf));
  const sim::DynamicsModel dyn = need(sim::DynamicsModel::create(human, scene.dynamics));
  const sim::ConfigVector q0 = need(app::coupleStartConfiguration(scene, human));

  auto opened = need(app::OpenedDevice::open(device));  // simulated drives, or SocketCAN
  need(opened->boot());  // NMT, SDO set-up and checks, PDO mapping; the drives stay disabled

  coupling::CouplingConfig lc;
  lc.rate_hz = device.rate_hz;
  lc.hand_point = scene.hand_point;       // the manikin's control point the hand drives
  lc.exo_hand_frame = device.hand_frame;  // the exoskeleton's frame at the operator's hand
  lc.feedback_gain = scene.feedback_gain;
  lc.hook = [](const coupling::CycleView& v, coupling::Command& cmd, void*) noexcept {
    (void)v, (void)cmd;  // RT context: e.g. add the exoskeleton's own gravity compensation
  };
  auto loop = need(
      coupling::CouplingLoop::create(human, dyn, scene.controller, q0, exo, opened->device(), lc));
  if (Status s = opened->device().requestEnable(monotonicNs()); !s.isOk()) die(s.what());

  for (int sig : {SIGINT, SIGTERM}) std::signal(sig, [](int) { g_stop = true; });
  coupling::RunConfig rc;
  rc.duration_s = argc > 3 ? std::atof(argv[3]) : 10.0;
  rc.stop = &g_stop;
  const coupling::RunReport ran = need(loop->run(rc));  // returns with the drives disabled
  std::printf("%llu cycles, %llu overruns; %s\n", static_cast<unsigned long long>(ran.cycles),
              static_cast<unsigned long long>(loop->readStatus().overruns),
              ran.fault_description.empty() ? "no fault" : ran.fault_description.c_str());
  return ran.fault_at_end == coupling::LoopFault::kNone ? 0 : 1;
}
