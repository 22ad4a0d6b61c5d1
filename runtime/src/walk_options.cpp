#include "overstep/runtime/walk_options.hpp"

#include <filesystem>
#include <stdexcept>

#include "overstep/model/binder.hpp"
#include "overstep/model/robot.hpp"

namespace overstep::runtime {

void describe(model::Binder& b, ControlFile& c) {
  b.section("feedback", "Feedback control (paper §4.1.2, eqs. 23–26, 28, 29).",
            [&](model::Binder& s) { control::describe(s, c.feedback); });
  b.section("costs", "Weights of the cost terms of L (paper eqs. 6, 28, 34–36).",
            [&](model::Binder& s) { control::describe(s, c.costs); });
  b.section("evaluation", "Kinematic evaluation and re-initialisation of each step (paper §4.3.1).",
            [&](model::Binder& s) { planning::describe(s, c.evaluation); });
  b.section("stabilizer", "Walking stabilisation from the F/T sensors and the IMU (paper Fig. 8).",
            [&](model::Binder& s) { control::describe(s, c.stabilizer); });
  b.section("optimization", "Predictive kinematic optimisation of every step (paper §4.3, Algorithm 1).",
            [&](model::Binder& s) { planning::describe(s, c.optimization); });
}

void loadControlFile(const std::string& path, WalkOptions& o) {
  ControlFile c{o.feedback, o.costs, o.evaluation, o.stabilizer, o.optimization};
  model::readInto(model::loadYaml(model::readTextFile(path, "control file"), path), path, c, describe);
  o.feedback = std::move(c.feedback);
  o.costs = std::move(c.costs);
  o.evaluation = std::move(c.evaluation);
  o.stabilizer = std::move(c.stabilizer);
  o.optimization = std::move(c.optimization);
}

std::string defaultControlFile(const std::string& robot) {
  const std::filesystem::path dir = std::filesystem::path(model::findRobotYaml(robot)).parent_path();
  const std::filesystem::path f = dir / "control.yaml";
  return std::filesystem::exists(f) ? f.string() : std::string();
}

}  // namespace overstep::runtime
