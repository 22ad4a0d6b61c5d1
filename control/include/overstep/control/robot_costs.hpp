#pragma once
// The cost set L_y (eq. 28) of a floating-base robot, assembled from a CostConfig: joint limits
// (base joints exempt), comfort pose (base joints weight 0 unless configured), joint velocity,
// self collision and obstacle collision (when a collision model is given). The angular-momentum
// term is the FeedbackController's (FeedbackConfig::angular_momentum). Configuration time.
#include "overstep/control/costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/robot.hpp"

namespace overstep::control {

/// `cmodel` may be null (no collision terms); `world` may be null (empty world). The world is
/// referenced, not copied: it must outlive the set and must not be mutated while a cycle runs.
CostSet makeRobotCosts(const model::Model& model, const model::CollisionModel* cmodel,
                       const model::CollisionWorld* world, const CostConfig& cfg, int world_capacity = 256);

}  // namespace overstep::control
