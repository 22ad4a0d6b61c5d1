#pragma once
// The control stage of overstepd: the 1 kHz loop that reads the hardware, runs the feedback
// controller on the current reference, passes the targets through the safety filter and writes
// them — read → update → write, as ros2_control does it. API for the daemon:
//
//   ControlStage stage(model, tasks, costs, std::make_unique<SimRobot>(...), config);
//   stage.configure();                 // hardware configure (exceptions only from constructors)
//   stage.setReferenceSource(&src);    // any time; latest value wins (lock-free)
//   stage.activate();                  // hardware activate, controller at the measured posture,
//                                      // loop thread started (SCHED_FIFO when permitted)
//   stage.stats();                     // any thread, lock-free snapshot (for /metrics)
//   stage.loopStats();                 // the histograms themselves (cycle time, jitter, latency)
//   stage.estop(); stage.resetEStop(); // latched e-stop; reset only in a safe state
//   stage.deactivate();                // loop stopped and joined, hardware deactivated
//
// Timing and overruns (the catch-up policy). Cycle k runs at deadline D_k of the loop's
// absolute grid (D_k = t0 + k * period) and integrates the controller from D_k to D_k + period:
// the target it sends is the one for the next deadline. When a cycle overruns, the loop skips the
// deadlines already past (RtLoop) and the next cycle runs at a later D_j. Then:
//  - the reference advances with wall time: it is evaluated at D_j (the source's clock never
//    stops or slows down because the loop was late);
//  - the integration covers the real elapsed time: before the regular step, the controller
//    catches up over the skipped interval [D_{k+1}, D_j) in steps of one period, each with the
//    reference at its own start (what the missed cycles would have computed), at most
//    max_catch_up_steps of them. Longer gaps are integrated in equal steps no longer than
//    max_catch_up_step: the drift feedback (K_w, eq. 29) integrated explicitly is stable only
//    for steps h < 2/K_w, and a 2 s stall cut into 16 steps of 125 ms made the model diverge
//    (joint limits overrun by 10^5 rad). A gap longer than max_catch_up_time is a stall, not an
//    overrun: the first max_catch_up_time of it is caught up, and over the rest the reference
//    clock stands still, as it does while the robot is held (the pattern resumes where the stall
//    left it; ControlStageStats::stall_pauses counts them). The model state therefore never lags
//    the reference, and the task error does not grow with misses;
//  - the hardware is read with the elapsed time D_j - D_k (the sim servo lives through it), and
//    the safety filter's rate limit spans the same elapsed time, because the new target lies that
//    much later than the previous one: the filter sees a continuous command, no jump.
// Catch-up steps do no hardware I/O and pass no safety filter; the observer sees each of them.
// Without a reference (or when the source returns false) the stage keeps commanding the current
// model posture at rest; the safety filter's watchdog holds the robot if the loop itself stops
// producing targets.
//
// Start, faults and recovery (the robot side may be real: control/UDP_PROTOCOL.md).
//  - Start: activate() seeds the controller with the measured posture. When it differs from the
//    initial state (setInitialState, consistent with the reference at t = 0) by more than
//    approach_tolerance, the stage first moves the actuated joints there along a minimum-jerk
//    joint-space path (peak speed approach_speed_fraction * qd_max, at least
//    approach_min_duration); the reference clock starts when the approach ends.
//  - State watchdog: a measurement older than state_hold_timeout_ns (its stamp; a failed read
//    keeps the old stamp) stops tracking: the controller and the reference clock stand still and
//    the safety filter holds the last posture (commands carry the hold flag). Older than
//    state_estop_timeout_ns: the e-stop latches. Fresh state within that time resumes tracking
//    where it stopped.
//  - The robot's e-stop (JointState::estop): its rising edge latches ours; while the robot
//    reports it nothing is tracked (commands carry the hold flag once ours is reset).
//  - While our e-stop is latched every command carries JointCommand::estop, the posture held at
//    the stop is sent, and the controller and the reference clock stand still.
//  - Recovery, in this order: resetEStop() (succeeds only with fresh state, the robot at rest and
//    within its limits), then the robot's own reset (its e-stop would latch again on a command
//    that still carries the flag). When both are clear the controller is re-seeded with the
//    measured posture, approaches the posture where it stopped, and the reference resumes from the
//    instant it stopped.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "overstep/control/feedback_controller.hpp"
#include "overstep/control/hardware.hpp"
#include "overstep/control/rt_loop.hpp"
#include "overstep/control/safety.hpp"
#include "overstep/control/stabilizer.hpp"
#include "overstep/control/world_handover.hpp"

namespace overstep::control {

class ObstacleDistances;

/// Supplies w_id(t), ẇ_id(t) (and optionally u_opt(t)) to the control loop. Called on the control
/// thread: must not block, allocate or throw. t in seconds of the source's own clock, which starts
/// at 0 when the source is set.
class ReferenceSource {
 public:
  virtual ~ReferenceSource() = default;
  /// Fills `ref` for time t. Returns false when there is nothing to track (the stage holds).
  virtual bool reference(double t, ControlReference& ref) noexcept = 0;
  /// True once the source has nothing more to say (e.g. the end of a walking pattern).
  virtual bool finished(double /*t*/) const noexcept { return false; }
};

/// Called on the control thread after every controller step — each cycle's, and each catch-up
/// step after an overrun (must not block, allocate or throw). For recorders such as
/// `overstep walk`; set before activate().
class CycleObserver {
 public:
  virtual ~CycleObserver() = default;
  /// t: reference time (s, source clock); has_reference false while holding.
  virtual void onCycle(double t, bool has_reference, const ControlDiagnostics& diagnostics,
                       const Eigen::VectorXd& q_model, const Eigen::VectorXd& qdot_model,
                       const JointState& measured, const JointCommand& sent) noexcept = 0;
};

struct ControlStageConfig {
  FeedbackConfig feedback;
  SafetyParams safety;
  RtParams rt;
  /// Most catch-up steps one cycle runs after an overrun (>= 1; see the timing notes above). Each
  /// costs one controller step (about 17 us for lola, BENCHMARKS.md), so the default (a stall of
  /// up to 16 ms is integrated exactly) keeps a catch-up within about a third of a period.
  int max_catch_up_steps = 16;
  /// Longest step of a catch-up over a longer gap [s]: explicit Euler on the drift feedback
  /// e' = -K_w e is monotone for h <= 1/K_w (lola: K_w = 50/s, 20 ms); 2 ms keeps h K_w = 0.1
  /// and the error of holding the reference over a step (v h) below 1 mm at walking speeds
  /// (5 ms gave 1.26 mm and joint speeds 2 % above their limit in the model).
  double max_catch_up_step = 0.002;
  /// Longest gap caught up [s] (at most max_catch_up_time / max_catch_up_step steps, 1000 by
  /// default: ~17 ms of controller time for lola); beyond it the reference clock pauses.
  double max_catch_up_time = 2.0;
  /// State watchdog (see the header): older measurements hold, then latch the e-stop.
  std::int64_t state_hold_timeout_ns = 20'000'000;
  std::int64_t state_estop_timeout_ns = 100'000'000;
  /// Start-up approach from the measured posture to the initial state (see the header).
  double approach_tolerance = 1e-3;      ///< rad: a larger joint difference is approached
  double approach_speed_fraction = 0.2;  ///< peak joint speed as a fraction of its qd_max
  double approach_min_duration = 0.5;    ///< s
  /// Walking stabilisation (stabilizer.hpp). The stage runs it (its estimate at least) when the
  /// task space has its foot and torso tasks; enabled without them is a configuration error.
  StabilizerConfig stabilizer;
};

inline constexpr int kMaxReportedTerms = 16;

/// A lock-free snapshot of what the stage did (plain values; copy it out with stats()).
struct ControlStageStats {
  LifecycleState hardware = LifecycleState::Unconfigured;
  SafetyMode safety_mode = SafetyMode::Inactive;
  bool estop_latched = false;
  bool running = false;
  std::uint64_t cycles = 0, missed_cycles = 0, overruns = 0, task_errors = 0;
  std::uint64_t hardware_read_errors = 0, hardware_write_errors = 0, controller_failures = 0;
  std::uint64_t watchdog_trips = 0, position_clamps = 0, velocity_clamps = 0, rate_limits = 0;
  std::uint64_t catch_up_events = 0;   ///< cycles that caught up over skipped deadlines
  std::uint64_t catch_up_steps = 0;    ///< controller steps run for skipped deadlines
  std::uint64_t stall_pauses = 0;      ///< gaps longer than max_catch_up_time (the reference paused)
  std::uint64_t reference_cycles = 0;  ///< controller steps that had a reference
  double reference_time = 0.0;         ///< s, time of the source's clock at the last cycle
  std::int64_t last_cycle_ns = 0;      ///< CLOCK_MONOTONIC wake time of the last cycle (0: none yet)
  double L_y = 0.0;
  int term_count = 0;
  std::array<double, kMaxReportedTerms> terms{};
  double min_self_distance = INFINITY, min_obstacle_distance = INFINITY;
  double task_error = 0.0, task_error_max = 0.0;  ///< m, last and max since activation
  double joint_margin = INFINITY;
  double rca_offset = 0.0;  ///< |x_RCA| m
  // State watchdog, robot e-stop and start-up approach.
  std::uint64_t state_holds = 0;    ///< times the state watchdog stopped tracking
  std::uint64_t state_estops = 0;   ///< times the state watchdog latched the e-stop
  std::uint64_t robot_estops = 0;   ///< times the robot reported its e-stop (rising edges)
  std::uint64_t approaches = 0;     ///< start-up / recovery approaches begun
  bool state_hold = false;          ///< the state watchdog holds now
  bool robot_estop = false;         ///< the robot reports its e-stop now
  bool approaching = false;         ///< an approach is running
  double state_age = 0.0;           ///< s, age of the measurement at the last cycle
  double approach_duration = 0.0;   ///< s, of the last approach
  // Walking stabilisation: its estimate from the F/T sensors and the IMU (NaN: no sensors).
  bool stabilizer_enabled = false;
  double cop_x = NAN, cop_y = NAN;            ///< m, measured total CoP (world)
  double cop_ref_x = NAN, cop_ref_y = NAN;    ///< m, the pattern's CoP reference
  double inclination_roll = NAN, inclination_pitch = NAN;  ///< rad, upper body vs its reference
  double force_left = NAN, force_right = NAN;  ///< N, normal force of each foot
  double height_offset = 0.0;                 ///< m, δz of the height-difference control
};

class ControlStage final : public CycleTask {
 public:
  /// Throws std::invalid_argument on inconsistent sizes (hardware joints vs model).
  ControlStage(const model::Model& model, const model::TaskSpace& tasks, const CostSet& costs,
               std::unique_ptr<HardwareComponent> hardware, const ControlStageConfig& config);
  ~ControlStage() override;

  HardwareStatus configure();
  /// Model state q_M (floating base included) to start from, e.g. a posture consistent with the
  /// first reference; only while not running (the actuated part is then re-read from the hardware).
  void setInitialState(const Eigen::VectorXd& q);
  void setObserver(CycleObserver* observer) noexcept { observer_ = observer; }
  /// Activates the hardware and starts the loop on its own thread (start_thread = false: drive
  /// the cycles yourself with stepOnce(), e.g. faster than real time). Returns Error (nothing
  /// started) when the hardware cannot be activated or read. `report` receives the real-time
  /// setup result (warnings).
  HardwareStatus activate(RtSetupReport* report = nullptr, bool start_thread = true);
  HardwareStatus deactivate();

  /// Sets the reference (latest value wins). The source must stay alive until it was replaced and
  /// one further cycle ran, or the stage was deactivated. nullptr = hold.
  void setReferenceSource(ReferenceSource* source) noexcept;
  /// The collision worlds of the controller's obstacle cost come from `handover` from now on: each
  /// cycle adopts the newest published world before the controller runs (lock-free, no
  /// allocation). Only while the loop is not running; the handover must outlive the stage's loop.
  /// nullptr: keep the world the costs were built with. False when the costs have no obstacle term.
  bool setWorldHandover(WorldHandover* handover) noexcept;
  void estop() noexcept { safety_.triggerEStop(); }
  /// Requests an e-stop reset; performed by the control thread at its next cycle in a safe state.
  /// Returns the result of the last attempt (NotLatched when nothing to do).
  EStopResetResult resetEStop() noexcept;

  ControlStageStats stats() const noexcept;
  const LoopStats& loopStats() const noexcept { return loop_.stats(); }
  const std::vector<std::string>& termNames() const noexcept { return fc_.termNames(); }
  /// Diagnostics of the last cycle (read it on the thread that runs the cycles).
  const ControlDiagnostics& diagnostics() const noexcept { return fc_.diagnostics(); }
  /// The reference of the last cycle (read it on the thread that runs the cycles).
  const ControlReference& reference() const noexcept { return ref_; }
  const SafetyFilter& safety() const noexcept { return safety_; }
  const FeedbackController& controller() const noexcept { return fc_; }
  /// The walking stabilisation, nullptr when the task space has no foot/torso tasks. Its state()
  /// is written by the thread that runs the cycles.
  const Stabilizer* stabilizer() const noexcept { return stab_.get(); }
  HardwareComponent& hardware() noexcept { return *hw_; }
  /// Runs cycles on the calling thread instead of the loop thread (tests, --no-realtime runs
  /// faster than real time): one update() per call with the given simulated time.
  bool stepOnce(std::int64_t now_ns) noexcept;

  bool update(std::int64_t now_ns, std::int64_t deadline_ns, std::int64_t period_ns) noexcept override;

 private:
  bool cycle(std::int64_t now_ns, std::int64_t deadline_ns) noexcept;
  /// Starts an approach from the current actuated model posture to approach_to_ (actuated).
  void beginApproach() noexcept;

  const model::Model* model_;
  const model::TaskSpace* tasks_;
  ControlStageConfig cfg_;
  std::unique_ptr<HardwareComponent> hw_;
  FeedbackController fc_;
  std::unique_ptr<Stabilizer> stab_;
  SafetyFilter safety_;
  RtLoop loop_;
  ControlReference ref_;
  JointState meas_;
  JointCommand cmd_, out_;
  std::atomic<ReferenceSource*> pending_source_{nullptr};
  std::atomic<bool> source_changed_{false};
  ReferenceSource* source_ = nullptr;
  std::int64_t source_t0_ = 0;
  std::int64_t model_time_ = 0;  ///< ns, time the controller state corresponds to
  bool first_cycle_ = true;
  bool have_reference_ = false;
  CycleObserver* observer_ = nullptr;
  WorldHandover* world_handover_ = nullptr;
  ObstacleDistances* obstacle_set_ = nullptr;
  std::atomic<bool> reset_request_{false};
  std::atomic<int> reset_result_{static_cast<int>(EStopResetResult::NotLatched)};

  // published (relaxed atomics)
  std::atomic<std::uint64_t> read_errors_{0}, write_errors_{0}, ctrl_failures_{0}, ref_cycles_{0};
  std::atomic<std::uint64_t> catch_up_events_{0}, catch_up_steps_{0}, stall_pauses_{0};
  std::atomic<std::int64_t> last_cycle_ns_{0};
  std::atomic<double> ref_time_{0.0}, L_y_{0.0}, min_self_{INFINITY}, min_obs_{INFINITY}, task_err_{0.0},
      task_err_max_{0.0}, joint_margin_{INFINITY}, rca_{0.0};
  std::array<std::atomic<double>, kMaxReportedTerms> terms_{};
  // start-up approach and the posture it leads to; watchdog and e-stop state (control thread)
  Eigen::VectorXd q_init_, approach_from_, approach_to_, approach_q_, approach_qd_;
  bool have_initial_ = false, approaching_ = false, link_hold_ = false, link_estop_ = false, robot_estop_ = false;
  std::int64_t approach_t0_ = 0, approach_ns_ = 0, last_deadline_ = 0;
  std::atomic<std::uint64_t> state_holds_{0}, state_estops_{0}, robot_estops_{0}, approaches_{0};
  std::atomic<bool> pub_hold_{false}, pub_robot_estop_{false}, pub_approaching_{false};
  std::atomic<double> state_age_{0.0}, approach_s_{0.0};
  std::atomic<int> safety_mode_{0};
  std::array<std::atomic<double>, 9> stab_pub_{};
  std::atomic<std::uint64_t> sc_watchdog_{0}, sc_pos_{0}, sc_vel_{0}, sc_rate_{0};
};

}  // namespace overstep::control
