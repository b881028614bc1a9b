#pragma once
/// PNG plots drawn by gnuplot run as a child process, so that no string of the
/// user's (a control point's name, an output path) or of the environment (a
/// $TMPDIR) ever reaches gnuplot's parser unescaped: a gnuplot script can run
/// shell commands (system(), backquotes inside double-quoted strings), so
///  - gnuplot runs in a fresh private temporary directory and reads and writes
///    only files of generated names there: its data files, and the PNG
///    kGnuplotOutputName, which is checked and then copied to the user's path by
///    this code;
///  - every text put in a script (titles, labels) goes through gnuplotString(),
///    which makes it a string that gnuplot takes literally.
/// A failed plot is an error that names the output file. Setup only.

#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::app {

/// The PNG the script writes, in gnuplot's working directory (set by renderPng:
/// the script must not set the terminal or the output itself).
inline constexpr const char* kGnuplotOutputName = "plot.png";

/// `text` as a gnuplot string expression that gnuplot takes literally: single-
/// quoted pieces (no escapes, no backquote substitution, no macros inside them;
/// a quote is doubled), joined by ."\n". at line breaks. Other control characters
/// (tab, carriage return, ...) are refused (kInvalidArgument naming `what`).
Expected<std::string> gnuplotString(std::string_view text, std::string_view what);

/// A data file of a plot: its name (letters, digits, '_', '-', '.'; the script
/// names it in single quotes) and its content.
struct GnuplotData {
  std::string name;
  std::string content;
};

struct GnuplotPlot {
  int width_px = 1280;
  int height_px = 720;
  /// The script after the terminal and output lines, which renderPng writes.
  std::string commands;
  std::vector<GnuplotData> data;
};

/// The whole script: the terminal (pngcairo, or the plain png terminal when
/// `cairo` is false), the output kGnuplotOutputName, then plot.commands. Pure.
std::string gnuplotScript(const GnuplotPlot& plot, bool cairo = true);

/// Draws `plot` and writes the PNG to `output_path`. gnuplot runs in a private
/// temporary directory (falling back to the plain png terminal if pngcairo is
/// missing); its exit status and its PNG are checked. Errors: kUnavailable
/// (gnuplot not installed, or it failed: its output is in the message),
/// kIoError (the PNG could not be written to output_path), each naming
/// output_path.
Expected<void> renderPng(const GnuplotPlot& plot, const std::string& output_path);

}  // namespace hc::app
