// Walks on the physics backend (sim/mujoco_robot.hpp, issue #18), judged by the physics judge
// (sim::judgePhysics): the robot must not fall. Before the servo's effort limit bounded its whole
// PD torque, flat_floor fell at 2.75 s in the first step (BENCHMARKS.md "Physics in the loop").
#include <gtest/gtest.h>

#include "planning/gait_fixture.hpp"
#include "overstep/runtime/walk_report.hpp"

namespace {

TEST(PhysicsWalk, FlatFloorThreeStepsDoNotFall) {
  overstep::runtime::WalkOptions o;
  o.scene = gait_test::sourcePath("config/scenes/flat_floor.yaml");
  o.control_file = overstep::runtime::defaultControlFile("lola");
  o.has_goal = true;
  o.goal_x = 1.2;
  o.planner_time_budget = 600.0;
  o.evaluation_time_budget = 100.0;
  o.replan_time_budget = 600.0;
  o.step_budget = 1e6;  // simulated time: never late, however loaded the machine
  o.hardware = "mujoco";
  o.allow_stabilizer = false;  // the servo fix alone
  const overstep::runtime::WalkReport r = overstep::runtime::runWalk(o);
  ASSERT_TRUE(r.physics) << r.message;
  const auto& v = r.physics_verdict;
  SCOPED_TRACE(v.message);
  EXPECT_FALSE(v.fell);
  EXPECT_GT(v.duration, 5.0);             // the whole walk and its settling were simulated
  EXPECT_LT(v.max_inclination, 0.2);      // fell (0.35 rad) at 2.75 s before
  EXPECT_GT(v.min_base_height, 0.75);
  EXPECT_GE(v.touchdowns, 3);             // the steps landed on new footholds
  EXPECT_LT(v.max_force_ratio, 2.0);      // 2.78 x body weight in the old fall
  // Open (BENCHMARKS.md): later landings 16–83 mm off, a 42 mm slip and the CoP outside the
  // polygon in a few samples — the judge's full verdict (v.ok) does not hold yet.
}

}  // namespace
