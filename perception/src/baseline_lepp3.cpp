// The lepp3-style baseline on PCL. This is the only file of overstep that includes PCL: keep it
// that way (PCL headers are slow to compile, and Debian's PCL is built without AVX).
#include "overstep/perception/baseline_lepp3.hpp"

#include <pcl/common/pca.h>
#include <pcl/filters/extract_indices.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "overstep/perception/surfaces.hpp"

namespace overstep::perception {

namespace {
using Cloud = pcl::PointCloud<pcl::PointXYZ>;
using Clock = std::chrono::steady_clock;
double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

model::Ssv approximate(const Cloud::ConstPtr& cloud, const Lepp3Params& p) {
  pcl::PCA<pcl::PointXYZ> pca;
  pca.setInputCloud(cloud);
  const Eigen::Vector3f ev = pca.getEigenValues();
  const Eigen::Matrix3f axes = pca.getEigenVectors();
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
  for (const auto& q : cloud->points) {
    lo = lo.cwiseMin(q.getVector3fMap());
    hi = hi.cwiseMax(q.getVector3fMap());
  }
  const Eigen::Vector3f c = 0.5f * (lo + hi);  // lepp3's "mass centre": the bounding-box centre
  float max_dist = 0;
  for (const auto& q : cloud->points) max_dist = std::max(max_dist, (q.getVector3fMap() - c).norm());
  const float major = ev(0), middle = ev(1), minor = ev(2);
  const bool sphere = (middle / major > 0.6f && minor / major > 0.1f) || !(middle / major < 0.25f);
  if (sphere) return model::Ssv::point(c.cast<double>(), max_dist);
  pcl::KdTreeFLANN<pcl::PointXYZ> kd;
  kd.setInputCloud(cloud);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  auto nearestDist = [&](const Eigen::Vector3f& x) {
    pcl::PointXYZ s(x.x(), x.y(), x.z());
    kd.nearestKSearch(s, 1, idx, d2);
    return (cloud->points[static_cast<std::size_t>(idx[0])].getVector3fMap() - c).norm();
  };
  const Eigen::Vector3f e0 = axes.col(0), e1 = axes.col(1), e2 = axes.col(2);
  const float dist = nearestDist(c + max_dist * e0);
  const Eigen::Vector3f a = c + static_cast<float>(p.capsule_extent) * dist * e0;
  const Eigen::Vector3f b = c - static_cast<float>(p.capsule_extent) * dist * e0;
  const float dy = std::min(nearestDist(c + max_dist / 1.5f * e1), nearestDist(c - max_dist / 1.5f * e1));
  const float dz = std::min(nearestDist(c + max_dist / 1.5f * e2), nearestDist(c - max_dist / 1.5f * e2));
  const double r = p.capsule_radius_factor * std::sqrt(dy * dy + dz * dz);
  return model::Ssv::line(a.cast<double>(), b.cast<double>(), r);
}

struct Track {
  std::uint32_t id;
  Eigen::Vector3d centre;
  model::Ssv ssv;
  int seen = 0, unseen = 0;
};
}  // namespace

struct Lepp3Baseline::Impl {
  Cloud::Ptr cloud{new Cloud}, filtered{new Cloud}, work{new Cloud}, rest{new Cloud};
  std::vector<Track> tracks;
  std::uint32_t next_id = 1;
};

Lepp3Baseline::Lepp3Baseline(Lepp3Params p) : p_(p), impl_(std::make_unique<Impl>()) {}
Lepp3Baseline::~Lepp3Baseline() = default;

model::Ssv lepp3Approximate(const std::vector<Eigen::Vector3f>& pts, const Lepp3Params& p) {
  Cloud::Ptr c(new Cloud);
  for (const auto& x : pts) c->push_back(pcl::PointXYZ(x.x(), x.y(), x.z()));
  return approximate(c, p);
}

bool Lepp3Baseline::process(const RgbdFrame& f, Lepp3Result& out) {
  const auto t0 = Clock::now();
  const CameraIntrinsics& k = f.intrinsics;
  out.obstacles.clear();
  out.detections.clear();
  out.cluster_points.clear();
  out.surfaces.clear();
  if (!f.has_pose || k.fx <= 0 || f.depth.size() != static_cast<std::size_t>(k.width) * k.height) return false;
  // Cloud in the world frame, range cut and crop box (relative to the camera position).
  Cloud& cloud = *impl_->cloud;
  cloud.clear();
  cloud.reserve(f.depth.size());
  const Eigen::Matrix3f R = f.world_T_camera.linear().cast<float>();
  const Eigen::Vector3f t = f.world_T_camera.translation().cast<float>();
  const float scale = static_cast<float>(1.0 / RgbdFrame::kDepthScale);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const float z = f.depth[static_cast<std::size_t>(v) * k.width + u] * scale;
      if (z <= 0 || z > p_.max_range) continue;
      const Eigen::Vector3f cpt((u - static_cast<float>(k.cx)) * z / static_cast<float>(k.fx),
                                (v - static_cast<float>(k.cy)) * z / static_cast<float>(k.fy), z);
      const Eigen::Vector3f w = R * cpt + t;
      const float dx = w.x() - t.x(), dy = w.y() - t.y();
      if (dx < p_.crop_x_min || dx > p_.crop_x_max || std::fabs(dy) > p_.crop_y_half) continue;
      cloud.push_back(pcl::PointXYZ(w.x(), w.y(), w.z()));
    }
  const auto t1 = Clock::now();
  Cloud::Ptr filtered = impl_->filtered;
  if (p_.voxel > 0) {
    pcl::VoxelGrid<pcl::PointXYZ> vg;
    vg.setInputCloud(impl_->cloud);
    const float l = static_cast<float>(p_.voxel);
    vg.setLeafSize(l, l, l);
    vg.filter(*filtered);
  } else {
    *filtered = cloud;
  }
  const auto t2 = Clock::now();
  // Repeated RANSAC for planes perpendicular to z; their inliers are removed.
  Cloud::Ptr work = impl_->work, rest = impl_->rest;
  *work = *filtered;
  const std::size_t original = filtered->size();
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setAxis(Eigen::Vector3f(0.0f, 0.0f, 1.0f));
  seg.setEpsAngle(p_.plane_angle_deg * M_PI / 180.0);
  seg.setMaxIterations(p_.ransac_iterations);
  seg.setDistanceThreshold(p_.plane_threshold);
  std::uint32_t plane_id = 1;
  while (work->size() > p_.min_remaining * static_cast<double>(original) && work->size() > 3) {
    pcl::PointIndices::Ptr inliers(new pcl::PointIndices);
    pcl::ModelCoefficients coeffs;
    seg.setInputCloud(work);
    seg.segment(*inliers, coeffs);
    if (static_cast<int>(inliers->indices.size()) < p_.min_plane_points || coeffs.values.size() < 4) break;
    model::StepSurface s;
    s.id = plane_id++;
    Eigen::Vector3d n(coeffs.values[0], coeffs.values[1], coeffs.values[2]);
    double d = -coeffs.values[3];
    const double len = n.norm();
    n /= len;
    d /= len;
    if (n.z() < 0) { n = -n; d = -d; }
    s.normal = n;
    s.offset = d;
    std::vector<Eigen::Vector2d> xy;
    xy.reserve(inliers->indices.size());
    for (int i : inliers->indices) xy.emplace_back(work->points[static_cast<std::size_t>(i)].x, work->points[static_cast<std::size_t>(i)].y);
    for (const auto& q : convexHull2D(std::move(xy)))
      s.polygon.emplace_back(q.x(), q.y(), (d - n.x() * q.x() - n.y() * q.y()) / n.z());
    out.surfaces.push_back(std::move(s));
    pcl::ExtractIndices<pcl::PointXYZ> ex;
    ex.setInputCloud(work);
    ex.setIndices(inliers);
    ex.setNegative(true);
    ex.filter(*rest);
    std::swap(work, rest);
  }
  impl_->work = work;
  impl_->rest = rest;
  const auto t3 = Clock::now();
  std::vector<pcl::PointIndices> clusters;
  if (!work->empty()) {
    pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
    tree->setInputCloud(work);
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
    ec.setClusterTolerance(p_.cluster_tolerance);
    ec.setMinClusterSize(p_.cluster_min);
    ec.setMaxClusterSize(p_.cluster_max);
    ec.setSearchMethod(tree);
    ec.setInputCloud(work);
    ec.extract(clusters);
  }
  const auto t4 = Clock::now();
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    Cloud::Ptr cc(new Cloud);
    std::vector<Eigen::Vector3f> pts;
    for (int i : clusters[c].indices) {
      cc->push_back(work->points[static_cast<std::size_t>(i)]);
      pts.push_back(work->points[static_cast<std::size_t>(i)].getVector3fMap());
    }
    out.detections.push_back(model::Obstacle{static_cast<std::uint32_t>(c + 1), {approximate(cc, p_)}});
    out.cluster_points.push_back(std::move(pts));
  }
  // Nearest-centre tracking.
  std::vector<char> matched(impl_->tracks.size(), 0);
  for (const auto& d : out.detections) {
    const model::Ssv& s = d.parts[0];
    const Eigen::Vector3d centre = s.type == model::SsvType::Point ? s.p[0] : Eigen::Vector3d(0.5 * (s.p[0] + s.p[1]));
    int best = -1;
    double bd = p_.track_gate;
    for (std::size_t k = 0; k < impl_->tracks.size(); ++k) {
      if (matched[k]) continue;
      const double dd = (impl_->tracks[k].centre - centre).norm();
      if (dd < bd) { bd = dd; best = static_cast<int>(k); }
    }
    if (best < 0) {
      impl_->tracks.push_back(Track{impl_->next_id++, centre, s, 0, 0});
      matched.push_back(0);
      best = static_cast<int>(impl_->tracks.size() - 1);
    }
    Track& tr = impl_->tracks[static_cast<std::size_t>(best)];
    matched[static_cast<std::size_t>(best)] = 1;
    tr.centre = centre;
    tr.ssv = s;
    ++tr.seen;
    tr.unseen = 0;
  }
  for (std::size_t k = 0; k < impl_->tracks.size(); ++k)
    if (!matched[k]) ++impl_->tracks[k].unseen;
  std::erase_if(impl_->tracks, [&](const Track& t) { return t.unseen > p_.drop_after; });
  for (const auto& tr : impl_->tracks)
    if (tr.seen >= p_.show_after) out.obstacles.push_back(model::Obstacle{tr.id, {tr.ssv}});
  const auto t5 = Clock::now();
  out.timing.cloud = ms(t0, t1);
  out.timing.voxel = ms(t1, t2);
  out.timing.ransac = ms(t2, t3);
  out.timing.cluster = ms(t3, t4);
  out.timing.fit = ms(t4, t5);
  out.timing.total = ms(t0, t5);
  return true;
}

}  // namespace overstep::perception
