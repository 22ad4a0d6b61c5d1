#pragma once
// Task space of a redundant robot (paper §3.1, §4.2): the stacked task Jacobian J_w (m x nq), its
// (damped) pseudoinverse J# = J^T (J J^T + lambda^2 I)^-1, the nullspace projector N = I - J# J,
// task values and errors for drift compensation, and the velocity field of the inverse
// kinematics f(q) = J# w_dot + alpha N u with its derivative df/dq (paper App. B, eqs. 31-33) and
// the adjoint product lambda^T df/dq.
//
// Rows, task by task in the order of robot.yaml `tasks:`:
//   frame_pose         6: position x, y, z, then angular velocity x, y, z (world axes)
//   frame_position     3 or fewer: the x/y/z rows selected by `mask`
//   frame_orientation  3: angular velocity x, y, z (world axes)
//   com                3 or fewer: the x/y/z rows of the CoM selected by `mask`
//   joint              1: q_j
// lola: left_foot(6) right_foot(6) left_toe(1) right_toe(1) com(3) torso(3): m = 20, nq = 30.
// planar5: ee (frame_position, mask [x, z]): m = 2, nq = 5.
//
// Nothing here allocates after TaskData construction.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Core>

#include <string>
#include <string_view>
#include <vector>

#include "overstep/model/robot.hpp"

namespace overstep::model {

/// The configured tasks of one robot. Immutable after construction.
class TaskSpace {
 public:
  struct Range {
    int start = 0;  ///< first row in the stacked task vector
    int size = 0;   ///< number of rows
  };
  /// Tasks from model.taskSpecs() (robot.yaml `tasks:`).
  explicit TaskSpace(const Model& model);
  /// Explicit tasks; throws std::runtime_error on unknown frame/joint names, duplicate names,
  /// empty masks.
  TaskSpace(const Model& model, std::vector<TaskSpec> specs);

  int rows() const { return m_; }        ///< m
  int nq() const { return nq_; }
  int taskCount() const { return static_cast<int>(specs_.size()); }
  const TaskSpec& spec(int i) const { return specs_[static_cast<std::size_t>(i)]; }
  const std::vector<TaskSpec>& specs() const { return specs_; }
  /// Row range of a task by name; throws std::out_of_range naming the task when unknown.
  Range range(std::string_view name) const;
  Range range(int i) const { return ranges_[static_cast<std::size_t>(i)]; }
  int taskIndex(std::string_view name) const;  ///< throws std::out_of_range
  int findTask(std::string_view name) const;   ///< -1 when unknown

  // Resolved targets (internal, but useful): frame id / link / joint per task, -1 if n/a.
  int frameOf(int i) const { return frames_[static_cast<std::size_t>(i)]; }
  int linkOf(int i) const { return links_[static_cast<std::size_t>(i)]; }
  int jointOf(int i) const { return joints_[static_cast<std::size_t>(i)]; }
  /// Row mask (x, y, z) as indices of the kept rows, for position/com tasks.
  const std::vector<int>& axes(int i) const { return axes_[static_cast<std::size_t>(i)]; }

 private:
  void build(const Model& model);
  std::vector<TaskSpec> specs_;
  std::vector<Range> ranges_;
  std::vector<int> frames_, links_, joints_;
  std::vector<std::vector<int>> axes_;
  int m_ = 0;
  int nq_ = 0;
};

/// Value of one task: position (frame position or CoM; all three coordinates even when masked),
/// orientation (frame tasks) and joint coordinate (joint tasks). Unused members are ignored.
struct TaskPoint {
  Vec3 position = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();
  double coordinate = 0.0;
};
/// One TaskPoint per task, in task order.
using TaskValue = std::vector<TaskPoint>;

/// Damping of the pseudoinverse. The smallest Cholesky pivot d of J J^T (an upper bound of its
/// smallest eigenvalue, sigma_min^2; the exact eigenvalue when exact_eigenvalue is set) is
/// compared with `threshold`: d >= threshold -> lambda = 0 (exact Moore-Penrose inverse);
/// otherwise lambda^2 = lambda_max^2 * (1 - d / threshold)^2, growing continuously from 0 at
/// d = threshold to lambda_max at d = 0 (or when J J^T is not positive definite).
struct DampingOptions {
  double threshold = 1e-4;   ///< [units of J^2] singularity region of the smallest pivot
  double lambda_max = 0.05;  ///< damping at the singularity
  bool exact_eigenvalue = false;  ///< use a symmetric eigensolver (slower) instead of the pivot
};

/// What the last pseudoinverse did.
struct PseudoinverseInfo {
  double lambda = 0.0;       ///< damping used (0: undamped)
  double min_pivot = 0.0;    ///< smallest Cholesky pivot (or eigenvalue) of J J^T
  bool damped = false;
  bool ok = false;           ///< false when even the damped system was not positive definite
};

/// Preallocated workspace for one TaskSpace on one thread.
struct TaskData {
  TaskData(const Model& model, const TaskSpace& tasks);

  MatX J;       ///< m x nq task Jacobian
  MatX Jpinv;   ///< nq x m pseudoinverse
  MatX N;       ///< nq x nq nullspace projector
  MatX G;       ///< m x m: J J^T + lambda^2 I, lower triangle only (the upper part is zero)
  Eigen::LLT<MatX> llt;       ///< factor of G
  Eigen::SelfAdjointEigenSolver<MatX> eig;  ///< for DampingOptions::exact_eigenvalue
  PseudoinverseInfo info;

  // scratch for the derivative products
  MatX Jfull6;   ///< 6 x nq
  MatX D6;       ///< 6 x nq
  MatX Dm;       ///< m x nq
  MatX Dm2;      ///< m x nq
  MatX Dn;       ///< nq x nq
  MatX Dn2;      ///< nq x nq
  VecX s;        ///< m
  VecX tm;       ///< m
  VecX tm2;      ///< m
  VecX tn;       ///< nq
  VecX tn2;      ///< nq
  VecX ym;       ///< m, scratch of nullspaceTimes / pseudoinverseTimes
};

/// Stack the task Jacobian into td.J. Needs forwardKinematics; always runs centerOfMass (so the
/// derivative products below, which read data.link_com, are consistent after it).
void taskJacobian(const Model& model, Data& data, const TaskSpace& tasks, TaskData& td);

/// Current task values (size tasks.taskCount(); resized only if the size differs). Needs
/// forwardKinematics; computes the CoM if needed (`com_current`: centerOfMass, e.g. through
/// taskJacobian, has already run after the last forwardKinematics, so data.com is used as is).
void taskValue(const Model& model, Data& data, const TaskSpace& tasks, TaskValue& value, bool com_current = false);

/// e (m) = desired - actual, row by row: position differences (masked rows), orientation error
/// log3(R_desired * R_actual^T) (world axes, so that w_dot + K e compensates drift), joint
/// difference.
void taskError(const TaskSpace& tasks, const TaskValue& desired, const TaskValue& actual,
               Eigen::Ref<VecX> e);

/// td.Jpinv = J^T (J J^T + lambda^2 I)^-1 from td.J by Cholesky, lambda per DampingOptions.
/// (= factorizeTask + the solve for td.Jpinv.)
const PseudoinverseInfo& pseudoinverse(TaskData& td, const DampingOptions& options = {});

/// The first half of pseudoinverse(): G = J J^T (+ lambda^2 I), its Cholesky factor td.llt and
/// td.info, without forming td.Jpinv or td.N. Enough for the products below, which cost O(m nq)
/// each instead of the O(m nq^2) of forming J# and N.
const PseudoinverseInfo& factorizeTask(TaskData& td, const DampingOptions& options = {});

/// out = N v = v - J^T G^-1 J v (after factorizeTask or pseudoinverse; out = v when td.info.ok is
/// false, as N = I then). out may not alias v. N is symmetric, so this is also N^T v.
void nullspaceTimes(TaskData& td, const Eigen::Ref<const VecX>& v, Eigen::Ref<VecX> out);

/// out = J# w = J^T G^-1 w (after factorizeTask or pseudoinverse; 0 when td.info.ok is false).
void pseudoinverseTimes(TaskData& td, const Eigen::Ref<const VecX>& w, Eigen::Ref<VecX> out);

/// out = J#^T v = G^-1 J v (m) (after factorizeTask or pseudoinverse; 0 when td.info.ok is false).
void pseudoinverseTransposeTimes(TaskData& td, const Eigen::Ref<const VecX>& v, Eigen::Ref<VecX> out);

/// out = J# w + alpha N u = J^T G^-1 (w - alpha J u) + alpha u, the velocity field from the
/// factor alone (after factorizeTask or pseudoinverse). out may not alias u.
void velocityFieldFactored(TaskData& td, const Eigen::Ref<const VecX>& w, const Eigen::Ref<const VecX>& u,
                           double alpha, Eigen::Ref<VecX> out);

/// td.N = I - td.Jpinv * td.J (after pseudoinverse).
void nullspaceProjector(TaskData& td);

/// taskJacobian + pseudoinverse + nullspaceProjector.
const PseudoinverseInfo& computeTaskKinematics(const Model& model, Data& data,
                                               const TaskSpace& tasks, TaskData& td,
                                               const DampingOptions& options = {});

/// taskJacobian + factorizeTask: the task kinematics without td.Jpinv and td.N (complete them
/// later with completePseudoinverse when they are needed explicitly).
const PseudoinverseInfo& computeTaskFactorization(const Model& model, Data& data,
                                                  const TaskSpace& tasks, TaskData& td,
                                                  const DampingOptions& options = {});

/// td.Jpinv and td.N from the factor of factorizeTask (J# = 0 and N = I when td.info.ok is false):
/// computeTaskFactorization + completePseudoinverse == computeTaskKinematics.
void completePseudoinverse(TaskData& td);

/// d(J(q) y)/dq (m x nq) for a fixed y in R^nq. Needs forwardKinematics and centerOfMass (e.g.
/// via taskJacobian / computeTaskKinematics) for this q.
void taskJacobianProductDerivative(const Model& model, Data& data, const TaskSpace& tasks,
                                   const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out,
                                   TaskData& td);
/// d(J(q)^T z)/dq (nq x nq) for a fixed z in R^m.
void taskJacobianTransposedProductDerivative(const Model& model, const Data& data,
                                             const TaskSpace& tasks,
                                             const Eigen::Ref<const VecX>& z,
                                             Eigen::Ref<MatX> out, TaskData& td);

/// f = J# w_dot + alpha N u (paper eq. 11/14). Needs computeTaskKinematics for this q.
/// df/du = alpha N (td.N), df/dw_dot = J# (td.Jpinv).
void velocityField(TaskData& td, const Eigen::Ref<const VecX>& w_dot,
                   const Eigen::Ref<const VecX>& u, double alpha, Eigen::Ref<VecX> f);

/// f and df/dq (nq x nq) of f = J# w_dot + alpha N u, at fixed damping lambda (exact when
/// lambda = 0, i.e. away from singularities). Uses
///   df/dq = N d(J^T s)/dq - J# d(J y)/dq |_{y = f},  s = G^-1 (w_dot - alpha J u).
/// Needs computeTaskKinematics (and the CoM, which it computes) for this q.
void velocityFieldDerivative(const Model& model, Data& data, const TaskSpace& tasks,
                             TaskData& td, const Eigen::Ref<const VecX>& w_dot,
                             const Eigen::Ref<const VecX>& u, double alpha, Eigen::Ref<VecX> f,
                             Eigen::Ref<MatX> df_dq);

/// f and the adjoint product g = (df/dq)^T lambda (nq), i.e. the row vector lambda^T df/dq,
/// in O(m nq) without forming df/dq:
///   lambda^T df/dq = s^T d(J mu)/dq - nu^T d(J f)/dq,  mu = N lambda, nu = G^-1 J lambda.
/// Needs only the factor (factorizeTask / computeTaskFactorization): mu and nu come from one
/// solve with it, td.Jpinv and td.N are neither read nor formed. Leaves mu in td.tn2 and nu in
/// td.tm2 (the caller's products N lambda and J#^T lambda).
void velocityFieldAdjoint(const Model& model, Data& data, const TaskSpace& tasks,
                          TaskData& td, const Eigen::Ref<const VecX>& w_dot,
                          const Eigen::Ref<const VecX>& u, double alpha,
                          const Eigen::Ref<const VecX>& lambda, Eigen::Ref<VecX> f,
                          Eigen::Ref<VecX> g);

}  // namespace overstep::model
