#pragma once
// The feedback control of paper §4.1.2 / §4.2 (eqs. 23–26, 29), run every control cycle on the
// robot model state q_M (floating base included), built on the shared ControlLaw (control_law.hpp;
// the predictive planner integrates the same object type — one implementation, two callers).
//
// Per cycle, for the reference w_id(t), ẇ_id(t) of the walking pattern:
//  1. Kinematics at q_M: J_w, J_w#, N, w(q_M)                                   (ControlLaw::update)
//  2. Cost gradients of the position terms of L_y (joint limits, comfort, self / obstacle
//     collision): g_pos = Σ c_i (∂L_i/∂q)ᵀ, and g_RCA = the same sum over the RCA terms.
//  3. Reactive collision avoidance (eqs. 24, 25) on the swing foot's position rows S (= S*, our
//     task rows are absolute): ẋ_RCA = k_RCA [(S J_w)#]ᵀ g_RCA = k_RCA (S J_w J_wᵀ Sᵀ)⁻¹ S J_w g_RCA,
//     integrated into an offset x_RCA that relaxes back to 0 (rate `rca_decay`, fast after
//     touch-down); S ẇ = S ẇ_id − ẋ, S w_d = S w_id − x_RCA.
//  4. Task drift compensation: ẇ_cmd = ẇ_d + K_w (w_d − w(q_M))                 (ControlLaw)
//  5. Nullspace input, in ControlLaw's sign convention q̇ = J# ẇ_cmd + α N u (eq. 23 with
//     u_paper = −u):
//       u = −g_pos                                   (local control, eq. 26), or
//       u = −g_pos + u_opt(t)                        (with the optimised step's input: the planner
//                                                     optimises a correction of local control, so
//                                                     u stays continuous where u_opt fades in/out)
//     plus, in both, K_u (q_R − q_M)                 (drift compensation, eq. 29;
//                                                     paper: u_paper = u_opt + K_u (q_M − q_R))
//     plus the arms' angular-momentum input u_ang, a gradient flow kept from cycle to cycle:
//     u_ang −= β (∂L_ang/∂q̇)ᵀ at q̇₀ = J# ẇ_cmd + α N (u + u_ang), β = c_ang capped by the exact
//     line-search step along N ∂L_ang/∂q̇ (L_ang never increases within a cycle), u += u_ang —
//     only under local control: an optimised u_opt already minimised c_ang L_ang over the step
//     (planning/humanoid_optimizer.hpp), so with has_u_opt no compensation step is made and the
//     persistent u_ang left from local control fades out (angular_momentum_fade) instead of
//     vanishing in one cycle.
//  6. q̇ = J# ẇ_cmd + α N u;  q_M ← q_M + q̇ dt (explicit Euler); targets q_d = q_M, q̇_d = q̇ of
//     the actuated joints.
// step() allocates nothing and never throws (tested); it reports per-term costs, distances,
// tracking error, joint-limit margin and RCA activity in diagnostics().
#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "overstep/control/angular_momentum_cost.hpp"
#include "overstep/control/control_law.hpp"
#include "overstep/control/costs.hpp"
#include "overstep/control/hardware.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"

namespace YAML {
class Node;
}
namespace overstep::model {
class Binder;
}

namespace overstep::control {

class ObstacleDistances;

/// Tunables of the feedback controller (YAML keys = member names, all optional). The member
/// initialisers are the one declared default of each key (describe() documents them); a robot's
/// control.yaml gives that robot's values.
struct FeedbackConfig {
  double alpha = 1.0;              ///< nullspace gain α
  double task_drift_gain = 50.0;   ///< K_w [1/s]
  double input_drift_gain = 0.0;   ///< K_u [1/s] of eq. 29 (0: no model/robot drift compensation)
  double angular_momentum = 0.0;   ///< c_ang (0: term off)
  std::vector<double> angular_momentum_axes{0.1, 0.1, 1.0};  ///< w_x, w_y, w_z of L_ang
  double angular_momentum_leak = 1.0;  ///< [1/s] decay of the persistent angular-momentum input
  double angular_momentum_fade = 0.1;  ///< [s] its fade-out under an optimised input (u_opt)
  /// Joints that compensate angular momentum (paper §4.2.4: the arms). Empty: every actuated joint.
  std::vector<std::string> angular_momentum_joints;
  double rca_gain = 0.0;           ///< k_RCA [m²/s per unit gradient]; 0: RCA off
  double rca_decay = 2.0;          ///< [1/s] relaxation of x_RCA during swing
  double rca_landing_decay = 40.0; ///< [1/s] relaxation outside single support
  double rca_max_offset = 0.10;    ///< [m] bound of |x_RCA|
  double rca_max_speed = 1.0;      ///< [m/s] bound of |ẋ_RCA|
  /// [s] time constant of a first-order filter on ẋ_RCA (0: unfiltered). The RCA velocity follows
  /// the collision gradients, which change abruptly (a pair entering its activation distance, the
  /// support contact switching at touch-down): unfiltered, the swing foot's velocity reference
  /// steps within one cycle, its acceleration is an impulse and the executed multi-body ZMP spikes
  /// by decimetres. Filtered, x_RCA is smooth to velocity level and the foot's acceleration bounded.
  double rca_velocity_time_constant = 0.0;
  /// Swing phase after which the applied x_RCA fades out smoothly (to 0 at touch-down), so that
  /// the foot lands on its planned foothold and never slides on the ground.
  double rca_fade_start = 0.8;
  std::vector<std::string> rca_terms{"joint_limits", "self_collision", "obstacle_collision"};
  double damping_threshold = 1e-4; ///< pseudoinverse damping (model::DampingOptions)
  double damping_lambda_max = 0.05;
  /// [s] time constant of the obstacle-collision gradient in the local control's nullspace input
  /// (first-order, from its value at the first step after reset; 0: unfiltered). The obstacle
  /// cost jumps where the collision world changes (a new perception snapshot at a step boundary,
  /// a pair entering the support contact or the pair capacity): unfiltered, the nullspace velocity
  /// α N u steps in one cycle and the joints' acceleration spikes the multi-body ZMP.
  double obstacle_gradient_time_constant = 0.0;
};

/// The keys of the `feedback` section (type, range, unit, doc), bound to c's fields (binder.hpp).
void describe(model::Binder& b, FeedbackConfig& c);

/// Reads a FeedbackConfig from a YAML mapping; errors name `source`, line, column and key
/// (unknown keys suggest the nearest valid one). Throws model::ConfigError (a std::runtime_error).
FeedbackConfig parseFeedbackConfig(const YAML::Node& node, const std::string& source);

/// The reference of one cycle. Preallocate with FeedbackController::makeReference().
struct ControlReference {
  model::TaskValue w;           ///< w_id(t)
  Eigen::VectorXd wdot;         ///< ẇ_id(t), m rows
  int swing_task = -1;          ///< task index of the swing foot (a frame task), -1: none
  double swing_phase = 0.0;     ///< 0..1 through single support (RCA active for 0 < phase < 1)
  bool has_u_opt = false;       ///< feed-forward input given
  Eigen::VectorXd u_opt;        ///< nq, ControlLaw sign convention (q̇ = J# ẇ + α N u)
  /// The pattern's CoP reference (world xy) and which feet it plans in contact; used by the
  /// walking stabilisation (stabilizer.hpp), ignored by the controller.
  bool has_cop = false;
  Eigen::Vector2d cop = Eigen::Vector2d::Zero();
  std::array<bool, 2> contact{true, true};  ///< [kLeftFoot], [kRightFoot]
  /// Per foot ([kLeftFoot], [kRightFoot]): the height of the surface it stands on, or — while it
  /// swings — lands on (NaN: not known). The obstacle cost leaves out only a foot's contact with
  /// what lies at that height underneath it (control::ObstacleDistances::setSupportHeights): an
  /// edge, a bar or a lower tread under a swinging sole is an obstacle like any riser.
  std::array<double, 2> support_z{NAN, NAN};
};

/// What one cycle did. Preallocated; terms are weighted values c_i L_i.
struct ControlDiagnostics {
  double L_y = 0.0;                   ///< Σ c_i L_i at (q_M, q̇)
  Eigen::VectorXd terms;              ///< per term, names in FeedbackController::termNames()
  double min_self_distance = INFINITY;      ///< m, +inf when no pair within the activation distance
  double min_obstacle_distance = INFINITY;  ///< m
  double task_error_position = 0.0;   ///< max |e| over position rows (m) at the cycle's start
  double task_error_orientation = 0.0;///< max |e| over orientation rows (rad)
  double task_error_joint = 0.0;      ///< max |e| over joint rows (rad)
  double joint_margin = INFINITY;     ///< min distance of an actuated joint to its limit (rad)
  int joint_margin_index = -1;        ///< model joint index of that joint
  double max_velocity_ratio = 0.0;    ///< max |q̇_j| / q̇_max,j over actuated joints
  int max_velocity_index = -1;        ///< model joint index of that joint
  Eigen::Vector3d x_rca = Eigen::Vector3d::Zero();     ///< RCA offset of the swing foot
  Eigen::Vector3d xdot_rca = Eigen::Vector3d::Zero();  ///< RCA velocity
  double angular_momentum_norm = 0.0; ///< |h| kg m²/s at the commanded q̇
  model::PseudoinverseInfo pinv;
  /// The reference's support contact this cycle, per foot ([kLeftFoot], [kRightFoot]): planned in
  /// contact, and the height it stands on or lands on (ControlReference::contact, support_z), for
  /// observers that judge the executed motion as the controller saw it (the truth judge).
  std::array<bool, 2> contact{true, true};
  std::array<double, 2> support_z{NAN, NAN};
  bool ok = true;                     ///< false: non-finite result (q_M left unchanged)
};

/// Actuated joints of a model (everything after the floating base) as hardware JointSpecs;
/// a joint without a URDF velocity limit gets `default_qd_max`. Throws on unlimited positions.
std::vector<JointSpec> actuatedJointSpecs(const model::Model& model, double default_qd_max = 5.0);

class FeedbackController {
 public:
  /// Keeps references to model and tasks; copies `costs` (one controller per thread).
  /// Throws std::invalid_argument on inconsistent sizes or bad config values.
  FeedbackController(const model::Model& model, const model::TaskSpace& tasks, const CostSet& costs,
                     const FeedbackConfig& config);

  /// A reference sized for this controller.
  ControlReference makeReference() const;
  /// Sets the model state q_M (nq) and clears the RCA offset.
  void reset(const Eigen::VectorXd& q0);

  /// One control cycle of length dt (see the header comment). `measured` (actuated joints) enables
  /// the drift compensation of eq. 29 (pass nullptr in the planner's model). Returns diagnostics().ok.
  bool step(const ControlReference& ref, const JointState* measured, double dt) noexcept;

  /// Targets of the actuated joints after the last step (out sized numActuated()).
  void actuatedTargets(JointCommand& out, std::int64_t stamp_ns) const noexcept;
  /// Sets the model state of the actuated joints from a measurement (e.g. at start-up).
  void setActuatedFromMeasurement(const JointState& measured) noexcept;
  /// Sets the actuated part of q_M and q̇_M (e.g. along a start-up approach); sizes numActuated().
  void setActuated(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) noexcept;

  const Eigen::VectorXd& q() const noexcept { return q_; }
  const Eigen::VectorXd& qdot() const noexcept { return qdot_; }
  const ControlDiagnostics& diagnostics() const noexcept { return diag_; }
  const std::vector<std::string>& termNames() const noexcept { return term_names_; }
  int numActuated() const noexcept { return model_->nq() - model_->nBaseJoints(); }
  const FeedbackConfig& config() const noexcept { return cfg_; }
  ControlLaw& law() noexcept { return law_; }
  CostSet& costs() noexcept { return costs_; }
  const model::Model& model() const noexcept { return *model_; }
  const model::TaskSpace& tasks() const noexcept { return *tasks_; }

 private:
  // The steps of one cycle (step()), in order; none allocates.
  void positionGradients() noexcept;
  void filterObstacleGradient(double dt) noexcept;
  void selectRcaTask(const ControlReference& ref) noexcept;
  Eigen::Vector3d rcaVelocity(int first_row) noexcept;
  void reactiveCollisionAvoidance(const ControlReference& ref, double dt) noexcept;
  void trackReference() noexcept;
  void nullspaceInput(const ControlReference& ref, const JointState* measured) noexcept;
  bool compensateAngularMomentum(double dt) noexcept;
  void fadeAngularMomentumInput(double dt) noexcept;
  void recordCosts() noexcept;
  void integrate(double dt) noexcept;

  const model::Model* model_;
  const model::TaskSpace* tasks_;
  FeedbackConfig cfg_;
  ControlLaw law_;
  CostSet costs_;
  std::unique_ptr<AngularMomentumCost> ang_;
  std::vector<std::string> term_names_;
  std::vector<char> is_rca_term_, is_position_term_;
  int self_term_ = -1, obstacle_term_ = -1, joint_limit_term_ = -1;
  ObstacleDistances* obstacle_set_ = nullptr;  ///< the obstacle term's distances (support heights per step)
  std::vector<CollisionCost*> collision_terms_;  ///< terms of costs_ offered law_'s kinematics in step()
  std::vector<int> position_rows_, orientation_rows_, joint_rows_;

  Eigen::VectorXd g_obs_, g_obs_filtered_;  ///< the obstacle term's gradient, and filtered
  bool g_obs_fresh_ = true;                 ///< the filter starts at the next step's value
  Eigen::VectorXd q_, qdot_, u_, g_pos_, g_rca_, gi_, gv_, zero_nq_, wdot_, qdot0_, gang_, nd_, u_ang_, g_jl_, ang_mask_;
  model::TaskValue w_mod_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> SJ_;
  Eigen::MatrixXd A6_, A_ang_;
  Eigen::Vector3d x_rca_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d x_rca_applied_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d xdot_rca_filtered_ = Eigen::Vector3d::Zero();  ///< ẋ_RCA after rca_velocity_time_constant
  /// Per task: 1 for the actuated joints that carry the task's frame (the swing leg), else 0.
  std::vector<Eigen::VectorXd> rca_masks_;
  int rca_task_ = -1;  ///< task the current RCA offset belongs to
  ControlDiagnostics diag_;
  Eigen::VectorXd lo_, hi_, vmax_;
  Eigen::VectorXd jl_zone_;  ///< width of each joint's limit zone (the joint-limit term's a_j; 0: none)
};

}  // namespace overstep::control
