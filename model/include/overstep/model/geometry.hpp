#pragma once
// The geometry core: the small geometric queries every module needs, written and tested once —
// closest points on segments and triangles, the 2D convex hull, polygon area and convex clipping,
// the rectangle as two triangle-SSVs, and point queries on SSVs (distance, inside, volume).
//
// Degenerate input is part of the contract: a zero-length segment is its point; a triangle whose
// vertices are collinear or coincide (zero area) is the union of its edges; the hull drops
// duplicate and collinear points. The closest-point kernels are inline and allocate nothing:
// the SSV distance kernels (ssv.cpp) run them in the control cycle.
#include <Eigen/Core>

#include <array>
#include <vector>

#include "overstep/model/ssv.hpp"

namespace overstep::model {

using Vec2 = Eigen::Vector2d;

// ---- closest points ----------------------------------------------------------------------------

/// Closest point of segment [a, b] to p, written to `out`; returns the squared distance.
inline double closestPointSegment(const Vec3& p, const Vec3& a, const Vec3& b, Vec3& out) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0.0 ? (p - a).dot(ab) / len2 : 0.0;
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  out = a + t * ab;
  return (p - out).squaredNorm();
}

/// Closest point of triangle (a, b, c) to p, written to `out`; returns the squared distance.
/// `face` (when given) tells whether the point lies strictly inside the face rather than on an
/// edge or a vertex. Voronoi regions after Ericson, Real-Time Collision Detection, 5.1.5; a
/// triangle of zero area (relative to its edge lengths) is treated as its three edges.
inline double closestPointTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                                   Vec3& out, bool* face = nullptr) {
  if (face) *face = false;
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double lab = ab.squaredNorm(), lac = ac.squaredNorm(), abac = ab.dot(ac);
  const double area2 = lab * lac - abac * abac;  // |ab × ac|², (2·area)²
  if (!(area2 > 1e-20 * lab * lac)) {  // collinear or coincident vertices (also NaN-safe)
    Vec3 q;
    double best = closestPointSegment(p, a, b, out);
    const double dbc = closestPointSegment(p, b, c, q);
    if (dbc < best) { best = dbc; out = q; }
    const double dca = closestPointSegment(p, c, a, q);
    if (dca < best) { best = dca; out = q; }
    return best;
  }
  auto at = [&](const Vec3& q) {
    out = q;
    return (p - q).squaredNorm();
  };
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return at(a);  // vertex region a
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return at(b);  // vertex region b
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return at(a + (d1 / (d1 - d3)) * ab);  // edge ab
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return at(c);  // vertex region c
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return at(a + (d2 / (d2 - d6)) * ac);  // edge ac
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0)  // edge bc
    return at(b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b));
  const double inv = 1.0 / (va + vb + vc);  // face region
  if (face) *face = true;
  return at(a + (vb * inv) * ab + (vc * inv) * ac);
}

/// Closest point of segment [a, b] to p.
inline Vec3 closestOnSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  Vec3 q;
  closestPointSegment(p, a, b, q);
  return q;
}
/// Closest point of triangle (a, b, c) to p (degenerate triangles: of their edges).
inline Vec3 closestOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  Vec3 q;
  closestPointTriangle(p, a, b, c, q);
  return q;
}

// ---- 2D polygons -------------------------------------------------------------------------------

/// (a − o) × (b − o): > 0 when o, a, b turn counter-clockwise.
inline double cross2(const Vec2& o, const Vec2& a, const Vec2& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

/// Convex hull of 2D points (Andrew's monotone chain), counter-clockwise, no repeated first
/// point. Duplicate points (within 1e-12) and points on the hull's edges are dropped; fewer than
/// three distinct points, or all collinear, give the distinct extreme points (at most two).
std::vector<Vec2> convexHull2D(std::vector<Vec2> points);

/// Signed area of a simple polygon (positive when counter-clockwise); 0 below three vertices.
double polygonArea(const std::vector<Vec2>& polygon);

/// Sutherland–Hodgman: `subject` clipped by the convex counter-clockwise polygon `clip`, into
/// `out` (`tmp` is scratch; with reserved buffers nothing is allocated). Empty when they do not
/// overlap.
void clipConvex(const std::vector<Vec2>& subject, const std::vector<Vec2>& clip, std::vector<Vec2>& out,
                std::vector<Vec2>& tmp);
/// Area of the intersection of two convex counter-clockwise polygons (0 when they only touch).
double convexIntersectionArea(const std::vector<Vec2>& a, const std::vector<Vec2>& b);

// ---- SSVs ----------------------------------------------------------------------------------------

/// A rectangle with corners c0, c1, c2, c3 (in order around it) swept by radius r: two
/// triangle-SSVs split along the diagonal c0–c2.
inline std::array<Ssv, 2> rectangleSsvs(const Vec3& c0, const Vec3& c1, const Vec3& c2, const Vec3& c3,
                                        double r) {
  return {Ssv::triangle(c0, c1, c2, r), Ssv::triangle(c0, c2, c3, r)};
}

/// Distance from x to the skeleton of s (its point, segment or triangle).
double skeletonDistance(const Ssv& s, const Vec3& x);
/// Distance from x to the surface of s: skeleton distance minus radius (<= 0 inside).
inline double ssvSignedDistance(const Ssv& s, const Vec3& x) { return skeletonDistance(s, x) - s.radius; }
/// True when x lies inside at least one of the SSVs (within tolerance).
bool enclosed(const std::vector<Ssv>& parts, const Vec3& x, double tolerance = 1e-9);
/// Volume of one SSV (Steiner's formula for the triangle; exact for each type).
double ssvVolume(const Ssv& s);
/// Volume of the union of SSVs, estimated on a regular grid of samples_per_axis³ points over
/// their bounding box (deterministic). Used for the tightness (SSV-to-true volume) figures.
double ssvUnionVolume(const std::vector<Ssv>& ssvs, int samples_per_axis = 32);

}  // namespace overstep::model
