#pragma once
// The per-run report of `overstep walk`: per step L_y and each cost term, minimum self and
// obstacle distance, joint-limit margin and velocity ratio, task tracking error, multi-body ZMP
// margin and the evaluation verdicts, plus time series for plots. WalkRecorder builds it as an
// observer of the walking pipeline (plan, per-step evaluation) and of the 1 kHz control loop (the
// executed motion); runWalk walks the scene step by step with the receding-horizon StepRuntime
// (step_runtime.hpp) on the `sim` robot, through the same PatternHandover and ControlStage as
// overstepd's walking stage — in simulated time by default (faster than real time; the loop
// stands still while a step is planned, and a step whose planning took longer than its budget
// is late), or in real time on the loop thread.
#include <Eigen/Core>

#include <atomic>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/runtime/step_runtime.hpp"
#include "overstep/runtime/walk_options.hpp"

namespace overstep::runtime {

struct WalkStepReport {
  int index = -1;                    ///< -1: initial weight shift, steps: final settling
  std::string foot;
  std::string kind;
  double t_begin = 0.0, t_end = 0.0;
  planning::StepParameters initial, final_params;
  std::vector<planning::EvaluationVerdict> verdicts;
  bool evaluation_feasible = true;
  planning::StepMetrics exec;                  ///< the executed motion (1 kHz)
  double min_zmp_margin = INFINITY;  ///< [m] multi-body ZMP inside the support polygon
  /// [rad/s] largest one-cycle velocity step of an actuated joint, |q̇ᵢ − 2q̇ᵢ₋₁ + q̇ᵢ₋₂| (the change
  /// of q̇ beyond the cycle before's: an acceleration impulse, which the executed multi-body ZMP
  /// follows; a smooth acceleration is not one), its joint and time
  double max_velocity_step = 0.0;
  int velocity_step_joint = -1;
  double velocity_step_t = NAN;
  double max_joint_tracking_error = 0.0;  ///< [rad] |q_measured - q_d| of the sim servo
  // Receding horizon (steps only): planning this step while the one before ran.
  double planning_time = 0.0;        ///< [s] wall clock
  double budget = INFINITY;          ///< [s] (inf: planned while standing)
  int exclusions = 0;                ///< replans with an infeasible foothold excluded
};

struct WalkReport {
  bool ok = false;                   ///< planned, executed, goal reached, no collision/limit/1 mm
  std::string message;
  std::string plan_status;
  planning::PlannerStats planner;
  double planning_time = 0.0, evaluation_time = 0.0, execution_wall_time = 0.0;
  double duration = 0.0;             ///< pattern duration [s]
  double zmp_feedback_time = 0.0;    ///< [s] multi-body ZMP feedback of the final pattern
  double pattern_min_zmp_margin = INFINITY;  ///< [m] that pattern's multi-body ZMP (IK model) margin
  std::vector<std::string> term_names;
  std::vector<std::string> joint_names;  ///< model joint names (index = planning::StepMetrics::min_margin_joint)
  std::vector<WalkStepReport> steps; ///< initial shift, steps..., settling
  // overall
  double min_self_distance = INFINITY, min_obstacle_distance = INFINITY, min_joint_margin = INFINITY;
  double max_velocity_ratio = 0.0, max_task_error = 0.0, min_zmp_margin = INFINITY;
  double max_velocity_step = 0.0;    ///< [rad/s] the steps' largest one-cycle q̇ change (WalkStepReport)
  int velocity_step_joint = -1;      ///< its joint (index into joint_names)
  double velocity_step_t = NAN;      ///< [s] its time
  double goal_error = INFINITY;      ///< [m] final feet vs the planned final footholds
  bool collision = false, limit_exceeded = false, tracking_ok = false;
  int reinitialised_steps = 0, infeasible_steps = 0;
  // Receding horizon: every step planned (the last may not have run), overruns, safe stops.
  std::vector<StepRecord> planned_steps;
  bool stopped = false;              ///< the walk ended in a safe stop before the goal
  std::string stop_reason;
  int overruns = 0, stop_steps = 0, exclusions = 0;
  double step_planning_p50 = 0.0, step_planning_max = 0.0;  ///< [s] over the steps planned while walking
  double step_budget_min = INFINITY;  ///< [s] smallest budget of those steps
  bool zmp_inside = false;           ///< the executed multi-body ZMP stayed in the support polygon
  control::SafetyCounters safety;
  bool realtime = false;
  std::uint64_t missed_cycles = 0;
  /// The walk ran on the physics backend (`mujoco`): its judge's verdict (fall, slip, landing,
  /// measured CoP, contact forces) is part of `ok`.
  bool physics = false;
  sim::PhysicsVerdict physics_verdict;
  bool stabilized = false;  ///< the walking stabilisation modified the reference
  std::vector<sim::PhysicsSample> physics_samples;  ///< with WalkOptions::physics_trace
  double cycle_p50_us = 0.0, cycle_p99_us = 0.0, jitter_p99_us = 0.0;
  // time series (every series_interval)
  std::vector<double> t, L_y, min_self, min_obstacle, task_error;
  std::vector<std::vector<double>> terms;  ///< [term][sample]
  // for recordings (every WalkOptions::posture_interval): the executed model posture q_M
  std::shared_ptr<const planning::WalkingPattern> pattern;
  std::vector<double> posture_t;
  std::vector<Eigen::VectorXd> posture_q;
};

/// Records a run: the pipeline's plan and verdicts, then the executed motion per segment (initial
/// shift, steps, settling) on the control thread, everything preallocated by prepare().
class WalkRecorder final : public PipelineObserver, public control::CycleObserver {
 public:
  WalkRecorder(const model::Model& model, double series_interval, double settle);

  // PipelineObserver (planner thread)
  void footstepsPlanned(const planning::FootstepPlan& plan) override;
  void stepEvaluated(std::size_t k, const planning::StepParameters& planned,
                     const planning::StepEvaluation& evaluation) override;
  /// Preallocates the execution buffers for a pattern and the controller's term count.
  void prepare(const planning::WalkingPattern& pattern, int terms);
  /// Receding horizon: preallocates for at most `duration` s and `steps` steps, and takes the
  /// segment of each cycle (initial shift, step k, settling) from the hand-over's step counters.
  void prepare(const PatternHandover& handover, double duration, int steps, int terms);
  /// The plan told by footstepsPlanned.
  const planning::FootstepPlan& plan() const noexcept { return plan_; }

  // CycleObserver (control thread, allocation-free)
  void onCycle(double t, bool has_ref, const control::ControlDiagnostics& d, const Eigen::VectorXd& q,
               const Eigen::VectorXd& qd, const control::JointState& meas,
               const control::JointCommand& sent) noexcept override;
  /// Reference time of the last cycle with a reference (any thread).
  double lastTime() const noexcept { return last_t_.load(std::memory_order_relaxed); }

  /// The report of a leg that was not executed (no steps planned, or it failed).
  WalkReport notExecuted(const LegPlan& leg) const;
  /// The report after the execution of `leg` on `stage` (stopped): per-segment metrics, executed
  /// multi-body ZMP, final feet against the plan, verdict. Moves the recorded series out.
  WalkReport finish(const LegPlan& leg, const control::ControlStage& stage, double execution_wall_time, bool realtime);
  /// The executed model postures every `interval` s (for recordings); nothing when interval <= 0.
  void postures(double interval, std::vector<double>& t, std::vector<Eigen::VectorXd>& q) const;

 private:
  WalkReport base(const LegPlan& leg) const;
  void allocate(double duration, std::size_t segments, int terms);
  struct VelocityStep {
    double size = 0.0, t = NAN;
    int joint = -1;
  };
  void executedZmp(const planning::WalkingPattern& pattern, std::vector<double>& margin) const;
  void velocitySteps(std::vector<VelocityStep>& steps) const;

  const model::Model* model_;
  double interval_, settle_;
  planning::FootstepPlan plan_;
  std::vector<WalkStepReport> step_reports_;
  int reinitialised_ = 0, infeasible_ = 0;
  // Execution buffers.
  std::vector<double> bounds_;
  std::vector<planning::StepMetrics> metrics_;
  std::vector<double> tracking_;
  std::size_t seg_ = 0;
  const PatternHandover* handover_ = nullptr;
  std::uint64_t begun0_ = 0, done0_ = 0;
  Eigen::MatrixXd Q_, V_;
  std::vector<double> times_;
  Eigen::Index n_ = 0;
  double next_sample_ = 0.0;
  std::atomic<double> last_t_{-1.0};
  std::vector<double> t_, L_, self_, obs_, err_;
  std::vector<std::vector<double>> terms_;
};

/// What a walk on another world than the scene's ground truth adds (`overstep walk --perceive`,
/// daemon/perceived_walk.hpp): the same runWalk, StepRuntime, recorder and verdict, with
///  - the world it starts with (none: the scene's ground truth),
///  - the hooks of the step runtime (before_replan: a new world before each step is planned;
///    on_step: each step's record with the world it was planned on),
///  - work before the walk (the robot stands at the start: e.g. look around) and after every
///    control cycle (a camera frame, a judge's sample), both in simulated time only.
struct WalkHooks {
  std::optional<World> world;
  bool goal_within_world = false;  ///< StepRuntimeOptions::goal_within_world
  std::function<void(WalkPipeline&, const planning::Stance& start)> before_walk;
  std::function<void(WalkPipeline&, const planning::Stance&)> before_replan;
  std::function<void(WalkPipeline&, const StepRecord&)> on_step;
  /// After each control cycle with the stage and the handover (the stage's reference time is its own).
  std::function<void(const control::ControlStage&, const PatternHandover&)> after_cycle;
  /// Asked before each step is planned: true ends the walk (the robot takes its safe stop).
  std::function<bool()> cancel;
};

/// Runs the whole walk of options.scene: one leg from the scene's start to the goal, planned on
/// the scene's ground truth (or on hooks.world and what the hooks feed in). Throws
/// std::runtime_error on configuration errors (scene, robot files); planning / feasibility
/// failures are reported in the result.
WalkReport runWalk(const WalkOptions& options, const WalkHooks& hooks = {});

}  // namespace overstep::runtime
