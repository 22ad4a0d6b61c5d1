#pragma once
// TUM RGB-D recordings: reader (TumSource), writer (TumWriter) and the index parsers.
//
// Layout of a recording folder:
//   rgb/<t>.png      8-bit colour PNG        rgb.txt          "timestamp filename" per line
//   depth/<t>.png    16-bit PNG, 5000 = 1 m  depth.txt        "timestamp filename" per line
//   groundtruth.txt  "t tx ty tz qx qy qz qw" (camera optical frame in the world); required unless
//                    TumOptions::require_groundtruth is false (then frames come without a pose)
//   camera.yaml      intrinsics (overstep extension). Without it: TumOptions::camera (a preset of
//                    the published cameras), else the preset the folder name names (freiburg1/2/3,
//                    as the published sequences are named), else the ROS default with a warning.
// Lines starting with '#' and blank lines are ignored. Each depth image is paired with the colour
// image nearest in time (within max_pair_dt); the pose is interpolated at the depth timestamp.
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/perception/source.hpp"
#include "overstep/perception/png.hpp"

namespace overstep::perception {

/// One entry of rgb.txt / depth.txt.
struct TumIndexEntry {
  double stamp = 0.0;     ///< seconds
  std::string file;       ///< relative to the recording folder
  int line = 0;           ///< 1-based line in the index file
};

/// One line of groundtruth.txt. `valid` is false when any value is NaN/inf or the quaternion
/// has (near) zero norm; such samples are kept so that frames near them are skipped.
struct TumPoseSample {
  double stamp = 0.0;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  bool valid = true;
  int line = 0;
};

/// A line the parser rejected.
struct TumParseIssue {
  int line = 0;
  std::string message;
};

/// Parses an rgb.txt / depth.txt text. Never throws; malformed lines go to `issues`.
std::vector<TumIndexEntry> parseTumIndex(std::string_view text, std::vector<TumParseIssue>* issues = nullptr);
/// Parses a groundtruth.txt text. Never throws; malformed lines go to `issues`.
std::vector<TumPoseSample> parseTumTrajectory(std::string_view text,
                                              std::vector<TumParseIssue>* issues = nullptr);

/// Pose at time t from samples sorted by time: linear in translation, slerp in rotation.
/// Returns false when t lies further than `max_gap` outside the samples' time range, or when an
/// involved sample is invalid (then *invalid, if given, is set to true).
/// `max_span` > 0: two samples further apart than this are not interpolated across (false, and
/// *gap, if given, set to true): motion capture that lost the markers is not a straight line.
bool interpolatePose(const std::vector<TumPoseSample>& samples, double t, double max_gap,
                     Eigen::Isometry3d& pose, bool* invalid = nullptr, double max_span = 0.0, bool* gap = nullptr);

/// Intrinsics of the published TUM RGB-D cameras (the dataset's calibration page): "fr1", "fr2",
/// "fr3" (Freiburg 1/2/3) and "ros" (the ROS default 525/525/319.5/239.5 the dataset recommends
/// for uncalibrated use), 640 x 480. Throws std::invalid_argument naming the presets otherwise.
CameraIntrinsics tumCameraPreset(const std::string& name);
/// The preset a folder name names ("rgbd_dataset_freiburg2_desk" -> "fr2"), or "".
std::string tumCameraFromFolderName(const std::string& folder);

struct TumOptions {
  double max_pair_dt = 0.02;     ///< s, colour-depth pairing tolerance (as TUM's associate.py)
  double max_pose_gap = 0.05;    ///< s, how far outside the ground-truth range a pose may be clamped
  bool require_pose = true;      ///< with groundtruth.txt present: skip frames without a pose
  bool load_rgb = true;          ///< false: deliver depth only (faster)
  /// false: a folder without groundtruth.txt is read, its frames without a pose (has_pose false);
  /// true: it is an error at open().
  bool require_groundtruth = true;
  /// s: ground-truth samples further apart than this are not interpolated across; frames in such
  /// a gap are skipped (counted as NoPose and in TumSource::poseGapSkips()). <= 0: no limit.
  double max_interpolation_gap = 0.25;
  /// Intrinsics preset (tumCameraPreset) used over camera.yaml and the folder name; "": none.
  std::string camera;
};

class TumSource final : public FrameSource {
 public:
  explicit TumSource(std::filesystem::path dir, TumOptions options = {});
  void open() override;
  SourceStatus next(RgbdFrame& frame) override;
  CameraIntrinsics intrinsics() const override { return intrinsics_; }
  std::string describe() const override;
  std::int64_t size() const override { return static_cast<std::int64_t>(depth_.size()); }

  /// Restart from the first frame (statistics are kept).
  void rewind();
  bool hasGroundTruth() const { return !poses_.empty(); }
  const std::vector<TumPoseSample>& groundTruth() const { return poses_; }
  /// Where the intrinsics came from: "camera.yaml", "preset fr1 (option)", "preset fr2 (folder
  /// name)" or "ROS default (no camera.yaml, folder name names no camera)".
  const std::string& intrinsicsOrigin() const { return intrinsics_origin_; }
  /// Things the caller must show the user (e.g. intrinsics that were guessed); set by open().
  const std::vector<std::string>& warnings() const { return warnings_; }
  std::uint64_t poseGapSkips() const { return pose_gap_skips_; }

 private:
  std::filesystem::path dir_;
  TumOptions options_;
  CameraIntrinsics intrinsics_ = CameraIntrinsics::xtion();
  std::vector<TumIndexEntry> depth_;
  std::vector<TumIndexEntry> rgb_;
  std::vector<TumPoseSample> poses_;
  std::size_t cursor_ = 0;
  double last_stamp_ = -1e300;
  bool opened_ = false;
  std::uint64_t sequence_ = 0;
  std::string intrinsics_origin_;
  std::vector<std::string> warnings_;
  std::uint64_t pose_gap_skips_ = 0;
  PngImage depth_image_, rgb_image_;  ///< decoded images, reused from frame to frame
};

/// Writes a TUM-layout recording. Timestamps are written with microsecond precision.
class TumWriter {
 public:
  /// Creates dir (and rgb/, depth/); throws std::runtime_error if it cannot.
  TumWriter(std::filesystem::path dir, const CameraIntrinsics& intrinsics);
  ~TumWriter();
  TumWriter(const TumWriter&) = delete;
  TumWriter& operator=(const TumWriter&) = delete;

  /// Writes the frame's images (rgb only when present) and, if it has a pose, its pose.
  void write(const RgbdFrame& frame);
  /// Flushes and closes the index files (also done by the destructor).
  void close();
  std::size_t frames() const { return frames_; }

 private:
  struct Impl;
  Impl* impl_;
  std::size_t frames_ = 0;
};

/// Reads a camera trajectory in TUM groundtruth format "t tx ty tz qx qy qz qw". Throws
/// std::runtime_error "file:line: message" on unreadable files, malformed lines or invalid poses.
CameraTrajectory loadTumTrajectory(const std::string& file);

/// Opens `source` and writes all its frames as a TUM-layout recording into `dir` (intrinsics from
/// the source). Returns the number of frames written; throws std::runtime_error on I/O errors.
std::size_t writeTumRecording(FrameSource& source, const std::filesystem::path& dir);

/// Reads intrinsics from camera.yaml (keys width, height, fx, fy, cx, cy); throws on errors.
CameraIntrinsics loadIntrinsics(const std::filesystem::path& file);
void saveIntrinsics(const std::filesystem::path& file, const CameraIntrinsics& k);

}  // namespace overstep::perception
