// Cost terms (paper eqs. 6, 28, 34–36): values, analytic gradients and Hessian products against
// central finite differences, the CostSet's per-term bookkeeping, configuration parsing.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>

#include "overstep/control/costs.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep::control;

namespace {

constexpr int kN = 5;

/// Analytic distances d_k(q) = ‖A_k q − c_k‖ − r_k (a point moving linearly with q vs a sphere).
class AnalyticDistances final : public DistanceSet {
 public:
  AnalyticDistances() {
    std::srand(11);
    for (int k = 0; k < 3; ++k) {
      A_.push_back(Eigen::MatrixXd::Random(3, kN));
      c_.push_back(Eigen::Vector3d::Random());
      r_.push_back(0.2 + 0.1 * k);
    }
  }
  int nq() const noexcept override { return kN; }
  int capacity() const noexcept override { return 3; }
  int evaluate(const CVecRef& q, double, VecRef d, MatRef grad) override {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d x = A_[k] * q - c_[k];
      const double nx = x.norm();
      d(k) = nx - r_[k];
      grad.row(k).noalias() = (x / nx).transpose() * A_[k];  // noalias: no temporary (heap) for the product
    }
    return 3;
  }
  std::unique_ptr<DistanceSet> clone() const override { return std::make_unique<AnalyticDistances>(*this); }

 private:
  std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> A_;  // 3 fixed rows: A q is a stack temporary
  std::vector<Eigen::Vector3d> c_;
  std::vector<double> r_;
};

Eigen::VectorXd lower() { return Eigen::VectorXd::Constant(kN, -1.0); }
Eigen::VectorXd upper() { return Eigen::VectorXd::Constant(kN, 1.5); }

/// Checks gradient() against central differences of value() in q and q̇, and hessianTimes()
/// against central differences of gradient().
void checkTerm(CostTerm& term, const Eigen::VectorXd& q, const Eigen::VectorXd& qd) {
  Eigen::VectorXd gq(kN), gqd(kN);
  const double v = term.gradient(q, qd, gq, gqd);
  EXPECT_NEAR(v, term.value(q, qd), 1e-12 * std::max(1.0, std::abs(v)));
  const double h = 1e-6;
  const double scale = std::max({gq.cwiseAbs().maxCoeff(), gqd.cwiseAbs().maxCoeff(), 1e-3});
  for (int j = 0; j < kN; ++j) {
    Eigen::VectorXd a = q, b = q;
    a(j) += h;
    b(j) -= h;
    EXPECT_NEAR((term.value(a, qd) - term.value(b, qd)) / (2 * h), gq(j), 1e-6 * scale)
        << term.name() << " dq " << j;
    a = qd;
    b = qd;
    a(j) += h;
    b(j) -= h;
    EXPECT_NEAR((term.value(q, a) - term.value(q, b)) / (2 * h), gqd(j), 1e-6 * scale)
        << term.name() << " dqdot " << j;
  }
  Eigen::VectorXd v_dir = Eigen::VectorXd::Random(kN), hv(kN), g1(kN), g2(kN), tmp(kN);
  term.hessianTimes(q, qd, v_dir, hv);
  const double hh = 1e-5;
  term.gradient(q + hh * v_dir, qd, g1, tmp);
  term.gradient(q - hh * v_dir, qd, g2, tmp);
  const Eigen::VectorXd fd = (g1 - g2) / (2 * hh);
  EXPECT_LT((fd - hv).norm(), 1e-5 * std::max(1.0, fd.norm())) << term.name() << " hessian";
}

}  // namespace

TEST(ActivationPenalty, IsC1AtTheActivationDistanceAndOneAtContact) {
  const double a = 0.05;
  EXPECT_DOUBLE_EQ(ActivationPenalty::value(a, a), 0.0);
  EXPECT_DOUBLE_EQ(ActivationPenalty::derivative(a, a), 0.0);
  EXPECT_DOUBLE_EQ(ActivationPenalty::value(a + 1e-3, a), 0.0);
  EXPECT_NEAR(ActivationPenalty::value(a - 1e-9, a), 0.0, 1e-12);
  EXPECT_NEAR(ActivationPenalty::derivative(a - 1e-9, a), 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(ActivationPenalty::value(0.0, a), 1.0);
  EXPECT_GT(ActivationPenalty::value(-0.01, a), 1.0);  // keeps growing into penetration
  EXPECT_LT(ActivationPenalty::derivative(-0.01, a), ActivationPenalty::derivative(0.0, a));
}

TEST(SmoothActivationPenalty, IsC2AtTheZoneEdgeOneAtTheLimitAndMatchesFiniteDifferences) {
  const double a = 0.16;  // a shoulder roll's zone: 0.1 of its 1.6 rad range
  using P = SmoothActivationPenalty;
  // C² at the edge: value, slope and curvature all vanish from both sides.
  EXPECT_DOUBLE_EQ(P::value(a, a), 0.0);
  EXPECT_DOUBLE_EQ(P::derivative(a, a), 0.0);
  EXPECT_DOUBLE_EQ(P::second(a, a), 0.0);
  EXPECT_NEAR(P::second(a - 1e-9, a), 0.0, 1e-5);
  EXPECT_DOUBLE_EQ(P::value(a + 1e-3, a), 0.0);
  EXPECT_DOUBLE_EQ(P::value(0.0, a), 1.0);  // at the limit, as ActivationPenalty
  EXPECT_GT(P::value(-0.01, a), 1.0);       // keeps growing beyond it
  EXPECT_LT(P::derivative(-0.01, a), P::derivative(0.0, a));
  // The quadratic penalty's curvature jumps at the edge: what stepped the joint's acceleration.
  EXPECT_NEAR(ActivationPenalty::second(a - 1e-9, a), 2.0 / (a * a), 1e-9);
  // derivative and second derivative against central differences, inside, beyond and around
  for (const double x : {-0.05, 0.0, 0.02, 0.08, 0.15, 0.159, 0.161, 0.3}) {
    const double h = 1e-6;
    EXPECT_NEAR((P::value(x + h, a) - P::value(x - h, a)) / (2 * h), P::derivative(x, a), 1e-6) << x;
    EXPECT_NEAR((P::derivative(x + h, a) - P::derivative(x - h, a)) / (2 * h), P::second(x, a), 1e-4) << x;
  }
  // The curvature is continuous across the edge: one 1 kHz cycle of a joint entering the zone at
  // 2.45 rad/s changes it by at most 6·2.45e-3/a³ ≈ 3.6 /rad² (the quadratic one: 2/a² ≈ 78 at once).
  const double step = 2.45e-3;
  EXPECT_LT(std::abs(P::second(a - step, a) - P::second(a, a)), 6.0 * step / (a * a * a) + 1e-9);
}

TEST(CostTerms, GradientsAndHessiansMatchFiniteDifferences) {
  std::srand(3);
  JointLimitCost jl(lower(), upper(), 0.2, 2.0);
  ComfortCost cmf(Eigen::VectorXd::Constant(kN, 0.4), Eigen::VectorXd::LinSpaced(kN, 0.5, 2.0), 1.0);
  VelocityCost vel(Eigen::VectorXd::LinSpaced(kN, 1.0, 3.0), 0.1);
  CollisionCost coll("obstacle_collision", std::make_unique<AnalyticDistances>(), 3.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    // joint values spread over and beyond the activation zones and limits
    const Eigen::VectorXd q = 1.6 * Eigen::VectorXd::Random(kN) + Eigen::VectorXd::Constant(kN, 0.25);
    const Eigen::VectorXd qd = Eigen::VectorXd::Random(kN);
    checkTerm(jl, q, qd);
    checkTerm(cmf, q, qd);
    checkTerm(vel, q, qd);
    checkTerm(coll, q, qd);
  }
  // at least some collision pairs were active
  EXPECT_LT(coll.lastMinDistance(), 3.0);
}

TEST(CostTerms, JointLimitsAreZeroInsideTheMarginAndGrowOutside) {
  JointLimitCost jl(lower(), upper(), 0.1, 1.0);  // margin 0.25
  Eigen::VectorXd q = Eigen::VectorXd::Constant(kN, 0.25), qd = Eigen::VectorXd::Zero(kN);
  EXPECT_EQ(jl.value(q, qd), 0.0);
  q(0) = 1.5;  // at the upper limit: φ(0) = 1
  EXPECT_DOUBLE_EQ(jl.value(q, qd), 1.0);
  q(0) = 1.6;
  EXPECT_GT(jl.value(q, qd), 1.0);
  EXPECT_THROW(JointLimitCost(upper(), lower(), 0.1, 1.0), std::invalid_argument);
  EXPECT_THROW(JointLimitCost(lower(), upper(), 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(JointLimitCost(lower(), upper(), 0.1, -1.0), std::invalid_argument);
}

TEST(CostSet, SumsWeightedTermsAndSeparatesPositionTerms) {
  CostSet set(kN);
  set.add(std::make_unique<JointLimitCost>(lower(), upper(), 0.2, 2.0));
  set.add(std::make_unique<ComfortCost>(Eigen::VectorXd::Constant(kN, 0.4), Eigen::VectorXd::Ones(kN), 0.5));
  set.add(std::make_unique<VelocityCost>(Eigen::VectorXd::Ones(kN), 0.1));
  set.add(std::make_unique<CollisionCost>("self_collision", std::make_unique<AnalyticDistances>(), 3.0, 4.0));
  EXPECT_THROW(set.add(std::make_unique<VelocityCost>(Eigen::VectorXd::Ones(kN), 0.1)), std::invalid_argument);
  EXPECT_THROW(set.add(std::make_unique<VelocityCost>(Eigen::VectorXd::Ones(3), 0.1)), std::invalid_argument);
  EXPECT_THROW(set.add(nullptr), std::invalid_argument);
  ASSERT_EQ(set.size(), 4);
  EXPECT_EQ(set.find("velocity"), 2);
  EXPECT_EQ(set.find("nope"), -1);
  EXPECT_TRUE(set.usesVelocity());

  std::srand(5);
  const Eigen::VectorXd q = Eigen::VectorXd::Random(kN) * 1.2, qd = Eigen::VectorXd::Random(kN);
  Eigen::VectorXd terms(4), terms2(4), gq(kN), gqd(kN), gpos(kN);
  const double total = set.value(q, qd, terms);
  EXPECT_NEAR(total, terms.sum(), 1e-12);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(terms(i), set.term(i).weight() * set.term(i).value(q, qd), 1e-12);
  }
  EXPECT_NEAR(set.gradient(q, qd, gq, gqd, terms2), total, 1e-12);
  EXPECT_TRUE(terms2.isApprox(terms));
  // position gradient: everything but the velocity term; equal to gq since velocity's dq = 0
  const double lpos = set.positionGradient(q, gpos);
  EXPECT_NEAR(lpos, total - terms(2), 1e-12);
  EXPECT_TRUE(gpos.isApprox(gq, 1e-12));
  EXPECT_TRUE(gqd.isApprox(2.0 * 0.1 * qd, 1e-12));
  // The split evaluation (position terms with the local input's gradient, then the velocity terms)
  // gives what value() and gradient() give, each term evaluated once.
  Eigen::VectorXd split = Eigen::VectorXd::Constant(4, -1.0), gvel(kN), gvqd(kN), gpos2(kN);
  const double lpos2 = set.positionGradient(q, gpos2, split);
  EXPECT_EQ(split(2), -1.0);  // the velocity term's entry is left alone
  const double lvel = set.velocityValue(q, qd, split);
  EXPECT_NEAR(lpos2 + lvel, total, 1e-12);
  EXPECT_TRUE(split.isApprox(terms, 1e-14));
  EXPECT_TRUE(gpos2.isApprox(gpos, 1e-14));
  split.setConstant(-1.0);
  EXPECT_NEAR(set.velocityGradient(q, qd, gvel, gvqd, split), terms(2), 1e-12);
  EXPECT_EQ(split(0), -1.0);
  EXPECT_TRUE((gvel + gpos2).isApprox(gq, 1e-12));
  EXPECT_TRUE(gvqd.isApprox(gqd, 1e-12));

  // Hessian of the position terms against FD of positionGradient
  Eigen::VectorXd v = Eigen::VectorXd::Random(kN), hv(kN), g1(kN), g2(kN);
  set.positionHessianTimes(q, v, hv);
  set.positionGradient(q + 1e-5 * v, g1);
  set.positionGradient(q - 1e-5 * v, g2);
  EXPECT_LT(((g1 - g2) / 2e-5 - hv).norm(), 1e-5 * std::max(1.0, hv.norm()));

  // a copy is deep and evaluates identically
  CostSet copy(set);
  Eigen::VectorXd t3(4);
  EXPECT_DOUBLE_EQ(copy.value(q, qd, t3), total);

  // no allocation after setup
  overstep::test::AllocationCounter counter;
  set.value(q, qd, terms);
  set.gradient(q, qd, gq, gqd, terms);
  set.positionGradient(q, gpos);
  set.positionGradient(q, gpos, terms);
  set.velocityValue(q, qd, terms);
  set.velocityGradient(q, qd, gq, gqd, terms);
  set.positionHessianTimes(q, v, hv);
  EXPECT_EQ(counter.count(), 0u);
}

TEST(CostConfig, ParsesDefaultsAndValues) {
  const CostConfig d = parseCostConfig(YAML::Load("{}"), "x.yaml");
  EXPECT_DOUBLE_EQ(d.comfort, CostConfig{}.comfort);
  const CostConfig c = parseCostConfig(
      YAML::Load("velocity: 0.5\nobstacle_activation_distance: 0.2\ncomfort_pose: [0, 1, 2, 3, 4]\n"), "x.yaml");
  EXPECT_DOUBLE_EQ(c.velocity, 0.5);
  EXPECT_DOUBLE_EQ(c.obstacle_activation_distance, 0.2);
  ASSERT_EQ(c.comfort_pose.size(), 5u);
  CostSet set(kN);
  addBasicCosts(set, c, lower(), upper(), Eigen::VectorXd::Zero(kN));
  EXPECT_EQ(set.size(), 3);
  EXPECT_DOUBLE_EQ(static_cast<const ComfortCost&>(set.term(set.find("comfort"))).comfortPose()(4), 4.0);
  CostConfig z = c;
  z.velocity = 0.0;  // weight 0 drops the term
  CostSet set2(kN);
  addBasicCosts(set2, z, lower(), upper(), Eigen::VectorXd::Zero(kN));
  EXPECT_EQ(set2.find("velocity"), -1);
  CostConfig bad = c;
  bad.comfort_pose = {1.0, 2.0};
  CostSet set3(kN);
  EXPECT_THROW(addBasicCosts(set3, bad, lower(), upper(), Eigen::VectorXd::Zero(kN)), std::invalid_argument);
}

TEST(CostConfig, ErrorsNameFileLineColumnAndKey) {
  auto message = [](const std::string& text) {
    try {
      parseCostConfig(YAML::Load(text), "costs.yaml");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string unknown = message("velocity: 0.1\nvelocty_joint_weights: [1]\n");
  EXPECT_NE(unknown.find("costs.yaml:2:1"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("velocity_joint_weights"), std::string::npos) << unknown;
  const std::string type = message("comfort: heavy\n");
  EXPECT_NE(type.find("costs.yaml:1:10: comfort: expected a number"), std::string::npos) << type;
  const std::string range = message("self_activation_distance: -1\n");
  EXPECT_NE(range.find("out of range"), std::string::npos) << range;
  const std::string list = message("comfort_pose: 3\n");
  EXPECT_NE(list.find("expected a list"), std::string::npos) << list;
}
