#pragma once
// The judge of a walk planned on perception: the executed motion against the scene's ground truth
// as it is at each instant (objects with appears_at / vanishes_at). Only the judge reads the truth;
// the planner, the evaluation and the controller never do ("planned on perception, judged on
// truth"). Used by `overstep walk --perceive` and overstepd's walking stage.
#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstdint>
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

/// One executed step as the judge saw it (index: the loop's step count, PatternHandover).
struct JudgedStep {
  double t_begin = NAN, t_end = NAN;          ///< walk time of its double support's start and its touch-down
  bool landed = false;                        ///< its touch-down was judged
  planning::Foot foot = planning::Foot::Left; ///< the foot that landed (the one the reference swung)
  bool support_ok = false;                    ///< that foot on a true surface after the touch-down
  double support_error = 0.0;                 ///< m, its largest height gap to the true surface
  double truth_min_distance = INFINITY;       ///< executed motion vs the true obstacles, while it ran
};

/// The judging of a walk as it runs — one implementation for `overstep walk --perceive` and
/// overstepd's walking stage. Fed samples of the executed motion: the posture, the walk time, the
/// reference's support contact of that cycle (ControlDiagnostics::contact and support_z: a foot's
/// contact with what lies at the height it stands or lands on is support, a true bar or edge under
/// a swinging sole is a collision, as in the controller) and the loop's step counters
/// (PatternHandover::stepsBegun, stepsCompleted). After each touch-down the foot that landed — the
/// one the reference last planned out of contact — must stand on a true surface. Samples may be
/// decimated (overstepd: about 100 Hz from a posture tap); a touch-down is judged at the first
/// sample after it.
class WalkJudge {
 public:
  explicit WalkJudge(TruthJudge& judge) : judge_(&judge) {}

  /// One sample; `with_distance` false skips the (costly) true distance of this sample.
  void sample(const Eigen::VectorXd& q, double t, const std::array<bool, 2>& contact,
              const std::array<double, 2>& support_z, std::uint64_t steps_begun, std::uint64_t steps_completed,
              bool with_distance = true);

  const std::vector<JudgedStep>& steps() const noexcept { return steps_; }
  /// Index of the step running at the last sample (begun, not yet landed); -1: none.
  int current() const noexcept { return current_; }
  double minDistance() const noexcept { return min_distance_; }
  double lastDistance() const noexcept { return last_distance_; }
  std::uint64_t collisionSamples() const noexcept { return collision_samples_; }
  int unsupportedSteps() const noexcept { return unsupported_; }

 private:
  JudgedStep& step(std::uint64_t k);
  TruthJudge* judge_;
  std::vector<JudgedStep> steps_;
  std::uint64_t begun_ = 0, completed_ = 0;
  int swinging_ = -1;  ///< the foot the reference last planned out of contact (0 left, 1 right)
  int current_ = -1;
  double min_distance_ = INFINITY, last_distance_ = INFINITY;
  std::uint64_t collision_samples_ = 0;
  int unsupported_ = 0;
};

}  // namespace overstep::daemon
