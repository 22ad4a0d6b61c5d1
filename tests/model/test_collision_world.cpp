// CollisionWorld: the broadphase answers exactly what brute force answers (200 random obstacles),
// updates/removals by id, rejected input leaves the world unchanged, queries do not allocate.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <tuple>

#include "overstep/model/collision_world.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;
using om::Ssv;
using om::Vec3;

namespace {

struct Rng {
  std::mt19937_64 g{777};
  double uni(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(g); }
  Vec3 vec(double s) { return Vec3(uni(-s, s), uni(-s, s), uni(-s, s)); }
  int integer(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(g); }
};

Ssv randomPart(Rng& rng, const Vec3& centre) {
  const double r = rng.uni(0.01, 0.15);
  switch (rng.integer(0, 2)) {
    case 0:
      return Ssv::point(centre + rng.vec(0.1), r);
    case 1:
      return Ssv::line(centre + rng.vec(0.3), centre + rng.vec(0.3), r);
    default:
      return Ssv::triangle(centre + rng.vec(0.3), centre + rng.vec(0.3), centre + rng.vec(0.3), r);
  }
}

om::Obstacle randomObstacle(Rng& rng, std::uint32_t id) {
  om::Obstacle o;
  o.id = id;
  const Vec3 c(rng.uni(-4, 4), rng.uni(-4, 4), rng.uni(0, 2));
  const int n = rng.integer(1, 3);
  for (int i = 0; i < n; ++i) o.parts.push_back(randomPart(rng, c));
  return o;
}

using Key = std::tuple<std::uint32_t, std::uint32_t>;

std::vector<om::Obstacle> populate(om::CollisionWorld& w, Rng& rng, int n) {
  std::vector<om::Obstacle> obs;
  for (int i = 0; i < n; ++i) {
    obs.push_back(randomObstacle(rng, static_cast<std::uint32_t>(1000 + 7 * i)));
    EXPECT_EQ(w.setObstacle(obs.back()), om::WorldUpdate::Added);
  }
  return obs;
}

}  // namespace

TEST(CollisionWorld, BroadphaseMatchesBruteForceOn200Obstacles) {
  Rng rng;
  om::CollisionWorld world;
  const auto obs = populate(world, rng, 200);
  EXPECT_EQ(world.obstacleCount(), 200u);
  std::size_t parts = 0;
  for (const auto& o : obs) parts += o.parts.size();
  EXPECT_EQ(world.partCount(), parts);

  std::vector<om::WorldPartRef> refs(1000);
  std::vector<om::WorldHit> hits(1000);
  int nonempty = 0;
  for (int k = 0; k < 300; ++k) {
    const Vec3 c(rng.uni(-4.5, 4.5), rng.uni(-4.5, 4.5), rng.uni(-0.5, 2.5));
    const Ssv probe = randomPart(rng, c);
    const double margin = rng.uni(0.0, 0.6);

    // AABB query
    Vec3 lo, hi;
    om::aabb(probe, lo, hi);
    lo.array() -= margin;
    hi.array() += margin;
    std::set<Key> expect_box, got_box;
    for (const auto& o : obs)
      for (std::size_t i = 0; i < o.parts.size(); ++i) {
        Vec3 plo, phi;
        om::aabb(o.parts[i], plo, phi);
        if ((plo.array() <= hi.array()).all() && (phi.array() >= lo.array()).all())
          expect_box.insert({o.id, static_cast<std::uint32_t>(i)});
      }
    const std::size_t nb = world.queryAabb(lo, hi, refs);
    ASSERT_LE(nb, refs.size());
    for (std::size_t i = 0; i < nb; ++i) {
      got_box.insert({refs[i].obstacle_id, refs[i].part});
      EXPECT_EQ(refs[i].ssv, &world.findObstacle(refs[i].obstacle_id)->parts[refs[i].part]);
    }
    EXPECT_EQ(got_box, expect_box);
    EXPECT_EQ(nb, expect_box.size());

    // Parts within a margin
    std::set<Key> expect_near, got_near;
    double brute_min = INFINITY;
    Key brute_key{};
    for (const auto& o : obs)
      for (std::size_t i = 0; i < o.parts.size(); ++i) {
        const double d = om::distance(probe, o.parts[i]).distance;
        if (d <= margin) expect_near.insert({o.id, static_cast<std::uint32_t>(i)});
        if (d < brute_min) {
          brute_min = d;
          brute_key = {o.id, static_cast<std::uint32_t>(i)};
        }
      }
    const std::size_t nn = world.partsNear(probe, margin, hits);
    for (std::size_t i = 0; i < nn; ++i) {
      got_near.insert({hits[i].obstacle_id, hits[i].part});
      EXPECT_LE(hits[i].distance.distance, margin);
    }
    EXPECT_EQ(got_near, expect_near);
    if (!expect_near.empty()) ++nonempty;

    // Minimum distance (unbounded, and bounded)
    om::WorldHit best;
    ASSERT_TRUE(world.minimumDistance(probe, best));
    EXPECT_DOUBLE_EQ(best.distance.distance, brute_min);
    EXPECT_EQ(Key(best.obstacle_id, best.part), brute_key);
    om::WorldHit bounded;
    EXPECT_EQ(world.minimumDistance(probe, bounded, 0.2), brute_min < 0.2);
  }
  EXPECT_GT(nonempty, 30);
}

TEST(CollisionWorld, UpdateReplaceRemoveById) {
  Rng rng;
  om::CollisionWorld world;
  populate(world, rng, 50);
  const Ssv probe = Ssv::point(Vec3(20, 0, 0), 0.1);
  om::WorldHit hit;
  ASSERT_TRUE(world.minimumDistance(probe, hit));
  EXPECT_GT(hit.distance.distance, 10.0);

  // Move obstacle 1000 next to the probe: replaced, the query sees it.
  om::Obstacle moved{1000, {Ssv::line(Vec3(20, 0, 0.5), Vec3(20, 1, 0.5), 0.1)}};
  EXPECT_EQ(world.setObstacle(moved), om::WorldUpdate::Replaced);
  EXPECT_EQ(world.obstacleCount(), 50u);
  ASSERT_TRUE(world.minimumDistance(probe, hit));
  EXPECT_EQ(hit.obstacle_id, 1000u);
  EXPECT_NEAR(hit.distance.distance, 0.3, 1e-12);

  // Invalid input is rejected as a whole; the world is unchanged.
  om::Obstacle bad{1000, {Ssv::point(Vec3(20, 0, 0), 0.1), Ssv::point(Vec3(NAN, 0, 0), 0.1)}};
  EXPECT_EQ(world.setObstacle(bad), om::WorldUpdate::Rejected);
  EXPECT_EQ(world.setObstacle(om::Obstacle{5, {}}), om::WorldUpdate::Rejected);
  EXPECT_EQ(world.setObstacle(om::Obstacle{6, {Ssv::point(Vec3::Zero(), -1.0)}}), om::WorldUpdate::Rejected);
  EXPECT_EQ(world.findObstacle(5), nullptr);
  ASSERT_NE(world.findObstacle(1000), nullptr);
  EXPECT_EQ(world.findObstacle(1000)->parts.size(), 1u);
  ASSERT_TRUE(world.minimumDistance(probe, hit));
  EXPECT_NEAR(hit.distance.distance, 0.3, 1e-12);

  // Remove it: gone from queries.
  const std::size_t parts_before = world.partCount();
  EXPECT_TRUE(world.removeObstacle(1000));
  EXPECT_FALSE(world.removeObstacle(1000));
  EXPECT_EQ(world.partCount(), parts_before - 1);
  ASSERT_TRUE(world.minimumDistance(probe, hit));
  EXPECT_NE(hit.obstacle_id, 1000u);
  EXPECT_GT(hit.distance.distance, 10.0);

  // Ids ascending; copies are deep and independent.
  const auto ids = world.obstacleIds();
  EXPECT_TRUE(std::is_sorted(ids.begin(), ids.end()));
  om::CollisionWorld copy = world;
  EXPECT_TRUE(copy.removeObstacle(ids[0]));
  EXPECT_EQ(copy.obstacleCount() + 1, world.obstacleCount());
  om::WorldHit h1, h2;
  ASSERT_TRUE(world.minimumDistance(Ssv::point(Vec3(0, 0, 1), 0.1), h1));
  ASSERT_TRUE(om::CollisionWorld(world).minimumDistance(Ssv::point(Vec3(0, 0, 1), 0.1), h2));
  EXPECT_EQ(h1.distance.distance, h2.distance.distance);

  world.clearObstacles();
  EXPECT_EQ(world.partCount(), 0u);
  EXPECT_FALSE(world.minimumDistance(probe, hit));
  std::vector<om::WorldPartRef> refs(4);
  EXPECT_EQ(world.queryAabb(Vec3::Constant(-100), Vec3::Constant(100), refs), 0u);
}

TEST(CollisionWorld, SmallBufferReportsTotalCount) {
  Rng rng;
  om::CollisionWorld world;
  populate(world, rng, 100);
  std::vector<om::WorldPartRef> all(1000), few(3);
  const std::size_t n_all = world.queryAabb(Vec3::Constant(-10), Vec3::Constant(10), all);
  EXPECT_EQ(n_all, world.partCount());
  EXPECT_EQ(world.queryAabb(Vec3::Constant(-10), Vec3::Constant(10), few), n_all);
  std::vector<om::WorldHit> hits(2);
  EXPECT_EQ(world.partsNear(Ssv::point(Vec3::Zero(), 0.0), 100.0, hits), n_all);
}

TEST(CollisionWorld, StepSurfaces) {
  om::CollisionWorld world;
  om::StepSurface s{3, Vec3(0, 0, 2), 0.2, {Vec3(0, 0, 0.1), Vec3(1, 0, 0.1), Vec3(1, 1, 0.1)}};
  EXPECT_EQ(world.setSurface(s), om::WorldUpdate::Added);
  ASSERT_NE(world.findSurface(3), nullptr);
  EXPECT_NEAR(world.findSurface(3)->normal.norm(), 1.0, 1e-15);  // normalised
  EXPECT_NEAR(world.findSurface(3)->offset, 0.1, 1e-15);
  s.offset = 0.4;
  EXPECT_EQ(world.setSurface(s), om::WorldUpdate::Replaced);
  EXPECT_EQ(world.surfaces().size(), 1u);
  om::StepSurface bad = s;
  bad.polygon.resize(2);
  EXPECT_EQ(world.setSurface(bad), om::WorldUpdate::Rejected);
  bad = s;
  bad.normal = Vec3::Zero();
  EXPECT_EQ(world.setSurface(bad), om::WorldUpdate::Rejected);
  EXPECT_NEAR(world.findSurface(3)->offset, 0.2, 1e-15);
  EXPECT_TRUE(world.removeSurface(3));
  EXPECT_FALSE(world.removeSurface(3));
  EXPECT_TRUE(world.surfaces().empty());
}

TEST(CollisionWorld, QueriesDoNotAllocate) {
  Rng rng;
  om::CollisionWorld world;
  populate(world, rng, 150);
  std::vector<om::WorldPartRef> refs(512);
  std::vector<om::WorldHit> hits(512);
  std::vector<Ssv> probes;
  for (int i = 0; i < 50; ++i) probes.push_back(randomPart(rng, Vec3(rng.uni(-4, 4), rng.uni(-4, 4), 1.0)));
  std::size_t total = 0;
  overstep::test::AllocationCounter counter;
  for (const Ssv& p : probes) {
    Vec3 lo, hi;
    om::aabb(p, lo, hi);
    total += world.queryAabb(lo, hi, refs);
    total += world.partsNear(p, 0.3, hits);
    om::WorldHit h;
    total += world.minimumDistance(p, h) ? 1u : 0u;
  }
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_GT(total, 0u);
  EXPECT_GT(world.treeHeight(), 0);
}
