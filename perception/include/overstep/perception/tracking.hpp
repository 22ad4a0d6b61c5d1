#pragma once
// Stable ids across frames for obstacles and step surfaces. Obstacles associate by box overlap and
// nearest centroid (greedy on distance), are published after `confirm_hits` detections and
// removed after `max_misses` frames in which the camera looked at them (for a published track:
// all of its box in the field of view) and did not see them, or when the OctoMap reports their
// space free. Surfaces associate by plane and polygon overlap.
// Steady volumes: a track keeps its SSVs while they still enclose every point of the new
// detection and are at most keep_volume_slack larger than the new fit; a tighter new fit, or an
// object that moved or grew beyond that, replaces them. Kept SSVs follow the new points: each
// part's radius is what the points nearest to it need (those of the fit's footprint too), at
// once when that is more, and part of the way down when it is less (keep_shrink), so neither
// noise nor its maximum over many frames ratchets the volume. What a track saw before and is
// now out of the field of view (an object the robot walks up to leaves the image from its near
// edge) is remembered (its points, thinned) while the new detection reaches the image's edge,
// and fitted on its own: those SSVs join the new fit's. Surfaces likewise keep the old polygon's
// vertices out of view while the new polygon reaches the edge.
#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <unordered_set>
#include <vector>

#include "overstep/model/ssv.hpp"
#include "overstep/model/world.hpp"
#include "overstep/perception/cloud.hpp"
#include "overstep/perception/surfaces.hpp"

namespace overstep::perception {

struct TrackingParams {
  double gate = 0.15;            ///< m; detection and track associate when their boxes grown by this overlap
  /// m; a detection left without a track joins a track updated this frame whose previous box,
  /// grown by this, holds it (one object seen as several clusters); < 0: never
  double split_gate = 0.03;
  double max_centroid_distance = 0.6;  ///< m; and their centroids are at most this far apart
  int confirm_hits = 3;          ///< detections before an obstacle is published (lepp3: 8)
  int max_misses = 10;           ///< frames looked at but not detected before removal (lepp3: 12)
  int tentative_max_misses = 2;  ///< same, for tracks not yet confirmed
  double max_age_s = 60.0;       ///< s unseen (out of view) before a track is forgotten
  double surface_angle_deg = 6.0;   ///< surfaces associate when normals are this close
  double surface_offset = 0.04;     ///< m; and heights this close
  double surface_gap = 0.10;        ///< m; and polygons this close (or overlapping)
  int surface_confirm_hits = 2;     ///< detections before a surface is published
  bool keep_parts = true;           ///< a track keeps its SSVs while they enclose the new points
  double keep_volume_slack = 0.10;  ///< and are at most this fraction larger than the new fit
  /// Kept SSVs follow the points: each part's radius becomes what its nearest points (observed and
  /// footprint) need plus keep_margin at once when that is more, and moves this fraction of the
  /// way down when it is less (noise makes the needed radius jitter; 0: never shrink)
  double keep_shrink = 0.5;
  double keep_margin = 0.002;       ///< m; as fit.margin
  double surface_max_age_s = 30.0;  ///< s unseen before a surface is forgotten
  /// An obstacle track remembers the points it saw while a later frame's field of view does not
  /// hold them and its detection reaches the image's edge; the remembered points get SSVs of their
  /// own next to the new fit's. Off by default: with it the camera-only complex_obstacle walk and
  /// the appearing crate fail (BENCHMARKS.md, "perception on shipped and generated scenes").
  bool keep_unseen_parts = false;
  /// A surface track keeps the old polygon's vertices out of this frame's field of view while the
  /// new polygon reaches the image's edge (a platform's or tread's near edge below the image).
  /// Off by default: with it the camera-only platform walk steps up onto the platform instead of
  /// into it, but the appearing crate's walk stops infeasible (BENCHMARKS.md).
  bool keep_unseen_surfaces = false;
  int view_border = 2;              ///< grid cells; points this close to the image edge are out of view
  double memory_cell = 0.02;        ///< m; remembered points are thinned to one per cube of this edge
};

/// An obstacle found in one frame.
struct Detection {
  std::vector<model::Ssv> parts;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();  ///< of the points
  std::int32_t support = -1;          ///< index of the supporting SurfaceRegion in this frame
  std::size_t points = 0;             ///< observed (full-resolution) points
  const std::vector<Eigen::Vector3f>* observed = nullptr;  ///< those points (may be null: no keeping)
  /// The support points its fit added below it (the footprint; may be null): kept SSVs enclose them too.
  const std::vector<Eigen::Vector3f>* footprint = nullptr;
  std::uint32_t track_id = 0;         ///< filled by the tracker
};

struct ObstacleTrack {
  std::uint32_t id = 0;
  std::vector<model::Ssv> parts;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  std::uint32_t hits = 0;
  std::uint32_t misses = 0;
  bool confirmed = false;
  bool seen_now = false;
  bool map_confirmed = false;
  std::int64_t first_seen_ns = 0, last_seen_ns = 0;
  std::int64_t confirmed_ns = 0;      ///< stamp of the frame that confirmed it (0 = not yet)
  std::int32_t support_surface = -1;  ///< stable id of the supporting surface
  std::uint32_t refits = 0;           ///< associations whose new fit replaced the kept SSVs
  std::vector<Eigen::Vector3f> memory;  ///< points seen (thinned): this frame's and those not seen since
};

/// Confirmation latency: time from an obstacle's first detection to the frame that published it.
struct ConfirmationStats {
  std::uint64_t confirmed = 0;  ///< obstacles confirmed so far
  double latency_sum_s = 0, latency_max_s = 0, latency_last_s = 0;
  double meanS() const { return confirmed ? latency_sum_s / static_cast<double>(confirmed) : 0.0; }
};

class ObstacleTracker {
 public:
  /// Fits SSVs to points of a track on the support surface (index in this frame): the pipeline's
  /// fitter, used to refit a track on the points it remembers.
  using Refit = std::function<void(const std::vector<Eigen::Vector3f>& points, std::int32_t support,
                                   std::vector<model::Ssv>& out)>;
  explicit ObstacleTracker(TrackingParams p = {});
  /// Associates this frame's detections (their track_id is set), updates, creates and removes
  /// tracks. `view` (may be null) is the frame's cloud, used to tell a miss from "not looked at".
  /// With `refit` (and `view`), a track remembers what it saw and is refitted with what the frame
  /// did not see of it (keep_unseen_parts).
  void update(std::vector<Detection>& detections, std::int64_t stamp_ns, const OrganizedCloud* view,
              const std::vector<std::uint32_t>& support_ids, const Refit* refit = nullptr);
  /// OctoMap verdicts: tracks whose space was seen free are removed (unless seen now);
  /// `occupied` marks map confirmation.
  /// `map_stamp_ns` is the capture time of the last cloud in the map: "seen free" only counts
  /// when that cloud is newer than the track's last detection.
  void applyMap(std::uint32_t id, bool occupied, bool seen_free, std::int64_t map_stamp_ns);
  const std::vector<ObstacleTrack>& tracks() const { return tracks_; }
  void clear() { tracks_.clear(); }
  const ConfirmationStats& confirmation() const { return confirmation_; }

 private:
  bool lookedAt(const ObstacleTrack& t, const OrganizedCloud& view) const;
  void confirm(ObstacleTrack& t, std::int64_t stamp);
  bool keepParts(ObstacleTrack& t, const Detection& d);
  /// The track's memory: `observed` and `unseen`, thinned.
  void remember(ObstacleTrack& t, const std::vector<Eigen::Vector3f>& observed, const std::vector<Eigen::Vector3f>& unseen);
  std::vector<model::Ssv> kept_;
  std::vector<double> needed_, dist_;  ///< per kept part: the radius its points need (-1: none); a point's distance
  std::vector<Eigen::Vector3f> merged_points_, merged_footprint_, unseen_;
  std::unordered_set<std::int64_t> memory_cells_;
  TrackingParams p_;
  std::vector<ObstacleTrack> tracks_;
  ConfirmationStats confirmation_;
  std::uint32_t next_id_ = 1;
};

struct SurfaceTrack {
  model::StepSurface surface;   ///< id, plane, polygon (latest observation)
  std::uint32_t hits = 0;
  bool seen_now = false;
  std::int64_t last_seen_ns = 0;
};

class SurfaceTracker {
 public:
  explicit SurfaceTracker(TrackingParams p = {});
  /// Assigns stable ids to `regions` (SurfaceRegion::id) and updates the tracks. `view` (may be
  /// null) is the frame's cloud: a track keeps the old polygon's vertices it did not see.
  void update(std::vector<SurfaceRegion>& regions, std::int64_t stamp_ns, const OrganizedCloud* view = nullptr);
  const std::vector<SurfaceTrack>& tracks() const { return tracks_; }
  bool confirmed(const SurfaceTrack& t) const { return static_cast<int>(t.hits) >= p_.surface_confirm_hits; }

 private:
  TrackingParams p_;
  std::vector<SurfaceTrack> tracks_;
  std::uint32_t next_id_ = 1;
};

}  // namespace overstep::perception
