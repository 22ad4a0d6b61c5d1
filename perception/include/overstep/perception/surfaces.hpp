#pragma once
// Step surfaces: near-horizontal planar regions of the organised cloud, found by region growing
// on the depth grid, fitted by least squares and bounded by their convex hull.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "overstep/model/geometry.hpp"
#include "overstep/perception/cloud.hpp"

namespace overstep::perception {

/// Parameters of SurfaceSegmenter. Defaults suit an Xtion-class camera at 0.5–4 m.
struct SurfaceParams {
  double max_tilt_deg = 15.0;           ///< a step surface's normal is within this of vertical
  double normal_similarity_deg = 12.0;  ///< a cell joins a region when its normal is this close
  double min_plane_distance = 0.010;    ///< m; inlier band is max(this, noise_sigmas σ(z) |cos|)
  double noise_sigmas = 3.0;            ///< band in units of the depth noise along the normal
  double max_plane_distance = 0.022;    ///< m; band cap: stays below the obstacle keep height
  double neighbour_gap = 0.03;          ///< m at 1 m depth (×z, ×stride): larger gaps break regions
  int min_points = 100;                 ///< cells (of the decimated grid) for a surface
  double min_area = 0.02;               ///< m^2 of the polygon for a surface
  double merge_angle_deg = 4.0;         ///< coplanar regions merge (lepp3: 4°)
  double merge_offset = 0.015;          ///< m; and within this height (lepp3: 1 cm)
  double merge_gap = 0.30;              ///< m; only when their polygons are this close
  double simplify_tolerance = 0.005;    ///< m; hull vertices this close to a chord are dropped
  DepthNoiseModel noise;
};

/// One planar region. Plane: normal·x == offset, normal pointing up.
struct SurfaceRegion {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  std::vector<std::uint32_t> cells;       ///< grid cells of the inliers
  std::vector<Eigen::Vector3d> polygon;   ///< convex, counter-clockwise from above, on the plane
  std::vector<Eigen::Vector2d> polygon2d; ///< the polygon's xy projection
  double area = 0.0;                      ///< m^2, on the plane
  double rms = 0.0;                       ///< m, rms distance of inliers to the plane
  double height_sigma = 0.0;              ///< m; see model::StepSurface::height_sigma (set by the pipeline)
  std::uint32_t id = 0;                   ///< stable id, assigned by the SurfaceTracker

  double signedDistance(const Eigen::Vector3d& x) const { return normal.dot(x) - offset; }
  /// Height of the plane at (x, y).
  double heightAt(double x, double y) const {
    return (offset - normal.x() * x - normal.y() * y) / normal.z();
  }
  /// Distance of (x, y) outside the polygon in the xy projection (0 inside).
  double outsideDistance(double x, double y) const;
};

class SurfaceSegmenter {
 public:
  explicit SurfaceSegmenter(SurfaceParams p = {});
  /// Finds the surfaces; `labels` gets one entry per cell: region index or -1.
  void compute(const OrganizedCloud& cloud, std::vector<SurfaceRegion>& out,
               std::vector<std::int32_t>& labels);
  const SurfaceParams& params() const { return p_; }

 private:
  double band(const OrganizedCloud& c, std::size_t i, const Eigen::Vector3d& n) const;
  void fit(const OrganizedCloud& c, SurfaceRegion& r) const;
  void hull(const OrganizedCloud& c, SurfaceRegion& r);

  SurfaceParams p_;
  std::vector<std::uint32_t> queue_;
  std::vector<std::int32_t> row_min_, row_max_;
};

// The 2D hull, polygon area and convex intersection are model's geometry core.
using model::convexHull2D;
using model::convexIntersectionArea;
using model::polygonArea;
/// Distance from point p to the convex polygon (0 inside).
double convexOutsideDistance(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p);

}  // namespace overstep::perception
