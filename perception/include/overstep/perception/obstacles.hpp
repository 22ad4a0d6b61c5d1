#pragma once
// Obstacle points: everything that stands at least the cut height above its supporting surface
// (the highest surface below it), clustered on the grid. The cut follows the camera's noise
// along the surface normal: k σ(z) |cos(ray, normal)| with σ the axial noise and disparity
// quantisation at depth z, never below min_keep_height. Near the camera that is 1.2–2 cm, so low
// obstacles survive surface removal; far away it grows (3 cm at about 3.5 m for an Xtion at
// 1.6 m), so far or grazing floor is floor: a low obstacle is found once it is near enough. Points of a raised surface
// (a platform or box top) are obstacle points of the object below that surface as well: the
// object is both a step surface and an obstacle; floor points never are.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "overstep/perception/cloud.hpp"
#include "overstep/perception/surfaces.hpp"

namespace overstep::perception {

/// Parameters of ObstacleExtractor.
struct ObstacleParams {
  double min_keep_height = 0.012; ///< m; points lower than this are never obstacle points
  double noise_sigmas = 3.0;      ///< cut height = max(min_keep, k σ(z) |cos|)
  double max_height = 2.2;        ///< m above the support; higher points are ignored
  double support_margin = 0.10;   ///< m; a surface supports points this far outside its polygon
  /// m; when > 0, points this close to a higher surface and below its top count as that
  /// surface's riser, not as obstacle points. 0 (default): raised surfaces are obstacles too,
  /// as in the scenes' ground truth (a platform is both a step surface and an obstacle).
  double riser_margin = 0.0;
  double cluster_distance = 0.03; ///< m (lepp3: 3 cm); grows to 2.5 grid cells' footprint
  int neighbourhood = 2;          ///< grid cells searched around each point when clustering
  int min_points = 10;            ///< cells (decimated grid) per cluster
  int max_points = 1000000;       ///< larger clusters are kept, but split by the SSV fitter
  DepthNoiseModel noise;
};

struct ObstacleCluster {
  std::vector<std::uint32_t> cells;  ///< grid cells
  int support = -1;                  ///< index of the supporting SurfaceRegion, -1 = none
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};

class ObstacleExtractor {
 public:
  explicit ObstacleExtractor(ObstacleParams p = {});
  /// Clusters the obstacle cells. `labels` gets the cluster index per cell, or -1.
  void compute(const OrganizedCloud& cloud, const std::vector<SurfaceRegion>& surfaces,
               const std::vector<std::int32_t>& surface_labels, std::vector<ObstacleCluster>& out,
               std::vector<std::int32_t>& labels);
  /// Every depth pixel of the full-resolution frame that belongs to cluster `k` (the grid cell it
  /// falls in has label k, it is within the cluster distance of that cell's point and above the
  /// cut height): the points the SSVs must enclose.
  void collectPoints(const RgbdFrame& frame, const OrganizedCloud& cloud,
                     const std::vector<SurfaceRegion>& surfaces, const ObstacleCluster& cluster,
                     std::vector<Eigen::Vector3f>& pts) const;
  /// Supporting surface of x (index, or -1) and the height of x above it: the highest surface
  /// below x whose polygon (grown by support_margin) holds it, else the largest surface (the
  /// floor, whose polygon ends where the camera stops seeing it) — -1 when x is below that one.
  /// `exclude` is a surface index to ignore (the point's own surface), -1 for none.
  int support(const std::vector<SurfaceRegion>& surfaces, const Eigen::Vector3d& x, double& height,
              int exclude = -1) const;
  /// Cut height at a point of depth z seen along a ray at |cos| `cos_ray` to the surface normal,
  /// by a camera of focal length fx (px, full resolution).
  double cutHeight(double z, double cos_ray, double fx) const;
  const ObstacleParams& params() const { return p_; }

 private:
  ObstacleParams p_;
  std::vector<std::uint8_t> keep_;
  std::vector<std::uint32_t> queue_;
  std::vector<Eigen::Vector4d> boxes_;  // per surface: xy bounds grown by the margin
};

}  // namespace overstep::perception
