#pragma once
// Swept-sphere volumes (SSVs): the Minkowski sum of a point, a segment or a triangle with a ball.
// They are the one geometric primitive of overstep: the robot's collision model, every obstacle
// from perception and every obstacle of a scene's ground truth are made of them.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>

namespace overstep::model {

using Vec3 = Eigen::Vector3d;

enum class SsvType : std::uint8_t {
  Point = 0,     ///< point-swept sphere: a sphere
  Line = 1,      ///< line-swept sphere: a capsule
  Triangle = 2,  ///< triangle-swept sphere: a triangle with thickness
};

/// One SSV. Only the first 1, 2 or 3 entries of `p` are used, by type. Plain data, no allocation.
struct Ssv {
  SsvType type = SsvType::Point;
  std::array<Vec3, 3> p{Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  double radius = 0.0;

  static Ssv point(const Vec3& c, double r) { return Ssv{SsvType::Point, {c, c, c}, r}; }
  static Ssv line(const Vec3& a, const Vec3& b, double r) { return Ssv{SsvType::Line, {a, b, b}, r}; }
  static Ssv triangle(const Vec3& a, const Vec3& b, const Vec3& c, double r) {
    return Ssv{SsvType::Triangle, {a, b, c}, r};
  }
  int pointCount() const { return static_cast<int>(type) + 1; }
};

/// Result of a minimum-distance query between two SSVs.
struct SsvDistance {
  double distance = 0.0;  ///< signed: > 0 apart, < 0 penetrating (radius sum minus skeleton distance)
  Vec3 witness_a = Vec3::Zero();  ///< closest point on a's skeleton (point, segment or triangle)
  Vec3 witness_b = Vec3::Zero();  ///< closest point on b's skeleton
  Vec3 normal = Vec3::UnitX();    ///< unit vector from a towards b; d(distance)/d(witness_b) = normal
};

/// Closed-form minimum distance between any two SSVs, with witness points and normal.
/// When the skeletons touch or intersect the normal is still unit length and well defined
/// (a consistent fallback direction), so gradients stay finite at and near contact.
SsvDistance distance(const Ssv& a, const Ssv& b);

/// Axis-aligned bounding box of an SSV (skeleton box grown by the radius).
void aabb(const Ssv& s, Vec3& lo, Vec3& hi);

/// True when point x lies inside (or on, within tolerance) the SSV.
bool contains(const Ssv& s, const Vec3& x, double tolerance = 0.0);

// ---- extensions (closed-form kernels and helpers) ----------------------------------------------

/// Distance from a to b without the type dispatch, for callers that know both are capsules
/// (the robot's limbs). Same result as distance(Ssv::line(a0, a1, ra), Ssv::line(b0, b1, rb)).
SsvDistance distanceLineLine(const Vec3& a0, const Vec3& a1, double ra, const Vec3& b0,
                             const Vec3& b1, double rb);

/// Unsigned distance between the skeletons of a and b (the SSV distance plus both radii).
double skeletonDistance(const Ssv& a, const Ssv& b);

/// The SSV s expressed in another frame: every skeleton point mapped through T (radius kept).
inline Ssv transformed(const Eigen::Isometry3d& T, const Ssv& s) {
  Ssv out = s;
  const int n = s.pointCount();
  for (int i = 0; i < n; ++i) out.p[static_cast<std::size_t>(i)] = T * s.p[static_cast<std::size_t>(i)];
  for (int i = n; i < 3; ++i) out.p[static_cast<std::size_t>(i)] = out.p[static_cast<std::size_t>(n - 1)];
  return out;
}

/// True when every used point is finite and the radius is finite and >= 0.
bool isValid(const Ssv& s);

/// Human-readable type name: "point", "line", "triangle".
const char* toString(SsvType t);

}  // namespace overstep::model
