#include "overstep/perception/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace overstep::perception {

namespace {
using Clock = std::chrono::steady_clock;
double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }
}  // namespace

const char* toString(FrameStatus s) {
  switch (s) {
    case FrameStatus::Ok: return "ok";
    case FrameStatus::NoPose: return "no pose";
    case FrameStatus::BadFrame: return "bad frame";
  }
  return "?";
}

Pipeline::Pipeline(PipelineParams p)
    : p_(p),
      projector_(p.projection),
      normals_(p.normals),
      segmenter_(p.surfaces),
      extractor_(p.obstacles),
      fitter_(p.fit),
      obstacle_tracker_(p.tracking),
      surface_tracker_(p.tracking) {
  if (p_.fusion.enabled) {
    fusion_ = std::make_unique<OctomapFusion>(p_.fusion);
    fusion_->start();
  }
}

Pipeline::~Pipeline() {
  if (fusion_) fusion_->stop();
}

void Pipeline::submitFusion(const RgbdFrame& f) {
  auto in = std::make_shared<FusionInput>();
  in->stamp_ns = f.stamp_ns;
  in->sequence = f.sequence;
  in->origin = cloud_.origin;
  const int s = std::max(1, p_.fusion.point_stride);
  for (int v = 0; v < cloud_.height; v += s)
    for (int u = 0; u < cloud_.width; u += s) {
      const std::size_t i = cloud_.index(u, v);
      if (cloud_.valid(i)) in->points.push_back(cloud_.points[i]);
    }
  for (const auto& t : obstacle_tracker_.tracks()) {
    FusionQuery q{t.id, t.parts, -1e300};
    for (const auto& s : surface_tracker_.tracks())
      if (static_cast<std::int32_t>(s.surface.id) == t.support_surface) {
        const auto& n = s.surface.normal;
        const double h = (s.surface.offset - n.x() * t.centroid.x() - n.y() * t.centroid.y()) / n.z();
        q.min_z = h + 1.5 * p_.fusion.resolution;
      }
    in->queries.push_back(std::move(q));
  }
  fusion_->submit(std::move(in));
}

void Pipeline::fitCluster(const std::vector<Eigen::Vector3f>& pts, const SurfaceRegion* support, double fx,
                          std::vector<model::Ssv>& out) {
  // The depth noise at the cluster's nearest range pads the radii (noise_sigmas); that at its mean
  // range is how far its points may lie from a fitted sphere's or cylinder's surface.
  double nearest = 1e300, mean = 0;
  for (const auto& x : pts) {
    const double r = static_cast<double>((x - cloud_.origin).norm());
    nearest = std::min(nearest, r);
    mean += r;
  }
  if (!pts.empty()) mean /= static_cast<double>(pts.size());
  const double pad = pts.empty() ? 0.0 : p_.fit.noise_sigmas * p_.obstacles.noise.sigma(nearest, fx);
  const double sigma = pts.empty() ? 0.0 : p_.obstacles.noise.sigma(mean, fx);
  fitter_.fit(pts, support, out, pad, sigma);
}

FrameStatus Pipeline::process(const RgbdFrame& f, WorldSnapshot& out) {
  const auto t0 = Clock::now();
  if (!f.has_pose) return FrameStatus::NoPose;
  if (!projector_.compute(f, cloud_)) return FrameStatus::BadFrame;
  const auto t1 = Clock::now();
  normals_.compute(cloud_);
  const auto t2 = Clock::now();
  segmenter_.compute(cloud_, regions_, surface_labels_);
  // Height uncertainty of each surface: far or grazing surfaces carry it to the planner.
  for (auto& r : regions_) {
    double s = r.rms;
    for (const auto& v : r.polygon) {
      const Eigen::Vector3d ray = v - cloud_.origin.cast<double>();
      const double range = ray.norm();
      if (range <= 0) continue;
      const double cos_n = std::fabs(ray.dot(r.normal)) / range;
      s = std::max(s, p_.surfaces.noise.sigma(range, f.intrinsics.fx) * cos_n);
    }
    r.height_sigma = s;
  }
  surface_tracker_.update(regions_, f.stamp_ns, &cloud_);
  const auto t3 = Clock::now();
  extractor_.compute(cloud_, regions_, surface_labels_, clusters_, obstacle_labels_);
  const auto t4 = Clock::now();
  detections_.resize(clusters_.size());
  if (det_points_.size() < clusters_.size()) det_points_.resize(clusters_.size());
  if (det_footprint_.size() < clusters_.size()) det_footprint_.resize(clusters_.size());
  for (std::size_t k = 0; k < clusters_.size(); ++k) {
    const ObstacleCluster& cl = clusters_[k];
    std::vector<Eigen::Vector3f>& pts = det_points_[k];
    extractor_.collectPoints(f, cloud_, regions_, cl, pts);
    Detection& d = detections_[k];
    d.parts.clear();
    d.support = cl.support;
    d.track_id = 0;
    d.points = pts.size();
    d.observed = &pts;
    const SurfaceRegion* sup = cl.support >= 0 ? &regions_[static_cast<std::size_t>(cl.support)] : nullptr;
    fitCluster(pts, sup, f.intrinsics.fx, d.parts);
    repairs_ += fitter_.stats().grown;
    fitter_.footprint(det_footprint_[k]);
    d.footprint = &det_footprint_[k];
    d.lo = Eigen::Vector3d::Constant(1e300);
    d.hi = Eigen::Vector3d::Constant(-1e300);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (const auto& x : pts) {
      const Eigen::Vector3d xd = x.cast<double>();
      d.lo = d.lo.cwiseMin(xd);
      d.hi = d.hi.cwiseMax(xd);
      sum += xd;
    }
    d.centroid = pts.empty() ? cl.centroid : Eigen::Vector3d(sum / static_cast<double>(pts.size()));
  }
  const auto t5 = Clock::now();
  std::vector<std::uint32_t> support_ids(regions_.size());
  for (std::size_t k = 0; k < regions_.size(); ++k) support_ids[k] = regions_[k].id;
  // A track refitted on the points it remembers (seen before, not seen now): the same fit.
  const ObstacleTracker::Refit refit = [&](const std::vector<Eigen::Vector3f>& pts, std::int32_t support,
                                           std::vector<model::Ssv>& parts) {
    const SurfaceRegion* sup = support >= 0 && static_cast<std::size_t>(support) < regions_.size()
                                   ? &regions_[static_cast<std::size_t>(support)] : nullptr;
    fitCluster(pts, sup, f.intrinsics.fx, parts);
    repairs_ += fitter_.stats().grown;
  };
  obstacle_tracker_.update(detections_, f.stamp_ns, &cloud_, support_ids, &refit);
  if (fusion_) {
    if (frames_ % static_cast<std::uint64_t>(std::max(1, p_.fusion.every_n_frames)) == 0) submitFusion(f);
    if (auto fo = fusion_->latest()) {
      for (const auto& st : fo->tracks) {
        const bool occupied = st.occupied > 0;
        const bool seen_free = st.occupied == 0 && static_cast<int>(st.free) >= p_.fusion.min_free_voxels;
        obstacle_tracker_.applyMap(st.id, occupied, seen_free, fo->stamp_ns);
      }
    }
  }
  ++frames_;
  // The snapshot.
  out.format_version = WorldSnapshot::kFormatVersion;
  out.version = ++version_;
  out.stamp_ns = f.stamp_ns;
  out.frame_sequence = f.sequence;
  out.frame_id = "world";
  out.obstacles.clear();
  out.obstacle_info.clear();
  for (const auto& t : obstacle_tracker_.tracks()) {
    if (!t.confirmed) continue;
    out.obstacles.push_back(model::Obstacle{t.id, t.parts});
    ObstacleInfo info;
    info.id = t.id;
    info.hits = t.hits;
    info.seen_now = t.seen_now;
    info.map_confirmed = t.map_confirmed;
    info.last_seen_ns = t.last_seen_ns;
    info.first_seen_ns = t.first_seen_ns;
    info.confirmed_ns = t.confirmed_ns;
    info.support_surface = t.support_surface;
    out.obstacle_info.push_back(info);
  }
  const ConfirmationStats& cs = obstacle_tracker_.confirmation();
  out.confirmations = cs.confirmed;
  out.confirmation_latency_sum_s = cs.latency_sum_s;
  out.confirmation_latency_max_s = cs.latency_max_s;
  out.surfaces.clear();
  for (const auto& t : surface_tracker_.tracks())
    if (surface_tracker_.confirmed(t)) out.surfaces.push_back(t.surface);
  const auto t6 = Clock::now();
  out.timing.project = ms(t0, t1);
  out.timing.normals = ms(t1, t2);
  out.timing.surfaces = ms(t2, t3);
  out.timing.obstacles = ms(t3, t4);
  out.timing.fit = ms(t4, t5);
  out.timing.tracking = ms(t5, t6);
  out.timing.total = ms(t0, t6);
  return FrameStatus::Ok;
}

// ---- FrameSlot ----------------------------------------------------------------------------------

void FrameSlot::push(RgbdFrame& frame) {
  {
    std::lock_guard<std::mutex> lk(m_);
    if (closed_) return;
    if (full_) ++dropped_;
    std::swap(frame_, frame);
    full_ = true;
    ++pushed_;
  }
  cv_.notify_one();
}

bool FrameSlot::pop(RgbdFrame& out, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(m_);
  if (!cv_.wait_for(lk, timeout, [&] { return full_ || closed_; })) return false;
  if (!full_) return false;
  std::swap(out, frame_);
  full_ = false;
  return true;
}

void FrameSlot::close() {
  {
    std::lock_guard<std::mutex> lk(m_);
    closed_ = true;
  }
  cv_.notify_all();
}

bool FrameSlot::closed() const {
  std::lock_guard<std::mutex> lk(m_);
  return closed_;
}

std::uint64_t FrameSlot::pushed() const {
  std::lock_guard<std::mutex> lk(m_);
  return pushed_;
}

std::uint64_t FrameSlot::dropped() const {
  std::lock_guard<std::mutex> lk(m_);
  return dropped_;
}

// ---- PerceptionRunner ---------------------------------------------------------------------------

PerceptionRunner::PerceptionRunner(Pipeline& pipeline, SnapshotChannel& out) : pipeline_(pipeline), out_(out) {}

PerceptionRunner::~PerceptionRunner() { stop(); }

void PerceptionRunner::start() {
  if (thread_.joinable()) return;
  thread_ = std::thread([this] { run(); });
}

void PerceptionRunner::stop() {
  slot_.close();
  if (thread_.joinable()) thread_.join();
}

void PerceptionRunner::run() {
  RgbdFrame frame;
  while (true) {
    if (!slot_.pop(frame, std::chrono::milliseconds(100))) {
      if (slot_.closed()) return;
      continue;
    }
    auto snap = std::make_shared<WorldSnapshot>();
    if (pipeline_.process(frame, *snap) == FrameStatus::Ok) {
      out_.publish(std::move(snap));
      ++processed_;
    } else {
      ++skipped_;
    }
  }
}

}  // namespace overstep::perception
