#pragma once
// Telemetry of overstepd for the dashboard, Foxglove and MCAP recordings.
//
// Threads and data flow:
//   control thread (1 kHz)  -> PostureTap (a lock-free triple buffer, written every `decimation`
//                              cycles, and the executed cost of every step, integrated each cycle
//                              and handed over at its touch-down through a lock-free ring; no lock,
//                              no allocation)
//   planner thread          -> TelemetryHub (a PipelineObserver: each step's kinematic evaluation)
//                              and TelemetryHub::planPublished (the walking pattern, just before it
//                              is handed over; mutex)
//   perception source thread-> DepthPreviewSlot::offer (a decimated world-frame cloud of a frame,
//                              only while a client wants it, at most `rate` Hz; latest value wins)
//   perception thread       -> model::SnapshotChannel (latest snapshot wins; read lock-free)
//   telemetry thread        <- reads the tap, ControlStage::stats() (atomics), the pattern at the
//                              handover's pattern time, the lifecycle snapshot, the latest world
//                              snapshot and depth preview; computes forward kinematics and the
//                              posed SSVs with its own model::Data; encodes JSON and hands it to
//                              web::FoxgloveServer::publish (and to the MCAP file).
//   HTTP thread             -> command routes (POST /api/...) -> WalkCommands (atomics / short lock)
//
// The walking and perception stages attach themselves (attachWalk, attachPerception) in
// configure() and detach before their objects go.
#include <Eigen/Core>

#include <array>
#include <atomic>
#include <cmath>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/model/rgbd.hpp"
#include "overstep/model/world_snapshot.hpp"
#include "overstep/runtime/pipeline.hpp"

namespace overstep::model {
class Model;
}  // namespace overstep::model
namespace overstep::sim {
class Scene;
}  // namespace overstep::sim
namespace overstep::planning {
class WalkingPattern;
struct WalkingConfig;
}  // namespace overstep::planning

namespace overstep::runtime {
class PatternHandover;
}  // namespace overstep::runtime

namespace overstep::daemon {

/// The executed cost of one step: from the previous touch-down (the pattern's start for its first
/// step, the initial weight shift included) to its touch-down, integrated at every control cycle.
struct StepCostSample {
  std::uint64_t pattern = 0;  ///< PatternHandover::patternsStarted() while it ran (1 = the first)
  int step = 0;               ///< index in that pattern
  double duration = 0.0;      ///< s
  double cost = 0.0;          ///< ∫ L_y dt
  double peak = 0.0;          ///< max L_y
  int term_count = 0;
  std::array<double, control::kMaxReportedTerms> terms{};  ///< ∫ c_i L_i dt
};

/// The model posture of the control loop, sampled lock-free: the control thread writes every
/// `decimation`-th cycle into one of three preallocated buffers and swaps it in with one atomic
/// exchange; the reader swaps out the newest. With a handover it also integrates L_y and each
/// term over every step (touch-downs counted by the handover) into a ring the reader drains.
/// One writer, one reader.
class PostureTap final : public control::CycleObserver {
 public:
  PostureTap(int nq, int decimation, const runtime::PatternHandover* handover = nullptr);
  void onCycle(double t, bool has_reference, const control::ControlDiagnostics& diagnostics,
               const Eigen::VectorXd& q_model, const Eigen::VectorXd& qdot_model,
               const control::JointState& measured, const control::JointCommand& sent) noexcept override;
  /// Copies the newest sample into q (resized once); false when nothing new since the last call.
  bool read(Eigen::VectorXd& q, double& t);
  /// The same with the cycle's support contact (ControlDiagnostics::contact, support_z).
  bool read(Eigen::VectorXd& q, double& t, std::array<bool, 2>& contact, std::array<double, 2>& support_z);
  /// Appends the steps finished since the last call (oldest first; at most the ring's size).
  void readSteps(std::vector<StepCostSample>& out);

 private:
  struct Slot {
    Eigen::VectorXd q;
    double t = 0.0;
    std::array<bool, 2> contact{true, true};
    std::array<double, 2> support_z{NAN, NAN};
  };
  static constexpr int kFresh = 4;
  std::array<Slot, 3> slots_;
  std::atomic<int> middle_{1};  // index | kFresh when written since the reader's last swap
  int back_ = 0, front_ = 2;    // writer's and reader's own
  int decimation_ = 10;
  std::uint64_t count_ = 0;
  // Step costs (control thread: acc_*, ring writes; reader: tail_).
  const runtime::PatternHandover* handover_ = nullptr;
  StepCostSample acc_;
  std::uint64_t acc_done_ = 0, acc_base_ = 0;
  double last_t_ = -1.0;
  static constexpr std::size_t kRing = 64;
  std::array<StepCostSample, kRing> ring_{};
  std::atomic<std::uint64_t> head_{0};
  std::uint64_t tail_ = 0;
};

/// A decimated depth cloud of one frame in the world frame, with the camera it came from.
struct DepthPreview {
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence = 0;
  model::CameraIntrinsics intrinsics;
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  std::vector<float> xyz;  ///< x, y, z per point (m, world); empty when the cloud was not wanted
};

/// Latest-value slot of depth previews: the perception stage offers every frame; at most `rate`
/// times a second its camera is kept, and its depth decimated (a regular pixel grid, at most
/// max_points valid points) only while the telemetry thread wants the cloud.
class DepthPreviewSlot {
 public:
  explicit DepthPreviewSlot(int max_points = 3000, double rate = 5.0);
  void offer(const model::RgbdFrame& frame);  ///< source thread (allocates when due)
  std::shared_ptr<const DepthPreview> latest() const { return slot_.load(std::memory_order_acquire); }
  void want(bool on) { wanted_.store(on, std::memory_order_relaxed); }  ///< telemetry thread
  int maxPoints() const { return max_points_; }

 private:
  int max_points_;
  std::int64_t period_ns_;
  std::int64_t next_ns_ = 0;  ///< source thread only
  std::atomic<bool> wanted_{false};
  std::atomic<std::shared_ptr<const DepthPreview>> slot_;
};

/// What the perception stage shows: its latest world snapshot and depth preview.
struct PerceptionTelemetry {
  const model::SnapshotChannel* snapshots = nullptr;
  DepthPreviewSlot* depth = nullptr;
};

/// What the walking stage shows and what the dashboard's commands do to it.
struct WalkTelemetry {
  const model::Model* model = nullptr;
  const sim::Scene* scene = nullptr;
  const control::ControlStage* control = nullptr;
  const runtime::PatternHandover* handover = nullptr;
  PostureTap* posture = nullptr;
  const planning::WalkingConfig* walking_config = nullptr;  ///< foot geometry
  double planning_budget = 0.0;  ///< s per leg (footstep planner)
  double evaluation_budget = 0.0;  ///< s per step (kinematic evaluation); <= 0: the step's T_step
  std::function<void()> estop;
  std::function<int()> reset_estop;        ///< control::EStopResetResult as int
  std::function<void(bool)> set_walking;   ///< false: no new leg after the current one
  std::function<bool()> walking;           ///< walking enabled
  std::function<void(double, double, double)> set_goal;  ///< outbound goal x, y, yaw
  std::function<long()> leg;
  std::function<std::string()> phase;
};

/// What the kinematic evaluation said of one step before it ran: the predicted ∫ L_y dt with the
/// planner's parameters and with the parameters run (after re-initialisation), and its time.
struct StepEvaluationInfo {
  double cost_planned = NAN, cost_run = NAN;  ///< predicted ∫ L_y dt (first and last attempt)
  int attempts = 0;
  bool feasible = true;
  double wall_time = 0.0, budget = 0.0;       ///< s (budget: evaluation.time_budget or T_step)
  std::string reinit;                         ///< what the re-initialisation changed
};

/// A pattern handed to the loop, as the telemetry thread keeps it.
struct PlanRecord {
  std::shared_ptr<const planning::WalkingPattern> pattern;
  long leg = -1;
  double planning_time = 0.0;
  std::uint64_t ordinal = 0;  ///< the PatternHandover::patternsStarted() it runs as
  std::vector<StepEvaluationInfo> evaluations;  ///< per step (empty: not evaluated)
};

/// Shared between the stages (writers) and the telemetry publisher (reader).
class TelemetryHub final : public runtime::PipelineObserver {
 public:
  void attachWalk(const WalkTelemetry& w);
  void detachWalk();
  /// Planner thread, just before the pattern is handed over (the previous one has ended, so it
  /// will run as the handover's next pattern). Takes the step evaluations seen since the leg's
  /// footsteps were planned.
  /// `ordinal`: the PatternHandover::patternsStarted() the pattern runs as; 0: the next one (the
  /// caller is about to hand it over). `first_step`: the walk's index of the pattern's first step
  /// (the evaluations heard since the last plan are indexed by the walk's step).
  void planPublished(std::shared_ptr<const planning::WalkingPattern> pattern, long leg, double planning_time,
                     std::uint64_t ordinal = 0, std::size_t first_step = 0);
  // runtime::PipelineObserver (planner thread)
  void footstepsPlanned(const planning::FootstepPlan& plan) override;
  void stepEvaluated(std::size_t k, const planning::StepParameters& planned,
                     const planning::StepEvaluation& evaluation) override;
  /// The plan that ran as handover pattern `ordinal`, if still kept (the last few are).
  bool plan(std::uint64_t ordinal, PlanRecord& out) const;

  void attachPerception(const PerceptionTelemetry& p);
  void detachPerception();
  /// Runs fn under the lock while perception is attached (so it cannot detach meanwhile).
  bool withPerception(const std::function<void(const PerceptionTelemetry&)>& fn) const;

  /// Reader side: a copy under the lock (the pointers stay valid until detachWalk()).
  struct View {
    bool attached = false;
    WalkTelemetry walk;
    std::shared_ptr<const planning::WalkingPattern> pattern;
    long pattern_leg = -1;
    double planning_time = 0.0;
    std::uint64_t plan_version = 0;
  };
  View view() const;
  /// Holds the hub's lock while fn runs on the attached walk (HTTP commands), false when none is.
  bool withWalk(const std::function<void(const WalkTelemetry&)>& fn) const;

 private:
  mutable std::mutex mu_;
  View v_;
  std::vector<PlanRecord> plans_;  ///< the last few, oldest first
  std::vector<StepEvaluationInfo> pending_evaluations_;
  PerceptionTelemetry perception_;
};

}  // namespace overstep::daemon
