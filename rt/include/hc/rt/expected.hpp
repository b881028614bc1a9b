#pragma once
/// Expected<T, E>: a value or an error, for setup-phase functions (C++20 has no
/// std::expected). Setup only when E = hc::Error (it owns a string); the type
/// itself never allocates.

#include <cstdio>
#include <cstdlib>
#include <type_traits>
#include <utility>
#include <variant>

#include "hc/rt/status.hpp"

namespace hc {

/// Wraps an error so that `return Unexpected(err);` builds a failed Expected.
template <class E>
class Unexpected {
 public:
  explicit Unexpected(E e) : error_(std::move(e)) {}
  E& error() & { return error_; }
  E&& error() && { return std::move(error_); }

 private:
  E error_;
};

template <class E>
Unexpected(E) -> Unexpected<E>;

/// Shorthand for the common case: `return fail(StatusCode::kInvalidArgument, "...")`.
inline Unexpected<Error> fail(StatusCode code, std::string message) {
  return Unexpected<Error>(Error(code, std::move(message)));
}
inline Unexpected<Error> fail(Error e) { return Unexpected<Error>(std::move(e)); }

namespace detail {
[[noreturn]] inline void badExpectedAccess(const char* what) noexcept {
  std::fprintf(stderr, "hc::Expected: %s\n", what);
  std::abort();
}
template <class E>
const char* errorText(const E&) noexcept {
  return "value() called on an Expected that holds an error";
}
inline const char* errorText(const Error& e) noexcept { return e.message.c_str(); }
}  // namespace detail

template <class T, class E = Error>
class [[nodiscard]] Expected {
 public:
  using value_type = T;
  using error_type = E;

  template <class U = T, class = std::enable_if_t<std::is_constructible_v<T, U&&>>>
  Expected(U&& v) : storage_(std::in_place_index<0>, std::forward<U>(v)) {}  // NOLINT
  template <class G>
  Expected(Unexpected<G> u)  // NOLINT
      : storage_(std::in_place_index<1>, std::move(u).error()) {}

  bool hasValue() const noexcept { return storage_.index() == 0; }
  explicit operator bool() const noexcept { return hasValue(); }

  /// The value; aborts with the error's message if there is none (a bug in the caller).
  T& value() & {
    check();
    return *std::get_if<0>(&storage_);
  }
  const T& value() const& {
    check();
    return *std::get_if<0>(&storage_);
  }
  T&& value() && {
    check();
    return std::move(*std::get_if<0>(&storage_));
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const E& error() const& {
    if (hasValue()) detail::badExpectedAccess("error() called on an Expected that holds a value");
    return *std::get_if<1>(&storage_);
  }
  E&& error() && {
    if (hasValue()) detail::badExpectedAccess("error() called on an Expected that holds a value");
    return std::move(*std::get_if<1>(&storage_));
  }

 private:
  void check() const noexcept {
    if (!hasValue()) detail::badExpectedAccess(detail::errorText(*std::get_if<1>(&storage_)));
  }
  std::variant<T, E> storage_;
};

/// Expected<void, E>: success or an error.
template <class E>
class [[nodiscard]] Expected<void, E> {
 public:
  Expected() = default;
  template <class G>
  Expected(Unexpected<G> u) : error_(std::move(u).error()), ok_(false) {}  // NOLINT

  bool hasValue() const noexcept { return ok_; }
  explicit operator bool() const noexcept { return ok_; }
  void value() const {
    if (!ok_) detail::badExpectedAccess(detail::errorText(error_));
  }
  const E& error() const& {
    if (ok_) detail::badExpectedAccess("error() called on an Expected that holds a value");
    return error_;
  }

 private:
  E error_{};
  bool ok_ = true;
};

}  // namespace hc
