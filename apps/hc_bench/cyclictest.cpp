#include "cyclictest.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "hc/app/process.hpp"

namespace hc::bench {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// The whitespace-separated unsigned integers of s; nullopt if any field is not one.
std::optional<std::vector<std::uint64_t>> numbers(std::string_view s) {
  std::vector<std::uint64_t> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    if (i >= s.size()) break;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t') ++j;
    std::uint64_t v = 0;
    const auto [ptr, ec] = std::from_chars(s.data() + i, s.data() + j, v);
    if (ec != std::errc() || ptr != s.data() + j) return std::nullopt;
    out.push_back(v);
    i = j;
  }
  return out;
}

// "# Key: values" -> values, if the comment line has that key.
std::optional<std::string_view> commentValue(std::string_view comment, std::string_view key) {
  if (!comment.starts_with(key)) return std::nullopt;
  std::string_view rest = comment.substr(key.size());
  if (rest.empty() || rest.front() != ':') return std::nullopt;
  return trim(rest.substr(1));
}

}  // namespace

std::uint64_t CyclictestHistogram::inRange() const noexcept {
  std::uint64_t n = 0;
  for (std::uint64_t c : counts) n += c;
  return n;
}

Expected<CyclictestHistogram> parseCyclictestHistogram(std::string_view text) {
  CyclictestHistogram h;
  bool any_bucket = false;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    const std::string_view line = trim(text.substr(pos, eol - pos));
    pos = eol + 1;
    ++line_no;
    if (line.empty()) continue;

    if (line.front() == '#') {
      const std::string_view c = trim(line.substr(1));
      for (std::string_view key :
           {"Total", "Min Latencies", "Avg Latencies", "Max Latencies", "Histogram Overflows"}) {
        const auto value = commentValue(c, key);
        if (!value) continue;
        const auto parsed = numbers(*value);
        if (!parsed || parsed->empty()) {
          return fail(StatusCode::kInvalidArgument, "cyclictest histogram, line " +
                                                        std::to_string(line_no) + ": malformed '" +
                                                        std::string(line) + "'");
        }
        const std::vector<std::uint64_t>& v = *parsed;
        if (key == "Total") {
          h.total_line = std::uint64_t{0};
          for (std::uint64_t x : v) *h.total_line += x;
        } else if (key == "Min Latencies") {
          h.min_us = static_cast<std::int64_t>(*std::min_element(v.begin(), v.end()));
        } else if (key == "Avg Latencies") {
          h.avg_us = static_cast<std::int64_t>(v.front());
        } else if (key == "Max Latencies") {
          h.max_us = static_cast<std::int64_t>(*std::max_element(v.begin(), v.end()));
        } else {
          h.overflows = 0;
          for (std::uint64_t x : v) h.overflows += x;
        }
      }
      continue;  // other comments ("# Histogram", "# Thread 0: ...") carry nothing we use
    }

    const auto n = numbers(line);
    if (!n || n->size() < 2) {
      return fail(StatusCode::kInvalidArgument,
                  "cyclictest histogram, line " + std::to_string(line_no) +
                      ": expected 'LATENCY_US COUNT...', got '" + std::string(line) + "'");
    }
    const std::uint64_t bucket = (*n)[0];
    if (bucket > 100'000'000) {
      return fail(StatusCode::kInvalidArgument, "cyclictest histogram, line " +
                                                    std::to_string(line_no) + ": bucket " +
                                                    std::to_string(bucket) + " us is implausible");
    }
    if (h.counts.size() <= bucket) h.counts.resize(static_cast<std::size_t>(bucket) + 1, 0);
    for (std::size_t t = 1; t < n->size(); ++t)
      h.counts[static_cast<std::size_t>(bucket)] += (*n)[t];
    any_bucket = true;
  }
  if (!any_bucket) {
    return fail(StatusCode::kInvalidArgument, "cyclictest histogram: no histogram lines found");
  }
  return h;
}

CtValue cyclictestPercentile(const CyclictestHistogram& h, double q) {
  const std::uint64_t total = h.samples();
  if (total == 0) return {};
  if (!(q < 1.0)) return cyclictestMax(h);
  if (q < 0.0) q = 0.0;
  auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total)));
  if (rank == 0) rank = 1;
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < h.counts.size(); ++i) {
    seen += h.counts[i];
    if (seen >= rank) return {static_cast<std::int64_t>(i), false};
  }
  return {h.limitUs(), true};
}

CtValue cyclictestMax(const CyclictestHistogram& h) {
  if (h.max_us) return {*h.max_us, false};
  if (h.overflows > 0) return {h.limitUs(), true};
  for (std::size_t i = h.counts.size(); i-- > 0;) {
    if (h.counts[i] != 0) return {static_cast<std::int64_t>(i), false};
  }
  return {};
}

std::int64_t cyclictestHistLimitUs(std::int64_t period_us) noexcept {
  return std::clamp<std::int64_t>(2 * period_us, 10'000, 100'000);
}

std::vector<std::string> cyclictestArgv(const CyclictestParams& p, const std::string& histfile) {
  std::vector<std::string> a = {"cyclictest", "-q",
                                "-m",         "-t1",
                                "-i",         std::to_string(p.period_us),
                                "-D",         std::to_string(p.duration_s)};
  if (p.prio > 0) {
    a.push_back("-p");
    a.push_back(std::to_string(p.prio));
  }
  if (p.cpu) {
    a.push_back("-a");
    a.push_back(std::to_string(*p.cpu));
  }
  a.push_back("-h");
  a.push_back(std::to_string(p.hist_limit_us));
  a.push_back("--histfile=" + histfile);
  return a;
}

Expected<CyclictestRun> runCyclictest(const CyclictestParams& p, const app::TempDir& tmp) {
  if (!app::findExecutable("cyclictest")) {
    return fail(StatusCode::kUnavailable,
                "cyclictest is not installed (not found in PATH): install rt-tests, e.g. "
                "'apt-get install rt-tests'");
  }
  CyclictestRun run;
  const std::string histfile = tmp.file("cyclictest-hist.txt");
  const std::string logfile = tmp.file("cyclictest.log");
  run.argv = cyclictestArgv(p, histfile);

  app::ProcessOptions opts;
  opts.stdout_path = logfile;
  opts.stderr_path = logfile;
  auto result = app::runProcess(run.argv, opts);
  if (!result) return fail(result.error().withContext("cyclictest"));
  if (auto log = app::readFile(logfile)) run.log = std::move(*log);
  if (!result->success()) {
    return fail(StatusCode::kUnavailable, "cyclictest failed (" + result->describe() +
                                              "): " + app::commandLine(run.argv) +
                                              "\n--- its output ---\n" + run.log);
  }
  run.dma_latency_set = run.log.find("cpu_dma_latency set to 0") != std::string::npos;

  auto text = app::readFile(histfile);
  if (!text) return fail(text.error().withContext("cyclictest ran but wrote no histogram"));
  auto hist = parseCyclictestHistogram(*text);
  if (!hist) return fail(hist.error());
  if (hist->samples() == 0) {
    return fail(StatusCode::kUnavailable, "cyclictest ran but recorded no samples");
  }
  run.hist = std::move(*hist);
  return run;
}

}  // namespace hc::bench
