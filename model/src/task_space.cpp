// Task space: stacked Jacobian, damped pseudoinverse by Cholesky, nullspace projector and the
// derivative of the inverse-kinematics velocity field f = J# w_dot + alpha N u.
#include "overstep/model/task_space.hpp"

#include <algorithm>
#include <stdexcept>

#include "overstep/model/kinematics.hpp"

namespace overstep::model {

using Kind = TaskSpec::Kind;

TaskSpace::TaskSpace(const Model& model) : specs_(model.taskSpecs()) { build(model); }

TaskSpace::TaskSpace(const Model& model, std::vector<TaskSpec> specs) : specs_(std::move(specs)) { build(model); }

void TaskSpace::build(const Model& model) {
  nq_ = model.nq();
  m_ = 0;
  const std::string who = "robot '" + model.name() + "' tasks: ";
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    const TaskSpec& s = specs_[i];
    if (s.name.empty()) throw std::runtime_error(who + "task " + std::to_string(i) + " has no name");
    for (std::size_t k = 0; k < i; ++k)
      if (specs_[k].name == s.name) throw std::runtime_error(who + "duplicate task '" + s.name + "'");
    int frame = -1, link = -1, joint = -1, rows = 0;
    std::vector<int> axes;
    switch (s.kind) {
      case Kind::FramePose:
      case Kind::FramePosition:
      case Kind::FrameOrientation:
        frame = model.findFrame(s.target);
        if (frame < 0) throw std::runtime_error(who + "task '" + s.name + "': unknown frame '" + s.target + "'");
        link = model.frame(frame).link;
        break;
      case Kind::JointCoordinate:
        joint = model.findJoint(s.target);
        if (joint < 0) throw std::runtime_error(who + "task '" + s.name + "': unknown joint '" + s.target + "'");
        break;
      case Kind::CenterOfMass:
        break;
      default:
        throw std::runtime_error(who + "task '" + s.name + "': unknown kind");
    }
    switch (s.kind) {
      case Kind::FramePose: rows = 6; break;
      case Kind::FrameOrientation: rows = 3; break;
      case Kind::JointCoordinate: rows = 1; break;
      case Kind::FramePosition:
      case Kind::CenterOfMass:
        for (int a = 0; a < 3; ++a)
          if (s.mask[static_cast<std::size_t>(a)]) axes.push_back(a);
        if (axes.empty()) throw std::runtime_error(who + "task '" + s.name + "': empty mask");
        rows = static_cast<int>(axes.size());
        break;
    }
    ranges_.push_back(Range{m_, rows});
    frames_.push_back(frame);
    links_.push_back(link);
    joints_.push_back(joint);
    axes_.push_back(std::move(axes));
    m_ += rows;
  }
}

int TaskSpace::findTask(std::string_view name) const {
  for (std::size_t i = 0; i < specs_.size(); ++i)
    if (specs_[i].name == name) return static_cast<int>(i);
  return -1;
}

int TaskSpace::taskIndex(std::string_view name) const {
  const int i = findTask(name);
  if (i < 0) throw std::out_of_range("unknown task '" + std::string(name) + "'");
  return i;
}

TaskSpace::Range TaskSpace::range(std::string_view name) const { return ranges_[static_cast<std::size_t>(taskIndex(name))]; }

TaskData::TaskData(const Model& model, const TaskSpace& tasks)
    : J(MatX::Zero(tasks.rows(), model.nq())),
      Jpinv(MatX::Zero(model.nq(), tasks.rows())),
      N(MatX::Identity(model.nq(), model.nq())),
      G(MatX::Zero(tasks.rows(), tasks.rows())),
      llt(tasks.rows()),
      eig(tasks.rows()),
      Jfull6(MatX::Zero(6, model.nq())),
      D6(MatX::Zero(6, model.nq())),
      Dm(MatX::Zero(tasks.rows(), model.nq())),
      Dm2(MatX::Zero(tasks.rows(), model.nq())),
      Dn(MatX::Zero(model.nq(), model.nq())),
      Dn2(MatX::Zero(model.nq(), model.nq())),
      s(VecX::Zero(tasks.rows())),
      tm(VecX::Zero(tasks.rows())),
      tm2(VecX::Zero(tasks.rows())),
      tn(VecX::Zero(model.nq())),
      tn2(VecX::Zero(model.nq())),
      ym(VecX::Zero(tasks.rows())) {
  if (tasks.nq() != model.nq()) throw std::runtime_error("TaskData: task space built for another model");
}

void taskJacobian(const Model& model, Data& data, const TaskSpace& tasks, TaskData& td) {
  centerOfMass(model, data);
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const TaskSpec& s = tasks.spec(i);
    const auto r = tasks.range(i);
    switch (s.kind) {
      case Kind::FramePose:
        frameJacobian(model, data, tasks.frameOf(i), td.J.middleRows(r.start, 6));
        break;
      case Kind::FrameOrientation:
        angularJacobian(model, data, tasks.linkOf(i), td.J.middleRows(r.start, 3));
        break;
      case Kind::FramePosition: {
        const Frame& fr = model.frame(tasks.frameOf(i));
        const Vec3 p = data.link_pose[static_cast<std::size_t>(fr.link)].act(fr.placement.p);
        pointJacobian(model, data, fr.link, p, td.Jfull6.topRows(3));
        const auto& ax = tasks.axes(i);
        for (std::size_t k = 0; k < ax.size(); ++k) td.J.row(r.start + static_cast<int>(k)) = td.Jfull6.row(ax[k]);
        break;
      }
      case Kind::CenterOfMass: {
        const double M = model.totalMass();
        td.Jfull6.topRows(3).setZero();
        if (M > 0.0) {
          for (int j = 0; j < model.nq(); ++j) {
            const auto sl = static_cast<std::size_t>(Model::linkOfJoint(j));
            const double w = data.subtree_mass[sl] / M;
            if (w == 0.0) continue;
            const Vec3& a = data.joint_axis[static_cast<std::size_t>(j)];
            td.Jfull6.block<3, 1>(0, j) = model.jointType(j) == JointType::Revolute
                                              ? Vec3(w * a.cross(data.subtree_com[sl] - data.joint_origin[static_cast<std::size_t>(j)]))
                                              : Vec3(w * a);
          }
        }
        const auto& ax = tasks.axes(i);
        for (std::size_t k = 0; k < ax.size(); ++k) td.J.row(r.start + static_cast<int>(k)) = td.Jfull6.row(ax[k]);
        break;
      }
      case Kind::JointCoordinate:
        td.J.row(r.start).setZero();
        td.J(r.start, tasks.jointOf(i)) = 1.0;
        break;
    }
  }
}

void taskValue(const Model& model, Data& data, const TaskSpace& tasks, TaskValue& value, bool com_current) {
  if (static_cast<int>(value.size()) != tasks.taskCount()) value.resize(static_cast<std::size_t>(tasks.taskCount()));
  bool com_done = com_current;
  for (int i = 0; i < tasks.taskCount(); ++i) {
    TaskPoint& v = value[static_cast<std::size_t>(i)];
    switch (tasks.spec(i).kind) {
      case Kind::FramePose:
      case Kind::FramePosition:
      case Kind::FrameOrientation: {
        const Transform T = framePose(model, data, tasks.frameOf(i));
        v.position = T.p;
        v.rotation = T.R;
        break;
      }
      case Kind::CenterOfMass:
        if (!com_done) centerOfMass(model, data);
        com_done = true;
        v.position = data.com;
        break;
      case Kind::JointCoordinate:
        v.coordinate = data.q[tasks.jointOf(i)];
        break;
    }
  }
}

void taskError(const TaskSpace& tasks, const TaskValue& desired, const TaskValue& actual, Eigen::Ref<VecX> e) {
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto r = tasks.range(i);
    const TaskPoint& d = desired[static_cast<std::size_t>(i)];
    const TaskPoint& a = actual[static_cast<std::size_t>(i)];
    switch (tasks.spec(i).kind) {
      case Kind::FramePose:
        e.segment<3>(r.start) = d.position - a.position;
        e.segment<3>(r.start + 3) = log3(d.rotation * a.rotation.transpose());
        break;
      case Kind::FrameOrientation:
        e.segment<3>(r.start) = log3(d.rotation * a.rotation.transpose());
        break;
      case Kind::FramePosition:
      case Kind::CenterOfMass: {
        const auto& ax = tasks.axes(i);
        for (std::size_t k = 0; k < ax.size(); ++k)
          e[r.start + static_cast<int>(k)] = d.position[ax[k]] - a.position[ax[k]];
        break;
      }
      case Kind::JointCoordinate:
        e[r.start] = d.coordinate - a.coordinate;
        break;
    }
  }
}

const PseudoinverseInfo& factorizeTask(TaskData& td, const DampingOptions& options) {
  PseudoinverseInfo& info = td.info;
  const int m = static_cast<int>(td.J.rows());
  // Lower triangle only (all that LLT and the eigensolver read): half the products of J Jᵀ.
  td.G.setZero();
  td.G.selfadjointView<Eigen::Lower>().rankUpdate(td.J);
  double measure = 0.0;
  bool pd = false;
  if (options.exact_eigenvalue) {
    td.eig.compute(td.G, Eigen::EigenvaluesOnly);
    measure = td.eig.info() == Eigen::Success && m > 0 ? td.eig.eigenvalues()[0] : 0.0;
    td.llt.compute(td.G);
    pd = td.llt.info() == Eigen::Success;
  } else {
    td.llt.compute(td.G);
    pd = td.llt.info() == Eigen::Success;
    if (pd && m > 0) {
      const auto& L = td.llt.matrixLLT();
      double dmin = L(0, 0) * L(0, 0);
      for (int i = 1; i < m; ++i) dmin = std::min(dmin, L(i, i) * L(i, i));
      measure = dmin;
    }
  }
  info.min_pivot = pd ? measure : 0.0;
  info.lambda = 0.0;
  info.damped = false;
  if (!pd || measure < options.threshold) {
    const double ratio = pd ? std::clamp(measure / options.threshold, 0.0, 1.0) : 0.0;
    const double lambda2 = options.lambda_max * options.lambda_max * (1.0 - ratio) * (1.0 - ratio);
    if (lambda2 > 0.0) {
      td.G.diagonal().array() += lambda2;
      td.llt.compute(td.G);
      pd = td.llt.info() == Eigen::Success;
      info.lambda = std::sqrt(lambda2);
      info.damped = true;
    }
  }
  info.ok = pd;
  return info;
}

namespace {
/// td.Jpinv from the factor of factorizeTask (0 when it failed).
void pseudoinverseFromFactor(TaskData& td) {
  if (!td.info.ok) {
    td.Jpinv.setZero();
    return;
  }
  // Jpinv^T = G^-1 J
  td.Dm = td.J;
  td.llt.solveInPlace(td.Dm);
  td.Jpinv = td.Dm.transpose();
}
}  // namespace

const PseudoinverseInfo& pseudoinverse(TaskData& td, const DampingOptions& options) {
  factorizeTask(td, options);
  pseudoinverseFromFactor(td);
  return td.info;
}

void nullspaceProjector(TaskData& td) {
  td.N.noalias() = -td.Jpinv * td.J;
  td.N.diagonal().array() += 1.0;
}

void nullspaceTimes(TaskData& td, const Eigen::Ref<const VecX>& v, Eigen::Ref<VecX> out) {
  out = v;
  if (!td.info.ok) return;
  td.ym.noalias() = td.J * v;
  td.llt.solveInPlace(td.ym);
  out.noalias() -= td.J.transpose() * td.ym;
}

void pseudoinverseTimes(TaskData& td, const Eigen::Ref<const VecX>& w, Eigen::Ref<VecX> out) {
  if (!td.info.ok) {
    out.setZero();
    return;
  }
  td.ym = w;
  td.llt.solveInPlace(td.ym);
  out.noalias() = td.J.transpose() * td.ym;
}

void pseudoinverseTransposeTimes(TaskData& td, const Eigen::Ref<const VecX>& v, Eigen::Ref<VecX> out) {
  if (!td.info.ok) {
    out.setZero();
    return;
  }
  out.noalias() = td.J * v;
  td.llt.solveInPlace(out);
}

void velocityFieldFactored(TaskData& td, const Eigen::Ref<const VecX>& w, const Eigen::Ref<const VecX>& u,
                           double alpha, Eigen::Ref<VecX> out) {
  if (!td.info.ok) {
    out = alpha * u;
    return;
  }
  // J# w + alpha (u - J# J u) = J^T G^-1 (w - alpha J u) + alpha u
  td.ym.noalias() = td.J * u;
  td.ym = w - alpha * td.ym;
  td.llt.solveInPlace(td.ym);
  out.noalias() = td.J.transpose() * td.ym;
  out.noalias() += alpha * u;
}

const PseudoinverseInfo& computeTaskKinematics(const Model& model, Data& data, const TaskSpace& tasks, TaskData& td,
                                               const DampingOptions& options) {
  taskJacobian(model, data, tasks, td);
  pseudoinverse(td, options);
  nullspaceProjector(td);
  return td.info;
}

const PseudoinverseInfo& computeTaskFactorization(const Model& model, Data& data, const TaskSpace& tasks,
                                                  TaskData& td, const DampingOptions& options) {
  taskJacobian(model, data, tasks, td);
  return factorizeTask(td, options);
}

void completePseudoinverse(TaskData& td) {
  pseudoinverseFromFactor(td);
  nullspaceProjector(td);
}

void taskJacobianProductDerivative(const Model& model, Data& data, const TaskSpace& tasks,
                                   const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out, TaskData& td) {
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto r = tasks.range(i);
    switch (tasks.spec(i).kind) {
      case Kind::FramePose:
        frameJacobianProductDerivative(model, data, tasks.frameOf(i), y, out.middleRows(r.start, 6));
        break;
      case Kind::FrameOrientation:
        angularJacobianProductDerivative(model, data, tasks.linkOf(i), y, out.middleRows(r.start, 3));
        break;
      case Kind::FramePosition:
      case Kind::CenterOfMass: {
        if (tasks.spec(i).kind == Kind::FramePosition) {
          const Frame& fr = model.frame(tasks.frameOf(i));
          const Vec3 p = data.link_pose[static_cast<std::size_t>(fr.link)].act(fr.placement.p);
          pointJacobianProductDerivative(model, data, fr.link, p, y, td.D6.topRows(3));
        } else {
          comJacobianProductDerivative(model, data, y, td.D6.topRows(3));
        }
        const auto& ax = tasks.axes(i);
        for (std::size_t k = 0; k < ax.size(); ++k) out.row(r.start + static_cast<int>(k)) = td.D6.row(ax[k]);
        break;
      }
      case Kind::JointCoordinate:
        out.row(r.start).setZero();
        break;
    }
  }
}

void taskJacobianTransposedProductDerivative(const Model& model, const Data& data, const TaskSpace& tasks,
                                             const Eigen::Ref<const VecX>& z, Eigen::Ref<MatX> out, TaskData& td) {
  (void)td;
  out.setZero();
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto r = tasks.range(i);
    switch (tasks.spec(i).kind) {
      case Kind::FramePose: {
        const Eigen::Matrix<double, 6, 1> z6 = z.segment<6>(r.start);
        frameJacobianTransposedProductDerivative(model, data, tasks.frameOf(i), z6, out, true);
        break;
      }
      case Kind::FrameOrientation:
        angularJacobianTransposedProductDerivative(model, data, tasks.linkOf(i), z.segment<3>(r.start), out, true);
        break;
      case Kind::FramePosition:
      case Kind::CenterOfMass: {
        Vec3 z3 = Vec3::Zero();
        const auto& ax = tasks.axes(i);
        for (std::size_t k = 0; k < ax.size(); ++k) z3[ax[k]] = z[r.start + static_cast<int>(k)];
        if (tasks.spec(i).kind == Kind::FramePosition) {
          const Frame& fr = model.frame(tasks.frameOf(i));
          const Vec3 p = data.link_pose[static_cast<std::size_t>(fr.link)].act(fr.placement.p);
          pointJacobianTransposedProductDerivative(model, data, fr.link, p, z3, out, true);
        } else {
          comJacobianTransposedProductDerivative(model, data, z3, out, true);
        }
        break;
      }
      case Kind::JointCoordinate:
        break;
    }
  }
}

void velocityField(TaskData& td, const Eigen::Ref<const VecX>& w_dot, const Eigen::Ref<const VecX>& u, double alpha,
                   Eigen::Ref<VecX> f) {
  // f = J# w_dot + alpha (u - J# J u)
  td.tm.noalias() = td.J * u;
  td.tm2 = w_dot - alpha * td.tm;
  f.noalias() = td.Jpinv * td.tm2;
  f += alpha * u;
}

namespace {
/// s = G^-1 (w_dot - alpha J u) and f = J^T s + alpha u (== J# w_dot + alpha N u).
void fieldAndMultiplier(TaskData& td, const Eigen::Ref<const VecX>& w_dot, const Eigen::Ref<const VecX>& u,
                        double alpha, Eigen::Ref<VecX> f) {
  td.tm.noalias() = td.J * u;
  td.s = w_dot - alpha * td.tm;
  td.llt.solveInPlace(td.s);
  f.noalias() = td.J.transpose() * td.s;
  f += alpha * u;
}
}  // namespace

void velocityFieldDerivative(const Model& model, Data& data, const TaskSpace& tasks, TaskData& td,
                             const Eigen::Ref<const VecX>& w_dot, const Eigen::Ref<const VecX>& u, double alpha,
                             Eigen::Ref<VecX> f, Eigen::Ref<MatX> df_dq) {
  fieldAndMultiplier(td, w_dot, u, alpha, f);
  td.tn = f;
  // df/dq = N d(J^T s)/dq - J# d(J f)/dq
  taskJacobianTransposedProductDerivative(model, data, tasks, td.s, td.Dn, td);
  taskJacobianProductDerivative(model, data, tasks, td.tn, td.Dm, td);
  df_dq.noalias() = td.N * td.Dn;
  df_dq.noalias() -= td.Jpinv * td.Dm;
}

void velocityFieldAdjoint(const Model& model, Data& data, const TaskSpace& tasks, TaskData& td,
                          const Eigen::Ref<const VecX>& w_dot, const Eigen::Ref<const VecX>& u, double alpha,
                          const Eigen::Ref<const VecX>& lambda, Eigen::Ref<VecX> f, Eigen::Ref<VecX> g) {
  fieldAndMultiplier(td, w_dot, u, alpha, f);
  td.tn = f;
  // From the factor (one solve, O(m nq)), never forming J# or N (O(m nq^2)):
  pseudoinverseTransposeTimes(td, lambda, td.tm2);  // nu = J#^T lambda = G^-1 J lambda
  td.tn2 = lambda;                                  // mu = N lambda = lambda - J^T nu
  td.tn2.noalias() -= td.J.transpose() * td.tm2;
  taskJacobianProductDerivative(model, data, tasks, td.tn2, td.Dm2, td);  // d(J mu)/dq
  taskJacobianProductDerivative(model, data, tasks, td.tn, td.Dm, td);    // d(J f)/dq
  g.noalias() = td.Dm2.transpose() * td.s;
  g.noalias() -= td.Dm.transpose() * td.tm2;
}

}  // namespace overstep::model
