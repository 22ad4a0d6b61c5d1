#include "overstep/planning/optimizer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace overstep::planning {

const char* toString(StopReason r) {
  switch (r) {
    case StopReason::Converged: return "converged";
    case StopReason::IterationCap: return "iteration cap";
    case StopReason::Deadline: return "deadline";
    case StopReason::LineSearchFailed: return "line search failed";
    case StopReason::NonFinite: return "non-finite cost";
    case StopReason::Aborted: return "aborted";
  }
  return "?";
}

namespace {

/// Zeroes the components of c that point out of the box at p (active bounds).
void projectDirection(const ParameterBounds& b, const Eigen::VectorXd& p, Eigen::VectorXd& c) {
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    if (b.lower.size() != 0 && p(i) <= b.lower(i) && c(i) < 0.0) c(i) = 0.0;
    if (b.upper.size() != 0 && p(i) >= b.upper(i) && c(i) > 0.0) c(i) = 0.0;
  }
}

}  // namespace

namespace {

/// One trial step of the line search: its α, the inputs and parameters it tried and its rollout.
struct Trial {
  Trajectory traj;
  Eigen::MatrixXd U;
  Eigen::VectorXd p;
  double alpha = 0.0, J = 0.0, delta = 0.0;
  bool valid = false;
};

}  // namespace

CgReport conjugateGradient(Shooting& sh, Eigen::MatrixXd& U, Eigen::VectorXd& p,
                           const CgOptions& opt, Trajectory& best) {
  const int N = sh.nodes(), nu = sh.nu(), np = sh.np();
  const double dt = sh.dt();
  if (U.rows() != nu || U.cols() != N) {
    throw std::invalid_argument("conjugateGradient: U must be nu x N = " + std::to_string(nu) + " x " +
                                std::to_string(N));
  }
  if (p.size() != np) throw std::invalid_argument("conjugateGradient: p must have np entries");
  if (opt.p_scale.size() != 0 && opt.p_scale.size() != np) {
    throw std::invalid_argument("conjugateGradient: p_scale must have np entries");
  }
  if (opt.u_scale.size() != 0 && (opt.u_scale.size() != N || (opt.u_scale.array() < 0.0).any())) {
    throw std::invalid_argument("conjugateGradient: u_scale must have N = " + std::to_string(N) +
                                " non-negative entries");
  }
  if (!(opt.backtrack > 0.0 && opt.backtrack < 1.0) || !(opt.initial_step > 0.0) ||
      !(opt.armijo > 0.0 && opt.armijo < 1.0) || opt.max_iterations < 0) {
    throw std::invalid_argument("conjugateGradient: invalid line-search options");
  }
  const ParallelShooting* par =
      opt.parallel != nullptr && opt.parallel->pool != nullptr && opt.parallel->pool->size() > 1 ? opt.parallel : nullptr;
  if (par) {
    if (static_cast<int>(par->replicas.size()) != par->pool->size())
      throw std::invalid_argument("conjugateGradient: one shooting replica per pool worker needed");
    for (const Shooting* r : par->replicas)
      if (r == nullptr || r->nodes() != N || r->nu() != nu || r->np() != np || r->dt() != dt)
        throw std::invalid_argument("conjugateGradient: a shooting replica of another problem");
  }
  const int W = par ? par->pool->size() : 1;
  auto shootingOf = [&](int worker) -> Shooting& { return par ? *par->replicas[static_cast<std::size_t>(worker)] : sh; };
  const bool do_u = opt.optimise_u && nu > 0;
  const bool do_p = opt.optimise_p && np > 0;
  const ParameterBounds& bounds = sh.problem().bounds;
  const Eigen::VectorXd P = opt.p_scale.size() ? opt.p_scale : Eigen::VectorXd::Ones(np);
  const Eigen::RowVectorXd Wu = opt.u_scale.size() ? Eigen::RowVectorXd(opt.u_scale.transpose())
                                                   : Eigen::RowVectorXd::Ones(N);

  // ---- setup (allocates once) ----
  Trajectory cur = sh.makeTrajectory();
  std::vector<Trial> trials(static_cast<std::size_t>(W + 1));  // a batch of W, plus the accepted one
  for (Trial& t : trials) {
    t.traj = sh.makeTrajectory();
    t.U = U;
    t.p = p;
  }
  std::vector<double> batch_alpha(static_cast<std::size_t>(W));
  std::vector<int> batch_slot(static_cast<std::size_t>(W));
  std::vector<Eigen::VectorXd> pw(static_cast<std::size_t>(W), p);  // numeric p-gradient, per worker
  Eigen::VectorXd jfd(2 * np);
  Eigen::MatrixXd gU = Eigen::MatrixXd::Zero(nu, N), s = gU, s_prev = gU;
  Eigen::VectorXd gp = Eigen::VectorXd::Zero(np), c = gp, c_prev = gp;
  // The stats of every shooting used (the replicas may include sh).
  std::vector<Shooting*> used{&sh};
  if (par)
    for (Shooting* r : par->replicas)
      if (std::find(used.begin(), used.end(), r) == used.end()) used.push_back(r);
  std::vector<ShootingStats> st0;
  for (Shooting* x : used) st0.push_back(x->stats());
  int parallel_gradients = 0;

  CgReport rep;
  rep.start = opt.clock();
  auto interrupted = [&](StopReason& why) {
    if (opt.abort != nullptr && opt.abort->load(std::memory_order_relaxed)) {
      why = StopReason::Aborted;
      return true;
    }
    if (opt.clock() >= opt.deadline) {
      why = StopReason::Deadline;
      return true;
    }
    return false;
  };
  bounds.project(p);
  double J = sh.rollout(U, p, cur);
  rep.cost_history.push_back(J);
  rep.term_history.push_back(cur.termIntegrals(dt));
  double alpha0 = opt.initial_step;
  bool have_prev = false, last_expanded = false;
  double normU_prev = 0.0, normP_prev = 0.0;

  if (!std::isfinite(J)) {
    rep.reason = StopReason::NonFinite;
  } else {
    for (;;) {
      if (rep.iterations >= opt.max_iterations) {
        rep.reason = StopReason::IterationCap;
        break;
      }
      StopReason why{};
      if (interrupted(why)) {
        rep.reason = why;
        break;
      }
      rep.iteration_start.push_back(opt.clock());

      // ---- gradient at the current iterate ----
      const bool adj_p = do_p && opt.p_gradient == ParamGradient::Adjoint;
      if (do_u || adj_p) sh.adjointGradient(cur, do_u ? &gU : nullptr, adj_p ? &gp : nullptr);
      if (do_p && opt.p_gradient == ParamGradient::Sensitivity) sh.sensitivityGradient(cur, gp);
      if (do_p && opt.p_gradient == ParamGradient::FiniteDifference) {
        if (par) {
          // 2·np rollouts, column by column over the workers (each into its replica's scratch).
          par->pool->run(2 * np, [&](int task, int worker) {
            Eigen::VectorXd& pt = pw[static_cast<std::size_t>(worker)];
            pt = p;
            pt(task / 2) += task % 2 == 0 ? opt.fd_step : -opt.fd_step;
            jfd(task) = shootingOf(worker).rolloutCost(U, pt);
          });
          for (int i = 0; i < np; ++i) gp(i) = (jfd(2 * i) - jfd(2 * i + 1)) / (2.0 * opt.fd_step);
          ++parallel_gradients;
        } else {
          sh.finiteDifferenceGradient(U, p, opt.fd_step, gp);
        }
      }
      // function-space norms: ∫ g_u·g_u dt with g_u = ∂H/∂u = (∂J/∂u_k)/dt
      const double normU = do_u ? (gU.array().square().rowwise() * Wu.array()).sum() / dt : 0.0;
      const double normP = do_p ? gp.dot(P.cwiseProduct(gp)) : 0.0;

      rep.gradient_norm_history.push_back(normU + (do_p ? gp.squaredNorm() : 0.0));
      int accepted = -1;  // the trial slot of the accepted step
      bool interrupted_search = false;
      for (int attempt = have_prev ? 0 : 1; attempt < 2 && accepted < 0 && !interrupted_search; ++attempt) {
        const bool conjugate = attempt == 0;
        if (do_u) {
          const double beta = conjugate && normU_prev > 0.0 ? normU / normU_prev : 0.0;
          s = -gU / dt;
          s.array().rowwise() *= Wu.array();
          if (beta != 0.0) s += beta * s_prev;
        }
        if (do_p) {
          const double gamma = conjugate && normP_prev > 0.0 ? normP / normP_prev : 0.0;
          c = -P.cwiseProduct(gp);
          if (gamma != 0.0) c += gamma * c_prev;
          projectDirection(bounds, p, c);
        }
        const double gs = do_u ? (gU.array() * s.array()).sum() : 0.0;
        double D = gs;  // directional derivative dJ/dα at α = 0
        if (do_p) D += gp.dot(c);
        if (!(D < 0.0)) continue;  // not a descent direction: restart / stop

        for (Trial& t : trials) t.valid = false;
        int keep = -1;  // slot of the best accepted trial so far (never reused by a batch)
        // The trial at `alpha`: from the batch already run, or a new batch of it and the steps
        // `next` predicts (the same arithmetic as the sequential search, so the α match exactly).
        auto trial = [&](double alpha, double factor, int more) -> Trial* {
          for (Trial& t : trials)
            if (t.valid && t.alpha == alpha) return &t;
          if (interrupted(why)) return nullptr;
          int n = 0;
          double a = alpha;
          for (int k = 0; k < W && k <= more; ++k) {
            batch_alpha[static_cast<std::size_t>(n++)] = a;
            a *= factor;
          }
          int slot = 0;
          for (int k = 0; k < n; ++k, ++slot) {
            if (slot == keep) ++slot;
            batch_slot[static_cast<std::size_t>(k)] = slot;
          }
          for (int k = 0; k < static_cast<int>(trials.size()); ++k)
            if (k != keep) trials[static_cast<std::size_t>(k)].valid = false;
          auto evaluate = [&](int task, int worker) {
            Trial& t = trials[static_cast<std::size_t>(batch_slot[static_cast<std::size_t>(task)])];
            t.alpha = batch_alpha[static_cast<std::size_t>(task)];
            t.delta = 0.0;
            if (do_u) {
              t.U = U + t.alpha * s;
              t.delta += t.alpha * gs;
            }
            if (do_p) {
              t.p = p + t.alpha * c;
              bounds.project(t.p);
              t.delta += gp.dot(t.p - p);
            }
            t.J = shootingOf(worker).rollout(do_u ? t.U : U, do_p ? t.p : p, t.traj);
            t.valid = true;
          };
          if (par && n > 1) par->pool->run(n, evaluate);
          else
            for (int k = 0; k < n; ++k) evaluate(k, 0);
          ++rep.batches;
          return &trials[static_cast<std::size_t>(batch_slot[0])];
        };
        auto slotOf = [&](const Trial* t) { return static_cast<int>(t - trials.data()); };

        double alpha = alpha0;
        for (int j = 0; j <= opt.max_backtracks; ++j) {
          // At α_0 the previous search's branch is the guess: expanding (α γ, …) or backtracking.
          const bool guess_expand = j == 0 && last_expanded;
          Trial* t = trial(alpha, guess_expand ? opt.step_growth : opt.backtrack,
                           guess_expand ? opt.max_expansions : opt.max_backtracks - j);
          if (t == nullptr) {
            interrupted_search = true;
            break;
          }
          if (std::isfinite(t->J) && t->J < J && t->J <= J + opt.armijo * t->delta) {
            keep = slotOf(t);
            last_expanded = false;
            // The first trial step was accepted: expand while the cost keeps decreasing (so
            // a too-short initial step does not end the search with a tiny |ΔJ/J|).
            for (int e = 0; j == 0 && e < opt.max_expansions; ++e) {
              const double a2 = trials[static_cast<std::size_t>(keep)].alpha * opt.step_growth;
              Trial* t2 = trial(a2, opt.step_growth, opt.max_expansions - e - 1);
              if (t2 == nullptr) break;  // interrupted: the accepted step stands
              const Trial& acc = trials[static_cast<std::size_t>(keep)];
              if (!(std::isfinite(t2->J) && t2->J < acc.J && t2->J <= J + opt.armijo * t2->delta)) break;
              keep = slotOf(t2);
              last_expanded = true;
            }
            accepted = keep;
            break;
          }
          alpha *= opt.backtrack;
        }
      }
      if (accepted < 0 && interrupted_search) {
        rep.reason = why;
        break;
      }
      if (accepted < 0) {
        rep.reason = StopReason::LineSearchFailed;
        break;
      }
      // ---- accept ----
      Trial& t = trials[static_cast<std::size_t>(accepted)];
      if (do_u) U.swap(t.U);
      if (do_p) p.swap(t.p);
      std::swap(cur, t.traj);
      const double Jprev = J;
      J = t.J;
      ++rep.iterations;
      rep.cost_history.push_back(J);
      rep.term_history.push_back(cur.termIntegrals(dt));
      rep.step_history.push_back(t.alpha);
      alpha0 = t.alpha;
      s_prev.swap(s);
      c_prev.swap(c);
      normU_prev = normU;
      normP_prev = normP;
      have_prev = true;
      if (opt.on_iteration) opt.on_iteration(rep.iterations, J);
      if (std::abs(J - Jprev) <= opt.tol * std::abs(Jprev)) {
        rep.reason = StopReason::Converged;
        break;
      }
    }
  }
  best = cur;
  rep.finish = opt.clock();
  double rollout_seconds = 0.0, gradient_seconds = 0.0;
  for (std::size_t i = 0; i < used.size(); ++i) {
    const ShootingStats& st = used[i]->stats();
    rep.rollouts += static_cast<int>(st.rollouts - st0[i].rollouts);
    rep.gradients += static_cast<int>(st.gradients - st0[i].gradients);
    rollout_seconds += st.rollout_seconds - st0[i].rollout_seconds;
    gradient_seconds += st.gradient_seconds - st0[i].gradient_seconds;
  }
  rep.gradients += parallel_gradients;
  if (rep.rollouts > 0) rep.mean_rollout_seconds = rollout_seconds / rep.rollouts;
  if (rep.gradients > parallel_gradients)
    rep.mean_gradient_seconds = gradient_seconds / (rep.gradients - parallel_gradients);
  return rep;
}

}  // namespace overstep::planning
