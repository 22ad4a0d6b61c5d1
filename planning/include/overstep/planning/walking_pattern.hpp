#pragma once
// Walking-pattern generation (paper §4.1.2, §4.2.2): from the start stance and a list of steps
// with their p_wp, the ideal workspace trajectories w_id(t), w_id_dot(t):
//  - swing feet: natural cubic splines through the supporting points p_SF, composed with a
//    quintic time scaling sigma(t) so that lift-off and touch-down are smooth to acceleration
//    level; the swing height follows dz_step, the lateral swing dy; foot yaw interpolated along
//    sigma, roll/pitch following the surface normals; toe rotation: before lift-off the swing
//    foot rolls over its toe joint by the step's toe_angle (heel up, toe segment flat, toe joint
//    task −angle) and pitches back flat during the first toe_off_return of sigma;
//  - vertical CoM: piecewise 5th-order polynomials from each step's start height to its end
//    height H_cog above the lower foothold (after a step down the kinematic evaluation raises a
//    step's H_cog when the rear leg left on the higher surface would fold up to its ankle limit);
//  - horizontal CoM: LIPM preview control (Kajita et al. 2003) over a horizon of three steps on
//    the CoP reference (heel-to-toe travel on the stance sole in single support, a linear shift
//    between the soles in double support), corrected for the legs by the three-mass model
//    (trunk + two legs moving with the feet, after Buschmann): a dynamics filter re-runs the
//    preview on the reference minus the three-mass ZMP error until the model's ZMP follows it;
//    generateWithZmpFeedback (zmp.hpp) corrects the model by the full robot's measured ZMP
//    (PatternRequest::zmp_offset). Before a step with toe rotation the CoP reference travels onto
//    the stance sole's toe segment (pattern.cop_toe_off), which alone carries load once the heel lifts;
//  - upright torso, heading the mean of the feet.
// Generation allocates (once per plan); evaluation at a time t does not.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <limits>
#include <string>
#include <vector>

#include "overstep/control/input_interpolation.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/step.hpp"
#include "overstep/planning/walking_config.hpp"

namespace overstep::planning {

enum class ContactPhase : std::uint8_t { DoubleSupport = 0, LeftSupport, RightSupport };
const char* toString(ContactPhase p);

/// Pose and twist of one foot (sole frame) at a time.
struct FootState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  double toe = 0.0;      ///< toe joint angle [rad]
  double toe_rate = 0.0;
  bool in_contact = true;
};

/// Everything of the pattern at one time.
struct PatternSample {
  double t = 0.0;
  FootState left, right;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  Eigen::Vector3d com_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d com_acceleration = Eigen::Vector3d::Zero();
  double torso_yaw = 0.0, torso_yaw_rate = 0.0;
  ContactPhase phase = ContactPhase::DoubleSupport;
  Eigen::Vector2d cop_ref = Eigen::Vector2d::Zero();    ///< CoP reference (xy)
  Eigen::Vector2d zmp_model = Eigen::Vector2d::Zero();  ///< ZMP of the three-mass model (xy)
  double ground_z = 0.0;                                ///< height of the support plane
  int step = -1;                                        ///< step index, -1 before the first
};

/// Timing of one step inside the pattern.
struct StepTiming {
  double t_begin = 0.0;    ///< start of its double support
  double t_liftoff = 0.0;  ///< start of single support
  double t_end = 0.0;      ///< touch-down
  Foot swing = Foot::Left;
};

struct PatternRequest {
  Stance start;
  std::vector<StepParameters> steps;
  /// Initial CoM; NaN (default): above the feet midpoint at the first step's H_cog.
  Eigen::Vector3d initial_com = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  /// Multi-body correction of the simplified model (see generateWithZmpFeedback in zmp.hpp): the
  /// measured offset of the full robot's ZMP from the three-mass model's ZMP at the model nodes
  /// t = i * model_dt. The dynamics filter makes the model's ZMP follow cop_ref - zmp_offset, so
  /// that the full robot's ZMP follows cop_ref. Empty (default): none; shorter: zero beyond.
  std::vector<Eigen::Vector2d> zmp_offset;
  /// A continuation of a running pattern, spliced in at a step boundary (the touch-down of the
  /// step before `steps`, receding-horizon walking): the first step's double support begins at
  /// t = 0 (no initial weight shift), the CoM starts at initial_com (required) with
  /// initial_com_velocity and initial_com_acceleration, and the CoP reference starts where the
  /// previous step's ended, on the sole of start.next_swing (the previous step's stance foot). No
  /// steps: a stop — the CoP reference moves to the feet midpoint and the robot stands. The
  /// running pattern's state at the boundary is all it needs (continuationFrom).
  bool continuation = false;
  Eigen::Vector3d initial_com_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d initial_com_acceleration = Eigen::Vector3d::Zero();
};


/// Statistics of a generated pattern.
struct PatternStats {
  double duration = 0.0;
  double generation_time = 0.0;  ///< [s]
  int filter_iterations = 0;
  /// max |three-mass ZMP - its target| [m]; the target is the CoP reference minus the request's
  /// zmp_offset (the CoP reference itself without one)
  double model_zmp_error_max = 0.0;
  double model_zmp_error_rms = 0.0;
  double max_swing_height = 0.0;     ///< max swing height above the higher foothold [m]
};

/// Which tasks of a TaskSpace the pattern fills (names from robot.yaml `tasks:`).
struct PatternTaskNames {
  std::string left_foot = "left_foot";
  std::string right_foot = "right_foot";
  std::string left_toe = "left_toe";
  std::string right_toe = "right_toe";
  std::string com = "com";
  std::string torso = "torso";
};

/// Task indices of the pattern's trajectories in one TaskSpace (-1: the robot has no such task).
struct PatternTaskMap {
  int left_foot = -1, right_foot = -1, left_toe = -1, right_toe = -1, com = -1, torso = -1;
  /// Throws std::runtime_error when a foot or the com task is missing.
  static PatternTaskMap resolve(const model::TaskSpace& tasks, const PatternTaskNames& names = {});
};

class WalkingPattern {
 public:
  WalkingPattern() = default;

  double duration() const { return duration_; }
  double controlDt() const { return control_dt_; }
  double modelDt() const { return model_dt_; }  ///< period of the CoM model nodes [s]
  const std::vector<PatternSample>& samples() const { return samples_; }
  const std::vector<StepTiming>& timing() const { return timing_; }
  const std::vector<StepParameters>& steps() const { return steps_; }
  /// The height of the foothold foot `f` stands on at t, or — while it swings — lands on.
  double supportHeight(double t, Foot f) const noexcept;
  const Stance& start() const { return start_; }
  const PatternStats& stats() const { return stats_; }
  const WalkingConfig& config() const { return config_; }
  bool continuation() const { return continuation_; }

  /// The sample at time t (nearest control-rate sample at or before t, clamped to the pattern).
  const PatternSample& sampleAt(double t) const;
  /// Exact evaluation at any t (clamped): feet, CoM (between the model nodes by exact constant-
  /// jerk integration), torso, phase, CoP reference. Does not allocate.
  void evaluate(double t, PatternSample& out) const;

  /// w_id(t) and w_id_dot(t) in the layout of `tasks` (rows by task name, see PatternTaskMap).
  /// `w` must have tasks.taskCount() entries and `wdot` tasks.rows() rows. Does not allocate.
  void taskReference(double t, const model::TaskSpace& tasks, const PatternTaskMap& map, model::TaskValue& w,
                     Eigen::Ref<Eigen::VectorXd> wdot) const;
  /// Same from a sample.
  static void taskReference(const PatternSample& s, const model::TaskSpace& tasks, const PatternTaskMap& map,
                            model::TaskValue& w, Eigen::Ref<Eigen::VectorXd> wdot);

  /// The optimised nullspace input u_opt of one step (paper §4.3, eq. 29): its nodes on the
  /// predictive model's grid, interpolated with third-order polynomials (control::InputTrajectory),
  /// fed forward by the controller for t in [u.startTime(), t_end] of this pattern's clock
  /// (patternReference sets ControlReference::has_u_opt there). Set by the step optimiser
  /// (humanoid_optimizer.hpp); empty: local control throughout.
  void setFeedForward(control::InputTrajectory u, double t_end);
  void clearFeedForward() { feed_forward_.clear(); feed_forward_end_ = 0.0; }
  const control::InputTrajectory& feedForward() const noexcept { return feed_forward_; }
  double feedForwardEnd() const noexcept { return feed_forward_end_; }
  /// u_opt(t) into out (nq) when t is inside the feed-forward window; false (out untouched) else.
  bool feedForwardAt(double t, Eigen::Ref<Eigen::VectorXd> out) const noexcept;

  /// The support polygon (world xy, counter-clockwise) at a sample: the stance sole, or the convex
  /// hull of both soles in double support.
  std::vector<Eigen::Vector2d> supportPolygon(const PatternSample& s) const;

 private:
  friend class WalkingPatternGenerator;
  void footAt(double t, Foot f, FootState& out) const;
  WalkingConfig config_;
  Stance start_;
  std::vector<StepParameters> steps_;
  std::vector<StepTiming> timing_;
  std::vector<PatternSample> samples_;
  // CoM model nodes (horizontal: state x, xd, xdd and jerk per interval; per axis).
  double model_dt_ = 0.005;
  double control_dt_ = 0.001;
  double duration_ = 0.0;
  double t_first_ = 0.0;  ///< start of the first step
  bool continuation_ = false;
  std::vector<Eigen::Vector3d> cx_, cy_;  ///< [pos, vel, acc] at each model node
  std::vector<double> jx_, jy_;           ///< jerk over each model interval
  // Vertical CoM: quintic per segment.
  struct Quintic {
    double t0 = 0.0, T = 1.0;
    double c[6] = {0, 0, 0, 0, 0, 0};
  };
  std::vector<Quintic> z_segments_;
  // Swing splines per step: knots in sigma and values per coordinate (progress, lateral, z).
  struct SwingSpline {
    std::vector<double> s;              ///< knot parameters sigma
    std::vector<double> v[3];           ///< values: progress, lateral, z
    std::vector<double> m[3];           ///< second derivatives at knots
    Eigen::Vector2d from = Eigen::Vector2d::Zero(), to = Eigen::Vector2d::Zero(), lateral_dir = Eigen::Vector2d::Zero();
    double yaw_from = 0.0, yaw_to = 0.0;
    Eigen::Vector3d n_from = Eigen::Vector3d::UnitZ(), n_to = Eigen::Vector3d::UnitZ();
  };
  std::vector<SwingSpline> swing_;
  PatternStats stats_;
  double leg_mass_ = 7.0, total_mass_ = 60.0;
  std::vector<Stance> stance_before_;  ///< footholds before step k (k = steps: after the last), yaw unwrapped
  Eigen::Vector2d cop_final_ = Eigen::Vector2d::Zero();
  control::InputTrajectory feed_forward_;
  double feed_forward_end_ = 0.0;
  double z_ground_final_ = 0.0;
  Eigen::Vector2d copRef(double t, double& ground_z, int& step, ContactPhase& phase) const;
  void comAt(double t, Eigen::Vector3d& c, Eigen::Vector3d& v, Eigen::Vector3d& a) const;
};

/// Builds WalkingPatterns for one configuration (the preview gains are computed once).
class WalkingPatternGenerator {
 public:
  /// Throws std::invalid_argument for an unusable configuration.
  explicit WalkingPatternGenerator(const WalkingConfig& config);

  /// Generates the pattern. Throws std::invalid_argument for invalid steps (non-finite values,
  /// T_step <= 0, no supporting points). Not a loop-internal call: allocates.
  WalkingPattern generate(const PatternRequest& request) const;

  const WalkingConfig& config() const { return config_; }
  /// Preview-control gains (state feedback K, preview gains f_j) of the LIPM cart-table model.
  const Eigen::RowVector3d& feedbackGain() const { return K_; }
  const std::vector<double>& previewGains() const { return f_; }
  int previewLength() const { return static_cast<int>(f_.size()); }
  double modelDt() const { return dt_; }  ///< preview-control step (a multiple of the control period)

 private:
  // The parts of generate(), in order.
  /// Configuration, start and validated steps (throws std::invalid_argument).
  void initialise(WalkingPattern& P, const PatternRequest& req) const;
  /// Footholds before each step (yaw unwrapped), step timing, duration, final CoP.
  void placeFootholds(WalkingPattern& P) const;
  /// The swing-foot splines through each step's supporting points.
  static void buildSwingSplines(WalkingPattern& P);
  /// Vertical CoM quintics; returns the initial CoM.
  Eigen::Vector3d buildVerticalCom(WalkingPattern& P, const PatternRequest& req) const;
  /// Horizontal CoM: preview control on the CoP reference with the three-mass dynamics filter.
  void buildHorizontalCom(WalkingPattern& P, const PatternRequest& req, const Eigen::Vector3d& c0) const;
  /// Three-mass-model ZMP minus the reference (rx, ry) at every model node, into ex, ey; sets the stats.
  void threeMassZmpError(WalkingPattern& P, const std::vector<double>& rx, const std::vector<double>& ry,
                         const std::vector<double>& gz, std::vector<double>& ex, std::vector<double>& ey) const;
  static void sampleAtControlRate(WalkingPattern& P);
  void runPreview(const std::vector<double>& ref, const Eigen::Vector3d& x0, std::vector<Eigen::Vector3d>& state,
                  std::vector<double>& jerk) const;
  WalkingConfig config_;
  double dt_ = 0.005;
  Eigen::Matrix3d A_;
  Eigen::Vector3d B_;
  Eigen::RowVector3d C_;
  Eigen::RowVector3d K_;
  std::vector<double> f_;
};

/// A continuation request (PatternRequest::continuation) of `pattern` at time t (a touch-down):
/// `stance` is the feet then (e.g. runtime::stanceAfter of the steps run), the CoM position,
/// velocity and acceleration are the pattern's at t; `steps` follow (none: a stop).
PatternRequest continuationFrom(const WalkingPattern& pattern, double t, const Stance& stance,
                                std::vector<StepParameters> steps);

}  // namespace overstep::planning
