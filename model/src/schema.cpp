#include "overstep/model/schema.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "overstep/model/text.hpp"

namespace overstep::model {

const char* typeName(ValueType t) {
  switch (t) {
    case ValueType::Bool:
      return "boolean";
    case ValueType::Int:
      return "integer";
    case ValueType::Double:
      return "number";
    case ValueType::String:
      return "string";
    case ValueType::Enum:
      return "choice";
    case ValueType::Path:
      return "path";
    case ValueType::DoubleList:
      return "list of numbers";
    case ValueType::StringList:
      return "list of strings";
    case ValueType::Rows:
      return "list of number lists";
  }
  return "?";
}

static std::string numberText(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, r.ptr);
  return s;
}

static std::string scalarYaml(const std::string& s) {
  YAML::Emitter e;
  e << s;
  return e.c_str();
}

std::string valueToYaml(const Value& v) {
  struct V {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const {
      std::string s = numberText(d);
      if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // stays a float in YAML
      return s;
    }
    std::string operator()(const std::string& s) const { return scalarYaml(s); }
    std::string operator()(const std::vector<double>& l) const {
      std::string s = "[";
      for (std::size_t i = 0; i < l.size(); ++i) s += (i ? ", " : "") + (*this)(l[i]);
      return s + "]";
    }
    std::string operator()(const std::vector<std::string>& l) const {
      std::string s = "[";
      for (std::size_t i = 0; i < l.size(); ++i) s += (i ? ", " : "") + scalarYaml(l[i]);
      return s + "]";
    }
    std::string operator()(const std::vector<std::vector<double>>& l) const {
      std::string s = "[";
      for (std::size_t i = 0; i < l.size(); ++i) s += (i ? ", " : "") + (*this)(l[i]);
      return s + "]";
    }
  };
  return std::visit(V{}, v);
}

// ---- Key -------------------------------------------------------------------------------------------

static Key make(std::string path, ValueType t, Value def) {
  Key k;
  k.path = std::move(path);
  k.type = t;
  k.default_value = std::move(def);
  return k;
}

Key Key::boolean(std::string p, bool def) { return make(std::move(p), ValueType::Bool, def); }
Key Key::integer(std::string p, std::int64_t def) {
  return make(std::move(p), ValueType::Int, def);
}
Key Key::number(std::string p, double def) { return make(std::move(p), ValueType::Double, def); }
Key Key::string(std::string p, std::string def) {
  return make(std::move(p), ValueType::String, std::move(def));
}
Key Key::choice(std::string p, std::string def, std::vector<std::string> c) {
  Key k = make(std::move(p), ValueType::Enum, std::move(def));
  k.choices = std::move(c);
  return k;
}
Key Key::file(std::string p, std::string def) {
  return make(std::move(p), ValueType::Path, std::move(def));
}
Key Key::numbers(std::string p, std::vector<double> def) {
  return make(std::move(p), ValueType::DoubleList, std::move(def));
}
Key Key::strings(std::string p, std::vector<std::string> def) {
  return make(std::move(p), ValueType::StringList, std::move(def));
}
Key Key::rows(std::string p, std::vector<std::vector<double>> def) {
  return make(std::move(p), ValueType::Rows, std::move(def));
}

Key& Key::range(double lo, double hi) {
  min = lo;
  max = hi;
  return *this;
}
Key& Key::atLeast(double lo) {
  min = lo;
  return *this;
}
Key& Key::size(std::size_t lo, std::size_t hi) {
  min_size = lo;
  max_size = hi;
  return *this;
}
Key& Key::describe(std::string text) {
  doc = std::move(text);
  return *this;
}
Key& Key::inUnit(std::string u) {
  unit = std::move(u);
  return *this;
}
Key& Key::reloadable(bool r) {
  is_reloadable = r;
  return *this;
}
Key& Key::required(bool r) {
  is_required = r;
  return *this;
}
Key& Key::check(std::function<std::optional<std::string>(const Value&)> fn) {
  validator = std::move(fn);
  return *this;
}

std::string Key::leaf() const {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? path : path.substr(dot + 1);
}
std::string Key::parent() const {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? std::string() : path.substr(0, dot);
}

// ---- validation of one value -------------------------------------------------------------------------

static std::string rangeText(const Key& k) {
  const auto fmt = [&](double v) {
    return k.type == ValueType::Int ? std::to_string(static_cast<long long>(v)) : numberText(v);
  };
  if (k.min && k.max) return "[" + fmt(*k.min) + ", " + fmt(*k.max) + "]";
  if (k.min) return ">= " + fmt(*k.min);
  return "<= " + fmt(*k.max);
}

static std::optional<std::string> checkNumber(const Key& k, double v, const std::string& shown) {
  if (!std::isfinite(v)) return shown + " is not a finite number";
  if ((k.min && v < *k.min) || (k.max && v > *k.max)) {
    return shown + " is out of range " + rangeText(k);
  }
  return std::nullopt;
}

std::optional<std::string> Schema::checkValue(const Key& k, const Value& v) {
  std::optional<std::string> err;
  switch (k.type) {
    case ValueType::Bool:
      if (!std::holds_alternative<bool>(v)) return "expected a boolean";
      break;
    case ValueType::Int:
      if (!std::holds_alternative<std::int64_t>(v)) return "expected an integer";
      err = checkNumber(k, static_cast<double>(std::get<std::int64_t>(v)),
                        std::to_string(std::get<std::int64_t>(v)));
      break;
    case ValueType::Double:
      if (!std::holds_alternative<double>(v)) return "expected a number";
      err = checkNumber(k, std::get<double>(v), numberText(std::get<double>(v)));
      break;
    case ValueType::String:
    case ValueType::Path:
      if (!std::holds_alternative<std::string>(v)) return "expected a string";
      if (k.type == ValueType::Path && std::get<std::string>(v).empty()) {
        return "expected a path, got an empty string";
      }
      break;
    case ValueType::Enum: {
      if (!std::holds_alternative<std::string>(v)) return "expected a string";
      const auto& s = std::get<std::string>(v);
      if (std::find(k.choices.begin(), k.choices.end(), s) == k.choices.end()) {
        std::string all;
        for (const auto& c : k.choices) all += (all.empty() ? "" : ", ") + c;
        return "'" + s + "' is not one of: " + all;
      }
      break;
    }
    case ValueType::DoubleList: {
      if (!std::holds_alternative<std::vector<double>>(v)) return "expected a list of numbers";
      const auto& l = std::get<std::vector<double>>(v);
      for (std::size_t i = 0; i < l.size() && !err; ++i) {
        err = checkNumber(k, l[i], "element " + std::to_string(i) + " (" + numberText(l[i]) + ")");
      }
      break;
    }
    case ValueType::StringList:
      if (!std::holds_alternative<std::vector<std::string>>(v)) return "expected a list of strings";
      break;
    case ValueType::Rows: {
      if (!std::holds_alternative<std::vector<std::vector<double>>>(v)) return "expected a list of number lists";
      const auto& rows = std::get<std::vector<std::vector<double>>>(v);
      for (std::size_t r = 0; r < rows.size() && !err; ++r) {
        const std::size_t n = rows[r].size();
        if ((k.min_size && n < *k.min_size) || (k.max_size && n > *k.max_size)) {
          return "element " + std::to_string(r) + " has " + std::to_string(n) + " numbers, expected " +
                 (k.min_size == k.max_size ? std::to_string(*k.min_size)
                                           : std::to_string(k.min_size.value_or(0)) + " to " +
                                                 std::to_string(k.max_size.value_or(SIZE_MAX)));
        }
        for (std::size_t i = 0; i < n && !err; ++i) {
          err = checkNumber(k, rows[r][i], "element " + std::to_string(r) + "[" + std::to_string(i) + "] (" +
                                               numberText(rows[r][i]) + ")");
        }
      }
      if (err) return err;
      if (k.validator) return k.validator(v);
      return std::nullopt;
    }
  }
  if (err) return err;
  std::size_t n = 0;
  bool is_list = false;
  if (auto* l = std::get_if<std::vector<double>>(&v)) n = l->size(), is_list = true;
  if (auto* l = std::get_if<std::vector<std::string>>(&v)) n = l->size(), is_list = true;
  if (is_list && ((k.min_size && n < *k.min_size) || (k.max_size && n > *k.max_size))) {
    return "list of " + std::to_string(n) + " elements, expected " +
           (k.min_size == k.max_size ? std::to_string(*k.min_size)
                                     : std::to_string(k.min_size.value_or(0)) + " to " +
                                           std::to_string(k.max_size.value_or(SIZE_MAX)));
  }
  if (k.validator) return k.validator(v);
  return std::nullopt;
}

// ---- Schema ----------------------------------------------------------------------------------------

static std::string parentOf(std::string_view path) {
  const auto dot = path.rfind('.');
  return dot == std::string_view::npos ? std::string() : std::string(path.substr(0, dot));
}
static std::string leafOf(std::string_view path) {
  const auto dot = path.rfind('.');
  return std::string(dot == std::string_view::npos ? path : path.substr(dot + 1));
}

static void checkName(const std::string& path) {
  if (path.empty() || path.front() == '.' || path.back() == '.' ||
      path.find("..") != std::string::npos) {
    throw std::logic_error("schema: invalid path '" + path + "'");
  }
}

Schema& Schema::section(std::string path, std::string doc, Section::Kind kind, std::string value_doc) {
  checkName(path);
  if (auto* s = findSection(path)) {
    if (!doc.empty() && !s->doc.empty() && doc != s->doc) {
      throw std::logic_error("schema: section '" + path + "' declared twice");
    }
    return *this;
  }
  if (findKey(path)) throw std::logic_error("schema: '" + path + "' is already a key");
  const auto parent = parentOf(path);
  if (!parent.empty() && !findSection(parent)) {
    throw std::logic_error("schema: section '" + path + "' needs its parent '" + parent + "'");
  }
  sections_.push_back({std::move(path), std::move(doc), kind, std::move(value_doc)});
  order_.emplace_back(true, sections_.size() - 1);
  return *this;
}

Schema& Schema::add(Key key) {
  checkName(key.path);
  if (findKey(key.path) || findSection(key.path)) {
    throw std::logic_error("schema: key '" + key.path + "' declared twice");
  }
  const auto parent = key.parent();
  if (!parent.empty() && !findSection(parent)) {
    throw std::logic_error("schema: key '" + key.path + "' needs its section '" + parent + "'");
  }
  if (auto err = key.is_required ? std::nullopt : checkValue(key, key.default_value)) {
    throw std::logic_error("schema: default of '" + key.path + "' is invalid: " + *err);
  }
  keys_.push_back(std::move(key));
  order_.emplace_back(false, keys_.size() - 1);
  return *this;
}

const Key* Schema::findKey(std::string_view path) const {
  for (const auto& k : keys_) {
    if (k.path == path) return &k;
  }
  return nullptr;
}

const Section* Schema::findSection(std::string_view path) const {
  for (const auto& s : sections_) {
    if (s.path == path) return &s;
  }
  return nullptr;
}

std::string Schema::nearest(std::string_view unknown) const {
  const std::string parent = parentOf(unknown);
  const std::string leaf = leafOf(unknown);
  const auto threshold = [](std::size_t len) { return std::max<std::size_t>(1, std::min<std::size_t>(3, len / 3)); };

  std::vector<std::string> all;
  for (const auto& s : sections_) all.push_back(s.path);
  for (const auto& k : keys_) all.push_back(k.path);

  // 1. a sibling with a similar name (http.prot -> http.port)
  std::string best;
  std::size_t best_d = SIZE_MAX;
  for (const auto& p : all) {
    if (parentOf(p) != parent) continue;
    const auto d = editDistance(leaf, leafOf(p));
    if (d < best_d) best_d = d, best = p;
  }
  if (best_d <= threshold(leaf.size())) return best;
  // 2. the same name in another section (port -> http.port)
  for (const auto& p : all) {
    if (leafOf(p) == leaf) return p;
  }
  // 3. the closest full path (htp.port -> http.port)
  best_d = SIZE_MAX;
  for (const auto& p : all) {
    const auto d = editDistance(unknown, p);
    if (d < best_d) best_d = d, best = p;
  }
  if (best_d <= threshold(unknown.size())) return best;
  return {};
}

std::vector<Schema::Child> Schema::childrenOf(std::string_view path) const {
  std::vector<Child> out;
  for (const auto& [is_section, idx] : order_) {
    const std::string& p = is_section ? sections_[idx].path : keys_[idx].path;
    if (parentOf(p) == path) out.push_back({is_section, idx});
  }
  return out;
}

static void comment(std::string& out, int indent, const std::string& text) {
  std::size_t start = 0;
  while (start <= text.size()) {
    auto nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    out += std::string(indent, ' ') + "# " + text.substr(start, nl - start) + "\n";
    start = nl + 1;
  }
}

static void commentOut(std::string& out, int indent, const std::string& text) {
  std::size_t start = 0;
  while (start < text.size()) {
    auto nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    out += std::string(indent, ' ') + "#   " + text.substr(start, nl - start) + "\n";
    start = nl + 1;
  }
}

void Schema::renderSection(std::string& out, std::string_view path, int indent) const {
  const bool show_reload =
      std::any_of(keys_.begin(), keys_.end(), [](const Key& k) { return k.is_reloadable; });
  for (const auto& c : childrenOf(path)) {
    if (c.is_section) {
      const auto& s = sections_[c.index];
      if (indent == 0 && !out.empty()) out += "\n";
      if (!s.doc.empty()) comment(out, indent, s.doc);
      if (s.kind != Section::Kind::Mapping) {
        // The entries' keys are a template: shown as comments under an empty default.
        std::string inner;
        renderSection(inner, s.path, 0);
        if (s.kind == Section::Kind::List) {
          comment(out, indent, "(a list; each entry is a mapping of the keys below)");
          out += std::string(indent, ' ') + leafOf(s.path) + ": []\n";
          std::string item;
          std::size_t start = 0;
          bool first = true;
          while (start < inner.size()) {  // "- " before the first key, "  " before the others
            auto nl = inner.find('\n', start);
            if (nl == std::string::npos) nl = inner.size();
            std::string line = inner.substr(start, nl - start);
            const bool is_key = !line.empty() && line[0] != '#' && line[0] != ' ';
            item += (is_key && first ? "- " : "  ") + line + "\n";
            if (is_key) first = false;
            start = nl + 1;
          }
          commentOut(out, indent, item);
        } else {
          comment(out, indent, "(names mapping to " + (s.value_doc.empty() ? std::string("values") : s.value_doc) + ")");
          out += std::string(indent, ' ') + leafOf(s.path) + ": {}\n";
          commentOut(out, indent, inner);
        }
        continue;
      }
      out += std::string(indent, ' ') + leafOf(s.path) + ":\n";
      const auto before = out.size();
      renderSection(out, s.path, indent + 2);
      if (out.size() == before) out += std::string(indent + 2, ' ') + "{}\n";
    } else {
      const auto& k = keys_[c.index];
      std::string meta = typeName(k.type);
      if (k.type == ValueType::Enum) {
        meta += " of";
        for (const auto& ch : k.choices) meta += " " + ch;
      }
      if (k.min || k.max) meta += ", " + rangeText(k);
      if (!k.unit.empty()) meta += ", " + k.unit;
      if (k.is_required) meta += ", required";
      if (show_reload) meta += k.is_reloadable ? ", reloadable (SIGHUP)" : ", restart to change";
      if (!k.doc.empty()) comment(out, indent, k.doc);
      comment(out, indent, "(" + meta + ")");
      out += std::string(indent, ' ') + k.leaf() + ": " + valueToYaml(k.default_value) + "\n";
    }
  }
}

std::string Schema::renderDefaults(std::string_view title) const {
  std::string out;
  if (!title.empty()) comment(out, 0, std::string(title));
  renderSection(out, "", 0);
  return out;
}


namespace {

bool plainScalar(const YAML::Node& n) { return n.IsScalar() && n.Tag() != "!"; }

std::optional<std::int64_t> toInt(const std::string& s0) {
  std::string_view s = s0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  std::int64_t v = 0;
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

std::optional<double> toDouble(const std::string& s0) {
  std::string_view s = s0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.find_first_of("iInN") != std::string_view::npos) return std::nullopt;  // inf, nan: not finite
  double v = 0;
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

bool isNonFinite(const YAML::Node& n) {
  if (!plainScalar(n)) return false;
  std::string t = n.Scalar();
  if (!t.empty() && (t[0] == '+' || t[0] == '-')) t.erase(0, 1);
  for (auto& ch : t) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return t == ".inf" || t == ".nan" || t == "inf" || t == "nan";
}

std::optional<std::vector<double>> toDoubles(const YAML::Node& n, std::string& why, YAML::Node& at,
                                             std::string* element) {
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const YAML::Node e = n[i];
    std::optional<double> v;
    if (plainScalar(e)) v = toDouble(e.Scalar());
    if (!v) {
      why = (isNonFinite(e) ? "must be finite, got " : "expected a number, got ") + describeNode(e);
      at = e;
      if (element) *element += "[" + std::to_string(i) + "]";
      return std::nullopt;
    }
    out.push_back(*v);
  }
  return out;
}

}  // namespace

std::string describeNode(const YAML::Node& n) {
  if (!n.IsDefined()) return "nothing";
  if (n.IsMap()) return "a mapping";
  if (n.IsSequence()) return "a list";
  if (n.IsNull()) return "nothing (null)";
  if (n.Tag() == "!") return "the quoted string \"" + n.Scalar() + "\"";
  return "'" + n.Scalar() + "'";
}

std::optional<Value> convertNode(const Key& k, const YAML::Node& n, std::string& why, YAML::Node& at,
                                 std::string* element) {
  at = n;
  if (element) element->clear();
  const auto bad = [&](const std::string& want) {
    why = "expected " + want + ", got " + describeNode(n);
    return std::optional<Value>();
  };
  switch (k.type) {
    case ValueType::Bool: {
      bool b = false;
      if (!plainScalar(n) || !YAML::convert<bool>::decode(n, b)) return bad("true or false");
      return Value(b);
    }
    case ValueType::Int: {
      if (!plainScalar(n)) return bad("an integer");
      auto v = toInt(n.Scalar());
      if (!v) return bad("an integer");
      return Value(*v);
    }
    case ValueType::Double: {
      if (!plainScalar(n)) return bad("a number");
      auto v = toDouble(n.Scalar());
      if (!v && isNonFinite(n)) {
        why = "must be finite, got " + describeNode(n);
        return std::nullopt;
      }
      if (!v) return bad("a number");
      return Value(*v);
    }
    case ValueType::String:
    case ValueType::Enum:
    case ValueType::Path:
      if (!n.IsScalar() || n.IsNull()) return bad(k.type == ValueType::Path ? "a path" : "a string");
      return Value(n.Scalar());
    case ValueType::DoubleList: {
      if (!n.IsSequence()) return bad("a list of numbers");
      auto v = toDoubles(n, why, at, element);
      if (!v) return std::nullopt;
      return Value(std::move(*v));
    }
    case ValueType::StringList: {
      if (!n.IsSequence()) return bad("a list of strings");
      std::vector<std::string> out;
      for (std::size_t i = 0; i < n.size(); ++i) {
        const YAML::Node e = n[i];
        if (!e.IsScalar()) {
          why = "expected a string in the list, got " + describeNode(e);
          at = e;
          if (element) *element = "[" + std::to_string(i) + "]";
          return std::nullopt;
        }
        out.push_back(e.Scalar());
      }
      return Value(std::move(out));
    }
    case ValueType::Rows: {
      if (!n.IsSequence()) return bad("a list of number lists");
      std::vector<std::vector<double>> out;
      for (std::size_t i = 0; i < n.size(); ++i) {
        const YAML::Node e = n[i];
        if (element) *element = "[" + std::to_string(i) + "]";
        if (!e.IsSequence()) {
          why = "expected a list of numbers in the list, got " + describeNode(e);
          at = e;
          return std::nullopt;
        }
        auto v = toDoubles(e, why, at, element);
        if (!v) return std::nullopt;
        out.push_back(std::move(*v));
      }
      return Value(std::move(out));
    }
  }
  return std::nullopt;
}

std::string SourceLocation::str() const {
  if (line <= 0) return file;
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

SourceLocation locationOf(const std::string& file, const YAML::Node& n) {
  if (!n.IsDefined()) return {file, 0, 0};
  const auto m = n.Mark();
  if (m.line < 0) return {file, 0, 0};
  return {file, m.line + 1, m.column + 1};
}

std::string Diagnostic::brief() const {
  std::string s = where.str() + ": ";
  if (!key.empty()) s += key + ": ";
  s += message;
  if (!suggestion.empty()) s += " (did you mean '" + suggestion + "'?)";
  return s;
}

std::string Diagnostic::str() const {
  std::string s = where.str() + ": error: ";
  if (!key.empty()) s += "key '" + key + "': ";
  s += message;
  if (!suggestion.empty()) s += " (did you mean '" + suggestion + "'?)";
  return s;
}

static std::string joinDiagnostics(const std::vector<Diagnostic>& d, ConfigError::Style style) {
  std::string s;
  for (const auto& x : d) s += (s.empty() ? "" : "\n") + (style == ConfigError::Style::Brief ? x.brief() : x.str());
  return s;
}

ConfigError::ConfigError(std::vector<Diagnostic> diagnostics, Style style)
    : std::runtime_error(joinDiagnostics(diagnostics, style)), diagnostics_(std::move(diagnostics)) {}

// ---- Config accessors --------------------------------------------------------------------------------

Config Config::defaults(const Schema& schema) {
  return parseConfig(schema, "", std::filesystem::path());
}

const Config::Entry& Config::entry(std::string_view key) const {
  auto it = entries_.find(key);
  if (it == entries_.end()) {
    throw std::logic_error("config: no key '" + std::string(key) + "' in the schema");
  }
  return it->second;
}

bool Config::isSet(std::string_view key) const { return entry(key).set_in_file; }
const Value& Config::value(std::string_view key) const { return entry(key).value; }

template <class T>
static const T& typed(const Config& c, std::string_view key, const char* want) {
  const auto& v = c.value(key);
  if (auto* p = std::get_if<T>(&v)) return *p;
  throw std::logic_error("config: key '" + std::string(key) + "' is a " +
                         typeName(c.entry(key).type) + ", not a " + want);
}

bool Config::getBool(std::string_view k) const { return typed<bool>(*this, k, "boolean"); }
std::int64_t Config::getInt(std::string_view k) const {
  return typed<std::int64_t>(*this, k, "integer");
}
double Config::getDouble(std::string_view k) const { return typed<double>(*this, k, "number"); }
const std::string& Config::getString(std::string_view k) const {
  return typed<std::string>(*this, k, "string");
}
const std::vector<double>& Config::getDoubles(std::string_view k) const {
  return typed<std::vector<double>>(*this, k, "list of numbers");
}
const std::vector<std::string>& Config::getStrings(std::string_view k) const {
  return typed<std::vector<std::string>>(*this, k, "list of strings");
}

std::filesystem::path Config::getPath(std::string_view k) const {
  std::filesystem::path p = getString(k);
  if (p.is_absolute() || file_.empty()) return p;
  return file_.parent_path() / p;
}

std::vector<std::string> Config::changedKeys(const Config& other) const {
  std::vector<std::string> out;
  for (const auto& [k, e] : entries_) {
    auto it = other.entries_.find(k);
    if (it == other.entries_.end() || !(it->second.value == e.value)) out.push_back(k);
  }
  for (const auto& [k, e] : other.entries_) {
    if (!entries_.count(k)) out.push_back(k);
  }
  return out;
}

Config Config::reloadFrom(const Config& next) const {
  Config out = *this;
  out.file_ = next.file_;
  for (auto& [k, e] : out.entries_) {
    auto it = next.entries_.find(k);
    if (it != next.entries_.end() && e.reloadable) e = it->second;
  }
  return out;
}

// ---- parsing -------------------------------------------------------------------------------------------

namespace {

struct Parser {
  const Schema& schema;
  std::string file;
  std::vector<Diagnostic> diags;
  std::map<std::string, Config::Entry, std::less<>>* entries;

  SourceLocation at(const YAML::Node& n) const {
    const auto m = n.Mark();
    if (m.line < 0) return {file, 0, 0};
    return {file, m.line + 1, m.column + 1};
  }

  void error(const YAML::Node& where, std::string key, std::string msg, std::string hint = {}) {
    diags.push_back({at(where), std::move(key), std::move(msg), std::move(hint)});
  }

  static std::string describe(const YAML::Node& n) { return describeNode(n); }

  std::optional<Value> convert(const Key& k, const YAML::Node& where, const YAML::Node& n) {
    std::string why;
    YAML::Node at;
    auto v = convertNode(k, n, why, at);
    if (!v) error(at.IsDefined() && !at.is(n) ? at : where, k.path, why);
    return v;
  }

  void walk(const YAML::Node& map, const std::string& prefix) {
    std::set<std::string> seen;
    for (auto it = map.begin(); it != map.end(); ++it) {
      const YAML::Node key = it->first;
      const YAML::Node val = it->second;
      if (!key.IsScalar()) {
        error(key, prefix, "keys must be plain names, got " + describe(key));
        continue;
      }
      const std::string name = key.Scalar();
      const std::string path = prefix.empty() ? name : prefix + "." + name;
      if (!seen.insert(name).second) {
        error(key, path, "duplicate key (it is already set above in this mapping)");
        continue;
      }
      if (schema.findSection(path)) {
        if (val.IsNull()) continue;  // "http:" with nothing below: all defaults
        if (!val.IsMap()) {
          error(val, path, "expected a mapping (section), got " + describe(val));
          continue;
        }
        walk(val, path);
        continue;
      }
      const Key* k = schema.findKey(path);
      if (!k) {
        error(key, path, "unknown key", schema.nearest(path));
        continue;
      }
      // A missing value ("port:") is reported at its key: yaml-cpp marks a null after the colon.
      auto v = convert(*k, val.IsNull() ? key : val, val);
      if (!v) continue;
      if (auto err = Schema::checkValue(*k, *v)) {
        std::string hint;
        if (k->type == ValueType::Enum) {
          std::size_t best = SIZE_MAX;
          for (const auto& c : k->choices) {
            const auto d = editDistance(std::get<std::string>(*v), c);
            if (d < best && d <= 2) best = d, hint = c;
          }
        }
        error(val.IsNull() ? key : val, path, *err, hint);
        continue;
      }
      auto& e = (*entries)[path];
      e.value = std::move(*v);
      e.set_in_file = true;
      e.where = at(val);
    }
  }
};

}  // namespace

Config parseConfig(const Schema& schema, std::string_view yaml, const std::filesystem::path& file) {
  Config cfg;
  cfg.file_ = file;
  const std::string name = file.empty() ? std::string("<defaults>") : file.string();
  for (const auto& k : schema.keys()) {
    auto& e = cfg.entries_[k.path];
    e.value = k.default_value;
    e.type = k.type;
    e.reloadable = k.is_reloadable;
    e.where = {name, 0, 0};
  }
  Parser p{schema, name, {}, &cfg.entries_};
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    SourceLocation where{name, e.mark.line >= 0 ? e.mark.line + 1 : 0,
                         e.mark.column >= 0 ? e.mark.column + 1 : 0};
    throw ConfigError({{where, "", "YAML syntax error: " + e.msg, ""}});
  }
  if (root.IsDefined() && !root.IsNull()) {
    if (!root.IsMap()) {
      p.error(root, "", "the configuration must be a mapping of sections, got " +
                            Parser::describe(root));
    } else {
      p.walk(root, "");
    }
  }
  if (!p.diags.empty()) throw ConfigError(std::move(p.diags));
  return cfg;
}

Config loadConfig(const Schema& schema, const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw ConfigError({{{file.string(), 0, 0}, "",
                        std::string("cannot read the configuration file: ") +
                            (err ? std::strerror(err) : "unreadable"),
                        ""}});
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (std::filesystem::is_directory(file)) {
    throw ConfigError({{{file.string(), 0, 0}, "", "is a directory, not a configuration file", ""}});
  }
  return parseConfig(schema, ss.str(), file);
}

std::string readTextFile(const std::filesystem::path& file, std::string_view what, ConfigError::Style style) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw ConfigError({{{file.string(), 0, 0}, "",
                        "cannot read the " + std::string(what) + ": " + (err ? std::strerror(err) : "unreadable"),
                        ""}},
                      style);
  }
  if (std::filesystem::is_directory(file)) {
    throw ConfigError({{{file.string(), 0, 0}, "", "is a directory, not a " + std::string(what), ""}}, style);
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

YAML::Node loadYaml(std::string_view text, const std::string& file, ConfigError::Style style) {
  try {
    return YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    SourceLocation where{file, e.mark.line >= 0 ? e.mark.line + 1 : 0, e.mark.column >= 0 ? e.mark.column + 1 : 0};
    throw ConfigError({{where, "", "YAML syntax error: " + e.msg, ""}}, style);
  }
}

}  // namespace overstep::model
