#pragma once
/// Files for the hc-* programs: whole-file read and write with error messages
/// that name the file, a writability check to fail before a long run rather than
/// after it, and a temporary directory removed with everything in it. Setup only.

#include <string>
#include <string_view>

#include "hc/rt/expected.hpp"

namespace hc::app {

/// Writes `content` to `path` (created or truncated).
Expected<void> writeFile(const std::string& path, std::string_view content);

/// Reads all of `path`.
Expected<std::string> readFile(const std::string& path);

/// Checks, without creating it, that `path` could be written: its directory
/// exists and is writable, and `path` is not a directory.
Expected<void> checkWritable(const std::string& path);

/// A fresh directory under $TMPDIR (or the system's temporary directory), removed
/// recursively when the object goes away.
class TempDir {
 public:
  /// Creates "<tmp>/<prefix>XXXXXX".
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
