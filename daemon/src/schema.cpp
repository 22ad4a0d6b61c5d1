#include "overstep/model/text.hpp"
#include "overstep/daemon/schema.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <stdexcept>

namespace overstep::daemon {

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

Schema& Schema::section(std::string path, std::string doc) {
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
  sections_.push_back({std::move(path), std::move(doc)});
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
  if (auto err = checkValue(key, key.default_value)) {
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

std::size_t editDistance(std::string_view a, std::string_view b) { return model::editDistance(a, b); }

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

void Schema::renderSection(std::string& out, std::string_view path, int indent) const {
  for (const auto& c : childrenOf(path)) {
    if (c.is_section) {
      const auto& s = sections_[c.index];
      if (indent == 0 && !out.empty()) out += "\n";
      if (!s.doc.empty()) comment(out, indent, s.doc);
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
      meta += k.is_reloadable ? ", reloadable (SIGHUP)" : ", restart to change";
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

}  // namespace overstep::daemon
