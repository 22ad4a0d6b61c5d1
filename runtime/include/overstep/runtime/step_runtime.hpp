#pragma once
// Receding-horizon walking (paper §4.3; issue 12 points 1 and 6): the robot walks step by step
// while the next step is planned. One implementation, used by `overstep walk` (runWalk) and by
// overstepd's walking stage.
//
// While step k runs on the 1 kHz loop, the planner thread
//   1. calls the before_replan hook (overstepd: perception's latest world, runtime::WorldFeed),
//   2. takes the footsteps from the committed steps (every step started or handed over) to the
//      goal: the last plan's rest while it is still valid in the current world (stepsValid), else
//      a new plan, with the foothold regions excluded that the evaluation rejected,
//   3. generates the pattern of steps k+1 .. k+horizon as a continuation of the running pattern
//      from its state at the boundary (the touch-down of step k: feet, CoM position, velocity and
//      acceleration), with the multi-body ZMP feedback,
//   4. evaluates step k+1 kinematically (re-initialisation included: a moved foothold moves the
//      later steps; the pattern evaluated is the one that runs, ZMP feedback included); a step
//      still infeasible afterwards is never run: its foothold region is excluded and the footsteps
//      are replanned (at most receding.max_exclusions times), else the robot stops,
//   5. prepares the safe stop that follows step k+1 when step k+2 is not ready (a continuation
//      without steps: the CoM comes to rest over the feet, the robot stands; it is evaluated too),
//   6. hands step k+1 over, spliced in at the boundary (PatternHandover::publish with splice_at).
// The time for this is T_step,k minus receding.margin. A step that is not ready in time is not
// handed over: at the boundary the loop runs the safe stop prepared with step k and the robot
// stands — it never runs an unevaluated step. Time used, budget and overruns are recorded per
// step (StepRecord), for the CLI's report and overstepd's /metrics.
//
// The first step is planned while the robot stands (no budget: nothing runs yet); its pattern
// begins with the initial weight shift and starts at the loop's next cycle.
//
// Two ways to run the loop: on its own thread (overstepd, `overstep walk --realtime`: the
// runtime polls the hand-over), or driven from the planner's thread in simulated time (`overstep
// walk`'s default, faster than real time: `advance` runs one control cycle; the loop stands still
// while the planner works, and a step is late when its planning took longer than its budget).
#include <Eigen/Core>

#include <atomic>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"

namespace overstep::runtime {

struct StepRuntimeOptions {
  /// Footstep planner budget of the plan made while standing [s]; <= 0: walking.yaml
  /// planner.time_budget (or the pipeline's planner_time_budget override).
  double first_plan_budget = 0.0;
  /// Footstep planner budget of each replanning while walking [s]; <= 0: receding.replan_time_budget.
  double replan_budget = 0.0;
  /// >= 0: the planning budget of every step [s] instead of T_step,k - receding.margin (tests: a
  /// large one is never late whatever the machine's load; 0 makes every step late).
  double step_budget = -1.0;
  bool evaluate = true;  ///< kinematic evaluation (with re-initialisation) of every step
  bool balance = true;   ///< multi-body ZMP feedback of every horizon pattern
  /// Predictive optimisation of every evaluated step with the pipeline's optimization.method
  /// (step_optimizer.hpp; loc: none) inside the step's budget, leaving time for its safe stop.
  bool optimize = true;
  /// Perceived worlds: a goal that is not (yet) a valid stance in the world is planned towards up to
  /// the farthest valid stance on the line to it (WalkPipeline::goalWithinWorld), replanned at every
  /// step as more is seen; the walk ends only at the goal itself.
  bool goal_within_world = false;
};

/// What planning one step took and decided.
struct StepRecord {
  int index = 0;                        ///< step of the walk (0: the first)
  double planning_time = 0.0;           ///< [s] wall clock: hook, footsteps, pattern, ZMP feedback, evaluation, stop
  double footstep_time = 0.0, generation_time = 0.0, balance_time = 0.0, evaluation_time = 0.0;  ///< [s]
  double budget = std::numeric_limits<double>::infinity();  ///< [s]; inf: planned while standing
  bool overrun = false;                 ///< not ready in time: not run, the safe stop ran instead
  bool executed = false;                ///< handed over (and run unless the loop had stopped)
  bool feasible = false;                ///< the evaluation's verdict on the parameters handed over
  int exclusions = 0;                   ///< footstep replans with an infeasible foothold excluded
  std::string plan_status;              ///< of the footstep replanning that produced the step
  int remaining = 0;                    ///< steps of that plan from this one to the goal (this one included)
  bool kept_plan = false;               ///< the replanning failed: the previous plan's next step was used
  planning::StepParameters planned;     ///< before re-initialisation
  planning::StepParameters params;      ///< as handed over
  std::vector<planning::EvaluationVerdict> verdicts;
  planning::StepOptimization optimization;  ///< what the optimisation of this step did (step_optimizer.hpp)
  planning::EvaluationVerdict stop;     ///< the safe stop prepared with this step (its evaluation)
  double pattern_min_zmp_margin = std::numeric_limits<double>::infinity();  ///< [m] horizon pattern, IK model
  std::string message;                  ///< why it was not run ("" when it was)
};

struct StepRunResult {
  enum class End { GoalReached, Stopped, Cancelled };
  End end = End::Stopped;
  bool reached() const noexcept { return end == End::GoalReached; }
  std::string message;                   ///< "goal reached", or why the robot stopped
  /// Why a walk ended Stopped (None otherwise): what the caller does about it and how loudly it
  /// says so (overstepd: NoPlan, Infeasible and Late are handled by standing and planning again —
  /// warnings; Failed is an error).
  enum class Stop {
    None,
    NoPlan,      ///< the footstep planner gave no step (goal refused or not perceived yet, no path)
    Infeasible,  ///< a step still infeasible after re-initialisation and the foothold exclusions
    Late,        ///< a step not ready within its budget or handed over after its boundary: the safe stop ran
    Failed,      ///< an exception while planning, generating or evaluating
    Halted,      ///< the loop stopped running the patterns (its e-stop latched): `StepRuntime::halted`
  };
  Stop stop = Stop::None;
  planning::FootstepPlan first_plan;     ///< the plan made while standing
  planning::Stance start, final_stance;  ///< before the first and after the last step handed over
  std::vector<planning::StepParameters> steps;  ///< the steps handed over, as evaluated, in order
  std::vector<StepRecord> records;       ///< every step planned (the last may be one not run)
  std::shared_ptr<const planning::WalkingPattern> first_pattern;
  Eigen::VectorXd q_start;               ///< model state at the first pattern's start
  Eigen::VectorXd q_end;                 ///< evaluated model state where the robot comes to stand
  Eigen::Vector3d final_com = Eigen::Vector3d::Zero();  ///< CoM where the robot comes to stand
  int overruns = 0;                      ///< steps not ready in time
  int stop_steps = 0;                    ///< safe stops taken instead of a step
  int exclusions = 0;                    ///< foothold regions excluded after an infeasible verdict
  int reinitialised_steps = 0;
  int infeasible_steps = 0;              ///< steps judged infeasible after re-initialisation (none run)
  double planning_time = 0.0, evaluation_time = 0.0, balance_time = 0.0;  ///< [s] sums
  double pattern_min_zmp_margin = std::numeric_limits<double>::infinity();  ///< [m] over the patterns handed over
};

class StepRuntime {
 public:
  StepRuntime(WalkPipeline& pipeline, PatternHandover& handover, StepRuntimeOptions options = {});

  /// Called on the planner thread before each replanning (and before the first plan), with the
  /// feet the step being planned starts from (e.g. a new world from perception, which knows the
  /// ground under them by contact).
  std::function<void(WalkPipeline&, const planning::Stance&)> before_replan;
  /// Set: the loop is driven from this thread in simulated time (one control cycle per call).
  std::function<void()> advance;
  /// Polled while the runtime waits for the loop (after each `advance` in simulated time): true
  /// when the loop runs no pattern any further — its e-stop latched, so its reference clock stands
  /// still (e.g. a fallen robot's joint left its range). The walk then ends Stopped (Stop::Halted)
  /// instead of waiting for a boundary the frozen clock never reaches.
  std::function<bool()> halted;
  /// Called before the first pattern is handed over, with it and the model state at its start
  /// (runWalk creates its control stage there); then start_loop right after the hand-over.
  std::function<void(const std::shared_ptr<const planning::WalkingPattern>&, const Eigen::VectorXd&)> prepare_loop;
  std::function<void()> start_loop;
  /// After each step's planning, with its record (metrics, logs).
  std::function<void(const StepRecord&)> on_step;
  /// When the loop has started to run a pattern handed over (its first step is step k), so that
  /// a reader of PatternHandover::patternTime (a dashboard) pairs it with the right pattern.
  std::function<void(const std::shared_ptr<const planning::WalkingPattern>&, int k)> on_running;
  /// Test hook: called after a step's planning, before the budget is checked; returns extra
  /// seconds to charge to it (a planning delay, load-independent in simulated time).
  std::function<double(int step)> planning_delay;
  /// Told the first footstep plan and every step evaluated (global step index).
  PipelineObserver* observer = nullptr;

  /// Walks from `from` to `goal` step by step; returns when the robot stands (at the goal, or
  /// after a safe stop), or when `cancel` says so (the loop then takes the safe stop itself).
  /// `com`: the CoM where the robot stands (NaN: above the feet); `q_guess`: its posture (empty:
  /// the comfort posture). Never throws for planning failures: they end in a safe stop, reported.
  StepRunResult walk(const planning::Stance& from, const planning::FootstepGoal& goal, const Eigen::Vector3d& com,
                     const Eigen::VectorXd& q_guess, const std::function<bool()>& cancel = {});

  const StepRuntimeOptions& options() const noexcept { return opt_; }

  /// Any thread, at any moment: the optimisation of the step being planned (or of the next one to
  /// be optimised, when none runs) stops at its next check and hands over its best accepted
  /// iterate, verified by the controller, or else the evaluated step (HumanoidStepOptimizer::
  /// optimise's `abort`). The runtime raises it itself when the step's time is up on the loop's
  /// clock (the loop on its own thread: the running step's boundary less receding.margin and the
  /// time the safe stop still needs) or the loop took a safe stop meanwhile; the optimiser's own
  /// deadline is the wall-clock budget.
  void abortOptimisation() noexcept { abort_.store(true, std::memory_order_relaxed); }

 private:
  bool cancelled(const std::function<bool()>& cancel) const { return cancel && cancel(); }
  /// Waits until the loop runs the last publication (true), or took its stop / dropped it (false).
  bool waitRunningLast(const std::function<bool()>& cancel, bool& was_cancelled);
  /// Waits until the loop holds the end of what it runs.
  bool waitIdle(const std::function<bool()>& cancel);
  bool isHalted();
  bool halted_ = false;  ///< `halted` said so during this walk

  WalkPipeline* p_;
  PatternHandover* h_;
  StepRuntimeOptions opt_;
  std::atomic<bool> abort_{false};  ///< abortOptimisation(); cleared after each optimisation
};

}  // namespace overstep::runtime
