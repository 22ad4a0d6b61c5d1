#pragma once
// SVG drawing of a robot's SSV collision model, for `overstep model --svg`.
#include <string>

#include "overstep/model/collision_model.hpp"

namespace overstep::viz {

/// An SVG document (as text) with the front view (looking along −x: −y right, z up) and the side
/// view (x right, z up) of the robot's SSV model at configuration q, side by side, with the
/// ground line and a title. Capsules are drawn as rounded strokes, triangles as polygons grown by
/// their radius, spheres as discs. Not for hot paths (allocates).
std::string collisionModelSvg(const model::CollisionModel& cmodel, const model::Model& model,
                              const model::VecX& q, const std::string& title);

}  // namespace overstep::viz
