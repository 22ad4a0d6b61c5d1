// Issue 19 point 4 with the walking failures of #12: a robot walking up to a low platform or a
// flight of stairs loses their near edge from the head camera's image first (the camera looks at
// the ground from about 0.5 m ahead). Refitted from that partial view, the platform's obstacle and
// step surface shrank to the part still in view, while the convex floor polygon (floor seen left,
// right and beyond) runs under the whole platform: a foothold on the "floor" under the platform's
// near edge, or against the first riser, was accepted. The trackers keep what left the image,
// so the planner's checks (a higher surface inside the sole, the foot volume against the
// obstacles) refuse it. Kept is what left the field of view: the remembered points of a track
// (it is refitted on them with the new ones) and the old polygon vertices of a surface.
#include <gtest/gtest.h>

#include <cstdio>

#include "overstep/perception/pipeline.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/planning/walking_config.hpp"
#include "percep_fixture.hpp"
#include "support/build_paths.hpp"

namespace overstep::perception {
namespace {

using planning::Foot;
using test::RenderedScene;
using test::sceneYaml;

constexpr double kHeadHeight = 1.45, kHeadPitch = 0.85;  // lola's head camera at its comfort tilt

// The camera walks along x from x0 to x1; the last snapshot is returned.
WorldSnapshot approach(const RenderedScene& rs, double x0, double x1, int frames, PipelineParams p) {
  p.fusion.threaded = false;
  Pipeline pl(p);
  WorldSnapshot snap;
  for (int i = 0; i < frames; ++i) {
    const double x = x0 + (x1 - x0) * i / (frames - 1);
    EXPECT_EQ(pl.process(rs.frame(static_cast<std::uint64_t>(i), x, 0.0, kHeadHeight, 0.0, kHeadPitch), snap), FrameStatus::Ok);
  }
  return snap;
}

// What a snapshot holds, along x (for the log).
void dump(const WorldSnapshot& snap) {
  for (const auto& sf : snap.surfaces) {
    double lo = 1e9, hi = -1e9, z = 0;
    for (const auto& v : sf.polygon) { lo = std::min(lo, v.x()); hi = std::max(hi, v.x()); z = v.z(); }
    std::printf("  surface %u x %.3f..%.3f z %.3f\n", sf.id, lo, hi, z);
  }
  for (const auto& o : snap.obstacles) {
    model::Vec3 lo = model::Vec3::Constant(1e9), hi = -lo;
    for (const auto& p : o.parts) {
      model::Vec3 a, b;
      model::aabb(p, a, b);
      lo = lo.cwiseMin(a);
      hi = hi.cwiseMax(b);
    }
    std::printf("  obstacle %u (%zu parts) x %.3f..%.3f z %.3f..%.3f\n", o.id, o.parts.size(), lo.x(), hi.x(), lo.z(), hi.z());
  }
}

// Smallest x of the surfaces at height z, and of the obstacles.
double nearEdge(const WorldSnapshot& snap, double z) {
  double lo = 1e9;
  for (const auto& sf : snap.surfaces)
    if (!sf.polygon.empty() && std::fabs(sf.polygon.front().z() - z) < 0.02)
      for (const auto& v : sf.polygon) lo = std::min(lo, v.x());
  return lo;
}
double nearObstacle(const WorldSnapshot& snap) {
  double lo = 1e9;
  for (const auto& o : snap.obstacles)
    for (const auto& p : o.parts) {
      model::Vec3 a, b;
      model::aabb(p, a, b);
      lo = std::min(lo, a.x());
    }
  return lo;
}

planning::FootstepPlanner plannerOn(const WorldSnapshot& snap) {
  planning::FootstepPlanner planner(
      planning::loadWalkingConfig(std::string(OVERSTEP_SOURCE_DIR) + "/config/robots/lola/walking.yaml"));
  planner.setWorld(snap.surfaces, snap.obstacles);
  return planner;
}

// The near edge of the object at x_edge is out of the last frame's image; a floor foothold with
// its toe 8 cm under the edge must be refused, one whose toe stops 12 cm before it accepted.
void expectEdgeRefused(const WorldSnapshot& snap, double x_edge, const char* what) {
  const planning::FootstepPlanner planner = plannerOn(snap);
  const double toe = planner.config().foot.toe_length;
  const planning::FootholdCheck under = planner.checkFoothold(Foot::Left, x_edge + 0.08 - toe, 0.05, 0.0, 0.0);
  EXPECT_FALSE(under.valid()) << what << ": a foothold under the near edge was accepted at z "
                              << under.foothold.position.z();
  std::printf("%s: foothold under the near edge: %s\n", what, planning::toString(under.verdict));
  const planning::FootholdCheck before = planner.checkFoothold(Foot::Left, x_edge - 0.12 - toe, 0.05, 0.0, 0.0);
  EXPECT_TRUE(before.valid()) << what << ": " << planning::toString(before.verdict);
  EXPECT_NEAR(before.foothold.position.z(), 0.0, 0.02) << what;
}

// The memory of what left the field of view (off by default, BENCHMARKS.md): surfaces only, and
// surfaces and obstacle tracks.
PipelineParams rememberingSurfaces() {
  PipelineParams p;
  p.tracking.keep_unseen_surfaces = true;
  return p;
}
PipelineParams remembering() {
  PipelineParams p = rememberingSurfaces();
  p.tracking.keep_unseen_parts = true;
  return p;
}

TEST(PartialView, ALowPlatformLeavingTheImageKeepsItsFootprint) {
  // 8 cm platform, near edge at x = 1.35; the camera ends at x = 1.0: the image's lower edge is
  // then about 0.5 m ahead, so the platform's near 15 cm are out of view.
  const RenderedScene rs(sceneYaml("  - {type: platform, name: p, centre: [1.6, 0.0], size: [0.5, 1.0, 0.08]}\n"));
  const WorldSnapshot kept = approach(rs, -0.2, 1.0, 16, remembering());
  dump(kept);
  expectEdgeRefused(kept, 1.35, "platform");
  // The platform's top is still a step surface over its whole extent.
  const planning::FootstepPlanner planner = plannerOn(kept);
  const planning::FootholdCheck on_top = planner.checkFoothold(Foot::Left, 1.5, 0.05, 0.0, 0.0);
  EXPECT_TRUE(on_top.valid()) << planning::toString(on_top.verdict);
  EXPECT_NEAR(on_top.foothold.position.z(), 0.08, 0.02);

  // Without keeping what is out of view, the platform's surface and SSVs shrink to the part
  // still in the image (and the floor to what is seen now; walking, the runtime grows it under
  // the standing soles, so it reached under the platform): this is the mechanism.
  PipelineParams forget;
  forget.tracking.keep_unseen_parts = false;
  forget.tracking.keep_unseen_surfaces = false;
  forget.tracking.keep_parts = false;
  const WorldSnapshot lost = approach(rs, -0.2, 1.0, 16, forget);
  dump(lost);
  EXPECT_GT(nearEdge(lost, 0.08), 1.42);
  EXPECT_LT(nearEdge(kept, 0.08), 1.38);
  EXPECT_LT(nearObstacle(kept), 1.36);
}

TEST(PartialView, TheFirstTreadLeavingTheImageKeepsItsFootprint) {
  // Four 12 cm steps, first riser at x = 1.5; the camera ends at x = 1.1.
  const RenderedScene rs(sceneYaml(
      "  - {type: stairs, name: s, origin: [1.5, 0.0], yaw: 0.0, count: 4, rise: 0.12, run: 0.30, width: 1.0}\n"));
  const WorldSnapshot snap = approach(rs, -0.2, 1.1, 16, remembering());
  dump(snap);
  expectEdgeRefused(snap, 1.5, "stairs");
}

TEST(PartialView, ALowBoardLeavingTheImageIsStillASurfaceAndAnObstacle) {
  // step_sequence's first board: 3 cm, near edge at x = 0.8; the camera ends at x = 0.45, where
  // the board's near 15 cm are below the image. Its top stays a step surface at its height, its
  // cover an obstacle, so a floor foothold on its near edge is refused.
  const RenderedScene rs(sceneYaml("  - {type: box, name: board, centre: [1.0, 0.0], size: [0.4, 0.8, 0.03]}\n"));
  // Surfaces remembering what left the view: the top's near edge stays.
  const WorldSnapshot snap = approach(rs, -0.4, 0.45, 16, rememberingSurfaces());
  dump(snap);
  EXPECT_LT(nearEdge(snap, 0.03), 0.83);
  expectEdgeRefused(snap, 0.8, "board (surfaces)");
  // With the obstacle tracks' memory as well, its cover keeps its near edge too.
  const WorldSnapshot all = approach(rs, -0.4, 0.45, 16, remembering());
  dump(all);
  EXPECT_LT(nearEdge(all, 0.03), 0.83);
  EXPECT_LT(nearObstacle(all), 0.82);
  expectEdgeRefused(all, 0.8, "board");
}

TEST(PartialView, CloudSeesWhatIsInTheImageInRangeAndNotHiddenAndKnowsItsFieldOfView) {
  const RenderedScene rs(sceneYaml("  - {type: box, name: b, centre: [1.6, 0.0], size: [0.3, 0.4, 0.4]}\n"), false);
  Pipeline pl([] {
    PipelineParams p;
    p.fusion.threaded = false;
    return p;
  }());
  WorldSnapshot snap;
  ASSERT_EQ(pl.process(rs.frame(0, 0.0, 0.0, kHeadHeight, 0.0, kHeadPitch), snap), FrameStatus::Ok);
  const OrganizedCloud& c = pl.cloud();
  EXPECT_TRUE(c.sees(Eigen::Vector3f(1.0f, 0.3f, 0.0f), 0.05f));    // floor in view
  EXPECT_TRUE(c.sees(Eigen::Vector3f(1.0f, 0.3f, 0.3f), 0.05f));    // free space in front of the floor
  EXPECT_FALSE(c.sees(Eigen::Vector3f(0.2f, 0.0f, 0.0f), 0.05f));   // below the image
  EXPECT_FALSE(c.sees(Eigen::Vector3f(1.5f, 2.5f, 0.0f), 0.05f));   // beside it
  EXPECT_FALSE(c.sees(Eigen::Vector3f(1.9f, 0.0f, 0.0f), 0.05f));   // floor hidden behind the box
  EXPECT_FALSE(c.sees(Eigen::Vector3f(-2.0f, 0.0f, 0.0f), 0.05f));  // behind the camera
  // The field of view alone: the hidden floor is in it, what is below, beside or behind is not.
  EXPECT_TRUE(c.inView(Eigen::Vector3f(1.9f, 0.0f, 0.0f)));
  EXPECT_FALSE(c.inView(Eigen::Vector3f(0.2f, 0.0f, 0.0f)));
  EXPECT_FALSE(c.inView(Eigen::Vector3f(1.5f, 2.5f, 0.0f)));
  EXPECT_FALSE(c.inView(Eigen::Vector3f(-2.0f, 0.0f, 0.0f)));
}

// A level region at height z over x0..x1, |y| < 0.4 (the segmenter's output, made by hand).
SurfaceRegion levelRegion(double x0, double x1, double z, double sigma = 0.005) {
  SurfaceRegion r;
  r.normal = Eigen::Vector3d::UnitZ();
  r.offset = z;
  for (const auto& [x, y] : {std::pair{x0, -0.4}, std::pair{x1, -0.4}, std::pair{x1, 0.4}, std::pair{x0, 0.4}}) {
    r.polygon.emplace_back(x, y, z);
    r.polygon2d.emplace_back(x, y);
  }
  r.centroid = Eigen::Vector3d(0.5 * (x0 + x1), 0.0, z);
  r.area = 0.8 * (x1 - x0);
  r.rms = 0.002;
  r.height_sigma = sigma;
  return r;
}

// The memory of a surface's vertices out of view keeps them on the plane of the region it is
// associated with in the new frame. A region at another level — a sliver at the image's edge
// whose fitted plane is off, or the next platform beside it — must not lift a remembered
// footprint to its height (seed 2 of the medium campaign: two 6.1 cm platforms published at
// 10.5 cm, the next platform's height, after the robot walked past them). It becomes a surface of
// its own; a region at the track's level (within the noise) still keeps the remembered vertices.
TEST(PartialView, ARememberedSurfaceKeepsItsLevel) {
  const RenderedScene rs(sceneYaml(""), false);
  Pipeline pl([] {
    PipelineParams p;
    p.fusion.threaded = false;
    return p;
  }());
  WorldSnapshot snap;
  ASSERT_EQ(pl.process(rs.frame(0, 0.0, 0.0, kHeadHeight, 0.0, kHeadPitch), snap), FrameStatus::Ok);
  const OrganizedCloud& view = pl.cloud();
  ASSERT_FALSE(view.inView(Eigen::Vector3f(0.2f, 0.0f, 0.06f)));  // the near edge is below the image
  ASSERT_TRUE(view.inView(Eigen::Vector3f(1.2f, 0.0f, 0.06f)));

  auto tracked = [] {
    TrackingParams p;
    p.keep_unseen_surfaces = true;
    SurfaceTracker t(p);
    for (int i = 0; i < 3; ++i) {  // a 6 cm platform top, x 0.2..1.4, seen whole
      std::vector<SurfaceRegion> r{levelRegion(0.2, 1.4, 0.06)};
      t.update(r, i, nullptr);
    }
    return t;
  };
  auto minX = [](const model::StepSurface& s) {
    double lo = 1e9;
    for (const auto& v : s.polygon) lo = std::min(lo, v.x());
    return lo;
  };
  {
    // The next frame sees the top from x 0.4 on (its near edge out of view) at its level.
    SurfaceTracker t = tracked();
    std::vector<SurfaceRegion> r{levelRegion(0.4, 1.4, 0.066)};
    t.update(r, 10, &view);
    ASSERT_EQ(t.tracks().size(), 1u);
    EXPECT_NEAR(minX(t.tracks()[0].surface), 0.2, 1e-9) << "the near edge out of view is kept";
  }
  {
    // The region at the platform's place is 3 cm higher (within surface_offset, beyond its noise).
    SurfaceTracker t = tracked();
    std::vector<SurfaceRegion> r{levelRegion(0.4, 1.4, 0.09)};
    t.update(r, 10, &view);
    ASSERT_EQ(t.tracks().size(), 2u) << "a surface of its own";
    for (const auto& tr : t.tracks())
      for (const auto& v : tr.surface.polygon)
        if (v.x() < 0.3) {
          EXPECT_NEAR(v.z(), 0.06, 1e-9) << "the remembered footprint at x " << v.x() << " keeps its level";
        }
  }
}

}  // namespace
}  // namespace overstep::perception
