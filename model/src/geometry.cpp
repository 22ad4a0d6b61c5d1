// The geometry core: closest points, 2D hulls and SSV point queries, written once for the
// robot model, the simulated world's ground truth and perception.
#include "overstep/model/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace overstep::model {

namespace {
double cross2(const Vec2& o, const Vec2& a, const Vec2& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}
}  // namespace

/// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closestOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = va + vb + vc;
  if (std::abs(denom) < 1e-300) {
    // Degenerate triangle: closest point on its longest edge.
    auto seg = [&](const Vec3& u, const Vec3& v) {
      const Vec3 d = v - u;
      const double l2 = d.squaredNorm();
      const double s = l2 > 0 ? std::clamp((p - u).dot(d) / l2, 0.0, 1.0) : 0.0;
      return Vec3(u + s * d);
    };
    Vec3 best = seg(a, b);
    for (const Vec3& q : {seg(b, c), seg(a, c)})
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    return best;
  }
  const double v = vb / denom, w = vc / denom;
  return a + ab * v + ac * w;
}

Vec3 closestOnSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double l2 = d.squaredNorm();
  const double s = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return a + s * d;
}

std::vector<Vec2> convexHull2D(std::vector<Vec2> pts) {
  std::sort(pts.begin(), pts.end(), [](const Vec2& a, const Vec2& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  pts.erase(std::unique(pts.begin(), pts.end(), [](const Vec2& a, const Vec2& b) { return (a - b).norm() < 1e-12; }),
            pts.end());
  if (pts.size() < 3) return pts;
  std::vector<Vec2> h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross2(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  h.resize(k - 1);
  return h;
}

double polygonArea(const std::vector<Vec2>& poly) {
  double a = 0;
  for (std::size_t i = 0, n = poly.size(); i < n; ++i) {
    const auto& p = poly[i];
    const auto& q = poly[(i + 1) % n];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

double convexIntersectionArea(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  // Sutherland–Hodgman: clip a by every edge of b.
  std::vector<Vec2> out = a, in;
  for (std::size_t i = 0, n = b.size(); i < n && !out.empty(); ++i) {
    const Vec2& e0 = b[i];
    const Vec2& e1 = b[(i + 1) % n];
    in.swap(out);
    out.clear();
    for (std::size_t j = 0, m = in.size(); j < m; ++j) {
      const Vec2& p = in[j];
      const Vec2& q = in[(j + 1) % m];
      const double sp = cross2(e0, e1, p), sq = cross2(e0, e1, q);
      if (sp >= 0) out.push_back(p);
      if ((sp >= 0) != (sq >= 0)) out.push_back(p + (q - p) * (sp / (sp - sq)));
    }
  }
  return out.size() >= 3 ? std::fabs(polygonArea(out)) : 0.0;
}

double skeletonDistance(const Ssv& s, const Vec3& x) {
  switch (s.type) {
    case SsvType::Point: return (x - s.p[0]).norm();
    case SsvType::Line: return (x - closestOnSegment(x, s.p[0], s.p[1])).norm();
    case SsvType::Triangle: return (x - closestOnTriangle(x, s.p[0], s.p[1], s.p[2])).norm();
  }
  return 0.0;
}

double ssvSignedDistance(const Ssv& s, const Vec3& x) { return skeletonDistance(s, x) - s.radius; }

bool enclosed(const std::vector<Ssv>& parts, const Vec3& x, double tol) {
  for (const auto& s : parts)
    if (skeletonDistance(s, x) <= s.radius + tol) return true;
  return false;
}

double ssvVolume(const Ssv& s) {
  constexpr double kPi = 3.14159265358979323846;
  const double sphere = 4.0 / 3.0 * kPi * s.radius * s.radius * s.radius;
  switch (s.type) {
    case SsvType::Point: return sphere;
    case SsvType::Line: return kPi * s.radius * s.radius * (s.p[1] - s.p[0]).norm() + sphere;
    case SsvType::Triangle: {
      const double area = 0.5 * (s.p[1] - s.p[0]).cross(s.p[2] - s.p[0]).norm();
      const double per = (s.p[1] - s.p[0]).norm() + (s.p[2] - s.p[1]).norm() + (s.p[0] - s.p[2]).norm();
      return 2.0 * area * s.radius + kPi * per * s.radius * s.radius / 2.0 + sphere;
    }
  }
  return 0.0;
}

double ssvUnionVolume(const std::vector<Ssv>& ssvs, int n) {
  if (ssvs.empty() || n < 1) return 0.0;
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Ssv& s : ssvs)
    for (int i = 0; i < s.pointCount(); ++i) {
      lo = lo.cwiseMin(s.p[i] - Vec3::Constant(s.radius));
      hi = hi.cwiseMax(s.p[i] + Vec3::Constant(s.radius));
    }
  const Vec3 step = (hi - lo) / n;
  std::size_t inside = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Vec3 x = lo + Vec3((i + 0.5) * step.x(), (j + 0.5) * step.y(), (k + 0.5) * step.z());
        for (const Ssv& s : ssvs)
          if (ssvSignedDistance(s, x) <= 0) { ++inside; break; }
      }
  return static_cast<double>(inside) * step.prod();
}

}  // namespace overstep::model
