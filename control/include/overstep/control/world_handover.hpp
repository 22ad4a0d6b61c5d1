#pragma once
// The hand-over of collision worlds from the planner thread to the running 1 kHz control loop.
//
// The controller's obstacle-collision cost reads a model::CollisionWorld every cycle. When the
// planner's world changes (a new perception snapshot), the planner thread builds a new
// CollisionWorld, wraps it in a shared_ptr and publishes it here; the control thread adopts the
// newest one at the start of its next cycle (ControlStage::cycle) and points its obstacle distance
// set at it. Single producer, single consumer, the same rule as runtime::PatternHandover: the
// planner owns every world and frees one only after the control thread has stored that it moved
// on, so the control thread never allocates, frees, locks or waits (two atomic pointers).
#include <atomic>
#include <memory>
#include <vector>

#include "overstep/model/collision_world.hpp"

namespace overstep::control {

class WorldHandover {
 public:
  WorldHandover() = default;
  WorldHandover(const WorldHandover&) = delete;
  WorldHandover& operator=(const WorldHandover&) = delete;

  // --- planner thread (one producer) ---
  /// Hands over the next world; the loop adopts it at its next cycle. Refused (false) while the
  /// previously published world has not been adopted yet (taken()); keep it and try again. Frees
  /// the worlds the loop no longer uses. nullptr is refused.
  bool publish(std::shared_ptr<const model::CollisionWorld> world);
  /// The last published world is the one the loop uses (true before anything was published).
  bool taken() const noexcept;
  /// Worlds published so far.
  std::uint64_t published() const noexcept { return published_; }
  /// Worlds held (the one in use, the pending one): what publish() has not freed yet.
  std::size_t held() const noexcept { return owned_.size(); }

  // --- control thread (one consumer) ---
  /// The newest published world (nullptr before the first), recorded as the one in use: from now
  /// on the loop never touches an older one. No allocation, no lock.
  const model::CollisionWorld* adopt() noexcept;
  /// Worlds adopted so far (any thread).
  std::uint64_t adopted() const noexcept { return adopted_.load(std::memory_order_acquire); }

 private:
  std::vector<std::shared_ptr<const model::CollisionWorld>> owned_;  // planner thread
  const model::CollisionWorld* last_published_ = nullptr;             // planner thread
  std::uint64_t published_ = 0;                                        // planner thread
  std::atomic<const model::CollisionWorld*> pending_{nullptr};
  std::atomic<const model::CollisionWorld*> in_use_{nullptr};
  const model::CollisionWorld* current_ = nullptr;  // control thread
  std::atomic<std::uint64_t> adopted_{0};
};

}  // namespace overstep::control
