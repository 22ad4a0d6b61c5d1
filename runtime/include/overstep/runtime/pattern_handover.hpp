#pragma once
// The hand-over of walking patterns from the planner thread to the running 1 kHz control loop.
//
// PatternHandover is the loop's ReferenceSource. The planner thread hands it patterns while the
// loop runs, in one of two ways:
//  - a start: the loop switches to the pattern at its next cycle (the pattern's t = 0 is that
//    cycle) — for a robot that stands;
//  - a splice (receding-horizon walking): the pattern continues the last published one and the
//    loop switches to it when that one reaches the splice time, a step boundary; the new
//    pattern's t = 0 is that instant exactly (the reference time is carried over, not the cycle),
//    so a continuation generated from the running pattern's state there (planning::
//    continuationFrom) keeps the reference continuous.
// Every publication may carry a safe stop: when nothing has been spliced into it by its stop
// time, the loop switches to the stop pattern there instead (the robot does not stride into an
// unplanned step; it stands). A splice that arrives after the loop took the stop is dropped
// (droppedLast()). The loop holds the final posture once a pattern has ended.
//
// Single producer: the planner thread owns every pattern and frees it only after the loop has
// moved on, so the control thread never allocates, frees, locks or waits (atomics only).
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace overstep::runtime {

/// What the planner hands over.
struct Handover {
  std::shared_ptr<const planning::WalkingPattern> pattern;
  /// < 0: start at the loop's next cycle. >= 0: splice into the last published pattern when it
  /// reaches this time [s] (pattern's t = 0 is that instant).
  double splice_at = -1.0;
  /// The safe stop: run from stop_at [s] of `pattern` on, unless something was spliced in by then.
  /// Empty: the pattern runs to its end and holds.
  std::shared_ptr<const planning::WalkingPattern> stop;
  double stop_at = std::numeric_limits<double>::infinity();
};

/// A ReferenceSource whose walking pattern is replaced while the control loop runs.
class PatternHandover final : public control::ReferenceSource {
 public:
  explicit PatternHandover(const model::TaskSpace& tasks);
  ~PatternHandover() override;

  // --- planner thread (one producer) ---
  /// Hands over the next pattern (start or splice, see Handover). Refused (false) while the
  /// previous publication has not been taken (or dropped) yet, and for a splice when nothing was
  /// published before. Frees the patterns the loop no longer uses.
  bool publish(Handover h);
  /// A start: publish({pattern}).
  bool publish(std::shared_ptr<const planning::WalkingPattern> pattern);
  /// The last publication was taken by the loop, or dropped (a splice that came too late).
  bool taken() const noexcept;
  /// The last publication was a splice that came after the loop had taken the stop.
  bool droppedLast() const noexcept;
  /// The loop runs the last publication's own pattern (not its stop, not a later one).
  bool runningLast() const noexcept;
  /// The loop runs the stop of the last publication.
  bool stoppedLast() const noexcept;
  /// The last publication was taken and what the loop runs has ended (it holds its final posture).
  bool idle() const noexcept;
  /// Frees every pattern but the running one and its stop (call only while the loop is stopped,
  /// or use publish).
  void release();

  // --- control thread ---
  bool reference(double t, control::ControlReference& ref) noexcept override;

  // --- any thread ---
  std::uint64_t patternsStarted() const noexcept { return started_.load(std::memory_order_acquire); }
  std::uint64_t patternsFinished() const noexcept { return finished_.load(std::memory_order_acquire); }
  /// Steps whose touch-down has passed, over every pattern run.
  std::uint64_t stepsCompleted() const noexcept { return steps_done_.load(std::memory_order_relaxed); }
  /// Steps whose double support has begun, over every pattern run.
  std::uint64_t stepsBegun() const noexcept { return steps_begun_.load(std::memory_order_relaxed); }
  /// Splices taken at their step boundary, and safe stops taken instead.
  std::uint64_t splicesTaken() const noexcept { return splices_.load(std::memory_order_relaxed); }
  std::uint64_t stopsTaken() const noexcept { return stops_.load(std::memory_order_relaxed); }
  /// s into the running pattern.
  double patternTime() const noexcept { return tau_.load(std::memory_order_relaxed); }

 private:
  struct Node {
    std::shared_ptr<const planning::WalkingPattern> pattern;
    std::uint64_t seq = 0;
    const Node* after = nullptr;   ///< spliced into this one (nullptr: a start)
    double splice_at = -1.0;
    const Node* stop = nullptr;    ///< its safe stop (owned in owned_)
    double stop_at = std::numeric_limits<double>::infinity();
  };
  void switchTo(const Node* n, double t0) noexcept;
  void countSteps(double tau, bool boundary) noexcept;

  const model::TaskSpace* tasks_;
  planning::PatternTaskMap map_;
  // Owned by the planner thread: every node not yet released.
  std::vector<std::unique_ptr<Node>> owned_;
  const Node* last_published_ = nullptr;
  std::uint64_t seq_ = 0;
  std::atomic<const Node*> pending_{nullptr};   ///< latest published (never cleared)
  std::atomic<const Node*> active_{nullptr};    ///< the one the loop runs
  std::atomic<std::uint64_t> dropped_seq_{0};   ///< seq of the last dropped splice
  // Control thread only.
  const Node* current_ = nullptr;
  const Node* armed_ = nullptr;  ///< a splice waiting for its boundary
  std::uint64_t seen_seq_ = 0;
  double t0_ = 0.0;
  std::size_t next_step_ = 0, next_begin_ = 0;
  bool ended_ = false;
  // Published by the control thread.
  std::atomic<std::uint64_t> started_{0}, finished_{0}, steps_done_{0}, steps_begun_{0}, splices_{0}, stops_{0};
  std::atomic<double> tau_{0.0};
};

}  // namespace overstep::runtime
