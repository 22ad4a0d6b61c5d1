#pragma once
// DistanceSets over the model's collision code (model/collision_model.hpp), for the collision cost
// terms of costs.hpp: the robot's self-collision pairs, and the robot's parts against the obstacles
// of a CollisionWorld. Each owns its kinematics and collision workspace (one per thread), so the
// distances can be evaluated at any q (also at the shifted q of a Hessian difference) without
// disturbing the caller's kinematics.
#include <memory>

#include "overstep/control/costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"

namespace overstep::control {

/// All self-collision pairs of a CollisionModel. Keeps references to both models.
class SelfCollisionDistances final : public DistanceSet {
 public:
  SelfCollisionDistances(const model::Model& model, const model::CollisionModel& cmodel);
  int nq() const noexcept override { return model_->nq(); }
  int capacity() const noexcept override { return cmodel_->npairs(); }
  int evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) override;
  std::unique_ptr<DistanceSet> clone() const override;
  void shareKinematics(const model::Data* kinematics) noexcept override { shared_ = kinematics; }
  const model::CollisionData& collisionData() const noexcept { return cdata_; }

 private:
  const model::Model* model_;
  const model::CollisionModel* cmodel_;
  model::Data data_;
  model::CollisionData cdata_;
  const model::Data* shared_ = nullptr;
};

/// Robot parts against the obstacles of a CollisionWorld (pairs closer than the cutoff, at most
/// `capacity`). The world is referenced, not copied: setWorld() swaps it (e.g. a new snapshot);
/// nullptr means an empty world.
class ObstacleDistances final : public DistanceSet {
 public:
  ObstacleDistances(const model::Model& model, const model::CollisionModel& cmodel,
                    const model::CollisionWorld* world, int capacity = 256);
  void setWorld(const model::CollisionWorld* world) noexcept { world_ = world; }
  int nq() const noexcept override { return model_->nq(); }
  int capacity() const noexcept override { return capacity_; }
  int evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) override;
  std::unique_ptr<DistanceSet> clone() const override;
  void shareKinematics(const model::Data* kinematics) noexcept override { shared_ = kinematics; }
  const model::CollisionData& collisionData() const noexcept { return cdata_; }

 private:
  const model::Model* model_;
  const model::CollisionModel* cmodel_;
  const model::CollisionWorld* world_;
  int capacity_;
  model::Data data_;
  model::CollisionData cdata_;
  const model::Data* shared_ = nullptr;
};

/// Adds the self-collision and obstacle terms of a CostConfig (weights > 0) to `set`. `world` may
/// be null (obstacle term still added, evaluating to 0 until a world is set on its distance set).
void addCollisionCosts(CostSet& set, const CostConfig& cfg, const model::Model& model,
                       const model::CollisionModel& cmodel, const model::CollisionWorld* world,
                       int world_capacity = 256);

}  // namespace overstep::control
