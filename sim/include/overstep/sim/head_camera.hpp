#pragma once
// The simulated head camera: a model::FrameSource that renders the scene (Embree, with the
// depth-noise model) from the pose of the robot's camera frame (robot.yaml `camera: frame`) at the
// robot's current posture, as the camera on Lola's head sees it. The camera pose handed to
// perception is the forward kinematics of the simulated posture — never the scene's camera path.
//
// Mount: the camera sits rigidly on the head; the head's pan/tilt joints are ordinary joints of the
// model, held near their comfort pose by the comfort cost (lola: tilt 0.6 rad down, no pan), so
// the camera looks at the ground about 1–3.5 m ahead of the robot and turns with the torso.
// There is no gaze control.
//
// Time: objects with a time window (scene keys appears_at / vanishes_at) are rendered only inside
// it, at the time the posture belongs to (the walk's time since its start).
//
// next() reads the newest posture through a PostureReader (the control loop's posture tap: a
// lock-free triple buffer, never blocking the control thread) and renders one frame; it does not
// pace itself (the perception stage's thread calls it at its rate, 30 Hz by default). render()
// is the synchronous path for a caller that owns the posture (tests, the faster-than-real-time
// walk of `overstep walk --perceive`).
#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "overstep/model/kinematics.hpp"
#include "overstep/model/rgbd.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::sim {

/// Reads the newest posture q_M (floating base included) and the time t (s) it belongs to. Must
/// not block; false when there is none (yet).
using PostureReader = std::function<bool(Eigen::VectorXd& q, double& t)>;

struct HeadCameraOptions {
  double rate = 30.0;             ///< Hz: frames per second of walk time (stamps, pacing by the caller)
  CameraIntrinsics intrinsics;    ///< image size and focal lengths
  DepthNoise noise;               ///< sensor model (ranges from robot.yaml)
  std::uint64_t seed = 1;         ///< frame i uses seed + i
};

/// The options of a robot's camera (robot.yaml `camera:`): size and field of view give the
/// intrinsics, min/max range the noise model's range limits. `scale` < 1 renders a smaller image
/// with the same field of view (tests, slow machines).
HeadCameraOptions headCameraOptions(const model::Model& model, double scale = 1.0);

class HeadCamera final : public model::FrameSource {
 public:
  /// Throws std::runtime_error when the robot has no camera frame. Keeps a reference to `model`.
  HeadCamera(const Scene& scene, const model::Model& model, PostureReader posture, HeadCameraOptions options);
  ~HeadCamera() override;

  void open() override;
  /// Renders the scene at the newest posture; SourceStatus::Error (stats().last_error) while no
  /// posture is available.
  SourceStatus next(RgbdFrame& frame) override;
  CameraIntrinsics intrinsics() const override { return opt_.intrinsics; }
  std::string describe() const override;

  /// The camera's optical frame in the world at posture q (forward kinematics).
  Eigen::Isometry3d cameraPose(const Eigen::VectorXd& q);
  /// Renders one frame at posture q and time t (s): stamp t, the next sequence number.
  void render(const Eigen::VectorXd& q, double t, RgbdFrame& frame);
  const HeadCameraOptions& options() const { return opt_; }
  std::uint64_t rendered() const { return sequence_; }

 private:
  Scene scene_;
  const model::Model* model_;
  model::Data data_;
  int frame_ = -1;
  PostureReader posture_;
  HeadCameraOptions opt_;
  std::unique_ptr<SceneRenderer> renderer_;
  Eigen::VectorXd q_;
  std::uint64_t sequence_ = 0;
  double last_t_ = 0.0;
};

}  // namespace overstep::sim
