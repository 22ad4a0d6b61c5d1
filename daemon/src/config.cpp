#include "overstep/daemon/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include "overstep/model/data_path.hpp"

namespace overstep::daemon {

std::string SourceLocation::str() const {
  if (line <= 0) return file;
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

std::string Diagnostic::str() const {
  std::string s = where.str() + ": error: ";
  if (!key.empty()) s += "key '" + key + "': ";
  s += message;
  if (!suggestion.empty()) s += " (did you mean '" + suggestion + "'?)";
  return s;
}

static std::string joinDiagnostics(const std::vector<Diagnostic>& d) {
  std::string s;
  for (const auto& x : d) s += (s.empty() ? "" : "\n") + x.str();
  return s;
}

ConfigError::ConfigError(std::vector<Diagnostic> diagnostics)
    : std::runtime_error(joinDiagnostics(diagnostics)), diagnostics_(std::move(diagnostics)) {}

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

  static std::string describe(const YAML::Node& n) {
    if (n.IsMap()) return "a mapping";
    if (n.IsSequence()) return "a list";
    if (n.IsNull()) return "nothing (null)";
    if (n.Tag() == "!") return "the quoted string \"" + n.Scalar() + "\"";
    return "'" + n.Scalar() + "'";
  }

  static bool plainScalar(const YAML::Node& n) { return n.IsScalar() && n.Tag() != "!"; }

  static std::optional<std::int64_t> toInt(const std::string& s0) {
    std::string_view s = s0;
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    std::int64_t v = 0;
    auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
    return v;
  }

  static std::optional<double> toDouble(const std::string& s0) {
    std::string_view s = s0;
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s == ".inf" || s == ".Inf" || s == ".nan" || s == ".NaN") return std::nullopt;
    double v = 0;
    auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
    return v;
  }

  // Converts a node to the key's type; on failure reports and returns nullopt.
  std::optional<Value> convert(const Key& k, const YAML::Node& where, const YAML::Node& n) {
    const auto bad = [&](const std::string& want) {
      error(where, k.path, "expected " + want + ", got " + describe(n));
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
        if (!v) return bad("a number");
        return Value(*v);
      }
      case ValueType::String:
      case ValueType::Enum:
      case ValueType::Path:
        if (!n.IsScalar() || (n.IsNull())) return bad(k.type == ValueType::Path ? "a path" : "a string");
        return Value(n.Scalar());
      case ValueType::DoubleList: {
        if (!n.IsSequence()) return bad("a list of numbers");
        std::vector<double> out;
        for (const auto& e : n) {
          std::optional<double> v;
          if (plainScalar(e)) v = toDouble(e.Scalar());
          if (!v) {
            error(e, k.path, "expected a number in the list, got " + describe(e));
            return std::nullopt;
          }
          out.push_back(*v);
        }
        return Value(std::move(out));
      }
      case ValueType::StringList: {
        if (!n.IsSequence()) return bad("a list of strings");
        std::vector<std::string> out;
        for (const auto& e : n) {
          if (!e.IsScalar()) {
            error(e, k.path, "expected a string in the list, got " + describe(e));
            return std::nullopt;
          }
          out.push_back(e.Scalar());
        }
        return Value(std::move(out));
      }
    }
    return std::nullopt;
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

std::filesystem::path installedConfigDir() {
  const std::filesystem::path prefix = model::executablePrefix();
  if (prefix.empty()) return {};
  // GNU rule, as the install rules use it (cmake/OverstepInstall.cmake): /usr -> /etc.
  if (prefix == "/usr") return "/etc/overstep";
  return prefix / "etc" / "overstep";
}

model::DataLookup lookupConfigFile(const std::filesystem::path& given) {
  namespace fs = std::filesystem;
  model::DataLookup data = model::lookupData(given);  // as given, OVERSTEP_DATA_DIR, share/overstep
  if (given.empty() || given.is_absolute() || data.tried.empty()) return data;
  model::DataLookup r;
  r.tried.push_back(data.tried.front());
  if (const fs::path etc = installedConfigDir(); !etc.empty()) r.tried.push_back((etc / given).lexically_normal());
  r.tried.insert(r.tried.end(), data.tried.begin() + 1, data.tried.end());
  std::error_code ec;
  for (const auto& c : r.tried) {
    if (fs::is_regular_file(c, ec)) {
      r.path = c;
      break;
    }
  }
  return r;
}

std::filesystem::path resolveConfigPath(const std::filesystem::path& given) {
  model::DataLookup r = lookupConfigFile(given);
  return r.found() ? r.path : given;
}

}  // namespace overstep::daemon
