#pragma once
// `overstep walk`: plan (footstep planner + walking pattern), evaluate every step kinematically
// (re-initialising infeasible ones), then execute the pattern with the 1 kHz ControlStage on the
// `sim` robot — faster than real time by default, or in real time on the loop thread — and report
// per step: L_y and each cost term, minimum self and obstacle distance, joint-limit margin and
// velocity ratio, task tracking error, multi-body ZMP margin and the evaluation verdicts.
#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/control/costs.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace overstep::planning {

struct WalkOptions {
  std::string scene;                 ///< scene file
  bool has_goal = false;             ///< false: the scene's goal
  double goal_x = 0.0, goal_y = 0.0, goal_yaw = 0.0;
  bool realtime = false;             ///< run the loop thread at 1 kHz wall clock
  std::string robot = "lola";
  bool evaluate = true;              ///< kinematic evaluation + re-initialisation before executing
  control::FeedbackConfig feedback = defaultFeedback();
  control::CostConfig costs;
  EvaluationConfig evaluation;
  control::ServoParams servo;
  control::SafetyParams safety;
  double series_interval = 0.01;     ///< [s] sampling of the time series for plots
  double posture_interval = 0.0;     ///< [s] sampling of WalkReport::posture_q; 0: none
  /// > 0: overrides the footstep planner's wall-clock budget (walking.yaml planner.time_budget);
  /// tests use a large one so that the anytime plan does not depend on machine speed.
  double planner_time_budget = 0.0;
  /// Non-empty: a control file (see loadControlFile) read by runWalk over the fields above.
  std::string control_file;

  static control::FeedbackConfig defaultFeedback() {
    control::FeedbackConfig f;
    f.rca_gain = 0.002;
    f.angular_momentum = 0.0;
    f.input_drift_gain = 0.0;
    return f;
  }
};

struct WalkStepReport {
  int index = -1;                    ///< -1: initial weight shift, steps: final settling
  std::string foot;
  std::string kind;
  double t_begin = 0.0, t_end = 0.0;
  StepParameters initial, final_params;
  std::vector<EvaluationVerdict> verdicts;
  bool evaluation_feasible = true;
  StepMetrics exec;                  ///< the executed motion (1 kHz)
  double min_zmp_margin = INFINITY;  ///< [m] multi-body ZMP inside the support polygon
  double max_joint_tracking_error = 0.0;  ///< [rad] |q_measured - q_d| of the sim servo
};

struct WalkReport {
  bool ok = false;                   ///< planned, executed, goal reached, no collision/limit/1 mm
  std::string message;
  std::string plan_status;
  PlannerStats planner;
  double planning_time = 0.0, evaluation_time = 0.0, execution_wall_time = 0.0;
  double duration = 0.0;             ///< pattern duration [s]
  double zmp_feedback_time = 0.0;    ///< [s] multi-body ZMP feedback of the final pattern
  double pattern_min_zmp_margin = INFINITY;  ///< [m] that pattern's multi-body ZMP (IK model) margin
  std::vector<std::string> term_names;
  std::vector<std::string> joint_names;  ///< model joint names (index = StepMetrics::min_margin_joint)
  std::vector<WalkStepReport> steps; ///< initial shift, steps..., settling
  // overall
  double min_self_distance = INFINITY, min_obstacle_distance = INFINITY, min_joint_margin = INFINITY;
  double max_velocity_ratio = 0.0, max_task_error = 0.0, min_zmp_margin = INFINITY;
  double goal_error = INFINITY;      ///< [m] final feet vs the planned final footholds
  bool collision = false, limit_exceeded = false, tracking_ok = false;
  int reinitialised_steps = 0, infeasible_steps = 0;
  control::SafetyCounters safety;
  bool realtime = false;
  std::uint64_t missed_cycles = 0;
  double cycle_p50_us = 0.0, cycle_p99_us = 0.0, jitter_p99_us = 0.0;
  // time series (every series_interval)
  std::vector<double> t, L_y, min_self, min_obstacle, task_error;
  std::vector<std::vector<double>> terms;  ///< [term][sample]
  // for recordings (every WalkOptions::posture_interval): the executed model posture q_M
  std::shared_ptr<const WalkingPattern> pattern;
  std::vector<double> posture_t;
  std::vector<Eigen::VectorXd> posture_q;
};

/// Reads the sections `feedback`, `costs` and `evaluation` of a robot's control file (e.g.
/// config/robots/lola/control.yaml) into `o`; absent sections keep `o`'s values. Errors name the
/// file, line, column and key; throws std::runtime_error.
void loadControlFile(const std::string& path, WalkOptions& o);
/// The robot's own control file (`<robot dir>/control.yaml`), or "" when the robot has none.
std::string defaultControlFile(const std::string& robot);

/// Runs the whole walk. Throws std::runtime_error on configuration errors (scene, robot files);
/// planning / feasibility failures are reported in the result.
WalkReport runWalk(const WalkOptions& options);

}  // namespace overstep::planning
