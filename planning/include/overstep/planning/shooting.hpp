#pragma once
// Fixed-step discretisation of a predictive model and its exact gradients.
//
// Explicit Euler on the grid t_k = t0 + k·dt, k = 0..N:
//   q_{k+1} = q_k + dt · f(q_k, u_k, p, t_k),      q_0 given               (eqs. 3, 15, 19)
//   J(U, p) = Σ_{k<N} dt · L(q_k, u_k, p, t_k) + g(q_N, p)                 (eqs. 7, 10, 13)
// The gradients are those of this discrete J, not approximations of the continuous ones:
//   * discrete adjoint (the discrete counterpart of eqs. 18, 20):
//       λ_N = (∂g/∂q)ᵀ,  λ_k = λ_{k+1} + dt (L_q,k + F_q,kᵀ λ_{k+1})
//       ∂J/∂u_k = dt (L_u,k + F_u,kᵀ λ_{k+1})            (= dt · ∂H/∂u at node k, eq. 16)
//       ∂J/∂p   = ∂g/∂p + Σ_k dt (L_p,k + F_p,kᵀ λ_{k+1})  (eq. 22)
//   * forward sensitivities for p (Toussaint's "efficient gradient computation"):
//       S_0 = 0,  S_{k+1} = S_k + dt (F_q,k S_k + F_p,k),  ∂J/∂p = Σ dt (L_q,kᵀ S_k + L_p,k) + g_qᵀ S_N + g_p
//   * central finite differences of J in p (reference / fallback).
// A Shooting object owns the per-node data and all workspace; after construction neither rollout()
// nor the gradients allocate.
#include <Eigen/Core>

#include <chrono>
#include <memory>
#include <vector>

#include "overstep/planning/predictive_model.hpp"

namespace overstep::planning {

struct ShootingProblem {
  DifferentialModel* model = nullptr;   ///< required; not owned
  TerminalCost* terminal = nullptr;     ///< optional; not owned
  Eigen::VectorXd q0;                   ///< initial state (nq)
  double t0 = 0.0;                      ///< [s]
  double dt = 0.006;                    ///< integration step [s] (paper §4.3.3: 6 × 1 ms)
  int nodes = 0;                        ///< N, number of steps
  ParameterBounds bounds;               ///< on p, enforced by the optimisers by projection
};

/// One rollout: states, inputs, parameters and the cost split over time and terms.
struct Trajectory {
  Eigen::MatrixXd q;          ///< nq × (N+1)
  Eigen::MatrixXd u;          ///< nu × N, the decision input u_k
  Eigen::MatrixXd u_applied;  ///< nu × N, the input applied (local control: −∂L/∂qᵀ)
  Eigen::MatrixXd qdot;       ///< nq × N, f at each node
  Eigen::VectorXd p;          ///< np
  Eigen::VectorXd running;    ///< N, L(q_k, u_k, p, t_k) (not multiplied by dt)
  Eigen::MatrixXd terms;      ///< nterms × N, weighted per-term parts of `running`
  double terminal = 0.0;      ///< g(q_N, p)
  double J = 0.0;             ///< total discrete cost
  /// ∫ of each term: Σ_k dt · terms(i, k).
  Eigen::VectorXd termIntegrals(double dt) const;
};

/// Running statistics of the expensive calls (for time management, paper §4.3.3).
struct ShootingStats {
  long rollouts = 0;
  long gradients = 0;
  double rollout_seconds = 0.0;
  double gradient_seconds = 0.0;
  double meanRollout() const { return rollouts ? rollout_seconds / static_cast<double>(rollouts) : 0.0; }
  double meanGradient() const { return gradients ? gradient_seconds / static_cast<double>(gradients) : 0.0; }
};

class Shooting {
 public:
  /// Throws std::invalid_argument on an inconsistent problem (sizes, dt <= 0, nodes < 1).
  explicit Shooting(const ShootingProblem& problem);

  const ShootingProblem& problem() const noexcept { return pb_; }
  int nq() const noexcept { return nq_; }
  int nu() const noexcept { return nu_; }
  int np() const noexcept { return np_; }
  int nodes() const noexcept { return pb_.nodes; }
  double dt() const noexcept { return pb_.dt; }
  double time(int k) const noexcept { return pb_.t0 + pb_.dt * k; }
  const std::vector<std::string>& termNames() const { return pb_.model->termNames(); }

  /// A trajectory with every matrix sized for this problem (allocates; call at setup).
  Trajectory makeTrajectory() const;

  /// Forward integration for inputs U (nu × N) and parameters p; fills `out`, returns J.
  /// Returns +inf (and stops integrating) when the state or the cost becomes non-finite.
  double rollout(const Eigen::MatrixXd& U, const Eigen::VectorXd& p, Trajectory& out);

  /// J of a rollout into this Shooting's own scratch trajectory (rollout() without an output).
  double rolloutCost(const Eigen::MatrixXd& U, const Eigen::VectorXd& p) { return rollout(U, p, fd_traj_); }

  /// Discrete-adjoint gradient of J at the rollout `traj` (which must come from rollout() with
  /// the same U and p): gU (nu × N) = ∂J/∂u_k, gp (np) = ∂J/∂p. Either may be null.
  void adjointGradient(const Trajectory& traj, Eigen::MatrixXd* gU, Eigen::VectorXd* gp);

  /// ∂J/∂p by forward sensitivities along `traj` (rollout with the same U and p).
  void sensitivityGradient(const Trajectory& traj, Eigen::VectorXd& gp);

  /// ∂J/∂p by central differences with step h (2·np rollouts; uses an internal trajectory).
  void finiteDifferenceGradient(const Eigen::MatrixXd& U, const Eigen::VectorXd& p, double h,
                                Eigen::VectorXd& gp);

  const ShootingStats& stats() const noexcept { return stats_; }
  void resetStats() noexcept { stats_ = ShootingStats{}; }

 private:
  ShootingProblem pb_;
  int nq_, nu_, np_;
  std::vector<std::unique_ptr<DifferentialData>> node_;
  Eigen::VectorXd lambda_, lambda_next_, gq_term_, gp_term_, gu_term_, gp_node_, pw_, qtmp_;
  Eigen::MatrixXd S_, S_next_;
  Trajectory fd_traj_;
  ShootingStats stats_;
};

}  // namespace overstep::planning
