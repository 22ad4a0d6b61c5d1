#pragma once
// Dynamic feasibility of a walking pattern, measured on the full robot: the inverse kinematics of
// the control law (control/control_law.hpp, the same code the 1 kHz controller runs) tracks
// w_id(t) along the pattern, and the multi-body ZMP follows from the ground wrench that inverse
// dynamics (RNEA on the URDF inertias, model::contactWrench) demands for the resulting q, q_dot,
// q_ddot. The ZMP must stay inside the support polygon with a margin; its error against the CoP
// reference is reported.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "overstep/control/feedback_controller.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace overstep::planning {

struct ZmpCheckOptions {
  double dt = 0.0;            ///< IK integration step [s]; <= 0: the pattern's control period
  double margin = -1.0;       ///< required margin [m]; < 0: the config's pattern.zmp_margin
  double drift_gain = -1.0;   ///< K_w of the IK [1/s]; < 0: the config's pattern.ik_drift_gain
  int initial_iterations = 100;  ///< Newton iterations placing the robot on w_id(0)
  int record_stride = 10;     ///< keep every n-th sample in the report (for plots); 0: none
  bool record_error = false;  ///< fill ZmpReport::error (every sample)
  PatternTaskNames task_names;
  /// The motion whose ZMP is measured: null (default) the control law's inverse kinematics alone
  /// (task tracking, no nullspace input); else this controller — the 1 kHz loop's own
  /// (control::FeedbackController: its nullspace input, reactive collision avoidance and the arms'
  /// angular-momentum compensation), reset to the start posture — so that the ZMP measured is the
  /// one the executed motion will have. Not thread-safe: the caller's controller.
  control::FeedbackController* controller = nullptr;
};

struct ZmpSample {
  double t = 0.0;
  Eigen::Vector2d zmp = Eigen::Vector2d::Zero();        ///< multi-body ZMP
  Eigen::Vector2d cop_ref = Eigen::Vector2d::Zero();    ///< CoP reference
  Eigen::Vector2d zmp_model = Eigen::Vector2d::Zero();  ///< three-mass-model ZMP
  Eigen::Vector3d com = Eigen::Vector3d::Zero();        ///< CoM of the robot (IK result)
  double margin = 0.0;   ///< signed distance of the ZMP inside the support polygon [m]
  ContactPhase phase = ContactPhase::DoubleSupport;
};

struct ZmpReport {
  bool feasible = false;          ///< ZMP inside the support polygon with the margin throughout
  std::string message;
  double required_margin = 0.0;
  double min_margin = 0.0;        ///< smallest signed margin [m]
  double t_min_margin = 0.0;
  double max_error = 0.0;         ///< max |ZMP - CoP reference| [m]
  double rms_error = 0.0;
  double max_error_model = 0.0;   ///< max |ZMP - three-mass-model ZMP| [m]
  double max_task_error = 0.0;    ///< max position-task tracking error of the IK [m]
  double initial_task_error = 0.0;  ///< task error after placing the robot at t = 0 [m]
  int samples = 0;
  int outside = 0;                ///< samples with margin < required margin
  bool ik_damped = false;         ///< the pseudoinverse needed damping somewhere
  std::vector<ZmpSample> trace;   ///< every record_stride-th sample
  /// With record_error: ZMP - CoP reference at t = (i + 1) * error_dt (zero where there is no ZMP).
  std::vector<Eigen::Vector2d> error;
  double error_dt = 0.0;
  Eigen::VectorXd q_final;        ///< configuration at the end
};

/// Signed distance of p inside the convex counter-clockwise polygon (negative outside).
double polygonMargin(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p);

/// Runs the IK along the pattern and measures the multi-body ZMP. `q0`: initial guess (empty:
/// the model's comfort pose). Throws std::invalid_argument if the task space lacks the pattern's
/// tasks or sizes mismatch.
ZmpReport checkZmp(const WalkingPattern& pattern, const model::Model& model, const model::TaskSpace& tasks,
                   const ZmpCheckOptions& options = {}, const Eigen::VectorXd& q0 = Eigen::VectorXd());

struct ZmpFeedbackOptions {
  int iterations = -1;   ///< feedback passes; < 0: the config's pattern.zmp_feedback_iterations
  double gain = -1.0;    ///< < 0: pattern.zmp_feedback_gain
  double dt = -1.0;      ///< IK step of the feedback passes; < 0: pattern.zmp_feedback_dt
  ZmpCheckOptions check;  ///< options of the final check (and, but for dt, of the passes)
};

struct ZmpFeedbackResult {
  WalkingPattern pattern;
  ZmpReport report;      ///< the final check, at check.dt
  int iterations = 0;    ///< feedback passes run
  std::vector<double> pass_rms, pass_max, pass_margin;  ///< ZMP - CoP reference and margin before each pass
  double time = 0.0;     ///< wall time of everything [s]
  /// The request's zmp_offset that generated `pattern` (to regenerate it with other step
  /// parameters, e.g. in the kinematic evaluation's re-initialisation).
  std::vector<Eigen::Vector2d> zmp_offset;
};

/// Walking pattern whose full-robot ZMP follows the CoP reference (Buschmann's multi-body
/// correction of the simplified model): generates the pattern, measures the multi-body ZMP along
/// it (checkZmp), adds the error ZMP - CoP reference to the request's zmp_offset (the three-mass
/// model's target becomes the reference minus the offset) and regenerates, `iterations` times,
/// then checks the final pattern. Stops early when a pass finds the error below 1 mm.
ZmpFeedbackResult generateWithZmpFeedback(const WalkingPatternGenerator& generator, const PatternRequest& request,
                                          const model::Model& model, const model::TaskSpace& tasks,
                                          const ZmpFeedbackOptions& options = {},
                                          const Eigen::VectorXd& q0 = Eigen::VectorXd());

}  // namespace overstep::planning
