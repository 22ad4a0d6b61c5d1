// Predictive optimisation of one lola step (issue 13 point 6, next to the paper's Table 2): the
// predictive model (control law at 6 ms, lola's control.yaml costs with L_ang) over one 0.8 s step
// — its integration without gradient, with the discrete adjoint (∂J/∂u at every node and ∂J/∂p),
// with the numeric p-gradient (2·np more integrations) — in both input modes: the local-feedback
// model the walk optimises on (u = u_loc(q) + u_opt, Arg 1: the position costs' gradient at every
// node, and in the adjoint their Hessian products) and the open-loop model (Arg 0: u alone) —
// and Algorithm 1 (com) with the controller's verification, capped at 3 iterations, sequential
// and over a pool of 2 workers; the angular-momentum cost's ∂L/∂q analytic against the central
// differences it replaced. Arg 1 of the obstacle variants: a box beside the swing foot's path
// (its collision pairs active in part of the step), as in a cluttered walk.
#include <benchmark/benchmark.h>
#include <yaml-cpp/yaml.h>

#include "overstep/control/angular_momentum_cost.hpp"
#include "overstep/control/robot_costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/humanoid_optimizer.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {
struct Fix {
  model::Model m = model::loadRobot("lola");
  model::TaskSpace tasks{m};
  model::CollisionModel cm = model::CollisionModel::load(m);
  WalkingConfig wcfg = loadWalkingConfig(m.robotDirectory() + "/walking.yaml");
  control::FeedbackConfig fb;
  control::CostConfig cc;
  EvaluationConfig ecfg;
  model::CollisionWorld world;
  std::unique_ptr<control::CostSet> costs;
  WalkingPatternGenerator gen{wcfg};
  PatternRequest req;
  WalkingPattern pat;
  std::unique_ptr<KinematicEvaluator> ev;
  Eigen::VectorXd q0;
  /// A ball (r 0.06 m) 0.16 m to the left of the left foot's path at mid-step (the left foot
  /// swings first): within the foot's activation distance for part of the step.
  void addObstacle() {
    if (obstacle_added) return;
    obstacle_added = true;
    model::Obstacle o;
    o.id = 1;
    o.parts.push_back(model::Ssv::point(Eigen::Vector3d(0.175, req.start.left.position.y() + 0.16, 0.06), 0.06));
    world.setObstacle(o);
  }
  bool obstacle_added = false;
  Fix() {
    const std::string file = m.robotDirectory() + "/control.yaml";
    const YAML::Node n = YAML::LoadFile(file);
    fb = control::parseFeedbackConfig(n["feedback"], file);
    cc = control::parseCostConfig(n["costs"], file);
    ecfg = parseEvaluationConfig(n["evaluation"], file);
    costs = std::make_unique<control::CostSet>(control::makeRobotCosts(m, &cm, &world, cc, 64));
    req.start = standingStance(wcfg, 0, 0, 0);
    Stance s = req.start;
    Foot f = Foot::Left;
    for (int i = 0; i < 3; ++i) {
      StepParameters p;
      p.target = s.of(f);
      p.target.position.x() = s.of(other(f)).position.x() + (i < 2 ? 0.35 : 0.0);
      p.t_step = 0.8;
      p.dz_step = 0.06;
      p.dy = 0.02;
      p.p_sf = defaultSwingPoints();
      req.steps.push_back(p);
      s.of(f) = p.target;
      f = other(f);
    }
    pat = gen.generate(req);
    ev = std::make_unique<KinematicEvaluator>(m, tasks, *costs, fb, gen, ecfg);
    q0 = ev->initialPosture(pat, 0.0, m.qComfort());
    ev->integrate(pat, 0.0, pat.timing()[0].t_begin, q0);
  }
  HumanoidStepOptimizer optimizer(int iterations = 3, int threads = 1) const {
    StepOptimizerConfig c;
    c.method = "com";
    c.max_iterations = iterations;
    c.threads = threads;
    return HumanoidStepOptimizer(m, tasks, fb, ecfg, gen, c);
  }
};
Fix& fix() {
  static Fix f;
  return f;
}
}  // namespace

InputMode modeOf(const benchmark::State& state) {
  return state.range(0) != 0 ? InputMode::LocalFeedback : InputMode::OpenLoop;
}
const char* modeName(const benchmark::State& state) {
  return state.range(0) != 0 ? "local feedback (the walk's)" : "open loop";
}

static void BM_HumanoidStep_Integration(benchmark::State& state) {
  Fix& f = fix();
  if (state.range(1) != 0) f.addObstacle();
  auto pb = f.optimizer().makeProblem(f.req, f.pat, 0, f.q0, *f.costs, modeOf(state));
  Trajectory tr = pb.shooting->makeTrajectory();
  const Eigen::MatrixXd U = Eigen::MatrixXd::Zero(pb.shooting->nu(), pb.shooting->nodes());
  for (auto _ : state) benchmark::DoNotOptimize(pb.shooting->rollout(U, pb.trajectory->p0(), tr));
  state.counters["nodes"] = pb.shooting->nodes();
  state.SetLabel(modeName(state));
}

static void BM_HumanoidStep_IntegrationAndAdjoint(benchmark::State& state) {
  Fix& f = fix();
  if (state.range(1) != 0) f.addObstacle();
  auto pb = f.optimizer().makeProblem(f.req, f.pat, 0, f.q0, *f.costs, modeOf(state));
  Trajectory tr = pb.shooting->makeTrajectory();
  const Eigen::MatrixXd U = Eigen::MatrixXd::Zero(pb.shooting->nu(), pb.shooting->nodes());
  Eigen::MatrixXd gU;
  Eigen::VectorXd gp;
  for (auto _ : state) {
    pb.shooting->rollout(U, pb.trajectory->p0(), tr);
    pb.shooting->adjointGradient(tr, &gU, &gp);
    benchmark::DoNotOptimize(gp.data());
  }
  state.SetLabel(modeName(state));
}
// The obstacle variants come last: the box stays in the fixture's world once added.
BENCHMARK(BM_HumanoidStep_Integration)->Args({0, 0})->Args({1, 0})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_HumanoidStep_IntegrationAndAdjoint)->Args({0, 0})->Args({1, 0})->Unit(benchmark::kMillisecond);

static void BM_HumanoidStep_NumericParameterGradient(benchmark::State& state) {
  Fix& f = fix();
  auto pb = f.optimizer().makeProblem(f.req, f.pat, 0, f.q0, *f.costs, InputMode::LocalFeedback);
  const Eigen::MatrixXd U = Eigen::MatrixXd::Zero(pb.shooting->nu(), pb.shooting->nodes());
  Eigen::VectorXd gp;
  for (auto _ : state) {
    pb.shooting->finiteDifferenceGradient(U, pb.trajectory->p0(), 1e-5, gp);
    benchmark::DoNotOptimize(gp.data());
  }
  state.counters["np"] = static_cast<double>(pb.trajectory->np());
}
BENCHMARK(BM_HumanoidStep_NumericParameterGradient)->Unit(benchmark::kMillisecond);

// The numeric p-gradient's 2·np rollouts over a pool of 2 workers (the planner thread and one
// more, each on its own replica of the problem). Wall clock: the point is the elapsed time.
static void BM_HumanoidStep_NumericParameterGradientPool2(benchmark::State& state) {
  Fix& f = fix();
  const HumanoidStepOptimizer opt = f.optimizer();
  auto a = opt.makeProblem(f.req, f.pat, 0, f.q0, *f.costs, InputMode::LocalFeedback);
  auto b = opt.makeProblem(f.req, f.pat, 0, f.q0, *f.costs, InputMode::LocalFeedback, a.trajectory);
  ThreadPool pool(2);
  Shooting* rep[2] = {a.shooting.get(), b.shooting.get()};
  const Eigen::MatrixXd U = Eigen::MatrixXd::Zero(a.shooting->nu(), a.shooting->nodes());
  const Eigen::VectorXd p0 = a.trajectory->p0();
  const int np = static_cast<int>(p0.size());
  Eigen::VectorXd j(2 * np), gp(np);
  std::vector<Eigen::VectorXd> pw(2, p0);
  for (auto _ : state) {
    pool.run(2 * np, [&](int t, int w) {
      pw[static_cast<std::size_t>(w)] = p0;
      pw[static_cast<std::size_t>(w)](t / 2) += t % 2 ? -1e-5 : 1e-5;
      j(t) = rep[w]->rolloutCost(U, pw[static_cast<std::size_t>(w)]);
    });
    for (int i = 0; i < np; ++i) gp(i) = (j(2 * i) - j(2 * i + 1)) / 2e-5;
    benchmark::DoNotOptimize(gp.data());
  }
}
BENCHMARK(BM_HumanoidStep_NumericParameterGradientPool2)->Unit(benchmark::kMillisecond)->UseRealTime();

// (∂L_ang/∂q)ᵀ at fixed q̇ of the angular-momentum cost: analytic (centroidalMomentumDerivative,
// what the predictive model uses) against the central differences it replaced (2·nq momentum
// matrices, as the cost computed it before).
static void BM_AngularMomentumGradient(benchmark::State& state) {
  const bool fd = state.range(0) != 0;
  Fix& f = fix();
  control::AngularMomentumCost cost(f.m, Eigen::Vector3d(1, 1, 1), 1.0);
  const Eigen::VectorXd q = f.q0;
  Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(f.m.nq(), -0.5, 0.5), dq(f.m.nq()), dv(f.m.nq()), qh = q;
  for (auto _ : state) {
    if (!fd) {
      benchmark::DoNotOptimize(cost.gradient(q, v, dq, dv));
    } else {
      const double L = cost.velocityGradient(q, v, dv);
      for (int k = 0; k < f.m.nq(); ++k) {
        const double h = 1e-6 * std::max(1.0, std::abs(q[k]));
        qh[k] = q[k] + h;
        const double lp = cost.value(qh, v);
        qh[k] = q[k] - h;
        const double lm = cost.value(qh, v);
        qh[k] = q[k];
        dq[k] = (lp - lm) / (2.0 * h);
      }
      benchmark::DoNotOptimize(L);
    }
    benchmark::DoNotOptimize(dq.data());
  }
  state.SetLabel(fd ? "central differences (before)" : "analytic");
}
BENCHMARK(BM_AngularMomentumGradient)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

static void BM_HumanoidStep_ControllerEvaluation(benchmark::State& state) {
  Fix& f = fix();
  const StepTiming& st = f.pat.timing()[0];
  for (auto _ : state) {
    Eigen::VectorXd q = f.q0;
    benchmark::DoNotOptimize(f.ev->integrate(f.pat, st.t_begin, st.t_end, q).integrated_L);
  }
}
BENCHMARK(BM_HumanoidStep_ControllerEvaluation)->Unit(benchmark::kMillisecond);

// Algorithm 1 (com, 3 iterations) with the controller's verification; Arg = pool workers (1:
// sequential). Wall clock (the parallel line search's point is the elapsed time).
static void BM_HumanoidStep_CombinedOptimisation3(benchmark::State& state) {
  Fix& f = fix();
  const int workers = static_cast<int>(state.range(0));
  HumanoidStepOptimizer opt = f.optimizer(3, workers);
  std::unique_ptr<ThreadPool> pool = workers > 1 ? std::make_unique<ThreadPool>(workers) : nullptr;
  opt.setThreadPool(pool.get());
  const StepTiming st = f.pat.timing()[0];
  const StepVerifier verify = [&f](const WalkingPattern& p, double t0, double t1, Eigen::VectorXd& q) {
    EvaluationVerdict v;
    v.metrics = f.ev->integrate(p, t0, t1, q);
    v.reasons = f.ev->judge(v.metrics);
    v.feasible = v.reasons == 0;
    return v;
  };
  StepOptimization r;
  for (auto _ : state) {
    PatternRequest req = f.req;
    WalkingPattern pat = f.pat;
    Eigen::VectorXd q = f.q0;
    EvaluationVerdict v = verify(pat, st.t_begin, st.t_end, q);
    r = opt.optimise(req, pat, 0, f.q0, *f.costs, verify, v, q, SteadyTime::max());
  }
  state.counters["iterations"] = r.iterations;
  state.counters["rollouts"] = r.rollouts;
  state.counters["batches"] = r.batches;
  state.counters["cost_ratio"] = r.cost_evaluated > 0 ? r.cost_executed / r.cost_evaluated : 1.0;
}
BENCHMARK(BM_HumanoidStep_CombinedOptimisation3)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// With the box beside the swing foot (registered last: the fixture's world keeps it).
BENCHMARK(BM_HumanoidStep_Integration)->Name("BM_HumanoidStep_IntegrationObstacle")->Args({1, 1})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_HumanoidStep_IntegrationAndAdjoint)
    ->Name("BM_HumanoidStep_IntegrationAndAdjointObstacle")
    ->Args({1, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_HumanoidStep_CombinedOptimisation3)->Name("BM_HumanoidStep_CombinedOptimisation3Obstacle")->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
