#include "overstep/runtime/world_feed.hpp"

#include <cmath>

#include "overstep/planning/zmp.hpp"

namespace overstep::runtime {

namespace {
bool sameStance(const planning::Stance& a, const planning::Stance& b) {
  return a.left.position == b.left.position && a.right.position == b.right.position && a.left.yaw == b.left.yaw &&
         a.right.yaw == b.right.yaw;
}
}  // namespace

bool WorldFeed::update(WalkPipeline& pipeline, const planning::Stance& stance) {
  model::WorldSnapshotPtr s = channel_->latest();
  const bool new_snapshot = s && (!in_use_ || s->version != in_use_->version);
  const bool new_stance = !have_stance_ || !sameStance(stance, stance_);
  if (!s || (!new_snapshot && !new_stance)) {
    pipeline.flushWorld();
    return false;
  }
  if (new_snapshot) {
    in_use_ = std::move(s);
    // Everything perception has published as a surface so far (its polygons follow the view).
    for (const auto& surface : in_use_->surfaces) seen_.surfaces.push_back(surface);
    constexpr std::size_t kKept = 4000;
    if (seen_.surfaces.size() > kKept)
      seen_.surfaces.erase(seen_.surfaces.begin(), seen_.surfaces.begin() + static_cast<std::ptrdiff_t>(seen_.surfaces.size() - kKept));
  }
  stance_ = stance;
  have_stance_ = true;
  pipeline.setWorld(worldFromSnapshot(*in_use_, stance, pipeline.walkingConfig().foot));
  ++updates_;
  return true;
}

bool WorldFeed::observed(const planning::FootGeometry& foot, const planning::Foothold& f) const {
  return footholdObserved(seen_, foot, f);
}

bool footholdObserved(const World& world, const planning::FootGeometry& foot, const planning::Foothold& f,
                      double tolerance) {
  std::vector<Eigen::Vector2d> pts = planning::solePolygon(foot, f);
  pts.push_back(f.position.head<2>());
  std::vector<Eigen::Vector2d> poly;
  for (const auto& p : pts) {
    bool on = false;
    for (const model::StepSurface& s : world.surfaces) {
      if (s.polygon.size() < 3 || std::abs(s.normal.z()) < 1e-6) continue;
      // Height of the surface's plane under p.
      const double z = (s.offset - s.normal.x() * p.x() - s.normal.y() * p.y()) / s.normal.z();
      if (std::abs(z - f.position.z()) > tolerance) continue;
      poly.clear();
      for (const auto& v : s.polygon) poly.emplace_back(v.x(), v.y());
      if (planning::polygonMargin(poly, p) >= -1e-9) {
        on = true;
        break;
      }
    }
    if (!on) return false;
  }
  return true;
}

}  // namespace overstep::runtime
