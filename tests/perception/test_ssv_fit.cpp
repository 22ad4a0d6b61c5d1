#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "overstep/model/ssv.hpp"
#include "overstep/perception/baseline_lepp3.hpp"
#include "overstep/perception/ssv_fit.hpp"

namespace overstep::perception {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

std::vector<Vector3f> boxSurface(const Eigen::Isometry3d& T, const Vector3d& size, int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::uniform_int_distribution<int> face(0, 5);
  std::vector<Vector3f> pts;
  for (int i = 0; i < n; ++i) {
    Vector3d p(u(rng), u(rng), u(rng));
    const int f = face(rng);
    p[f / 2] = (f % 2) ? 0.5 : -0.5;
    pts.push_back((T * p.cwiseProduct(size)).cast<float>());
  }
  return pts;
}

double totalVolume(const std::vector<model::Ssv>& parts) {
  double v = 0;
  for (const auto& s : parts) v += ssvVolume(s);
  return v;
}

TEST(SsvFit, FlatBoxBecomesTriangleSsvsNotASphere) {
  std::mt19937_64 rng(1);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.rotate(Eigen::AngleAxisd(0.4, Vector3d::UnitZ()));
  T.translation() = Vector3d(1, 2, 0.05);
  const auto pts = boxSurface(T, Vector3d(0.8, 0.3, 0.03), 4000, rng);
  SsvFitter fit;
  std::vector<model::Ssv> parts;
  fit.fit(pts, nullptr, parts);
  ASSERT_FALSE(parts.empty());
  for (const auto& s : parts) EXPECT_EQ(s.type, model::SsvType::Triangle);
  for (const auto& x : pts) ASSERT_TRUE(enclosed(parts, x.cast<double>()));
  EXPECT_EQ(fit.stats().grown, 0u);
  const double ratio = totalVolume(parts) / (0.8 * 0.3 * 0.03);
  EXPECT_LT(ratio, 3.0);  // a sphere would be ~ 31x
}

TEST(SsvFit, RodBecomesCapsuleBallBecomesSphere) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Vector3f> rod, ball;
  for (int i = 0; i < 2000; ++i) {
    const double a = 2 * M_PI * u(rng);
    rod.emplace_back(static_cast<float>(1.0 * u(rng)), static_cast<float>(0.03 * std::cos(a)), static_cast<float>(0.5 + 0.03 * std::sin(a)));
    Vector3d d(g(rng), g(rng), g(rng));
    ball.push_back((Vector3d(2, 0, 1) + 0.2 * d.normalized()).cast<float>());
  }
  SsvFitter fit;
  std::vector<model::Ssv> a, b;
  fit.fit(rod, nullptr, a);
  ASSERT_EQ(a.size(), 1u);
  EXPECT_EQ(a[0].type, model::SsvType::Line);
  EXPECT_NEAR(a[0].radius, 0.03, 0.01);
  fit.fit(ball, nullptr, b);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].type, model::SsvType::Point);
  EXPECT_NEAR(b[0].radius, 0.2, 0.01);
  for (const auto& x : rod) EXPECT_TRUE(enclosed(a, x.cast<double>()));
  for (const auto& x : ball) EXPECT_TRUE(enclosed(b, x.cast<double>()));
}

TEST(SsvFit, NeverUnderApproximatesRandomClouds) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  SsvFitter fit;
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<Vector3f> pts;
    const int n = 5 + static_cast<int>(u(rng) * 800);
    const Vector3d scale(0.01 + u(rng), 0.01 + u(rng) * 0.5, 0.001 + u(rng) * 0.3);
    const Eigen::Matrix3d R = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
    const int blobs = 1 + trial % 3;
    for (int i = 0; i < n; ++i) {
      const Vector3d off(static_cast<double>(i % blobs) * 0.5, 0, static_cast<double>(i % blobs) * 0.2);
      pts.push_back((R * (Vector3d(g(rng), g(rng), g(rng)).cwiseProduct(scale) + off)).cast<float>());
    }
    SurfaceRegion floor;
    floor.offset = -2.0;  // z = -2 plane, usually far below: extension only sometimes applies
    std::vector<model::Ssv> parts;
    fit.fit(pts, trial % 2 ? &floor : nullptr, parts);
    ASSERT_FALSE(parts.empty());
    for (const auto& x : pts) ASSERT_TRUE(enclosed(parts, x.cast<double>())) << "trial " << trial;
    for (const auto& s : parts) ASSERT_TRUE(model::isValid(s));
  }
}

TEST(SsvFit, ConcaveClusterSplitsIntoTighterParts) {
  std::mt19937_64 rng(4);
  // An L: two long thin boxes at right angles.
  auto a = boxSurface(Eigen::Isometry3d(Eigen::Translation3d(0.5, 0, 0.1)), Vector3d(1.0, 0.1, 0.2), 3000, rng);
  auto b = boxSurface(Eigen::Isometry3d(Eigen::Translation3d(0, 0.5, 0.1)), Vector3d(0.1, 1.0, 0.2), 3000, rng);
  a.insert(a.end(), b.begin(), b.end());
  SsvFitParams one;
  one.max_depth = 0;
  SsvFitter whole(one), split;
  std::vector<model::Ssv> pw, ps;
  whole.fit(a, nullptr, pw);
  split.fit(a, nullptr, ps);
  EXPECT_GT(ps.size(), pw.size());
  EXPECT_LT(split.stats().volume, 0.6 * whole.stats().volume);
  for (const auto& x : a) ASSERT_TRUE(enclosed(ps, x.cast<double>()));
}

TEST(SsvFit, StandingObstacleExtendsDownToItsSupport) {
  std::mt19937_64 rng(5);
  // Only the upper part of a box is seen (its foot hidden): 5..30 cm above the floor.
  auto pts = boxSurface(Eigen::Isometry3d(Eigen::Translation3d(2, 0, 0.175)), Vector3d(0.3, 0.3, 0.25), 3000, rng);
  SurfaceRegion floor;  // z = 0
  SsvFitter fit;
  std::vector<model::Ssv> parts;
  fit.fit(pts, &floor, parts);
  EXPECT_GT(fit.stats().footprint, 0u);
  for (double x : {1.9, 2.0, 2.1})
    for (double y : {-0.1, 0.0, 0.1}) EXPECT_TRUE(enclosed(parts, Vector3d(x, y, 0.0))) << x << " " << y;
}

// What a camera above and in front sees of a shape: surface points facing it (normal towards the
// camera), with depth noise along the ray.
template <class Surface>
std::vector<Vector3f> seenFrom(const Vector3d& cam, int n, double sigma, std::mt19937_64& rng, Surface surface) {
  std::normal_distribution<double> g(0, 1);
  std::vector<Vector3f> pts;
  for (int i = 0; i < 40 * n && static_cast<int>(pts.size()) < n; ++i) {
    Vector3d x, normal;
    surface(x, normal);
    const Vector3d ray = (x - cam).normalized();
    if (ray.dot(normal) > -0.05) continue;  // facing away or grazing
    pts.push_back((x + sigma * g(rng) * ray).cast<float>());
  }
  return pts;
}

TEST(SsvFit, ABallSeenFromOneSideIsOneSphereOfItsFittedRadius) {
  // A 15 cm ball on the floor 2 m ahead, seen from 1.25 m above: the visible cap and its
  // projection onto the floor. The fitted sphere is its own continuation below (no footprint
  // cone around it): one point-swept sphere close to the true one, every point inside.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0, 1);
  const double r = 0.15;
  const Vector3d c(2.0, 0.1, r), cam(0, 0, 1.25);
  const auto pts = seenFrom(cam, 3000, 0.004, rng, [&](Vector3d& x, Vector3d& n) {
    n = Vector3d(g(rng), g(rng), g(rng)).normalized();
    x = c + r * n;
  });
  SurfaceRegion floor;  // z = 0
  SsvFitter fit;
  std::vector<model::Ssv> parts;
  fit.fit(pts, &floor, parts, 0.0, 0.004);
  EXPECT_GT(fit.stats().footprint, 0u);
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_EQ(fit.stats().shape, FitShape::Sphere);
  EXPECT_EQ(parts[0].type, model::SsvType::Point);
  EXPECT_LT((parts[0].p[0] - c).norm(), 0.01);
  const double ratio = totalVolume(parts) / (4.0 / 3.0 * M_PI * r * r * r);
  EXPECT_LT(ratio, 1.5);
  for (const auto& x : pts) ASSERT_TRUE(enclosed(parts, x.cast<double>()));
  // Without the fit of primitives the footprint makes it a larger sphere (or parts).
  SsvFitParams none;
  none.fit_primitives = false;
  SsvFitter generic(none);
  std::vector<model::Ssv> gp;
  generic.fit(pts, &floor, gp, 0.0, 0.004);
  EXPECT_GT(totalVolume(gp), 1.3 * totalVolume(parts));
}

TEST(SsvFit, UprightAndLyingCylindersAreCapsulesOnTheirFittedAxes) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  const Vector3d cam(0, 0, 1.25);
  SurfaceRegion floor;  // z = 0
  struct Case {
    Vector3d centre, axis;
    double radius, length;
  };
  // An upright drum (squat: the capsule's ends are shortened) and a bar lying across the view.
  const Case cases[] = {{Vector3d(2.0, -0.3, 0.15), Vector3d::UnitZ(), 0.18, 0.30},
                        {Vector3d(1.6, 0.0, 0.03), Vector3d::UnitY(), 0.03, 1.0}};
  for (const Case& k : cases) {
    Vector3d e1, e2;
    e1 = k.axis.unitOrthogonal();
    e2 = k.axis.cross(e1);
    const auto pts = seenFrom(cam, 4000, 0.002, rng, [&](Vector3d& x, Vector3d& n) {
      const double t = (u(rng) - 0.5) * k.length, a = 2 * M_PI * u(rng);
      // Side wall, or (a fifth of the samples) an end cap.
      if (u(rng) < 0.2) {
        const double s = k.radius * std::sqrt(u(rng));
        const double end = u(rng) < 0.5 ? -0.5 : 0.5;
        n = end * 2 * k.axis;
        x = k.centre + end * k.length * k.axis + s * (std::cos(a) * e1 + std::sin(a) * e2);
      } else {
        n = std::cos(a) * e1 + std::sin(a) * e2;
        x = k.centre + t * k.axis + k.radius * n;
      }
    });
    SsvFitter fit;
    std::vector<model::Ssv> parts;
    fit.fit(pts, &floor, parts, 0.0, 0.002);
    ASSERT_EQ(parts.size(), 1u) << k.radius;
    EXPECT_EQ(fit.stats().shape, FitShape::Cylinder) << k.radius;
    EXPECT_EQ(parts[0].type, model::SsvType::Line);
    // On the true axis.
    for (int e = 0; e < 2; ++e) {
      const Vector3d d = parts[0].p[static_cast<std::size_t>(e)] - k.centre;
      EXPECT_LT((d - d.dot(k.axis) * k.axis).norm(), 0.02) << k.radius;
    }
    const double ratio = totalVolume(parts) / (M_PI * k.radius * k.radius * k.length);
    EXPECT_LT(ratio, 2.0) << k.radius;
    for (const auto& x : pts) ASSERT_TRUE(enclosed(parts, x.cast<double>()));
  }
}

TEST(SsvFit, ABoxIsNotTakenForASphereOrACylinder) {
  std::mt19937_64 rng(10);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.rotate(Eigen::AngleAxisd(0.5, Vector3d::UnitZ()));
  T.translation() = Vector3d(2, 0, 0.15);
  const auto all = boxSurface(T, Vector3d(0.3, 0.3, 0.3), 6000, rng);
  std::vector<Vector3f> pts;  // the faces the camera sees
  const Vector3d cam(0, 0, 1.25);
  for (const auto& x : all) {
    const Vector3d l = T.inverse() * x.cast<double>(), c = T.inverse() * cam;
    bool facing = false;
    for (int k = 0; k < 3; ++k)
      if (std::fabs(std::fabs(l[k]) - 0.15) < 1e-5 && l[k] * c[k] > 0 && std::fabs(c[k]) > 0.15) facing = true;
    if (facing) pts.push_back(x);
  }
  ASSERT_GT(pts.size(), 1000u);
  SurfaceRegion floor;
  SsvFitter fit;
  std::vector<model::Ssv> parts;
  fit.fit(pts, &floor, parts, 0.0, 0.004);
  EXPECT_EQ(fit.stats().shape, FitShape::Parts);
  for (const auto& x : pts) ASSERT_TRUE(enclosed(parts, x.cast<double>()));
  // Its hidden foot is still enclosed: the footprint extends it down to the floor.
  EXPECT_TRUE(enclosed(parts, T * Vector3d(0, 0, -0.15)));
}

TEST(SsvFit, VolumeFormulasAndSkeletonDistanceAgreeWithModel) {
  EXPECT_NEAR(ssvVolume(model::Ssv::point(Vector3d::Zero(), 1.0)), 4.0 / 3.0 * M_PI, 1e-12);
  EXPECT_NEAR(ssvVolume(model::Ssv::line(Vector3d::Zero(), Vector3d(2, 0, 0), 1.0)), 2 * M_PI + 4.0 / 3.0 * M_PI, 1e-12);
  // Triangle: Monte Carlo estimate of the volume.
  const model::Ssv tri = model::Ssv::triangle(Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0), 0.2);
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(-0.2, 1.2);
  std::uniform_real_distribution<double> uz(-0.2, 0.2);
  int in = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i)
    if (skeletonDistance(tri, Vector3d(u(rng), u(rng), uz(rng))) <= tri.radius) ++in;
  const double mc = 1.4 * 1.4 * 0.4 * in / n;
  EXPECT_NEAR(ssvVolume(tri), mc, 0.02 * mc);
  // Inside tests agree with the model's contains().
  std::normal_distribution<double> g(0, 0.5);
  const model::Ssv parts[] = {model::Ssv::point(Vector3d(0.1, 0.2, 0.3), 0.3),
                              model::Ssv::line(Vector3d(0, 0, 0), Vector3d(0.5, 0.2, 0.1), 0.2), tri};
  for (const auto& s : parts)
    for (int i = 0; i < 2000; ++i) {
      const Vector3d x(g(rng), g(rng), g(rng));
      const double d = skeletonDistance(s, x) - s.radius;
      if (std::fabs(d) < 1e-6) continue;
      EXPECT_EQ(d < 0, model::contains(s, x)) << x.transpose();
    }
}

TEST(Lepp3Fit, CapsuleCanUnderApproximateOursDoesNot) {
  std::mt19937_64 rng(7);
  // A long box (a bar): lepp3 picks a capsule with ends at ±0.75 and radius × 0.9.
  const auto pts = boxSurface(Eigen::Isometry3d(Eigen::Translation3d(1, 0, 0.1)), Vector3d(1.0, 0.12, 0.12), 3000, rng);
  const model::Ssv l = lepp3Approximate(pts);
  EXPECT_EQ(l.type, model::SsvType::Line);
  int outside = 0;
  for (const auto& x : pts) outside += enclosed({l}, x.cast<double>()) ? 0 : 1;
  EXPECT_GT(outside, 0) << "the lepp3 capsule is expected to miss points of a bar";
  SsvFitter fit;
  std::vector<model::Ssv> ours;
  fit.fit(pts, nullptr, ours);
  for (const auto& x : pts) ASSERT_TRUE(enclosed(ours, x.cast<double>()));
}

}  // namespace
}  // namespace overstep::perception
