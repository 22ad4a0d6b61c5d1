// Walking-pattern generation: timing, smooth touch-down, swing height from dz_step, CoM height
// from H_cog, analytic velocities and accelerations against finite differences, the three-mass
// model's ZMP on the CoP reference inside the support polygon, no allocation when evaluated,
// and the swing foot's SSVs clear a stepped-over obstacle.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "gait_fixture.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep;
using namespace overstep::planning;
using gait_test::lola;
using gait_test::lolaConfig;

namespace {

struct Planned {
  FootstepPlan plan;
  WalkingPattern pattern;
};

Planned planScene(const std::string& name, double gx = std::numeric_limits<double>::quiet_NaN()) {
  auto sc = gait_test::scene(name);
  auto planner = gait_test::plannerFor(sc);
  auto req = gait_test::requestFor(sc);
  if (std::isfinite(gx)) req.goal = FootstepGoal::pose(gx, 0.0, 0.0);
  Planned p;
  p.plan = planner.plan(req);
  WalkingPatternGenerator gen(lolaConfig());
  PatternRequest pr;
  pr.start = p.plan.start;
  pr.steps = p.plan.steps;
  p.pattern = gen.generate(pr);
  return p;
}

const Planned& flat() {
  static const Planned p = planScene("flat_floor", 2.0);
  return p;
}

}  // namespace

TEST(Pattern, TimingAndTouchdown) {
  const auto& P = flat().pattern;
  const auto& plan = flat().plan;
  ASSERT_EQ(plan.status, PlanStatus::Success);
  ASSERT_GE(plan.steps.size(), 4u);
  double T = lolaConfig().timing.initial_shift + lolaConfig().timing.final_settle;
  for (const auto& s : plan.steps) T += s.t_step;
  EXPECT_NEAR(P.duration(), T, 1e-9);
  ASSERT_EQ(P.timing().size(), plan.steps.size());
  PatternSample s;
  for (std::size_t k = 0; k < plan.steps.size(); ++k) {
    const auto& tm = P.timing()[k];
    const auto& st = plan.steps[k];
    EXPECT_NEAR(tm.t_end - tm.t_begin, st.t_step, 1e-12);
    EXPECT_NEAR(tm.t_liftoff - tm.t_begin, lolaConfig().timing.double_support * st.t_step, 1e-12);
    P.evaluate(tm.t_end, s);
    const FootState& f = st.target.foot == Foot::Left ? s.left : s.right;
    EXPECT_TRUE(f.position.isApprox(st.target.position, 1e-9)) << k;
    // Smooth to acceleration level at lift-off and touch-down.
    for (double t : {tm.t_liftoff + 1e-4, tm.t_end - 1e-4}) {
      P.evaluate(t, s);
      const FootState& g = st.target.foot == Foot::Left ? s.left : s.right;
      EXPECT_LT(g.velocity.norm(), 1e-3) << k;
      EXPECT_LT(g.acceleration.norm(), 0.5) << k;
    }
    // Mid swing: the swing height follows dz_step. Measured at the toe joint axis, which the
    // toe rotation (heel lifted at lift-off, pitched back during the swing) does not raise.
    const Eigen::Vector3d axis(lolaConfig().foot.toe_joint, 0.0, lolaConfig().foot.toe_joint_height);
    double apex = -1.0;
    for (double t = tm.t_liftoff; t <= tm.t_end; t += 0.005) {
      P.evaluate(t, s);
      const FootState& g = st.target.foot == Foot::Left ? s.left : s.right;
      apex = std::max(apex, (g.position + g.rotation * axis).z() - axis.z());
    }
    EXPECT_NEAR(apex, st.dz_step, 0.15 * st.dz_step) << k;
    EXPECT_GE(apex, 0.99 * st.dz_step) << k;
  }
  // CoM height from H_cog.
  P.evaluate(P.duration(), s);
  EXPECT_NEAR(s.com.z(), plan.steps.back().h_cog, 1e-9);
  EXPECT_NEAR(s.com.head<2>().x(), 0.5 * (s.left.position.x() + s.right.position.x()), 0.03);
}

TEST(Pattern, DerivativesMatchFiniteDifferences) {
  const auto& P = flat().pattern;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0.01, P.duration() - 0.01);
  PatternSample a, b, c;
  const double h = 1e-6;
  for (int i = 0; i < 200; ++i) {
    const double t = U(rng);
    P.evaluate(t, a);
    P.evaluate(t - h, b);
    P.evaluate(t + h, c);
    for (int f = 0; f < 2; ++f) {
      const FootState& fa = f ? a.right : a.left;
      const FootState& fb = f ? b.right : b.left;
      const FootState& fc = f ? c.right : c.left;
      const Eigen::Vector3d dv = (fc.position - fb.position) / (2 * h);
      EXPECT_LT((dv - fa.velocity).norm(), 1e-6 + 1e-5 * fa.velocity.norm()) << "t=" << t;
      const Eigen::Vector3d da = (fc.velocity - fb.velocity) / (2 * h);
      EXPECT_LT((da - fa.acceleration).norm(), 1e-4 + 1e-4 * fa.acceleration.norm()) << "t=" << t;
      EXPECT_NEAR((fc.yaw - fb.yaw) / (2 * h), fa.angular_velocity.z(), 1e-6);
    }
    const Eigen::Vector3d cv = (c.com - b.com) / (2 * h);
    EXPECT_LT((cv - a.com_velocity).norm(), 1e-6 + 1e-5 * a.com_velocity.norm()) << "t=" << t;
    const Eigen::Vector3d ca = (c.com_velocity - b.com_velocity) / (2 * h);
    EXPECT_LT((ca - a.com_acceleration).norm(), 1e-3 + 1e-4 * a.com_acceleration.norm()) << "t=" << t;
  }
}

TEST(Pattern, ThreeMassZmpFollowsCopInsideSupport) {
  for (const char* name : {"flat_floor", "platform", "stairs", "complex_obstacle"}) {
    const auto p = planScene(name);
    ASSERT_EQ(p.plan.status, PlanStatus::Success) << name << ": " << p.plan.message;
    const auto& P = p.pattern;
    double worst = std::numeric_limits<double>::infinity();
    for (const auto& s : P.samples()) {
      const auto poly = P.supportPolygon(s);
      EXPECT_GE(polygonMargin(poly, s.cop_ref), 0.0) << name << " t=" << s.t;
      worst = std::min(worst, polygonMargin(poly, s.zmp_model));
    }
    EXPECT_GT(worst, 0.0) << name;
    // The three-mass model's ZMP against the reference: measured 2.2-2.5 cm at the heel lift in
    // mid double support (its leg masses move with the sole frame, which the toe rotation lifts).
    EXPECT_LT(P.stats().model_zmp_error_max, 0.03) << name;
    EXPECT_GE(P.stats().filter_iterations, 1);
  }
}

TEST(Pattern, SwingFootClearsSteppedOverObstacle) {
  auto sc = gait_test::scene("complex_obstacle");
  const auto p = planScene("complex_obstacle");
  ASSERT_EQ(p.plan.status, PlanStatus::Success);
  const auto obstacles = sc.obstacles();
  const auto& P = p.pattern;
  int checked = 0;
  PatternSample s;
  for (std::size_t k = 0; k < p.plan.steps.size(); ++k) {
    const auto& st = p.plan.steps[k];
    if (st.kind != StepKind::StepOver) continue;
    const auto& tm = P.timing()[k];
    double dmin = std::numeric_limits<double>::infinity();
    for (double t = tm.t_liftoff; t <= tm.t_end; t += 0.002) {
      P.evaluate(t, s);
      const FootState& f = st.target.foot == Foot::Left ? s.left : s.right;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = f.rotation;
      T.translation() = f.position;
      for (const auto& fs : lola().foot)
        for (const auto& o : obstacles)
          for (const auto& part : o.parts) dmin = std::min(dmin, model::distance(model::transformed(T, fs), part).distance);
    }
    EXPECT_GT(dmin, 0.0) << "step " << k;
    ++checked;
  }
  EXPECT_GE(checked, 1);
}

TEST(Pattern, TaskReferenceLayoutAndNoAllocation) {
  const auto& P = flat().pattern;
  const auto& tasks = lola().tasks;
  const auto map = PatternTaskMap::resolve(tasks);
  model::TaskValue w(static_cast<std::size_t>(tasks.taskCount()));
  Eigen::VectorXd wdot = Eigen::VectorXd::Zero(tasks.rows());
  PatternSample s;
  const double t = P.timing()[1].t_liftoff + 0.2;
  {
    overstep::test::AllocationCounter counter;
    P.evaluate(t, s);
    WalkingPattern::taskReference(s, tasks, map, w, wdot);
    P.taskReference(t, tasks, map, w, wdot);
    EXPECT_EQ(counter.count(), 0u);
  }
  const auto lf = tasks.range("left_foot");
  const auto rf = tasks.range("right_foot");
  const auto com = tasks.range("com");
  EXPECT_TRUE(w[static_cast<std::size_t>(map.left_foot)].position.isApprox(s.left.position));
  EXPECT_TRUE(wdot.segment<3>(lf.start).isApprox(s.left.velocity));
  EXPECT_TRUE(wdot.segment<3>(rf.start).isApprox(s.right.velocity, 1e-12) || s.right.velocity.norm() < 1e-12);
  EXPECT_TRUE(w[static_cast<std::size_t>(map.com)].position.isApprox(s.com));
  EXPECT_NEAR(wdot[com.start], s.com_velocity.x(), 1e-15);
  EXPECT_EQ(lf.size, 6);
  EXPECT_EQ(tasks.rows(), 20);
  // Samples are the control-rate grid.
  EXPECT_NEAR(P.samples()[1].t - P.samples()[0].t, 0.001, 1e-12);
  EXPECT_NEAR(P.samples().back().t, P.duration(), 0.001);
}

TEST(Pattern, BadStepsThrow) {
  WalkingPatternGenerator gen(lolaConfig());
  PatternRequest pr;
  pr.start = standingStance(lolaConfig(), 0, 0, 0);
  StepParameters st;
  st.target.foot = Foot::Left;
  st.target.position = Eigen::Vector3d(0.3, 0.09, 0);
  st.p_sf = defaultSwingPoints();
  pr.steps = {st};
  EXPECT_NO_THROW(gen.generate(pr));
  pr.steps[0].t_step = 0.0;
  EXPECT_THROW(gen.generate(pr), std::invalid_argument);
  pr.steps[0].t_step = 0.8;
  pr.steps[0].dz_step = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(gen.generate(pr), std::invalid_argument);
  pr.steps[0].dz_step = 0.04;
  pr.steps[0].p_sf = {{0.5, 0.5, 1, 1}, {0.5, 0.6, 1, 1}};
  EXPECT_THROW(gen.generate(pr), std::invalid_argument);
  pr.steps[0].p_sf = {{1.2, 0.5, 1, 1}};
  EXPECT_THROW(gen.generate(pr), std::invalid_argument);
  pr.steps[0].p_sf.clear();  // empty: the default supporting points
  EXPECT_NO_THROW(gen.generate(pr));
  pr.start.left.position.x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(gen.generate(pr), std::invalid_argument);
}

TEST(Pattern, StandingStillHasNoSteps) {
  WalkingPatternGenerator gen(lolaConfig());
  PatternRequest pr;
  pr.start = standingStance(lolaConfig(), 1, 2, 0.3);
  const auto P = gen.generate(pr);
  EXPECT_NEAR(P.duration(), lolaConfig().timing.initial_shift + lolaConfig().timing.final_settle, 1e-12);
  for (const auto& s : P.samples()) {
    EXPECT_NEAR(s.com.x(), 1.0, 1e-4);
    EXPECT_NEAR(s.com.y(), 2.0, 1e-4);
    EXPECT_EQ(s.phase, ContactPhase::DoubleSupport);
  }
  EXPECT_GT(gen.previewLength(), 100);
}
