#include "overstep/control/collision_costs.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace overstep::control {

namespace {
/// Link poses and joint axes at q: the shared kinematics when they were computed at exactly this q,
/// else our own forward kinematics.
const model::Data& kinematicsAt(const model::Model& model, const model::Data* shared, model::Data& own,
                                const CVecRef& q) {
  if (shared != nullptr && shared->q.size() == q.size() && shared->q == q) return *shared;
  model::forwardKinematics(model, own, q);
  return own;
}
}  // namespace

SelfCollisionDistances::SelfCollisionDistances(const model::Model& model,
                                               const model::CollisionModel& cmodel)
    : model_(&model), cmodel_(&cmodel), data_(model), cdata_(cmodel, 1) {
  if (cmodel.nq() != model.nq()) throw std::invalid_argument("self collision: collision model of another robot");
}

int SelfCollisionDistances::evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) {
  const model::Data& kin = kinematicsAt(*model_, shared_, data_, q);
  model::updateCollisionGeometry(*cmodel_, *model_, kin, cdata_);
  // Every distance (the cost reports the smallest), but gradients only for the pairs closer than
  // the cutoff: the others have zero cost and their rows are never read.
  model::computeSelfDistances(*cmodel_, *model_, kin, cdata_, true, cutoff);
  const int n = cmodel_->npairs();
  for (int k = 0; k < n; ++k) {
    d(k) = cdata_.self[static_cast<std::size_t>(k)].distance;
    if (d(k) < cutoff) grad.row(k) = cdata_.self_gradient.row(k);
  }
  return n;
}

std::unique_ptr<DistanceSet> SelfCollisionDistances::clone() const {
  auto c = std::make_unique<SelfCollisionDistances>(*this);
  c->shared_ = nullptr;
  return c;
}

ObstacleDistances::ObstacleDistances(const model::Model& model, const model::CollisionModel& cmodel,
                                     const model::CollisionWorld* world, int capacity)
    : model_(&model), cmodel_(&cmodel), world_(world), capacity_(capacity), data_(model), cdata_(cmodel, capacity) {
  if (cmodel.nq() != model.nq()) throw std::invalid_argument("obstacle collision: collision model of another robot");
  if (capacity < 1) throw std::invalid_argument("obstacle collision: capacity must be >= 1");
}

int ObstacleDistances::evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) {
  nearest_ = Nearest{};
  if (!world_) return 0;
  const model::Data& kin = kinematicsAt(*model_, shared_, data_, q);
  model::updateCollisionGeometry(*cmodel_, *model_, kin, cdata_);
  // Distances first, then the gradient rows straight into `grad` (no capacity x nq staging matrix
  // and copy), only for the pairs whose cost is not zero.
  const int n = model::computeWorldDistances(*cmodel_, *model_, kin, *world_, cutoff, cdata_, false);
  int kept = 0;
  for (int k = 0; k < n; ++k) {
    const model::RobotWorldDistance& hit = cdata_.world_hits[static_cast<std::size_t>(k)];
    // The support contact (a foot on what is underneath it) is not a collision: the obstacle's
    // surface point nearest to a foot part lies no higher than that part's bottom (+ tolerance).
    const auto part = static_cast<std::size_t>(hit.part);
    if (part < support_part_.size() && support_part_[part]) {
      const model::Ssv& foot = cdata_.world[part];
      double bottom = foot.p[0].z();
      for (int k = 1; k < foot.pointCount(); ++k) bottom = std::min(bottom, foot.p[static_cast<std::size_t>(k)].z());
      bottom -= foot.radius;
      const model::SsvDistance& sd = hit.distance;
      const double contact_z = sd.witness_a.z() + sd.normal.z() * (foot.radius + sd.distance);
      const char which = support_part_[part];
      const double z_support = which == 1 || which == 2 ? support_z_[which - 1] : NAN;
      if (contact_z <= bottom + support_tolerance_ &&
          (std::isnan(z_support) || std::abs(contact_z - z_support) <= support_tolerance_))
        continue;
    }
    d(kept) = hit.distance.distance;
    if (d(kept) < nearest_.distance) nearest_ = {cmodel_->part(hit.part).link, hit.obstacle_id, d(kept)};
    if (d(kept) < cutoff) model::worldDistanceGradient(*cmodel_, *model_, kin, hit, grad.row(kept));
    ++kept;
  }
  return kept;
}

void ObstacleDistances::setSupportLinks(const std::vector<int>& links, double tolerance) {
  support_part_.assign(static_cast<std::size_t>(cmodel_->nparts()), 0);
  for (int i = 0; i < cmodel_->nparts(); ++i)
    for (int l : links)
      if (cmodel_->part(i).link == l) support_part_[static_cast<std::size_t>(i)] = 3;  // a foot, not which one: any height below it is support
  support_tolerance_ = tolerance;
}

void ObstacleDistances::setSupportLinks(const std::vector<int>& left, const std::vector<int>& right, double tolerance) {
  support_part_.assign(static_cast<std::size_t>(cmodel_->nparts()), 0);
  for (int i = 0; i < cmodel_->nparts(); ++i) {
    const int link = cmodel_->part(i).link;
    const bool l = std::find(left.begin(), left.end(), link) != left.end();
    const bool r = std::find(right.begin(), right.end(), link) != right.end();
    support_part_[static_cast<std::size_t>(i)] = static_cast<char>(l && r ? 3 : l ? 1 : r ? 2 : 0);
  }
  support_tolerance_ = tolerance;
}

std::vector<int> supportLinks(const model::Model& model, const std::vector<int>& sole_frames) {
  std::vector<int> out;
  for (int f : sole_frames) {
    if (f < 0 || f >= model.nframes()) continue;
    const int foot = model.frame(f).link;
    for (int l = 0; l < model.nlinks(); ++l) {
      int a = l;
      while (a >= 0 && a != foot) a = model.parent(a);
      if (a == foot && std::find(out.begin(), out.end(), l) == out.end()) out.push_back(l);
    }
  }
  return out;
}

ObstacleDistances* obstacleDistances(CostSet& set) {
  const int i = set.find(kObstacleCollisionCost);
  if (i < 0) return nullptr;
  auto* cost = dynamic_cast<CollisionCost*>(&set.term(i));
  return cost ? dynamic_cast<ObstacleDistances*>(&cost->distances()) : nullptr;
}

std::unique_ptr<DistanceSet> ObstacleDistances::clone() const {
  auto c = std::make_unique<ObstacleDistances>(*this);
  c->shared_ = nullptr;
  return c;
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
