// The pattern hand-over of overstepd's walking stage: patterns handed to a running 1 kHz loop
// while it runs, legs planned by the walking pipeline one after the other. Bounded waits only, no
// timing assertions.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "overstep/sim/scene.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "support/wait.hpp"
#include "support/build_paths.hpp"

namespace rt = overstep::runtime;
namespace pl = overstep::planning;
using namespace std::chrono_literals;
using Millis = std::chrono::milliseconds;

namespace {

using overstep::test::waitUntil;

rt::WalkOptions shortWalk() {
  rt::WalkOptions o;
  o.scene = std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/flat_floor.yaml";
  o.robot = "lola";
  o.control_file = rt::defaultControlFile(o.robot);
  o.has_goal = true;
  o.goal_x = 0.6;
  o.evaluate = false;  // the daemon test evaluates; here only the hand-over matters
  return o;
}

/// The flat floor's pipeline, start stance and goal (0.6 m ahead).
struct ShortWalk {
  overstep::sim::Scene scene = overstep::sim::loadScene(shortWalk().scene);
  rt::WalkPipeline w{shortWalk(), rt::sceneWorld(scene)};
  pl::Stance startStance() const {
    return w.standingAt(scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
  }
  pl::FootstepGoal sceneGoal() const { return pl::FootstepGoal::pose(0.6, 0.0, 0.0); }
};

}  // namespace

TEST(PatternHandover, RefusesANewPatternUntilTheLoopTookThePreviousOne) {
  ShortWalk sw;
  rt::WalkPipeline& w = sw.w;
  rt::PatternHandover h(w.tasks());
  const auto a = w.standing(sw.startStance());
  const auto b = w.standing(sw.startStance());
  EXPECT_TRUE(h.taken());  // nothing published yet
  ASSERT_TRUE(h.publish(a));
  EXPECT_FALSE(h.taken());
  EXPECT_FALSE(h.publish(b));  // the loop has not run a cycle
  overstep::control::RtParams rt;
  const auto stage = w.makeControlStage(w.initialPosture(*a), rt);  // not activated
  overstep::control::ControlReference ref = stage->controller().makeReference();
  ASSERT_TRUE(h.reference(0.0, ref));  // a cycle picks `a` up
  EXPECT_TRUE(h.taken());
  EXPECT_EQ(h.patternsStarted(), 1u);
  EXPECT_TRUE(h.publish(b));
  ASSERT_TRUE(h.reference(0.001, ref));
  EXPECT_EQ(h.patternsStarted(), 2u);
  EXPECT_EQ(h.patternsFinished(), 1u);  // `a` was replaced before its end
}

// A leg handed to the loop while it runs is walked to its end; the next one (back to the start)
// follows without stopping the loop.
TEST(PatternHandover, LegsFollowEachOtherWhileTheLoopRuns) {
  ShortWalk sw;
  rt::WalkPipeline& w = sw.w;
  const pl::Stance start = sw.startStance();
  const auto standing = w.standing(start);
  const Eigen::VectorXd q0 = w.initialPosture(*standing);
  rt::PatternHandover h(w.tasks());
  ASSERT_TRUE(h.publish(standing));
  overstep::control::RtParams rt;
  rt.try_realtime = false;
  rt.lock_memory = false;
  auto stage = w.makeControlStage(q0, rt);
  stage->setReferenceSource(&h);
  ASSERT_EQ(stage->activate(nullptr, true), overstep::control::HardwareStatus::Ok);
  ASSERT_TRUE(waitUntil([&] { return h.taken(); }, Millis(5000)));

  const Eigen::Vector3d nan = Eigen::Vector3d::Constant(NAN);
  rt::LegPlan out = w.planLeg(start, sw.sceneGoal(), nan, q0);
  ASSERT_TRUE(out.ok) << out.message;
  ASSERT_GE(out.steps, 1);
  ASSERT_TRUE(h.publish(out.pattern));
  ASSERT_TRUE(waitUntil([&] { return h.idle(); }, Millis(60000)));
  EXPECT_EQ(h.stepsCompleted(), static_cast<std::uint64_t>(out.steps));

  rt::LegPlan back = w.planLeg(out.final_stance, overstep::planning::FootstepGoal::pose(0.0, 0.0, 0.0),
                               out.final_com, out.q_end);
  ASSERT_TRUE(back.ok) << back.message;
  ASSERT_TRUE(h.publish(back.pattern));
  ASSERT_TRUE(waitUntil([&] { return h.idle(); }, Millis(60000)));
  EXPECT_EQ(h.patternsStarted(), 3u);
  EXPECT_EQ(h.stepsCompleted(), static_cast<std::uint64_t>(out.steps + back.steps));
  const auto s = stage->stats();
  EXPECT_TRUE(s.running);
  EXPECT_GT(s.cycles, 0u);
  EXPECT_EQ(s.controller_failures, 0u);
  EXPECT_FALSE(s.estop_latched);
  EXPECT_EQ(stage->deactivate(), overstep::control::HardwareStatus::Ok);
}

