#include "overstep/model/yaml_read.hpp"
#include "overstep/model/text.hpp"
#include "overstep/control/feedback_controller.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "overstep/model/dynamics.hpp"

namespace overstep::control {

namespace {
using overstep::model::yaml::fail;

using overstep::model::yaml::readDouble;

using overstep::model::editDistance;
}  // namespace

FeedbackConfig parseFeedbackConfig(const YAML::Node& node, const std::string& source) {
  FeedbackConfig c;
  if (!node || node.IsNull()) return c;
  if (!node.IsMap()) fail(source, node, "feedback", "expected a mapping");
  static const std::vector<std::string> kKeys = {
      "alpha", "task_drift_gain", "input_drift_gain", "angular_momentum", "angular_momentum_axes",
      "angular_momentum_leak", "angular_momentum_joints", "rca_gain", "rca_decay", "rca_landing_decay", "rca_max_offset", "rca_max_speed", "rca_fade_start", "rca_terms",
      "damping_threshold", "damping_lambda_max"};
  constexpr double kBig = 1e9;
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    const YAML::Node& v = kv.second;
    if (key == "alpha") c.alpha = readDouble(source, v, key, 0.0, kBig);
    else if (key == "task_drift_gain") c.task_drift_gain = readDouble(source, v, key, 0.0, kBig);
    else if (key == "input_drift_gain") c.input_drift_gain = readDouble(source, v, key, 0.0, kBig);
    else if (key == "angular_momentum") c.angular_momentum = readDouble(source, v, key, 0.0, kBig);
    else if (key == "angular_momentum_axes") {
      if (!v.IsSequence() || v.size() != 3) fail(source, v, key, "expected a list of 3 numbers");
      c.angular_momentum_axes.clear();
      for (std::size_t i = 0; i < 3; ++i)
        c.angular_momentum_axes.push_back(readDouble(source, v[i], key, 0.0, kBig));
    } else if (key == "angular_momentum_joints") {
      if (!v.IsSequence()) fail(source, v, key, "expected a list of joint names");
      c.angular_momentum_joints.clear();
      for (const auto& t : v) c.angular_momentum_joints.push_back(t.as<std::string>());
    } else if (key == "angular_momentum_leak") c.angular_momentum_leak = readDouble(source, v, key, 0.0, kBig);
    else if (key == "rca_gain") c.rca_gain = readDouble(source, v, key, 0.0, kBig);
    else if (key == "rca_decay") c.rca_decay = readDouble(source, v, key, 0.0, kBig);
    else if (key == "rca_landing_decay") c.rca_landing_decay = readDouble(source, v, key, 0.0, kBig);
    else if (key == "rca_max_offset") c.rca_max_offset = readDouble(source, v, key, 0.0, 10.0);
    else if (key == "rca_max_speed") c.rca_max_speed = readDouble(source, v, key, 0.0, 100.0);
    else if (key == "rca_fade_start") c.rca_fade_start = readDouble(source, v, key, 0.0, 0.999);
    else if (key == "rca_terms") {
      if (!v.IsSequence()) fail(source, v, key, "expected a list of cost-term names");
      c.rca_terms.clear();
      for (const auto& t : v) c.rca_terms.push_back(t.as<std::string>());
    } else if (key == "damping_threshold") c.damping_threshold = readDouble(source, v, key, 0.0, kBig);
    else if (key == "damping_lambda_max") c.damping_lambda_max = readDouble(source, v, key, 0.0, kBig);
    else {
      std::string best;
      std::size_t bd = std::numeric_limits<std::size_t>::max();
      for (const auto& k : kKeys) {
        const std::size_t d = editDistance(key, k);
        if (d < bd) bd = d, best = k;
      }
      fail(source, kv.first, key, "unknown key (did you mean '" + best + "'?)");
    }
  }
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
  rca_task_ = -1;
  u_ang_.setZero();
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
  const int nq = model_->nq(), nb = model_->nBaseJoints(), na = nq - nb;
  if (!(dt > 0.0) || ref.wdot.size() != tasks_->rows() || static_cast<int>(ref.w.size()) != tasks_->taskCount())
    return false;
  diag_.pinv = law_.update(q_);

  // 2. Position-term gradients (local control and RCA). The collision terms reuse law_'s forward
  // kinematics at q_M (offered for this cycle only, so no pointer outlives step()).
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
    if (i == joint_limit_term_) g_jl_ = gi_;
    if (is_rca_term_[static_cast<std::size_t>(i)]) g_rca_.noalias() += c * gi_;
  }
  for (CollisionCost* c : collision_terms_) c->shareKinematics(nullptr);

  // 3. Reactive collision avoidance on the swing foot's position rows.
  w_mod_ = ref.w;
  wdot_ = ref.wdot;
  if (ref.swing_task >= 0 && ref.swing_task < tasks_->taskCount() && ref.swing_task != rca_task_ &&
      x_rca_.norm() < 1e-9) {
    const auto kind = tasks_->spec(ref.swing_task).kind;
    const bool full = kind == model::TaskSpec::Kind::FramePose ||
                      (kind == model::TaskSpec::Kind::FramePosition && tasks_->range(ref.swing_task).size == 3);
    rca_task_ = full ? ref.swing_task : -1;
    x_rca_.setZero();
  }
  Eigen::Vector3d xdot = Eigen::Vector3d::Zero();
  const bool swinging = ref.swing_task >= 0 && ref.swing_task == rca_task_ && ref.swing_phase > 0.0 &&
                        ref.swing_phase < 1.0;
  if (rca_task_ >= 0) {
    const int r0 = tasks_->range(rca_task_).start;
    if (swinging && cfg_.rca_gain > 0.0) {
      // (S*·J_w) restricted to the swing leg's columns, consistently in G and in the gradient.
      SJ_ = law_.J().middleRows(r0, 3);
      const Eigen::VectorXd& mask = rca_masks_[static_cast<std::size_t>(rca_task_)];
      for (int j = 0; j < nq; ++j)
        if (mask[j] == 0.0) SJ_.col(j).setZero();
      Eigen::Matrix3d G = SJ_ * SJ_.transpose();
      G.diagonal().array() += 1e-9;
      const Eigen::Vector3d p = SJ_ * g_rca_;
      xdot = cfg_.rca_gain * G.ldlt().solve(p);
      const double sp = xdot.norm();
      if (sp > cfg_.rca_max_speed) xdot *= cfg_.rca_max_speed / sp;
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
      if (ref.swing_task != rca_task_) rca_task_ = -1;
    }
  } else {
    diag_.xdot_rca.setZero();
  }
  diag_.x_rca = x_rca_applied_;

  // 4. Drift compensation of the task, and the tracking error at the cycle's start.
  law_.setTaskReference(w_mod_, wdot_);
  const Eigen::VectorXd& e = law_.taskError();
  diag_.task_error_position = diag_.task_error_orientation = diag_.task_error_joint = 0.0;
  for (int r : position_rows_) diag_.task_error_position = std::max(diag_.task_error_position, std::abs(e[r]));
  for (int r : orientation_rows_) diag_.task_error_orientation = std::max(diag_.task_error_orientation, std::abs(e[r]));
  for (int r : joint_rows_) diag_.task_error_joint = std::max(diag_.task_error_joint, std::abs(e[r]));

  // 5. Nullspace input.
  if (ref.has_u_opt && ref.u_opt.size() == nq) u_ = ref.u_opt;
  else u_ = -g_pos_;
  if (measured != nullptr && cfg_.input_drift_gain > 0.0 && measured->q.size() == na && measured->q.allFinite())
    u_.tail(na).noalias() += cfg_.input_drift_gain * (measured->q - q_.tail(na));
  bool have_qdot = false;
  if (ang_) {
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
    // Never let the momentum compensation push a joint further into its joint-limit zone: drop
    // those components of the descent direction (−gang) and of the persistent input.
    if (joint_limit_term_ >= 0) {
      for (int j = 0; j < nq; ++j) {
        if (g_jl_[j] * gang_[j] < 0.0) gang_[j] = 0.0;
        // (decayed quickly but continuously: zeroing it would step the arm velocities)
        if (g_jl_[j] * u_ang_[j] > 0.0) u_ang_[j] *= std::exp(-50.0 * dt);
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
    have_qdot = true;
  }

  // 6. Joint velocities and integration.
  if (!have_qdot) law_.velocity(u_, qdot_);
  if (!qdot_.allFinite()) {
    qdot_.setZero();
    return false;
  }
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

  q_.noalias() += dt * qdot_;
  diag_.joint_margin = INFINITY;
  diag_.joint_margin_index = -1;
  diag_.max_velocity_ratio = 0.0;
  for (int j = nb; j < nq; ++j) {
    const double mgn = std::min(q_[j] - lo_[j], hi_[j] - q_[j]);
    if (mgn < diag_.joint_margin) {
      diag_.joint_margin = mgn;
      diag_.joint_margin_index = j;
    }
    if (std::isfinite(vmax_[j]) && vmax_[j] > 0.0)
      diag_.max_velocity_ratio = std::max(diag_.max_velocity_ratio, std::abs(qdot_[j]) / vmax_[j]);
  }
  diag_.ok = true;
  return true;
}

}  // namespace overstep::control
