#pragma once
// Random scenes: unseen terrain for the perception and walking benchmarks.
//
// generateRandomScene() writes a scene file (config/scenes/README.md format) from a seed and a
// difficulty. The robot's route is a polyline from the start through `turns` corners to the
// goal; along it lies a lane `lane_width` wide that holds only what a foot can cross (low bars to
// step over, platforms and gaps between platforms to step onto and across, stairs up to a landing
// and down again). Clutter (boxes, upright cylinders, balls) stands beside the lane, apart from
// each other and at least `clearance` from the start and the goal. So the goal is reachable by
// construction: no object that cannot be stepped on or over touches the lane.
//
// The same options give the same text byte for byte on every platform (own uniform sampling on
// top of std::mt19937_64, fixed number formatting).
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/sim/scene.hpp"

namespace overstep::sim {

enum class SceneDifficulty : std::uint8_t { Easy, Medium, Hard };
const char* toString(SceneDifficulty d);
/// "easy", "medium" or "hard"; throws std::invalid_argument naming the valid values otherwise.
SceneDifficulty parseSceneDifficulty(std::string_view s);

struct RandomSceneOptions {
  std::uint64_t seed = 1;
  SceneDifficulty difficulty = SceneDifficulty::Medium;
  // Counts per kind; -1 = the difficulty's default.
  int boxes = -1, bars = -1, cylinders = -1, balls = -1, platforms = -1, stairs = -1, gaps = -1,
      turns = -1;
  double lane_width = 0.9;   ///< m kept free of clutter along the route (centred on it)
  double clearance = 0.6;    ///< m from the start and the goal to any object
  double spacing = 0.9;      ///< m of free floor between two features on the route
};

/// What the generator placed, for tests and reports.
struct RandomSceneLayout {
  std::vector<Pose2D> route;  ///< start, corners, goal (yaw = heading of the next segment)
  double lane_width = 0.0;
  double clearance = 0.0;
  int placed_clutter = 0;     ///< clutter objects placed (requested ones that did not fit are skipped)
  int requested_clutter = 0;
};

/// The scene as YAML text in the scene-file format (no external files: meshes are not used).
std::string generateRandomScene(const RandomSceneOptions& options, RandomSceneLayout* layout = nullptr);

}  // namespace overstep::sim
