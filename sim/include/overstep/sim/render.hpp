#pragma once
// Synthetic RGB-D frames: an Embree 3 ray caster over a scene file's triangles with a depth-noise
// model of a Kinect/Xtion-class camera. Deterministic for a given seed.
//
// Noise model (DepthNoise), applied per pixel in this order:
//  1. range limits: nothing is measured nearer than min_range or beyond max_range (0 = no data);
//  2. grazing angles: dropout probability ramps from 0 at grazing_start to 1 at grazing_full
//     (angle between the ray and the surface normal);
//  3. depth edges: a pixel whose 4-neighbour depth differs by more than edge_jump (relative)
//     drops out with probability edge_dropout;
//  4. random dropouts with probability random_dropout;
//  5. axial Gaussian noise σ(z) = sigma_base + sigma_quad · (z − sigma_z0)² (Nguyen et al. 2012:
//     1.2 mm + 1.9 mm·(z − 0.4 m)²);
//  6. disparity quantisation (steps of disparity_step pixels for baseline × fx), then the
//     TUM depth unit (1/5000 m).
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "overstep/model/rgbd.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::sim {

using model::CameraIntrinsics;
using model::CameraTrajectory;
using model::RgbdFrame;
using model::SourceStatus;
using model::StampedPose;

struct DepthNoise {
  bool enabled = true;
  double min_range = 0.4;          ///< m
  double max_range = 4.5;          ///< m
  double sigma_base = 0.0012;      ///< m
  double sigma_quad = 0.0019;      ///< m per m²
  double sigma_z0 = 0.4;           ///< m
  double grazing_start = 1.22;     ///< rad (70°)
  double grazing_full = 1.48;      ///< rad (85°)
  double edge_jump = 0.05;         ///< relative depth jump that marks an edge
  double edge_dropout = 0.5;       ///< probability that an edge pixel has no data
  double random_dropout = 0.002;
  double baseline = 0.075;         ///< m, projector–camera baseline for disparity quantisation
  double disparity_step = 0.125;   ///< px; 0 disables disparity quantisation

  /// No noise at all: exact depth (still range-limited and quantised to the TUM unit).
  static DepthNoise none();
  double sigma(double z) const { return sigma_base + sigma_quad * (z - sigma_z0) * (z - sigma_z0); }
};

/// Camera pose (optical frame: z forward, x right, y down) in the world (x forward, z up) of a
/// camera at (x, y, height) looking along heading `yaw`, tilted down by `pitch` (rad).
Eigen::Isometry3d cameraPose(double x, double y, double height, double yaw, double pitch);

/// Samples a scene's suggested camera path at its rate (at least one pose).
CameraTrajectory trajectoryFromPath(const CameraPath& path, double floor_z = 0.0);
/// Builds a trajectory from a spec:
///   "scene" (or empty)                      the scene's suggested path
///   "static:x,y,height,yaw,pitch"           one pose (repeated for --frames)
///   "line:x0,y0,x1,y1,height,pitch[,speed]" straight walk, heading along the line
/// (A trajectory file in TUM groundtruth format is read by perception::loadTumTrajectory.)
/// Throws std::runtime_error with a clear message on bad specs.
CameraTrajectory makeTrajectory(const std::string& spec, const Scene& scene);
/// True when `spec` is one of the forms makeTrajectory() reads (not a file name).
bool isTrajectorySpec(const std::string& spec);
/// Resamples to exactly n poses evenly spaced in time over the trajectory (n >= 1); a single pose
/// is repeated at 30 Hz.
CameraTrajectory resampleTrajectory(const CameraTrajectory& trajectory, std::size_t n);

/// Per-pixel ground truth a render can also produce.
struct RenderTruth {
  std::vector<float> depth;          ///< exact z depth (m), 0 where nothing was hit
  std::vector<std::int32_t> object;  ///< scene object index, -1 floor, -2 nothing
};

/// An Embree device + BVH of one scene; build once, render many frames (thread-compatible:
/// rendering from several threads at once is safe).
class SceneRenderer {
 public:
  explicit SceneRenderer(const Scene& scene);
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  const Scene& scene() const { return scene_; }
  /// Shows exactly the objects that exist at time t (SceneObject::existsAt; objects without a time
  /// window always). Not thread-safe against rendering (it recommits the BVH when the set
  /// changes). Returns whether the set changed. A new renderer shows the scene at t = 0.
  bool setTime(double t);

  /// Casts one ray (world frame, unit dir); returns the hit distance or a negative value.
  /// Optionally the geometric normal (unit, facing the ray) and the object index.
  double cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
              Eigen::Vector3d* normal = nullptr, std::int32_t* object = nullptr) const;

  struct Impl;

 private:
  Scene scene_;
  std::unique_ptr<Impl> impl_;
  friend void renderFrame(const SceneRenderer&, const Eigen::Isometry3d&, const CameraIntrinsics&,
                          const DepthNoise&, std::mt19937_64&, RgbdFrame&, RenderTruth*);
};

/// Renders one frame into `out` (buffers reused). The frame's pose is set (has_pose = true);
/// stamp and sequence are left to the caller.
void renderFrame(const SceneRenderer& renderer, const Eigen::Isometry3d& world_T_camera,
                 const CameraIntrinsics& intrinsics, const DepthNoise& noise, std::mt19937_64& rng,
                 RgbdFrame& out, RenderTruth* truth = nullptr);
/// Convenience: renders into a new frame.
RgbdFrame renderFrame(const SceneRenderer& renderer, const Eigen::Isometry3d& world_T_camera,
                      const CameraIntrinsics& intrinsics, const DepthNoise& noise,
                      std::mt19937_64& rng);

/// A FrameSource that renders a scene along a trajectory. Frame i uses seed + i, so any frame is
/// reproducible on its own.
class RenderSource final : public model::FrameSource {
 public:
  RenderSource(const Scene& scene, CameraTrajectory trajectory,
               CameraIntrinsics intrinsics = CameraIntrinsics::xtion(), DepthNoise noise = {},
               std::uint64_t seed = 1);
  ~RenderSource() override;
  void open() override;
  SourceStatus next(RgbdFrame& frame) override;
  CameraIntrinsics intrinsics() const override { return intrinsics_; }
  std::string describe() const override;
  std::int64_t size() const override { return static_cast<std::int64_t>(trajectory_.size()); }
  const SceneRenderer& renderer() const { return *renderer_; }

 private:
  const Scene scene_;
  CameraTrajectory trajectory_;
  CameraIntrinsics intrinsics_;
  DepthNoise noise_;
  std::uint64_t seed_;
  std::unique_ptr<SceneRenderer> renderer_;
  std::size_t cursor_ = 0;
};

struct RecordingOptions {
  std::size_t frames = 0;       ///< 0: one frame per trajectory pose
  std::uint64_t seed = 1;
  DepthNoise noise;
  CameraIntrinsics intrinsics = CameraIntrinsics::xtion();
};

/// The source of a recording: the trajectory resampled to options.frames (when > 0) rendered with
/// the options' noise, intrinsics and seed. Throws std::runtime_error for an empty trajectory.
/// perception::writeTumRecording() writes any source in TUM layout.
std::unique_ptr<RenderSource> recordingSource(const Scene& scene, const CameraTrajectory& trajectory,
                                              const RecordingOptions& options);

/// Copies the scene file into out_dir as `scene.yaml`, and the meshes it references under the
/// same relative paths, so a recording carries its ground truth. Throws std::runtime_error on
/// I/O errors.
void copySceneFiles(const Scene& scene, const std::filesystem::path& out_dir);

}  // namespace overstep::sim
