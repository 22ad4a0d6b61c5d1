#pragma once
// The judge of a walk planned on perception: the executed motion against the scene's ground truth
// as it is at each instant (objects with appears_at / vanishes_at). Only the judge reads the truth;
// the planner, the evaluation and the controller never do ("planned on perception, judged on
// truth"). Used by `overstep walk --perceive` and overstepd's walking stage.
#include <Eigen/Core>

#include <array>
#include <cmath>
#include <memory>
#include <vector>

#include "overstep/control/collision_costs.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::daemon {

class TruthJudge {
 public:
  /// Keeps a reference to the pipeline's robot (it must outlive the judge). The true obstacles are
  /// the objects' SSV covers made tight (inflation at most 1 cm, GroundTruthOptions), so a contact
  /// the judge reports is one with the object itself, not with a loose cover.
  TruthJudge(const runtime::WalkPipeline& pipeline, const sim::Scene& scene);

  /// Minimum distance of the robot at q to the true obstacles at time t (s), the support contact
  /// excluded as in the controller (control::ObstacleDistances); +inf when none is within 0.5 m.
  /// `support_z`: per foot the height it stands or lands on (the controller's reference,
  /// ControlReference::support_z): a true edge or bar under a swinging sole is then a collision;
  /// NaN: any contact below a sole counts as support.
  double distance(const Eigen::VectorXd& q, double t, const std::array<double, 2>& support_z = {NAN, NAN});
  /// Whether the sole of `foot` at posture q lies on a true surface at time t: every sole corner
  /// and its centre within 2 cm of the true height there. `error`: the largest height gap.
  bool supported(const Eigen::VectorXd& q, planning::Foot foot, double t, double& error);

 private:
  void refresh(double t);

  sim::Scene scene_;  ///< with a tight ground-truth cover (1 cm inflation)
  const model::Model* model_;
  planning::FootGeometry foot_;
  model::Data data_;
  int sole_[2] = {-1, -1};
  control::ObstacleDistances distances_;
  std::unique_ptr<model::CollisionWorld> world_;
  std::vector<char> exists_;
  Eigen::VectorXd d_;
  Eigen::MatrixXd g_;
};

}  // namespace overstep::daemon
