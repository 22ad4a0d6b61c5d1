#include "overstep/daemon/file_kinds.hpp"

#include <yaml-cpp/yaml.h>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/daemon_schema.hpp"
#include "overstep/model/binder.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/planning/minimal_scenario.hpp"
#include "overstep/planning/walking_config.hpp"
#include "overstep/runtime/walk_options.hpp"
#include "overstep/sim/scene.hpp"
#ifdef OVERSTEP_HAVE_PERCEPTION
#include "overstep/perception/pipeline.hpp"
#endif

namespace overstep::daemon {

namespace {

/// A kind read by a Binder into T with describe(Binder&, T&).
template <class T>
FileKind bound(std::string name, std::string title, model::Describe<T> describe) {
  FileKind k;
  k.name = std::move(name);
  k.title = std::move(title);
  k.schema = [describe] { return model::schemaOf<T>(describe); };
  const std::string t = k.title;
  k.reread = [t, describe](const std::string& yaml, const std::string& file) {
    T value{};
    model::readInto<T>(model::loadYaml(yaml, file), file, value, describe);
    return model::renderValues<T>(value, describe, t);
  };
  return k;
}

FileKind serviceKind() {
  FileKind k;
  k.name = "overstepd";
  k.title = "overstepd configuration: every key with its default";
  k.schema = [] { return overstepdSchema(); };
  const std::string t = k.title;
  k.reread = [t](const std::string& yaml, const std::string& file) {
    model::Schema s = overstepdSchema();
    const model::Config c = model::parseConfig(s, yaml, file);
    // The same schema (same order and docs) with the values read as its defaults.
    for (const auto& [path, entry] : c.entries()) {
      const model::Key* k = s.findKey(path);
      if (k) const_cast<model::Key*>(k)->default_value = entry.value;  // s is this function's own copy
    }
    return s.renderDefaults(t);
  };
  return k;
}

}  // namespace

const std::vector<FileKind>& fileKinds() {
  static const std::vector<FileKind> kinds = [] {
    std::vector<FileKind> v;
    v.push_back(serviceKind());
    v.push_back(bound<model::RobotFile>("robot", "robot.yaml: the robot model (model/robot.hpp)", &model::describe));
    v.push_back(bound<model::CollisionFile>("collision", "collision.yaml: the robot's SSV collision model", &model::describe));
    v.push_back(bound<planning::WalkingConfig>("walking", "walking.yaml: footsteps, timing and the walking pattern", &planning::describe));
    v.push_back(bound<runtime::ControlFile>("control", "control.yaml: feedback gains, cost weights, kinematic evaluation", &runtime::describe));
    v.push_back(bound<sim::SceneFile>("scene", "A scene file (config/scenes): floor, start, goal, camera path, objects", &sim::describe));
#ifdef OVERSTEP_HAVE_PERCEPTION
    v.push_back(bound<perception::PipelineParams>("perception", "Perception parameters: the pipeline's stages", &perception::describe));
#endif
    v.push_back(bound<planning::MinimalScenarioConfig>("scenario", "The minimal scenario of paper §3.2 (config/scenarios)", &planning::describe));
    return v;
  }();
  return kinds;
}

const FileKind* findFileKind(std::string_view name) {
  for (const auto& k : fileKinds())
    if (k.name == name) return &k;
  return nullptr;
}

}  // namespace overstep::daemon
