#pragma once
// A stage of overstepd (perception, planner, controller, robot backend, ...) and the lifecycle that
// drives the stages, modelled on ros2_control's managed components:
//
//   unconfigured --configure--> inactive --activate--> active --deactivate--> inactive
//        any --shutdown--> finalized;   a transition that throws leaves the stage in `error`.
//
// Transitions run on the daemon's main thread, one stage at a time, in the order the stages were
// added (deactivate and shutdown in reverse order), and every one is logged with its duration.
// A transition reports failure by throwing (configuration time: exceptions with a clear message);
// the daemon keeps running and serving /healthz, and /readyz names the stage and its error.
//
// Threads: ready() and status() are called from the HTTP thread while the stage runs, so they must
// only read atomics or otherwise thread-safe state. Real-time threads of a stage write their
// figures to the web::MetricsRegistry handles obtained in configure() (atomics only).
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/realtime.hpp"

namespace overstep::web {
class MetricsRegistry;
}
namespace overstep::model {
class SnapshotChannel;
}
namespace overstep::daemon {
class TelemetryHub;
class PostureTap;
}

namespace overstep::daemon {

enum class StageState { Unconfigured, Inactive, Active, Finalized, Error };
const char* stateName(StageState s);

/// What stages hand each other at configure time, in start-up order (perception configures before
/// walking). Owned by the daemon; pointers stay valid until the stages are shut down.
struct StageLinks {
  /// The perception stage's world snapshots (null: no perception stage runs). The walking stage
  /// plans on them (walking.world).
  const model::SnapshotChannel* snapshots = nullptr;
  /// Set by the perception stage when its source is the simulated head camera: the posture the
  /// camera renders from. The walking stage's control loop writes it (a lock-free triple buffer).
  std::shared_ptr<PostureTap> posture;
};

/// What a stage gets at configure time. References stay valid until the stage is shut down.
struct StageContext {
  const Config& config;             ///< the whole validated overstepd configuration
  web::MetricsRegistry& metrics;    ///< register the stage's figures here
  const RealtimeSettings& realtime; ///< for the stage's real-time thread (control loop)
  TelemetryHub* telemetry = nullptr; ///< the dashboard's (null when it is disabled)
  StageLinks* links = nullptr;      ///< hand-overs between stages (null in unit tests)
};

class Stage {
 public:
  virtual ~Stage() = default;

  /// Short, stable name: used in logs, metrics labels and /readyz ("perception", "planner").
  virtual std::string_view name() const = 0;

  /// Read the stage's section of ctx.config, load its data (robot model, scene, recording),
  /// allocate buffers, register metrics. Throw on any problem, naming the file or key.
  virtual void configure(const StageContext& ctx) = 0;
  /// Start the stage's thread(s).
  virtual void activate() = 0;
  /// Stop the thread(s), promptly (well under a second): SIGTERM must finish within 2 s. A stage
  /// that moves the robot first brings it to rest (bounded by its own stop timeout, see there).
  virtual void deactivate() = 0;
  /// Release what configure() acquired.
  virtual void shutdown() {}

  /// SIGHUP with a valid file: `changed` lists the keys (reloadable or not) whose value changed;
  /// apply the reloadable ones of this stage. Called in any state but finalized/error.
  virtual void reload(const Config& config, const std::vector<std::string>& changed) {
    (void)config;
    (void)changed;
  }

  /// Active and doing its job (e.g. a first frame processed). Thread-safe. Default: true.
  virtual bool ready() const { return true; }
  /// The stage's threads are alive (not stalled). Polled by the main loop before every systemd
  /// WATCHDOG=1 and by /healthz: a stage that is not live withholds the watchdog, so systemd
  /// restarts the service. `why` receives the reason. Thread-safe. Default: true.
  virtual bool live(std::string* why) const {
    (void)why;
    return true;
  }
  /// One line for /readyz and the log ("frame 1204, 29.8 Hz"). Thread-safe. Default: empty.
  virtual std::string status() const { return {}; }

  StageState state() const { return state_.load(std::memory_order_acquire); }

 private:
  friend class Lifecycle;
  std::atomic<StageState> state_{StageState::Unconfigured};
};

/// The daemon's own state, exported on /metrics and /readyz.
enum class DaemonState {
  Unconfigured,
  Configuring,
  Inactive,
  Activating,
  Active,
  Deactivating,
  ShuttingDown,
  Finalized
};
const char* stateName(DaemonState s);
inline constexpr DaemonState kAllDaemonStates[] = {
    DaemonState::Unconfigured, DaemonState::Configuring,  DaemonState::Inactive,
    DaemonState::Activating,   DaemonState::Active,       DaemonState::Deactivating,
    DaemonState::ShuttingDown, DaemonState::Finalized};
inline constexpr StageState kAllStageStates[] = {StageState::Unconfigured, StageState::Inactive,
                                                 StageState::Active, StageState::Finalized,
                                                 StageState::Error};

/// Drives the stages through their transitions. Thread-safe for the read side (snapshot, ready)
/// against the main thread's transitions.
class Lifecycle {
 public:
  Lifecycle();
  ~Lifecycle();  ///< deactivates and shuts down whatever is still up

  void add(std::unique_ptr<Stage> stage);

  /// Each returns true when every stage made the transition. Failing stages are left in `error`
  /// (their message logged and kept for /readyz); the others carry on.
  bool configure(const StageContext& ctx);
  bool activate();
  void deactivate();
  void shutdown();
  void reload(const Config& config, const std::vector<std::string>& changed);

  /// Every stage active and ready, and the daemon itself active.
  bool ready() const;
  /// Every active stage live (Stage::live); `why` names the first that is not and its reason.
  bool live(std::string* why = nullptr) const;
  DaemonState state() const { return state_.load(std::memory_order_acquire); }

  struct StageInfo {
    std::string name;
    StageState state;
    bool ready;
    std::string error;
    std::string status;
  };
  std::vector<StageInfo> snapshot() const;
  std::size_t size() const;

 private:
  void setState(DaemonState s);
  bool transition(std::size_t i, const char* what, StageState from_required, StageState to,
                  void (Stage::*fn)());

  struct Entry {
    std::unique_ptr<Stage> stage;
    std::string error;
  };
  mutable std::mutex mu_;  // guards entries_' error strings and the vector itself
  std::vector<Entry> entries_;
  std::atomic<DaemonState> state_{DaemonState::Unconfigured};
};

}  // namespace overstep::daemon
