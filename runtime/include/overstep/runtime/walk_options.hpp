#pragma once
// What a walk is configured with: the robot, its control file (feedback gains, cost weights,
// evaluation bounds), the planner budget and the execution mode. Read by the walking pipeline
// (pipeline.hpp); `overstep walk`, `overstep plan` and overstepd's walking stage fill it.
#include <string>

#include "overstep/control/control_stage.hpp"
#include "overstep/control/costs.hpp"
#include "overstep/control/hardware_factory.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/control/stabilizer.hpp"
#include "overstep/sim/physics_hardware.hpp"
#include "overstep/planning/humanoid_optimizer.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"

namespace overstep::runtime {

struct WalkOptions {
  std::string scene;                 ///< scene file
  bool has_goal = false;             ///< false: the scene's goal
  double goal_x = 0.0, goal_y = 0.0, goal_yaw = 0.0;
  bool realtime = false;             ///< run the loop thread at 1 kHz wall clock
  std::string robot = "lola";
  /// Non-empty: the walking configuration file instead of the robot's walking.yaml.
  std::string walking_file;
  bool evaluate = true;              ///< kinematic evaluation + re-initialisation before executing
  /// The declared defaults (FeedbackConfig's initialisers: RCA and angular momentum off); the
  /// robot's control.yaml (control_file, defaultControlFile) gives the robot's gains.
  control::FeedbackConfig feedback;
  control::CostConfig costs;
  planning::EvaluationConfig evaluation;
  /// Predictive optimisation of every step (control file `optimization:`; paper Algorithm 1).
  planning::StepOptimizerConfig optimization;
  /// Non-empty: overrides optimization.method after the control file (`overstep walk --method`,
  /// overstepd `walking.method`): loc, par, nul or com.
  std::string method;
  control::ServoParams servo;
  control::SafetyParams safety;
  /// The robot the control stage drives: "sim" (servo above), "udp" (udp below) or "mujoco" (the
  /// physics simulation of the scene, `physics` below; sim::makeHardware).
  std::string hardware = "sim";
  sim::MujocoParams physics;
  /// The physics judge of a `mujoco` walk (WalkReport::physics).
  sim::PhysicsLimits physics_limits;
  /// Walking stabilisation (control file `stabilizer:`); false here switches it off whatever the
  /// control file says (`overstep walk --no-stabilize`).
  control::StabilizerConfig stabilizer;
  bool allow_stabilizer = true;
  /// Keep the physics samples of a `mujoco` walk in the report (WalkReport::physics_samples).
  bool physics_trace = false;
  control::UdpParams udp;
  /// The control stage's state watchdog (ControlStageConfig): hold, then a latching e-stop.
  std::int64_t state_hold_timeout_ns = 20'000'000;
  std::int64_t state_estop_timeout_ns = 100'000'000;
  double series_interval = 0.01;     ///< [s] sampling of the time series for plots
  double posture_interval = 0.0;     ///< [s] sampling of WalkReport::posture_q (recordings); 0: none
  /// > 0: overrides the footstep planner's wall-clock budget (walking.yaml planner.time_budget);
  /// tests use a large one so that the anytime plan does not depend on machine speed.
  double planner_time_budget = 0.0;
  /// > 0: overrides the kinematic evaluation's wall-clock budget per step (control file
  /// evaluation.time_budget, default the step's T_step); tests use a large one so that the number
  /// of re-initialisation attempts does not depend on machine load.
  double evaluation_time_budget = 0.0;
  /// > 0: overrides the footstep planner's budget of each replanning while walking (walking.yaml
  /// receding.replan_time_budget); tests use a large one for the same reason as above.
  double replan_time_budget = 0.0;
  /// >= 0: the planning budget of every step while walking [s], instead of T_step,k minus
  /// walking.yaml receding.margin. Tests use a large one (never late, however loaded the machine)
  /// or 0 (every step late: the robot takes the safe stop).
  double step_budget = -1.0;
  /// Non-empty: a control file (see loadControlFile) read by the pipeline over the fields above.
  std::string control_file;
};

/// A robot's control.yaml: feedback gains, cost weights and evaluation bounds.
struct ControlFile {
  control::FeedbackConfig feedback;
  control::CostConfig costs;
  planning::EvaluationConfig evaluation;
  control::StabilizerConfig stabilizer;
  planning::StepOptimizerConfig optimization;
};
/// Its keys: the sections `feedback`, `costs`, `evaluation`, `stabilizer` and `optimization` (each
/// described by its module).
void describe(model::Binder& b, ControlFile& c);

/// Reads the sections `feedback`, `costs`, `evaluation`, `stabilizer` and `optimization` of a robot's control file (e.g.
/// config/robots/lola/control.yaml) into `o`; absent keys keep `o`'s values. Errors name the
/// file, line, column and key; throws model::ConfigError (a std::runtime_error).
void loadControlFile(const std::string& path, WalkOptions& o);
/// The robot's own control file (`<robot dir>/control.yaml`), or "" when the robot has none.
std::string defaultControlFile(const std::string& robot);

}  // namespace overstep::runtime
