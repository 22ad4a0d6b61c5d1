#include "overstep/perception/surfaces.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace overstep::perception {

namespace {
constexpr double kDeg = M_PI / 180.0;
using model::cross2;
double segmentDistance2d(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double l2 = ab.squaredNorm();
  double t = l2 > 0 ? (p - a).dot(ab) / l2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (a + t * ab - p).norm();
}
}  // namespace

double convexOutsideDistance(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  const std::size_t n = poly.size();
  if (n == 0) return 1e9;
  if (n < 3) return (poly[0] - p).norm();
  bool inside = true;
  for (std::size_t i = 0; i < n; ++i)
    if (cross2(poly[i], poly[(i + 1) % n], p) < 0) { inside = false; break; }
  if (inside) return 0.0;
  double d = 1e9;
  for (std::size_t i = 0; i < n; ++i) d = std::min(d, segmentDistance2d(p, poly[i], poly[(i + 1) % n]));
  return d;
}

double SurfaceRegion::outsideDistance(double x, double y) const {
  return convexOutsideDistance(polygon2d, Eigen::Vector2d(x, y));
}

SurfaceSegmenter::SurfaceSegmenter(SurfaceParams p) : p_(p) {}

double SurfaceSegmenter::band(const OrganizedCloud& c, std::size_t i, const Eigen::Vector3d& n) const {
  const Eigen::Vector3f ray = (c.points[i] - c.origin).normalized();
  const double along = std::fabs(ray.cast<double>().dot(n));
  const double b = std::max(p_.min_plane_distance, p_.noise_sigmas * p_.noise.sigma(c.depth[i], static_cast<double>(c.fx) * c.stride) * along);
  return std::min(b, p_.max_plane_distance);
}

void SurfaceSegmenter::fit(const OrganizedCloud& c, SurfaceRegion& r) const {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (auto i : r.cells) mean += c.points[i].cast<double>();
  mean /= static_cast<double>(r.cells.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (auto i : r.cells) {
    const Eigen::Vector3d d = c.points[i].cast<double>() - mean;
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Vector3d n = es.eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  r.normal = n;
  r.offset = n.dot(mean);
  r.centroid = mean;
  r.rms = std::sqrt(std::max(0.0, es.eigenvalues()(0)) / static_cast<double>(r.cells.size()));
}

void SurfaceSegmenter::hull(const OrganizedCloud& c, SurfaceRegion& r) {
  // The plane-to-image map is a homography, which preserves convex hulls: the extreme cells of
  // each image row are enough.
  row_min_.assign(c.height, c.width);
  row_max_.assign(c.height, -1);
  for (auto i : r.cells) {
    const int v = static_cast<int>(i / c.width), u = static_cast<int>(i % c.width);
    row_min_[v] = std::min(row_min_[v], u);
    row_max_[v] = std::max(row_max_[v], u);
  }
  std::vector<Eigen::Vector2d> pts;
  for (int v = 0; v < c.height; ++v) {
    if (row_max_[v] < 0) continue;
    for (int u : {row_min_[v], row_max_[v]}) {
      const Eigen::Vector3f& p = c.points[c.index(u, v)];
      pts.emplace_back(p.x(), p.y());
    }
  }
  std::vector<Eigen::Vector2d> h = convexHull2D(std::move(pts));
  // Drop vertices that lie (almost) on the chord of their neighbours.
  bool changed = true;
  while (changed && h.size() > 3) {
    changed = false;
    for (std::size_t i = 0; i < h.size() && h.size() > 3; ++i) {
      const auto& a = h[(i + h.size() - 1) % h.size()];
      const auto& b = h[(i + 1) % h.size()];
      if (segmentDistance2d(h[i], a, b) < p_.simplify_tolerance) {
        h.erase(h.begin() + static_cast<std::ptrdiff_t>(i));
        changed = true;
      }
    }
  }
  r.polygon2d = h;
  r.polygon.clear();
  for (const auto& q : h) r.polygon.emplace_back(q.x(), q.y(), r.heightAt(q.x(), q.y()));
  r.area = h.size() >= 3 ? std::fabs(polygonArea(h)) / std::max(1e-6, r.normal.z()) : 0.0;
}

void SurfaceSegmenter::compute(const OrganizedCloud& c, std::vector<SurfaceRegion>& out,
                               std::vector<std::int32_t>& labels) {
  out.clear();
  const std::size_t n = c.size();
  // -1: unassigned candidate or not candidate (cand[] decides); >= 0: region; -2: tried, too small.
  labels.assign(n, -1);
  const float cos_tilt = static_cast<float>(std::cos(p_.max_tilt_deg * kDeg));
  const float cos_sim = static_cast<float>(std::cos(p_.normal_similarity_deg * kDeg));
  auto cand = [&](std::size_t i) { return c.valid(i) && c.normals[i].z() >= cos_tilt; };
  const int W = c.width, H = c.height;
  const float gap_base = static_cast<float>(p_.neighbour_gap * c.stride);
  std::vector<SurfaceRegion> regions;
  std::vector<std::int32_t> owner(n, -1);  // region index while growing
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (owner[seed] != -1 || !cand(seed)) continue;
    SurfaceRegion r;
    Eigen::Vector3d nrm = c.normals[seed].cast<double>();
    double off = nrm.dot(c.points[seed].cast<double>());
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d sq = Eigen::Matrix3d::Zero();
    std::size_t next_refit = 16;
    const std::int32_t id = static_cast<std::int32_t>(regions.size());
    queue_.clear();
    queue_.push_back(static_cast<std::uint32_t>(seed));
    owner[seed] = id;
    Eigen::Vector3f nf = nrm.cast<float>();
    for (std::size_t head = 0; head < queue_.size(); ++head) {
      const std::uint32_t i = queue_[head];
      const Eigen::Vector3d pi = c.points[i].cast<double>();
      r.cells.push_back(i);
      sum += pi;
      sq.noalias() += pi * pi.transpose();
      if (r.cells.size() == next_refit) {
        const double m = static_cast<double>(r.cells.size());
        const Eigen::Vector3d mean = sum / m;
        const Eigen::Matrix3d cov = sq / m - mean * mean.transpose();
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
        Eigen::Vector3d nn = es.eigenvectors().col(0);
        if (nn.z() < 0) nn = -nn;
        if (nn.z() >= std::cos(p_.max_tilt_deg * kDeg)) {
          nrm = nn;
          off = nn.dot(mean);
          nf = nrm.cast<float>();
        }
        next_refit *= 2;
      }
      const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
      const float gap = gap_base * c.depth[i];
      const int nu[4] = {u - 1, u + 1, u, u};
      const int nv[4] = {v, v, v - 1, v + 1};
      for (int k = 0; k < 4; ++k) {
        if (nu[k] < 0 || nv[k] < 0 || nu[k] >= W || nv[k] >= H) continue;
        const std::size_t j = c.index(nu[k], nv[k]);
        if (owner[j] != -1 && owner[j] != -2) continue;
        if (!cand(j)) continue;
        if (c.normals[j].dot(nf) < cos_sim) continue;
        if ((c.points[j] - c.points[i]).squaredNorm() > gap * gap) continue;
        const double dist = std::fabs(nrm.dot(c.points[j].cast<double>()) - off);
        if (dist > band(c, j, nrm)) continue;
        owner[j] = id;
        queue_.push_back(static_cast<std::uint32_t>(j));
      }
    }
    if (static_cast<int>(r.cells.size()) < p_.min_points) {
      for (auto i : r.cells) owner[i] = -2;
      continue;
    }
    regions.push_back(std::move(r));
  }
  // Final least-squares plane; inliers are those within the capped band of it.
  for (auto& r : regions) {
    fit(c, r);
    std::size_t k = 0;
    for (auto i : r.cells)
      if (std::fabs(r.signedDistance(c.points[i].cast<double>())) <= p_.max_plane_distance) r.cells[k++] = i;
    r.cells.resize(k);
    if (r.cells.size() >= 3) fit(c, r);
    hull(c, r);
  }
  // Merge coplanar neighbours (a floor split by an obstacle, a platform seen in two pieces).
  const double cos_merge = std::cos(p_.merge_angle_deg * kDeg);
  bool merged = true;
  while (merged) {
    merged = false;
    for (std::size_t a = 0; a < regions.size() && !merged; ++a) {
      for (std::size_t b = a + 1; b < regions.size() && !merged; ++b) {
        SurfaceRegion& A = regions[a];
        SurfaceRegion& B = regions[b];
        if (A.cells.empty() || B.cells.empty()) continue;
        if (A.normal.dot(B.normal) < cos_merge) continue;
        const double dh = std::fabs(A.heightAt(B.centroid.x(), B.centroid.y()) - B.centroid.z());
        if (dh > p_.merge_offset) continue;
        double gap = 1e9;
        for (const auto& q : B.polygon2d) gap = std::min(gap, convexOutsideDistance(A.polygon2d, q));
        for (const auto& q : A.polygon2d) gap = std::min(gap, convexOutsideDistance(B.polygon2d, q));
        if (gap > p_.merge_gap) continue;
        A.cells.insert(A.cells.end(), B.cells.begin(), B.cells.end());
        B.cells.clear();
        fit(c, A);
        hull(c, A);
        merged = true;
      }
    }
  }
  for (auto& r : regions) {
    if (static_cast<int>(r.cells.size()) < p_.min_points || r.area < p_.min_area) continue;
    const std::int32_t id = static_cast<std::int32_t>(out.size());
    for (auto i : r.cells) labels[i] = id;
    out.push_back(std::move(r));
  }
}

}  // namespace overstep::perception
