#pragma once
/// Command-line helpers shared by the hc-* programs: a reader over the arguments
/// ("--name value", "--name=value", flags, positionals) and strict parsing of
/// option values. Every error is an hc::Error with StatusCode::kInvalidArgument
/// whose message names the option; the programs exit with kExitUsage on them.
/// An option given twice and an empty value are errors of the reader itself, so
/// every program refuses them alike. Setup only (allocates).

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::app {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;  ///< the run failed (a tool missing, a write failed, ...)
inline constexpr int kExitUsage = 2;    ///< bad command line

/// One command-line token.
struct Arg {
  std::string text;                         ///< as given
  std::string name;                         ///< "--name" (before any '='); empty: a positional
  std::optional<std::string> inline_value;  ///< what followed '=' in "--name=value"

  bool isOption() const noexcept { return !name.empty(); }
};

/// Walks a list of arguments front to back.
class ArgReader {
 public:
  explicit ArgReader(std::vector<std::string> args) : args_(std::move(args)) {}

  bool done() const noexcept { return pos_ >= args_.size(); }
  /// The next token; call only while !done().
  Arg next();
  /// The value of option `arg`: its inline value, else the next argument. Fails if
  /// there is none, if it is empty ("--x=", "--x ''"), if the next argument is
  /// itself an option ("--x"), or if option `arg` was already taken (given twice).
  Expected<std::string> value(const Arg& arg);
  /// Fails if flag `arg` was given an inline value ("--flag=x"), or given twice.
  Expected<void> flag(const Arg& arg);
  /// flag(arg), then `out = value` (unchanged on an error).
  Expected<void> flag(const Arg& arg, bool& out, bool value = true);

 private:
  /// Records `arg` as taken; fails if it was taken before.
  Expected<void> takeOnce(const Arg& arg);

  std::vector<std::string> args_;
  std::size_t pos_ = 0;
  std::vector<std::string> taken_;  ///< the options taken so far (their names)
};

/// An error of kind kInvalidArgument (bad command line).
Error usageError(std::string message);

/// Parses all of `text` as a decimal integer in [lo, hi]. Errors name `option`
/// and say whether the text is not an integer or out of range.
Expected<std::int64_t> parseInteger(std::string_view option, std::string_view text, std::int64_t lo,
                                    std::int64_t hi);

/// Parses all of `text` as a finite decimal number ("1e3", "0.25", "-2"). Errors name
/// `option` and say whether the text is not a number or not a finite one ("1e999").
Expected<double> parseReal(std::string_view option, std::string_view text);
/// The same, in [lo, hi]; a number outside is "out of range [lo, hi]".
Expected<double> parseReal(std::string_view option, std::string_view text, double lo, double hi);

/// parseReal(option, text, lo, hi) into `out` (unchanged on an error).
Expected<void> parseRealInto(std::string_view option, std::string_view text, double lo, double hi,
                             double& out);

/// Checks that `text` is one of `choices`; returns it.
Expected<std::string> parseChoice(std::string_view option, std::string_view text,
                                  const std::vector<std::string_view>& choices);

}  // namespace hc::app
