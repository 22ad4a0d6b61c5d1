#pragma once
// Anytime optimisers over a Shooting problem: projected nonlinear conjugate gradients with
// Fletcher–Reeves factors (paper Algorithm 1), for the parameters p, the nullspace input u(t), or
// both, with a backtracking Armijo line search.
//
// Algorithm 1 as implemented (i = iteration):
//   g_u^i(t_k) = ∂H/∂u at node k = (∂J/∂u_k)/dt        (function-space gradient, eq. 16)
//   g_p^i      = ∂J/∂p  (adjoint, forward sensitivity or finite differences)
//   β^i = Σ_k dt |g_u^i|² / Σ_k dt |g_u^{i-1}|²,  γ^i = |g_p^i|² / |g_p^{i-1}|²
//   s^i = −W g_u^i + β^i s^{i-1}, c^i = −P g_p^i + γ^i c^{i-1}   (P, W: diagonal scalings of p
//   and of u per node; β then from the W-weighted norms Σ_k dt w_k |g_u^i(t_k)|²)
//   (u, p)^{i+1} = (u^i + α^i s^i, Π(p^i + α^i c^i))            (Π: projection onto the bounds)
// α^i from backtracking: the largest α = α_0 ρ^j with J(α) ≤ J^i + σ·δ(α), where δ(α) is the
// first-order change along the projected path; α_0 is the previous accepted step, and when α_0
// itself is accepted the step is expanded (× step_growth) while J keeps decreasing. When the conjugate direction is not a descent
// direction or its line search fails, the iteration restarts from the steepest descent; if that
// fails too the optimiser stops (stationary to line-search accuracy). Accepted steps therefore
// decrease J strictly. Converged when |J^{i+1} − J^i| / |J^i| < tol.
//
// Anytime: the deadline and the abort flag are checked before each iteration and before every
// batch of trial rollouts of the line search; when the deadline has passed, the flag is set, or
// the iteration cap is reached, the best solution so far (the last accepted iterate) is returned.
// The optimiser never exceeds the deadline by more than one rollout batch + one gradient.
//
// Parallel (CgOptions::parallel: a ThreadPool and one Shooting replica of the same problem per
// worker): the line search evaluates its trial steps in batches of W = pool size — the next trial
// and the W − 1 the sequential search would try after it if the trend goes on (backtracking:
// α ρ, α ρ², …; expansion: α γ, α γ², …; at α_0 the branch the previous search took) — and then
// decides on them in the sequential order, so the iterates are exactly the sequential ones; the
// numeric p-gradient's 2·np rollouts are spread over the workers the same way.
#include <Eigen/Core>

#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "overstep/planning/shooting.hpp"
#include "overstep/planning/thread_pool.hpp"

namespace overstep::planning {

/// Shooting replicas of one problem for the parallel line search and numeric p-gradient: worker w
/// of `pool` integrates on replicas[w] (each has its own model workspace). replicas[0] may be the
/// Shooting the optimiser is given. All replicas must be of the same problem.
struct ParallelShooting {
  ThreadPool* pool = nullptr;
  std::vector<Shooting*> replicas;  ///< pool->size() entries
};

using SteadyTime = std::chrono::steady_clock::time_point;
using ClockFn = SteadyTime (*)();

enum class ParamGradient { Adjoint, Sensitivity, FiniteDifference };

struct CgOptions {
  bool optimise_u = true;
  bool optimise_p = true;
  int max_iterations = 100;
  SteadyTime deadline = SteadyTime::max();
  double tol = 1e-3;                   ///< on |ΔJ/J|
  ParamGradient p_gradient = ParamGradient::Adjoint;
  double fd_step = 1e-6;               ///< for ParamGradient::FiniteDifference
  double initial_step = 1.0;           ///< α_0 of the first line search
  double step_growth = 2.0;            ///< expansion factor when the first trial step is accepted
  int max_expansions = 8;              ///< at most this many expansions per line search
  double armijo = 1e-4;                ///< σ
  double backtrack = 0.5;              ///< ρ
  int max_backtracks = 40;
  Eigen::VectorXd p_scale;             ///< diagonal P (np); empty: identity
  /// Diagonal scaling W of the input direction per node (N entries in [0, 1]; empty: identity):
  /// s = −W g_u + β s_prev with β from the W-weighted norms, so a node with weight 0 keeps its
  /// initial input and the change of u fades in and out with W (the humanoid's step window).
  Eigen::VectorXd u_scale;
  ClockFn clock = &std::chrono::steady_clock::now;  ///< injectable for tests
  const std::atomic<bool>* abort = nullptr;  ///< set (by any thread) to stop at the next check
  /// Called on the optimiser's thread after each accepted iterate (its number from 1 and its J),
  /// before the next check (progress reports; a test raises `abort` from it to stop at a known iterate).
  std::function<void(int iteration, double J)> on_iteration;
  const ParallelShooting* parallel = nullptr;  ///< null: sequential
};

enum class StopReason { Converged, IterationCap, Deadline, LineSearchFailed, NonFinite, Aborted };
const char* toString(StopReason r);

struct CgReport {
  StopReason reason = StopReason::IterationCap;
  int iterations = 0;                  ///< accepted iterations
  int rollouts = 0;                    ///< forward integrations (line search included; every replica's)
  int batches = 0;                     ///< line-search rollout batches (= trial rollouts when sequential)
  int gradients = 0;
  std::vector<double> cost_history;    ///< J^0, J^1, … of the accepted iterates
  std::vector<Eigen::VectorXd> term_history;  ///< ∫ c_i L_i dt of each of those iterates (termNames order)
  std::vector<double> step_history;    ///< accepted α^i
  std::vector<double> gradient_norm_history;  ///< ∫|g_u|² dt + |g_p|² at each iterate
  std::vector<SteadyTime> iteration_start;  ///< clock() at the start of each iteration attempt
  SteadyTime start{}, finish{};
  double mean_rollout_seconds = 0.0;   ///< time per forward integration
  double mean_gradient_seconds = 0.0;  ///< time per gradient (forward states given)
  double seconds() const { return std::chrono::duration<double>(finish - start).count(); }
};

/// Runs Algorithm 1 from (U, p) (in: initial guess, out: best solution). `best` receives the
/// rollout of the returned solution. U is ignored (kept) when !optimise_u, p when !optimise_p.
/// Allocates its working copies once per call (setup), not per iteration.
CgReport conjugateGradient(Shooting& shooting, Eigen::MatrixXd& U, Eigen::VectorXd& p,
                           const CgOptions& options, Trajectory& best);

}  // namespace overstep::planning
