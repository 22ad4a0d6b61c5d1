#pragma once
// The walking pipeline: everything between a world (step surfaces, obstacles) and the 1 kHz
// control loop, written once. `overstep walk`, `overstep plan` and overstepd's walking stage all
// run it:
//
//   footsteps (A*)  ->  walking pattern  ->  kinematic evaluation of every step with
//   re-initialisation (paper §4.3.1)  ->  multi-body ZMP feedback  ->  PatternHandover  ->
//   ControlStage (feedback controller, safety filter, sim robot) at 1 kHz
//
// WalkPipeline loads what walking needs once (robot, walking configuration, control file, foot
// collision model, costs, planner, pattern generator, kinematic evaluator) for one World. The
// world is an input — today the scene's ground truth (sceneWorld), tomorrow perception's
// snapshot — never read from a scene inside. Each stage is a function of its own (planFootsteps,
// generatePattern, evaluateStep, balance) so that a receding-horizon runtime can call them step by
// step; planLeg composes them for a whole leg. What happens is reported to a PipelineObserver
// (the per-run report of `overstep walk` is one, see walk_report.hpp).
#include <Eigen/Core>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/world_snapshot.hpp"
#include "overstep/control/world_handover.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"
#include "overstep/planning/zmp.hpp"
#include "overstep/runtime/walk_options.hpp"

namespace overstep::runtime {

/// What the robot plans and walks in.
struct World {
  std::vector<model::StepSurface> surfaces;
  /// Everything solid: the footstep planner's world (footholds, swing corridors).
  std::vector<model::Obstacle> obstacles;
  /// The controller's (and the kinematic evaluation's) collision costs: every solid thing as well,
  /// steppable objects included — their risers and edges are obstacles for the swing foot and the
  /// shins (perception's world; sceneWorld with every_solid_thing). Only the support contact (a
  /// foot on what is underneath it) is left out, by the cost itself
  /// (control::ObstacleDistances::setSupportLinks), not by dropping obstacles.
  std::vector<model::Obstacle> control_obstacles;
};

/// The scene's ground truth as a World (the judge's world; the planner's only where a run plans
/// on ground truth, e.g. `overstep walk` without --perceive). `every_solid_thing`: the control
/// obstacles are every object, steppable ones included, with tight covers (issue 12 point 7; the
/// judge uses this). Without it (the default, for ground-truth walks) steppable objects are left
/// out of the control obstacles: with them, the kinematic evaluation judges the shipped step-ups
/// infeasible (obstacle_collision at the platform's edge; open, BENCHMARKS.md).
World sceneWorld(const sim::Scene& scene, bool every_solid_thing = false);
/// Perception's world: the snapshot's step surfaces and (confirmed) obstacles.
World worldFromSnapshot(const model::WorldSnapshot& snapshot);
/// Perception's world and the ground the robot stands on: the robot knows by contact that its
/// soles (`stance`, sole geometry `foot`) are supported. The largest perceived surface whose plane
/// holds both feet is grown to the convex hull of its polygon and both soles — the band between
/// the feet and the camera's view is taken to continue it; or, when no perceived surface holds
/// them, the soles' hull is a surface of its own (id kStanceSurfaceId). That band is the only
/// unobserved area the planner may step on; runtime::footholdObserved on the snapshot's own
/// surfaces tells which steps land there.
World worldFromSnapshot(const model::WorldSnapshot& snapshot, const planning::Stance& stance,
                        const planning::FootGeometry& foot);
inline constexpr std::uint32_t kStanceSurfaceId = 0xFFFF0000u;
/// The space the standing soles occupy is known free by contact (worldFromSnapshot with a stance
/// calls it): an obstacle part whose cover reaches into a sole's slab (the sole up to 4 cm above
/// it and 2 cm beyond its outline) has its radius shrunk until it clears the slab, and is dropped
/// when its skeleton itself lies inside (perception's covers over-approximate what was seen; next
/// to a riser they reach over the foot that stands there, which would make the planner refuse the
/// start and every swing from it, and the controller's collision costs push the stance leg).
/// Planner and control obstacles alike; returns how many parts were shrunk or dropped.
int clearStandingSoles(World& world, const planning::Stance& stance, const planning::FootGeometry& foot);

/// The foot collision model the footstep planner checks footholds with, in the sole frame: the
/// robot's own collision model (the SSV parts of the sole frame's link and every link below it,
/// e.g. a toe, at the comfort pose). The sole frame is that of the pattern's left-foot task
/// (robot.yaml `tasks:`), so any robot with a collision.yaml gets its own foot. Only a robot whose
/// collision model gives the foot no volume falls back to the sole box of walking.yaml `foot:`.
std::vector<model::Ssv> footCollisionModel(const model::Model& model, const model::TaskSpace& tasks,
                                           const model::CollisionModel& cmodel, const planning::WalkingConfig& config);

/// One leg of a course: planned, generated, evaluated, balanced.
struct LegPlan {
  bool ok = false;               ///< a plan that reaches the goal and (unless rejected) may be run
  bool cancelled = false;        ///< stopped by the cancel callback
  bool partial = false;          ///< the planner ran out of budget: steps towards the goal (run
                                 ///< them, then plan again from where they end)
  std::string message;
  std::string failed_stage;      ///< when !ok: "plan" (footsteps) or "evaluation" (pattern, evaluation)
  std::string plan_status;       ///< FootstepPlanner status
  planning::FootstepPlan plan;   ///< the footstep plan (its steps as planned)
  planning::PatternRequest request;  ///< the steps as run (after re-initialisation)
  std::shared_ptr<const planning::WalkingPattern> pattern;
  planning::ZmpFeedbackResult balance;  ///< the multi-body ZMP feedback (its pattern moved to `pattern`)
  bool balanced = false;         ///< the ZMP feedback ran
  planning::Stance final_stance; ///< the footholds after the last step
  Eigen::VectorXd q_start;       ///< model state consistent with the pattern's start
  Eigen::VectorXd q_end;         ///< evaluated model state at the last touch-down
  Eigen::Vector3d final_com = Eigen::Vector3d::Zero();  ///< pattern CoM at its end
  int steps = 0, reinitialised_steps = 0, infeasible_steps = 0;
  double planning_time = 0.0, generation_time = 0.0, evaluation_time = 0.0, balance_time = 0.0;  ///< s wall clock
};

/// Told what the pipeline does, on the thread that runs it (all default to nothing).
class PipelineObserver {
 public:
  virtual ~PipelineObserver() = default;
  virtual void footstepsPlanned(const planning::FootstepPlan& /*plan*/) {}
  /// Step k was evaluated; `planned` are its parameters before re-initialisation.
  virtual void stepEvaluated(std::size_t /*k*/, const planning::StepParameters& /*planned*/,
                             const planning::StepEvaluation& /*evaluation*/) {}
  virtual void legPlanned(const LegPlan& /*leg*/) {}
};

/// How planLeg runs its stages.
struct LegOptions {
  bool evaluate = true;          ///< kinematic evaluation with re-initialisation
  bool balance = true;           ///< multi-body ZMP feedback of the final pattern
  double time_budget = 0.0;      ///< footstep planner budget [s]; <= 0: the pipeline's
  /// > 0: run at most this many of the planned steps (the leg is then partial: walk them, update
  /// the world, plan again from where they end — replanning on what the camera saw meanwhile).
  int max_steps = 0;
  /// When the goal lies outside the world (its footholds on no known surface, e.g. not seen yet):
  /// plan to the farthest standing pose on the straight line from the start to the goal whose
  /// footholds are valid, and report the leg partial (walk it, look, plan on).
  bool goal_within_world = false;
};

/// The walking pipeline of one robot in one world. Not copyable (the costs reference its members).
class WalkPipeline {
 public:
  /// Loads the robot, its walking configuration (options.walking_file or the robot's
  /// walking.yaml) and `options.control_file` (non-empty, read over `options`, see
  /// loadControlFile). Throws std::runtime_error naming the file.
  WalkPipeline(const WalkOptions& options, World world);
  WalkPipeline(const WalkPipeline&) = delete;
  WalkPipeline& operator=(const WalkPipeline&) = delete;

  const model::Model& model() const noexcept { return model_; }
  const model::TaskSpace& tasks() const noexcept { return tasks_; }
  const WalkOptions& options() const noexcept { return opt_; }
  const planning::WalkingConfig& walkingConfig() const noexcept { return wcfg_; }
  const control::CostSet& costs() const noexcept { return costs_; }
  const model::CollisionModel& collisionModel() const noexcept { return cmodel_; }
  const World& world() const noexcept { return world_; }
  /// Replaces the planning world between planning calls (planner thread): the footstep planner's
  /// surfaces and obstacles, the kinematic evaluation's collision costs, and — through a
  /// control::WorldHandover — the running controller's collision costs (the control thread adopts
  /// the new world at its next cycle; nothing it reads is changed under it). Returns false when the
  /// controller has not adopted the previous world yet: the new one is kept and handed over by the
  /// next setWorld() or flushWorld().
  bool setWorld(World world);
  /// Hands over a world setWorld() could not hand over yet; true when none is left.
  bool flushWorld() const;
  /// How many worlds were set (setWorld calls), and handed over to the controller.
  std::uint64_t worldsSet() const noexcept { return worlds_set_; }
  const control::WorldHandover& worldHandover() const noexcept { return world_handover_; }
  const planning::FootstepPlanner& planner() const noexcept { return planner_; }
  const planning::WalkingPatternGenerator& generator() const noexcept { return generator_; }

  /// Standing at a pose (feet midpoint x, y, heading yaw) at height z.
  planning::Stance standingAt(double x, double y, double yaw, double z) const;
  /// A pattern without steps: standing in `stance` (the CoM settles above the feet).
  std::shared_ptr<const planning::WalkingPattern> standing(const planning::Stance& stance) const;
  /// A model state consistent with the pattern's start, from a guess (empty: the comfort posture
  /// at the pattern's start stance).
  Eigen::VectorXd initialPosture(const planning::WalkingPattern& pattern, const Eigen::VectorXd& q_guess = {});

  // --- the stages, one job each ---
  /// `goal` when both its footholds are valid in the world, else the farthest standing pose on the
  /// straight line from `from` towards it (5 cm samples) whose footholds are (heading: the goal's
  /// near it, else along the line); `goal` itself when there is none. `moved` says which.
  /// `short_of_goal`: never the goal itself (the planner refused its footholds, e.g. a perceived
  /// surface its own check holds too small or too high there).
  planning::FootstepGoal goalWithinWorld(const planning::Stance& from, const planning::FootstepGoal& goal, bool* moved = nullptr,
                                         bool short_of_goal = false) const;
  /// Footsteps from `from` to `goal` (budget <= 0: options' planner_time_budget or walking.yaml's).
  /// `start_in_contact`: the feet stand at `from` (FootstepRequest::start_in_contact);
  /// `best_effort`: as near to the goal as the world allows (FootstepRequest::best_effort).
  /// `first_step`: which foot the first step moves (FootstepRequest::first_step).
  planning::FootstepPlan planFootsteps(const planning::Stance& from, const planning::FootstepGoal& goal,
                                       double time_budget = 0.0,
                                       const std::vector<planning::ExcludedRegion>& excluded = {},
                                       bool start_in_contact = false, bool best_effort = false,
                                       planning::FootstepRequest::FirstStep first_step =
                                           planning::FootstepRequest::FirstStep::Either);
  /// The leg a robot link belongs to (the links above exactly one sole: thigh, shank, foot, toe),
  /// or none (pelvis, torso, arms, head; -1).
  std::optional<planning::Foot> legOf(int link) const;
  /// Whether `steps` from `from` are still a valid plan in the current world: every foothold on a
  /// step surface at its height and clear of obstacles, within reach, its swing corridor passable
  /// (as the footstep planner judges them), none in an excluded region. Receding-horizon walking
  /// keeps such a plan rather than replanning to a different one.
  bool stepsValid(const planning::Stance& from, const std::vector<planning::StepParameters>& steps,
                  const std::vector<planning::ExcludedRegion>& excluded = {}) const;
  /// The walking pattern of a request.
  planning::WalkingPattern generatePattern(const planning::PatternRequest& request) const;
  /// Kinematic evaluation of step k with re-initialisation (updates request and pattern).
  planning::StepEvaluation evaluateStep(planning::PatternRequest& request, planning::WalkingPattern& pattern, int k,
                                        const Eigen::VectorXd& q);
  /// Integrates the feedback-control model up to the first step's begin (the initial weight shift).
  void integrateInitialShift(const planning::WalkingPattern& pattern, Eigen::VectorXd& q);
  /// The kinematic evaluation of a pattern span without steps (a safe stop: [0, duration]) from the
  /// model state q (updated to the state at its end): the metrics judged against the bounds.
  planning::EvaluationVerdict evaluateSpan(const planning::WalkingPattern& pattern, double t0, double t1,
                                           Eigen::VectorXd& q);
  /// The request's pattern with the full robot's ZMP fed back into the simplified model, from the
  /// model state q0 at its start.
  planning::ZmpFeedbackResult balance(const planning::PatternRequest& request, const Eigen::VectorXd& q0,
                                      const planning::ZmpFeedbackOptions& options = {});

  /// A whole leg from `from` to `goal`: footsteps, pattern (starting with the CoM at `initial_com`,
  /// NaN: above the feet), evaluation of every step from the posture consistent with the pattern
  /// (guess `q_guess`, empty: comfort pose), ZMP feedback. `cancel` is polled between the stages
  /// and steps. Never throws: failures are reported in the result.
  LegPlan planLeg(const planning::Stance& from, const planning::FootstepGoal& goal, const Eigen::Vector3d& initial_com,
                  const Eigen::VectorXd& q_guess, const LegOptions& leg, PipelineObserver* observer = nullptr,
                  const std::function<bool()>& cancel = {});
  /// planLeg with the options' evaluation setting, balanced.
  LegPlan planLeg(const planning::Stance& from, const planning::FootstepGoal& goal, const Eigen::Vector3d& initial_com,
                  const Eigen::VectorXd& q_guess, const std::function<bool()>& cancel = {});

  /// A configured control stage starting at model state q0 (floating base included), not yet
  /// activated, on `hardware` (nullptr: the backend of options().hardware, control::makeHardware).
  /// Its obstacle costs take their world from the pipeline's world hand-over (setWorld); one
  /// running stage per pipeline at a time. Throws std::runtime_error when the hardware cannot be
  /// configured (its reason).
  std::unique_ptr<control::ControlStage> makeControlStage(const Eigen::VectorXd& q0, const control::RtParams& rt,
                                                          std::unique_ptr<control::HardwareComponent> hardware = nullptr) const;
  /// The hardware configuration of options() (backend, servo, udp).
  control::HardwareConfig hardwareConfig() const;
  /// The scene the `mujoco` backend simulates (its objects become static geoms); must outlive the
  /// control stages made afterwards. nullptr: none (then `mujoco` cannot be built).
  void setPhysicsScene(const sim::Scene* scene) noexcept { physics_scene_ = scene; }

 private:
  WalkOptions opt_;
  model::Model model_;
  model::TaskSpace tasks_;
  model::CollisionModel cmodel_;
  const sim::Scene* physics_scene_ = nullptr;
  planning::WalkingConfig wcfg_;
  World world_;
  model::CollisionWorld control_world_;  ///< the evaluation's (planner thread's) collision world
  bool world_filled_ = false;
  control::CostSet costs_;
  // The controller's worlds (copies of control_world_), published to the control thread.
  mutable control::WorldHandover world_handover_;
  mutable std::shared_ptr<const model::CollisionWorld> unpublished_;
  std::uint64_t worlds_set_ = 0;
  planning::FootstepPlanner planner_;
  planning::WalkingPatternGenerator generator_;
  planning::KinematicEvaluator evaluator_;
  void publishControlWorld();
};

/// The final footholds of a stance after a list of steps (next_swing: the foot after the last).
planning::Stance stanceAfter(const planning::Stance& start, const std::vector<planning::StepParameters>& steps);

}  // namespace overstep::runtime
