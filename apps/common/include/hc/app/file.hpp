#pragma once
/// Files for the hc-* programs: whole-file read and write with error messages
/// that name the file, a writability check to fail before a long run rather than
/// after it, and a temporary directory removed with everything in it. Setup only.

#include <cstddef>
#include <string>
#include <string_view>

#include "hc/rt/expected.hpp"

namespace hc::app {

/// Writes `content` to `path` (created or truncated).
Expected<void> writeFile(const std::string& path, std::string_view content);

/// The most an input file (a scene, a URDF, a log read back) may hold: 16 MiB.
/// The programs' inputs are a few kB; the cap stops /dev/zero-like files before
/// they fill the memory.
inline constexpr std::size_t kMaxInputFileBytes = std::size_t{16} << 20;

/// Reads all of `path`, which must be a regular file (not a directory, FIFO,
/// device or socket: checked before it is opened, and again on the opened file,
/// which is opened non-blocking so that a FIFO swapped in between cannot hang the
/// program) of at most `max_bytes`. Errors (kIoError, kInvalidArgument for what is
/// not a regular file or too big) name the file.
Expected<std::string> readFile(const std::string& path, std::size_t max_bytes = kMaxInputFileBytes);

/// Checks, without creating it, that `path` could be written: its directory
/// exists and is writable, and `path` is not a directory.
Expected<void> checkWritable(const std::string& path);

/// A fresh directory under $TMPDIR (or the system's temporary directory), removed
/// recursively when the object goes away.
class TempDir {
 public:
  /// Creates "<tmp>/<prefix>XXXXXX" (mode 0700), an absolute path.
  static Expected<TempDir> create(std::string_view prefix);

  TempDir(TempDir&& other) noexcept : path_(std::move(other.path_)) { other.path_.clear(); }
  TempDir& operator=(TempDir&& other) noexcept;
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir();

  const std::string& path() const noexcept { return path_; }
  /// path() + "/" + name.
  std::string file(std::string_view name) const;

 private:
  explicit TempDir(std::string path) : path_(std::move(path)) {}
  void remove() noexcept;
  std::string path_;
};

}  // namespace hc::app
