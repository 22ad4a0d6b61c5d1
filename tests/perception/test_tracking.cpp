#include <gtest/gtest.h>

#include "overstep/perception/tracking.hpp"

namespace overstep::perception {
namespace {

using Eigen::Vector3d;

Detection det(const Vector3d& c, double half = 0.1) {
  Detection d;
  d.centroid = c;
  d.lo = c - Vector3d::Constant(half);
  d.hi = c + Vector3d::Constant(half);
  d.parts = {model::Ssv::point(c, half * 1.8)};
  return d;
}

// A small camera looking along +x of the world from the origin, every pixel at depth `z`.
OrganizedCloud view(float z) {
  OrganizedCloud c;
  c.width = 64;
  c.height = 48;
  c.fx = c.fy = 50;
  c.cx = 32;
  c.cy = 24;
  // Optical frame (z forward, x right, y down) → world (x forward, y left, z up).
  c.R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  c.origin.setZero();
  c.depth.assign(static_cast<std::size_t>(c.width * c.height), z);
  c.points.assign(c.depth.size(), Eigen::Vector3f::Zero());
  c.normals.assign(c.depth.size(), Eigen::Vector3f::Zero());
  return c;
}

TEST(ObstacleTracker, StableIdsConfirmationAndOrderIndependence) {
  TrackingParams p;
  ObstacleTracker tr(p);
  std::uint32_t ida = 0, idb = 0;
  for (int f = 0; f < 20; ++f) {
    std::vector<Detection> d = {det(Vector3d(2 + 0.01 * f, 0.5, 0.1)), det(Vector3d(2.5, -0.5 + 0.005 * f, 0.1))};
    if (f % 2) std::swap(d[0], d[1]);  // order of detections must not matter
    tr.update(d, f * 33'000'000LL, nullptr, {});
    const Detection& a = f % 2 ? d[1] : d[0];
    const Detection& b = f % 2 ? d[0] : d[1];
    if (f == 0) { ida = a.track_id; idb = b.track_id; }
    EXPECT_EQ(a.track_id, ida);
    EXPECT_EQ(b.track_id, idb);
    for (const auto& t : tr.tracks()) EXPECT_EQ(t.confirmed, f + 1 >= p.confirm_hits);
  }
  EXPECT_NE(ida, idb);
}

TEST(ObstacleTracker, RemovedAfterMissesInViewKeptWhenOccludedOrOutOfView) {
  TrackingParams p;
  p.max_misses = 5;
  for (float depth : {6.0f, 1.0f}) {  // looking past it / something in front of it
    ObstacleTracker tr(p);
    for (int f = 0; f < 4; ++f) {
      std::vector<Detection> d = {det(Vector3d(3, 0, 0))};
      tr.update(d, f, nullptr, {});
    }
    const OrganizedCloud c = view(depth);
    for (int f = 4; f < 12; ++f) {
      std::vector<Detection> none;
      tr.update(none, f, &c, {});
    }
    if (depth > 3) EXPECT_TRUE(tr.tracks().empty()) << "seen free for 8 frames";
    else EXPECT_EQ(tr.tracks().size(), 1u) << "occluded: no evidence it left";
  }
  // Out of view (behind the camera): kept.
  ObstacleTracker tr(p);
  for (int f = 0; f < 4; ++f) {
    std::vector<Detection> d = {det(Vector3d(-3, 0, 0))};
    tr.update(d, f, nullptr, {});
  }
  const OrganizedCloud c = view(6.0f);
  for (int f = 4; f < 12; ++f) {
    std::vector<Detection> none;
    tr.update(none, f, &c, {});
  }
  EXPECT_EQ(tr.tracks().size(), 1u);
}

TEST(ObstacleTracker, APublishedTrackPartlyOutOfTheImageIsNotMissed) {
  // Its centre is in view and seen past, but its box reaches out of the image (an obstacle leaving
  // the view as the robot walks up to it, detected no more): no evidence it is gone. Wholly in
  // view and seen past, it is removed.
  TrackingParams p;
  p.max_misses = 5;
  for (double y : {1.85, 0.0}) {
    ObstacleTracker tr(p);
    for (int f = 0; f < 4; ++f) {
      std::vector<Detection> d = {det(Vector3d(3, y, 0), 0.15)};
      tr.update(d, f, nullptr, {});
    }
    ASSERT_TRUE(tr.tracks().front().confirmed);
    const OrganizedCloud c = view(6.0f);
    ASSERT_TRUE(c.sees(Eigen::Vector3f(3.0f, static_cast<float>(y), 0.0f), 0.3f));
    for (int f = 4; f < 12; ++f) {
      std::vector<Detection> none;
      tr.update(none, f, &c, {});
    }
    EXPECT_EQ(tr.tracks().size(), y > 1 ? 1u : 0u) << "y " << y;
  }
}

TEST(ObstacleTracker, TentativeNoiseDisappearsQuickly) {
  ObstacleTracker tr;
  std::vector<Detection> d = {det(Vector3d(3, 0, 0))};
  tr.update(d, 0, nullptr, {});
  const OrganizedCloud c = view(6.0f);
  for (int f = 1; f < 4; ++f) {
    std::vector<Detection> none;
    tr.update(none, f, &c, {});
  }
  EXPECT_TRUE(tr.tracks().empty());
}

TEST(ObstacleTracker, MapClearsOnlyWithNewerEvidence) {
  ObstacleTracker tr;
  for (int f = 0; f < 4; ++f) {
    std::vector<Detection> d = {det(Vector3d(3, 0, 0))};
    tr.update(d, 100 + f, nullptr, {});
  }
  const std::uint32_t id = tr.tracks()[0].id;
  std::vector<Detection> none;
  tr.update(none, 200, nullptr, {});
  tr.applyMap(id, false, true, 50);  // stale map: before the last detection
  ASSERT_EQ(tr.tracks().size(), 1u);
  tr.applyMap(id, true, false, 300);
  EXPECT_TRUE(tr.tracks()[0].map_confirmed);
  tr.applyMap(id, false, true, 300);
  EXPECT_TRUE(tr.tracks().empty());
}

SurfaceRegion region(double z, double x0, double x1, double y0, double y1) {
  SurfaceRegion r;
  r.offset = z;
  r.centroid = Vector3d(0.5 * (x0 + x1), 0.5 * (y0 + y1), z);
  r.polygon2d = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  for (const auto& q : r.polygon2d) r.polygon.emplace_back(q.x(), q.y(), z);
  r.area = (x1 - x0) * (y1 - y0);
  return r;
}

TEST(SurfaceTracker, FloorFirstIdsStableAcrossFrames) {
  SurfaceTracker tr;
  std::vector<SurfaceRegion> r = {region(0.12, 1.4, 2.2, -0.6, 0.6), region(0.0, 0.5, 4, -2, 2)};
  tr.update(r, 0);
  EXPECT_EQ(r[1].id, 1u) << "largest (the floor) first";
  EXPECT_EQ(r[0].id, 2u);
  for (int f = 1; f < 10; ++f) {
    std::vector<SurfaceRegion> q = {region(0.0, 0.5 + 0.1 * f, 4 + 0.1 * f, -2, 2), region(0.121, 1.45, 2.2, -0.6, 0.55)};
    tr.update(q, f);
    EXPECT_EQ(q[0].id, 1u);
    EXPECT_EQ(q[1].id, 2u);
  }
  // A new, higher surface gets a new id; one not seen stays (memory) for a while.
  std::vector<SurfaceRegion> q = {region(0.3, 3, 3.5, 0, 0.5)};
  tr.update(q, 11);
  EXPECT_EQ(q[0].id, 3u);
  EXPECT_EQ(tr.tracks().size(), 3u);
}

}  // namespace
}  // namespace overstep::perception
