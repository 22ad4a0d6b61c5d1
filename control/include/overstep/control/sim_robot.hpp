#pragma once
// `sim` backend: a simulated robot whose joints track their targets through a servo model.
//
// Servo model per joint (position servo with velocity feed-forward, bandwidth omega = 2*pi*f):
//   qd_servo = qd_d + omega * (q_d - q)
// integrated exactly for the lag part over each period (error decays by exp(-omega*dt)), then
// limited to |qd| <= qd_max and to the hard stops [q_min, q_max] (the "mechanics"), plus optional
// white measurement noise (Gaussian, deterministic seed). The servo is usable on its own (the UDP
// test peer runs the same model on the far side of the socket).
#include <cstdint>
#include <random>

#include "overstep/control/hardware.hpp"

namespace overstep::control {

struct ServoParams {
  double bandwidth_hz = 40.0;       ///< closed-loop position bandwidth (first-order lag)
  double noise_stddev = 0.0;        ///< rad, measurement noise; 0 = none
  std::uint64_t seed = 1;           ///< noise seed (same seed, same run)
  bool enforce_velocity_limit = true;
  bool enforce_position_limit = true;
};

/// Per-joint servo state, preallocated. step() allocates nothing.
class ServoModel {
 public:
  ServoModel(const std::vector<JointSpec>& joints, const ServoParams& params);  // throws on bad params

  /// Sets the true joint positions (e.g. initial posture), zero velocity.
  void reset(const Eigen::VectorXd& q0);
  /// Advances the servo by dt seconds towards the targets.
  void step(const Eigen::VectorXd& q_d, const Eigen::VectorXd& qd_d, double dt) noexcept;
  /// Measured state: true state plus noise (noise is drawn per call).
  void measure(Eigen::VectorXd& q_meas, Eigen::VectorXd& qd_meas) noexcept;

  const Eigen::VectorXd& q() const { return q_; }    ///< true position
  const Eigen::VectorXd& qd() const { return qd_; }  ///< true velocity
  const ServoParams& params() const { return params_; }
  /// Number of steps in which a joint was stopped by a hard stop / velocity limit.
  std::uint64_t positionLimitHits() const { return pos_hits_; }
  std::uint64_t velocityLimitHits() const { return vel_hits_; }

 private:
  Eigen::VectorXd q_min_, q_max_, qd_max_, q_, qd_;
  ServoParams params_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  std::uint64_t pos_hits_ = 0, vel_hits_ = 0;
};

/// The `sim` hardware backend. write() latches the targets, read() advances the servo by the
/// period since the previous read and reports the measured positions.
class SimRobot final : public HardwareComponent {
 public:
  SimRobot(std::vector<JointSpec> joints, const ServoParams& params, const Eigen::VectorXd& q0);

  const char* backendName() const override { return "sim"; }
  const ServoModel& servo() const { return servo_; }
  /// Re-initialises the true posture (only when not Active; returns Error otherwise).
  HardwareStatus setPosture(const Eigen::VectorXd& q0);
  std::uint64_t writes() const { return writes_; }

 protected:
  HardwareStatus onActivate() override;
  HardwareStatus onRead(std::int64_t now_ns, std::int64_t period_ns, JointState& out) noexcept override;
  HardwareStatus onWrite(std::int64_t now_ns, const JointCommand& cmd) noexcept override;

 private:
  ServoModel servo_;
  Eigen::VectorXd q_d_, qd_d_;
  std::uint64_t writes_ = 0;
};

}  // namespace overstep::control
