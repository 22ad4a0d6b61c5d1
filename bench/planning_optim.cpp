// Predictive model and optimiser on the minimal scenario (planar5, 400 nodes of 6 ms):
// forward integration, forward + adjoint gradient, one CG iteration, and the adjoint gradient
// side by side with the finite-difference gradient of the same problem (all of U and p).
#include <benchmark/benchmark.h>

#include <cstdio>

#include "overstep/planning/minimal_scenario.hpp"
#include "support/build_paths.hpp"

using namespace overstep::planning;

namespace {

MinimalScenario& scenario() {
  static MinimalScenario sc(loadMinimalScenario(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenarios/minimal.yaml"));
  return sc;
}

struct Setup {
  Shooting& sh;
  Eigen::MatrixXd U;
  Eigen::VectorXd p;
  Trajectory tr;
  explicit Setup(InputMode mode) : sh(scenario().shooting(mode)), p(Eigen::VectorXd::Constant(1, 60.0)) {
    Shooting& fb = scenario().shooting(InputMode::LocalFeedback);
    tr = fb.makeTrajectory();
    U = Eigen::MatrixXd::Zero(fb.nu(), fb.nodes());
    fb.rollout(U, p, tr);
    if (mode == InputMode::OpenLoop) U = tr.u_applied;
    sh.rollout(U, p, tr);
  }
};

void BM_Forward(benchmark::State& st, InputMode mode) {
  Setup s(mode);
  for (auto _ : st) benchmark::DoNotOptimize(s.sh.rollout(s.U, s.p, s.tr));
  st.counters["nodes"] = s.sh.nodes();
}

void BM_ForwardAdjoint(benchmark::State& st, InputMode mode) {
  Setup s(mode);
  Eigen::MatrixXd gU;
  Eigen::VectorXd gp;
  for (auto _ : st) {
    s.sh.rollout(s.U, s.p, s.tr);
    s.sh.adjointGradient(s.tr, &gU, &gp);
    benchmark::DoNotOptimize(gp.data());
  }
}

void BM_ForwardSensitivityP(benchmark::State& st) {
  Setup s(InputMode::LocalFeedback);
  Eigen::VectorXd gp;
  for (auto _ : st) {
    s.sh.rollout(s.U, s.p, s.tr);
    s.sh.sensitivityGradient(s.tr, gp);
    benchmark::DoNotOptimize(gp.data());
  }
}

void BM_FiniteDifferenceP(benchmark::State& st) {
  Setup s(InputMode::LocalFeedback);
  Eigen::VectorXd gp;
  for (auto _ : st) {
    s.sh.finiteDifferenceGradient(s.U, s.p, 1e-5, gp);
    benchmark::DoNotOptimize(gp.data());
  }
}

/// Central differences over every entry of U (nu x N) and p: the "numeric gradient" of Table 2
/// for the full combined problem.
void BM_FiniteDifferenceFull(benchmark::State& st) {
  Setup s(InputMode::OpenLoop);
  Trajectory tmp = s.sh.makeTrajectory();
  Eigen::MatrixXd gU(s.U.rows(), s.U.cols());
  Eigen::VectorXd gp;
  const double h = 1e-6;
  for (auto _ : st) {
    for (Eigen::Index k = 0; k < s.U.cols(); ++k) {
      for (Eigen::Index i = 0; i < s.U.rows(); ++i) {
        const double u0 = s.U(i, k);
        s.U(i, k) = u0 + h;
        const double jp = s.sh.rollout(s.U, s.p, tmp);
        s.U(i, k) = u0 - h;
        const double jm = s.sh.rollout(s.U, s.p, tmp);
        s.U(i, k) = u0;
        gU(i, k) = (jp - jm) / (2 * h);
      }
    }
    s.sh.finiteDifferenceGradient(s.U, s.p, 1e-5, gp);
    benchmark::DoNotOptimize(gU.data());
  }
}

void BM_OneCgIteration(benchmark::State& st) {
  Setup s(InputMode::OpenLoop);
  CgOptions o;
  o.max_iterations = 1;
  o.tol = 0.0;
  o.p_scale = Eigen::VectorXd::Constant(1, 100.0);
  Trajectory best = s.sh.makeTrajectory();
  for (auto _ : st) {
    st.PauseTiming();
    Eigen::MatrixXd U = s.U;
    Eigen::VectorXd p = s.p;
    st.ResumeTiming();
    const CgReport r = conjugateGradient(s.sh, U, p, o, best);
    benchmark::DoNotOptimize(r.cost_history.data());
    st.counters["rollouts"] = r.rollouts;
  }
}

}  // namespace

BENCHMARK_CAPTURE(BM_Forward, open_loop, InputMode::OpenLoop)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Forward, local_feedback, InputMode::LocalFeedback)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ForwardAdjoint, open_loop, InputMode::OpenLoop)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ForwardAdjoint, local_feedback, InputMode::LocalFeedback)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ForwardSensitivityP)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FiniteDifferenceP)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FiniteDifferenceFull)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_OneCgIteration)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
