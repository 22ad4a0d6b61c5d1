#include "overstep/control/feedback_controller.hpp"

#include "overstep/model/binder.hpp"
#include "overstep/control/collision_costs.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "overstep/model/dynamics.hpp"

namespace overstep::control {

void describe(model::Binder& b, FeedbackConfig& c) {
  b.number("alpha", c.alpha).atLeast(0).describe("Nullspace gain α of the local control (paper eq. 4).");
  b.number("task_drift_gain", c.task_drift_gain).atLeast(0).inUnit("1/s").describe("K_w: task-space drift compensation.");
  b.number("input_drift_gain", c.input_drift_gain)
      .atLeast(0)
      .inUnit("1/s")
      .describe("K_u of eq. 29: drift compensation between model and robot (0: off).");
  b.number("angular_momentum", c.angular_momentum)
      .atLeast(0)
      .describe("c_ang: weight of the arms' angular-momentum compensation (0: term off).\n"
                "The robot's control.yaml sets its own value (lola: 0.2).");
  b.numbers("angular_momentum_axes", c.angular_momentum_axes)
      .size(3, 3)
      .atLeast(0)
      .describe("w_x, w_y, w_z of L_ang.");
  b.number("angular_momentum_leak", c.angular_momentum_leak)
      .atLeast(0)
      .inUnit("1/s")
      .describe("Decay of the persistent angular-momentum input.");
  b.number("angular_momentum_fade", c.angular_momentum_fade)
      .atLeast(0)
      .inUnit("s")
      .describe("Under an optimised input (u_opt) the per-cycle compensation is off; the persistent\n"
                "input left from local control fades out with this time constant (0: dropped at once,\n"
                "which steps the arms' velocities).");
  b.strings("angular_momentum_joints", c.angular_momentum_joints)
      .describe("Joints that compensate angular momentum (paper §4.2.4: the arms); empty: every actuated joint.");
  b.number("rca_gain", c.rca_gain)
      .atLeast(0)
      .inUnit("m²/s per unit gradient")
      .describe("k_RCA of eq. 24 (0: reactive collision avoidance off).\n"
                "The robot's control.yaml sets its own value (lola: 0.002).");
  b.number("rca_decay", c.rca_decay).atLeast(0).inUnit("1/s").describe("Relaxation of x_RCA during swing.");
  b.number("rca_landing_decay", c.rca_landing_decay)
      .atLeast(0)
      .inUnit("1/s")
      .describe("Relaxation of x_RCA outside single support.");
  b.number("rca_max_offset", c.rca_max_offset).range(0, 10).inUnit("m").describe("Bound of |x_RCA|.");
  b.number("rca_max_speed", c.rca_max_speed).range(0, 100).inUnit("m/s").describe("Bound of |ẋ_RCA|.");
  b.number("rca_velocity_time_constant", c.rca_velocity_time_constant)
      .range(0, 10)
      .inUnit("s")
      .describe("First-order filter of ẋ_RCA (0: unfiltered): collision gradients change abruptly, and an\n"
                "unfiltered step of the swing foot's velocity reference spikes the multi-body ZMP.");
  b.number("rca_fade_start", c.rca_fade_start)
      .range(0, 0.999)
      .describe("Swing phase after which x_RCA fades out (to 0 at touch-down), so the foot lands\n"
                "on its planned foothold.");
  b.strings("rca_terms", c.rca_terms).describe("Cost terms whose gradients drive the RCA.");
  b.number("damping_threshold", c.damping_threshold).atLeast(0).describe("Pseudoinverse damping threshold.");
  b.number("damping_lambda_max", c.damping_lambda_max).atLeast(0).describe("Largest pseudoinverse damping.");
  b.number("obstacle_gradient_time_constant", c.obstacle_gradient_time_constant)
      .range(0, 10)
      .inUnit("s")
      .describe("First-order time constant of the obstacle-collision gradient in the nullspace input\n"
                "(0: unfiltered): a new collision world changes it at once, the joints must not.");
}

FeedbackConfig parseFeedbackConfig(const YAML::Node& node, const std::string& source) {
  FeedbackConfig c;
  model::readInto(node, source, c, describe);
  return c;
}

std::vector<JointSpec> actuatedJointSpecs(const model::Model& model, double default_qd_max) {
  std::vector<JointSpec> out;
  for (int j = model.nBaseJoints(); j < model.nq(); ++j) {
    JointSpec s;
    s.name = model.jointName(j);
    s.q_min = model.qLower()[j];
    s.q_max = model.qUpper()[j];
    s.qd_max = std::isfinite(model.vMax()[j]) && model.vMax()[j] > 0.0 ? model.vMax()[j] : default_qd_max;
    if (!std::isfinite(s.q_min) || !std::isfinite(s.q_max))
      throw std::invalid_argument("hardware: joint '" + s.name + "' has no position limits");
    out.push_back(s);
  }
  return out;
}

namespace {

// One step of a first-order low-pass with time constant tau > 0 (exact for an input held over dt):
// the filters of the obstacle gradient and of the RCA velocity. Allocation-free for fixed-size and
// preallocated vectors.
template <class V, class U>
void lowPassStep(V& state, const U& input, double dt, double tau) noexcept {
  state += (1.0 - std::exp(-dt / tau)) * (input - state);
}
ControlLawOptions lawOptions(const FeedbackConfig& c) {
  ControlLawOptions o;
  o.alpha = c.alpha;
  o.drift_gain = c.task_drift_gain;
  o.damping.threshold = c.damping_threshold;
  o.damping.lambda_max = c.damping_lambda_max;
  return o;
}
}  // namespace

FeedbackController::FeedbackController(const model::Model& model, const model::TaskSpace& tasks,
                                       const CostSet& costs, const FeedbackConfig& config)
    : model_(&model), tasks_(&tasks), cfg_(config), law_(model, tasks, lawOptions(config)), costs_(costs) {
  const int nq = model.nq(), m = tasks.rows();
  if (costs.nq() != nq) throw std::invalid_argument("feedback controller: cost set of another model");
  if (cfg_.angular_momentum_axes.size() != 3)
    throw std::invalid_argument("feedback controller: angular_momentum_axes needs 3 entries");
  for (double v : {cfg_.rca_gain, cfg_.rca_decay, cfg_.rca_landing_decay, cfg_.rca_max_offset,
                   cfg_.rca_max_speed, cfg_.input_drift_gain, cfg_.angular_momentum})
    if (!std::isfinite(v) || v < 0.0) throw std::invalid_argument("feedback controller: gains must be finite and >= 0");
  for (int i = 0; i < costs_.size(); ++i) {
    const CostTerm& t = costs_.term(i);
    term_names_.push_back(t.name());
    is_position_term_.push_back(t.usesVelocity() ? 0 : 1);
    is_rca_term_.push_back(std::find(cfg_.rca_terms.begin(), cfg_.rca_terms.end(), t.name()) != cfg_.rca_terms.end());
    if (t.name() == kJointLimitsCost) joint_limit_term_ = i;
    if (t.name() == kSelfCollisionCost && dynamic_cast<const CollisionCost*>(&t)) self_term_ = i;
    if (t.name() == kObstacleCollisionCost && dynamic_cast<const CollisionCost*>(&t)) obstacle_term_ = i;
    if (auto* cc = dynamic_cast<CollisionCost*>(&costs_.term(i))) collision_terms_.push_back(cc);
  }
  obstacle_set_ = obstacleDistances(costs_);
  for (const auto& name : cfg_.rca_terms)
    if (costs_.find(name) < 0 && cfg_.rca_gain > 0.0 && name != kSelfCollisionCost && name != kObstacleCollisionCost &&
        name != kJointLimitsCost)
      throw std::invalid_argument("feedback controller: rca_terms names unknown cost term '" + name + "'");
  if (cfg_.angular_momentum > 0.0) {
    const Eigen::Vector3d w(cfg_.angular_momentum_axes[0], cfg_.angular_momentum_axes[1], cfg_.angular_momentum_axes[2]);
    ang_ = std::make_unique<AngularMomentumCost>(model, w, cfg_.angular_momentum);
    term_names_.push_back(std::string(kAngularMomentumCost));
  }
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto r = tasks.range(i);
    const auto kind = tasks.spec(i).kind;
    for (int k = 0; k < r.size; ++k) {
      const int row = r.start + k;
      if (kind == model::TaskSpec::Kind::JointCoordinate) joint_rows_.push_back(row);
      else if (kind == model::TaskSpec::Kind::FrameOrientation || (kind == model::TaskSpec::Kind::FramePose && k >= 3))
        orientation_rows_.push_back(row);
      else position_rows_.push_back(row);
    }
  }
  q_ = model.qComfort();
  if (q_.size() != nq) q_.setZero(nq);
  qdot_.setZero(nq);
  u_.setZero(nq);
  g_pos_.setZero(nq);
  g_obs_.setZero(nq);
  g_obs_filtered_.setZero(nq);
  g_rca_.setZero(nq);
  gi_.setZero(nq);
  gv_.setZero(nq);
  zero_nq_.setZero(nq);
  wdot_.setZero(m);
  qdot0_.setZero(nq);
  gang_.setZero(nq);
  nd_.setZero(nq);
  u_ang_.setZero(nq);
  g_jl_.setZero(nq);
  ang_mask_.setZero(nq);
  if (cfg_.angular_momentum_joints.empty()) {
    ang_mask_.tail(nq - model.nBaseJoints()).setOnes();
  } else {
    for (const auto& name : cfg_.angular_momentum_joints) {
      const int j = model.findJoint(name);
      if (j < model.nBaseJoints())
        throw std::invalid_argument("feedback controller: angular_momentum_joints names '" + name +
                                    "', which is not an actuated joint of the model");
      ang_mask_[j] = 1.0;
    }
  }
  w_mod_.resize(static_cast<std::size_t>(tasks.taskCount()));
  // RCA acts through the swing leg only: with a floating base the swing foot's world position
  // also depends on the stance leg, whose cost gradients must not steer the swing foot.
  rca_masks_.assign(static_cast<std::size_t>(tasks.taskCount()), Eigen::VectorXd::Zero(nq));
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto& sp = tasks.spec(i);
    if (sp.kind != model::TaskSpec::Kind::FramePose && sp.kind != model::TaskSpec::Kind::FramePosition) continue;
    for (int j : model.supportJoints(model.frame(model.frameId(sp.target)).link))
      if (j >= model.nBaseJoints()) rca_masks_[static_cast<std::size_t>(i)][j] = 1.0;
  }
  SJ_.setZero(3, nq);
  A6_.setZero(6, nq);
  A_ang_.setZero(3, nq);
  diag_.terms.setZero(static_cast<int>(term_names_.size()));
  lo_ = model.qLower();
  hi_ = model.qUpper();
  vmax_ = model.vMax();
  jl_zone_.setZero(nq);
  if (joint_limit_term_ >= 0)
    if (const auto* jl = dynamic_cast<const JointLimitCost*>(&costs_.term(joint_limit_term_)); jl && jl->margins().size() == nq)
      jl_zone_ = jl->margins();
}

ControlReference FeedbackController::makeReference() const {
  ControlReference r;
  r.w.resize(static_cast<std::size_t>(tasks_->taskCount()));
  r.wdot.setZero(tasks_->rows());
  r.u_opt.setZero(model_->nq());
  return r;
}

void FeedbackController::reset(const Eigen::VectorXd& q0) {
  if (q0.size() != model_->nq() || !q0.allFinite())
    throw std::invalid_argument("feedback controller: reset posture has the wrong size or is not finite");
  q_ = q0;
  qdot_.setZero();
  x_rca_.setZero();
  x_rca_applied_.setZero();
  xdot_rca_filtered_.setZero();
  rca_task_ = -1;
  u_ang_.setZero();
  g_obs_fresh_ = true;
}

void FeedbackController::setActuatedFromMeasurement(const JointState& measured) noexcept {
  const int nb = model_->nBaseJoints();
  if (measured.q.size() == numActuated() && measured.q.allFinite()) q_.tail(numActuated()) = measured.q;
  (void)nb;
}

void FeedbackController::setActuated(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) noexcept {
  const int na = numActuated();
  if (q.size() != na || qdot.size() != na || !q.allFinite() || !qdot.allFinite()) return;
  q_.tail(na) = q;
  qdot_.setZero();
  qdot_.tail(na) = qdot;
}

void FeedbackController::actuatedTargets(JointCommand& out, std::int64_t stamp_ns) const noexcept {
  const int na = numActuated();
  if (out.q_d.size() != na || out.qd_d.size() != na) return;
  out.q_d = q_.tail(na);
  out.qd_d = qdot_.tail(na);
  out.stamp_ns = stamp_ns;
}

bool FeedbackController::step(const ControlReference& ref, const JointState* measured, double dt) noexcept {
  diag_.ok = false;
  if (!(dt > 0.0) || ref.wdot.size() != tasks_->rows() || static_cast<int>(ref.w.size()) != tasks_->taskCount())
    return false;
  diag_.pinv = law_.update(q_);
  // Which contacts of the feet are support (the surface each stands on or lands on).
  if (obstacle_set_ != nullptr) obstacle_set_->setSupportHeights(ref.support_z[0], ref.support_z[1]);
  diag_.contact = ref.contact;
  diag_.support_z = ref.support_z;
  positionGradients();
  reactiveCollisionAvoidance(ref, dt);
  filterObstacleGradient(dt);
  trackReference();
  nullspaceInput(ref, measured);
  // An optimised input already minimised c_ang L_ang over the whole step (the predictive model's
  // cost set holds it): the per-cycle arm compensation would fight it, so it runs only without one.
  // Its persistent input left from local control fades out (dropping it at once stepped the arms'
  // velocities by up to 2.4 rad/s at a loc → u_opt boundary: the multi-body ZMP left the support
  // polygon there), so after an optimised step it restarts from zero.
  if (ref.has_u_opt) fadeAngularMomentumInput(dt);
  const bool have_qdot = ang_ && !ref.has_u_opt && compensateAngularMomentum(dt);
  if (ang_ && ref.has_u_opt) {
    // L_ang is still recorded under u_opt: its momentum matrix at q_M (compensation computes it
    // otherwise; without this the diagnostics read the last compensated cycle's matrix).
    model::centroidalMomentumMatrix(*model_, law_.data(), A6_, /*com_current=*/true);
    A_ang_ = A6_.bottomRows<3>();
  }
  if (!have_qdot) law_.velocity(u_, qdot_);
  if (!qdot_.allFinite()) {
    qdot_.setZero();
    return false;
  }
  recordCosts();
  integrate(dt);
  diag_.ok = true;
  return true;
}

// 2. Position-term gradients (local control and RCA). The collision terms reuse law_'s forward
// kinematics at q_M (offered for this cycle only, so no pointer outlives step()).
void FeedbackController::positionGradients() noexcept {
  for (CollisionCost* c : collision_terms_) c->shareKinematics(&law_.data());
  g_pos_.setZero();
  g_rca_.setZero();
  for (int i = 0; i < costs_.size(); ++i) {
    if (!is_position_term_[static_cast<std::size_t>(i)]) continue;
    CostTerm& t = costs_.term(i);
    const double c = t.weight();
    const double v = t.gradient(q_, zero_nq_, gi_, gv_);
    diag_.terms[i] = c * v;
    g_pos_.noalias() += c * gi_;
    if (i == obstacle_term_) g_obs_ = c * gi_;
    if (i == joint_limit_term_) g_jl_ = gi_;
    if (is_rca_term_[static_cast<std::size_t>(i)]) g_rca_.noalias() += c * gi_;
  }
  for (CollisionCost* c : collision_terms_) c->shareKinematics(nullptr);
}

// 2b. The obstacle term's share of the nullspace input, low-passed (its RCA share is not: x_RCA
// integrates it anyway).
void FeedbackController::filterObstacleGradient(double dt) noexcept {
  if (obstacle_term_ < 0 || !(cfg_.obstacle_gradient_time_constant > 0.0)) return;
  if (g_obs_fresh_) {
    g_obs_filtered_ = g_obs_;
    g_obs_fresh_ = false;
  } else {
    lowPassStep(g_obs_filtered_, g_obs_, dt, cfg_.obstacle_gradient_time_constant);
  }
  g_pos_ += g_obs_filtered_ - g_obs_;
}

// 3a. The swing foot's task whose position rows RCA offsets (a new one only once x_RCA is back to 0).
void FeedbackController::selectRcaTask(const ControlReference& ref) noexcept {
  if (ref.swing_task >= 0 && ref.swing_task < tasks_->taskCount() && ref.swing_task != rca_task_ &&
      x_rca_.norm() < 1e-9) {
    const auto kind = tasks_->spec(ref.swing_task).kind;
    const bool full = kind == model::TaskSpec::Kind::FramePose ||
                      (kind == model::TaskSpec::Kind::FramePosition && tasks_->range(ref.swing_task).size == 3);
    rca_task_ = full ? ref.swing_task : -1;
    x_rca_.setZero();
    xdot_rca_filtered_.setZero();
  }
}

// 3b. ẋ_RCA of eq. 24: (S*·J_w) restricted to the swing leg's columns, consistently in G and in
// the gradient, bounded by rca_max_speed.
Eigen::Vector3d FeedbackController::rcaVelocity(int r0) noexcept {
  SJ_ = law_.J().middleRows(r0, 3);
  const Eigen::VectorXd& mask = rca_masks_[static_cast<std::size_t>(rca_task_)];
  for (int j = 0; j < model_->nq(); ++j)
    if (mask[j] == 0.0) SJ_.col(j).setZero();
  Eigen::Matrix3d G = SJ_ * SJ_.transpose();
  G.diagonal().array() += 1e-9;
  const Eigen::Vector3d p = SJ_ * g_rca_;
  Eigen::Vector3d xdot = cfg_.rca_gain * G.ldlt().solve(p);
  const double sp = xdot.norm();
  if (sp > cfg_.rca_max_speed) xdot *= cfg_.rca_max_speed / sp;
  return xdot;
}

// 3. Reactive collision avoidance on the swing foot's position rows: w_mod_, wdot_ = the
// reference minus the applied offset.
void FeedbackController::reactiveCollisionAvoidance(const ControlReference& ref, double dt) noexcept {
  w_mod_ = ref.w;
  wdot_ = ref.wdot;
  selectRcaTask(ref);
  const bool swinging = ref.swing_task >= 0 && ref.swing_task == rca_task_ && ref.swing_phase > 0.0 &&
                        ref.swing_phase < 1.0;
  if (rca_task_ < 0) {
    diag_.xdot_rca.setZero();
    diag_.x_rca = x_rca_applied_;
    return;
  }
  const int r0 = tasks_->range(rca_task_).start;
  Eigen::Vector3d xdot = swinging && cfg_.rca_gain > 0.0 ? rcaVelocity(r0) : Eigen::Vector3d::Zero();
  if (!swinging) {
    xdot_rca_filtered_.setZero();  // (outside single support the applied offset is 0 anyway)
  } else if (cfg_.rca_velocity_time_constant > 0.0) {
    // Smooth to velocity level: the collision gradients step, the foot's acceleration must not.
    lowPassStep(xdot_rca_filtered_, xdot, dt, cfg_.rca_velocity_time_constant);
    xdot = xdot_rca_filtered_;
  }
  const double decay = swinging ? cfg_.rca_decay : cfg_.rca_landing_decay;
  // Exact decay over dt (stable for any rate), plus the avoidance velocity.
  x_rca_ = x_rca_ * std::exp(-decay * dt) + xdot * dt;
  const double n = x_rca_.norm();
  if (n > cfg_.rca_max_offset) x_rca_ *= cfg_.rca_max_offset / n;
  // Applied offset: x_RCA faded out over the end of the swing (quintic smoothstep), zero once
  // the foot is down.
  double fade = 0.0;
  if (swinging) {
    const double f0 = cfg_.rca_fade_start;
    const double x = std::clamp((ref.swing_phase - f0) / (1.0 - f0), 0.0, 1.0);
    fade = 1.0 - x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
  }
  const Eigen::Vector3d x_old = x_rca_applied_;
  x_rca_applied_ = fade * x_rca_;
  const Eigen::Vector3d xdot_applied = (x_rca_applied_ - x_old) / dt;
  w_mod_[static_cast<std::size_t>(rca_task_)].position -= x_rca_applied_;
  wdot_.segment<3>(r0) -= xdot_applied;
  diag_.xdot_rca = xdot_applied;
  if (!swinging && x_rca_.norm() < 1e-9) {
    x_rca_.setZero();
    x_rca_applied_.setZero();
    xdot_rca_filtered_.setZero();
    if (ref.swing_task != rca_task_) rca_task_ = -1;
  }
  diag_.x_rca = x_rca_applied_;
}

// 4. Drift compensation of the task, and the tracking error at the cycle's start.
void FeedbackController::trackReference() noexcept {
  law_.setTaskReference(w_mod_, wdot_);
  const Eigen::VectorXd& e = law_.taskError();
  diag_.task_error_position = diag_.task_error_orientation = diag_.task_error_joint = 0.0;
  for (int r : position_rows_) diag_.task_error_position = std::max(diag_.task_error_position, std::abs(e[r]));
  for (int r : orientation_rows_) diag_.task_error_orientation = std::max(diag_.task_error_orientation, std::abs(e[r]));
  for (int r : joint_rows_) diag_.task_error_joint = std::max(diag_.task_error_joint, std::abs(e[r]));
}

// 5. Nullspace input: the local control −∂L/∂q plus the optimised correction u_opt, plus the
// model/robot drift term of eq. 29.
void FeedbackController::nullspaceInput(const ControlReference& ref, const JointState* measured) noexcept {
  const int nq = model_->nq(), na = nq - model_->nBaseJoints();
  u_ = -g_pos_;
  if (ref.has_u_opt && ref.u_opt.size() == nq) u_ += ref.u_opt;
  if (measured != nullptr && cfg_.input_drift_gain > 0.0 && measured->q.size() == na && measured->q.allFinite())
    u_.tail(na).noalias() += cfg_.input_drift_gain * (measured->q - q_.tail(na));
}

// 5a. Under u_opt: the persistent angular-momentum input decays with angular_momentum_fade.
void FeedbackController::fadeAngularMomentumInput(double dt) noexcept {
  const double tau = cfg_.angular_momentum_fade;
  u_ang_ *= tau > 0.0 ? std::exp(-dt / tau) : 0.0;
  u_ += u_ang_;
}

// 5b. The arms' angular-momentum compensation along M·Nᵀ·∂L/∂q̇; sets qdot_ (returns true).
bool FeedbackController::compensateAngularMomentum(double dt) noexcept {
  const int nq = model_->nq(), nb = model_->nBaseJoints();
  // Gradient flow on a persistent angular-momentum input u_ang (warm-started every cycle, so
  // successive cycles keep descending instead of restarting from the nominal motion), one
  // exactly line-searched step per cycle, with a slow leak so it cannot wander.
  u_ang_ *= std::exp(-cfg_.angular_momentum_leak * dt);
  u_ += u_ang_;
  law_.velocity(u_, qdot0_);
  // update() ran centerOfMass on law_.data() at q_M (taskJacobian always does).
  model::centroidalMomentumMatrix(*model_, law_.data(), A6_, /*com_current=*/true);
  A_ang_ = A6_.bottomRows<3>();
  ang_->velocityGradientFromMatrix(A_ang_, qdot0_, gang_);
  // The input enters q̇ as α N u; restricted to the compensating joints (u = M z) the gradient
  // with respect to z is M Nᵀ ∂L/∂q̇, so −that is a descent direction for any selection M.
  law_.nullspace(gang_, nd_);  // Nᵀ ∂L/∂q̇ (N is symmetric), without forming N
  gang_ = nd_.cwiseProduct(ang_mask_);
  // Never let the momentum compensation push a joint further into its joint-limit zone: the
  // components of the descent direction (−gang) and of the persistent input that do are scaled
  // by 1 − ψ of the joint's margin (ψ the joint-limit cost's SmoothActivationPenalty: 1 where the
  // joint enters its zone, with zero slope and curvature there, 0 at the limit). (Dropped at the
  // zone's edge, they switched off in one cycle: a shoulder roll entering its zone stepped its q̇
  // by 0.3 rad/s mid-step, and the executed multi-body ZMP followed the impulse; scaled by the
  // free share of the zone, linear in q, the scale's rate still stepped there.)
  if (joint_limit_term_ >= 0) {
    for (int j = 0; j < nq; ++j) {
      if (g_jl_[j] == 0.0) continue;
      const double a = jl_zone_[j];
      const double margin = g_jl_[j] < 0.0 ? q_[j] - lo_[j] : hi_[j] - q_[j];
      const double free = a > 0.0 ? std::clamp(1.0 - SmoothActivationPenalty::value(margin, a), 0.0, 1.0) : 0.0;
      if (g_jl_[j] * gang_[j] < 0.0) gang_[j] *= free;
      // (decayed quickly but continuously, faster the deeper the joint is in its zone)
      if (g_jl_[j] * u_ang_[j] > 0.0) u_ang_[j] *= std::exp(-50.0 * (1.0 - free) * dt);
    }
  }
  // Effect on q̇ of the direction d = −gang: α N d.
  law_.nullspace(gang_, nd_);
  nd_ *= -cfg_.alpha;
  const Eigen::Vector3d& w = ang_->axisWeights();
  const Eigen::Vector3d h0 = A_ang_ * qdot0_;
  const Eigen::Vector3d hd = A_ang_ * nd_;
  const double den = hd.dot(w.cwiseProduct(hd));
  double beta = 0.0;
  if (den > 1e-300) {
    const double s_star = -h0.dot(w.cwiseProduct(hd)) / den;
    beta = std::min(cfg_.angular_momentum, std::max(0.0, s_star));
    u_.noalias() -= beta * gang_;
    u_ang_.noalias() -= beta * gang_;
    // Bound the persistent input by the joint speeds it may command.
    for (int j = nb; j < nq; ++j) {
      const double cap = std::isfinite(vmax_[j]) ? 0.5 * vmax_[j] : 1.0;
      u_ang_[j] = std::clamp(u_ang_[j], -cap, cap);
    }
  }
  // q̇ is linear in u: q̇(u − β gang) = q̇₀ + β α N (−gang) = q̇₀ + β nd, no second solve.
  qdot_ = qdot0_;
  if (beta != 0.0) qdot_.noalias() += beta * nd_;
  return true;
}

// 6a. The cost terms of the step's velocity and the distances, for the diagnostics.
void FeedbackController::recordCosts() noexcept {
  for (int i = 0; i < costs_.size(); ++i) {
    if (is_position_term_[static_cast<std::size_t>(i)]) continue;
    CostTerm& t = costs_.term(i);
    diag_.terms[i] = t.weight() * t.value(q_, qdot_);
  }
  if (ang_) {
    const Eigen::Vector3d h = A_ang_ * qdot_;
    diag_.angular_momentum_norm = h.norm();
    diag_.terms[costs_.size()] = cfg_.angular_momentum * h.dot(ang_->axisWeights().cwiseProduct(h));
  }
  diag_.L_y = diag_.terms.sum();
  diag_.min_self_distance =
      self_term_ >= 0 ? static_cast<const CollisionCost&>(costs_.term(self_term_)).lastMinDistance() : INFINITY;
  diag_.min_obstacle_distance =
      obstacle_term_ >= 0 ? static_cast<const CollisionCost&>(costs_.term(obstacle_term_)).lastMinDistance() : INFINITY;
}

// 6b. Integration of q̇ over dt, and the joint margins and velocity ratios reached.
void FeedbackController::integrate(double dt) noexcept {
  const int nq = model_->nq(), nb = model_->nBaseJoints();
  q_.noalias() += dt * qdot_;
  diag_.joint_margin = INFINITY;
  diag_.joint_margin_index = -1;
  diag_.max_velocity_ratio = 0.0;
  diag_.max_velocity_index = -1;
  for (int j = nb; j < nq; ++j) {
    const double mgn = std::min(q_[j] - lo_[j], hi_[j] - q_[j]);
    if (mgn < diag_.joint_margin) {
      diag_.joint_margin = mgn;
      diag_.joint_margin_index = j;
    }
    if (std::isfinite(vmax_[j]) && vmax_[j] > 0.0 && std::abs(qdot_[j]) / vmax_[j] > diag_.max_velocity_ratio) {
      diag_.max_velocity_ratio = std::abs(qdot_[j]) / vmax_[j];
      diag_.max_velocity_index = j;
    }
  }
}

}  // namespace overstep::control
