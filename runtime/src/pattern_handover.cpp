#include "overstep/runtime/pattern_handover.hpp"

#include <algorithm>

#include "overstep/planning/kinematic_evaluation.hpp"

namespace overstep::runtime {

PatternHandover::PatternHandover(const model::TaskSpace& tasks)
    : tasks_(&tasks), map_(planning::PatternTaskMap::resolve(tasks)) {}

PatternHandover::~PatternHandover() = default;

bool PatternHandover::taken() const noexcept {
  return active_.load(std::memory_order_acquire) == last_published_;
}

bool PatternHandover::idle() const noexcept {
  return taken() && finished_.load(std::memory_order_acquire) == started_.load(std::memory_order_acquire);
}

bool PatternHandover::publish(std::shared_ptr<const planning::WalkingPattern> pattern) {
  if (!pattern) return false;
  if (!taken()) return false;
  // The loop runs last_published_ (it stored active_ after switching, so it never touches an
  // older pattern again): everything else can go, on this thread.
  std::erase_if(owned_, [&](const auto& p) { return p.get() != last_published_; });
  owned_.push_back(std::move(pattern));
  last_published_ = owned_.back().get();
  pending_.store(last_published_, std::memory_order_release);
  return true;
}

void PatternHandover::release() {
  const planning::WalkingPattern* keep = active_.load(std::memory_order_acquire);
  std::erase_if(owned_, [&](const auto& p) { return p.get() != keep; });
}

bool PatternHandover::reference(double t, control::ControlReference& ref) noexcept {
  const planning::WalkingPattern* p = pending_.load(std::memory_order_acquire);
  if (p != current_) {
    // A pattern that was switched away from before its end counts as finished (and its steps so far).
    if (current_ != nullptr && !ended_) finished_.fetch_add(1, std::memory_order_acq_rel);
    current_ = p;
    t0_ = t;
    next_step_ = 0;
    ended_ = false;
    started_.fetch_add(1, std::memory_order_acq_rel);
    active_.store(p, std::memory_order_release);
  }
  if (current_ == nullptr) return false;
  const double tau = std::max(0.0, t - t0_);
  tau_.store(tau, std::memory_order_relaxed);
  const auto& timing = current_->timing();
  while (next_step_ < timing.size() && tau >= timing[next_step_].t_end) {
    ++next_step_;
    steps_done_.fetch_add(1, std::memory_order_relaxed);
  }
  planning::patternReference(*current_, std::min(tau, current_->duration()), *tasks_, map_, ref);
  if (!ended_ && tau > current_->duration()) {
    ended_ = true;
    finished_.fetch_add(1, std::memory_order_acq_rel);
  }
  return true;
}

}  // namespace overstep::runtime
