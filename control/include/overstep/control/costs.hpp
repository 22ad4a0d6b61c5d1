#pragma once
// Cost terms of the redundancy resolution (paper eq. 6 and eq. 28), as separate, weighted,
// configurable pieces, and the CostSet that sums them.
//
//   L(q, q̇) = Σ_i c_i · L_i(q, q̇)
//
// Every term reports its *unweighted* value L_i and its partial derivatives (∂L_i/∂q)ᵀ at fixed q̇
// and (∂L_i/∂q̇)ᵀ at fixed q. The chain rule through the control law q̇ = f(q, u, p) is the
// caller's (control law / predictive model): dL/dq = ∂L/∂q + (∂f/∂q)ᵀ ∂L/∂q̇,
// dL/du = (∂f/∂u)ᵀ ∂L/∂q̇ (paper eqs. 35, 36 for the velocity term).
//
// Terms that do not read q̇ ("position terms": joint limits, comfort pose, collisions) make up the
// gradient of the *local control* u = −∂L_pos/∂qᵀ (eq. 4). Terms that read q̇ (joint velocity,
// angular momentum) act through the optimisation only; in the local law the joint-velocity cost is
// minimised by the pseudoinverse itself (J# ẇ is the least-norm joint velocity).
//
// Threading: a CostTerm / CostSet owns its preallocated workspace (like a Pinocchio Data), so one
// instance serves one thread; clone() makes another. After construction no call allocates.
#include <Eigen/Core>

#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace YAML {
class Node;
}
namespace overstep::model {
class Binder;
}

namespace overstep::model {
struct Data;
}

namespace overstep::control {

using VecRef = Eigen::Ref<Eigen::VectorXd>;
using CVecRef = Eigen::Ref<const Eigen::VectorXd>;
using MatRef = Eigen::Ref<Eigen::MatrixXd>;
using CMatRef = Eigen::Ref<const Eigen::MatrixXd>;

/// One weighted cost term c_i · L_i(q, q̇).
class CostTerm {
 public:
  CostTerm(std::string name, int nq, double weight);
  virtual ~CostTerm() = default;
  CostTerm(const CostTerm&) = default;
  CostTerm& operator=(const CostTerm&) = delete;

  const std::string& name() const noexcept { return name_; }
  int nq() const noexcept { return nq_; }
  double weight() const noexcept { return weight_; }
  /// Throws std::invalid_argument unless w is finite and ≥ 0.
  void setWeight(double w);

  /// True when the term reads q̇ (then it is left out of the local-control gradient).
  virtual bool usesVelocity() const noexcept { return false; }
  /// True when hessianTimes() is analytic rather than a central difference of gradient().
  virtual bool analyticHessian() const noexcept { return false; }

  /// Unweighted value L_i(q, q̇).
  virtual double value(const CVecRef& q, const CVecRef& qdot) = 0;
  /// Unweighted value; writes (not adds) dq = (∂L_i/∂q)ᵀ (at fixed q̇) and dqdot = (∂L_i/∂q̇)ᵀ.
  virtual double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) = 0;
  /// out = (∂²L_i/∂q²) · v at fixed q̇ (unweighted). The default is a central difference of the
  /// analytic gradient along v (step 1e-6 rad per unit of ‖v‖, error O(h²)); terms with an easy
  /// analytic Hessian override it.
  virtual void hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out);

  virtual std::unique_ptr<CostTerm> clone() const = 0;

 private:
  std::string name_;
  int nq_;
  double weight_;
  // workspace of the default hessianTimes
  Eigen::VectorXd hq_, hg1_, hg2_, hgv_;
};

// ---------------------------------------------------------------------------------------------
// The smooth one-sided penalty used by joint limits and collisions.
/// φ(x; a) = ((a − x)/a)² for x < a, 0 otherwise: C¹ at x = a (value and slope 0), φ(0) = 1, and it
/// keeps growing quadratically for x < 0 (penetration / limit violation). a > 0. The collision
/// costs use it (their gradients also drive the RCA offsets). Its curvature switches on at x = a:
/// a pair entering its activation distance steps the nullspace input's rate there.
struct ActivationPenalty {
  static double value(double x, double a) { return x < a ? ((a - x) / a) * ((a - x) / a) : 0.0; }
  static double derivative(double x, double a) { return x < a ? -2.0 * (a - x) / (a * a) : 0.0; }
  static double second(double x, double a) { return x < a ? 2.0 / (a * a) : 0.0; }
};

/// ψ(x; a) = ((a − x)/a)³ for x < a, 0 otherwise: C² at x = a (value, slope and curvature 0),
/// ψ(0) = 1, growing cubically for x < 0. a > 0. The joint-limit cost uses it: its gradient is the
/// local control's nullspace input, and with ActivationPenalty's curvature switching on at the
/// zone's edge (2/a² in one cycle) a joint entering its zone stepped its acceleration there (a
/// shoulder roll: q̈ −5 → −190 rad/s² in one 1 kHz cycle, a one-cycle q̇ step of 0.1–0.26 rad/s
/// the executed multi-body ZMP followed). With ψ the input's rate grows from 0 at the edge.
struct SmoothActivationPenalty {
  static double value(double x, double a) {
    if (!(x < a)) return 0.0;
    const double s = (a - x) / a;
    return s * s * s;
  }
  static double derivative(double x, double a) {
    if (!(x < a)) return 0.0;
    const double s = (a - x) / a;
    return -3.0 * s * s / a;
  }
  static double second(double x, double a) { return x < a ? 6.0 * (a - x) / (a * a * a) : 0.0; }
};

/// Joint limits: Σ_j ψ(q_j − lo_j; a_j) + ψ(hi_j − q_j; a_j) (SmoothActivationPenalty), i.e. zero
/// while every joint keeps a margin a_j = activation · (hi_j − lo_j) to both limits, cubic beyond
/// (C² at the zone's edge). Analytic Hessian.
class JointLimitCost final : public CostTerm {
 public:
  /// lower/upper in rad (or m), activation in (0, 0.5]: fraction of each joint's range.
  JointLimitCost(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, double activation,
                 double weight);
  bool analyticHessian() const noexcept override { return true; }
  /// a_j: the width of each joint's zone at both limits (activation · range).
  const Eigen::VectorXd& margins() const noexcept { return margin_; }
  double value(const CVecRef& q, const CVecRef& qdot) override;
  double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) override;
  void hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out) override;
  std::unique_ptr<CostTerm> clone() const override;

 private:
  Eigen::VectorXd lo_, hi_, margin_;
};

/// Comfort pose (eq. 34): Σ_j w_j (q_j − q_cmf,j)², gradient 2 W (q − q_cmf). Analytic Hessian.
class ComfortCost final : public CostTerm {
 public:
  ComfortCost(const Eigen::VectorXd& comfort_pose, const Eigen::VectorXd& joint_weights,
              double weight);
  bool analyticHessian() const noexcept override { return true; }
  const Eigen::VectorXd& comfortPose() const noexcept { return q_cmf_; }
  double value(const CVecRef& q, const CVecRef& qdot) override;
  double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) override;
  void hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out) override;
  std::unique_ptr<CostTerm> clone() const override;

 private:
  Eigen::VectorXd q_cmf_, w_;
};

/// Joint velocity (eqs. 35, 36): Σ_j w_j q̇_j², ∂/∂q̇ = 2 W q̇, ∂/∂q = 0 at fixed q̇.
class VelocityCost final : public CostTerm {
 public:
  VelocityCost(const Eigen::VectorXd& joint_weights, double weight);
  bool usesVelocity() const noexcept override { return true; }
  bool analyticHessian() const noexcept override { return true; }
  double value(const CVecRef& q, const CVecRef& qdot) override;
  double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) override;
  void hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out) override;
  std::unique_ptr<CostTerm> clone() const override;

 private:
  Eigen::VectorXd w_;
};

/// A set of signed distances d_k(q) with their gradients (∂d_k/∂q), e.g. the self-collision pairs
/// of a robot or the robot's links against the obstacles of a world. Implementations wrap the
/// model's collision code (see collision_costs.hpp); they own their workspace (one per thread).
class DistanceSet {
 public:
  virtual ~DistanceSet() = default;
  virtual int nq() const noexcept = 0;
  /// Upper bound of the pairs evaluate() may report (fixed after setup).
  virtual int capacity() const noexcept = 0;
  /// Evaluates the pairs at q. Pairs farther than `cutoff` may be skipped (their cost is zero).
  /// Writes d(k) and grad.row(k) = ∂d_k/∂q for k < returned count ≤ capacity(); grad.row(k) may be
  /// left unwritten for a reported pair with d(k) ≥ cutoff (its gradient is never needed).
  /// No allocation.
  virtual int evaluate(const CVecRef& q, double cutoff, VecRef d, MatRef grad) = 0;
  virtual std::unique_ptr<DistanceSet> clone() const = 0;
  /// Offers kinematics of the same model computed elsewhere (e.g. the control law's, at q_M): an
  /// evaluate() at exactly kinematics->q may reuse its link poses and joint axes instead of running
  /// forwardKinematics itself. nullptr withdraws the offer. The caller keeps `kinematics` alive and
  /// unchanged while offered; clone() does not copy the offer. Default: ignored.
  virtual void shareKinematics(const model::Data* kinematics) noexcept { (void)kinematics; }
};

/// Collision cost: Σ_k φ(d_k; d_act) over a DistanceSet with activation distance d_act (m): zero for
/// pairs at least d_act apart, 1 at contact, quadratic growth into penetration. Hessian: central
/// difference of the analytic gradient (the distance's second derivative is not available).
class CollisionCost final : public CostTerm {
 public:
  CollisionCost(std::string name, std::unique_ptr<DistanceSet> distances, double activation_distance,
                double weight);
  CollisionCost(const CollisionCost& other);
  double activationDistance() const noexcept { return d_act_; }
  /// Smallest distance found by the last value()/gradient() call (+inf when none was reported).
  double lastMinDistance() const noexcept { return last_min_; }
  /// DistanceSet::shareKinematics of the distance set.
  void shareKinematics(const model::Data* kinematics) noexcept { set_->shareKinematics(kinematics); }
  DistanceSet& distances() noexcept { return *set_; }
  double value(const CVecRef& q, const CVecRef& qdot) override;
  double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot) override;
  /// The central difference of gradient(), except where the last value()/gradient() was at this
  /// very q and every distance lay beyond the activation distance by a millimetre: there the
  /// gradient is zero in a neighbourhood far wider than the difference's step, so H v = 0 exactly
  /// (most nodes of a step: the predictive model's adjoint saves two distance evaluations there).
  void hessianTimes(const CVecRef& q, const CVecRef& qdot, const CVecRef& v, VecRef out) override;
  std::unique_ptr<CostTerm> clone() const override;

 private:
  void remember(const CVecRef& q) noexcept;
  std::unique_ptr<DistanceSet> set_;
  double d_act_;
  double last_min_;
  Eigen::VectorXd last_q_;  ///< q of the last value()/gradient() (size 0: none yet)
  Eigen::VectorXd d_;
  Eigen::MatrixXd grad_;
};

// ---------------------------------------------------------------------------------------------
/// Weighted sum of cost terms with per-term values (the dashboard and Table 1 need them).
class CostSet {
 public:
  explicit CostSet(int nq);
  CostSet(const CostSet& other);  ///< deep copy (clones every term), for another thread
  CostSet& operator=(const CostSet&) = delete;
  CostSet(CostSet&&) = default;

  int nq() const noexcept { return nq_; }
  /// Adds a term (configuration time). Throws std::invalid_argument on nq mismatch, a null term or
  /// a duplicate name. Returns the term's index.
  int add(std::unique_ptr<CostTerm> term);
  int size() const noexcept { return static_cast<int>(terms_.size()); }
  CostTerm& term(int i) { return *terms_.at(static_cast<std::size_t>(i)); }
  const CostTerm& term(int i) const { return *terms_.at(static_cast<std::size_t>(i)); }
  /// Index of the term with that name, -1 if none.
  int find(std::string_view name) const noexcept;
  bool usesVelocity() const noexcept;

  /// Total Σ c_i L_i; weighted per-term values c_i L_i into terms (size() entries).
  double value(const CVecRef& q, const CVecRef& qdot, VecRef terms);
  /// Total value and weighted partials dq = (∂L/∂q)ᵀ, dqdot = (∂L/∂q̇)ᵀ; per-term values as above.
  double gradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot, VecRef terms);
  /// Value and gradient (∂L_pos/∂q)ᵀ of the position terms only (usesVelocity() == false):
  /// the local-control gradient.
  double positionGradient(const CVecRef& q, VecRef dq);
  /// The same, with the position terms' weighted values into their entries of `terms` (the
  /// velocity terms' entries are left as they are). With velocityValue / velocityGradient at the
  /// same q it gives what value / gradient give, evaluating each position term once where the
  /// caller needs both the local-control gradient and the cost (the predictive model).
  double positionGradient(const CVecRef& q, VecRef dq, VecRef terms);
  /// Σ c_i L_i of the velocity terms only (usesVelocity() == true), their entries of `terms`.
  double velocityValue(const CVecRef& q, const CVecRef& qdot, VecRef terms);
  /// Value and weighted partials of the velocity terms only: dq = Σ c_i (∂L_i/∂q)ᵀ at fixed q̇,
  /// dqdot = Σ c_i (∂L_i/∂q̇)ᵀ; their entries of `terms`.
  double velocityGradient(const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef dqdot, VecRef terms);
  /// out = (∂²L_pos/∂q²) · v of the position terms (analytic where the term has it).
  void positionHessianTimes(const CVecRef& q, const CVecRef& v, VecRef out);

 private:
  enum class Terms { All, Position, Velocity };
  static bool selected(Terms which, const CostTerm& t) noexcept;
  double valueOf(Terms which, const CVecRef& q, const CVecRef& qdot, VecRef terms);
  /// dqdot, terms: null to leave out.
  double gradientOf(Terms which, const CVecRef& q, const CVecRef& qdot, VecRef dq, VecRef* dqdot, VecRef* terms);
  int nq_;
  std::vector<std::unique_ptr<CostTerm>> terms_;
  Eigen::VectorXd zero_qdot_, tq_, tqd_, tmp_;
};

// ---------------------------------------------------------------------------------------------
/// The tunables of the cost terms (paper eqs. 6, 28), with their defaults. YAML keys are the member
/// names; every key is optional. Weights are the c_i of eq. 6; a weight of 0 drops the term.
struct CostConfig {
  double joint_limits = 1.0;        ///< c_jl
  double joint_limit_activation = 0.1;  ///< fraction of each joint's range, in (0, 0.5]
  double comfort = 1.0;             ///< c_cmf
  std::vector<double> comfort_pose;     ///< q_cmf [rad]; empty: the robot's comfort pose
  std::vector<double> comfort_joint_weights;  ///< per joint; empty: all 1
  double velocity = 0.1;            ///< c_vel [s²/rad²]
  std::vector<double> velocity_joint_weights;  ///< per joint; empty: all 1
  double self_collision = 1.0;      ///< c_coll,self
  double self_activation_distance = 0.05;  ///< [m]
  double obstacle_collision = 1.0;  ///< c_coll,obs
  double obstacle_activation_distance = 0.10;  ///< [m]
};

/// The keys of the `costs` section bound to c's fields (binder.hpp); the member initialisers are
/// the declared defaults.
void describe(model::Binder& b, CostConfig& c);

/// Reads a CostConfig from a YAML mapping. Throws std::runtime_error naming `source` (file),
/// line, column and key on a wrong type, an out-of-range value or an unknown key (with the nearest
/// valid key suggested).
CostConfig parseCostConfig(const YAML::Node& node, const std::string& source);

/// Builds the terms of a CostConfig that need no collision model: joint limits (lower/upper),
/// comfort (comfort_pose from the config, or `default_comfort` when the config has none) and
/// velocity. Terms with weight 0 are left out. Throws std::invalid_argument on size mismatches.
void addBasicCosts(CostSet& set, const CostConfig& cfg, const Eigen::VectorXd& lower,
                   const Eigen::VectorXd& upper, const Eigen::VectorXd& default_comfort);

/// Standard term names, as the CostSet reports them.
inline constexpr std::string_view kJointLimitsCost = "joint_limits";
inline constexpr std::string_view kComfortCost = "comfort";
inline constexpr std::string_view kVelocityCost = "velocity";
inline constexpr std::string_view kSelfCollisionCost = "self_collision";
inline constexpr std::string_view kObstacleCollisionCost = "obstacle_collision";

}  // namespace overstep::control
