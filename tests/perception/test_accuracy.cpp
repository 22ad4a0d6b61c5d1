// Accuracy on rendered recordings of the shipped scenes, with the renderer's Xtion-like noise.
// Frame counts are small so the suite stays fast on two cores.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "overstep/perception/pipeline.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/sim/accuracy.hpp"
#include "overstep/sim/render.hpp"
#include "percep_fixture.hpp"
#include "support/build_paths.hpp"

namespace overstep::perception {
namespace {

using namespace sim;  // the simulated world: scenes, rendering, ground-truth accuracy

sim::Scene shipped(const std::string& name) {
  return sim::loadScene(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/" + name + ".yaml");
}

PipelineParams params() {
  PipelineParams p;
  p.fusion.threaded = false;
  return p;
}

struct SceneRun {
  AccuracyReport published;  ///< snapshots (confirmed obstacles)
  AccuracyReport detected;   ///< every frame's detections
  std::size_t frames = 0, detections = 0, unenclosed = 0, phantom_frames = 0;
};

SceneRun runScene(const sim::Scene& scene, std::size_t frames, std::uint64_t seed = 1) {
  test::RenderedScene rs(scene);
  const CameraTrajectory traj = resampleTrajectory(trajectoryFromPath(scene.camera, scene.floor.z), frames);
  Pipeline pl(params());
  AccuracyEvaluator pub(rs.scene), det(rs.scene);
  SceneRun run;
  WorldSnapshot snap;
  for (std::size_t i = 0; i < traj.size(); ++i) {
    std::mt19937_64 rng(seed * 1000 + i);
    RgbdFrame f = renderFrame(*rs.renderer, traj[i].world_T_camera, CameraIntrinsics::xtion(), rs.noise, rng);
    f.sequence = i;
    f.stamp_ns = static_cast<std::int64_t>(traj[i].stamp * 1e9);
    EXPECT_EQ(pl.process(f, snap), FrameStatus::Ok);
    std::vector<model::Obstacle> now;
    for (std::size_t k = 0; k < pl.detections().size(); ++k) {
      const Detection& d = pl.detections()[k];
      now.push_back(model::Obstacle{d.track_id, d.parts});
      for (const auto& x : pl.detectionPoints(k))
        if (!enclosed(d.parts, x.cast<double>())) ++run.unenclosed;
    }
    run.detections += now.size();
    pub.addFrame(f, snap.obstacles, snap.surfaces);
    det.addFrame(f, now, snap.surfaces);
    ++run.frames;
  }
  run.published = pub.report();
  run.detected = det.report();
  std::printf("%s", run.detected.summary(scene.name + " (detections)").c_str());
  std::printf("%s", run.published.summary(scene.name + " (snapshots)").c_str());
  return run;
}

TEST(Accuracy, FlatFloorNoPhantomOver100Frames) {
  const SceneRun r = runScene(shipped("flat_floor"), 100);
  EXPECT_EQ(r.detections, 0u) << "phantom detections on an empty floor";
  EXPECT_EQ(r.published.phantoms, 0);
  EXPECT_GE(r.detected.surface_samples, 99);  // published from the second frame on (confirmation)
  EXPECT_LE(r.detected.max_height_error, 0.01);
  EXPECT_LE(r.detected.max_normal_error_deg, 2.0);
}

TEST(Accuracy, ClutteredCourseDetectsEnclosesAndKeepsIds) {
  const SceneRun r = runScene(shipped("cluttered_course"), 24);
  EXPECT_EQ(r.unenclosed, 0u) << "observed points outside their obstacle's SSVs";
  EXPECT_GT(r.detected.required, 24);
  EXPECT_EQ(r.detected.detected, r.detected.required) << "an obstacle >= 5 cm within 3 m was missed";
  EXPECT_GE(r.detected.enclosureRate(), 0.995) << "object points (by ground truth) outside every SSV";
  EXPECT_LE(r.detected.phantoms, 1) << "unconfirmed phantom detections";
  EXPECT_EQ(r.published.phantoms, 0);
  EXPECT_GE(r.published.idStability(), 0.95);
  EXPECT_GE(r.detected.idStability(), 0.95);
  for (const char* kind : {"box", "cylinder", "sphere"})
    std::printf("cluttered_course: SSV/true volume, %s: %.2f\n", kind, r.detected.volumeRatio(kind));
}

TEST(Accuracy, PlatformHeightNormalAndPolygon) {
  const SceneRun r = runScene(shipped("platform"), 12);
  EXPECT_GE(r.detected.surface_samples, 12);
  EXPECT_LE(r.detected.max_height_error, 0.01);
  EXPECT_LE(r.detected.max_normal_error_deg, 2.0);
  ASSERT_GT(r.detected.iou_samples, 0) << "the platform never was fully in view";
  EXPECT_GE(r.detected.min_iou, 0.8);
  EXPECT_EQ(r.detected.detected, r.detected.required);
}

TEST(Accuracy, StairTreadsAndStepSequence) {
  const SceneRun s = runScene(shipped("stairs"), 8);
  EXPECT_GE(s.detected.surface_samples, 8 * 3);  // floor and at least two treads per frame
  EXPECT_LE(s.detected.max_height_error, 0.01);
  EXPECT_LE(s.detected.max_normal_error_deg, 2.0);
  const SceneRun q = runScene(shipped("step_sequence"), 8);
  EXPECT_EQ(q.unenclosed, 0u);
  EXPECT_EQ(q.detected.detected, q.detected.required);
  EXPECT_LE(q.detected.max_height_error, 0.01);
  EXPECT_LE(q.detected.max_normal_error_deg, 2.0);
}

TEST(Accuracy, ComplexObstacleFromATumRecordingOnDisk) {
  // Through the whole chain: render to a temp dir in TUM layout, read it back, perceive.
  const sim::Scene scene = shipped("complex_obstacle");
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("overstep_percep_" + std::to_string(::getpid()));
  RecordingOptions ro;
  ro.frames = 6;
  ASSERT_EQ(writeTumRecording(*recordingSource(scene, trajectoryFromPath(scene.camera, scene.floor.z), ro), dir), 6u);
  copySceneFiles(scene, dir);
  TumOptions to;
  to.load_rgb = false;
  TumSource src(dir, to);
  src.open();
  Pipeline pl(params());
  AccuracyEvaluator acc(scene);
  RgbdFrame f;
  WorldSnapshot snap;
  std::size_t n = 0, unenclosed = 0;
  while (src.next(f) == SourceStatus::Ok) {
    ASSERT_EQ(pl.process(f, snap), FrameStatus::Ok);
    std::vector<model::Obstacle> now;
    for (std::size_t k = 0; k < pl.detections().size(); ++k) {
      now.push_back(model::Obstacle{pl.detections()[k].track_id, pl.detections()[k].parts});
      for (const auto& x : pl.detectionPoints(k)) unenclosed += enclosed(pl.detections()[k].parts, x.cast<double>()) ? 0 : 1;
    }
    acc.addFrame(f, now, snap.surfaces);
    ++n;
  }
  std::filesystem::remove_all(dir);
  EXPECT_EQ(n, 6u);
  EXPECT_EQ(unenclosed, 0u);
  EXPECT_EQ(acc.report().detected, acc.report().required);
  EXPECT_GT(acc.report().required, 0);
  EXPECT_EQ(acc.report().phantoms, 0);
  std::printf("%s", acc.report().summary("complex_obstacle").c_str());
}

}  // namespace
}  // namespace overstep::perception
