#include "hc/app/file.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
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

Expected<std::string> readFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return fail(ioError("cannot read", path, errno));
  std::string out;
  char buf[1 << 16];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  const bool bad = std::ferror(f) != 0;
  const int err = errno;
  std::fclose(f);
  if (bad) return fail(ioError("error reading", path, err));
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
