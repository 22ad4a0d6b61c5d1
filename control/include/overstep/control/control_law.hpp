#pragma once
// The velocity-level control law, shared by the 1 kHz feedback controller and the predictive
// planner (docs/architecture.md: one implementation, two callers):
//
//   q̇ = f(q, u) = J_w#(q) · ẇ_cmd + α · N(q) · u,      ẇ_cmd = ẇ_d + K_w · e(q),  e = w_d − w(q)
//
// SIGN CONVENTION (explicit): this is eq. 11/14 of the paper, "+ α N u". The paper's eqs. 2, 4 and
// 23 write "− α N u" with u = ∂L/∂qᵀ; we keep the plus sign and put the minus into the input:
// the *local control* (Liégeois' automatic supervisory control, eq. 4) is
//
//   u_loc = −(∂L_pos/∂q)ᵀ          (localInput(); L_pos = the cost terms that do not read q̇)
//
// so q̇ = J#ẇ − α N ∂L/∂qᵀ exactly as eq. 4. An optimised input u_opt(t) (eq. 21) enters as u.
//
// ẇ_cmd includes a drift compensation K_w · e (the "drift compensation used in the inverse
// kinematics for the end effector position", paper §4.3); K_w = 0 gives the pure feed-forward
// law of eq. 11. Derivatives (velocityDerivative / velocityAdjoint) are total: they include
// ∂(J# K_w e)/∂q with ∂e/∂q = −J_w (exact for position, CoM and joint rows; for orientation rows
// this is the small-error linearisation of log3).
//
// A ControlLaw owns the kinematics workspace (model::Data, model::TaskData) of one thread; it
// keeps references to the Model and TaskSpace, which must outlive it. After construction no call
// allocates (J# and N are formed lazily, on first use after update(), into preallocated storage).
// Call order per evaluation: update(q) → setTaskReference(...) or setTaskVelocity(...)
// → velocity / velocityDerivative / velocityAdjoint.
#include <Eigen/Core>

#include "overstep/control/costs.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"

namespace overstep::control {

struct ControlLawOptions {
  double alpha = 1.0;       ///< nullspace gain α of eq. 11 (≥ 0)
  double drift_gain = 0.0;  ///< K_w [1/s] of ẇ_cmd = ẇ_d + K_w e; 0 = pure feed-forward
  model::DampingOptions damping;  ///< pseudoinverse damping near singularities
};

class ControlLaw {
 public:
  /// Throws std::invalid_argument on negative/non-finite α or K_w.
  ControlLaw(const model::Model& model, const model::TaskSpace& tasks,
             const ControlLawOptions& options = {});

  const model::Model& model() const noexcept { return *model_; }
  const model::TaskSpace& tasks() const noexcept { return *tasks_; }
  const ControlLawOptions& options() const noexcept { return opt_; }
  int nq() const noexcept { return model_->nq(); }
  int taskRows() const noexcept { return tasks_->rows(); }

  /// Kinematics at q: forward kinematics, J_w, J_w#, N and the current task value.
  const model::PseudoinverseInfo& update(const CVecRef& q);
  /// ẇ_cmd = ẇ_d + K_w (w_d − w(q)) with the task error of the last update(). Returns ẇ_cmd.
  const Eigen::VectorXd& setTaskReference(const model::TaskValue& w_desired, const CVecRef& wdot_desired);
  /// ẇ_cmd given directly (no drift compensation; e is set to 0). ctrl's RCA uses this.
  const Eigen::VectorXd& setTaskVelocity(const CVecRef& wdot_cmd);

  /// q̇ = J# ẇ_cmd + α N u (from the Cholesky factor of J Jᵀ; does not form J# or N).
  void velocity(const CVecRef& u, VecRef qdot);
  /// out = N v (= Nᵀ v, N is symmetric) from the factor, without forming N. out must not alias v.
  void nullspace(const CVecRef& v, VecRef out);
  /// q̇ and ∂q̇/∂q (nq × nq) at fixed u, ẇ_d, w_d (drift term included when K_w > 0).
  void velocityDerivative(const CVecRef& u, VecRef qdot, MatRef df_dq);
  /// q̇ and g = (∂q̇/∂q)ᵀ λ without forming ∂q̇/∂q (nor J# and N: products with the factor).
  void velocityAdjoint(const CVecRef& u, const CVecRef& lambda, VecRef qdot, VecRef g);
  /// After velocityAdjoint(u, λ, …): its intermediate products N λ (nq) and J#ᵀ λ = G⁻¹ J λ (m),
  /// i.e. (∂q̇/∂u)ᵀ λ / α and (∂q̇/∂ẇ_cmd)ᵀ λ — from the one solve with the factor it made.
  const Eigen::VectorXd& adjointNullspaceProduct() const noexcept { return td_.tn2; }
  const Eigen::VectorXd& adjointTaskProduct() const noexcept { return td_.tm2; }
  /// ∂q̇/∂u = α N.
  void inputJacobian(MatRef df_du) const;
  /// ∂q̇/∂ẇ_cmd = J#  (ẇ_cmd depends on ẇ_d with identity and on w_d with K_w).
  const Eigen::MatrixXd& taskVelocityJacobian() const noexcept {
    ensureProjector();
    return td_.Jpinv;
  }

  /// Local control (eq. 4): u = −(∂L_pos/∂q)ᵀ of the position terms of `costs` at q. Returns L_pos.
  double localInput(CostSet& costs, const CVecRef& q, VecRef u) const;

  const Eigen::MatrixXd& J() const noexcept { return td_.J; }
  /// J# and N are formed on the first call after update() (O(m nq²)); velocity() and nullspace()
  /// never need them.
  const Eigen::MatrixXd& Jpinv() const noexcept {
    ensureProjector();
    return td_.Jpinv;
  }
  const Eigen::MatrixXd& N() const noexcept {
    ensureProjector();
    return td_.N;
  }
  const model::PseudoinverseInfo& pseudoinverseInfo() const noexcept { return td_.info; }
  const model::TaskValue& taskValue() const noexcept { return value_; }
  const Eigen::VectorXd& taskError() const noexcept { return e_; }
  const Eigen::VectorXd& taskVelocityCommand() const noexcept { return wdot_cmd_; }
  model::Data& data() noexcept { return data_; }
  const model::Data& data() const noexcept { return data_; }

 private:
  const model::Model* model_;
  const model::TaskSpace* tasks_;
  ControlLawOptions opt_;
  /// Forms td_.Jpinv and td_.N from the factor if update() has not done so yet (no allocation).
  void ensureProjector() const noexcept;

  model::Data data_;
  /// mutable: J# and N are a cache completed lazily by the const accessors (one thread per law).
  mutable model::TaskData td_;
  mutable bool projector_ready_ = false;
  model::TaskValue value_;
  Eigen::VectorXd e_, wdot_cmd_, tn_;
  double drift_active_ = 0.0;  ///< K_w when the reference came with a position, else 0
};

}  // namespace overstep::control
