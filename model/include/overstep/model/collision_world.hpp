#pragma once
// The collision world container: obstacles (each an id and a union of SSV parts) and step
// surfaces, with a broadphase so that queries against hundreds of obstacle parts stay cheap.
//
// The broadphase is FCL's dynamic AABB tree (fcl::DynamicAABBTreeCollisionManager): every part is
// one leaf holding the part's exact AABB (skeleton box grown by the radius). FCL maintains the tree
// (incremental insert/remove/rebalance as perception adds, updates and removes obstacles every
// frame); the queries below walk that tree themselves, so they are const, thread-safe for
// concurrent readers and do not allocate: the caller passes a reusable result buffer.
//
// Mutations (setObstacle, removeObstacle, setSurface, …) allocate and are not for the 1 kHz loop;
// they never throw on bad data either: an obstacle with an invalid part is rejected as a whole and
// the world is left unchanged (perception calls them inside its frame loop).
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "overstep/model/ssv.hpp"
#include "overstep/model/world.hpp"

namespace overstep::model {

/// One obstacle part as the broadphase returns it. `ssv` points into the world and stays valid
/// until the next mutation of the world.
struct WorldPartRef {
  std::uint32_t obstacle_id = 0;
  std::uint32_t part = 0;  ///< index into Obstacle::parts
  const Ssv* ssv = nullptr;
};

/// A distance from a probe SSV to one obstacle part. `distance.witness_a` is on the probe,
/// `distance.witness_b` on the obstacle part, `distance.normal` points from the probe to the part.
struct WorldHit {
  std::uint32_t obstacle_id = 0;
  std::uint32_t part = 0;
  SsvDistance distance;
};

enum class WorldUpdate : std::uint8_t {
  Added = 0,     ///< a new id
  Replaced = 1,  ///< an existing id, its parts replaced
  Rejected = 2,  ///< invalid input (no parts, non-finite point, negative radius …): nothing changed
};

class CollisionWorld {
 public:
  CollisionWorld();
  ~CollisionWorld();
  CollisionWorld(const CollisionWorld& other);             ///< deep copy (rebuilds the broadphase)
  CollisionWorld& operator=(const CollisionWorld& other);  ///< deep copy
  CollisionWorld(CollisionWorld&&) noexcept;
  CollisionWorld& operator=(CollisionWorld&&) noexcept;

  // ---- obstacles (by id) ----
  /// Adds the obstacle or replaces the one with the same id.
  WorldUpdate setObstacle(const Obstacle& obstacle);
  /// Removes an obstacle; false when the id is unknown.
  bool removeObstacle(std::uint32_t id);
  void clearObstacles();
  /// nullptr when unknown. Valid until the next mutation.
  const Obstacle* findObstacle(std::uint32_t id) const;
  std::size_t obstacleCount() const;
  /// Total number of SSV parts over all obstacles (= broadphase leaves).
  std::size_t partCount() const;
  /// All obstacle ids, ascending (allocates).
  std::vector<std::uint32_t> obstacleIds() const;

  // ---- step surfaces (by id) ----
  /// Adds or replaces by id; Rejected for fewer than 3 vertices, non-finite data or a zero normal
  /// (the normal is normalised on insertion).
  WorldUpdate setSurface(const StepSurface& surface);
  bool removeSurface(std::uint32_t id);
  void clearSurfaces();
  const StepSurface* findSurface(std::uint32_t id) const;
  const std::vector<StepSurface>& surfaces() const;

  // ---- queries: const, no allocation ----
  /// Every part whose AABB overlaps [lo, hi]. Writes the first out.size() into `out` (broadphase
  /// order) and returns the total number found (> out.size() means the buffer was too small).
  std::size_t queryAabb(const Vec3& lo, const Vec3& hi, std::span<WorldPartRef> out) const;
  /// Every part whose signed distance to `probe` is <= margin, with the exact distance. Same
  /// buffer contract as queryAabb.
  std::size_t partsNear(const Ssv& probe, double margin, std::span<WorldHit> out) const;
  /// The part with the minimum signed distance to `probe` among parts closer than max_distance.
  /// False (out untouched) when there is none.
  bool minimumDistance(const Ssv& probe, WorldHit& out,
                       double max_distance = std::numeric_limits<double>::infinity()) const;

  /// Height of the broadphase tree (diagnostics, benchmarks).
  int treeHeight() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace overstep::model
