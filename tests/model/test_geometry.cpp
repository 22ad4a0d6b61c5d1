// The geometry core (overstep/model/geometry.hpp) against independent references: closest points
// against an explicit plane-projection-or-edges construction and dense barycentric sampling, with
// degenerate triangles (collinear, coincident, nearly flat); the distance gradient by finite
// differences; hulls against the defining properties (every point inside, vertices from the
// input, convex and counter-clockwise); clipped areas against grid sampling; SSV volumes against
// sampling; no allocation in the closest-point kernels.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "overstep/model/geometry.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;
using om::Ssv;
using om::Vec2;
using om::Vec3;

namespace {

struct Rng {
  std::mt19937_64 g{777};
  double uni(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(g); }
  Vec3 vec(double s = 1.0) { return Vec3(uni(-s, s), uni(-s, s), uni(-s, s)); }
  Vec2 vec2(double s = 1.0) { return Vec2(uni(-s, s), uni(-s, s)); }
};

/// Reference closest point on a triangle, built differently from the Voronoi-region kernel: the
/// projection onto the plane when its barycentric coordinates are inside, else the best of the
/// three edges (each by its own clamped projection).
Vec3 referenceTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  auto seg = [&](const Vec3& u, const Vec3& v) {
    const Vec3 d = v - u;
    const double l2 = d.squaredNorm();
    const double t = l2 > 0 ? std::clamp((p - u).dot(d) / l2, 0.0, 1.0) : 0.0;
    return Vec3(u + t * d);
  };
  Vec3 best = seg(a, b);
  for (const Vec3& q : {seg(b, c), seg(c, a)})
    if ((q - p).norm() < (best - p).norm()) best = q;
  const Vec3 n = (b - a).cross(c - a);
  if (n.squaredNorm() > 1e-18) {
    const Vec3 proj = p - n * (n.dot(p - a) / n.squaredNorm());
    // Barycentric coordinates of the projection by sub-triangle areas.
    const double A = n.squaredNorm();
    const double u = n.dot((b - proj).cross(c - proj)) / A;
    const double v = n.dot((c - proj).cross(a - proj)) / A;
    const double w = 1.0 - u - v;
    if (u >= 0 && v >= 0 && w >= 0 && (proj - p).norm() < (best - p).norm()) best = proj;
  }
  return best;
}

/// Smallest distance from p to a dense barycentric grid on the triangle (an upper bound that
/// the exact distance may only undercut by the grid spacing).
double sampledTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, int n = 120) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      const double u = static_cast<double>(i) / n, v = static_cast<double>(j) / n;
      best = std::min(best, (a + u * (b - a) + v * (c - a) - p).norm());
    }
  return best;
}

void expectTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, double tol = 1e-9) {
  Vec3 q;
  const double d2 = om::closestPointTriangle(p, a, b, c, q);
  const Vec3 ref = referenceTriangle(p, a, b, c);
  EXPECT_NEAR(std::sqrt(d2), (ref - p).norm(), tol) << "p " << p.transpose();
  EXPECT_NEAR(d2, (q - p).squaredNorm(), 1e-12);
  EXPECT_NEAR((om::closestOnTriangle(p, a, b, c) - q).norm(), 0.0, 1e-15);
  // Never farther than any sampled point of the triangle.
  const double edge = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  EXPECT_LE(std::sqrt(d2), sampledTriangle(p, a, b, c) + 1e-12);
  EXPECT_GE(std::sqrt(d2), sampledTriangle(p, a, b, c) - edge / 120.0 - 1e-12);
}

bool insideConvex(const std::vector<Vec2>& poly, const Vec2& x, double eps) {
  for (std::size_t i = 0; i < poly.size(); ++i)
    if (om::cross2(poly[i], poly[(i + 1) % poly.size()], x) < -eps) return false;
  return true;
}

}  // namespace

TEST(Geometry, SegmentClosestPointClampsAndHandlesZeroLength) {
  Vec3 q;
  EXPECT_NEAR(om::closestPointSegment(Vec3(0.5, 1, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), q), 1.0, 1e-15);
  EXPECT_TRUE(q.isApprox(Vec3(0.5, 0, 0)));
  EXPECT_NEAR(om::closestPointSegment(Vec3(-2, 0, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), q), 4.0, 1e-15);
  EXPECT_TRUE(q.isApprox(Vec3(0, 0, 0)));
  EXPECT_NEAR(om::closestPointSegment(Vec3(3, 0, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), q), 4.0, 1e-15);
  EXPECT_TRUE(q.isApprox(Vec3(1, 0, 0)));
  // Zero length: the point itself.
  EXPECT_NEAR(om::closestPointSegment(Vec3(1, 1, 1), Vec3(2, 2, 2), Vec3(2, 2, 2), q), 3.0, 1e-15);
  EXPECT_EQ(q, Vec3(2, 2, 2));
  // A point on the segment is its own closest point.
  EXPECT_EQ(om::closestPointSegment(Vec3(0.25, 0, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), q), 0.0);
}

TEST(Geometry, TriangleClosestPointMatchesReferenceInEveryRegion) {
  Rng r;
  for (int t = 0; t < 300; ++t) {
    const Vec3 a = r.vec(), b = r.vec(), c = r.vec();
    for (int k = 0; k < 10; ++k) expectTriangle(r.vec(2.0), a, b, c);
  }
}

TEST(Geometry, TriangleFaceFlagOnlyForInteriorProjections) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Vec3 q;
  bool face = false;
  om::closestPointTriangle(Vec3(0.2, 0.2, 0.5), a, b, c, q, &face);
  EXPECT_TRUE(face);
  EXPECT_TRUE(q.isApprox(Vec3(0.2, 0.2, 0)));
  om::closestPointTriangle(Vec3(0.5, -1, 0.5), a, b, c, q, &face);  // edge ab
  EXPECT_FALSE(face);
  EXPECT_TRUE(q.isApprox(Vec3(0.5, 0, 0)));
  om::closestPointTriangle(Vec3(2, 2, 0), a, b, c, q, &face);  // edge bc
  EXPECT_FALSE(face);
  EXPECT_TRUE(q.isApprox(Vec3(0.5, 0.5, 0)));
  om::closestPointTriangle(Vec3(-1, -1, 3), a, b, c, q, &face);  // vertex a
  EXPECT_FALSE(face);
  EXPECT_EQ(q, a);
}

TEST(Geometry, PointsOnTheTriangleAreTheirOwnClosestPoints) {
  const Vec3 a(0, 0, 0), b(2, 0, 0), c(0, 1, 1);
  for (const Vec3& p : {a, b, c, Vec3(0.5 * (a + b)), Vec3(0.5 * (b + c)), Vec3((a + b + c) / 3.0)}) {
    Vec3 q;
    EXPECT_NEAR(om::closestPointTriangle(p, a, b, c, q), 0.0, 1e-24);
    EXPECT_NEAR((q - p).norm(), 0.0, 1e-12);
  }
}

TEST(Geometry, DegenerateTrianglesAreTheirEdges) {
  Rng r;
  const Vec3 o(0.1, -0.2, 0.3), d = Vec3(1, 2, -0.5).normalized();
  const std::vector<std::array<Vec3, 3>> cases = {
      {o, Vec3(o + d), Vec3(o + 2.5 * d)},          // collinear, c beyond b
      {o, Vec3(o + 2 * d), Vec3(o + 0.7 * d)},      // collinear, c between
      {Vec3(o + d), o, Vec3(o - 1.5 * d)},          // collinear, a in the middle
      {o, o, Vec3(o + d)},                          // two coincident vertices
      {o, Vec3(o + d), Vec3(o + d)},
      {o, o, o},                                    // a point
      {o, Vec3(o + d), Vec3(o + 2 * d + Vec3(0, 0, 1e-13))},  // flat to rounding
  };
  for (const auto& tri : cases) {
    for (int k = 0; k < 200; ++k) {
      const Vec3 p = r.vec(3.0);
      Vec3 q;
      const double d2 = om::closestPointTriangle(p, tri[0], tri[1], tri[2], q);
      ASSERT_TRUE(std::isfinite(d2));
      // The reference for a degenerate triangle: the best of its edges.
      double best = std::numeric_limits<double>::infinity();
      for (int e = 0; e < 3; ++e) best = std::min(best, (om::closestOnSegment(p, tri[e], tri[(e + 1) % 3]) - p).norm());
      EXPECT_NEAR(std::sqrt(d2), best, 1e-9);
      EXPECT_NEAR(std::sqrt(d2), (q - p).norm(), 1e-12);
    }
  }
}

TEST(Geometry, DistanceGradientMatchesFiniteDifferences) {
  // d/dx |x − closest(x)| = (x − closest) / |x − closest| away from the skeleton.
  Rng r;
  const double h = 1e-6;
  for (int t = 0; t < 100; ++t) {
    const Ssv s = t % 3 == 0 ? Ssv::point(r.vec(), 0.1)
                  : t % 3 == 1 ? Ssv::line(r.vec(), r.vec(), 0.1)
                               : Ssv::triangle(r.vec(), r.vec(), r.vec(), 0.1);
    const Vec3 x = r.vec(2.0);
    const double d = om::skeletonDistance(s, x);
    if (d < 1e-3) continue;
    Vec3 fd;
    for (int i = 0; i < 3; ++i) {
      Vec3 e = Vec3::Zero();
      e[i] = h;
      fd[i] = (om::ssvSignedDistance(s, x + e) - om::ssvSignedDistance(s, x - e)) / (2 * h);
    }
    EXPECT_NEAR(fd.norm(), 1.0, 1e-5);
    EXPECT_NEAR(om::ssvSignedDistance(s, x), d - 0.1, 1e-15);
    EXPECT_EQ(om::enclosed({s}, x), d <= 0.1 + 1e-9);
  }
}

TEST(Geometry, ClosestPointKernelsDoNotAllocate) {
  Rng r;
  const Vec3 a = r.vec(), b = r.vec(), c = r.vec();
  const Ssv tri = Ssv::triangle(a, b, c, 0.05);
  double sum = 0;
  Vec3 q;
  overstep::test::AllocationCounter counter;
  for (int k = 0; k < 1000; ++k) {
    const Vec3 p(0.001 * k, -0.002 * k, 0.5);
    sum += om::closestPointTriangle(p, a, b, c, q) + om::closestPointSegment(p, a, b, q) + om::skeletonDistance(tri, p);
  }
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_TRUE(std::isfinite(sum));
}

TEST(Geometry, HullOfASquareWithInteriorEdgeAndDuplicatePoints) {
  std::vector<Vec2> pts = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {0.5, 0.5}, {0.5, 0}, {1, 0.5},
                           {0, 0}, {1, 1}, {1, 1 + 1e-14}, {0.25, 0.75}};
  const auto h = om::convexHull2D(pts);
  ASSERT_EQ(h.size(), 4u);  // edge midpoints, interior points and duplicates dropped
  EXPECT_NEAR(om::polygonArea(h), 1.0, 1e-12);  // counter-clockwise
  for (const Vec2& c : {Vec2(0, 0), Vec2(1, 0), Vec2(1, 1), Vec2(0, 1)}) {
    bool found = false;
    for (const Vec2& v : h) found = found || (v - c).norm() < 1e-12;
    EXPECT_TRUE(found) << c.transpose();
  }
}

TEST(Geometry, HullOfDegenerateInputs) {
  EXPECT_TRUE(om::convexHull2D({}).empty());
  EXPECT_EQ(om::convexHull2D({{1, 2}}).size(), 1u);
  EXPECT_EQ(om::convexHull2D({{1, 2}, {1, 2}, {1, 2}}).size(), 1u);
  // Collinear points: the two extremes.
  const auto line = om::convexHull2D({{0, 0}, {2, 2}, {1, 1}, {0.5, 0.5}, {3, 3}});
  ASSERT_EQ(line.size(), 2u);
  EXPECT_NEAR(std::min(line[0].norm(), line[1].norm()), 0.0, 1e-15);
  EXPECT_NEAR(std::max(line[0].norm(), line[1].norm()), std::sqrt(18.0), 1e-12);
  EXPECT_EQ(om::polygonArea(line), 0.0);
}

TEST(Geometry, HullOfRandomPointsHasTheDefiningProperties) {
  Rng r;
  for (int t = 0; t < 100; ++t) {
    std::vector<Vec2> pts;
    const int n = 3 + t % 40;
    for (int i = 0; i < n; ++i) pts.push_back(r.vec2());
    if (t % 5 == 0) pts.push_back(pts.front());  // a duplicate
    const auto h = om::convexHull2D(pts);
    ASSERT_GE(h.size(), 3u);
    EXPECT_GT(om::polygonArea(h), 0.0);
    for (const Vec2& p : pts) EXPECT_TRUE(insideConvex(h, p, 1e-12));  // everything inside
    for (std::size_t i = 0; i < h.size(); ++i) {
      // Strictly convex at every vertex, and every vertex is an input point.
      EXPECT_GT(om::cross2(h[i], h[(i + 1) % h.size()], h[(i + 2) % h.size()]), 0.0);
      bool found = false;
      for (const Vec2& p : pts) found = found || p == h[i];
      EXPECT_TRUE(found);
    }
  }
}

TEST(Geometry, PolygonAreaIsSignedByOrientation) {
  const std::vector<Vec2> ccw = {{0, 0}, {2, 0}, {2, 1}, {0, 1}};
  const std::vector<Vec2> cw(ccw.rbegin(), ccw.rend());
  EXPECT_DOUBLE_EQ(om::polygonArea(ccw), 2.0);
  EXPECT_DOUBLE_EQ(om::polygonArea(cw), -2.0);
  EXPECT_DOUBLE_EQ(om::polygonArea({{0, 0}, {1, 0}, {0, 1}}), 0.5);
  EXPECT_EQ(om::polygonArea({{0, 0}, {1, 0}}), 0.0);
  EXPECT_EQ(om::polygonArea({}), 0.0);
}

TEST(Geometry, ConvexIntersectionAreaOfSimpleCases) {
  const std::vector<Vec2> sq = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  auto shifted = [&](double dx, double dy) {
    std::vector<Vec2> s = sq;
    for (auto& v : s) v += Vec2(dx, dy);
    return s;
  };
  EXPECT_NEAR(om::convexIntersectionArea(sq, shifted(0.5, 0)), 0.5, 1e-12);
  EXPECT_NEAR(om::convexIntersectionArea(sq, shifted(0.5, 0.5)), 0.25, 1e-12);
  EXPECT_NEAR(om::convexIntersectionArea(sq, shifted(1.0, 0)), 0.0, 1e-12);  // touching edge
  EXPECT_NEAR(om::convexIntersectionArea(sq, shifted(3.0, 0)), 0.0, 1e-12);  // apart
  EXPECT_NEAR(om::convexIntersectionArea(sq, sq), 1.0, 1e-12);
  const std::vector<Vec2> small = {{0.25, 0.25}, {0.5, 0.25}, {0.5, 0.5}};
  EXPECT_NEAR(om::convexIntersectionArea(sq, small), 0.03125, 1e-12);  // contained
  EXPECT_NEAR(om::convexIntersectionArea(small, sq), 0.03125, 1e-12);
}

TEST(Geometry, ConvexIntersectionAreaMatchesGridSampling) {
  Rng r;
  std::vector<Vec2> out, tmp;
  for (int t = 0; t < 30; ++t) {
    std::vector<Vec2> pa, pb;
    for (int i = 0; i < 8; ++i) pa.push_back(r.vec2());
    for (int i = 0; i < 8; ++i) pb.push_back(r.vec2() + Vec2(0.5, 0.0));
    const auto a = om::convexHull2D(pa), b = om::convexHull2D(pb);
    const int n = 400;
    int both = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const Vec2 x(-1.0 + 2.5 * (i + 0.5) / n, -1.0 + 2.0 * (j + 0.5) / n);
        both += insideConvex(a, x, 0) && insideConvex(b, x, 0);
      }
    const double sampled = both * (2.5 / n) * (2.0 / n);
    EXPECT_NEAR(om::convexIntersectionArea(a, b), sampled, 0.01);
    om::clipConvex(a, b, out, tmp);  // the clipped polygon itself lies in both
    for (const Vec2& v : out) EXPECT_TRUE(insideConvex(a, v, 1e-9) && insideConvex(b, v, 1e-9));
  }
}

TEST(Geometry, RectangleSsvsCoverTheRectangleExactly) {
  const Vec3 c0(0, 0, 0), c1(2, 0, 0), c2(2, 1, 0.5), c3(0, 1, 0.5);
  const auto parts = om::rectangleSsvs(c0, c1, c2, c3, 0.1);
  const std::vector<Ssv> v(parts.begin(), parts.end());
  for (double u = 0; u <= 1.0; u += 0.05)
    for (double w = 0; w <= 1.0; w += 0.05) {
      const Vec3 x = c0 + u * (c1 - c0) + w * (c3 - c0);
      EXPECT_NEAR(std::min(om::skeletonDistance(v[0], x), om::skeletonDistance(v[1], x)), 0.0, 1e-12);
    }
  EXPECT_FALSE(om::enclosed(v, Vec3(1, 0.5, 0.25) + (c1 - c0).cross(c3 - c0).normalized() * 0.11));
  EXPECT_TRUE(om::enclosed(v, Vec3(1, 0.5, 0.25) + (c1 - c0).cross(c3 - c0).normalized() * 0.09));
}

TEST(Geometry, SsvVolumesMatchSampling) {
  for (const Ssv& s : {Ssv::point(Vec3(0, 0, 0), 0.3), Ssv::line(Vec3(0, 0, 0), Vec3(1, 0.2, 0), 0.2),
                       Ssv::triangle(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.2, 0.8, 0.1), 0.15)}) {
    EXPECT_NEAR(om::ssvUnionVolume({s}, 64), om::ssvVolume(s), 0.02 * om::ssvVolume(s));
  }
  EXPECT_NEAR(om::ssvVolume(Ssv::point(Vec3::Zero(), 1.0)), 4.0 / 3.0 * M_PI, 1e-12);
  EXPECT_EQ(om::ssvUnionVolume({}), 0.0);
}
