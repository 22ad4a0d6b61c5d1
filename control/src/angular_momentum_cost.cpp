#include "overstep/control/angular_momentum_cost.hpp"

#include <cmath>
#include <stdexcept>

#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"

namespace overstep::control {

AngularMomentumCost::AngularMomentumCost(const model::Model& model, const Eigen::Vector3d& axis_weights,
                                         double weight)
    : CostTerm(std::string(kAngularMomentumCost), model.nq(), weight),
      model_(&model),
      w_(axis_weights),
      data_(model),
      A6_(6, model.nq()),
      A_ang_(3, model.nq()),
      dH_(6, model.nq()) {
  if (!axis_weights.allFinite() || (axis_weights.array() < 0.0).any())
    throw std::invalid_argument("angular momentum cost: axis weights must be finite and >= 0");
}

AngularMomentumCost::AngularMomentumCost(const AngularMomentumCost& o)
    : CostTerm(o), model_(o.model_), w_(o.w_), data_(*o.model_), A6_(o.A6_), A_ang_(o.A_ang_), dH_(o.dH_) {}

std::unique_ptr<CostTerm> AngularMomentumCost::clone() const { return std::make_unique<AngularMomentumCost>(*this); }

model::Data& AngularMomentumCost::computeMatrix(const CVecRef& q) {
  const bool shared = shared_ != nullptr && shared_->q.size() == q.size() && shared_->q == q;
  model::Data& d = shared ? *shared_ : data_;
  if (!shared) model::forwardKinematics(*model_, d, q);
  // Shared kinematics come from a control law's update(), whose task Jacobian ran centerOfMass.
  model::centroidalMomentumMatrix(*model_, d, A6_, /*com_current=*/shared);
  A_ang_ = A6_.bottomRows<3>();
  return d;
}

double AngularMomentumCost::velocityGradientFromMatrix(const CMatRef& A_ang, const CVecRef& qdot,
                                                       VecRef dqdot) const {
  const Eigen::Vector3d h = A_ang * qdot;
  hw_ = w_.cwiseProduct(h);
  dqdot.noalias() = 2.0 * (A_ang.transpose() * hw_);
  return h.dot(hw_);
}

double AngularMomentumCost::velocityGradient(const CVecRef& q, const CVecRef& qdot, VecRef dqdot) {
  computeMatrix(q);
  h_.noalias() = A_ang_ * qdot;
  return velocityGradientFromMatrix(A_ang_, qdot, dqdot);
}

double AngularMomentumCost::value(const CVecRef& q, const CVecRef& qdot) {
  computeMatrix(q);
  h_.noalias() = A_ang_ * qdot;
  return h_.dot(w_.cwiseProduct(h_));
}

double AngularMomentumCost::gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) {
  model::Data& d = computeMatrix(q);
  h_.noalias() = A_ang_ * qdot;
  const double L = velocityGradientFromMatrix(A_ang_, qdot, dqdot);  // leaves hw_ = W h
  // ∂L/∂q = 2 (∂h/∂q)ᵀ W h at fixed q̇, with the analytic derivative of the centroidal momentum.
  model::centroidalMomentumDerivative(*model_, d, qdot, dH_);
  dq.noalias() = 2.0 * (dH_.bottomRows<3>().transpose() * hw_);
  return L;
}

}  // namespace overstep::control
