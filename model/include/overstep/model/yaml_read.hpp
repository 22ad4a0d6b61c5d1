#pragma once
// Shared helpers for the hand-written YAML parsers (controller, costs, evaluation, …): errors name
// the source file, line and column of the node and the key path.
#include <yaml-cpp/yaml.h>

#include <string>

namespace overstep::model::yaml {

/// Throws std::runtime_error "source:line:col: key: what" (no line:col when the node has no mark).
[[noreturn]] void fail(const std::string& source, const YAML::Node& n, const std::string& key,
                       const std::string& what);

/// A finite number in [lo, hi], or fail() naming the node.
double readDouble(const std::string& source, const YAML::Node& n, const std::string& key, double lo,
                  double hi);

}  // namespace overstep::model::yaml
