// Kinematic evaluation (paper §4.3.1): a plain step on flat ground is feasible; a step made
// infeasible on purpose (an obstacle under the swing path of a low step) is caught and repaired
// by re-initialising its parameters in the direction x_RCA indicates (eq. 30).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>

#include "overstep/control/robot_costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "gait_fixture.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"
#include "support/alloc_counter.hpp"
#include "support/build_paths.hpp"

using namespace overstep;
using namespace overstep::planning;

namespace {
struct Lola {
  model::Model m = model::loadRobot("lola");
  model::TaskSpace tasks{m};
  model::CollisionModel cm = model::CollisionModel::load(m);
  WalkingConfig wcfg = loadWalkingConfig(walkingConfigPath(std::string(OVERSTEP_SOURCE_DIR) + "/config", "lola"));
};
Lola& lola() {
  static Lola l;
  return l;
}

// Straight steps of this suite: swing height 0.04 m (gait_fixture.hpp).
PatternRequest straightSteps(const WalkingConfig& cfg, double length, int n) {
  return gait_test::straightSteps(cfg, length, n, 0.04);
}

struct EvalSetup {
  model::CollisionWorld world;
  control::CostSet costs;
  control::FeedbackConfig fb;
  WalkingPatternGenerator gen;
  EvaluationConfig ecfg;
  EvalSetup()
      : costs(control::makeRobotCosts(lola().m, &lola().cm, &world, control::CostConfig{}, 64)),
        gen(lola().wcfg) {
    fb.rca_gain = 0.02;
    ecfg.min_joint_margin = 0.0;  // feasible = no limit exceeded (the high swing runs close to the hip limit)
    // Results, not speed: the evaluation's default budget is the step's duration in wall time,
    // which the sanitizer tree on a loaded machine exhausts before the re-initialisations end.
    ecfg.time_budget = 600.0;
  }
};
}  // namespace

TEST(KinematicEvaluation, PatternReferenceMarksTheSwingFoot) {
  EvalSetup s;
  const PatternRequest req = straightSteps(lola().wcfg, 0.3, 3);
  const WalkingPattern pat = s.gen.generate(req);
  const PatternTaskMap map = PatternTaskMap::resolve(lola().tasks);
  control::FeedbackController fc(lola().m, lola().tasks, s.costs, s.fb);
  control::ControlReference ref = fc.makeReference();
  const StepTiming& st = pat.timing()[0];
  patternReference(pat, 0.5 * (st.t_liftoff + st.t_end), lola().tasks, map, ref);
  EXPECT_EQ(ref.swing_task, map.left_foot);
  EXPECT_NEAR(ref.swing_phase, 0.5, 1e-9);
  patternReference(pat, st.t_begin + 1e-3, lola().tasks, map, ref);
  EXPECT_EQ(ref.swing_task, -1);  // double support
  overstep::test::AllocationCounter c;
  for (int i = 0; i < 100; ++i) patternReference(pat, 0.01 * i, lola().tasks, map, ref);
  EXPECT_EQ(c.count(), 0u);
}

TEST(KinematicEvaluation, PlainStepsAreFeasible) {
  EvalSetup s;
  PatternRequest req = straightSteps(lola().wcfg, 0.3, 3);
  WalkingPattern pat = s.gen.generate(req);
  KinematicEvaluator ev(lola().m, lola().tasks, s.costs, s.fb, s.gen, s.ecfg);
  Eigen::VectorXd q = ev.initialPosture(pat, 0.0, lola().m.qComfort());
  const StepMetrics shift = ev.integrate(pat, 0.0, pat.timing()[0].t_begin, q);  // initial weight shift
  EXPECT_EQ(ev.judge(shift), 0u) << reasonsToString(ev.judge(shift));
  for (int k = 0; k < 3; ++k) {
    const StepEvaluation e = ev.evaluateStep(req, pat, k, q);
    ASSERT_FALSE(e.verdicts.empty());
    const EvaluationVerdict& v = e.verdicts.front();
    EXPECT_TRUE(e.feasible) << "step " << k << ": " << reasonsToString(v.reasons) << " margin " << v.metrics.min_joint_margin
                            << " task " << v.metrics.max_task_error << " rca " << v.metrics.max_rca_offset << " self "
                            << v.metrics.min_self_distance << " vel " << v.metrics.max_velocity_ratio;
    EXPECT_EQ(e.verdicts.size(), 1u);
    EXPECT_LT(v.metrics.max_task_error, s.ecfg.max_task_error);
    EXPECT_GT(v.metrics.samples, 100);
    q = e.q_end;
  }
}

TEST(KinematicEvaluation, InfeasibleStepIsCaughtAndRepaired) {
  EvalSetup s;
  PatternRequest req = straightSteps(lola().wcfg, 0.3, 3);
  // Step 1 swings the right foot from x = 0 to x = 0.6: a 5 cm high ball lies under the
  // middle of its path (more than the activation distance away from the left foot), and its swing height is only 4 cm.
  const double y_right = req.start.right.position.y();
  model::Obstacle o;
  o.id = 7;
  o.parts.push_back(model::Ssv::point(Eigen::Vector3d(0.30, y_right - 0.02, 0.025), 0.025));
  ASSERT_EQ(s.world.setObstacle(o), model::WorldUpdate::Added);
  WalkingPattern pat = s.gen.generate(req);
  KinematicEvaluator ev(lola().m, lola().tasks, s.costs, s.fb, s.gen, s.ecfg);
  Eigen::VectorXd q = ev.initialPosture(pat, 0.0, lola().m.qComfort());
  ev.integrate(pat, 0.0, pat.timing()[0].t_begin, q);
  const StepEvaluation e0 = ev.evaluateStep(req, pat, 0, q);
  ASSERT_TRUE(e0.feasible) << reasonsToString(e0.verdicts.back().reasons);
  const StepEvaluation e1 = ev.evaluateStep(req, pat, 1, e0.q_end);
  ASSERT_GE(e1.verdicts.size(), 2u);
  const EvaluationVerdict& first = e1.verdicts.front();
  EXPECT_FALSE(first.feasible);
  EXPECT_TRUE(first.reasons & (kObstacleCollision | kRcaActivity)) << reasonsToString(first.reasons);
  EXPECT_NE(first.reinit.find("dz_step"), std::string::npos) << first.reinit;
  // The evaluation names the nearest pair: a link of the swinging right leg, and the ball.
  ASSERT_TRUE(std::isfinite(first.metrics.min_obstacle_distance));
  ASSERT_GE(first.metrics.min_obstacle_link, 0);
  EXPECT_EQ(lola().m.linkName(first.metrics.min_obstacle_link).rfind("r_", 0), 0u)
      << lola().m.linkName(first.metrics.min_obstacle_link);
  EXPECT_EQ(first.metrics.min_obstacle_id, 7);
  std::string trace;
  for (const auto& v : e1.verdicts)
    trace += "attempt " + std::to_string(v.attempt) + " dz " + std::to_string(v.params.dz_step) + ": " +
             reasonsToString(v.reasons) + " obs " + std::to_string(v.metrics.min_obstacle_distance) + " rca " +
             std::to_string(v.metrics.max_rca_offset) + " task " + std::to_string(v.metrics.max_task_error) + " -> " +
             v.reinit + "\n";
  EXPECT_TRUE(e1.feasible) << trace;
  if (getenv("OVERSTEP_TEST_VERBOSE")) std::printf("%s", trace.c_str());
  EXPECT_GT(req.steps[1].dz_step, 0.04 + 1e-9);
  EXPECT_GT(e1.verdicts.back().metrics.min_obstacle_distance, 0.0);
  for (std::size_t i = 0; i + 1 < e1.verdicts.size(); ++i) EXPECT_FALSE(e1.verdicts[i].reinit.empty());
}

TEST(KinematicEvaluation, ReinitialisationFollowsTheRcaDirection) {
  EvalSetup s;
  KinematicEvaluator ev(lola().m, lola().tasks, s.costs, s.fb, s.gen, s.ecfg);
  Foothold from;
  from.foot = Foot::Left;
  from.position = Eigen::Vector3d(0, 0.09, 0);
  StepParameters p;
  p.target = from;
  p.target.position.x() = 0.3;
  StepMetrics m;
  m.reset(1);
  m.rca_at_max = Eigen::Vector3d(0, 0, -0.03);  // foot pushed up (w_d = w_id - x_RCA)
  StepParameters a = p;
  EXPECT_NE(ev.reinitialise(a, from, kRcaActivity, m).find("dz_step"), std::string::npos);
  EXPECT_NEAR(a.dz_step, p.dz_step + s.ecfg.dz_increment, 1e-12);
  m.rca_at_max = Eigen::Vector3d(0.03, 0, 0);  // pushed back: the foothold moves back
  StepParameters b = p;
  EXPECT_NE(ev.reinitialise(b, from, kRcaActivity, m).find("foothold"), std::string::npos);
  EXPECT_NEAR(b.target.position.x(), 0.3 - s.ecfg.foothold_shift, 1e-12);
  m.rca_at_max = Eigen::Vector3d(0, -0.03, 0);  // pushed outward (left foot: +y)
  StepParameters c = p;
  EXPECT_NE(ev.reinitialise(c, from, kRcaActivity, m).find("dy"), std::string::npos);
  EXPECT_GT(c.dy, p.dy);
  StepParameters d = p;
  EXPECT_NE(ev.reinitialise(d, from, kJointLimit, m).find("h_cog"), std::string::npos);
  EXPECT_NEAR(d.h_cog, p.h_cog - s.ecfg.h_cog_decrement, 1e-12);
  EXPECT_EQ(d.target.position.x(), 0.3);
  StepParameters e = p;
  EXPECT_EQ(ev.reinitialise(e, from, kControllerFailure, m), "");
}

TEST(KinematicEvaluation, AJointThatAHigherCoMUnfoldsRaisesIt) {
  // The limiting joint's response to the CoM height (StepMetrics::margin_com_rate, its column of
  // J_w#) chooses the direction: a stance ankle folded at its limit on a higher surface needs the
  // CoM raised — before a slower step, which does not unfold it — and a stretched knee lowered.
  EvalSetup s;
  KinematicEvaluator ev(lola().m, lola().tasks, s.costs, s.fb, s.gen, s.ecfg);
  Foothold from;
  from.foot = Foot::Left;
  from.position = Eigen::Vector3d(0, 0.09, 0);
  StepParameters p;
  p.target = from;
  p.target.position.x() = 0.3;
  StepMetrics m;
  m.reset(1);
  m.margin_com_rate = 1.6;  // rad/m: the margin grows with a higher CoM
  StepParameters a = p;
  EXPECT_NE(ev.reinitialise(a, from, kJointLimit | kVelocityLimit, m).find("h_cog"), std::string::npos);
  EXPECT_NEAR(a.h_cog, p.h_cog + s.ecfg.h_cog_decrement, 1e-12);
  EXPECT_EQ(a.t_step, p.t_step);
  StepParameters top = p;
  top.h_cog = s.ecfg.h_cog_max;  // no room upwards: the slower step
  EXPECT_NE(ev.reinitialise(top, from, kJointLimit | kVelocityLimit, m).find("t_step"), std::string::npos);
  m.margin_com_rate = -1.6;  // a lower CoM gives it room
  StepParameters b = p;
  EXPECT_NE(ev.reinitialise(b, from, kJointLimit, m).find("h_cog"), std::string::npos);
  EXPECT_NEAR(b.h_cog, p.h_cog - s.ecfg.h_cog_decrement, 1e-12);
  StepParameters c = p;
  EXPECT_NE(ev.reinitialise(c, from, kJointLimit | kVelocityLimit, m).find("t_step"), std::string::npos);
  EXPECT_EQ(c.h_cog, p.h_cog);
}

TEST(KinematicEvaluation, ConfigParsing) {
  const EvaluationConfig c = parseEvaluationConfig(YAML::Load("{integration_multiple: 4, dz_increment: 0.05}"), "e.yaml");
  EXPECT_EQ(c.integration_multiple, 4);
  EXPECT_EQ(c.dz_increment, 0.05);
  EXPECT_THROW(parseEvaluationConfig(YAML::Load("{integration_multiple: 0}"), "e.yaml"), std::runtime_error);
  try {
    parseEvaluationConfig(YAML::Load("{dz_incremnt: 1}"), "e.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("dz_increment"), std::string::npos);
  }
  EXPECT_EQ(reasonsToString(kJointLimit | kRcaActivity), "joint_limit,rca_activity");
  EXPECT_EQ(reasonsToString(0), "feasible");
}

// A foothold moved by the re-initialisation moves the plan's later footholds with it: the step
// lengths and widths after it stay what the plan made them.
TEST(KinematicEvaluation, MovedFootholdShiftsTheLaterSteps) {
  PatternRequest r = straightSteps(lola().wcfg, 0.3, 5);
  const PatternRequest before = r;
  const Eigen::Vector2d d(-0.05, 0.01);
  r.steps[1].target.position.head<2>() += d;  // what the rule did to step 1
  shiftLaterSteps(r, 1, d);
  EXPECT_EQ(r.steps[0].target.position, before.steps[0].target.position);
  for (std::size_t j = 1; j < r.steps.size(); ++j)
    EXPECT_LT((r.steps[j].target.position.head<2>() - before.steps[j].target.position.head<2>() - d).norm(), 1e-12) << j;
  for (std::size_t j = 2; j < r.steps.size(); ++j) {
    const Eigen::Vector3d a = r.steps[j].target.position - r.steps[j - 1].target.position;
    const Eigen::Vector3d b = before.steps[j].target.position - before.steps[j - 1].target.position;
    EXPECT_LT((a - b).norm(), 1e-12) << j;
  }
  // The pattern still generates (the shifted plan is consistent).
  WalkingPatternGenerator gen(lola().wcfg);
  EXPECT_NO_THROW(gen.generate(r));
}
