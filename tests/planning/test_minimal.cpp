// The minimal scenario (paper §3.2): exact gradients of the discretised problem for every cost
// term and the whole problem, and the qualitative result of Table 1 as a regression test.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "overstep/planning/minimal_scenario.hpp"
#include "support/build_paths.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {

std::string scenarioPath() { return std::string(OVERSTEP_SOURCE_DIR) + "/config/scenarios/minimal.yaml"; }

/// Gradient of J in U (sampled nodes, all inputs) and p: discrete adjoint vs central differences.
void checkGradients(MinimalScenario& sc, InputMode mode, const std::string& what) {
  Shooting& sh = sc.shooting(mode);
  const int N = sh.nodes(), n = sh.nu();
  Trajectory tr = sh.makeTrajectory(), tmp = sh.makeTrajectory();
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(n, N);
  Eigen::VectorXd p = Eigen::VectorXd::Constant(1, sc.config().p_reference);
  if (mode == InputMode::OpenLoop) {
    // the local-control input plus a smooth perturbation: a realistic iterate of nul / com
    sc.shooting(InputMode::LocalFeedback).rollout(U, p, tr);
    U = tr.u_applied;
    for (int k = 0; k < N; ++k) U.col(k) += 0.2 * std::sin(0.03 * k) * Eigen::VectorXd::LinSpaced(n, -1.0, 1.0);
  }
  sh.rollout(U, p, tr);
  Eigen::MatrixXd gU;
  Eigen::VectorXd gp, gs, gf;
  sh.adjointGradient(tr, &gU, &gp);
  const double h = 1e-6;
  if (mode == InputMode::OpenLoop) {
    // a term that is never active has a zero gradient: then the differences must vanish too
    const double scale = std::max(gU.cwiseAbs().maxCoeff(), 1e-9);
    double worst = 0.0;
    for (int k = 0; k < N; k += 13) {
      for (int i = 0; i < n; ++i) {
        Eigen::MatrixXd Up = U, Um = U;
        Up(i, k) += h;
        Um(i, k) -= h;
        const double fd = (sh.rollout(Up, p, tmp) - sh.rollout(Um, p, tmp)) / (2 * h);
        worst = std::max(worst, std::abs(fd - gU(i, k)) / scale);
      }
    }
    EXPECT_LT(worst, 1e-5) << what << ": dJ/du";
  }
  sh.finiteDifferenceGradient(U, p, 1e-5, gf);
  sh.sensitivityGradient(tr, gs);
  const double ps = std::max({std::abs(gp(0)), std::abs(gf(0)), 1e-9});
  EXPECT_LT(std::abs(gp(0) - gf(0)) / ps, 1e-5) << what << ": dJ/dp adjoint " << gp(0) << " fd " << gf(0);
  EXPECT_LT(std::abs(gs(0) - gp(0)) / ps, 1e-8) << what << ": dJ/dp sensitivity " << gs(0) << " adjoint " << gp(0);
}

}  // namespace

TEST(MinimalScenario, GradientsOfTheWholeProblemAreExact) {
  MinimalScenario sc(loadMinimalScenario(scenarioPath()));
  checkGradients(sc, InputMode::OpenLoop, "open loop");
  checkGradients(sc, InputMode::LocalFeedback, "local feedback");
}

TEST(MinimalScenario, GradientsOfEachCostTermAreExact) {
  const MinimalScenarioConfig base = loadMinimalScenario(scenarioPath());
  const char* names[] = {"joint_limits", "comfort", "velocity", "self_collision", "obstacle_collision"};
  for (int t = 0; t < 5; ++t) {
    MinimalScenarioConfig c = base;
    c.costs.joint_limits = t == 0 ? base.costs.joint_limits : 0.0;
    c.costs.comfort = t == 1 ? base.costs.comfort : 0.0;
    c.costs.velocity = t == 2 ? base.costs.velocity : 0.0;
    c.costs.self_collision = t == 3 ? base.costs.self_collision : 0.0;
    c.costs.obstacle_collision = t == 4 ? base.costs.obstacle_collision : 0.0;
    MinimalScenario sc(c);
    ASSERT_EQ(sc.model(InputMode::OpenLoop).termNames().size(), 1u);
    checkGradients(sc, InputMode::OpenLoop, names[t]);
    checkGradients(sc, InputMode::LocalFeedback, names[t]);
  }
}

TEST(MinimalScenario, ReproducesTheQualitativeResultOfTable1) {
  MinimalScenarioConfig cfg = loadMinimalScenario(scenarioPath());
  cfg.time_budget = 0.0;  // no deadline in the test: iteration caps only (results are deterministic)
  MinimalScenario sc(cfg);
  const MethodResult loc = sc.run(Method::Local);
  const MethodResult par = sc.run(Method::Parameter);
  const MethodResult nul = sc.run(Method::Nullspace);
  const MethodResult com = sc.run(Method::Combined);
  EXPECT_LT(com.total, nul.total);
  EXPECT_LT(com.total, par.total);
  EXPECT_LT(nul.total, loc.total);
  EXPECT_LT(par.total, loc.total);
  EXPECT_LE(com.termIntegral("obstacle_collision"), 0.5 * loc.termIntegral("obstacle_collision"));
  EXPECT_GT(loc.termIntegral("obstacle_collision"), 0.0);
  // com moves p (w2's x) away from both obstacles
  const double x_ref = cfg.p_reference * cfg.p_unit, x_com = com.p * cfg.p_unit;
  for (const auto& o : cfg.obstacles) {
    EXPECT_GT(std::abs(x_com - o.p[0].x()), std::abs(x_ref - o.p[0].x()));
  }
  EXPECT_DOUBLE_EQ(loc.p, cfg.p_reference);
  EXPECT_DOUBLE_EQ(nul.p, cfg.p_reference);
  EXPECT_GE(com.p, cfg.p_lower);
  EXPECT_LE(com.p, cfg.p_upper);
  // the task is solved exactly: w1 and w3 (and w2) within 1 mm for every method
  for (const MethodResult* r : {&loc, &par, &nul, &com}) {
    EXPECT_LE(r->error_w1, 1e-3) << methodName(r->method);
    EXPECT_LE(r->error_w2, 1e-3) << methodName(r->method);
    EXPECT_LE(r->error_w3, 1e-3) << methodName(r->method);
    // the reported integrals add up to the total (no terminal cost here)
    EXPECT_NEAR(r->term_integrals.sum(), r->total, 1e-9 * std::max(1.0, r->total));
    // CG decreased the cost monotonically
    for (std::size_t i = 1; i < r->report.cost_history.size(); ++i) {
      EXPECT_LT(r->report.cost_history[i], r->report.cost_history[i - 1]) << methodName(r->method);
    }
  }
  EXPECT_GT(com.report.iterations, 1);
  EXPECT_GT(nul.report.iterations, 1);
}

TEST(MinimalScenario, Table1ScenarioHasAnInteriorOptimumAndOrdersTheObstacleCost) {
  // config/scenarios/table1.yaml (overstep reproduce): p moves inside its range, and each
  // method's effect on the obstacle cost shows as in the paper's Table 1: com < nul < par < loc.
  // A deadline far away: the iteration cap, not the machine's load, ends each method.
  MinimalScenario sc(loadMinimalScenario(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenarios/table1.yaml"));
  const auto& cfg = sc.config();
  const SteadyTime far = std::chrono::steady_clock::now() + std::chrono::hours(1);
  const MethodResult loc = sc.run(Method::Local, far), par = sc.run(Method::Parameter, far),
                     nul = sc.run(Method::Nullspace, far), com = sc.run(Method::Combined, far);
  auto obs = [](const MethodResult& r) { return r.termIntegral("obstacle_collision"); };
  std::printf("table1: obstacle cost loc %.4f par %.4f (p %.2f) nul %.4f com %.4f (p %.2f)\n", obs(loc), obs(par), par.p,
              obs(nul), obs(com), com.p);
  EXPECT_LT(obs(com), obs(nul));
  EXPECT_LT(obs(nul), obs(par));
  EXPECT_LT(obs(par), obs(loc));
  EXPECT_LT(com.total, nul.total);
  EXPECT_LT(nul.total, par.total);
  EXPECT_LT(par.total, loc.total);
  for (const MethodResult* r : {&par, &com}) {
    EXPECT_GT(r->p, cfg.p_lower + 1.0) << methodName(r->method);
    EXPECT_LT(r->p, cfg.p_upper - 1.0) << methodName(r->method);
    EXPECT_NE(r->p, cfg.p_reference) << methodName(r->method);
  }
}

TEST(MinimalScenario, AnytimeDeadlineReturnsTheBestSoFar) {
  MinimalScenario sc(loadMinimalScenario(scenarioPath()));
  // A deadline already in the past: no iteration, the local-control solution comes back.
  const MethodResult loc = sc.run(Method::Local);
  const MethodResult com = sc.run(Method::Combined, std::chrono::steady_clock::now());
  EXPECT_EQ(com.report.reason, StopReason::Deadline);
  EXPECT_EQ(com.report.iterations, 0);
  EXPECT_NEAR(com.total, loc.total, 1e-9 * loc.total);
}

TEST(MinimalScenario, RejectsBadConfiguration) {
  EXPECT_THROW(loadMinimalScenario("/nonexistent/minimal.yaml"), std::runtime_error);
  EXPECT_THROW(parseMethod("fast"), std::invalid_argument);
}
