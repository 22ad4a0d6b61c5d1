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
  // J and the Cholesky factor of J Jᵀ only: every product below works from the factor in O(m nq);
  // J# and N (O(m nq²) to form) are completed on first use (ensureProjector).
  const auto& info = model::computeTaskFactorization(*model_, data_, *tasks_, td_, opt_.damping);
  projector_ready_ = false;
  model::taskValue(*model_, data_, *tasks_, value_, /*com_current=*/true);  // taskJacobian ran centerOfMass
  return info;
}

void ControlLaw::ensureProjector() const noexcept {
  if (projector_ready_) return;
  model::completePseudoinverse(td_);
  projector_ready_ = true;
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
  // J# ẇ + α N u = Jᵀ G⁻¹ (ẇ − α J u) + α u
  model::velocityFieldFactored(td_, wdot_cmd_, u, opt_.alpha, qdot);
}

void ControlLaw::nullspace(const CVecRef& v, VecRef out) { model::nullspaceTimes(td_, v, out); }

void ControlLaw::velocityDerivative(const CVecRef& u, VecRef qdot, MatRef df_dq) {
  ensureProjector();
  model::velocityFieldDerivative(*model_, data_, *tasks_, td_, wdot_cmd_, u, opt_.alpha, qdot, df_dq);
  if (drift_active_ != 0.0) {
    // ∂(J# K e)/∂q with ∂e/∂q = −J
    df_dq.noalias() -= drift_active_ * (td_.Jpinv * td_.J);
  }
}

void ControlLaw::velocityAdjoint(const CVecRef& u, const CVecRef& lambda, VecRef qdot, VecRef g) {
  // From the factor of J Jᵀ alone: J# and N are not formed (O(m nq²) saved per call).
  model::velocityFieldAdjoint(*model_, data_, *tasks_, td_, wdot_cmd_, u, opt_.alpha, lambda, qdot, g);
  if (drift_active_ != 0.0) {
    // ∂(J# K e)/∂q = −K J# J: its transpose times λ is −K Jᵀ (J#ᵀ λ), J#ᵀ λ left in td_.tm2.
    tn_.noalias() = td_.J.transpose() * td_.tm2;
    g.noalias() -= drift_active_ * tn_;
  }
}

void ControlLaw::inputJacobian(MatRef df_du) const {
  ensureProjector();
  df_du = opt_.alpha * td_.N;
}

double ControlLaw::localInput(CostSet& costs, const CVecRef& q, VecRef u) const {
  const double L = costs.positionGradient(q, u);
  u = -u;
  return L;
}

}  // namespace overstep::control
