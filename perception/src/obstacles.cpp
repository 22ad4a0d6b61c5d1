#include "overstep/perception/obstacles.hpp"

#include <algorithm>
#include <cmath>

namespace overstep::perception {

ObstacleExtractor::ObstacleExtractor(ObstacleParams p) : p_(p) {}

double ObstacleExtractor::cutHeight(double z, double cos_ray, double fx) const {
  return std::max(p_.noise_sigmas * p_.noise.sigma(z, fx) * cos_ray, p_.min_keep_height);
}

int ObstacleExtractor::support(const std::vector<SurfaceRegion>& s, const Eigen::Vector3d& x, double& height,
                               int exclude) const {
  constexpr double kBelow = 0.0;  // below a surface: not supported by it (noise below the floor is dropped)
  int best = -1, lowest = -1;
  double best_h = 1e9, lowest_h = 1e9;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (static_cast<int>(k) == exclude) continue;
    const double h = s[k].signedDistance(x);
    // Fallback support: the largest surface (the floor, whose polygon ends where the camera stops
    // seeing it), whether the point is above or below it. Not the largest of those below: floor
    // points just below the floor plane then went to a smaller, tilted surface whose plane,
    // extended metres beyond its polygon, passed 20-30 cm under them (the slabs behind platforms).
    if (lowest < 0 || s[k].area > s[static_cast<std::size_t>(lowest)].area) {
      lowest = static_cast<int>(k);
      lowest_h = h;
    }
    if (h < -kBelow) continue;
    if (h >= best_h) continue;
    if (k < boxes_.size()) {
      const Eigen::Vector4d& b = boxes_[k];
      if (x.x() < b[0] || x.x() > b[2] || x.y() < b[1] || x.y() > b[3]) continue;
    }
    if (s[k].outsideDistance(x.x(), x.y()) > p_.support_margin) continue;
    best = static_cast<int>(k);
    best_h = h;
  }
  if (best >= 0) { height = best_h; return best; }
  if (lowest >= 0 && lowest_h >= -kBelow) { height = lowest_h; return lowest; }
  if (lowest >= 0) { height = lowest_h; return -1; }  // below the floor: noise or a hole
  height = s.empty() ? 1e9 : -1e9;
  return -1;
}

void ObstacleExtractor::compute(const OrganizedCloud& c, const std::vector<SurfaceRegion>& surfaces,
                                const std::vector<std::int32_t>& surface_labels,
                                std::vector<ObstacleCluster>& out, std::vector<std::int32_t>& labels) {
  out.clear();
  const std::size_t n = c.size();
  labels.assign(n, -1);
  keep_.assign(n, 0);
  boxes_.clear();
  for (const auto& s : surfaces) {
    Eigen::Vector4d b(1e9, 1e9, -1e9, -1e9);
    for (const auto& q : s.polygon2d) {
      b[0] = std::min(b[0], q.x()); b[1] = std::min(b[1], q.y());
      b[2] = std::max(b[2], q.x()); b[3] = std::max(b[3], q.y());
    }
    const double m = std::max(p_.support_margin, p_.riser_margin);
    boxes_.emplace_back(b[0] - m, b[1] - m, b[2] + m, b[3] + m);
  }
  const double fx = static_cast<double>(c.fx) * c.stride;
  const Eigen::Vector3d cam = c.origin.cast<double>(), axis = c.R.col(2).cast<double>();
  // A surface can only hold obstacle points when some other surface lies below it by more than
  // the noise at that surface's distance (a far floor patch fitted a little higher is floor).
  std::vector<char> raised(surfaces.size(), 0);
  for (std::size_t a = 0; a < surfaces.size(); ++a) {
    const Eigen::Vector3d& ca = surfaces[a].centroid;
    const double z = std::max(0.0, (ca - cam).dot(axis));
    const double cut = cutHeight(z, std::fabs((ca - cam).normalized().dot(surfaces[a].normal)), fx);
    for (std::size_t b = 0; b < surfaces.size(); ++b)
      if (a != b && surfaces[b].heightAt(ca.x(), ca.y()) < ca.z() - cut) raised[a] = 1;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!c.valid(i)) continue;
    const int own = surface_labels[i];
    if (own >= 0 && !raised[static_cast<std::size_t>(own)]) continue;
    const Eigen::Vector3d x = c.points[i].cast<double>();
    const Eigen::Vector3d ray_i = (x - cam).normalized();
    // On a surface that holds no obstacle points (the floor), within the noise at this range and
    // incidence: floor, whatever a tilted or higher surface nearby says (a far floor point just
    // below the floor plane is noise, not an obstacle on the next surface).
    bool on_floor = false;
    for (std::size_t k = 0; k < surfaces.size() && !on_floor; ++k) {
      if (raised[k]) continue;
      const Eigen::Vector4d& b = boxes_[k];
      if (x.x() < b[0] || x.x() > b[2] || x.y() < b[1] || x.y() > b[3]) continue;
      const double d = surfaces[k].signedDistance(x);
      if (std::fabs(d) > cutHeight(c.depth[i], std::fabs(ray_i.dot(surfaces[k].normal)), fx)) continue;
      on_floor = surfaces[k].outsideDistance(x.x(), x.y()) <= p_.support_margin;
    }
    if (on_floor) continue;
    double h = 0;
    const int sup = support(surfaces, x, h, own);
    if (sup < 0 && !surfaces.empty()) continue;  // below every surface: noise or a hole
    if (sup >= 0) {
      const double cut = cutHeight(c.depth[i], std::fabs(ray_i.dot(surfaces[static_cast<std::size_t>(sup)].normal)), fx);
      if (h < cut || h > p_.max_height) continue;
      // Risers: the front faces of higher surfaces (platform sides, stair risers) belong to them.
      bool riser = false;
      for (std::size_t k = 0; p_.riser_margin > 0 && k < surfaces.size() && !riser; ++k) {
        if (static_cast<int>(k) == sup) continue;
        const SurfaceRegion& r = surfaces[k];
        const double top = r.heightAt(x.x(), x.y());
        if (top <= x.z() - cut) continue;  // the point is above that surface
        const Eigen::Vector4d& b = boxes_[k];
        if (x.x() < b[0] || x.x() > b[2] || x.y() < b[1] || x.y() > b[3]) continue;
        if (r.outsideDistance(x.x(), x.y()) <= p_.riser_margin) riser = true;
      }
      if (riser) continue;
    }
    keep_[i] = 1;
  }
  // Connected components on the grid: neighbours within the cluster distance in 3D.
  const int W = c.width, H = c.height, r = p_.neighbourhood;
  std::vector<ObstacleCluster> clusters;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (!keep_[seed] || labels[seed] != -1) continue;
    const std::int32_t id = static_cast<std::int32_t>(clusters.size());
    queue_.clear();
    queue_.push_back(static_cast<std::uint32_t>(seed));
    labels[seed] = id;
    for (std::size_t head = 0; head < queue_.size(); ++head) {
      const std::uint32_t i = queue_[head];
      const int u = static_cast<int>(i % W), v = static_cast<int>(i / W);
      const float tol = std::max(static_cast<float>(p_.cluster_distance), 2.5f * c.depth[i] / c.fx);
      const float tol2 = tol * tol;
      for (int dv = -r; dv <= r; ++dv) {
        const int vv = v + dv;
        if (vv < 0 || vv >= H) continue;
        for (int du = -r; du <= r; ++du) {
          const int uu = u + du;
          if (uu < 0 || uu >= W) continue;
          const std::size_t j = c.index(uu, vv);
          if (!keep_[j] || labels[j] != -1) continue;
          if ((c.points[j] - c.points[i]).squaredNorm() > tol2) continue;
          labels[j] = id;
          queue_.push_back(static_cast<std::uint32_t>(j));
        }
      }
    }
    ObstacleCluster cl;
    cl.cells = queue_;
    clusters.push_back(std::move(cl));
  }
  // Filter, then describe the survivors.
  std::vector<std::int32_t> remap(clusters.size(), -1);
  for (std::size_t k = 0; k < clusters.size(); ++k) {
    ObstacleCluster& cl = clusters[k];
    if (static_cast<int>(cl.cells.size()) < p_.min_points) continue;
    cl.lo = Eigen::Vector3d::Constant(1e9);
    cl.hi = Eigen::Vector3d::Constant(-1e9);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    std::size_t lowest = cl.cells.front();
    for (auto i : cl.cells) {
      const Eigen::Vector3d x = c.points[i].cast<double>();
      cl.lo = cl.lo.cwiseMin(x);
      cl.hi = cl.hi.cwiseMax(x);
      sum += x;
      if (x.z() < c.points[lowest].z()) lowest = i;
    }
    cl.centroid = sum / static_cast<double>(cl.cells.size());
    double h = 0;
    cl.support = support(surfaces, c.points[lowest].cast<double>(), h, surface_labels[lowest]);
    if (cl.support < 0 && !surfaces.empty()) {  // its lowest point just below the floor: it stands on the floor
      std::size_t largest = 0;
      for (std::size_t k = 1; k < surfaces.size(); ++k)
        if (surfaces[k].area > surfaces[largest].area) largest = k;
      cl.support = static_cast<int>(largest);
    }
    remap[k] = static_cast<std::int32_t>(out.size());
    out.push_back(std::move(cl));
  }
  for (auto& l : labels)
    if (l >= 0) l = remap[static_cast<std::size_t>(l)];
}

void ObstacleExtractor::collectPoints(const RgbdFrame& f, const OrganizedCloud& c,
                                      const std::vector<SurfaceRegion>& surfaces,
                                      const ObstacleCluster& cl, std::vector<Eigen::Vector3f>& pts) const {
  pts.clear();
  const int s = c.stride;
  const CameraIntrinsics& k = f.intrinsics;
  const float ifx = static_cast<float>(1.0 / k.fx), ify = static_cast<float>(1.0 / k.fy);
  const float kcx = static_cast<float>(k.cx), kcy = static_cast<float>(k.cy);
  const float scale = static_cast<float>(1.0 / RgbdFrame::kDepthScale);
  const SurfaceRegion* sup = cl.support >= 0 ? &surfaces[static_cast<std::size_t>(cl.support)] : nullptr;
  for (auto i : cl.cells) {
    if (s == 1) { pts.push_back(c.points[i]); continue; }
    const int u0 = static_cast<int>(i % c.width) * s, v0 = static_cast<int>(i / c.width) * s;
    const float zc = c.depth[i];
    const float tol = std::max(static_cast<float>(p_.cluster_distance), 2.5f * zc / c.fx);
    for (int v = v0; v < v0 + s && v < k.height; ++v) {
      for (int u = u0; u < u0 + s && u < k.width; ++u) {
        if (u == u0 && v == v0) { pts.push_back(c.points[i]); continue; }
        const float z = f.depth[static_cast<std::size_t>(v) * k.width + u] * scale;
        if (z <= 0 || std::fabs(z - zc) > tol) continue;
        const Eigen::Vector3f cam((static_cast<float>(u) - kcx) * ifx * z, (static_cast<float>(v) - kcy) * ify * z, z);
        const Eigen::Vector3f w = c.R * cam + c.origin;
        if (sup) {
          const Eigen::Vector3d x = w.cast<double>();
          const Eigen::Vector3d ray = (x - c.origin.cast<double>()).normalized();
          const double cut = cutHeight(z, std::fabs(ray.dot(sup->normal)), k.fx);
          if (sup->signedDistance(x) < cut) continue;
        }
        pts.push_back(w);
      }
    }
  }
}

}  // namespace overstep::perception
