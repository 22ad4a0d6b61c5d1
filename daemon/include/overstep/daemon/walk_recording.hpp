#pragma once
// `overstep walk --mcap FILE`: the walk written to MCAP with the channels of overstepd's live
// stream (dashboard.hpp), so the dashboard, Foxglove or Lichtblick replay it. Written after the
// walk from its report (the walk itself runs faster than real time): the robot's posed collision
// model and /tf at WalkOptions::posture_interval, the costs at series_interval, the balance and
// footstep plan, the scene's obstacles and step surfaces, and each step's integrated cost with the
// evaluation's prediction (/overstep/steps). Times: now + the walk's own time.
#include <string>

#include "overstep/runtime/walk_report.hpp"

namespace overstep::daemon {

/// Throws web::McapError / std::runtime_error naming the file.
void writeWalkMcap(const runtime::WalkReport& report, const runtime::WalkOptions& options, const std::string& file);

}  // namespace overstep::daemon
