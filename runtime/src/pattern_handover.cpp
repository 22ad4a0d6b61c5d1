#include "overstep/runtime/pattern_handover.hpp"

#include <algorithm>

#include "overstep/planning/kinematic_evaluation.hpp"

namespace overstep::runtime {

PatternHandover::PatternHandover(const model::TaskSpace& tasks)
    : tasks_(&tasks), map_(planning::PatternTaskMap::resolve(tasks)) {}

PatternHandover::~PatternHandover() = default;

bool PatternHandover::taken() const noexcept {
  if (last_published_ == nullptr) return true;
  const Node* a = active_.load(std::memory_order_acquire);
  return a == last_published_ || (last_published_->stop != nullptr && a == last_published_->stop) ||
         droppedLast();
}

bool PatternHandover::droppedLast() const noexcept {
  return last_published_ != nullptr && dropped_seq_.load(std::memory_order_acquire) == last_published_->seq;
}

bool PatternHandover::runningLast() const noexcept {
  return last_published_ != nullptr && active_.load(std::memory_order_acquire) == last_published_;
}

bool PatternHandover::stoppedLast() const noexcept {
  return last_published_ != nullptr && last_published_->stop != nullptr &&
         active_.load(std::memory_order_acquire) == last_published_->stop;
}

bool PatternHandover::idle() const noexcept {
  return taken() && finished_.load(std::memory_order_acquire) == started_.load(std::memory_order_acquire);
}

bool PatternHandover::publish(std::shared_ptr<const planning::WalkingPattern> pattern) {
  Handover h;
  h.pattern = std::move(pattern);
  return publish(std::move(h));
}

bool PatternHandover::publish(Handover h) {
  if (!h.pattern) return false;
  if (!taken()) return false;
  if (h.splice_at >= 0.0 && last_published_ == nullptr) return false;
  // The loop runs the active node (it stored active_ after switching, so it never touches an
  // older one again) and may switch to that node's stop, or take the last published node: keep
  // those, everything else can go, on this thread.
  const Node* active = active_.load(std::memory_order_acquire);
  std::erase_if(owned_, [&](const auto& n) {
    const Node* p = n.get();
    return p != active && p != last_published_ && (active == nullptr || p != active->stop) &&
           (last_published_ == nullptr || p != last_published_->stop);
  });
  const Node* after = h.splice_at >= 0.0 ? active : nullptr;
  if (h.splice_at >= 0.0 && after != last_published_) return false;  // the loop does not run what it would continue
  const Node* stop = nullptr;
  if (h.stop) {
    auto s = std::make_unique<Node>();
    s->pattern = std::move(h.stop);
    s->seq = ++seq_;
    stop = s.get();
    owned_.push_back(std::move(s));
  }
  auto n = std::make_unique<Node>();
  n->pattern = std::move(h.pattern);
  n->seq = ++seq_;
  n->after = after;
  n->splice_at = h.splice_at;
  n->stop = stop;
  n->stop_at = stop ? h.stop_at : std::numeric_limits<double>::infinity();
  last_published_ = n.get();
  owned_.push_back(std::move(n));
  pending_.store(last_published_, std::memory_order_release);
  return true;
}

void PatternHandover::release() {
  const Node* keep = active_.load(std::memory_order_acquire);
  std::erase_if(owned_, [&](const auto& n) {
    return n.get() != keep && (keep == nullptr || n.get() != keep->stop) && n.get() != last_published_;
  });
}

void PatternHandover::switchTo(const Node* n, double t0) noexcept {
  // A pattern switched away from before its end counts as finished.
  if (current_ != nullptr && !ended_) finished_.fetch_add(1, std::memory_order_acq_rel);
  current_ = n;
  t0_ = t0;
  next_step_ = 0;
  next_begin_ = 0;
  ended_ = false;
  started_.fetch_add(1, std::memory_order_acq_rel);
  active_.store(n, std::memory_order_release);
}

void PatternHandover::countSteps(double tau, bool boundary) noexcept {
  const auto& timing = current_->pattern->timing();
  // At a boundary the step beginning there belongs to the pattern that follows.
  while (next_begin_ < timing.size() && (boundary ? tau > timing[next_begin_].t_begin : tau >= timing[next_begin_].t_begin)) {
    ++next_begin_;
    steps_begun_.fetch_add(1, std::memory_order_relaxed);
  }
  while (next_step_ < timing.size() && tau >= timing[next_step_].t_end) {
    ++next_step_;
    steps_done_.fetch_add(1, std::memory_order_relaxed);
  }
}

bool PatternHandover::reference(double t, control::ControlReference& ref) noexcept {
  const Node* p = pending_.load(std::memory_order_acquire);
  if (p != nullptr && p->seq != seen_seq_) {
    seen_seq_ = p->seq;
    if (p->after == nullptr) {
      armed_ = nullptr;
      switchTo(p, t);
    } else if (p->after == current_ && current_ != nullptr) {
      armed_ = p;
    } else {
      dropped_seq_.store(p->seq, std::memory_order_release);  // its predecessor no longer runs
    }
  }
  if (current_ == nullptr) return false;
  double tau = std::max(0.0, t - t0_);
  // The step boundary: the splice if one is armed, else the safe stop. The new pattern's t = 0 is
  // the boundary itself, so the reference time carries over exactly.
  const Node* next = nullptr;
  double at = 0.0;
  if (armed_ != nullptr && tau >= armed_->splice_at) {
    next = armed_;
    at = armed_->splice_at;
  } else if (current_->stop != nullptr && tau >= current_->stop_at) {
    next = current_->stop;
    at = current_->stop_at;
  }
  if (next != nullptr) {
    countSteps(at, true);
    if (next == armed_) {
      splices_.fetch_add(1, std::memory_order_relaxed);
    } else {
      stops_.fetch_add(1, std::memory_order_relaxed);
      if (armed_ != nullptr) dropped_seq_.store(armed_->seq, std::memory_order_release);
    }
    armed_ = nullptr;
    switchTo(next, t0_ + at);
    tau = std::max(0.0, t - t0_);
  }
  tau_.store(tau, std::memory_order_relaxed);
  countSteps(tau, false);
  const planning::WalkingPattern& pat = *current_->pattern;
  planning::patternReference(pat, std::min(tau, pat.duration()), *tasks_, map_, ref);
  if (!ended_ && tau > pat.duration()) {
    ended_ = true;
    finished_.fetch_add(1, std::memory_order_acq_rel);
  }
  return true;
}

}  // namespace overstep::runtime
