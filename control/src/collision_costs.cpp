#include "overstep/control/collision_costs.hpp"

#include <stdexcept>

namespace overstep::control {

SelfCollisionDistances::SelfCollisionDistances(const model::Model& model,
                                               const model::CollisionModel& cmodel)
    : model_(&model), cmodel_(&cmodel), data_(model), cdata_(cmodel, 1) {
  if (cmodel.nq() != model.nq()) throw std::invalid_argument("self collision: collision model of another robot");
}

int SelfCollisionDistances::evaluate(const CVecRef& q, double, VecRef d, MatRef grad) {
  model::forwardKinematics(*model_, data_, q);
  model::updateCollisionGeometry(*cmodel_, *model_, data_, cdata_);
  model::computeSelfDistances(*cmodel_, *model_, data_, cdata_, true);
  const int n = cmodel_->npairs();
  for (int k = 0; k < n; ++k) d(k) = cdata_.self[static_cast<std::size_t>(k)].distance;
  grad.topRows(n) = cdata_.self_gradient;
  return n;
}

std::unique_ptr<DistanceSet> SelfCollisionDistances::clone() const {
  return std::make_unique<SelfCollisionDistances>(*this);
}

ObstacleDistances::ObstacleDistances(const model::Model& model, const model::CollisionModel& cmodel,
                                     const model::CollisionWorld* world, int capacity)
    : model_(&model), cmodel_(&cmodel), world_(world), capacity_(capacity), data_(model), cdata_(cmodel, capacity) {
  if (cmodel.nq() != model.nq()) throw std::invalid_argument("obstacle collision: collision model of another robot");
  if (capacity < 1) throw std::invalid_argument("obstacle collision: capacity must be >= 1");
}

int ObstacleDistances::evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) {
  if (!world_) return 0;
  model::forwardKinematics(*model_, data_, q);
  model::updateCollisionGeometry(*cmodel_, *model_, data_, cdata_);
  const int n = model::computeWorldDistances(*cmodel_, *model_, data_, *world_, cutoff, cdata_, true);
  for (int k = 0; k < n; ++k) d(k) = cdata_.world_hits[static_cast<std::size_t>(k)].distance.distance;
  grad.topRows(n) = cdata_.world_gradient.topRows(n);
  return n;
}

std::unique_ptr<DistanceSet> ObstacleDistances::clone() const {
  return std::make_unique<ObstacleDistances>(*this);
}

void addCollisionCosts(CostSet& set, const CostConfig& cfg, const model::Model& model,
                       const model::CollisionModel& cmodel, const model::CollisionWorld* world,
                       int world_capacity) {
  if (cfg.self_collision > 0.0 && cmodel.npairs() > 0) {
    set.add(std::make_unique<CollisionCost>(std::string(kSelfCollisionCost),
                                            std::make_unique<SelfCollisionDistances>(model, cmodel),
                                            cfg.self_activation_distance, cfg.self_collision));
  }
  if (cfg.obstacle_collision > 0.0) {
    set.add(std::make_unique<CollisionCost>(
        std::string(kObstacleCollisionCost),
        std::make_unique<ObstacleDistances>(model, cmodel, world, world_capacity),
        cfg.obstacle_activation_distance, cfg.obstacle_collision));
  }
}

}  // namespace overstep::control
