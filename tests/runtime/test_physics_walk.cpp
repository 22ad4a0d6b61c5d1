// Walks on the physics backend (sim/mujoco_robot.hpp, issue #18), judged by the physics judge
// (sim::judgePhysics): the robot must not fall. Before the servo's effort limit bounded its whole
// PD torque, flat_floor fell at 2.75 s in the first step (BENCHMARKS.md "Physics in the loop").
#include <gtest/gtest.h>

#include "planning/gait_fixture.hpp"
#include "overstep/runtime/walk_report.hpp"

namespace {

/// Three steps on flat_floor to x = 1.2 m on the physics backend, load-independent budgets.
overstep::runtime::WalkOptions flatWalk() {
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
  return o;
}

// The stabilised walk (control.yaml `stabilizer:`, what the robot runs) passes the whole judge:
// no fall, no slip or landing beyond the limits, the measured CoP inside the support polygon of the
// feet in contact by their F/T sensors, contact forces in bounds. Without the stabilisation the
// robot falls at 4.71 s: it ends the closing step on its left toe and rolls over it (BENCHMARKS.md).
TEST(PhysicsWalk, FlatFloorThreeStepsDoNotFall) {
  overstep::runtime::WalkOptions o = flatWalk();
  const overstep::runtime::WalkReport r = overstep::runtime::runWalk(o);
  ASSERT_TRUE(r.physics) << r.message;
  EXPECT_TRUE(r.stabilized);
  const auto& v = r.physics_verdict;
  SCOPED_TRACE(v.message);
  EXPECT_TRUE(v.ok);
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_FALSE(v.fell);
  EXPECT_GT(v.duration, 5.0);             // the whole walk and its settling were simulated
  EXPECT_LT(v.max_inclination, 0.05);     // 0.009 rad measured
  EXPECT_GE(v.touchdowns, 4);             // the steps landed on new footholds
  EXPECT_LT(v.max_landing_error, 0.02);   // 3.3 mm measured
  EXPECT_LT(v.max_force_ratio, 1.5);      // 1.05 x body weight measured
}

// A robot that falls ends the walk. The fallen robot's joints leave their range, the safety
// filter latches its e-stop and the loop's reference clock stands still; in simulated time the
// step runtime used to advance that frozen clock towards a boundary it never reached (the walk
// ran for hours). Now it ends, Stopped (halted), with the physics verdict's fall.
TEST(PhysicsWalk, AFallenRobotEndsTheWalk) {
  overstep::runtime::WalkOptions o = flatWalk();
  o.physics.stiffness = 1.0;  // limp servos: the robot collapses at once
  o.physics.damping = 0.5;
  o.physics_trace = true;
  const overstep::runtime::WalkReport r = overstep::runtime::runWalk(o);
  ASSERT_TRUE(r.physics) << r.message;
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.physics_verdict.fell) << r.physics_verdict.message;
  EXPECT_NE(r.message.find("fell"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("e-stop"), std::string::npos) << r.message;
  // It ended soon after the fall: the physics ran for a few seconds, not the 120 s its sample
  // buffer holds (one sample per control cycle).
  EXPECT_LT(r.physics_samples.size(), 8000u);
}

}  // namespace
