#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "hc/app/text.hpp"

namespace hc::bench {

namespace {

constexpr double kLinearLimitUs = 1000.0;  // 1 µs bins below, log bins above
constexpr int kLogBinsPerDecade = 20;

// Bin index: k for [k, k + 1) µs below 1 ms; 1000 + j for the j-th log bin above.
long binIndex(double us) {
  if (us < kLinearLimitUs) return static_cast<long>(std::floor(us < 0.0 ? 0.0 : us));
  const double j = std::floor(kLogBinsPerDecade * std::log10(us / kLinearLimitUs));
  return static_cast<long>(kLinearLimitUs) + static_cast<long>(j);
}

PlotBin binOf(long index) {
  if (index < static_cast<long>(kLinearLimitUs)) {
    return {static_cast<double>(index), static_cast<double>(index) + 1.0, 0};
  }
  const double j = static_cast<double>(index - static_cast<long>(kLinearLimitUs));
  return {kLinearLimitUs * std::pow(10.0, j / kLogBinsPerDecade),
          kLinearLimitUs * std::pow(10.0, (j + 1.0) / kLogBinsPerDecade), 0};
}

// A gnuplot string in double quotes ("\n" stays a line break).
std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// A file name in single quotes (no escapes in gnuplot's single-quoted strings but '').
std::string pathQuoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    out += c;
    if (c == '\'') out += '\'';
  }
  return out + "'";
}

// Two gnuplot data sets: the outline of the bins (a blank line breaks it at empty
// bins), then the bins' centres.
std::string plotData(const std::vector<PlotBin>& bins) {
  constexpr double kMinX = 0.5;  // the [0, 1) µs bin starts here on the log axis
  std::string out = "# outline: latency_us count\n";
  for (std::size_t k = 0; k < bins.size(); ++k) {
    const PlotBin& b = bins[k];
    if (k > 0 && bins[k - 1].upper_us < b.lower_us * (1.0 - 1e-9)) out += "\n";
    out += app::strPrintf("%.6g %llu\n%.6g %llu\n", std::max(b.lower_us, kMinX),
                          static_cast<unsigned long long>(b.count), b.upper_us,
                          static_cast<unsigned long long>(b.count));
  }
  out += "\n\n# centres (geometric, as the x axis is logarithmic): latency_us count\n";
  for (const PlotBin& b : bins) {
    out += app::strPrintf("%.6g %llu\n", std::sqrt(std::max(b.lower_us, kMinX) * b.upper_us),
                          static_cast<unsigned long long>(b.count));
  }
  return out;
}

bool isPng(const std::string& path) {
  auto data = app::readFile(path);
  return data && data->size() > 8 && data->compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

}  // namespace

std::vector<PlotBin> regroupBins(const std::vector<PlotBin>& fine) {
  std::map<long, std::uint64_t> coarse;
  for (const PlotBin& b : fine) {
    if (b.count == 0) continue;
    coarse[binIndex(0.5 * (b.lower_us + b.upper_us))] += b.count;
  }
  std::vector<PlotBin> out;
  out.reserve(coarse.size());
  for (const auto& [index, count] : coarse) {
    PlotBin b = binOf(index);
    b.count = count;
    out.push_back(b);
  }
  return out;
}

std::vector<PlotBin> plotBins(const LatencyHistogram& h) {
  std::vector<PlotBin> fine;
  for (std::size_t i = 0; i < LatencyHistogram::kTrackedBuckets; ++i) {
    const std::uint64_t n = h.bucketCount(i);
    if (n == 0) continue;
    fine.push_back({static_cast<double>(LatencyHistogram::bucketLowerNs(i)) * 1e-3,
                    static_cast<double>(LatencyHistogram::bucketUpperNs(i)) * 1e-3, n});
  }
  return regroupBins(fine);
}

std::vector<PlotBin> plotBins(const CyclictestHistogram& h) {
  std::vector<PlotBin> fine;
  for (std::size_t i = 0; i < h.counts.size(); ++i) {
    if (h.counts[i] == 0) continue;
    fine.push_back({static_cast<double>(i), static_cast<double>(i) + 1.0, h.counts[i]});
  }
  return regroupBins(fine);
}

std::string gnuplotScript(const PlotSpec& spec, const std::vector<std::string>& data_files) {
  static const char* const kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd"};
  std::string s;
  s += "set terminal pngcairo size 1280,720 noenhanced font 'DejaVu Sans,11'\n";
  s += "set output " + pathQuoted(spec.output_path) + "\n";
  s += "set title " + quoted(spec.title) + "\n";
  s += "set xlabel 'wake-up latency [us] (1 us bins below 1 ms, 20 log bins per decade above)'\n";
  s += "set ylabel 'cycles per bin'\n";
  s += "set logscale xy\n";
  s += "set yrange [0.8:*]\n";
  s += "set grid xtics ytics mxtics\n";
  s += "set key top right box opaque\n";
  s += "set format x '%g'\n";
  s += "set format y '%g'\n";
  std::string plot;
  for (std::size_t i = 0; i < spec.series.size() && i < data_files.size(); ++i) {
    if (spec.series[i].bins.empty()) continue;
    plot += plot.empty() ? "plot " : ", \\\n     ";
    // index 0: the bins' outline (x, count); index 1: a marker at each bin's centre
    const std::string file = pathQuoted(data_files[i]);
    const std::string color = std::string("lc rgb '") + kColors[i % 4] + "'";
    plot += file + " index 0 using 1:2 with lines lw 2 " + color + " title " +
            quoted(spec.series[i].title) + ", \\\n     " + file +
            " index 1 using 1:2 with points pt 7 ps 0.6 " + color + " notitle";
  }
  if (plot.empty())
    plot = "set label 'no samples' at graph 0.5, graph 0.5 center\nplot NaN notitle";
  s += plot + "\n";
  return s;
}

Expected<void> renderPlot(const PlotSpec& spec) {
  if (!app::findExecutable("gnuplot")) {
    return fail(StatusCode::kUnavailable,
                "gnuplot is not installed (not found in PATH): install it, e.g. "
                "'apt-get install gnuplot-nox'");
  }
  auto tmp = app::TempDir::create("hc-bench-plot-");
  if (!tmp) return fail(tmp.error());

  std::vector<std::string> files;
  for (std::size_t i = 0; i < spec.series.size(); ++i) {
    files.push_back(tmp->file("series" + std::to_string(i) + ".dat"));
    if (auto w = app::writeFile(files.back(), plotData(spec.series[i].bins)); !w) {
      return fail(w.error());
    }
  }
  const std::string script_path = tmp->file("plot.gp");
  if (auto w = app::writeFile(script_path, gnuplotScript(spec, files)); !w) return fail(w.error());

  const std::string log_path = tmp->file("gnuplot.log");
  app::ProcessOptions opts;
  opts.stdout_path = log_path;
  opts.stderr_path = log_path;
  std::remove(spec.output_path.c_str());  // so that a stale PNG cannot pass for a new one
  auto r = app::runProcess({"gnuplot", script_path}, opts);
  if (!r) return fail(r.error().withContext("gnuplot"));
  if (!r->success() || !isPng(spec.output_path)) {
    auto log = app::readFile(log_path);
    return fail(StatusCode::kUnavailable,
                "gnuplot failed (" + r->describe() + ") to write the PNG '" + spec.output_path +
                    "'\n--- its output ---\n" + (log ? *log : std::string()));
  }
  return {};
}

}  // namespace hc::bench
