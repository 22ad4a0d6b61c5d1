#pragma once
// Shared set-up of the footstep / walking-pattern / ZMP tests: lola's walking configuration, its
// foot SSVs from the collision model, and the shipped scenes' ground truth.
#include <memory>
#include <string>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/walking_config.hpp"
#include "overstep/planning/walking_pattern.hpp"
#include "overstep/planning/zmp.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace gait_test {

inline std::string sourcePath(const std::string& rel) { return std::string(OVERSTEP_SOURCE_DIR) + "/" + rel; }

// The robot's walking.yaml with the footstep planner's wall-clock budgets lifted: the tests judge
// plans, not speed. The robot's 50 ms is wall time, which a loaded machine or the sanitizer tree
// exhausts long before the search ends, so a test that relied on it passed or failed with the
// machine's load (a plan came out partial). What a budget or an expansion cap does is tested with
// an explicit FootstepRequest::time_budget / max_expansions; the speed is bench_planning_footstep's.
inline const overstep::planning::WalkingConfig& lolaConfig() {
  static const auto c = [] {
    auto w = overstep::planning::loadWalkingConfig(sourcePath("config/robots/lola/walking.yaml"));
    w.planner.time_budget = 600.0;
    return w;
  }();
  return c;
}

struct Lola {
  overstep::model::Model model;
  overstep::model::TaskSpace tasks;
  overstep::model::CollisionModel collision;
  std::vector<overstep::model::Ssv> foot;
  Lola()
      : model(overstep::model::loadRobot("lola")),
        tasks(model),
        collision(overstep::model::CollisionModel::load(model)),
        foot(overstep::planning::footSsvsFromCollisionModel(model, collision, "l_sole", {"l_foot", "l_toe_link"},
                                                           model.qComfort())) {}
};

inline const Lola& lola() {
  static const Lola l;
  return l;
}

/// n steps straight ahead from standing at the origin, each `length` beyond the other foot (the
/// last one closes the stance), 0.8 s each, with the given swing height and lateral offset.
inline overstep::planning::PatternRequest straightSteps(const overstep::planning::WalkingConfig& cfg, double length,
                                                        int n, double dz_step,
                                                        double dy = overstep::planning::StepParameters{}.dy) {
  using namespace overstep::planning;
  PatternRequest r;
  r.start = standingStance(cfg, 0.0, 0.0, 0.0);
  Stance s = r.start;
  Foot f = Foot::Left;
  for (int i = 0; i < n; ++i) {
    StepParameters p;
    p.target = s.of(f);
    p.target.position.x() = s.of(other(f)).position.x() + (i + 1 < n ? length : 0.0);
    p.t_step = 0.8;
    p.dz_step = dz_step;
    p.dy = dy;
    p.p_sf = defaultSwingPoints();
    r.steps.push_back(p);
    s.of(f) = p.target;
    f = other(f);
  }
  return r;
}

inline overstep::sim::Scene scene(const std::string& name) {
  return overstep::sim::loadScene(sourcePath("config/scenes/" + name + ".yaml"));
}

inline overstep::planning::FootstepPlanner plannerFor(const overstep::sim::Scene& s) {
  overstep::planning::FootstepPlanner p(lolaConfig(), lola().foot);
  p.setWorld(s.stepSurfaces(), s.obstacles());
  return p;
}

// The default budget is effectively unbounded so that every anytime pass runs to completion and
// the plan does not depend on how fast the machine is (ASan tree, loaded CI); the configured
// expansion cap bounds the work.
inline overstep::planning::FootstepRequest requestFor(const overstep::sim::Scene& s, double budget = 600.0) {
  overstep::planning::FootstepRequest r;
  r.start = overstep::planning::standingStance(lolaConfig(), s.start.x, s.start.y, s.start.yaw, s.heightAt(s.start.x, s.start.y));
  r.goal = overstep::planning::FootstepGoal::pose(s.goal.x, s.goal.y, s.goal.yaw);
  r.time_budget = budget;  // tests judge results, not speed (the benchmark measures that)
  return r;
}

}  // namespace gait_test
