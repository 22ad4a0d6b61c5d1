#pragma once
// Drawings of a footstep plan and its walking pattern (`overstep plan --svg`): the plan over the
// scene from the top (surfaces, obstacle SSVs, soles, swing paths, CoM / CoP / ZMP paths) and the
// CoM / CoP reference / multi-body ZMP over time. Not on any hot path.
#include <string>
#include <vector>

#include "overstep/model/svg.hpp"
#include "overstep/model/world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/walking_pattern.hpp"
#include "overstep/planning/zmp.hpp"

namespace overstep::planning {

/// Top view. `pattern` and `zmp` may be null.
model::svg::SvgDocument drawPlanTopView(const std::vector<model::StepSurface>& surfaces,
                                        const std::vector<model::Obstacle>& obstacles, const FootstepPlan& plan,
                                        const WalkingConfig& config, const WalkingPattern* pattern,
                                        const ZmpReport* zmp, const std::string& title);

/// CoM, CoP reference, three-mass ZMP and multi-body ZMP along one axis (0: x, 1: y) over time.
model::svg::LinePlot plotCopZmp(const WalkingPattern& pattern, const ZmpReport* zmp, int axis);

}  // namespace overstep::planning
