#pragma once
// Top-down SVG of a perception result: step surfaces (filled polygons with ids), obstacle SSVs
// (silhouettes with ids), optionally the scene's ground truth (object footprints, dashed) and the
// camera path. Not on any hot path.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "overstep/model/world_snapshot.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::viz {

struct TopViewOptions {
  std::string title;
  const sim::Scene* truth = nullptr;           ///< draw ground truth when set
  std::vector<Eigen::Vector3d> camera_path;      ///< camera positions (world)
  double px_per_m = 120.0;
};

/// The SVG text of the top view.
std::string topViewSvg(const model::WorldSnapshot& snapshot, const TopViewOptions& options);
/// Writes it; throws std::runtime_error naming the file on failure.
void saveTopView(const std::string& file, const model::WorldSnapshot& snapshot, const TopViewOptions& options);

}  // namespace overstep::viz
