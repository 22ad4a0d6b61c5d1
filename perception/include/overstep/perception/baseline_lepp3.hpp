#pragma once
// A lepp3-style baseline (am-lola/lepp3, Lola's vision system), rebuilt on PCL from its
// documented behaviour so overstep's pipeline can be measured against it on the same frames:
//   full-resolution cloud → world frame → range cut 4.2 m and crop box → 1 cm voxel grid →
//   repeated RANSAC for planes ⟂ z (±15°, 200 iterations, 4 cm threshold, until < 8 % of the
//   points remain; inliers removed) → 3 cm Euclidean clustering (100–25000 points) →
//   moment-of-inertia fit: a sphere, or a capsule with end points at ±0.75 of the extent and the
//   radius scaled by 0.9 (which can under-approximate) → nearest-centre tracking (0.22 m gate,
//   shown after 8 frames, dropped after 12 unseen).
// PCL stays behind this header (pimpl): nothing of PCL is exposed.
#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <vector>

#include "overstep/model/world.hpp"
#include "overstep/perception/frame.hpp"

namespace overstep::perception {

struct Lepp3Params {
  double max_range = 4.2;            ///< m, background cut
  double crop_x_min = -1.5, crop_x_max = 6.0;  ///< m, crop box relative to the camera position
  double crop_y_half = 1.5;          ///< m
  double voxel = 0.01;               ///< m, voxel grid leaf (0 = off)
  double plane_angle_deg = 15.0;     ///< RANSAC planes perpendicular to z within this
  int ransac_iterations = 200;
  double plane_threshold = 0.04;     ///< m; inliers (removed) within this of the plane
  double min_remaining = 0.08;       ///< stop when this fraction of the points is left
  int min_plane_points = 750;        ///< smaller planes are not surfaces (and stop the search)
  double cluster_tolerance = 0.03;   ///< m
  int cluster_min = 100, cluster_max = 25000;
  double capsule_extent = 0.75;      ///< capsule end points at ±this × the extent
  double capsule_radius_factor = 0.9;
  double track_gate = 0.22;          ///< m, nearest-centre association
  int show_after = 8;                ///< frames before a track is reported
  int drop_after = 12;               ///< frames unseen before a track is dropped
};

struct Lepp3Timing {
  double cloud = 0, voxel = 0, ransac = 0, cluster = 0, fit = 0, total = 0;  ///< ms
};

struct Lepp3Result {
  std::vector<model::Obstacle> obstacles;   ///< reported (tracked) obstacles
  std::vector<model::Obstacle> detections;  ///< this frame's fits, id = cluster index + 1
  std::vector<std::vector<Eigen::Vector3f>> cluster_points;  ///< points of each detection
  std::vector<model::StepSurface> surfaces; ///< planes found, hull of their inliers
  Lepp3Timing timing;
};

class Lepp3Baseline {
 public:
  explicit Lepp3Baseline(Lepp3Params p = {});
  ~Lepp3Baseline();
  Lepp3Baseline(const Lepp3Baseline&) = delete;
  Lepp3Baseline& operator=(const Lepp3Baseline&) = delete;
  /// False when the frame has no pose or inconsistent sizes.
  bool process(const RgbdFrame& frame, Lepp3Result& out);
  const Lepp3Params& params() const { return p_; }

 private:
  struct Impl;
  Lepp3Params p_;
  std::unique_ptr<Impl> impl_;
};

/// The moment-of-inertia approximation of lepp3 on one cluster: sphere or capsule.
model::Ssv lepp3Approximate(const std::vector<Eigen::Vector3f>& pts, const Lepp3Params& p = {});

}  // namespace overstep::perception
