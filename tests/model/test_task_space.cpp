// Task space: task Jacobian vs finite differences of task values, pseudoinverse and nullspace
// identities, damping near singularities, drift compensation, and the velocity field
// f = J# w_dot + alpha N u with df/dq and lambda^T df/dq against finite differences.
#include <gtest/gtest.h>

#include <random>

#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;

namespace {

constexpr double kH = 1e-6;

double relErr(const om::MatX& a, const om::MatX& b) { return (a - b).norm() / std::max(1.0, b.norm()); }

/// Comfort pose plus noise (inside the limits): a well-conditioned, non-trivial configuration.
om::VecX nearComfort(const om::Model& m, std::mt19937& rng, double amp) {
  std::uniform_real_distribution<double> u(-amp, amp);
  om::VecX q = m.qComfort();
  for (int j = 0; j < m.nq(); ++j) q[j] += u(rng);
  m.clampToLimits(q);
  return q;
}

om::VecX randn(int n, std::mt19937& rng) {
  std::normal_distribution<double> g;
  om::VecX v(n);
  for (int i = 0; i < n; ++i) v[i] = g(rng);
  return v;
}

struct Rig {
  explicit Rig(const char* name) : model(om::loadRobot(name)), tasks(model), data(model), td(model, tasks) {}
  om::Model model;
  om::TaskSpace tasks;
  om::Data data;
  om::TaskData td;
  void at(const om::VecX& q) {
    om::forwardKinematics(model, data, q);
    om::computeTaskKinematics(model, data, tasks, td);
  }
};

struct TaskRobots : ::testing::TestWithParam<const char*> {};

}  // namespace

TEST(TaskSpace, LolaLayout) {
  const om::Model m = om::loadRobot("lola");
  const om::TaskSpace ts(m);
  EXPECT_EQ(ts.rows(), 20);
  EXPECT_EQ(ts.nq(), 30);
  const std::pair<const char*, std::pair<int, int>> expected[] = {
      {"left_foot", {0, 6}}, {"right_foot", {6, 6}}, {"left_toe", {12, 1}},
      {"right_toe", {13, 1}}, {"com", {14, 3}},      {"torso", {17, 3}}};
  for (const auto& [name, r] : expected) {
    EXPECT_EQ(ts.range(name).start, r.first) << name;
    EXPECT_EQ(ts.range(name).size, r.second) << name;
  }
  EXPECT_THROW(ts.range("left_hand"), std::out_of_range);
  EXPECT_EQ(ts.findTask("torso"), 5);
  const om::TaskSpace p5(om::loadRobot("planar5"));
  EXPECT_EQ(p5.rows(), 2);
  EXPECT_EQ(p5.range("ee").size, 2);
}

TEST(TaskSpace, ConstructionErrors) {
  const om::Model m = om::loadRobot("planar5");
  om::TaskSpec a{"a", om::TaskSpec::Kind::FramePose, "nowhere", {true, true, true}};
  EXPECT_THROW(om::TaskSpace(m, {a}), std::runtime_error);
  om::TaskSpec b{"b", om::TaskSpec::Kind::CenterOfMass, "", {false, false, false}};
  EXPECT_THROW(om::TaskSpace(m, {b}), std::runtime_error);
  om::TaskSpec c{"c", om::TaskSpec::Kind::JointCoordinate, "joint3", {true, true, true}};
  EXPECT_THROW(om::TaskSpace(m, {c, c}), std::runtime_error);
  om::TaskSpec d{"d", om::TaskSpec::Kind::JointCoordinate, "joint9", {true, true, true}};
  EXPECT_THROW(om::TaskSpace(m, {d}), std::runtime_error);
  EXPECT_EQ(om::TaskSpace(m, {c}).rows(), 1);
}

TEST_P(TaskRobots, TaskJacobianMatchesFiniteDifferencesOfTaskValues) {
  Rig s(GetParam());
  Rig fd(GetParam());
  std::mt19937 rng(11);
  const int nq = s.model.nq(), m = s.tasks.rows();
  om::TaskValue vp, vm;
  om::VecX e(m);
  for (int trial = 0; trial < 4; ++trial) {
    const om::VecX q = nearComfort(s.model, rng, 0.3);
    s.at(q);
    om::MatX Jfd(m, nq);
    for (int k = 0; k < nq; ++k) {
      om::VecX qp = q, qm = q;
      qp[k] += kH;
      qm[k] -= kH;
      om::forwardKinematics(fd.model, fd.data, qp);
      om::taskValue(fd.model, fd.data, fd.tasks, vp);
      om::forwardKinematics(fd.model, fd.data, qm);
      om::taskValue(fd.model, fd.data, fd.tasks, vm);
      om::taskError(fd.tasks, vp, vm, e);
      Jfd.col(k) = e / (2 * kH);
    }
    EXPECT_LT(relErr(s.td.J, Jfd), 1e-6);
  }
}

TEST_P(TaskRobots, PseudoinverseAndNullspaceIdentities) {
  Rig s(GetParam());
  std::mt19937 rng(12);
  const int nq = s.model.nq(), m = s.tasks.rows();
  for (int trial = 0; trial < 5; ++trial) {
    s.at(nearComfort(s.model, rng, 0.3));
    const auto& info = s.td.info;
    ASSERT_TRUE(info.ok);
    EXPECT_EQ(info.lambda, 0.0);
    EXPECT_FALSE(info.damped);
    EXPECT_GT(info.min_pivot, 1e-4);
    EXPECT_LT((s.td.J * s.td.Jpinv - om::MatX::Identity(m, m)).norm(), 1e-9);
    EXPECT_LT((s.td.J * s.td.N).norm(), 1e-9);
    EXPECT_LT((s.td.N * s.td.N - s.td.N).norm(), 1e-9);
    EXPECT_LT((s.td.N - s.td.N.transpose()).norm(), 1e-9);
    // Moore-Penrose: equals the SVD-based pseudoinverse.
    const om::MatX ref = s.td.J.completeOrthogonalDecomposition().pseudoInverse();
    EXPECT_LT(relErr(s.td.Jpinv, ref), 1e-8);
    // N has rank nq - m.
    EXPECT_NEAR(s.td.N.trace(), nq - m, 1e-9);
  }
}

TEST(TaskSpace, DampingNearSingularity) {
  Rig s("planar5");
  // Stretched arm: the z row of the end-effector Jacobian vanishes -> singular.
  s.at(om::VecX::Zero(5));
  EXPECT_TRUE(s.td.info.ok);
  EXPECT_TRUE(s.td.info.damped);
  EXPECT_NEAR(s.td.info.lambda, om::DampingOptions{}.lambda_max, 1e-12);
  EXPECT_TRUE(s.td.Jpinv.allFinite());
  // Damped least squares: Jpinv = J^T (J J^T + lambda^2 I)^-1 exactly.
  const double l2 = s.td.info.lambda * s.td.info.lambda;
  const om::MatX ref = s.td.J.transpose() * (s.td.J * s.td.J.transpose() + l2 * om::MatX::Identity(2, 2)).inverse();
  EXPECT_LT(relErr(s.td.Jpinv, ref), 1e-9);
  // Moving away from the singularity the damping decreases continuously to 0.
  double prev = s.td.info.lambda;
  for (double a : {0.002, 0.005, 0.01, 0.02, 0.5}) {
    om::VecX q = om::VecX::Constant(5, a);
    s.at(q);
    EXPECT_LE(s.td.info.lambda, prev + 1e-15) << a;
    prev = s.td.info.lambda;
  }
  EXPECT_EQ(prev, 0.0);
  // Exact-eigenvalue option reports the smallest eigenvalue of J J^T.
  om::VecX q = om::VecX::Constant(5, 0.3);
  om::forwardKinematics(s.model, s.data, q);
  om::taskJacobian(s.model, s.data, s.tasks, s.td);
  om::DampingOptions exact;
  exact.exact_eigenvalue = true;
  om::pseudoinverse(s.td, exact);
  Eigen::SelfAdjointEigenSolver<om::MatX> es(s.td.J * s.td.J.transpose());
  EXPECT_NEAR(s.td.info.min_pivot, es.eigenvalues()[0], 1e-12);
  // The pivot is an upper bound of the smallest eigenvalue.
  om::pseudoinverse(s.td);
  EXPECT_GE(s.td.info.min_pivot, es.eigenvalues()[0] - 1e-12);
}

TEST_P(TaskRobots, DriftCompensationConverges) {
  Rig s(GetParam());
  std::mt19937 rng(13);
  const om::VecX q_goal = nearComfort(s.model, rng, 0.2);
  om::forwardKinematics(s.model, s.data, q_goal);
  om::TaskValue goal, now;
  om::taskValue(s.model, s.data, s.tasks, goal);
  om::VecX q = nearComfort(s.model, rng, 0.2);
  om::VecX e(s.tasks.rows());
  double err0 = -1.0;
  for (int it = 0; it < 30; ++it) {
    s.at(q);
    om::taskValue(s.model, s.data, s.tasks, now);
    om::taskError(s.tasks, goal, now, e);
    if (err0 < 0) err0 = e.norm();
    q += s.td.Jpinv * e;  // Newton step on the task error
  }
  EXPECT_GT(err0, 1e-2);
  EXPECT_LT(e.norm(), 1e-10);
}

TEST_P(TaskRobots, ProductDerivativesMatchFiniteDifferences) {
  Rig s(GetParam());
  Rig fd(GetParam());
  std::mt19937 rng(14);
  const int nq = s.model.nq(), m = s.tasks.rows();
  const om::VecX q = nearComfort(s.model, rng, 0.3);
  const om::VecX y = randn(nq, rng), z = randn(m, rng);
  s.at(q);
  om::MatX D(m, nq), DT(nq, nq), Dfd(m, nq), DTfd(nq, nq);
  om::taskJacobianProductDerivative(s.model, s.data, s.tasks, y, D, s.td);
  om::taskJacobianTransposedProductDerivative(s.model, s.data, s.tasks, z, DT, s.td);
  for (int k = 0; k < nq; ++k) {
    om::VecX qp = q, qm = q;
    qp[k] += kH;
    qm[k] -= kH;
    fd.at(qp);
    const om::MatX Jp = fd.td.J;
    fd.at(qm);
    const om::MatX Jm = fd.td.J;
    Dfd.col(k) = (Jp - Jm) * y / (2 * kH);
    DTfd.col(k) = (Jp - Jm).transpose() * z / (2 * kH);
  }
  EXPECT_LT(relErr(D, Dfd), 1e-6);
  EXPECT_LT(relErr(DT, DTfd), 1e-6);
}

TEST_P(TaskRobots, VelocityFieldDerivativeMatchesFiniteDifferences) {
  Rig s(GetParam());
  Rig fd(GetParam());
  std::mt19937 rng(15);
  const int nq = s.model.nq(), m = s.tasks.rows();
  for (int trial = 0; trial < 3; ++trial) {
    const om::VecX q = nearComfort(s.model, rng, 0.3);
    const om::VecX wdot = randn(m, rng), u = randn(nq, rng), lambda = randn(nq, rng);
    const double alpha = 0.7;
    s.at(q);
    ASSERT_EQ(s.td.info.lambda, 0.0);
    om::VecX f(nq), f2(nq), f3(nq), g(nq);
    om::MatX df(nq, nq);
    om::velocityFieldDerivative(s.model, s.data, s.tasks, s.td, wdot, u, alpha, f, df);
    om::velocityField(s.td, wdot, u, alpha, f2);
    const om::VecX fref = s.td.Jpinv * wdot + alpha * s.td.N * u;
    EXPECT_LT(relErr(f, fref), 1e-10);
    EXPECT_LT(relErr(f2, fref), 1e-10);
    om::MatX dffd(nq, nq);
    for (int k = 0; k < nq; ++k) {
      om::VecX qp = q, qm = q;
      qp[k] += kH;
      qm[k] -= kH;
      om::VecX fp(nq), fm(nq);
      fd.at(qp);
      om::velocityField(fd.td, wdot, u, alpha, fp);
      fd.at(qm);
      om::velocityField(fd.td, wdot, u, alpha, fm);
      dffd.col(k) = (fp - fm) / (2 * kH);
    }
    EXPECT_LT(relErr(df, dffd), 1e-6);
    om::velocityFieldAdjoint(s.model, s.data, s.tasks, s.td, wdot, u, alpha, lambda, f3, g);
    EXPECT_LT(relErr(f3, fref), 1e-10);
    EXPECT_LT(relErr(g, df.transpose() * lambda), 1e-10);
  }
}

INSTANTIATE_TEST_SUITE_P(Model, TaskRobots, ::testing::Values("lola", "planar5"));

TEST(TaskSpace, NoAllocationAfterSetup) {
  Rig s("lola");
  const int nq = s.model.nq(), m = s.tasks.rows();
  std::mt19937 rng(16);
  const om::VecX q = nearComfort(s.model, rng, 0.2);
  const om::VecX wdot = randn(m, rng), u = randn(nq, rng), lambda = randn(nq, rng);
  om::VecX f(nq), g(nq), e(m);
  om::MatX df(nq, nq), D(m, nq);
  om::TaskValue goal, now;
  om::forwardKinematics(s.model, s.data, q);
  om::taskValue(s.model, s.data, s.tasks, goal);
  om::taskValue(s.model, s.data, s.tasks, now);
  overstep::test::AllocationCounter counter;
  om::forwardKinematics(s.model, s.data, q);
  om::computeTaskKinematics(s.model, s.data, s.tasks, s.td);
  om::taskValue(s.model, s.data, s.tasks, now);
  om::taskError(s.tasks, goal, now, e);
  om::velocityField(s.td, wdot, u, 0.5, f);
  om::velocityFieldDerivative(s.model, s.data, s.tasks, s.td, wdot, u, 0.5, f, df);
  om::velocityFieldAdjoint(s.model, s.data, s.tasks, s.td, wdot, u, 0.5, lambda, f, g);
  om::taskJacobianProductDerivative(s.model, s.data, s.tasks, u, D, s.td);
  om::DampingOptions exact;
  exact.exact_eigenvalue = true;
  om::pseudoinverse(s.td, exact);
  EXPECT_EQ(counter.count(), 0u);
}
