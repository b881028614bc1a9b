#include "scenarios.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <string>

#include "drill_motion.hpp"
#include "hc/contact/collision_world.hpp"
#include "hc/guides/guides.hpp"

#include "hc/app/text.hpp"
#include "hc/control/infeasibility.hpp"
#include "hc/control/passivity.hpp"
#include "hc/rt/clock.hpp"
#include "hc/rt/histogram.hpp"
#include "hc/sim/models.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::scenario {

using control::ControllerConfig;
using control::ControllerData;
using control::ControllerModel;
using control::Target;
using sim::ConfigVector;
using sim::Model;
using sim::Vec3;
using sim::Vec6;

namespace {

constexpr double kSampleEvery_s = 0.01;  // the series' sampling period [s]

struct Rig {
  Model model;
  sim::DynamicsModel dyn;
  ControllerModel cm;
  std::unique_ptr<ControllerData> cd;
  ConfigVector q;
  // the scene's guides (none: null), between the targets and the controller
  std::unique_ptr<guides::GuideModel> gm;
  std::unique_ptr<guides::GuideData> gd;
};

// The guides on the rig's controller: its point names, K and B_c (guides.hpp:
// without B_c the loop is unstable), its dt. Setup only.
Expected<void> attachGuides(Rig& r, const std::vector<guides::GuideConfig>& configs,
                            const std::string& source) {
  auto m = guides::GuideModel::createFor(configs, r.cm);
  if (!m) return fail(m.error().withContext(source + ": guides"));
  r.gm = std::make_unique<guides::GuideModel>(std::move(*m));
  r.gd = std::make_unique<guides::GuideData>(*r.gm);
  return {};
}

Expected<Model> loadModel(const std::string& file, double scale, bool free_floating) {
  sim::UrdfOptions o;
  o.scale = scale;
  o.free_floating_root = free_floating;
  return sim::loadUrdfFile(file, o);
}

Expected<std::unique_ptr<Rig>> makeRig(Model model, const sim::DynamicsConfig& dc,
                                       const ControllerConfig& cc, const std::string& source) {
  auto dyn = sim::DynamicsModel::create(model, dc);
  if (!dyn) return fail(dyn.error().withContext(source + ": dynamics"));
  auto cm = ControllerModel::create(model, cc);
  if (!cm) return fail(cm.error().withContext(source));
  auto rig = std::make_unique<Rig>(Rig{std::move(model), std::move(*dyn), std::move(*cm), nullptr,
                                       ConfigVector(), nullptr, nullptr});
  rig->cd = std::make_unique<ControllerData>(rig->model, rig->dyn, rig->cm);
  rig->q = rig->model.neutral();
  return rig;
}

double limitViolation(const Model& m, const ConfigVector& q, control::ConstraintRows& rows) {
  rows.clear(m.nv);
  control::addJointLimitRows(m, q, 0.0, rows);
  double worst = 0.0;
  for (int r = 0; r < rows.rows; ++r) worst = std::max(worst, -rows.gap[r]);
  return worst;
}

StepTimes stepTimes(const LatencyHistogram& h) {
  StepTimes s;
  s.p50_us = static_cast<double>(h.percentileNs(0.50)) * 1e-3;
  s.p99_us = static_cast<double>(h.percentileNs(0.99)) * 1e-3;
  s.max_us = static_cast<double>(h.maxNs()) * 1e-3;
  s.steps = h.count();
  return s;
}

// The loop every scene-driven scenario shares: targets from `target_at(i, t)`
// (nullopt: no target yet), one controllerStep per dt, timed, the infeasibility
// monitor after it, `observe(k, t)` after each step (outside the timing), a
// sample of the series every 10 ms.
template <class TargetAt, class Observe>
Expected<RunResult> runLoop(Rig& rig, const control::InfeasibilityConfig& icfg,
                            const std::string& scene_name, double duration_s,
                            const std::string& duration_what, const std::string& dt_what,
                            TargetAt&& target_at, Observe&& observe) {
  if (auto v = control::validateInfeasibilityConfig(icfg); !v) return fail(v.error());
  auto step_count = runSteps(duration_s, rig.cm.dt(), duration_what, dt_what);
  if (!step_count) return fail(step_count.error());
  const std::int64_t steps = *step_count;
  const ControllerModel& cm = rig.cm;
  ControllerData& cd = *rig.cd;
  const std::size_t n = cm.pointCount();
  RunResult res;
  res.scene = scene_name;
  res.duration_s = duration_s;
  res.position_tolerance_m = icfg.position_tolerance_m;
  res.rotation_tolerance_rad = icfg.rotation_tolerance_rad;
  res.points.resize(n);
  res.series.columns = {"t_s"};
  for (std::size_t i = 0; i < n; ++i) {
    res.points[i].name = cm.name(i);
    res.series.columns.push_back(cm.name(i) + ".pos_err_m");
    res.series.columns.push_back(cm.name(i) + ".rot_err_rad");
    res.series.columns.push_back(cm.name(i) + ".flag");  // 0, 1 infeasible, 2 displaced
  }
  auto inf = std::make_unique<control::InfeasibilityData>();
  auto hist = std::make_unique<LatencyHistogram>();
  control::ConstraintRows rows;
  const double dt = cm.dt();
  const auto sample_every = std::max<std::int64_t>(1, std::llround(kSampleEvery_s / dt));
  // with guides: every point's operator target (held at its start pose until the
  // scene gives one), the guides' step, then the targets they produce
  std::vector<Target> op(n), cp(n);
  std::vector<Vec6> wrench(n, Vec6::Zero());
  std::vector<bool> has(n, false), guided(n, false);
  if (rig.gm) {
    sim::Data d0(rig.model);
    sim::forwardKinematics(rig.model, d0, rig.q);
    for (std::size_t i = 0; i < n; ++i)
      op[i].pose = sim::framePlacement(rig.model, d0, cm.frame(i));
    for (std::size_t g = 0; g < rig.gm->size(); ++g) guided[rig.gm->pointIndex(g)] = true;
    if (const Status s = guides::initialize(*rig.gm, *rig.gd, op); !s.isOk()) {
      return fail(StatusCode::kInternal,
                  scene_name + ": the guides refused the start targets: " + std::string(s.what()));
    }
  }
  for (std::int64_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    for (std::size_t i = 0; i < n; ++i) {
      if (std::optional<Target> tg = target_at(i, t)) {
        op[i] = *tg;
        has[i] = true;
      }
    }
    if (rig.gm) {
      for (std::size_t i = 0; i < n; ++i)
        wrench[i] = cd.has_target[i] ? cd.wrench[i] : Vec6::Zero();
      if (const Status s = guides::step(*rig.gm, *rig.gd, t, op, wrench, cp); !s.isOk()) {
        return fail(StatusCode::kInternal, scene_name +
                                               app::strPrintf(": the guides' step at t = "
                                                              "%g s: ",
                                                              t) +
                                               std::string(s.what()));
      }
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (!has[i] && !guided[i]) continue;
      // refusals are counted in cd (and fail the verdicts); the first is named
      const Status st = control::setTarget(cm, cd, i, rig.gm ? cp[i] : op[i], k);
      if (!st.isOk() && res.first_refusal.empty()) {
        res.first_refusal = app::strPrintf("%s at t = %.4g s: %s", cm.name(i).c_str(), t,
                                           std::string(st.what()).c_str());
      }
    }
    const std::int64_t t0 = monotonicNs();
    const Status s = control::controllerStep(rig.model, rig.dyn, cm, cd, rig.q, k);
    hist->record(monotonicNs() - t0);
    observe(k, t);
    if (!s.isOk()) {
      // the loader range-checks what feeds this step; if it still fails, say where to look
      return fail(StatusCode::kInternal,
                  scene_name + ": controller step " + std::to_string(k) +
                      app::strPrintf(" (t = %g s)", t) + " failed: " + std::string(s.what()) +
                      " (its inputs: the control points' stiffness and damping, dynamics, "
                      "controller.dt, the targets)");
    }
    const auto now_ns = static_cast<std::int64_t>(std::llround((t + dt) * 1e9));
    const std::array<bool, kMaxControlPoints> was_inf = inf->infeasible;
    const std::array<bool, kMaxControlPoints> was_dis = inf->displaced;
    const std::array<std::int16_t, kMaxControlPoints> was_by = inf->displaced_by;
    control::updateInfeasibility(icfg, cm, cd, *inf, now_ns);
    for (std::size_t i = 0; i < n; ++i) {
      const bool was = was_inf[i] || was_dis[i];
      const bool changed = inf->infeasible[i] != was_inf[i] || inf->displaced[i] != was_dis[i] ||
                           (inf->displaced[i] && inf->displaced_by[i] != was_by[i]);
      if (!changed) continue;
      if (was && !res.points[i].flags.empty()) res.points[i].flags.back().cleared_s = t + dt;
      if (inf->flagged(i)) {
        FlagEvent f;
        f.since_s = static_cast<double>(inf->since_ns[i]) * 1e-9;
        f.raised_s = t + dt;
        f.reason = control::infeasibleReasonName(inf->reason[i]);
        f.displaced = inf->displaced[i];
        if (f.displaced && inf->displaced_by[i] != control::kNoPoint) {
          f.by = cm.name(static_cast<std::size_t>(inf->displaced_by[i]));
        }
        res.points[i].flags.push_back(std::move(f));
      }
    }
    res.max_limit_violation_rad =
        std::max(res.max_limit_violation_rad, limitViolation(rig.model, rig.q, rows));
    if (k % sample_every == 0 || k == steps - 1) {
      std::vector<double> row{t};
      for (std::size_t i = 0; i < n; ++i) {
        row.push_back(cd.has_target[i] ? cd.error[i].head<3>().norm() : 0.0);
        row.push_back(cd.has_target[i] ? cd.error[i].tail<3>().norm() : 0.0);
        row.push_back(inf->infeasible[i] ? 1.0 : inf->displaced[i] ? 2.0 : 0.0);
      }
      res.series.rows.push_back(std::move(row));
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    res.points[i].pos_err_m = cd.error[i].head<3>().norm();
    res.points[i].rot_err_rad = cd.error[i].tail<3>().norm();
    res.points[i].feasible = !inf->flagged(i);
    res.points[i].displaced = inf->displaced[i];
    if (inf->displaced[i] && inf->displaced_by[i] != control::kNoPoint) {
      res.points[i].displaced_by = cm.name(static_cast<std::size_t>(inf->displaced_by[i]));
    }
    const Vec3 p = sim::framePlacement(rig.model, cd.kin, cm.frame(i)).p;
    res.points[i].position_m = {p.x(), p.y(), p.z()};
  }
  res.step = stepTimes(*hist);
  res.lcp_iteration_caps = cd.lcp_iteration_caps;
  res.refused_targets = cd.refused_targets;
  res.controller_fault_bits = cd.faults.bits();
  for (std::size_t b = 0; b < control::kControllerFaultCount; ++b) {
    if (!cd.faults.isSet(b)) continue;
    if (!res.controller_faults.empty()) res.controller_faults += ", ";
    res.controller_faults +=
        app::strPrintf("%s x%llu (first at step %lld)", control::controllerFaultName(b),
                       static_cast<unsigned long long>(cd.faults.count(b)),
                       static_cast<long long>(cd.faults.firstNs(b)));  // stamped with k
  }
  return res;
}

template <class TargetAt>
Expected<RunResult> runLoop(Rig& rig, const control::InfeasibilityConfig& icfg,
                            const std::string& scene_name, double duration_s,
                            const std::string& duration_what, const std::string& dt_what,
                            TargetAt&& target_at) {
  return runLoop(rig, icfg, scene_name, duration_s, duration_what, dt_what,
                 std::forward<TargetAt>(target_at), [](std::int64_t, double) {});
}

}  // namespace

namespace {

// Where the run's duration comes from, and the step, for runSteps' messages.
std::string durationWhat(const Scene& scene, double duration_s) {
  return duration_s > 0.0 ? std::string("--duration") : scene.source + ": duration";
}
const char* const kDtWhat = "controller.dt";

}  // namespace

namespace {

// A scene's rig at its initial configuration, and the frames' poses there (what
// relative targets are relative to).
struct PreparedScene {
  std::unique_ptr<Rig> rig;
  std::vector<sim::Se3> initial;
};

Expected<PreparedScene> prepareScene(const Scene& scene) {
  auto model = loadModel(scene.model_file, scene.model_scale, scene.free_floating);
  if (!model) return fail(model.error().withContext(scene.source + ": model.file"));
  auto q0 = initialConfiguration(scene, *model);
  if (!q0) return fail(q0.error());
  auto rig = makeRig(std::move(*model), scene.dynamics, scene.controller, scene.source);
  if (!rig) return fail(rig.error());
  if (!scene.guides.empty()) {
    if (auto g = attachGuides(**rig, scene.guides, scene.source); !g) return fail(g.error());
  }
  PreparedScene p{std::move(*rig), {}};
  Rig& r = *p.rig;
  r.q = *q0;
  sim::forwardKinematics(r.model, r.cd->kin, r.q);
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    p.initial.push_back(sim::framePlacement(r.model, r.cd->kin, r.cm.frame(i)));
  }
  return p;
}

// The scene's own targets (control/trajectory.hpp).
auto sceneTargets(const Scene& scene, const std::vector<sim::Se3>& initial) {
  return [&scene, &initial](std::size_t i, double t) -> std::optional<Target> {
    const TargetSpec& spec = scene.targets[i];
    if (t < spec.start_s) return std::nullopt;
    return control::evaluateTrajectory(spec, initial[i], t);
  };
}

}  // namespace

Expected<RunResult> runScene(const Scene& scene, double duration_s) {
  const double duration = duration_s > 0.0 ? duration_s : scene.duration_s;
  auto p = prepareScene(scene);
  if (!p) return fail(p.error());
  return runLoop(*p->rig, scene.infeasibility, scene.name, duration,
                 durationWhat(scene, duration_s), kDtWhat, sceneTargets(scene, p->initial));
}

// ---------------------------------------------------------------------------
// table and collision: contacts (control/src/contact_rows.cpp)

namespace {

// The lowest point of skin object `o` at the kinematics in `d`: its support
// point along −z [m].
double lowestZ(const Model& m, const contact::CollisionWorld& w, const sim::Data& d,
               std::size_t o) {
  const sim::Se3 pose = d.oMi[m.shapes[o].body] * m.shapes[o].placement;
  return pose.act(contact::supportLocal(w.shape(o), pose.R.transpose() * Vec3(0, 0, -1))).z();
}

// The skin objects that move with control point `point`'s frame: on its body, or
// on a body it hangs from by fixed joints (the humanoid's r_hand link is fixed
// to r_hand_segment, which carries the hand's box).
std::vector<std::size_t> pointObjects(const Rig& r, std::size_t point) {
  std::vector<std::size_t> out;
  const contact::CollisionWorld& w = *r.cm.collisionWorld();
  std::vector<std::size_t> bodies{r.model.frames[r.cm.frame(point)].body};
  while (bodies.back() != 0 && r.model.joint_type[bodies.back()] == sim::JointType::kFixed) {
    bodies.push_back(r.model.parent[bodies.back()]);
  }
  for (std::size_t o = 0; o < w.skinCount(); ++o) {
    if (std::find(bodies.begin(), bodies.end(), w.body(o)) != bodies.end()) out.push_back(o);
  }
  return out;
}

}  // namespace

Expected<TableResult> runTable(const Scene& scene, double duration_s) {
  const double duration = duration_s > 0.0 ? duration_s : scene.duration_s;
  auto prepared = prepareScene(scene);
  if (!prepared) return fail(prepared.error());
  Rig& r = *prepared->rig;
  const contact::CollisionWorld* w = r.cm.collisionWorld();
  const auto table = r.cm.findEnvironmentObject("table");
  if (w == nullptr || !table) {
    return fail(StatusCode::kInvalidArgument,
                scene.source + ": table: the scene needs an environment with an object 'table'");
  }
  const auto hand = r.cm.findPoint("r_hand");
  if (!hand) {
    return fail(StatusCode::kInvalidArgument,
                scene.source + ": table: the scene needs a control point 'r_hand'");
  }
  const std::vector<std::size_t> hand_objects = pointObjects(r, *hand);
  if (hand_objects.empty()) {
    return fail(StatusCode::kInvalidArgument,
                scene.source + ": table: the body of r_hand's frame carries no skin shape");
  }
  const contact::EnvironmentObject& tobj = scene.controller.contacts.environment[*table];
  const double top =
      tobj.pose.act(contact::supportLocal(tobj.shape, tobj.pose.R.transpose() * Vec3(0, 0, 1))).z();
  sim::Data d(r.model);
  auto handLowest = [&] {
    sim::forwardKinematics(r.model, d, r.q);
    double z = std::numeric_limits<double>::infinity();
    for (std::size_t o : hand_objects) z = std::min(z, lowestZ(r.model, *w, d, o));
    return z;
  };
  // the target of the hand's lowest point: the frame's target less the offset at t = 0
  const double offset = prepared->initial[*hand].p.z() - handLowest();
  TableResult out;
  out.table_height_m = top;
  out.min_clearance_m = std::numeric_limits<double>::infinity();
  out.target_min_height_m = std::numeric_limits<double>::infinity();
  out.series.columns = {"t_s", "hand_z_m", "target_z_m", "table_z_m", "contact_rows", "pull_n"};
  const ControllerData& cd = *r.cd;
  const auto sample_every = std::max<std::int64_t>(1, std::llround(kSampleEvery_s / r.cm.dt()));
  auto observe = [&](std::int64_t k, double t) {
    const double hz = handLowest();
    const double tz = cd.has_target[*hand] ? cd.target[*hand].pose.p.z() - offset : hz;
    out.min_clearance_m = std::min(out.min_clearance_m, hz - top);
    out.target_min_height_m = std::min(out.target_min_height_m, tz);
    out.max_contact_rows = std::max(out.max_contact_rows, cd.contact_rows);
    if (k % sample_every == 0) {
      out.series.rows.push_back({t + r.cm.dt(), hz, tz, top, static_cast<double>(cd.contact_rows),
                                 cd.wrench[*hand].head<3>().norm()});
    }
  };
  auto run = runLoop(r, scene.infeasibility, scene.name, duration, durationWhat(scene, duration_s),
                     kDtWhat, sceneTargets(scene, prepared->initial), observe);
  if (!run) return fail(run.error());
  out.run = std::move(*run);
  out.max_penetration_m = std::max(0.0, -out.min_clearance_m);
  out.contact_rows_dropped = cd.contact_rows_dropped;
  return out;
}

namespace {

// One case of `collision`: the humanoid (gravity off), pelvis, feet and head
// held, the right hand pulled to `hand_target`; `env` the objects.
Expected<CollisionCase> runCollisionCase(const std::string& name, const Model& model,
                                         const ConfigVector& q0,
                                         std::vector<contact::EnvironmentObject> env,
                                         bool self_collision, const sim::Vec3& hand_target,
                                         double duration_s, Series& series, std::size_t column) {
  sim::DynamicsConfig dc;
  dc.gravity = false;
  ControllerConfig cc;
  cc.max_first_target_distance_m = 0.5;
  using control::ControlPointConfig;
  cc.points.push_back(ControlPointConfig::diagonal("r_hand", "r_hand", 1000.0, 50.0, 200.0, 20.0));
  for (const char* f : {"pelvis", "head", "l_foot", "r_foot"}) {
    cc.points.push_back(ControlPointConfig::diagonal(f, f, 5000.0, 500.0, 500.0, 50.0));
  }
  cc.contacts.enabled = true;
  cc.contacts.environment = std::move(env);
  cc.contacts.collision.self_collision = self_collision;
  auto rig = makeRig(model, dc, cc, "collision: " + name);
  if (!rig) return fail(rig.error());
  Rig& r = **rig;
  r.q = q0;
  sim::forwardKinematics(r.model, r.cd->kin, r.q);
  std::vector<sim::Se3> initial;
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    initial.push_back(sim::framePlacement(r.model, r.cd->kin, r.cm.frame(i)));
  }
  const contact::CollisionWorld& w = *r.cm.collisionWorld();
  const std::vector<std::size_t> hand_objects = pointObjects(r, 0);
  CollisionCase out;
  out.name = name;
  std::vector<std::string> pairs;
  double rows_sum = 0.0;
  const ControllerData& cd = *r.cd;
  const auto sample_every = std::max<std::int64_t>(1, std::llround(kSampleEvery_s / r.cm.dt()));
  std::size_t sample = 0;
  auto observe = [&](std::int64_t k, double t) {
    out.max_penetration_m = std::max(out.max_penetration_m, cd.max_penetration_m);
    out.max_contact_rows = std::max(out.max_contact_rows, cd.contact_rows);
    rows_sum += cd.contact_rows;
    out.max_lcp_iterations = std::max(out.max_lcp_iterations, cd.lcp_pgs_result.iterations);
    std::array<bool, contact::kMaxCollisionObjects> touched{};
    int objects = 0;
    for (const contact::Contact& c : cd.collision->contacts()) {
      const std::string pair = w.name(c.object_a) + "-" + w.name(c.object_b);
      if (std::find(pairs.begin(), pairs.end(), pair) == pairs.end()) pairs.push_back(pair);
      for (std::size_t h : hand_objects) {
        const std::size_t other = c.object_a == h ? c.object_b : c.object_b == h ? c.object_a : h;
        if (other != h && !touched[other]) {
          touched[other] = true;
          ++objects;
        }
      }
    }
    out.max_objects_touched = std::max(out.max_objects_touched, objects);
    if (k % sample_every == 0) {
      if (series.rows.size() <= sample) series.rows.push_back({t + r.cm.dt()});
      std::vector<double>& row = series.rows[sample++];
      row.resize(std::max(row.size(), column + 2));
      row[column] = cd.contact_rows;
      row[column + 1] = cd.max_penetration_m;
    }
  };
  auto run = runLoop(
      r, control::InfeasibilityConfig{}, name, duration_s, "--duration", "the collision step",
      [&](std::size_t i, double) -> std::optional<Target> {
        Target t;
        t.pose = initial[i];
        if (i == 0) t.pose.p = hand_target;
        return t;
      },
      observe);
  if (!run) return fail(run.error());
  out.mean_contact_rows = run->step.steps ? rows_sum / static_cast<double>(run->step.steps) : 0.0;
  out.pairs_seen = std::move(pairs);
  out.lcp_iteration_caps = cd.lcp_iteration_caps;
  out.lcp_fallbacks = cd.lcp_fallbacks;
  out.lcp_failures = cd.lcp_failures;
  out.step = run->step;
  return out;
}

}  // namespace

Expected<CollisionResult> runCollision(double duration_s) {
  if (!(duration_s > 0.0)) duration_s = 3.0;
  auto loaded = sim::loadHumanoid();
  if (!loaded) return fail(loaded.error().withContext("collision: the shipped humanoid"));
  const Model& m = *loaded;
  CollisionResult out;
  out.duration_s = duration_s;
  out.series.columns = {"t_s", "double_contact.contact_rows", "double_contact.penetration_m",
                        "self_collision.contact_rows", "self_collision.penetration_m"};
  const std::size_t hand_shape = [&] {
    for (std::size_t i = 0; i < m.shapes.size(); ++i) {
      if (m.shapes[i].name == "r_hand") return i;
    }
    return m.shapes.size();
  }();
  const std::size_t chest_shape = [&] {
    for (std::size_t i = 0; i < m.shapes.size(); ++i) {
      if (m.shapes[i].name == "torso_chest") return i;
    }
    return m.shapes.size();
  }();
  if (hand_shape == m.shapes.size() || chest_shape == m.shapes.size()) {
    return fail(StatusCode::kInternal, "collision: the humanoid has no r_hand or torso_chest skin");
  }
  sim::Data d(m);
  auto shapeAabb = [&](std::size_t i) {
    const auto& s = m.shapes[i];
    return contact::worldAabb(*contact::shapeFromUrdf(s), d.oMi[s.body] * s.placement, 0.0);
  };
  // 1. double contact: the forearm forward, two bars across under the hand
  //    (along x, 2 cm apart: narrower than the hand's 3 cm), the hand pulled
  //    10 cm down between them
  {
    ConfigVector q = m.neutral();
    q[m.idx_q[*m.findJoint("r_elbow")]] = 1.3;
    sim::forwardKinematics(m, d, q);
    const contact::Aabb h = shapeAabb(hand_shape);
    const double radius = 0.015;  // [m]
    const double yc = 0.5 * (h.lo.y() + h.hi.y());
    const double half_gap = 0.01;  // [m]: the bars' facing sides 2 cm apart
    std::vector<contact::EnvironmentObject> env;
    for (const char* side : {"bar_left", "bar_right"}) {
      contact::EnvironmentObject bar{side, contact::Shape::capsule(radius, 0.3), {}, 0.002, false};
      bar.pose.R = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitY()).toRotationMatrix();  // along x
      const double sign = std::string(side) == "bar_left" ? 1.0 : -1.0;
      bar.pose.p = {h.hi.x() - 0.05, yc + sign * (half_gap + radius), h.lo.z() - 0.01 - radius};
      env.push_back(bar);
    }
    sim::forwardKinematics(m, d, q);
    const sim::Se3 hand0 = sim::framePlacement(m, d, *m.findFrame("r_hand"));
    auto c = runCollisionCase("double_contact", m, q, std::move(env), true,
                              hand0.p - Vec3(0, 0, 0.1), duration_s, out.series, 1);
    if (!c) return fail(c.error());
    out.cases.push_back(std::move(*c));
  }
  // 2. self-collision: the elbow bent 1.5 rad, the hand pulled to the chest's centre
  {
    ConfigVector q = m.neutral();
    q[m.idx_q[*m.findJoint("r_elbow")]] = 1.5;
    sim::forwardKinematics(m, d, q);
    const contact::Aabb chest = shapeAabb(chest_shape);
    auto c = runCollisionCase("self_collision", m, q, {}, true, 0.5 * (chest.lo + chest.hi),
                              duration_s, out.series, 3);
    if (!c) return fail(c.error());
    out.cases.push_back(std::move(*c));
  }
  return out;
}

Expected<RunResult> runRetarget(const Scene& scene, double duration_s, double giant_scale) {
  const double duration = duration_s > 0.0 ? duration_s : scene.duration_s;
  auto giant = loadModel(scene.model_file, giant_scale, scene.free_floating);
  if (!giant) return fail(giant.error().withContext(scene.source + ": the giant"));
  auto model = loadModel(scene.model_file, scene.model_scale, scene.free_floating);
  if (!model) return fail(model.error().withContext(scene.source + ": model.file"));
  auto q0 = initialConfiguration(scene, *model);
  if (!q0) return fail(q0.error());
  auto rig = makeRig(std::move(*model), scene.dynamics, scene.controller, scene.source);
  if (!rig) return fail(rig.error());
  Rig& r = **rig;
  r.q = *q0;
  std::vector<std::size_t> giant_frame;
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    const std::string& fname = r.model.frames[r.cm.frame(i)].name;
    const auto f = giant->findFrame(fname);
    if (!f) return fail(StatusCode::kInvalidArgument, "retarget: the giant has no frame " + fname);
    giant_frame.push_back(*f);
  }
  std::vector<std::size_t> shoulders;
  for (const char* s : {"l_shoulder", "r_shoulder"}) {
    const auto j = giant->findJoint(s);
    if (!j || giant->joint_type[*j] != sim::JointType::kSpherical) {
      return fail(StatusCode::kInvalidArgument,
                  std::string("retarget: the model needs a spherical joint ") + s);
    }
    shoulders.push_back(*j);
  }
  // the giant's recording: arms raised about y from 0 to 2.9 rad over [0.5, 2] s,
  // held to 3.5 s, lowered over [3.5, 5] s, then held down
  sim::Data gd(*giant);
  ConfigVector qg = giant->neutral();
  auto giantPoses = [&](double t, std::vector<sim::Se3>& out) {
    auto ramp = [](double x) {
      return x <= 0 ? 0.0 : x >= 1 ? 1.0 : 0.5 - 0.5 * std::cos(M_PI * x);
    };
    const double a = 2.9 * (t < 3.5 ? ramp((t - 0.5) / 1.5) : 1.0 - ramp((t - 3.5) / 1.5));
    const Eigen::Quaterniond rot(sim::expSo3(Vec3(0, -a, 0)));
    for (std::size_t j : shoulders) {
      qg.segment<4>(giant->idx_q[j]) << rot.x(), rot.y(), rot.z(), rot.w();
    }
    sim::forwardKinematics(*giant, gd, qg);
    out.resize(giant_frame.size());
    for (std::size_t i = 0; i < giant_frame.size(); ++i) {
      out[i] = sim::framePlacement(*giant, gd, giant_frame[i]);
    }
  };
  const double dt = r.cm.dt();
  double cached_t = -1.0;
  std::vector<sim::Se3> now, next, giant0, dwarf0;
  // retargeting by displacement: the dwarf's target is its own pose at t = 0
  // moved as the giant's frame moved since t = 0 (p_d0 + p_g(t) − p_g(0),
  // R_g(t) R_g(0)ᵀ R_d0): the giant's raised hands go further than the dwarf reaches
  giantPoses(0.0, giant0);
  sim::forwardKinematics(r.model, r.cd->kin, r.q);
  for (std::size_t i = 0; i < r.cm.pointCount(); ++i) {
    dwarf0.push_back(sim::framePlacement(r.model, r.cd->kin, r.cm.frame(i)));
  }
  return runLoop(r, scene.infeasibility, scene.name, duration, durationWhat(scene, duration_s),
                 kDtWhat, [&](std::size_t i, double t) -> std::optional<Target> {
                   if (t != cached_t) {  // once per step: the recording at t and t + dt
                     giantPoses(t, now);
                     giantPoses(t + dt, next);
                     cached_t = t;
                   }
                   Target tg;
                   tg.pose.p = dwarf0[i].p + (now[i].p - giant0[i].p);
                   tg.pose.R = now[i].R * giant0[i].R.transpose() * dwarf0[i].R;
                   tg.twist.head<3>() = (next[i].p - now[i].p) / dt;
                   tg.twist.tail<3>() = sim::logSo3(next[i].R * now[i].R.transpose()) / dt;
                   return tg;
                 });
}

// ---------------------------------------------------------------------------
// passivity

namespace {

double passiveTolerance(double flow_j) { return 1e-3 * std::max(1.0, flow_j); }

// task 2 of eq. 3-8 as the internal task's user gradient: ∂U = −J₂ᵀW₂ at the
// control point's frame (J₂ = J₁: the wrench port's Jacobian at q, which the
// controller has formed before it calls the gradient)
struct TaskTwo {
  const ControllerData* cd = nullptr;
  Vec6 w2 = Vec6::Zero();  // [N; N·m]
};

void taskTwoGradient(const Model&, const ConfigVector&, sim::TangentVector& g, void* user) {
  const auto* t = static_cast<const TaskTwo*>(user);
  g.noalias() -= t->cd->Jw[0].transpose() * t->w2;
}

// The internal cases' potential: U = ½k|q ⊖ q_rest|² with the rest posture the
// start posture (an empty rest_posture: the model's neutral q, where the cases
// start), so αU(0) = 0 and the bound is −S(0); stiff, so that the projection's
// wrench λ at port 1 is large where port 1's loop takes q away from rest.
constexpr double kInternalRestStiffness = 3000.0;  // k of U [N·m/rad]
constexpr double kInternalAlpha = 1.0;             // α (dimensionless)
// port 1's target loop: a circle in the world's x-y plane through the hand's
// start position, run counter-clockwise about +z (the direction in which the
// projected field's circulation beats the dissipation)
constexpr double kLoopRadius_m = 0.1;  // [m]
constexpr double kLoopPeriod_s = 4.0;  // [s]

enum class InternalKind : std::uint8_t { kUnprojected, kProjected, kTank };

// The internal cases (eq. 11-15): port 1 (the projection's port) the right
// hand's control point, its target run on a slow closed loop; port 2 the left
// hand held by the environment (a control point with a fixed target: its
// damping is implicit, which an explicit stiff spring at a wrench port is not at
// dt = 1 ms). The potential unprojected (Γ = −α∂Uᵀ, a gradient), projected into
// Ker(J₁B_a⁻¹), or projected and paid from the tank. The controller is first
// order, B q̇ = Σ JᵢᵀWᵢ + f(q), so over a closed loop in q the ports' work is
// ∮q̇ᵀBq̇ dt − ∮f·dq: the dissipation less the field's circulation. The gradient
// has none; the projected field f = −α(∂Uᵀ − J₁ᵀλ) (λ the wrench the
// projection removes at port 1) has α∮λᵀdx₁, nonzero while port 1 moves around
// a loop: that is what comes out through the ports, loop after loop.
Expected<PassivityCase> runInternalCase(const Model& m, InternalKind kind, std::int64_t steps,
                                        double dt, std::vector<double>& energy) {
  const char* name = kind == InternalKind::kUnprojected ? "unprojected_internal"
                     : kind == InternalKind::kProjected ? "projected_internal"
                                                        : "projected_internal_tank";
  ControllerConfig c;
  c.dt_s = dt;
  c.joint_limits = false;
  // K [N/m], B_c [N·s/m], K_r [N·m/rad], B_r [N·m·s/rad]
  c.points.push_back(control::ControlPointConfig::diagonal("r_hand", "r_hand", 400, 20, 2, 0.1));
  c.points.push_back(control::ControlPointConfig::diagonal("l_hand", "l_hand", 400, 20, 2, 0.1));
  c.internal.enabled = true;
  c.internal.rest_stiffness = kInternalRestStiffness;
  c.internal.alpha = kInternalAlpha;
  c.internal.projection = kind == InternalKind::kUnprojected ? control::InternalProjection::kNone
                                                             : control::InternalProjection::kPorts;
  c.internal.project_on = {"r_hand"};
  c.internal.safeguard = kind == InternalKind::kTank ? control::InternalSafeguard::kTank
                                                     : control::InternalSafeguard::kNone;
  // T(0), floor, cap [J]; the refill: half of what B_a dissipates
  c.internal.tank = {0.5, 0.0, 0.5, 0.5};
  auto rig = makeRig(Model(m), sim::DynamicsConfig{}, c, std::string("passivity.") + name);
  if (!rig) return fail(rig.error());
  Rig& r = **rig;
  ControllerData& cd = *r.cd;
  sim::forwardKinematics(m, cd.kin, r.q);
  Target t1, t2;
  t1.pose = sim::framePlacement(m, cd.kin, r.cm.frame(0));
  t2.pose = sim::framePlacement(m, cd.kin, r.cm.frame(1));
  const Vec3 p0 = t1.pose.p;
  (void)control::setTarget(r.cm, cd, 1, t2, 0);
  const double w = 2.0 * M_PI / kLoopPeriod_s;  // [rad/s]
  const auto per_loop = static_cast<std::int64_t>(std::llround(kLoopPeriod_s / dt));
  double u0 = 0.0, circulation = 0.0;
  double loop_e = 0.0, loop_d = 0.0, loop_c = 0.0;  // at the last loop's start [J]
  PassivityCase pc;
  for (std::int64_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    t1.pose.p = p0 + kLoopRadius_m * Vec3(std::cos(w * t) - 1.0, std::sin(w * t), 0.0);
    t1.twist.head<3>() = kLoopRadius_m * w * Vec3(-std::sin(w * t), std::cos(w * t), 0.0);
    (void)control::setTarget(r.cm, cd, 0, t1, k);
    if (const Status s = control::controllerStep(m, r.dyn, r.cm, cd, r.q, k); !s.isOk()) {
      return fail(StatusCode::kInternal,
                  std::string("passivity.") + name + ": " + std::string(s.what()));
    }
    if (k == 0) u0 = cd.internal.potential_j;
    // α(∂U − Πᵀ∂U)ᵀq̇ dt = αλᵀJ₁q̇ dt: the projected field's work beyond the
    // gradient's (0 unprojected); in the tank case what the field would do unscaled
    circulation +=
        kInternalAlpha * (cd.internal.gradient - cd.internal.projected).dot(cd.qdot) * dt;
    const double e = cd.ledger.external.energy_j;
    energy.push_back(e);
    if (pc.crossed_after_loops < 0 && e < -(cd.ledger.initial_storage_j + kInternalAlpha * u0)) {
      pc.crossed_after_loops = static_cast<double>(k + 1) / static_cast<double>(per_loop);
    }
    if ((k + 1) % per_loop == 0) {
      ++pc.loops;
      pc.loop_port_work_j = e - loop_e;
      pc.loop_dissipation_j = cd.ledger.dissipated_j - loop_d;
      pc.loop_circulation_j = circulation - loop_c;
      loop_e = e;
      loop_d = cd.ledger.dissipated_j;
      loop_c = circulation;
    }
  }
  const auto& L = cd.ledger;
  pc.name = name;
  pc.storage_j = L.initial_storage_j;
  pc.alpha_u0_j = kInternalAlpha * u0;
  pc.tank0_j = kind == InternalKind::kTank ? c.internal.tank.initial_j : 0.0;
  // with the tank the internal action's work is paid from T, not from U: the
  // storage is S + T (U plays no part); without it S + αU
  pc.bound_j = -(pc.storage_j + (kind == InternalKind::kTank ? pc.tank0_j : pc.alpha_u0_j));
  pc.min_energy_j = L.external.min_energy_j;
  pc.final_energy_j = L.external.energy_j;
  pc.internal_work_j = L.internal.energy_j;
  pc.tank_filled_j = cd.internal.tank.filled_j;
  pc.tank_spent_j = cd.internal.tank.spent_j;
  const double flow = std::abs(L.external.energy_j) + L.dissipated_j;
  pc.passive = pc.min_energy_j >= pc.bound_j - passiveTolerance(flow);
  // what the internal task may have done from its storage: αU(0), or what the
  // tank held and was given
  const double internal_budget =
      kind == InternalKind::kTank ? pc.tank0_j + pc.tank_filled_j : pc.alpha_u0_j;
  pc.internal_passive =
      pc.internal_work_j <= internal_budget + passiveTolerance(std::abs(pc.internal_work_j));
  return pc;
}

}  // namespace

namespace {

// The reason for a case's verdict, in words with its figures.
std::string passivityWhy(const PassivityCase& c) {
  const char* cmp = c.passive ? ">=" : "<";
  if (c.name == "non_prioritized") {
    return app::strPrintf(
        "restarted at t_a = %.1f s with S(t_a) = %.3f J stored: the adversary took %.3f J "
        "(%.0f %% of S(t_a)); min %.3f J %s bound -S(t_a) = %.3f J%s",
        c.from_s, c.storage_j, -c.min_energy_j, 100.0 * c.extracted_share, c.min_energy_j, cmp,
        c.bound_j,
        c.passive ? ": the springs give back no more than they hold"
                  : ": more came out than the springs held");
  }
  if (c.name == "prioritized_tasks") {
    return app::strPrintf(
        "eq. 8 at every step (|P + 1 W| <= %.1e W): %.3f J after %.1f s, %s bound -S(0) = "
        "%.3f J%s",
        c.eq8_mismatch_w, c.final_energy_j, -c.final_energy_j, cmp, c.bound_j,
        c.passive ? "" : ", and falling by 1 J/s without bound");
  }
  if (c.name == "projected_internal_tank") {
    return app::strPrintf(
        "min %.3f J %s bound -(S(0) + T(0)) = -(%.3f + %.3f) J = %.3f J: the tank paid %.3f J "
        "in all and was refilled with %.3f J (a share of B_a's dissipation, which the ledger "
        "already counts as dissipated, and the work the internal task absorbed), so the bound "
        "stands",
        c.min_energy_j, cmp, c.storage_j, c.tank0_j, c.bound_j, c.tank_spent_j, c.tank_filled_j);
  }
  if (c.name == "projected_internal") {
    if (c.passive && c.loops == 0) {
      return app::strPrintf(
          "min %.3f J >= bound -(S(0) + aU(0)) = %.3f J: less than one loop of port 1 (%.1f s) "
          "run, too short for the projected torque's circulation to show",
          c.min_energy_j, c.bound_j, kLoopPeriod_s);
    }
    if (c.passive) {
      return app::strPrintf(
          "min %.3f J >= bound -(S(0) + aU(0)) = %.3f J after %d loops of port 1: the "
          "projected torque's circulation a loop(lambda^T dx1) = %.3f J per loop did not beat "
          "the dissipation, %.3f J per loop",
          c.min_energy_j, c.bound_j, c.loops, c.loop_circulation_j, c.loop_dissipation_j);
    }
    return app::strPrintf(
        "the projected torque's circulation a loop(lambda^T dx1) over a loop of port 1 takes "
        "%.3f J per loop out through the ports (circulation %.3f J less dissipation %.3f J), "
        "past -(S(0) + aU(0)) = -(%.3f + %.3f) J = %.3f J after %.2f loops: min %.3f J after "
        "%d loops%s; the internal task did %.3f J of work, %s aU(0)",
        -c.loop_port_work_j, c.loop_circulation_j, c.loop_dissipation_j, c.storage_j, c.alpha_u0_j,
        c.bound_j, c.crossed_after_loops, c.min_energy_j, c.loops,
        c.loop_port_work_j < 0.0 ? ", still falling" : "", c.internal_work_j,
        c.internal_passive ? "within" : "past");
  }
  return app::strPrintf(
      "min %.3f J %s bound -(S(0) + aU(0)) = -(%.3f + %.3f) J = %.3f J; the internal task did "
      "%.3f J of work, %s aU(0)%s; per loop of port 1 the ports put in %.3f J (the "
      "dissipation)",
      c.min_energy_j, cmp, c.storage_j, c.alpha_u0_j, c.bound_j, c.internal_work_j,
      c.internal_passive ? "within" : "past",
      c.passive && c.internal_passive ? ": the unprojected -a dU is a gradient, conservative" : "",
      c.loop_port_work_j);
}

}  // namespace

Expected<PassivityResult> runPassivity(double duration_s, unsigned seed) {
  if (!(duration_s > 0.0)) duration_s = 10.0;
  const double dt = 1e-3;
  auto step_count = runSteps(duration_s, dt, "--duration", "the passivity step");
  if (!step_count) return fail(step_count.error());
  const std::int64_t steps = *step_count;
  // the cases need a few steps: the adversaries start after the first, and the
  // series samples every 10 ms
  constexpr std::int64_t kMinPassivitySteps = 10;
  if (steps < kMinPassivitySteps) {
    return fail(StatusCode::kInvalidArgument,
                app::strPrintf("--duration = %g s: the passivity cases need at least %lld steps "
                               "of %g s (%g s)",
                               duration_s, static_cast<long long>(kMinPassivitySteps), dt,
                               static_cast<double>(kMinPassivitySteps) * dt));
  }
  auto loaded = sim::loadHumanoid();
  if (!loaded) return fail(loaded.error());
  const Model& m = *loaded;
  const auto sample_every = static_cast<std::int64_t>(std::llround(kSampleEvery_s / dt));
  PassivityResult res;
  res.duration_s = duration_s;
  res.series.columns = {"t_s",
                        "non_prioritized_j",
                        "prioritized_tasks_j",
                        "unprojected_internal_j",
                        "projected_internal_j",
                        "projected_internal_tank_j"};
  std::vector<std::vector<double>> energy(5);
  sim::DynamicsConfig dc;  // gravity off
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);

  // 1. the non-prioritised controller: random gains, moving targets, a random
  // wrench; then an adversarial operator, and the passivity check restarted
  // when it starts: its energy counted from t_a, bounded by the storage S(t_a)
  {
    ControllerConfig c;
    c.dt_s = dt;
    c.joint_limits = false;
    std::uniform_real_distribution<double> gain(50.0, 800.0);
    for (const char* f : {"l_hand", "r_hand", "l_foot", "r_foot"}) {
      const double k = gain(rng), kr = gain(rng) / 20.0;
      c.points.push_back(control::ControlPointConfig::diagonal(f, f, k, k / 20.0, kr, kr / 20.0));
    }
    c.wrench_ports = {{"push", "head"}};
    auto rig = makeRig(Model(m), dc, c, "passivity.non_prioritized");
    if (!rig) return fail(rig.error());
    Rig& r = **rig;
    ControllerData& cd = *r.cd;
    const auto& L = cd.ledger;
    sim::forwardKinematics(m, cd.kin, r.q);
    std::vector<Target> t(r.cm.pointCount());
    for (std::size_t i = 0; i < t.size(); ++i)
      t[i].pose = sim::framePlacement(m, cd.kin, r.cm.frame(i));
    const std::int64_t adversary_from = steps * 2 / 5;
    // the adversary's speed bounds [m/s], [rad/s]
    constexpr double kMaxSpeed = 0.5, kMaxSpin = 1.0;
    sim::TangentVector x(m.nv);
    Vec6 w = Vec6::Zero();
    double e_a = 0.0, s_a = 0.0, min_from_a = 0.0;
    for (std::int64_t k = 0; k < steps; ++k) {
      if (k >= adversary_from) {
        // the operator who tries to take the stored energy back out: each target
        // moves so that its spring does the most work on it, the v_d that
        // minimises fᵀv_d = (Ke − B_c v)ᵀv_d + v_dᵀB_c v_d (v the point's velocity
        // of the last step): v_d = −½B_c⁻¹(Ke − B_c v), within the speed bounds;
        // the wrench port pushes against the velocity the rest of the controller
        // gives the head, with the strength that takes the most out (W = −γu,
        // γ = |u|²/(2uᵀMu) minimises WᵀV = Wᵀu + WᵀMW along −u)
        for (std::size_t i = 0; i < t.size(); ++i) {
          const Vec6 pull = r.cm.stiffness(i) * cd.error[i] - r.cm.damping(i) * cd.velocity[i];
          Vec6 v = -0.5 * r.cm.damping(i).ldlt().solve(pull);
          if (v.head<3>().norm() > kMaxSpeed) v.head<3>() *= kMaxSpeed / v.head<3>().norm();
          if (v.tail<3>().norm() > kMaxSpin) v.tail<3>() *= kMaxSpin / v.tail<3>().norm();
          t[i].twist = v;
        }
        x = cd.Jw[0].transpose() * w;
        cd.dyn.solveFactoredInPlace(x);
        const Vec6 uu = cd.port_velocity[0] - cd.Jw[0] * x;
        x = cd.Jw[0].transpose() * uu;
        cd.dyn.solveFactoredInPlace(x);
        const double den = uu.dot(cd.Jw[0] * x);
        w = den > 1e-12 ? Vec6(-(uu.squaredNorm() / (2.0 * den)) * uu) : Vec6::Zero();
        (void)control::setPortWrench(r.cm, cd, 0, w, k);
      } else if (k % 500 == 0) {  // new random twists and wrench every 0.5 s
        for (Target& y : t)
          y.twist << 0.2 * u(rng), 0.2 * u(rng), 0.2 * u(rng), 0.5 * u(rng), 0.5 * u(rng),
              0.5 * u(rng);
        w << 20 * u(rng), 20 * u(rng), 20 * u(rng), 2 * u(rng), 2 * u(rng), 2 * u(rng);
        (void)control::setPortWrench(r.cm, cd, 0, w, k);
      }
      for (std::size_t i = 0; i < t.size(); ++i) {
        t[i].pose.p += t[i].twist.head<3>() * dt;
        t[i].pose.R = sim::expSo3(t[i].twist.tail<3>() * dt) * t[i].pose.R;
        (void)control::setTarget(r.cm, cd, i, t[i], k);
      }
      if (k == adversary_from) e_a = L.external.energy_j;
      if (const Status s = control::controllerStep(m, r.dyn, r.cm, cd, r.q, k); !s.isOk()) {
        return fail(StatusCode::kInternal, "passivity.non_prioritized: " + std::string(s.what()));
      }
      if (k == adversary_from) {
        // S at t_a: the storage this step booked, less the work its target move did
        s_a = L.storage_j;
        for (std::size_t i = 0; i < t.size(); ++i) s_a -= L.points[i].last_power_w * dt;
      }
      if (k >= adversary_from) min_from_a = std::min(min_from_a, L.external.energy_j - e_a);
      energy[0].push_back(L.external.energy_j);
    }
    PassivityCase pc;
    pc.name = "non_prioritized";
    pc.from_s = static_cast<double>(adversary_from) * dt;
    pc.storage_j = s_a;
    pc.bound_j = -s_a;
    pc.min_energy_j = min_from_a;
    pc.final_energy_j = L.external.energy_j - e_a;
    pc.extracted_share = s_a > 0.0 ? -min_from_a / s_a : 0.0;
    const double flow = std::abs(L.external.energy_j) + L.dissipated_j;
    pc.passive = pc.min_energy_j >= pc.bound_j - passiveTolerance(flow);
    res.cases.push_back(pc);
  }

  // 2. prioritised external tasks (eq. 3-8) on the controller: task 1 the wrench
  // port W₁ at the right hand; task 2 the wrench W₂ at the same frame (J₂ = J₁)
  // given as the internal task's user gradient ∂U = −J₂ᵀW₂, projected by Π₁ᵀ
  // (kPorts on a control point at the right hand, whose spring is too weak to
  // matter: K, B_c = 1e-9) so that Γ = J₁ᵀW₁ + Π₁ᵀJ₂ᵀW₂ (eq. 3); W₁ = −½W₂ (eq. 7),
  // W₂ scaled so that eq. 8 takes 1 W out. The power at port 1 is the ledger's,
  // at port 2 W₂ᵀV₂ with V₂ the point's velocity J₁q̇ after the step's solve.
  {
    TaskTwo task;
    ControllerConfig c;
    c.dt_s = dt;
    c.joint_limits = false;
    c.points.push_back(
        control::ControlPointConfig::diagonal("task2", "r_hand", 1e-9, 1e-9, 1e-9, 1e-9));
    c.wrench_ports = {{"task1", "r_hand"}};
    c.internal.enabled = true;
    c.internal.gradient = &taskTwoGradient;
    c.internal.user = &task;
    c.internal.alpha = 1.0;
    c.internal.projection = control::InternalProjection::kPorts;
    c.internal.project_on = {"task2"};
    auto rig = makeRig(Model(m), dc, c, "passivity.prioritized_tasks");
    if (!rig) return fail(rig.error());
    Rig& r = **rig;
    ControllerData& cd = *r.cd;
    task.cd = &cd;
    sim::forwardKinematics(m, cd.kin, r.q);
    Target hold;
    hold.pose = sim::framePlacement(m, cd.kin, r.cm.frame(0));
    (void)control::setTarget(r.cm, cd, 0, hold, 0);
    const std::size_t hand = *m.findFrame("r_hand");
    sim::Data d(m);
    sim::Jacobian J1(6, m.nv);
    control::PortEnergy e;
    double worst_eq8_w = 0.0;
    for (std::int64_t k = 0; k < steps; ++k) {
      sim::forwardKinematics(m, d, r.q);
      sim::computeFrameJacobian(m, d, hand, J1);
      Vec6 w2;
      w2 << std::cos(1e-3 * static_cast<double>(k)), 1.0, 0.3, 0, 0, 0.2;
      const double eq8_unit = 0.25 * w2.dot(J1 * cd.Ba_inv * J1.transpose() * w2);
      w2 *= std::sqrt(1.0 / eq8_unit);  // −¼W₂ᵀJ₁B_a⁻¹J₁ᵀW₂ = −1 W
      task.w2 = w2;
      (void)control::setPortWrench(r.cm, cd, 0, -0.5 * w2, k);
      if (const Status s = control::controllerStep(m, r.dyn, r.cm, cd, r.q, k); !s.isOk()) {
        return fail(StatusCode::kInternal, "passivity.prioritized_tasks: " + std::string(s.what()));
      }
      const double p = cd.ledger.wrenches[0].last_power_w + w2.dot(cd.velocity[0]);
      worst_eq8_w = std::max(worst_eq8_w, std::abs(p + 1.0));
      e.add(p, dt);
      energy[1].push_back(e.energy_j);
    }
    PassivityCase pc;
    pc.name = "prioritized_tasks";
    pc.storage_j = cd.ledger.initial_storage_j;
    pc.bound_j = -pc.storage_j;
    pc.min_energy_j = e.min_energy_j;
    pc.final_energy_j = e.energy_j;
    pc.eq8_mismatch_w = worst_eq8_w;
    pc.passive = pc.min_energy_j >= pc.bound_j - passiveTolerance(std::abs(e.energy_j));
    res.cases.push_back(pc);
  }

  // 3-5. the internal potential: the unprojected baseline, projected, projected
  // with the tank, under the same loops of port 1
  for (InternalKind kind :
       {InternalKind::kUnprojected, InternalKind::kProjected, InternalKind::kTank}) {
    auto pc = runInternalCase(m, kind, steps, dt, energy[2 + static_cast<std::size_t>(kind)]);
    if (!pc) return fail(pc.error());
    res.cases.push_back(*pc);
  }
  for (PassivityCase& pc : res.cases) pc.why = passivityWhy(pc);
  for (std::int64_t k = 0; k < steps; k += sample_every) {
    std::vector<double> row{static_cast<double>(k + 1) * dt};
    for (const auto& e : energy) row.push_back(e[static_cast<std::size_t>(k)]);
    res.series.rows.push_back(std::move(row));
  }
  return res;
}

// ---------------------------------------------------------------------------
// drill: the paper's Fig. 7 (guides/)

namespace {

// the angle between two vectors [deg]
double angleDeg(const Vec3& a, const Vec3& b) {
  const double c = a.normalized().dot(b.normalized());
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / M_PI;
}

struct ErrorAcc {
  double sum_sq = 0.0, max = 0.0;
  std::uint64_t n = 0;
  void add(double v) {
    sum_sq += v * v;
    max = std::max(max, v);
    ++n;
  }
  DrillError result() const { return {n ? std::sqrt(sum_sq / static_cast<double>(n)) : 0.0, max}; }
};

// the scene's guide of `type` on control point `point`
const guides::GuideConfig* findGuide(const Scene& scene, guides::GuideType type,
                                     const std::string& point) {
  for (const guides::GuideConfig& g : scene.guides) {
    if (g.type == type && g.point == point) return &g;
  }
  return nullptr;
}

constexpr double kDrillMeasureFrom_s = 1.0;  // after the ramp (0.5 s) and the first transient

// One case: the same operator, with the scene's guides or without.
Expected<DrillCase> runDrillCase(const Scene& scene, bool guided, double duration_s, unsigned seed,
                                 Series& series, std::size_t column) {
  const char* name = guided ? "guided" : "free";
  auto prepared = prepareScene(scene);
  if (!prepared) return fail(prepared.error());
  Rig& r = *prepared->rig;
  const std::string where = scene.source + ": drill";
  const auto rh = r.cm.findPoint("r_hand"), lh = r.cm.findPoint("l_hand");
  if (!rh || !lh) {
    return fail(StatusCode::kInvalidArgument,
                where + ": the scene needs control points r_hand and l_hand");
  }
  const guides::GuideConfig* drill = findGuide(scene, guides::GuideType::kAxis, "r_hand");
  const guides::GuideConfig* spot = findGuide(scene, guides::GuideType::kPointAt, "l_hand");
  if (drill == nullptr || spot == nullptr || spot->aim_at != "r_hand") {
    return fail(StatusCode::kInvalidArgument,
                where +
                    ": the scene needs an axis guide on r_hand and a point_at guide on "
                    "l_hand aimed at r_hand (aim_at: r_hand)");
  }
  const sim::Se3& right0 = prepared->initial[*rh];
  const sim::Se3& left0 = prepared->initial[*lh];
  const Vec3 axis = drill->direction.normalized();
  const Vec3 right_tool = drill->tool_axis.normalized(), left_tool = spot->tool_axis.normalized();
  // the scene's geometry must fit the model at its initial pose: the operator's
  // intended drill starts on the axis, aligned
  const Vec3 off = (right0.p - drill->origin) - axis * axis.dot(right0.p - drill->origin);
  if (off.norm() > 1e-3 || angleDeg(right0.R * right_tool, axis) > 1.0) {
    return fail(StatusCode::kInvalidArgument,
                where + app::strPrintf(": guides.drill: the hand starts %.2f mm off the axis and "
                                       "its tool axis %.2f deg from it (at most 1 mm and 1 deg: "
                                       "origin and tool_axis must fit the initial pose)",
                                       off.norm() * 1e3, angleDeg(right0.R * right_tool, axis)));
  }
  DrillMotionConfig mc;
  mc.seed = seed;
  mc.tip_offset_m = spot->aim_offset.norm();
  const DrillMotion motion(mc, right0, left0, axis, right_tool, left_tool);

  const std::size_t n = r.cm.pointCount();
  // prepareScene attached the scene's guides: the guided case runs them, the
  // free one leaves them out
  guides::GuideModel* gm = guided ? r.gm.get() : nullptr;
  guides::GuideData* gd = guided ? r.gd.get() : nullptr;
  if (guided && gm == nullptr) {
    return fail(StatusCode::kInvalidArgument, where + ": the scene has no guides");
  }
  std::vector<Target> op(n), cp(n);
  std::vector<Vec6> wrench(n, Vec6::Zero());
  auto operatorTargets = [&](double t) {
    for (std::size_t i = 0; i < n; ++i) {
      op[i] = Target{};
      op[i].pose = prepared->initial[i];
    }
    op[*rh] = motion.right(t);
    op[*lh] = motion.left(t);
  };
  auto step_count = runSteps(duration_s, r.cm.dt(), "--duration", "the drill step");
  if (!step_count) return fail(step_count.error());
  ControllerData& cd = *r.cd;
  const double dt = r.cm.dt();
  auto hist = std::make_unique<LatencyHistogram>();
  ErrorAcc angle, off_axis, spot_err;
  DrillCase out;
  out.name = name;
  double energy = 0.0, min_energy = 0.0, bound = 0.0;
  out.min_tank_j = std::numeric_limits<double>::infinity();
  sim::Data d(r.model);
  const auto sample_every = std::max<std::int64_t>(1, std::llround(kSampleEvery_s / dt));
  std::size_t sample = 0;
  operatorTargets(0.0);
  if (guided) {
    if (const Status s = guides::initialize(*gm, *gd, op); !s.isOk()) {
      return fail(StatusCode::kInternal,
                  where + ": the guides refused the start: " + std::string(s.what()));
    }
  }
  for (std::int64_t k = 0; k < *step_count; ++k) {
    const double t = static_cast<double>(k) * dt;
    operatorTargets(t);
    const std::int64_t t0 = monotonicNs();
    if (guided) {
      for (std::size_t i = 0; i < n; ++i)
        wrench[i] = cd.has_target[i] ? cd.wrench[i] : Vec6::Zero();
      if (const Status s = guides::step(*gm, *gd, t, op, wrench, cp); !s.isOk()) {
        return fail(StatusCode::kInternal,
                    where + app::strPrintf(" (guided) at t = %g s: ", t) + std::string(s.what()));
      }
    } else {
      cp = op;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const Status st = control::setTarget(r.cm, cd, i, cp[i], k);
      if (!st.isOk() && out.first_refusal.empty()) {
        out.first_refusal = app::strPrintf("%s at t = %.4g s: %s", r.cm.name(i).c_str(), t,
                                           std::string(st.what()).c_str());
      }
    }
    const Status s = control::controllerStep(r.model, r.dyn, r.cm, cd, r.q, k);
    hist->record(monotonicNs() - t0);
    if (!s.isOk()) {
      return fail(StatusCode::kInternal,
                  where + app::strPrintf(" (%s): controller step at t = %g s failed: ", name, t) +
                      std::string(s.what()));
    }
    // the observer: each guided point's operator work goes into its guide, an
    // unguided point's into the controller (its ledger's point port)
    const control::EnergyLedger& L = cd.ledger;
    const double e = guided ? guides::operatorPortEnergy(*gm, *gd, L) : L.external.energy_j;
    if (guided) {
      for (std::size_t g = 0; g < gm->size(); ++g) {
        out.min_tank_j = std::min(out.min_tank_j, gd->state[g].ledger.tank_j);
      }
    }
    energy = e;
    min_energy = std::min(min_energy, e);
    bound = -(L.initial_storage_j + (guided ? gm->tanksInitialJ() : 0.0));
    // the figures at the new configuration
    sim::forwardKinematics(r.model, d, r.q);
    const sim::Se3 xr = sim::framePlacement(r.model, d, r.cm.frame(*rh));
    const sim::Se3 xl = sim::framePlacement(r.model, d, r.cm.frame(*lh));
    const double a_deg = angleDeg(xr.R * right_tool, axis);
    const Vec3 rel = xr.p - drill->origin;
    const double off_mm = (rel - axis * axis.dot(rel)).norm() * 1e3;
    const Vec3 tip = xr.act(spot->aim_offset);
    const double s_deg = angleDeg(xl.R * left_tool, tip - xl.p);
    if (t + dt >= kDrillMeasureFrom_s) {
      angle.add(a_deg);
      off_axis.add(off_mm);
      spot_err.add(s_deg);
    }
    if (k % sample_every == 0) {
      if (series.rows.size() <= sample) series.rows.push_back({t + dt});
      std::vector<double>& row = series.rows[sample++];
      row.resize(std::max<std::size_t>(row.size(), 7));
      row[1 + column] = a_deg;
      row[3 + column] = s_deg;
      row[5 + column] = off_mm;
    }
  }
  out.angle_err_deg = angle.result();
  out.off_axis_mm = off_axis.result();
  out.spot_err_deg = spot_err.result();
  out.min_energy_j = min_energy;
  out.final_energy_j = energy;
  out.bound_j = bound;
  if (guided) {
    for (std::size_t g = 0; g < gm->size(); ++g) {
      out.engagement_j += gd->state[g].ledger.engagement_j;
      out.kinematic_j += gd->state[g].ledger.kinematic_j;
    }
  } else {
    out.min_tank_j = 0.0;
  }
  out.step = stepTimes(*hist);
  out.refused_targets = cd.refused_targets;
  for (std::size_t b = 0; b < control::kControllerFaultCount; ++b) {
    if (!cd.faults.isSet(b) || b == control::kFaultLcpNotConverged) continue;
    if (!out.controller_faults.empty()) out.controller_faults += ", ";
    out.controller_faults += control::controllerFaultName(b);
  }
  return out;
}

}  // namespace

Expected<DrillResult> runDrill(const Scene& scene, double duration_s, unsigned seed) {
  const double duration = duration_s > 0.0 ? duration_s : scene.duration_s;
  if (!(duration > kDrillMeasureFrom_s)) {
    return fail(StatusCode::kInvalidArgument,
                app::strPrintf("drill: --duration must be more than %g s (the errors are measured "
                               "from then on), got %g s",
                               kDrillMeasureFrom_s, duration));
  }
  DrillResult out;
  out.duration_s = duration;
  out.measure_from_s = kDrillMeasureFrom_s;
  out.series.columns = {"t_s",
                        "free.angle_deg",
                        "guided.angle_deg",
                        "free.spot_deg",
                        "guided.spot_deg",
                        "free.off_axis_mm",
                        "guided.off_axis_mm"};
  auto f = runDrillCase(scene, false, duration, seed, out.series, 0);
  if (!f) return fail(f.error());
  auto g = runDrillCase(scene, true, duration, seed, out.series, 1);
  if (!g) return fail(g.error());
  out.free = std::move(*f);
  out.guided = std::move(*g);
  return out;
}

}  // namespace hc::scenario
