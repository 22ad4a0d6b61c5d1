#pragma once
// The perception stage (section `perception` of overstepd.yaml). Without perception/ (the sanitizer
// tree) the section is still accepted, so one file serves every build, and the stage is skipped.
#include "overstep/daemon/stages.hpp"

namespace overstep::daemon {
void addPerceptionSchema(Schema& s);
StageFactory perceptionStageFactory();
}  // namespace overstep::daemon
