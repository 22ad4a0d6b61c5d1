#include "overstep/sim/head_camera.hpp"

#include <cmath>
#include <random>
#include <stdexcept>

namespace overstep::sim {

HeadCameraOptions headCameraOptions(const model::Model& model, double scale) {
  const model::CameraInfo& c = model.camera();
  HeadCameraOptions o;
  const double s = scale > 0.0 ? scale : 1.0;
  o.intrinsics.width = std::max(8, static_cast<int>(std::lround(c.width * s)));
  o.intrinsics.height = std::max(8, static_cast<int>(std::lround(c.height * s)));
  const double hfov = c.hfov > 0.0 ? c.hfov : 58.0 * M_PI / 180.0;
  const double vfov = c.vfov > 0.0 ? c.vfov : 45.0 * M_PI / 180.0;
  o.intrinsics.fx = 0.5 * o.intrinsics.width / std::tan(0.5 * hfov);
  o.intrinsics.fy = 0.5 * o.intrinsics.height / std::tan(0.5 * vfov);
  o.intrinsics.cx = 0.5 * (o.intrinsics.width - 1);
  o.intrinsics.cy = 0.5 * (o.intrinsics.height - 1);
  o.noise.min_range = c.min_range;
  o.noise.max_range = c.max_range;
  return o;
}

HeadCamera::HeadCamera(const Scene& scene, const model::Model& model, PostureReader posture, HeadCameraOptions options)
    : scene_(scene), model_(&model), data_(model), posture_(std::move(posture)), opt_(options) {
  if (model.camera().frame.empty()) throw std::runtime_error("head camera: robot '" + model.name() + "' has no camera (robot.yaml camera: frame)");
  frame_ = model.findFrame(model.camera().frame);
  if (frame_ < 0) throw std::runtime_error("head camera: unknown camera frame '" + model.camera().frame + "'");
  if (!(opt_.rate > 0.0)) throw std::runtime_error("head camera: rate must be > 0 Hz");
  q_ = model.qComfort();
}

HeadCamera::~HeadCamera() = default;

void HeadCamera::open() {
  if (!renderer_) renderer_ = std::make_unique<SceneRenderer>(scene_);
}

std::string HeadCamera::describe() const {
  return "head_camera:" + (scene_.name.empty() ? std::string("scene") : scene_.name) + " (" + model_->camera().frame + ")";
}

Eigen::Isometry3d HeadCamera::cameraPose(const Eigen::VectorXd& q) {
  model::forwardKinematics(*model_, data_, q);
  const model::Transform T = model::framePose(*model_, data_, frame_);
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = T.R;
  out.translation() = T.p;
  return out;
}

void HeadCamera::render(const Eigen::VectorXd& q, double t, RgbdFrame& frame) {
  open();
  renderer_->setTime(t);
  std::mt19937_64 rng(opt_.seed + sequence_);
  renderFrame(*renderer_, cameraPose(q), opt_.intrinsics, opt_.noise, rng, frame);
  frame.stamp_ns = std::llround(t * 1e9);
  last_t_ = t;
  frame.sequence = sequence_++;
  ++stats_.delivered;
}

SourceStatus HeadCamera::next(RgbdFrame& frame) {
  double t = 0.0;
  if (!posture_ || !posture_(q_, t)) {
    if (sequence_ == 0) {
      stats_.last_error = "no posture from the robot yet";
      return SourceStatus::Error;
    }
    // Nothing new: the robot stands still (or the tap is decimated); render the last posture at
    // the next frame time so that perception keeps observing.
    t = last_t_ + 1.0 / opt_.rate;
  }
  if (q_.size() != model_->nq() || !q_.allFinite()) {
    skip(model::SkipReason::InvalidPose, "posture is not finite or of another robot");
    stats_.last_error = "invalid posture";
    return SourceStatus::Error;
  }
  render(q_, t, frame);
  return SourceStatus::Ok;
}

}  // namespace overstep::sim
