#include "overstep/control/sim_robot.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace overstep::control {

ServoModel::ServoModel(const std::vector<JointSpec>& joints, const ServoParams& params)
    : params_(params), rng_(params.seed) {
  validateJoints(joints);
  if (!std::isfinite(params.bandwidth_hz) || params.bandwidth_hz <= 0.0)
    throw std::invalid_argument("servo: bandwidth_hz must be > 0");
  if (!std::isfinite(params.noise_stddev) || params.noise_stddev < 0.0)
    throw std::invalid_argument("servo: noise_stddev must be >= 0");
  const int n = static_cast<int>(joints.size());
  q_min_.resize(n);
  q_max_.resize(n);
  qd_max_.resize(n);
  for (int i = 0; i < n; ++i) {
    q_min_[i] = joints[i].q_min;
    q_max_[i] = joints[i].q_max;
    qd_max_[i] = joints[i].qd_max;
  }
  q_ = (q_min_ + q_max_) * 0.5;
  qd_.setZero(n);
}

void ServoModel::reset(const Eigen::VectorXd& q0) {
  if (q0.size() != q_.size()) throw std::invalid_argument("servo: reset posture has the wrong size");
  if (!q0.allFinite()) throw std::invalid_argument("servo: reset posture not finite");
  q_ = q0;
  qd_.setZero();
}

void ServoModel::step(const Eigen::VectorXd& q_d, const Eigen::VectorXd& qd_d, double dt) noexcept {
  if (!(dt > 0.0)) return;
  const double omega = 2.0 * M_PI * params_.bandwidth_hz;
  const double decay = std::exp(-omega * dt);
  for (Eigen::Index i = 0; i < q_.size(); ++i) {
    // Error dynamics e' = -omega e for a target moving with qd_d: exact over dt.
    const double target_next = q_d[i] + qd_d[i] * dt;
    const double e = q_d[i] - q_[i];
    double q_next = target_next - e * decay;
    double v = (q_next - q_[i]) / dt;
    if (params_.enforce_velocity_limit && std::abs(v) > qd_max_[i]) {
      v = std::copysign(qd_max_[i], v);
      q_next = q_[i] + v * dt;
      ++vel_hits_;
    }
    if (params_.enforce_position_limit && (q_next < q_min_[i] || q_next > q_max_[i])) {
      q_next = std::clamp(q_next, q_min_[i], q_max_[i]);
      v = (q_next - q_[i]) / dt;
      ++pos_hits_;
    }
    q_[i] = q_next;
    qd_[i] = v;
  }
}

void ServoModel::measure(Eigen::VectorXd& q_meas, Eigen::VectorXd& qd_meas) noexcept {
  q_meas = q_;
  qd_meas = qd_;
  if (params_.noise_stddev > 0.0) {
    for (Eigen::Index i = 0; i < q_meas.size(); ++i) q_meas[i] += params_.noise_stddev * noise_(rng_);
  }
}

SimRobot::SimRobot(std::vector<JointSpec> joints, const ServoParams& params, const Eigen::VectorXd& q0)
    : HardwareComponent(joints), servo_(joints, params) {
  servo_.reset(q0);
  q_d_ = q0;
  qd_d_.setZero(q0.size());
}

HardwareStatus SimRobot::setPosture(const Eigen::VectorXd& q0) {
  if (state() == LifecycleState::Active) return fail("sim: setPosture while active");
  if (q0.size() != numJoints() || !q0.allFinite()) return fail("sim: bad posture");
  servo_.reset(q0);
  q_d_ = q0;
  qd_d_.setZero();
  return HardwareStatus::Ok;
}

HardwareStatus SimRobot::onActivate() {
  // Hold where the joints are until the first target arrives.
  q_d_ = servo_.q();
  qd_d_.setZero();
  return HardwareStatus::Ok;
}

HardwareStatus SimRobot::onRead(std::int64_t now_ns, std::int64_t period_ns, JointState& out) noexcept {
  const double dt = static_cast<double>(period_ns) * 1e-9;
  servo_.step(q_d_, qd_d_, dt);
  servo_.measure(out.q, out.qd);
  out.stamp_ns = now_ns;
  out.fresh = true;
  return HardwareStatus::Ok;
}

HardwareStatus SimRobot::onWrite(std::int64_t, const JointCommand& cmd) noexcept {
  q_d_ = cmd.q_d;
  qd_d_ = cmd.qd_d;
  ++writes_;
  return HardwareStatus::Ok;
}

}  // namespace overstep::control
