#pragma once
// The perception pipeline: RgbdFrame → WorldSnapshot.
//
//   DepthProjector → NormalEstimator → SurfaceSegmenter → ObstacleExtractor → SsvFitter
//        → SurfaceTracker / ObstacleTracker → WorldSnapshot        (+ OctomapFusion, own thread)
//
// Each stage is a small object with its parameters and one job. Parameters come from one YAML
// document (every key optional, documented defaults; unknown keys are errors naming the nearest
// valid key). Frames arrive through a FrameSlot (latest frame wins, drops counted) and snapshots
// leave through a SnapshotChannel (latest snapshot wins).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "overstep/perception/cloud.hpp"
#include "overstep/perception/frame.hpp"
#include "overstep/perception/fusion.hpp"
#include "overstep/perception/obstacles.hpp"
#include "overstep/perception/snapshot.hpp"
#include "overstep/perception/ssv_fit.hpp"
#include "overstep/perception/surfaces.hpp"
#include "overstep/perception/tracking.hpp"

namespace overstep::model {
class Binder;
}

namespace overstep::perception {

struct PipelineParams {
  ProjectionParams projection;
  NormalParams normals;
  SurfaceParams surfaces;
  ObstacleParams obstacles;
  SsvFitParams fit;
  TrackingParams tracking;
  FusionParams fusion;
};

/// The keys of the perception parameters (sections projection … fusion) bound to p's fields.
void describe(model::Binder& b, PipelineParams& p);
/// Reads pipeline parameters from YAML (sections projection, normals, surfaces, obstacles, fit,
/// tracking, fusion; every key optional). Throws std::runtime_error "name:line:col: key: message".
PipelineParams parsePipelineParams(std::string_view yaml, const std::string& name = "<string>");
PipelineParams loadPipelineParams(const std::filesystem::path& file);
/// The parameters as YAML (every key with its value), loadable by parsePipelineParams.
std::string toYaml(const PipelineParams& p);

enum class FrameStatus : std::uint8_t {
  Ok = 0,
  NoPose = 1,       ///< the frame has no camera pose: skipped
  BadFrame = 2,     ///< inconsistent size/intrinsics: skipped
};
const char* toString(FrameStatus s);

class Pipeline {
 public:
  explicit Pipeline(PipelineParams p = {});
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Processes one frame and fills `out` (a new version on success). Never throws for bad data.
  FrameStatus process(const RgbdFrame& frame, WorldSnapshot& out);

  // Intermediate results of the last frame (for tests, the CLI and drawings).
  const OrganizedCloud& cloud() const { return cloud_; }
  const std::vector<SurfaceRegion>& regions() const { return regions_; }
  const std::vector<Detection>& detections() const { return detections_; }
  /// Observed (full-resolution) points of detection k of the last frame.
  const std::vector<Eigen::Vector3f>& detectionPoints(std::size_t k) const { return det_points_[k]; }
  const ObstacleTracker& obstacleTracker() const { return obstacle_tracker_; }
  const SurfaceTracker& surfaceTracker() const { return surface_tracker_; }
  OctomapFusion* fusion() { return fusion_.get(); }
  const PipelineParams& params() const { return p_; }
  std::uint64_t framesProcessed() const { return frames_; }
  /// Sum over all frames of radii grown by the enclosure check (0 when the fitter is exact).
  std::uint64_t enclosureRepairs() const { return repairs_; }

 private:
  void submitFusion(const RgbdFrame& f);
  /// The fitter on one cluster's points, with the depth noise at its range.
  void fitCluster(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support, double fx,
                  std::vector<model::Ssv>& out);
  PipelineParams p_;
  DepthProjector projector_;
  NormalEstimator normals_;
  SurfaceSegmenter segmenter_;
  ObstacleExtractor extractor_;
  SsvFitter fitter_;
  ObstacleTracker obstacle_tracker_;
  SurfaceTracker surface_tracker_;
  std::unique_ptr<OctomapFusion> fusion_;

  OrganizedCloud cloud_;
  std::vector<SurfaceRegion> regions_;
  std::vector<std::int32_t> surface_labels_, obstacle_labels_;
  std::vector<ObstacleCluster> clusters_;
  std::vector<Detection> detections_;
  std::vector<std::vector<Eigen::Vector3f>> det_points_, det_footprint_;
  std::uint64_t version_ = 0, frames_ = 0, repairs_ = 0;
};

/// Latest-value frame hand-over: push() replaces a frame not yet taken (counted as dropped),
/// pop() waits (condition variable, bounded) for a frame.
class FrameSlot {
 public:
  /// Moves the frame in; the caller gets the previous buffer back in `frame` for reuse.
  void push(RgbdFrame& frame);
  /// Waits up to `timeout` for a frame; swaps it into `out`. False on timeout or when closed.
  bool pop(RgbdFrame& out, std::chrono::milliseconds timeout);
  void close();
  bool closed() const;
  std::uint64_t pushed() const;
  std::uint64_t dropped() const;

 private:
  mutable std::mutex m_;
  std::condition_variable cv_;
  RgbdFrame frame_;
  bool full_ = false, closed_ = false;
  std::uint64_t pushed_ = 0, dropped_ = 0;
};

/// The perception thread: takes frames from a FrameSlot, runs the pipeline, publishes snapshots.
class PerceptionRunner {
 public:
  PerceptionRunner(Pipeline& pipeline, SnapshotChannel& out);
  ~PerceptionRunner();
  void start();
  void stop();  ///< closes the slot and joins
  FrameSlot& input() { return slot_; }
  std::uint64_t processed() const { return processed_.load(); }
  std::uint64_t skipped() const { return skipped_.load(); }

 private:
  void run();
  Pipeline& pipeline_;
  SnapshotChannel& out_;
  FrameSlot slot_;
  std::thread thread_;
  std::atomic<std::uint64_t> processed_{0}, skipped_{0};
};

}  // namespace overstep::perception
