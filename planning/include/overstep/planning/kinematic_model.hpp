#pragma once
// The predictive model of a redundant robot (paper §3, §4.2.1): the feedback control law of
// control/ (the same ControlLaw object type the 1 kHz loop runs) driven by a parameterised task
// trajectory w(p, t), with the running cost of a control::CostSet.
//
//   u_applied = m ⊙ u + κ · u_loc(q),   m: the input mask (setInputMask; default all ones)     u_loc = −(∂L_pos/∂q)ᵀ       (κ = 1: local control feedback)
//   q̇ = f(q, u, p, t) = J#(q) (ẇ_d(p,t) + K_w (w_d(p,t) − w(q))) + α N(q) u_applied
//   L(q, u, p, t) = Σ_i c_i L_i(q, q̇)
//
// κ = 0 (InputMode::OpenLoop) is eq. 11/14: the input u(t) is the decision variable of the
// nullspace and combined optimisations. κ = 1 (InputMode::LocalFeedback) is eq. 4/8: local control,
// and the model of the parameter optimisation (u stays 0). Its exact ∂f/∂q needs the Hessian of
// L_pos: ∂u_loc/∂q = −∂²L_pos/∂q² (the adjoint needs only its products with a vector, calcAdjoint), analytic for joint limits and comfort, a central difference of
// the analytic gradient for the collision terms (control::CostTerm::hessianTimes).
//
// Total derivatives reported in DifferentialData: Lq = ∂L/∂q + Fqᵀ ∂L/∂q̇, Lu = Fuᵀ ∂L/∂q̇,
// Lp = Fpᵀ ∂L/∂q̇ (eqs. 35, 36), Fu = α N diag(m), Fp = J# (∂ẇ_d/∂p + K_w ∂w_d/∂p).
#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "overstep/control/control_law.hpp"
#include "overstep/control/angular_momentum_cost.hpp"
#include "overstep/control/costs.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/predictive_model.hpp"

namespace overstep::planning {

/// A task-space trajectory w(p, t) supplied by a scenario (minimal model: three waypoints; the
/// humanoid: the walking pattern). Must not allocate in evaluate().
class TaskTrajectory {
 public:
  virtual ~TaskTrajectory() = default;
  virtual int rows() const = 0;  ///< m, equal to the task space's rows
  virtual int np() const = 0;
  /// w_d(p, t) as task values, ẇ_d (m), and ∂w_d/∂p, ∂ẇ_d/∂p (m × np) in task rows.
  virtual void evaluate(const CVecRef& p, double t, model::TaskValue& w, VecRef wdot, MatRef dw_dp,
                        MatRef dwdot_dp) const = 0;
};

/// Straight segments between waypoints at fixed times, each segment with a quintic time scaling
/// s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (so ẇ is continuous and zero at the waypoints). Waypoints depend
/// affinely on p: w_i(p) = base_i + B_i p. Only position-type tasks (frame position, CoM, joint
/// coordinates); rows are the task-space rows. Before the first time / after the last the
/// trajectory rests at the first / last waypoint.
class WaypointTrajectory final : public TaskTrajectory {
 public:
  /// times strictly increasing, one per waypoint (≥ 2); base: m × K; B: one m × np matrix per
  /// waypoint. Throws std::invalid_argument on inconsistent sizes or an unsupported task kind.
  WaypointTrajectory(const model::TaskSpace& tasks, std::vector<double> times, Eigen::MatrixXd base,
                     std::vector<Eigen::MatrixXd> B);
  int rows() const override { return m_; }
  int np() const override { return np_; }
  void evaluate(const CVecRef& p, double t, model::TaskValue& w, VecRef wdot, MatRef dw_dp,
                MatRef dwdot_dp) const override;
  /// Waypoint i at p (m rows).
  Eigen::VectorXd waypoint(int i, const Eigen::VectorXd& p) const;
  const std::vector<double>& times() const noexcept { return times_; }

 private:
  const model::TaskSpace* tasks_;
  std::vector<double> times_;
  Eigen::MatrixXd base_;
  std::vector<Eigen::MatrixXd> B_;
  int m_, np_;
  mutable Eigen::VectorXd row_, pa_, pb_;  // scratch (m)
};

enum class InputMode { OpenLoop, LocalFeedback };

class KinematicModel final : public DifferentialModel {
 public:
  /// Keeps references to model, tasks and trajectory (they must outlive it); copies `costs`
  /// (one model per thread). Throws std::invalid_argument on size mismatches.
  KinematicModel(const model::Model& robot, const model::TaskSpace& tasks,
                 const TaskTrajectory& trajectory, const control::CostSet& costs,
                 const control::ControlLawOptions& law, InputMode mode);

  KinematicModel(const KinematicModel&) = delete;  // its terms point into its own cost set
  KinematicModel& operator=(const KinematicModel&) = delete;

  InputMode mode() const noexcept { return mode_; }
  const std::vector<std::string>& termNames() const override { return names_; }
  control::ControlLaw& law() noexcept { return law_; }
  control::CostSet& costs() noexcept { return costs_; }
  const TaskTrajectory& trajectory() const noexcept { return *traj_; }
  /// Restricts the decision input to the joints where mask = 1 (nq entries of 0 / 1): the input
  /// applied is mask ⊙ u (+ κ u_loc), ∂f/∂u = α N diag(mask). The humanoid's input acts on its
  /// actuated joints only (the floating base's virtual joints get mask 0). Default: all ones.
  /// Throws std::invalid_argument on a wrong size.
  void setInputMask(const Eigen::VectorXd& mask);
  const Eigen::VectorXd& inputMask() const noexcept { return mask_; }

  void calc(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
            const CVecRef& p) override;
  void calcDiff(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                const CVecRef& p) override;
  /// lq = Lq + Fqᵀ λ = ∂L/∂qᵀ + (∂f/∂q)ᵀ (∂L/∂q̇ + λ) from one adjoint product of the control law
  /// (ControlLaw::velocityAdjoint) and, with local feedback, one Hessian-vector product
  /// −H α N (∂L/∂q̇ + λ) of the position costs — instead of forming Fq (nq of each); lu and lp
  /// from products with the factor of J Jᵀ (neither N nor J# is formed). With local feedback the
  /// position terms are evaluated once (their gradient is the local input's).
  void calcAdjoint(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u, const CVecRef& p,
                   const CVecRef& lambda, VecRef lq, VecRef lu, VecRef lp) override;

 private:
  void evaluate(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u, const CVecRef& p);
  const TaskTrajectory* traj_;
  control::ControlLaw law_;
  control::CostSet costs_;
  InputMode mode_;
  std::vector<std::string> names_;
  std::vector<control::CollisionCost*> collision_terms_;            // in costs_
  std::vector<control::AngularMomentumCost*> momentum_terms_;       // in costs_
  model::TaskValue wdes_;
  Eigen::VectorXd wdot_, uloc_, uraw_, gq_, gqd_, ej_, hcol_, mask_, av_, ag_, anv_;
  double position_cost_ = 0.0;  ///< L_pos of the last evaluate() with local feedback
  Eigen::MatrixXd dw_dp_, dwdot_dp_, H_, tmpnn_, tmpmp_;
};

}  // namespace overstep::planning
