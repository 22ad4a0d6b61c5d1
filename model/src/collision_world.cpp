// CollisionWorld: obstacles and step surfaces with FCL's dynamic AABB tree as the broadphase.
#include "overstep/model/collision_world.hpp"

#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/narrowphase/collision_object.h>

#include <algorithm>
#include <cmath>
#include <map>

namespace overstep::model {
namespace {

/// One broadphase leaf: an obstacle part and the FCL object carrying its AABB.
struct PartSlot {
  std::uint32_t obstacle_id = 0;
  std::uint32_t part = 0;
  const Ssv* ssv = nullptr;
  std::unique_ptr<fcl::CollisionObjectd> object;
};

struct Entry {
  Obstacle obstacle;
  std::vector<std::unique_ptr<PartSlot>> slots;
};

using Node = fcl::DynamicAABBTreeCollisionManagerd::DynamicAABBNode;

inline const PartSlot* slotOf(const Node* leaf) {
  const auto* obj = static_cast<const fcl::CollisionObjectd*>(leaf->data);
  return static_cast<const PartSlot*>(obj->getUserData());
}

inline bool overlaps(const fcl::AABBd& bv, const Vec3& lo, const Vec3& hi) {
  return !(bv.min_.x() > hi.x() || bv.max_.x() < lo.x() || bv.min_.y() > hi.y() ||
           bv.max_.y() < lo.y() || bv.min_.z() > hi.z() || bv.max_.z() < lo.z());
}

/// Euclidean distance between the box bv and [lo, hi] (0 when they overlap).
inline double boxDistance(const fcl::AABBd& bv, const Vec3& lo, const Vec3& hi) {
  double s = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double g = std::max({0.0, bv.min_[i] - hi[i], lo[i] - bv.max_[i]});
    s += g * g;
  }
  return std::sqrt(s);
}

template <class F>
void visitOverlapping(const Node* n, const Vec3& lo, const Vec3& hi, F&& f) {
  if (n == nullptr || !overlaps(n->bv, lo, hi)) return;
  if (n->isLeaf()) {
    f(slotOf(n));
    return;
  }
  visitOverlapping(n->children[0], lo, hi, f);
  visitOverlapping(n->children[1], lo, hi, f);
}

void nearestRecurse(const Node* n, const Ssv& probe, const Vec3& lo, const Vec3& hi, double& best,
                    WorldHit& hit, bool& found) {
  if (n->isLeaf()) {
    const PartSlot* s = slotOf(n);
    const SsvDistance d = distance(probe, *s->ssv);
    if (d.distance < best) {
      best = d.distance;
      hit.obstacle_id = s->obstacle_id;
      hit.part = s->part;
      hit.distance = d;
      found = true;
    }
    return;
  }
  // Closer child first; a subtree whose box is farther than max(best, 0) cannot improve: the SSV
  // distance of a part is at least the distance between the boxes, and overlapping boxes bound
  // nothing (the part may penetrate the probe).
  const Node* c0 = n->children[0];
  const Node* c1 = n->children[1];
  double d0 = boxDistance(c0->bv, lo, hi), d1 = boxDistance(c1->bv, lo, hi);
  if (d1 < d0) {
    std::swap(c0, c1);
    std::swap(d0, d1);
  }
  if (d0 <= std::max(best, 0.0)) nearestRecurse(c0, probe, lo, hi, best, hit, found);
  if (d1 <= std::max(best, 0.0)) nearestRecurse(c1, probe, lo, hi, best, hit, found);
}

bool validObstacle(const Obstacle& o) {
  if (o.parts.empty()) return false;
  for (const Ssv& s : o.parts)
    if (!isValid(s)) return false;
  return true;
}

}  // namespace

struct CollisionWorld::Impl {
  fcl::DynamicAABBTreeCollisionManagerd manager;
  std::map<std::uint32_t, Entry> obstacles;  // ordered: deterministic iteration, ids ascending
  std::size_t parts = 0;
  std::vector<StepSurface> surfaces;

  void addSlots(Entry& e) {
    e.slots.clear();
    for (std::size_t i = 0; i < e.obstacle.parts.size(); ++i) {
      const Ssv& s = e.obstacle.parts[i];
      Vec3 lo, hi;
      aabb(s, lo, hi);
      // A box of the AABB's size at its centre: FCL's AABB of the object is then exactly [lo, hi].
      const Vec3 side = (hi - lo).cwiseMax(Vec3::Constant(1e-12));
      auto box = std::make_shared<fcl::Boxd>(side);
      auto slot = std::make_unique<PartSlot>();
      slot->obstacle_id = e.obstacle.id;
      slot->part = static_cast<std::uint32_t>(i);
      slot->ssv = &s;
      fcl::Transform3d tf = fcl::Transform3d::Identity();
      tf.translation() = 0.5 * (lo + hi);
      slot->object = std::make_unique<fcl::CollisionObjectd>(box, tf);
      slot->object->setUserData(slot.get());
      slot->object->computeAABB();
      manager.registerObject(slot->object.get());
      e.slots.push_back(std::move(slot));
    }
    parts += e.slots.size();
  }
  void removeSlots(Entry& e) {
    for (auto& s : e.slots) manager.unregisterObject(s->object.get());
    parts -= e.slots.size();
    e.slots.clear();
  }
};

CollisionWorld::CollisionWorld() : impl_(std::make_unique<Impl>()) {}
CollisionWorld::~CollisionWorld() = default;
CollisionWorld::CollisionWorld(CollisionWorld&&) noexcept = default;
CollisionWorld& CollisionWorld::operator=(CollisionWorld&&) noexcept = default;

CollisionWorld::CollisionWorld(const CollisionWorld& other) : impl_(std::make_unique<Impl>()) {
  *this = other;
}

CollisionWorld& CollisionWorld::operator=(const CollisionWorld& other) {
  if (this == &other) return *this;
  auto fresh = std::make_unique<Impl>();
  if (other.impl_) {
    for (const auto& [id, e] : other.impl_->obstacles) {
      Entry& ne = fresh->obstacles[id];
      ne.obstacle = e.obstacle;
      fresh->addSlots(ne);
    }
    fresh->manager.setup();
    fresh->surfaces = other.impl_->surfaces;
  }
  impl_ = std::move(fresh);
  return *this;
}

WorldUpdate CollisionWorld::setObstacle(const Obstacle& obstacle) {
  if (!validObstacle(obstacle)) return WorldUpdate::Rejected;
  auto it = impl_->obstacles.find(obstacle.id);
  WorldUpdate result = WorldUpdate::Added;
  if (it != impl_->obstacles.end()) {
    impl_->removeSlots(it->second);
    result = WorldUpdate::Replaced;
  } else {
    it = impl_->obstacles.emplace(obstacle.id, Entry{}).first;
  }
  it->second.obstacle = obstacle;
  impl_->addSlots(it->second);
  impl_->manager.setup();
  return result;
}

bool CollisionWorld::removeObstacle(std::uint32_t id) {
  auto it = impl_->obstacles.find(id);
  if (it == impl_->obstacles.end()) return false;
  impl_->removeSlots(it->second);
  impl_->obstacles.erase(it);
  impl_->manager.setup();
  return true;
}

void CollisionWorld::clearObstacles() {
  impl_->manager.clear();
  impl_->obstacles.clear();
  impl_->parts = 0;
}

const Obstacle* CollisionWorld::findObstacle(std::uint32_t id) const {
  auto it = impl_->obstacles.find(id);
  return it == impl_->obstacles.end() ? nullptr : &it->second.obstacle;
}

std::size_t CollisionWorld::obstacleCount() const { return impl_->obstacles.size(); }
std::size_t CollisionWorld::partCount() const { return impl_->parts; }

std::vector<std::uint32_t> CollisionWorld::obstacleIds() const {
  std::vector<std::uint32_t> ids;
  ids.reserve(impl_->obstacles.size());
  for (const auto& kv : impl_->obstacles) ids.push_back(kv.first);
  return ids;
}

WorldUpdate CollisionWorld::setSurface(const StepSurface& surface) {
  if (surface.polygon.size() < 3 || !surface.normal.allFinite() || !std::isfinite(surface.offset))
    return WorldUpdate::Rejected;
  const double n = surface.normal.norm();
  if (!(n > 1e-12)) return WorldUpdate::Rejected;
  for (const Vec3& p : surface.polygon)
    if (!p.allFinite()) return WorldUpdate::Rejected;
  StepSurface s = surface;
  s.normal /= n;
  s.offset /= n;
  for (StepSurface& existing : impl_->surfaces) {
    if (existing.id == s.id) {
      existing = std::move(s);
      return WorldUpdate::Replaced;
    }
  }
  impl_->surfaces.push_back(std::move(s));
  return WorldUpdate::Added;
}

bool CollisionWorld::removeSurface(std::uint32_t id) {
  auto& v = impl_->surfaces;
  auto it = std::find_if(v.begin(), v.end(), [&](const StepSurface& s) { return s.id == id; });
  if (it == v.end()) return false;
  v.erase(it);
  return true;
}

void CollisionWorld::clearSurfaces() { impl_->surfaces.clear(); }

const StepSurface* CollisionWorld::findSurface(std::uint32_t id) const {
  for (const StepSurface& s : impl_->surfaces)
    if (s.id == id) return &s;
  return nullptr;
}

const std::vector<StepSurface>& CollisionWorld::surfaces() const { return impl_->surfaces; }

std::size_t CollisionWorld::queryAabb(const Vec3& lo, const Vec3& hi,
                                      std::span<WorldPartRef> out) const {
  std::size_t n = 0;
  visitOverlapping(impl_->manager.getTree().getRoot(), lo, hi, [&](const PartSlot* s) {
    if (n < out.size()) out[n] = WorldPartRef{s->obstacle_id, s->part, s->ssv};
    ++n;
  });
  return n;
}

std::size_t CollisionWorld::partsNear(const Ssv& probe, double margin, std::span<WorldHit> out) const {
  Vec3 lo, hi;
  aabb(probe, lo, hi);
  const double m = std::max(margin, 0.0);
  lo.array() -= m;
  hi.array() += m;
  std::size_t n = 0;
  visitOverlapping(impl_->manager.getTree().getRoot(), lo, hi, [&](const PartSlot* s) {
    const SsvDistance d = distance(probe, *s->ssv);
    if (d.distance <= margin) {
      if (n < out.size()) out[n] = WorldHit{s->obstacle_id, s->part, d};
      ++n;
    }
  });
  return n;
}

bool CollisionWorld::minimumDistance(const Ssv& probe, WorldHit& out, double max_distance) const {
  const Node* root = impl_->manager.getTree().getRoot();
  if (root == nullptr || impl_->parts == 0) return false;
  Vec3 lo, hi;
  aabb(probe, lo, hi);
  double best = max_distance;
  bool found = false;
  WorldHit hit;
  if (boxDistance(root->bv, lo, hi) <= std::max(best, 0.0))
    nearestRecurse(root, probe, lo, hi, best, hit, found);
  if (found) out = hit;
  return found;
}

int CollisionWorld::treeHeight() const {
  return static_cast<int>(impl_->manager.getTree().getMaxHeight());
}

}  // namespace overstep::model
