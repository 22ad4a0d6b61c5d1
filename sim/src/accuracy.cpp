#include "overstep/sim/accuracy.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "overstep/model/geometry.hpp"

namespace overstep::sim {

using model::CameraIntrinsics;
using model::convexIntersectionArea;
using model::polygonArea;
using model::RgbdFrame;

namespace {
std::vector<Eigen::Vector2d> xy(const std::vector<Eigen::Vector3d>& poly) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& v : poly) out.emplace_back(v.x(), v.y());
  if (polygonArea(out) < 0) std::reverse(out.begin(), out.end());
  return out;
}
double heightAt(const model::StepSurface& s, double x, double y) {
  return (s.offset - s.normal.x() * x - s.normal.y() * y) / s.normal.z();
}
}  // namespace

double ObjectStats::volumeSpread() const {
  if (volume_ratios.size() < 2) return 0.0;
  std::vector<double> v = volume_ratios;
  std::sort(v.begin(), v.end());
  const double med = v[v.size() / 2];
  return med > 0 ? (v.back() - v.front()) / med : 0.0;
}

double AccuracyReport::enclosureAfterConfirmation() const {
  std::uint64_t p = 0, e = 0;
  for (const auto& o : objects) { p += o.points_after; e += o.enclosed_after; }
  return p ? static_cast<double>(e) / static_cast<double>(p) : 1.0;
}

double AccuracyReport::detectionAfterConfirmation() const {
  int r = 0, d = 0;
  for (const auto& o : objects) { r += o.required_after; d += o.detected_after; }
  return r ? static_cast<double>(d) / r : 1.0;
}

std::vector<double> AccuracyReport::latencies() const {
  std::vector<double> v;
  for (const auto& o : objects)
    if (o.latencyS() >= 0) v.push_back(o.latencyS());
  std::sort(v.begin(), v.end());
  return v;
}

double AccuracyReport::volumeRatio(const std::string& kind) const {
  auto it = volume_ratio_by_kind.find(kind);
  return it == volume_ratio_by_kind.end() || it->second.second == 0 ? 0.0 : it->second.first / it->second.second;
}

std::string AccuracyReport::summary(const std::string& label) const {
  std::ostringstream os;
  char buf[512];
  // A rate over nothing measured is "n/a", never 100 %.
  auto pct = [](bool measured, double rate) {
    if (!measured) return std::string("n/a");
    char b[32];
    std::snprintf(b, sizeof b, "%.1f %%", 100 * rate);
    return std::string(b);
  };
  auto pct2 = [](bool measured, double rate) {
    if (!measured) return std::string("n/a");
    char b[32];
    std::snprintf(b, sizeof b, "%.2f %%", 100 * rate);
    return std::string(b);
  };
  std::snprintf(buf, sizeof buf,
                "%s: frames %d | detected %d/%d (%s) | points enclosed %s of %llu | phantoms %d | "
                "id kept %s of %d pairs\n",
                label.c_str(), frames, detected, required, pct(required > 0, detectionRate()).c_str(),
                pct2(points > 0, enclosureRate()).c_str(), static_cast<unsigned long long>(points), phantoms,
                pct(id_pairs > 0, idStability()).c_str(), id_pairs);
  os << buf;
  std::snprintf(buf, sizeof buf,
                "%s: surfaces: height error max %.1f mm mean %.1f mm, normal error max %.2f deg (%d samples); "
                "polygon IoU min %.3f mean %.3f (%d in full view)\n",
                label.c_str(), 1e3 * max_height_error, 1e3 * mean_height_error, max_normal_error_deg,
                surface_samples, iou_samples ? min_iou : 0.0, mean_iou, iou_samples);
  os << buf;
  {
    std::uint64_t pb = 0, eb = 0, pa = 0, ea = 0;
    int never = 0, in_view = 0;
    for (const auto& o : objects) {
      pb += o.points_before; eb += o.enclosed_before; pa += o.points_after; ea += o.enclosed_after;
      if (o.first_in_view_ns >= 0) { ++in_view; if (!o.confirmed()) ++never; }
    }
    const std::vector<double> lat = latencies();
    std::snprintf(buf, sizeof buf,
                  "%s: after confirmation: detected %s, points enclosed %s of %llu | before: enclosed %s "
                  "of %llu | latency first view -> published: median %.0f ms, max %.0f ms (%zu objects; %d of %d in "
                  "view never published) | phantom frames %.1f per 100\n",
                  label.c_str(), pct(required > 0, detectionAfterConfirmation()).c_str(),
                  pct2(pa > 0, pa ? double(ea) / double(pa) : 0.0).c_str(), static_cast<unsigned long long>(pa),
                  pct2(pb > 0, pb ? double(eb) / double(pb) : 0.0).c_str(),
                  static_cast<unsigned long long>(pb), lat.empty() ? 0.0 : 1e3 * lat[lat.size() / 2],
                  lat.empty() ? 0.0 : 1e3 * lat.back(), lat.size(), never, in_view, phantomFramesPer100());
    os << buf;
  }
  os << label << ": SSV volume spread (max-min)/median per object:";
  for (const auto& o : objects)
    if (o.volume_ratios.size() >= 2) {
      std::snprintf(buf, sizeof buf, " %s %.0f%%", o.name.c_str(), 100 * o.volumeSpread());
      os << buf;
    }
  os << "\n";
  os << label << ": SSV/true volume by kind:";
  for (const auto& [k, v] : volume_ratio_by_kind)
    if (v.second) {
      std::snprintf(buf, sizeof buf, " %s %.2f (n=%d)", k.c_str(), v.first / v.second, v.second);
      os << buf;
    }
  os << "\n";
  return os.str();
}

std::string AccuracyReport::objectLines(const std::string& label) const {
  std::ostringstream os;
  char buf[512];
  auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  for (const auto& o : objects) {
    if (o.first_in_view_ns < 0) continue;
    if (!o.confirmed()) {
      std::snprintf(buf, sizeof buf, "%s: %-12s %-9s never published (%llu points in view, %llu enclosed)\n", label.c_str(),
                    o.name.c_str(), toString(o.kind), static_cast<unsigned long long>(o.points_before),
                    static_cast<unsigned long long>(o.enclosed_before));
      os << buf;
      continue;
    }
    std::snprintf(buf, sizeof buf,
                  "%s: %-12s %-9s latency %4.0f ms | after: detected %d/%d, enclosed %.2f %% of %llu | before: "
                  "enclosed %llu of %llu | volume x%.2f, spread %.0f %%, step median %.1f %%\n",
                  label.c_str(), o.name.c_str(), toString(o.kind), 1e3 * o.latencyS(), o.detected_after,
                  o.required_after, o.points_after ? 100.0 * static_cast<double>(o.enclosed_after) / static_cast<double>(o.points_after) : 100.0,
                  static_cast<unsigned long long>(o.points_after), static_cast<unsigned long long>(o.enclosed_before),
                  static_cast<unsigned long long>(o.points_before), median(o.volume_ratios), 100 * o.volumeSpread(),
                  100 * median(o.volume_steps));
    os << buf;
  }
  return os.str();
}

AccuracyEvaluator::AccuracyEvaluator(const Scene& scene, AccuracyParams p)
    : scene_(scene), p_(p), truth_(scene.objectTruth()), true_surfaces_(scene.stepSurfaces()) {
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const TriangleMesh m = scene.objectMesh(i);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
    for (const auto& v : m.vertices) { lo = lo.cwiseMin(v); hi = hi.cwiseMax(v); }
    boxes_.push_back({lo, hi});
    ObjectStats st;
    st.name = scene.objects[i].name;
    st.kind = scene.objects[i].kind;
    st.true_volume = i < truth_.size() ? truth_[i].volume : 0.0;
    report_.objects.push_back(st);
  }
}

void AccuracyEvaluator::addFrame(const RgbdFrame& f, const std::vector<model::Obstacle>& obstacles,
                                 const std::vector<model::StepSurface>& surfaces) {
  ++report_.frames;
  const std::size_t nobj = scene_.objects.size();
  const CameraIntrinsics& k = f.intrinsics;
  const Eigen::Vector3d cam = f.world_T_camera.translation();
  std::vector<model::Ssv> all;
  for (const auto& o : obstacles) all.insert(all.end(), o.parts.begin(), o.parts.end());
  // Observed points per object, and which obstacle encloses each.
  std::vector<int> observed(nobj, 0), covered(nobj, 0), seen(nobj, 0);
  std::vector<double> nearest(nobj, 1e300);
  std::vector<std::map<std::uint32_t, int>> votes(nobj);
  const double floor_z = scene_.floor.z;
  const int s = std::max(1, p_.stride);
  for (int v = 0; v < k.height; v += s)
    for (int u = 0; u < k.width; u += s) {
      const double z = f.depth[static_cast<std::size_t>(v) * k.width + u] / RgbdFrame::kDepthScale;
      if (z <= 0) continue;
      const Eigen::Vector3d x = f.world_T_camera * Eigen::Vector3d((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      if (x.z() - floor_z < p_.min_point_height) continue;
      const double sigma = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
      const double tol = p_.attribution_tolerance + 3 * sigma;
      for (std::size_t i = 0; i < nobj; ++i) {
        const auto& b = boxes_[i];
        if ((x.array() < b[0].array() - tol).any() || (x.array() > b[1].array() + tol).any()) continue;
        if (!scene_.insideObject(i, x, tol)) continue;
        const double d = (x - cam).norm();
        nearest[i] = std::min(nearest[i], d);
        if (d <= p_.view_range) ++seen[i];
        if (d > p_.max_distance) break;
        ++observed[i];
        ++report_.points;
        bool in = false;
        for (const auto& o : obstacles) {
          if (enclosed(o.parts, x)) {
            ++votes[i][o.id];
            in = true;
            break;
          }
        }
        if (in) { ++report_.enclosed; ++covered[i]; }
        ObjectStats& os = report_.objects[i];
        if (os.confirmed()) { ++os.points_after; os.enclosed_after += in; }
        else { ++os.points_before; os.enclosed_before += in; }
        break;
      }
    }
  for (std::size_t i = 0; i < nobj; ++i) {
    ObjectStats& st = report_.objects[i];
    const double height = i < truth_.size() ? truth_[i].height : 0.0;
    const bool required = height >= p_.min_height && observed[i] >= p_.min_observed && nearest[i] <= p_.max_distance;
    bool detected = false;
    std::uint32_t id = 0;
    if (observed[i] > 0 && 2 * covered[i] >= observed[i]) {
      detected = true;
      int best = 0;
      for (const auto& [oid, n] : votes[i])
        if (n > best) { best = n; id = oid; }
    }
    // In view: enough of it observed within the pipeline's range (the latency counts from here).
    if (height >= p_.min_height && seen[i] >= p_.min_observed && st.first_in_view_ns < 0) st.first_in_view_ns = f.stamp_ns;
    if (detected && !st.confirmed()) {
      if (st.first_in_view_ns < 0) st.first_in_view_ns = f.stamp_ns;  // seen (not required) and detected
      st.first_detected_ns = f.stamp_ns;
      // This frame's points counted as "before"; they belong after (the object is published).
      st.points_after += static_cast<std::uint64_t>(observed[i]);
      st.enclosed_after += static_cast<std::uint64_t>(covered[i]);
      st.points_before -= static_cast<std::uint64_t>(observed[i]);
      st.enclosed_before -= static_cast<std::uint64_t>(covered[i]);
    }
    if (required) {
      ++st.frames_required;
      ++report_.required;
      if (detected) { ++st.frames_detected; ++report_.detected; }
      if (st.confirmed()) { ++st.required_after; st.detected_after += detected; }
    }
    if (detected) {
      if (st.last_detected) {
        ++st.id_pairs;
        ++report_.id_pairs;
        if (st.last_id == id) { ++st.id_kept; ++report_.id_kept; }
      }
      for (const auto& o : obstacles)
        if (o.id == id && st.true_volume > 0) {
          double vol = 0;
          for (const auto& part : o.parts) vol += ssvVolume(part);
          if (st.last_detected && st.last_id == id && !st.volume_ratios.empty() && st.volume_ratios.back() > 0)
            st.volume_steps.push_back(std::fabs(vol / st.true_volume - st.volume_ratios.back()) / st.volume_ratios.back());
          st.volume_ratio_sum += vol / st.true_volume;
          st.volume_ratios.push_back(vol / st.true_volume);
          ++st.volume_samples;
          auto& kv = report_.volume_ratio_by_kind[toString(st.kind)];
          kv.first += vol / st.true_volume;
          ++kv.second;
        }
    }
    st.last_detected = detected;
    st.last_id = id;
  }
  // Phantoms: obstacles not near any object.
  const int phantoms_before = report_.phantoms;
  for (const auto& o : obstacles) {
    bool near = false;
    for (const auto& part : o.parts) {
      for (std::size_t i = 0; i < nobj && !near; ++i)
        for (int q = 0; q < part.pointCount() && !near; ++q)
          if (scene_.insideObject(i, part.p[static_cast<std::size_t>(q)], part.radius + p_.phantom_tolerance)) near = true;
      if (near) break;
    }
    if (!near) {
      ++report_.phantoms;
      if (report_.phantom_list.size() < 200) {
        PhantomInfo ph;
        ph.frame = report_.frames - 1;
        ph.id = o.id;
        ph.lo = Eigen::Vector3d::Constant(1e300);
        ph.hi = Eigen::Vector3d::Constant(-1e300);
        for (const auto& part : o.parts)
          for (int q = 0; q < part.pointCount(); ++q) {
            ph.lo = ph.lo.cwiseMin(part.p[static_cast<std::size_t>(q)] - Eigen::Vector3d::Constant(part.radius));
            ph.hi = ph.hi.cwiseMax(part.p[static_cast<std::size_t>(q)] + Eigen::Vector3d::Constant(part.radius));
          }
        ph.distance = (0.5 * (ph.lo + ph.hi) - cam).norm();
        report_.phantom_list.push_back(ph);
      }
    }
  }
  if (report_.phantoms > phantoms_before) ++report_.phantom_frames;
  // Surfaces. Each detected surface stands for the true surface nearest in height at its own
  // centroid among those its polygon overlaps (the floor polygon runs under a 3 cm board: it is
  // the floor, not the board's top 3 cm off).
  std::vector<int> stands_for(surfaces.size(), -1);
  for (std::size_t d = 0; d < surfaces.size(); ++d) {
    const auto& ds = surfaces[d];
    if (ds.polygon.size() < 3) continue;
    const std::vector<Eigen::Vector2d> dp = xy(ds.polygon);
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& q : dp) c += q;
    c /= static_cast<double>(dp.size());
    double best = 1e300;
    for (std::size_t t = 0; t < true_surfaces_.size(); ++t) {
      const auto& ts = true_surfaces_[t];
      if (ts.polygon.size() < 3 || convexIntersectionArea(dp, xy(ts.polygon)) <= 0) continue;
      const double dh = std::fabs(heightAt(ds, c.x(), c.y()) - heightAt(ts, c.x(), c.y()));
      if (dh < best) { best = dh; stands_for[d] = static_cast<int>(t); }
    }
  }
  for (std::size_t t = 0; t < true_surfaces_.size(); ++t) {
    const auto& ts = true_surfaces_[t];
    const std::vector<Eigen::Vector2d> tp = xy(ts.polygon);
    if (tp.size() < 3) continue;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& q : tp) c += q;
    c /= static_cast<double>(tp.size());
    const double th = heightAt(ts, c.x(), c.y());
    const model::StepSurface* best = nullptr;
    double best_dh = 0.05;
    for (std::size_t d = 0; d < surfaces.size(); ++d) {
      const auto& ds = surfaces[d];
      if (stands_for[d] != static_cast<int>(t)) continue;
      if (ds.polygon.size() < 3 || ds.normal.dot(ts.normal) < std::cos(10 * M_PI / 180)) continue;
      const double dh = std::fabs(heightAt(ds, c.x(), c.y()) - th);
      if (dh > best_dh) continue;
      if (convexIntersectionArea(xy(ds.polygon), tp) <= 0) continue;
      best = &ds;
      best_dh = dh;
    }
    if (!best) continue;
    ++report_.surface_samples;
    report_.max_height_error = std::max(report_.max_height_error, best_dh);
    height_error_sum_ += best_dh;
    report_.mean_height_error = height_error_sum_ / report_.surface_samples;
    const double ang = std::acos(std::clamp(best->normal.dot(ts.normal), -1.0, 1.0)) * 180 / M_PI;
    report_.max_normal_error_deg = std::max(report_.max_normal_error_deg, ang);
    // IoU when the true polygon is entirely in the image and within range.
    bool in_view = true;
    const Eigen::Isometry3d inv = f.world_T_camera.inverse();
    for (const auto& v : ts.polygon) {
      const Eigen::Vector3d q = inv * v;
      if (q.z() <= 0.3 || q.norm() > 3.5) { in_view = false; break; }
      const double u = k.fx * q.x() / q.z() + k.cx, vv = k.fy * q.y() / q.z() + k.cy;
      if (u < 2 || vv < 2 || u > k.width - 3 || vv > k.height - 3) { in_view = false; break; }
    }
    if (in_view) {
      const std::vector<Eigen::Vector2d> dp = xy(best->polygon);
      const double inter = convexIntersectionArea(dp, tp);
      const double iou = inter / (std::fabs(polygonArea(dp)) + std::fabs(polygonArea(tp)) - inter);
      ++report_.iou_samples;
      iou_sum_ += iou;
      report_.mean_iou = iou_sum_ / report_.iou_samples;
      report_.min_iou = std::min(report_.min_iou, iou);
    }
  }
}

}  // namespace overstep::sim
