#pragma once
// Accuracy of a perception result (obstacles and step surfaces, model types) against a scene's
// ground truth, accumulated over frames.
// Used by the accuracy tests, `overstep perceive --truth` and the benchmark (for both overstep's
// pipeline and the lepp3-style baseline, with the same definitions):
//  - detection: an object at least min_height tall, observed (>= min_observed points) within
//    max_distance of the camera, counts as detected when the union of the frame's obstacle SSVs
//    encloses at least half of its observed points;
//  - enclosure: of all observed object points at least min_point_height above the floor, the
//    fraction inside the union of the frame's obstacle SSVs;
//  - phantoms: obstacles that do not come within phantom_tolerance of any object;
//  - surfaces: for each true step surface, the detected surface at its height: height error at
//    the true polygon's centroid, normal error, and polygon IoU when the true polygon is in view
//    (a detected surface stands for the true one nearest in height at its own centroid among
//    those it overlaps: the floor's polygon, which runs under a low board, is the floor's);
//  - id stability: per object, the fraction of consecutive frame pairs (both detected) in which
//    the obstacle covering most of its points kept its id;
//  - volume ratio: sum of the matched obstacle's SSV volumes over the object's true volume;
//  - before / after confirmation: an object's frames up to its first detection (it is in view
//    but not yet published) and from then on. The "after" figures are what the planner gets;
//    latency = capture time of the first detection − that of the first frame in which at least
//    min_observed of its points were observed within view_range;
//  - volume spread: per object, (max − min) / median of its volume ratio over the frames from
//    its first detection on (it includes the object being revealed while the camera approaches);
//  - volume step: per pair of consecutive frames in which the same obstacle covers the object,
//    |V_t − V_t−1| / V_t−1 (frame-to-frame flicker of its SSVs).
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "overstep/model/rgbd.hpp"
#include "overstep/model/world.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::sim {

struct AccuracyParams {
  double max_distance = 3.0;       ///< m, camera to the object's nearest observed point
  double view_range = 4.2;         ///< m; "in view" (latency start) counts points this near (pipeline range)
  double min_height = 0.05;        ///< m, objects lower than this are not required
  double min_point_height = 0.05;  ///< m above the floor for the enclosure figure
  int min_observed = 30;           ///< observed points (evaluation grid) to count as in view
  int stride = 2;                  ///< evaluation grid of the depth image
  double attribution_tolerance = 0.015;  ///< m (+ 3σ depth noise) to attribute a point to an object
  double phantom_tolerance = 0.10; ///< m
};

struct ObjectStats {
  std::string name;
  ObjectKind kind = ObjectKind::Box;
  double true_volume = 0;
  int frames_required = 0, frames_detected = 0;
  int id_pairs = 0, id_kept = 0;
  double volume_ratio_sum = 0;
  int volume_samples = 0;
  std::uint32_t last_id = 0;
  bool last_detected = false;
  std::int64_t first_in_view_ns = -1, first_detected_ns = -1;  ///< -1: never
  std::uint64_t points_before = 0, enclosed_before = 0, points_after = 0, enclosed_after = 0;
  int required_after = 0, detected_after = 0;
  std::vector<double> volume_ratios;  ///< per detected frame
  std::vector<double> volume_steps;   ///< |ΔV|/V between consecutive frames, same obstacle id
  bool confirmed() const { return first_detected_ns >= 0; }
  /// Seconds from first in view to first detection; negative when never detected or never in view.
  double latencyS() const {
    return first_in_view_ns >= 0 && first_detected_ns >= 0 ? 1e-9 * static_cast<double>(first_detected_ns - first_in_view_ns)
                                                           : -1.0;
  }
  /// (max − min) / median of the volume ratio; 0 with fewer than two samples.
  double volumeSpread() const;
};

struct PhantomInfo {
  int frame = 0;
  std::uint32_t id = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();  ///< of its SSV points
  double distance = 0;  ///< camera to the box centre (m)
};

struct AccuracyReport {
  int frames = 0;
  int required = 0, detected = 0;          ///< object-frames
  std::uint64_t points = 0, enclosed = 0;  ///< observed object points
  int phantoms = 0;                        ///< obstacle-frames
  int phantom_frames = 0;                  ///< frames with at least one phantom
  std::vector<PhantomInfo> phantom_list;   ///< the first 200
  int id_pairs = 0, id_kept = 0;
  double max_height_error = 0, mean_height_error = 0;  ///< m
  double max_normal_error_deg = 0;
  int surface_samples = 0;
  double min_iou = 1.0, mean_iou = 0;
  int iou_samples = 0;
  std::map<std::string, std::pair<double, int>> volume_ratio_by_kind;  ///< sum, count
  std::vector<ObjectStats> objects;

  double detectionRate() const { return required ? static_cast<double>(detected) / required : 1.0; }
  double enclosureRate() const { return points ? static_cast<double>(enclosed) / static_cast<double>(points) : 1.0; }
  /// Enclosure and detection of objects from their first detection on (what the planner gets).
  double enclosureAfterConfirmation() const;
  double detectionAfterConfirmation() const;
  /// Latencies (s) from first in view to first detection, over objects in view and detected.
  std::vector<double> latencies() const;
  double phantomFramesPer100() const { return frames ? 100.0 * phantom_frames / frames : 0.0; }
  double idStability() const { return id_pairs ? static_cast<double>(id_kept) / id_pairs : 1.0; }
  double volumeRatio(const std::string& kind) const;
  std::string summary(const std::string& label) const;
  /// One line per object that came into view: its latency from first view to publication (or
  /// never published), detection and enclosure after confirmation, points enclosed before it,
  /// and its SSV/true volume (median) with its spread and median frame-to-frame step.
  std::string objectLines(const std::string& label) const;
};

class AccuracyEvaluator {
 public:
  explicit AccuracyEvaluator(const Scene& scene, AccuracyParams p = {});
  /// One frame's result: its obstacles (ids and SSVs) and step surfaces.
  void addFrame(const model::RgbdFrame& frame, const std::vector<model::Obstacle>& obstacles,
                const std::vector<model::StepSurface>& surfaces);
  const AccuracyReport& report() const { return report_; }

 private:
  const Scene& scene_;
  AccuracyParams p_;
  std::vector<ObjectTruth> truth_;
  std::vector<model::StepSurface> true_surfaces_;
  std::vector<std::array<Eigen::Vector3d, 2>> boxes_;
  AccuracyReport report_;
  double height_error_sum_ = 0, iou_sum_ = 0;
};

}  // namespace overstep::sim
