#pragma once
// Live OpenNI2 cameras (Asus Xtion, Kinect v1, ...) and .oni recordings through the FrameSource
// interface. Built only with OpenNI2 (OVERSTEP_HAVE_OPENNI2; Debian libopenni2-dev).
#include <memory>
#include <string>

#include "overstep/perception/source.hpp"

namespace overstep::perception {

#ifdef OVERSTEP_HAVE_OPENNI2
class OpenNI2Source final : public FrameSource {
 public:
  /// uri: empty for the first device found, a device URI, or the path of an .oni file.
  explicit OpenNI2Source(std::string uri);
  ~OpenNI2Source() override;
  /// Throws std::runtime_error when OpenNI2 cannot initialise or the device / file cannot open.
  void open() override;
  SourceStatus next(RgbdFrame& frame) override;
  CameraIntrinsics intrinsics() const override { return intrinsics_; }
  std::string describe() const override;
  std::int64_t size() const override { return frames_; }
  bool isFile() const { return is_file_; }

 private:
  struct Impl;
  std::string uri_;
  std::unique_ptr<Impl> impl_;
  CameraIntrinsics intrinsics_ = CameraIntrinsics::xtion();
  std::int64_t frames_ = -1;
  bool is_file_ = false;
  std::uint64_t sequence_ = 0;
  std::int64_t last_stamp_ns_ = -1;
};
#endif

/// True when this build can open OpenNI2 devices and .oni files.
bool haveOpenNI2();

}  // namespace overstep::perception
