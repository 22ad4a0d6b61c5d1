#include "overstep/control/world_handover.hpp"

#include <algorithm>

namespace overstep::control {

bool WorldHandover::taken() const noexcept { return in_use_.load(std::memory_order_acquire) == last_published_; }

bool WorldHandover::publish(std::shared_ptr<const model::CollisionWorld> world) {
  if (!world || !taken()) return false;
  // The loop uses last_published_ (it stored in_use_ after switching to it, so it never reads an
  // older world again): everything else goes, on this thread.
  std::erase_if(owned_, [&](const auto& w) { return w.get() != last_published_; });
  owned_.push_back(std::move(world));
  last_published_ = owned_.back().get();
  ++published_;
  pending_.store(last_published_, std::memory_order_release);
  return true;
}

const model::CollisionWorld* WorldHandover::adopt() noexcept {
  const model::CollisionWorld* p = pending_.load(std::memory_order_acquire);
  if (p != current_) {
    current_ = p;
    in_use_.store(p, std::memory_order_release);
    adopted_.fetch_add(1, std::memory_order_acq_rel);
  }
  return current_;
}

}  // namespace overstep::control
