// Kinematic evaluation of one step for lola (paper §4.3.1): the feedback-control model integrated
// over a 0.8 s step at 6 ms (133 cycles of the full control law with self and obstacle collision
// costs and RCA), plus the judgement. And the same with re-initialisation of an infeasible step.
#include <benchmark/benchmark.h>

#include "overstep/control/robot_costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {
struct Fix {
  model::Model m = model::loadRobot("lola");
  model::TaskSpace tasks{m};
  model::CollisionModel cm = model::CollisionModel::load(m);
  WalkingConfig wcfg = loadWalkingConfig(m.robotDirectory() + "/walking.yaml");
  model::CollisionWorld world;
  control::CostSet costs;
  WalkingPatternGenerator gen{wcfg};
  PatternRequest req;
  WalkingPattern pat;
  explicit Fix(bool obstacle) : costs(control::makeRobotCosts(m, &cm, &world, control::CostConfig{}, 64)) {
    req.start = standingStance(wcfg, 0, 0, 0);
    Stance s = req.start;
    Foot f = Foot::Left;
    for (int i = 0; i < 3; ++i) {
      StepParameters p;
      p.target = s.of(f);
      p.target.position.x() = s.of(other(f)).position.x() + (i < 2 ? 0.3 : 0.0);
      p.t_step = 0.8;
      p.dz_step = 0.04;
      p.p_sf = defaultSwingPoints();
      req.steps.push_back(p);
      s.of(f) = p.target;
      f = other(f);
    }
    if (obstacle) {
      model::Obstacle o;
      o.id = 1;
      o.parts.push_back(model::Ssv::point(Eigen::Vector3d(0.30, req.start.right.position.y() - 0.02, 0.03), 0.03));
      world.setObstacle(o);
    }
    pat = gen.generate(req);
  }
};
}  // namespace

static void BM_EvaluateStep_Lola_6ms(benchmark::State& state) {
  Fix f(false);
  control::FeedbackConfig fb;
  fb.rca_gain = 0.02;
  KinematicEvaluator ev(f.m, f.tasks, f.costs, fb, f.gen, EvaluationConfig{});
  Eigen::VectorXd q0 = ev.initialPosture(f.pat, 0.0, f.m.qComfort());
  ev.integrate(f.pat, 0.0, f.pat.timing()[0].t_begin, q0);
  for (auto _ : state) {
    Eigen::VectorXd q = q0;
    const StepMetrics m = ev.integrate(f.pat, f.pat.timing()[0].t_begin, f.pat.timing()[0].t_end, q);
    benchmark::DoNotOptimize(ev.judge(m));
  }
  state.counters["integration_steps"] = static_cast<double>(
      std::ceil((f.pat.timing()[0].t_end - f.pat.timing()[0].t_begin) / 0.006));
}
BENCHMARK(BM_EvaluateStep_Lola_6ms)->Unit(benchmark::kMillisecond);

static void BM_EvaluateAndRepairStep_Lola(benchmark::State& state) {
  Fix f(true);
  control::FeedbackConfig fb;
  fb.rca_gain = 0.02;
  KinematicEvaluator ev(f.m, f.tasks, f.costs, fb, f.gen, EvaluationConfig{});
  Eigen::VectorXd q = ev.initialPosture(f.pat, 0.0, f.m.qComfort());
  ev.integrate(f.pat, 0.0, f.pat.timing()[0].t_begin, q);
  const StepEvaluation e0 = ev.evaluateStep(f.req, f.pat, 0, q);
  int attempts = 0;
  for (auto _ : state) {
    PatternRequest req = f.req;
    WalkingPattern pat = f.pat;
    const StepEvaluation e = ev.evaluateStep(req, pat, 1, e0.q_end);
    attempts = static_cast<int>(e.verdicts.size());
    benchmark::DoNotOptimize(e.feasible);
  }
  state.counters["evaluations"] = attempts;
}
BENCHMARK(BM_EvaluateAndRepairStep_Lola)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
