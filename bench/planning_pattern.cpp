// Walking-pattern generation per step (swing splines, CoM height quintics, LIPM preview control
// over three steps with the three-mass dynamics-filter passes, 1 kHz samples) for the 5 m straight
// walk on flat_floor, and the multi-body ZMP check (lola IK + RNEA at 1 kHz) of the same pattern.
#include <benchmark/benchmark.h>

#include <string>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/walking_pattern.hpp"
#include "overstep/planning/zmp.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {

struct Setup {
  WalkingConfig config = loadWalkingConfig(std::string(OVERSTEP_SOURCE_DIR) + "/config/robots/lola/walking.yaml");
  model::Model robot = model::loadRobot("lola");
  model::TaskSpace tasks{robot};
  FootstepPlan plan;
  Setup() {
    const auto scene = sim::loadScene(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/flat_floor.yaml");
    FootstepPlanner planner(config);
    planner.setWorld(scene.stepSurfaces(), scene.obstacles());
    FootstepRequest r;
    r.start = standingStance(config, 0, 0, 0);
    r.goal = FootstepGoal::pose(5.0, 0, 0);
    r.time_budget = 5.0;
    plan = planner.plan(r);
  }
};

const Setup& setup() {
  static const Setup s;
  return s;
}

void BM_PatternGeneration(benchmark::State& state) {
  WalkingPatternGenerator gen(setup().config);
  PatternRequest pr;
  pr.start = setup().plan.start;
  pr.steps = setup().plan.steps;
  for (auto _ : state) {
    auto p = gen.generate(pr);
    benchmark::DoNotOptimize(p.samples().data());
  }
  const double n = static_cast<double>(pr.steps.size());
  state.counters["steps"] = n;
  state.counters["per_step_ms"] = benchmark::Counter(n * 1e-3, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_PatternGeneration)->Unit(benchmark::kMillisecond);

// The same pattern corrected by the multi-body ZMP feedback (pattern.zmp_feedback_iterations passes
// of IK + RNEA at pattern.zmp_feedback_dt, each followed by a regeneration) including the final
// multi-body ZMP check at 1 kHz: what a step costs when its dynamic feasibility is measured.
void BM_PatternGenerationZmpFeedback(benchmark::State& state) {
  WalkingPatternGenerator gen(setup().config);
  PatternRequest pr;
  pr.start = setup().plan.start;
  pr.steps = setup().plan.steps;
  ZmpFeedbackResult r;
  for (auto _ : state) {
    r = generateWithZmpFeedback(gen, pr, setup().robot, setup().tasks);
    benchmark::DoNotOptimize(r.report.min_margin);
  }
  const double n = static_cast<double>(pr.steps.size());
  state.counters["steps"] = n;
  state.counters["per_step_ms"] = benchmark::Counter(n * 1e-3, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["feasible"] = r.report.feasible ? 1 : 0;
  state.counters["rms_mm"] = r.report.rms_error * 1e3;
}
BENCHMARK(BM_PatternGenerationZmpFeedback)->Unit(benchmark::kMillisecond);

void BM_PatternEvaluate(benchmark::State& state) {
  WalkingPatternGenerator gen(setup().config);
  PatternRequest pr;
  pr.start = setup().plan.start;
  pr.steps = setup().plan.steps;
  const auto P = gen.generate(pr);
  const auto map = PatternTaskMap::resolve(setup().tasks);
  model::TaskValue w(static_cast<std::size_t>(setup().tasks.taskCount()));
  Eigen::VectorXd wdot = Eigen::VectorXd::Zero(setup().tasks.rows());
  double t = 0.0;
  for (auto _ : state) {
    P.taskReference(t, setup().tasks, map, w, wdot);
    benchmark::DoNotOptimize(wdot.data());
    t += 0.001;
    if (t > P.duration()) t = 0.0;
  }
}
BENCHMARK(BM_PatternEvaluate)->Unit(benchmark::kNanosecond);

void BM_ZmpCheck(benchmark::State& state) {
  WalkingPatternGenerator gen(setup().config);
  PatternRequest pr;
  pr.start = setup().plan.start;
  pr.steps = setup().plan.steps;
  const auto P = gen.generate(pr);
  ZmpReport rep;
  for (auto _ : state) {
    rep = checkZmp(P, setup().robot, setup().tasks);
    benchmark::DoNotOptimize(rep.min_margin);
  }
  const double n = static_cast<double>(pr.steps.size());
  state.counters["steps"] = n;
  state.counters["per_step_ms"] = benchmark::Counter(n * 1e-3, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["feasible"] = rep.feasible ? 1 : 0;
}
BENCHMARK(BM_ZmpCheck)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
