#include "overstep/model/binder.hpp"

#include <algorithm>
#include <climits>
#include <set>

#include "overstep/model/text.hpp"

namespace overstep::model {

namespace {

[[noreturn]] void raise(const SourceLocation& where, std::string key, std::string message, std::string hint = {}) {
  throw ConfigError({{where, std::move(key), std::move(message), std::move(hint)}}, ConfigError::Style::Brief);
}

}  // namespace

Binder::Binder(Schema& schema, std::string prefix) : schema_(&schema), prefix_(std::move(prefix)) {}

Binder::Binder(const YAML::Node& node, std::string source, std::string prefix)
    : node_(node.IsDefined() ? node : YAML::Node(YAML::NodeType::Undefined)),  // a missing key: a valid, undefined node
      source_(std::move(source)),
      prefix_(std::move(prefix)) {
  if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
    raise(locationOf(source_, node_), prefix_.empty() ? "(root)" : prefix_,
          "expected a mapping, got " + describeNode(node_));
  }
}

std::string Binder::path(std::string_view name) const {
  if (name.empty()) return prefix_;
  return prefix_.empty() ? std::string(name) : prefix_ + "." + std::string(name);
}

void Binder::declareName(const std::string& name) {
  if (std::find(names_.begin(), names_.end(), name) != names_.end()) {
    throw std::logic_error("schema: '" + path(name) + "' declared twice");
  }
  names_.push_back(name);
}

Key& Binder::add(Key key, std::function<void(const Value&)> set) {
  declareName(key.path);
  pending_.push_back({std::move(key), std::move(set)});
  return pending_.back().key;
}

Key& Binder::number(std::string name, double& field) {
  return add(Key::number(std::move(name), field), [&field](const Value& v) { field = std::get<double>(v); });
}

Key& Binder::integer(std::string name, int& field) {
  Key& k = add(Key::integer(std::move(name), field),
               [&field](const Value& v) { field = static_cast<int>(std::get<std::int64_t>(v)); });
  k.range(INT_MIN, INT_MAX);
  return k;
}

Key& Binder::boolean(std::string name, bool& field) {
  return add(Key::boolean(std::move(name), field), [&field](const Value& v) { field = std::get<bool>(v); });
}

Key& Binder::string(std::string name, std::string& field) {
  return add(Key::string(std::move(name), field), [&field](const Value& v) { field = std::get<std::string>(v); });
}

Key& Binder::choice(std::string name, std::string& field, std::vector<std::string> choices) {
  return add(Key::choice(std::move(name), field, std::move(choices)),
             [&field](const Value& v) { field = std::get<std::string>(v); });
}

Key& Binder::file(std::string name, std::string& field) {
  return add(Key::file(std::move(name), field), [&field](const Value& v) { field = std::get<std::string>(v); });
}

Key& Binder::numbers(std::string name, std::vector<double>& field) {
  return add(Key::numbers(std::move(name), field),
             [&field](const Value& v) { field = std::get<std::vector<double>>(v); });
}

Key& Binder::strings(std::string name, std::vector<std::string>& field) {
  return add(Key::strings(std::move(name), field),
             [&field](const Value& v) { field = std::get<std::vector<std::string>>(v); });
}

Key& Binder::rows(std::string name, std::vector<std::vector<double>>& field) {
  return add(Key::rows(std::move(name), field),
             [&field](const Value& v) { field = std::get<std::vector<std::vector<double>>>(v); });
}

bool Binder::has(std::string_view name) const { return reading() && node(name).IsDefined(); }

YAML::Node Binder::node(std::string_view name) const {
  if (reading() && name.empty()) return node_;
  const YAML::Node& n = node_;  // const: operator[] must not insert
  if (!reading() || !n.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  const YAML::Node r = n[std::string(name)];
  return r.IsDefined() ? r : YAML::Node(YAML::NodeType::Undefined);  // never an invalid node
}

SourceLocation Binder::at(std::string_view name) const {
  const YAML::Node n = node(name);
  if (n.IsDefined()) return locationOf(source_, n);
  return node_.IsDefined() ? locationOf(source_, node_) : SourceLocation{source_, 0, 0};
}

void Binder::fail(std::string_view name, const std::string& message) const {
  raise(at(name), path(name), message);
}

void Binder::apply() {
  std::deque<Pending> todo;
  todo.swap(pending_);
  for (auto& p : todo) {
    const std::string leaf = p.key.path;
    if (!reading()) {
      p.key.path = path(leaf);
      schema_->add(std::move(p.key));
      continue;
    }
    const YAML::Node n = node(leaf);
    if (!n.IsDefined()) {
      if (p.key.is_required) raise(at(), path(leaf), "missing required key");
      continue;
    }
    std::string why, element;
    YAML::Node bad;
    auto v = convertNode(p.key, n, why, bad, &element);
    if (!v) raise(locationOf(source_, bad.IsDefined() ? bad : n), path(leaf) + element, why);
    if (auto err = Schema::checkValue(p.key, *v)) {
      std::string hint;
      if (p.key.type == ValueType::Enum) hint = nearestName(std::get<std::string>(*v), p.key.choices, 2);
      raise(locationOf(source_, n), path(leaf), *err, hint);
    }
    p.set(*v);
  }
}

void Binder::close() {
  apply();
  if (!reading() || !node_.IsMap()) return;
  std::set<std::string> seen;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const YAML::Node key = it->first;
    if (!key.IsScalar()) raise(locationOf(source_, key), path(), "keys must be plain names, got " + describeNode(key));
    const std::string name = key.Scalar();
    if (!seen.insert(name).second) {
      raise(locationOf(source_, key), path(name), "duplicate key (it is already set above in this mapping)");
    }
    if (std::find(names_.begin(), names_.end(), name) != names_.end()) continue;
    const std::string hint = nearestName(name, names_);
    if (!hint.empty()) raise(locationOf(source_, key), path(name), "unknown key", hint);
    std::string all;
    for (const auto& n : names_) all += (all.empty() ? "" : ", ") + n;
    raise(locationOf(source_, key), path(name), "unknown key (valid keys: " + all + ")");
  }
}

void Binder::section(std::string name, std::string doc, const std::function<void(Binder&)>& fn) {
  apply();
  declareName(name);
  if (!reading()) {
    schema_->section(path(name), std::move(doc));
    Binder child(*schema_, path(name));
    fn(child);
    child.close();
    return;
  }
  Binder child(node(name), source_, path(name));
  fn(child);
  child.close();
}

void Binder::ignore(std::string name, std::string doc) {
  apply();
  declareName(name);
  if (!reading()) schema_->section(path(name), doc.empty() ? "Read by another module." : std::move(doc));
}

void Binder::readItems(const YAML::Node& seq, const std::string& at_path,
                       const std::function<void(Binder&)>& read_one) const {
  for (std::size_t i = 0; i < seq.size(); ++i) {
    const YAML::Node& cseq = seq;
    Binder child(cseq[i], source_, at_path + "[" + std::to_string(i) + "]");
    if (!cseq[i].IsMap()) {
      raise(locationOf(source_, cseq[i]), child.path(), "expected a mapping, got " + describeNode(cseq[i]));
    }
    read_one(child);
    child.close();
  }
}

YAML::Node Binder::beginEntries(const std::string& name, std::string doc, Section::Kind kind, std::string value_doc,
                                const std::function<void()>& clear, const std::function<void(Binder&)>& declare_one) {
  apply();
  declareName(name);
  if (!reading()) {
    schema_->section(path(name), std::move(doc), kind, std::move(value_doc));
    Binder child(*schema_, path(name));
    declare_one(child);
    child.close();
    return YAML::Node(YAML::NodeType::Undefined);
  }
  const YAML::Node n = node(name);
  if (n.IsDefined()) clear();
  return n;
}

void Binder::listImpl(std::string name, std::string doc, const std::function<void()>& clear,
                      const std::function<void(Binder&)>& read_one, const std::function<void(Binder&)>& declare_one) {
  const YAML::Node n = beginEntries(name, std::move(doc), Section::Kind::List, {}, clear, declare_one);
  if (!n.IsDefined() || n.IsNull()) return;
  if (!n.IsSequence()) raise(locationOf(source_, n), path(name), "expected a list, got " + describeNode(n));
  readItems(n, path(name), read_one);
}

void Binder::listMapImpl(std::string name, std::string doc, const std::function<void()>& clear,
                         const std::function<void(const std::string&, const SourceLocation&)>& begin_entry,
                         const std::function<void(Binder&)>& read_one,
                         const std::function<void(Binder&)>& declare_one) {
  const YAML::Node n = beginEntries(name, std::move(doc), Section::Kind::Names, "lists of mappings of the keys below",
                                    clear, declare_one);
  if (!n.IsDefined() || n.IsNull()) return;
  if (!n.IsMap()) raise(locationOf(source_, n), path(name), "expected a mapping of names, got " + describeNode(n));
  std::set<std::string> seen;
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!it->first.IsScalar()) raise(locationOf(source_, it->first), path(name), "keys must be plain names");
    const std::string entry = it->first.Scalar();
    const std::string entry_path = path(name) + "." + entry;
    if (!seen.insert(entry).second) raise(locationOf(source_, it->first), entry_path, "listed twice");
    if (!it->second.IsSequence()) {
      raise(locationOf(source_, it->second), entry_path, "expected a list, got " + describeNode(it->second));
    }
    begin_entry(entry, locationOf(source_, it->first));
    readItems(it->second, entry_path, read_one);
  }
}

void Binder::numberMap(std::string name, std::string doc, std::vector<std::pair<std::string, double>>& entries) {
  apply();
  declareName(name);
  if (!reading()) {
    schema_->section(path(name), std::move(doc), Section::Kind::Names, "numbers");
    return;
  }
  const YAML::Node n = node(name);
  if (!n.IsDefined()) return;
  entries.clear();
  if (n.IsNull()) return;
  if (!n.IsMap()) raise(locationOf(source_, n), path(name), "expected a mapping of names to numbers, got " + describeNode(n));
  std::set<std::string> seen;
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!it->first.IsScalar()) raise(locationOf(source_, it->first), path(name), "keys must be plain names");
    const std::string entry = it->first.Scalar();
    const Key k = Key::number(path(name) + "." + entry, 0.0);
    if (!seen.insert(entry).second) raise(locationOf(source_, it->first), k.path, "listed twice");
    std::string why;
    YAML::Node bad;
    auto v = convertNode(k, it->second, why, bad);
    if (!v) raise(locationOf(source_, it->second), k.path, why);
    if (auto err = Schema::checkValue(k, *v)) raise(locationOf(source_, it->second), k.path, *err);
    entries.emplace_back(entry, std::get<double>(*v));
  }
}

}  // namespace overstep::model
