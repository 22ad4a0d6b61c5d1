#include "overstep/runtime/world_feed.hpp"

#include <cmath>

#include "overstep/planning/zmp.hpp"

namespace overstep::runtime {

bool WorldFeed::update(WalkPipeline& pipeline) {
  model::WorldSnapshotPtr s = channel_->latest();
  if (!s || (in_use_ && s->version == in_use_->version)) {
    pipeline.flushWorld();
    return false;
  }
  in_use_ = std::move(s);
  pipeline.setWorld(worldFromSnapshot(*in_use_));
  ++updates_;
  return true;
}

bool footholdObserved(const World& world, const planning::FootGeometry& foot, const planning::Foothold& f,
                      double tolerance) {
  std::vector<Eigen::Vector2d> pts = planning::solePolygon(foot, f);
  pts.push_back(f.position.head<2>());
  for (const model::StepSurface& s : world.surfaces) {
    if (s.polygon.size() < 3 || std::abs(s.normal.z()) < 1e-6) continue;
    std::vector<Eigen::Vector2d> poly;
    poly.reserve(s.polygon.size());
    for (const auto& v : s.polygon) poly.emplace_back(v.x(), v.y());
    bool all = true;
    for (const auto& p : pts) {
      // Height of the surface's plane under p.
      const double z = (s.offset - s.normal.x() * p.x() - s.normal.y() * p.y()) / s.normal.z();
      if (std::abs(z - f.position.z()) > tolerance || planning::polygonMargin(poly, p) < -1e-9) {
        all = false;
        break;
      }
    }
    if (all) return true;
  }
  return false;
}

}  // namespace overstep::runtime
