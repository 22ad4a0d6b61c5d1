#pragma once
// The walking stage (section `walking` of overstepd.yaml): the footstep planner, the walking-pattern
// generator and the kinematic evaluation on a planner thread, the feedback controller on the 1 kHz
// control loop, and the `sim` robot, walking a course on a shipped scene again and again.
#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

#include "overstep/daemon/stages.hpp"

namespace overstep::model {
class SnapshotChannel;
}

namespace overstep::daemon {
void addWalkingSchema(Schema& s);
StageFactory walkingStageFactory();

/// What the planner, the evaluation and the controller's collision costs see (walking.world).
enum class WalkWorld { Scene, Perception };

/// walking.world resolved, in one place:
///   scene       the scene file's ground truth (on the udp robot the file is all the robot knows:
///               the stage warns that it walks blind);
///   perception  perception's snapshots; a configuration error without a perception stage;
///   auto        perception when a perception stage is configured (perception.enabled in a build
///               with perception/, whether or not the stage then comes up), else the scene — but
///               the udp robot has no ground truth: there auto without perception is an error.
/// Planning on perception never falls back to the scene: a perception stage that failed or
/// stalls leaves the robot standing (PerceptionWatch) and the stage says why. Throws
/// std::runtime_error naming the keys.
WalkWorld chooseWalkWorld(std::string_view world, bool perception_configured, std::string_view backend);

/// Whether perception's world is fresh enough to plan a step on (planner thread). A snapshot counts
/// as new when the channel's publication count moved since the last check; the world is stale
/// once no new snapshot came for `timeout` (walking.perception_timeout), and missing until the first
/// one. A null channel is a perception stage that did not come up.
class PerceptionWatch {
 public:
  using Clock = std::chrono::steady_clock;
  PerceptionWatch(const model::SnapshotChannel* channel, std::chrono::nanoseconds timeout, Clock::time_point now);
  /// Empty while fresh; otherwise why the robot may not step (for the log and /readyz).
  std::string check(Clock::time_point now);
  /// The last check found no snapshot at all yet (start-up, not a fault).
  bool waitingForFirst() const { return channel_ != nullptr && seen_ == 0; }

 private:
  const model::SnapshotChannel* channel_;
  std::chrono::nanoseconds timeout_;
  std::uint64_t seen_ = 0;
  Clock::time_point since_;  ///< when seen_ last moved (or the watch started)
};
}  // namespace overstep::daemon
