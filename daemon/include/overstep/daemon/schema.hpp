#pragma once
// Declarative configuration schema: every key overstepd understands, with its type, range, default,
// documentation and whether a running daemon applies a change on SIGHUP (reloadable).
//
// The schema is the single source of truth for validation (config.hpp), for defaults, for
// `overstep check-config FILE` and for the documented defaults (`overstepd --print-defaults`).
// Each part of the daemon declares its own section in its own file, e.g.
//
//   void addPlannerSchema(Schema& s) {
//     s.section("planner", "Footstep planner and walking pattern (issue 6)");
//     s.add(Key::number("planner.step_time", 0.8).range(0.3, 2.0).unit("s")
//               .describe("Duration of one step"));
//   }
//
// and registers it with the daemon's schema (daemon_schema.hpp). Nested sections are dotted paths.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace overstep::daemon {

enum class ValueType {
  Bool,
  Int,
  Double,
  String,
  Enum,        ///< a string from a fixed set of choices
  Path,        ///< a file or directory; relative paths resolve against the config file's folder
  DoubleList,  ///< a YAML sequence of numbers (weights, limits per joint, ...)
  StringList,
};

const char* typeName(ValueType t);

using Value = std::variant<bool, std::int64_t, double, std::string, std::vector<double>,
                           std::vector<std::string>>;

/// Renders a value as YAML text ("true", "8080", "0.5", "info", "[1, 2]").
std::string valueToYaml(const Value& v);

/// One key of the schema. Built with the factories and refined with the chained setters.
struct Key {
  std::string path;  ///< dotted: "http.limits.header_bytes"
  ValueType type = ValueType::String;
  Value default_value;
  std::optional<double> min, max;  ///< numeric range (inclusive); for lists: each element
  std::optional<std::size_t> min_size, max_size;  ///< list length
  std::vector<std::string> choices;               ///< Enum only
  std::string doc;
  std::string unit;  ///< "s", "bytes", ... shown in the documentation
  bool is_reloadable = false;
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

  Key& range(double lo, double hi);
  Key& atLeast(double lo);
  Key& size(std::size_t lo, std::size_t hi);
  Key& describe(std::string text);
  Key& inUnit(std::string u);
  Key& reloadable(bool r = true);
  Key& check(std::function<std::optional<std::string>(const Value&)> fn);

  std::string leaf() const;    ///< last path component
  std::string parent() const;  ///< path without the last component ("" at top level)
};

struct Section {
  std::string path;
  std::string doc;
};

class Schema {
 public:
  /// Declares a mapping. Its parent section must be declared first (top-level sections need none).
  /// Declaring an existing section again is allowed when the documentation is empty or equal.
  Schema& section(std::string path, std::string doc);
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

/// Optimal-string-alignment edit distance (insertions, deletions, substitutions, transpositions).
std::size_t editDistance(std::string_view a, std::string_view b);

}  // namespace overstep::daemon
