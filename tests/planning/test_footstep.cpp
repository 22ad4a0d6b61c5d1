// Footstep planner on the shipped scenes and on hand-built worlds: plans found, every foothold
// supported, collision-free and within reach, stepping over with dz_step from the obstacle height,
// bad input answered with a status, configuration errors with file:line:col and key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "gait_fixture.hpp"

using namespace overstep;
using namespace overstep::planning;
using gait_test::lola;
using gait_test::lolaConfig;

namespace {

model::StepSurface rectSurface(std::uint32_t id, double x0, double x1, double y0, double y1, double z) {
  model::StepSurface s;
  s.id = id;
  s.normal = Eigen::Vector3d::UnitZ();
  s.offset = z;
  s.polygon = {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
  return s;
}

model::Obstacle boxObstacle(std::uint32_t id, double x0, double x1, double y0, double y1, double z0, double z1) {
  // A box covered by one rectangle slab (two triangles) swept by half its thickness.
  const double r = 0.5 * (z1 - z0), zc = 0.5 * (z0 + z1);
  const Eigen::Vector3d a(x0 + r, y0 + r, zc), b(x1 - r, y0 + r, zc), c(x1 - r, y1 - r, zc), d(x0 + r, y1 - r, zc);
  model::Obstacle o;
  o.id = id;
  o.parts = {model::Ssv::triangle(a, b, c, r), model::Ssv::triangle(a, c, d, r)};
  return o;
}

/// Re-checks every step of a plan with fresh queries (no cache): supported, collision-free,
/// within reach of the stance foot; the swing corridor feasible.
void expectValidPlan(const FootstepPlanner& planner, const FootstepPlan& plan) {
  Stance st = plan.start;
  for (std::size_t i = 0; i < plan.steps.size(); ++i) {
    const auto& s = plan.steps[i];
    const Foothold& t = s.target;
    const Foothold& stance = st.of(other(t.foot));
    const auto c = planner.checkFoothold(t.foot, t.position.x(), t.position.y(), t.yaw, stance.position.z());
    EXPECT_TRUE(c.valid()) << "step " << i << ": " << toString(c.verdict);
    EXPECT_GE(c.support_fraction, lolaConfig().foothold.min_support_fraction - 1e-9) << "step " << i;
    EXPECT_NEAR(c.foothold.position.z(), t.position.z(), 1e-9) << "step " << i;
    EXPECT_TRUE(planner.withinReach(stance, t)) << "step " << i;
    const auto sw = planner.checkSwing(st.of(t.foot), t);
    EXPECT_TRUE(sw.feasible) << "step " << i;
    EXPECT_GE(s.dz_step, sw.dz_step - 1e-9) << "step " << i;
    EXPECT_GE(s.t_step, lolaConfig().timing.t_step_min - 1e-9);
    EXPECT_LE(s.t_step, lolaConfig().timing.t_step_max + 1e-9);
    EXPECT_FALSE(s.p_sf.empty());
    st.of(t.foot) = t;
  }
}

Eigen::Vector2d endMid(const FootstepPlan& p) {
  Stance st = p.start;
  for (const auto& s : p.steps) st.of(s.target.foot) = s.target;
  return 0.5 * (st.left.position.head<2>() + st.right.position.head<2>());
}

}  // namespace

TEST(WalkingConfig, ShippedFileLoads) {
  const auto& c = lolaConfig();
  EXPECT_DOUBLE_EQ(c.planner.heuristic_weight, 1.5);
  EXPECT_DOUBLE_EQ(c.pattern.com_height, 0.85);
  EXPECT_DOUBLE_EQ(c.timing.t_step_min, 0.7);
  EXPECT_DOUBLE_EQ(c.timing.t_step_max, 1.2);
}

TEST(WalkingConfig, UnknownKeySuggestsNearest) {
  try {
    parseWalkingConfig("planner:\n  heuristic_wieght: 2.0\n", "w.yaml");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("w.yaml:2:3"), std::string::npos) << m;
    EXPECT_NE(m.find("planner.heuristic_wieght"), std::string::npos) << m;
    EXPECT_NE(m.find("heuristic_weight"), std::string::npos) << m;
  }
}

TEST(WalkingConfig, WrongTypeAndRangeAndCrossField) {
  EXPECT_THROW(parseWalkingConfig("timing:\n  t_step_min: fast\n", "w.yaml"), std::runtime_error);
  try {
    parseWalkingConfig("foothold:\n  min_support_fraction: 1.5\n", "w.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("w.yaml:2:25: foothold.min_support_fraction"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseWalkingConfig("timing: {t_step_min: 1.5, t_step_max: 1.0}\n", "w.yaml"), std::runtime_error);
  EXPECT_THROW(parseWalkingConfig("planner: [1, 2]\n", "w.yaml"), std::runtime_error);
  EXPECT_THROW(parseWalkingConfig("planner: {forward: []}\n", "w.yaml"), std::runtime_error);
  EXPECT_THROW(parseWalkingConfig("a: [\n", "w.yaml"), std::runtime_error);
  EXPECT_THROW(loadWalkingConfig("/nonexistent/walking.yaml"), std::runtime_error);
}

TEST(WalkingConfig, RecedingHorizonKeys) {
  const auto& c = lolaConfig();
  EXPECT_EQ(c.receding.horizon, 3);
  EXPECT_DOUBLE_EQ(c.receding.margin, 0.1);
  EXPECT_DOUBLE_EQ(c.receding.stop_time, 2.0);
  const auto d = parseWalkingConfig("receding:\n  horizon: 2\n  margin: 0.2\n", "w.yaml");
  EXPECT_EQ(d.receding.horizon, 2);
  EXPECT_DOUBLE_EQ(d.receding.margin, 0.2);
  try {
    parseWalkingConfig("receding:\n  horizon: 0\n", "w.yaml");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("w.yaml:2:12: receding.horizon"), std::string::npos) << e.what();
  }
  try {
    parseWalkingConfig("receding:\n  margn: 0.1\n", "w.yaml");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("margin"), std::string::npos) << e.what();
  }
}

TEST(Footstep, SoleGeometry) {
  Foothold f;
  f.position = Eigen::Vector3d(1, 2, 0);
  f.yaw = 0.3;
  const auto p = solePolygon(lolaConfig().foot, f);
  ASSERT_EQ(p.size(), 4u);
  const std::vector<Eigen::Vector2d> big = {{-10, -10}, {10, -10}, {10, 10}, {-10, 10}};
  EXPECT_NEAR(convexIntersectionArea(p, big), lolaConfig().foot.length() * lolaConfig().foot.width, 1e-12);
  const std::vector<Eigen::Vector2d> half = {{1, -10}, {10, -10}, {10, 10}, {1, 10}};
  const double a = convexIntersectionArea(p, half);
  EXPECT_GT(a, 0.0);
  EXPECT_LT(a, lolaConfig().foot.length() * lolaConfig().foot.width);
  // The collision-model foot lies on the sole and inside its outline.
  for (const auto& s : lola().foot) {
    Eigen::Vector3d lo, hi;
    model::aabb(s, lo, hi);
    EXPECT_GT(lo.z(), -0.005);
    EXPECT_GT(lo.x(), -lolaConfig().foot.heel_length - 0.01);
    EXPECT_LT(hi.x(), lolaConfig().foot.toe_length + 0.01);
  }
}

TEST(Footstep, StraightWalkFiveMetres) {
  auto sc = gait_test::scene("flat_floor");
  auto planner = gait_test::plannerFor(sc);
  auto req = gait_test::requestFor(sc);
  req.goal = FootstepGoal::pose(5.0, 0.0, 0.0);
  const auto plan = planner.plan(req);
  ASSERT_EQ(plan.status, PlanStatus::Success) << plan.message;
  expectValidPlan(planner, plan);
  EXPECT_NEAR(endMid(plan).x(), 5.0, lolaConfig().planner.goal_tolerance + 1e-9);
  // Steps of 0.3-0.4 m (paper §5.1.1): every full step (not the first and the closing one).
  Stance st = plan.start;
  int long_steps = 0;
  for (std::size_t i = 0; i < plan.steps.size(); ++i) {
    const auto& t = plan.steps[i].target;
    const auto& stance = st.of(other(t.foot));
    // Step length: the target's advance in the stance foot's frame.
    const double adv = std::cos(stance.yaw) * (t.position.x() - stance.position.x()) +
                       std::sin(stance.yaw) * (t.position.y() - stance.position.y());
    if (i > 0 && i + 1 < plan.steps.size()) {
      EXPECT_GE(adv, 0.3 - 1e-9) << "step " << i;
      EXPECT_LE(adv, 0.4 + 1e-9) << "step " << i;
      ++long_steps;
    }
    st.of(t.foot) = t;
  }
  EXPECT_GE(long_steps, 10);
  EXPECT_GT(plan.stats.expansions, 0);
  EXPECT_GE(plan.stats.passes, 1);
}

TEST(Footstep, StepSequenceOverBoards) {
  auto sc = gait_test::scene("step_sequence");
  auto planner = gait_test::plannerFor(sc);
  const auto plan = planner.plan(gait_test::requestFor(sc));
  ASSERT_EQ(plan.status, PlanStatus::Success) << plan.message;
  expectValidPlan(planner, plan);
  double zmax = 0.0;
  for (const auto& s : plan.steps) zmax = std::max(zmax, s.target.position.z());
  EXPECT_GT(zmax, 0.02);  // steps onto the boards and steps
}

TEST(Footstep, StepsOverComplexObstacle) {
  auto sc = gait_test::scene("complex_obstacle");
  auto planner = gait_test::plannerFor(sc);
  const auto plan = planner.plan(gait_test::requestFor(sc));
  ASSERT_EQ(plan.status, PlanStatus::Success) << plan.message;
  expectValidPlan(planner, plan);
  const auto truth = sc.objectTruth();
  ASSERT_EQ(truth.size(), 1u);
  int over = 0;
  for (const auto& s : plan.steps) {
    if (s.kind != StepKind::StepOver) continue;
    ++over;
    // dz_step from the obstacle height plus the margin (cover >= true height).
    EXPECT_GE(s.dz_step, truth[0].height + lolaConfig().foothold.step_over_margin - 1e-9);
    EXPECT_LE(s.dz_step, truth[0].height + lolaConfig().foothold.step_over_margin + 0.08);
    EXPECT_EQ(s.obstacle_id, truth[0].obstacle_id);
    EXPECT_GE(s.p_sf.size(), 3u);
  }
  EXPECT_GE(over, 1);
}

TEST(Footstep, OntoPlatform) {
  auto sc = gait_test::scene("platform");
  auto planner = gait_test::plannerFor(sc);
  const auto plan = planner.plan(gait_test::requestFor(sc));
  ASSERT_EQ(plan.status, PlanStatus::Success) << plan.message;
  expectValidPlan(planner, plan);
  int up = 0, down = 0, on = 0;
  for (const auto& s : plan.steps) {
    up += s.kind == StepKind::StepUp;
    down += s.kind == StepKind::StepDown;
    on += std::abs(s.target.position.z() - 0.12) < 1e-6;
  }
  EXPECT_GE(up, 1);
  EXPECT_GE(down, 1);
  EXPECT_GE(on, 2);
}

TEST(Footstep, AroundObstaclesInClutteredCourse) {
  auto sc = gait_test::scene("cluttered_course");
  auto planner = gait_test::plannerFor(sc);
  const auto plan = planner.plan(gait_test::requestFor(sc));
  ASSERT_EQ(plan.status, PlanStatus::Success) << plan.message;
  expectValidPlan(planner, plan);
  // No sole overlaps the footprint of an obstacle it does not stand on.
  for (const auto& s : plan.steps) {
    const auto c = planner.checkFoothold(s.target.foot, s.target.position.x(), s.target.position.y(), s.target.yaw,
                                         s.target.position.z());
    EXPECT_GE(c.clearance, lolaConfig().foothold.collision_margin);
  }
  EXPECT_NEAR(endMid(plan).x(), sc.goal.x, lolaConfig().planner.goal_tolerance + 0.1);
}

TEST(Footstep, UpStairs) {
  auto sc = gait_test::scene("stairs");
  auto planner = gait_test::plannerFor(sc);
  auto req = gait_test::requestFor(sc);
  const auto plan = planner.plan(req);
  ASSERT_EQ(plan.status, PlanStatus::Success) << plan.message;
  expectValidPlan(planner, plan);
  double zmax = 0.0;
  for (const auto& s : plan.steps) zmax = std::max(zmax, s.target.position.z());
  EXPECT_NEAR(zmax, 0.48, 1e-6);
}

TEST(Footstep, EmptyWorldIsNoSurfaces) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(2, 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::NoSurfaces);
}

TEST(Footstep, StartInCollision) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {boxObstacle(7, -0.1, 0.2, 0.0, 0.2, 0.0, 0.3)});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(2, 0, 0);
  const auto p = planner.plan(req);
  EXPECT_EQ(p.status, PlanStatus::StartInCollision);
  EXPECT_NE(p.message.find("7"), std::string::npos) << p.message;
}

// A walking robot's committed stance is where its feet are: with start_in_contact a cover
// reaching over a start foot (perception over-approximates) is planned away from, and no step of
// the plan lands in it.
TEST(Footstep, StartInContactPlansAwayFromACoverOverAStartFoot) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  // A low box 1 cm in front of the left toe (toe 0.18 m ahead of the sole centre): within the
  // margin, low enough to be stepped over.
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {boxObstacle(7, 0.19, 0.29, 0.03, 0.2, 0.0, 0.04)});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(2, 0, 0);
  ASSERT_EQ(planner.plan(req).status, PlanStatus::StartInCollision);
  req.start_in_contact = true;
  const auto p = planner.plan(req);
  ASSERT_TRUE(p.ok()) << toString(p.status) << ": " << p.message;
  ASSERT_FALSE(p.steps.empty());
  for (const auto& s : p.steps) {
    const auto c = planner.checkFoothold(s.target.foot, s.target.position.x(), s.target.position.y(), s.target.yaw,
                                         s.target.position.z());
    EXPECT_TRUE(c.valid()) << "step at " << s.target.position.transpose() << ": " << toString(c.verdict);
  }
  // Support is still required of the start feet.
  req.start = standingStance(lolaConfig(), -3, 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::StartUnsupported);
}

TEST(Footstep, StartUnsupported) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, 1, 5, -2, 2, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(2, 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::StartUnsupported);
}

TEST(Footstep, GoalInsideObstacle) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {boxObstacle(3, 1.8, 2.3, -0.3, 0.3, 0.0, 0.6)});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(2, 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::GoalInCollision);
}

TEST(Footstep, GoalOffTheSurfaces) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(9, 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::GoalUnsupported);
}

TEST(Footstep, UnreachableGoalTerminates) {
  // The goal lies on a second floor behind a 1.2 m wide gap: nothing reaches it. The first floor
  // is small (1.5 m x 1 m) so that its whole lattice is exhausted quickly.
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -0.5, 1, -0.5, 0.5, 0), rectSurface(2, 2.2, 4, -1, 1, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(3, 0, 0);
  req.time_budget = 600.0;  // results, not speed: the search space is exhausted long before
  const auto p = planner.plan(req);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  EXPECT_TRUE(p.steps.empty());
}

TEST(Footstep, WallTooHighIsUnreachableAndCapIsPartial) {
  // A 0.5 m wall across the whole (1 m wide) floor.
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -0.5, 4, -0.5, 0.5, 0)}, {boxObstacle(5, 1.5, 1.6, -0.7, 0.7, 0.0, 0.5)});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(3, 0, 0);
  req.time_budget = 600.0;  // results, not speed (ASan needed more than 30 s to exhaust the space)
  const auto p = planner.plan(req);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  req.max_expansions = 5;
  const auto q = planner.plan(req);
  EXPECT_EQ(q.status, PlanStatus::Partial) << q.message;
  EXPECT_LE(q.stats.expansions, 5);
  EXPECT_FALSE(q.steps.empty());
  expectValidPlan(planner, q);
}

TEST(Footstep, LowNarrowObstacleIsSteppedOver) {
  // A 0.08 m high, 0.10 m deep bar across the floor: only stepping over gets past it.
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -1, 4, -1, 1, 0)}, {boxObstacle(9, 1.45, 1.55, -1.2, 1.2, 0.0, 0.08)});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(3, 0, 0);
  req.time_budget = 5.0;
  const auto p = planner.plan(req);
  ASSERT_EQ(p.status, PlanStatus::Success) << p.message;
  expectValidPlan(planner, p);
  int over = 0;
  for (const auto& s : p.steps)
    if (s.kind == StepKind::StepOver) {
      ++over;
      EXPECT_NEAR(s.dz_step, 0.08 + lolaConfig().foothold.step_over_margin, 1e-6);
      EXPECT_EQ(s.obstacle_id, 9);
    }
  EXPECT_EQ(over, 2);
}

// The swing corridor is the area the sole sweeps (issue 12 point 9: walks stopped with "search
// space exhausted after 1 expansions" just past a bar). A bar lying 4 cm behind the lifting heel
// is not in the way of a step forward and to the side, however far the bounding box of its cover
// reaches in the step's frame (the corridor used to be a rectangle along the step whose rear
// corners, widened for the foot's yaw, reached behind the heel, and an obstacle part counted with
// its whole extent); a bar the foot does cross is still stepped over with its height and depth.
TEST(Footstep, SwingCorridorIsTheAreaTheSoleSweeps) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  const auto behind = boxObstacle(5, -0.22, -0.12, -0.8, 0.8, 0.0, 0.07);  // heel at x = -0.08
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {behind});
  const Stance st = standingStance(lolaConfig(), 0, 0, 0);
  Foothold to = st.left;
  to.position = Eigen::Vector3d(0.3, 0.3, 0.0);
  to.yaw = 0.3;
  const SwingCheck sw = planner.checkSwing(st.left, to);
  EXPECT_TRUE(sw.feasible);
  EXPECT_FALSE(sw.step_over) << "obstacle " << sw.obstacle_id << " top " << sw.obstacle_top;
  // From that stance no swing of the left foot is refused for the bar.
  FootstepRequest req;
  req.start = st;
  req.goal = FootstepGoal::pose(1.5, 1.0, 0.6);
  const auto p = planner.plan(req);
  ASSERT_TRUE(p.ok()) << p.message;
  EXPECT_GT(p.stats.root_successors, 0);
  const StepRefusals& r = p.stats.root_refused;
  EXPECT_EQ(r.swing_no_room + r.swing_too_high + r.swing_too_deep, 0) << r.str();

  // A bar across the path, 3 cm beyond the toe and 3 cm before the landing heel: stepped over.
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {boxObstacle(6, 0.21, 0.29, -0.8, 0.8, 0.0, 0.07)});
  Foothold ahead = st.left;
  ahead.position.x() = 0.4;
  const SwingCheck over = planner.checkSwing(st.left, ahead);
  EXPECT_TRUE(over.feasible);
  EXPECT_TRUE(over.step_over);
  EXPECT_EQ(over.obstacle_id, 6);
  EXPECT_NEAR(over.obstacle_top, 0.07, 1e-9);
  EXPECT_NEAR(over.s_begin, 0.21, 1e-9);
  EXPECT_NEAR(over.s_end, 0.29, 1e-9);
  // Moved 4 cm on, under the landing heel, it leaves no room to come down: refused, and why.
  planner.setWorld({rectSurface(1, -2, 5, -2, 2, 0)}, {boxObstacle(6, 0.25, 0.33, -0.8, 0.8, 0.0, 0.07)});
  const SwingCheck tight = planner.checkSwing(st.left, ahead);
  EXPECT_FALSE(tight.feasible);
  EXPECT_EQ(tight.block, SwingCheck::Block::NoRoom);
}

// An unreachable goal says why, in the planner's own words: how many steps from the start were
// refused for what, and the obstacle behind the refusals (here a 0.5 m box 1 cm before the left
// toe: every swing of the left foot, which must move first, would have to pass over it).
TEST(Footstep, UnreachableSaysWhyTheStepsFromTheStartWereRefused) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -0.5, 1.0, -0.6, 0.6, 0)}, {boxObstacle(4, 0.19, 0.4, -0.6, 0.6, 0.0, 0.5)});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.start_in_contact = true;
  req.goal = FootstepGoal::pose(0.8, 0.0, 0.0);
  req.time_budget = 600.0;
  const auto p = planner.plan(req);
  ASSERT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  EXPECT_GT(p.stats.root_successors, 0);
  EXPECT_GT(p.stats.root_refused.total(), 0);
  EXPECT_NE(p.message.find("steps of the left foot from the start"), std::string::npos) << p.message;
  EXPECT_NE(p.message.find("obstacle 4"), std::string::npos) << p.message;
}

namespace {
/// A vertical wall along x at y (both faces within `half` of it), from x0 to x1, 0.6 m high: two
/// vertical triangles swept by `half`, so its distance to a foot beside it is the lateral one.
model::Obstacle wallAlongX(std::uint32_t id, double x0, double x1, double y, double half) {
  model::Obstacle o;
  o.id = id;
  const Eigen::Vector3d a(x0, y, 0.0), b(x1, y, 0.0), c(x1, y, 0.6), d(x0, y, 0.6);
  o.parts = {model::Ssv::triangle(a, b, c, half), model::Ssv::triangle(a, c, d, half)};
  return o;
}
/// The same across y at x, from y0 to y1.
model::Obstacle wallAlongY(std::uint32_t id, double x, double y0, double y1, double half) {
  model::Obstacle o;
  o.id = id;
  const Eigen::Vector3d a(x, y0, 0.0), b(x, y1, 0.0), c(x, y1, 0.6), d(x, y0, 0.6);
  o.parts = {model::Ssv::triangle(a, b, c, half), model::Ssv::triangle(a, c, d, half)};
  return o;
}
/// The lowest clearance (FootholdCheck::clearance) of a plan's footholds.
double minClearance(const FootstepPlanner& planner, const FootstepPlan& p) {
  double m = std::numeric_limits<double>::infinity();
  for (const auto& s : p.steps) {
    const Foothold& t = s.target;
    m = std::min(m, planner.checkFoothold(t.foot, t.position.x(), t.position.y(), t.yaw, t.position.z()).clearance);
  }
  return m;
}
}  // namespace

// Plans keep their footholds off the covers (issue 12 point 9: a plan hugging the collision margin
// dead-ends when the next world grows a cover by a few cm, or the robot stands within the margin and
// every swing is refused). A wall beside the straight path, 3 cm from the left sole: without the
// clearance cost the plan walks along it at 3 cm; with it, the footholds move away.
TEST(Footstep, TheClearanceCostKeepsFootholdsOffTheCovers) {
  const double edge = 0.09 + 0.5 * lolaConfig().foot.width;  // the left sole's outer edge when standing
  const std::vector<model::StepSurface> floor = {rectSurface(1, -1, 4, -1.5, 1.5, 0)};
  const std::vector<model::Obstacle> wall = {wallAlongX(3, 0.9, 2.2, edge + 0.03 + 0.005, 0.005)};
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(2.8, 0.0, 0.0);
  req.time_budget = 600.0;

  WalkingConfig hug = lolaConfig();
  hug.planner.clearance_cost = 0.0;
  FootstepPlanner hugging(hug);  // the sole box: its distance to the wall is the sole's
  hugging.setWorld(floor, wall);
  const auto before = hugging.plan(req);
  ASSERT_TRUE(before.ok()) << before.message;
  FootstepPlanner planner(lolaConfig());  // measures clearances up to clearance_distance
  planner.setWorld(floor, wall);
  EXPECT_LT(minClearance(planner, before), 0.04);

  ASSERT_GT(lolaConfig().planner.clearance_cost, 0.0);
  const auto after = planner.plan(req);
  ASSERT_TRUE(after.ok()) << after.message;
  expectValidPlan(planner, after);
  EXPECT_GT(minClearance(planner, after), 0.06);
  // The price is a few centimetres of detour, not a different route.
  EXPECT_LT(after.steps.size(), before.steps.size() + 3);
}

// A thing within the corridor margin of the lifting sole (which stands there) gets the clearance it
// has to that sole as its margin: a wall 1 cm behind the left heel (a cover a later world grew, the
// foot standing within the margin) no longer blocks every swing of that foot — every corridor used
// to hold it, and the plan ended with "search space exhausted after 1 expansions". The same wall
// 1 cm before the toe still blocks a step forward, which sweeps into it.
TEST(Footstep, AFootLiftsAwayFromWhatLiesBehindIt) {
  FootstepPlanner planner(lolaConfig());  // the sole box: the wall's distance is the sole's
  const Stance st = standingStance(lolaConfig(), 0, 0, 0);
  const double heel = -lolaConfig().foot.heel_length, toe = lolaConfig().foot.toe_length;
  const double half = 0.005;
  planner.setWorld({rectSurface(1, -1, 3, -1, 1, 0)}, {wallAlongY(4, heel - 0.01 - half, 0.0, 0.3, half)});
  Foothold ahead = st.left;
  ahead.position.x() = 0.35;
  const SwingCheck away = planner.checkSwing(st.left, ahead);
  EXPECT_TRUE(away.feasible) << "block " << static_cast<int>(away.block) << " obstacle " << away.obstacle_id;
  EXPECT_FALSE(away.step_over);
  FootstepRequest req;
  req.start = st;
  req.start_in_contact = true;
  req.goal = FootstepGoal::pose(2.0, 0.0, 0.0);
  const auto p = planner.plan(req);
  ASSERT_TRUE(p.ok()) << p.message;
  expectValidPlan(planner, p);
  // In front of the toe it is in the way of a step forward (too high to step over).
  planner.setWorld({rectSurface(1, -1, 3, -1, 1, 0)}, {wallAlongY(4, toe + 0.01 + half, 0.0, 0.3, half)});
  const SwingCheck into = planner.checkSwing(st.left, ahead);
  EXPECT_FALSE(into.feasible);
  EXPECT_EQ(into.block, SwingCheck::Block::TooHigh);
}

// When the scheduled foot finds no plan, the foot that has just landed steps first (a corrective
// step, at planner.repeat_step_cost, flat and slow). The left foot is scheduled; the right one stands
// 0.35 m behind it, so each left step must land within reach of the right foot: on its own spot or
// behind, where a wall stands 1 cm behind its heel (in collision, or beyond it), or just ahead,
// over the edge of a gap. Alone, the left foot cannot move ("search space exhausted after 1 expansions");
// the right foot steps ahead first and the left one then steps over the gap.
TEST(Footstep, TheOtherFootStepsFirstWhenTheScheduledOneCannot) {
  Stance st = standingStance(lolaConfig(), 0, 0, 0);
  st.right.position.x() = -0.35;
  st.next_swing = Foot::Left;
  const double heel = -lolaConfig().foot.heel_length, toe = lolaConfig().foot.toe_length;
  const std::vector<model::StepSurface> floor = {
      rectSurface(1, -1.0, toe + 0.005, 0.0, 0.4, 0),  // the left lane up to the left toe ...
      rectSurface(2, 0.5, 3.0, 0.0, 0.4, 0),           // ... a gap, then on
      rectSurface(3, -1.0, 3.0, -0.4, 0.0, 0)};        // the right lane
  const double half = 0.005;
  const std::vector<model::Obstacle> box = {wallAlongY(5, heel - 0.01 - half, 0.03, 0.4, half)};
  FootstepRequest req;
  req.start = st;
  req.start_in_contact = true;
  req.goal = FootstepGoal::pose(2.0, 0.0, 0.0);
  req.time_budget = 600.0;

  WalkingConfig alternate = lolaConfig();
  alternate.planner.repeat_step_cost = -1.0;
  FootstepPlanner strict(alternate);  // the sole box: the wall's distance is the sole's
  strict.setWorld(floor, box);
  const auto stuck = strict.plan(req);
  ASSERT_EQ(stuck.status, PlanStatus::Unreachable) << stuck.message;
  EXPECT_EQ(stuck.stats.expansions, 1) << stuck.message;

  ASSERT_GE(lolaConfig().planner.repeat_step_cost, 0.0);
  FootstepPlanner planner(lolaConfig());
  planner.setWorld(floor, box);
  const auto p = planner.plan(req);
  ASSERT_TRUE(p.ok()) << p.message;
  ASSERT_GE(p.steps.size(), 2u);
  EXPECT_EQ(p.steps[0].target.foot, Foot::Right);
  EXPECT_DOUBLE_EQ(p.steps[0].toe_angle, 0.0);  // it has just landed: no heel lift
  EXPECT_DOUBLE_EQ(p.steps[0].t_step, lolaConfig().timing.t_step_max);  // the CoM turns back
  EXPECT_EQ(p.steps[1].target.foot, Foot::Left);
  EXPECT_GT(p.steps[1].target.position.x(), 0.5 - heel - 1e-9);  // over the gap
  expectValidPlan(planner, p);
  // Where neither foot can step, the diagnostics name both.
  planner.setWorld({rectSurface(1, -1.0, toe + 0.005, -0.4, 0.4, 0)}, {wallAlongY(5, heel - 0.01 - half, -0.4, 0.4, half)});
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(-0.5, 0.0, 0.0);  // behind the wall
  const auto none = planner.plan(req);
  ASSERT_EQ(none.status, PlanStatus::Unreachable) << none.message;
  EXPECT_NE(none.message.find("steps of the right foot first"), std::string::npos) << none.message;
  // Asked for (the stance leg collided in the evaluation: that leg steps), the first step moves
  // the other foot also where the scheduled one could go; asked for the scheduled one, never.
  planner.setWorld({rectSurface(1, -1, 4, -1.5, 1.5, 0)}, {});
  req.goal = FootstepGoal::pose(2.0, 0.0, 0.0);
  req.first_step = FootstepRequest::FirstStep::Other;
  const auto other_first = planner.plan(req);
  ASSERT_TRUE(other_first.ok()) << other_first.message;
  EXPECT_EQ(other_first.steps.front().target.foot, Foot::Right);
  expectValidPlan(planner, other_first);
  req.first_step = FootstepRequest::FirstStep::Scheduled;
  const auto scheduled = planner.plan(req);
  ASSERT_TRUE(scheduled.ok()) << scheduled.message;
  EXPECT_EQ(scheduled.steps.front().target.foot, Foot::Left);
}

// A perceived low platform (6.5 cm, issue 12): its cover split into two tracks, each under half of
// the top, and the top's polygon reaching 6 cm past the cover (vertices kept out of view). A foot on
// the top rests on the platform: its cover carries the top, it is no obstacle to that foot (it
// was: the top's bounding box had to lie within one cover's box +-8 cm, so the foot collided with
// its own platform). Beside it, on the floor, the cover still is an obstacle.
TEST(Footstep, APerceivedPlatformsSplitCoverCarriesItsTop) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  const double h = 0.065;
  planner.setWorld({rectSurface(1, -0.5, 2.0, -1.0, 1.0, 0), rectSurface(2, 0.5, 1.36, -0.5, 0.5, h)},
                   {boxObstacle(7, 0.5, 0.9, -0.5, 0.5, 0.0, h), boxObstacle(8, 0.9, 1.3, -0.5, 0.5, 0.0, h)});
  for (double x : {0.7, 0.9, 1.1}) {
    const auto c = planner.checkFoothold(Foot::Left, x, 0.1, 0.0, 0.0);
    EXPECT_EQ(c.verdict, FootholdVerdict::Valid) << "x " << x << ": " << toString(c.verdict) << " obstacle "
                                                 << c.obstacle_id << " at " << c.clearance;
    EXPECT_NEAR(c.foothold.position.z(), h, 1e-9);
  }
  Foothold f;
  f.foot = Foot::Left;
  f.position = Eigen::Vector3d(0.9, 0.0, 0.0);
  double inner = 1e9;  // the sole's edge towards the platform, the sole at y = 0
  for (const auto& v : solePolygon(lolaConfig().foot, f)) inner = std::min(inner, v.y());
  const auto beside = planner.checkFoothold(Foot::Left, 0.9, 0.51 - inner, 0.0, 0.0);  // 1 cm beside the cover
  EXPECT_EQ(beside.verdict, FootholdVerdict::Collision) << toString(beside.verdict);
  // A floor with a 2 cm box on it: the floor's polygon is no top of the box, the box stays an obstacle.
  planner.setWorld({rectSurface(1, -0.5, 2.0, -1.0, 1.0, 0)}, {boxObstacle(9, 0.8, 1.0, -0.1, 0.1, 0.0, 0.02)});
  EXPECT_EQ(planner.checkFoothold(Foot::Left, 0.9, 0.0, 0.0, 0.0).verdict, FootholdVerdict::Collision);
}

// A raised surface whose polygon overlaps the sole by a strip narrower than the collision margin
// (a perceived edge's noise) does not refuse the foothold as "surface above"; a deeper overlap does.
TEST(Footstep, SurfaceAboveNeedsMoreThanAMarginOfTheSole) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  Foothold f;
  f.foot = Foot::Left;
  f.position = Eigen::Vector3d(0.0, 0.0, 0.0);
  double toe = -1e9;
  for (const auto& v : solePolygon(lolaConfig().foot, f)) toe = std::max(toe, v.x());
  const double margin = lolaConfig().foothold.collision_margin;
  for (double overlap : {0.5 * margin, 3.0 * margin}) {
    planner.setWorld({rectSurface(1, -0.5, 1.0, -0.6, 0.6, 0), rectSurface(2, toe - overlap, 1.0, -0.6, 0.6, 0.1)}, {});
    const auto c = planner.checkFoothold(Foot::Left, 0.0, 0.0, 0.0, 0.0);
    EXPECT_EQ(c.verdict, overlap < margin ? FootholdVerdict::Valid : FootholdVerdict::SurfaceAbove)
        << "overlap " << overlap << ": " << toString(c.verdict);
  }
}

// Towards a goal the world does not hold (behind the robot, where its camera has not looked: the
// return leg of overstepd's course, issue 12 point 9), a best-effort request walks as near to it
// as the world allows — here it turns round on the floor it knows — instead of refusing the goal;
// and where no step brings the robot nearer it says so.
TEST(Footstep, BestEffortTurnsTowardsAGoalBehindTheRobot) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -0.45, 0.8, -0.7, 0.7, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.start_in_contact = true;
  req.goal = FootstepGoal::pose(-3.0, 0.0, std::numbers::pi);
  req.time_budget = 600.0;
  req.max_expansions = 4000;  // the same partial plan on any machine
  EXPECT_EQ(planner.plan(req).status, PlanStatus::GoalUnsupported);
  req.best_effort = true;
  const auto p = planner.plan(req);
  ASSERT_EQ(p.status, PlanStatus::Partial) << p.message;
  ASSERT_FALSE(p.steps.empty());
  expectValidPlan(planner, p);
  EXPECT_GT(std::abs(wrapAngle(p.steps.back().target.yaw)), 0.5 * std::numbers::pi) << "the plan does not turn round";
  // Nothing nearer: the robot stands at the rear edge of its floor, facing the goal.
  planner.setWorld({rectSurface(1, -0.3, 0.3, -0.4, 0.4, 0)}, {});
  req.start = standingStance(lolaConfig(), 0, 0, std::numbers::pi);
  req.max_expansions = 0;
  const auto q = planner.plan(req);
  EXPECT_EQ(q.status, PlanStatus::Unreachable) << q.message;
  EXPECT_TRUE(q.steps.empty());
  EXPECT_NE(q.message.find("nearer"), std::string::npos) << q.message;
}

TEST(Footstep, NonFiniteRequestIsInvalid) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -1, 4, -1, 1, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::InvalidRequest);
  req.goal = FootstepGoal::velocity(0.3, 0, 0, 0);
  EXPECT_EQ(planner.plan(req).status, PlanStatus::InvalidRequest);
  req.goal = FootstepGoal::pose(2, 0, 0);
  req.start.left.position.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(planner.plan(req).status, PlanStatus::InvalidRequest);
}

TEST(Footstep, AlreadyAtGoal) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -1, 4, -1, 1, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 1, 0, 0);
  req.goal = FootstepGoal::pose(1, 0, 0);
  const auto p = planner.plan(req);
  EXPECT_EQ(p.status, PlanStatus::Success);
  EXPECT_TRUE(p.steps.empty());
}

TEST(Footstep, VelocityGoal) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -1, 8, -2, 2, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::velocity(0.3, 0.0, 0.1, 8);
  req.time_budget = 5.0;
  const auto p = planner.plan(req);
  ASSERT_EQ(p.status, PlanStatus::Success) << p.message;
  expectValidPlan(planner, p);
  EXPECT_LE(p.steps.size(), 10u);
  EXPECT_GT(endMid(p).x(), 0.8);
  EXPECT_GT(endMid(p).y(), 0.0);  // turning left
}

TEST(Footstep, TurnInPlace) {
  FootstepPlanner planner(lolaConfig(), lola().foot);
  planner.setWorld({rectSurface(1, -2, 2, -2, 2, 0)}, {});
  FootstepRequest req;
  req.start = standingStance(lolaConfig(), 0, 0, 0);
  req.goal = FootstepGoal::pose(0, 0, 1.5);
  req.time_budget = 5.0;
  const auto p = planner.plan(req);
  ASSERT_EQ(p.status, PlanStatus::Success) << p.message;
  expectValidPlan(planner, p);
  EXPECT_NEAR(wrapAngle(p.steps.back().target.yaw - 1.5), 0.0, lolaConfig().planner.goal_yaw_tolerance + 1e-9);
}

// Turning round, as overstepd's out-and-back course does at each end: a turn in place and a turn
// followed by 4 m back plan completely on an empty floor, every step valid, the robot turning
// where it stands (no wandering). A single weighted-A* pass (w = 1.5) finds them within a few
// hundred expansions (136 and 663) because the heuristic counts the steps a turn needs on the
// lattice (overstepd's 50 ms budget ran out after 1546 expansions with the former estimate).
TEST(Footstep, TurnRoundInPlaceAndWalkBack) {
  const double pi = 3.14159265358979323846;
  for (const double back : {0.0, 4.0}) {
    SCOPED_TRACE("walk back " + std::to_string(back) + " m");
    // One weighted pass (w = 1.5), the plan the service gets first; the later anytime passes only
    // improve it (bench_planning_footstep measures both).
    WalkingConfig one_pass = lolaConfig();
    one_pass.planner.weight_decrement = 0.0;
    FootstepPlanner planner(one_pass, lola().foot);
    planner.setWorld({rectSurface(1, -10, 10, -10, 10, 0)}, {});
    FootstepRequest req;
    req.start = standingStance(lolaConfig(), 0, 0, 0);
    req.goal = FootstepGoal::pose(-back, 0, pi);
    req.time_budget = 600.0;  // results, not speed
    const auto p = planner.plan(req);
    ASSERT_EQ(p.status, PlanStatus::Success) << p.message;
    expectValidPlan(planner, p);
    const Eigen::Vector2d end = endMid(p);
    EXPECT_LT((end - Eigen::Vector2d(-back, 0.0)).norm(), lolaConfig().planner.goal_tolerance + 0.1);
    EXPECT_NEAR(std::abs(wrapAngle(p.steps.back().target.yaw)), pi, lolaConfig().planner.goal_yaw_tolerance + 1e-9);
    // Turning costs steps: at least 2 pi / (max_yaw_out + max_yaw_in) of them; on the lattice the
    // feet turn by whole yaw bins, two per pair of steps here (0.30 rounds to 2 bins, 0.15 is
    // beyond max_yaw_in): about pi / bin steps, plus those of walking back, not many more.
    const auto& l = lolaConfig().limits;
    const double bin = 2.0 * pi / lolaConfig().planner.yaw_bins;
    EXPECT_GE(static_cast<double>(p.steps.size()), 2.0 * pi / (l.max_yaw_out + l.max_yaw_in) - 1.0);
    EXPECT_LE(static_cast<double>(p.steps.size()), pi / bin + 4.0 + back / 0.4);
    // The midpoint never strays far from the line between start and goal (turning while walking
    // back, the robot takes a U-turn about 0.7 m wide).
    Stance st = p.start;
    for (const auto& s : p.steps) {
      st.of(s.target.foot) = s.target;
      const Eigen::Vector2d mid = 0.5 * (st.left.position + st.right.position).head<2>();
      EXPECT_LT(std::abs(mid.y()), back > 0.0 ? 1.0 : 0.6);
      EXPECT_GT(mid.x(), -back - 0.6);
      EXPECT_LT(mid.x(), 0.6);
    }
    std::printf("turn round, %.0f m back: %zu steps, %d expansions\n", back, p.steps.size(), p.stats.expansions);
    EXPECT_LT(p.stats.expansions, 1000);
  }
}

TEST(Footstep, ReplanFromCommittedStepsAgainstNewWorld) {
  auto sc = gait_test::scene("cluttered_course");
  auto planner = gait_test::plannerFor(sc);
  auto req = gait_test::requestFor(sc);
  const auto first = planner.plan(req);
  ASSERT_EQ(first.status, PlanStatus::Success) << first.message;
  ASSERT_GT(first.steps.size(), 6u);
  // Commit three steps; a new obstacle appears on the old path.
  req.committed.assign(first.steps.begin(), first.steps.begin() + 3);
  const auto& later = first.steps[6].target;
  auto obstacles = sc.obstacles();
  obstacles.push_back(boxObstacle(99, later.position.x() - 0.1, later.position.x() + 0.1, later.position.y() - 0.1,
                                  later.position.y() + 0.1, 0.0, 0.4));
  planner.setWorld(sc.stepSurfaces(), obstacles);
  const auto second = planner.plan(req);
  ASSERT_EQ(second.status, PlanStatus::Success) << second.message;
  EXPECT_TRUE(second.start.of(first.steps[2].target.foot).position.isApprox(first.steps[2].target.position));
  EXPECT_EQ(second.steps.front().target.foot, other(first.steps[2].target.foot));
  expectValidPlan(planner, second);
  for (const auto& s : second.steps) {
    const auto c = planner.checkFoothold(s.target.foot, s.target.position.x(), s.target.position.y(), s.target.yaw,
                                         s.target.position.z());
    EXPECT_NE(c.verdict, FootholdVerdict::Collision);
  }
}

TEST(Footstep, ConfigurationErrorsThrow) {
  WalkingConfig c = lolaConfig();
  c.planner.forward.clear();
  EXPECT_THROW(FootstepPlanner p(c), std::invalid_argument);
  model::Ssv bad = model::Ssv::point(Eigen::Vector3d::Zero(), -1.0);
  EXPECT_THROW(FootstepPlanner p(lolaConfig(), {bad}), std::invalid_argument);
}
