// Perception a robot can walk on (issue 19): no phantoms at range or behind steps, generated
// scenes render and perceive, confirmation latency reported, the accuracy report separates the
// frames before and after an obstacle is published.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "overstep/sim/scene_random.hpp"
#include "overstep/sim/accuracy.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/perception/tracking.hpp"
#include "percep_fixture.hpp"
#include "support/build_paths.hpp"

namespace overstep::perception {
namespace {

using namespace sim;  // the simulated world: scenes, rendering, ground-truth accuracy

sim::Scene shipped(const std::string& name) {
  return sim::loadScene(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/" + name + ".yaml");
}

AccuracyReport perceive(const sim::Scene& scene, std::size_t frames, WorldSnapshot* last = nullptr) {
  test::RenderedScene rs(scene);
  const CameraTrajectory traj = resampleTrajectory(trajectoryFromPath(scene.camera, scene.floor.z), frames);
  PipelineParams p;
  p.fusion.threaded = false;
  Pipeline pl(p);
  AccuracyEvaluator acc(rs.scene);
  WorldSnapshot snap;
  for (std::size_t i = 0; i < traj.size(); ++i) {
    std::mt19937_64 rng(1000 + i);
    RgbdFrame f = renderFrame(*rs.renderer, traj[i].world_T_camera, CameraIntrinsics::xtion(), rs.noise, rng);
    f.sequence = i;
    f.stamp_ns = static_cast<std::int64_t>(traj[i].stamp * 1e9);
    EXPECT_EQ(pl.process(f, snap), FrameStatus::Ok);
    acc.addFrame(f, snap.obstacles, snap.surfaces);
  }
  std::printf("%s", acc.report().summary(scene.name).c_str());
  if (last) *last = snap;
  return acc.report();
}

TEST(NoiseModel, CutHeightFollowsRangeIncidenceAndQuantisation) {
  DepthNoiseModel n;
  const double fx = CameraIntrinsics::xtion().fx;
  EXPECT_GT(n.sigma(3.5, fx), n.sigma(3.5));  // quantisation adds
  EXPECT_NEAR(n.sigma(1.0, 0.0), n.sigma(1.0), 1e-15);
  ObstacleExtractor ex;
  // Near and straight on: the floor is cut at the minimum (low obstacles survive).
  EXPECT_NEAR(ex.cutHeight(0.8, 1.0, fx), ex.params().min_keep_height, 1e-12);
  // Far: the cut grows past the old fixed 3 cm cap, so floor noise at 4 m is floor.
  EXPECT_GT(ex.cutHeight(4.0, 0.4, fx), 0.03);
  EXPECT_GT(ex.cutHeight(4.0, 0.4, fx), ex.cutHeight(3.0, 0.4, fx));
  // Grazing (small |cos| between ray and normal): the axial noise projects less onto the normal.
  EXPECT_LT(ex.cutHeight(3.0, 0.2, fx), ex.cutHeight(3.0, 0.9, fx));
}

SurfaceRegion horizontalRegion(double z, double x0, double x1, double y0, double y1, double tilt = 0.0) {
  SurfaceRegion r;
  r.normal = Eigen::Vector3d(-std::sin(tilt), 0.0, std::cos(tilt));
  r.polygon2d = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  r.offset = r.normal.dot(Eigen::Vector3d(0.5 * (x0 + x1), 0.5 * (y0 + y1), z));
  r.area = (x1 - x0) * (y1 - y0);
  return r;
}

TEST(Phantoms, AFloorPointOutsideEveryPolygonIsNotSupportedByAFarTiltedSurface) {
  // The slabs behind low platforms on generated scenes (3.4–4.1 m, "above their support" by
  // 20–30 cm): floor points a few mm below the floor plane, outside every polygon, went to the
  // largest surface *below* them — a small patch tilted by 10°, whose plane, extended metres away,
  // passed far under them. The fallback support is the largest surface whether the point is above
  // or below it; below it, the point is noise.
  const std::vector<SurfaceRegion> s = {horizontalRegion(0.0, 0.0, 2.0, -1.5, 1.5),
                                        horizontalRegion(0.08, 2.2, 2.5, -0.2, 0.2, -10 * M_PI / 180)};
  const ObstacleExtractor ex;
  double h = 0;
  EXPECT_EQ(ex.support(s, Eigen::Vector3d(3.8, 0.0, -0.004), h), -1);  // just below the floor: noise
  EXPECT_NEAR(h, -0.004, 1e-9);
  EXPECT_EQ(ex.support(s, Eigen::Vector3d(3.8, 0.0, 0.20), h), 0);     // above it, far out: on the floor
  EXPECT_NEAR(h, 0.20, 1e-9);
  EXPECT_EQ(ex.support(s, Eigen::Vector3d(2.35, 0.0, 0.25), h), 1);    // over the patch: the patch
}

TEST(Phantoms, NoneBehindStepsOfTheStepSequence) {
  // Behind the 10 cm step the floor at 3–4 m was published as 2 cm slabs (a tilted patch fitted
  // across the step edge "supported" floor points below it): 10 phantom frames in 60.
  const AccuracyReport r = perceive(shipped("step_sequence"), 60);
  EXPECT_EQ(r.phantoms, 0);
  EXPECT_EQ(r.phantom_frames, 0);
  EXPECT_EQ(r.detectionAfterConfirmation(), 1.0);
  EXPECT_GE(r.enclosureAfterConfirmation(), 0.995);
}

TEST(GeneratedScenes, RenderAndPerceiveWithoutPhantoms) {
  for (std::uint64_t seed : {11u, 12u}) {
    sim::RandomSceneOptions o;
    o.seed = seed;
    const sim::Scene scene = sim::parseScene(sim::generateRandomScene(o), "random");
    // Renderable: from the start, the camera sees floor and objects.
    {
      test::RenderedScene rs(scene);
      const CameraTrajectory traj = trajectoryFromPath(scene.camera, scene.floor.z);
      std::mt19937_64 rng(1);
      RgbdFrame f;
      RenderTruth truth;
      renderFrame(*rs.renderer, traj.front().world_T_camera, CameraIntrinsics::xtion(), rs.noise, rng, f, &truth);
      std::size_t floor = 0, objects = 0;
      for (auto id : truth.object) {
        floor += id == -1;
        objects += id >= 0;
      }
      EXPECT_GT(floor, f.depth.size() / 4) << "seed " << seed;
      EXPECT_GT(objects, 100u) << "seed " << seed;
    }
    const AccuracyReport r = perceive(scene, 24);
    EXPECT_EQ(r.phantom_frames, 0) << "seed " << seed;
    EXPECT_GT(r.required, 10) << "seed " << seed;
    EXPECT_GE(r.detectionAfterConfirmation(), 0.95) << "seed " << seed;
    EXPECT_GE(r.enclosureAfterConfirmation(), 0.995) << "seed " << seed;
  }
}

TEST(Confirmation, LatencyFromFirstDetectionToPublication) {
  TrackingParams p;
  p.confirm_hits = 3;
  ObstacleTracker tr(p);
  const std::int64_t dt = 33'333'333;
  for (int f = 0; f < 5; ++f) {
    Detection d;
    d.centroid = Eigen::Vector3d(2, 0, 0.1);
    d.lo = d.centroid - Eigen::Vector3d::Constant(0.1);
    d.hi = d.centroid + Eigen::Vector3d::Constant(0.1);
    d.parts = {model::Ssv::point(d.centroid, 0.18)};
    std::vector<Detection> v{d};
    tr.update(v, 1'000'000'000 + f * dt, nullptr, {});
    ASSERT_EQ(tr.tracks().size(), 1u);
    EXPECT_EQ(tr.tracks()[0].confirmed, f >= 2);
  }
  EXPECT_EQ(tr.confirmation().confirmed, 1u);
  EXPECT_NEAR(tr.confirmation().latency_max_s, 2 * dt * 1e-9, 1e-9);  // 67 ms at 30 Hz: < 100 ms
  EXPECT_EQ(tr.tracks()[0].confirmed_ns - tr.tracks()[0].first_seen_ns, 2 * dt);
}

TEST(Confirmation, SnapshotCarriesFirstSeenAndLatencyAndReportSplitsBeforeAfter) {
  WorldSnapshot snap;
  const AccuracyReport r = perceive(shipped("platform"), 12, &snap);
  ASSERT_FALSE(snap.obstacle_info.empty());
  for (const auto& info : snap.obstacle_info) {
    EXPECT_GT(info.confirmed_ns, 0);
    EXPECT_LE(info.first_seen_ns, info.confirmed_ns);
  }
  EXPECT_GE(snap.confirmations, snap.obstacles.size());
  EXPECT_GT(snap.confirmation_latency_max_s, 0.0);
  // The platform is in view from the first frame and published from the third: the report puts
  // those frames "before" (nothing enclosed) and the rest "after".
  ASSERT_EQ(r.objects.size(), 1u);
  const ObjectStats& o = r.objects[0];
  EXPECT_TRUE(o.confirmed());
  EXPECT_GT(o.points_before, 0u);
  EXPECT_EQ(o.enclosed_before, 0u);
  EXPECT_GT(o.points_after, o.points_before);
  EXPECT_GE(r.enclosureAfterConfirmation(), 0.995);
  EXPECT_LT(r.enclosureRate(), r.enclosureAfterConfirmation());
  EXPECT_GT(o.latencyS(), 0.0);
  EXPECT_EQ(r.latencies().size(), 1u);
  // Per object, in the report (`overstep perception-bench --per-scene`): its latency and its
  // figures after confirmation.
  const std::string lines = r.objectLines("platform");
  char latency[64];
  std::snprintf(latency, sizeof latency, "latency %4.0f ms", 1e3 * o.latencyS());
  EXPECT_NE(lines.find(o.name), std::string::npos) << lines;
  EXPECT_NE(lines.find(latency), std::string::npos) << lines;
  EXPECT_NE(lines.find("after: detected"), std::string::npos) << lines;
}

}  // namespace
}  // namespace overstep::perception
