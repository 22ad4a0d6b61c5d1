// The geometry core: hulls, polygon areas and clipping, SSV point queries and volumes. The
// closest-point kernels are inline in the header.
#include "overstep/model/geometry.hpp"
#include "overstep/model/polygon.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace overstep::model {

std::vector<Vec2> convexHull2D(std::vector<Vec2> pts) {
  std::sort(pts.begin(), pts.end(), [](const Vec2& a, const Vec2& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  pts.erase(std::unique(pts.begin(), pts.end(), [](const Vec2& a, const Vec2& b) { return (a - b).norm() < 1e-12; }),
            pts.end());
  if (pts.size() < 3) return pts;
  std::vector<Vec2> h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {  // lower hull
    while (k >= 2 && cross2(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {  // upper hull
    while (k >= t && cross2(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  h.resize(k - 1);
  return h;
}

double polygonMargin(const std::vector<Vec2>& poly, const Vec2& p) {
  if (poly.size() < 3) return -std::numeric_limits<double>::infinity();
  double m = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0, n = poly.size(); i < n; ++i) {
    const Vec2 a = poly[i], b = poly[(i + 1) % n];
    const Vec2 e = b - a;
    const double len = e.norm();
    if (len < 1e-12) continue;
    const Vec2 q = p - a;
    m = std::min(m, (e.x() * q.y() - e.y() * q.x()) / len);
  }
  return m;
}

double polygonArea(const std::vector<Vec2>& poly) {
  if (poly.size() < 3) return 0.0;
  double a = 0;
  for (std::size_t i = 0, n = poly.size(); i < n; ++i) {
    const Vec2& p = poly[i];
    const Vec2& q = poly[(i + 1) % n];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

void clipConvex(const std::vector<Vec2>& subject, const std::vector<Vec2>& clip, std::vector<Vec2>& out,
                std::vector<Vec2>& tmp) {
  out = subject;
  for (std::size_t i = 0, n = clip.size(); i < n && !out.empty(); ++i) {
    const Vec2& e0 = clip[i];
    const Vec2& e1 = clip[(i + 1) % n];
    tmp.clear();
    for (std::size_t j = 0, m = out.size(); j < m; ++j) {
      const Vec2& p = out[j];
      const Vec2& q = out[(j + 1) % m];
      const double sp = cross2(e0, e1, p), sq = cross2(e0, e1, q);
      if (sp >= 0.0) tmp.push_back(p);
      if ((sp >= 0.0) != (sq >= 0.0)) tmp.push_back(p + (q - p) * (sp / (sp - sq)));
    }
    out.swap(tmp);
  }
}

double convexIntersectionArea(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  std::vector<Vec2> out, tmp;
  clipConvex(a, b, out, tmp);
  return std::fabs(polygonArea(out));
}

double skeletonDistance(const Ssv& s, const Vec3& x) {
  Vec3 q;
  switch (s.type) {
    case SsvType::Point: return (x - s.p[0]).norm();
    case SsvType::Line: return std::sqrt(closestPointSegment(x, s.p[0], s.p[1], q));
    case SsvType::Triangle: return std::sqrt(closestPointTriangle(x, s.p[0], s.p[1], s.p[2], q));
  }
  return 0.0;
}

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
