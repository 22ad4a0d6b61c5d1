#pragma once
// One interface for every source of RGB-D frames: TUM recordings (tum.hpp), the synthetic
// renderer (render.hpp) and OpenNI2 cameras / .oni files (openni2.hpp).
//
// open() throws std::runtime_error on configuration errors (missing folder, no device). next()
// never throws for bad data: a frame that cannot be delivered (corrupt or truncated PNG, wrong bit
// depth, missing file, non-monotonic timestamp, NaN pose, ...) is skipped, the reason counted in
// stats() and logged, and the next good frame is returned.
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "overstep/perception/frame.hpp"

namespace overstep::perception {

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

/// Opens a source from a URI-like spec:
///   "tum:DIR" or a directory       → TumSource
///   "oni:FILE.oni" or "*.oni"       → OpenNI2 recording (when built with OpenNI2)
///   "openni2" / "openni2:URI"       → live OpenNI2 device
/// The synthetic renderer needs a scene and a trajectory; construct RenderSource directly.
/// Throws std::runtime_error for unknown specs. The source is returned not yet opened.
std::unique_ptr<FrameSource> makeSource(const std::string& spec);

}  // namespace overstep::perception
