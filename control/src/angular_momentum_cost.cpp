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
      qh_(model.nq()) {
  if (!axis_weights.allFinite() || (axis_weights.array() < 0.0).any())
    throw std::invalid_argument("angular momentum cost: axis weights must be finite and >= 0");
}

AngularMomentumCost::AngularMomentumCost(const AngularMomentumCost& o)
    : CostTerm(o), model_(o.model_), w_(o.w_), data_(*o.model_), A6_(o.A6_), A_ang_(o.A_ang_), qh_(o.qh_) {}

std::unique_ptr<CostTerm> AngularMomentumCost::clone() const { return std::make_unique<AngularMomentumCost>(*this); }

void AngularMomentumCost::computeMatrix(const CVecRef& q) {
  model::forwardKinematics(*model_, data_, q);
  model::centroidalMomentumMatrix(*model_, data_, A6_);
  A_ang_ = A6_.bottomRows<3>();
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
  const double L = velocityGradient(q, qdot, dqdot);
  const Eigen::Vector3d h0 = h_;
  qh_ = q;
  for (int k = 0; k < nq(); ++k) {
    const double step = 1e-6 * std::max(1.0, std::abs(q[k]));
    qh_[k] = q[k] + step;
    const double lp = value(qh_, qdot);
    qh_[k] = q[k] - step;
    const double lm = value(qh_, qdot);
    qh_[k] = q[k];
    dq[k] = (lp - lm) / (2.0 * step);
  }
  // value() overwrote the matrix: restore the state of q for angularMomentumMatrix().
  computeMatrix(q);
  h_ = h0;
  return L;
}

}  // namespace overstep::control
