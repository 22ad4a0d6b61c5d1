#pragma once
// One RGB-D frame as every source (TUM recording, synthetic renderer, OpenNI2 camera) delivers it.
#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace overstep::perception {

/// Pinhole intrinsics of the depth image (depth and colour are registered to the same pixels).
struct CameraIntrinsics {
  int width = 640;
  int height = 480;
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;

  /// Asus Xtion-like camera: 640×480, about 58°×45° field of view.
  static CameraIntrinsics xtion();
};

/// A depth image with its colour image, timestamp and camera pose.
/// Camera frame: optical convention (z forward, x right, y down), as in TUM RGB-D.
struct RgbdFrame {
  std::int64_t stamp_ns = 0;            ///< capture time
  std::uint64_t sequence = 0;           ///< index in the source, increasing
  CameraIntrinsics intrinsics;
  std::vector<std::uint16_t> depth;     ///< row-major, width*height, TUM scale (5000 = 1 m), 0 = none
  std::vector<std::uint8_t> rgb;        ///< row-major, width*height*3, may be empty
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();  ///< camera pose in the world
  bool has_pose = false;                ///< false when the source knows no pose for this frame

  static constexpr double kDepthScale = 5000.0;  ///< depth units per metre (TUM RGB-D)
  double depthMetres(int u, int v) const { return depth[static_cast<std::size_t>(v) * intrinsics.width + u] / kDepthScale; }
};

}  // namespace overstep::perception
