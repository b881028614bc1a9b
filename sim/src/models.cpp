#include "hc/sim/models.hpp"

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "hc/sim/urdf.hpp"

#ifndef HC_MODELS_DIR_BUILD
#define HC_MODELS_DIR_BUILD ""
#endif
#ifndef HC_MODELS_DIR_INSTALL
#define HC_MODELS_DIR_INSTALL ""
#endif

namespace hc::sim {
namespace {

struct Candidate {
  std::string dir;
  const char* what;
};

std::vector<Candidate> candidates() {
  std::vector<Candidate> out;
  if (const char* env = std::getenv("HC_MODELS_DIR"); env && *env) {
    out.push_back({env, "$HC_MODELS_DIR"});
  }
  out.push_back({HC_MODELS_DIR_BUILD, "the source tree"});
  out.push_back({HC_MODELS_DIR_INSTALL, "the install prefix"});
  return out;
}

bool isDir(const std::string& d) {
  std::error_code ec;
  return !d.empty() && std::filesystem::is_directory(d, ec);
}

std::string lookedIn() {
  std::string s = std::getenv("HC_MODELS_DIR") ? "" : "$HC_MODELS_DIR (unset)";
  for (const Candidate& c : candidates()) {
    s += (s.empty() ? "" : ", ") + (c.dir.empty() ? std::string("(none)") : c.dir) + " (" + c.what +
         (isDir(c.dir) ? "" : ", missing") + ")";
  }
  return s;
}

}  // namespace

std::string modelsDir() {
  for (const Candidate& c : candidates()) {
    if (isDir(c.dir)) return c.dir;
  }
  return {};
}

Expected<std::string> modelPath(std::string_view file_name) {
  const std::string dir = modelsDir();
  if (dir.empty()) {
    return fail(StatusCode::kUnavailable,
                "shipped model " + std::string(file_name) +
                    ": no models directory found; looked in " + lookedIn() +
                    ". Set HC_MODELS_DIR to the directory holding the .urdf files");
  }
  const std::string path = (std::filesystem::path(dir) / file_name).string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return fail(StatusCode::kUnavailable,
                "shipped model " + std::string(file_name) + ": " + path +
                    " does not exist; looked in " + lookedIn() +
                    ". Set HC_MODELS_DIR to the directory holding the .urdf files");
  }
  return path;
}

Expected<Model> loadHumanoid(double scale) {
  Expected<std::string> path = modelPath(kHumanoidUrdf);
  if (!path) return fail(std::move(path).error());
  UrdfOptions options;
  options.free_floating_root = true;
  options.scale = scale;
  return loadUrdfFile(*path, options);
}

Expected<Model> loadExo4() {
  Expected<std::string> path = modelPath(kExo4Urdf);
  if (!path) return fail(std::move(path).error());
  return loadUrdfFile(*path);
}

}  // namespace hc::sim
