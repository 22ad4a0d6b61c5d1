// The planning world replaced between planning calls (WalkPipeline::setWorld) and handed to the
// 1 kHz controller through control::WorldHandover: a pointer swap on the control thread (no
// allocation, no lock), old worlds freed by the planner only after the loop moved on; point 7
// (steppable objects' risers and edges are obstacles, only the support contact is excluded).
// Bounded waits only, no timing assertions.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

#include "overstep/control/collision_costs.hpp"
#include "overstep/control/world_handover.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/sim/scene.hpp"
#include "support/alloc_counter.hpp"
#include "support/build_paths.hpp"

namespace rt = overstep::runtime;
namespace pl = overstep::planning;
namespace ctl = overstep::control;
namespace md = overstep::model;
using namespace std::chrono_literals;

namespace {

std::string scenePath(const char* name) { return std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/" + name; }

rt::WalkOptions options(const char* scene) {
  rt::WalkOptions o;
  o.scene = scenePath(scene);
  o.robot = "lola";
  o.control_file = rt::defaultControlFile(o.robot);
  o.evaluate = false;
  return o;
}

md::Obstacle boxObstacle(std::uint32_t id, double x, double y) {
  md::Obstacle o;
  o.id = id;
  o.parts.push_back(md::Ssv::point(md::Vec3(x, y, 0.2), 0.15));
  return o;
}

std::shared_ptr<const md::CollisionWorld> worldWith(std::uint32_t id) {
  auto w = std::make_shared<md::CollisionWorld>();
  w->setObstacle(boxObstacle(id, 1.0, 0.0));
  return w;
}

}  // namespace

TEST(WorldHandover, RefusesANewWorldUntilTheLoopAdoptedThePreviousOne) {
  ctl::WorldHandover h;
  EXPECT_TRUE(h.taken());
  EXPECT_EQ(h.adopt(), nullptr);
  auto a = worldWith(1), b = worldWith(2), c = worldWith(3);
  ASSERT_TRUE(h.publish(a));
  EXPECT_FALSE(h.taken());
  EXPECT_FALSE(h.publish(b));
  EXPECT_FALSE(h.publish(nullptr));
  EXPECT_EQ(h.adopt(), a.get());
  EXPECT_TRUE(h.taken());
  ASSERT_TRUE(h.publish(b));
  EXPECT_EQ(h.held(), 2u);  // a is in use until the loop adopts b
  EXPECT_EQ(h.adopt(), b.get());
  ASSERT_TRUE(h.publish(c));
  EXPECT_EQ(h.held(), 2u);  // a freed (by the planner, on publish)
  EXPECT_EQ(a.use_count(), 1);
  EXPECT_EQ(h.adopted(), 2u);
}

TEST(WorldHandover, AdoptingAllocatesNothing) {
  ctl::WorldHandover h;
  auto a = worldWith(1), b = worldWith(2);
  ASSERT_TRUE(h.publish(a));
  overstep::test::AllocationCounter counter;
  const md::CollisionWorld* w = h.adopt();
  w = h.adopt();
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_EQ(w, a.get());
  ASSERT_TRUE(h.publish(b));
  overstep::test::AllocationCounter counter2;
  EXPECT_EQ(h.adopt(), b.get());
  EXPECT_EQ(counter2.count(), 0u);
}

// A producer thread publishes worlds as fast as it may while a consumer thread adopts them and
// reads every world it holds: TSan sees the hand-over (and no use after free: ASan).
TEST(WorldHandover, ThreadedProducerAndConsumer) {
  ctl::WorldHandover h;
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> reads{0};
  std::thread consumer([&] {
    std::uint32_t last = 0;
    while (!stop.load(std::memory_order_acquire)) {
      if (const md::CollisionWorld* w = h.adopt()) {
        const auto ids = w->obstacleCount();
        EXPECT_EQ(ids, 1u);
        md::WorldHit hit;
        EXPECT_TRUE(w->minimumDistance(md::Ssv::point(md::Vec3::Zero(), 0.01), hit));
        EXPECT_GE(hit.obstacle_id, last);  // worlds are adopted in order
        last = hit.obstacle_id;
        reads.fetch_add(1, std::memory_order_relaxed);
      }
    }
  });
  std::uint32_t id = 1;
  const auto end = std::chrono::steady_clock::now() + 10s;
  while (id < 200 && std::chrono::steady_clock::now() < end) {
    if (h.publish(worldWith(id))) ++id;
    else std::this_thread::yield();
  }
  stop = true;
  consumer.join();
  EXPECT_EQ(id, 200u);
  EXPECT_GT(reads.load(), 0u);
  EXPECT_LE(h.held(), 2u);
}

// setWorld on the planner thread while the control loop runs on its thread: the controller ends
// up with the new world (it sees the new obstacle), nothing the loop reads is changed under it.
TEST(WalkPipelineWorld, SetWorldReachesTheRunningController) {
  const auto scene = overstep::sim::loadScene(scenePath("flat_floor.yaml"));
  rt::WalkPipeline w(options("flat_floor.yaml"), rt::sceneWorld(scene));
  const pl::Stance st = w.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const auto standing = w.standing(st);
  rt::PatternHandover patterns(w.tasks());
  ASSERT_TRUE(patterns.publish(standing));
  ctl::RtParams rtp;
  auto stage = w.makeControlStage(w.initialPosture(*standing), rtp);
  stage->setReferenceSource(&patterns);
  ASSERT_EQ(stage->activate(nullptr, true), ctl::HardwareStatus::Ok);
  // An obstacle right at the robot's shins: the controller's minimum obstacle distance becomes finite.
  const Eigen::Vector3d mid = 0.5 * (st.left.position + st.right.position);
  for (int round = 0; round < 5; ++round) {
    rt::World world = rt::sceneWorld(scene);
    md::Obstacle o = boxObstacle(1000 + static_cast<std::uint32_t>(round), mid.x() + 0.18, mid.y());
    world.obstacles.push_back(o);
    world.control_obstacles.push_back(o);
    bool handed = w.setWorld(world);
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (!handed && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(1ms);
      handed = w.flushWorld();
    }
    ASSERT_TRUE(handed);
  }
  const auto end = std::chrono::steady_clock::now() + 5s;
  while (!(std::isfinite(stage->stats().min_obstacle_distance)) && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(2ms);
  EXPECT_TRUE(std::isfinite(stage->stats().min_obstacle_distance));
  EXPECT_LT(stage->stats().min_obstacle_distance, 0.1);
  stage->deactivate();
  EXPECT_EQ(w.worldsSet(), 5u);
  EXPECT_LE(w.worldHandover().held(), 2u);
  // And the evaluation's costs see it too (planner thread).
  ctl::CostSet costs = w.costs();
  ASSERT_NE(ctl::obstacleDistances(costs), nullptr);
  EXPECT_EQ(ctl::obstacleDistances(costs)->world()->obstacleCount(), 1u);
}

// The control cycle with a world hand-over attached allocates nothing, also in the cycle that
// adopts a new world.
TEST(WalkPipelineWorld, ControlCycleAdoptingAWorldAllocatesNothing) {
  const auto scene = overstep::sim::loadScene(scenePath("flat_floor.yaml"));
  rt::WalkPipeline w(options("flat_floor.yaml"), rt::sceneWorld(scene));
  const pl::Stance st = w.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const auto standing = w.standing(st);
  rt::PatternHandover patterns(w.tasks());
  ASSERT_TRUE(patterns.publish(standing));
  ctl::RtParams rtp;
  auto stage = w.makeControlStage(w.initialPosture(*standing), rtp);
  stage->setReferenceSource(&patterns);
  ASSERT_EQ(stage->activate(nullptr, false), ctl::HardwareStatus::Ok);
  std::int64_t t = 1'000'000'000;
  for (int k = 0; k < 20; ++k) stage->stepOnce(t += 1'000'000);  // warm up
  rt::World world = rt::sceneWorld(scene);
  md::Obstacle o = boxObstacle(77, st.left.position.x() + 0.2, 0.0);
  world.obstacles.push_back(o);
  world.control_obstacles.push_back(o);
  ASSERT_TRUE(w.setWorld(world));
  std::size_t allocations = 0;
  {
    overstep::test::AllocationCounter counter;
    for (int k = 0; k < 5; ++k) stage->stepOnce(t += 1'000'000);
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_TRUE(std::isfinite(stage->stats().min_obstacle_distance));
  EXPECT_EQ(w.worldHandover().taken(), true);
  stage->deactivate();
}

// Point 7: on the stairs the robot's stance foot stands on a tread (its cover is underneath the
// foot: the support contact, excluded), while the swing leg meets the risers and edges: the
// controller's minimum obstacle distance is finite, and positive for the standing robot.
TEST(WalkPipelineWorld, SteppableObjectsAreControlObstaclesButTheSupportContactIsNot) {
  const auto scene = overstep::sim::loadScene(scenePath("stairs.yaml"));
  const rt::World world = rt::sceneWorld(scene, true);
  EXPECT_EQ(world.control_obstacles.size(), world.obstacles.size());
  EXPECT_TRUE(rt::sceneWorld(scene).control_obstacles.empty());  // ground-truth walks: steppable left out
  rt::WalkPipeline w(options("stairs.yaml"), world);
  // The robot stands on the first tread, facing up the stairs, its toes 5 cm from the next riser.
  const auto& stairs = scene.objects.front();
  ASSERT_EQ(stairs.kind, overstep::sim::ObjectKind::Stairs);
  const md::Vec3 o = stairs.pose.translation();
  const double yaw = std::atan2(stairs.pose.linear()(1, 0), stairs.pose.linear()(0, 0));
  const auto& foot = w.walkingConfig().foot;
  const double along = stairs.run - foot.toe_length - 0.05;
  const md::Vec3 p = o + stairs.pose.linear() * md::Vec3(along, 0.0, 0.0);
  const pl::Stance st = w.standingAt(p.x(), p.y(), yaw, o.z() + stairs.rise);
  const auto standing = w.standing(st);
  const Eigen::VectorXd q = w.initialPosture(*standing);
  ctl::CostSet costs = w.costs();
  ctl::ObstacleDistances* od = ctl::obstacleDistances(costs);
  ASSERT_NE(od, nullptr);
  Eigen::VectorXd d(od->capacity());
  Eigen::MatrixXd g(od->capacity(), q.size());
  const int n = od->evaluate(q, 0.3, d, g);
  ASSERT_GT(n, 0) << "the next riser and tread are within 0.3 m of the feet";
  const double dmin = d.head(n).minCoeff();
  EXPECT_TRUE(std::isfinite(dmin));
  EXPECT_GT(dmin, 0.0) << "the tread the feet stand on is a support contact, not a collision";
}

// Point 7: only the support contact itself is left out. A bar under a sole is support while that
// foot stands (or lands) at the bar's height, and an obstacle when the foot lands elsewhere: a
// bar, an edge or a lower tread under a swinging sole is no longer hidden from the collision cost
// (before, any contact below a sole counted as support, also under a swinging foot).
TEST(WalkPipelineWorld, ABarUnderASwingingSoleIsAnObstacleNotSupport) {
  const auto scene = overstep::sim::loadScene(scenePath("flat_floor.yaml"));
  rt::WalkPipeline w(options("flat_floor.yaml"), rt::sceneWorld(scene));
  const pl::Stance st = w.standingAt(0.0, 0.0, 0.0, 0.0);
  const Eigen::VectorXd q = w.initialPosture(*w.standing(st));
  // A bar across under the left sole, its top 5 mm into it (a sole scraping over it).
  const double r = 0.03;
  const md::Vec3 c(st.left.position.x(), st.left.position.y(), st.left.position.z() - r + 0.005);
  md::Obstacle bar;
  bar.id = 5;
  bar.parts.push_back(md::Ssv::line(c - md::Vec3(0.0, 0.03, 0.0), c + md::Vec3(0.0, 0.03, 0.0), r));  // inside the sole's width
  rt::World world = rt::sceneWorld(scene);
  world.control_obstacles.push_back(bar);
  w.setWorld(world);
  ctl::CostSet costs = w.costs();
  ctl::ObstacleDistances* od = ctl::obstacleDistances(costs);
  ASSERT_NE(od, nullptr);
  Eigen::VectorXd d(od->capacity());
  Eigen::MatrixXd g(od->capacity(), q.size());
  auto minAt = [&] {
    const int n = od->evaluate(q, 0.03, d, g);  // the pairs in contact (the shank is farther)
    return n > 0 ? d.head(n).minCoeff() : std::numeric_limits<double>::infinity();
  };
  const double zl = st.left.position.z(), zr = st.right.position.z(), nan = std::nan("");
  od->setSupportHeights(nan, nan);
  EXPECT_EQ(minAt(), std::numeric_limits<double>::infinity()) << "support height unknown: below a sole is support";
  od->setSupportHeights(zl, zr);
  EXPECT_EQ(minAt(), std::numeric_limits<double>::infinity()) << "the left foot stands at the bar's height";
  od->setSupportHeights(zl, zr - 0.10);
  EXPECT_EQ(minAt(), std::numeric_limits<double>::infinity()) << "the right foot elsewhere: the left still stands";
  od->setSupportHeights(zl - 0.10, zr);
  EXPECT_LT(minAt(), 0.0) << "the left foot lands 10 cm lower: the bar under it is an obstacle";
}

// The pattern says where each foot is supported: its own foothold while it stands, the foothold
// it lands on while it swings (a step up: the higher one), and the controller's reference carries
// it (patternReference).
TEST(WalkPipelineWorld, ThePatternGivesEachFootsSupportHeight) {
  const auto scene = overstep::sim::loadScene(scenePath("flat_floor.yaml"));
  rt::WalkPipeline w(options("flat_floor.yaml"), rt::sceneWorld(scene));
  const pl::Stance st = w.standingAt(0.0, 0.0, 0.0, 0.0);
  const pl::FootstepPlan plan = w.planFootsteps(st, pl::FootstepGoal::pose(0.8, 0.0, 0.0), 600.0);
  ASSERT_TRUE(plan.ok()) << plan.message;
  pl::PatternRequest req;
  req.start = st;
  req.steps.assign(plan.steps.begin(), plan.steps.begin() + 1);
  req.steps[0].target.position.z() += 0.10;
  const pl::WalkingPattern p = w.generatePattern(req);
  const pl::StepTiming& tm = p.timing().front();
  const pl::Foot f = req.steps[0].target.foot, o = pl::other(f);
  EXPECT_NEAR(p.supportHeight(0.5 * (tm.t_begin + tm.t_liftoff), f), st.of(f).position.z(), 1e-12);
  EXPECT_NEAR(p.supportHeight(0.5 * (tm.t_liftoff + tm.t_end), f), st.of(f).position.z() + 0.10, 1e-12);
  EXPECT_NEAR(p.supportHeight(0.5 * (tm.t_liftoff + tm.t_end), o), st.of(o).position.z(), 1e-12);
  EXPECT_NEAR(p.supportHeight(p.duration(), f), st.of(f).position.z() + 0.10, 1e-12);
  ctl::ControlReference ref = ctl::FeedbackController(w.model(), w.tasks(), w.costs(), w.options().feedback).makeReference();
  pl::patternReference(p, 0.5 * (tm.t_liftoff + tm.t_end), w.tasks(), pl::PatternTaskMap::resolve(w.tasks()), ref);
  EXPECT_NEAR(ref.support_z[f == pl::Foot::Left ? 0 : 1], st.of(f).position.z() + 0.10, 1e-12);
}
