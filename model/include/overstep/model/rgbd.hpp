#pragma once
// The sensor contract: one RGB-D frame as every source delivers it (TUM recordings and OpenNI2
// cameras in perception/, the synthetic renderer in sim/) and the one interface of those sources.
// It lives below both, so perception consumes frames without depending on the simulated world.
//
// open() throws std::runtime_error on configuration errors (missing folder, no device). next()
// never throws for bad data: a frame that cannot be delivered (corrupt or truncated PNG, wrong bit
// depth, missing file, non-monotonic timestamp, NaN pose, ...) is skipped, the reason counted in
// stats() and logged, and the next good frame is returned.
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace overstep::model {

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

/// A camera pose at a time: what a recording's groundtruth.txt or a simulated camera path holds.
struct StampedPose {
  double stamp = 0.0;  ///< s
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
};
using CameraTrajectory = std::vector<StampedPose>;

enum class SourceStatus : std::uint8_t {
  Ok = 0,           ///< a frame was delivered
  EndOfStream = 1,  ///< no more frames (recording finished)
  Error = 2,        ///< the source failed (device lost, not opened); see stats().last_error
};
const char* toString(SourceStatus s);

/// Why a frame was skipped.
enum class SkipReason : std::uint8_t {
  MalformedIndexLine = 0,  ///< a line of rgb.txt / depth.txt / groundtruth.txt could not be parsed
  MissingFile,             ///< the image file named by the index does not exist
  CorruptImage,            ///< the file is not a decodable image (corrupt or truncated PNG)
  WrongFormat,             ///< wrong bit depth or channel count (depth must be 16-bit, 1 channel)
  SizeMismatch,            ///< image size differs from the intrinsics / from the colour image
  NonMonotonicTimestamp,   ///< timestamp not after the previous frame's
  InvalidPose,             ///< the pose at the frame's time is NaN / not a rotation
  NoPose,                  ///< the recording has poses but none near this frame's time
  DeviceError,             ///< a camera frame could not be read
  kCount
};
inline constexpr std::size_t kSkipReasonCount = static_cast<std::size_t>(SkipReason::kCount);
const char* toString(SkipReason r);

/// Counters of a source; plain data.
struct SourceStats {
  std::uint64_t delivered = 0;
  std::array<std::uint64_t, kSkipReasonCount> skipped{};
  std::uint64_t missing_rgb = 0;  ///< frames delivered without a colour image (none paired)
  std::string last_skip;          ///< human-readable reason of the most recent skip
  std::string last_error;         ///< set when next() returned Error

  std::uint64_t skippedTotal() const;
  std::uint64_t skippedFor(SkipReason r) const { return skipped[static_cast<std::size_t>(r)]; }
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// Opens the source; throws std::runtime_error when it cannot be opened. Idempotent.
  virtual void open() = 0;
  /// Fills `frame` with the next good frame (reusing its buffers). Skips bad frames.
  virtual SourceStatus next(RgbdFrame& frame) = 0;
  /// Intrinsics of the frames (valid after open()).
  virtual CameraIntrinsics intrinsics() const = 0;
  /// Short description for logs, e.g. "tum:/path/to/recording".
  virtual std::string describe() const = 0;
  /// Number of frames the source expects to deliver (recordings), or -1 if unknown (live).
  virtual std::int64_t size() const { return -1; }
  const SourceStats& stats() const { return stats_; }

 protected:
  /// Counts and logs (spdlog, warn) a skipped frame.
  void skip(SkipReason r, const std::string& detail);
  SourceStats stats_;
};

}  // namespace overstep::model
