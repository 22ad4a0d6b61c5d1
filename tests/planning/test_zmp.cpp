// Dynamic feasibility measured on the full robot: lola's IK (the control law) tracks each scene's
// walking pattern, inverse dynamics gives the multi-body ZMP, which must stay inside the support
// polygon with the configured margin.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "gait_fixture.hpp"

using namespace overstep;
using namespace overstep::planning;
using gait_test::lola;
using gait_test::lolaConfig;

namespace {

ZmpReport runScene(const std::string& name, double goal_x = std::nan("")) {
  auto sc = gait_test::scene(name);
  auto planner = gait_test::plannerFor(sc);
  auto req = gait_test::requestFor(sc);
  if (std::isfinite(goal_x)) req.goal = FootstepGoal::pose(goal_x, 0.0, 0.0);
  const auto plan = planner.plan(req);
  EXPECT_EQ(plan.status, PlanStatus::Success) << name << ": " << plan.message;
  WalkingPatternGenerator gen(lolaConfig());
  PatternRequest pr;
  pr.start = plan.start;
  pr.steps = plan.steps;
  const auto fb = generateWithZmpFeedback(gen, pr, lola().model, lola().tasks);
  const auto& rep = fb.report;
  // Margin of the CoP reference itself (what the ZMP tracks): at the ZMP's worst time and overall.
  double ref_margin_min = 1e9, ref_margin_at = 0.0;
  for (const auto& smp : fb.pattern.samples()) {
    const double m = polygonMargin(fb.pattern.supportPolygon(smp), smp.cop_ref);
    ref_margin_min = std::min(ref_margin_min, m);
    if (std::abs(smp.t - rep.t_min_margin) < 0.5 * fb.pattern.controlDt()) ref_margin_at = m;
  }
  std::printf("[ zmp ] %-18s CoP reference margin min %.4f m, %.4f m at the ZMP's worst time\n", name.c_str(),
              ref_margin_min, ref_margin_at);
  EXPECT_GE(ref_margin_min, lolaConfig().pattern.zmp_margin) << name << ": the CoP reference leaves the support polygon";
  EXPECT_GE(fb.iterations, 1) << name;
  if (!fb.pass_rms.empty())
    std::printf("[ zmp ] %-18s without feedback: min margin %.4f m  ZMP-CoP max %.4f rms %.4f\n", name.c_str(),
                fb.pass_margin.front(), fb.pass_max.front(), fb.pass_rms.front());
  std::printf("[ zmp ] %-18s steps %2zu  feedback passes %d  min margin %.4f m at %.2f s  ZMP-CoP max %.4f rms %.4f  "
              "ZMP-3mass max %.4f  task err %.2e (initial %.2e) damped %d  %.0f ms\n",
              name.c_str(), plan.steps.size(), fb.iterations, rep.min_margin, rep.t_min_margin, rep.max_error,
              rep.rms_error, rep.max_error_model, rep.max_task_error, rep.initial_task_error, rep.ik_damped ? 1 : 0,
              fb.time * 1e3);
  return rep;
}

/// With the multi-body ZMP feedback (generateWithZmpFeedback) the full robot's ZMP tracks the CoP
/// reference to a few millimetres and stays inside the support polygon with the configured margin
/// (pattern.zmp_margin) on every scene, steps up and down included (measured: 1.6-1.9 cm).
void expectFeasible(const ZmpReport& r, const std::string& name) {
  EXPECT_TRUE(r.feasible) << name << ": " << r.message;
  EXPECT_GE(r.min_margin, lolaConfig().pattern.zmp_margin) << name;
  EXPECT_GT(r.samples, 1000) << name;
  EXPECT_LT(r.initial_task_error, 1e-6) << name;
  EXPECT_LT(r.max_task_error, 1e-3) << name;  // the IK tracks w_id
  EXPECT_LT(r.rms_error, 0.005) << name;      // measured 1.7-2.0 mm (3.4-4.0 cm without the feedback)
  // measured 3.1-3.5 cm (12-23 cm without the feedback): a short transient when the rear heel
  // lifts in mid double support (timing.toe_off_start); 1.4-1.5 cm with the heel lifted from the
  // start of double support, which puts the stance ankles of steps down at their limit.
  EXPECT_LT(r.max_error, 0.04) << name;
}

}  // namespace

TEST(Zmp, PolygonMargin) {
  const std::vector<Eigen::Vector2d> sq = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  EXPECT_NEAR(polygonMargin(sq, {0.5, 0.5}), 0.5, 1e-12);
  EXPECT_NEAR(polygonMargin(sq, {0.1, 0.5}), 0.1, 1e-12);
  EXPECT_NEAR(polygonMargin(sq, {-0.2, 0.5}), -0.2, 1e-12);
  EXPECT_LT(polygonMargin({}, {0, 0}), -1e300);
}

TEST(Zmp, StraightWalkFiveMetres) { expectFeasible(runScene("flat_floor", 5.0), "flat_floor"); }
TEST(Zmp, StepSequence) { expectFeasible(runScene("step_sequence"), "step_sequence"); }
TEST(Zmp, ComplexObstacle) { expectFeasible(runScene("complex_obstacle"), "complex_obstacle"); }
TEST(Zmp, Platform) { expectFeasible(runScene("platform"), "platform"); }
TEST(Zmp, ClutteredCourse) { expectFeasible(runScene("cluttered_course"), "cluttered_course"); }
TEST(Zmp, Stairs) { expectFeasible(runScene("stairs"), "stairs"); }

TEST(Zmp, DetectsInfeasiblePattern) {
  // The same step with an absurdly short step time: the ZMP leaves the support polygon.
  WalkingConfig c = lolaConfig();
  c.timing.double_support = 0.05;
  c.timing.initial_shift = 0.1;
  WalkingPatternGenerator gen(c);
  PatternRequest pr;
  pr.start = standingStance(c, 0, 0, 0);
  StepParameters st;
  st.target.foot = Foot::Left;
  st.target.position = Eigen::Vector3d(0.4, 0.09, 0.0);
  st.t_step = 0.25;
  st.dz_step = 0.15;
  st.p_sf = defaultSwingPoints();
  pr.steps = {st};
  const auto rep = checkZmp(gen.generate(pr), lola().model, lola().tasks);
  EXPECT_FALSE(rep.feasible);
  EXPECT_GT(rep.outside, 0);
  EXPECT_LT(rep.min_margin, c.pattern.zmp_margin);
}

