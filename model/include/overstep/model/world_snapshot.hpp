#pragma once
// The world contract: what perception hands to the planner, an immutable, versioned snapshot of the
// world, published through a latest-value slot (the reader always gets the newest; older ones are
// simply replaced). It lives in model/, below both, so planning can consume what perception
// publishes without depending on it.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "overstep/model/world.hpp"

namespace overstep::model {

/// Per-stage wall time of one frame, milliseconds.
struct StageTiming {
  double project = 0, normals = 0, surfaces = 0, obstacles = 0, fit = 0, tracking = 0, total = 0;
};

/// Extra per-obstacle facts the planner may use (parallel to WorldSnapshot::obstacles).
struct ObstacleInfo {
  std::uint32_t id = 0;
  std::uint32_t hits = 0;          ///< frames in which it was detected
  bool seen_now = false;           ///< detected in this snapshot's frame
  bool map_confirmed = false;      ///< the OctoMap holds occupied voxels inside it
  std::int64_t last_seen_ns = 0;
  std::int64_t first_seen_ns = 0;  ///< capture time of its first detection
  std::int64_t confirmed_ns = 0;   ///< capture time of the frame that published it first
  std::int32_t support_surface = -1;  ///< id of the surface it stands on, -1 = none
};

struct WorldSnapshot {
  static constexpr std::uint32_t kFormatVersion = 1;  ///< bumps when the layout changes
  std::uint32_t format_version = kFormatVersion;
  std::uint64_t version = 0;        ///< increases by one per published snapshot
  std::int64_t stamp_ns = 0;        ///< capture time of the frame it came from
  std::uint64_t frame_sequence = 0; ///< the frame's sequence number
  std::string frame_id = "world";   ///< frame of every coordinate
  std::vector<Obstacle> obstacles;   ///< confirmed obstacles with stable ids
  std::vector<ObstacleInfo> obstacle_info;  ///< parallel to obstacles
  std::vector<StepSurface> surfaces; ///< step surfaces with stable ids (floor included)
  StageTiming timing;
  /// Since the pipeline started: obstacles confirmed, and their latency from first detection
  /// to publication (capture-time difference; seconds). Cumulative, so a reader that skips
  /// snapshots loses nothing.
  std::uint64_t confirmations = 0;
  double confirmation_latency_sum_s = 0, confirmation_latency_max_s = 0;
};

using WorldSnapshotPtr = std::shared_ptr<const WorldSnapshot>;

/// Latest-value hand-over of snapshots between threads: publish() replaces, latest() reads.
/// Lock-free where the platform's atomic<shared_ptr> is; readers never block the writer for long.
class SnapshotChannel {
 public:
  void publish(WorldSnapshotPtr s) {
    slot_.store(std::move(s), std::memory_order_release);
    published_.fetch_add(1, std::memory_order_relaxed);
  }
  WorldSnapshotPtr latest() const { return slot_.load(std::memory_order_acquire); }
  std::uint64_t published() const { return published_.load(std::memory_order_relaxed); }

 private:
  std::atomic<std::shared_ptr<const WorldSnapshot>> slot_;
  std::atomic<std::uint64_t> published_{0};
};

}  // namespace overstep::model
