#include "overstep/perception/ssv_fit.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <tuple>
#include <unordered_set>
#include <utility>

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

// ---- Curved primitives ---------------------------------------------------------------------------

// Least-squares sphere through every step-th point of pts[0, n): the algebraic fit
// |x|² = 2 c·x + k, on points centred on their mean (conditioning). False when degenerate.
bool sphereLsq(const std::vector<Vector3d>& pts, std::size_t n, std::size_t step, Vector3d& c, double& r) {
  Vector3d mean = Vector3d::Zero();
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; i += step, ++m) mean += pts[i];
  if (m < 10) return false;
  mean /= static_cast<double>(m);
  Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
  Eigen::Vector4d b = Eigen::Vector4d::Zero();
  for (std::size_t i = 0; i < n; i += step) {
    const Vector3d d = pts[i] - mean;
    const Eigen::Vector4d row(2 * d.x(), 2 * d.y(), 2 * d.z(), 1.0);
    A.noalias() += row * row.transpose();
    b.noalias() += row * d.squaredNorm();
  }
  const Eigen::Vector4d s = A.ldlt().solve(b);
  if (!s.allFinite()) return false;
  const double r2 = s[3] + s.head<3>().squaredNorm();
  if (!(r2 > 0)) return false;
  c = mean + s.head<3>();
  r = std::sqrt(r2);
  return true;
}

// The same in the plane: |q|² = 2 c·q + k.
bool circleLsq(const std::vector<Eigen::Vector2d>& q, Eigen::Vector2d& c, double& r) {
  if (q.size() < 10) return false;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& x : q) mean += x;
  mean /= static_cast<double>(q.size());
  Matrix3d A = Matrix3d::Zero();
  Vector3d b = Vector3d::Zero();
  for (const auto& x : q) {
    const Eigen::Vector2d d = x - mean;
    const Vector3d row(2 * d.x(), 2 * d.y(), 1.0);
    A.noalias() += row * row.transpose();
    b.noalias() += row * d.squaredNorm();
  }
  const Vector3d s = A.ldlt().solve(b);
  if (!s.allFinite()) return false;
  const double r2 = s[2] + s.head<2>().squaredNorm();
  if (!(r2 > 0)) return false;
  c = mean + s.head<2>();
  r = std::sqrt(r2);
  return true;
}

// The least-volume capsule on the line through o along the unit vector a enclosing pts[0, n):
// its segment spans the points' extent along a, each end shortened on its own (by 0..1 × their
// largest distance from the line) where that saves volume (a squat cylinder: a shorter, fatter
// capsule). The ends are ranked on the points binned along a (per bin the largest distance from
// the line at the bin's outermost position: an upper bound); the chosen radius uses every point.
struct AxisCapsule {
  double s0 = 0, s1 = 0, radius = 0, volume = 1e300;
};
AxisCapsule capsuleOnAxis(const std::vector<Vector3d>& pts, std::size_t n, const Vector3d& o, const Vector3d& a,
                          double margin) {
  AxisCapsule best;
  if (n == 0) return best;
  double tlo = 1e300, thi = -1e300, rmax = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vector3d d = pts[i] - o;
    const double t = d.dot(a);
    tlo = std::min(tlo, t);
    thi = std::max(thi, t);
    rmax = std::max(rmax, (d - t * a).squaredNorm());
  }
  rmax = std::sqrt(rmax);
  constexpr int kBins = 48;
  std::array<double, kBins> brho, btlo, bthi;
  brho.fill(-1.0);
  btlo.fill(1e300);
  bthi.fill(-1e300);
  const double span = std::max(thi - tlo, 1e-9);
  for (std::size_t i = 0; i < n; ++i) {
    const Vector3d d = pts[i] - o;
    const double t = d.dot(a);
    const int k = std::clamp(static_cast<int>((t - tlo) / span * kBins), 0, kBins - 1);
    brho[k] = std::max(brho[k], (d - t * a).norm());
    btlo[k] = std::min(btlo[k], t);
    bthi[k] = std::max(bthi[k], t);
  }
  constexpr double kShrink[] = {0.0, 0.25, 0.5, 0.75, 1.0};
  for (double a0 : kShrink)
    for (double a1 : kShrink) {
      const double s0 = tlo + a0 * rmax, s1 = thi - a1 * rmax;
      if (s1 - s0 < 1e-3) continue;
      double r2 = 0;
      for (int k = 0; k < kBins; ++k) {
        if (brho[k] < 0) continue;
        const double dt = std::max({0.0, s0 - btlo[k], bthi[k] - s1});
        r2 = std::max(r2, brho[k] * brho[k] + dt * dt);
      }
      const double v = capsuleVol(s1 - s0, std::sqrt(r2) + margin);
      if (v < best.volume) {
        best.volume = v;
        best.s0 = s0;
        best.s1 = s1;
      }
    }
  if (best.volume >= 1e300) return best;
  double r2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vector3d d = pts[i] - o;
    const double t = d.dot(a);
    const double dt = t < best.s0 ? best.s0 - t : (t > best.s1 ? t - best.s1 : 0.0);
    r2 = std::max(r2, (d - t * a).squaredNorm() + dt * dt);
  }
  best.radius = std::sqrt(r2) + margin;
  best.volume = capsuleVol(best.s1 - best.s0, best.radius);
  return best;
}

// Two unit vectors completing a to an orthonormal basis.
void basisAround(const Vector3d& a, Vector3d& u, Vector3d& v) {
  const Vector3d ref = std::fabs(a.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  u = (ref - ref.dot(a) * a).normalized();
  v = a.cross(u);
}
}  // namespace

SsvFitter::SsvFitter(SsvFitParams p) : p_(p) {}

void SsvFitter::footprint(std::vector<Eigen::Vector3f>& out) const {
  out.clear();
  for (std::size_t i = stats_.points; i < work_.size(); ++i) out.push_back(work_[i].cast<float>());
}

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

const char* toString(FitShape s) {
  switch (s) {
    case FitShape::Parts: return "parts";
    case FitShape::Sphere: return "sphere";
    case FitShape::Cylinder: return "cylinder";
  }
  return "?";
}

bool SsvFitter::fitPrimitive(std::size_t n_obs, const SurfaceRegion* support, bool has_footprint, double margin,
                             double sigma, model::Ssv& best, double& best_volume, FitShape& shape,
                             bool& with_footprint) const {
  const std::size_t n_all = work_.size();
  const std::size_t step = std::max<std::size_t>(1, n_obs / static_cast<std::size_t>(std::max(1, p_.max_pca_points)));
  const double reach = p_.primitive_reach + 3 * sigma;
  auto tolerance = [&](double r) { return p_.primitive_rms + p_.primitive_rms_sigmas * sigma + p_.primitive_rms_rel * r; };
  Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
  for (std::size_t i = 0; i < n_obs; ++i) {
    lo = lo.cwiseMin(work_[i]);
    hi = hi.cwiseMax(work_[i]);
  }
  const double extent = (hi - lo).maxCoeff();
  bool found = false;
  best_volume = 1e300;
  // A sphere: one point-swept sphere about the fitted centre.
  {
    Vector3d c;
    double r = 0;
    if (sphereLsq(work_, n_obs, step, c, r) && extent >= r) {
      double e2 = 0;
      std::size_t m = 0;
      for (std::size_t i = 0; i < n_obs; i += step, ++m) {
        const double e = (work_[i] - c).norm() - r;
        e2 += e * e;
      }
      if (std::sqrt(e2 / static_cast<double>(m)) <= tolerance(r)) {
        const bool stands = support && support->signedDistance(c) - r <= reach;
        const std::size_t n = has_footprint && !stands ? n_all : n_obs;
        double r2 = 0;
        for (std::size_t i = 0; i < n; ++i) r2 = std::max(r2, (work_[i] - c).squaredNorm());
        const double R = std::sqrt(r2) + margin;
        if (sphereVol(R) < best_volume) {
          best_volume = sphereVol(R);
          best = model::Ssv::point(c, R);
          shape = FitShape::Sphere;
          with_footprint = n == n_all;
          found = true;
        }
      }
    }
  }
  // Cylinders: along the support normal (upright), and along the principal axis of a rod.
  const Vector3d up = support ? Vector3d(support->normal) : Vector3d::UnitZ();
  std::array<Vector3d, 2> axes{up, Vector3d::Zero()};
  {
    std::vector<Vector3d> sample;
    for (std::size_t i = 0; i < n_obs; i += step) sample.push_back(work_[i]);
    const Matrix3d Rp = principalFrame(sample, p_.max_pca_points);
    Vector3d plo = Vector3d::Constant(1e300), phi = Vector3d::Constant(-1e300);
    for (const auto& x : sample) {
      const Vector3d q = Rp.transpose() * x;
      plo = plo.cwiseMin(q);
      phi = phi.cwiseMax(q);
    }
    const Vector3d e = phi - plo;
    if (e[0] >= p_.rod_elongation * std::max(e[1], 1e-3) && std::fabs(Rp.col(0).dot(up)) < 0.95) axes[1] = Rp.col(0);
  }
  std::vector<Eigen::Vector2d> wall;
  for (const Vector3d& a : axes) {
    if (a.squaredNorm() < 0.5) continue;
    const bool upright = std::fabs(a.dot(up)) >= 0.95;
    Vector3d u, v;
    basisAround(a, u, v);
    double tlo = 1e300, thi = -1e300;
    for (std::size_t i = 0; i < n_obs; ++i) {
      tlo = std::min(tlo, work_[i].dot(a));
      thi = std::max(thi, work_[i].dot(a));
    }
    // The side wall: the points away from the end caps (a cap's points fill the circle).
    const double cap = 3 * sigma + 0.01;
    wall.clear();
    for (std::size_t i = 0; i < n_obs; i += step) {
      const double t = work_[i].dot(a);
      if (t > tlo + cap && t < thi - cap) wall.emplace_back(work_[i].dot(u), work_[i].dot(v));
    }
    Eigen::Vector2d c2;
    double rc = 0;
    if (wall.size() < 20 || !circleLsq(wall, c2, rc)) continue;
    Eigen::Vector2d wlo = Eigen::Vector2d::Constant(1e300), whi = Eigen::Vector2d::Constant(-1e300);
    double e2 = 0;
    for (const auto& q : wall) {
      wlo = wlo.cwiseMin(q);
      whi = whi.cwiseMax(q);
      const double e = (q - c2).norm() - rc;
      e2 += e * e;
    }
    if ((whi - wlo).maxCoeff() < rc || std::sqrt(e2 / static_cast<double>(wall.size())) > tolerance(rc)) continue;
    const Vector3d o = c2.x() * u + c2.y() * v;
    // A lying cylinder that reaches its support is its own continuation below; an upright one's
    // line runs down to the support and encloses the footprint with the rest.
    bool stands = upright;
    if (!upright && support) {
      const double side = rc * std::sqrt(std::max(0.0, 1.0 - a.dot(up) * a.dot(up)));
      const double low = std::min(support->signedDistance(o + tlo * a), support->signedDistance(o + thi * a)) - side;
      stands = low <= reach;
    }
    const std::size_t n = has_footprint && (upright || !stands) ? n_all : n_obs;
    const AxisCapsule capsule = capsuleOnAxis(work_, n, o, a, margin);
    if (capsule.volume < best_volume) {
      best_volume = capsule.volume;
      best = model::Ssv::line(o + capsule.s0 * a, o + capsule.s1 * a, capsule.radius);
      shape = FitShape::Cylinder;
      with_footprint = n == n_all;
      found = true;
    }
  }
  return found;
}

void SsvFitter::fit(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support,
                    std::vector<model::Ssv>& out, double noise_margin, double noise_sigma) {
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
  const double margin = p_.margin + std::max(0.0, noise_margin);
  fitRecursive(local, R, 0, margin, out);
  // Verification: every observed point inside the union; grow the nearest part if not. The part
  // that held the previous point is tried first (neighbouring points, the same part).
  auto verify = [&] {
    std::size_t grown = 0, last = first;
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
        ++grown;
      }
    }
    double v = 0;
    for (std::size_t k = first; k < out.size(); ++k) v += ssvVolume(out[k]);
    return std::make_pair(grown, v);
  };
  std::tie(stats_.grown, stats_.volume) = verify();
  // A fitted sphere or cylinder, when it fits and is smaller than the decomposition.
  model::Ssv prim;
  double prim_volume = 0;
  FitShape shape = FitShape::Parts;
  bool with_footprint = true;
  if (p_.fit_primitives && pts.size() >= 30 &&
      fitPrimitive(pts.size(), support, stats_.footprint > 0, margin, std::max(0.0, noise_sigma), prim, prim_volume, shape,
                   with_footprint) &&
      prim_volume < stats_.volume) {
    out.resize(first);
    out.push_back(prim);
    stats_.shape = shape;
    std::tie(stats_.grown, stats_.volume) = verify();
    if (!with_footprint) work_.resize(pts.size());  // what it encloses: footprint() is empty
  }
}

}  // namespace overstep::perception
