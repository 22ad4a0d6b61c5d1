#pragma once
// Every YAML file kind the project reads, with its schema (model/schema.hpp): what
// `overstep config --print-defaults KIND` prints and `overstep config --check KIND FILE` reads.
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/model/schema.hpp"

namespace overstep::daemon {

struct FileKind {
  std::string name;   ///< overstepd, robot, collision, walking, control, scene, perception, scenario
  std::string title;  ///< first comment line of the printed defaults
  /// The kind's schema; its defaults are the declared defaults (the structs' initialisers).
  std::function<model::Schema()> schema;
  /// Reads YAML text of this kind with the kind's own reader (name: for messages) and renders the
  /// values read as a documented file, in the form of renderDefaults(). Throws what the reader
  /// throws (model::ConfigError).
  std::function<std::string(const std::string& yaml, const std::string& name)> reread;
};

/// Every kind, in the order of the brief's list.
const std::vector<FileKind>& fileKinds();
/// The kind named `name`, or nullptr.
const FileKind* findFileKind(std::string_view name);

}  // namespace overstep::daemon
