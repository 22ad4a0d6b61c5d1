// Robot-model benchmarks (lola, nq = 30 incl. the 6 virtual base joints; planar5, nq = 5).
//   bench_model_kinematics --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"

namespace om = overstep::model;

namespace {

const om::Model& lola() {
  static const om::Model m = om::loadRobot("lola");
  return m;
}
const om::Model& planar5() {
  static const om::Model m = om::loadRobot("planar5");
  return m;
}

/// A few configurations near the comfort pose, cycled through so the branch predictor and the
/// caches see realistic, changing inputs.
std::vector<om::VecX> configs(const om::Model& m) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  std::vector<om::VecX> qs;
  for (int i = 0; i < 16; ++i) {
    om::VecX q = m.qComfort();
    for (int j = 0; j < m.nq(); ++j) q[j] += u(rng);
    m.clampToLimits(q);
    qs.push_back(q);
  }
  return qs;
}

void BM_ForwardKinematics(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  const auto qs = configs(m);
  std::size_t i = 0;
  for (auto _ : st) {
    om::forwardKinematics(m, d, qs[i++ & 15]);
    benchmark::DoNotOptimize(d.link_pose.back().p.data());
  }
}
BENCHMARK(BM_ForwardKinematics);

void BM_ForwardKinematicsAllLinkJacobians(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  const auto qs = configs(m);
  std::vector<om::Matrix6X> J(static_cast<std::size_t>(m.nlinks()), om::Matrix6X::Zero(6, m.nq()));
  std::size_t i = 0;
  for (auto _ : st) {
    om::forwardKinematics(m, d, qs[i++ & 15]);
    for (int l = 0; l < m.nlinks(); ++l) om::linkJacobian(m, d, l, J[static_cast<std::size_t>(l)]);
    benchmark::DoNotOptimize(J.back().data());
  }
}
BENCHMARK(BM_ForwardKinematicsAllLinkJacobians);

/// Pinocchio's definition of "FK + all Jacobians": forward kinematics plus the 6 x nq matrix of
/// world-frame joint twists (computeJointJacobians), from which every link Jacobian is a column
/// selection plus a shift.
void BM_ForwardKinematicsJointJacobians(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  const auto qs = configs(m);
  std::size_t i = 0;
  for (auto _ : st) {
    om::forwardKinematics(m, d, qs[i++ & 15]);
    om::computeJointJacobians(m, d);
    benchmark::DoNotOptimize(d.J.data());
  }
}
BENCHMARK(BM_ForwardKinematicsJointJacobians);

void BM_FrameJacobian(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  om::forwardKinematics(m, d, m.qComfort());
  om::MatX J(6, m.nq());
  const int f = m.frameId("l_sole");
  for (auto _ : st) {
    om::frameJacobian(m, d, f, J);
    benchmark::DoNotOptimize(J.data());
  }
}
BENCHMARK(BM_FrameJacobian);

void BM_ComJacobian(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  om::forwardKinematics(m, d, m.qComfort());
  om::MatX J(3, m.nq());
  for (auto _ : st) {
    om::comJacobian(m, d, J);
    benchmark::DoNotOptimize(J.data());
  }
}
BENCHMARK(BM_ComJacobian);

void BM_CentroidalMomentumMatrix(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  om::forwardKinematics(m, d, m.qComfort());
  om::MatX A(6, m.nq());
  for (auto _ : st) {
    om::centroidalMomentumMatrix(m, d, A);
    benchmark::DoNotOptimize(A.data());
  }
}
BENCHMARK(BM_CentroidalMomentumMatrix);

/// taskJacobian + pseudoinverse (Cholesky) + nullspace projector, after FK.
void taskKinematics(benchmark::State& st, const om::Model& m) {
  const om::TaskSpace ts(m);
  om::Data d(m);
  om::TaskData td(m, ts);
  const auto qs = configs(m);
  std::size_t i = 0;
  for (auto _ : st) {
    st.PauseTiming();
    om::forwardKinematics(m, d, qs[i++ & 15]);
    st.ResumeTiming();
    om::computeTaskKinematics(m, d, ts, td);
    benchmark::DoNotOptimize(td.N.data());
  }
}
void BM_TaskJacobianPinvNullspace_lola(benchmark::State& st) { taskKinematics(st, lola()); }
void BM_TaskJacobianPinvNullspace_planar5(benchmark::State& st) { taskKinematics(st, planar5()); }
BENCHMARK(BM_TaskJacobianPinvNullspace_lola);
BENCHMARK(BM_TaskJacobianPinvNullspace_planar5);

void BM_FkTaskKinematics_lola(benchmark::State& st) {
  const om::Model& m = lola();
  const om::TaskSpace ts(m);
  om::Data d(m);
  om::TaskData td(m, ts);
  const auto qs = configs(m);
  std::size_t i = 0;
  for (auto _ : st) {
    om::forwardKinematics(m, d, qs[i++ & 15]);
    om::computeTaskKinematics(m, d, ts, td);
    benchmark::DoNotOptimize(td.N.data());
  }
}
BENCHMARK(BM_FkTaskKinematics_lola);

void BM_VelocityFieldDerivative_lola(benchmark::State& st) {
  const om::Model& m = lola();
  const om::TaskSpace ts(m);
  om::Data d(m);
  om::TaskData td(m, ts);
  om::forwardKinematics(m, d, m.qComfort());
  om::computeTaskKinematics(m, d, ts, td);
  const om::VecX wdot = om::VecX::Constant(ts.rows(), 0.1), u = om::VecX::Constant(m.nq(), 0.05);
  om::VecX f(m.nq());
  om::MatX df(m.nq(), m.nq());
  for (auto _ : st) {
    om::velocityFieldDerivative(m, d, ts, td, wdot, u, 0.5, f, df);
    benchmark::DoNotOptimize(df.data());
  }
}
BENCHMARK(BM_VelocityFieldDerivative_lola);

void BM_VelocityFieldAdjoint_lola(benchmark::State& st) {
  const om::Model& m = lola();
  const om::TaskSpace ts(m);
  om::Data d(m);
  om::TaskData td(m, ts);
  om::forwardKinematics(m, d, m.qComfort());
  om::computeTaskKinematics(m, d, ts, td);
  const om::VecX wdot = om::VecX::Constant(ts.rows(), 0.1), u = om::VecX::Constant(m.nq(), 0.05);
  const om::VecX lambda = om::VecX::Constant(m.nq(), 0.3);
  om::VecX f(m.nq()), g(m.nq());
  for (auto _ : st) {
    om::velocityFieldAdjoint(m, d, ts, td, wdot, u, 0.5, lambda, f, g);
    benchmark::DoNotOptimize(g.data());
  }
}
BENCHMARK(BM_VelocityFieldAdjoint_lola);

void BM_Rnea_lola(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  const auto qs = configs(m);
  const om::VecX v = om::VecX::Constant(m.nq(), 0.4), a = om::VecX::Constant(m.nq(), -0.7);
  std::size_t i = 0;
  for (auto _ : st) {
    const om::VecX& tau = om::rnea(m, d, qs[i++ & 15], v, a);
    benchmark::DoNotOptimize(tau.data());
  }
}
BENCHMARK(BM_Rnea_lola);

void BM_ContactWrench_lola(benchmark::State& st) {
  const om::Model& m = lola();
  om::Data d(m);
  const auto qs = configs(m);
  const om::VecX v = om::VecX::Constant(m.nq(), 0.4), a = om::VecX::Constant(m.nq(), -0.7);
  std::size_t i = 0;
  for (auto _ : st) {
    const om::Wrench w = om::contactWrench(m, d, qs[i++ & 15], v, a);
    benchmark::DoNotOptimize(w.force.data());
  }
}
BENCHMARK(BM_ContactWrench_lola);

}  // namespace

BENCHMARK_MAIN();
