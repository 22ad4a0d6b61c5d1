#include "overstep/perception/tracking.hpp"

#include "overstep/perception/ssv_fit.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>
#include <unordered_set>

namespace overstep::perception {

namespace {
bool boxesOverlap(const Eigen::Vector3d& alo, const Eigen::Vector3d& ahi, const Eigen::Vector3d& blo,
                  const Eigen::Vector3d& bhi, double grow) {
  for (int k = 0; k < 3; ++k)
    if (alo[k] - grow > bhi[k] || blo[k] - grow > ahi[k]) return false;
  return true;
}
// Whether any of the points lies within `border` grid cells of the image's edge (or outside it):
// what they are part of may continue out of the field of view.
template <class Points>
bool reachesBorder(const Points& pts, const OrganizedCloud& view, int border) {
  for (const auto& x : pts)
    if (!view.inView(x.template cast<float>(), border)) return true;
  return false;
}
// Box a inside box b grown by `grow`.
bool boxInside(const Eigen::Vector3d& alo, const Eigen::Vector3d& ahi, const Eigen::Vector3d& blo,
               const Eigen::Vector3d& bhi, double grow) {
  for (int k = 0; k < 3; ++k)
    if (alo[k] < blo[k] - grow || ahi[k] > bhi[k] + grow) return false;
  return true;
}
}  // namespace

ObstacleTracker::ObstacleTracker(TrackingParams p) : p_(p) {}

bool ObstacleTracker::lookedAt(const ObstacleTrack& t, const OrganizedCloud& c) const {
  // The camera looked at the track when its centre projects into the image and the measured
  // depth there is not in front of it (not occluded), and, for a published track, when all of
  // its box is in the field of view: an obstacle leaving the image (below the head camera as the
  // robot walks up to it) is seen as a sliver too small to detect, which is no evidence it is gone.
  if (!c.sees(t.centroid.cast<float>(), static_cast<float>(0.5 * (t.hi - t.lo).norm() + 0.05))) return false;
  if (!t.confirmed) return true;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d corner((k & 1) ? t.hi.x() : t.lo.x(), (k & 2) ? t.hi.y() : t.lo.y(), (k & 4) ? t.hi.z() : t.lo.z());
    if (!c.inView(corner.cast<float>(), 0)) return false;
  }
  return true;
}

void ObstacleTracker::remember(ObstacleTrack& t, const std::vector<Eigen::Vector3f>& observed,
                              const std::vector<Eigen::Vector3f>& unseen) {
  // Thinned on a grid: one point per memory_cell cube, the newest first.
  memory_cells_.clear();
  t.memory.clear();
  const double cell = std::max(1e-3, p_.memory_cell);
  auto add = [&](const Eigen::Vector3f& x) {
    const std::int64_t kx = static_cast<std::int64_t>(std::floor(x.x() / cell)) & 0x1fffff;
    const std::int64_t ky = static_cast<std::int64_t>(std::floor(x.y() / cell)) & 0x1fffff;
    const std::int64_t kz = static_cast<std::int64_t>(std::floor(x.z() / cell)) & 0x1fffff;
    if (memory_cells_.insert((kx << 42) | (ky << 21) | kz).second) t.memory.push_back(x);
  };
  for (const auto& x : observed) add(x);
  for (const auto& x : unseen) add(x);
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
  // Each point (observed, then the footprint) belongs to the kept part it lies deepest in, or
  // least outside of; a part needs the largest skeleton distance of its points. The part that
  // held the previous point is tried first (neighbouring points, the same part): a point inside
  // it by more than the radii's jitter stays with it.
  needed_.assign(kept_.size(), -1.0);
  dist_.resize(kept_.size());
  std::size_t last = 0;
  auto assign = [&](const Eigen::Vector3f& xf) {
    const Eigen::Vector3d x = xf.cast<double>();
    const double dl = skeletonDistance(kept_[last], x);
    if (dl <= 0.5 * kept_[last].radius) {
      needed_[last] = std::max(needed_[last], dl);
      return;
    }
    double best = 1e300, best_d = 0;
    std::size_t arg = 0;
    for (std::size_t k = 0; k < kept_.size(); ++k) {
      const double dk = k == last ? dl : skeletonDistance(kept_[k], x);
      dist_[k] = dk;
      if (dk - kept_[k].radius < best) {
        best = dk - kept_[k].radius;
        best_d = dk;
        arg = k;
      }
    }
    if (best > 0) {
      // Outside every kept part (noise at a silhouette, a grazing face): the part whose volume
      // grows least to hold it, not the nearest (a thin slab grown by centimetres doubles).
      double least = 1e300;
      for (std::size_t k = 0; k < kept_.size(); ++k) {
        const double now = std::max(kept_[k].radius, needed_[k]);
        if (dist_[k] <= now) {
          least = 0;
          arg = k;
          best_d = dist_[k];
          break;
        }
        model::Ssv grown = kept_[k];
        grown.radius = dist_[k];
        model::Ssv base = kept_[k];
        base.radius = now;
        const double dv = ssvVolume(grown) - ssvVolume(base);
        if (dv < least) {
          least = dv;
          arg = k;
          best_d = dist_[k];
        }
      }
    }
    needed_[arg] = std::max(needed_[arg], best_d);
    last = arg;
  };
  for (const auto& x : *d.observed) assign(x);
  if (d.footprint)
    for (const auto& x : *d.footprint) assign(x);
  for (std::size_t k = 0; k < kept_.size(); ++k) {
    if (needed_[k] < 0) continue;  // no point near it now (out of view, occluded): as it was
    const double need = needed_[k] + p_.keep_margin;
    double& r = kept_[k].radius;
    r = need >= r ? need : r - std::clamp(p_.keep_shrink, 0.0, 1.0) * (r - need);
  }
  for (const auto& s : kept_) v_kept += ssvVolume(s);
  if (v_kept > (1.0 + p_.keep_volume_slack) * v_new) return false;
  tr.parts.swap(kept_);
  return true;
}

void ObstacleTracker::update(std::vector<Detection>& dets, std::int64_t stamp, const OrganizedCloud* view,
                             const std::vector<std::uint32_t>& support_ids, const Refit* refit) {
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
  std::vector<std::vector<std::size_t>> of_track(tracks_.size());  // detections per track, primary first
  for (auto& tr : tracks_) tr.seen_now = false;
  for (const auto& [dist, d, t] : pairs) {
    if (dused[d] || tused[t]) continue;
    dused[d] = tused[t] = 1;
    of_track[t].push_back(d);
  }
  // One object seen as several clusters this frame (a box split at an edge, a bar broken by a
  // gap in the depth): a detection left over that lies inside the box a track had (grown by
  // split_gate) belongs to that track, not to a new one that would stay unpublished for its
  // first frames. Something next to it (floor noise behind a platform) is not inside: it gets
  // its own track and must be confirmed on its own.
  for (std::size_t d = 0; d < dets.size(); ++d) {
    if (dused[d] || p_.split_gate < 0) continue;
    double best = 1e300;
    std::size_t arg = tracks_.size();
    for (std::size_t t = 0; t < tracks_.size(); ++t) {
      if (!tused[t] || !boxInside(dets[d].lo, dets[d].hi, tracks_[t].lo, tracks_[t].hi, p_.split_gate)) continue;
      const double dist = (dets[d].centroid - tracks_[t].centroid).norm();
      if (dist < best) { best = dist; arg = t; }
    }
    if (arg == tracks_.size()) continue;
    dused[d] = 1;
    of_track[arg].push_back(d);
  }
  for (std::size_t t = 0; t < tracks_.size(); ++t) {
    if (of_track[t].empty()) continue;
    ObstacleTrack& tr = tracks_[t];
    const std::vector<std::size_t>& ds = of_track[t];
    // The detections of this track as one.
    Detection merged = dets[ds.front()];
    if (ds.size() > 1) {
      merged_points_.clear();
      merged_footprint_.clear();
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      std::size_t n = 0;
      for (std::size_t d : ds) {
        const Detection& x = dets[d];
        if (d != ds.front()) merged.parts.insert(merged.parts.end(), x.parts.begin(), x.parts.end());
        merged.lo = merged.lo.cwiseMin(x.lo);
        merged.hi = merged.hi.cwiseMax(x.hi);
        sum += x.centroid * static_cast<double>(std::max<std::size_t>(1, x.points));
        n += std::max<std::size_t>(1, x.points);
        if (x.observed) merged_points_.insert(merged_points_.end(), x.observed->begin(), x.observed->end());
        if (x.footprint) merged_footprint_.insert(merged_footprint_.end(), x.footprint->begin(), x.footprint->end());
      }
      merged.footprint = &merged_footprint_;
      merged.centroid = sum / static_cast<double>(n);
      merged.points = merged_points_.size();
      merged.observed = &merged_points_;
    }
    // What the camera saw of this track before and that is out of its field of view now is still
    // there: a partial view is no evidence that the rest is gone. Kept only while this frame's
    // detection reaches the image's edge (the object runs on out of the view; one wholly in view
    // is wholly seen, and remembered points out of view then belong to something else). The
    // remembered points get a fit of their own, added to this frame's, so the memory changes
    // neither the fit of what is in view (its frame, its splits) nor bridges it to what a wrong
    // association remembered (refitted together, the memory grew the SSVs, 60445e7). (Occluded or out-of-range parts are not kept this way: there a wrong association would be
    // remembered for good.)
    if (p_.keep_unseen_parts && view && refit && merged.observed) {
      unseen_.clear();
      if (reachesBorder(*merged.observed, *view, p_.view_border + 1))
        for (const auto& q : tr.memory)
          if (!view->inView(q, p_.view_border)) unseen_.push_back(q);
      remember(tr, *merged.observed, unseen_);
      if (!unseen_.empty()) {
        if (merged.observed != &merged_points_) merged_points_ = *merged.observed;
        merged_points_.insert(merged_points_.end(), unseen_.begin(), unseen_.end());
        merged.observed = &merged_points_;
        merged.points = merged_points_.size();
        (*refit)(unseen_, merged.support, merged.parts);
      }
    }
    if (!keepParts(tr, merged)) {
      tr.parts = merged.parts;
      ++tr.refits;
    }
    tr.centroid = merged.centroid;
    tr.lo = merged.lo;
    tr.hi = merged.hi;
    ++tr.hits;
    tr.misses = 0;
    tr.seen_now = true;
    tr.last_seen_ns = stamp;
    if (static_cast<int>(tr.hits) >= p_.confirm_hits) confirm(tr, stamp);
    tr.support_surface = merged.support >= 0 && static_cast<std::size_t>(merged.support) < support_ids.size()
                             ? static_cast<std::int32_t>(support_ids[static_cast<std::size_t>(merged.support)])
                             : -1;
    for (std::size_t d : ds) dets[d].track_id = tr.id;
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
    if (p_.keep_unseen_parts && view && refit && dets[d].observed) remember(tr, *dets[d].observed, {});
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

void SurfaceTracker::update(std::vector<SurfaceRegion>& regions, std::int64_t stamp, const OrganizedCloud* view) {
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
      // With the memory of what left the view, the track's vertices out of this frame's view
      // take the new region's plane: the region must lie at the track's level there (within
      // three of their height sigmas, at least 1 cm). A sliver of a surface at the image's edge
      // fits a plane that is poorly determined, and a neighbouring surface (the next platform, a
      // tread) lies at another level: either lifted a remembered footprint to a height it does
      // not have (a 6 cm platform published at 10.5 cm). Such a region is a surface of its own.
      if (p_.keep_unseen_surfaces && view && reachesBorder(R.polygon, *view, p_.view_border + 1)) {
        const double tol = std::max(0.01, 3.0 * std::max(R.height_sigma, S.height_sigma));
        bool level = true;
        for (const auto& q : S.polygon)
          if (!view->inView(q.cast<float>(), p_.view_border) && std::fabs(R.heightAt(q.x(), q.y()) - q.z()) > tol) {
            level = false;
            break;
          }
        if (!level) continue;
      }
      double overlap = convexIntersectionArea(R.polygon2d, poly);
      // Prefer overlapping, level-matched tracks.
      pairs.emplace_back(dh - 1e-3 * overlap, r, t);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<char> rused(regions.size(), 0), tused(tracks_.size(), 0);
  for (auto& t : tracks_) t.seen_now = false;
  auto assign = [&](SurfaceTrack& t, const SurfaceRegion& r) {
    // The old polygon's vertices out of this frame's field of view stay (the near edge of a
    // platform the robot walks up to leaves the image first): the hull of the new one and them.
    std::vector<Eigen::Vector2d> hull = r.polygon2d;
    const std::size_t fresh = hull.size();
    // Only while the new polygon reaches the image's edge: a surface wholly in view is wholly seen.
    if (p_.keep_unseen_surfaces && view && fresh >= 3 && reachesBorder(r.polygon, *view, p_.view_border + 1))
      for (const auto& q : t.surface.polygon)
        if (!view->inView(q.cast<float>(), p_.view_border)) hull.emplace_back(q.x(), q.y());
    t.surface.normal = r.normal;
    t.surface.offset = r.offset;
    if (hull.size() == fresh) {
      t.surface.polygon = r.polygon;
    } else {
      hull = convexHull2D(std::move(hull));
      t.surface.polygon.clear();
      for (const auto& q : hull) t.surface.polygon.emplace_back(q.x(), q.y(), r.heightAt(q.x(), q.y()));
    }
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
