#pragma once
// Signed distance of a point inside a convex polygon (the geometry core, geometry.cpp). Its own
// header so that the few callers (the ZMP check, the physics judge) do not make every user of
// geometry.hpp depend on it.
#include <Eigen/Core>

#include <vector>

namespace overstep::model {

/// Signed distance of p inside the convex counter-clockwise polygon (negative outside; −inf for
/// fewer than three vertices).
double polygonMargin(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& p);

}  // namespace overstep::model
