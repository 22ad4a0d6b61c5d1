#pragma once
// The safety layer every target passes before it reaches a hardware backend.
//
// Each cycle filter() turns the requested command into the one that is actually sent:
//  1. Emergency stop (latched): while latched the output is the posture held at the moment of the
//     stop with zero velocity, whatever is requested. Later commands cannot clear it; only
//     resetEStop() does, and only in a safe state (see there). triggerEStop() is lock-free and may
//     be called from any thread (or a signal handler).
//  2. Watchdog: when the request's stamp is older than `watchdog_timeout_ns` (targets stale: the
//     producer stopped) or contains non-finite values, the output holds the last safe posture with
//     zero velocity. Fresh, valid targets resume motion (rate-limited from the held posture).
//  3. Limits: qd_d clamped to +-qd_max, q_d clamped to [q_min + margin, q_max - margin] and
//     rate-limited so that |q_d(k) - q_d(k-1)| <= qd_max * dt (a position jump can never command a
//     velocity above the limit).
// filter() allocates nothing and never throws.
#include <atomic>
#include <cstdint>

#include "overstep/control/hardware.hpp"

namespace overstep::control {

struct SafetyParams {
  std::int64_t watchdog_timeout_ns = 20'000'000;  ///< targets older than this are stale (20 ms)
  double position_margin = 0.0;                   ///< rad kept away from each joint limit
  double reset_max_velocity = 0.05;               ///< rad/s: "at rest" bound for an e-stop reset
  /// rad: a measured position this far beyond a joint limit is a faulty reading (checkMeasurement)
  double measurement_tolerance = 0.02;
};

enum class SafetyMode : std::uint8_t {
  Inactive = 0,  ///< no command filtered yet since activate()
  Tracking = 1,  ///< targets pass (possibly clamped)
  Hold = 2,      ///< watchdog: holding the last safe posture
  EStop = 3,     ///< emergency stop latched
};
const char* toString(SafetyMode m);

enum class EStopResetResult : std::uint8_t {
  Ok = 0,
  NotLatched,         ///< nothing to reset
  InputAsserted,      ///< the e-stop input (external) is still asserted
  RobotMoving,        ///< measured velocities above reset_max_velocity
  OutsideLimits,      ///< measured posture outside the joint limits
  NoFreshState,       ///< the robot's state is older than the state watchdog (ControlStage)
};
const char* toString(EStopResetResult r);

struct SafetyCounters {
  std::uint64_t cycles = 0;
  std::uint64_t position_clamps = 0;   ///< joint-cycles whose q_d was clamped to a limit
  std::uint64_t velocity_clamps = 0;   ///< joint-cycles whose qd_d was clamped
  std::uint64_t rate_limits = 0;       ///< joint-cycles whose q_d step was rate-limited
  std::uint64_t watchdog_trips = 0;    ///< transitions into Hold
  std::uint64_t stale_cycles = 0;      ///< cycles spent holding because of stale/invalid targets
  std::uint64_t invalid_commands = 0;  ///< commands with non-finite values or wrong size
  std::uint64_t estops = 0;            ///< times the e-stop latched
  std::uint64_t estop_rejected_cycles = 0;  ///< cycles a command was overridden by the e-stop
  std::uint64_t invalid_measurements = 0;   ///< joint readings rejected by checkMeasurement (e-stop)
};

class SafetyFilter {
 public:
  SafetyFilter(const std::vector<JointSpec>& joints, const SafetyParams& params);  // throws

  /// Starts filtering from the measured posture (holds it until the first fresh target).
  void start(const Eigen::VectorXd& q_measured, std::int64_t now_ns) noexcept;

  /// Filters `in` into `out` (out preallocated to numJoints()). dt = control period in seconds.
  SafetyMode filter(std::int64_t now_ns, double dt, const JointCommand& in, JointCommand& out) noexcept;

  /// Checks a joint reading before anything is computed from it: a wrong size, a non-finite
  /// position or velocity, or a position beyond a joint's limit by more than
  /// params.measurement_tolerance is a sensor or link fault on which nothing can be commanded
  /// safely, so it latches the e-stop (the last safe posture is held) and returns false. Counted
  /// in invalid_measurements. Call on the thread that calls filter().
  bool checkMeasurement(const JointState& measured) noexcept;

  /// Latches the emergency stop. Thread-safe, lock-free, async-signal-safe.
  void triggerEStop() noexcept { estop_request_.store(true, std::memory_order_release); }
  /// The state of an external e-stop input (e.g. a hardware button): while asserted the stop is
  /// latched every cycle and cannot be reset.
  void setEStopInput(bool asserted) noexcept { estop_input_.store(asserted, std::memory_order_release); }
  bool estopLatched() const noexcept { return latched_.load(std::memory_order_acquire); }

  /// Clears a latched e-stop, only when the input is released, the measured posture is within
  /// the limits and the robot is at rest. Must be called from the thread that calls filter().
  EStopResetResult resetEStop(const JointState& measured) noexcept;

  SafetyMode mode() const { return mode_; }
  const SafetyCounters& counters() const { return counters_; }
  const JointCommand& lastOutput() const { return last_; }
  const SafetyParams& params() const { return params_; }

 private:
  void hold(JointCommand& out) noexcept;

  Eigen::VectorXd q_lo_, q_hi_, qd_max_;
  SafetyParams params_;
  JointCommand last_;  ///< last command sent (the safe posture to hold)
  SafetyMode mode_ = SafetyMode::Inactive;
  SafetyCounters counters_;
  std::atomic<bool> estop_request_{false};
  std::atomic<bool> estop_input_{false};
  std::atomic<bool> latched_{false};
  bool started_ = false;
};

}  // namespace overstep::control
