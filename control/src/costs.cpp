#include "overstep/control/costs.hpp"

#include "overstep/model/binder.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace overstep::control {

// ---------------------------------------------------------------------------------------------
CostTerm::CostTerm(std::string name, int nq, double weight)
    : name_(std::move(name)), nq_(nq), weight_(0.0), hq_(nq), hg1_(nq), hg2_(nq), hgv_(nq) {
  if (nq <= 0) throw std::invalid_argument("cost term '" + name_ + "': nq must be positive");
  setWeight(weight);
}

void CostTerm::setWeight(double w) {
  if (!std::isfinite(w) || w < 0.0) {
    throw std::invalid_argument("cost term '" + name_ + "': weight must be finite and >= 0");
  }
  weight_ = w;
}

void CostTerm::hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out) {
  const double nv = v.norm();
  if (nv == 0.0) {
    out.setZero();
    return;
  }
  // Central difference of the analytic gradient along v: (g(q + h v̂) − g(q − h v̂)) / 2h · ‖v‖.
  const double h = 1e-6;
  hq_.noalias() = q + (h / nv) * v;
  gradient(hq_, qdot, hg1_, hgv_);
  hq_.noalias() = q - (h / nv) * v;
  gradient(hq_, qdot, hg2_, hgv_);
  out.noalias() = (nv / (2.0 * h)) * (hg1_ - hg2_);
}

// ---------------------------------------------------------------------------------------------
JointLimitCost::JointLimitCost(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                               double activation, double weight)
    : CostTerm(std::string(kJointLimitsCost), static_cast<int>(lower.size()), weight),
      lo_(lower),
      hi_(upper),
      margin_(lower.size()) {
  if (upper.size() != lower.size()) {
    throw std::invalid_argument("joint_limits: lower and upper limits differ in size");
  }
  if (!(activation > 0.0 && activation <= 0.5)) {
    throw std::invalid_argument("joint_limits: activation must be in (0, 0.5]");
  }
  for (Eigen::Index j = 0; j < lo_.size(); ++j) {
    if (!(hi_(j) > lo_(j)) || !std::isfinite(hi_(j) - lo_(j))) {
      throw std::invalid_argument("joint_limits: joint " + std::to_string(j) +
                                  " needs finite limits with upper > lower");
    }
    margin_(j) = activation * (hi_(j) - lo_(j));
  }
}

double JointLimitCost::value(const CVecRef& q, const CVecRef&) {
  double v = 0.0;
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    v += SmoothActivationPenalty::value(q(j) - lo_(j), margin_(j)) +
         SmoothActivationPenalty::value(hi_(j) - q(j), margin_(j));
  }
  return v;
}

double JointLimitCost::gradient(const CVecRef& q, const CVecRef&, VecRef dq, VecRef dqdot) {
  double v = 0.0;
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    const double a = q(j) - lo_(j), b = hi_(j) - q(j), m = margin_(j);
    v += SmoothActivationPenalty::value(a, m) + SmoothActivationPenalty::value(b, m);
    dq(j) = SmoothActivationPenalty::derivative(a, m) - SmoothActivationPenalty::derivative(b, m);
  }
  dqdot.setZero();
  return v;
}

void JointLimitCost::hessianTimes(const CVecRef& q, const CVecRef&, const CVecRef& v, VecRef out) {
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    const double m = margin_(j);
    out(j) = (SmoothActivationPenalty::second(q(j) - lo_(j), m) +
              SmoothActivationPenalty::second(hi_(j) - q(j), m)) *
             v(j);
  }
}

std::unique_ptr<CostTerm> JointLimitCost::clone() const {
  return std::make_unique<JointLimitCost>(*this);
}

// ---------------------------------------------------------------------------------------------
ComfortCost::ComfortCost(const Eigen::VectorXd& comfort_pose, const Eigen::VectorXd& joint_weights,
                         double weight)
    : CostTerm(std::string(kComfortCost), static_cast<int>(comfort_pose.size()), weight),
      q_cmf_(comfort_pose),
      w_(joint_weights) {
  if (w_.size() != q_cmf_.size()) {
    throw std::invalid_argument("comfort: " + std::to_string(w_.size()) + " joint weights for " +
                                std::to_string(q_cmf_.size()) + " joints");
  }
  if (!q_cmf_.allFinite() || !w_.allFinite() || (w_.array() < 0.0).any()) {
    throw std::invalid_argument("comfort: pose and joint weights must be finite, weights >= 0");
  }
}

double ComfortCost::value(const CVecRef& q, const CVecRef&) {
  return (w_.array() * (q - q_cmf_).array().square()).sum();
}

double ComfortCost::gradient(const CVecRef& q, const CVecRef&, VecRef dq, VecRef dqdot) {
  dq.array() = 2.0 * w_.array() * (q - q_cmf_).array();
  dqdot.setZero();
  return (w_.array() * (q - q_cmf_).array().square()).sum();
}

void ComfortCost::hessianTimes(const CVecRef&, const CVecRef&, const CVecRef& v, VecRef out) {
  out.array() = 2.0 * w_.array() * v.array();
}

std::unique_ptr<CostTerm> ComfortCost::clone() const { return std::make_unique<ComfortCost>(*this); }

// ---------------------------------------------------------------------------------------------
VelocityCost::VelocityCost(const Eigen::VectorXd& joint_weights, double weight)
    : CostTerm(std::string(kVelocityCost), static_cast<int>(joint_weights.size()), weight),
      w_(joint_weights) {
  if (!w_.allFinite() || (w_.array() < 0.0).any()) {
    throw std::invalid_argument("velocity: joint weights must be finite and >= 0");
  }
}

double VelocityCost::value(const CVecRef&, const CVecRef& qdot) {
  return (w_.array() * qdot.array().square()).sum();
}

double VelocityCost::gradient(const CVecRef&, const CVecRef& qdot, VecRef dq, VecRef dqdot) {
  dq.setZero();
  dqdot.array() = 2.0 * w_.array() * qdot.array();
  return (w_.array() * qdot.array().square()).sum();
}

void VelocityCost::hessianTimes(const CVecRef&, const CVecRef&, const CVecRef&, VecRef out) {
  out.setZero();
}

std::unique_ptr<CostTerm> VelocityCost::clone() const {
  return std::make_unique<VelocityCost>(*this);
}

// ---------------------------------------------------------------------------------------------
CollisionCost::CollisionCost(std::string name, std::unique_ptr<DistanceSet> distances,
                             double activation_distance, double weight)
    : CostTerm(std::move(name), distances ? distances->nq() : 1, weight),
      set_(std::move(distances)),
      d_act_(activation_distance),
      last_min_(std::numeric_limits<double>::infinity()) {
  if (!set_) throw std::invalid_argument("collision cost '" + this->name() + "': no distance set");
  if (!(d_act_ > 0.0) || !std::isfinite(d_act_)) {
    throw std::invalid_argument("collision cost '" + this->name() +
                                "': activation distance must be finite and > 0");
  }
  d_.resize(set_->capacity());
  last_q_.setConstant(set_->nq(), std::numeric_limits<double>::quiet_NaN());  // never equal to a q
  // An odd leading dimension: with 256 rows (the obstacle capacity) every column would start 2 KiB
  // after the previous one and a gradient row would fall into two L1 sets (conflict misses).
  const int c = set_->capacity();
  grad_.resize(c % 2 == 0 ? c + 1 : c, set_->nq());
}

CollisionCost::CollisionCost(const CollisionCost& other)
    : CostTerm(other),
      set_(other.set_->clone()),
      d_act_(other.d_act_),
      last_min_(other.last_min_),
      last_q_(other.last_q_),
      d_(other.d_),
      grad_(other.grad_) {}

void CollisionCost::remember(const CVecRef& q) noexcept {
  if (last_q_.size() == q.size()) last_q_ = q;  // sized at the first call: no allocation after
}

void CollisionCost::hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out) {
  constexpr double kInactiveMargin = 1e-3;  // [m]; the difference moves q by 1e-6 (normalised)
  if (last_q_.size() == q.size() && last_min_ >= d_act_ + kInactiveMargin && last_q_ == q) {
    out.setZero();
    return;
  }
  CostTerm::hessianTimes(q, qdot, v, out);
}

double CollisionCost::value(const CVecRef& q, const CVecRef&) {
  const int n = set_->evaluate(q, d_act_, d_, grad_.topRows(set_->capacity()));
  double v = 0.0;
  last_min_ = std::numeric_limits<double>::infinity();
  remember(q);
  for (int k = 0; k < n; ++k) {
    v += ActivationPenalty::value(d_(k), d_act_);
    last_min_ = std::min(last_min_, d_(k));
  }
  return v;
}

double CollisionCost::gradient(const CVecRef& q, const CVecRef&, VecRef dq, VecRef dqdot) {
  const int n = set_->evaluate(q, d_act_, d_, grad_.topRows(set_->capacity()));
  double v = 0.0;
  dq.setZero();
  last_min_ = std::numeric_limits<double>::infinity();
  remember(q);
  for (int k = 0; k < n; ++k) {
    last_min_ = std::min(last_min_, d_(k));
    if (d_(k) >= d_act_) continue;
    v += ActivationPenalty::value(d_(k), d_act_);
    dq.noalias() += ActivationPenalty::derivative(d_(k), d_act_) * grad_.row(k).transpose();
  }
  dqdot.setZero();
  return v;
}

std::unique_ptr<CostTerm> CollisionCost::clone() const {
  return std::make_unique<CollisionCost>(*this);
}

// ---------------------------------------------------------------------------------------------
CostSet::CostSet(int nq) : nq_(nq), zero_qdot_(Eigen::VectorXd::Zero(nq)), tq_(nq), tqd_(nq), tmp_(nq) {
  if (nq <= 0) throw std::invalid_argument("CostSet: nq must be positive");
}

CostSet::CostSet(const CostSet& other)
    : nq_(other.nq_), zero_qdot_(other.zero_qdot_), tq_(other.tq_), tqd_(other.tqd_), tmp_(other.tmp_) {
  terms_.reserve(other.terms_.size());
  for (const auto& t : other.terms_) terms_.push_back(t->clone());
}

int CostSet::add(std::unique_ptr<CostTerm> term) {
  if (!term) throw std::invalid_argument("CostSet::add: null term");
  if (term->nq() != nq_) {
    throw std::invalid_argument("CostSet::add: term '" + term->name() + "' has nq " +
                                std::to_string(term->nq()) + ", the set " + std::to_string(nq_));
  }
  if (find(term->name()) >= 0) {
    throw std::invalid_argument("CostSet::add: duplicate term '" + term->name() + "'");
  }
  terms_.push_back(std::move(term));
  return size() - 1;
}

int CostSet::find(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    if (terms_[i]->name() == name) return static_cast<int>(i);
  }
  return -1;
}

bool CostSet::usesVelocity() const noexcept {
  return std::any_of(terms_.begin(), terms_.end(), [](const auto& t) { return t->usesVelocity(); });
}

bool CostSet::selected(Terms which, const CostTerm& t) noexcept {
  return which == Terms::All || (which == Terms::Velocity) == t.usesVelocity();
}

double CostSet::valueOf(Terms which, const CVecRef& q, const CVecRef& qdot, VecRef terms) {
  double total = 0.0;
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    if (!selected(which, *terms_[i])) continue;
    const double v = terms_[i]->weight() * terms_[i]->value(q, qdot);
    terms(static_cast<Eigen::Index>(i)) = v;
    total += v;
  }
  return total;
}

double CostSet::gradientOf(Terms which, const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef* dqdot,
                           VecRef* terms) {
  double total = 0.0;
  dq.setZero();
  if (dqdot) dqdot->setZero();
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    if (!selected(which, *terms_[i])) continue;
    const double c = terms_[i]->weight();
    const double v = c * terms_[i]->gradient(q, qdot, tq_, tqd_);
    dq.noalias() += c * tq_;
    if (dqdot) dqdot->noalias() += c * tqd_;
    if (terms) (*terms)(static_cast<Eigen::Index>(i)) = v;
    total += v;
  }
  return total;
}

double CostSet::value(const CVecRef& q, const CVecRef& qdot, VecRef terms) { return valueOf(Terms::All, q, qdot, terms); }

double CostSet::gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot, VecRef terms) {
  return gradientOf(Terms::All, q, qdot, dq, &dqdot, &terms);
}

double CostSet::positionGradient(const CVecRef& q, VecRef dq) {
  return gradientOf(Terms::Position, q, zero_qdot_, dq, nullptr, nullptr);
}

double CostSet::positionGradient(const CVecRef& q, VecRef dq, VecRef terms) {
  return gradientOf(Terms::Position, q, zero_qdot_, dq, nullptr, &terms);
}

double CostSet::velocityValue(const CVecRef& q, const CVecRef& qdot, VecRef terms) {
  return valueOf(Terms::Velocity, q, qdot, terms);
}

double CostSet::velocityGradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot, VecRef terms) {
  return gradientOf(Terms::Velocity, q, qdot, dq, &dqdot, &terms);
}

void CostSet::positionHessianTimes(const CVecRef& q, const CVecRef& v, VecRef out) {
  out.setZero();
  for (const auto& t : terms_) {
    if (t->usesVelocity()) continue;
    t->hessianTimes(q, zero_qdot_, v, tmp_);
    out.noalias() += t->weight() * tmp_;
  }
}

// ---------------------------------------------------------------------------------------------
void describe(model::Binder& b, CostConfig& c) {
  b.number("joint_limits", c.joint_limits).atLeast(0).describe("c_jl: weight of the joint-limit cost.");
  b.number("joint_limit_activation", c.joint_limit_activation)
      .range(1e-6, 0.5)
      .describe("Fraction of each joint's range near a limit where the cost is active.");
  b.number("comfort", c.comfort).atLeast(0).describe("c_cmf: weight of the comfort-pose cost.");
  b.numbers("comfort_pose", c.comfort_pose)
      .inUnit("rad")
      .describe("q_cmf per joint; empty: the robot's comfort pose (robot.yaml).");
  b.numbers("comfort_joint_weights", c.comfort_joint_weights).atLeast(0).describe("Per joint; empty: all 1.");
  b.number("velocity", c.velocity).atLeast(0).inUnit("s²/rad²").describe("c_vel: weight of the joint-velocity cost.");
  b.numbers("velocity_joint_weights", c.velocity_joint_weights).atLeast(0).describe("Per joint; empty: all 1.");
  b.number("self_collision", c.self_collision).atLeast(0).describe("c_coll,self: weight of self-collision avoidance.");
  b.number("self_activation_distance", c.self_activation_distance)
      .range(1e-6, 10)
      .inUnit("m")
      .describe("Distance below which self-collision pairs cost.");
  b.number("obstacle_collision", c.obstacle_collision).atLeast(0).describe("c_coll,obs: weight of obstacle avoidance.");
  b.number("obstacle_activation_distance", c.obstacle_activation_distance)
      .range(1e-6, 10)
      .inUnit("m")
      .describe("Distance below which obstacles cost.");
}

CostConfig parseCostConfig(const YAML::Node& node, const std::string& source) {
  CostConfig c;
  model::readInto(node, source, c, describe);
  return c;
}

void addBasicCosts(CostSet& set, const CostConfig& cfg, const Eigen::VectorXd& lower,
                   const Eigen::VectorXd& upper, const Eigen::VectorXd& default_comfort) {
  const int n = set.nq();
  auto vec = [n](const std::vector<double>& v, const char* what) {
    if (v.empty()) return Eigen::VectorXd(Eigen::VectorXd::Ones(n));
    if (static_cast<int>(v.size()) != n) {
      throw std::invalid_argument(std::string("costs: ") + what + " has " + std::to_string(v.size()) +
                                  " entries, the robot " + std::to_string(n) + " joints");
    }
    return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data(), n));
  };
  if (cfg.joint_limits > 0.0) {
    set.add(std::make_unique<JointLimitCost>(lower, upper, cfg.joint_limit_activation, cfg.joint_limits));
  }
  if (cfg.comfort > 0.0) {
    Eigen::VectorXd pose = cfg.comfort_pose.empty() ? default_comfort : vec(cfg.comfort_pose, "comfort_pose");
    if (pose.size() != n) throw std::invalid_argument("costs: default comfort pose has the wrong size");
    set.add(std::make_unique<ComfortCost>(pose, vec(cfg.comfort_joint_weights, "comfort_joint_weights"),
                                          cfg.comfort));
  }
  if (cfg.velocity > 0.0) {
    set.add(std::make_unique<VelocityCost>(vec(cfg.velocity_joint_weights, "velocity_joint_weights"),
                                           cfg.velocity));
  }
}

}  // namespace overstep::control
