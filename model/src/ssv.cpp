// Closed-form minimum distances between swept-sphere volumes.
//
// Every SSV is a skeleton (point, segment, triangle) grown by a radius, so the SSV distance is the
// skeleton distance minus both radii. The skeleton distances reduce to four kernels:
//   point–segment (projection, clamped), point–triangle (Voronoi regions of the triangle) — both
//   from the geometry core (geometry.hpp) —
//   segment–segment (the 2x2 normal equations with clamping; parallel segments handled apart),
//   segment–triangle (a crossing test, then the two endpoints against the face and the segment
//   against the three edges).
// Triangle–triangle is the minimum over the six edges of one against the other triangle: the
// closest pair of two disjoint triangles always has a point on an edge, and two intersecting
// triangles always have an edge of one crossing the other (or, coplanar, two edges crossing or a
// vertex inside the other).
// Degenerate inputs are reduced before the kernels run: a segment of (numerically) zero length is
// a point, a triangle of zero area is its longest edge. The kernels never allocate.
#include <algorithm>
#include <cmath>

#include "overstep/model/ssv.hpp"

#include "overstep/model/geometry.hpp"

namespace overstep::model {
namespace {

/// Below this skeleton distance [m] the direction w_b − w_a is meaningless and a geometric
/// fallback normal is used instead.
constexpr double kTouch = 1e-12;
/// Relative tolerance deciding that segments are parallel (sin² of the angle between them).
constexpr double kParallel = 1e-20;
/// Relative tolerance for degenerate segments/triangles (squared length/area vs. squared scale).
constexpr double kDegenerate = 1e-24;

inline double clamp01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

/// A unit vector perpendicular to the unit (or non-zero) vector u; deterministic.
inline Vec3 anyPerpendicular(const Vec3& u) {
  // Cross with the coordinate axis least aligned with u.
  const double ax = std::abs(u.x()), ay = std::abs(u.y()), az = std::abs(u.z());
  Vec3 v;
  if (ax <= ay && ax <= az)
    v = Vec3(0.0, -u.z(), u.y());
  else if (ay <= az)
    v = Vec3(u.z(), 0.0, -u.x());
  else
    v = Vec3(-u.y(), u.x(), 0.0);
  const double n = v.norm();
  return n > 0.0 ? Vec3(v / n) : Vec3::UnitX();
}

// ---- skeleton kernels: return the squared distance, write the closest points ------------------

/// Closest points between segments [p0,p1] and [q0,q1]. `parallel` reports whether the segments
/// were treated as parallel (the closest pair is then not unique).
inline double closestSegmentSegment(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1,
                                    Vec3& on_p, Vec3& on_q, bool& parallel) {
  const Vec3 u = p1 - p0;
  const Vec3 v = q1 - q0;
  const Vec3 w = p0 - q0;
  const double uu = u.dot(u);
  const double vv = v.dot(v);
  const double uv = u.dot(v);
  const double uw = u.dot(w);
  const double vw = v.dot(w);
  parallel = false;
  double s = 0.0, t = 0.0;
  if (uu <= 0.0 && vv <= 0.0) {
    s = t = 0.0;
  } else if (uu <= 0.0) {
    t = clamp01(vw / vv);
  } else if (vv <= 0.0) {
    s = clamp01(-uw / uu);
  } else {
    // Closest points of the two lines: s = ((q0 − p0) × v)·(u × v) / |u × v|². The cross-product
    // form keeps relative precision for nearly parallel segments, where uu·vv − uv² cancels.
    const Vec3 c = u.cross(v);
    const double det = c.squaredNorm();
    if (det > kParallel * uu * vv) {
      s = clamp01((-w).cross(v).dot(c) / det);
    } else {
      parallel = true;
      s = 0.0;
    }
    // Best t for this s, clamped; if clamped, the best s for that t.
    t = (uv * s + vw) / vv;
    if (t < 0.0) {
      t = 0.0;
      s = clamp01(-uw / uu);
    } else if (t > 1.0) {
      t = 1.0;
      s = clamp01((uv - uw) / uu);
    }
    if (parallel) {
      // Parallel and overlapping: centre the witness pair on the overlap so that the answer does not
      // depend on which segment is called a (symmetry), and stays inside both segments.
      const double ta = clamp01(vw / vv);              // projection of p0 onto q
      const double tb = clamp01((uv + vw) / vv);       // projection of p1 onto q
      const double lo = std::min(ta, tb), hi = std::max(ta, tb);
      t = 0.5 * (lo + hi);
      s = clamp01((uv * t - uw) / uu);
    }
  }
  on_p = p0 + s * u;
  on_q = q0 + t * v;
  return (on_p - on_q).squaredNorm();
}

/// Does segment [p,q] cross triangle (a,b,c) with (unnormalised) normal n? Writes the crossing point.
inline bool segmentCrossesTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                                   const Vec3& c, const Vec3& n, Vec3& x) {
  const double dp = n.dot(p - a);
  const double dq = n.dot(q - a);
  if ((dp > 0.0 && dq > 0.0) || (dp < 0.0 && dq < 0.0)) return false;
  if (dp == dq) return false;  // in the plane: edge–edge and vertex–face tests cover it
  x = p + (dp / (dp - dq)) * (q - p);
  if (n.dot((b - a).cross(x - a)) < 0.0) return false;
  if (n.dot((c - b).cross(x - b)) < 0.0) return false;
  if (n.dot((a - c).cross(x - c)) < 0.0) return false;
  return true;
}

struct Closest {
  double d2;
  Vec3 wa, wb;
};

/// Segment [p,q] (a side) vs non-degenerate triangle t (b side) with unnormalised normal n.
/// Returns true when the segment crosses the triangle (distance zero).
inline bool segmentTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                            const Vec3& c, const Vec3& n, Closest& best) {
  Vec3 x;
  if (segmentCrossesTriangle(p, q, a, b, c, n, x)) {
    best.d2 = 0.0;
    best.wa = x;
    best.wb = x;
    return true;
  }
  Vec3 o1, o2;
  bool flag;
  double d2 = closestPointTriangle(p, a, b, c, o2);
  best.d2 = d2;
  best.wa = p;
  best.wb = o2;
  d2 = closestPointTriangle(q, a, b, c, o2);
  if (d2 < best.d2) {
    best.d2 = d2;
    best.wa = q;
    best.wb = o2;
  }
  const Vec3* ev[4] = {&a, &b, &c, &a};
  for (int e = 0; e < 3; ++e) {
    d2 = closestSegmentSegment(p, q, *ev[e], *ev[e + 1], o1, o2, flag);
    if (d2 < best.d2) {
      best.d2 = d2;
      best.wa = o1;
      best.wb = o2;
    }
  }
  return false;
}

// ---- reduction of degenerate skeletons -------------------------------------------------------

/// The effective type of an SSV's skeleton after removing degeneracy; for a degenerate triangle
/// `e0,e1` receive its longest edge, for a zero-length segment `e0` its point.
inline SsvType effectiveType(const Ssv& s, Vec3& e0, Vec3& e1) {
  switch (s.type) {
    case SsvType::Point:
      e0 = s.p[0];
      return SsvType::Point;
    case SsvType::Line: {
      const double l2 = (s.p[1] - s.p[0]).squaredNorm();
      const double scale = std::max(1.0, std::max(s.p[0].squaredNorm(), s.p[1].squaredNorm()));
      e0 = s.p[0];
      e1 = s.p[1];
      return l2 > kDegenerate * scale ? SsvType::Line : SsvType::Point;
    }
    case SsvType::Triangle:
    default: {
      const Vec3 ab = s.p[1] - s.p[0], bc = s.p[2] - s.p[1], ca = s.p[0] - s.p[2];
      const double lab = ab.squaredNorm(), lbc = bc.squaredNorm(), lca = ca.squaredNorm();
      const double lmax = std::max(lab, std::max(lbc, lca));
      const double area2 = ab.cross(-ca).squaredNorm();  // (2·area)²
      if (area2 > 1e-20 * lmax * lmax && lmax > 0.0) return SsvType::Triangle;
      // Collinear (or coincident) points: the hull is the longest edge.
      if (lab >= lbc && lab >= lca) {
        e0 = s.p[0];
        e1 = s.p[1];
      } else if (lbc >= lca) {
        e0 = s.p[1];
        e1 = s.p[2];
      } else {
        e0 = s.p[2];
        e1 = s.p[0];
      }
      const double scale = std::max(1.0, std::max(e0.squaredNorm(), e1.squaredNorm()));
      return lmax > kDegenerate * scale ? SsvType::Line : SsvType::Point;
    }
  }
}

/// A skeleton after reduction: type plus up to three points (pointers into stable storage).
struct Skel {
  SsvType type;
  Vec3 q[3];
};

inline Skel reduce(const Ssv& s) {
  Skel k;
  Vec3 e0, e1;
  k.type = effectiveType(s, e0, e1);
  if (k.type == SsvType::Triangle) {
    k.q[0] = s.p[0];
    k.q[1] = s.p[1];
    k.q[2] = s.p[2];
  } else {
    k.q[0] = e0;
    k.q[1] = (k.type == SsvType::Line) ? e1 : e0;
    k.q[2] = k.q[1];
  }
  return k;
}

inline Vec3 unitTriangleNormal(const Vec3& a, const Vec3& b, const Vec3& c) {
  return (b - a).cross(c - a).normalized();
}

/// Skeleton closest points for a (type ta) vs b (type tb) with ta <= tb. Writes the fallback normal
/// (used when the skeletons touch) into `fallback`.
inline double skeletonOrdered(const Skel& a, const Skel& b, Vec3& wa, Vec3& wb, Vec3& fallback) {
  bool flag = false;
  if (a.type == SsvType::Point) {
    if (b.type == SsvType::Point) {
      wa = a.q[0];
      wb = b.q[0];
      fallback = Vec3::UnitZ();
      return (wa - wb).squaredNorm();
    }
    if (b.type == SsvType::Line) {
      wa = a.q[0];
      const double d2 = closestPointSegment(a.q[0], b.q[0], b.q[1], wb);
      if (d2 <= kTouch * kTouch) fallback = anyPerpendicular((b.q[1] - b.q[0]).normalized());
      return d2;
    }
    wa = a.q[0];
    const double d2 = closestPointTriangle(a.q[0], b.q[0], b.q[1], b.q[2], wb);
    if (d2 <= kTouch * kTouch) fallback = -unitTriangleNormal(b.q[0], b.q[1], b.q[2]);
    return d2;
  }
  if (a.type == SsvType::Line) {
    if (b.type == SsvType::Line) {
      const double d2 = closestSegmentSegment(a.q[0], a.q[1], b.q[0], b.q[1], wa, wb, flag);
      if (d2 <= kTouch * kTouch) {
        const Vec3 u = (a.q[1] - a.q[0]).normalized();
        const Vec3 c = u.cross(b.q[1] - b.q[0]);
        const double cn = c.norm();
        fallback = cn > 1e-9 * (b.q[1] - b.q[0]).norm() ? Vec3(c / cn) : anyPerpendicular(u);
      }
      return d2;
    }
    const Vec3 n = (b.q[1] - b.q[0]).cross(b.q[2] - b.q[0]);
    Closest c{INFINITY, a.q[0], b.q[0]};
    segmentTriangle(a.q[0], a.q[1], b.q[0], b.q[1], b.q[2], n, c);
    wa = c.wa;
    wb = c.wb;
    if (c.d2 <= kTouch * kTouch) fallback = -n.normalized();
    return c.d2;
  }
  // triangle–triangle. Intersecting triangles have an edge of one crossing the other (or, when
  // coplanar, crossing edges or a vertex inside the other: both found by the distance tests below).
  // Otherwise the closest pair is an edge–edge pair or a vertex–face pair.
  const Vec3 na = (a.q[1] - a.q[0]).cross(a.q[2] - a.q[0]);
  const Vec3 nb = (b.q[1] - b.q[0]).cross(b.q[2] - b.q[0]);
  fallback = -nb.normalized();
  Vec3 x;
  for (int e = 0; e < 3; ++e) {
    if (segmentCrossesTriangle(a.q[e], a.q[(e + 1) % 3], b.q[0], b.q[1], b.q[2], nb, x) ||
        segmentCrossesTriangle(b.q[e], b.q[(e + 1) % 3], a.q[0], a.q[1], a.q[2], na, x)) {
      wa = x;
      wb = x;
      return 0.0;
    }
  }
  double best = INFINITY;
  Vec3 o1, o2;
  for (int i = 0; i < 3; ++i) {
    // vertex of a against face b, vertex of b against face a
    double d2 = closestPointTriangle(a.q[i], b.q[0], b.q[1], b.q[2], o2);
    if (d2 < best) {
      best = d2;
      wa = a.q[i];
      wb = o2;
    }
    d2 = closestPointTriangle(b.q[i], a.q[0], a.q[1], a.q[2], o1);
    if (d2 < best) {
      best = d2;
      wa = o1;
      wb = b.q[i];
    }
    for (int j = 0; j < 3; ++j) {
      d2 = closestSegmentSegment(a.q[i], a.q[(i + 1) % 3], b.q[j], b.q[(j + 1) % 3], o1, o2, flag);
      if (d2 < best) {
        best = d2;
        wa = o1;
        wb = o2;
      }
    }
  }
  return best;
}

inline SsvDistance finish(double d2, const Vec3& wa, const Vec3& wb, const Vec3& fallback, double ra,
                          double rb) {
  SsvDistance r;
  const double d = std::sqrt(d2);
  r.distance = d - ra - rb;
  r.witness_a = wa;
  r.witness_b = wb;
  if (d > kTouch)
    r.normal = (wb - wa) / d;
  else
    r.normal = fallback;
  return r;
}

inline double skeletonDistanceSquared(const Ssv& a, const Ssv& b, Vec3& wa, Vec3& wb, Vec3& normal_fb) {
  const Skel ka = reduce(a);
  const Skel kb = reduce(b);
  if (static_cast<int>(ka.type) <= static_cast<int>(kb.type)) {
    return skeletonOrdered(ka, kb, wa, wb, normal_fb);
  }
  const double d2 = skeletonOrdered(kb, ka, wb, wa, normal_fb);
  normal_fb = -normal_fb;
  return d2;
}

}  // namespace

SsvDistance distanceLineLine(const Vec3& a0, const Vec3& a1, double ra, const Vec3& b0,
                             const Vec3& b1, double rb) {
  Vec3 wa, wb;
  bool parallel;
  const double d2 = closestSegmentSegment(a0, a1, b0, b1, wa, wb, parallel);
  const double d = std::sqrt(d2);
  SsvDistance r;
  r.distance = d - ra - rb;
  r.witness_a = wa;
  r.witness_b = wb;
  if (d > kTouch) {
    r.normal = (wb - wa) * (1.0 / d);
  } else {
    // Rare path: reuse the general code, which also handles degenerate segments.
    Vec3 fb = Vec3::UnitZ();
    skeletonDistanceSquared(Ssv::line(a0, a1, ra), Ssv::line(b0, b1, rb), wa, wb, fb);
    r.normal = fb;
  }
  return r;
}

SsvDistance distance(const Ssv& a, const Ssv& b) {
  if (a.type == SsvType::Line && b.type == SsvType::Line) {
    return distanceLineLine(a.p[0], a.p[1], a.radius, b.p[0], b.p[1], b.radius);
  }
  Vec3 wa, wb, fb = Vec3::UnitZ();
  const double d2 = skeletonDistanceSquared(a, b, wa, wb, fb);
  return finish(d2, wa, wb, fb, a.radius, b.radius);
}

double skeletonDistance(const Ssv& a, const Ssv& b) {
  Vec3 wa, wb, fb;
  return std::sqrt(skeletonDistanceSquared(a, b, wa, wb, fb));
}

void aabb(const Ssv& s, Vec3& lo, Vec3& hi) {
  lo = s.p[0];
  hi = s.p[0];
  const int n = s.pointCount();
  for (int i = 1; i < n; ++i) {
    lo = lo.cwiseMin(s.p[static_cast<std::size_t>(i)]);
    hi = hi.cwiseMax(s.p[static_cast<std::size_t>(i)]);
  }
  lo.array() -= s.radius;
  hi.array() += s.radius;
}

bool contains(const Ssv& s, const Vec3& x, double tolerance) {
  return skeletonDistance(s, x) <= s.radius + tolerance;
}

bool isValid(const Ssv& s) {
  if (!std::isfinite(s.radius) || s.radius < 0.0) return false;
  const int n = s.pointCount();
  if (n < 1 || n > 3) return false;
  for (int i = 0; i < n; ++i)
    if (!s.p[static_cast<std::size_t>(i)].allFinite()) return false;
  return true;
}

const char* toString(SsvType t) {
  switch (t) {
    case SsvType::Point:
      return "point";
    case SsvType::Line:
      return "line";
    case SsvType::Triangle:
      return "triangle";
  }
  return "unknown";
}

}  // namespace overstep::model
