#pragma once
// Organised processing: the depth image becomes a grid of world-frame points (optionally
// decimated), then normals from grid neighbours. No kd-tree: the image grid is the neighbourhood.
#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <vector>

#include "overstep/perception/frame.hpp"

namespace overstep::perception {

/// Depth noise of a Kinect/Xtion-class camera along the ray: the axial noise
/// sigma(z) = a + b (z - z0)^2 (Nguyen 2012) and the disparity quantisation of a structured-light
/// camera (steps of disparity_step px, i.e. z^2 step / (fx baseline) in depth for an Xtion: 2.9 mm at
/// 1 m, 4.7 cm at 4 m), taken as uniform (sigma step/sqrt(12)).
struct DepthNoiseModel {
  double a = 0.0012;  ///< m
  double b = 0.0019;  ///< m per m^2
  double z0 = 0.4;    ///< m
  double disparity_step = 0.125;  ///< px; 0 = no quantisation
  double baseline = 0.075;        ///< m, projector to camera
  double sigma(double z) const { return a + b * (z - z0) * (z - z0); }
  /// Axial sigma with quantisation for a camera of focal length fx (px, full resolution).
  double sigma(double z, double fx) const {
    const double s = sigma(z);
    if (disparity_step <= 0 || baseline <= 0 || fx <= 0) return s;
    const double q = z * z * disparity_step / (fx * baseline);
    return std::sqrt(s * s + q * q / 12.0);
  }
};

/// Parameters of DepthProjector.
struct ProjectionParams {
  int stride = 2;            ///< decimation of the grid used for segmentation (1 = every pixel)
  double min_range = 0.3;    ///< m; nearer depth is ignored
  double max_range = 4.2;    ///< m; background cut (lepp3: 4.2 m)
};

/// Parameters of NormalEstimator.
struct NormalParams {
  int smoothing_radius = 2;      ///< grid cells; edge-aware box filter of depth before differencing
  int step = 2;                  ///< grid cells between the neighbours that span the tangent plane
  double edge_threshold = 0.02;  ///< m at 1 m depth, grows with z^2: larger jumps are depth edges
};

/// A world-frame cloud on the (decimated) depth grid. Row-major, width*height cells.
struct OrganizedCloud {
  int width = 0, height = 0;
  int stride = 1;                          ///< decimation relative to the depth image
  float fx = 0, fy = 0, cx = 0, cy = 0;    ///< intrinsics of the decimated grid
  Eigen::Matrix3f R = Eigen::Matrix3f::Identity();  ///< world_R_camera
  Eigen::Vector3f origin = Eigen::Vector3f::Zero(); ///< camera centre in the world
  std::vector<float> depth;                ///< camera z (m), 0 = no data
  std::vector<Eigen::Vector3f> points;     ///< world frame (valid where depth > 0)
  std::vector<Eigen::Vector3f> normals;    ///< world frame, unit, towards the camera; zero = none

  std::size_t size() const { return depth.size(); }
  std::size_t index(int u, int v) const { return static_cast<std::size_t>(v) * width + u; }
  bool valid(std::size_t i) const { return depth[i] > 0.0f; }
  bool hasNormal(std::size_t i) const { return normals[i].squaredNorm() > 0.5f; }
  /// Projects a world point into grid coordinates; false when behind the camera.
  bool project(const Eigen::Vector3f& x, float& u, float& v, float& z) const;
  /// Whether this frame saw the space at world point x: x projects into the grid (one cell inside
  /// its border) and most valid depths of its 3×3 cells lie no nearer than z(x) − tol (nothing in
  /// front of it). False out of the image, behind the camera, behind an occluder and where the
  /// camera gave no depth (too near, too far, dropouts): there the frame says nothing about x.
  bool sees(const Eigen::Vector3f& x, float tol) const;
  /// Whether world point x lies in the camera's field of view (in front of it, projecting into
  /// the grid, at least `border` cells inside its edge), whatever the depth there.
  bool inView(const Eigen::Vector3f& x, int border = 1) const;
};

/// Depth image → organised world cloud (decimation, range limits, camera pose).
class DepthProjector {
 public:
  explicit DepthProjector(ProjectionParams p = {});
  /// Returns false (and leaves `out` empty) when the frame has no pose or inconsistent sizes.
  bool compute(const RgbdFrame& frame, OrganizedCloud& out) const;
  const ProjectionParams& params() const { return p_; }

 private:
  ProjectionParams p_;
};

/// Normals from grid neighbours of an edge-aware smoothed depth (average 3D gradient).
class NormalEstimator {
 public:
  explicit NormalEstimator(NormalParams p = {});
  void compute(OrganizedCloud& cloud);
  const NormalParams& params() const { return p_; }

 private:
  NormalParams p_;
  std::vector<float> tmp_, smooth_;
};

}  // namespace overstep::perception
