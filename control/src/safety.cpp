#include "overstep/control/safety.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace overstep::control {

const char* toString(SafetyMode m) {
  switch (m) {
    case SafetyMode::Inactive: return "inactive";
    case SafetyMode::Tracking: return "tracking";
    case SafetyMode::Hold: return "hold";
    case SafetyMode::EStop: return "estop";
  }
  return "?";
}

const char* toString(EStopResetResult r) {
  switch (r) {
    case EStopResetResult::Ok: return "ok";
    case EStopResetResult::NotLatched: return "e-stop not latched";
    case EStopResetResult::InputAsserted: return "e-stop input still asserted";
    case EStopResetResult::RobotMoving: return "robot not at rest";
    case EStopResetResult::OutsideLimits: return "measured posture outside joint limits";
    case EStopResetResult::NoFreshState: return "no fresh state from the robot";
  }
  return "?";
}

SafetyFilter::SafetyFilter(const std::vector<JointSpec>& joints, const SafetyParams& params) : params_(params) {
  validateJoints(joints);
  if (params.watchdog_timeout_ns <= 0) throw std::invalid_argument("safety: watchdog_timeout_ns must be > 0");
  if (!std::isfinite(params.position_margin) || params.position_margin < 0.0)
    throw std::invalid_argument("safety: position_margin must be >= 0");
  if (!std::isfinite(params.reset_max_velocity) || params.reset_max_velocity <= 0.0)
    throw std::invalid_argument("safety: reset_max_velocity must be > 0");
  if (!std::isfinite(params.measurement_tolerance) || params.measurement_tolerance < 0.0)
    throw std::invalid_argument("safety: measurement_tolerance must be >= 0");
  const int n = static_cast<int>(joints.size());
  q_lo_.resize(n);
  q_hi_.resize(n);
  qd_max_.resize(n);
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = joints[i];
    if (2.0 * params.position_margin >= j.q_max - j.q_min)
      throw std::invalid_argument("safety: position_margin leaves no range for joint '" + j.name + "'");
    q_lo_[i] = j.q_min + params.position_margin;
    q_hi_[i] = j.q_max - params.position_margin;
    qd_max_[i] = j.qd_max;
  }
  last_.resize(n);
  last_.q_d = (q_lo_ + q_hi_) * 0.5;
}

void SafetyFilter::start(const Eigen::VectorXd& q_measured, std::int64_t now_ns) noexcept {
  if (q_measured.size() == q_lo_.size() && q_measured.allFinite())
    last_.q_d = q_measured.cwiseMax(q_lo_).cwiseMin(q_hi_);
  last_.qd_d.setZero();
  last_.stamp_ns = now_ns;
  mode_ = SafetyMode::Hold;
  started_ = true;
}

void SafetyFilter::hold(JointCommand& out) noexcept {
  last_.qd_d.setZero();
  out.q_d = last_.q_d;
  out.qd_d.setZero();
}

SafetyMode SafetyFilter::filter(std::int64_t now_ns, double dt, const JointCommand& in, JointCommand& out) noexcept {
  ++counters_.cycles;
  const Eigen::Index n = q_lo_.size();
  const bool valid = in.q_d.size() == n && in.qd_d.size() == n && in.q_d.allFinite() && in.qd_d.allFinite();
  if (!started_) {
    start(valid ? in.q_d : last_.q_d, now_ns);
  }
  out.stamp_ns = now_ns;

  // 1. Emergency stop: latched, overrides everything.
  const bool requested = estop_request_.exchange(false, std::memory_order_acq_rel);
  if (requested || estop_input_.load(std::memory_order_acquire)) {
    if (!latched_.load(std::memory_order_relaxed)) {
      latched_.store(true, std::memory_order_release);
      ++counters_.estops;
    }
  }
  if (latched_.load(std::memory_order_relaxed)) {
    hold(out);
    ++counters_.estop_rejected_cycles;
    mode_ = SafetyMode::EStop;
    return mode_;
  }

  // 2. Watchdog: invalid or stale targets hold the last safe posture.
  if (!valid) ++counters_.invalid_commands;
  const bool stale = now_ns - in.stamp_ns > params_.watchdog_timeout_ns;
  if (!valid || stale || !(dt > 0.0)) {
    if (mode_ != SafetyMode::Hold) ++counters_.watchdog_trips;
    ++counters_.stale_cycles;
    hold(out);
    mode_ = SafetyMode::Hold;
    return mode_;
  }

  // 3. Limits: velocity clamp, position clamp, rate limit against the last output.
  for (Eigen::Index i = 0; i < n; ++i) {
    double v = in.qd_d[i];
    if (v > qd_max_[i]) {
      v = qd_max_[i];
      ++counters_.velocity_clamps;
    } else if (v < -qd_max_[i]) {
      v = -qd_max_[i];
      ++counters_.velocity_clamps;
    }
    double q = in.q_d[i];
    if (q > q_hi_[i]) {
      q = q_hi_[i];
      ++counters_.position_clamps;
      if (v > 0.0) v = 0.0;
    } else if (q < q_lo_[i]) {
      q = q_lo_[i];
      ++counters_.position_clamps;
      if (v < 0.0) v = 0.0;
    }
    const double max_step = qd_max_[i] * dt;
    const double step = q - last_.q_d[i];
    if (step > max_step) {
      q = last_.q_d[i] + max_step;
      ++counters_.rate_limits;
    } else if (step < -max_step) {
      q = last_.q_d[i] - max_step;
      ++counters_.rate_limits;
    }
    out.q_d[i] = q;
    out.qd_d[i] = v;
  }
  last_.q_d = out.q_d;
  last_.qd_d = out.qd_d;
  last_.stamp_ns = now_ns;
  mode_ = SafetyMode::Tracking;
  return mode_;
}

bool SafetyFilter::checkMeasurement(const JointState& m) noexcept {
  const Eigen::Index n = q_lo_.size();
  bool ok = m.q.size() == n && m.qd.size() == n && m.q.allFinite() && m.qd.allFinite();
  for (Eigen::Index i = 0; ok && i < n; ++i) {
    const double lo = q_lo_[i] - params_.position_margin - params_.measurement_tolerance;
    const double hi = q_hi_[i] + params_.position_margin + params_.measurement_tolerance;
    ok = m.q[i] >= lo && m.q[i] <= hi;
  }
  if (ok) return true;
  ++counters_.invalid_measurements;
  triggerEStop();
  return false;
}

EStopResetResult SafetyFilter::resetEStop(const JointState& measured) noexcept {
  if (!latched_.load(std::memory_order_acquire)) return EStopResetResult::NotLatched;
  if (estop_input_.load(std::memory_order_acquire)) return EStopResetResult::InputAsserted;
  const Eigen::Index n = q_lo_.size();
  if (measured.q.size() != n || measured.qd.size() != n || !measured.q.allFinite() || !measured.qd.allFinite())
    return EStopResetResult::OutsideLimits;
  if (measured.qd.cwiseAbs().maxCoeff() > params_.reset_max_velocity) return EStopResetResult::RobotMoving;
  // Against the raw joint limits (the margin is for commands only).
  for (Eigen::Index i = 0; i < n; ++i) {
    const double lo = q_lo_[i] - params_.position_margin, hi = q_hi_[i] + params_.position_margin;
    if (measured.q[i] < lo || measured.q[i] > hi) return EStopResetResult::OutsideLimits;
  }
  estop_request_.store(false, std::memory_order_release);
  latched_.store(false, std::memory_order_release);
  mode_ = SafetyMode::Hold;  // motion resumes only with fresh targets, rate-limited from the hold
  return EStopResetResult::Ok;
}

}  // namespace overstep::control
