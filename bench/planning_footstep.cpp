// Footstep planner on the shipped cluttered course (ground truth of config/scenes/cluttered_course.yaml):
// a 10-step plan (goal 3.6 m ahead), first solution (one weighted-A* pass, w = 1.5) and the anytime
// planner with its 50 ms budget; replanning from 3 committed steps against a changed world; the
// whole 6.3 m course; turning round on an empty floor (in place, and then 4 m back) with the
// service's 50 ms budget — overstepd's out-and-back course turns round at each end.
#include <benchmark/benchmark.h>

#include <string>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {

struct Setup {
  sim::Scene scene = sim::loadScene(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/cluttered_course.yaml");
  WalkingConfig config = loadWalkingConfig(std::string(OVERSTEP_SOURCE_DIR) + "/config/robots/lola/walking.yaml");
  model::Model robot = model::loadRobot("lola");
  std::vector<model::Ssv> foot = footSsvsFromCollisionModel(robot, model::CollisionModel::load(robot), "l_sole",
                                                            {"l_foot", "l_toe_link"}, robot.qComfort());
  FootstepRequest request(double gx) const {
    FootstepRequest r;
    r.start = standingStance(config, scene.start.x, scene.start.y, scene.start.yaw);
    r.goal = FootstepGoal::pose(gx, 0.0, 0.0);
    return r;
  }
};

const Setup& setup() {
  static const Setup s;
  return s;
}

void report(benchmark::State& state, const FootstepPlan& p) {
  state.counters["steps"] = static_cast<double>(p.steps.size());
  state.counters["expansions"] = p.stats.expansions;
  state.counters["passes"] = p.stats.passes;
  state.counters["ok"] = p.ok() ? 1 : 0;
  state.counters["first_ms"] = p.stats.first_solution_time * 1e3;
}

void BM_Cluttered10Steps_FirstSolution(benchmark::State& state) {
  WalkingConfig c = setup().config;
  c.planner.weight_decrement = 0.0;  // one pass
  c.planner.time_budget = 10.0;
  FootstepPlanner planner(c, setup().foot);
  planner.setWorld(setup().scene.stepSurfaces(), setup().scene.obstacles());
  FootstepPlan p;
  for (auto _ : state) {
    p = planner.plan(setup().request(3.6));
    benchmark::DoNotOptimize(p.steps.data());
  }
  report(state, p);
}
BENCHMARK(BM_Cluttered10Steps_FirstSolution)->Unit(benchmark::kMillisecond);

void BM_Cluttered10Steps_AnytimeToWeight1(benchmark::State& state) {
  WalkingConfig c = setup().config;
  c.planner.time_budget = 10.0;  // let every pass finish: the time of the full anytime search
  FootstepPlanner planner(c, setup().foot);
  planner.setWorld(setup().scene.stepSurfaces(), setup().scene.obstacles());
  FootstepPlan p;
  for (auto _ : state) {
    p = planner.plan(setup().request(3.6));
    benchmark::DoNotOptimize(p.steps.data());
  }
  report(state, p);
}
BENCHMARK(BM_Cluttered10Steps_AnytimeToWeight1)->Unit(benchmark::kMillisecond);

void BM_Cluttered10Steps_Replan(benchmark::State& state) {
  FootstepPlanner planner(setup().config, setup().foot);
  planner.setWorld(setup().scene.stepSurfaces(), setup().scene.obstacles());
  WalkingConfig c = setup().config;
  auto req = setup().request(4.8);
  const auto first = planner.plan(req);
  if (first.steps.size() < 4) {
    state.SkipWithError("no first plan");
    return;
  }
  req.committed.assign(first.steps.begin(), first.steps.begin() + 3);
  auto obstacles = setup().scene.obstacles();
  model::Obstacle extra;
  extra.id = 1000;
  const auto& t = first.steps[6 < first.steps.size() ? 6 : first.steps.size() - 1].target;
  extra.parts = {model::Ssv::point(t.position + Eigen::Vector3d(0, 0, 0.1), 0.12)};
  obstacles.push_back(extra);
  req.time_budget = 10.0;
  FootstepPlan p;
  for (auto _ : state) {
    planner.setWorld(setup().scene.stepSurfaces(), obstacles);  // the new world arrives
    p = planner.plan(req);
    benchmark::DoNotOptimize(p.steps.data());
  }
  report(state, p);
}
BENCHMARK(BM_Cluttered10Steps_Replan)->Unit(benchmark::kMillisecond);

void BM_ClutteredWholeCourse_Budget50ms(benchmark::State& state) {
  FootstepPlanner planner(setup().config, setup().foot);
  planner.setWorld(setup().scene.stepSurfaces(), setup().scene.obstacles());
  FootstepPlan p;
  for (auto _ : state) {
    p = planner.plan(setup().request(setup().scene.goal.x));
    benchmark::DoNotOptimize(p.steps.data());
  }
  report(state, p);
}
BENCHMARK(BM_ClutteredWholeCourse_Budget50ms)->Unit(benchmark::kMillisecond);

/// An empty 20 m x 20 m floor.
FootstepPlanner emptyFloorPlanner() {
  FootstepPlanner planner(setup().config, setup().foot);
  model::StepSurface floor;
  floor.id = 1;
  floor.polygon = {{-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0}};
  planner.setWorld({floor}, {});
  return planner;
}

/// Turning round (goal yaw + pi), then `walk_back` metres. budget > 0: the plan's wall-clock
/// budget; 0: no budget, every anytime pass runs (the time of the whole search).
void turnRound(benchmark::State& state, double walk_back, double budget) {
  FootstepPlanner planner = emptyFloorPlanner();
  FootstepRequest req;
  req.start = standingStance(setup().config, 0.0, 0.0, 0.0);
  req.goal = FootstepGoal::pose(-walk_back, 0.0, 3.14159265358979323846);
  req.time_budget = budget > 0.0 ? budget : 600.0;
  FootstepPlan p;
  for (auto _ : state) {
    p = planner.plan(req);
    benchmark::DoNotOptimize(p.steps.data());
  }
  report(state, p);
  state.counters["cost"] = p.stats.cost;
}

// A complete plan within 10 ms (ok = 1: success, not partial), and the anytime search to w = 1.
void BM_EmptyFloor_TurnInPlace_Budget10ms(benchmark::State& state) { turnRound(state, 0.0, 0.010); }
BENCHMARK(BM_EmptyFloor_TurnInPlace_Budget10ms)->Unit(benchmark::kMillisecond);
void BM_EmptyFloor_TurnAndWalk4m_Budget10ms(benchmark::State& state) { turnRound(state, 4.0, 0.010); }
BENCHMARK(BM_EmptyFloor_TurnAndWalk4m_Budget10ms)->Unit(benchmark::kMillisecond);
void BM_EmptyFloor_TurnInPlace_AnytimeToWeight1(benchmark::State& state) { turnRound(state, 0.0, 0.0); }
BENCHMARK(BM_EmptyFloor_TurnInPlace_AnytimeToWeight1)->Unit(benchmark::kMillisecond);
void BM_EmptyFloor_TurnAndWalk4m_AnytimeToWeight1(benchmark::State& state) { turnRound(state, 4.0, 0.0); }
BENCHMARK(BM_EmptyFloor_TurnAndWalk4m_AnytimeToWeight1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
