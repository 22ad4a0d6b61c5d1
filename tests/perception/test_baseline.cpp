#include <gtest/gtest.h>

#include "overstep/perception/baseline_lepp3.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/perception/ssv_fit.hpp"
#include "percep_fixture.hpp"

namespace overstep::perception {
namespace {

TEST(Lepp3Baseline, FindsFloorAndBoxAndReportsAfterEightFrames) {
  test::RenderedScene rs(test::sceneYaml("  - {type: box, name: b, centre: [1.8, 0.0], size: [0.3, 0.3, 0.3]}\n"));
  Lepp3Baseline base;
  Lepp3Result res;
  for (std::uint64_t i = 0; i < 9; ++i) {
    ASSERT_TRUE(base.process(rs.frame(i, 0, 0), res));
    ASSERT_GE(res.surfaces.size(), 1u);
    EXPECT_NEAR(res.surfaces[0].offset, 0.0, 0.02);
    ASSERT_EQ(res.detections.size(), 1u) << "frame " << i;
    const model::Ssv& s = res.detections[0].parts[0];
    EXPECT_NEAR(s.p[0].x(), 1.8, 0.2);
    EXPECT_EQ(res.obstacles.size(), i + 1 >= 8 ? 1u : 0u) << "frame " << i;
  }
  EXPECT_GT(res.timing.total, 0.0);
}

TEST(Lepp3Baseline, FourCentimetreCutHidesAThreeCentimetreObstacleOursKeepsIt) {
  test::RenderedScene rs(test::sceneYaml("  - {type: box, name: low, centre: [1.3, 0.0], size: [0.3, 0.3, 0.03]}\n"));
  Lepp3Baseline base;
  Lepp3Result res;
  PipelineParams p;
  p.fusion.enabled = false;
  Pipeline ours(p);
  WorldSnapshot snap;
  for (std::uint64_t i = 0; i < 3; ++i) {
    const RgbdFrame f = rs.frame(i, 0, 0);
    ASSERT_TRUE(base.process(f, res));
    EXPECT_TRUE(res.detections.empty()) << "frame " << i;
    ASSERT_EQ(ours.process(f, snap), FrameStatus::Ok);
    ASSERT_EQ(ours.detections().size(), 1u) << "frame " << i;
    EXPECT_NEAR(ours.detections()[0].centroid.x(), 1.3, 0.1);
  }
}

TEST(Lepp3Baseline, RejectsFramesWithoutPose) {
  test::RenderedScene rs(test::sceneYaml("  []\n"));
  RgbdFrame f = rs.frame(0, 0, 0);
  f.has_pose = false;
  Lepp3Baseline base;
  Lepp3Result res;
  EXPECT_FALSE(base.process(f, res));
}

}  // namespace
}  // namespace overstep::perception
