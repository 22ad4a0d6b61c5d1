#include "overstep/runtime/walk_options.hpp"

#include <filesystem>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "overstep/model/robot.hpp"

namespace overstep::runtime {

void loadControlFile(const std::string& path, WalkOptions& o) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot read the control file");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                             ": " + e.msg);
  }
  if (!root || root.IsNull()) return;
  if (!root.IsMap()) throw std::runtime_error(path + ": expected a mapping with feedback, costs, evaluation");
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key == "feedback") o.feedback = control::parseFeedbackConfig(kv.second, path);
    else if (key == "costs") o.costs = control::parseCostConfig(kv.second, path);
    else if (key == "evaluation") o.evaluation = planning::parseEvaluationConfig(kv.second, path);
    else {
      const auto m = kv.first.Mark();
      throw std::runtime_error(path + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1) +
                               ": unknown section '" + key + "' (expected feedback, costs or evaluation)");
    }
  }
}

std::string defaultControlFile(const std::string& robot) {
  const std::filesystem::path dir = std::filesystem::path(model::findRobotYaml(robot)).parent_path();
  const std::filesystem::path f = dir / "control.yaml";
  return std::filesystem::exists(f) ? f.string() : std::string();
}

}  // namespace overstep::runtime
