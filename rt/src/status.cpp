#include "hc/rt/status.hpp"

namespace hc {

const char* statusCodeName(StatusCode code) noexcept {
  switch (code) {
    case StatusCode::kOk:
      return "ok";
    case StatusCode::kInvalidArgument:
      return "invalid_argument";
    case StatusCode::kOutOfRange:
      return "out_of_range";
    case StatusCode::kCapacityExceeded:
      return "capacity_exceeded";
    case StatusCode::kFull:
      return "full";
    case StatusCode::kEmpty:
      return "empty";
    case StatusCode::kTimeout:
      return "timeout";
    case StatusCode::kOverrun:
      return "overrun";
    case StatusCode::kSafeState:
      return "safe_state";
    case StatusCode::kPermissionDenied:
      return "permission_denied";
    case StatusCode::kUnavailable:
      return "unavailable";
    case StatusCode::kIoError:
      return "io_error";
    case StatusCode::kNotReady:
      return "not_ready";
    case StatusCode::kInternal:
      return "internal";
  }
  return "unknown";
}

}  // namespace hc
