#include "overstep/control/robot_costs.hpp"

#include <cmath>

#include "overstep/control/collision_costs.hpp"

namespace overstep::control {

CostSet makeRobotCosts(const model::Model& model, const model::CollisionModel* cmodel,
                       const model::CollisionWorld* world, const CostConfig& cfg_in, int world_capacity) {
  CostConfig cfg = cfg_in;
  const int nq = model.nq(), nb = model.nBaseJoints();
  Eigen::VectorXd lo = model.qLower(), hi = model.qUpper();
  for (int j = 0; j < nq; ++j) {
    // Unlimited joints (the floating base) get limits that are never approached.
    if (!std::isfinite(lo[j])) lo[j] = -1e6;
    if (!std::isfinite(hi[j])) hi[j] = 1e6;
  }
  if (cfg.comfort_joint_weights.empty()) {
    cfg.comfort_joint_weights.assign(static_cast<std::size_t>(nq), 1.0);
    for (int j = 0; j < nb; ++j) cfg.comfort_joint_weights[static_cast<std::size_t>(j)] = 0.0;
  }
  if (cfg.velocity_joint_weights.empty()) {
    cfg.velocity_joint_weights.assign(static_cast<std::size_t>(nq), 1.0);
    for (int j = 0; j < nb; ++j) cfg.velocity_joint_weights[static_cast<std::size_t>(j)] = 0.0;
  }
  CostSet set(nq);
  addBasicCosts(set, cfg, lo, hi, model.qComfort());
  if (cmodel != nullptr) addCollisionCosts(set, cfg, model, *cmodel, world, world_capacity);
  return set;
}

}  // namespace overstep::control
