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
// The walk runs on a simulated clock, faster than real time: the 1 kHz cycles are stepped on
// this thread, a frame is rendered every camera period of walk time and, with `synchronous`
// (default), processed by the perception thread before the walk goes on, so a run is
// deterministic on any machine load. Replanning granularity: every `steps_per_plan` steps (the
// robot walks them, the world is updated, the rest is planned from where they end) — the update
// is the one call WorldFeed::update, which a receding-horizon runtime makes before each replan.
#ifdef OVERSTEP_HAVE_PERCEPTION
#include <cstdint>
#include <string>
#include <vector>

#include "overstep/control/safety.hpp"
#include "overstep/planning/step.hpp"
#include "overstep/runtime/walk_options.hpp"

namespace overstep::daemon {

struct PerceivedWalkOptions {
  runtime::WalkOptions walk;        ///< scene, goal, robot, control file, budgets
  double camera_rate = 30.0;        ///< Hz of walk time
  double camera_scale = 1.0;        ///< image size relative to robot.yaml's (same field of view)
  std::uint64_t seed = 1;           ///< noise seed of the camera
  std::string perception_params;    ///< pipeline parameters (YAML file); empty: defaults
  bool synchronous = true;          ///< every frame processed before the walk goes on
  int steps_per_plan = 4;           ///< steps walked per plan before the world is updated
  double look_time = 1.0;           ///< s standing and looking before the first plan
  bool out_and_back = false;        ///< walk back to the start (turned round) after the goal
  double max_time = 180.0;          ///< s of walk time before giving up
  int max_plan_failures = 8;        ///< consecutive failed plans before giving up
  double retry_look_time = 0.5;     ///< s looking (standing) after a failed plan
};

struct PerceivedStep {
  int index = 0;                    ///< over the whole walk
  int leg = 0;                      ///< 0 outbound, 1 return
  int plan = 0;                     ///< which plan it came from
  std::string foot;
  planning::Foothold target;
  double t_begin = 0.0, t_end = 0.0;  ///< walk time [s]
  bool observed = false;            ///< its foothold lay on a perceived surface when it was planned
  bool support_ok = false;          ///< the foot landed on a true surface (truth at t_end)
  double support_error = 0.0;       ///< m, max |true height - sole height| under the sole
  double truth_min_distance = INFINITY;      ///< executed motion vs the true obstacles
  double perceived_min_distance = INFINITY;  ///< the controller's (perception's world)
};

struct PerceivedWalkReport {
  bool ok = false;                  ///< goal(s) reached, no truth collision, every step supported,
                                    ///< no limit exceeded
  std::string message;
  bool goal_reached = false;
  int legs_done = 0, plans = 0, plan_failures = 0, world_updates = 0;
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
