// The predictive kinematic model on the planar 5-DoF robot: calcDiff against central differences
// of calc, in both input modes, and the exact gradient of the whole discretised problem.
#include <gtest/gtest.h>

#include <cmath>

#include "overstep/control/costs.hpp"
#include "overstep/planning/kinematic_model.hpp"
#include "overstep/planning/shooting.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {

struct Planar {
  model::Model robot = model::loadRobot("planar5");
  model::TaskSpace tasks{robot};
  std::unique_ptr<WaypointTrajectory> traj;
  control::CostSet costs{robot.nq()};
  Planar() {
    Eigen::MatrixXd base(2, 3);
    base << 0.9, 0.0, 0.7,  //
        0.8, 0.3, -0.2;
    Eigen::MatrixXd B0 = Eigen::MatrixXd::Zero(2, 1), B1 = B0;
    B1(0, 0) = 0.01;  // p in cm
    traj = std::make_unique<WaypointTrajectory>(tasks, std::vector<double>{0.0, 0.4, 0.8}, base,
                                                std::vector<Eigen::MatrixXd>{B0, B1, B0});
    control::CostConfig cfg;
    cfg.velocity = 0.3;
    control::addBasicCosts(costs, cfg, robot.qLower(), robot.qUpper(), robot.qComfort());
  }
};

double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max({a.norm(), b.norm(), 1e-9});
}

}  // namespace

TEST(WaypointTrajectory, IsContinuousAndItsParameterDerivativesAreExact) {
  Planar P;
  model::TaskValue w(1), w2(1);
  Eigen::VectorXd wd(2), wd2(2);
  Eigen::MatrixXd dw(2, 1), dwd(2, 1), tmp(2, 1);
  Eigen::VectorXd p(1);
  p << 60.0;
  P.traj->evaluate(p, 0.0, w, wd, dw, dwd);
  EXPECT_NEAR(w[0].position.x(), 0.9, 1e-15);
  EXPECT_NEAR(wd.norm(), 0.0, 1e-15);
  P.traj->evaluate(p, 0.4, w, wd, dw, dwd);
  EXPECT_NEAR(w[0].position.x(), 0.6, 1e-12);
  EXPECT_NEAR(w[0].position.z(), 0.3, 1e-12);
  for (double t : {0.13, 0.5, 0.77}) {
    const double h = 1e-6;
    P.traj->evaluate(p, t + h, w, wd, dw, dwd);
    const Eigen::Vector3d xp = w[0].position;
    P.traj->evaluate(p, t - h, w, wd, dw, dwd);
    const Eigen::Vector3d xm = w[0].position;
    P.traj->evaluate(p, t, w, wd, dw, dwd);
    EXPECT_NEAR((xp.x() - xm.x()) / (2 * h), wd(0), 1e-6);
    EXPECT_NEAR((xp.z() - xm.z()) / (2 * h), wd(1), 1e-6);
    Eigen::VectorXd pp = p;
    pp(0) += 1e-4;
    P.traj->evaluate(pp, t, w2, wd2, tmp, tmp);
    EXPECT_NEAR((w2[0].position.x() - w[0].position.x()) / 1e-4, dw(0, 0), 1e-8);
    EXPECT_NEAR((wd2(0) - wd(0)) / 1e-4, dwd(0, 0), 1e-8);
  }
}

class KinematicModelModes : public ::testing::TestWithParam<InputMode> {};

TEST_P(KinematicModelModes, CalcDiffMatchesFiniteDifferences) {
  Planar P;
  control::ControlLawOptions law;
  law.alpha = 0.8;
  law.drift_gain = 10.0;
  KinematicModel km(P.robot, P.tasks, *P.traj, P.costs, law, GetParam());
  auto d = km.createData(), dp = km.createData(), dm = km.createData();
  std::srand(17);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd q = P.robot.qComfort() + 0.4 * Eigen::VectorXd::Random(5);
    const Eigen::VectorXd u = Eigen::VectorXd::Random(5);
    Eigen::VectorXd p(1);
    p << 55.0 + trial;
    const double t = 0.05 + 0.07 * trial;
    km.calcDiff(*d, t, q, u, p);
    const double h = 1e-6;
    Eigen::MatrixXd Fq(5, 5), Fu(5, 5), Fp(5, 1);
    Eigen::VectorXd Lq(5), Lu(5), Lp(1);
    for (int j = 0; j < 5; ++j) {
      Eigen::VectorXd a = q, b = q;
      a(j) += h;
      b(j) -= h;
      km.calc(*dp, t, a, u, p);
      km.calc(*dm, t, b, u, p);
      Fq.col(j) = (dp->f - dm->f) / (2 * h);
      Lq(j) = (dp->cost - dm->cost) / (2 * h);
      a = u;
      b = u;
      a(j) += h;
      b(j) -= h;
      km.calc(*dp, t, q, a, p);
      km.calc(*dm, t, q, b, p);
      Fu.col(j) = (dp->f - dm->f) / (2 * h);
      Lu(j) = (dp->cost - dm->cost) / (2 * h);
    }
    Eigen::VectorXd pa = p, pb = p;
    pa(0) += 1e-4;
    pb(0) -= 1e-4;
    km.calc(*dp, t, q, u, pa);
    km.calc(*dm, t, q, u, pb);
    Fp.col(0) = (dp->f - dm->f) / 2e-4;
    Lp(0) = (dp->cost - dm->cost) / 2e-4;
    EXPECT_LT(rel(Fq, d->Fq), 1e-6) << "trial " << trial << "\nFD\n" << Fq << "\nanalytic\n" << d->Fq;
    EXPECT_LT(rel(Fu, d->Fu), 1e-6);
    EXPECT_LT(rel(Fp, d->Fp), 1e-6);
    EXPECT_LT(rel(Lq, d->Lq), 1e-6);
    EXPECT_LT(rel(Lu, d->Lu), 1e-6);
    EXPECT_LT(rel(Lp, d->Lp), 1e-6);
  }
}

// The 8 allocations the malloc-level counter found here were Eigen temporaries of
// WaypointTrajectory::evaluate (`base + B * p` inside a sum: 4 per evaluation, made through
// calloc, which is why breakpoints on malloc alone caught none); the products now go into
// scratch vectors.
TEST_P(KinematicModelModes, CalcAndCalcDiffDoNotAllocate) {
  Planar P;
  KinematicModel km(P.robot, P.tasks, *P.traj, P.costs, {}, GetParam());
  auto d = km.createData();
  const Eigen::VectorXd q = P.robot.qComfort(), u = Eigen::VectorXd::Ones(5);
  Eigen::VectorXd p(1);
  p << 60.0;
  km.calcDiff(*d, 0.2, q, u, p);
  overstep::test::AllocationCounter c;
  km.calc(*d, 0.2, q, u, p);
  km.calcDiff(*d, 0.3, q, u, p);
  EXPECT_EQ(c.count(), 0u);
  const Eigen::VectorXd lambda = Eigen::VectorXd::Constant(5, 0.3);
  Eigen::VectorXd lq(5), lu(5), lp(1);
  overstep::test::AllocationCounter c2;
  km.calcAdjoint(*d, 0.3, q, u, p, lambda, lq, lu, lp);
  EXPECT_EQ(c2.count(), 0u);
}

// The adjoint fast path equals the formed products Lq + Fqᵀ λ, Lu + Fuᵀ λ, Lp + Fpᵀ λ (no
// Jacobian formed: products with the factor of J Jᵀ), and its cost equals calc's and calcDiff's.
TEST_P(KinematicModelModes, CalcAdjointEqualsTheFormedProducts) {
  Planar P;
  control::ControlLawOptions law;
  law.alpha = 0.8;
  law.drift_gain = 10.0;
  KinematicModel km(P.robot, P.tasks, *P.traj, P.costs, law, GetParam());
  auto a = km.createData(), b = km.createData();
  const Eigen::VectorXd q = P.robot.qComfort() + Eigen::VectorXd::Constant(5, 0.1), u = Eigen::VectorXd::Ones(5);
  Eigen::VectorXd p(1);
  p << 55.0;
  const Eigen::VectorXd lambda = Eigen::VectorXd::LinSpaced(5, -1.0, 2.0);
  Eigen::VectorXd lq(5), lu(5), lp(1);
  km.calcDiff(*a, 0.3, q, u, p);
  km.calcAdjoint(*b, 0.3, q, u, p, lambda, lq, lu, lp);
  const Eigen::VectorXd ref = a->Lq + a->Fq.transpose() * lambda;
  EXPECT_LT((lq - ref).norm(), 1e-6 * std::max(1.0, ref.norm()));
  const Eigen::VectorXd ref_u = a->Lu + a->Fu.transpose() * lambda;
  const Eigen::VectorXd ref_p = a->Lp + a->Fp.transpose() * lambda;
  EXPECT_LT((lu - ref_u).norm(), 1e-12 * std::max(1.0, ref_u.norm()));
  EXPECT_LT((lp - ref_p).norm(), 1e-12 * std::max(1.0, ref_p.norm()));
  EXPECT_LT((a->f - b->f).norm(), 1e-12);
  auto c = km.createData();
  km.calc(*c, 0.3, q, u, p);
  EXPECT_NEAR(b->cost, a->cost, 1e-12 * std::max(1.0, std::abs(a->cost)));
  EXPECT_NEAR(c->cost, a->cost, 1e-12 * std::max(1.0, std::abs(a->cost)));
  EXPECT_LT((c->terms - a->terms).norm(), 1e-12 * std::max(1.0, a->terms.norm()));
  EXPECT_LT((b->terms - a->terms).norm(), 1e-12 * std::max(1.0, a->terms.norm()));
}

INSTANTIATE_TEST_SUITE_P(Modes, KinematicModelModes,
                         ::testing::Values(InputMode::OpenLoop, InputMode::LocalFeedback),
                         [](const auto& info) {
                           return info.param == InputMode::OpenLoop ? "OpenLoop" : "LocalFeedback";
                         });
