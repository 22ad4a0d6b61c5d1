// Forward kinematics, Jacobians, CoM and Jacobian derivative products.
//
// Notation of the derivative products: for a point p rigidly attached to a link with support
// chain S (root first), column j of its Jacobian is  v_j = w_j x (p - o_j)  (revolute, w_j = a_j)
// or  v_j = a_j  (prismatic, w_j = 0), and the angular column is w_j. Moving joint k rigidly moves
// everything after it, which gives (k, j in S)
//   dv_j/dq_k = w_k x v_j   (k before j),     w_j x v_k   (k == j or k after j)
//   dw_j/dq_k = w_k x w_j   (k before j),     0           otherwise
// and zero for k outside S. The products below are sums of these terms, computed with prefix and
// suffix sums over the chain in O(depth) (O(depth^2) for the transposed product).
#include "overstep/model/kinematics.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace overstep::model {

namespace {

inline Vec3 angularColumn(const Model& model, const Data& data, int j) {
  return model.jointType(j) == JointType::Revolute ? data.joint_axis[static_cast<std::size_t>(j)] : Vec3::Zero();
}

inline Vec3 linearColumn(const Model& model, const Data& data, int j, const Vec3& p) {
  const Vec3& a = data.joint_axis[static_cast<std::size_t>(j)];
  if (model.jointType(j) == JointType::Revolute) return a.cross(p - data.joint_origin[static_cast<std::size_t>(j)]);
  return a;
}

/// out += weight * d(J_p y)/dq (linear rows, 3 x nq) for the point p on `link`.
void addPointProductDerivative(const Model& model, const Data& data, int link, const Vec3& p,
                               const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out, double weight,
                               int row0) {
  const auto& S = model.supportJoints(link);
  const int n = static_cast<int>(S.size());
  // suffix sum of y_j v_j over j strictly after position i: computed by a backward pass.
  Vec3 suffix = Vec3::Zero();
  for (int i = n - 1; i >= 0; --i) {
    const int k = S[static_cast<std::size_t>(i)];
    const Vec3 wk = angularColumn(model, data, k);
    out.block<3, 1>(row0, k) += weight * wk.cross(suffix);
    suffix += y[k] * linearColumn(model, data, k, p);
  }
  // prefix sum of y_j w_j over j up to and including position i.
  Vec3 prefix = Vec3::Zero();
  for (int i = 0; i < n; ++i) {
    const int k = S[static_cast<std::size_t>(i)];
    prefix += y[k] * angularColumn(model, data, k);
    out.block<3, 1>(row0, k) += weight * prefix.cross(linearColumn(model, data, k, p));
  }
}

/// out += weight * d(J_w y)/dq (angular rows, 3 x nq) for `link`.
void addAngularProductDerivative(const Model& model, const Data& data, int link, const Eigen::Ref<const VecX>& y,
                                 Eigen::Ref<MatX> out, double weight, int row0) {
  const auto& S = model.supportJoints(link);
  Vec3 suffix = Vec3::Zero();
  for (int i = static_cast<int>(S.size()) - 1; i >= 0; --i) {
    const int k = S[static_cast<std::size_t>(i)];
    const Vec3 wk = angularColumn(model, data, k);
    out.block<3, 1>(row0, k) += weight * wk.cross(suffix);
    suffix += y[k] * wk;
  }
}

/// out += weight * d(J^T z)/dq (nq x nq) for the point p on `link` with linear weight z_v and
/// angular weight z_w (pass z_w = 0 for a pure point Jacobian).
void addTransposedProductDerivative(const Model& model, const Data& data, int link, const Vec3& p, const Vec3& zv,
                                    const Vec3& zw, Eigen::Ref<MatX> out, double weight) {
  const auto& S = model.supportJoints(link);
  const int n = static_cast<int>(S.size());
  for (int ik = 0; ik < n; ++ik) {
    const int k = S[static_cast<std::size_t>(ik)];
    const Vec3 wk = angularColumn(model, data, k);
    const Vec3 vk = linearColumn(model, data, k, p);
    // j at or before k: z_v . (w_j x v_k)  = w_j . (v_k x z_v)
    const Vec3 vkxz = vk.cross(zv);
    for (int ij = 0; ij <= ik; ++ij) {
      const int j = S[static_cast<std::size_t>(ij)];
      if (model.jointType(j) != JointType::Revolute) continue;
      out(j, k) += weight * data.joint_axis[static_cast<std::size_t>(j)].dot(vkxz);
    }
    if (model.jointType(k) != JointType::Revolute) continue;
    // j after k: z_v . (w_k x v_j) + z_w . (w_k x w_j) = (z_v x w_k) . v_j + (z_w x w_k) . w_j
    const Vec3 zvxw = zv.cross(wk);
    const Vec3 zwxw = zw.cross(wk);
    for (int ij = ik + 1; ij < n; ++ij) {
      const int j = S[static_cast<std::size_t>(ij)];
      double val = zvxw.dot(linearColumn(model, data, j, p));
      if (model.jointType(j) == JointType::Revolute) val += zwxw.dot(data.joint_axis[static_cast<std::size_t>(j)]);
      out(j, k) += weight * val;
    }
  }
}

}  // namespace

void forwardKinematics(const Model& model, Data& data, const Eigen::Ref<const VecX>& q) {
  const int nl = model.nlinks();
  data.q = q;
  data.link_pose[0] = Transform{};
  Mat3 R0;
  for (int l = 1; l < nl; ++l) {
    const int j = l - 1;
    const auto sj = static_cast<std::size_t>(j);
    const Transform& P = data.link_pose[static_cast<std::size_t>(model.parent(l))];
    const Transform& X = model.jointPlacement(j);
    Transform& T = data.link_pose[static_cast<std::size_t>(l)];
    // Joint frame at q = 0: P * X.
    if (model.jointPlacementIsTranslation(j))
      R0 = P.R;
    else
      R0.noalias() = P.R * X.R;
    T.p.noalias() = P.R * X.p;
    T.p += P.p;
    const int kind = model.jointAxisKind(j);
    Vec3& a_world = data.joint_axis[sj];
    if (kind >= 0) {
      const double sign = model.jointAxisSign(j);
      a_world = sign * R0.col(kind);
      if (model.jointType(j) == JointType::Revolute) {
        // Rotation about the local coordinate axis `kind` by sign * q: only two columns change.
        const double s = sign * std::sin(q[j]);
        const double c = std::cos(q[j]);
        const int k1 = (kind + 1) % 3, k2 = (kind + 2) % 3;
        T.R.col(kind) = R0.col(kind);
        T.R.col(k1) = c * R0.col(k1) + s * R0.col(k2);
        T.R.col(k2) = c * R0.col(k2) - s * R0.col(k1);
      } else {
        T.R = R0;
        T.p += q[j] * a_world;
      }
    } else {
      const Vec3& axis = model.jointAxis(j);
      a_world = R0 * axis;
      if (model.jointType(j) == JointType::Revolute) {
        const double s = std::sin(q[j]);
        const double c = std::cos(q[j]);
        // Rodrigues: R0 * (c I + s [a]x + (1 - c) a a^T) = c R0 + s [R0 a]x R0 + (1 - c) (R0 a) a^T
        Mat3 K;
        K.col(0) = a_world.cross(R0.col(0));
        K.col(1) = a_world.cross(R0.col(1));
        K.col(2) = a_world.cross(R0.col(2));
        T.R = c * R0 + s * K + (1.0 - c) * (a_world * axis.transpose());
      } else {
        T.R = R0;
        T.p += q[j] * a_world;
      }
    }
    data.joint_origin[sj] = T.p;
  }
}

void computeJointJacobians(const Model& model, Data& data) {
  for (int j = 0; j < model.nq(); ++j) {
    const auto sj = static_cast<std::size_t>(j);
    const Vec3& a = data.joint_axis[sj];
    if (model.jointType(j) == JointType::Revolute) {
      data.J.block<3, 1>(0, j) = data.joint_origin[sj].cross(a);  // a x (0 - o)
      data.J.block<3, 1>(3, j) = a;
    } else {
      data.J.block<3, 1>(0, j) = a;
      data.J.block<3, 1>(3, j).setZero();
    }
  }
}

void jacobianFromJoints(const Model& model, const Data& data, int link, const Vec3& p_world, Eigen::Ref<MatX> J) {
  J.setZero();
  for (int j : model.supportJoints(link)) {
    const auto w = data.J.block<3, 1>(3, j);
    J.block<3, 1>(0, j) = data.J.block<3, 1>(0, j) + w.cross(p_world);
    J.block<3, 1>(3, j) = w;
  }
}

void updateFramePlacements(const Model& model, Data& data) {
  for (int f = 0; f < model.nframes(); ++f) data.frame_pose[static_cast<std::size_t>(f)] = framePose(model, data, f);
}

Transform framePose(const Model& model, const Data& data, int frame) {
  const Frame& fr = model.frame(frame);
  return data.link_pose[static_cast<std::size_t>(fr.link)] * fr.placement;
}

void pointJacobian(const Model& model, const Data& data, int link, const Vec3& p_world, Eigen::Ref<MatX> J) {
  J.setZero();
  for (int j : model.supportJoints(link)) J.col(j) = linearColumn(model, data, j, p_world);
}

void angularJacobian(const Model& model, const Data& data, int link, Eigen::Ref<MatX> J) {
  J.setZero();
  for (int j : model.supportJoints(link))
    if (model.jointType(j) == JointType::Revolute) J.col(j) = data.joint_axis[static_cast<std::size_t>(j)];
}

namespace {
void sixJacobian(const Model& model, const Data& data, int link, const Vec3& p, Eigen::Ref<MatX> J) {
  J.setZero();
  for (int j : model.supportJoints(link)) {
    const Vec3& a = data.joint_axis[static_cast<std::size_t>(j)];
    if (model.jointType(j) == JointType::Revolute) {
      J.block<3, 1>(0, j) = a.cross(p - data.joint_origin[static_cast<std::size_t>(j)]);
      J.block<3, 1>(3, j) = a;
    } else {
      J.block<3, 1>(0, j) = a;
    }
  }
}
}  // namespace

void linkJacobian(const Model& model, const Data& data, int link, Eigen::Ref<MatX> J) {
  sixJacobian(model, data, link, data.link_pose[static_cast<std::size_t>(link)].p, J);
}

void frameJacobian(const Model& model, const Data& data, int frame, Eigen::Ref<MatX> J) {
  const Frame& fr = model.frame(frame);
  const Vec3 p = data.link_pose[static_cast<std::size_t>(fr.link)].act(fr.placement.p);
  sixJacobian(model, data, fr.link, p, J);
}

const Vec3& centerOfMass(const Model& model, Data& data) {
  const int nl = model.nlinks();
  for (int l = 0; l < nl; ++l) {
    const auto sl = static_cast<std::size_t>(l);
    const Inertia& I = model.inertia(l);
    data.link_com[sl] = data.link_pose[sl].act(I.com);
    data.subtree_mass[sl] = I.mass;
    data.subtree_com[sl] = I.mass * data.link_com[sl];  // mass-weighted sum for now
  }
  for (int l = nl - 1; l > 0; --l) {
    const auto sl = static_cast<std::size_t>(l);
    const auto sp = static_cast<std::size_t>(model.parent(l));
    data.subtree_mass[sp] += data.subtree_mass[sl];
    data.subtree_com[sp] += data.subtree_com[sl];
  }
  for (int l = 0; l < nl; ++l) {
    const auto sl = static_cast<std::size_t>(l);
    if (data.subtree_mass[sl] > 0.0)
      data.subtree_com[sl] /= data.subtree_mass[sl];
    else
      data.subtree_com[sl] = data.link_pose[sl].p;
  }
  data.com = data.subtree_com[0];
  return data.com;
}

void comJacobian(const Model& model, Data& data, Eigen::Ref<MatX> J) {
  centerOfMass(model, data);
  const double M = model.totalMass();
  J.setZero();
  if (M <= 0.0) return;
  for (int j = 0; j < model.nq(); ++j) {
    const auto sl = static_cast<std::size_t>(Model::linkOfJoint(j));
    const double w = data.subtree_mass[sl] / M;
    if (w == 0.0) continue;
    J.col(j) = w * linearColumn(model, data, j, data.subtree_com[sl]);
  }
}

// ---- derivative products ----

void pointJacobianProductDerivative(const Model& model, const Data& data, int link, const Vec3& p_world,
                                    const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out, bool accumulate) {
  if (!accumulate) out.setZero();
  addPointProductDerivative(model, data, link, p_world, y, out, 1.0, 0);
}

void pointJacobianTransposedProductDerivative(const Model& model, const Data& data, int link, const Vec3& p_world,
                                              const Vec3& z, Eigen::Ref<MatX> out, bool accumulate) {
  if (!accumulate) out.setZero();
  addTransposedProductDerivative(model, data, link, p_world, z, Vec3::Zero(), out, 1.0);
}

void frameJacobianProductDerivative(const Model& model, const Data& data, int frame, const Eigen::Ref<const VecX>& y,
                                    Eigen::Ref<MatX> out, bool accumulate) {
  if (!accumulate) out.setZero();
  const Frame& fr = model.frame(frame);
  const Vec3 p = data.link_pose[static_cast<std::size_t>(fr.link)].act(fr.placement.p);
  addPointProductDerivative(model, data, fr.link, p, y, out, 1.0, 0);
  addAngularProductDerivative(model, data, fr.link, y, out, 1.0, 3);
}

void frameJacobianTransposedProductDerivative(const Model& model, const Data& data, int frame,
                                              const Eigen::Matrix<double, 6, 1>& z, Eigen::Ref<MatX> out,
                                              bool accumulate) {
  if (!accumulate) out.setZero();
  const Frame& fr = model.frame(frame);
  const Vec3 p = data.link_pose[static_cast<std::size_t>(fr.link)].act(fr.placement.p);
  addTransposedProductDerivative(model, data, fr.link, p, z.head<3>(), z.tail<3>(), out, 1.0);
}

void angularJacobianProductDerivative(const Model& model, const Data& data, int link, const Eigen::Ref<const VecX>& y,
                                      Eigen::Ref<MatX> out, bool accumulate) {
  if (!accumulate) out.setZero();
  addAngularProductDerivative(model, data, link, y, out, 1.0, 0);
}

void angularJacobianTransposedProductDerivative(const Model& model, const Data& data, int link, const Vec3& z,
                                                Eigen::Ref<MatX> out, bool accumulate) {
  if (!accumulate) out.setZero();
  addTransposedProductDerivative(model, data, link, Vec3::Zero(), Vec3::Zero(), z, out, 1.0);
}

void comJacobianProductDerivative(const Model& model, Data& data, const Eigen::Ref<const VecX>& y,
                                  Eigen::Ref<MatX> out, bool accumulate) {
  if (!accumulate) out.setZero();
  const double M = model.totalMass();
  if (M <= 0.0) return;
  // M J_com y = Σ_i y_i g_i with g_i = m_i v_i(c_i), m_i and c_i the mass and CoM of the subtree
  // joint i moves (link i + 1 and below). Moving joint k rotates that subtree about w_k, so
  //   M ∂(J_com y)/∂q_k = w_k × H_k + Ω_k × g_k,
  // H_k = Σ y_i g_i over the joints strictly below k (bottom-up sums), Ω_k = Σ y_i w_i over k and
  // the joints above it (top-down sums): O(links), where summing the links' point derivatives one
  // by one was O(links × depth).
  const int nq = model.nq();
  Matrix3X& H = data.tmp3;
  Matrix3X& W = data.tmp3b;
  H.setZero();
  for (int j = 0; j < nq; ++j) {
    const int pj = Model::jointOfLink(model.parent(Model::linkOfJoint(j)));  // -1: the parent is the root
    W.col(j) = y[j] * angularColumn(model, data, j);
    if (pj >= 0) W.col(j) += W.col(pj);
  }
  for (int j = nq - 1; j >= 0; --j) {
    const auto l = static_cast<std::size_t>(Model::linkOfJoint(j));
    const Vec3 g = data.subtree_mass[l] * linearColumn(model, data, j, data.subtree_com[l]);
    out.col(j) += (angularColumn(model, data, j).cross(Vec3(H.col(j))) + Vec3(W.col(j)).cross(g)) / M;
    const int pj = Model::jointOfLink(model.parent(static_cast<int>(l)));
    if (pj >= 0) {
      H.col(pj) += H.col(j);
      H.col(pj) += y[j] * g;
    }
  }
}

void comJacobianTransposedProductDerivative(const Model& model, const Data& data, const Vec3& z, Eigen::Ref<MatX> out,
                                            bool accumulate) {
  if (!accumulate) out.setZero();
  const double M = model.totalMass();
  if (M <= 0.0) return;
  for (int l = 1; l < model.nlinks(); ++l) {
    const double m = model.inertia(l).mass;
    if (m <= 0.0) continue;
    addTransposedProductDerivative(model, data, l, data.link_com[static_cast<std::size_t>(l)], z, Vec3::Zero(), out,
                                   m / M);
  }
}

// ---- SO(3) ----

Vec3 log3(const Mat3& R) {
  const Eigen::AngleAxisd aa(Eigen::Quaterniond(R).normalized());
  double angle = aa.angle();
  Vec3 axis = aa.axis();
  if (angle > M_PI) {
    angle = 2.0 * M_PI - angle;
    axis = -axis;
  }
  return angle * axis;
}

Mat3 exp3(const Vec3& w) {
  const double t = w.norm();
  if (t < 1e-12) {
    Mat3 K;
    K << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
    return Mat3::Identity() + K;
  }
  return Eigen::AngleAxisd(t, w / t).toRotationMatrix();
}

Mat3 rpyToMatrix(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3::UnitY()) *
          Eigen::AngleAxisd(roll, Vec3::UnitX()))
      .toRotationMatrix();
}

Vec3 matrixToRpy(const Mat3& R) {
  const double pitch = std::atan2(-R(2, 0), std::sqrt(R(0, 0) * R(0, 0) + R(1, 0) * R(1, 0)));
  const double roll = std::atan2(R(2, 1), R(2, 2));
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  return Vec3(roll, pitch, yaw);
}

}  // namespace overstep::model
