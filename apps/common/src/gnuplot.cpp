#include "hc/app/gnuplot.hpp"

#include <string>

#include "hc/app/file.hpp"
#include "hc/app/process.hpp"
#include "hc/app/text.hpp"

namespace hc::app {

namespace {

constexpr const char* kScriptName = "plot.gp";
constexpr const char* kLogName = "gnuplot.log";

bool isGeneratedName(std::string_view name) {
  if (name.empty() || name.front() == '.' || name.size() > 64) return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

bool isPng(std::string_view data) {
  return data.size() > 8 && data.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

}  // namespace

Expected<std::string> gnuplotString(std::string_view text, std::string_view what) {
  std::string out = "'";
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\n') {
      out += "'.\"\\n\".'";  // a line break between two literal pieces
    } else if (u < 0x20 || u == 0x7f) {
      return fail(StatusCode::kInvalidArgument, std::string(what) + ": control character " +
                                                    strPrintf("0x%02x", u) + " in a plot text");
    } else if (c == '\'') {
      out += "''";  // the only escape of a single-quoted gnuplot string
    } else {
      out += c;
    }
  }
  return out + "'";
}

std::string gnuplotScript(const GnuplotPlot& plot, bool cairo) {
  std::string s =
      cairo ? strPrintf(
                  "set terminal pngcairo size %d,%d noenhanced font 'DejaVu "
                  "Sans,11'\n",
                  plot.width_px, plot.height_px)
            : strPrintf("set terminal png size %d,%d noenhanced\n", plot.width_px, plot.height_px);
  s += std::string("set output '") + kGnuplotOutputName + "'\n";
  s += plot.commands;
  if (!s.empty() && s.back() != '\n') s += '\n';
  return s;
}

Expected<void> renderPng(const GnuplotPlot& plot, const std::string& output_path) {
  const std::string where = "the plot '" + output_path + "'";
  const std::optional<std::string> gnuplot = findExecutable("gnuplot");
  if (!gnuplot) {
    return fail(StatusCode::kUnavailable,
                where +
                    ": gnuplot is not installed (not found in PATH): install it, e.g. "
                    "'apt-get install gnuplot-nox'");
  }
  for (const GnuplotData& d : plot.data) {
    if (!isGeneratedName(d.name)) {
      return fail(StatusCode::kInternal, where + ": data file name '" + d.name +
                                             "' is not a generated name ([A-Za-z0-9_.-])");
    }
  }
  auto tmp = TempDir::create("hc-plot-");
  if (!tmp) return fail(tmp.error().withContext(where));
  for (const GnuplotData& d : plot.data) {
    if (auto w = writeFile(tmp->file(d.name), d.content); !w) {
      return fail(w.error().withContext(where));
    }
  }
  ProcessOptions po;
  po.stdout_path = tmp->file(kLogName);
  po.stderr_path = po.stdout_path;
  po.working_directory = tmp->path();
  // (an absolute gnuplot: the child's directory is not ours)
  const std::vector<std::string> argv = {*gnuplot, kScriptName};
  Expected<ProcessResult> r = ProcessResult{};
  std::string log;
  for (const bool cairo : {true, false}) {
    if (auto w = writeFile(tmp->file(kScriptName), gnuplotScript(plot, cairo)); !w) {
      return fail(w.error().withContext(where));
    }
    r = runProcess(argv, po);
    if (!r) return fail(r.error().withContext(where));
    auto l = readFile(po.stdout_path);
    log = l ? *l : std::string();
    // pngcairo may be missing from gnuplot-nox: then the plain png terminal
    if (r->success() || log.find("pngcairo") == std::string::npos) break;
  }
  if (!r->success()) {
    return fail(StatusCode::kUnavailable,
                where + ": gnuplot failed (" + r->describe() + ")\n--- its output ---\n" + log);
  }
  auto png = readFile(tmp->file(kGnuplotOutputName));
  if (!png || !isPng(*png)) {
    return fail(StatusCode::kUnavailable, where + ": gnuplot exited 0 but wrote no PNG" +
                                              (log.empty() ? "" : "\n--- its output ---\n" + log));
  }
  if (auto w = writeFile(output_path, *png); !w) {
    return fail(Error(StatusCode::kIoError, "the plot: " + w.error().message));
  }
  return {};
}

}  // namespace hc::app
