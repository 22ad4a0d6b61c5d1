#include "overstep/perception/ssv_fit.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <unordered_set>

namespace overstep::perception {

namespace {
using Eigen::Vector3d;

constexpr double kPi = M_PI;
double sphereVol(double r) { return 4.0 / 3.0 * kPi * r * r * r; }
double capsuleVol(double len, double r) { return kPi * r * r * len + sphereVol(r); }
double rectVol(double a, double b, double r) {  // rectangle 2a × 2b swept by r
  return 2.0 * (4.0 * a * b) * r + kPi * (4.0 * (a + b)) * r * r / 2.0 + sphereVol(r);
}
}  // namespace

SsvFitter::SsvFitter(SsvFitParams p) : p_(p) {}

namespace {
struct PieceFit {
  double volume = 0;
  double box_volume = 0;
  Vector3d centre = Vector3d::Zero();  // of the oriented box
  Vector3d major = Vector3d::UnitX();
  double half_major = 0;
  double fill = 1;  // occupied fraction of the oriented box's major-plane rectangle
};

PieceFit fitOne(const std::vector<Vector3d>& pts, const SsvFitParams& p, std::vector<model::Ssv>& out) {
  PieceFit f;
  const std::size_t n = pts.size();
  const std::size_t step = std::max<std::size_t>(1, n / static_cast<std::size_t>(std::max(1, p.max_pca_points)));
  Vector3d mean = Vector3d::Zero();
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; i += step, ++m) mean += pts[i];
  mean /= static_cast<double>(m);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; i += step) {
    const Vector3d d = pts[i] - mean;
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Matrix3d R;
  R.col(0) = es.eigenvectors().col(2);
  R.col(1) = es.eigenvectors().col(1);
  R.col(2) = R.col(0).cross(R.col(1));
  // Local coordinates and the oriented box.
  Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
  std::vector<Vector3d> q(n);
  for (std::size_t i = 0; i < n; ++i) {
    q[i] = R.transpose() * (pts[i] - mean);
    lo = lo.cwiseMin(q[i]);
    hi = hi.cwiseMax(q[i]);
  }
  const Vector3d mid = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
  for (auto& x : q) x -= mid;
  f.box_volume = std::max(2 * h.x(), 0.005) * std::max(2 * h.y(), 0.005) * std::max(2 * h.z(), 0.005);
  f.centre = mean + R * mid;
  f.major = R.col(0);
  f.half_major = h.x();
  {  // How much of the major-plane rectangle the points occupy (concavity, e.g. an L).
    const double cell = std::max(0.03, std::max(h.x(), h.y()) / 16.0);
    const int nx = std::max(1, static_cast<int>(std::ceil(2 * h.x() / cell)));
    const int ny = std::max(1, static_cast<int>(std::ceil(2 * h.y() / cell)));
    std::vector<char> occ(static_cast<std::size_t>(nx * ny), 0);
    for (const auto& x : q) {
      const int ix = std::clamp(static_cast<int>((x.x() + h.x()) / cell), 0, nx - 1);
      const int iy = std::clamp(static_cast<int>((x.y() + h.y()) / cell), 0, ny - 1);
      occ[static_cast<std::size_t>(iy * nx + ix)] = 1;
    }
    f.fill = static_cast<double>(std::count(occ.begin(), occ.end(), 1)) / static_cast<double>(nx * ny);
  }

  enum Kind { Sphere, Capsule, Rect };
  Kind best_kind = Sphere;
  double best_v = 1e300, best_r = 0, best_a = 0, best_b = 0;
  {  // sphere about the box centre
    double r2 = 0;
    for (const auto& x : q) r2 = std::max(r2, x.squaredNorm());
    const double r = std::sqrt(r2) + p.margin;
    best_v = sphereVol(r);
    best_r = r;
  }
  const double rc = std::sqrt(h.y() * h.y() + h.z() * h.z());
  for (double t : {0.0, 0.3, 0.6, 1.0}) {  // capsules along the major axis
    const double a = std::max(0.0, h.x() - t * rc);
    if (a <= 0) continue;
    double r2 = 0;
    for (const auto& x : q) {
      const double dx = std::max(0.0, std::fabs(x.x()) - a);
      r2 = std::max(r2, dx * dx + x.y() * x.y() + x.z() * x.z());
    }
    const double r = std::sqrt(r2) + p.margin;
    const double v = capsuleVol(2 * a, r);
    if (v < best_v) { best_v = v; best_kind = Capsule; best_r = r; best_a = a; }
  }
  const double hz = std::max(h.z(), 0.005);
  for (double t : {0.0, 0.35, 0.7, 1.0, 1.5}) {  // rectangles in the two major axes
    const double a = std::max(0.0, h.x() - t * hz), b = std::max(0.0, h.y() - t * hz);
    if (a <= 0 || b <= 0) continue;
    double r2 = 0;
    for (const auto& x : q) {
      const double dx = std::max(0.0, std::fabs(x.x()) - a), dy = std::max(0.0, std::fabs(x.y()) - b);
      r2 = std::max(r2, dx * dx + dy * dy + x.z() * x.z());
    }
    const double r = std::sqrt(r2) + p.margin;
    const double v = rectVol(a, b, r);
    if (v < best_v) { best_v = v; best_kind = Rect; best_r = r; best_a = a; best_b = b; }
  }
  const Vector3d c = f.centre, e0 = R.col(0), e1 = R.col(1);
  switch (best_kind) {
    case Sphere: out.push_back(model::Ssv::point(c, best_r)); break;
    case Capsule: out.push_back(model::Ssv::line(c - best_a * e0, c + best_a * e0, best_r)); break;
    case Rect: {
      const Vector3d p00 = c - best_a * e0 - best_b * e1, p10 = c + best_a * e0 - best_b * e1;
      const Vector3d p11 = c + best_a * e0 + best_b * e1, p01 = c - best_a * e0 + best_b * e1;
      for (const auto& s : model::rectangleSsvs(p00, p10, p11, p01, best_r)) out.push_back(s);
      break;
    }
  }
  f.volume = best_v;
  return f;
}
}  // namespace

double SsvFitter::fitPiece(const std::vector<Vector3d>& pts, std::vector<model::Ssv>& out) const {
  return fitOne(pts, p_, out).volume;
}

double SsvFitter::fitRecursive(std::vector<Vector3d>& pts, int depth, std::vector<model::Ssv>& out) const {
  std::vector<model::Ssv> whole;
  const PieceFit f = fitOne(pts, p_, whole);
  const bool loose = f.volume > p_.split_ratio * f.box_volume || f.fill < p_.split_fill;
  if (depth < p_.max_depth && 2 * f.half_major > p_.min_split_extent && loose) {
    std::vector<Vector3d> left, right;
    left.reserve(pts.size());
    right.reserve(pts.size());
    for (const auto& x : pts) ((x - f.centre).dot(f.major) < 0 ? left : right).push_back(x);
    if (left.size() >= 4 && right.size() >= 4) {
      std::vector<model::Ssv> parts;
      const double v = fitRecursive(left, depth + 1, parts) + fitRecursive(right, depth + 1, parts);
      if (v < p_.split_gain * f.volume) {
        out.insert(out.end(), parts.begin(), parts.end());
        return v;
      }
    }
  }
  out.insert(out.end(), whole.begin(), whole.end());
  return f.volume;
}

void SsvFitter::fit(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support,
                    std::vector<model::Ssv>& out) {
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
  const std::size_t first = out.size();
  stats_.volume = fitRecursive(work_, 0, out);
  // Verification: every observed point inside the union; grow the nearest part if not.
  for (const auto& x : pts) {
    const Vector3d xd = x.cast<double>();
    double worst = 1e300;
    std::size_t arg = first;
    bool inside = false;
    for (std::size_t k = first; k < out.size(); ++k) {
      const double e = skeletonDistance(out[k], xd) - out[k].radius;
      if (e <= 0) { inside = true; break; }
      if (e < worst) { worst = e; arg = k; }
    }
    if (!inside) {
      out[arg].radius += worst + 1e-6;
      ++stats_.grown;
    }
  }
}

}  // namespace overstep::perception
