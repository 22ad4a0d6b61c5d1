#pragma once
// The stages overstepd knows. Each entry declares the stage's configuration section(s), says whether
// a configuration enables it, and creates it. Adding a stage = one file with its Stage subclass and
// schema function, and one entry in builtinStages() (daemon/src/stages.cpp).
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/schema.hpp"
#include "overstep/daemon/stage.hpp"

namespace overstep::daemon {

struct StageFactory {
  std::string name;
  std::function<void(Schema&)> add_schema;
  std::function<bool(const Config&)> enabled;  ///< configured in this file (e.g. <name>.enabled)
  std::function<std::unique_ptr<Stage>(const Config&)> create;
};

/// In start-up order (the lifecycle stops them in reverse order).
const std::vector<StageFactory>& builtinStages();

}  // namespace overstep::daemon
