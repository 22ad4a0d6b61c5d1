#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "overstep/perception/ssv_fit.hpp"
#include "overstep/perception/tracking.hpp"

#include <cstdio>
#include <random>

#include "overstep/perception/ssv_fit.hpp"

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

// A static ball seen with depth noise for 40 frames: each frame's points lie 0.2 m ± noise from
// its centre, and the frame's fit is the sphere that just encloses them. The kept sphere encloses
// every frame's points and follows the radius they need; it does not climb to the maximum over
// all frames (which grows with the number of frames seen and ratchets the volume until a new fit
// is 10 % tighter and replaces it).
std::vector<double> keptRadii(double shrink, double& max_need, std::uint32_t& refits) {
  TrackingParams p;
  p.keep_shrink = shrink;
  ObstacleTracker tr(p);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0, 1);
  const Vector3d c(2, 0, 0.3);
  std::vector<double> radii;
  max_need = 0;
  for (int f = 0; f < 40; ++f) {
    std::vector<Eigen::Vector3f> pts;
    double need = 0;
    for (int i = 0; i < 400; ++i) {
      const Vector3d x = c + (0.2 + 0.004 * g(rng)) * Vector3d(g(rng), g(rng), g(rng)).normalized();
      need = std::max(need, (x - c).norm());
      pts.push_back(x.cast<float>());
    }
    max_need = std::max(max_need, need);
    Detection d = det(c, 0.2);
    d.parts = {model::Ssv::point(c, need + p.keep_margin)};
    d.observed = &pts;
    d.points = pts.size();
    std::vector<Detection> v{d};
    tr.update(v, f * 33'333'333LL, nullptr, {});
    EXPECT_EQ(tr.tracks().size(), 1u);
    for (const auto& x : pts) EXPECT_TRUE(enclosed(tr.tracks()[0].parts, x.cast<double>())) << "frame " << f;
    radii.push_back(tr.tracks()[0].parts.at(0).radius);
    refits = tr.tracks()[0].refits;
  }
  return radii;
}

double volumeSpread(const std::vector<double>& radii) {
  const auto [lo, hi] = std::minmax_element(radii.begin() + 2, radii.end());  // from confirmation on
  return std::pow(*hi / *lo, 3) - 1;
}

TEST(ObstacleTracker, KeptPartsFollowThePointsInsteadOfRatchetingUp) {
  double max_need = 0;
  std::uint32_t refits = 0;
  const std::vector<double> follow = keptRadii(0.5, max_need, refits);
  const double top = max_need + TrackingParams{}.keep_margin;
  int below = 0;
  for (double r : follow) below += r < top - 1e-4 ? 1 : 0;
  EXPECT_GT(below, 20);  // most frames below the all-time maximum
  EXPECT_EQ(refits, 0u);  // kept from the first frame on
  // Never shrinking, the radius climbs with the running maximum until a new fit is 10 % tighter
  // and replaces it: a saw-tooth.
  std::uint32_t ratchet_refits = 0;
  const std::vector<double> ratchet = keptRadii(0.0, max_need, ratchet_refits);
  EXPECT_GE(ratchet_refits, 1u);
  std::printf("static ball: volume spread %.1f %% following the points, %.1f %% ratcheting\n", 100 * volumeSpread(follow),
              100 * volumeSpread(ratchet));
  EXPECT_LT(volumeSpread(follow), 0.10);
  EXPECT_LT(volumeSpread(follow), volumeSpread(ratchet));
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

// A slab of points (x 2.9..3.1, y 1.0..2.6, z 0..0.3), uniformly random inside it.
std::vector<Eigen::Vector3f> slabPoints() {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(2.9f, 3.1f), uy(1.0f, 2.6f), uz(0.0f, 0.3f);
  std::vector<Eigen::Vector3f> pts;
  for (int k = 0; k < 3000; ++k) pts.emplace_back(ux(rng), uy(rng), uz(rng));
  return pts;
}

Detection detectionOf(const std::vector<Eigen::Vector3f>& pts, SsvFitter& fitter) {
  Detection d;
  d.observed = &pts;
  d.points = pts.size();
  d.lo = Vector3d::Constant(1e9);
  d.hi = Vector3d::Constant(-1e9);
  Vector3d sum = Vector3d::Zero();
  for (const auto& x : pts) {
    d.lo = d.lo.cwiseMin(x.cast<double>());
    d.hi = d.hi.cwiseMax(x.cast<double>());
    sum += x.cast<double>();
  }
  d.centroid = sum / static_cast<double>(pts.size());
  fitter.fit(pts, nullptr, d.parts);
  return d;
}

// Volume of the union of the parts (what the planner sees; overlapping parts count once), on a
// 1 cm grid over their bounding box.
double volumeOf(const std::vector<model::Ssv>& parts) {
  Vector3d lo = Vector3d::Constant(1e9), hi = -lo;
  for (const auto& s : parts) {
    Vector3d a, b;
    model::aabb(s, a, b);
    lo = lo.cwiseMin(a);
    hi = hi.cwiseMax(b);
  }
  const double h = 0.01;
  std::size_t in = 0;
  for (double x = lo.x() + 0.5 * h; x < hi.x(); x += h)
    for (double y = lo.y() + 0.5 * h; y < hi.y(); y += h)
      for (double z = lo.z() + 0.5 * h; z < hi.z(); z += h)
        if (enclosed(parts, Vector3d(x, y, z))) ++in;
  return static_cast<double>(in) * h * h * h;
}

TEST(ObstacleTracker, WhatLeftTheViewKeepsSsvsOfItsOwnWhileTheObjectRunsOutOfTheImage) {
  // Seen whole (the camera 1.8 m to the left), then from the origin, where the slab's far end
  // (y > ~1.75) is out of the image and the detection ends at the image's edge: the remembered
  // points out of view get SSVs of their own next to the new fit's, every point of the slab stays
  // enclosed, and the space they cover is that of one fit of the whole slab. Then a detection wholly inside the image takes the track: it
  // is wholly seen, the memory out of view is not its own and is dropped.
  SsvFitter fitter;
  const ObstacleTracker::Refit refit = [&](const std::vector<Eigen::Vector3f>& pts, std::int32_t,
                                           std::vector<model::Ssv>& out) { fitter.fit(pts, nullptr, out); };
  TrackingParams p;
  p.keep_unseen_parts = true;
  p.keep_parts = false;  // the fits themselves, not the kept SSVs of the first frames
  ObstacleTracker tr(p);
  const std::vector<Eigen::Vector3f> whole = slabPoints();
  OrganizedCloud aside = view(6.0f);
  aside.origin = Eigen::Vector3f(0.0f, 1.8f, 0.0f);
  for (const auto& x : whole) ASSERT_TRUE(aside.inView(x, p.view_border + 1));
  for (int f = 0; f < 4; ++f) {
    std::vector<Detection> d = {detectionOf(whole, fitter)};
    tr.update(d, f, &aside, {}, &refit);
  }
  std::vector<model::Ssv> one;
  fitter.fit(whole, nullptr, one);
  const OrganizedCloud here = view(6.0f);
  std::vector<Eigen::Vector3f> part;
  std::size_t out_of_view = 0;
  for (const auto& x : whole) {
    if (here.inView(x, 0)) part.push_back(x);
    if (!here.inView(x, p.view_border)) ++out_of_view;
  }
  ASSERT_GT(out_of_view, whole.size() / 5);
  ASSERT_LT(part.size(), whole.size());
  {
    std::vector<Detection> d = {detectionOf(part, fitter)};
    tr.update(d, 4, &here, {}, &refit);
  }
  ASSERT_EQ(tr.tracks().size(), 1u);
  const ObstacleTrack& t = tr.tracks().front();
  for (const auto& x : whole) ASSERT_TRUE(enclosed(t.parts, x.cast<double>(), 1e-6)) << x.transpose();
  EXPECT_LT(volumeOf(t.parts), 1.15 * volumeOf(one));
  std::printf("slab: one fit %.4f m^3, partial view + remembered %.4f m^3 (%zu parts)\n", volumeOf(one),
              volumeOf(t.parts), t.parts.size());

  // A small thing wholly in the image (y 1.0..1.2) in the track's box: no memory out of view.
  std::vector<Eigen::Vector3f> small;
  for (const auto& x : whole)
    if (x.y() < 1.2f) small.push_back(x);
  for (const auto& x : small) ASSERT_TRUE(here.inView(x, p.view_border + 1));
  std::vector<Detection> d = {detectionOf(small, fitter)};
  tr.update(d, 5, &here, {}, &refit);
  ASSERT_EQ(tr.tracks().size(), 1u);
  EXPECT_FALSE(enclosed(tr.tracks().front().parts, Vector3d(3.0, 2.5, 0.15), 1e-6));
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
