#pragma once
// Binds the keys of a YAML file kind to the fields of a C++ struct, declared once:
//
//   void describe(Binder& b, FeedbackConfig& c) {
//     b.number("alpha", c.alpha).atLeast(0).describe("Nullspace gain α.");
//     b.section("limits", "Bounds.", [&](Binder& s) { s.number("max", c.max).inUnit("m"); });
//   }
//
// The same function serves twice:
//  * reading (Binder(node, file)): each declared key present in the node is converted, checked
//    against its type, range and validator and written to its field; absent keys keep the field's
//    value; unknown and duplicate keys are errors with the nearest valid key suggested;
//  * declaring (Binder(schema)): each key enters the Schema with the field's current value as its
//    default. Called on a default-constructed struct, the struct's member initialisers are the
//    declared defaults; there is no second list of defaults.
//
// Errors throw model::ConfigError (Style::Brief): "file:line:col: key.path: message (did you mean
// 'x'?)". Checks that need several fields (min <= max) run in the describe function after
// Binder::apply(), or in the caller after reading, with Binder::fail / Binder::at for the position.
#include <deque>
#include <functional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "overstep/model/schema.hpp"

namespace overstep::model {

class Binder {
 public:
  /// Declaring into `schema` under `prefix` (dotted; "" at the top).
  explicit Binder(Schema& schema, std::string prefix = {});
  /// Reading `node` (a mapping, or null/undefined for "all defaults") of file `source`; `prefix` is
  /// the key path of the node in messages.
  Binder(const YAML::Node& node, std::string source, std::string prefix = {});
  Binder(const Binder&) = delete;
  Binder& operator=(const Binder&) = delete;
  ~Binder() = default;

  bool reading() const { return schema_ == nullptr; }
  const std::string& source() const { return source_; }
  /// The key path of a name at this level ("walking.foot.width").
  std::string path(std::string_view name = {}) const;

  // Scalar and list keys. The returned Key is refined with its setters (range, unit, describe…);
  // the value is checked and written when the binder applies (apply(), close(), or the next
  // section) — so read fields only after apply().
  Key& number(std::string name, double& field);
  Key& integer(std::string name, int& field);
  Key& boolean(std::string name, bool& field);
  Key& string(std::string name, std::string& field);
  Key& choice(std::string name, std::string& field, std::vector<std::string> choices);
  Key& file(std::string name, std::string& field);  ///< a path (relative to the file's folder)
  Key& numbers(std::string name, std::vector<double>& field);
  Key& strings(std::string name, std::vector<std::string>& field);
  Key& rows(std::string name, std::vector<std::vector<double>>& field);
  /// A fixed-size vector (Eigen::Vector3d, std::array<double, 3>) as a list of numbers.
  template <class Vec>
  Key& vector(std::string name, Vec& field, int n) {
    std::vector<double> def(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) def[static_cast<std::size_t>(i)] = static_cast<double>(field[i]);
    Key& k = add(Key::numbers(std::move(name), std::move(def)), [&field, n](const Value& v) {
      const auto& l = std::get<std::vector<double>>(v);
      for (int i = 0; i < n; ++i) field[i] = static_cast<std::decay_t<decltype(field[i])>>(l[static_cast<std::size_t>(i)]);
    });
    k.size(static_cast<std::size_t>(n), static_cast<std::size_t>(n));
    return k;
  }

  /// A nested mapping (absent or null: its defaults).
  void section(std::string name, std::string doc, const std::function<void(Binder&)>& fn);

  /// A list of mappings, each read into a new T by `fn` (the list replaces the field's when
  /// given). Declaring describes one default T as the entries' template.
  template <class T>
  void list(std::string name, std::string doc, std::vector<T>& items,
            const std::type_identity_t<std::function<void(Binder&, T&)>>& fn) {
    listImpl(std::move(name), std::move(doc), [&] { items.clear(); },
             [&](Binder& b) { fn(b, items.emplace_back()); }, [&](Binder& b) {
               T t{};
               fn(b, t);
             });
  }

  /// Free names (joints, links) mapping to numbers: `comfort_pose: {knee: 0.3}`.
  void numberMap(std::string name, std::string doc, std::vector<std::pair<std::string, double>>& entries);

  /// One name of listMap with its list and where the name stands.
  template <class T>
  struct NamedList {
    std::string name;
    std::vector<T> items;
    SourceLocation where;
  };
  /// Free names mapping to lists of mappings: `links: {thigh: [{type: line, ...}, ...]}`.
  template <class T>
  void listMap(std::string name, std::string doc, std::vector<NamedList<T>>& entries,
               const std::type_identity_t<std::function<void(Binder&, T&)>>& fn) {
    listMapImpl(std::move(name), std::move(doc), [&] { entries.clear(); },
                [&](const std::string& n, const SourceLocation& w) { entries.push_back({n, {}, w}); },
                [&](Binder& b) { fn(b, entries.back().items.emplace_back()); }, [&](Binder& b) {
                  T t{};
                  fn(b, t);
                });
  }

  /// Also accepted at this level without being read here (sections owned by another reader).
  void ignore(std::string name, std::string doc = {});

  /// Writes every pending key to its field now (reading), or enters it into the schema.
  void apply();
  /// apply(), then (reading) rejects unknown and duplicate keys. Called by section/list for their
  /// children; the owner of a top-level binder calls it once at the end.
  void close();

  /// Was `name` given in the node (reading)? False when declaring.
  bool has(std::string_view name) const;
  /// The YAML node of `name` at this level (undefined when absent or declaring).
  YAML::Node node(std::string_view name = {}) const;
  /// Position of `name`'s value (or of this mapping when name is empty, or the key is absent).
  SourceLocation at(std::string_view name = {}) const;
  /// Throws a ConfigError at `name`'s value, key path path(name).
  [[noreturn]] void fail(std::string_view name, const std::string& message) const;

 private:
  struct Pending {
    Key key;
    std::function<void(const Value&)> set;
  };
  Key& add(Key key, std::function<void(const Value&)> set);
  void declareName(const std::string& name);
  void listImpl(std::string name, std::string doc, const std::function<void()>& clear,
                const std::function<void(Binder&)>& read_one, const std::function<void(Binder&)>& declare_one);
  void listMapImpl(std::string name, std::string doc, const std::function<void()>& clear,
                   const std::function<void(const std::string&, const SourceLocation&)>& begin_entry,
                   const std::function<void(Binder&)>& read_one, const std::function<void(Binder&)>& declare_one);
  /// Declares a list/names section (declaring: with its entries' template), or returns its node
  /// (reading; the field is cleared when the key is given).
  YAML::Node beginEntries(const std::string& name, std::string doc, Section::Kind kind, std::string value_doc,
                          const std::function<void()>& clear, const std::function<void(Binder&)>& declare_one);
  /// Each element of a sequence node as a mapping read by read_one.
  void readItems(const YAML::Node& seq, const std::string& path, const std::function<void(Binder&)>& read_one) const;

  Schema* schema_ = nullptr;
  YAML::Node node_;
  std::string source_;
  std::string prefix_;
  std::deque<Pending> pending_;
  std::vector<std::string> names_;  // every name declared at this level
};

/// The Schema a describe function declares for a default-constructed T.
template <class T>
using Describe = void (*)(Binder&, T&);

template <class T>
Schema schemaOf(Describe<T> describe) {
  Schema s;
  T t{};
  Binder b(s);
  describe(b, t);
  b.close();
  return s;
}

/// Reads `node` of `source` into `out` with `describe` (keys absent keep out's values).
template <class T>
void readInto(const YAML::Node& node, const std::string& source, T& out, std::type_identity_t<Describe<T>> describe,
              std::string prefix = {}) {
  try {
    Binder b(node, source, std::move(prefix));
    describe(b, out);
    b.close();
  } catch (const YAML::Exception& e) {  // a node of a shape no check foresaw: still a position
    throw ConfigError({{{source, e.mark.line + 1, e.mark.column + 1}, "", e.msg, ""}}, ConfigError::Style::Brief);
  }
}

/// The values of `value` as a documented YAML file (the schema of `value` rendered): what
/// `overstep config --print-defaults` prints for a default value.
template <class T>
std::string renderValues(const T& value, std::type_identity_t<Describe<T>> describe, std::string_view title = {}) {
  Schema s;
  T t = value;
  Binder b(s);
  describe(b, t);
  b.close();
  return s.renderDefaults(title);
}

}  // namespace overstep::model
