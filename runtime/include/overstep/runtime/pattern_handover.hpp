#pragma once
// The hand-over of walking patterns from the planner thread to the running 1 kHz control loop.
//
// PatternHandover is the loop's ReferenceSource. The planner thread hands it each new walking
// pattern while the loop runs; the loop switches to it at its next cycle (the pattern's t = 0 is
// that cycle) and holds the final posture once a pattern has ended. Single producer: the planner
// thread owns every pattern and frees it only after the loop has moved on, so the control thread
// never allocates, frees, locks or waits (atomics only).
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace overstep::runtime {

/// A ReferenceSource whose walking pattern is replaced while the control loop runs.
class PatternHandover final : public control::ReferenceSource {
 public:
  explicit PatternHandover(const model::TaskSpace& tasks);
  ~PatternHandover() override;

  // --- planner thread (one producer) ---
  /// Hands over the next pattern; the loop starts it at its next cycle. Refused (false) while the
  /// previously handed-over pattern has not been picked up yet (see taken()). Frees the patterns
  /// the loop no longer uses.
  bool publish(std::shared_ptr<const planning::WalkingPattern> pattern);
  /// The last published pattern is the one the loop runs.
  bool taken() const noexcept;
  /// The last published pattern was picked up and has ended (the reference holds its final
  /// posture).
  bool idle() const noexcept;
  /// Frees every pattern but the running one (call only while the loop is stopped, or use publish).
  void release();

  // --- control thread ---
  bool reference(double t, control::ControlReference& ref) noexcept override;

  // --- any thread ---
  std::uint64_t patternsStarted() const noexcept { return started_.load(std::memory_order_acquire); }
  std::uint64_t patternsFinished() const noexcept { return finished_.load(std::memory_order_acquire); }
  /// Steps whose touch-down has passed, over every pattern run.
  std::uint64_t stepsCompleted() const noexcept { return steps_done_.load(std::memory_order_relaxed); }
  /// s into the running pattern.
  double patternTime() const noexcept { return tau_.load(std::memory_order_relaxed); }

 private:
  const model::TaskSpace* tasks_;
  planning::PatternTaskMap map_;
  // Owned by the planner thread: every published pattern not yet released.
  std::vector<std::shared_ptr<const planning::WalkingPattern>> owned_;
  const planning::WalkingPattern* last_published_ = nullptr;
  std::atomic<const planning::WalkingPattern*> pending_{nullptr};  ///< latest published (never cleared)
  std::atomic<const planning::WalkingPattern*> active_{nullptr};   ///< the one the loop runs
  // Control thread only.
  const planning::WalkingPattern* current_ = nullptr;
  double t0_ = 0.0;
  std::size_t next_step_ = 0;
  bool ended_ = false;
  // Published by the control thread.
  std::atomic<std::uint64_t> started_{0}, finished_{0}, steps_done_{0};
  std::atomic<double> tau_{0.0};
};

}  // namespace overstep::runtime
