#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "overstep/perception/pipeline.hpp"
#include "percep_fixture.hpp"

namespace overstep::perception {
namespace {

using test::RenderedScene;
using test::sceneYaml;

PipelineParams syncParams() {
  PipelineParams p;
  p.fusion.threaded = false;  // deterministic
  return p;
}

TEST(Pipeline, FlatFloorOneSurfaceNoObstacle) {
  RenderedScene rs(sceneYaml("  []\n"));
  Pipeline pl(syncParams());
  WorldSnapshot snap;
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(pl.process(rs.frame(static_cast<std::uint64_t>(i), 0, 0), snap), FrameStatus::Ok);
    ASSERT_EQ(pl.regions().size(), 1u);
    const SurfaceRegion& r = pl.regions()[0];
    EXPECT_LT(std::acos(std::min(1.0, r.normal.z())) * 180 / M_PI, 2.0);
    EXPECT_NEAR(r.heightAt(r.centroid.x(), r.centroid.y()), 0.0, 0.01);
    EXPECT_TRUE(pl.detections().empty()) << "frame " << i << ": " << pl.detections().size() << " phantoms";
  }
  EXPECT_EQ(snap.version, 5u);
  ASSERT_EQ(snap.surfaces.size(), 1u);
  EXPECT_TRUE(snap.obstacles.empty());
}

TEST(Pipeline, BoxOnFloorDetectedEnclosedAndExtendedToFloor) {
  RenderedScene rs(sceneYaml("  - {type: box, name: b, centre: [1.6, 0.1], size: [0.3, 0.4, 0.2]}\n"));
  Pipeline pl(syncParams());
  WorldSnapshot snap;
  std::uint32_t id = 0;
  for (int i = 0; i < 4; ++i) {
    ASSERT_EQ(pl.process(rs.frame(static_cast<std::uint64_t>(i), 0, 0), snap), FrameStatus::Ok);
    ASSERT_EQ(pl.detections().size(), 1u) << "frame " << i;
    const Detection& d = pl.detections()[0];
    for (const auto& x : pl.detectionPoints(0)) ASSERT_TRUE(enclosed(d.parts, x.cast<double>())) << x.transpose();
    double lowest = 1e9;
    for (const auto& s : d.parts)
      for (int k = 0; k < s.pointCount(); ++k) lowest = std::min(lowest, s.p[static_cast<std::size_t>(k)].z() - s.radius);
    EXPECT_LT(lowest, 0.01);
    if (i == 0) id = d.track_id;
    EXPECT_EQ(d.track_id, id);
  }
  ASSERT_EQ(snap.obstacles.size(), 1u);
  double vol = 0;
  for (const auto& s : snap.obstacles[0].parts) vol += ssvVolume(s);
  EXPECT_LT(vol, 4.0 * 0.3 * 0.4 * 0.2) << "over-large cover";
}

TEST(Pipeline, LowObstacleSurvivesSurfaceRemoval) {
  RenderedScene rs(sceneYaml("  - {type: box, name: low, centre: [1.3, 0.0], size: [0.25, 0.25, 0.035]}\n"));
  Pipeline pl(syncParams());
  WorldSnapshot snap;
  ASSERT_EQ(pl.process(rs.frame(0, 0, 0), snap), FrameStatus::Ok);
  ASSERT_GE(pl.detections().size(), 1u);
  const Detection& d = pl.detections()[0];
  EXPECT_NEAR(d.centroid.x(), 1.3, 0.15);
  EXPECT_NEAR(d.centroid.y(), 0.0, 0.15);
}

TEST(Pipeline, FrameWithoutPoseIsSkipped) {
  RenderedScene rs(sceneYaml("  []\n"));
  Pipeline pl(syncParams());
  WorldSnapshot snap;
  RgbdFrame f = rs.frame(0, 0, 0);
  f.has_pose = false;
  EXPECT_EQ(pl.process(f, snap), FrameStatus::NoPose);
  f.has_pose = true;
  f.depth.resize(10);
  EXPECT_EQ(pl.process(f, snap), FrameStatus::BadFrame);
  EXPECT_EQ(snap.version, 0u);
}

TEST(FrameSlot, LatestWinsAndDropsAreCounted) {
  FrameSlot slot;
  for (std::uint64_t i = 0; i < 5; ++i) {
    RgbdFrame f;
    f.sequence = i;
    slot.push(f);
  }
  RgbdFrame out;
  ASSERT_TRUE(slot.pop(out, std::chrono::milliseconds(10)));
  EXPECT_EQ(out.sequence, 4u);
  EXPECT_EQ(slot.dropped(), 4u);
  EXPECT_FALSE(slot.pop(out, std::chrono::milliseconds(1)));
  slot.close();
  EXPECT_FALSE(slot.pop(out, std::chrono::milliseconds(1000)));
}

TEST(PerceptionRunner, PublishesVersionedSnapshots) {
  RenderedScene rs(sceneYaml("  - {type: box, name: b, centre: [1.6, 0.0], size: [0.3, 0.3, 0.3]}\n"));
  Pipeline pl(syncParams());
  SnapshotChannel ch;
  PerceptionRunner runner(pl, ch);
  runner.start();
  for (std::uint64_t i = 0; i < 3; ++i) {
    RgbdFrame f = rs.frame(i, 0, 0);
    runner.input().push(f);
    // Wait (bounded) until this frame is taken so nothing is dropped.
    for (int k = 0; k < 500 && ch.published() < i + 1; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  runner.stop();
  ASSERT_EQ(ch.published(), 3u);
  WorldSnapshotPtr s = ch.latest();
  ASSERT_TRUE(s);
  EXPECT_EQ(s->version, 3u);
  EXPECT_EQ(s->frame_sequence, 2u);
  EXPECT_EQ(s->format_version, WorldSnapshot::kFormatVersion);
}

TEST(PipelineParams, YamlRoundTripAndErrors) {
  PipelineParams p;
  p.surfaces.max_tilt_deg = 12.5;
  p.fusion.enabled = false;
  p.obstacles.min_points = 7;
  const PipelineParams q = parsePipelineParams(toYaml(p));
  EXPECT_DOUBLE_EQ(q.surfaces.max_tilt_deg, 12.5);
  EXPECT_FALSE(q.fusion.enabled);
  EXPECT_EQ(q.obstacles.min_points, 7);
  try {
    parsePipelineParams("surfaces:\n  max_tilt: 10\n", "p.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("p.yaml:2:3: surfaces.max_tilt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("max_tilt_deg"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parsePipelineParams("surfacs: {}\n"), std::runtime_error);
  EXPECT_THROW(parsePipelineParams("projection: {stride: two}\n"), std::runtime_error);
  EXPECT_THROW(parsePipelineParams("projection: {stride: 0}\n"), std::runtime_error);
  EXPECT_NO_THROW(parsePipelineParams(""));
}

}  // namespace
}  // namespace overstep::perception
