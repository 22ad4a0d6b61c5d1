#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "overstep/perception/fusion.hpp"
#include "overstep/perception/pipeline.hpp"
#include "percep_fixture.hpp"

namespace overstep::perception {
namespace {

using Eigen::Vector3d;

// A wall of points at x = wx (y, z in ±0.5) seen from the origin.
std::shared_ptr<FusionInput> wall(double wx, std::int64_t stamp) {
  auto in = std::make_shared<FusionInput>();
  in->stamp_ns = stamp;
  for (double y = -0.5; y <= 0.5; y += 0.02)
    for (double z = -0.5; z <= 0.5; z += 0.02) in->points.emplace_back(static_cast<float>(wx), static_cast<float>(y), static_cast<float>(z));
  in->queries.push_back({7, {model::Ssv::point(Vector3d(2.0, 0, 0), 0.1)}});
  return in;
}

TEST(OctomapFusion, OccupiedWhenSeenFreedWhenSeenThrough) {
  FusionParams p;
  p.threaded = false;
  OctomapFusion f(p);
  FusionOutput o;
  for (int i = 0; i < 3; ++i) o = f.integrate(*wall(2.0, i));
  ASSERT_EQ(o.tracks.size(), 1u);
  EXPECT_GT(o.tracks[0].occupied, 0u);
  EXPECT_EQ(f.occupancy(Vector3d(2.0, 0, 0)), 1);
  EXPECT_EQ(f.occupancy(Vector3d(1.0, 0, 0)), 0);    // on the rays: free
  EXPECT_EQ(f.occupancy(Vector3d(3.0, 0, 0)), -1);   // behind the wall: unknown
  // The wall is gone: rays to a farther wall pass through its space.
  for (int i = 0; i < 12; ++i) o = f.integrate(*wall(3.5, 10 + i));
  EXPECT_EQ(o.tracks[0].occupied, 0u);
  EXPECT_GE(static_cast<int>(o.tracks[0].free), p.min_free_voxels);
  EXPECT_EQ(f.integrated(), 15u);
}

TEST(OctomapFusion, ThreadedLatestWinsAndDropsAreCounted) {
  OctomapFusion f;  // threaded
  f.start();
  for (int i = 0; i < 20; ++i) f.submit(wall(2.0, i));
  // Bounded wait for the worker to catch up (this is not a timing assertion).
  for (int k = 0; k < 1000 && !(f.latest() && f.latest()->stamp_ns == 19); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  f.stop();
  ASSERT_TRUE(f.latest());
  EXPECT_EQ(f.latest()->stamp_ns, 19) << "the newest input is always integrated";
  EXPECT_EQ(f.integrated() + f.dropped(), 20u);
}

TEST(OctomapFusion, PipelineRemovesAnObstacleWhenItsSpaceIsSeenFree) {
  const std::string box = "  - {type: box, name: b, centre: [1.8, 0.0], size: [0.3, 0.3, 0.3]}\n";
  test::RenderedScene with(test::sceneYaml(box)), without(test::sceneYaml("  []\n"));
  PipelineParams p;
  p.fusion.threaded = false;
  p.fusion.every_n_frames = 1;
  p.tracking.max_misses = 1000;  // only the map may remove it
  Pipeline pl(p);
  WorldSnapshot snap;
  std::uint64_t i = 0;
  for (; i < 6; ++i) ASSERT_EQ(pl.process(with.frame(i, 0, 0), snap), FrameStatus::Ok);
  ASSERT_EQ(snap.obstacles.size(), 1u);
  EXPECT_TRUE(snap.obstacle_info[0].map_confirmed);
  int frames_to_clear = -1;
  for (int k = 0; k < 25; ++k, ++i) {
    ASSERT_EQ(pl.process(without.frame(i, 0, 0), snap), FrameStatus::Ok);
    if (snap.obstacles.empty()) { frames_to_clear = k + 1; break; }
  }
  EXPECT_GT(frames_to_clear, 0) << "the obstacle stayed although its space was seen free";
}

}  // namespace
}  // namespace overstep::perception
