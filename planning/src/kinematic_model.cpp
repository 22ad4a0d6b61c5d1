#include "overstep/planning/kinematic_model.hpp"

#include <algorithm>
#include <stdexcept>

#include "overstep/control/angular_momentum_cost.hpp"

namespace overstep::planning {

using model::TaskSpec;

// ---------------------------------------------------------------------------------------------
WaypointTrajectory::WaypointTrajectory(const model::TaskSpace& tasks, std::vector<double> times,
                                       Eigen::MatrixXd base, std::vector<Eigen::MatrixXd> B)
    : tasks_(&tasks), times_(std::move(times)), base_(std::move(base)), B_(std::move(B)), m_(tasks.rows()) {
  const std::size_t K = times_.size();
  if (K < 2) throw std::invalid_argument("WaypointTrajectory: need at least two waypoints");
  for (std::size_t i = 1; i < K; ++i) {
    if (!(times_[i] > times_[i - 1])) throw std::invalid_argument("WaypointTrajectory: times must increase");
  }
  if (base_.rows() != m_ || base_.cols() != static_cast<Eigen::Index>(K)) {
    throw std::invalid_argument("WaypointTrajectory: base must be m x K = " + std::to_string(m_) + " x " +
                                std::to_string(K));
  }
  if (B_.size() != K) throw std::invalid_argument("WaypointTrajectory: one B matrix per waypoint");
  np_ = static_cast<int>(B_[0].cols());
  for (const auto& b : B_) {
    if (b.rows() != m_ || b.cols() != np_) throw std::invalid_argument("WaypointTrajectory: B_i must be m x np");
  }
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto k = tasks.spec(i).kind;
    if (k != TaskSpec::Kind::FramePosition && k != TaskSpec::Kind::CenterOfMass &&
        k != TaskSpec::Kind::JointCoordinate) {
      throw std::invalid_argument("WaypointTrajectory: task '" + tasks.spec(i).name +
                                  "' is not a position-type task");
    }
  }
  row_.resize(m_);
  pa_.resize(m_);
  pb_.resize(m_);
}

Eigen::VectorXd WaypointTrajectory::waypoint(int i, const Eigen::VectorXd& p) const {
  return base_.col(i) + B_[static_cast<std::size_t>(i)] * p;
}

void WaypointTrajectory::evaluate(const CVecRef& p, double t, model::TaskValue& w, VecRef wdot,
                                  MatRef dw_dp, MatRef dwdot_dp) const {
  const int K = static_cast<int>(times_.size());
  int seg = 0;
  double s = 0.0, sd = 0.0;
  if (t <= times_.front()) {
    seg = 0;
  } else if (t >= times_.back()) {
    seg = K - 2;
    s = 1.0;
  } else {
    while (seg < K - 2 && t >= times_[static_cast<std::size_t>(seg + 1)]) ++seg;
    const double T = times_[static_cast<std::size_t>(seg + 1)] - times_[static_cast<std::size_t>(seg)];
    const double tau = (t - times_[static_cast<std::size_t>(seg)]) / T;
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
    sd = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / T;
  }
  const auto& Ba = B_[static_cast<std::size_t>(seg)];
  const auto& Bb = B_[static_cast<std::size_t>(seg + 1)];
  // w = a + s (b − a),  a = base_a + Ba p, b = base_b + Bb p. The products go into scratch
  // vectors first: a product nested in a sum is evaluated into a heap temporary by Eigen.
  pa_.noalias() = Ba * p;
  pb_.noalias() = Bb * p;
  pa_ += base_.col(seg);
  pb_ += base_.col(seg + 1);
  row_.noalias() = (1.0 - s) * pa_ + s * pb_;
  wdot.noalias() = sd * (pb_ - pa_);
  dw_dp.noalias() = (1.0 - s) * Ba + s * Bb;
  dwdot_dp.noalias() = sd * (Bb - Ba);
  // scatter the rows into task values
  for (int i = 0; i < tasks_->taskCount(); ++i) {
    const auto r = tasks_->range(i);
    auto& tp = w[static_cast<std::size_t>(i)];
    if (tasks_->spec(i).kind == TaskSpec::Kind::JointCoordinate) {
      tp.coordinate = row_(r.start);
    } else {
      const auto& ax = tasks_->axes(i);
      for (std::size_t a = 0; a < ax.size(); ++a) tp.position(ax[a]) = row_(r.start + static_cast<int>(a));
    }
  }
}

// ---------------------------------------------------------------------------------------------
KinematicModel::KinematicModel(const model::Model& robot, const model::TaskSpace& tasks,
                               const TaskTrajectory& trajectory, const control::CostSet& costs,
                               const control::ControlLawOptions& law, InputMode mode)
    : DifferentialModel(robot.nq(), robot.nq(), trajectory.np()),
      traj_(&trajectory),
      law_(robot, tasks, law),
      costs_(costs),
      mode_(mode) {
  const int n = robot.nq(), m = tasks.rows(), np = trajectory.np();
  if (trajectory.rows() != m) {
    throw std::invalid_argument("KinematicModel: trajectory has " + std::to_string(trajectory.rows()) +
                                " rows, the task space " + std::to_string(m));
  }
  if (costs.nq() != n) throw std::invalid_argument("KinematicModel: cost set of another robot");
  for (int i = 0; i < costs_.size(); ++i) {
    names_.push_back(costs_.term(i).name());
    // Terms that can reuse the control law's kinematics at q (offered per evaluation).
    if (auto* c = dynamic_cast<control::CollisionCost*>(&costs_.term(i))) collision_terms_.push_back(c);
    if (auto* a = dynamic_cast<control::AngularMomentumCost*>(&costs_.term(i))) momentum_terms_.push_back(a);
  }
  wdes_.resize(static_cast<std::size_t>(tasks.taskCount()));
  wdot_.resize(m);
  uloc_.resize(n);
  uraw_.resize(n);
  gq_.resize(n);
  gqd_.resize(n);
  ej_ = Eigen::VectorXd::Zero(n);
  hcol_.resize(n);
  dw_dp_.resize(m, np);
  dwdot_dp_.resize(m, np);
  H_.resize(n, n);
  tmpnn_.resize(n, n);
  tmpmp_.resize(m, np);
  mask_ = Eigen::VectorXd::Ones(n);
  av_.resize(n);
  ag_.resize(n);
  anv_.resize(n);
}

void KinematicModel::setInputMask(const Eigen::VectorXd& mask) {
  if (mask.size() != nq()) throw std::invalid_argument("KinematicModel: input mask needs nq entries");
  mask_ = mask;
}

void KinematicModel::evaluate(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                              const CVecRef& p) {
  traj_->evaluate(p, t, wdes_, wdot_, dw_dp_, dwdot_dp_);
  law_.update(q);
  // The collision and momentum terms evaluated at this q reuse the law's forward kinematics (as
  // the 1 kHz controller's do); at any other q (the Hessian's differences) they run their own.
  for (control::CollisionCost* c : collision_terms_) c->shareKinematics(&law_.data());
  for (control::AngularMomentumCost* a : momentum_terms_) a->shareKinematics(&law_.data());
  law_.setTaskReference(wdes_, wdot_);
  if (mode_ == InputMode::LocalFeedback) {
    // Local control (eq. 4, ControlLaw::localInput): u_loc = −(∂L_pos/∂q)ᵀ. The position terms'
    // values come with it (d.terms), so calc() and calcAdjoint() evaluate each position term —
    // the collision distances above all — once per node, not again for the cost.
    position_cost_ = costs_.positionGradient(q, uloc_, d.terms);
    uloc_ = -uloc_;
    uraw_ = mask_.cwiseProduct(u);
    uraw_ += uloc_;
  } else {
    uraw_ = mask_.cwiseProduct(u);
  }
  law_.velocity(uraw_, d.f);
  // Exported: the nullspace component N u_raw. It gives the same q̇ at this q, and as the initial
  // open-loop input of nul / com it avoids the large task-space component of the local-control
  // gradient, which would make the open-loop dynamics (∂(N(q) u)/∂q) needlessly stiff.
  // From the factor of J Jᵀ (O(m nq)), so a rollout never forms N (O(m nq²)).
  law_.nullspace(uraw_, d.u_applied);
}

void KinematicModel::calc(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                          const CVecRef& p) {
  evaluate(d, t, q, u, p);
  d.cost = mode_ == InputMode::LocalFeedback ? position_cost_ + costs_.velocityValue(q, d.f, d.terms)
                                             : costs_.value(q, d.f, d.terms);
}

void KinematicModel::calcDiff(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                              const CVecRef& p) {
  evaluate(d, t, q, u, p);
  const int n = nq();
  law_.velocityDerivative(uraw_, d.f, d.Fq);
  law_.inputJacobian(d.Fu);
  for (int j = 0; j < n; ++j)
    if (mask_(j) != 1.0) d.Fu.col(j) *= mask_(j);
  if (mode_ == InputMode::LocalFeedback) {
    // ∂(α N u_loc)/∂q = α N ∂u_loc/∂q = −α N H
    for (int j = 0; j < n; ++j) {
      ej_(j) = 1.0;
      costs_.positionHessianTimes(q, ej_, hcol_);
      H_.col(j) = hcol_;
      ej_(j) = 0.0;
    }
    tmpnn_.noalias() = d.Fu * H_;
    d.Fq -= tmpnn_;
  }
  tmpmp_ = dwdot_dp_;
  tmpmp_.noalias() += law_.options().drift_gain * dw_dp_;
  d.Fp.noalias() = law_.taskVelocityJacobian() * tmpmp_;
  d.cost = costs_.gradient(q, d.f, gq_, gqd_, d.terms);
  d.Lq = gq_;
  d.Lq.noalias() += d.Fq.transpose() * gqd_;
  d.Lu.noalias() = d.Fu.transpose() * gqd_;
  d.Lp.noalias() = d.Fp.transpose() * gqd_;
}

void KinematicModel::calcAdjoint(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                                 const CVecRef& p, const CVecRef& lambda, VecRef lq, VecRef lu, VecRef lp) {
  evaluate(d, t, q, u, p);
  if (mode_ == InputMode::LocalFeedback) {
    // The position terms' gradient is the local input's (evaluate): only the velocity terms here.
    d.cost = position_cost_ + costs_.velocityGradient(q, d.f, gq_, gqd_, d.terms);
    gq_ -= uloc_;
  } else {
    d.cost = costs_.gradient(q, d.f, gq_, gqd_, d.terms);
  }
  // Every product with v = ∂L/∂q̇ + λ, none with a formed Jacobian (J#, N, Fq, Fu, Fp; the law
  // works from the Cholesky factor of J Jᵀ):
  //   lq = ∂L/∂q + Fqᵀ v,   lu = Fuᵀ v = m ⊙ α N v,   lp = Fpᵀ v = (∂ẇ_d/∂p + K_w ∂w_d/∂p)ᵀ J#ᵀ v.
  av_ = gqd_;
  av_ += lambda;
  // N v and J#ᵀ v come with the law's adjoint product (one solve with the factor for all three).
  law_.velocityAdjoint(uraw_, av_, d.f, ag_);
  anv_ = law_.options().alpha * law_.adjointNullspaceProduct();
  lu = mask_.cwiseProduct(anv_);
  tmpmp_ = dwdot_dp_;
  tmpmp_.noalias() += law_.options().drift_gain * dw_dp_;
  lp.noalias() = tmpmp_.transpose() * law_.adjointTaskProduct();
  if (mode_ == InputMode::LocalFeedback) {
    // (−α N H)ᵀ v = −H (α N v): N and H are symmetric.
    costs_.positionHessianTimes(q, anv_, hcol_);
    ag_ -= hcol_;
  }
  lq = gq_;
  lq += ag_;
}

}  // namespace overstep::planning
