#include "zwidth.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

#include "cli.hpp"
#include "hc/app/args.hpp"
#include "hc/app/file.hpp"
#include "hc/app/gnuplot.hpp"
#include "hc/app/text.hpp"

namespace hc::scenario {

using control::DevicePassivityMode;
using control::DevicePort;

namespace {

double quantize(double x, double counts_per_rad) {
  return counts_per_rad > 0.0 ? std::round(x * counts_per_rad) / counts_per_rad : x;
}

// max |x − mean(x)| over [from, to)
double amplitude(const std::vector<double>& x, std::size_t from, std::size_t to) {
  if (to <= from) return 0.0;
  double mean = 0.0;
  for (std::size_t i = from; i < to; ++i) mean += x[i];
  mean /= static_cast<double>(to - from);
  double a = 0.0;
  for (std::size_t i = from; i < to; ++i) a = std::max(a, std::abs(x[i] - mean));
  return a;
}

}  // namespace

WallRun runWall(const ZwidthConfig& c, double rate_hz, std::uint32_t delay_cycles, double K,
                double B, DevicePassivityMode mode) {
  const double T = 1.0 / rate_hz;
  const hal::JointPhysics& ph = c.joint;
  const int sub = std::max(1, static_cast<int>(std::lround(T / ph.step_s)));
  const double h = T / sub;
  control::DevicePortConfig pc = c.controller;
  pc.controller = mode;
  pc.period_s = T;
  pc.delay_cycles = delay_cycles;
  pc.torque_limit_nm = {};
  pc.torque_limit_nm[0] = ph.torque_limit_nm;
  auto created = DevicePort::create(pc, 1);
  WallRun out;
  if (!created) return out;  // the caller's config is checked in runZwidth
  DevicePort& port = *created;
  double pos = 0.0, vel = c.approach_rad_s;  // at the wall's surface, arriving
  double prev = quantize(pos - vel * T, c.counts_per_rad);
  std::vector<double> pending(delay_cycles, 0.0);  // pending[0]: held over the next period
  const auto n = static_cast<std::size_t>(std::llround(c.duration_s * rate_hz));
  std::vector<double> theta;
  theta.reserve(n);
  // the observer reads quantized positions: its error is Σ εₖ(τₖ − τₖ₋₁) by parts,
  // |εₖ| <= half a count, so at most half a count times Σ|Δτ| (Abbott & Okamura 2005)
  const double half_count = c.counts_per_rad > 0.0 ? 0.5 / c.counts_per_rad : 0.0;
  double last_sent = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    theta.push_back(pos);
    const double meas = quantize(pos, c.counts_per_rad);
    const double v = (meas - prev) / T;  // backward difference, as Colgate's analysis assumes
    prev = meas;
    double tau = meas > 0.0 ? -K * meas - B * v : 0.0;
    tau = std::clamp(tau, -ph.torque_limit_nm, ph.torque_limit_nm);
    const double x[1] = {meas};
    (void)port.observe(x);
    double t[1] = {tau};
    const double w[1] = {v};
    (void)port.filter(t, w);
    out.quantization_allowance_j += std::abs(t[0] - last_sent) * half_count;
    last_sent = t[0];
    pending.push_back(t[0]);
    const double held = pending.front();
    pending.erase(pending.begin());
    for (int s = 0; s < sub; ++s) hal::stepJointPhysics(ph, held + c.push_nm, h, pos, vel);
    if (!std::isfinite(pos)) break;
  }
  out.mid_amplitude_rad = amplitude(theta, n / 4, n / 2);
  out.late_amplitude_rad = amplitude(theta, 3 * n / 4, n);
  const double noise = c.counts_per_rad > 0.0 ? 3.0 / c.counts_per_rad : 1e-9;
  out.stable = std::isfinite(pos) && (out.late_amplitude_rad < 0.5 * out.mid_amplitude_rad ||
                                      out.late_amplitude_rad < noise);
  out.min_energy_j = port.state().min_energy_j;
  out.bound_j = port.state().bound_j;
  out.dissipated_j = port.state().dissipated_j;
  out.active = port.state().active;
  out.saturated = port.state().saturated;
  out.below_speed = port.state().below_speed;
  return out;
}

double linearStabilityLimit(double inertia_kg_m2, double viscous_nm_s_per_rad, double period_s,
                            std::uint32_t delay_cycles, double B, double k_cap) {
  const double m = inertia_kg_m2, b = viscous_nm_s_per_rad, T = period_s;
  // the joint under a torque u held over one period, exactly: θ' = θ + c1 ω + c2 u, ω' = e ω + c3 u
  double c1 = T, c2 = T * T / (2.0 * m), c3 = T / m, e = 1.0;
  if (b > 0.0) {
    const double a = b / m;
    e = std::exp(-a * T);
    c1 = (1.0 - e) / a;
    c3 = (1.0 - e) / b;
    c2 = (T - c1) / b;
  }
  // state [θ_k, ω_k, θ_{k−1}, ..., θ_{k−d−1}]; u_k = −K θ_{k−d} − B (θ_{k−d} − θ_{k−d−1}) / T
  const int d = static_cast<int>(delay_cycles);
  const int n = 3 + d;
  auto radius = [&](double K) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
    // column of θ_{k−j} is 0 for j = 0, 2 + (j − 1) for j >= 1
    auto col = [](int j) { return j == 0 ? 0 : 1 + j; };
    Eigen::RowVectorXd u = Eigen::RowVectorXd::Zero(n);
    u(col(d)) += -K - B / T;
    u(col(d + 1)) += B / T;
    A(0, 0) = 1.0;
    A(0, 1) = c1;
    A.row(0) += c2 * u;
    A(1, 1) = e;
    A.row(1) += c3 * u;
    A(2, 0) = 1.0;  // θ_k becomes θ_{k−1}
    for (int j = 2; j <= d + 1; ++j) A(col(j), col(j - 1)) = 1.0;
    const Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
    double r = 0.0;
    for (int i = 0; i < n; ++i) r = std::max(r, std::abs(es.eigenvalues()[i]));
    return r;
  };
  auto stable = [&](double K) { return radius(K) < 1.0 - 1e-12; };
  // the smallest K > 0 of the grid that is stable, then the first unstable one above it
  double lo = 0.0, hi = 0.0;
  for (double K = 1e-3; K <= k_cap * 1.0000001; K *= 1.25) {
    if (stable(K)) {
      lo = K;
    } else if (lo > 0.0) {
      hi = K;
      break;
    }
  }
  if (lo == 0.0) return 0.0;
  if (hi == 0.0) return k_cap;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (stable(mid) ? lo : hi) = mid;
  }
  return lo;
}

Expected<ZwidthResult> runZwidth(const ZwidthConfig& c) {
  auto bad = [](const std::string& what) {
    return fail(StatusCode::kInvalidArgument, "zwidth: " + what);
  };
  if (!(c.duration_s > 0.0 && c.duration_s <= 60.0))
    return bad("the duration must be in (0, 60] s");
  if (c.rates_hz.empty() || c.damping.empty()) return bad("no rate or no damping to scan");
  for (const double r : c.rates_hz) {
    if (!(r >= 100.0 && r <= 20000.0)) return bad("rates must be in [100, 20000] Hz");
  }
  if (!(c.k_min > 0.0 && c.k_max > c.k_min && c.k_steps >= 2 && c.k_steps <= 1000)) {
    return bad("the K grid must be 0 < k_min < k_max, 2..1000 steps");
  }
  for (const double B : c.damping) {
    if (!(B >= 0.0 && std::isfinite(B))) return bad("wall damping must be finite and >= 0");
  }
  {
    control::DevicePortConfig pc = c.controller;
    pc.controller = c.mode;
    pc.period_s = 1.0 / c.rates_hz.front();
    pc.delay_cycles = c.delay_cycles;
    if (auto p = DevicePort::create(pc, 1); !p) return fail(p.error().withContext("zwidth"));
  }
  std::vector<double> grid;
  for (int i = 0; i < c.k_steps; ++i) {
    grid.push_back(c.k_min * std::pow(c.k_max / c.k_min, static_cast<double>(i) / (c.k_steps - 1)));
  }
  ZwidthResult res;
  res.config = c;
  res.series.columns = {"B_nm_s_per_rad"};
  const double b = c.joint.viscous_nm_s_per_rad;
  bool widened = true, passive = true, any_widening = false;
  double worst_margin = 0.0;
  for (const double rate : c.rates_hz) {
    const double T = 1.0 / rate;
    ZwidthRate zr;
    zr.rate_hz = rate;
    zr.delay_cycles = c.delay_cycles;
    for (const double B : c.damping) {
      ZwidthRow row;
      row.damping = B;
      row.colgate_k = B < b ? 2.0 * (b - B) / T : 0.0;
      row.linear_k = linearStabilityLimit(c.joint.inertia_kg_m2, b, T, c.delay_cycles, B, 1e7);
      row.linear_k_no_delay = linearStabilityLimit(c.joint.inertia_kg_m2, b, T, 0, B, 1e7);
      for (const bool with_pc : {false, true}) {
        double kmax = 0.0;
        for (const double K : grid) {
          const WallRun w =
              runWall(c, rate, c.delay_cycles, K, B, with_pc ? c.mode : DevicePassivityMode::kOff);
          if (!w.stable) {
            if (with_pc) {
              row.pc_first_unstable_k = K;
              row.pc_unstable_margin_j = w.min_energy_j - w.bound_j;
              row.pc_unstable_below_speed = w.below_speed;
              row.pc_unstable_saturated = w.saturated;
            }
            break;
          }
          if (with_pc) {
            row.pc_min_margin_j = std::min(row.pc_min_margin_j, w.min_energy_j - w.bound_j);
            // what the observer may read below its bound: the floor's margin and its
            // quantization, while the damper never met its limits (else counted: a
            // saturated damper or a velocity below min_speed leaves a deficit unpaid)
            const bool limited = w.saturated > 0 || w.below_speed > 0;
            if (limited) ++row.pc_limited_runs;
            if (!limited)
              row.pc_worst_excess_j = std::min(
                  row.pc_worst_excess_j,
                  w.min_energy_j - w.bound_j + c.controller.floor_j + w.quantization_allowance_j);
          }
          kmax = K;
        }
        (with_pc ? row.k_pc : row.k_off) = kmax;
      }
      widened = widened && row.k_pc >= row.k_off;
      any_widening = any_widening || row.k_pc >= 2.0 * row.k_off;
      worst_margin = std::min(worst_margin, row.pc_min_margin_j);
      zr.rows.push_back(row);
    }
    res.rates.push_back(std::move(zr));
    for (const char* what : {"colgate", "linear", "off", "pc"}) {
      res.series.columns.push_back(app::strPrintf("%s_%gHz", what, rate));
    }
  }
  double worst_excess = 0.0;
  for (const ZwidthRate& zr : res.rates) {
    for (const ZwidthRow& w : zr.rows) worst_excess = std::min(worst_excess, w.pc_worst_excess_j);
  }
  passive = worst_excess >= 0.0;
  std::uint64_t limited_runs = 0;
  for (const ZwidthRate& zr : res.rates) {
    for (const ZwidthRow& w : zr.rows) limited_runs += w.pc_limited_runs;
  }
  for (std::size_t i = 0; i < c.damping.size(); ++i) {
    std::vector<double> row{c.damping[i]};
    for (const ZwidthRate& zr : res.rates) {
      const ZwidthRow& r = zr.rows[i];
      row.insert(row.end(), {r.colgate_k, r.linear_k, r.k_off, r.k_pc});
    }
    res.series.rows.push_back(std::move(row));
  }
  res.ok = widened && any_widening && passive;
  // the first run the controller could not hold, and why
  const ZwidthRow* lost = nullptr;
  for (const ZwidthRate& zr : res.rates) {
    for (const ZwidthRow& w : zr.rows) {
      if (lost == nullptr && w.pc_first_unstable_k > 0.0) lost = &w;
    }
  }
  std::string beyond = "with it every wall of the grid was stable";
  if (lost != nullptr) {
    beyond = app::strPrintf(
        "beyond K_max with it the damper could not hold the wall (at K = %.0f, B = %g: %llu "
        "cycles saturated at max_damping or the torque limit, %llu below min_speed, the observer "
        "%.3f J below its bound)",
        lost->pc_first_unstable_k, lost->damping,
        static_cast<unsigned long long>(lost->pc_unstable_saturated),
        static_cast<unsigned long long>(lost->pc_unstable_below_speed),
        -lost->pc_unstable_margin_j);
  }
  const ZwidthRow& first = res.rates.front().rows.front();
  res.why = app::strPrintf(
      "%s: with the passivity controller K_max is never below its value without it (%s) and at "
      "least doubled somewhere (%s; at %g Hz, B = %g: %.0f vs %.0f N·m/rad); in every stable run "
      "with it whose damper never met its limits the device port's observer stays above its "
      "bound less the floor's margin and its own quantization (half a count times the command's "
      "total variation) (%s: worst %.2e J; in %llu stable runs the damper met a limit, saturated "
      "or below min_speed; the observer was at most %.2e J below its bound in any stable run); %s",
      res.ok ? "GOAL MET" : "GOAL NOT MET", widened ? "yes" : "no", any_widening ? "yes" : "no",
      res.rates.front().rate_hz, first.damping, first.k_pc, first.k_off, passive ? "yes" : "no",
      worst_excess, static_cast<unsigned long long>(limited_runs), -worst_margin, beyond.c_str());
  return res;
}

}  // namespace hc::scenario

namespace hc::scenario {

nlohmann::json toJson(const ZwidthResult& r) {
  const ZwidthConfig& c = r.config;
  nlohmann::json j;
  j["device"] = {{"joint", "exo_elbow (sim-exo4)"},
                 {"inertia_kg_m2", c.joint.inertia_kg_m2},
                 {"viscous_nm_s_per_rad", c.joint.viscous_nm_s_per_rad},
                 {"coulomb_nm", c.joint.coulomb_nm},
                 {"torque_limit_nm", c.joint.torque_limit_nm},
                 {"counts_per_rad", c.counts_per_rad}};
  j["run"] = {{"duration_s", c.duration_s},
              {"push_nm", c.push_nm},
              {"approach_rad_s", c.approach_rad_s},
              {"k_grid", {{"min", c.k_min}, {"max", c.k_max}, {"steps", c.k_steps}}},
              {"controller", control::devicePassivityModeName(c.mode)},
              {"floor_j", c.controller.floor_j}};
  nlohmann::json rates = nlohmann::json::array();
  for (const ZwidthRate& zr : r.rates) {
    nlohmann::json rows = nlohmann::json::array();
    for (const ZwidthRow& w : zr.rows) {
      rows.push_back({{"B_nm_s_per_rad", w.damping},
                      {"colgate_k", w.colgate_k},
                      {"linear_k", w.linear_k},
                      {"linear_k_no_delay", w.linear_k_no_delay},
                      {"k_max_off", w.k_off},
                      {"k_max_pc", w.k_pc},
                      {"pc_min_margin_j", w.pc_min_margin_j},
                      {"pc_worst_excess_j", w.pc_worst_excess_j},
                      {"pc_limited_stable_runs", w.pc_limited_runs},
                      {"pc_first_unstable",
                       {{"k", w.pc_first_unstable_k},
                        {"margin_j", w.pc_unstable_margin_j},
                        {"below_speed_cycles", w.pc_unstable_below_speed},
                        {"saturated_cycles", w.pc_unstable_saturated}}}});
    }
    rates.push_back({{"rate_hz", zr.rate_hz}, {"delay_cycles", zr.delay_cycles}, {"rows", rows}});
  }
  j["rates"] = rates;
  j["verdict"] = {{"ok", r.ok}, {"why", r.why}};
  return j;
}

int runZwidthCommand(const Command& cmd) {
  ZwidthConfig c;
  if (cmd.duration_s > 0.0) c.duration_s = cmd.duration_s;
  auto r = runZwidth(c);
  if (!r) {
    std::fprintf(stderr, "hc-scenario: %s\n", r.error().message.c_str());
    return r.error().code == StatusCode::kInvalidArgument ? app::kExitUsage : app::kExitFailure;
  }
  if (cmd.json) {
    std::printf("%s\n", toJson(*r).dump(2).c_str());
  } else {
    std::printf(
        "zwidth: the largest stable virtual-wall K [N·m/rad] against its damping B,\n"
        "exo_elbow (I %.3g kg·m², b %.3g N·m·s/rad, Coulomb %.3g N·m, %.3g N·m), %.1f s "
        "per wall\n",
        c.joint.inertia_kg_m2, c.joint.viscous_nm_s_per_rad, c.joint.coulomb_nm,
        c.joint.torque_limit_nm, c.duration_s);
    for (const ZwidthRate& zr : r->rates) {
      std::printf("%g Hz, %u cycle(s) of bus delay\n", zr.rate_hz, zr.delay_cycles);
      std::printf("%8s %12s %12s %12s %12s %12s\n", "B", "Colgate", "linear", "linear d=0", "off",
                  "with PC");
      for (const ZwidthRow& w : zr.rows) {
        std::printf("%8.3g %12.0f %12.0f %12.0f %12.0f %12.0f\n", w.damping, w.colgate_k,
                    w.linear_k, w.linear_k_no_delay, w.k_off, w.k_pc);
      }
    }
    std::printf("verdict: %s\n", r->why.c_str());
  }
  if (!cmd.csv.empty()) {
    if (auto w = app::writeFile(cmd.csv, toCsv(r->series)); !w) {
      std::fprintf(stderr, "hc-scenario: %s\n", w.error().message.c_str());
      return app::kExitFailure;
    }
  }
  if (!cmd.plot.empty()) {
    app::GnuplotPlot p;
    p.data.push_back({"zwidth.csv", toCsv(r->series)});
    std::string& gp = p.commands;
    gp = "set datafile separator ','\nset key outside right\nset logscale y\nset grid\n"
         "set title 'Z-width of the simulated elbow: largest stable wall K, one cycle of bus "
         "delay'\nset xlabel 'wall damping B [N m s/rad]'\nset ylabel 'K [N m/rad]'\nplot ";
    const char* styles[] = {"dashtype 2", "dashtype 3", "", ""};
    const char* names[] = {"Colgate b > KT/2+|B|", "linear limit", "off", "with PC"};
    for (std::size_t k = 0; k < r->rates.size(); ++k) {
      for (std::size_t s = 0; s < 4; ++s) {
        const std::size_t col = 2 + 4 * k + s;
        gp += (k + s ? ", " : "") + app::strPrintf(
                                        "'zwidth.csv' using 1:($%zu > 0 ? $%zu : 1/0) skip 1 with "
                                        "linespoints lw 2 lc %zu %s title '%s, %g Hz'",
                                        col, col, s + 1, styles[s], names[s], r->rates[k].rate_hz);
      }
    }
    gp += "\n";
    if (auto w = app::renderPng(p, cmd.plot); !w) {
      std::fprintf(stderr, "hc-scenario: %s\n", w.error().withContext("--plot").message.c_str());
      return app::kExitFailure;
    }
  }
  return r->ok ? app::kExitOk : app::kExitFailure;
}

}  // namespace hc::scenario
