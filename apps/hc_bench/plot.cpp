#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "hc/app/gnuplot.hpp"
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

Expected<std::string> gnuplotScript(const PlotSpec& spec,
                                    const std::vector<std::string>& data_files) {
  static const char* const kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd"};
  auto title = app::gnuplotString(spec.title, "the plot's title");
  if (!title) return fail(title.error());
  std::string s;
  s += "set title " + *title + "\n";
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
    auto file = app::gnuplotString(data_files[i], "a data file name");
    if (!file) return fail(file.error());
    auto series_title = app::gnuplotString(spec.series[i].title, "a series title");
    if (!series_title) return fail(series_title.error());
    plot += plot.empty() ? "plot " : ", \\\n     ";
    // index 0: the bins' outline (x, count); index 1: a marker at each bin's centre
    const std::string color = std::string("lc rgb '") + kColors[i % 4] + "'";
    plot += *file + " index 0 using 1:2 with lines lw 2 " + color + " title " + *series_title +
            ", \\\n     " + *file + " index 1 using 1:2 with points pt 7 ps 0.6 " + color +
            " notitle";
  }
  if (plot.empty())
    plot = "set label 'no samples' at graph 0.5, graph 0.5 center\nplot NaN notitle";
  s += plot + "\n";
  return s;
}

Expected<void> renderPlot(const PlotSpec& spec) {
  app::GnuplotPlot p;
  std::vector<std::string> files;
  for (std::size_t i = 0; i < spec.series.size(); ++i) {
    files.push_back("series" + std::to_string(i) + ".dat");
    p.data.push_back({files.back(), plotData(spec.series[i].bins)});
  }
  auto commands = gnuplotScript(spec, files);
  if (!commands) return fail(commands.error());
  p.commands = std::move(*commands);
  return app::renderPng(p, spec.output_path);
}

}  // namespace hc::bench
