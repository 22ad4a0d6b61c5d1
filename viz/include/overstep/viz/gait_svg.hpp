#pragma once
// Drawings of a footstep plan and its walking pattern (`overstep plan --svg`): the plan over the
// scene from the top (surfaces, obstacle SSVs, soles, swing paths, CoM / CoP / ZMP paths) and the
// CoM / CoP reference / multi-body ZMP over time. Not on any hot path.
#include <string>
#include <vector>

#include "overstep/model/world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/walking_pattern.hpp"
#include "overstep/planning/zmp.hpp"
#include "overstep/viz/svg.hpp"

namespace overstep::viz {

/// Top view. `pattern` and `zmp` may be null.
svg::SvgDocument drawPlanTopView(const std::vector<model::StepSurface>& surfaces,
                                        const std::vector<model::Obstacle>& obstacles, const planning::FootstepPlan& plan,
                                        const planning::WalkingConfig& config, const planning::WalkingPattern* pattern,
                                        const planning::ZmpReport* zmp, const std::string& title);

/// CoM, CoP reference, three-mass ZMP and multi-body ZMP along one axis (0: x, 1: y) over time.
svg::LinePlot plotCopZmp(const planning::WalkingPattern& pattern, const planning::ZmpReport* zmp, int axis);

}  // namespace overstep::viz
