#pragma once
// The geometry core: the small geometric queries every module needs, written and tested once.
// Closest points on segments and triangles, the 2D convex hull, point-to-SSV distance and the
// volume of a union of SSVs.
#include <Eigen/Core>

#include <vector>

#include "overstep/model/ssv.hpp"

namespace overstep::model {

using Vec2 = Eigen::Vector2d;

/// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closestOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);
/// Closest point on segment ab to p.
Vec3 closestOnSegment(const Vec3& p, const Vec3& a, const Vec3& b);

/// Convex hull of 2D points, counter-clockwise, no repeated first point.
std::vector<Vec2> convexHull2D(std::vector<Vec2> points);

/// Area of a simple polygon (positive when counter-clockwise).
double polygonArea(const std::vector<Vec2>& polygon);
/// Area of the intersection of two convex polygons (counter-clockwise).
double convexIntersectionArea(const std::vector<Vec2>& a, const std::vector<Vec2>& b);

/// Distance from x to the skeleton of s (point, segment or triangle).
double skeletonDistance(const Ssv& s, const Vec3& x);
/// Distance from x to the skeleton of s minus its radius (<= 0 inside).
double ssvSignedDistance(const Ssv& s, const Vec3& x);
/// True when x lies inside at least one of the SSVs (within tolerance).
bool enclosed(const std::vector<Ssv>& parts, const Vec3& x, double tolerance = 1e-9);
/// Volume of one SSV (Steiner formula for the triangle).
double ssvVolume(const Ssv& s);
/// Volume of the union of SSVs, estimated on a regular grid of samples_per_axis³ points over
/// their bounding box (deterministic). Used for the tightness (SSV-to-true volume) figures.
double ssvUnionVolume(const std::vector<Ssv>& ssvs, int samples_per_axis = 32);

}  // namespace overstep::model
