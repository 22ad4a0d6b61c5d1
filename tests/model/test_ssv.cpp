// SSV distances: every pair type in both argument orders, against FCL (spheres, capsules) and
// against dense sampling of the skeletons (triangle cases); symmetry, degenerate inputs, contact
// normals, contains(), the normal as the gradient w.r.t. translation, and zero allocations.
#include <gtest/gtest.h>

#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/detail/primitive_shape_algorithm/capsule_capsule.h>
#include <fcl/narrowphase/distance.h>

#include <cmath>
#include <random>

#include "overstep/model/ssv.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;
using om::Ssv;
using om::SsvType;
using om::Vec3;

namespace {

struct Rng {
  std::mt19937_64 g{12345};
  double uni(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(g); }
  Vec3 vec(double s = 1.0) { return Vec3(uni(-s, s), uni(-s, s), uni(-s, s)); }
  Vec3 unit() {
    Vec3 v;
    do v = vec(); while (v.norm() < 0.1 || v.norm() > 1.0);
    return v.normalized();
  }
};

/// FCL capsule (centred, along its local z) placed on the segment [a, b].
fcl::Transform3d capsuleTransform(const Vec3& a, const Vec3& b) {
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  const Vec3 z = (b - a).normalized();
  tf.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), z).toRotationMatrix();
  tf.translation() = 0.5 * (a + b);
  return tf;
}

struct FclResult {
  double distance;
  Vec3 p1, p2;
};

/// FCL's high-level distance with nearest points (the public API).
FclResult fclDistance(const fcl::CollisionGeometryd& g1, const fcl::Transform3d& t1,
                      const fcl::CollisionGeometryd& g2, const fcl::Transform3d& t2) {
  fcl::DistanceRequestd req;
  req.enable_nearest_points = true;
  req.enable_signed_distance = false;  // the signed path runs GJK/EPA, not the analytic kernels
  fcl::DistanceResultd res;
  fcl::distance(&g1, t1, &g2, t2, req, res);
  return {res.min_distance, res.nearest_points[0], res.nearest_points[1]};
}

/// Distance from x to the skeleton of s (reference, by the library's own point query).
double toSkeleton(const Ssv& s, const Vec3& x) { return om::skeletonDistance(s, Ssv::point(x, 0.0)); }

/// Checks the internal consistency of a result: witnesses on the skeletons, their distance equals
/// the skeleton distance, the normal is unit and points from a to b.
void expectConsistent(const Ssv& a, const Ssv& b, const om::SsvDistance& r, double tol = 1e-9) {
  EXPECT_NEAR(toSkeleton(a, r.witness_a), 0.0, tol);
  EXPECT_NEAR(toSkeleton(b, r.witness_b), 0.0, tol);
  const double sk = (r.witness_b - r.witness_a).norm();
  EXPECT_NEAR(sk - a.radius - b.radius, r.distance, tol);
  EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
  if (sk > 1e-9) {
    EXPECT_NEAR(r.normal.dot(r.witness_b - r.witness_a), sk, tol);
  }
}

Ssv randomSsv(Rng& rng, SsvType t, double scale = 1.0) {
  const double r = rng.uni(0.0, 0.3);
  switch (t) {
    case SsvType::Point:
      return Ssv::point(rng.vec(scale), r);
    case SsvType::Line:
      return Ssv::line(rng.vec(scale), rng.vec(scale), r);
    case SsvType::Triangle:
    default:
      return Ssv::triangle(rng.vec(scale), rng.vec(scale), rng.vec(scale), r);
  }
}

/// Dense samples of a skeleton with spacing about h; `res` receives the covering radius.
std::vector<Vec3> sampleSkeleton(const Ssv& s, int n, double& res) {
  std::vector<Vec3> pts;
  if (s.type == SsvType::Point) {
    pts.push_back(s.p[0]);
    res = 0.0;
  } else if (s.type == SsvType::Line) {
    for (int i = 0; i <= n; ++i) pts.push_back(s.p[0] + (double(i) / n) * (s.p[1] - s.p[0]));
    res = 0.5 * (s.p[1] - s.p[0]).norm() / n;
  } else {
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n - i; ++j) {
        const double u = double(i) / n, v = double(j) / n;
        pts.push_back(s.p[0] + u * (s.p[1] - s.p[0]) + v * (s.p[2] - s.p[0]));
      }
    const double lmax = std::max({(s.p[1] - s.p[0]).norm(), (s.p[2] - s.p[1]).norm(),
                                  (s.p[0] - s.p[2]).norm()});
    res = lmax / n;  // every point of the triangle is within one grid cell diagonal of a sample
  }
  return pts;
}

/// Independent reference for the segment–segment distance: f(s) = min_t |a(s) − b(t)| is convex in s,
/// minimised by ternary search in long double (t by clamped projection).
double referenceSegmentDistance(const Vec3& a0, const Vec3& a1, const Vec3& b0, const Vec3& b1) {
  using L = long double;
  auto f = [&](L s) {
    L pa[3], u[3], v[3], w[3];
    for (int i = 0; i < 3; ++i) {
      pa[i] = L(a0[i]) + s * (L(a1[i]) - L(a0[i]));
      v[i] = L(b1[i]) - L(b0[i]);
      w[i] = pa[i] - L(b0[i]);
      u[i] = 0;
    }
    L vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    L t = (w[0] * v[0] + w[1] * v[1] + w[2] * v[2]) / vv;
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    L d2 = 0;
    for (int i = 0; i < 3; ++i) {
      const L di = w[i] - t * v[i];
      d2 += di * di;
    }
    (void)u;
    return std::sqrt(d2);
  };
  L lo = 0, hi = 1;
  for (int it = 0; it < 200; ++it) {
    const L m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    if (f(m1) < f(m2)) hi = m2; else lo = m1;
  }
  return static_cast<double>(std::min({f(0.5L * (lo + hi)), f(0), f(1)}));
}

}  // namespace

// ---- spheres and capsules against FCL --------------------------------------------------------

TEST(SsvFcl, CapsuleCapsuleRandomMatchesFcl) {
  Rng rng;
  int compared_witness = 0;
  for (int k = 0; k < 4000; ++k) {
    Vec3 a0 = rng.vec(), a1 = rng.vec(), b0 = rng.vec(), b1 = rng.vec();
    if (k % 4 == 1) {  // near-parallel
      const Vec3 d = a1 - a0;
      b0 = a0 + rng.vec(0.3);
      b1 = b0 + d * rng.uni(0.3, 1.5) + rng.vec(1e-7 * std::pow(10.0, -double(k % 5)));
    } else if (k % 4 == 2) {  // exactly parallel
      b0 = a0 + rng.vec(0.5);
      b1 = b0 + (a1 - a0) * rng.uni(-1.5, 1.5);
    }
    if ((a1 - a0).norm() < 1e-3 || (b1 - b0).norm() < 1e-3) continue;
    const double ra = rng.uni(0.01, 0.3), rb = rng.uni(0.01, 0.3);
    const Ssv a = Ssv::line(a0, a1, ra), b = Ssv::line(b0, b1, rb);
    const om::SsvDistance r = om::distance(a, b);
    expectConsistent(a, b, r);

    fcl::Capsuled ca(ra, (a1 - a0).norm()), cb(rb, (b1 - b0).norm());
    double fd;
    Vec3 fp1, fp2;
    fcl::detail::capsuleCapsuleDistance(ca, capsuleTransform(a0, a1), cb, capsuleTransform(b0, b1),
                                        &fd, &fp1, &fp2);
    // FCL loses precision for nearly parallel segments (its determinant uu·vv − uv² cancels); there
    // an independent extended-precision reference decides, and ours must never exceed FCL's.
    const double sin2 = (a1 - a0).normalized().cross((b1 - b0).normalized()).squaredNorm();
    EXPECT_LE(r.distance, fd + 1e-10) << "case " << k << " ours-fcl " << r.distance - fd << " ours-ref " << r.distance - (referenceSegmentDistance(a0, a1, b0, b1) - ra - rb) << " sin2 " << sin2;
    if (sin2 > 1e-6) {
      ASSERT_NEAR(r.distance, fd, 1e-9) << "case " << k;
    }
    ASSERT_NEAR(r.distance, referenceSegmentDistance(a0, a1, b0, b1) - ra - rb, 1e-9) << "case " << k;
    if (fd > 0 && sin2 > 1e-6) {
      const FclResult hi = fclDistance(ca, capsuleTransform(a0, a1), cb, capsuleTransform(b0, b1));
      EXPECT_NEAR(r.distance, hi.distance, 1e-9);
    }
    // Witness points are unique unless the segments are (nearly) parallel.
    if (sin2 > 1e-6 && r.distance + ra + rb > 1e-6) {
      EXPECT_LT((r.witness_a + ra * r.normal - fp1).norm(), 1e-9) << "case " << k;
      EXPECT_LT((r.witness_b - rb * r.normal - fp2).norm(), 1e-9) << "case " << k;
      ++compared_witness;
    }
  }
  EXPECT_GT(compared_witness, 1000);
}

TEST(SsvFcl, IntersectingCapsulesAreNegativeAndMatchFcl) {
  Rng rng;
  for (int k = 0; k < 1000; ++k) {
    // Segments crossing at a common point c.
    const Vec3 c = rng.vec();
    const Vec3 u = rng.unit(), v = rng.unit();
    const Vec3 a0 = c - rng.uni(0.1, 1) * u, a1 = c + rng.uni(0.1, 1) * u;
    const Vec3 b0 = c - rng.uni(0.1, 1) * v, b1 = c + rng.uni(0.1, 1) * v;
    const double ra = rng.uni(0.01, 0.3), rb = rng.uni(0.01, 0.3);
    const om::SsvDistance r = om::distance(Ssv::line(a0, a1, ra), Ssv::line(b0, b1, rb));
    EXPECT_NEAR(r.distance, -ra - rb, 1e-9);
    EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
    EXPECT_TRUE(r.normal.allFinite());
    fcl::Capsuled ca(ra, (a1 - a0).norm()), cb(rb, (b1 - b0).norm());
    double fd;
    Vec3 fp1, fp2;
    fcl::detail::capsuleCapsuleDistance(ca, capsuleTransform(a0, a1), cb, capsuleTransform(b0, b1),
                                        &fd, &fp1, &fp2);
    EXPECT_NEAR(r.distance, fd, 1e-9);
    // Crossing segments: the fallback normal is perpendicular to both.
    EXPECT_NEAR(r.normal.dot(u), 0.0, 1e-6);
    EXPECT_NEAR(r.normal.dot(v), 0.0, 1e-6);
  }
}

TEST(SsvFcl, SphereSphereAndSphereCapsuleMatchFcl) {
  Rng rng;
  int separated = 0;
  for (int k = 0; k < 3000; ++k) {
    const Vec3 c = rng.vec(), a0 = rng.vec(), a1 = rng.vec(), c2 = rng.vec();
    const double rs = rng.uni(0.01, 0.3), rc = rng.uni(0.01, 0.3), rs2 = rng.uni(0.01, 0.3);
    if ((a1 - a0).norm() < 1e-3) continue;
    fcl::Sphered s1(rs), s2(rs2);
    fcl::Capsuled cap(rc, (a1 - a0).norm());
    fcl::Transform3d ts = fcl::Transform3d::Identity(), ts2 = fcl::Transform3d::Identity();
    ts.translation() = c;
    ts2.translation() = c2;

    // sphere–capsule, both orders
    const Ssv sp = Ssv::point(c, rs), ln = Ssv::line(a0, a1, rc), sp2 = Ssv::point(c2, rs2);
    const om::SsvDistance r1 = om::distance(sp, ln), r2 = om::distance(ln, sp);
    expectConsistent(sp, ln, r1);
    expectConsistent(ln, sp, r2);
    const FclResult f = fclDistance(s1, ts, cap, capsuleTransform(a0, a1));
    if (r1.distance > 1e-9) {
      ++separated;
      EXPECT_NEAR(r1.distance, f.distance, 1e-9);
      EXPECT_LT((r1.witness_a + rs * r1.normal - f.p1).norm(), 1e-9);
      EXPECT_LT((r1.witness_b - rc * r1.normal - f.p2).norm(), 1e-9);
    } else {
      EXPECT_LE(f.distance, 1e-9);  // FCL reports penetration (its value is not a signed distance)
    }
    EXPECT_NEAR(r1.distance, r2.distance, 1e-12);

    // sphere–sphere
    const om::SsvDistance r3 = om::distance(sp, sp2);
    expectConsistent(sp, sp2, r3);
    const FclResult f3 = fclDistance(s1, ts, s2, ts2);
    if (r3.distance > 1e-9) {
      EXPECT_NEAR(r3.distance, f3.distance, 1e-9);
      EXPECT_LT((r3.witness_a + rs * r3.normal - f3.p1).norm(), 1e-9);
      EXPECT_LT((r3.witness_b - rs2 * r3.normal - f3.p2).norm(), 1e-9);
    } else {
      EXPECT_LE(f3.distance, 1e-9);
      EXPECT_NEAR(r3.distance, (c2 - c).norm() - rs - rs2, 1e-12);
    }
  }
  EXPECT_GT(separated, 1000);
}

// ---- triangle pairs against dense sampling ----------------------------------------------------

TEST(SsvSampling, PointAndLineAgainstTriangle) {
  Rng rng;
  for (int k = 0; k < 300; ++k) {
    const Ssv tri = randomSsv(rng, SsvType::Triangle);
    const Ssv other = randomSsv(rng, k % 2 ? SsvType::Line : SsvType::Point, 1.2);
    double rt, ro;
    const auto st = sampleSkeleton(tri, 60, rt);
    const auto so = sampleSkeleton(other, 60, ro);
    double best = INFINITY;
    for (const Vec3& x : so)
      for (const Vec3& y : st) best = std::min(best, (x - y).norm());
    for (int order = 0; order < 2; ++order) {
      const Ssv& a = order ? tri : other;
      const Ssv& b = order ? other : tri;
      const om::SsvDistance r = om::distance(a, b);
      const double sk = r.distance + a.radius + b.radius;
      EXPECT_LE(sk, best + 1e-12) << "case " << k;
      EXPECT_GE(sk, best - rt - ro - 1e-12) << "case " << k;
      expectConsistent(a, b, r);
    }
  }
}

TEST(SsvSampling, PointTriangleToSamplingResolution) {
  // A finer check of the point–triangle kernel, which the triangle–triangle reference below uses.
  Rng rng;
  for (int k = 0; k < 200; ++k) {
    const Ssv tri = randomSsv(rng, SsvType::Triangle);
    const Vec3 x = rng.vec(1.5);
    double rt;
    const auto st = sampleSkeleton(tri, 400, rt);
    double best = INFINITY;
    for (const Vec3& y : st) best = std::min(best, (x - y).norm());
    const double sk = om::skeletonDistance(Ssv::point(x, 0), tri);
    EXPECT_LE(sk, best + 1e-12);
    EXPECT_GE(sk, best - rt - 1e-12);
  }
}

TEST(SsvSampling, TriangleTriangle) {
  Rng rng;
  int intersecting = 0;
  for (int k = 0; k < 200; ++k) {
    const Ssv a = randomSsv(rng, SsvType::Triangle, 1.0);
    Ssv b = randomSsv(rng, SsvType::Triangle, 1.0);
    if (k % 3 == 0) {  // parallel planes
      const Vec3 off = rng.vec(0.5);
      b = Ssv::triangle(a.p[0] + off + rng.vec(0.3), a.p[1] + off, a.p[2] + off, 0.1);
      const Vec3 n = (a.p[1] - a.p[0]).cross(a.p[2] - a.p[0]).normalized();
      for (auto& p : b.p) p -= n * n.dot(b.p[0] - a.p[0] - n * 0.2);  // plane offset 0.2
    }
    double ra;
    const auto sa = sampleSkeleton(a, 120, ra);
    double best = INFINITY;
    for (const Vec3& x : sa) best = std::min(best, toSkeleton(b, x));
    for (int order = 0; order < 2; ++order) {
      const Ssv& p = order ? b : a;
      const Ssv& q = order ? a : b;
      const om::SsvDistance r = om::distance(p, q);
      const double sk = r.distance + p.radius + q.radius;
      EXPECT_LE(sk, best + 1e-12) << "case " << k;
      EXPECT_GE(sk, best - ra - 1e-12) << "case " << k;
      expectConsistent(p, q, r);
      if (sk < 1e-12 && order == 0) ++intersecting;
    }
  }
  EXPECT_GT(intersecting, 10);  // random triangles in a unit cube often intersect
}

TEST(SsvSampling, CoplanarTriangles) {
  // Overlapping, contained and disjoint coplanar triangles.
  const Ssv big = Ssv::triangle(Vec3(0, 0, 0), Vec3(2, 0, 0), Vec3(0, 2, 0), 0.0);
  const Ssv inside = Ssv::triangle(Vec3(0.2, 0.2, 0), Vec3(0.5, 0.2, 0), Vec3(0.2, 0.5, 0), 0.0);
  const Ssv crossing = Ssv::triangle(Vec3(1.5, -0.5, 0), Vec3(1.5, 1.0, 0), Vec3(3, 0, 0), 0.0);
  const Ssv apart = Ssv::triangle(Vec3(3, 0, 0), Vec3(4, 0, 0), Vec3(3, 1, 0), 0.0);
  EXPECT_NEAR(om::distance(big, inside).distance, 0.0, 1e-12);
  EXPECT_NEAR(om::distance(inside, big).distance, 0.0, 1e-12);
  EXPECT_NEAR(om::distance(big, crossing).distance, 0.0, 1e-12);
  EXPECT_NEAR(om::distance(big, apart).distance, 1.0, 1e-12);
  // Contact normal of coplanar overlap: the triangle normal (±z), unit.
  EXPECT_NEAR(std::abs(om::distance(big, inside).normal.z()), 1.0, 1e-12);
}

TEST(SsvSampling, LineThroughTriangleIsZero) {
  const Ssv tri = Ssv::triangle(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), 0.05);
  const Ssv rod = Ssv::line(Vec3(0.2, 0.2, -1), Vec3(0.2, 0.2, 1), 0.02);
  const om::SsvDistance r = om::distance(rod, tri);
  EXPECT_NEAR(r.distance, -0.07, 1e-12);
  EXPECT_NEAR(r.witness_a.z(), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(r.normal.z()), 1.0, 1e-12);
  const om::SsvDistance rr = om::distance(tri, rod);
  EXPECT_NEAR(rr.distance, -0.07, 1e-12);
  EXPECT_LT((rr.normal + r.normal).norm(), 1e-12);  // antisymmetric fallback
}

// ---- symmetry, degeneracy, contact --------------------------------------------------------------

TEST(SsvProperties, SymmetryForEveryPairType) {
  Rng rng;
  const SsvType types[3] = {SsvType::Point, SsvType::Line, SsvType::Triangle};
  for (SsvType ta : types)
    for (SsvType tb : types)
      for (int k = 0; k < 300; ++k) {
        const Ssv a = randomSsv(rng, ta), b = randomSsv(rng, tb);
        const om::SsvDistance ab = om::distance(a, b), ba = om::distance(b, a);
        EXPECT_NEAR(ab.distance, ba.distance, 1e-12);
        expectConsistent(a, b, ab);
        expectConsistent(b, a, ba);
        if (ab.distance + a.radius + b.radius > 1e-6) {
          EXPECT_LT((ab.normal + ba.normal).norm(), 1e-9);
        }
      }
}

TEST(SsvProperties, DegenerateSkeletonsReduce) {
  Rng rng;
  for (int k = 0; k < 200; ++k) {
    const Vec3 p = rng.vec(), q = rng.vec();
    const Ssv other = randomSsv(rng, static_cast<SsvType>(k % 3));
    // Zero-length segment == point.
    EXPECT_NEAR(om::distance(Ssv::line(p, p, 0.1), other).distance,
                om::distance(Ssv::point(p, 0.1), other).distance, 1e-12);
    // Collinear triangle == its hull segment; triangle with all points equal == point.
    const Ssv flat = Ssv::triangle(p, q, p + 0.3 * (q - p), 0.1);
    EXPECT_NEAR(om::distance(flat, other).distance, om::distance(Ssv::line(p, q, 0.1), other).distance,
                1e-12);
    EXPECT_NEAR(om::distance(other, Ssv::triangle(p, p, p, 0.1)).distance,
                om::distance(other, Ssv::point(p, 0.1)).distance, 1e-12);
    const om::SsvDistance r = om::distance(flat, other);
    EXPECT_TRUE(r.normal.allFinite());
    EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
  }
}

TEST(SsvProperties, ContactNormalsAreUnitAndGeometric) {
  // Coincident points.
  auto r = om::distance(Ssv::point(Vec3(1, 2, 3), 0.1), Ssv::point(Vec3(1, 2, 3), 0.2));
  EXPECT_NEAR(r.distance, -0.3, 1e-15);
  EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
  // Point on a segment: normal perpendicular to it.
  r = om::distance(Ssv::point(Vec3(0.5, 0, 0), 0.1), Ssv::line(Vec3(0, 0, 0), Vec3(1, 0, 0), 0.1));
  EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
  EXPECT_NEAR(r.normal.x(), 0.0, 1e-12);
  // Collinear overlapping segments: perpendicular; witnesses on both.
  r = om::distance(Ssv::line(Vec3(0, 0, 0), Vec3(1, 0, 0), 0.1), Ssv::line(Vec3(0.5, 0, 0), Vec3(2, 0, 0), 0.1));
  EXPECT_NEAR(r.distance, -0.2, 1e-15);
  EXPECT_NEAR(r.normal.x(), 0.0, 1e-12);
  EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
  EXPECT_NEAR(r.witness_a.x(), 0.75, 1e-12);  // centre of the overlap
  // Point in a triangle: minus the triangle normal (from a towards b).
  r = om::distance(Ssv::point(Vec3(0.2, 0.2, 0), 0.0), Ssv::triangle(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), 0.0));
  EXPECT_LT((r.normal - Vec3(0, 0, -1)).norm(), 1e-12);
  // Just above the triangle the true normal agrees with the fallback: no flip across contact.
  r = om::distance(Ssv::point(Vec3(0.2, 0.2, 1e-9), 0.0), Ssv::triangle(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), 0.0));
  EXPECT_LT((r.normal - Vec3(0, 0, -1)).norm(), 1e-6);
}

TEST(SsvProperties, NormalIsTheGradientWithRespectToTranslation) {
  // d(distance)/d(translation of b) = normal, d/d(translation of a) = -normal, away from contact.
  Rng rng;
  const SsvType types[3] = {SsvType::Point, SsvType::Line, SsvType::Triangle};
  const double h = 1e-6;
  for (SsvType ta : types)
    for (SsvType tb : types)
      for (int k = 0; k < 50; ++k) {
        const Ssv a = randomSsv(rng, ta);
        Ssv b = randomSsv(rng, tb);
        for (auto& p : b.p) p += Vec3(3, 0, 0);  // well apart
        const om::SsvDistance r = om::distance(a, b);
        for (int i = 0; i < 3; ++i) {
          Ssv bp = b, bm = b;
          for (auto& p : bp.p) p[i] += h;
          for (auto& p : bm.p) p[i] -= h;
          const double fd = (om::distance(a, bp).distance - om::distance(a, bm).distance) / (2 * h);
          EXPECT_NEAR(fd, r.normal[i], 1e-6);
        }
      }
}

TEST(SsvProperties, ContainsAndAabb) {
  Rng rng;
  const SsvType types[3] = {SsvType::Point, SsvType::Line, SsvType::Triangle};
  for (SsvType t : types)
    for (int k = 0; k < 200; ++k) {
      const Ssv s = randomSsv(rng, t);
      Vec3 lo, hi;
      om::aabb(s, lo, hi);
      for (int m = 0; m < 20; ++m) {
        const Vec3 x = rng.vec(1.4);
        const double d = toSkeleton(s, x);
        EXPECT_EQ(om::contains(s, x), d <= s.radius);
        EXPECT_TRUE(om::contains(s, x, 0.05) == (d <= s.radius + 0.05));
        if (om::contains(s, x)) {
          EXPECT_TRUE((x.array() >= lo.array() - 1e-12).all() && (x.array() <= hi.array() + 1e-12).all());
        }
      }
      // The skeleton points and the points pushed out by the radius along ±axes are inside.
      for (int i = 0; i < s.pointCount(); ++i) {
        EXPECT_TRUE(om::contains(s, s.p[i]));
        EXPECT_TRUE(om::contains(s, s.p[i] + Vec3(s.radius, 0, 0), 1e-12));
        EXPECT_FALSE(om::contains(s, s.p[i] + Vec3(0, 0, 3.0)));
      }
    }
}

TEST(SsvProperties, ValidityAndTransform) {
  EXPECT_TRUE(om::isValid(Ssv::line(Vec3(0, 0, 0), Vec3(1, 0, 0), 0.1)));
  EXPECT_FALSE(om::isValid(Ssv::line(Vec3(0, 0, 0), Vec3(1, 0, 0), -0.1)));
  EXPECT_FALSE(om::isValid(Ssv::point(Vec3(NAN, 0, 0), 0.1)));
  EXPECT_FALSE(om::isValid(Ssv::point(Vec3(0, 0, 0), INFINITY)));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Vec3(0.3, -0.2, 1.0);
  Rng rng;
  const Ssv a = randomSsv(rng, SsvType::Triangle), b = randomSsv(rng, SsvType::Line);
  EXPECT_NEAR(om::distance(a, b).distance,
              om::distance(om::transformed(T, a), om::transformed(T, b)).distance, 1e-12);
  EXPECT_STREQ(om::toString(SsvType::Triangle), "triangle");
}

TEST(SsvProperties, DistanceQueriesDoNotAllocate) {
  Rng rng;
  std::vector<Ssv> items;
  for (int k = 0; k < 90; ++k) items.push_back(randomSsv(rng, static_cast<SsvType>(k % 3)));
  double sum = 0.0;
  overstep::test::AllocationCounter counter;
  for (const Ssv& a : items)
    for (const Ssv& b : items) {
      sum += om::distance(a, b).distance;
      sum += om::contains(a, b.p[0]) ? 1.0 : 0.0;
    }
  sum += om::distanceLineLine(items[1].p[0], items[1].p[1], 0.1, items[4].p[0], items[4].p[1], 0.1).distance;
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_TRUE(std::isfinite(sum));
}
