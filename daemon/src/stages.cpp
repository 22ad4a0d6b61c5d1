#include "overstep/daemon/stages.hpp"

#include "overstep/daemon/perception_stage.hpp"

namespace overstep::daemon {

const std::vector<StageFactory>& builtinStages() {
  // In start-up order; the planning and control stages follow perception as they land (issue 7).
  static const std::vector<StageFactory> stages = [] {
    std::vector<StageFactory> s;
    s.push_back(perceptionStageFactory());
    return s;
  }();
  return stages;
}

}  // namespace overstep::daemon
