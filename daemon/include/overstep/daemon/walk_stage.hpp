#pragma once
// The walking stage (section `walking` of overstepd.yaml): the footstep planner, the walking-pattern
// generator and the kinematic evaluation on a planner thread, the feedback controller on the 1 kHz
// control loop, and the `sim` robot, walking a course on a shipped scene again and again.
#include "overstep/daemon/stages.hpp"

namespace overstep::daemon {
void addWalkingSchema(Schema& s);
StageFactory walkingStageFactory();
}  // namespace overstep::daemon
