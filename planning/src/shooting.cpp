#include "overstep/planning/shooting.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace overstep::planning {

namespace {
using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}
}  // namespace

Eigen::VectorXd Trajectory::termIntegrals(double dt) const {
  return terms.rowwise().sum() * dt;
}

Shooting::Shooting(const ShootingProblem& problem) : pb_(problem) {
  if (!pb_.model) throw std::invalid_argument("ShootingProblem: no model");
  nq_ = pb_.model->nq();
  nu_ = pb_.model->nu();
  np_ = pb_.model->np();
  if (pb_.q0.size() != nq_) {
    throw std::invalid_argument("ShootingProblem: q0 has " + std::to_string(pb_.q0.size()) +
                                " entries, the model nq = " + std::to_string(nq_));
  }
  if (!(pb_.dt > 0.0) || !std::isfinite(pb_.dt)) throw std::invalid_argument("ShootingProblem: dt must be > 0");
  if (pb_.nodes < 1) throw std::invalid_argument("ShootingProblem: nodes must be >= 1");
  if ((pb_.bounds.lower.size() != 0 && pb_.bounds.lower.size() != np_) ||
      (pb_.bounds.upper.size() != 0 && pb_.bounds.upper.size() != np_)) {
    throw std::invalid_argument("ShootingProblem: parameter bounds need np entries");
  }
  node_.reserve(static_cast<std::size_t>(pb_.nodes));
  for (int k = 0; k < pb_.nodes; ++k) node_.push_back(pb_.model->createData());
  lambda_.resize(nq_);
  lambda_next_.resize(nq_);
  gq_term_.resize(nq_);
  gp_term_.resize(np_);
  gu_term_.resize(nu_);
  gp_node_.resize(np_);
  pw_.resize(np_);
  qtmp_.resize(nq_);
  S_.resize(nq_, np_);
  S_next_.resize(nq_, np_);
  fd_traj_ = makeTrajectory();
}

Trajectory Shooting::makeTrajectory() const {
  Trajectory t;
  const int N = pb_.nodes;
  t.q = Eigen::MatrixXd::Zero(nq_, N + 1);
  t.u = Eigen::MatrixXd::Zero(nu_, N);
  t.u_applied = Eigen::MatrixXd::Zero(nu_, N);
  t.qdot = Eigen::MatrixXd::Zero(nq_, N);
  t.p = Eigen::VectorXd::Zero(np_);
  t.running = Eigen::VectorXd::Zero(N);
  t.terms = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(termNames().size()), N);
  return t;
}

double Shooting::rollout(const Eigen::MatrixXd& U, const Eigen::VectorXd& p, Trajectory& out) {
  const auto t_start = Clock::now();
  const int N = pb_.nodes;
  out.u = U;
  out.p = p;
  out.q.col(0) = pb_.q0;
  double J = 0.0;
  bool finite = true;
  for (int k = 0; k < N; ++k) {
    DifferentialData& d = *node_[static_cast<std::size_t>(k)];
    pb_.model->calc(d, time(k), out.q.col(k), U.col(k), p);
    out.u_applied.col(k) = d.u_applied;
    out.qdot.col(k) = d.f;
    out.running(k) = d.cost;
    out.terms.col(k) = d.terms;
    out.q.col(k + 1).noalias() = out.q.col(k) + pb_.dt * d.f;
    J += pb_.dt * d.cost;
    if (!std::isfinite(J) || !out.q.col(k + 1).allFinite()) {
      finite = false;
      for (int r = k + 1; r < N; ++r) {
        out.q.col(r + 1).setConstant(std::numeric_limits<double>::quiet_NaN());
      }
      break;
    }
  }
  out.terminal = 0.0;
  if (finite && pb_.terminal) out.terminal = pb_.terminal->calc(out.q.col(N), p, nullptr, nullptr);
  out.J = finite ? J + out.terminal : std::numeric_limits<double>::infinity();
  if (!std::isfinite(out.J)) out.J = std::numeric_limits<double>::infinity();
  ++stats_.rollouts;
  stats_.rollout_seconds += seconds(t_start, Clock::now());
  return out.J;
}

void Shooting::adjointGradient(const Trajectory& traj, Eigen::MatrixXd* gU, Eigen::VectorXd* gp) {
  const auto t_start = Clock::now();
  const int N = pb_.nodes;
  const double dt = pb_.dt;
  if (gU) gU->setZero(nu_, N);
  if (gp) gp->setZero(np_);
  // λ_N = (∂g/∂q)ᵀ
  if (pb_.terminal) {
    pb_.terminal->calc(traj.q.col(N), traj.p, &lambda_next_, &gp_term_);
    if (gp) *gp += gp_term_;
  } else {
    lambda_next_.setZero();
  }
  for (int k = N - 1; k >= 0; --k) {
    DifferentialData& d = *node_[static_cast<std::size_t>(k)];
    // gq_term_ = L_q,k + F_q,kᵀ λ_{k+1}, gu_term_ = L_u,k + F_u,kᵀ λ_{k+1}, gp_node_ = L_p,k +
    // F_p,kᵀ λ_{k+1}, without forming the Jacobians where the model can (calcAdjoint).
    pb_.model->calcAdjoint(d, time(k), traj.q.col(k), traj.u.col(k), traj.p, lambda_next_, gq_term_, gu_term_,
                           gp_node_);
    if (gU) gU->col(k).noalias() = dt * gu_term_;
    if (gp) gp->noalias() += dt * gp_node_;
    lambda_.noalias() = lambda_next_ + dt * gq_term_;
    lambda_next_.swap(lambda_);
  }
  ++stats_.gradients;
  stats_.gradient_seconds += seconds(t_start, Clock::now());
}

void Shooting::sensitivityGradient(const Trajectory& traj, Eigen::VectorXd& gp) {
  const auto t_start = Clock::now();
  const int N = pb_.nodes;
  const double dt = pb_.dt;
  gp.setZero(np_);
  S_.setZero();
  for (int k = 0; k < N; ++k) {
    DifferentialData& d = *node_[static_cast<std::size_t>(k)];
    pb_.model->calcDiff(d, time(k), traj.q.col(k), traj.u.col(k), traj.p);
    gp.noalias() += dt * (S_.transpose() * d.Lq);  // one term per statement: no temporary
    gp.noalias() += dt * d.Lp;
    S_next_ = S_;
    S_next_.noalias() += dt * (d.Fq * S_);
    S_next_.noalias() += dt * d.Fp;
    S_.swap(S_next_);
  }
  if (pb_.terminal) {
    pb_.terminal->calc(traj.q.col(N), traj.p, &gq_term_, &gp_term_);
    gp.noalias() += S_.transpose() * gq_term_;
    gp += gp_term_;
  }
  ++stats_.gradients;
  stats_.gradient_seconds += seconds(t_start, Clock::now());
}

void Shooting::finiteDifferenceGradient(const Eigen::MatrixXd& U, const Eigen::VectorXd& p, double h,
                                        Eigen::VectorXd& gp) {
  const auto t_start = Clock::now();
  gp.setZero(np_);
  pw_ = p;
  for (int i = 0; i < np_; ++i) {
    pw_(i) = p(i) + h;
    const double jp = rollout(U, pw_, fd_traj_);
    pw_(i) = p(i) - h;
    const double jm = rollout(U, pw_, fd_traj_);
    pw_(i) = p(i);
    gp(i) = (jp - jm) / (2.0 * h);
  }
  ++stats_.gradients;
  stats_.gradient_seconds += seconds(t_start, Clock::now());
}

}  // namespace overstep::planning
