#pragma once
/// The wake-up latency histogram(s) of hc-bench as a PNG, drawn by gnuplot run
/// as a child process on a generated script and data files in a private
/// temporary directory (hc/app/gnuplot.hpp: the output path never reaches
/// gnuplot's parser, the titles only as literal strings). Latency in µs on a log x axis, count per
/// bin on a log y axis. The fine buckets are regrouped into 1 µs bins below 1 ms and 20 log-width
/// bins per decade above, so that both curves are readable on the same axes. Setup only.

#include <cstdint>
#include <string>
#include <vector>

#include "cyclictest.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/histogram.hpp"

namespace hc::bench {

/// Samples in [lower_us, upper_us).
struct PlotBin {
  double lower_us = 0.0;
  double upper_us = 0.0;
  std::uint64_t count = 0;
};

/// Regroups fine bins into the plot's bins (by their midpoint); sorted, empty bins left out.
std::vector<PlotBin> regroupBins(const std::vector<PlotBin>& fine);
/// Our histogram's tracked buckets, regrouped (its overflow bucket, >= 4.29 s, is left out).
std::vector<PlotBin> plotBins(const LatencyHistogram& h);
/// cyclictest's 1 µs buckets, regrouped (its overflows are left out).
std::vector<PlotBin> plotBins(const CyclictestHistogram& h);

struct PlotSeries {
  std::string title;  ///< legend entry
  std::vector<PlotBin> bins;
};

struct PlotSpec {
  std::string output_path;  ///< the PNG
  std::string title;        ///< may hold '\n'
  std::vector<PlotSeries> series;
};

/// The gnuplot commands drawing `spec` (after the terminal and output lines that
/// app::renderPng writes), series i read from the data file named data_files[i]
/// in gnuplot's directory. Fails (kInvalidArgument) on a title that cannot be a
/// literal gnuplot string. Pure.
Expected<std::string> gnuplotScript(const PlotSpec& spec,
                                    const std::vector<std::string>& data_files);

/// Writes the PNG to spec.output_path. Fails (kUnavailable) if gnuplot is not
/// installed or fails, kIoError if the PNG cannot be written; errors name the file.
Expected<void> renderPlot(const PlotSpec& spec);

}  // namespace hc::bench
