// Discretised problem, exact gradients and the anytime CG optimiser on a small analytic model
// (independent of any robot): f_i = sin(q_{i+1}) u_i + p0 cos(t + q_i) + 0.1 p1 q_i².
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>

#include "overstep/planning/optimizer.hpp"
#include "overstep/planning/shooting.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep::planning;

namespace {

class ToyModel final : public DifferentialModel {
 public:
  ToyModel() : DifferentialModel(3, 3, 2), names_{"position", "input", "velocity"} {}
  const std::vector<std::string>& termNames() const override { return names_; }
  void calc(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u, const CVecRef& p) override {
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3;
      d.f(i) = std::sin(q(j)) * u(i) + p(0) * std::cos(t + q(i)) + 0.1 * p(1) * q(i) * q(i);
    }
    d.u_applied = u;
    d.terms(0) = (q.array() - std::sin(t)).square().sum();
    d.terms(1) = 0.1 * u.squaredNorm();
    d.terms(2) = 0.05 * d.f.squaredNorm();
    d.cost = d.terms.sum();
  }
  void calcDiff(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u, const CVecRef& p) override {
    calc(d, t, q, u, p);
    d.Fq.setZero();
    d.Fu.setZero();
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3;
      d.Fq(i, j) = std::cos(q(j)) * u(i);
      d.Fq(i, i) = -p(0) * std::sin(t + q(i)) + 0.2 * p(1) * q(i);
      d.Fu(i, i) = std::sin(q(j));
      d.Fp(i, 0) = std::cos(t + q(i));
      d.Fp(i, 1) = 0.1 * q(i) * q(i);
    }
    // (products written in place: a product inside a sum needs a heap temporary)
    d.Lq = 2.0 * (q.array() - std::sin(t)).matrix();
    d.Lq.noalias() += 0.1 * d.Fq.transpose() * d.f;
    d.Lu = 0.2 * u;
    d.Lu.noalias() += 0.1 * d.Fu.transpose() * d.f;
    d.Lp.noalias() = 0.1 * d.Fp.transpose() * d.f;
  }

 private:
  std::vector<std::string> names_;
};

class ToyTerminal final : public TerminalCost {
 public:
  double calc(const CVecRef& q, const CVecRef& p, Eigen::VectorXd* gq, Eigen::VectorXd* gp) override {
    const Eigen::Vector3d target(0.3, -0.2, 0.1);
    if (gq) *gq = 2.0 * (q - target);
    if (gp) *gp = Eigen::Vector2d(2.0 * p(0), 0.0);
    return (q - target).squaredNorm() + p(0) * p(0);
  }
};

struct ToyProblem {
  ToyModel model;
  ToyTerminal terminal;
  ShootingProblem pb;
  ToyProblem(bool with_terminal = true) {
    pb.model = &model;
    pb.terminal = with_terminal ? &terminal : nullptr;
    pb.q0 = Eigen::Vector3d(0.2, -0.4, 0.7);
    pb.dt = 0.02;
    pb.nodes = 50;
  }
};

Eigen::MatrixXd randomInput(int nu, int N, unsigned seed) {
  std::srand(seed);
  return 0.5 * Eigen::MatrixXd::Random(nu, N);
}

double relErr(double a, double b) { return std::abs(a - b) / std::max({std::abs(a), std::abs(b), 1e-8}); }

}  // namespace

TEST(Shooting, RejectsInconsistentProblems) {
  ToyProblem t;
  ShootingProblem bad = t.pb;
  bad.q0 = Eigen::VectorXd::Zero(2);
  EXPECT_THROW(Shooting{bad}, std::invalid_argument);
  bad = t.pb;
  bad.dt = 0.0;
  EXPECT_THROW(Shooting{bad}, std::invalid_argument);
  bad = t.pb;
  bad.nodes = 0;
  EXPECT_THROW(Shooting{bad}, std::invalid_argument);
  bad = t.pb;
  bad.model = nullptr;
  EXPECT_THROW(Shooting{bad}, std::invalid_argument);
}

TEST(Shooting, AdjointGradientMatchesCentralDifferences) {
  ToyProblem t;
  Shooting sh(t.pb);
  Eigen::MatrixXd U = randomInput(3, t.pb.nodes, 3);
  Eigen::VectorXd p = Eigen::Vector2d(0.7, -0.3);
  Trajectory tr = sh.makeTrajectory(), tmp = sh.makeTrajectory();
  sh.rollout(U, p, tr);
  Eigen::MatrixXd gU;
  Eigen::VectorXd gp;
  sh.adjointGradient(tr, &gU, &gp);
  const double h = 1e-6;
  double worst = 0.0;
  for (int k = 0; k < t.pb.nodes; ++k) {
    for (int i = 0; i < 3; ++i) {
      Eigen::MatrixXd Up = U, Um = U;
      Up(i, k) += h;
      Um(i, k) -= h;
      const double fd = (sh.rollout(Up, p, tmp) - sh.rollout(Um, p, tmp)) / (2 * h);
      // absolute floor: entries are O(dt) so use the gradient's scale
      worst = std::max(worst, std::abs(fd - gU(i, k)) / std::max(gU.cwiseAbs().maxCoeff(), 1e-12));
    }
  }
  EXPECT_LT(worst, 1e-5);
  for (int i = 0; i < 2; ++i) {
    Eigen::VectorXd pp = p, pm = p;
    pp(i) += h;
    pm(i) -= h;
    const double fd = (sh.rollout(U, pp, tmp) - sh.rollout(U, pm, tmp)) / (2 * h);
    EXPECT_LT(relErr(fd, gp(i)), 1e-5) << "p" << i << " fd " << fd << " adjoint " << gp(i);
  }
}

TEST(Shooting, ThreeParameterGradientsAgree) {
  for (bool term : {false, true}) {
    ToyProblem t(term);
    Shooting sh(t.pb);
    Eigen::MatrixXd U = randomInput(3, t.pb.nodes, 5);
    Eigen::VectorXd p = Eigen::Vector2d(-0.4, 1.1);
    Trajectory tr = sh.makeTrajectory();
    sh.rollout(U, p, tr);
    Eigen::VectorXd ga, gs, gf;
    sh.adjointGradient(tr, nullptr, &ga);
    sh.sensitivityGradient(tr, gs);
    sh.finiteDifferenceGradient(U, p, 1e-6, gf);
    for (int i = 0; i < 2; ++i) {
      EXPECT_LT(relErr(ga(i), gs(i)), 1e-9) << i;
      EXPECT_LT(relErr(ga(i), gf(i)), 1e-5) << i;
    }
  }
}

// The malloc-level counter sees Eigen's own temporaries: a product nested in a sum
// (`a + B * x`) is evaluated into a heap vector. The gradients used to make three per node (and
// one for the terminal cost); they now add one term per statement.
TEST(Shooting, RolloutAndGradientDoNotAllocate) {
  ToyProblem t;
  Shooting sh(t.pb);
  Eigen::MatrixXd U = randomInput(3, t.pb.nodes, 7), gU(3, t.pb.nodes);
  Eigen::VectorXd p = Eigen::Vector2d(0.1, 0.2), gp(2);
  Trajectory tr = sh.makeTrajectory();
  sh.rollout(U, p, tr);
  overstep::test::AllocationCounter c;
  sh.rollout(U, p, tr);
  sh.adjointGradient(tr, &gU, &gp);
  sh.sensitivityGradient(tr, gp);
  EXPECT_EQ(c.count(), 0u);
}

TEST(Shooting, NonFiniteRolloutReportsInfinity) {
  ToyProblem t;
  Shooting sh(t.pb);
  Eigen::MatrixXd U = Eigen::MatrixXd::Constant(3, t.pb.nodes, std::nan(""));
  Trajectory tr = sh.makeTrajectory();
  EXPECT_TRUE(std::isinf(sh.rollout(U, Eigen::Vector2d(0, 0), tr)));
}

TEST(ConjugateGradient, DecreasesMonotonicallyAndConverges) {
  ToyProblem t;
  Shooting sh(t.pb);
  for (auto pg : {ParamGradient::Adjoint, ParamGradient::Sensitivity, ParamGradient::FiniteDifference}) {
    Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3, t.pb.nodes);
    Eigen::VectorXd p = Eigen::Vector2d(1.0, 1.0);
    CgOptions o;
    o.tol = 1e-9;
    o.max_iterations = 300;
    o.p_gradient = pg;
    Trajectory best = sh.makeTrajectory();
    const CgReport r = conjugateGradient(sh, U, p, o, best);
    ASSERT_GE(r.cost_history.size(), 3u);
    for (std::size_t i = 1; i < r.cost_history.size(); ++i) {
      EXPECT_LT(r.cost_history[i], r.cost_history[i - 1]) << "iteration " << i;
    }
    EXPECT_LT(r.cost_history.back(), 0.7 * r.cost_history.front());
    EXPECT_DOUBLE_EQ(best.J, r.cost_history.back());
    EXPECT_EQ(r.iterations + 1, static_cast<int>(r.cost_history.size()));
    EXPECT_GT(r.mean_rollout_seconds, 0.0);
    EXPECT_GT(r.mean_gradient_seconds, 0.0);
    // The returned solution is the one whose rollout is `best`.
    Trajectory chk = sh.makeTrajectory();
    EXPECT_DOUBLE_EQ(sh.rollout(U, p, chk), best.J);
    // Near-stationary: the gradient is far smaller than at the start.
    Eigen::MatrixXd gU;
    Eigen::VectorXd gp;
    sh.adjointGradient(best, &gU, &gp);
    EXPECT_LT(gp.norm(), 5e-2) << static_cast<int>(pg);
  }
}

TEST(ConjugateGradient, ProjectsParametersOntoBounds) {
  ToyProblem t;
  t.pb.bounds.lower = Eigen::Vector2d(0.5, 0.8);
  t.pb.bounds.upper = Eigen::Vector2d(2.0, 2.0);
  Shooting sh(t.pb);
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3, t.pb.nodes);
  Eigen::VectorXd p = Eigen::Vector2d(1.0, 1.0);
  CgOptions o;
  o.optimise_u = false;
  o.tol = 1e-10;
  Trajectory best = sh.makeTrajectory();
  conjugateGradient(sh, U, p, o, best);
  EXPECT_GE(p(0), 0.5);
  EXPECT_GE(p(1), 0.8);
  EXPECT_LE(p(0), 2.0);
  EXPECT_LE(p(1), 2.0);
  EXPECT_TRUE(U.isZero());  // not optimised
  // the unconstrained optimum of p0 is below 0.5 here, so the bound is active
  EXPECT_DOUBLE_EQ(p(0), 0.5);
}

namespace {
// A fake clock: every call advances 1 ms. Deterministic deadline tests, no timing thresholds.
std::atomic<long> g_ticks{0};
SteadyTime fakeClock() { return SteadyTime(std::chrono::milliseconds(++g_ticks)); }
}  // namespace

TEST(ConjugateGradient, HonoursTheDeadline) {
  ToyProblem t;
  Shooting sh(t.pb);
  // Unlimited iterations, deadline 25 fake milliseconds after the start.
  g_ticks = 0;
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3, t.pb.nodes);
  Eigen::VectorXd p = Eigen::Vector2d(1.0, 1.0);
  CgOptions o;
  o.tol = 0.0;
  o.max_iterations = 1000000;
  o.clock = &fakeClock;
  o.deadline = SteadyTime(std::chrono::milliseconds(25));
  Trajectory best = sh.makeTrajectory();
  const CgReport r = conjugateGradient(sh, U, p, o, best);
  EXPECT_EQ(r.reason, StopReason::Deadline);
  EXPECT_GT(r.iterations, 0);
  // every iteration started before the deadline; the optimiser stopped at the first clock reading
  // past it (a trial rollout or an iteration start), i.e. within one iteration of it
  for (const auto& ts : r.iteration_start) EXPECT_LT(ts, o.deadline);
  EXPECT_LE(r.finish, o.deadline + std::chrono::milliseconds(2));
  // best-so-far is returned: its cost is the last accepted one, lower than the start
  EXPECT_DOUBLE_EQ(best.J, r.cost_history.back());
  EXPECT_LT(best.J, r.cost_history.front());

  // A deadline already passed: no iteration, the initial solution comes back unchanged.
  g_ticks = 100;
  Eigen::MatrixXd U0 = Eigen::MatrixXd::Zero(3, t.pb.nodes);
  Eigen::VectorXd p0 = Eigen::Vector2d(1.0, 1.0);
  const CgReport r0 = conjugateGradient(sh, U0, p0, o, best);
  EXPECT_EQ(r0.reason, StopReason::Deadline);
  EXPECT_EQ(r0.iterations, 0);
  EXPECT_TRUE(U0.isZero());
  EXPECT_EQ(p0, Eigen::Vector2d(1.0, 1.0));
}

TEST(ConjugateGradient, HonoursTheIterationCap) {
  ToyProblem t;
  Shooting sh(t.pb);
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3, t.pb.nodes);
  Eigen::VectorXd p = Eigen::Vector2d(1.0, 1.0);
  CgOptions o;
  o.tol = 0.0;
  o.max_iterations = 4;
  Trajectory best = sh.makeTrajectory();
  const CgReport r = conjugateGradient(sh, U, p, o, best);
  EXPECT_EQ(r.reason, StopReason::IterationCap);
  EXPECT_EQ(r.iterations, 4);
  EXPECT_EQ(r.cost_history.size(), 5u);
}
