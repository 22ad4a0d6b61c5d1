#pragma once
// Cluster → SSVs that never under-approximate: sphere, capsule or rectangle (two triangle-SSVs),
// whichever has the least volume; radii are the maximum residual of the points (plus a margin),
// so every point is enclosed by construction, and a final pass verifies it.
// Frame: of the principal axes and the gravity frame (support normal, minimum-area rectangle of
// the points seen from above), the one whose oriented box is smaller; the whole decomposition
// uses it. Candidates: a sphere, capsules along each of the three axes (each end shortened on its
// own), rectangles normal to each axis. Pieces whose best SSV is much larger than their box are
// split in two across the axis that gives the least volume (a box becomes slabs), recursively,
// while that reduces the volume. Candidates are ranked on a sample of the points; the chosen
// one's radius is computed from all of them.
// Footprint: an obstacle whose lowest point is within support_gap of its support extends down to
// it (the projections of its points onto the support join the fit): the space hidden below what
// is seen may be occupied.
#include <Eigen/Core>

#include <vector>

#include "overstep/model/geometry.hpp"
#include "overstep/model/ssv.hpp"
#include "overstep/perception/surfaces.hpp"

namespace overstep::perception {

struct SsvFitParams {
  double margin = 0.002;            ///< m added to every radius (numerical safety)
  double split_ratio = 1.6;         ///< split when best volume > this × oriented-box volume
  double split_fill = 0.6;          ///< or when the points fill less than this of its major plane
  double split_gain = 0.85;         ///< keep a split when the parts' volume < this × the whole's
  int max_depth = 3;                ///< at most 2^max_depth SSVs per cluster
  double min_split_extent = 0.10;   ///< m; pieces shorter than this along an axis are not split across it
  bool extend_to_support = true;    ///< obstacles standing on a surface extend down to it
  double support_gap = 0.10;        ///< m; "standing" = lowest point at most this above the surface
  double footprint_cell = 0.02;     ///< m; grid of the projected footprint points
  int max_pca_points = 2000;        ///< points sampled for the axes (radii always use all points)
  int rank_points = 200;            ///< points sampled to rank the candidate shapes
  double noise_sigmas = 0.0;        ///< radii grow by this × σ(z) at the cluster's nearest range (default 0: on rendered scenes it added volume, not enclosure)
};

// ssvVolume, skeletonDistance(ssv, point) and enclosed(parts, point) are model's geometry core.
using model::enclosed;
using model::skeletonDistance;
using model::ssvVolume;

/// Statistics of the last fit (for tests and telemetry).
struct SsvFitStats {
  std::size_t points = 0;        ///< observed points
  std::size_t footprint = 0;     ///< projected support points added
  std::size_t grown = 0;         ///< radii grown by the verification pass (0 when all is well)
  double volume = 0.0;           ///< sum of part volumes
};

class SsvFitter {
 public:
  explicit SsvFitter(SsvFitParams p = {});
  /// Fits `pts` (observed points of one cluster). `support` may be null. Appends to `out`.
  /// `noise_margin` (m) is added to every radius besides params().margin: the depth noise at the
  /// cluster's range, so that the next noisy observation of the same surface is inside too.
  void fit(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support,
           std::vector<model::Ssv>& out, double noise_margin = 0.0);
  const SsvFitStats& stats() const { return stats_; }
  const SsvFitParams& params() const { return p_; }

 private:
  double fitRecursive(const std::vector<Eigen::Vector3d>& local, const Eigen::Matrix3d& R, int depth,
                      double margin, std::vector<model::Ssv>& out) const;

  SsvFitParams p_;
  SsvFitStats stats_;
  std::vector<Eigen::Vector3d> work_;
};

}  // namespace overstep::perception
