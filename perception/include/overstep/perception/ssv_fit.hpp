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
// Curved primitives: a sphere and cylinders (axis along the support normal, and along the
// principal axis of an elongated cluster) fitted by least squares to the observed points (the
// cylinder's circle to its side wall, its end caps left out). One that fits — rms distance of the
// points to its surface within primitive_rms + primitive_rms_sigmas·σ + primitive_rms_rel·radius —
// competes with the decomposition as one point-swept sphere or one line-swept sphere (its ends
// shortened where that saves volume) whose radius encloses every point. A fitted sphere or lying
// cylinder that reaches down to its support (its lowest point within primitive_reach + 3σ) is
// its own continuation into the space hidden below what is seen: it is not extended by the
// footprint (an upright cylinder's line reaches the support and encloses its footprint anyway).
// The least volume wins.
#include <Eigen/Core>

#include <cstdint>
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
  bool fit_primitives = true;       ///< fit a sphere and cylinders to the points and let them compete
  double primitive_rms = 0.003;     ///< m; a primitive fits when the points' rms distance to its surface is at most this
  double primitive_rms_sigmas = 1.5;  ///< + this × the depth noise σ at the cluster's range
  double primitive_rms_rel = 0.05;  ///< + this × the primitive's radius
  double primitive_reach = 0.03;    ///< m (+ 3σ); a primitive whose lowest point is this near its support stands on it
  double rod_elongation = 2.5;      ///< a cylinder along the principal axis when it is this many times the middle extent
};

// ssvVolume, skeletonDistance(ssv, point) and enclosed(parts, point) are model's geometry core.
using model::enclosed;
using model::skeletonDistance;
using model::ssvVolume;

/// What the last fit chose.
enum class FitShape : std::uint8_t { Parts, Sphere, Cylinder };
const char* toString(FitShape s);

/// Statistics of the last fit (for tests and telemetry).
struct SsvFitStats {
  FitShape shape = FitShape::Parts;  ///< the decomposition or a fitted primitive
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
  /// `noise_sigma` (m) is the depth noise σ at the cluster's range: how far its points may lie
  /// from a fitted primitive's surface.
  void fit(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support,
           std::vector<model::Ssv>& out, double noise_margin = 0.0, double noise_sigma = 0.0);
  const SsvFitStats& stats() const { return stats_; }
  /// The footprint points the last fit enclosed (projections onto the support; empty when it did
  /// not extend down, or chose a primitive that is its own continuation below): with the observed
  /// points, what its SSVs enclose.
  void footprint(std::vector<Eigen::Vector3f>& out) const;
  const SsvFitParams& params() const { return p_; }

 private:
  /// The best fitting primitive (sphere or cylinder) of work_ (observed points first, then the
  /// footprint) and whether it encloses the footprint; false when none fits.
  bool fitPrimitive(std::size_t observed, const SurfaceRegion* support, bool has_footprint, double margin,
                    double sigma, model::Ssv& best, double& best_volume, FitShape& shape, bool& with_footprint) const;
  double fitRecursive(const std::vector<Eigen::Vector3d>& local, const Eigen::Matrix3d& R, int depth,
                      double margin, std::vector<model::Ssv>& out) const;

  SsvFitParams p_;
  SsvFitStats stats_;
  std::vector<Eigen::Vector3d> work_;
};

}  // namespace overstep::perception
