#include "overstep/perception/fusion.hpp"

#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>

#include "overstep/perception/ssv_fit.hpp"

namespace overstep::perception {

struct OctomapFusion::Map {
  explicit Map(const FusionParams& p) : tree(p.resolution) {
    tree.setProbHit(p.prob_hit);
    tree.setProbMiss(p.prob_miss);
    tree.setClampingThresMin(p.clamp_min);
    tree.setClampingThresMax(p.clamp_max);
  }
  octomap::OcTree tree;
};

OctomapFusion::OctomapFusion(FusionParams p) : p_(p), map_(std::make_unique<Map>(p)) {}

OctomapFusion::~OctomapFusion() { stop(); }

void OctomapFusion::start() {
  if (!p_.threaded || worker_.joinable()) return;
  {
    std::lock_guard<std::mutex> lk(mutex_);
    stop_ = false;
  }
  worker_ = std::thread([this] { run(); });
}

void OctomapFusion::stop() {
  {
    std::lock_guard<std::mutex> lk(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void OctomapFusion::submit(std::shared_ptr<const FusionInput> in) {
  if (!p_.threaded) {
    auto out = std::make_shared<FusionOutput>(integrate(*in));
    std::lock_guard<std::mutex> lk(mutex_);
    output_ = std::move(out);
    return;
  }
  {
    std::lock_guard<std::mutex> lk(mutex_);
    if (pending_) ++dropped_;
    pending_ = std::move(in);
  }
  cv_.notify_one();
}

void OctomapFusion::run() {
  std::unique_lock<std::mutex> lk(mutex_);
  while (true) {
    cv_.wait(lk, [&] { return stop_ || pending_ != nullptr; });
    if (stop_) return;
    std::shared_ptr<const FusionInput> in = std::move(pending_);
    pending_.reset();
    lk.unlock();
    auto out = std::make_shared<FusionOutput>(integrate(*in));
    lk.lock();
    output_ = std::move(out);
  }
}

FusionOutput OctomapFusion::integrate(const FusionInput& in) {
  const auto t0 = std::chrono::steady_clock::now();
  FusionOutput out;
  std::lock_guard<std::mutex> lk(map_mutex_);
  octomap::Pointcloud cloud;
  cloud.reserve(in.points.size());
  for (const auto& p : in.points) cloud.push_back(p.x(), p.y(), p.z());
  octomap::OcTree& tree = map_->tree;
  tree.insertPointCloud(cloud, octomap::point3d(in.origin.x(), in.origin.y(), in.origin.z()), p_.max_range,
                        /*lazy_eval=*/false, /*discretize=*/true);
  const double res = p_.resolution;
  for (const auto& q : in.queries) {
    FusionTrackState st;
    st.id = q.id;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
    for (const auto& s : q.parts) {
      for (int k = 0; k < s.pointCount(); ++k) {
        lo = lo.cwiseMin(s.p[static_cast<std::size_t>(k)] - Eigen::Vector3d::Constant(s.radius));
        hi = hi.cwiseMax(s.p[static_cast<std::size_t>(k)] + Eigen::Vector3d::Constant(s.radius));
      }
    }
    if (q.parts.empty()) continue;
    const Eigen::Vector3d span = hi - lo;
    if ((span.array() / res).prod() > 2e5) continue;  // absurdly large: skip the query
    for (double x = lo.x() + 0.5 * res; x < hi.x(); x += res)
      for (double y = lo.y() + 0.5 * res; y < hi.y(); y += res)
        for (double z = std::max(lo.z(), q.min_z) + 0.5 * res; z < hi.z(); z += res) {
          const Eigen::Vector3d c(x, y, z);
          if (!enclosed(q.parts, c)) continue;
          const octomap::OcTreeNode* n = tree.search(x, y, z);
          if (!n) ++st.unknown;
          else if (tree.isNodeOccupied(n)) ++st.occupied;
          else ++st.free;
        }
    out.tracks.push_back(st);
  }
  out.leafs = tree.getNumLeafNodes();
  out.sequence = in.sequence;
  out.stamp_ns = in.stamp_ns;
  out.frames_integrated = ++integrated_;
  out.integrate_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::shared_ptr<const FusionOutput> OctomapFusion::latest() const {
  std::lock_guard<std::mutex> lk(mutex_);
  return output_;
}

int OctomapFusion::occupancy(const Eigen::Vector3d& x) const {
  std::lock_guard<std::mutex> lk(map_mutex_);
  const octomap::OcTreeNode* n = map_->tree.search(x.x(), x.y(), x.z());
  if (!n) return -1;
  return map_->tree.isNodeOccupied(n) ? 1 : 0;
}

std::uint64_t OctomapFusion::dropped() const {
  std::lock_guard<std::mutex> lk(mutex_);
  return dropped_;
}

std::uint64_t OctomapFusion::integrated() const {
  std::lock_guard<std::mutex> lk(map_mutex_);
  return integrated_;
}

}  // namespace overstep::perception
