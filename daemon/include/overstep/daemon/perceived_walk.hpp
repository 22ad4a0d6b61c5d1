#pragma once
// A walk with perception in the loop, judged on truth (`overstep walk --perceive`, issue 12):
//
//   simulated head camera (sim::HeadCamera: the camera frame of robot.yaml at the simulated
//   posture, Embree + noise model, 30 Hz of walk time) -> perception thread
//   (perception::PerceptionRunner) -> WorldSnapshot -> runtime::WorldFeed::update before each
//   plan -> WalkPipeline (footsteps, pattern, kinematic evaluation, ZMP feedback) ->
//   PatternHandover -> 1 kHz ControlStage (its collision costs on perception's world too)
//
// Planned on perception, judged on truth: no ground truth enters the planner, the evaluation or
// the controller. The judge alone reads the scene — as it is at each instant (objects with
// appears_at / vanishes_at) — and reports collisions of the executed motion with the true
// obstacles and whether each foot landed on a true surface, apart from what the controller saw.
// Each step also says whether its foothold had been observed (runtime::footholdObserved on the
// world it was planned on).
//
// The walk is runtime::runWalk — the receding-horizon runtime::StepRuntime of overstepd's walking
// stage (the next step planned while one runs, perception's latest world taken before each step
// is planned: runtime::WorldFeed::update in StepRuntime::before_replan), the WalkRecorder and its
// verdict (executed multi-body ZMP in the support polygon, limits, task error, safe stops) — with
// the camera, perception and the judge added through runtime::WalkHooks. It runs on a simulated
// clock, faster than real time: the 1 kHz cycles are stepped on this thread, a frame is rendered
// every camera period of walk time and, with `synchronous` (default), processed by the perception
// thread before the walk goes on, so a run is deterministic on any machine load (give
// walk.step_budget a large value too: otherwise a step whose planning took longer than
// T_step - margin of wall time is late and the robot stops, as on the robot).
#ifdef OVERSTEP_HAVE_PERCEPTION
#include <cstdint>
#include <string>
#include <vector>

#include "overstep/control/safety.hpp"
#include "overstep/planning/step.hpp"
#include "overstep/runtime/walk_options.hpp"
#include "overstep/runtime/walk_report.hpp"

namespace overstep::daemon {

struct PerceivedWalkOptions {
  runtime::WalkOptions walk;        ///< scene, goal, robot, control file, budgets
  double camera_rate = 30.0;        ///< Hz of walk time
  double camera_scale = 1.0;        ///< image size relative to robot.yaml's (same field of view)
  std::uint64_t seed = 1;           ///< noise seed of the camera
  std::string perception_params;    ///< pipeline parameters (YAML file); empty: defaults
  bool synchronous = true;          ///< every frame processed before the walk goes on
  double look_time = 1.0;           ///< s standing and looking before the first plan
  double max_time = 180.0;          ///< s of walk time: no step is planned after it (safe stop)
};

struct PerceivedStep {
  int index = 0;                    ///< over the whole walk
  std::string plan_status;          ///< of the footstep (re)planning that produced it ("kept": the last plan's)
  std::string foot;
  planning::Foothold target;
  bool executed = false;            ///< handed over to the loop (else: why in the walk's records)
  double t_begin = 0.0, t_end = 0.0;  ///< walk time [s] (the scene's clock: look time included)
  bool observed = false;            ///< its foothold lay on a perceived surface when it was planned
  double min_zmp_margin = INFINITY; ///< m, executed multi-body ZMP in the support polygon
  bool support_ok = false;          ///< the foot landed on a true surface (truth at t_end)
  double support_error = 0.0;       ///< m, max |true height - sole height| under the sole
  double truth_min_distance = INFINITY;      ///< executed motion vs the true obstacles
  double perceived_min_distance = INFINITY;  ///< the controller's (perception's world)
};

struct PerceivedWalkReport {
  /// Every criterion held, judged on truth: the goal reached step by step without a safe stop (the
  /// feet's midpoint within twice the planner's goal tolerance of it), no collision with the true
  /// scene, every foot on a true surface, no joint limit exceeded or clamped, task error <= 1 mm,
  /// executed multi-body ZMP inside the support polygon, final feet on the last footholds. A
  /// contact in perception's world (the controller's, over-approximated) is reported in `walk`.
  bool ok = false;
  std::string message;
  /// The first criterion that failed, as a short key: "" (none), "stopped" (a safe stop: why in
  /// message), "truth_collision", "unsupported", "limits", "zmp", "tracking", "estop",
  /// "off_plan" (final feet off the last footholds).
  std::string failure;
  bool goal_reached = false;
  int plans = 0, world_updates = 0;
  runtime::WalkReport walk;         ///< the walk's report (as `overstep walk` prints it)
  std::vector<PerceivedStep> steps;
  int unobserved_steps = 0, unsupported_steps = 0;
  double truth_min_distance = INFINITY, perceived_min_distance = INFINITY;
  bool truth_collision = false;
  double goal_error = INFINITY;     ///< m, final feet midpoint to the last goal
  std::uint64_t frames = 0, snapshots = 0;
  double perception_ms_mean = 0.0, perception_ms_max = 0.0;  ///< pipeline time per frame
  double render_ms_mean = 0.0;      ///< head camera render time per frame (wall)
  std::size_t final_obstacles = 0, final_surfaces = 0;
  std::size_t max_obstacles = 0;    ///< most obstacles in one snapshot
  double walk_time = 0.0;           ///< s simulated
  double wall_time = 0.0;           ///< s
  control::SafetyCounters safety;
  double max_task_error = 0.0;
};

/// Runs the walk. Throws std::runtime_error on configuration errors (scene, robot, parameters);
/// what happens on the way is in the report.
PerceivedWalkReport runPerceivedWalk(const PerceivedWalkOptions& options);

}  // namespace overstep::daemon
#endif  // OVERSTEP_HAVE_PERCEPTION
