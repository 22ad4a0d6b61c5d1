#pragma once
// Temporal fusion in an OctoMap: clouds are inserted with ray casting (free space along every
// ray, occupied at its end) in a thread of its own, at a lower rate than the camera. For every
// tracked obstacle the map tells whether its space holds occupied voxels (confirmed) or has been
// seen free since (the obstacle left). Hand-over is latest-value in both directions; the thread
// sleeps on a condition variable, never spins.
#include <Eigen/Core>

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "overstep/model/ssv.hpp"

namespace overstep::perception {

struct FusionParams {
  bool enabled = true;
  bool threaded = true;           ///< false: integrate synchronously in the caller (tests, replay)
  int every_n_frames = 3;         ///< submit one frame in n
  double resolution = 0.05;       ///< m, voxel edge
  double max_range = 4.0;         ///< m, rays longer than this are truncated (no occupied end)
  int point_stride = 4;           ///< grid cells between the inserted points
  double prob_hit = 0.7, prob_miss = 0.4;
  double clamp_min = 0.12, clamp_max = 0.97;
  int min_free_voxels = 3;        ///< "seen free": no occupied voxel and at least this many free
};

struct FusionQuery {
  std::uint32_t id = 0;
  std::vector<model::Ssv> parts;
  /// Voxels whose centre is below this height are not counted (the obstacle's SSVs reach down
  /// into its supporting surface, whose voxels are occupied for good).
  double min_z = -1e300;
};

struct FusionInput {
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence = 0;
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  std::vector<Eigen::Vector3f> points;   ///< world frame
  std::vector<FusionQuery> queries;      ///< tracks to report on
};

struct FusionTrackState {
  std::uint32_t id = 0;
  std::uint32_t occupied = 0, free = 0, unknown = 0;  ///< voxels inside its SSVs
};

struct FusionOutput {
  std::uint64_t frames_integrated = 0;
  std::uint64_t sequence = 0;         ///< of the last integrated input
  std::int64_t stamp_ns = 0;          ///< capture time of the last integrated input
  double integrate_ms = 0;            ///< wall time of the last insertion + queries
  std::size_t leafs = 0;              ///< leaf nodes in the map
  std::vector<FusionTrackState> tracks;
};

class OctomapFusion {
 public:
  explicit OctomapFusion(FusionParams p = {});
  ~OctomapFusion();
  OctomapFusion(const OctomapFusion&) = delete;
  OctomapFusion& operator=(const OctomapFusion&) = delete;

  void start();  ///< starts the worker thread (no-op when not threaded or already running)
  void stop();   ///< stops and joins it
  /// Hands an input to the worker (latest wins: an input not yet taken is replaced and counted).
  /// When not threaded, integrates at once.
  void submit(std::shared_ptr<const FusionInput> in);
  /// Inserts the cloud and answers the queries (the worker calls this; thread-safe).
  FusionOutput integrate(const FusionInput& in);
  std::shared_ptr<const FusionOutput> latest() const;
  /// Occupancy at x: 1 occupied, 0 free, -1 unknown.
  int occupancy(const Eigen::Vector3d& x) const;
  std::uint64_t dropped() const;
  std::uint64_t integrated() const;
  const FusionParams& params() const { return p_; }

 private:
  void run();
  struct Map;
  FusionParams p_;
  std::unique_ptr<Map> map_;
  mutable std::mutex map_mutex_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::shared_ptr<const FusionInput> pending_;
  std::shared_ptr<const FusionOutput> output_;
  std::uint64_t dropped_ = 0, integrated_ = 0;
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace overstep::perception
