#pragma once
/// A strict YAML reader for the programs' input files (scenes, device files):
/// a schema walks the document with the functions below, and every error names
/// the file, the line and the field, e.g.
///   "devices/exo4-can.yaml:14: joints[2].gear_ratio: must be > 0, got -3".
/// What it enforces for every file:
///  - one document (a second '---' is an error, never silently dropped), nested at
///    most kMaxDepth levels of maps and lists (checked on the parser's events
///    before the tree is built: an alias is one event, alias bombs stay inert);
///  - map keys are scalars, given once; keys outside a map's schema are errors;
///  - types as written: explicit tags are respected (`!!str 0.2` is a string, not
///    a number; a quoted "5" is a string), numbers finite, in range as given;
///  - enums name their choices, lists their lengths;
///  - files: regular only, at most app::kMaxInputFileBytes (app::readFile).
///
/// The schema functions report an error by throwing yaml::Error, which only
/// parseDocument() / parseFile() catch: call them from a schema given to one of
/// those, never elsewhere. The entry points themselves never throw (yaml-cpp's
/// exceptions included) and return Expected. Setup only (allocates).

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hc/rt/expected.hpp"

namespace hc::app::yaml {

inline constexpr int kMaxDepth = 32;  ///< nested maps and lists, at most

/// What the file is, for the messages: "a <kind> file holds one" document,
/// "(a <kind> needs about <typical_depth>)" levels of nesting.
struct DocumentKind {
  std::string kind = "YAML";
  int typical_depth = 6;
};

/// Thrown by Reader::fail with the full message; caught by parseDocument.
struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A node and where it is: its field path ("joints[2].gear_ratio") and its
/// 1-based line (0: unknown).
struct At {
  YAML::Node node;
  std::string path;
  int line = 0;
};

/// The file being read: its name, for every message.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}
  const std::string& source() const noexcept { return source_; }
  /// Throws Error("<source>:<line>: <path>: <what>").
  [[noreturn]] void fail(const At& at, const std::string& what) const;

 private:
  std::string source_;
};

/// "parent.key" (or "key" at the top).
std::string childPath(const std::string& parent, const std::string& key);
/// The node's 1-based line, `fallback` for an undefined node.
int lineOf(const YAML::Node& n, int fallback);
/// How a node reads in a message: "'abc'", "the quoted string \"5\"", "a list", ...
std::string describe(const YAML::Node& n);
/// `s` for a message: printable ASCII as it is, anything else as \xNN, at most
/// 80 characters (a name may hold a line break or a terminal escape).
std::string printable(std::string_view s);
/// "%g" of v.
std::string num(double v);
/// "a, b, c".
std::string joinNames(const std::vector<std::string>& names);

/// The entries of a map, in file order, each with its path and line. Keys must
/// be scalars and unique. A null value's line is its key's.
std::vector<std::pair<std::string, At>> entries(const Reader& r, const At& at);

/// The items of a list, with their paths ("points[3]") and lines.
std::vector<At> items(const Reader& r, const At& at);

/// A map whose keys must be among `allowed` (others are errors naming the allowed).
class MapView {
 public:
  MapView(const Reader& r, At at, std::initializer_list<const char*> allowed);
  MapView(const Reader& r, At at, const std::vector<const char*>& allowed);

  const At& self() const noexcept { return at_; }
  bool has(const char* key) const { return find(key) != nullptr; }
  std::optional<At> get(const char* key) const;
  /// The value, or an error "required but missing" at the map's line.
  At require(const char* key) const;

 private:
  const At* find(const char* key) const;
  const Reader& r_;
  At at_;
  std::vector<std::pair<std::string, At>> entries_;
};

// ---- scalars ----

/// An interval; open ends exclude the bound.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  bool lo_open = true;
  double hi = std::numeric_limits<double>::infinity();
  bool hi_open = true;
};
inline constexpr Range kPositive{0.0, true, std::numeric_limits<double>::infinity(), true};
inline constexpr Range kNonNegative{0.0, false, std::numeric_limits<double>::infinity(), true};
/// [lo, hi].
constexpr Range closed(double lo, double hi) noexcept { return Range{lo, false, hi, false}; }
/// "> 0", ">= 0", "in (0, 1]".
std::string describeRange(const Range& r);

/// Whether `n` is a scalar of YAML core type `core` ("float", "int", "bool",
/// "str"): plain without a tag, or tagged so (a float may be tagged !!int).
bool isScalarOf(const YAML::Node& n, std::string_view core);

/// A finite number.
double number(const Reader& r, const At& at);
/// A finite number within `range`.
double numberIn(const Reader& r, const At& at, const Range& range);
/// An integer (written without a decimal point) in [lo, hi].
std::int64_t integerIn(const Reader& r, const At& at, std::int64_t lo, std::int64_t hi);
/// true / false (yes / no / on / off too).
bool boolean(const Reader& r, const At& at);
/// A string (plain, quoted or tagged !!str).
std::string text(const Reader& r, const At& at);
/// A string that is not empty.
std::string nonEmptyText(const Reader& r, const At& at);
/// A list of numbers (any length).
std::vector<double> numbers(const Reader& r, const At& at);
/// A list of exactly `n` numbers; `layout` says what they are ("[x, y, z] in m").
std::vector<double> numbersOfLength(const Reader& r, const At& at, std::size_t n,
                                    std::string_view layout);

/// One of `options` by name (a plain or !!str scalar; a quoted one is refused,
/// as the scenes always did).
template <class E>
E choice(const Reader& r, const At& at, std::initializer_list<std::pair<const char*, E>> options) {
  std::string list;
  for (const auto& o : options) list += (list.empty() ? "" : ", ") + std::string(o.first);
  if (!isScalarOf(at.node, "str") || at.node.Tag() == "!") {
    r.fail(at, "expected one of " + list + ", got " + describe(at.node));
  }
  for (const auto& o : options) {
    if (at.node.Scalar() == o.first) return o.second;
  }
  r.fail(at, "must be one of " + list + ", got '" + printable(at.node.Scalar()) + "'");
}

// ---- documents ----

/// The schema: reads the document's root (At{root, "", line}); its errors are
/// yaml::Error (Reader::fail). It keeps what it read in its own captures.
using Schema = std::function<void(const Reader& r, const At& root)>;

/// Parses `yaml` (one document, nesting checked), then runs `schema` on its root.
/// An empty document's root is null: the schema says what it needed. Errors:
/// kInvalidArgument "<source>:<line>: ..." (syntax errors with their column),
/// kInternal for anything unexpected. Never throws.
Expected<void> parseDocument(std::string_view yaml, const std::string& source,
                             const DocumentKind& kind, const Schema& schema);

/// Reads `path` (app::readFile: a regular file, at most kMaxInputFileBytes; a
/// read error reads "<kind> file: cannot read ...") and parses it as above.
Expected<void> parseFile(const std::string& path, const DocumentKind& kind, const Schema& schema);

}  // namespace hc::app::yaml
