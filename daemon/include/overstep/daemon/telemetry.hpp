#pragma once
// Telemetry of overstepd for the dashboard, Foxglove and MCAP recordings.
//
// Threads and data flow:
//   control thread (1 kHz)  -> PostureTap (a lock-free triple buffer, written every `decimation`
//                              cycles; no lock, no allocation)
//   planner thread          -> TelemetryHub::planPublished (the walking pattern handed over; mutex)
//   telemetry thread        <- reads the tap, ControlStage::stats() (atomics), the pattern at the
//                              handover's pattern time, the lifecycle snapshot; computes forward
//                              kinematics and the posed SSVs with its own model::Data; encodes JSON
//                              and hands it to web::FoxgloveServer::publish (and to the MCAP file).
//   HTTP thread             -> command routes (POST /api/...) -> WalkCommands (atomics / short lock)
//
// The walking stage attaches itself (attachWalk) in configure() and detaches before its objects go.
#include <Eigen/Core>

#include <array>
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"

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

/// The model posture of the control loop, sampled lock-free: the control thread writes every
/// `decimation`-th cycle into one of three preallocated buffers and swaps it in with one atomic
/// exchange; the reader swaps out the newest. One writer, one reader.
class PostureTap final : public control::CycleObserver {
 public:
  PostureTap(int nq, int decimation);
  void onCycle(double t, bool has_reference, const control::ControlDiagnostics& diagnostics,
               const Eigen::VectorXd& q_model, const Eigen::VectorXd& qdot_model,
               const control::JointState& measured, const control::JointCommand& sent) noexcept override;
  /// Copies the newest sample into q (resized once); false when nothing new since the last call.
  bool read(Eigen::VectorXd& q, double& t);

 private:
  struct Slot {
    Eigen::VectorXd q;
    double t = 0.0;
  };
  static constexpr int kFresh = 4;
  std::array<Slot, 3> slots_;
  std::atomic<int> middle_{1};  // index | kFresh when written since the reader's last swap
  int back_ = 0, front_ = 2;    // writer's and reader's own
  int decimation_ = 10;
  std::uint64_t count_ = 0;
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
  std::function<void()> estop;
  std::function<int()> reset_estop;        ///< control::EStopResetResult as int
  std::function<void(bool)> set_walking;   ///< false: no new leg after the current one
  std::function<bool()> walking;           ///< walking enabled
  std::function<void(double, double, double)> set_goal;  ///< outbound goal x, y, yaw
  std::function<long()> leg;
  std::function<std::string()> phase;
};

/// Shared between the walking stage (writer) and the telemetry publisher (reader).
class TelemetryHub {
 public:
  void attachWalk(const WalkTelemetry& w);
  void detachWalk();
  /// Planner thread: a pattern was handed to the loop.
  void planPublished(std::shared_ptr<const planning::WalkingPattern> pattern, long leg, double planning_time);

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
};

}  // namespace overstep::daemon
