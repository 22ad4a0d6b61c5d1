// The optimiser's thread pool and the parallel line search / numeric p-gradient (issue 13 point 3):
// every task runs once, on a valid worker, without allocating; a task's exception reaches the
// caller; Algorithm 1 over two workers reproduces the sequential iterates exactly (same α, same
// costs) on the minimal scenario; an abort flag set from another thread stops it with the best
// accepted iterate.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>

#include "overstep/planning/minimal_scenario.hpp"
#include "overstep/planning/thread_pool.hpp"
#include "support/alloc_counter.hpp"
#include "support/build_paths.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {
std::string scenarioPath() { return std::string(OVERSTEP_SOURCE_DIR) + "/config/scenarios/minimal.yaml"; }
}  // namespace

TEST(ThreadPool, RunsEveryTaskOnceOnAValidWorkerWithoutAllocating) {
  ThreadPool pool(3);
  EXPECT_EQ(pool.size(), 3);
  std::vector<std::atomic<int>> hits(64);
  std::vector<int> worker_of(64, -1);
  std::atomic<int> bad{0};
  auto task = [&](int t, int w) {
    hits[static_cast<std::size_t>(t)].fetch_add(1);
    worker_of[static_cast<std::size_t>(t)] = w;
    if (w < 0 || w >= 3) bad.fetch_add(1);
  };
  pool.run(64, task);  // warm-up (thread start-up is setup)
  for (auto& h : hits) h = 0;
  test::AllocationCounter counter;
  for (int r = 0; r < 20; ++r) pool.run(64, task);
  EXPECT_EQ(counter.count(), 0u);
  for (auto& h : hits) EXPECT_EQ(h.load(), 20);
  EXPECT_EQ(bad.load(), 0);
  pool.run(0, task);  // nothing to do
  EXPECT_THROW(ThreadPool(0), std::invalid_argument);
}

TEST(ThreadPool, RethrowsATasksExceptionInTheCaller) {
  ThreadPool pool(2);
  std::atomic<int> ran{0};
  EXPECT_THROW(pool.run(8,
                        [&](int t, int) {
                          ran.fetch_add(1);
                          if (t == 5) throw std::runtime_error("task 5");
                        }),
               std::runtime_error);
  EXPECT_EQ(ran.load(), 8);  // the other tasks still ran
  pool.run(4, [&](int, int) { ran.fetch_add(1); });  // and the pool is usable afterwards
  EXPECT_EQ(ran.load(), 12);
}

TEST(ParallelOptimizer, TwoWorkersReproduceTheSequentialIteratesExactly) {
  const MinimalScenarioConfig cfg = loadMinimalScenario(scenarioPath());
  for (const ParamGradient pg : {ParamGradient::Adjoint, ParamGradient::FiniteDifference}) {
    for (const InputMode mode : {InputMode::OpenLoop, InputMode::LocalFeedback}) {
      MinimalScenario a(cfg), b(cfg), c(cfg);
      Shooting& sa = a.shooting(mode);
      CgOptions o;
      o.optimise_u = mode == InputMode::OpenLoop;
      o.optimise_p = true;
      o.max_iterations = 6;
      o.tol = 0.0;
      o.p_gradient = pg;
      o.fd_step = 1e-4;
      o.p_scale = Eigen::VectorXd::Constant(1, cfg.p_step_scale);
      const Eigen::MatrixXd U0 = Eigen::MatrixXd::Zero(sa.nu(), sa.nodes());
      const Eigen::VectorXd p0 = Eigen::VectorXd::Constant(1, cfg.p_reference);
      Eigen::MatrixXd U1 = U0, U2 = U0;
      Eigen::VectorXd p1 = p0, p2 = p0;
      Trajectory t1 = sa.makeTrajectory(), t2 = sa.makeTrajectory();
      const CgReport seq = conjugateGradient(sa, U1, p1, o, t1);
      ThreadPool pool(2);
      ParallelShooting par{&pool, {&b.shooting(mode), &c.shooting(mode)}};
      o.parallel = &par;
      const CgReport prl = conjugateGradient(b.shooting(mode), U2, p2, o, t2);
      const std::string what = std::string(mode == InputMode::OpenLoop ? "open loop" : "local feedback") +
                               (pg == ParamGradient::Adjoint ? ", adjoint" : ", numeric p-gradient");
      std::printf("%s: sequential %d iterations, %d rollouts in %d batches; two workers %d rollouts in %d batches\n",
                  what.c_str(), seq.iterations, seq.rollouts, seq.batches, prl.rollouts, prl.batches);
      ASSERT_GT(seq.iterations, 0) << what;
      EXPECT_EQ(seq.iterations, prl.iterations) << what;
      EXPECT_EQ(seq.reason, prl.reason) << what;
      ASSERT_EQ(seq.cost_history.size(), prl.cost_history.size()) << what;
      for (std::size_t i = 0; i < seq.cost_history.size(); ++i)
        EXPECT_EQ(seq.cost_history[i], prl.cost_history[i]) << what << " iterate " << i;
      EXPECT_EQ(seq.step_history, prl.step_history) << what;
      EXPECT_EQ(p1, p2) << what;
      EXPECT_EQ(U1, U2) << what;
      EXPECT_EQ(t1.J, t2.J) << what;
      // Speculation costs rollouts, never batches: the parallel search waits for fewer of them.
      EXPECT_LE(prl.batches, seq.batches) << what;
      EXPECT_GE(prl.rollouts, seq.rollouts) << what;
    }
  }
}

namespace {
// The abort flag is raised during the run, deterministically: by the optimiser's own clock calls
// (it reads the clock before every iteration and rollout batch), the 25th of them.
std::atomic<bool> g_abort{false};
std::atomic<int> g_clock_calls{0};
SteadyTime countingClock() {
  if (g_clock_calls.fetch_add(1) + 1 == 25) g_abort = true;
  return std::chrono::steady_clock::now();
}
}  // namespace

TEST(ParallelOptimizer, AnAbortDuringTheRunReturnsTheBestAcceptedIterate) {
  const MinimalScenarioConfig cfg = loadMinimalScenario(scenarioPath());
  MinimalScenario a(cfg);
  Shooting& sh = a.shooting(InputMode::OpenLoop);
  CgOptions o;
  o.max_iterations = 100000;
  o.tol = 0.0;
  o.p_scale = Eigen::VectorXd::Constant(1, cfg.p_step_scale);
  o.abort = &g_abort;
  o.clock = &countingClock;
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(sh.nu(), sh.nodes());
  Eigen::VectorXd p = Eigen::VectorXd::Constant(1, cfg.p_reference);
  Trajectory best = sh.makeTrajectory();
  const CgReport r = conjugateGradient(sh, U, p, o, best);
  EXPECT_EQ(r.reason, StopReason::Aborted) << toString(r.reason) << " after " << r.iterations;
  EXPECT_GT(r.iterations, 0);
  EXPECT_LT(r.iterations, 25);
  // The returned solution is the last accepted iterate: its rollout is `best`, its cost the last.
  Trajectory check = sh.makeTrajectory();
  EXPECT_EQ(sh.rollout(U, p, check), best.J);
  EXPECT_EQ(best.J, r.cost_history.back());
  // Raised before the start: nothing runs but the initial rollout.
  Eigen::MatrixXd U0 = Eigen::MatrixXd::Zero(sh.nu(), sh.nodes());
  Eigen::VectorXd p0 = Eigen::VectorXd::Constant(1, cfg.p_reference);
  const CgReport r0 = conjugateGradient(sh, U0, p0, o, best);
  EXPECT_EQ(r0.reason, StopReason::Aborted);
  EXPECT_EQ(r0.iterations, 0);
  EXPECT_EQ(r0.rollouts, 1);
}
