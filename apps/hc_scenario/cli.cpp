#include "cli.hpp"

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>

#include "hc/app/args.hpp"
#include "hc/app/file.hpp"
#include "hc/app/gnuplot.hpp"
#include "hc/app/process.hpp"
#include "hc/app/text.hpp"
#include "zwidth.hpp"

namespace hc::scenario {

namespace {

Expected<double> parsePositive(std::string_view option, const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) {
    return fail(app::usageError(std::string(option) + ": '" + text + "' is not a number"));
  }
  if (!(v > 0.0)) return fail(app::usageError(std::string(option) + ": must be > 0, got " + text));
  return v;
}

bool isDir(const std::string& p) {
  struct stat st {};
  return !p.empty() && ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

}  // namespace

std::string usageText() {
  return "usage: hc-scenario reach|retarget|table|collision|drill|passivity [options]\n"
         "  reach      the humanoid reaches feasible targets with hands, feet, head\n"
         "  retarget   a dwarf given the targets recorded on a giant raising his hands:\n"
         "             the hands are flagged infeasible, the feet not; the flags clear\n"
         "             when the targets come back within reach\n"
         "  table      the paper's Fig. 9: the hand's target goes below a table's\n"
         "             surface; the hand stops on it\n"
         "  collision  the paper's Fig. 8: a hand pushed between two bars (a double\n"
         "             contact) and into the chest (a self-collision) (no scene)\n"
         "  drill      the paper's Fig. 7: drilling along an axis with a spotlight on the\n"
         "             tip, by a person's shaky hands, without and with passive guides\n"
         "  passivity  the energy cases of the paper's section II (no scene)\n"
         "  zwidth     the exoskeleton joint's Z-width: the stiffest stable virtual wall\n"
         "             against its damping, 1 and 4 kHz, one cycle of bus delay, without\n"
         "             and with the device port's passivity controller (no scene)\n"
         "options:\n"
         "  --scene FILE      a scene (apps/hc_scenario/SCENES.md); default: the shipped\n"
         "                    scenes/<name>.yaml\n"
         "  --duration S      simulated time [s] (default: the scene's; passivity 10)\n"
         "  --json            the figures as JSON on stdout\n"
         "  --csv FILE        the time series as CSV\n"
         "  --plot FILE.png   the time series drawn by gnuplot\n"
         "  --seed N          random seed of the passivity case 1 and of the drill's\n"
         "                    operator (default 1)\n"
         "exit status: 0 the run shows the claim, 1 it does not (or an output failed),\n"
         "2 bad command line or scene\n";
}

Expected<Command> parseCommandLine(const std::vector<std::string>& args) {
  Command c;
  app::ArgReader rd(args);
  while (!rd.done()) {
    const app::Arg a = rd.next();
    if (!a.isOption()) {
      if (!c.name.empty()) return fail(app::usageError("unexpected argument '" + a.text + "'"));
      auto n = app::parseChoice(
          "scenario", a.text,
          {"reach", "retarget", "table", "collision", "drill", "passivity", "zwidth"});
      if (!n) return fail(n.error());
      c.name = *n;
    } else if (a.name == "--help" || a.name == "-h") {
      if (auto f = rd.flag(a); !f) return fail(f.error());
      c.help = true;
    } else if (a.name == "--json") {
      if (auto f = rd.flag(a); !f) return fail(f.error());
      c.json = true;
    } else if (a.name == "--scene" || a.name == "--csv" || a.name == "--plot" ||
               a.name == "--duration" || a.name == "--seed") {
      auto v = rd.value(a);
      if (!v) return fail(v.error());
      if (a.name == "--scene") {
        c.scene = *v;
      } else if (a.name == "--csv") {
        c.csv = *v;
      } else if (a.name == "--plot") {
        c.plot = *v;
      } else if (a.name == "--duration") {
        auto d = parsePositive("--duration", *v);
        if (!d) return fail(d.error());
        if (*d > kMaxSceneDurationS) {
          return fail(app::usageError("--duration: at most " +
                                      app::strPrintf("%g", kMaxSceneDurationS) + " s, got " + *v));
        }
        c.duration_s = *d;
      } else {
        auto s = app::parseInteger("--seed", *v, 0, 0xffffffffLL);
        if (!s) return fail(s.error());
        c.seed = static_cast<unsigned>(*s);
      }
    } else {
      return fail(app::usageError("unknown option '" + a.name + "'"));
    }
  }
  if (c.help) return c;
  if (c.name.empty()) {
    return fail(
        app::usageError("which scenario? reach, retarget, table, collision, drill or passivity"));
  }
  if (c.name == "passivity" && !c.scene.empty()) {
    return fail(app::usageError("--scene: passivity runs its own five cases and takes no scene"));
  }
  if (c.name == "zwidth" && !c.scene.empty()) {
    return fail(app::usageError("--scene: zwidth scans its own virtual wall and takes no scene"));
  }
  if (c.name == "collision" && !c.scene.empty()) {
    return fail(app::usageError("--scene: collision runs its own two cases and takes no scene"));
  }
  return c;
}

std::string scenesDir() {
  if (const char* env = std::getenv("HC_SCENES_DIR"); env != nullptr && *env != '\0') {
    if (isDir(env)) return env;
  }
#ifdef HC_SCENES_DIR_BUILD
  if (isDir(HC_SCENES_DIR_BUILD)) return HC_SCENES_DIR_BUILD;
#endif
#ifdef HC_SCENES_DIR_INSTALL
  if (isDir(HC_SCENES_DIR_INSTALL)) return HC_SCENES_DIR_INSTALL;
#endif
  return {};
}

nlohmann::json toJson(const RunResult& r, bool with_flags) {
  nlohmann::json j;
  j["scene"] = r.scene;
  j["duration_s"] = r.duration_s;
  j["control_points"] = nlohmann::json::array();
  for (const PointResult& p : r.points) {
    nlohmann::json e{{"name", p.name},
                     {"pos_err_m", p.pos_err_m},
                     {"rot_err_rad", p.rot_err_rad},
                     {"feasible", p.feasible}};
    // flagged at the end: infeasible (its own target) or displaced (by another point)
    e["status"] = p.feasible ? "feasible" : p.displaced ? "displaced" : "infeasible";
    if (p.displaced) e["displaced_by"] = p.displaced_by;
    if (with_flags) {
      e["flags"] = nlohmann::json::array();
      for (const FlagEvent& f : p.flags) {
        nlohmann::json fe{{"since_s", f.since_s},
                          {"raised_s", f.raised_s},
                          {"reason", f.reason},
                          {"cause", f.displaced ? "displaced" : "infeasible"}};
        if (f.displaced) fe["by"] = f.by;
        fe["cleared_s"] = f.cleared_s >= 0.0 ? nlohmann::json(f.cleared_s) : nlohmann::json();
        e["flags"].push_back(fe);
      }
    }
    j["control_points"].push_back(e);
  }
  j["step_us"] = {{"p50", r.step.p50_us},
                  {"p99", r.step.p99_us},
                  {"max", r.step.max_us},
                  {"steps", r.step.steps}};
  j["lcp_iteration_caps"] = r.lcp_iteration_caps;
  j["refused_targets"] = r.refused_targets;
  j["controller_faults"] = r.controller_faults;
  j["max_limit_violation"] = r.max_limit_violation_rad;
  return j;
}

nlohmann::json toJson(const PassivityResult& r) {
  nlohmann::json j;
  j["duration_s"] = r.duration_s;
  j["cases"] = nlohmann::json::object();
  for (const PassivityCase& c : r.cases) {
    nlohmann::json& k = j["cases"][c.name];
    k = {{"min_energy_j", c.min_energy_j},
         {"final_energy_j", c.final_energy_j},
         {"bound_j", c.bound_j},
         {"bound_parts_j",
          {{"storage", c.storage_j}, {"alpha_u0", c.alpha_u0_j}, {"tank0", c.tank0_j}}},
         {"from_s", c.from_s},
         {"passive", c.passive},
         {"internal_passive", c.internal_passive},
         {"internal_work_j", c.internal_work_j},
         {"why", c.why}};
    if (c.name == "non_prioritized") k["extracted_share"] = c.extracted_share;
    if (c.name == "prioritized_tasks") k["eq8_mismatch_w"] = c.eq8_mismatch_w;
    if (c.name.find("internal") != std::string::npos) {
      k["loops"] = c.loops;
      k["loop_port_work_j"] = c.loop_port_work_j;
      k["loop_dissipation_j"] = c.loop_dissipation_j;
      k["loop_circulation_j"] = c.loop_circulation_j;
    }
    if (c.name == "projected_internal_tank") {
      k["tank_spent_j"] = c.tank_spent_j;
      k["tank_filled_j"] = c.tank_filled_j;
    }
  }
  return j;
}

nlohmann::json toJson(const TableResult& r) {
  nlohmann::json j;
  j["scene"] = r.run.scene;
  j["duration_s"] = r.run.duration_s;
  j["table_height_m"] = r.table_height_m;
  j["hand"] = {{"min_clearance_m", r.min_clearance_m}, {"max_penetration_m", r.max_penetration_m}};
  j["target_min_height_m"] = r.target_min_height_m;
  j["max_contact_rows"] = r.max_contact_rows;
  j["contact_rows_dropped"] = r.contact_rows_dropped;
  j["step_us"] = {{"p50", r.run.step.p50_us},
                  {"p99", r.run.step.p99_us},
                  {"max", r.run.step.max_us},
                  {"steps", r.run.step.steps}};
  j["lcp_iteration_caps"] = r.run.lcp_iteration_caps;
  j["controller_faults"] = r.run.controller_faults;
  return j;
}

nlohmann::json toJson(const CollisionResult& r) {
  nlohmann::json j;
  j["duration_s"] = r.duration_s;
  j["cases"] = nlohmann::json::object();
  for (const CollisionCase& c : r.cases) {
    j["cases"][c.name] = {
        {"max_penetration_m", c.max_penetration_m},
        {"contact_rows", {{"max", c.max_contact_rows}, {"mean", c.mean_contact_rows}}},
        {"max_objects_touched", c.max_objects_touched},
        {"pairs_seen", c.pairs_seen},
        {"lcp",
         {{"max_iterations", c.max_lcp_iterations},
          {"iteration_caps", c.lcp_iteration_caps},
          {"fallbacks", c.lcp_fallbacks},
          {"failures", c.lcp_failures}}},
        {"step_us",
         {{"p50", c.step.p50_us},
          {"p99", c.step.p99_us},
          {"max", c.step.max_us},
          {"steps", c.step.steps}}}};
  }
  return j;
}

nlohmann::json toJson(const DrillResult& r) {
  auto err = [](const DrillError& e) { return nlohmann::json{{"rms", e.rms}, {"max", e.max}}; };
  auto one = [&](const DrillCase& c) {
    return nlohmann::json{{"angle_err_deg", err(c.angle_err_deg)},
                          {"off_axis_mm", err(c.off_axis_mm)},
                          {"spot_err_deg", err(c.spot_err_deg)},
                          {"min_energy_j", c.min_energy_j},
                          {"energy_bound_j", c.bound_j},
                          {"final_energy_j", c.final_energy_j},
                          {"engagement_j", c.engagement_j},
                          {"kinematic_j", c.kinematic_j},
                          {"min_tank_j", c.min_tank_j},
                          {"refused_targets", c.refused_targets},
                          {"controller_faults", c.controller_faults},
                          {"step_us", {{"p50", c.step.p50_us}, {"p99", c.step.p99_us}}}};
  };
  nlohmann::json j;
  j["duration_s"] = r.duration_s;
  j["measured_from_s"] = r.measure_from_s;
  j["cases"] = {{"free", one(r.free)}, {"guided", one(r.guided)}};
  return j;
}

std::string toCsv(const Series& s) {
  std::string out;
  for (std::size_t i = 0; i < s.columns.size(); ++i) out += (i ? "," : "") + s.columns[i];
  out += '\n';
  for (const auto& row : s.rows) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      out += (i ? "," : "") + app::strPrintf("%.9g", row[i]);
    }
    out += '\n';
  }
  return out;
}

namespace {

bool isHand(const std::string& n) { return n.find("hand") != std::string::npos; }
bool isFoot(const std::string& n) { return n.find("foot") != std::string::npos; }

// What fails every scene verdict: a run that did nothing, a target the controller
// refused (the point then chased an older one), an error that is not a number.
std::optional<Verdict> runFailure(const char* what, const RunResult& r) {
  const std::string no = std::string(what) + " NOT SHOWN: ";
  if (r.step.steps == 0) return Verdict{false, no + "no step ran"};
  if (r.refused_targets > 0) {
    return Verdict{false, no + "the controller refused " + std::to_string(r.refused_targets) +
                              " target" + (r.refused_targets == 1 ? "" : "s") +
                              (r.first_refusal.empty() ? "" : " (first: " + r.first_refusal + ")")};
  }
  // the latch also holds what is refused or skipped inside the step (a first target
  // too far, a failed solve: q̇ = 0); an LCP that fell back to Lemke is not a failure
  const std::uint64_t failures =
      r.controller_fault_bits & ~(std::uint64_t{1} << control::kFaultLcpNotConverged);
  if (failures != 0) {
    return Verdict{false, no + "the controller latched faults: " + r.controller_faults};
  }
  for (const PointResult& p : r.points) {
    if (!std::isfinite(p.pos_err_m) || !std::isfinite(p.rot_err_rad)) {
      return Verdict{false, no + p.name + "'s error is not finite: the run diverged"};
    }
  }
  return std::nullopt;
}

}  // namespace

namespace {
// "l_hand (its target out of reach since 0.512 s; displaced by it: pelvis, r_foot)":
// the flagged points at the end, the infeasible ones first with what they pull off.
std::string whoIsOff(const RunResult& r) {
  std::string out;
  for (const PointResult& p : r.points) {
    if (p.feasible || p.displaced) continue;
    if (!out.empty()) out += "; ";
    const double since = p.flags.empty() ? 0.0 : p.flags.back().since_s;
    out += p.name + app::strPrintf(" (its target out of reach since %.3f s", since);
    std::string pulled;
    for (const PointResult& d : r.points) {
      if (d.displaced && d.displaced_by == p.name) pulled += (pulled.empty() ? "" : ", ") + d.name;
    }
    out += pulled.empty() ? ")" : "; displaced by it: " + pulled + ")";
  }
  for (const PointResult& d : r.points) {  // displaced by no flagged point
    if (!d.displaced) continue;
    bool named = false;
    for (const PointResult& p : r.points)
      named |= !p.feasible && !p.displaced && p.name == d.displaced_by;
    if (!named)
      out += (out.empty() ? "" : "; ") + d.name + " displaced by " +
             (d.displaced_by.empty() ? std::string("no control point") : d.displaced_by);
  }
  return out;
}
}  // namespace

Verdict verdictReach(const RunResult& r) {
  if (auto f = runFailure("REACH", r)) return *f;
  bool flagged = false;
  for (const PointResult& p : r.points) flagged |= !p.feasible;
  if (flagged) return {false, "REACH NOT SHOWN: infeasible: " + whoIsOff(r)};
  for (const PointResult& p : r.points) {
    if (p.pos_err_m > r.position_tolerance_m || p.rot_err_rad > r.rotation_tolerance_rad) {
      return {false, "REACH NOT SHOWN: " + p.name +
                         app::strPrintf(" ends %.4g m, %.4g rad from its target (tolerance %g m, "
                                        "%g rad)",
                                        p.pos_err_m, p.rot_err_rad, r.position_tolerance_m,
                                        r.rotation_tolerance_rad)};
    }
  }
  return {true, "reached: every control point is feasible (" + std::to_string(r.points.size()) +
                    " points)"};
}

Verdict verdictRetarget(const RunResult& r) {
  if (auto f = runFailure("RETARGET", r)) return *f;
  int hands = 0, feet = 0;
  for (const PointResult& p : r.points) {
    if (isHand(p.name)) {
      ++hands;
      if (p.flags.empty()) return {false, "RETARGET NOT SHOWN: " + p.name + " was never flagged"};
      for (const FlagEvent& f : p.flags) {
        if (f.displaced) {
          return {false,
                  "RETARGET NOT SHOWN: " + p.name +
                      app::strPrintf(" was flagged displaced (by %s) at %.3f s, not "
                                     "infeasible",
                                     f.by.empty() ? "no control point" : f.by.c_str(), f.raised_s)};
        }
      }
      if (p.flags.back().cleared_s < 0.0) {
        return {false, "RETARGET NOT SHOWN: " + p.name + "'s flag did not clear"};
      }
    } else if (isFoot(p.name)) {
      ++feet;
      if (!p.flags.empty()) {
        return {false, "RETARGET NOT SHOWN: " + p.name +
                           app::strPrintf(" was flagged at %.3f s", p.flags[0].raised_s)};
      }
    }
  }
  if (hands == 0 || feet == 0) return {false, "RETARGET NOT SHOWN: the scene needs hands and feet"};
  return {true, "retargeted: the hands were flagged infeasible and cleared, the feet never"};
}

Verdict verdictTable(const TableResult& r) {
  if (auto f = runFailure("TABLE", r.run)) return *f;
  const double tol = kContactTolerance_m;
  if (r.max_penetration_m > tol) {
    return {false, app::strPrintf("TABLE NOT SHOWN: the hand went %.3g mm into the table (at "
                                  "most %.3g mm)",
                                  r.max_penetration_m * 1e3, tol * 1e3)};
  }
  if (r.min_clearance_m > tol) {
    return {false, app::strPrintf("TABLE NOT SHOWN: the hand never came within %.3g mm of the "
                                  "table (closest %.3g mm)",
                                  tol * 1e3, r.min_clearance_m * 1e3)};
  }
  if (r.target_min_height_m > r.table_height_m - 0.05) {
    return {false, app::strPrintf("TABLE NOT SHOWN: the target went only %.3g mm below the "
                                  "table (at least 50 mm)",
                                  (r.table_height_m - r.target_min_height_m) * 1e3)};
  }
  return {true, app::strPrintf("the hand stopped on the table: %.3g mm in at most, its target "
                               "%.0f mm below the surface",
                               r.max_penetration_m * 1e3,
                               (r.table_height_m - r.target_min_height_m) * 1e3)};
}

Verdict verdictCollision(const CollisionResult& r) {
  for (const char* name : {"double_contact", "self_collision"}) {
    const CollisionCase* c = nullptr;
    for (const CollisionCase& k : r.cases) {
      if (k.name == name) c = &k;
    }
    const std::string no = std::string("COLLISION NOT SHOWN: ") + name;
    if (c == nullptr) return {false, no + ": no such case"};
    if (c->step.steps == 0) return {false, no + ": no step ran"};
    if (c->lcp_failures > 0) return {false, no + ": the LCP failed in some steps"};
    if (c->max_penetration_m > kContactTolerance_m) {
      return {false, no + app::strPrintf(": %.3g mm in (at most %.3g mm)",
                                         c->max_penetration_m * 1e3, kContactTolerance_m * 1e3)};
    }
    if (std::string(name) == "double_contact" && c->max_objects_touched < 2) {
      return {false, no + ": the hand never touched both bars at once"};
    }
    if (std::string(name) == "self_collision" &&
        std::find(c->pairs_seen.begin(), c->pairs_seen.end(), "torso_chest-r_hand") ==
            c->pairs_seen.end() &&
        std::find(c->pairs_seen.begin(), c->pairs_seen.end(), "r_hand-torso_chest") ==
            c->pairs_seen.end()) {
      return {false, no + ": the hand never touched the chest"};
    }
  }
  return {true,
          "both cases held within 1 mm: the hand wedged between two bars, and stopped "
          "at the chest"};
}

Verdict verdictDrill(const DrillResult& r) {
  for (const DrillCase* c : {&r.free, &r.guided}) {
    const std::string no = "DRILL NOT SHOWN: " + c->name + ": ";
    if (c->step.steps == 0) return {false, no + "no step ran"};
    if (c->refused_targets > 0) {
      return {false, no + std::to_string(c->refused_targets) +
                         " targets refused (first: " + c->first_refusal + ")"};
    }
    if (!c->controller_faults.empty()) return {false, no + "faults: " + c->controller_faults};
    if (!std::isfinite(c->angle_err_deg.rms) || !std::isfinite(c->spot_err_deg.rms)) {
      return {false, no + "the errors are not finite"};
    }
    if (c->min_energy_j < c->bound_j) {
      return {false, no + app::strPrintf("the observer went to %.4g J, below its bound %.4g J",
                                         c->min_energy_j, c->bound_j)};
    }
  }
  const double g = r.guided.angle_err_deg.rms, f = r.free.angle_err_deg.rms;
  if (g > 0.5)
    return {false, app::strPrintf("DRILL NOT SHOWN: guided rms angle %.3g deg (> 0.5)", g)};
  if (!(f >= 10.0 * g)) {
    return {false, app::strPrintf("DRILL NOT SHOWN: guided rms angle %.3g deg is not 10x below "
                                  "free %.3g deg",
                                  g, f)};
  }
  return {true, app::strPrintf("guided: the drill's axis %.3g deg rms off (free %.3g deg, %.0fx), "
                               "the spotlight %.3g deg (free %.3g); the observer never below its "
                               "bound",
                               g, f, f / std::max(g, 1e-12), r.guided.spot_err_deg.rms,
                               r.free.spot_err_deg.rms)};
}

Verdict verdictPassivity(const PassivityResult& r) {
  // the claim per case: passive at the external ports, and (the internal cases)
  // the internal task's work within its storage. projected_internal: not passive
  // at the ports (its circulation over port 1's loops), nor internally
  struct Want {
    const char* name;
    bool passive, internal_passive;
  };
  const Want want[] = {{"non_prioritized", true, true},
                       {"prioritized_tasks", false, true},
                       {"unprojected_internal", true, true},
                       {"projected_internal", false, false},
                       {"projected_internal_tank", true, true}};
  for (const Want& w : want) {
    const PassivityCase* c = nullptr;
    for (const PassivityCase& x : r.cases) {
      if (x.name == w.name) c = &x;
    }
    if (c == nullptr) return {false, std::string("PASSIVITY NOT SHOWN: no case ") + w.name};
    if (c->passive != w.passive || c->internal_passive != w.internal_passive) {
      return {false, std::string("PASSIVITY NOT SHOWN: ") + w.name + " (" + c->why + ")"};
    }
  }
  return {true,
          "non-prioritised passive; prioritised tasks not; the internal potential's work "
          "within aU(0) unprojected, past it projected and taken out through the ports "
          "loop after loop of port 1, and the tank keeps the ports passive"};
}

namespace {

// gnuplot runs in a private directory on a generated data file and writes a PNG of
// a generated name there (hc/app/gnuplot.hpp): the output path never reaches its
// parser, and the titles (control point names, validated when the scene loads)
// only as literal strings.
Expected<void> plot(const Series& s, const std::vector<std::size_t>& cols, const std::string& title,
                    const std::string& ylabel, const std::string& png) {
  app::GnuplotPlot p;
  p.data.push_back({"series.csv", toCsv(s)});
  auto t = app::gnuplotString(title, "--plot: the title");
  if (!t) return fail(t.error());
  auto y = app::gnuplotString(ylabel, "--plot: the y label");
  if (!y) return fail(y.error());
  std::string& gp = p.commands;
  gp = "set datafile separator ','\nset key outside right\n";
  gp += "set title " + *t + "\nset xlabel 't [s]'\nset ylabel " + *y + "\nset grid\n";
  gp += "plot ";
  for (std::size_t k = 0; k < cols.size(); ++k) {
    auto name = app::gnuplotString(s.columns[cols[k]], "--plot: a series title");
    if (!name) return fail(name.error());
    gp += (k ? ", " : "") +
          app::strPrintf("'series.csv' using 1:%zu skip 1 with lines lw 2 title ", cols[k] + 1) +
          *name;
  }
  gp += "\n";
  if (auto r = app::renderPng(p, png); !r) return fail(r.error().withContext("--plot"));
  return {};
}

int writeOutputs(const Command& cmd, const Series& s, const std::vector<std::size_t>& cols,
                 const std::string& title, const std::string& ylabel) {
  if (!cmd.csv.empty()) {
    if (auto w = app::writeFile(cmd.csv, toCsv(s)); !w) {
      std::fprintf(stderr, "hc-scenario: %s\n", w.error().message.c_str());
      return app::kExitFailure;
    }
  }
  if (!cmd.plot.empty()) {
    if (auto p = plot(s, cols, title, ylabel, cmd.plot); !p) {
      std::fprintf(stderr, "hc-scenario: %s\n", p.error().message.c_str());
      return app::kExitFailure;
    }
  }
  return app::kExitOk;
}

void printRun(const RunResult& r, bool flags) {
  std::printf("scene %s, %.2f s simulated, %llu steps\n", r.scene.c_str(), r.duration_s,
              static_cast<unsigned long long>(r.step.steps));
  std::printf("%-10s %12s %13s %9s\n", "point", "pos err [m]", "rot err [rad]", "feasible");
  for (const PointResult& p : r.points) {
    const std::string status =
        p.feasible ? "yes"
        : p.displaced
            ? "NO, displaced by " + (p.displaced_by.empty() ? std::string("?") : p.displaced_by)
            : "NO, infeasible";
    std::printf("%-10s %12.4f %13.4f %9s\n", p.name.c_str(), p.pos_err_m, p.rot_err_rad,
                status.c_str());
    if (flags) {
      for (const FlagEvent& f : p.flags) {
        const std::string cause =
            f.displaced ? "displaced by " + (f.by.empty() ? std::string("no control point") : f.by)
                        : std::string("infeasible");
        if (f.cleared_s >= 0.0) {
          std::printf("           %s (%s) since %.3f s, flagged at %.3f s, cleared at %.3f s\n",
                      cause.c_str(), f.reason.c_str(), f.since_s, f.raised_s, f.cleared_s);
        } else {
          std::printf("           %s (%s) since %.3f s, flagged at %.3f s, still at the end\n",
                      cause.c_str(), f.reason.c_str(), f.since_s, f.raised_s);
        }
      }
    }
  }
  std::printf("controller step [us]: p50 %.1f  p99 %.1f  max %.1f\n", r.step.p50_us, r.step.p99_us,
              r.step.max_us);
  std::printf("worst joint-limit violation %.2e, LCP steps at the iteration cap %llu\n",
              r.max_limit_violation_rad, static_cast<unsigned long long>(r.lcp_iteration_caps));
}

}  // namespace

int run(const Command& cmd) {
  if (cmd.help) {
    std::fputs(usageText().c_str(), stdout);
    return app::kExitOk;
  }
  for (const std::string* out : {&cmd.csv, &cmd.plot}) {
    if (out->empty()) continue;
    if (auto w = app::checkWritable(*out); !w) {
      std::fprintf(stderr, "hc-scenario: %s\n", w.error().message.c_str());
      return app::kExitUsage;
    }
  }
  if (!cmd.plot.empty() && !app::findExecutable("gnuplot")) {  // before the run, not after it
    std::fprintf(stderr,
                 "hc-scenario: --plot: gnuplot is not installed (apt-get install gnuplot-nox)\n");
    return app::kExitFailure;
  }
  if (cmd.name == "zwidth") return runZwidthCommand(cmd);
  if (cmd.name == "passivity") {
    auto r = runPassivity(cmd.duration_s, cmd.seed);
    if (!r) {
      std::fprintf(stderr, "hc-scenario: %s\n", r.error().message.c_str());
      return r.error().code == StatusCode::kInvalidArgument ? app::kExitUsage : app::kExitFailure;
    }
    const Verdict v = verdictPassivity(*r);
    if (cmd.json) {
      nlohmann::json j = toJson(*r);
      j["verdict"] = {{"ok", v.ok}, {"why", v.why}};
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("passivity, %.1f s per case: port energy ∫ WᵀV dt [J]\n", r->duration_s);
      std::printf("%-26s %12s %12s %12s %8s\n", "case", "bound", "min", "final", "passive");
      for (const PassivityCase& c : r->cases) {
        std::printf("%-26s %12.4f %12.4f %12.4f %8s\n", c.name.c_str(), c.bound_j, c.min_energy_j,
                    c.final_energy_j, c.passive ? "yes" : "no");
        std::printf("    why: %s\n", c.why.c_str());
      }
      std::printf("verdict: %s\n", v.why.c_str());
    }
    const int w =
        writeOutputs(cmd, r->series, {1, 2, 3, 4, 5},
                     "port energy of the five cases (passive: bounded below)", "energy [J]");
    return w != app::kExitOk ? w : (v.ok ? app::kExitOk : app::kExitFailure);
  }
  if (cmd.name == "collision") {
    auto r = runCollision(cmd.duration_s);
    if (!r) {
      std::fprintf(stderr, "hc-scenario: %s\n", r.error().message.c_str());
      return app::kExitFailure;
    }
    const Verdict v = verdictCollision(*r);
    if (cmd.json) {
      nlohmann::json j = toJson(*r);
      j["verdict"] = {{"ok", v.ok}, {"why", v.why}};
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("collision, %.1f s per case\n", r->duration_s);
      std::printf("%-16s %10s %9s %8s %8s %9s %6s %8s\n", "case", "pen [mm]", "rows max",
                  "rows avg", "objects", "lcp iters", "caps", "p99 [us]");
      for (const CollisionCase& c : r->cases) {
        std::printf("%-16s %10.4f %9d %8.2f %8d %9d %6llu %8.1f\n", c.name.c_str(),
                    c.max_penetration_m * 1e3, c.max_contact_rows, c.mean_contact_rows,
                    c.max_objects_touched, c.max_lcp_iterations,
                    static_cast<unsigned long long>(c.lcp_iteration_caps), c.step.p99_us);
        std::string pairs;
        for (const std::string& p : c.pairs_seen) pairs += (pairs.empty() ? "" : ", ") + p;
        std::printf("                 pairs: %s\n", pairs.c_str());
      }
      std::printf("verdict: %s\n", v.why.c_str());
    }
    const int w = writeOutputs(cmd, r->series, {1, 3}, "collision: contact rows of the two cases",
                               "contact rows");
    return w != app::kExitOk ? w : (v.ok ? app::kExitOk : app::kExitFailure);
  }
  std::string scene_path = cmd.scene;
  if (scene_path.empty()) {
    const std::string dir = scenesDir();
    if (dir.empty()) {
      std::fprintf(stderr,
                   "hc-scenario: no scenes directory found (set HC_SCENES_DIR or pass --scene)\n");
      return app::kExitUsage;
    }
    scene_path = dir + "/" + cmd.name + ".yaml";
  }
  auto scene = loadSceneFile(scene_path);
  if (!scene) {
    std::fprintf(stderr, "hc-scenario: %s\n", scene.error().message.c_str());
    return app::kExitUsage;
  }
  if (cmd.name == "drill") {
    auto r = runDrill(*scene, cmd.duration_s, cmd.seed);
    if (!r) {
      std::fprintf(stderr, "hc-scenario: %s\n", r.error().message.c_str());
      return r.error().code == StatusCode::kInvalidArgument ? app::kExitUsage : app::kExitFailure;
    }
    const Verdict v = verdictDrill(*r);
    if (cmd.json) {
      nlohmann::json j = toJson(*r);
      j["verdict"] = {{"ok", v.ok}, {"why", v.why}};
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("drill, %.1f s per case, errors from %.1f s on (rms / max)\n", r->duration_s,
                  r->measure_from_s);
      std::printf("%-8s %16s %16s %16s %12s %12s %9s\n", "case", "angle [deg]", "off axis [mm]",
                  "spot [deg]", "min E [J]", "bound [J]", "p99 [us]");
      for (const DrillCase* c : {&r->free, &r->guided}) {
        std::printf("%-8s %7.3f / %6.3f %7.3f / %6.3f %7.3f / %6.3f %12.4f %12.4f %9.1f\n",
                    c->name.c_str(), c->angle_err_deg.rms, c->angle_err_deg.max, c->off_axis_mm.rms,
                    c->off_axis_mm.max, c->spot_err_deg.rms, c->spot_err_deg.max, c->min_energy_j,
                    c->bound_j, c->step.p99_us);
      }
      std::printf("verdict: %s\n", v.why.c_str());
    }
    const int w = writeOutputs(cmd, r->series, {1, 2, 3, 4},
                               "drill (Fig. 7): the drill's and the spotlight's angle errors",
                               "angle error [deg]");
    return w != app::kExitOk ? w : (v.ok ? app::kExitOk : app::kExitFailure);
  }
  if (cmd.name == "table") {
    auto r = runTable(*scene, cmd.duration_s);
    if (!r) {
      std::fprintf(stderr, "hc-scenario: %s\n", r.error().message.c_str());
      return r.error().code == StatusCode::kInvalidArgument ? app::kExitUsage : app::kExitFailure;
    }
    const Verdict v = verdictTable(*r);
    if (cmd.json) {
      nlohmann::json j = toJson(*r);
      j["verdict"] = {{"ok", v.ok}, {"why", v.why}};
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      printRun(r->run, false);
      std::printf(
          "table top at z = %.4f m; hand: closest %.4f mm above, %.4f mm in at most; "
          "target down to %.4f m; up to %d contact rows\n",
          r->table_height_m, r->min_clearance_m * 1e3, r->max_penetration_m * 1e3,
          r->target_min_height_m, r->max_contact_rows);
      std::printf("verdict: %s\n", v.why.c_str());
    }
    const int w = writeOutputs(cmd, r->series, {1, 2, 3},
                               "table (Fig. 9): the hand's lowest point and its target", "z [m]");
    return w != app::kExitOk ? w : (v.ok ? app::kExitOk : app::kExitFailure);
  }
  const bool retarget = cmd.name == "retarget";
  auto r = retarget ? runRetarget(*scene, cmd.duration_s) : runScene(*scene, cmd.duration_s);
  if (!r) {
    std::fprintf(stderr, "hc-scenario: %s\n", r.error().message.c_str());
    return r.error().code == StatusCode::kInvalidArgument ? app::kExitUsage : app::kExitFailure;
  }
  const Verdict v = retarget ? verdictRetarget(*r) : verdictReach(*r);
  if (cmd.json) {
    nlohmann::json j = toJson(*r, true);
    j["verdict"] = {{"ok", v.ok}, {"why", v.why}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    printRun(*r, true);
    std::printf("verdict: %s\n", v.why.c_str());
  }
  std::vector<std::size_t> cols;
  for (std::size_t i = 0; i < r->points.size(); ++i) cols.push_back(1 + 3 * i);
  const int w = writeOutputs(cmd, r->series, cols,
                             cmd.name + ": position error of each control point", "error [m]");
  return w != app::kExitOk ? w : (v.ok ? app::kExitOk : app::kExitFailure);
}

}  // namespace hc::scenario
