#pragma once
// Declarative configuration schema: every key of a YAML file kind, with its type, range, unit,
// default, documentation and whether a running daemon applies a change on SIGHUP (reloadable).
//
// One schema engine for every file the project reads. Two ways to use it:
//
//  * A dynamic Schema + Config (overstepd.yaml): each part of the daemon declares its section,
//
//      void addPlannerSchema(Schema& s) {
//        s.section("planner", "Footstep planner and walking pattern");
//        s.add(Key::number("planner.step_time", 0.8).range(0.3, 2.0).inUnit("s")
//                  .describe("Duration of one step"));
//      }
//
//    and parseConfig() validates a file into a Config of typed values (reload semantics there).
//  * A Binder (binder.hpp) binding the keys to a C++ struct's fields: the struct's default member
//    values are the declared defaults, and the same declaration reads a file into the struct or
//    produces the Schema that documents it (robot.yaml, collision.yaml, walking.yaml, control.yaml,
//    scenes, perception parameters, scenarios).
//
// Both share the conversion of YAML nodes (convertNode), the checks (Schema::checkValue), the error
// format (Diagnostic: file:line:col, key path, nearest valid key) and the rendering of documented
// defaults (Schema::renderDefaults, `overstep config --print-defaults KIND`).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <stdexcept>

namespace YAML {
class Node;
}

namespace overstep::model {

enum class ValueType {
  Bool,
  Int,
  Double,
  String,
  Enum,        ///< a string from a fixed set of choices
  Path,        ///< a file or directory; relative paths resolve against the config file's folder
  DoubleList,  ///< a YAML sequence of numbers (weights, limits per joint, ...)
  StringList,
  Rows,        ///< a YAML sequence of sequences of numbers (points [[x, y, z], ...])
};

const char* typeName(ValueType t);

using Value = std::variant<bool, std::int64_t, double, std::string, std::vector<double>,
                           std::vector<std::string>, std::vector<std::vector<double>>>;

/// Renders a value as YAML text ("true", "8080", "0.5", "info", "[1, 2]").
std::string valueToYaml(const Value& v);

/// One key of the schema. Built with the factories and refined with the chained setters.
struct Key {
  std::string path;  ///< dotted: "http.limits.header_bytes"
  ValueType type = ValueType::String;
  Value default_value;
  std::optional<double> min, max;  ///< numeric range (inclusive); for lists: each element
  std::optional<std::size_t> min_size, max_size;  ///< list length (Rows: length of each row)
  std::vector<std::string> choices;               ///< Enum only
  std::string doc;
  std::string unit;  ///< "s", "bytes", ... shown in the documentation
  bool is_reloadable = false;
  bool is_required = false;  ///< a file must give it (Binder only; the default is then a placeholder)
  /// Extra check on a well-typed value: returns an error message, or nullopt when valid.
  std::function<std::optional<std::string>(const Value&)> validator;

  static Key boolean(std::string path, bool def);
  static Key integer(std::string path, std::int64_t def);
  static Key number(std::string path, double def);
  static Key string(std::string path, std::string def);
  static Key choice(std::string path, std::string def, std::vector<std::string> choices);
  static Key file(std::string path, std::string def);
  static Key numbers(std::string path, std::vector<double> def);
  static Key strings(std::string path, std::vector<std::string> def);
  static Key rows(std::string path, std::vector<std::vector<double>> def);

  Key& range(double lo, double hi);
  Key& atLeast(double lo);
  Key& size(std::size_t lo, std::size_t hi);
  Key& describe(std::string text);
  Key& inUnit(std::string u);
  Key& reloadable(bool r = true);
  Key& required(bool r = true);
  Key& check(std::function<std::optional<std::string>(const Value&)> fn);

  std::string leaf() const;    ///< last path component
  std::string parent() const;  ///< path without the last component ("" at top level)
};

struct Section {
  enum class Kind {
    Mapping,  ///< fixed keys below it
    List,     ///< a list of mappings; its keys describe one entry (the default list is empty)
    Names,    ///< free names (joints, links, ...) mapping to a value; its keys describe one value
  };
  std::string path;
  std::string doc;
  Kind kind = Kind::Mapping;
  std::string value_doc;  ///< Names: what each name maps to ("number", "list of SSVs", ...)
};

class Schema {
 public:
  /// Declares a mapping. Its parent section must be declared first (top-level sections need none).
  /// Declaring an existing section again is allowed when the documentation is empty or equal.
  Schema& section(std::string path, std::string doc, Section::Kind kind = Section::Kind::Mapping,
                  std::string value_doc = {});
  /// Adds a key; its parent section must exist and the path must be new. The default must satisfy
  /// the key's own type, range and validator (checked here: a schema bug is a logic_error).
  Schema& add(Key key);

  const Key* findKey(std::string_view path) const;
  const Section* findSection(std::string_view path) const;
  const std::vector<Key>& keys() const { return keys_; }
  const std::vector<Section>& sections() const { return sections_; }

  /// Nearest valid key or section to an unknown path (edit distance; siblings first), or "".
  std::string nearest(std::string_view unknown_path) const;

  /// A complete configuration file holding every default, each key documented in a comment.
  std::string renderDefaults(std::string_view title = {}) const;

  /// Validates a value against a key's type, range, length and validator. Returns the error message.
  static std::optional<std::string> checkValue(const Key& key, const Value& v);

 private:
  struct Child {
    bool is_section;
    std::size_t index;
  };
  std::vector<Child> childrenOf(std::string_view path) const;
  void renderSection(std::string& out, std::string_view path, int indent) const;

  std::vector<Section> sections_;
  std::vector<Key> keys_;
  std::vector<std::pair<bool, std::size_t>> order_;  // declaration order of sections and keys
};

// ---- files, diagnostics and the dynamic Config ----------------------------------------------------

struct SourceLocation {
  std::string file;
  int line = 0;    ///< 1-based; 0 when the value is the schema default
  int column = 0;  ///< 1-based
  std::string str() const;  ///< "file:line:col" (or "file" without a position)
};

/// Where a YAML node is, in `file` (line and column 0 when the node has no mark).
SourceLocation locationOf(const std::string& file, const YAML::Node& node);

/// One problem in a configuration file.
struct Diagnostic {
  SourceLocation where;
  std::string key;         ///< dotted key path ("" for file-level problems)
  std::string message;
  std::string suggestion;  ///< nearest valid key for unknown keys, nearest choice for enums
  /// "file:line:col: error: key 'http.port': 70000 is out of range [1, 65535]" (overstepd.yaml)
  std::string str() const;
  /// "file:line:col: http.port: 70000 is out of range [1, 65535]" (the modules' data files)
  std::string brief() const;
};

class ConfigError : public std::runtime_error {
 public:
  enum class Style { Service, Brief };  ///< which of Diagnostic::str / brief makes what()
  explicit ConfigError(std::vector<Diagnostic> diagnostics, Style style = Style::Service);
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }

 private:
  std::vector<Diagnostic> diagnostics_;
};

/// Converts a YAML node to a value of the key's type (no range check). On failure returns nullopt
/// and sets `why` ("expected a number, got 'abc'"), `at` (the offending node: an element of a
/// list, or the node itself) and `element` ("[2]", "[0][2]" for an element; "" for the node).
std::optional<Value> convertNode(const Key& key, const YAML::Node& node, std::string& why,
                                 YAML::Node& at, std::string* element = nullptr);

/// "a mapping", "a list", "'abc'", "the quoted string \"abc\"": a node as error messages show it.
std::string describeNode(const YAML::Node& n);

class Config {
 public:
  struct Entry {
    Value value;
    ValueType type = ValueType::String;
    bool set_in_file = false;
    bool reloadable = false;
    SourceLocation where;
  };

  /// All defaults of the schema (what an empty file gives).
  static Config defaults(const Schema& schema);

  /// The file it was read from ("" for defaults) and its folder (for relative paths).
  const std::filesystem::path& file() const { return file_; }

  bool has(std::string_view key) const { return entries_.find(key) != entries_.end(); }
  bool isSet(std::string_view key) const;  ///< given in the file rather than defaulted
  const Value& value(std::string_view key) const;
  const Entry& entry(std::string_view key) const;

  /// Typed access. Asking for a key the schema lacks, or with the wrong type, is a logic_error:
  /// that is a programming error, the file itself has been validated already.
  bool getBool(std::string_view key) const;
  std::int64_t getInt(std::string_view key) const;
  double getDouble(std::string_view key) const;
  const std::string& getString(std::string_view key) const;  ///< String, Enum and Path keys
  const std::vector<double>& getDoubles(std::string_view key) const;
  const std::vector<std::string>& getStrings(std::string_view key) const;
  /// A Path key resolved against the configuration file's folder (absolute paths unchanged).
  std::filesystem::path getPath(std::string_view key) const;

  /// Keys whose value differs between *this and other (both from the same schema).
  std::vector<std::string> changedKeys(const Config& other) const;

  /// What a running daemon adopts on reload: a copy of *this whose reloadable keys take next's
  /// values (the others keep the running value until a restart).
  Config reloadFrom(const Config& next) const;

  const std::map<std::string, Entry, std::less<>>& entries() const { return entries_; }

 private:
  friend Config parseConfig(const Schema&, std::string_view, const std::filesystem::path&);
  std::filesystem::path file_;
  std::map<std::string, Entry, std::less<>> entries_;
};

/// Parses and validates YAML text; `file` names it in messages and anchors relative paths.
/// Throws ConfigError listing every problem (syntax, type, range, unknown and duplicate keys).
Config parseConfig(const Schema& schema, std::string_view yaml, const std::filesystem::path& file);

/// Reads and validates a file. A missing or unreadable file is a ConfigError too.
Config loadConfig(const Schema& schema, const std::filesystem::path& file);

/// The text of a data file, or a ConfigError naming it ("cannot read …", "is a directory").
std::string readTextFile(const std::filesystem::path& file, std::string_view what = "file",
                         ConfigError::Style style = ConfigError::Style::Brief);

/// YAML::Load with syntax errors as a ConfigError at file:line:col ("YAML syntax error: …").
YAML::Node loadYaml(std::string_view text, const std::string& file,
                    ConfigError::Style style = ConfigError::Style::Brief);

}  // namespace overstep::model
