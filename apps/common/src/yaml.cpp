#include "hc/app/yaml.hpp"

#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/eventhandler.h>

#include <cmath>
#include <exception>
#include <sstream>

#include "hc/app/file.hpp"
#include "hc/app/text.hpp"

namespace hc::app::yaml {

namespace {

// yaml-cpp's tags: "?" a plain scalar without a tag, "!" a quoted one, else the
// explicit tag ("!!str" resolves to "tag:yaml.org,2002:str").
constexpr std::string_view kCoreTagPrefix = "tag:yaml.org,2002:";

bool isUntaggedPlain(const YAML::Node& n) { return n.Tag() == "?"; }

bool hasCoreTag(const YAML::Node& n, std::string_view type) {
  const std::string& t = n.Tag();
  return t.size() == kCoreTagPrefix.size() + type.size() && t.starts_with(kCoreTagPrefix) &&
         std::string_view(t).substr(kCoreTagPrefix.size()) == type;
}

// "!!str", "!custom": an explicit tag as it was written (empty: none)
std::string explicitTag(const YAML::Node& n) {
  const std::string& t = n.Tag();
  if (t.empty() || t == "?" || t == "!") return {};
  if (t.starts_with(kCoreTagPrefix)) return "!!" + t.substr(kCoreTagPrefix.size());
  return t;
}

std::string markPrefix(const std::string& source, const YAML::Mark& mark) {
  return mark.line >= 0 ? source + ":" + std::to_string(mark.line + 1) : source;
}

/// A handler that ignores every event (the base of the two passes below).
class Ignore : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark&) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// A pass over the parser's events before the document is built: the nesting
/// depth (an alias is one event, not its expansion: alias bombs stay inert).
/// yaml-cpp's own guard says only "bad file".
class Shape : public Ignore {
 public:
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    open(mark);
  }
  void OnSequenceEnd() override { --depth_; }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    open(mark);
  }
  void OnMapEnd() override { --depth_; }

  bool tooDeep() const noexcept { return too_deep_; }
  const YAML::Mark& deepMark() const noexcept { return deep_mark_; }

 private:
  void open(const YAML::Mark& mark) {
    if (++depth_ > kMaxDepth && !too_deep_) {
      too_deep_ = true;
      deep_mark_ = mark;
    }
  }
  int depth_ = 0;
  bool too_deep_ = false;
  YAML::Mark deep_mark_;
};

/// The first event of a second document: its line.
class First : public Ignore {
 public:
  void OnDocumentStart(const YAML::Mark& m) override { mark = m; }
  YAML::Mark mark = YAML::Mark::null_mark();
};

std::string tooDeepMessage(const std::string& source, const DocumentKind& kind,
                           const YAML::Mark& mark) {
  return markPrefix(source, mark) + ": nested deeper than " + std::to_string(kMaxDepth) +
         " levels of maps and lists (a " + kind.kind + " needs about " +
         std::to_string(kind.typical_depth) + ")";
}

// Fails (Error) on a second document or nesting beyond kMaxDepth. YAML::Load
// silently drops every document after the first.
void checkShape(const std::string& yaml, const std::string& source, const DocumentKind& kind) {
  std::istringstream in(yaml);
  YAML::Parser parser(in);
  Shape shape;
  try {
    if (!parser.HandleNextDocument(shape)) return;  // empty: the schema says so
  } catch (const YAML::DeepRecursion& e) {
    // yaml-cpp's own guard is deeper than ours: name where ours was passed
    throw Error(tooDeepMessage(source, kind, shape.tooDeep() ? shape.deepMark() : e.mark));
  }
  if (shape.tooDeep()) throw Error(tooDeepMessage(source, kind, shape.deepMark()));
  First second;
  bool more = false;
  try {
    more = parser.HandleNextDocument(second);
  } catch (const YAML::Exception& e) {
    more = true;  // something follows the first document, and it is not even valid
    second.mark = e.mark;
  }
  if (more) {
    throw Error(markPrefix(source, second.mark) + ": a second YAML document: a " + kind.kind +
                " file holds one (remove the '---' and what follows, or split the file)");
  }
}

}  // namespace

void Reader::fail(const At& at, const std::string& what) const {
  std::string msg = source_;
  if (at.line > 0) msg += ":" + std::to_string(at.line);
  msg += ": ";
  if (!at.path.empty()) msg += at.path + ": ";
  throw Error(msg + what);
}

std::string childPath(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

int lineOf(const YAML::Node& n, int fallback) {
  if (!n.IsDefined()) return fallback;
  const int l = n.Mark().line;
  return l >= 0 ? l + 1 : fallback;
}

std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Undefined:
    case YAML::NodeType::Null:
      return "nothing (null)";
    case YAML::NodeType::Scalar:
      if (const std::string tag = explicitTag(n); !tag.empty()) {
        return "'" + printable(n.Scalar()) + "' tagged " + printable(tag) +
               " (an explicit tag is respected)";
      }
      return n.Tag() == "!" ? "the quoted string \"" + printable(n.Scalar()) + "\""
                            : "'" + printable(n.Scalar()) + "'";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a map";
  }
  return "an unknown node";
}

std::string printable(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, 80)) {
    const auto u = static_cast<unsigned char>(c);
    out += (u >= 0x20 && u < 0x7f) ? std::string(1, c) : strPrintf("\\x%02x", u);
  }
  return s.size() > 80 ? out + "..." : out;
}

std::string num(double v) { return strPrintf("%g", v); }

std::string joinNames(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

std::vector<std::pair<std::string, At>> entries(const Reader& r, const At& at) {
  if (!at.node.IsMap()) r.fail(at, "expected a map, got " + describe(at.node));
  std::vector<std::pair<std::string, At>> out;
  std::vector<int> key_lines;
  for (auto it = at.node.begin(); it != at.node.end(); ++it) {
    const int key_line = lineOf(it->first, at.line);
    if (!it->first.IsScalar()) {
      r.fail(At{it->first, at.path, key_line},
             "keys must be names, got " + describe(it->first) + " as a key");
    }
    std::string key = it->first.Scalar();
    for (std::size_t i = 0; i < out.size(); ++i) {
      if (out[i].first == key) {
        r.fail(At{it->first, childPath(at.path, printable(key)), key_line},
               "given twice (first on line " + std::to_string(key_lines[i]) + ")");
      }
    }
    // yaml-cpp marks an empty value at the next token: use the key's line
    const int value_line = it->second.IsNull() ? key_line : lineOf(it->second, key_line);
    At value{it->second, childPath(at.path, key), value_line};
    key_lines.push_back(key_line);
    out.emplace_back(std::move(key), std::move(value));
  }
  return out;
}

std::vector<At> items(const Reader& r, const At& at) {
  if (!at.node.IsSequence()) r.fail(at, "expected a list, got " + describe(at.node));
  std::vector<At> out;
  std::size_t i = 0;
  for (auto it = at.node.begin(); it != at.node.end(); ++it, ++i) {
    out.push_back(At{*it, at.path + "[" + std::to_string(i) + "]", lineOf(*it, at.line)});
  }
  return out;
}

MapView::MapView(const Reader& r, At at, std::initializer_list<const char*> allowed)
    : MapView(r, std::move(at), std::vector<const char*>(allowed)) {}

MapView::MapView(const Reader& r, At at, const std::vector<const char*>& allowed)
    : r_(r), at_(std::move(at)) {
  entries_ = entries(r_, at_);
  for (const auto& [key, value] : entries_) {
    bool known = false;
    for (const char* a : allowed) known = known || key == a;
    if (!known) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      At where = value;
      where.path = childPath(at_.path, printable(key));
      r_.fail(where, "unknown key '" + printable(key) + "' (allowed here: " + list + ")");
    }
  }
}

std::optional<At> MapView::get(const char* key) const {
  const At* a = find(key);
  return a ? std::optional<At>(*a) : std::nullopt;
}

At MapView::require(const char* key) const {
  if (const At* a = find(key)) return *a;
  r_.fail(At{at_.node, childPath(at_.path, key), at_.line}, "required but missing");
}

const At* MapView::find(const char* key) const {
  for (const auto& e : entries_) {
    if (e.first == key) return &e.second;
  }
  return nullptr;
}

std::string describeRange(const Range& r) {
  if (r.hi == std::numeric_limits<double>::infinity()) {
    return std::string(r.lo_open ? "> " : ">= ") + num(r.lo);
  }
  return "in " + std::string(r.lo_open ? "(" : "[") + num(r.lo) + ", " + num(r.hi) +
         (r.hi_open ? ")" : "]");
}

bool isScalarOf(const YAML::Node& n, std::string_view core) {
  if (!n.IsScalar()) return false;
  if (isUntaggedPlain(n)) return true;
  return hasCoreTag(n, core) || (core == "float" && hasCoreTag(n, "int"));
}

double number(const Reader& r, const At& at) {
  if (!isScalarOf(at.node, "float")) r.fail(at, "expected a number, got " + describe(at.node));
  double v = 0.0;
  if (!YAML::convert<double>::decode(at.node, v)) {
    r.fail(at, "expected a number, got '" + printable(at.node.Scalar()) + "'");
  }
  if (!std::isfinite(v)) r.fail(at, "must be a finite number, got " + printable(at.node.Scalar()));
  return v;
}

double numberIn(const Reader& r, const At& at, const Range& range) {
  const double v = number(r, at);
  const bool in = (range.lo_open ? v > range.lo : v >= range.lo) &&
                  (range.hi_open ? v < range.hi : v <= range.hi);
  if (!in) r.fail(at, "must be " + describeRange(range) + ", got " + at.node.Scalar());
  return v;
}

std::int64_t integerIn(const Reader& r, const At& at, std::int64_t lo, std::int64_t hi) {
  if (!isScalarOf(at.node, "int")) r.fail(at, "expected an integer, got " + describe(at.node));
  long long v = 0;
  if (!YAML::convert<long long>::decode(at.node, v)) {
    r.fail(at, "expected an integer, got '" + printable(at.node.Scalar()) + "'");
  }
  if (v < lo || v > hi) {
    r.fail(at, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                   at.node.Scalar());
  }
  return static_cast<std::int64_t>(v);
}

bool boolean(const Reader& r, const At& at) {
  bool v = false;
  if (!isScalarOf(at.node, "bool") || !YAML::convert<bool>::decode(at.node, v)) {
    r.fail(at, "expected true or false, got " + describe(at.node));
  }
  return v;
}

std::string text(const Reader& r, const At& at) {
  const YAML::Node& n = at.node;
  if (!n.IsScalar() || !(isUntaggedPlain(n) || n.Tag() == "!" || hasCoreTag(n, "str"))) {
    r.fail(at, "expected a string, got " + describe(n));
  }
  return n.Scalar();
}

std::string nonEmptyText(const Reader& r, const At& at) {
  std::string s = text(r, at);
  if (s.empty()) r.fail(at, "must not be empty");
  return s;
}

std::vector<double> numbers(const Reader& r, const At& at) {
  if (!at.node.IsSequence()) r.fail(at, "expected a list of numbers, got " + describe(at.node));
  std::vector<double> out;
  for (const At& item : items(r, at)) out.push_back(number(r, item));
  return out;
}

std::vector<double> numbersOfLength(const Reader& r, const At& at, std::size_t n,
                                    std::string_view layout) {
  const std::string what = std::to_string(n) + " numbers " + std::string(layout);
  if (!at.node.IsSequence())
    r.fail(at, "expected a list of " + what + ", got " + describe(at.node));
  if (at.node.size() != n) {
    r.fail(at, "expected " + what + ", got " + std::to_string(at.node.size()));
  }
  return numbers(r, at);
}

Expected<void> parseDocument(std::string_view yaml, const std::string& source,
                             const DocumentKind& kind, const Schema& schema) {
  try {
    YAML::Node root;
    try {
      const std::string content(yaml);
      checkShape(content, source, kind);
      root = YAML::Load(content);
    } catch (const YAML::DeepRecursion& e) {
      return fail(StatusCode::kInvalidArgument, tooDeepMessage(source, kind, e.mark));
    } catch (const YAML::ParserException& e) {
      const std::string column =
          e.mark.column >= 0 ? " at column " + std::to_string(e.mark.column + 1) : "";
      return fail(StatusCode::kInvalidArgument,
                  markPrefix(source, e.mark) + ": YAML syntax error" + column + ": " + e.msg);
    }
    const Reader r(source);
    schema(r, At{root, "", root.IsDefined() && !root.IsNull() ? lineOf(root, 1) : 0});
    return {};
  } catch (const Error& e) {
    return fail(StatusCode::kInvalidArgument, e.what());
  } catch (const YAML::Exception& e) {
    return fail(StatusCode::kInvalidArgument, markPrefix(source, e.mark) + ": " + e.msg);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, source + ": " + e.what());
  } catch (...) {
    return fail(StatusCode::kInternal, source + ": unknown error while reading the file");
  }
}

Expected<void> parseFile(const std::string& path, const DocumentKind& kind, const Schema& schema) {
  try {
    Expected<std::string> content = readFile(path);
    if (!content) {
      return fail(StatusCode::kInvalidArgument, kind.kind + " file: " + content.error().message);
    }
    return parseDocument(*content, path, kind, schema);
  } catch (const std::exception& e) {
    return fail(StatusCode::kInternal, path + ": " + e.what());
  }
}

}  // namespace hc::app::yaml
