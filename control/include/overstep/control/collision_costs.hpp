#pragma once
// DistanceSets over the model's collision code (model/collision_model.hpp), for the collision cost
// terms of costs.hpp: the robot's self-collision pairs, and the robot's parts against the obstacles
// of a CollisionWorld. Each owns its kinematics and collision workspace (one per thread), so the
// distances can be evaluated at any q (also at the shifted q of a Hessian difference) without
// disturbing the caller's kinematics.
#include <cmath>
#include <cstdint>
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
///
/// Every solid thing is in the world, steppable objects included (their risers and edges are
/// obstacles for the swing foot and the shins). Only the support contact is left out: a pair of a
/// *support part* (setSupportLinks: the feet's parts) and an obstacle part whose surface point
/// nearest to the foot part lies no higher than the part's bottom plus `tolerance` and — when the
/// foot's support height is known (setSupportHeights: the surface it stands on, or lands on while
/// it swings) — within `tolerance` of that height: the foot standing on a tread (also next to its
/// edge, where a swept-sphere cover is rounded), or landing on it. The same foot against a riser in
/// front of or beside it (a contact above its sole) still counts, so does a bar, an edge or a lower
/// tread underneath a swinging sole (a contact below the height it lands at), and so does every
/// other link (shins, knees).
class ObstacleDistances final : public DistanceSet {
 public:
  ObstacleDistances(const model::Model& model, const model::CollisionModel& cmodel,
                    const model::CollisionWorld* world, int capacity = 256);
  void setWorld(const model::CollisionWorld* world) noexcept { world_ = world; }
  const model::CollisionWorld* world() const noexcept { return world_; }
  /// The links whose parts rest on the ground (the feet: each sole's link and the links below it),
  /// and the height tolerance (m) of the support contact. Configuration time.
  void setSupportLinks(const std::vector<int>& links, double tolerance = 0.02);
  /// Per foot: the links of the left and of the right foot (supportLinks of each sole frame).
  void setSupportLinks(const std::vector<int>& left, const std::vector<int>& right, double tolerance = 0.02);
  /// The height of the surface each foot stands on or lands on (NaN: unknown, any height below the
  /// sole is support; also for parts given without a foot). Every cycle; no allocation.
  void setSupportHeights(double left_z, double right_z) noexcept {
    support_z_[0] = left_z;
    support_z_[1] = right_z;
  }
  int nq() const noexcept override { return model_->nq(); }
  int capacity() const noexcept override { return capacity_; }
  int evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) override;
  std::unique_ptr<DistanceSet> clone() const override;
  void shareKinematics(const model::Data* kinematics) noexcept override { shared_ = kinematics; }
  const model::CollisionData& collisionData() const noexcept { return cdata_; }
  /// The nearest pair the last evaluate() reported (support contacts left out): which robot link
  /// and which obstacle (link -1 when none was reported). The kinematic evaluation names the
  /// collision with it.
  struct Nearest {
    int link = -1;
    std::uint32_t obstacle_id = 0;
    double distance = INFINITY;
  };
  const Nearest& lastNearest() const noexcept { return nearest_; }

 private:
  const model::Model* model_;
  const model::CollisionModel* cmodel_;
  const model::CollisionWorld* world_;
  int capacity_;
  Nearest nearest_;
  std::vector<char> support_part_;  ///< per robot part: 0 none, 1 left foot, 2 right foot, 3 a foot
  double support_z_[2] = {NAN, NAN};
  double support_tolerance_ = 0.02;
  model::Data data_;
  model::CollisionData cdata_;
  const model::Data* shared_ = nullptr;
};

/// The feet of a robot for ObstacleDistances::setSupportLinks: the links carrying the given sole
/// frames and every link below them (a toe).
std::vector<int> supportLinks(const model::Model& model, const std::vector<int>& sole_frames);

/// The obstacle distance set of a cost set's obstacle-collision term, nullptr when it has none.
ObstacleDistances* obstacleDistances(CostSet& set);

/// Adds the self-collision and obstacle terms of a CostConfig (weights > 0) to `set`. `world` may
/// be null (obstacle term still added, evaluating to 0 until a world is set on its distance set).
void addCollisionCosts(CostSet& set, const CostConfig& cfg, const model::Model& model,
                       const model::CollisionModel& cmodel, const model::CollisionWorld* world,
                       int world_capacity = 256);

}  // namespace overstep::control
