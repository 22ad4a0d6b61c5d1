// The random scene generator: output loads, is reproducible, keeps objects away from the start
// and the goal, leaves a lane along the route that only holds crossable features.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <stdexcept>

#include "overstep/sim/scene.hpp"
#include "overstep/sim/scene_random.hpp"
#include "support/sanitized.hpp"

using namespace overstep::sim;

namespace {

double segmentDistance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / std::max(1e-12, ab.squaredNorm()), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

// Distance from p to a convex polygon (0 inside).
double polygonDistance(const std::vector<Vec2>& poly, const Vec2& p) {
  bool inside = poly.size() >= 3;
  double d = 1e9;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[(i + 1) % poly.size()];
    if ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x() < 0) inside = false;
    d = std::min(d, segmentDistance(p, a, b));
  }
  return inside ? 0.0 : d;
}

// Distance between a convex polygon and a segment (sampled along the segment, 1 cm).
double polygonSegmentDistance(const std::vector<Vec2>& poly, const Vec2& a, const Vec2& b) {
  const int n = std::max(2, static_cast<int>((b - a).norm() / 0.01));
  double d = 1e9;
  for (int k = 0; k <= n; ++k) d = std::min(d, polygonDistance(poly, a + (b - a) * (static_cast<double>(k) / n)));
  for (const auto& q : poly) d = std::min(d, segmentDistance(q, a, b));
  return d;
}

// 12 seeds per difficulty; 2 under the sanitizers (the same code, minutes per seed there).
std::vector<RandomSceneOptions> cases() {
  std::vector<RandomSceneOptions> v;
  const std::uint64_t seeds = overstep::test::kSanitized ? 2 : 12;
  for (auto d : {SceneDifficulty::Easy, SceneDifficulty::Medium, SceneDifficulty::Hard})
    for (std::uint64_t seed = 1; seed <= seeds; ++seed) {
      RandomSceneOptions o;
      o.seed = seed;
      o.difficulty = d;
      v.push_back(o);
    }
  return v;
}

}  // namespace

TEST(RandomScene, ParsesForManySeedsAndDifficulties) {
  for (const auto& o : cases()) {
    RandomSceneLayout lay;
    const std::string y = generateRandomScene(o, &lay);
    SCOPED_TRACE(y);
    Scene s;
    ASSERT_NO_THROW(s = parseScene(y, "generated"));
    EXPECT_FALSE(s.objects.empty());
    EXPECT_GE(lay.route.size(), 2u);
    EXPECT_EQ(s.camera.waypoints.size(), lay.route.size());
    EXPECT_NEAR(s.goal.x, lay.route.back().x, 1e-3);
    EXPECT_NEAR(s.goal.y, lay.route.back().y, 1e-3);
    // The ground truth of every object can be built (SSV covers, footprints, volumes).
    const auto truth = s.objectTruth();
    ASSERT_EQ(truth.size(), s.objects.size());
    for (const auto& t : truth) EXPECT_GT(t.volume, 0.0) << t.name;
    // Every requested kind is there (turns and clutter may vary in count, never to zero here).
    std::set<ObjectKind> kinds;
    for (const auto& ob : s.objects) kinds.insert(ob.kind);
    EXPECT_TRUE(kinds.count(ObjectKind::Box)) << "boxes";
    EXPECT_TRUE(kinds.count(ObjectKind::Platform)) << "platforms";
    EXPECT_TRUE(kinds.count(ObjectKind::Cylinder)) << "bars and cylinders";
    if (o.difficulty != SceneDifficulty::Easy) {
      EXPECT_TRUE(kinds.count(ObjectKind::Stairs)) << "stairs";
    }
    EXPECT_GE(lay.placed_clutter, lay.requested_clutter - 1) << "clutter that did not fit";
  }
}

TEST(RandomScene, SameSeedSameTextOtherSeedOtherScene) {
  RandomSceneOptions a;
  a.seed = 42;
  EXPECT_EQ(generateRandomScene(a), generateRandomScene(a));
  RandomSceneOptions b = a;
  b.seed = 43;
  EXPECT_NE(generateRandomScene(a), generateRandomScene(b));
  RandomSceneOptions c = a;
  c.difficulty = SceneDifficulty::Hard;
  EXPECT_NE(generateRandomScene(a), generateRandomScene(c));
}

TEST(RandomScene, CountsAreHonouredAndZeroIsAnEmptyScene) {
  RandomSceneOptions o;
  o.seed = 7;
  o.boxes = o.bars = o.cylinders = o.balls = o.platforms = o.stairs = o.gaps = 0;
  o.turns = 2;
  RandomSceneLayout lay;
  const Scene s = parseScene(generateRandomScene(o, &lay), "empty");
  EXPECT_TRUE(s.objects.empty());
  EXPECT_EQ(lay.route.size(), 4u);  // start, two corners, goal
  o.boxes = 4;
  o.stairs = 1;  // a flight up, a landing, a flight down
  const Scene t = parseScene(generateRandomScene(o), "some");
  int boxes = 0, stairs = 0, platforms = 0;
  for (const auto& ob : t.objects) {
    boxes += ob.kind == ObjectKind::Box;
    stairs += ob.kind == ObjectKind::Stairs;
    platforms += ob.kind == ObjectKind::Platform;
  }
  EXPECT_EQ(boxes, 4);
  EXPECT_EQ(stairs, 2);
  EXPECT_EQ(platforms, 1);
}

TEST(RandomScene, ObjectsStayAwayFromStartGoalAndClutterOffTheLane) {
  for (const auto& o : cases()) {
    RandomSceneLayout lay;
    const Scene s = parseScene(generateRandomScene(o, &lay), "generated");
    const Vec2 start(s.start.x, s.start.y), goal(s.goal.x, s.goal.y);
    const auto truth = s.objectTruth();
    for (std::size_t k = 0; k < truth.size(); ++k) {
      SCOPED_TRACE(truth[k].name + " seed " + std::to_string(o.seed) + " " + toString(o.difficulty));
      EXPECT_GE(polygonDistance(truth[k].footprint, start), o.clearance - 1e-3);
      EXPECT_GE(polygonDistance(truth[k].footprint, goal), o.clearance - 1e-3);
      // Only what a foot crosses may touch the lane: step surfaces and bars at most 10 cm high.
      const bool crossable = s.objects[k].steppable || truth[k].height <= 0.10 + 1e-6;
      if (crossable) continue;
      for (std::size_t r = 0; r + 1 < lay.route.size(); ++r)
        EXPECT_GE(polygonSegmentDistance(truth[k].footprint, Vec2(lay.route[r].x, lay.route[r].y),
                                         Vec2(lay.route[r + 1].x, lay.route[r + 1].y)),
                  0.5 * o.lane_width - 1e-3);
    }
    // Objects do not overlap each other's footprints (clutter keeps 15 cm apart).
    for (std::size_t a = 0; a < truth.size(); ++a)
      for (std::size_t b = a + 1; b < truth.size(); ++b) {
        if (s.objects[a].steppable && s.objects[b].steppable) continue;  // stairs meet their landing
        bool overlap = false;
        for (const auto& q : truth[a].footprint) overlap |= polygonDistance(truth[b].footprint, q) == 0.0;
        for (const auto& q : truth[b].footprint) overlap |= polygonDistance(truth[a].footprint, q) == 0.0;
        EXPECT_FALSE(overlap) << truth[a].name << " / " << truth[b].name;
      }
  }
}

// Highest solid point above (x, y) below 0.6 m (1 cm resolution), by the objects' inside test.
double solidTop(const Scene& s, double x, double y) {
  double top = s.floor.z;
  for (std::size_t i = 0; i < s.objects.size(); ++i)
    for (double z = s.floor.z + 0.6; z > top; z -= 0.01)
      if (s.insideObject(i, Vec3(x, y, z))) { top = z; break; }
  return top;
}

TEST(RandomScene, RouteHeightProfileIsWalkable) {
  // Along the route the height under the centre line changes by at most a stair rise or a
  // platform edge per 5 cm (no wall), and it is the floor at the start and the goal.
  for (const auto& o : cases()) {
    RandomSceneLayout lay;
    const Scene s = parseScene(generateRandomScene(o, &lay), "generated");
    EXPECT_NEAR(solidTop(s, s.start.x, s.start.y), s.floor.z, 1e-9);
    EXPECT_NEAR(solidTop(s, s.goal.x, s.goal.y), s.floor.z, 1e-9);
    double prev = s.floor.z, highest = s.floor.z;
    for (std::size_t r = 0; r + 1 < lay.route.size(); ++r) {
      const Vec2 a(lay.route[r].x, lay.route[r].y), b(lay.route[r + 1].x, lay.route[r + 1].y);
      const int n = static_cast<int>((b - a).norm() / 0.05);
      for (int k = 0; k <= n; ++k) {
        const Vec2 p = a + (b - a) * (static_cast<double>(k) / std::max(1, n));
        const double h = solidTop(s, p.x(), p.y());
        EXPECT_LE(std::fabs(h - prev), 0.15 + 0.011) << "seed " << o.seed << " at " << p.transpose();
        highest = std::max(highest, h);
        prev = h;
      }
    }
    EXPECT_LE(highest - s.floor.z, 0.5);
    EXPECT_GT(highest - s.floor.z, 0.02) << "nothing to step onto or over on the route";
  }
}

TEST(RandomScene, BadOptionsAreClearErrors) {
  EXPECT_THROW(parseSceneDifficulty("extreme"), std::invalid_argument);
  try {
    parseSceneDifficulty("Hard");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("easy, medium, hard"), std::string::npos);
  }
  RandomSceneOptions o;
  o.lane_width = 0.1;
  EXPECT_THROW(generateRandomScene(o), std::invalid_argument);
  o = {};
  o.boxes = 51;
  EXPECT_THROW(generateRandomScene(o), std::invalid_argument);
}
