#pragma once
// Angular-momentum cost c_ang L_ang of paper eq. 28: the arms' nullspace motion compensates the
// angular momentum the legs generate (Schwienbacher et al. 2011).
//
//   L_ang(q, q̇) = Σ_a w_a h_a²,   h = A_ang(q) q̇   (centroidal angular momentum about the CoM,
//                                                   world axes; A_ang = rows 3..5 of model's
//                                                   centroidalMomentumMatrix)
//   (∂L_ang/∂q̇)ᵀ = 2 A_angᵀ W h                    (analytic)
//   (∂L_ang/∂q)ᵀ at fixed q̇ = 2 (∂h/∂q)ᵀ W h     (analytic, model::centroidalMomentumDerivative,
//                                                   O(nlinks); used by the planner's adjoint, not
//                                                   by the 1 kHz loop)
// It reads q̇ (usesVelocity() == true): in the feedback controller it enters as a gradient step on
// ∂L_ang/∂q̇ at the nominal joint velocity (see feedback_controller.hpp).
#include <Eigen/Core>

#include "overstep/control/costs.hpp"
#include "overstep/model/robot.hpp"

namespace overstep::control {

inline constexpr std::string_view kAngularMomentumCost = "angular_momentum";

class AngularMomentumCost final : public CostTerm {
 public:
  /// axis_weights w_x, w_y, w_z ≥ 0 [1/(kg² m⁴ s⁻²)]; the model must outlive the term.
  AngularMomentumCost(const model::Model& model, const Eigen::Vector3d& axis_weights, double weight);
  AngularMomentumCost(const AngularMomentumCost& other);

  bool usesVelocity() const noexcept override { return true; }
  double value(const CVecRef& q, const CVecRef& qdot) override;
  double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) override;
  std::unique_ptr<CostTerm> clone() const override;

  /// Value and (∂L_ang/∂q̇)ᵀ only (no finite differences): the 1 kHz path. Also leaves
  /// A_ang (3 × nq) in angularMomentumMatrix().
  double velocityGradient(const CVecRef& q, const CVecRef& qdot, VecRef dqdot);
  /// Same with a momentum matrix the caller already has (rows 3..5 of the centroidal matrix).
  double velocityGradientFromMatrix(const CMatRef& A_ang, const CVecRef& qdot, VecRef dqdot) const;
  const Eigen::MatrixXd& angularMomentumMatrix() const noexcept { return A_ang_; }
  /// Last angular momentum h (kg m²/s).
  const Eigen::Vector3d& lastMomentum() const noexcept { return h_; }
  const Eigen::Vector3d& axisWeights() const noexcept { return w_; }
  /// Offers kinematics of the same model computed elsewhere (the predictive model's control law
  /// at q): a call at exactly kinematics->q computes the momentum matrix (and its derivative) in
  /// it instead of running forwardKinematics on its own workspace; its centre of mass must be
  /// current too (ControlLaw::update runs centerOfMass through the task Jacobian). The term then writes the
  /// centroidal scratch of *kinematics (subtree_*, com, v, f; the link poses and joint axes are
  /// left as they are). nullptr withdraws the offer; copies do not inherit it.
  void shareKinematics(model::Data* kinematics) noexcept { shared_ = kinematics; }

 private:
  /// Forward kinematics (unless shared at q) and A_ang at q; returns the Data it used.
  model::Data& computeMatrix(const CVecRef& q);

  const model::Model* model_;
  Eigen::Vector3d w_;
  model::Data data_;
  model::Data* shared_ = nullptr;
  Eigen::MatrixXd A6_, A_ang_, dH_;
  Eigen::Vector3d h_ = Eigen::Vector3d::Zero();
  mutable Eigen::Vector3d hw_ = Eigen::Vector3d::Zero();
};

}  // namespace overstep::control
