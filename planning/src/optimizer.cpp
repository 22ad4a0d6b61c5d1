#include "overstep/planning/optimizer.hpp"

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
  if (!(opt.backtrack > 0.0 && opt.backtrack < 1.0) || !(opt.initial_step > 0.0) ||
      !(opt.armijo > 0.0 && opt.armijo < 1.0) || opt.max_iterations < 0) {
    throw std::invalid_argument("conjugateGradient: invalid line-search options");
  }
  const bool do_u = opt.optimise_u && nu > 0;
  const bool do_p = opt.optimise_p && np > 0;
  const ParameterBounds& bounds = sh.problem().bounds;
  const Eigen::VectorXd P = opt.p_scale.size() ? opt.p_scale : Eigen::VectorXd::Ones(np);

  // ---- setup (allocates once) ----
  Trajectory cur = sh.makeTrajectory(), trial = sh.makeTrajectory(), spare = sh.makeTrajectory();
  Eigen::MatrixXd gU = Eigen::MatrixXd::Zero(nu, N), s = gU, s_prev = gU, Ut = U, Ut2 = U;
  Eigen::VectorXd gp = Eigen::VectorXd::Zero(np), c = gp, c_prev = gp, pt = p, pt2 = p;
  const ShootingStats st0 = sh.stats();

  CgReport rep;
  rep.start = opt.clock();
  bounds.project(p);
  double J = sh.rollout(U, p, cur);
  rep.cost_history.push_back(J);
  double alpha0 = opt.initial_step;
  bool have_prev = false;
  double normU_prev = 0.0, normP_prev = 0.0;

  if (!std::isfinite(J)) {
    rep.reason = StopReason::NonFinite;
  } else {
    for (;;) {
      if (rep.iterations >= opt.max_iterations) {
        rep.reason = StopReason::IterationCap;
        break;
      }
      const SteadyTime now = opt.clock();
      if (now >= opt.deadline) {
        rep.reason = StopReason::Deadline;
        break;
      }
      rep.iteration_start.push_back(now);

      // ---- gradient at the current iterate ----
      const bool adj_p = do_p && opt.p_gradient == ParamGradient::Adjoint;
      if (do_u || adj_p) sh.adjointGradient(cur, do_u ? &gU : nullptr, adj_p ? &gp : nullptr);
      if (do_p && opt.p_gradient == ParamGradient::Sensitivity) sh.sensitivityGradient(cur, gp);
      if (do_p && opt.p_gradient == ParamGradient::FiniteDifference) {
        sh.finiteDifferenceGradient(U, p, opt.fd_step, gp);
      }
      // function-space norms: ∫ g_u·g_u dt with g_u = ∂H/∂u = (∂J/∂u_k)/dt
      const double normU = do_u ? gU.squaredNorm() / dt : 0.0;
      const double normP = do_p ? gp.dot(P.cwiseProduct(gp)) : 0.0;

      rep.gradient_norm_history.push_back(normU + (do_p ? gp.squaredNorm() : 0.0));
      bool accepted = false;
      bool deadline_hit = false;
      double Jt = J, alpha = alpha0;
      for (int attempt = have_prev ? 0 : 1; attempt < 2 && !accepted && !deadline_hit; ++attempt) {
        const bool conjugate = attempt == 0;
        if (do_u) {
          const double beta = conjugate && normU_prev > 0.0 ? normU / normU_prev : 0.0;
          s = -gU / dt;
          if (beta != 0.0) s += beta * s_prev;
        }
        if (do_p) {
          const double gamma = conjugate && normP_prev > 0.0 ? normP / normP_prev : 0.0;
          c = -P.cwiseProduct(gp);
          if (gamma != 0.0) c += gamma * c_prev;
          projectDirection(bounds, p, c);
        }
        double D = 0.0;  // directional derivative dJ/dα at α = 0
        if (do_u) D += (gU.array() * s.array()).sum();
        if (do_p) D += gp.dot(c);
        if (!(D < 0.0)) continue;  // not a descent direction: restart / stop

        alpha = alpha0;
        for (int j = 0; j <= opt.max_backtracks; ++j) {
          if (opt.clock() >= opt.deadline) {
            deadline_hit = true;
            break;
          }
          double delta = 0.0;
          if (do_u) {
            Ut = U + alpha * s;
            delta += alpha * (gU.array() * s.array()).sum();
          }
          if (do_p) {
            pt = p + alpha * c;
            bounds.project(pt);
            delta += gp.dot(pt - p);
          }
          Jt = sh.rollout(do_u ? Ut : U, do_p ? pt : p, trial);
          if (std::isfinite(Jt) && Jt < J && Jt <= J + opt.armijo * delta) {
            accepted = true;
            // The first trial step was accepted: expand while the cost keeps decreasing (so
            // a too-short initial step does not end the search with a tiny |ΔJ/J|).
            for (int e = 0; j == 0 && e < opt.max_expansions; ++e) {
              if (opt.clock() >= opt.deadline) break;
              const double a2 = alpha * opt.step_growth;
              double delta2 = 0.0;
              if (do_u) {
                Ut2 = U + a2 * s;
                delta2 += a2 * (gU.array() * s.array()).sum();
              }
              if (do_p) {
                pt2 = p + a2 * c;
                bounds.project(pt2);
                delta2 += gp.dot(pt2 - p);
              }
              const double J2 = sh.rollout(do_u ? Ut2 : U, do_p ? pt2 : p, spare);
              if (!(std::isfinite(J2) && J2 < Jt && J2 <= J + opt.armijo * delta2)) break;
              Jt = J2;
              alpha = a2;
              std::swap(trial, spare);
              if (do_u) Ut.swap(Ut2);
              if (do_p) pt.swap(pt2);
            }
            break;
          }
          alpha *= opt.backtrack;
        }
      }
      if (deadline_hit) {
        rep.reason = StopReason::Deadline;
        break;
      }
      if (!accepted) {
        rep.reason = StopReason::LineSearchFailed;
        break;
      }
      // ---- accept ----
      if (do_u) U.swap(Ut);
      if (do_p) p.swap(pt);
      std::swap(cur, trial);
      const double Jprev = J;
      J = Jt;
      ++rep.iterations;
      rep.cost_history.push_back(J);
      rep.step_history.push_back(alpha);
      alpha0 = alpha;
      s_prev.swap(s);
      c_prev.swap(c);
      normU_prev = normU;
      normP_prev = normP;
      have_prev = true;
      if (std::abs(J - Jprev) <= opt.tol * std::abs(Jprev)) {
        rep.reason = StopReason::Converged;
        break;
      }
    }
  }
  best = cur;
  rep.finish = opt.clock();
  const ShootingStats& st = sh.stats();
  rep.rollouts = static_cast<int>(st.rollouts - st0.rollouts);
  rep.gradients = static_cast<int>(st.gradients - st0.gradients);
  if (rep.rollouts > 0) rep.mean_rollout_seconds = (st.rollout_seconds - st0.rollout_seconds) / rep.rollouts;
  if (rep.gradients > 0) rep.mean_gradient_seconds = (st.gradient_seconds - st0.gradient_seconds) / rep.gradients;
  return rep;
}

}  // namespace overstep::planning
