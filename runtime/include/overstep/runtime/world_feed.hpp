#pragma once
// Perception's world into the walking pipeline: the one call before each (re)plan.
//
//   WorldFeed feed(perception_channel);
//   ...                                  // planner thread, before every plan / replan:
//   feed.update(pipeline);               // the newest snapshot becomes the planning world
//
// update() reads the latest model::WorldSnapshot (latest value wins, never waits) and, when it is
// newer than the one in use, hands it to WalkPipeline::setWorld: the footstep planner, the
// kinematic evaluation and (through the world hand-over) the running controller then all plan on
// what the camera saw — never on the scene's ground truth. A receding-horizon runtime calls it in
// its before-replan hook; overstepd's walking stage and `overstep walk --perceive` call it before
// each plan. The world also holds the ground the robot stands on (see worldFromSnapshot).
#include <cstdint>

#include "overstep/model/world_snapshot.hpp"
#include "overstep/planning/footstep_planner.hpp"
#include "overstep/runtime/pipeline.hpp"

namespace overstep::runtime {

class WorldFeed {
 public:
  /// The channel must outlive the feed.
  explicit WorldFeed(const model::SnapshotChannel& channel) : channel_(&channel) {}
  /// Planner thread, before a plan from `stance`: the newest snapshot becomes the pipeline's world
  /// (worldFromSnapshot with the ground the robot stands on), when it or the stance is new. True
  /// when the world changed.
  bool update(WalkPipeline& pipeline, const planning::Stance& stance);
  /// Whether a foothold's area was observed: on the surfaces perception has published so far (the
  /// last few thousand polygons; never the grown stance support), see footholdObserved.
  bool observed(const planning::FootGeometry& foot, const planning::Foothold& f) const;
  /// The snapshot in use (nullptr before the first).
  const model::WorldSnapshotPtr& snapshot() const noexcept { return in_use_; }
  std::uint64_t updates() const noexcept { return updates_; }

 private:
  const model::SnapshotChannel* channel_;
  model::WorldSnapshotPtr in_use_;
  World seen_;  // the surfaces of the snapshots taken so far
  planning::Stance stance_;
  bool have_stance_ = false;
  std::uint64_t updates_ = 0;
};

/// Whether a foothold's sole area was observed: every corner of the sole and its centre lies on a
/// step surface of `world` (inside its polygon seen from above, within `tolerance` of its plane).
/// A perceived surface exists only where the camera saw its points, so a foothold on perceived
/// surfaces was seen before the robot steps there.
bool footholdObserved(const World& world, const planning::FootGeometry& foot, const planning::Foothold& f,
                      double tolerance = 0.03);

}  // namespace overstep::runtime
