#include "overstep/perception/tracking.hpp"

#include "overstep/perception/ssv_fit.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>

namespace overstep::perception {

namespace {
bool boxesOverlap(const Eigen::Vector3d& alo, const Eigen::Vector3d& ahi, const Eigen::Vector3d& blo,
                  const Eigen::Vector3d& bhi, double grow) {
  for (int k = 0; k < 3; ++k)
    if (alo[k] - grow > bhi[k] || blo[k] - grow > ahi[k]) return false;
  return true;
}
}  // namespace

ObstacleTracker::ObstacleTracker(TrackingParams p) : p_(p) {}

bool ObstacleTracker::lookedAt(const ObstacleTrack& t, const OrganizedCloud& c) const {
  // The camera looked at the track when its centre projects into the image and the measured
  // depth there is not in front of it (not occluded).
  float u, v, z;
  if (!c.project(t.centroid.cast<float>(), u, v, z)) return false;
  const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(v));
  if (iu < 1 || iv < 1 || iu >= c.width - 1 || iv >= c.height - 1) return false;
  const double size = 0.5 * (t.hi - t.lo).norm();
  int looked = 0, votes = 0;
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const float d = c.depth[c.index(iu + du, iv + dv)];
      if (d <= 0) continue;
      ++votes;
      if (d >= z - size - 0.05) ++looked;
    }
  return votes > 0 && 2 * looked > votes;
}

void ObstacleTracker::confirm(ObstacleTrack& t, std::int64_t stamp) {
  if (t.confirmed) return;
  t.confirmed = true;
  t.confirmed_ns = stamp;
  const double lat = 1e-9 * static_cast<double>(stamp - t.first_seen_ns);
  ++confirmation_.confirmed;
  confirmation_.latency_sum_s += lat;
  confirmation_.latency_max_s = std::max(confirmation_.latency_max_s, lat);
  confirmation_.latency_last_s = lat;
}

bool ObstacleTracker::keepParts(ObstacleTrack& tr, const Detection& d) {
  if (!p_.keep_parts || tr.parts.empty() || !d.observed || d.observed->empty()) return false;
  double v_new = 0, v_kept = 0;
  for (const auto& s : d.parts) v_new += ssvVolume(s);
  kept_ = tr.parts;
  // Every new point inside the kept parts; one just outside grows its nearest part. The part that
  // held the previous point is tried first (neighbouring points, the same part).
  std::size_t last = 0;
  for (const auto& xf : *d.observed) {
    const Eigen::Vector3d x = xf.cast<double>();
    if (skeletonDistance(kept_[last], x) <= kept_[last].radius) continue;
    double worst = 1e300;
    std::size_t arg = 0;
    bool inside = false;
    for (std::size_t k = 0; k < kept_.size(); ++k) {
      const double e = skeletonDistance(kept_[k], x) - kept_[k].radius;
      if (e <= 0) {
        inside = true;
        last = k;
        break;
      }
      if (e < worst) { worst = e; arg = k; }
    }
    if (!inside) {
      kept_[arg].radius += worst + 1e-6;
      last = arg;
    }
  }
  for (const auto& s : kept_) v_kept += ssvVolume(s);
  if (v_kept > (1.0 + p_.keep_volume_slack) * v_new) return false;
  tr.parts.swap(kept_);
  return true;
}

void ObstacleTracker::update(std::vector<Detection>& dets, std::int64_t stamp, const OrganizedCloud* view,
                             const std::vector<std::uint32_t>& support_ids) {
  std::vector<std::tuple<double, std::size_t, std::size_t>> pairs;
  for (std::size_t d = 0; d < dets.size(); ++d)
    for (std::size_t t = 0; t < tracks_.size(); ++t) {
      const double dist = (dets[d].centroid - tracks_[t].centroid).norm();
      if (dist > p_.max_centroid_distance) continue;
      if (!boxesOverlap(dets[d].lo, dets[d].hi, tracks_[t].lo, tracks_[t].hi, p_.gate)) continue;
      pairs.emplace_back(dist, d, t);
    }
  std::sort(pairs.begin(), pairs.end());
  std::vector<char> dused(dets.size(), 0), tused(tracks_.size(), 0);
  for (auto& tr : tracks_) tr.seen_now = false;
  for (const auto& [dist, d, t] : pairs) {
    if (dused[d] || tused[t]) continue;
    dused[d] = tused[t] = 1;
    ObstacleTrack& tr = tracks_[t];
    if (!keepParts(tr, dets[d])) {
      tr.parts = dets[d].parts;
      ++tr.refits;
    }
    tr.centroid = dets[d].centroid;
    tr.lo = dets[d].lo;
    tr.hi = dets[d].hi;
    ++tr.hits;
    tr.misses = 0;
    tr.seen_now = true;
    tr.last_seen_ns = stamp;
    if (static_cast<int>(tr.hits) >= p_.confirm_hits) confirm(tr, stamp);
    tr.support_surface = dets[d].support >= 0 && static_cast<std::size_t>(dets[d].support) < support_ids.size()
                             ? static_cast<std::int32_t>(support_ids[static_cast<std::size_t>(dets[d].support)])
                             : -1;
    dets[d].track_id = tr.id;
  }
  for (std::size_t t = 0; t < tracks_.size(); ++t) {
    if (tused[t]) continue;
    if (view && lookedAt(tracks_[t], *view)) ++tracks_[t].misses;
  }
  for (std::size_t d = 0; d < dets.size(); ++d) {
    if (dused[d]) continue;
    ObstacleTrack tr;
    tr.id = next_id_++;
    tr.parts = dets[d].parts;
    tr.centroid = dets[d].centroid;
    tr.lo = dets[d].lo;
    tr.hi = dets[d].hi;
    tr.hits = 1;
    tr.seen_now = true;
    tr.first_seen_ns = tr.last_seen_ns = stamp;
    if (p_.confirm_hits <= 1) confirm(tr, stamp);
    tr.support_surface = dets[d].support >= 0 && static_cast<std::size_t>(dets[d].support) < support_ids.size()
                             ? static_cast<std::int32_t>(support_ids[static_cast<std::size_t>(dets[d].support)])
                             : -1;
    dets[d].track_id = tr.id;
    tracks_.push_back(std::move(tr));
  }
  // A track not seen now whose centre lies inside a track seen now is a stale duplicate (the
  // object was split differently, or seen from elsewhere): the seen one supersedes it.
  std::vector<char> superseded(tracks_.size(), 0);
  for (std::size_t a = 0; a < tracks_.size(); ++a) {
    if (tracks_[a].seen_now) continue;
    for (std::size_t b = 0; b < tracks_.size(); ++b)
      if (tracks_[b].seen_now && enclosed(tracks_[b].parts, tracks_[a].centroid, p_.gate * 0.5)) {
        superseded[a] = 1;
        break;
      }
  }
  for (std::size_t a = tracks_.size(); a-- > 0;)
    if (superseded[a]) tracks_.erase(tracks_.begin() + static_cast<std::ptrdiff_t>(a));
  const std::int64_t max_age = static_cast<std::int64_t>(p_.max_age_s * 1e9);
  std::erase_if(tracks_, [&](const ObstacleTrack& t) {
    const int limit = t.confirmed ? p_.max_misses : p_.tentative_max_misses;
    return static_cast<int>(t.misses) >= limit || stamp - t.last_seen_ns > max_age;
  });
}

void ObstacleTracker::applyMap(std::uint32_t id, bool occupied, bool seen_free, std::int64_t map_stamp_ns) {
  for (std::size_t k = 0; k < tracks_.size(); ++k) {
    if (tracks_[k].id != id) continue;
    tracks_[k].map_confirmed = occupied;
    if (seen_free && !occupied && !tracks_[k].seen_now && map_stamp_ns > tracks_[k].last_seen_ns) tracks_.erase(tracks_.begin() + static_cast<std::ptrdiff_t>(k));
    return;
  }
}

SurfaceTracker::SurfaceTracker(TrackingParams p) : p_(p) {}

void SurfaceTracker::update(std::vector<SurfaceRegion>& regions, std::int64_t stamp) {
  const double cos_a = std::cos(p_.surface_angle_deg * M_PI / 180.0);
  std::vector<std::tuple<double, std::size_t, std::size_t>> pairs;
  for (std::size_t r = 0; r < regions.size(); ++r) {
    const SurfaceRegion& R = regions[r];
    for (std::size_t t = 0; t < tracks_.size(); ++t) {
      const model::StepSurface& S = tracks_[t].surface;
      if (R.normal.dot(S.normal) < cos_a) continue;
      const double hs = (S.offset - S.normal.x() * R.centroid.x() - S.normal.y() * R.centroid.y()) / S.normal.z();
      const double dh = std::fabs(hs - R.centroid.z());
      if (dh > p_.surface_offset) continue;
      std::vector<Eigen::Vector2d> poly;
      for (const auto& v : S.polygon) poly.emplace_back(v.x(), v.y());
      double gap = 1e9;
      for (const auto& q : R.polygon2d) gap = std::min(gap, convexOutsideDistance(poly, q));
      for (const auto& q : poly) gap = std::min(gap, convexOutsideDistance(R.polygon2d, q));
      if (gap > p_.surface_gap) continue;
      double overlap = convexIntersectionArea(R.polygon2d, poly);
      // Prefer overlapping, level-matched tracks.
      pairs.emplace_back(dh - 1e-3 * overlap, r, t);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<char> rused(regions.size(), 0), tused(tracks_.size(), 0);
  for (auto& t : tracks_) t.seen_now = false;
  auto assign = [&](SurfaceTrack& t, const SurfaceRegion& r) {
    t.surface.normal = r.normal;
    t.surface.offset = r.offset;
    t.surface.polygon = r.polygon;
    t.surface.height_sigma = r.height_sigma;
    t.seen_now = true;
    t.last_seen_ns = stamp;
    ++t.hits;
  };
  for (const auto& [cost, r, t] : pairs) {
    if (rused[r] || tused[t]) continue;
    rused[r] = tused[t] = 1;
    assign(tracks_[t], regions[r]);
    regions[r].id = tracks_[t].surface.id;
  }
  // New surfaces, largest first, so that the floor seen in the first frame gets the first id.
  std::vector<std::size_t> order;
  for (std::size_t r = 0; r < regions.size(); ++r)
    if (!rused[r]) order.push_back(r);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return regions[a].area > regions[b].area; });
  for (std::size_t r : order) {
    SurfaceTrack t;
    t.surface.id = next_id_++;
    assign(t, regions[r]);
    regions[r].id = t.surface.id;
    tracks_.push_back(std::move(t));
  }
  const std::int64_t max_age = static_cast<std::int64_t>(p_.surface_max_age_s * 1e9);
  std::erase_if(tracks_, [&](const SurfaceTrack& t) {
    return stamp - t.last_seen_ns > max_age || (!t.seen_now && static_cast<int>(t.hits) < p_.surface_confirm_hits);
  });
}

}  // namespace overstep::perception
