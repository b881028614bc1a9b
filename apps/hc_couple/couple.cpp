#include "couple.hpp"

#include <unistd.h>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <thread>

#include "hc/app/args.hpp"
#include "hc/app/couple_scene.hpp"
#include "hc/app/device_file.hpp"
#include "hc/app/file.hpp"
#include "hc/app/loop_report.hpp"
#include "hc/app/text.hpp"
#include "hc/control/controller.hpp"
#include "hc/coupling/loop.hpp"
#include "hc/coupling/recording.hpp"
#ifdef HC_HAVE_DDS
#include "hc/coupling/dds_link.hpp"
#include "hc/dds/bridge.hpp"
#endif
#include "hc/guides/guides.hpp"
#include "hc/hal/can_exo.hpp"
#include "hc/hal/exo_driver.hpp"
#include "hc/hal/simulated_exo.hpp"
#include "hc/hal/socketcan.hpp"
#include "hc/rt/clock.hpp"
#include "hc/rt/deadline_monitor.hpp"
#include "hc/rt/executor.hpp"
#include "hc/rt/histogram.hpp"
#include "hc/sim/kinematics.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::couple {

// The shipped defaults, compiled in (CMake copies apps/devices/sim-exo4.yaml and
// apps/hc_couple/scenes/couple.yaml into shipped.cpp): hc-couple runs without a file.
extern const char* const kShippedDevice;
extern const char* const kShippedScene;

namespace {

Percentiles pct(const LatencyHistogram& h, double scale) {
  return {static_cast<double>(h.percentileNs(0.5)) * scale,
          static_cast<double>(h.percentileNs(0.99)) * scale,
          static_cast<double>(h.maxNs()) * scale};
}

}  // namespace

namespace {

// What a run was, for the recording's header: the options that shape the
// computation and the two files' texts, so a replay rebuilds the same loop.
nlohmann::json recordingHeader(const CoupleOptions& o, const std::string& device_yaml,
                               const std::string& scene_yaml) {
  return {{"program", "hc-couple"},
          {"duration_s", o.duration_s},
          {"rate_hz", o.rate_hz},
          {"feedback_gain", o.feedback_gain.value_or(1.0)},
          {"operator_amplitude", o.operator_amplitude},
          {"gravity", o.gravity},
          {"virtual_time", o.virtual_time},
          {"hard_limit_periods", o.hard_limit_periods},
          {"max_consecutive_overruns", o.max_consecutive_overruns},
          {"contact_budget_fraction", o.contact_budget_fraction},
          {"device_source", o.device_path.empty() ? "(shipped sim-exo4)" : o.device_path},
          {"scene_source", o.scene_path.empty() ? "(shipped couple)" : o.scene_path},
          {"device_yaml", device_yaml},
          {"scene_yaml", scene_yaml}};
}

Expected<std::string> readText(const std::string& path) {
  auto t = app::readFile(path);
  if (!t) return fail(t.error());
  return *t;
}

}  // namespace

Expected<CoupleResult> runCouple(const CoupleOptions& opts) {
  // ---- setup (allocates, may fail) ----
  CoupleOptions o = opts;
  std::unique_ptr<coupling::Replay> replay;
  std::string device_yaml, scene_yaml, device_source, scene_source;
  if (!o.replay_path.empty()) {
    // the recording says what the run was: its options and files
    auto rp = coupling::Replay::load(o.replay_path);
    if (!rp) return fail(rp.error());
    replay = std::move(*rp);
    nlohmann::json h = nlohmann::json::parse(replay->header(), nullptr, false);
    if (h.is_discarded() || !h.is_object() || h.value("program", "") != "hc-couple") {
      return fail(StatusCode::kInvalidArgument,
                  "hc-couple --replay: " + o.replay_path + " is not a recording of hc-couple");
    }
    o.duration_s = h.value("duration_s", o.duration_s);
    o.rate_hz = h.value("rate_hz", o.rate_hz);
    o.feedback_gain = h.value("feedback_gain", 1.0);
    o.operator_amplitude = h.value("operator_amplitude", o.operator_amplitude);
    o.gravity = h.value("gravity", o.gravity);
    o.virtual_time = h.value("virtual_time", o.virtual_time);
    o.hard_limit_periods = h.value("hard_limit_periods", o.hard_limit_periods);
    o.max_consecutive_overruns = h.value("max_consecutive_overruns", o.max_consecutive_overruns);
    o.contact_budget_fraction = h.value("contact_budget_fraction", o.contact_budget_fraction);
    device_yaml = h.value("device_yaml", "");
    scene_yaml = h.value("scene_yaml", "");
    device_source = o.replay_path + " (device)";
    scene_source = o.replay_path + " (scene)";
  } else {
    device_source = o.device_path.empty() ? "sim-exo4.yaml (shipped)" : o.device_path;
    scene_source = o.scene_path.empty() ? "couple.yaml (shipped)" : o.scene_path;
    if (o.device_path.empty()) {
      device_yaml = kShippedDevice;
    } else if (auto t = readText(o.device_path); t) {
      device_yaml = *t;
    } else {
      return fail(t.error());
    }
    if (o.scene_path.empty()) {
      scene_yaml = kShippedScene;
    } else if (auto t = readText(o.scene_path); t) {
      scene_yaml = *t;
    } else {
      return fail(t.error());
    }
  }
  // the files (a path read from disk keeps its directory for relative URDFs)
  auto device = o.device_path.empty() || replay ? app::loadDeviceString(device_yaml, device_source)
                                                : app::loadDeviceFile(o.device_path);
  if (!device) return fail(device.error());
  auto scene = o.scene_path.empty() || replay ? app::loadCoupleSceneString(scene_yaml, scene_source)
                                              : app::loadCoupleSceneFile(o.scene_path);
  if (!scene) return fail(scene.error());
  if (o.rate_hz > 0.0) device->rate_hz = o.rate_hz;  // --rate-hz overrides the device's
  o.rate_hz = device->rate_hz;
  for (hal::SimulatedJointConfig& j : device->simulation) j.amplitude_rad *= o.operator_amplitude;
  if (o.gravity) scene->dynamics.gravity = true;
  o.gravity = scene->dynamics.gravity;
  if (!o.feedback_gain) o.feedback_gain = scene->feedback_gain;
  if (auto v = hal::validateDeviceConfig(*device); !v) {
    return fail(v.error().withContext(device_source));
  }
  if (auto r = app::checkCoupleSceneRate(*scene, device->rate_hz); !r) return fail(r.error());
  // the models: the manikin's from the scene, the exoskeleton's from the device
  auto human = sim::loadUrdfFile(
      scene->model.file,
      {.free_floating_root = scene->model.free_floating, .scale = scene->model.scale});
  if (!human) return fail(human.error().withContext(scene_source));
  auto exo_model =
      device->urdf == app::kShippedExoModel ? sim::loadExo4() : sim::loadUrdfFile(device->urdf);
  if (!exo_model) return fail(exo_model.error().withContext(device_source));
  const sim::Model& m = *human;
  auto dyn = sim::DynamicsModel::create(m, scene->dynamics);
  if (!dyn) return fail(dyn.error().withContext(scene_source));
  auto q = app::coupleStartConfiguration(*scene, m);
  if (!q) return fail(q.error());

  // the loop's clock: the real one, or (--virtual-time) a simulated one that
  // jumps to each release: deterministic, for tests on any build and load; a
  // recording puts a recorder on it, a replay serves the recorded readings
  coupling::VirtualClock virtual_clock;
  const coupling::LoopClock inner = o.virtual_time ? virtual_clock.clock() : coupling::LoopClock{};
  std::unique_ptr<coupling::Recorder> recorder;
  if (!o.record_path.empty()) {
    auto rec =
        coupling::Recorder::open(o.record_path, recordingHeader(o, device_yaml, scene_yaml).dump());
    if (!rec) return fail(rec.error());
    recorder = std::move(*rec);
  }
  std::unique_ptr<coupling::RecordingClock> recording_clock;
  if (recorder) recording_clock = std::make_unique<coupling::RecordingClock>(inner, *recorder);
  const coupling::LoopClock clock = replay            ? replay->clock()
                                    : recording_clock ? recording_clock->clock()
                                                      : inner;

  // the device: the recorded buses (replay), simulated drives, or SocketCAN
  std::vector<std::unique_ptr<coupling::RecordingTransport>> recorded;
  auto wrap = [&](std::size_t bus, hal::CanTransport& t) -> hal::CanTransport& {
    if (!recorder) return t;
    recorded.push_back(std::make_unique<coupling::RecordingTransport>(
        t, *recorder, static_cast<std::uint8_t>(bus)));
    return *recorded.back();
  };
  std::unique_ptr<hal::SimulatedExo> sim_exo;
  std::unique_ptr<hal::CanExo> can_exo;
  std::vector<std::unique_ptr<hal::SocketCanTransport>> sockets;
  hal::HapticDevice* dev = nullptr;
  auto loop_now = [clock] { return clock.now(); };
  if (replay || device->simulation.empty()) {
    std::vector<hal::BusTransport> buses;
    for (std::size_t b = 0; b < device->buses.size(); ++b) {
      const hal::DeviceBusConfig& bc = device->buses[b];
      hal::CanTransport* t = nullptr;
      if (replay) {
        t = &replay->transport(static_cast<std::uint8_t>(b));
      } else {
        hal::SocketCanConfig sc;
        sc.interface = bc.interface;
        auto sock = hal::SocketCanTransport::open(sc);
        if (!sock) return fail(sock.error().withContext("hc-couple: bus '" + bc.name + "'"));
        sockets.push_back(std::move(*sock));
        t = &wrap(b, *sockets.back());
      }
      buses.push_back({bc.name, t});
    }
    auto exo = hal::CanExo::create(*device, buses);
    if (!exo) return fail(exo.error().withContext(device_source));
    can_exo = std::make_unique<hal::CanExo>(std::move(*exo));
    if (auto b = can_exo->boot({}, loop_now); !b) return fail(b.error());
    dev = can_exo.get();
  } else {
    hal::SimulatedExoOptions so;
    // the drives' physics run on the inner clock (what the plant does is not an
    // input of the loop: its frames are); the master's side on the loop's clock
    so.now = [inner] { return inner.now(); };
    if (o.virtual_time)
      so.advance = [&virtual_clock](std::int64_t dt) { virtual_clock.advance(dt); };
    so.boot = false;
    so.transport = wrap;
    auto sx = hal::SimulatedExo::create(*device, so);
    if (!sx) return fail(sx.error().withContext(device_source));
    sim_exo = std::move(*sx);
    hal::SimulatedExo* sxp = sim_exo.get();
    const bool vt = o.virtual_time;
    auto pump = [sxp, &virtual_clock, inner, vt] {
      if (vt) virtual_clock.advance(100'000);
      sxp->poll(inner.now());
    };
    if (auto b = sim_exo->exo().boot(pump, loop_now); !b) return fail(b.error());
    dev = sim_exo.get();
  }
  if (const Status e = dev->requestEnable(clock.now()); !e.isOk()) {
    return fail(StatusCode::kUnavailable, std::string("hc-couple: enable: ") + e.what());
  }

  coupling::CouplingConfig lc;
  lc.rate_hz = device->rate_hz;
  lc.hand_point = scene->hand_point;
  lc.exo_hand_frame = device->hand_frame;
  lc.feedback_gain = *o.feedback_gain;
  lc.feedback =
      scene->feedback_wrench ? coupling::FeedbackMode::kWrench : coupling::FeedbackMode::kForce;
  lc.max_operator_speed_m_s = scene->max_operator_speed_m_s;
  lc.max_operator_rate_rad_s = scene->max_operator_rate_rad_s;
  lc.hard_limit_periods = o.hard_limit_periods;
  lc.max_consecutive_overruns = o.max_consecutive_overruns;
  lc.contact_budget_fraction = o.contact_budget_fraction;
  lc.clock = clock;
  lc.guides = scene->guides;
  lc.device_port = scene->device_port;
  // DDS: the bridge (its own non-RT thread) before the loop, its targets as the
  // loop's network source, its state published after each cycle
  const bool net_targets = o.targets != CoupleOptions::Targets::kExo;
  if (net_targets && !scene->targets) {
    return fail(StatusCode::kInvalidArgument,
                "--targets dds|both needs the scene's targets: section (the points "
                "that follow DDS targets and their limits; apps/hc_couple/SCENE.md): " +
                    scene_source + " has none");
  }
#ifdef HC_HAVE_DDS
  std::unique_ptr<dds::Bridge> bridge;
  std::unique_ptr<coupling::BridgeTargetSource> dds_source;
  if (o.dds || net_targets) {
    if (net_targets) {
      lc.network_targets.gate = *scene->targets;
      std::vector<coupling::TargetPointLimits>& pts = lc.network_targets.gate.points;
      if (o.targets == CoupleOptions::Targets::kBoth) {  // the hand stays with the exo
        std::erase_if(pts, [&](const auto& p) { return p.name == scene->hand_point; });
        if (pts.empty()) {
          return fail(StatusCode::kInvalidArgument,
                      "--targets both: the scene's targets: section lists only the "
                      "hand point '" +
                          scene->hand_point + "', which the exoskeleton drives");
        }
      } else {
        for (const auto& p : pts) {
          if (p.name == scene->hand_point) lc.network_targets.hand_from_network = true;
        }
      }
    }
    dds::BridgeConfig bc;
    bc.domain_id = o.dds_domain;
    bc.ns = o.dds_namespace;
    coupling::fillBridgeConfig(bc, m, *dev, net_targets ? &lc.network_targets.gate : nullptr);
    auto b = dds::Bridge::create(bc);
    if (!b) return fail(b.error().withContext("hc-couple --dds"));
    bridge = std::move(*b);
    if (net_targets) {
      dds_source = std::make_unique<coupling::BridgeTargetSource>(*bridge);
      lc.network_targets.source = dds_source.get();
    }
  }
#else
  if (o.dds || net_targets) {
    return fail(StatusCode::kUnavailable,
                "--dds / --targets dds|both: this build has no DDS (Cyclone DDS was "
                "not found at configure time)");
  }
#endif
  auto loop = coupling::CouplingLoop::create(m, *dyn, scene->controller, *q, *exo_model, *dev, lc);
  if (!loop) return fail(loop.error().withContext("hc-couple"));
  coupling::CouplingLoop& cl = **loop;
  const std::size_t joints = dev->jointCount();
#ifdef HC_HAVE_DDS
  std::unique_ptr<coupling::DdsStatePublisher> dds_pub;
  if (bridge) {
    auto p = coupling::DdsStatePublisher::create(*bridge, m, *dev);
    if (!p) return fail(p.error().withContext("hc-couple --dds"));
    dds_pub = std::move(*p);
  }
#endif

  // the real-time set-up of this thread (best effort unless asked)
  RtConfig rc;
  rc.policy = o.policy;
  rc.sched_priority = o.prio;
  if (o.cpu) rc.cpus = {*o.cpu};
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  rc.lock_memory = false;
  rc.tune_malloc = false;
#endif
  // what the program measures after each cycle, all sized here
  struct Metrics {
    const CoupleOptions* o = nullptr;
    const hal::HapticDevice* dev = nullptr;
    std::size_t joints = 0;
    std::unique_ptr<LatencyHistogram> tracking = std::make_unique<LatencyHistogram>();
    std::unique_ptr<LatencyHistogram> force = std::make_unique<LatencyHistogram>();
    std::unique_ptr<LatencyHistogram> penetration = std::make_unique<LatencyHistogram>();
    std::unique_ptr<LatencyHistogram> unrendered_f = std::make_unique<LatencyHistogram>();
    std::unique_ptr<LatencyHistogram> unrendered_t = std::make_unique<LatencyHistogram>();
    int contact_rows_max = 0;
    double travel = 0.0;
    bool origin_set = false;
    sim::Vec3 exo0 = sim::Vec3::Zero();
    struct Row {
      double t, target[3], hand[3], qe[kMaxDrives], f[3], device_port_j, observer_j;
    };
    std::vector<Row> trace;  // the --csv trace: one row every 10 ms, reserved here
    std::int64_t t_start = 0;
    std::uint64_t trace_every = 1;
    std::uint64_t safe_cycles = 0;
    // the guide on the hand: its engagement and what it holds on its set
    std::unique_ptr<LatencyHistogram> guide_hand = std::make_unique<LatencyHistogram>();
    std::unique_ptr<LatencyHistogram> guide_operator = std::make_unique<LatencyHistogram>();
    std::unique_ptr<LatencyHistogram> guide_force = std::make_unique<LatencyHistogram>();
    double guide_w_max = 0.0;
    std::uint64_t guide_engaged = 0;
    /// the DDS state publisher (RT-safe publish), if --dds
    void (*publish)(const coupling::CouplingLoop& l, void* user) noexcept = nullptr;
    void* publish_user = nullptr;
  } mx;
  mx.o = &o;
  mx.dev = dev;
  mx.joints = joints;
#ifdef HC_HAVE_DDS
  if (dds_pub) {
    mx.publish = [](const coupling::CouplingLoop& l, void* u) noexcept {
      (void)static_cast<coupling::DdsStatePublisher*>(u)->publish(l);
    };
    mx.publish_user = dds_pub.get();
  }
#endif
  if (!o.csv_path.empty()) mx.trace.reserve(static_cast<std::size_t>(o.duration_s * 100.0) + 2);
  mx.t_start = clock.now();
  mx.trace_every = static_cast<std::uint64_t>(std::max(1.0, o.rate_hz / 100.0));
  auto after = [](const CycleInfo& c, const coupling::CouplingLoop& l, void* u) noexcept {
    auto& x = *static_cast<Metrics*>(u);
    const coupling::CouplingState& s = l.state();
    if (x.publish) x.publish(l, x.publish_user);
    if (l.inSafeState()) ++x.safe_cycles;
    x.tracking->record(static_cast<std::int64_t>(s.tracking_error_m * 1e6));  // µm
    // what the operator is given: the hand spring's force, or with a guide on
    // the hand the blend towards the guide's spring (loop.hpp)
    x.force->record(static_cast<std::int64_t>(s.haptic_force_n.norm() * 1e3));    // mN
    x.penetration->record(static_cast<std::int64_t>(s.max_penetration_m * 1e9));  // nm
    if (!l.inSafeState()) {  // what the exo could not render of the wrench fed back
      x.unrendered_f->record(static_cast<std::int64_t>(s.unrendered_force_n * 1e3));    // mN
      x.unrendered_t->record(static_cast<std::int64_t>(s.unrendered_torque_nm * 1e3));  // mN·m
    }
    x.contact_rows_max = std::max(x.contact_rows_max, s.contact_rows);
    if (s.hand_guided && !l.inSafeState()) {
      x.guide_w_max = std::max(x.guide_w_max, s.guide_w);
      if (s.guide_w >= 1.0) {  // engaged: what it holds on its set
        const guides::GuideModel& gm = *l.guideModel();
        const std::size_t g = l.handGuide();
        const sim::Vec3 op = s.operator_target.pose.p;
        const double op_off = (op - guides::project(gm, g, s.operator_target.pose).p).norm();
        x.guide_hand->record(static_cast<std::int64_t>(s.guide_distance_m * 1e9));  // nm
        x.guide_operator->record(static_cast<std::int64_t>(op_off * 1e9));          // nm
        x.guide_force->record(
            static_cast<std::int64_t>(s.guide_operator_wrench.head<3>().norm() * 1e3));  // mN
        ++x.guide_engaged;
      }
    }
    if (!x.origin_set && s.operator_hand.p.norm() > 0.0) {
      x.exo0 = s.operator_hand.p;
      x.origin_set = true;
    }
    if (x.origin_set) x.travel = std::max(x.travel, (s.operator_hand.p - x.exo0).norm());
    if (!x.o->csv_path.empty() && c.index % x.trace_every == 0 &&
        x.trace.size() < x.trace.capacity()) {
      Metrics::Row row{};
      row.t = static_cast<double>(c.wake_ns - x.t_start) * 1e-9;
      const sim::Vec3 hand = s.hand_target.pose.p - l.controller().error[0].head<3>();
      for (int k = 0; k < 3; ++k) {
        row.target[k] = s.hand_target.pose.p[k];
        row.hand[k] = hand[k];
        row.f[k] = s.haptic_force_n[k];
      }
      for (std::size_t k = 0; k < x.joints; ++k) row.qe[k] = x.dev->joint(k).position_rad;
      row.device_port_j = s.device_port_j;
      row.observer_j = s.observer_j;
      x.trace.push_back(row);  // within the reserved capacity: no allocation
    }
  };
  coupling::RunConfig run;
  run.duration_s = o.duration_s;
  run.stop = o.stop;
  if (!o.virtual_time) run.rt = rc;
  run.after_cycle = after;
  run.after_cycle_user = &mx;
  CoupleResult res;
  // the status line: a non-RT thread reads the loop's snapshot once a second
  std::atomic<bool> status_done{false};
  std::thread status;
  if (!o.quiet && !o.virtual_time) {
    status = std::thread([&] {
      const bool tty = ::isatty(STDERR_FILENO) == 1;
      int ticks = 0;
      while (!status_done.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        if (++ticks % (tty ? 10 : 50) != 0) continue;  // 1 s on a terminal, 5 s in a log
        std::fputs((statusLine(cl.readStatus(), o.rate_hz) + (tty ? "\r" : "\n")).c_str(), stderr);
      }
      if (tty) std::fputs("\n", stderr);
    });
  }
  auto ran = cl.run(run);
  status_done.store(true);
  if (status.joinable()) status.join();
  if (!ran) return fail(ran.error());
  res.stopped_by_request = ran->stopped_by_request;
  for (const RtItem& it : ran->rt_items) {
    if (!it.applied) res.rt_notes.push_back(it.name + ": " + it.detail);
  }

  // ---- report (setup side) ----
  const ExecutorStats& xs = cl.executorStats();
  const DeadlineMonitorData& md = cl.monitor();
  const control::ControllerData& cd = cl.controller();
  const hal::CanExo& can = sim_exo ? sim_exo->exo() : *can_exo;
  res.cycles = ran->cycles;
  res.overruns = xs.overruns;
  res.missed = xs.missed_cycles;
  res.wake_us = pct(xs.wake_latency, 1e-3);
  res.cycle_us = pct(md.cycle_hist, 1e-3);
  res.read_us = pct(md.phase_hist[coupling::kPhaseRead], 1e-3);
  res.targets_us = pct(md.phase_hist[coupling::kPhaseTargets], 1e-3);
  res.world_us = pct(md.phase_hist[coupling::kPhaseWorld], 1e-3);
  res.haptic_us = pct(md.phase_hist[coupling::kPhaseHaptic], 1e-3);
  res.write_us = pct(md.phase_hist[coupling::kPhaseWrite], 1e-3);
  res.contact_us = pct(md.phase_hist[coupling::kPhaseContact], 1e-3);
  res.contact_budget_us =
      static_cast<double>(cl.monitorModel().phaseBudgetNs(coupling::kPhaseContact)) * 1e-3;
  res.contact_overruns = md.phase_overruns[coupling::kPhaseContact];
  res.contacts = cl.controllerModel().contactsEnabled();
  res.environment_objects = scene->controller.contacts.environment.size();
  res.contact_rows_max = mx.contact_rows_max;
  res.penetration_mm = pct(*mx.penetration, 1e-6);
  res.contact_rows_dropped = cd.contact_rows_dropped;
  res.plant_us = pct(cl.pollHistogram(), 1e-3);
  res.tracking_mm = pct(*mx.tracking, 1e-3);
  res.force_n = pct(*mx.force, 1e-3);
  res.hand_travel_mm = mx.travel * 1e3;
  // the observer, the operator's view: a guided point's port is its guide's
  // (loop.hpp); without guides the controller's external ports
  res.external_min_j = cl.state().observer_min_j;
  res.external_final_j = cl.state().observer_j;
  res.initial_storage_j = cd.ledger.initial_storage_j;
  res.dissipated_j = cd.ledger.dissipated_j;
  // the driver's own safe state, unless it is the shutdown's request
  res.exo_safe = dev->inSafeState() && dev->safeReason() != hal::SafeReason::kRequested;
  res.exo_safe_reason = res.exo_safe ? dev->describeSafeState() : "";
  res.loop_safe = ran->fault_at_end != coupling::LoopFault::kNone;  // before the shutdown
  res.loop_safe_reason = ran->fault_description;
  if (res.loop_safe) {  // a fault, not the shutdown's safe state
    for (const coupling::CycleRecord& c : cl.faultLog()) res.fault_log.push_back(c);
  }
  for (std::size_t b = 0; b < can.busCount(); ++b) {
    for (std::size_t i = 0; i < can.driver(b).driveCount(); ++i) {
      res.missed_pdos += can.driver(b).joint(i).missed_pdos;
    }
  }
  res.joints = joints;
  res.rate_hz = device->rate_hz;
  res.duration_s = o.duration_s;
  res.device = device->name;
  res.scene = scene->name;
  if (recorder) {
    if (auto c = recorder->close(); !c) return fail(c.error());
    res.recorded_records = recorder->pushed();
  }
  if (!o.candump_path.empty()) {
    // the bus traffic, from the recording just written or the one replayed
    std::unique_ptr<coupling::Replay> written;
    if (!replay) {
      auto w = coupling::Replay::load(o.record_path);
      if (!w) return fail(w.error());
      written = std::move(*w);
    }
    const coupling::Replay& rec = replay ? *replay : *written;
    std::vector<std::string> ifaces;
    for (const hal::DeviceBusConfig& b : device->buses) ifaces.push_back(b.interface);
    auto dump = coupling::writeCandumpLog(rec.all(), ifaces, o.candump_path);
    if (!dump) return fail(dump.error());
    res.candump_frames_received = dump->received;
    res.candump_frames_sent = dump->sent;
  }
  if (replay) {
    res.replayed = true;
    res.replay_exact = replay->exact();
    res.replay_divergences = replay->divergences();
    res.replay_records = replay->records();
    res.replay_consumed = replay->consumed();
    if (replay->divergences() > 0) {
      res.replay_first_divergence = app::strPrintf("record %zu: %s", replay->firstDivergence(),
                                                   replay->firstDivergenceWhat());
    }
  }
  res.monitor_safe_requests = cl.state().monitor_requests;
  res.refused_targets = cl.state().refused_targets;
  if (const coupling::TargetGate* g = cl.targetGate(); g != nullptr) {
    res.net_targets = true;
    for (std::size_t v = 0; v < coupling::kTargetVerdictCount; ++v) {
      res.net_verdicts.emplace_back(
          coupling::targetVerdictName(static_cast<coupling::TargetVerdict>(v)),
          g->total().by_verdict[v]);
    }
    res.net_timeouts = g->total().timeouts;
    res.net_setter_refused = cl.state().net_setter_refused;
  }
#ifdef HC_HAVE_DDS
  if (bridge) {
    const dds::BridgeStats bs = bridge->stats();
    res.dds = true;
    res.dds_published = bs.state_published;
    res.dds_dropped = bs.state_dropped;
    res.dds_targets_received = bs.targets_received;
  }
#endif
  res.safe_cycles = mx.safe_cycles;
  res.budget_us = static_cast<double>(cl.monitorModel().cycleBudgetNs()) * 1e-3;
  {
    const coupling::CouplingState& st = cl.state();
    const control::DevicePortConfig& pc = cl.devicePort().config();
    res.feedback = coupling::feedbackModeName(lc.feedback);
    res.unrendered_force_n = pct(*mx.unrendered_f, 1e-3);
    res.unrendered_torque_nm = pct(*mx.unrendered_t, 1e-3);
    res.gain_hidden_j = st.gain_hidden_j;
    res.device_port_controller = control::devicePassivityModeName(pc.controller);
    res.device_port_delay_cycles = pc.delay_cycles;
    res.device_port_final_j = st.device_port_j;
    res.device_port_min_j = st.device_port_min_j;
    res.device_port_bound_j = st.device_port_bound_j;
    res.device_port_tank_j = st.device_port_tank_j;
    res.device_port_dissipated_j = st.device_port_dissipated_j;
    res.device_port_active = st.device_port_active;
    res.device_port_saturated = st.device_port_saturated;
    res.device_port_below_speed = st.device_port_below_speed;
  }
  res.guides = scene->guides.size();
  res.guide_tanks_initial_j = cl.state().guide_tanks_initial_j;
  if (cl.state().hand_guided) {
    const guides::GuideModel& gm = *cl.guideModel();
    res.hand_guided = true;
    res.hand_guide = gm.config(cl.handGuide()).name;
    res.hand_guide_type = guides::guideTypeName(gm.config(cl.handGuide()).type);
    res.guide_w_final = cl.state().guide_w;
    res.guide_w_max = mx.guide_w_max;
    res.guide_engaged_cycles = mx.guide_engaged;
    res.guide_hand_off_mm = pct(*mx.guide_hand, 1e-6);
    res.guide_operator_off_mm = pct(*mx.guide_operator, 1e-6);
    res.guide_force_n = pct(*mx.guide_force, 1e-3);
  }
  if (!o.csv_path.empty()) {
    std::string csv = "t_s,target_x,target_y,target_z,hand_x,hand_y,hand_z";
    for (std::size_t k = 0; k < joints; ++k) csv += ",q" + std::to_string(k + 1);
    csv += ",f_x,f_y,f_z,device_port_j,observer_j\n";
    for (const Metrics::Row& r : mx.trace) {
      csv += app::strPrintf("%.4f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f", r.t, r.target[0], r.target[1],
                            r.target[2], r.hand[0], r.hand[1], r.hand[2]);
      for (std::size_t k = 0; k < joints; ++k) csv += app::strPrintf(",%.4f", r.qe[k]);
      csv += app::strPrintf(",%.3f,%.3f,%.3f,%.5f,%.5f\n", r.f[0], r.f[1], r.f[2], r.device_port_j,
                            r.observer_j);
    }
    if (auto w = app::writeFile(o.csv_path, csv); !w) return fail(w.error());
  }
  if (!o.json_path.empty()) {
    if (auto w = app::writeFile(o.json_path, toJson(o, res).dump(2) + "\n"); !w) {
      return fail(w.error());
    }
  }
  return res;
}

std::string statusLine(const coupling::LoopStatus& s, double rate_hz) {
  return app::strPrintf(
      "hc-couple: %.1f s, %llu cycles, overruns %llu, worst wake-up %.0f us, worst cycle %.0f us, "
      "tracking %.1f mm, force %.1f N, observer %.3f J (min %.3f J), contacts %d (deepest %.2f "
      "mm, worst %.2f mm), %s%s",
      static_cast<double>(s.cycles) / rate_hz, static_cast<unsigned long long>(s.cycles),
      static_cast<unsigned long long>(s.overruns), static_cast<double>(s.worst_wake_ns) * 1e-3,
      static_cast<double>(s.worst_cycle_ns) * 1e-3, s.tracking_error_m * 1e3, s.force_n,
      s.observer_j, s.observer_min_j, s.contact_rows, s.max_penetration_m * 1e3,
      s.worst_penetration_m * 1e3,
      s.fault == coupling::LoopFault::kNone ? "ok" : coupling::loopFaultName(s.fault),
      s.hand_guided ? app::strPrintf(", guide w %.2f, F_op %.1f N, hand off it %.1f mm", s.guide_w,
                                     s.guide_force_n, s.guide_distance_m * 1e3)
                          .c_str()
                    : "");
}

bool goalMet(const CoupleResult& r, std::string* why) {
  auto no = [&](const std::string& s) {
    if (why) *why = s;
    return false;
  };
  if (r.cycles == 0) return no("no cycle ran");
  if (r.replayed && !r.replay_exact) {
    return no("the replay diverged from the recording: " + r.replay_first_divergence + " (" +
              std::to_string(r.replay_divergences) + " divergences, " +
              std::to_string(r.replay_consumed) + " of " + std::to_string(r.replay_records) +
              " records used)");
  }
  if (r.stopped_by_request) return no("stopped by a signal before the end");
  if (r.loop_safe) return no("the loop went to its safe state: " + r.loop_safe_reason);
  if (r.exo_safe) return no("the exoskeleton went to its safe state: " + r.exo_safe_reason);
  if (r.refused_targets > 0) {
    return no(app::strPrintf("%llu operator targets were refused",
                             static_cast<unsigned long long>(r.refused_targets)));
  }
  if (r.monitor_safe_requests > 0) return no("the deadline monitor asked for the safe state");
  if (r.cycle_us.p99 > r.budget_us) {
    return no(app::strPrintf("p99 cycle %.1f us > budget %.1f us", r.cycle_us.p99, r.budget_us));
  }
  if (r.tracking_mm.p99 > 30.0) {
    return no(app::strPrintf("the manikin's hand lags: p99 %.1f mm", r.tracking_mm.p99));
  }
  // the observer is a rectangle-rule sum with v_d measured by the drives: allow
  // 0.1 % of the energy that flowed (at least 1 mJ) for the time discretisation
  const double tol = 1e-3 * std::max(1.0, std::abs(r.external_final_j) + r.dissipated_j);
  const double storage = r.initial_storage_j + r.guide_tanks_initial_j;  // the guides' tanks too
  if (r.external_min_j < -storage - tol) {
    return no(
        app::strPrintf("the controller gave back %.4f J through its ports", -r.external_min_j));
  }
  // the device port: with its passivity controller on, the observer never below
  // its bound (the criterion; no tolerance: the controller keeps a floor)
  const bool port_controlled = r.device_port_controller != "off";
  if (port_controlled && r.device_port_min_j < r.device_port_bound_j) {
    return no(app::strPrintf(
        "the device port's observer went below its bound with the %s controller on (min %.4f J, "
        "bound %.4f J)",
        r.device_port_controller.c_str(), r.device_port_min_j, r.device_port_bound_j));
  }
  if (why) {
    *why = app::strPrintf(
        "coupled: p99 cycle %.1f us of a %.0f us budget, hand tracking p99 %.1f mm, passive "
        "(observer min %.4f J, bound %.4f J)",
        r.cycle_us.p99, r.budget_us, r.tracking_mm.p99, r.external_min_j, -storage - tol);
    if (port_controlled) {
      *why += app::strPrintf(", passive at the device (%s: min %.4f J, bound %.4f J)",
                             r.device_port_controller.c_str(), r.device_port_min_j,
                             r.device_port_bound_j);
    }
  }
  return true;
}

nlohmann::json toJson(const CoupleOptions& o, const CoupleResult& r) {
  auto p = [](const Percentiles& x) {
    return nlohmann::json{{"p50", x.p50}, {"p99", x.p99}, {"max", x.max}};
  };
  std::string why;
  const bool ok = goalMet(r, &why);
  return {
      {"rate_hz", r.rate_hz},
      {"virtual_time", o.virtual_time},
      {"duration_s", r.duration_s},
      {"cycles", r.cycles},
      {"overruns", r.overruns},
      {"missed_cycles", r.missed},
      {"wake_latency_us", p(r.wake_us)},
      {"cycle_us", p(r.cycle_us)},
      {"phase_us",
       {{"read", p(r.read_us)},
        {"targets", p(r.targets_us)},
        {"world", p(r.world_us)},
        {"haptic", p(r.haptic_us)},
        {"write", p(r.write_us)},
        {"contact", p(r.contact_us)},
        {"plant", p(r.plant_us)}}},
      {"contacts",
       {{"enabled", r.contacts},
        {"environment_objects", r.environment_objects},
        {"phase_budget_us", r.contact_budget_us},
        {"phase_overruns", r.contact_overruns},
        {"rows_max", r.contact_rows_max},
        {"rows_dropped", r.contact_rows_dropped},
        {"penetration_mm", p(r.penetration_mm)}}},
      {"cycle_budget_us", r.budget_us},
      {"tracking_mm", p(r.tracking_mm)},
      {"feedback_force_n", p(r.force_n)},
      {"operator_hand_travel_mm", r.hand_travel_mm},
      {"energy_j",
       {{"observer_min", r.external_min_j},
        {"final", r.external_final_j},
        {"initial_storage", r.initial_storage_j},
        {"guide_tanks_initial", r.guide_tanks_initial_j},
        {"dissipated", r.dissipated_j}}},
      {"feedback",
       {{"mode", r.feedback},
        {"unrendered_force_n", p(r.unrendered_force_n)},
        {"unrendered_torque_nm", p(r.unrendered_torque_nm)},
        {"gain_hidden_j", r.gain_hidden_j}}},
      {"device_port",
       {{"controller", r.device_port_controller},
        {"delay_cycles", r.device_port_delay_cycles},
        {"energy_final_j", r.device_port_final_j},
        {"energy_min_j", r.device_port_min_j},
        {"bound_j", r.device_port_bound_j},
        {"tank_j", r.device_port_tank_j},
        {"dissipated_j", r.device_port_dissipated_j},
        {"active", r.device_port_active},
        {"saturated", r.device_port_saturated},
        {"below_speed", r.device_port_below_speed}}},
      {"guides",
       {{"count", r.guides},
        {"hand_guided", r.hand_guided},
        {"hand_guide", r.hand_guide},
        {"hand_guide_type", r.hand_guide_type},
        {"w_final", r.guide_w_final},
        {"w_max", r.guide_w_max},
        {"engaged_cycles", r.guide_engaged_cycles},
        {"hand_off_guide_mm", p(r.guide_hand_off_mm)},
        {"operator_off_guide_mm", p(r.guide_operator_off_mm)},
        {"guide_force_n", p(r.guide_force_n)}}},
      {"exo_safe_state", r.exo_safe},
      {"exo_safe_reason", r.exo_safe_reason},
      {"loop_safe_state", r.loop_safe},
      {"loop_safe_reason", r.loop_safe_reason},
      {"safe_cycles", r.safe_cycles},
      {"refused_targets", r.refused_targets},
      {"network_targets",
       [&r] {
         nlohmann::json j = nlohmann::json::object();
         if (!r.net_targets) return j;
         for (const auto& [name, n] : r.net_verdicts) j[name] = n;
         j["timeouts"] = r.net_timeouts;
         j["controller_refused"] = r.net_setter_refused;
         return j;
       }()},
      {"dds",
       {{"published", r.dds_published},
        {"dropped", r.dds_dropped},
        {"targets_received", r.dds_targets_received}}},
      {"fault_log", app::faultLogJson(r.fault_log, r.joints, true)},
      {"device", r.device},
      {"scene", r.scene},
      {"joints", r.joints},
      {"recorded_records", r.recorded_records},
      {"candump",
       {{"frames_received", r.candump_frames_received}, {"frames_sent", r.candump_frames_sent}}},
      {"replay",
       {{"replayed", r.replayed},
        {"exact", r.replay_exact},
        {"divergences", r.replay_divergences},
        {"records", r.replay_records},
        {"consumed", r.replay_consumed},
        {"first_divergence", r.replay_first_divergence}}},
      {"missed_pdos", r.missed_pdos},
      {"rt_not_applied", r.rt_notes},
      {"goal_met", ok},
      {"verdict", why}};
}

std::string report(const CoupleOptions& /*o*/, const CoupleResult& r) {
  std::string s;
  s += app::strPrintf(
      "haptic coupling loop (%s, %s): %.0f Hz for %.1f s, %llu cycles, %llu overruns, %llu "
      "missed\n",
      r.device.c_str(), r.scene.c_str(), r.rate_hz, r.duration_s,
      static_cast<unsigned long long>(r.cycles), static_cast<unsigned long long>(r.overruns),
      static_cast<unsigned long long>(r.missed));
  for (const std::string& n : r.rt_notes) s += "  (not applied) " + n + "\n";
  s += app::strPrintf("%-22s %9s %9s %9s\n", "[us]", "p50", "p99", "max");
  auto row = [&](const char* name, const Percentiles& p) {
    s += app::strPrintf("%-22s %9.1f %9.1f %9.1f\n", name, p.p50, p.p99, p.max);
  };
  row("wake-up latency", r.wake_us);
  row("cycle (all phases)", r.cycle_us);
  row("  read (exo driver)", r.read_us);
  row("  targets (exo FK)", r.targets_us);
  row("  world (manikin)", r.world_us);
  if (r.contacts) row("  contact (in world)", r.contact_us);
  row("  haptic port", r.haptic_us);
  row("  write (exo driver)", r.write_us);
  row("plant (sim drives)", r.plant_us);
  s += app::strPrintf(
      "hand tracking [mm]     %9.2f %9.2f %9.2f   (operator's hand travelled %.0f mm)\n",
      r.tracking_mm.p50, r.tracking_mm.p99, r.tracking_mm.max, r.hand_travel_mm);
  s += app::strPrintf("force fed back [N]     %9.2f %9.2f %9.2f\n", r.force_n.p50, r.force_n.p99,
                      r.force_n.max);
  if (r.contacts) {
    s += app::strPrintf(
        "penetration [mm]       %9.3f %9.3f %9.3f   (deepest contact of each step)\n",
        r.penetration_mm.p50, r.penetration_mm.p99, r.penetration_mm.max);
    s += app::strPrintf(
        "contacts: %zu environment objects, at most %d rows in a step, %llu dropped; contact "
        "phase budget %.1f us, %llu overruns\n",
        r.environment_objects, r.contact_rows_max,
        static_cast<unsigned long long>(r.contact_rows_dropped), r.contact_budget_us,
        static_cast<unsigned long long>(r.contact_overruns));
  }
  if (r.hand_guided) {
    s +=
        app::strPrintf("guide on the hand: %s (%s), w final %.3f (max %.3f), engaged %llu cycles\n",
                       r.hand_guide.c_str(), r.hand_guide_type.c_str(), r.guide_w_final,
                       r.guide_w_max, static_cast<unsigned long long>(r.guide_engaged_cycles));
    row("  hand off it [mm]", r.guide_hand_off_mm);
    row("  operator off it [mm]", r.guide_operator_off_mm);
    row("  |F_op| [N]", r.guide_force_n);
  }
  if (r.guides > 0) {  // a guided point's port is its guide's (loop.hpp)
    s += app::strPrintf(
        "energy through the operator's ports: min %.4f J, final %.4f J (S(0) = %.4f J, guide "
        "tanks %.4f J)\n",
        r.external_min_j, r.external_final_j, r.initial_storage_j, r.guide_tanks_initial_j);
  } else {
    s += app::strPrintf(
        "energy through the control points: min %.4f J, final %.4f J (S(0) = %.4f J)\n",
        r.external_min_j, r.external_final_j, r.initial_storage_j);
  }
  s += app::strPrintf(
      "feedback: %s; what the exo cannot render (|W_n|): force p99 %.2f N (max %.2f), torque "
      "p99 %.3f N·m (max %.3f); the gain's share of the operator's energy %.4f J\n",
      r.feedback.c_str(), r.unrendered_force_n.p99, r.unrendered_force_n.max,
      r.unrendered_torque_nm.p99, r.unrendered_torque_nm.max, r.gain_hidden_j);
  s += app::strPrintf(
      "device port (%s, delay %u): min %.4f J (bound %.4f J), final %.4f J, dissipated %.4f J; "
      "damper active %llu, saturated %llu, below speed %llu\n",
      r.device_port_controller.c_str(), r.device_port_delay_cycles, r.device_port_min_j,
      r.device_port_bound_j, r.device_port_final_j, r.device_port_dissipated_j,
      static_cast<unsigned long long>(r.device_port_active),
      static_cast<unsigned long long>(r.device_port_saturated),
      static_cast<unsigned long long>(r.device_port_below_speed));
  s += app::strPrintf(
      "exoskeleton: %s, missed PDOs %llu\n",
      r.loop_safe ? ("SAFE STATE: " + r.loop_safe_reason).c_str() : "enabled throughout",
      static_cast<unsigned long long>(r.missed_pdos));
  if (r.dds) {
    s += app::strPrintf("dds: state published %llu, dropped %llu; targets received %llu\n",
                        static_cast<unsigned long long>(r.dds_published),
                        static_cast<unsigned long long>(r.dds_dropped),
                        static_cast<unsigned long long>(r.dds_targets_received));
  }
  if (r.net_targets) {
    s += "network targets:";
    for (const auto& [name, n] : r.net_verdicts) {
      s += app::strPrintf(" %s %llu", name.c_str(), static_cast<unsigned long long>(n));
    }
    s += app::strPrintf(", timeouts %llu, refused by the controller %llu\n",
                        static_cast<unsigned long long>(r.net_timeouts),
                        static_cast<unsigned long long>(r.net_setter_refused));
  }
  if (r.replayed) {
    s += app::strPrintf("replay: %s: %zu of %zu records, %llu divergences\n",
                        r.replay_exact ? "bit for bit" : "DIVERGED", r.replay_consumed,
                        r.replay_records, static_cast<unsigned long long>(r.replay_divergences));
  }
  if (r.recorded_records > 0) {
    s += app::strPrintf("recorded: %llu records\n",
                        static_cast<unsigned long long>(r.recorded_records));
  }
  s += app::faultLogText(r.fault_log, r.joints);
  std::string why;
  const bool ok = goalMet(r, &why);
  s += std::string("verdict: ") + (ok ? "GOAL MET: " : "GOAL NOT MET: ") + why + "\n";
  return s;
}

std::string usageText() {
  return "usage: hc-couple [options]\n"
         "  The haptic coupling loop: a manikin (the scene) coupled to a haptic device (the\n"
         "  device file): simulated drives, or CiA 402 drives on SocketCAN (see couple.hpp).\n"
         "  --device FILE         the device file (apps/DEVICES.md; default: the shipped\n"
         "                        sim-exo4, 4 simulated drives with a scripted operator)\n"
         "  --scene FILE          the coupling scene (apps/hc_couple/SCENE.md; default: the\n"
         "                        shipped couple.yaml, the humanoid's right hand follows;\n"
         "                        scenes/couple-table.yaml puts a table under that hand).\n"
         "                        A scene's environment: section gives the manikin contacts:\n"
         "                        the report then shows the contact phase (its own deadline-\n"
         "                        monitor budget), the contact rows and the deepest penetration\n"
         "  --duration-s S        run time [s] (default 10)\n"
         "  --rate-hz R           loop rate [Hz], 100..4000 (default: the device file's)\n"
         "  --record FILE         record every input of the loop (clock readings, frames\n"
         "                        received, bus states) and its frames sent\n"
         "  --replay FILE         replay a recording without any device: the same code on the\n"
         "                        recorded inputs must send every frame bit for bit the same\n"
         "  --candump FILE        with --record or --replay: the recording's bus traffic as a\n"
         "                        candump -l log (frames received and sent, per interface)\n"
         "  --hard-limit-periods N  deadline monitor: one cycle longer than N periods stops\n"
         "                        the loop (safe state), 1..100 (default 3)\n"
         "  --max-overruns N      deadline monitor: N overruns in a row stop the loop,\n"
         "                        1..1000 (default 5)\n"
         "  --contact-budget F    deadline monitor: the contact phase's budget as a share of\n"
         "                        the period, taken out of the world phase's, (0, 0.2]\n"
         "                        (default 0.1: 100 us at 1 kHz)\n"
         "  --prio P              SCHED_FIFO priority 1..99 (default: none)\n"
         "  --cpu N               pin the loop to CPU N\n"
         "  --feedback-gain G     share of the hand force fed back to the operator, 0..1\n"
         "                        (default: the scene's)\n"
         "  --operator-amplitude A  scale of the scripted operator motion, 0..2 (default 1)\n"
         "  --gravity             the manikin's weight on\n"
         "  --enforce-rt          fail if the real-time set-up cannot be applied\n"
         "  --virtual-time        a simulated clock that jumps to each release: no sleeping, no\n"
         "                        timing figures, the same coupling on any machine (tests)\n"
         "  --quiet               no status line on stderr (one a second on a terminal, every\n"
         "                        5 s otherwise)\n"
         "  --json FILE           the figures as JSON\n"
         "  --csv FILE            a trace every 10 ms: target, manikin hand, exo joints, force\n"
         "  --dds                 publish state and telemetry over DDS (ROS 2 types and topics:\n"
         "                        rt/<ns>/manikin/joint_states, exo/joint_states,\n"
         "                        feedback/wrench, telemetry; targets in on\n"
         "                        rt/<ns>/targets/<point>); a build without Cyclone DDS refuses\n"
         "  --dds-domain N        DDS domain 0..232 (default: ROS_DOMAIN_ID if set, else 0)\n"
         "  --dds-namespace NS    topic namespace (default hc)\n"
         "  --targets exo|dds|both  who drives the scene's targets: points (default exo): dds:\n"
         "                        DDS PoseStamped (the hand too if listed), both: the hand\n"
         "                        from the exo, the other listed points from DDS; needs the\n"
         "                        scene's targets: section; implies --dds. Stamps: CLOCK_REALTIME\n"
         "                        (ROS time), checked against this host's CLOCK_REALTIME\n"
         "SIGINT/SIGTERM stop the loop cleanly: the drives are commanded to quick stop and\n"
         "disable voltage before the program reports and exits.\n"
         "exit status: 0 goal met, 1 not met or failed, 2 bad command line\n";
}

Expected<CoupleOptions> parseCommandLine(const std::vector<std::string>& args, bool* help) {
  CoupleOptions o;
  *help = false;
  app::ArgReader rd(args);
  auto real = [](std::string_view opt, const std::string& v, double lo,
                 double hi) -> Expected<double> {
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (v.empty() || end != v.c_str() + v.size() || !std::isfinite(x)) {
      return fail(app::usageError(std::string(opt) + ": '" + v + "' is not a number"));
    }
    if (x < lo || x > hi) {
      return fail(app::usageError(app::strPrintf("%s: %s is outside [%g, %g]",
                                                 std::string(opt).c_str(), v.c_str(), lo, hi)));
    }
    return x;
  };
  bool domain_given = false;
  while (!rd.done()) {
    const app::Arg a = rd.next();
    if (!a.isOption()) return fail(app::usageError("unexpected argument '" + a.text + "'"));
    if (a.name == "--help" || a.name == "-h") {
      *help = true;
      return o;
    }
    if (a.name == "--gravity" || a.name == "--enforce-rt" || a.name == "--virtual-time" ||
        a.name == "--quiet" || a.name == "--dds") {
      if (auto f = rd.flag(a); !f) return fail(f.error());
      if (a.name == "--dds") {
        o.dds = true;
      } else if (a.name == "--gravity") {
        o.gravity = true;
      } else if (a.name == "--quiet") {
        o.quiet = true;
      } else if (a.name == "--virtual-time") {
        o.virtual_time = true;
      } else {
        o.policy = RtPolicy::kEnforce;
      }
      continue;
    }
    auto v = rd.value(a);
    if (!v) return fail(v.error());
    Expected<double> x = 0.0;
    if (a.name == "--duration-s") {
      x = real(a.name, *v, 0.01, 3600);
      if (x) o.duration_s = *x;
    } else if (a.name == "--rate-hz") {
      x = real(a.name, *v, 100, 4000);
      if (x) o.rate_hz = *x;
    } else if (a.name == "--feedback-gain") {
      x = real(a.name, *v, 0, 1);
      if (x) o.feedback_gain = *x;
    } else if (a.name == "--operator-amplitude") {
      x = real(a.name, *v, 0, 2);
      if (x) o.operator_amplitude = *x;
    } else if (a.name == "--prio") {
      auto n = app::parseInteger(a.name, *v, 1, 99);
      if (!n) return fail(n.error());
      o.prio = static_cast<int>(*n);
    } else if (a.name == "--cpu") {
      auto n = app::parseInteger(a.name, *v, 0, 1023);
      if (!n) return fail(n.error());
      o.cpu = static_cast<int>(*n);
    } else if (a.name == "--device") {
      o.device_path = *v;
    } else if (a.name == "--scene") {
      o.scene_path = *v;
    } else if (a.name == "--record") {
      o.record_path = *v;
    } else if (a.name == "--replay") {
      o.replay_path = *v;
    } else if (a.name == "--candump") {
      o.candump_path = *v;
    } else if (a.name == "--hard-limit-periods") {
      x = real(a.name, *v, 1, 100);
      if (x) o.hard_limit_periods = *x;
    } else if (a.name == "--contact-budget") {
      x = real(a.name, *v, 1e-6, 0.2);
      if (x) o.contact_budget_fraction = *x;
    } else if (a.name == "--max-overruns") {
      auto n = app::parseInteger(a.name, *v, 1, 1000);
      if (!n) return fail(n.error());
      o.max_consecutive_overruns = static_cast<std::uint32_t>(*n);
    } else if (a.name == "--json") {
      o.json_path = *v;
    } else if (a.name == "--csv") {
      o.csv_path = *v;
    } else if (a.name == "--dds-domain") {
      x = real(a.name, *v, 0, 232);
      if (x) {
        if (*x != std::floor(*x)) return fail(app::usageError("--dds-domain: not an integer"));
        o.dds_domain = static_cast<std::uint32_t>(*x);
        domain_given = true;
        o.dds = true;
      }
    } else if (a.name == "--dds-namespace") {
      o.dds_namespace = *v;
      o.dds = true;
    } else if (a.name == "--targets") {
      if (*v == "exo") {
        o.targets = CoupleOptions::Targets::kExo;
      } else if (*v == "dds") {
        o.targets = CoupleOptions::Targets::kDds;
      } else if (*v == "both") {
        o.targets = CoupleOptions::Targets::kBoth;
      } else {
        return fail(app::usageError("--targets: '" + *v + "' is not one of exo, dds, both"));
      }
    } else {
      return fail(app::usageError("unknown option '" + a.name + "'"));
    }
    if (!x) return fail(x.error());
  }
  if (!o.replay_path.empty() &&
      (!o.record_path.empty() || !o.device_path.empty() || !o.scene_path.empty())) {
    return fail(app::usageError(
        "--replay takes the device, the scene and the options from the recording: it cannot "
        "be combined with --record, --device or --scene"));
  }
  if (o.targets != CoupleOptions::Targets::kExo) o.dds = true;
  if (!domain_given) {  // ROS 2's convention
    if (const char* env = std::getenv("ROS_DOMAIN_ID"); env != nullptr && *env != '\0') {
      char* end = nullptr;
      const long d = std::strtol(env, &end, 10);
      if (*end != '\0' || d < 0 || d > 232) {
        return fail(
            app::usageError(std::string("ROS_DOMAIN_ID: '") + env + "' is not a domain id 0..232"));
      }
      o.dds_domain = static_cast<std::uint32_t>(d);
    }
  }
  if (o.targets != CoupleOptions::Targets::kExo &&
      (!o.record_path.empty() || !o.replay_path.empty())) {
    return fail(app::usageError(
        "--targets dds|both: the DDS targets are not part of a recording: not with --record or "
        "--replay"));
  }
  if (!o.candump_path.empty() && o.record_path.empty() && o.replay_path.empty()) {
    return fail(
        app::usageError("--candump writes the bus traffic of a recording: it needs --record FILE "
                        "or --replay FILE"));
  }
  return o;
}

}  // namespace hc::couple
