// OpenNI2 source: live devices (Asus Xtion, Kinect v1 via drivers) and .oni recordings.
#include "overstep/perception/openni2.hpp"

#include <cmath>
#include <stdexcept>

#ifdef OVERSTEP_HAVE_OPENNI2
#include <OpenNI.h>
#endif

namespace overstep::perception {

#ifdef OVERSTEP_HAVE_OPENNI2
bool haveOpenNI2() { return true; }

struct OpenNI2Source::Impl {
  openni::Device device;
  openni::VideoStream depth;
  openni::VideoStream color;
  openni::VideoFrameRef depth_frame;
  openni::VideoFrameRef color_frame;
  bool has_color = false;
  bool initialised = false;
  ~Impl() {
    if (depth.isValid()) { depth.stop(); depth.destroy(); }
    if (color.isValid()) { color.stop(); color.destroy(); }
    if (device.isValid()) device.close();
  }
};

OpenNI2Source::OpenNI2Source(std::string uri) : uri_(std::move(uri)) {}
OpenNI2Source::~OpenNI2Source() {
  const bool init = impl_ && impl_->initialised;
  impl_.reset();
  if (init) openni::OpenNI::shutdown();
}

std::string OpenNI2Source::describe() const { return uri_.empty() ? "openni2:(first device)" : "openni2:" + uri_; }

void OpenNI2Source::open() {
  if (impl_) return;
  auto impl = std::make_unique<Impl>();
  if (openni::OpenNI::initialize() != openni::STATUS_OK)
    throw std::runtime_error(describe() + ": OpenNI2 initialisation failed: " + openni::OpenNI::getExtendedError());
  impl->initialised = true;
  is_file_ = uri_.size() > 4 && uri_.compare(uri_.size() - 4, 4, ".oni") == 0;
  const char* uri = uri_.empty() ? openni::ANY_DEVICE : uri_.c_str();
  // What OpenNI2 sees, for the error messages: a missing camera is the common case.
  std::string found;
  if (!is_file_) {
    openni::Array<openni::DeviceInfo> list;
    openni::OpenNI::enumerateDevices(&list);
    for (int i = 0; i < list.getSize(); ++i)
      found += std::string(i ? ", " : "") + list[i].getUri() + " (" + list[i].getVendor() + " " + list[i].getName() + ")";
    if (list.getSize() == 0) {
      impl.reset();
      openni::OpenNI::shutdown();
      throw std::runtime_error(describe() + ": no OpenNI2 device attached (OpenNI2 found no device; is the camera "
                               "plugged in and its driver installed?)");
    }
  }
  if (impl->device.open(uri) != openni::STATUS_OK) {
    const std::string err = openni::OpenNI::getExtendedError();
    impl.reset();
    openni::OpenNI::shutdown();
    throw std::runtime_error(describe() + ": cannot open " + (is_file_ ? "recording" : "device") + ": " + err +
                             (is_file_ ? std::string() : "; OpenNI2 found: " + found));
  }
  auto fail = [&](const std::string& what) {
    const std::string err = openni::OpenNI::getExtendedError();
    impl.reset();
    openni::OpenNI::shutdown();
    throw std::runtime_error(describe() + ": " + what + ": " + err);
  };
  if (impl->depth.create(impl->device, openni::SENSOR_DEPTH) != openni::STATUS_OK) fail("no depth stream");
  if (!is_file_) {
    openni::VideoMode mode = impl->depth.getVideoMode();
    mode.setResolution(640, 480);
    mode.setFps(30);
    mode.setPixelFormat(openni::PIXEL_FORMAT_DEPTH_1_MM);
    impl->depth.setVideoMode(mode);  // best effort: keep the device's mode when refused
  }
  if (impl->device.hasSensor(openni::SENSOR_COLOR) && impl->color.create(impl->device, openni::SENSOR_COLOR) == openni::STATUS_OK) {
    impl->has_color = true;
    if (!is_file_ && impl->device.isImageRegistrationModeSupported(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR))
      impl->device.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR);
  }
  if (impl->depth.start() != openni::STATUS_OK) fail("cannot start depth stream");
  if (impl->has_color && impl->color.start() != openni::STATUS_OK) impl->has_color = false;
  const openni::VideoMode mode = impl->depth.getVideoMode();
  intrinsics_.width = mode.getResolutionX();
  intrinsics_.height = mode.getResolutionY();
  const double hfov = impl->depth.getHorizontalFieldOfView(), vfov = impl->depth.getVerticalFieldOfView();
  if (hfov > 0 && vfov > 0) {
    intrinsics_.fx = intrinsics_.width / (2.0 * std::tan(hfov / 2));
    intrinsics_.fy = intrinsics_.height / (2.0 * std::tan(vfov / 2));
  }
  intrinsics_.cx = (intrinsics_.width - 1) / 2.0;
  intrinsics_.cy = (intrinsics_.height - 1) / 2.0;
  if (is_file_) {
    if (openni::PlaybackControl* pc = impl->device.getPlaybackControl()) {
      pc->setRepeatEnabled(false);
      pc->setSpeed(-1.0f);  // as fast as we read, frame by frame
      frames_ = pc->getNumberOfFrames(impl->depth);
    }
  }
  impl_ = std::move(impl);
}

SourceStatus OpenNI2Source::next(RgbdFrame& frame) {
  if (!impl_) {
    stats_.last_error = "not opened";
    return SourceStatus::Error;
  }
  for (int attempt = 0; attempt < 100; ++attempt) {
    if (is_file_ && frames_ >= 0 && static_cast<std::int64_t>(sequence_ + stats_.skippedTotal()) >= frames_)
      return SourceStatus::EndOfStream;
    int ready = -1;
    openni::VideoStream* streams[] = {&impl_->depth};
    const openni::Status st = openni::OpenNI::waitForAnyStream(streams, 1, &ready, is_file_ ? 2000 : 1000);
    if (st != openni::STATUS_OK) {
      if (is_file_) return SourceStatus::EndOfStream;
      stats_.last_error = std::string("no frame from the device: ") + openni::OpenNI::getExtendedError();
      return SourceStatus::Error;
    }
    if (impl_->depth.readFrame(&impl_->depth_frame) != openni::STATUS_OK || !impl_->depth_frame.isValid()) {
      skip(SkipReason::DeviceError, "depth frame could not be read");
      continue;
    }
    const auto& df = impl_->depth_frame;
    const std::int64_t stamp_ns = static_cast<std::int64_t>(df.getTimestamp()) * 1000;
    if (stamp_ns <= last_stamp_ns_) {
      skip(SkipReason::NonMonotonicTimestamp, "depth timestamp " + std::to_string(stamp_ns) + " ns not after the previous one");
      continue;
    }
    const int w = df.getWidth(), h = df.getHeight();
    if (w != intrinsics_.width || h != intrinsics_.height) {
      skip(SkipReason::SizeMismatch, "depth frame " + std::to_string(w) + "x" + std::to_string(h));
      continue;
    }
    const auto fmt = df.getVideoMode().getPixelFormat();
    double to_tum = 0;
    if (fmt == openni::PIXEL_FORMAT_DEPTH_1_MM) to_tum = RgbdFrame::kDepthScale / 1000.0;
    else if (fmt == openni::PIXEL_FORMAT_DEPTH_100_UM) to_tum = RgbdFrame::kDepthScale / 10000.0;
    else {
      skip(SkipReason::WrongFormat, "unsupported depth pixel format " + std::to_string(static_cast<int>(fmt)));
      continue;
    }
    const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    frame.depth.resize(n);
    const auto* src = static_cast<const std::uint8_t*>(df.getData());
    const int stride = df.getStrideInBytes();
    for (int v = 0; v < h; ++v) {
      const auto* row = reinterpret_cast<const openni::DepthPixel*>(src + static_cast<std::ptrdiff_t>(v) * stride);
      for (int u = 0; u < w; ++u) {
        const long q = std::lround(row[u] * to_tum);
        frame.depth[static_cast<std::size_t>(v) * w + u] = static_cast<std::uint16_t>(q > 65535 ? 0 : q);
      }
    }
    frame.rgb.clear();
    if (impl_->has_color && impl_->color.readFrame(&impl_->color_frame) == openni::STATUS_OK && impl_->color_frame.isValid() &&
        impl_->color_frame.getWidth() == w && impl_->color_frame.getHeight() == h &&
        impl_->color_frame.getVideoMode().getPixelFormat() == openni::PIXEL_FORMAT_RGB888) {
      frame.rgb.resize(3 * n);
      const auto* c = static_cast<const std::uint8_t*>(impl_->color_frame.getData());
      const int cs = impl_->color_frame.getStrideInBytes();
      for (int v = 0; v < h; ++v) std::copy(c + static_cast<std::ptrdiff_t>(v) * cs, c + static_cast<std::ptrdiff_t>(v) * cs + 3 * w, frame.rgb.data() + static_cast<std::size_t>(v) * 3 * w);
    } else {
      ++stats_.missing_rgb;
    }
    frame.stamp_ns = stamp_ns;
    frame.sequence = sequence_++;
    frame.intrinsics = intrinsics_;
    frame.world_T_camera = Eigen::Isometry3d::Identity();
    frame.has_pose = false;
    last_stamp_ns_ = stamp_ns;
    ++stats_.delivered;
    return SourceStatus::Ok;
  }
  stats_.last_error = "too many unreadable frames in a row";
  return SourceStatus::Error;
}
#else
bool haveOpenNI2() { return false; }
#endif

}  // namespace overstep::perception
