#pragma once
// Walking a course leg after leg with one persistent 1 kHz control loop (overstepd's walking
// stage; `overstep walk` builds everything per walk instead, see walk_session.hpp).
//
//  - PatternHandover is the loop's ReferenceSource. The planner thread hands it each new walking
//    pattern while the loop runs; the loop switches to it at its next cycle (the pattern's t = 0
//    is that cycle) and holds the final posture once a pattern has ended. Single producer: the
//    planner thread owns every pattern and frees it only after the loop has moved on, so the
//    control thread never allocates, frees, locks or waits (atomics only).
//  - WalkWorld loads what a walk needs once (scene, robot, control file, costs, planner, pattern
//    generator, kinematic evaluator) and plans one leg at a time from the current stance: footstep
//    plan, walking pattern, kinematic evaluation with re-initialisation (paper §4.3.1).
#include <Eigen/Core>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"
#include "overstep/planning/walk_session.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::planning {

/// A ReferenceSource whose walking pattern is replaced while the control loop runs.
class PatternHandover final : public control::ReferenceSource {
 public:
  explicit PatternHandover(const model::TaskSpace& tasks);
  ~PatternHandover() override;

  // --- planner thread (one producer) ---
  /// Hands over the next pattern; the loop starts it at its next cycle. Refused (false) while the
  /// previously handed-over pattern has not been picked up yet (see taken()). Frees the patterns
  /// the loop no longer uses.
  bool publish(std::shared_ptr<const WalkingPattern> pattern);
  /// The last published pattern is the one the loop runs.
  bool taken() const noexcept;
  /// The last published pattern was picked up and has ended (the reference holds its final
  /// posture).
  bool idle() const noexcept;
  /// Frees every pattern but the running one (call only while the loop is stopped, or use publish).
  void release();

  // --- control thread ---
  bool reference(double t, control::ControlReference& ref) noexcept override;

  // --- any thread ---
  std::uint64_t patternsStarted() const noexcept { return started_.load(std::memory_order_acquire); }
  std::uint64_t patternsFinished() const noexcept { return finished_.load(std::memory_order_acquire); }
  /// Steps whose touch-down has passed, over every pattern run.
  std::uint64_t stepsCompleted() const noexcept { return steps_done_.load(std::memory_order_relaxed); }
  /// s into the running pattern.
  double patternTime() const noexcept { return tau_.load(std::memory_order_relaxed); }

 private:
  const model::TaskSpace* tasks_;
  PatternTaskMap map_;
  // Owned by the planner thread: every published pattern not yet released.
  std::vector<std::shared_ptr<const WalkingPattern>> owned_;
  const WalkingPattern* last_published_ = nullptr;
  std::atomic<const WalkingPattern*> pending_{nullptr};  ///< latest published (never cleared)
  std::atomic<const WalkingPattern*> active_{nullptr};   ///< the one the loop runs
  // Control thread only.
  const WalkingPattern* current_ = nullptr;
  double t0_ = 0.0;
  std::size_t next_step_ = 0;
  bool ended_ = false;
  // Published by the control thread.
  std::atomic<std::uint64_t> started_{0}, finished_{0}, steps_done_{0};
  std::atomic<double> tau_{0.0};
};

/// One leg of a course: planned, generated, evaluated.
struct LegPlan {
  bool ok = false;               ///< a plan that reaches the goal and (unless rejected) may be run
  bool cancelled = false;        ///< stopped by the cancel callback
  bool partial = false;          ///< the planner ran out of budget: steps towards the goal (run
                                 ///< them, then plan again from where they end)
  std::string message;
  std::string failed_stage;      ///< when !ok: "plan" (footsteps) or "evaluation" (pattern, evaluation)
  std::string plan_status;       ///< FootstepPlanner status
  std::shared_ptr<const WalkingPattern> pattern;
  Stance final_stance;           ///< the footholds after the last step
  Eigen::VectorXd q_end;         ///< evaluated model state at the last touch-down
  Eigen::Vector3d final_com = Eigen::Vector3d::Zero();  ///< pattern CoM at its end
  int steps = 0, reinitialised_steps = 0, infeasible_steps = 0;
  double planning_time = 0.0, generation_time = 0.0, evaluation_time = 0.0;  ///< s wall clock
};

/// What a walking course needs, loaded once. Not copyable (the costs reference its members).
class WalkWorld {
 public:
  /// Loads the scene, the robot and its walking configuration; `options.control_file` (non-empty)
  /// is read over `options` (loadControlFile). Throws std::runtime_error naming the file.
  explicit WalkWorld(const WalkOptions& options);
  WalkWorld(const WalkWorld&) = delete;
  WalkWorld& operator=(const WalkWorld&) = delete;

  const model::Model& model() const noexcept { return model_; }
  const model::TaskSpace& tasks() const noexcept { return tasks_; }
  const sim::Scene& scene() const noexcept { return scene_; }
  const WalkOptions& options() const noexcept { return opt_; }
  const WalkingConfig& walkingConfig() const noexcept { return wcfg_; }
  const control::CostSet& costs() const noexcept { return costs_; }

  /// Standing at the scene's start pose.
  Stance startStance() const;
  /// The goal pose of the scene (or the options' goal).
  FootstepGoal sceneGoal() const;
  /// A pattern without steps: standing in `stance` (the CoM settles above the feet).
  std::shared_ptr<const WalkingPattern> standing(const Stance& stance) const;
  /// A model state consistent with the pattern's start, from a guess (empty: the comfort posture
  /// at the pattern's start stance).
  Eigen::VectorXd initialPosture(const WalkingPattern& pattern, const Eigen::VectorXd& q_guess = {});

  /// Plans a leg from `from` to `goal`: footstep plan, pattern (starting with the CoM at
  /// `initial_com`, NaN: above the feet), kinematic evaluation of every step from `q_start`
  /// (options().evaluate) with re-initialisation. `cancel` is polled between the stages and steps.
  /// Never throws: failures are reported in the result.
  LegPlan planLeg(const Stance& from, const FootstepGoal& goal, const Eigen::Vector3d& initial_com,
                  const Eigen::VectorXd& q_start, const std::function<bool()>& cancel = {});

  /// A control stage on the `sim` robot starting at model state q0 (floating base included).
  std::unique_ptr<control::ControlStage> makeControlStage(const Eigen::VectorXd& q0,
                                                          const control::RtParams& rt) const;

 private:
  WalkOptions opt_;
  sim::Scene scene_;
  model::Model model_;
  model::TaskSpace tasks_;
  model::CollisionModel cmodel_;
  WalkingConfig wcfg_;
  std::vector<model::Obstacle> obstacles_;
  std::vector<model::StepSurface> surfaces_;
  model::CollisionWorld control_world_;
  bool world_filled_ = false;
  control::CostSet costs_;
  FootstepPlanner planner_;
  WalkingPatternGenerator generator_;
  KinematicEvaluator evaluator_;
};

/// The final footholds of a stance after a list of steps (next_swing: the foot after the last).
Stance stanceAfter(const Stance& start, const std::vector<StepParameters>& steps);

}  // namespace overstep::planning
