#include "hc/app/file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <vector>

namespace hc::app {

namespace {

Error ioError(const std::string& what, const std::string& path, int err) {
  return Error(StatusCode::kIoError, what + " '" + path + "': " + std::strerror(err));
}

const char* fileKind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

std::string mib(std::size_t bytes) {
  return std::to_string(bytes >> 20) + " MiB" +
         ((bytes & ((std::size_t{1} << 20) - 1)) != 0 ? " (" + std::to_string(bytes) + " bytes)"
                                                      : std::string());
}

// What is wrong with `st` as an input file, or empty.
std::string checkInput(const std::string& path, const struct stat& st, std::size_t max_bytes) {
  if (!S_ISREG(st.st_mode)) {
    return "cannot read '" + path + "': it is " + fileKind(st.st_mode) + ", not a regular file";
  }
  if (st.st_size < 0 || static_cast<std::uintmax_t>(st.st_size) > max_bytes) {
    return "cannot read '" + path + "': it has " + std::to_string(st.st_size) +
           " bytes, more than the " + mib(max_bytes) + " an input file may have";
  }
  return {};
}

// Closes a descriptor on every path.
struct Fd {
  int fd = -1;
  Fd() = default;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

Expected<void> writeFile(const std::string& path, std::string_view content) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return fail(ioError("cannot write", path, errno));
  const std::size_t n = std::fwrite(content.data(), 1, content.size(), f);
  const int write_err = n == content.size() ? 0 : errno;
  const int close_rc = std::fclose(f);
  if (write_err != 0) return fail(ioError("error writing", path, write_err));
  if (close_rc != 0) return fail(ioError("error writing", path, errno));
  return {};
}

Expected<std::string> readFile(const std::string& path, std::size_t max_bytes) {
  if (path.empty()) return fail(Error(StatusCode::kInvalidArgument, "empty input file name"));
  // stat first: opening a FIFO for reading blocks until a writer comes, and a
  // device such as /dev/zero never ends
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return fail(ioError("cannot read", path, errno));
  if (std::string why = checkInput(path, st, max_bytes); !why.empty()) {
    return fail(Error(StatusCode::kInvalidArgument, std::move(why)));
  }
  // O_NONBLOCK: what was checked may be swapped for a FIFO before the open
  Fd f;
  f.fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (f.fd < 0) return fail(ioError("cannot read", path, errno));
  if (::fstat(f.fd, &st) != 0) return fail(ioError("cannot read", path, errno));
  if (std::string why = checkInput(path, st, max_bytes); !why.empty()) {
    return fail(Error(StatusCode::kInvalidArgument, std::move(why)));
  }
  std::string out;
  out.reserve(static_cast<std::size_t>(st.st_size));
  char buf[1 << 16];
  while (true) {
    const ssize_t n = ::read(f.fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(ioError("error reading", path, errno));
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    if (out.size() > max_bytes) {  // it grew while being read
      return fail(
          Error(StatusCode::kInvalidArgument, "cannot read '" + path + "': it grew beyond the " +
                                                  mib(max_bytes) + " an input file may have"));
    }
  }
  return out;
}

Expected<void> checkWritable(const std::string& path) {
  if (path.empty()) return fail(Error(StatusCode::kInvalidArgument, "empty output file name"));
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    return fail(Error(StatusCode::kInvalidArgument, "'" + path + "' is a directory"));
  }
  const std::filesystem::path p(path);
  const std::string parent = p.parent_path().string();
  const std::string dir = parent.empty() ? std::string(".") : parent;
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    return fail(Error(StatusCode::kInvalidArgument,
                      "cannot write '" + path + "': directory '" + dir + "' does not exist"));
  }
  if (::access(dir.c_str(), W_OK) != 0) return fail(ioError("cannot write into", dir, errno));
  return {};
}

Expected<TempDir> TempDir::create(std::string_view prefix) {
  std::string base;
  if (const char* t = std::getenv("TMPDIR"); t != nullptr && *t != '\0') {
    base = t;
  } else {
    std::error_code ec;
    base = std::filesystem::temp_directory_path(ec).string();
    if (ec || base.empty()) base = "/tmp";
  }
  // absolute: a child process started in it (gnuplot) must find the same files
  std::error_code abs_ec;
  const std::filesystem::path abs = std::filesystem::absolute(base, abs_ec);
  if (!abs_ec) base = abs.lexically_normal().string();
  while (base.size() > 1 && base.back() == '/') base.pop_back();
  std::string templ = base + "/" + std::string(prefix) + "XXXXXX";
  std::vector<char> buf(templ.begin(), templ.end());
  buf.push_back('\0');
  if (::mkdtemp(buf.data()) == nullptr) {
    return fail(ioError("cannot create a temporary directory", templ, errno));
  }
  return TempDir(std::string(buf.data()));
}

TempDir& TempDir::operator=(TempDir&& other) noexcept {
  if (this != &other) {
    remove();
    path_ = std::move(other.path_);
    other.path_.clear();
  }
  return *this;
}

TempDir::~TempDir() { remove(); }

std::string TempDir::file(std::string_view name) const { return path_ + "/" + std::string(name); }

void TempDir::remove() noexcept {
  if (path_.empty()) return;
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
  path_.clear();
}

}  // namespace hc::app
