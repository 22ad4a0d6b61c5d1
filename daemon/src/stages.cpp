#include "overstep/daemon/stages.hpp"

#include "overstep/daemon/perception_stage.hpp"
#include "overstep/daemon/walk_stage.hpp"

namespace overstep::daemon {

const std::vector<StageFactory>& builtinStages() {
  // In start-up order (issue 7): perception, then walking (planner + 1 kHz control + sim robot).
  static const std::vector<StageFactory> stages = [] {
    std::vector<StageFactory> s;
    s.push_back(perceptionStageFactory());
    s.push_back(walkingStageFactory());
    return s;
  }();
  return stages;
}

}  // namespace overstep::daemon
