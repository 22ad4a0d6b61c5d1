#pragma once
// The collision world: obstacles as SSVs plus step surfaces as convex polygons. Produced by
// perception (WorldSnapshot) or from a scene's ground truth; read by planning and control.
#include <cstdint>
#include <vector>

#include "overstep/model/ssv.hpp"

namespace overstep::model {

/// A planar region the robot can step onto: a convex polygon with its plane n·x = offset.
struct StepSurface {
  std::uint32_t id = 0;
  Vec3 normal = Vec3::UnitZ();  ///< unit, pointing up (away from the supporting material)
  double offset = 0.0;          ///< plane: normal.dot(x) == offset
  std::vector<Vec3> polygon;    ///< convex, counter-clockwise seen from above, on the plane
  /// m; 1σ uncertainty of the plane's height (perception: the depth noise along the normal at
  /// the surface's farthest vertex, or the fit's rms if larger); 0 = exact (ground truth).
  double height_sigma = 0.0;
};

/// One obstacle: a stable id and the union of its SSVs (never smaller than the real object).
struct Obstacle {
  std::uint32_t id = 0;
  std::vector<Ssv> parts;
};

}  // namespace overstep::model
