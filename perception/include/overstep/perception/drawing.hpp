#pragma once
// Top-down SVG of a perception result: step surfaces (filled polygons with ids), obstacle SSVs
// (silhouettes with ids), optionally the scene's ground truth (object footprints, dashed) and the
// camera path. Not on any hot path.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "overstep/model/scene.hpp"
#include "overstep/perception/snapshot.hpp"

namespace overstep::perception {

struct TopViewOptions {
  std::string title;
  const model::Scene* truth = nullptr;           ///< draw ground truth when set
  std::vector<Eigen::Vector3d> camera_path;      ///< camera positions (world)
  double px_per_m = 120.0;
};

/// The SVG text of the top view.
std::string topViewSvg(const WorldSnapshot& snapshot, const TopViewOptions& options);
/// Writes it; throws std::runtime_error naming the file on failure.
void saveTopView(const std::string& file, const WorldSnapshot& snapshot, const TopViewOptions& options);

}  // namespace overstep::perception
