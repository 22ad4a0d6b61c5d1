// Predictive optimisation of a humanoid step (paper §4.2, §4.3, Algorithm 1) on lola with its own
// control.yaml: the pattern as a function of the step parameters (affine rows exact, the CoM's
// linearisation measured), the discrete adjoint of the predictive model against central
// differences, the model against the controller it predicts, the feed-forward of u_opt, and the
// anytime behaviour of the optimiser (deterministic: iteration caps and a deadline in the past).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <random>

#include "overstep/control/robot_costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "gait_fixture.hpp"
#include "overstep/planning/humanoid_optimizer.hpp"
#include "support/build_paths.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {
std::string lolaFile(const std::string& f) { return std::string(OVERSTEP_SOURCE_DIR) + "/config/robots/lola/" + f; }

struct Lola {
  model::Model m = model::loadRobot("lola");
  model::TaskSpace tasks{m};
  model::CollisionModel cm = model::CollisionModel::load(m);
  WalkingConfig wcfg = loadWalkingConfig(lolaFile("walking.yaml"));
  control::FeedbackConfig fb;
  control::CostConfig cc;
  EvaluationConfig ecfg;
  Lola() {
    const YAML::Node n = YAML::LoadFile(lolaFile("control.yaml"));
    fb = control::parseFeedbackConfig(n["feedback"], lolaFile("control.yaml"));
    cc = control::parseCostConfig(n["costs"], lolaFile("control.yaml"));
    ecfg = parseEvaluationConfig(n["evaluation"], lolaFile("control.yaml"));
  }
};
Lola& lola() {
  static Lola l;
  return l;
}

// Straight steps of this suite: swing height 0.06 m, lateral offset 0.02 m (gait_fixture.hpp).
PatternRequest straightSteps(const WalkingConfig& cfg, double length, int n) {
  return gait_test::straightSteps(cfg, length, n, 0.06, 0.02);
}

struct StepSetup {
  model::CollisionWorld world;
  control::CostSet costs;
  control::FeedbackConfig fb = lola().fb;
  WalkingPatternGenerator gen{lola().wcfg};
  PatternRequest req = straightSteps(lola().wcfg, 0.35, 3);
  WalkingPattern pat = gen.generate(req);
  Eigen::VectorXd q0;
  std::unique_ptr<KinematicEvaluator> ev;
  explicit StepSetup(bool rca = true, bool arms = true)
      : costs(control::makeRobotCosts(lola().m, &lola().cm, &world, lola().cc, 64)) {
    if (!rca) fb.rca_gain = 0.0;
    if (!arms) fb.angular_momentum = 0.0;
    ev = std::make_unique<KinematicEvaluator>(lola().m, lola().tasks, costs, fb, gen, lola().ecfg);
    q0 = ev->initialPosture(pat, 0.0, lola().m.qComfort());
    ev->integrate(pat, 0.0, pat.timing()[0].t_begin, q0);
  }
  StepVerifier verifier() {
    return [this](const WalkingPattern& p, double t0, double t1, Eigen::VectorXd& q) {
      EvaluationVerdict v;
      v.metrics = ev->integrate(p, t0, t1, q);
      v.reasons = ev->judge(v.metrics);
      v.feasible = v.reasons == 0;
      return v;
    };
  }
  HumanoidStepOptimizer optimizer(const std::string& method, int max_iterations = 3, int threads = 1,
                                  const std::string& p_gradient = "adjoint") const {
    StepOptimizerConfig c;
    c.method = method;
    c.max_iterations = max_iterations;
    c.threads = threads;
    c.p_gradient = p_gradient;
    return HumanoidStepOptimizer(lola().m, lola().tasks, lola().fb, lola().ecfg, gen, c);
  }
};

double rel(double a, double b) { return std::abs(a - b) / std::max({std::abs(a), std::abs(b), 1e-12}); }
void feedForwardVariant(bool rca, bool arms);
}  // namespace

TEST(PatternTrajectory, FeetAreAffineInTheStepParametersAndTheComLinearisationErrorIsSmall) {
  StepSetup s(false, false);
  PatternTrajectory tr(s.gen, s.req, s.pat, 1, {StepParam::DzStep, StepParam::Dy, StepParam::HCog}, lola().tasks);
  const StepTiming& st = s.pat.timing()[1];
  Eigen::VectorXd p = tr.p0();
  p += Eigen::Vector3d(0.02, 0.02, -0.02);
  Eigen::VectorXd err;
  tr.linearisationError(p, st.t_begin, st.t_end, 0.006, &err);
  const PatternTaskMap map = PatternTaskMap::resolve(lola().tasks);
  std::printf("linearisation error at dp = (2, 2, -2) cm: feet %.2e / %.2e m, CoM %.2e m\n", err[map.left_foot],
              err[map.right_foot], err[map.com]);
  // Swing splines are linear in dz_step and dy: the central difference is their exact derivative.
  EXPECT_LT(err[map.left_foot], 1e-9);
  EXPECT_LT(err[map.right_foot], 1e-9);
  // The CoM (three-mass model) is not affine: the error is an approximation's, but small.
  EXPECT_GT(err[map.com], 0.0);
  EXPECT_LT(err[map.com], 5e-3);
  // The derivative rows at p0 match a one-sided difference of regenerated patterns.
  model::TaskValue w(static_cast<std::size_t>(lola().tasks.taskCount())), w2 = w;
  Eigen::VectorXd wd(lola().tasks.rows()), wd2 = wd, e(lola().tasks.rows());
  Eigen::MatrixXd dw(lola().tasks.rows(), 3), dwd = dw, tmp = dw;
  const double t = 0.5 * (st.t_liftoff + st.t_end);
  tr.evaluate(tr.p0(), t, w, wd, dw, dwd);
  Eigen::VectorXd pz = tr.p0();
  pz[0] += 1e-4;
  s.gen.generate(tr.requestAt(pz)).taskReference(t, lola().tasks, map, w2, wd2);
  model::taskError(lola().tasks, w2, w, e);
  const auto rz = lola().tasks.range(map.left_foot);  // step 1 swings the right foot
  const auto rr = lola().tasks.range(map.right_foot);
  EXPECT_NEAR(e[rr.start + 2] / 1e-4, dw(rr.start + 2, 0), 1e-6);
  EXPECT_GT(std::abs(dw(rr.start + 2, 0)), 0.1);  // the swing height moves with dz_step
  EXPECT_NEAR(dw(rz.start + 2, 0), 0.0, 1e-9);     // the stance foot does not
}

TEST(HumanoidModel, DiscreteAdjointMatchesCentralDifferencesOnLola) {
  StepSetup s(false, false);
  const HumanoidStepOptimizer opt = s.optimizer("com");
  for (InputMode mode : {InputMode::LocalFeedback, InputMode::OpenLoop}) {
    auto pb = opt.makeProblem(s.req, s.pat, 0, s.q0, s.costs, mode);
    Shooting& sh = *pb.shooting;
    const int N = sh.nodes(), nq = sh.nq();
    std::mt19937 rng(7);
    std::normal_distribution<double> g(0.0, 1.0);
    Eigen::MatrixXd U = Eigen::MatrixXd::Zero(nq, N), D = U;
    const Eigen::VectorXd& mask = pb.model->inputMask();
    for (int c = 0; c < N; ++c)
      for (int r = 0; r < nq; ++r) {
        if (mode == InputMode::OpenLoop) U(r, c) = 0.05 * g(rng) * mask[r];
        D(r, c) = g(rng);
      }
    const Eigen::VectorXd p = pb.trajectory->p0();
    Trajectory tr = sh.makeTrajectory();
    sh.rollout(U, p, tr);
    ASSERT_TRUE(std::isfinite(tr.J));
    Eigen::MatrixXd gU;
    Eigen::VectorXd gp;
    sh.adjointGradient(tr, &gU, &gp);
    // ∂J/∂p against central differences (pattern linearisation included: w(p) is the model's).
    for (int i = 0; i < p.size(); ++i) {
      const double h = 1e-5;
      Eigen::VectorXd pp = p, pm = p;
      pp[i] += h;
      pm[i] -= h;
      const double fd = (sh.rollout(U, pp, tr) - sh.rollout(U, pm, tr)) / (2 * h);
      std::printf("mode %d dJ/dp%d adjoint %.9g fd %.9g\n", static_cast<int>(mode), i, gp[i], fd);
      EXPECT_LT(rel(gp[i], fd), 1e-5) << "p" << i;
    }
    // Directional derivative along D (a random direction in every node's input).
    const double h = 1e-6;
    const double fd = (sh.rollout(U + h * D, p, tr) - sh.rollout(U - h * D, p, tr)) / (2 * h);
    const double ad = (gU.array() * D.array()).sum();
    std::printf("mode %d dJ/dU.D adjoint %.9g fd %.9g\n", static_cast<int>(mode), ad, fd);
    EXPECT_LT(rel(ad, fd), 1e-5);
    // u acts on the actuated joints only: the base rows of the gradient are zero.
    EXPECT_EQ(gU.topRows(lola().m.nBaseJoints()).cwiseAbs().maxCoeff(), 0.0);
  }
}

// The local-feedback model evaluates each position term once per node (its gradient is the local
// input, its value the cost's share): the rollout's cost and per-term split are the cost set's
// value at every node's q and q̇, evaluated on its own — with a ball beside the swing foot's path,
// so obstacle pairs are active in part of the step, and the self-collision pairs.
TEST(HumanoidModel, LocalFeedbackRolloutCostIsTheCostSetsValueAtEveryNode) {
  StepSetup s(false, false);
  model::Obstacle o;
  o.id = 1;
  o.parts.push_back(model::Ssv::point(Eigen::Vector3d(0.175, s.req.start.left.position.y() + 0.16, 0.06), 0.06));
  s.world.setObstacle(o);
  const HumanoidStepOptimizer opt = s.optimizer("com");
  auto pb = opt.makeProblem(s.req, s.pat, 0, s.q0, s.costs, InputMode::LocalFeedback);
  Shooting& sh = *pb.shooting;
  Trajectory tr = sh.makeTrajectory();
  const Eigen::MatrixXd U = Eigen::MatrixXd::Zero(sh.nu(), sh.nodes());
  const double J = sh.rollout(U, pb.trajectory->p0(), tr);
  ASSERT_TRUE(std::isfinite(J));
  control::CostSet costs(*pb.costs);
  Eigen::VectorXd terms(costs.size());
  const int obstacle = costs.find(std::string(control::kObstacleCollisionCost));
  ASSERT_GE(obstacle, 0);
  double sum = 0.0, obstacle_sum = 0.0;
  for (int k = 0; k < sh.nodes(); ++k) {
    const double L = costs.value(tr.q.col(k), tr.qdot.col(k), terms);
    EXPECT_NEAR(tr.running(k), L, 1e-12 * std::max(1.0, std::abs(L))) << "node " << k;
    EXPECT_LT((tr.terms.col(k) - terms).cwiseAbs().maxCoeff(), 1e-12 * std::max(1.0, terms.cwiseAbs().maxCoeff()))
        << "node " << k;
    sum += sh.dt() * L;
    obstacle_sum += terms(obstacle);
  }
  EXPECT_NEAR(J, sum, 1e-12 * std::abs(sum));
  EXPECT_GT(obstacle_sum, 0.0);  // the ball is within the activation distance somewhere
}

TEST(HumanoidModel, PredictsTheControllerItsLawComesFrom) {
  // Without RCA and the per-cycle angular-momentum step the model is the controller: same law,
  // same costs, same grid. With lola's RCA and arm compensation on, the difference is measured.
  for (int variant = 0; variant < 4; ++variant) {
    const bool rca = variant & 1, arms = variant & 2;
    StepSetup s(rca, arms);
    const HumanoidStepOptimizer opt = s.optimizer("loc");
    auto pb = opt.makeProblem(s.req, s.pat, 0, s.q0, s.costs, InputMode::LocalFeedback);
    Shooting& sh = *pb.shooting;
    Trajectory tr = sh.makeTrajectory();
    sh.rollout(Eigen::MatrixXd::Zero(sh.nq(), sh.nodes()), pb.trajectory->p0(), tr);
    Eigen::VectorXd q = s.q0;
    const StepMetrics m = s.ev->integrate(s.pat, sh.time(0), sh.time(sh.nodes()), q);
    const Eigen::VectorXd diff = (q - tr.q.col(sh.nodes())).cwiseAbs();
    Eigen::Index worst = 0;
    const double dq = diff.maxCoeff(&worst);
    // The model's L also holds c_ang L_ang: compared without it when the controller has none.
    const int ang = pb.costs->find(std::string(control::kAngularMomentumCost));
    const double J = arms ? tr.J : tr.J - tr.termIntegrals(sh.dt())[ang];
    std::printf("controller RCA %s, arm compensation %s: max |q_model - q_controller| at the step's end %.3e rad "
                "(%s), integrated cost model %.5g controller %.5g\n",
                rca ? "on" : "off", arms ? "on" : "off", dq, lola().m.jointName(static_cast<int>(worst)).c_str(), J,
                m.integrated_L);
    if (!rca && !arms) {
      EXPECT_LT(dq, 1e-9);
      EXPECT_LT(rel(J, m.integrated_L), 1e-9);
    }
  }
}

TEST(HumanoidModel, FeedForwardReachesTheControllerAsThePatternsInput) {
  // Under u_opt the controller's per-cycle arm compensation is off (the optimised input already
  // minimised c_ang L_ang over the step; both would double-count it), so with or without lola's
  // arm compensation configured the controller integrates exactly the model; RCA, which the
  // model leaves out, is measured.
  for (int variant = 0; variant < 3; ++variant) {
    const bool rca = variant == 2, arms = variant >= 1;
    feedForwardVariant(rca, arms);
  }
}

namespace {
void feedForwardVariant(bool rca, bool arms) {
  StepSetup s(rca, arms);
  const HumanoidStepOptimizer opt = s.optimizer("nul");
  // The optimised input is a correction of local control (u = u_loc(q) + u_opt): the model of nul /
  // com is the local-feedback one with an input.
  auto pb = opt.makeProblem(s.req, s.pat, 0, s.q0, s.costs, InputMode::LocalFeedback);
  Shooting& sh = *pb.shooting;
  const int N = sh.nodes(), nq = sh.nq();
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(nq, N);
  for (int c = 0; c < N; ++c)
    U.col(c) = 0.3 * std::sin(6.0 * c / N) * pb.model->inputMask();
  Trajectory tr = sh.makeTrajectory();
  sh.rollout(U, pb.trajectory->p0(), tr);
  WalkingPattern pat = s.pat;
  control::InputTrajectory ff;
  ff.setNodes(sh.time(0), sh.dt(), U);
  pat.setFeedForward(std::move(ff), sh.time(N));
  control::ControlReference ref = s.ev->controller().makeReference();
  const PatternTaskMap map = PatternTaskMap::resolve(lola().tasks);
  patternReference(pat, sh.time(0) - 0.01, lola().tasks, map, ref);
  EXPECT_FALSE(ref.has_u_opt);
  patternReference(pat, sh.time(5), lola().tasks, map, ref);
  ASSERT_TRUE(ref.has_u_opt);
  EXPECT_LT((ref.u_opt - U.col(5)).norm(), 1e-12);
  Eigen::VectorXd q = s.q0;
  const StepMetrics m = s.ev->integrate(pat, sh.time(0), sh.time(N), q);
  const double dq = (q - tr.q.col(N)).cwiseAbs().maxCoeff();
  const int ang = pb.costs->find(std::string(control::kAngularMomentumCost));
  const double J = arms ? tr.J : tr.J - tr.termIntegrals(sh.dt())[ang];
  std::printf("u_opt fed forward, RCA %s, arm compensation %s: max |q_model - q_controller| at the step's end "
              "%.3e rad, integrated cost model %.6g controller %.6g\n",
              rca ? "on" : "off", arms ? "configured" : "off", dq, J, m.integrated_L);
  if (!rca) {
    EXPECT_LT(dq, 1e-9);
    EXPECT_LT(rel(J, m.integrated_L), 1e-9);
  }
}
}  // namespace

TEST(HumanoidStepOptimizer, CombinedLowersTheControllersCostOrKeepsTheEvaluatedStep) {
  StepSetup s(true);
  const HumanoidStepOptimizer opt = s.optimizer("com", 3);
  PatternRequest req = s.req;
  WalkingPattern pat = s.pat;
  Eigen::VectorXd q = s.q0;
  const StepTiming st = pat.timing()[0];
  EvaluationVerdict v = s.verifier()(pat, st.t_begin, st.t_end, q);
  ASSERT_TRUE(v.feasible) << reasonsToString(v.reasons);
  const double before = v.metrics.integrated_L;
  Eigen::VectorXd q_end = q;
  const StepOptimization r = opt.optimise(req, pat, 0, s.q0, s.costs, s.verifier(), v, q_end, SteadyTime::max());
  std::printf("com on lola, step 0: %d iterations (%s), model J %.5g -> %.5g, controller %.5g -> %.5g%s, "
              "rollout %.2f ms, gradient %.2f ms\n",
              r.iterations, r.stop.c_str(), r.predicted_before, r.predicted_after, r.cost_evaluated, r.cost_candidate,
              r.improved ? " (handed over)" : " (kept the evaluated step)", 1e3 * r.rollout_seconds,
              1e3 * r.gradient_seconds);
  EXPECT_TRUE(r.attempted);
  EXPECT_LE(r.iterations, 3);
  EXPECT_EQ(r.cost_evaluated, before);
  ASSERT_FALSE(r.cost_history.empty());
  for (std::size_t i = 1; i < r.cost_history.size(); ++i) EXPECT_LT(r.cost_history[i], r.cost_history[i - 1]);
  if (r.improved) {
    EXPECT_LT(r.cost_executed, before);
    EXPECT_TRUE(v.feasible);
    EXPECT_FALSE(pat.feedForward().empty());
  } else {
    EXPECT_EQ(r.cost_executed, before);
    EXPECT_TRUE(pat.feedForward().empty());
  }
}

TEST(HumanoidStepOptimizer, APoolOfTwoWorkersGivesTheSequentialResult) {
  // par with the numeric p-gradient (its columns over the pool) and com (the line search's
  // batches): the same iterates, candidate and hand-over as one thread.
  StepSetup s(false, false);
  const StepTiming st = s.pat.timing()[0];
  ThreadPool pool(2);
  for (const char* method : {"par", "com"}) {
    StepOptimization r[2];
    for (int threads = 1; threads <= 2; ++threads) {
      HumanoidStepOptimizer opt = s.optimizer(method, 2, threads, std::string(method) == "par" ? "numeric" : "adjoint");
      if (threads == 2) opt.setThreadPool(&pool);
      PatternRequest req = s.req;
      WalkingPattern pat = s.pat;
      Eigen::VectorXd q = s.q0;
      EvaluationVerdict v = s.verifier()(pat, st.t_begin, st.t_end, q);
      r[threads - 1] = opt.optimise(req, pat, 0, s.q0, s.costs, s.verifier(), v, q, SteadyTime::max());
    }
    std::printf("%s: %d iterations, %d rollouts in %d batches (one thread) / %d rollouts in %d batches (two)\n", method,
                r[0].iterations, r[0].rollouts, r[0].batches, r[1].rollouts, r[1].batches);
    EXPECT_EQ(r[1].threads, 2) << method;
    EXPECT_EQ(r[0].iterations, r[1].iterations) << method;
    EXPECT_GT(r[0].iterations, 0) << method;
    EXPECT_EQ(r[0].cost_history, r[1].cost_history) << method;
    EXPECT_EQ(r[0].cost_candidate, r[1].cost_candidate) << method;
    EXPECT_EQ(r[0].improved, r[1].improved) << method;
    EXPECT_LE(r[1].batches, r[0].batches) << method;
  }
}

TEST(HumanoidStepOptimizer, AbortedAtAnyTimeKeepsTheEvaluatedStep) {
  StepSetup s(false, false);
  const StepTiming st = s.pat.timing()[0];
  const std::atomic<bool> raised{true};
  for (int variant = 0; variant < 5; ++variant) {
    // 0: deadline already passed, 1: iteration cap 0, 2: method loc, 3: abort flag raised,
    // 4: the pattern's 2·np generations for ∂w/∂p (at the generation time measured by the caller)
    //    would end after the deadline: none is started
    const HumanoidStepOptimizer opt = s.optimizer(variant == 2 ? "loc" : "com", variant == 1 ? 0 : 5);
    PatternRequest req = s.req;
    WalkingPattern pat = s.pat;
    Eigen::VectorXd q = s.q0;
    EvaluationVerdict v = s.verifier()(pat, st.t_begin, st.t_end, q);
    Eigen::VectorXd q_end = q;
    const SteadyTime deadline = variant == 0   ? std::chrono::steady_clock::now()
                                : variant == 4 ? std::chrono::steady_clock::now() + std::chrono::seconds(60)
                                               : SteadyTime::max();
    const StepOptimization r = opt.optimise(req, pat, 0, s.q0, s.costs, s.verifier(), v, q_end, deadline,
                                            variant == 3 ? &raised : nullptr, variant == 4 ? 100.0 : 0.0);
    if (variant == 4) {
      EXPECT_NE(r.stop.find("no time for the pattern's derivatives"), std::string::npos) << r.stop;
      EXPECT_LT(r.seconds, 30.0);  // returned at once, not after 4 generations of 100 s
    }
    EXPECT_FALSE(r.improved) << variant;
    EXPECT_EQ(r.iterations, 0) << variant;
    EXPECT_EQ(r.cost_executed, r.cost_evaluated) << variant;
    EXPECT_EQ(q_end, q) << variant;
    EXPECT_EQ(req.steps[0].dz_step, s.req.steps[0].dz_step) << variant;
    EXPECT_TRUE(pat.feedForward().empty()) << variant;
  }
}

TEST(HumanoidStepOptimizer, AnAbortMidRunReturnsTheBestAcceptedIterate) {
  // The flag is raised from the iteration observer right after the first accepted iterate (a
  // known moment: deterministic); the optimiser stops at its next check and hands over that
  // iterate's verified candidate — exactly what a run capped at one iteration hands over.
  StepSetup s(false, false);
  const StepTiming st = s.pat.timing()[0];
  StepOptimization r[2];
  WalkingPattern handed[2];
  for (int run = 0; run < 2; ++run) {
    const bool aborted = run == 1;
    StepOptimizerConfig c;
    c.method = "com";
    c.max_iterations = aborted ? 5 : 1;
    c.tol = 1e-12;  // no convergence stop before the abort's check
    HumanoidStepOptimizer opt(lola().m, lola().tasks, lola().fb, lola().ecfg, s.gen, c);
    std::atomic<bool> abort{false};
    int seen = 0;
    if (aborted) {
      opt.setIterationObserver([&](int iteration, double) {
        seen = iteration;
        if (iteration == 1) abort.store(true);
      });
    }
    PatternRequest req = s.req;
    WalkingPattern pat = s.pat;
    Eigen::VectorXd q = s.q0;
    EvaluationVerdict v = s.verifier()(pat, st.t_begin, st.t_end, q);
    r[run] = opt.optimise(req, pat, 0, s.q0, s.costs, s.verifier(), v, q, SteadyTime::max(), &abort);
    handed[run] = pat;
    if (aborted) {
      EXPECT_EQ(seen, 1);
    }
  }
  std::printf("aborted after iterate 1: %s, controller %.5g -> %.5g%s; capped at 1: %s\n", r[1].stop.c_str(),
              r[1].cost_evaluated, r[1].cost_candidate, r[1].improved ? " (handed over)" : "", r[0].stop.c_str());
  EXPECT_EQ(r[1].stop.rfind("aborted", 0), 0u) << r[1].stop;
  EXPECT_EQ(r[1].iterations, 1);
  EXPECT_EQ(r[0].iterations, 1);
  EXPECT_EQ(r[1].cost_history, r[0].cost_history);
  EXPECT_EQ(r[1].cost_candidate, r[0].cost_candidate);
  EXPECT_GT(r[1].cost_candidate, 0.0);  // the iterate was verified by the controller
  EXPECT_EQ(r[1].improved, r[0].improved);
  EXPECT_EQ(r[1].max_input, r[0].max_input);
  EXPECT_EQ(handed[1].feedForward().empty(), handed[0].feedForward().empty());
}

TEST(HumanoidStepOptimizer, IterationsAreEstimatedFromTheMeasuredCostsAndTheTimeLeft) {
  // One iteration = a gradient + the expected line-search rollouts, `workers` at a time.
  EXPECT_EQ(estimateIterations(1.0, 0.05, 0.01, 4.0, 1, 10), 10);                 // 1 / 0.09 = 11: the cap
  EXPECT_EQ(estimateIterations(0.5, 0.05, 0.01, 4.0, 1, 10), 5);                  // 0.5 / 0.09
  EXPECT_EQ(estimateIterations(0.5, 0.05, 0.01, 4.0, 2, 10), 7);                  // 0.5 / 0.07
  EXPECT_EQ(estimateIterations(0.05, 0.05, 0.01, 4.0, 1, 10), 0);                 // less than one
  EXPECT_EQ(estimateIterations(-1.0, 0.05, 0.01, 4.0, 1, 10), 0);                 // past the deadline
  EXPECT_EQ(estimateIterations(INFINITY, 0.05, 0.01, 4.0, 1, 10), 10);            // no deadline: the cap
  EXPECT_EQ(estimateIterations(0.5, 0.05, 0.01, 4.0, 1, 0), 0);
}

TEST(HumanoidStepOptimizer, RejectsUnknownMethodsAndParameters) {
  StepSetup s(false, false);
  StepOptimizerConfig c;
  c.method = "fast";
  EXPECT_THROW(HumanoidStepOptimizer(lola().m, lola().tasks, lola().fb, lola().ecfg, s.gen, c), std::invalid_argument);
  c.method = "com";
  c.parameters = {"dz_step", "width"};
  EXPECT_THROW(HumanoidStepOptimizer(lola().m, lola().tasks, lola().fb, lola().ecfg, s.gen, c), std::invalid_argument);
  c.parameters = {"dz_step"};
  c.p_gradient = "secant";
  EXPECT_THROW(HumanoidStepOptimizer(lola().m, lola().tasks, lola().fb, lola().ecfg, s.gen, c), std::invalid_argument);
  const YAML::Node n = YAML::Load("method: com\nmax_iteration: 3\n");
  try {
    parseStepOptimizerConfig(n, "control.yaml");
    FAIL() << "unknown key accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("max_iterations"), std::string::npos) << e.what();
  }
}
