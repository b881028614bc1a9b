#pragma once
/// Status (RT-safe result of a cycle call) and Error (setup-phase failure with a
/// message a person can act on).
///
/// `Status` is a code plus a pointer to a static, NUL-terminated string: copying
/// it never allocates, so the cycle can return it. `Error` owns a `std::string`
/// and belongs to the setup phase only.

#include <cstdint>
#include <string>
#include <utility>

namespace hc {

/// Broad classes of outcome, shared by Status and Error.
enum class StatusCode : std::uint16_t {
  kOk = 0,
  kInvalidArgument,   ///< bad input (NaN target, out-of-range parameter, malformed file)
  kOutOfRange,        ///< a value outside a configured limit
  kCapacityExceeded,  ///< a fixed capacity (kMax*) would be exceeded
  kFull,              ///< a ring or container is full right now (try again later)
  kEmpty,             ///< nothing to read right now
  kTimeout,           ///< a deadline or a watchdog expired
  kOverrun,           ///< a cycle or phase exceeded its time budget
  kSafeState,         ///< a safe state was requested or is active
  kPermissionDenied,  ///< the OS refused (limits, capabilities)
  kUnavailable,       ///< a resource or device is absent
  kIoError,           ///< an OS call failed
  kNotReady,          ///< called in the wrong state or before setup finished
  kInternal,          ///< a broken invariant (a bug)
};

/// Stable lowercase name of a code, e.g. "invalid_argument". RT-safe.
const char* statusCodeName(StatusCode code) noexcept;

/// Result of an RT-safe call: a code and a static explanation. RT-safe.
class [[nodiscard]] Status {
 public:
  constexpr Status() noexcept = default;
  /// `what` must be a string literal (or otherwise outlive every copy).
  constexpr Status(StatusCode code, const char* what) noexcept : code_(code), what_(what) {}

  static constexpr Status ok() noexcept { return {}; }

  constexpr bool isOk() const noexcept { return code_ == StatusCode::kOk; }
  constexpr explicit operator bool() const noexcept { return isOk(); }
  constexpr StatusCode code() const noexcept { return code_; }
  constexpr const char* what() const noexcept { return what_; }

  friend constexpr bool operator==(const Status& a, const Status& b) noexcept {
    return a.code_ == b.code_;
  }

 private:
  StatusCode code_ = StatusCode::kOk;
  const char* what_ = "ok";
};

/// A setup-phase failure: what went wrong, where, and what to do about it.
/// Setup only (owns a std::string).
struct Error {
  StatusCode code = StatusCode::kInternal;
  std::string message;

  Error() = default;
  Error(StatusCode c, std::string msg) : code(c), message(std::move(msg)) {}
  /// An Error from an RT Status, for setup code that calls cycle functions.
  explicit Error(const Status& s) : code(s.code()), message(s.what()) {}

  /// Prefixes context, e.g. `err.withContext("scene.yaml")` -> "scene.yaml: ...".
  Error withContext(const std::string& context) const {
    return Error(code, context + ": " + message);
  }
};

}  // namespace hc
