#include "overstep/perception/ssv_fit.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <unordered_set>

namespace overstep::perception {

namespace {
using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kPi = M_PI;
double sphereVol(double r) { return 4.0 / 3.0 * kPi * r * r * r; }
double capsuleVol(double len, double r) { return kPi * r * r * len + sphereVol(r); }
// A rectangle 2a × 2b swept by r, as the two triangle SSVs it is published as: the sum of their
// volumes (model::ssvVolume of each), which is what the accuracy report measures.
double rectVol(double a, double b, double r) {
  const double d = std::sqrt(a * a + b * b);
  return 8.0 * a * b * r + 2.0 * kPi * (a + b + d) * r * r + 2.0 * sphereVol(r);
}

enum class Kind { Sphere, Capsule, Rect };

// One candidate in the local frame of a piece (coordinates relative to its box centre).
struct Shape {
  Kind kind = Kind::Sphere;
  int axis = 0;          // capsule: segment axis; rect: normal axis
  double s0 = 0, s1 = 0; // capsule: segment [s0, s1] along axis; rect: half-sizes a, b in-plane
};

// Squared distance of a local point to the shape's skeleton.
inline double skel2(const Shape& s, const Vector3d& x) {
  switch (s.kind) {
    case Kind::Sphere: return x.squaredNorm();
    case Kind::Capsule: {
      const int i = (s.axis + 1) % 3, j = (s.axis + 2) % 3;
      const double t = x[s.axis];
      const double dx = t < s.s0 ? s.s0 - t : (t > s.s1 ? t - s.s1 : 0.0);
      return dx * dx + x[i] * x[i] + x[j] * x[j];
    }
    case Kind::Rect: {
      const int i = (s.axis + 1) % 3, j = (s.axis + 2) % 3;
      const double dx = std::max(0.0, std::fabs(x[i]) - s.s0), dy = std::max(0.0, std::fabs(x[j]) - s.s1);
      return dx * dx + dy * dy + x[s.axis] * x[s.axis];
    }
  }
  return 0.0;
}

double shapeVolume(const Shape& s, double r) {
  switch (s.kind) {
    case Kind::Sphere: return sphereVol(r);
    case Kind::Capsule: return capsuleVol(s.s1 - s.s0, r);
    case Kind::Rect: return rectVol(s.s0, s.s1, r);
  }
  return 0.0;
}

struct PieceFit {
  double volume = 0;      // of the chosen shape with its exact radius (or the ranked estimate)
  double box_volume = 0;
  Vector3d mid = Vector3d::Zero();  // box centre (local frame of the decomposition)
  Vector3d h = Vector3d::Zero();    // box half-extents
  double fill = 1;        // occupied fraction of the box's two largest extents
  Shape shape;
  double radius = 0;
};

// Box, fill and the best shape of `pts` (local frame); with `exact` the radius uses every point,
// otherwise only the ranking sample (a cheap estimate for choosing a split).
PieceFit fitOne(const std::vector<Vector3d>& pts, const SsvFitParams& p, double margin, bool exact) {
  PieceFit f;
  const std::size_t n = pts.size();
  Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
  std::size_t arg_lo[3] = {0, 0, 0}, arg_hi[3] = {0, 0, 0};
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      if (pts[i][k] < lo[k]) { lo[k] = pts[i][k]; arg_lo[k] = i; }
      if (pts[i][k] > hi[k]) { hi[k] = pts[i][k]; arg_hi[k] = i; }
    }
  f.mid = 0.5 * (lo + hi);
  const Vector3d h = 0.5 * (hi - lo);
  f.h = h;
  f.box_volume = std::max(2 * h.x(), 0.005) * std::max(2 * h.y(), 0.005) * std::max(2 * h.z(), 0.005);
  // Ranking sample, in box-centred coordinates.
  const std::size_t step = std::max<std::size_t>(1, n / static_cast<std::size_t>(std::max(1, p.rank_points)));
  std::vector<Vector3d> q;
  q.reserve(n / step + 8);
  for (std::size_t i = 0; i < n; i += step) q.push_back(pts[i] - f.mid);
  // The extremes along each axis always belong to the sample (they set the radii).
  for (int k = 0; k < 3; ++k) {
    q.push_back(pts[arg_lo[k]] - f.mid);
    q.push_back(pts[arg_hi[k]] - f.mid);
  }
  {  // Fill of the plane of the two largest extents (concavity, e.g. an L).
    int k0 = 0;
    for (int k = 1; k < 3; ++k)
      if (h[k] < h[k0]) k0 = k;
    const int i = (k0 + 1) % 3, j = (k0 + 2) % 3;
    const double cell = std::max(0.03, std::max(h[i], h[j]) / 16.0);
    const int nx = std::max(1, static_cast<int>(std::ceil(2 * h[i] / cell)));
    const int ny = std::max(1, static_cast<int>(std::ceil(2 * h[j] / cell)));
    std::vector<char> occ(static_cast<std::size_t>(nx * ny), 0);
    for (const auto& x : q) {
      const int ix = std::clamp(static_cast<int>((x[i] + h[i]) / cell), 0, nx - 1);
      const int iy = std::clamp(static_cast<int>((x[j] + h[j]) / cell), 0, ny - 1);
      occ[static_cast<std::size_t>(iy * nx + ix)] = 1;
    }
    f.fill = static_cast<double>(std::count(occ.begin(), occ.end(), 1)) / static_cast<double>(nx * ny);
  }
  auto radiusOn = [&](const Shape& s, const std::vector<Vector3d>& set, const Vector3d& shift) {
    double r2 = 0;
    for (const auto& x : set) r2 = std::max(r2, skel2(s, x - shift));
    return std::sqrt(r2) + margin;
  };
  const Vector3d none = Vector3d::Zero();
  Shape best;
  double best_v = shapeVolume(best, radiusOn(best, q, none));
  auto consider = [&](const Shape& s) {
    const double v = shapeVolume(s, radiusOn(s, q, none));
    if (v < best_v) {
      best_v = v;
      best = s;
    }
  };
  constexpr double kCapsuleShrink[] = {0.0, 0.5, 1.0};
  constexpr double kRectShrink[] = {0.0, 0.5, 1.0, 1.5};
  for (int k = 0; k < 3; ++k) {
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    // Capsules along axis k, each end shortened on its own (a dome on a skirt, a rounded end).
    const double rc = std::sqrt(h[i] * h[i] + h[j] * h[j]);
    for (double t0 : kCapsuleShrink)
      for (double t1 : kCapsuleShrink) {
        Shape s{Kind::Capsule, k, -h[k] + t0 * rc, h[k] - t1 * rc};
        if (s.s1 - s.s0 <= 1e-4) continue;
        consider(s);
      }
    // Rectangles normal to axis k.
    const double hk = std::max(h[k], 0.005);
    for (double t : kRectShrink) {
      Shape s{Kind::Rect, k, h[i] - t * hk, h[j] - t * hk};
      if (s.s0 <= 0 || s.s1 <= 0) continue;
      consider(s);
    }
  }
  f.shape = best;
  if (exact) {
    double r2 = 0;
    for (const auto& x : pts) r2 = std::max(r2, skel2(best, x - f.mid));
    f.radius = std::sqrt(r2) + margin;
    f.volume = shapeVolume(best, f.radius);
  } else {
    f.volume = best_v;
    f.radius = 0;
  }
  return f;
}

void emit(const PieceFit& f, const Matrix3d& R, std::vector<model::Ssv>& out) {
  const Shape& s = f.shape;
  const Vector3d c = R * f.mid;
  switch (s.kind) {
    case Kind::Sphere: out.push_back(model::Ssv::point(c, f.radius)); break;
    case Kind::Capsule: {
      const Vector3d e = R.col(s.axis);
      out.push_back(model::Ssv::line(c + s.s0 * e, c + s.s1 * e, f.radius));
      break;
    }
    case Kind::Rect: {
      const Vector3d e0 = R.col((s.axis + 1) % 3), e1 = R.col((s.axis + 2) % 3);
      const double a = s.s0, b = s.s1;
      const Vector3d p00 = c - a * e0 - b * e1, p10 = c + a * e0 - b * e1;
      const Vector3d p11 = c + a * e0 + b * e1, p01 = c - a * e0 + b * e1;
      for (const auto& t : model::rectangleSsvs(p00, p10, p11, p01, f.radius)) out.push_back(t);
      break;
    }
  }
}

// Principal axes (columns: major, middle, minor; right-handed).
Matrix3d principalFrame(const std::vector<Vector3d>& pts, int max_points) {
  const std::size_t n = pts.size();
  const std::size_t step = std::max<std::size_t>(1, n / static_cast<std::size_t>(std::max(1, max_points)));
  Vector3d mean = Vector3d::Zero();
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; i += step, ++m) mean += pts[i];
  mean /= static_cast<double>(m);
  Matrix3d cov = Matrix3d::Zero();
  for (std::size_t i = 0; i < n; i += step) {
    const Vector3d d = pts[i] - mean;
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Matrix3d> es(cov);
  Matrix3d R;
  R.col(0) = es.eigenvectors().col(2);
  R.col(1) = es.eigenvectors().col(1);
  R.col(2) = R.col(0).cross(R.col(1));
  return R;
}

// Gravity frame: third axis `up`, the first two those of the minimum-area rectangle of the
// points projected along it (rotating calipers over the 2D hull).
Matrix3d gravityFrame(const std::vector<Vector3d>& pts, const Vector3d& up_in, int max_points) {
  const Vector3d up = up_in.normalized();
  const Vector3d ref = std::fabs(up.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  const Vector3d u = (ref - ref.dot(up) * up).normalized(), v = up.cross(u);
  const std::size_t n = pts.size();
  const std::size_t step = std::max<std::size_t>(1, n / static_cast<std::size_t>(std::max(1, max_points)));
  std::vector<Eigen::Vector2d> xy;
  xy.reserve(n / step + 1);
  for (std::size_t i = 0; i < n; i += step) xy.emplace_back(pts[i].dot(u), pts[i].dot(v));
  const std::vector<Eigen::Vector2d> hull = model::convexHull2D(std::move(xy));
  double best_area = 1e300, best_angle = 0;
  for (std::size_t e = 0; e < hull.size(); ++e) {
    const Eigen::Vector2d d = hull[(e + 1) % hull.size()] - hull[e];
    if (d.norm() < 1e-9) continue;
    const Eigen::Vector2d a = d.normalized(), b(-a.y(), a.x());
    double lo_a = 1e300, hi_a = -1e300, lo_b = 1e300, hi_b = -1e300;
    for (const auto& q : hull) {
      lo_a = std::min(lo_a, q.dot(a));
      hi_a = std::max(hi_a, q.dot(a));
      lo_b = std::min(lo_b, q.dot(b));
      hi_b = std::max(hi_b, q.dot(b));
    }
    const double area = (hi_a - lo_a) * (hi_b - lo_b);
    if (area < best_area) {
      best_area = area;
      best_angle = std::atan2(a.y(), a.x());
    }
  }
  Matrix3d R;
  R.col(0) = std::cos(best_angle) * u + std::sin(best_angle) * v;
  R.col(2) = up;
  R.col(1) = R.col(2).cross(R.col(0));
  return R;
}

double boxVolumeIn(const std::vector<Vector3d>& pts, const Matrix3d& R) {
  Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
  for (const auto& x : pts) {
    const Vector3d q = R.transpose() * x;
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  const Vector3d e = (hi - lo).cwiseMax(Vector3d::Constant(0.005));
  return e.prod();
}
}  // namespace

SsvFitter::SsvFitter(SsvFitParams p) : p_(p) {}

double SsvFitter::fitRecursive(const std::vector<Vector3d>& pts, const Matrix3d& R, int depth, double margin,
                               std::vector<model::Ssv>& out) const {
  const PieceFit f = fitOne(pts, p_, margin, true);
  const bool loose = f.volume > p_.split_ratio * f.box_volume || f.fill < p_.split_fill;
  if (depth < p_.max_depth && loose && pts.size() >= 8) {
    // The axis across which the two halves' best single SSVs (ranked estimate) are smallest.
    // Trials on a sample of the piece (their estimates rank the axes, nothing else).
    int best_axis = -1;
    double best_v = p_.split_gain * f.volume;
    std::vector<Vector3d> sample, left, right;
    const std::size_t step = std::max<std::size_t>(1, pts.size() / static_cast<std::size_t>(4 * std::max(1, p_.rank_points)));
    for (std::size_t i = 0; i < pts.size(); i += step) sample.push_back(pts[i]);
    for (int k = 0; k < 3; ++k) {
      if (2 * f.h[k] <= p_.min_split_extent) continue;
      left.clear();
      right.clear();
      for (const auto& x : sample) (x[k] < f.mid[k] ? left : right).push_back(x);
      if (left.size() < 4 || right.size() < 4) continue;
      const double v = fitOne(left, p_, margin, false).volume + fitOne(right, p_, margin, false).volume;
      if (v < best_v) {
        best_v = v;
        best_axis = k;
      }
    }
    if (best_axis >= 0) {
      left.clear();
      right.clear();
      for (const auto& x : pts) (x[best_axis] < f.mid[best_axis] ? left : right).push_back(x);
      std::vector<model::Ssv> parts;
      const double v = fitRecursive(left, R, depth + 1, margin, parts) + fitRecursive(right, R, depth + 1, margin, parts);
      if (v < p_.split_gain * f.volume) {
        out.insert(out.end(), parts.begin(), parts.end());
        return v;
      }
    }
  }
  emit(f, R, out);
  return f.volume;
}

void SsvFitter::fit(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support,
                    std::vector<model::Ssv>& out, double noise_margin) {
  stats_ = {};
  if (pts.empty()) return;
  work_.clear();
  work_.reserve(pts.size() * 2);
  double lowest = 1e300;
  for (const auto& x : pts) {
    work_.push_back(x.cast<double>());
    if (support) lowest = std::min(lowest, support->signedDistance(work_.back()));
  }
  stats_.points = pts.size();
  if (support && p_.extend_to_support && lowest <= p_.support_gap) {
    // Footprint: projections onto the support, thinned on a grid (they only extend the volume).
    std::unordered_set<std::int64_t> seen;
    const double cell = std::max(1e-3, p_.footprint_cell);
    for (const auto& x : pts) {
      const Vector3d xd = x.cast<double>();
      const Vector3d proj = xd - support->signedDistance(xd) * support->normal;
      const std::int64_t kx = static_cast<std::int64_t>(std::floor(proj.x() / cell));
      const std::int64_t ky = static_cast<std::int64_t>(std::floor(proj.y() / cell));
      if (!seen.insert((kx << 32) ^ (ky & 0xffffffff)).second) continue;
      work_.push_back(proj);
      ++stats_.footprint;
    }
  }
  // The decomposition's frame: principal axes or the gravity frame, whichever box is smaller.
  const Matrix3d Rp = principalFrame(work_, p_.max_pca_points);
  const Vector3d up = support ? Vector3d(support->normal) : Vector3d::UnitZ();
  const Matrix3d Rg = gravityFrame(work_, up, p_.max_pca_points);
  const Matrix3d R = boxVolumeIn(work_, Rg) <= boxVolumeIn(work_, Rp) ? Rg : Rp;
  std::vector<Vector3d> local;
  local.reserve(work_.size());
  for (const auto& x : work_) local.push_back(R.transpose() * x);
  const std::size_t first = out.size();
  stats_.volume = fitRecursive(local, R, 0, p_.margin + std::max(0.0, noise_margin), out);
  // Verification: every observed point inside the union; grow the nearest part if not. The part
  // that held the previous point is tried first (neighbouring points, the same part).
  std::size_t last = first;
  for (const auto& x : pts) {
    const Vector3d xd = x.cast<double>();
    if (skeletonDistance(out[last], xd) <= out[last].radius) continue;
    double worst = 1e300;
    std::size_t arg = first;
    bool inside = false;
    for (std::size_t k = first; k < out.size(); ++k) {
      const double e = skeletonDistance(out[k], xd) - out[k].radius;
      if (e <= 0) { inside = true; last = k; break; }
      if (e < worst) { worst = e; arg = k; }
    }
    if (!inside) {
      out[arg].radius += worst + 1e-6;
      last = arg;
      ++stats_.grown;
    }
  }
}

}  // namespace overstep::perception
