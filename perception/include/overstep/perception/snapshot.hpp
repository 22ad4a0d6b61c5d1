#pragma once
// Perception publishes the world contract of model/ (overstep/model/world_snapshot.hpp); these are
// its names in perception's namespace (declarations only, the types are model's).
#include "overstep/model/world_snapshot.hpp"

namespace overstep::perception {

using model::ObstacleInfo;
using model::SnapshotChannel;
using model::StageTiming;
using model::WorldSnapshot;
using model::WorldSnapshotPtr;

}  // namespace overstep::perception
