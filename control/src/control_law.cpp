#include "overstep/control/control_law.hpp"

#include <cmath>
#include <stdexcept>

namespace overstep::control {

ControlLaw::ControlLaw(const model::Model& model, const model::TaskSpace& tasks,
                       const ControlLawOptions& options)
    : model_(&model),
      tasks_(&tasks),
      opt_(options),
      data_(model),
      td_(model, tasks),
      value_(static_cast<std::size_t>(tasks.taskCount())),
      e_(Eigen::VectorXd::Zero(tasks.rows())),
      wdot_cmd_(Eigen::VectorXd::Zero(tasks.rows())),
      tm_(tasks.rows()),
      tn_(model.nq()) {
  if (!std::isfinite(opt_.alpha) || opt_.alpha < 0.0) {
    throw std::invalid_argument("control law: alpha must be finite and >= 0");
  }
  if (!std::isfinite(opt_.drift_gain) || opt_.drift_gain < 0.0) {
    throw std::invalid_argument("control law: drift_gain must be finite and >= 0");
  }
  if (tasks.nq() != model.nq()) throw std::invalid_argument("control law: task space of another model");
}

const model::PseudoinverseInfo& ControlLaw::update(const CVecRef& q) {
  model::forwardKinematics(*model_, data_, q);
  const auto& info = model::computeTaskKinematics(*model_, data_, *tasks_, td_, opt_.damping);
  model::taskValue(*model_, data_, *tasks_, value_);
  return info;
}

const Eigen::VectorXd& ControlLaw::setTaskReference(const model::TaskValue& w_desired,
                                                    const CVecRef& wdot_desired) {
  model::taskError(*tasks_, w_desired, value_, e_);
  wdot_cmd_.noalias() = wdot_desired + opt_.drift_gain * e_;
  drift_active_ = opt_.drift_gain;
  return wdot_cmd_;
}

const Eigen::VectorXd& ControlLaw::setTaskVelocity(const CVecRef& wdot_cmd) {
  wdot_cmd_ = wdot_cmd;
  e_.setZero();
  drift_active_ = 0.0;
  return wdot_cmd_;
}

void ControlLaw::velocity(const CVecRef& u, VecRef qdot) {
  qdot.noalias() = td_.Jpinv * wdot_cmd_;
  qdot.noalias() += opt_.alpha * (td_.N * u);
}

void ControlLaw::velocityDerivative(const CVecRef& u, VecRef qdot, MatRef df_dq) {
  model::velocityFieldDerivative(*model_, data_, *tasks_, td_, wdot_cmd_, u, opt_.alpha, qdot, df_dq);
  if (drift_active_ != 0.0) {
    // ∂(J# K e)/∂q with ∂e/∂q = −J
    df_dq.noalias() -= drift_active_ * (td_.Jpinv * td_.J);
  }
}

void ControlLaw::velocityAdjoint(const CVecRef& u, const CVecRef& lambda, VecRef qdot, VecRef g) {
  model::velocityFieldAdjoint(*model_, data_, *tasks_, td_, wdot_cmd_, u, opt_.alpha, lambda, qdot, g);
  if (drift_active_ != 0.0) {
    tm_.noalias() = td_.Jpinv.transpose() * lambda;
    g.noalias() -= drift_active_ * (td_.J.transpose() * tm_);
  }
}

void ControlLaw::inputJacobian(MatRef df_du) const { df_du = opt_.alpha * td_.N; }

double ControlLaw::localInput(CostSet& costs, const CVecRef& q, VecRef u) const {
  const double L = costs.positionGradient(q, u);
  u = -u;
  return L;
}

}  // namespace overstep::control
