// Receding-horizon walking (issue 12 points 1 and 6): the splice of a continuation pattern at a
// step boundary (continuity, no allocation on the control thread), the safe stop when the next
// step is not there in time, and the step runtime walking scenes step by step — with a late plan
// forced by a zero budget or an injected planning delay (simulated time: load-independent), and
// with a foothold that the kinematic evaluation judges infeasible.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <unistd.h>

#include "planning/gait_fixture.hpp"
#include "support/alloc_counter.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/runtime/step_runtime.hpp"
#include "overstep/runtime/walk_report.hpp"
#include "overstep/sim/scene.hpp"

namespace rt = overstep::runtime;
namespace pl = overstep::planning;

namespace {

rt::WalkOptions options(const std::string& scene) {
  rt::WalkOptions o;
  o.scene = gait_test::sourcePath("config/scenes/" + scene + ".yaml");
  o.control_file = rt::defaultControlFile("lola");
  o.planner_time_budget = 600.0;   // the expansion cap ends the search: the same plan on any machine
  o.replan_time_budget = 600.0;    // (also while walking)
  o.evaluation_time_budget = 100.0;  // every re-initialisation attempt runs
  o.step_budget = 1e6;             // never late, however loaded the machine (simulated time)
  return o;
}

/// A pipeline on the flat floor and the first three steps of a 2 m walk as a pattern from standing.
struct Flat {
  overstep::sim::Scene scene = overstep::sim::loadScene(options("flat_floor").scene);
  rt::WalkPipeline w{options("flat_floor"), rt::sceneWorld(scene)};
  pl::Stance start = w.standingAt(scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
  pl::FootstepPlan plan = w.planFootsteps(start, pl::FootstepGoal::pose(2.0, 0.0, 0.0), 600.0);
  pl::PatternRequest firstRequest() const {
    pl::PatternRequest r;
    r.start = start;
    r.steps.assign(plan.steps.begin(), plan.steps.begin() + 3);
    return r;
  }
};

/// A step runtime on a pipeline whose control loop runs in simulated time, advanced by the runtime
/// itself (StepRuntime::advance), with budgets that never run out: the same walk on any machine.
struct SimulatedRuntime {
  static rt::StepRuntimeOptions budgets() {
    rt::StepRuntimeOptions so;
    so.first_plan_budget = 600.0;
    so.replan_budget = 600.0;
    so.step_budget = 1e6;
    return so;
  }
  explicit SimulatedRuntime(rt::WalkPipeline& p) : h(p.tasks()), runtime(p, h, budgets()) {
    runtime.prepare_loop = [this, &p](const std::shared_ptr<const pl::WalkingPattern>&, const Eigen::VectorXd& q0) {
      stage = p.makeControlStage(q0, {});
      stage->setReferenceSource(&h);
      ASSERT_EQ(stage->activate(nullptr, false), overstep::control::HardwareStatus::Ok);
    };
    runtime.advance = [this] { stage->stepOnce(1'000'000'000 + 1'000'000 * cycle++); };
  }
  rt::PatternHandover h;
  rt::StepRuntime runtime;
  std::unique_ptr<overstep::control::ControlStage> stage;
  std::int64_t cycle = 0;
};

}  // namespace

// The continuation generated from the running pattern's state at a touch-down starts exactly
// there: CoM position, velocity and acceleration, the feet, the CoP reference.
TEST(Splice, ContinuationStartsWhereTheRunningPatternIs) {
  Flat f;
  ASSERT_TRUE(f.plan.ok()) << f.plan.message;
  ASSERT_GE(f.plan.steps.size(), 5u);
  const pl::WalkingPattern a = f.w.generatePattern(f.firstRequest());
  const double tb = a.timing().front().t_end;
  const pl::Stance after = rt::stanceAfter(f.start, {f.plan.steps[0]});
  const pl::PatternRequest cr =
      pl::continuationFrom(a, tb, after, {f.plan.steps.begin() + 1, f.plan.steps.begin() + 4});
  const pl::WalkingPattern b = f.w.generatePattern(cr);
  EXPECT_EQ(b.timing().front().t_begin, 0.0);  // no initial weight shift
  pl::PatternSample sa, sb;
  a.evaluate(tb, sa);
  b.evaluate(0.0, sb);
  EXPECT_LT((sa.com - sb.com).norm(), 1e-9);
  EXPECT_LT((sa.com_velocity - sb.com_velocity).norm(), 1e-9);
  EXPECT_LT((sa.com_acceleration - sb.com_acceleration).norm(), 1e-9);
  EXPECT_LT((sa.left.position - sb.left.position).norm(), 1e-9);
  EXPECT_LT((sa.right.position - sb.right.position).norm(), 1e-9);
  EXPECT_LT((sa.cop_ref - sb.cop_ref).norm(), 1e-3);
  // ... and the same steps come out of it: the swing of step 1 matches the first pattern's.
  const double t1 = 0.5 * (a.timing()[1].t_liftoff + a.timing()[1].t_end);
  a.evaluate(t1, sa);
  b.evaluate(t1 - tb, sb);
  EXPECT_LT((sa.left.position - sb.left.position).norm() + (sa.right.position - sb.right.position).norm(), 1e-9);
  // The CoM differs only by what the preview sees beyond the first pattern's horizon.
  EXPECT_LT((sa.com - sb.com).norm(), 0.02);
}

// Through the hand-over: the loop switches at the boundary, the reference stays continuous in
// position and velocity, and the control thread allocates nothing.
TEST(Splice, HandoverSwitchesAtTheBoundaryContinuouslyWithoutAllocating) {
  Flat f;
  ASSERT_TRUE(f.plan.ok());
  auto a = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(f.firstRequest()));
  const double tb = a->timing().front().t_end;
  const pl::Stance after = rt::stanceAfter(f.start, {f.plan.steps[0]});
  auto b = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(
      pl::continuationFrom(*a, tb, after, {f.plan.steps.begin() + 1, f.plan.steps.begin() + 4})));
  auto stop = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(pl::continuationFrom(*a, tb, after, {})));
  rt::PatternHandover h(f.w.tasks());
  rt::Handover first;
  first.pattern = a;
  first.stop = stop;
  first.stop_at = tb;
  ASSERT_TRUE(h.publish(first));
  overstep::control::RtParams rtp;
  const auto stage = f.w.makeControlStage(f.w.initialPosture(*a), rtp);  // for a reference of the right shape
  overstep::control::ControlReference ref = stage->controller().makeReference(), prev = ref;
  double t = 0.0;
  const double dt = 1e-3;
  ASSERT_TRUE(h.reference(t, ref));
  EXPECT_TRUE(h.runningLast());
  rt::Handover next;
  next.pattern = b;
  next.splice_at = tb;
  ASSERT_TRUE(h.publish(next));
  EXPECT_FALSE(h.publish(next));  // not taken yet
  double max_dv = 0.0;
  overstep::test::AllocationCounter counter;
  for (int i = 1; t < tb + 0.5; ++i) {
    prev.wdot = ref.wdot;
    t = i * dt;
    h.reference(t, ref);
    // The cycles around the boundary (elsewhere the toe roll changes its rate quickly).
    if (std::abs(t - tb) <= 2.5 * dt) max_dv = std::max(max_dv, (ref.wdot - prev.wdot).cwiseAbs().maxCoeff());
  }
  const std::size_t allocations = counter.count();
  EXPECT_EQ(allocations, 0u);
  EXPECT_TRUE(h.runningLast());
  EXPECT_EQ(h.splicesTaken(), 1u);
  EXPECT_EQ(h.stopsTaken(), 0u);
  EXPECT_EQ(h.stepsCompleted(), 1u);
  EXPECT_EQ(h.stepsBegun(), 2u);
  // Velocity steps between the cycles around the boundary stay at the level of acceleration x
  // 1 ms (a jump at the splice would be the step's velocity, tenths of m/s).
  EXPECT_LT(max_dv, 0.02);
  // The running pattern's time is the continuation's: t - tb.
  EXPECT_NEAR(h.patternTime(), t - tb, 1e-9);
}

// Nothing spliced in by the boundary: the loop takes the stop there and the robot stands; a
// splice handed over after that is dropped, never run.
TEST(Splice, LateContinuationIsDroppedAndTheSafeStopRuns) {
  Flat f;
  ASSERT_TRUE(f.plan.ok());
  auto a = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(f.firstRequest()));
  const double tb = a->timing().front().t_end;
  const pl::Stance after = rt::stanceAfter(f.start, {f.plan.steps[0]});
  auto stop = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(pl::continuationFrom(*a, tb, after, {})));
  auto b = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(
      pl::continuationFrom(*a, tb, after, {f.plan.steps.begin() + 1, f.plan.steps.begin() + 4})));
  rt::PatternHandover h(f.w.tasks());
  rt::Handover first;
  first.pattern = a;
  first.stop = stop;
  first.stop_at = tb;
  ASSERT_TRUE(h.publish(first));
  overstep::control::RtParams rtp;
  const auto stage = f.w.makeControlStage(f.w.initialPosture(*a), rtp);
  overstep::control::ControlReference ref = stage->controller().makeReference();
  double t = 0.0;
  int i = 0;
  for (; t <= tb + 0.002; ++i) h.reference(t = i * 1e-3, ref);
  EXPECT_TRUE(h.stoppedLast());
  EXPECT_EQ(h.stopsTaken(), 1u);
  rt::Handover late;
  late.pattern = b;
  late.splice_at = tb;
  // The loop already runs the stop of the last publication: a splice into it is refused.
  EXPECT_FALSE(h.publish(late));
  for (; t <= tb + stop->duration() + 0.1; ++i) h.reference(t = i * 1e-3, ref);
  EXPECT_TRUE(h.idle());
  EXPECT_EQ(h.stepsCompleted(), 1u);
  // The stop brings the CoM to rest between the feet.
  pl::PatternSample s;
  stop->evaluate(stop->duration(), s);
  EXPECT_LT(s.com_velocity.norm(), 0.02);
  const Eigen::Vector2d mid = 0.5 * (after.left.position + after.right.position).head<2>();
  EXPECT_LT((s.com.head<2>() - mid).norm(), 0.05);
  // The stop's multi-body ZMP stays inside the support polygon (double support, IK model).
  const pl::ZmpReport z = pl::checkZmp(*stop, f.w.model(), f.w.tasks(), {}, f.w.initialPosture(*stop));
  EXPECT_GT(z.min_margin, 0.0) << z.message;
}

// A splice armed before the boundary is taken at the boundary even when the loop passes it in one
// long cycle (an overrun): the reference time carries over, the stop does not run.
TEST(Splice, ArmedSpliceIsTakenAtTheBoundaryAfterAnOverrun) {
  Flat f;
  ASSERT_TRUE(f.plan.ok());
  auto a = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(f.firstRequest()));
  const double tb = a->timing().front().t_end;
  const pl::Stance after = rt::stanceAfter(f.start, {f.plan.steps[0]});
  auto stop = std::make_shared<const pl::WalkingPattern>(f.w.generatePattern(pl::continuationFrom(*a, tb, after, {})));
  rt::PatternHandover h(f.w.tasks());
  rt::Handover first;
  first.pattern = a;
  first.stop = stop;
  first.stop_at = tb;
  ASSERT_TRUE(h.publish(first));
  overstep::control::RtParams rtp;
  const auto stage = f.w.makeControlStage(f.w.initialPosture(*a), rtp);
  overstep::control::ControlReference ref = stage->controller().makeReference();
  h.reference(0.0, ref);
  rt::Handover next;
  next.pattern = a;  // (any pattern: it is never run)
  next.splice_at = tb;
  ASSERT_TRUE(h.publish(next));
  // The loop jumps past the boundary in one cycle (an overrun) and sees the splice armed: it is
  // taken, at the boundary, with the reference time carried over.
  h.reference(tb + 0.010, ref);
  EXPECT_TRUE(h.runningLast());
  EXPECT_NEAR(h.patternTime(), 0.010, 1e-9);
}

// ---- the step runtime, in simulated time ----------------------------------------------------

namespace {
void expectStepByStep(const rt::WalkReport& r, const std::string& what) {
  SCOPED_TRACE(what + ": " + r.message);
  EXPECT_TRUE(r.ok);
  EXPECT_FALSE(r.stopped);
  EXPECT_EQ(r.overruns, 0);
  EXPECT_EQ(r.stop_steps, 0);
  EXPECT_TRUE(r.zmp_inside);
  if (!r.zmp_inside) {
    for (const auto& s : r.steps)
      std::printf("  segment %d %s [%.3f, %.3f] s: executed ZMP margin %.4f m\n", s.index, s.kind.c_str(), s.t_begin,
                  s.t_end, s.min_zmp_margin);
    for (const auto& p : r.planned_steps)
      std::printf("  step %d: %s remaining %d, T %.2f, target %.3f %.3f (planned %.3f %.3f), horizon ZMP margin %.4f, %zu verdicts\n",
                  p.index, p.plan_status.c_str(), p.remaining, p.params.t_step, p.params.target.position.x(),
                  p.params.target.position.y(), p.planned.target.position.x(), p.planned.target.position.y(),
                  p.pattern_min_zmp_margin, p.verdicts.size());
  }
  EXPECT_LT(r.goal_error, 0.01);
  // Every step was planned while the one before ran (a budget), and handed over.
  ASSERT_GE(r.planned_steps.size(), 3u);
  for (std::size_t k = 0; k < r.planned_steps.size(); ++k) {
    const rt::StepRecord& s = r.planned_steps[k];
    EXPECT_TRUE(s.executed) << "step " << k;
    EXPECT_TRUE(s.feasible) << "step " << k;
    if (k > 0) {
      EXPECT_TRUE(std::isfinite(s.budget)) << "step " << k;
    }
  }
  // No standing pause between steps: each step's double support begins at the touch-down before.
  ASSERT_TRUE(r.pattern);
  const auto& tm = r.pattern->timing();
  ASSERT_EQ(tm.size(), r.planned_steps.size());
  for (std::size_t k = 1; k < tm.size(); ++k) EXPECT_DOUBLE_EQ(tm[k].t_begin, tm[k - 1].t_end);
  EXPECT_NEAR(r.duration, tm.back().t_end + r.pattern->config().timing.final_settle, 1e-9);
}
}  // namespace

TEST(StepRuntime, WalksTheFlatFloorStepByStep) {
  rt::WalkOptions o = options("flat_floor");
  o.has_goal = true;
  o.goal_x = 2.0;
  expectStepByStep(rt::runWalk(o), "flat_floor 2 m");
}

TEST(StepRuntime, WalksFiveMetresStepByStep) {
  rt::WalkOptions o = options("flat_floor");
  o.has_goal = true;
  o.goal_x = 5.0;
  expectStepByStep(rt::runWalk(o), "flat_floor 5 m");
}

TEST(StepRuntime, WalksTheStepSequenceStepByStep) {
  expectStepByStep(rt::runWalk(options("step_sequence")), "step_sequence");
}

// Budget 0: the first step is planned while standing (no budget), every later one is late. The
// robot takes the safe stop after the first step and stands; the late step is never run.
TEST(StepRuntime, LatePlanStopsSafely) {
  rt::WalkOptions o = options("flat_floor");
  o.has_goal = true;
  o.goal_x = 2.0;
  o.step_budget = 0.0;
  const rt::WalkReport r = rt::runWalk(o);
  SCOPED_TRACE(r.message);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.stopped);
  EXPECT_NE(r.stop_reason.find("not ready in time"), std::string::npos);
  EXPECT_EQ(r.overruns, 1);
  EXPECT_EQ(r.stop_steps, 1);
  ASSERT_EQ(r.planned_steps.size(), 2u);
  EXPECT_TRUE(r.planned_steps[0].executed);
  EXPECT_FALSE(r.planned_steps[1].executed);
  EXPECT_TRUE(r.planned_steps[1].overrun);
  // One step ran (initial shift, the step, the stop): the feet are where that step put them, the
  // robot stands without collision, limit or ZMP excursion.
  ASSERT_TRUE(r.pattern);
  EXPECT_EQ(r.pattern->timing().size(), 1u);
  EXPECT_LT(r.goal_error, 0.01);
  EXPECT_FALSE(r.collision);
  EXPECT_FALSE(r.limit_exceeded);
  EXPECT_TRUE(r.zmp_inside) << r.min_zmp_margin;
}

// A planning delay injected into step 3 (charged in simulated time) makes it late: steps 0-2 run,
// then the stop.
TEST(StepRuntime, InjectedPlanningDelayStopsAfterTheStepBefore) {
  const rt::WalkOptions o = [] {
    rt::WalkOptions w = options("flat_floor");
    w.has_goal = true;
    w.goal_x = 2.0;
    w.step_budget = -1.0;  // T_step - margin
    return w;
  }();
  const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
  rt::WalkPipeline p(o, rt::sceneWorld(scene));
  SimulatedRuntime sim(p);
  rt::StepRuntime& runtime = sim.runtime;
  rt::PatternHandover& h = sim.h;
  runtime.planning_delay = [](int k) { return k == 3 ? 2e6 : 0.0; };
  int hooks = 0;
  runtime.before_replan = [&](rt::WalkPipeline&, const overstep::planning::Stance&) { ++hooks; };
  const pl::Stance start = p.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const rt::StepRunResult res = runtime.walk(start, pl::FootstepGoal::pose(2.0, 0.0, 0.0),
                                             Eigen::Vector3d::Constant(NAN), {});
  EXPECT_EQ(res.end, rt::StepRunResult::End::Stopped) << res.message;
  EXPECT_EQ(res.stop, rt::StepRunResult::Stop::Late);
  EXPECT_EQ(res.steps.size(), 3u);
  EXPECT_EQ(res.overruns, 1);
  EXPECT_EQ(res.stop_steps, 1);
  EXPECT_EQ(hooks, 4);  // before each of the four replannings
  EXPECT_EQ(h.splicesTaken(), 2u);
  EXPECT_EQ(h.stopsTaken(), 1u);
  EXPECT_EQ(h.stepsCompleted(), 3u);
  EXPECT_TRUE(h.idle());
  EXPECT_EQ(sim.stage->stats().controller_failures, 0u);
}

// The step runtime's abort reaches the optimisation of the step being planned (issue 13 point 3):
// raised before steps 0, 2, 3, … are planned (StepRuntime::abortOptimisation, callable from any
// thread; here from the planner thread's before_replan hook, so the moment is known), their
// optimisation stops at its first check and the evaluated step runs; step 1's is not aborted (the
// flag is cleared after each optimisation) and runs Algorithm 1. The walk reaches its goal.
TEST(StepRuntime, AnAbortedOptimisationHandsOverTheEvaluatedStepAndTheNextStepOptimisesAgain) {
  rt::WalkOptions o = options("flat_floor");
  o.method = "com";
  const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
  rt::WalkPipeline p(o, rt::sceneWorld(scene));
  SimulatedRuntime s(p);
  int planned = 0;
  s.runtime.before_replan = [&](rt::WalkPipeline&, const pl::Stance&) {
    if (planned++ != 1) s.runtime.abortOptimisation();
  };
  const pl::Stance start = p.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const rt::StepRunResult res =
      s.runtime.walk(start, pl::FootstepGoal::pose(1.0, 0.0, 0.0), Eigen::Vector3d::Constant(NAN), {});
  ASSERT_TRUE(res.reached()) << res.message;
  ASSERT_GE(res.records.size(), 3u);
  for (const rt::StepRecord& r : res.records) {
    const auto& opt = r.optimization;
    std::printf("step %d: %s, %d iteration(s), %s\n", r.index, opt.method.c_str(), opt.iterations, opt.stop.c_str());
    if (r.index == 1) {
      EXPECT_TRUE(opt.attempted) << opt.stop;
      EXPECT_GT(opt.iterations, 0) << opt.stop;
    } else {
      EXPECT_EQ(opt.stop, "aborted") << r.index;
      EXPECT_FALSE(opt.improved) << r.index;
      EXPECT_EQ(opt.iterations, 0) << r.index;
      EXPECT_EQ(opt.cost_executed, opt.cost_evaluated) << r.index;
    }
  }
}

// A goal the footstep planner refuses (off the floor) gives no step: nothing is handed over, the
// robot keeps standing, and the result says it was the plan (overstepd logs that as a warning
// and plans again; an exception would be Stop::Failed, an error).
TEST(StepRuntime, AGoalOffTheFloorEndsWithNoPlanAndNothingRuns) {
  const rt::WalkOptions o = options("flat_floor");
  const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
  rt::WalkPipeline p(o, rt::sceneWorld(scene));
  rt::PatternHandover h(p.tasks());
  rt::StepRuntimeOptions so;
  so.first_plan_budget = 600.0;
  rt::StepRuntime runtime(p, h, so);
  bool loop_prepared = false;
  runtime.prepare_loop = [&](const std::shared_ptr<const pl::WalkingPattern>&, const Eigen::VectorXd&) {
    loop_prepared = true;
  };
  const pl::Stance start = p.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const rt::StepRunResult res = runtime.walk(start, pl::FootstepGoal::pose(50.0, 0.0, 0.0),
                                             Eigen::Vector3d::Constant(NAN), {});
  EXPECT_EQ(res.end, rt::StepRunResult::End::Stopped) << res.message;
  EXPECT_EQ(res.stop, rt::StepRunResult::Stop::NoPlan) << res.message;
  EXPECT_TRUE(res.steps.empty());
  EXPECT_EQ(res.stop_steps, 0);
  EXPECT_FALSE(loop_prepared);
  EXPECT_TRUE(h.idle());
}

// Infeasible steps are never run. A small obstacle that only the controller (and so the
// kinematic evaluation) sees sits at the toe of the plan's third foothold: the planner puts the
// foot there, the evaluation judges it infeasible after every re-initialisation, the foothold
// region is excluded and the footsteps replanned around it — or, if nothing feasible remains,
// the robot stops and says why. Either way no step judged infeasible is run.
TEST(StepRuntime, InfeasibleFootholdIsReplannedAroundOrStopsWithReason) {
  rt::WalkOptions o = options("flat_floor");
  o.has_goal = true;
  o.goal_x = 2.0;
  const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
  rt::World world = rt::sceneWorld(scene);
  pl::Foothold target;
  {
    rt::WalkPipeline probe(o, world);
    const pl::Stance start = probe.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
    const pl::FootstepPlan plan = probe.planFootsteps(start, pl::FootstepGoal::pose(2.0, 0.0, 0.0), 600.0);
    ASSERT_TRUE(plan.ok());
    ASSERT_GE(plan.steps.size(), 4u);
    target = plan.steps[2].target;
  }
  overstep::model::Obstacle pebble;
  pebble.id = 900;
  const Eigen::Vector3d toe = target.position + Eigen::Vector3d(std::cos(target.yaw), std::sin(target.yaw), 0.0) * 0.12;
  pebble.parts.push_back(overstep::model::Ssv::point(toe + Eigen::Vector3d(0, 0, 0.02), 0.03));
  world.control_obstacles.push_back(pebble);  // the footstep planner does not see it
  o.scene = gait_test::sourcePath("config/scenes/flat_floor.yaml");
  rt::WalkPipeline p(o, world);
  SimulatedRuntime sim(p);
  rt::StepRuntime& runtime = sim.runtime;
  rt::PatternHandover& h = sim.h;
  const pl::Stance start = p.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const rt::StepRunResult res = runtime.walk(start, pl::FootstepGoal::pose(2.0, 0.0, 0.0),
                                             Eigen::Vector3d::Constant(NAN), {});
  SCOPED_TRACE(res.message);
  EXPECT_GE(res.infeasible_steps, 1);
  EXPECT_GE(res.exclusions, 1);
  for (const auto& s : res.records) {
    if (s.executed) {
      EXPECT_TRUE(s.feasible) << "step " << s.index << " ran although judged infeasible";
    }
  }
  // No step run lands in an excluded region: the infeasible foothold was not used.
  for (const auto& s : res.steps) {
    const bool same_foot = s.target.foot == target.foot;
    EXPECT_FALSE(same_foot && (s.target.position - target.position).head<2>().norm() < 0.01)
        << "the infeasible foothold was run";
  }
  if (res.reached()) {
    EXPECT_GE(res.steps.size(), 4u);
    EXPECT_EQ(res.stop, rt::StepRunResult::Stop::None);
  } else {
    EXPECT_NE(res.message.find("infeasible"), std::string::npos);
    EXPECT_EQ(res.stop, rt::StepRunResult::Stop::Infeasible);
  }
  EXPECT_TRUE(h.idle());
}

// A replanning that fails keeps the previous plan only while that plan is still valid in the
// current world. Here the world changes under the walking robot (perception now sees the floor
// end just beyond its toes) and the goal is off it: the planner refuses the goal, and the kept
// steps would lead off the edge — the robot stops instead of stepping onto nothing.
TEST(StepRuntime, FailedReplanKeepsThePreviousStepsOnlyWhileTheyAreValid) {
  rt::WalkOptions o = options("flat_floor");
  const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
  rt::WalkPipeline p(o, rt::sceneWorld(scene));
  SimulatedRuntime sim(p);
  rt::StepRuntime& runtime = sim.runtime;
  rt::PatternHandover& h = sim.h;
  int replans = 0;
  double edge = INFINITY;
  runtime.before_replan = [&](rt::WalkPipeline& pipeline, const pl::Stance& feet) {
    if (++replans != 3) return;
    edge = std::max(feet.left.position.x(), feet.right.position.x()) + pipeline.walkingConfig().foot.toe_length + 0.02;
    rt::World cut;
    overstep::model::StepSurface floor;
    floor.id = 1;
    floor.polygon = {{-1.0, -1.0, 0.0}, {edge, -1.0, 0.0}, {edge, 1.0, 0.0}, {-1.0, 1.0, 0.0}};
    cut.surfaces = {floor};
    pipeline.setWorld(std::move(cut));
  };
  const pl::Stance start = p.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const rt::StepRunResult res = runtime.walk(start, pl::FootstepGoal::pose(2.0, 0.0, 0.0), Eigen::Vector3d::Constant(NAN), {});
  SCOPED_TRACE(res.message);
  ASSERT_GE(replans, 3);
  EXPECT_FALSE(res.reached());
  EXPECT_NE(res.message.find("goal_unsupported"), std::string::npos);
  const double toe = p.walkingConfig().foot.toe_length;
  for (const auto& s : res.steps) EXPECT_LE(s.target.position.x() + toe, edge + 1e-9) << "a step beyond the floor's end ran";
  EXPECT_TRUE(h.idle());
}

// An excluded region is respected by the footstep planner, and a bad one is a clear error.
TEST(StepRuntime, FootstepPlannerAvoidsExcludedRegions) {
  Flat f;
  ASSERT_TRUE(f.plan.ok());
  const pl::Foothold t = f.plan.steps[2].target;
  pl::ExcludedRegion r;
  r.foot = t.foot;
  r.centre = t.position.head<2>();
  r.radius = 0.08;
  const pl::FootstepPlan around = f.w.planFootsteps(f.start, pl::FootstepGoal::pose(2.0, 0.0, 0.0), 600.0, {r});
  ASSERT_TRUE(around.ok()) << around.message;
  for (const auto& s : around.steps) EXPECT_FALSE(r.contains(s.target));
  r.radius = NAN;
  const pl::FootstepPlan bad = f.w.planFootsteps(f.start, pl::FootstepGoal::pose(2.0, 0.0, 0.0), 600.0, {r});
  EXPECT_EQ(bad.status, pl::PlanStatus::InvalidRequest);
  EXPECT_NE(bad.message.find("excluded region"), std::string::npos);
}

// On a world that does not (yet) hold the goal, the runtime walks towards it up to the farthest
// valid stance (goal_within_world) and plans again at every step; taking the last step of such a
// plan is not reaching the goal: the robot stops at the edge of what it knows and says why.
TEST(StepRuntime, LastStepOfAPlanTowardsAnUnseenGoalIsNotTheGoal) {
  const auto dir = std::filesystem::temp_directory_path() / ("overstep_step_runtime_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto file = dir / "edge.yaml";
  std::ofstream(file) << "name: edge\nfloor: {x: [-1.0, 2.0], y: [-1.5, 1.5]}\nstart: {x: 0.0, y: 0.0, yaw: 0.0}\n"
                         "goal: {x: 4.0, y: 0.0, yaw: 0.0}\n";
  rt::WalkOptions o = options("flat_floor");
  o.scene = file.string();
  // At the edge the planner searches as near to the goal as the floor allows (best effort) until
  // its budget ends: nothing nearer either way (the budget only bounds the test's time).
  o.replan_time_budget = 2.0;
  rt::WalkHooks hooks;
  hooks.world = rt::sceneWorld(overstep::sim::loadScene(o.scene));
  hooks.goal_within_world = true;
  int replans = 0;
  hooks.before_replan = [&](rt::WalkPipeline&, const pl::Stance&) { ++replans; };
  const rt::WalkReport r = rt::runWalk(o, hooks);
  SCOPED_TRACE(r.message);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.stopped);
  EXPECT_NE(r.stop_reason.find("not in the perceived world"), std::string::npos) << r.stop_reason;
  ASSERT_GE(r.planned_steps.size(), 3u);
  EXPECT_EQ(replans, static_cast<int>(r.planned_steps.size()));
  // It walked up to the edge of the floor, no step beyond it, and stands there cleanly.
  double x_max = -INFINITY;
  for (const auto& s : r.planned_steps)
    if (s.executed) {
      x_max = std::max(x_max, s.params.target.position.x());
      EXPECT_LT(s.params.target.position.x(), 2.0);
    }
  EXPECT_GT(x_max, 1.4);
  EXPECT_LT(r.goal_error, 0.01);
  EXPECT_TRUE(r.zmp_inside) << r.min_zmp_margin;
  EXPECT_FALSE(r.limit_exceeded);
  std::filesystem::remove_all(dir);
}

// The standing soles are known free by contact: a perceived cover reaching into one is shrunk
// until it clears the sole's slab (dropped when its skeleton is inside), the planner then plans
// from the stance instead of refusing it, and a cover that does not reach the feet is untouched.
TEST(WorldFromSnapshot, CoversReachingIntoAStandingSoleAreShrunkToClearIt) {
  Flat f;
  const pl::FootGeometry& foot = f.w.walkingConfig().foot;
  const pl::Foothold& left = f.start.left;
  overstep::model::WorldSnapshot snap;
  overstep::model::StepSurface floor;
  floor.id = 1;
  floor.polygon = {{-1.0, -1.5, 0.0}, {3.0, -1.5, 0.0}, {3.0, 1.5, 0.0}, {-1.0, 1.5, 0.0}};
  snap.surfaces = {floor};
  const double toe = left.position.x() + foot.toe_length;
  overstep::model::Obstacle bar;  // a bar across, 5 cm ahead of the left toe, its cover 8 cm thick
  bar.id = 7;
  bar.parts = {overstep::model::Ssv::line({toe + 0.05, left.position.y() - 0.3, 0.05}, {toe + 0.05, left.position.y() + 0.3, 0.05}, 0.08)};
  overstep::model::Obstacle blob;  // its skeleton inside the left sole's slab
  blob.id = 8;
  blob.parts = {overstep::model::Ssv::point({left.position.x(), left.position.y(), 0.02}, 0.05)};
  overstep::model::Obstacle far;
  far.id = 9;
  far.parts = {overstep::model::Ssv::point({2.0, 0.8, 0.1}, 0.1)};
  snap.obstacles = {bar, blob, far};

  rt::World w = rt::worldFromSnapshot(snap, f.start, foot);
  ASSERT_EQ(w.obstacles.size(), 2u);  // the blob is gone
  EXPECT_EQ(w.obstacles[0].id, 7u);
  EXPECT_EQ(w.obstacles[1].id, 9u);
  ASSERT_EQ(w.obstacles[0].parts.size(), 1u);
  const double r = w.obstacles[0].parts[0].radius;
  EXPECT_GT(r, 0.0);
  EXPECT_LT(r, 0.08);
  EXPECT_EQ(w.obstacles[1].parts[0].radius, 0.1);
  EXPECT_EQ(w.control_obstacles.size(), 2u);
  EXPECT_EQ(w.control_obstacles[0].parts[0].radius, r);
  // Calling it again changes nothing: the covers clear the soles.
  EXPECT_EQ(rt::clearStandingSoles(w, f.start, foot), 0);

  // The planner plans from that stance (as the step runtime asks it: the feet stand there).
  rt::WalkPipeline p(options("flat_floor"), std::move(w));
  const pl::FootstepPlan plan = p.planFootsteps(f.start, pl::FootstepGoal::pose(2.0, 0.0, 0.0), 600.0, {}, true);
  EXPECT_TRUE(plan.ok()) << pl::toString(plan.status) << ": " << plan.message;
}
