// The sensor contract's few functions: FrameSource skip accounting, names, the Xtion intrinsics.
#include "overstep/model/rgbd.hpp"

#include <spdlog/spdlog.h>

namespace overstep::model {

CameraIntrinsics CameraIntrinsics::xtion() {
  // 640×480 with fx = fy = 570.3 px: 58.6° × 45.6° field of view (the Xtion/Kinect v1 values
  // commonly used for their registered depth).
  CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = 570.3;
  k.fy = 570.3;
  k.cx = 319.5;
  k.cy = 239.5;
  return k;
}

const char* toString(SourceStatus s) {
  switch (s) {
    case SourceStatus::Ok: return "ok";
    case SourceStatus::EndOfStream: return "end of stream";
    case SourceStatus::Error: return "error";
  }
  return "?";
}

const char* toString(SkipReason r) {
  switch (r) {
    case SkipReason::MalformedIndexLine: return "malformed_index_line";
    case SkipReason::MissingFile: return "missing_file";
    case SkipReason::CorruptImage: return "corrupt_image";
    case SkipReason::WrongFormat: return "wrong_format";
    case SkipReason::SizeMismatch: return "size_mismatch";
    case SkipReason::NonMonotonicTimestamp: return "non_monotonic_timestamp";
    case SkipReason::InvalidPose: return "invalid_pose";
    case SkipReason::NoPose: return "no_pose";
    case SkipReason::DeviceError: return "device_error";
    case SkipReason::kCount: break;
  }
  return "?";
}

std::uint64_t SourceStats::skippedTotal() const {
  std::uint64_t n = 0;
  for (auto c : skipped) n += c;
  return n;
}

void FrameSource::skip(SkipReason r, const std::string& detail) {
  const auto i = static_cast<std::size_t>(r);
  if (i < kSkipReasonCount) ++stats_.skipped[i];
  stats_.last_skip = std::string(toString(r)) + ": " + detail;
  // Rate-limit: the first few of each reason, then every 100th, so a broken recording cannot
  // flood the log.
  const auto n = i < kSkipReasonCount ? stats_.skipped[i] : 0;
  if (n <= 5 || n % 100 == 0)
    spdlog::warn("{}: frame skipped ({}): {} [{} so far]", describe(), toString(r), detail, n);
}

}  // namespace overstep::model
