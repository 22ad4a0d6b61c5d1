#pragma once
// Kinematic evaluation of a step before it is executed (paper §4.3.1, eq. 30): the feedback-
// control model — the very FeedbackController the 1 kHz loop runs, on the robot model without
// sensor feedback (paper eq. 27) — is integrated over the step with an integration step that is
// a configurable multiple of the control cycle (6x in the paper). The step is judged feasible when
// joint-limit margins, joint velocities, minimum self / obstacle SSV distances, task tracking
// error and the activity of the reactive collision avoidance x_RCA stay within bounds. When it is
// not, its parameters p_wp are re-initialised in the direction x_RCA indicates (eq. 30) — a higher
// swing (dz_step), a wider lateral swing (dy), a shifted foothold, a lower CoM, a longer step time —
// the pattern is regenerated and the step evaluated again, within the step-time budget. Every
// verdict is reported.
//
// Also here: the mapping of a WalkingPattern onto the controller's reference (shared by the
// evaluation, `overstep walk` and the daemon's control stage).
#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/control/feedback_controller.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace YAML {
class Node;
}
namespace overstep::control {
class ObstacleDistances;
}
namespace overstep::model {
class Binder;
}

namespace overstep::planning {

/// w_id(t), ẇ_id(t), the swing task and its phase from a pattern, into a controller reference.
/// No allocation.
void patternReference(const WalkingPattern& pattern, double t, const model::TaskSpace& tasks,
                      const PatternTaskMap& map, control::ControlReference& ref) noexcept;

/// A ReferenceSource over a walking pattern (for ControlStage): t = 0 is the pattern's start.
class PatternReferenceSource final : public control::ReferenceSource {
 public:
  PatternReferenceSource(std::shared_ptr<const WalkingPattern> pattern, const model::TaskSpace& tasks);
  bool reference(double t, control::ControlReference& ref) noexcept override;
  bool finished(double t) const noexcept override { return t > pattern_->duration(); }
  const WalkingPattern& pattern() const noexcept { return *pattern_; }

 private:
  std::shared_ptr<const WalkingPattern> pattern_;
  const model::TaskSpace* tasks_;
  PatternTaskMap map_;
};

/// Moves the footholds of the steps after step k of `request` by `d` (world xy): when the
/// re-initialisation moves step k's foothold, the later steps, placed relative to it by the plan,
/// move with it (step lengths and widths kept).
void shiftLaterSteps(PatternRequest& request, std::size_t k, const Eigen::Vector2d& d);

/// Feasibility bounds and re-initialisation steps (YAML keys = member names).
struct EvaluationConfig {
  int integration_multiple = 6;       ///< integration step = multiple x control_dt (paper: 6)
  double control_dt = 0.001;          ///< [s]
  double min_joint_margin = 0.005;    ///< [rad] to every joint limit
  double max_velocity_ratio = 1.0;    ///< |q̇| / q̇_max
  double min_self_distance = 0.0;     ///< [m] (> this)
  double min_obstacle_distance = 0.0; ///< [m] (> this)
  double max_task_error = 5e-3;       ///< [m] position rows, at the coarse integration step (the
                                      ///< 1 kHz execution tracks far closer); cm errors = unreachable
  double max_rca_offset = 0.02;       ///< [m] |x_RCA| above this: the step relies on RCA too much
  int max_attempts = 6;               ///< evaluations per step (first one included)
  double time_budget = 0.0;           ///< [s] wall clock per step; <= 0: the step's T_step
  double dz_increment = 0.04;         ///< [m] re-init: raise the swing
  double dz_max = 0.30;               ///< [m]
  double dy_increment = 0.03;         ///< [m] re-init: wider lateral swing
  double foothold_shift = 0.05;       ///< [m] re-init: move the foothold along the step
  double shorten_factor = 0.8;        ///< (kept for configs; footholds are not shortened: it would
                                      ///< break the following steps of the plan)
  double h_cog_decrement = 0.02;      ///< [m] re-init after limit/tracking problems: lower CoM
                                      ///< (or raise it, when the limiting joint folds further lower)
  double h_cog_min = 0.80;            ///< [m]
  double h_cog_max = 0.95;            ///< [m] highest CoM height a re-initialisation may raise to
  double t_step_increment = 0.1;      ///< [s] re-init after velocity problems
  double t_step_max = 1.2;            ///< [s]
};

/// The keys of the `evaluation` section of control.yaml bound to c's fields (binder.hpp).
void describe(model::Binder& b, EvaluationConfig& c);
/// Reads an EvaluationConfig from a YAML mapping; throws model::ConfigError at file:line:col.
EvaluationConfig parseEvaluationConfig(const YAML::Node& node, const std::string& source);

/// Why a step is infeasible (bit flags).
enum InfeasibleReason : std::uint32_t {
  kFeasible = 0,
  kJointLimit = 1u << 0,
  kVelocityLimit = 1u << 1,
  kSelfCollision = 1u << 2,
  kObstacleCollision = 1u << 3,
  kTaskError = 1u << 4,
  kRcaActivity = 1u << 5,
  kControllerFailure = 1u << 6,
  kPatternError = 1u << 7,
};
/// "joint_limit,obstacle_collision" etc.; "feasible" for 0.
std::string reasonsToString(std::uint32_t reasons);

/// What an integration (or an execution) over a time interval saw.
struct StepMetrics {
  double t_begin = 0.0, t_end = 0.0;
  int samples = 0;
  double min_joint_margin = INFINITY;
  int min_margin_joint = -1;          ///< model joint index
  /// How that joint's margin changes with the CoM height at the cycle of the smallest margin
  /// [rad/m] (∂q_j/∂z_CoM of the task's pseudoinverse, signed towards the margin): > 0 when a
  /// higher CoM moves the joint away from its limit (a stance leg folded on a higher surface), < 0
  /// when a lower one does (a stretched knee). 0: not measured.
  double margin_com_rate = 0.0;
  double max_velocity_ratio = 0.0;
  int max_velocity_joint = -1;        ///< model joint index of max_velocity_ratio
  double min_self_distance = INFINITY;
  double min_obstacle_distance = INFINITY;
  /// Where min_obstacle_distance was measured (the kinematic evaluation): the robot link (model
  /// link index, -1 unknown) and the obstacle (world id, -1 unknown). An infeasible step's
  /// collision names them, and receding-horizon walking decides from the link which leg to move.
  int min_obstacle_link = -1;
  std::int64_t min_obstacle_id = -1;
  double max_task_error = 0.0;        ///< m
  double max_rca_offset = 0.0;        ///< m
  Eigen::Vector3d rca_at_max = Eigen::Vector3d::Zero();  ///< x_RCA when |x_RCA| peaked
  double integrated_L = 0.0;          ///< ∫ L_y dt
  Eigen::VectorXd integrated_terms;   ///< ∫ c_i L_i dt per term (controller's termNames())
  double max_L = 0.0;
  bool controller_ok = true;
  double wall_time = 0.0;             ///< s spent integrating

  void reset(int terms);
  /// Accumulates one cycle's diagnostics over dt.
  void add(const control::ControlDiagnostics& d, double dt);
};

struct EvaluationVerdict {
  int step = 0;                ///< step index in the plan
  int attempt = 0;             ///< 0 = the planner's initial parameters
  bool feasible = false;
  std::uint32_t reasons = 0;
  StepMetrics metrics;
  StepParameters params;       ///< the parameters evaluated
  std::string reinit;          ///< what the re-initialisation changed afterwards ("" when none)
};

struct StepEvaluation {
  bool feasible = false;
  std::vector<EvaluationVerdict> verdicts;
  Eigen::VectorXd q_end;       ///< model state at the step's end (start of the next step)
  double wall_time = 0.0;
  bool budget_exceeded = false;
};

class KinematicEvaluator {
 public:
  /// Keeps references to model, tasks and generator; copies costs (own thread).
  KinematicEvaluator(const model::Model& model, const model::TaskSpace& tasks, const control::CostSet& costs,
                     const control::FeedbackConfig& feedback, const WalkingPatternGenerator& generator,
                     const EvaluationConfig& config);

  /// Integrates the feedback-control model over [t0, t1] of `pattern` from q (updated in place:
  /// the state at t1). Allocation-free after the first call.
  StepMetrics integrate(const WalkingPattern& pattern, double t0, double t1, Eigen::VectorXd& q);
  /// A model state consistent with the pattern at time t: the controller tracks the (frozen)
  /// reference w_id(t) from q_guess for `duration` seconds of control cycles (drift compensation
  /// converges the task), e.g. the initial posture before the first step.
  Eigen::VectorXd initialPosture(const WalkingPattern& pattern, double t, const Eigen::VectorXd& q_guess,
                                 double duration = 1.0);
  /// Judges metrics against the bounds. Returns the reasons (0 = feasible).
  std::uint32_t judge(const StepMetrics& m) const;

  /// Evaluates step k of `request` (whose pattern is `pattern`) from the model state q0 at the
  /// step's begin; on infeasibility re-initialises request.steps[k] (eq. 30), regenerates `pattern`
  /// and evaluates again, until feasible, out of attempts or out of time. `request` and `pattern`
  /// are updated to the last parameters tried (the feasible ones when feasible is true). A
  /// re-initialisation that moves step k's foothold moves the later steps' footholds by the same
  /// horizontal offset (the plan placed them relative to it).
  StepEvaluation evaluateStep(PatternRequest& request, WalkingPattern& pattern, int k, const Eigen::VectorXd& q0);

  /// The re-initialisation rule (eq. 30) on its own: changes `p` (step k from `from`) according
  /// to the reasons and the RCA offset; returns a description of the change ("" if none applies).
  std::string reinitialise(StepParameters& p, const Foothold& from, std::uint32_t reasons,
                           const StepMetrics& m) const;

  const EvaluationConfig& config() const noexcept { return cfg_; }
  control::FeedbackController& controller() noexcept { return fc_; }

 private:
  /// StepMetrics::margin_com_rate of joint j at the controller's current state.
  double marginComRate(int j);
  /// A step down's stance leg through the next double support: its joint margins join m.
  void lookAhead(const PatternRequest& request, const WalkingPattern& pattern, int k, const Eigen::VectorXd& q_end,
                 StepMetrics& m);

  const model::Model* model_;
  const model::TaskSpace* tasks_;
  const WalkingPatternGenerator* gen_;
  EvaluationConfig cfg_;
  control::FeedbackController fc_;
  PatternTaskMap map_;
  control::ControlReference ref_;
  const control::ObstacleDistances* obstacles_ = nullptr;  ///< the controller's (names the nearest pair)
};

}  // namespace overstep::planning
