#include "hc/app/process.hpp"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

extern char** environ;

namespace hc::app {

namespace {

// posix_spawn's C structures, released on every path.
struct SpawnSetup {
  posix_spawn_file_actions_t actions{};
  posix_spawnattr_t attr{};
  bool have_actions = false;
  bool have_attr = false;

  SpawnSetup() = default;
  SpawnSetup(const SpawnSetup&) = delete;
  SpawnSetup& operator=(const SpawnSetup&) = delete;
  ~SpawnSetup() {
    if (have_actions) posix_spawn_file_actions_destroy(&actions);
    if (have_attr) posix_spawnattr_destroy(&attr);
  }
};

bool isExecutableFile(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(path.c_str(), X_OK) == 0;
}

constexpr const char* kDefaultPath = "/usr/local/bin:/usr/bin:/bin";

// `name` looked up in the directories of `path` (a PATH value), or `name` itself
// when it contains a '/'.
std::optional<std::string> searchPath(std::string_view name, std::string_view path) {
  if (name.empty()) return std::nullopt;
  const std::string n(name);
  if (n.find('/') != std::string::npos) {
    return isExecutableFile(n) ? std::optional<std::string>(n) : std::nullopt;
  }
  std::size_t start = 0;
  while (start <= path.size()) {
    std::size_t end = path.find(':', start);
    if (end == std::string_view::npos) end = path.size();
    // (an empty entry means the current directory)
    const std::string_view dir = end > start ? path.substr(start, end - start) : ".";
    std::string candidate(dir);
    candidate += '/';
    candidate += n;
    if (isExecutableFile(candidate)) return candidate;
    start = end + 1;
  }
  return std::nullopt;
}

std::vector<char*> cStrings(const std::vector<std::string>& v) {
  std::vector<char*> out;
  out.reserve(v.size() + 1);
  for (const std::string& s : v) out.push_back(const_cast<char*>(s.c_str()));
  out.push_back(nullptr);
  return out;
}

}  // namespace

std::string ProcessResult::describe() const {
  if (exited) return "exit code " + std::to_string(exit_code);
  if (signal != 0) {
    const char* name = strsignal(signal);
    return "killed by signal " + std::to_string(signal) + " (" + (name ? name : "?") + ")";
  }
  return "unknown status";
}

std::optional<std::string> findExecutable(std::string_view name) {
  const char* path_env = std::getenv("PATH");
  return searchPath(name, path_env != nullptr ? path_env : kDefaultPath);
}

Expected<ProcessResult> runProcess(const std::vector<std::string>& argv,
                                   const ProcessOptions& options) {
  if (argv.empty() || argv[0].empty()) {
    return fail(StatusCode::kInvalidArgument, "runProcess: empty command");
  }
  const std::string& prog = argv[0];
  SpawnSetup s;
  if (posix_spawn_file_actions_init(&s.actions) != 0) {
    return fail(StatusCode::kInternal, "posix_spawn_file_actions_init failed");
  }
  s.have_actions = true;
  if (posix_spawnattr_init(&s.attr) != 0) {
    return fail(StatusCode::kInternal, "posix_spawnattr_init failed");
  }
  s.have_attr = true;

  // no O_CLOEXEC: these descriptors are the child's stdout and stderr after the exec
  constexpr int kOpenFlags = O_WRONLY | O_CREAT | O_TRUNC;
  if (!options.stdout_path.empty()) {
    posix_spawn_file_actions_addopen(&s.actions, STDOUT_FILENO, options.stdout_path.c_str(),
                                     kOpenFlags, 0644);
  }
  if (!options.stderr_path.empty()) {
    if (options.stderr_path == options.stdout_path) {
      posix_spawn_file_actions_adddup2(&s.actions, STDOUT_FILENO, STDERR_FILENO);
    } else {
      posix_spawn_file_actions_addopen(&s.actions, STDERR_FILENO, options.stderr_path.c_str(),
                                       kOpenFlags, 0644);
    }
  }

  if (!options.working_directory.empty()) {
    // after the opens: their relative paths are the caller's
    if (posix_spawn_file_actions_addchdir_np(&s.actions, options.working_directory.c_str()) != 0) {
      return fail(StatusCode::kInternal, "posix_spawn_file_actions_addchdir_np failed");
    }
  }

  short flags = POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF;
  sigset_t mask;
  sigemptyset(&mask);
  posix_spawnattr_setsigmask(&s.attr, &mask);
  sigset_t defaults;
  sigemptyset(&defaults);
  for (int sig : {SIGINT, SIGTERM, SIGPIPE, SIGCHLD, SIGHUP}) sigaddset(&defaults, sig);
  posix_spawnattr_setsigdefault(&s.attr, &defaults);
  if (options.reset_scheduling) {
    flags |= POSIX_SPAWN_SETSCHEDULER;
    posix_spawnattr_setschedpolicy(&s.attr, SCHED_OTHER);
    sched_param sp{};
    sp.sched_priority = 0;
    posix_spawnattr_setschedparam(&s.attr, &sp);
  }
  posix_spawnattr_setflags(&s.attr, flags);

  std::vector<char*> args = cStrings(argv);
  std::vector<char*> env_ptrs;
  char** env = environ;
  if (options.environment) {
    env_ptrs = cStrings(*options.environment);
    env = env_ptrs.data();
  }

  // With our environment posix_spawnp searches our PATH; with another one the
  // search must follow the child's PATH, so it is done here.
  std::string resolved = prog;
  if (options.environment) {
    std::string_view child_path;
    for (const std::string& kv : *options.environment) {
      if (kv.starts_with("PATH=")) child_path = std::string_view(kv).substr(5);
    }
    const std::optional<std::string> found = searchPath(prog, child_path);
    if (!found) return fail(StatusCode::kUnavailable, "'" + prog + "' was not found in PATH");
    resolved = *found;
  } else if (!options.working_directory.empty()) {
    // a relative PATH entry (or "./prog") would be looked up in the child's directory
    const char* path_env = std::getenv("PATH");
    const std::optional<std::string> found =
        searchPath(prog, path_env != nullptr ? path_env : kDefaultPath);
    if (!found) return fail(StatusCode::kUnavailable, "'" + prog + "' was not found in PATH");
    resolved = *found;
  }
  if (!options.working_directory.empty() && !resolved.starts_with("/")) {
    std::error_code ec;
    const std::filesystem::path abs = std::filesystem::absolute(resolved, ec);
    if (ec) return fail(StatusCode::kIoError, "cannot resolve '" + prog + "': " + ec.message());
    resolved = abs.string();
  }
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, resolved.c_str(), &s.actions, &s.attr, args.data(), env);
  if (rc != 0) {
    if (rc == ENOENT) return fail(StatusCode::kUnavailable, "'" + prog + "' was not found in PATH");
    return fail(StatusCode::kIoError, "cannot start '" + prog + "': " + std::strerror(rc));
  }

  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      return fail(StatusCode::kIoError, "waitpid for '" + prog + "': " + std::strerror(errno));
    }
  }
  ProcessResult r;
  if (WIFEXITED(status)) {
    r.exited = true;
    r.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    r.signal = WTERMSIG(status);
  }
  return r;
}

std::string commandLine(const std::vector<std::string>& argv) {
  std::string out;
  for (const std::string& a : argv) {
    if (!out.empty()) out += ' ';
    const bool plain = !a.empty() && a.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMN"
                                         "OPQRSTUVWXYZ0123456789-_=./,:+@%") == std::string::npos;
    if (plain) {
      out += a;
      continue;
    }
    out += '\'';
    for (char c : a) {
      if (c == '\'') {
        out += "'\\''";
      } else {
        out += c;
      }
    }
    out += '\'';
  }
  return out;
}

}  // namespace hc::app
