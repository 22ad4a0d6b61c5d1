// Link velocities, centroidal momentum (matrix), RNEA and the ground wrench.
//
// Spatial algebra in world coordinates at the world origin (Featherstone), angular part first:
//   motion  V = [w; v_O],  force F = [n_O; f]
//   V x  U  = [w x u_w;  w x u_v + v x u_w]
//   V x* F  = [w x n + v x f;  w x f]
//   I(V) for a body (mass m, world CoM c, world inertia Ic about c):
//     p = m (v_O + w x c),  L_O = Ic w + c x p  ->  I(V) = [L_O; p]
#include "overstep/model/dynamics.hpp"

#include <Eigen/Geometry>

#include "overstep/model/kinematics.hpp"

namespace overstep::model {

namespace {

inline Vector6 jointMotion(const Model& model, const Data& data, int j) {
  Vector6 S;
  const Vec3& a = data.joint_axis[static_cast<std::size_t>(j)];
  if (model.jointType(j) == JointType::Revolute) {
    S.head<3>() = a;
    S.tail<3>() = data.joint_origin[static_cast<std::size_t>(j)].cross(a);
  } else {
    S.head<3>().setZero();
    S.tail<3>() = a;
  }
  return S;
}

inline Vector6 crossMotion(const Vector6& V, const Vector6& U) {
  Vector6 r;
  r.head<3>() = V.head<3>().cross(U.head<3>());
  r.tail<3>() = V.head<3>().cross(U.tail<3>()) + V.tail<3>().cross(U.head<3>());
  return r;
}

inline Vector6 crossForce(const Vector6& V, const Vector6& F) {
  Vector6 r;
  r.head<3>() = V.head<3>().cross(F.head<3>()) + V.tail<3>().cross(F.tail<3>());
  r.tail<3>() = V.head<3>().cross(F.tail<3>());
  return r;
}

inline Vector6 inertiaTimes(double m, const Vec3& c, const Mat3& Ic, const Vector6& V) {
  Vector6 r;
  const Vec3 p = m * (V.tail<3>() + V.head<3>().cross(c));
  r.head<3>() = Ic * V.head<3>() + c.cross(p);
  r.tail<3>() = p;
  return r;
}

inline Mat3 worldInertia(const Model& model, const Data& data, int l) {
  const Mat3& R = data.link_pose[static_cast<std::size_t>(l)].R;
  return R * model.inertia(l).rotational * R.transpose();
}

inline Mat3 parallelAxis(double m, const Vec3& r) {
  return m * (r.squaredNorm() * Mat3::Identity() - r * r.transpose());
}

/// Forward pass (velocities, accelerations with gravity folded into a[0]) and body forces, then
/// the backward pass accumulating the forces towards the root. Needs forwardKinematics.
void newtonEuler(const Model& model, Data& data, const Eigen::Ref<const VecX>& v, const Eigen::Ref<const VecX>& a,
                 const Vec3& gravity) {
  const int nl = model.nlinks();
  data.v[0].setZero();
  data.a[0].head<3>().setZero();
  data.a[0].tail<3>() = -gravity;
  for (int l = 0; l < nl; ++l) {
    const auto sl = static_cast<std::size_t>(l);
    if (l > 0) {
      const int j = l - 1;
      const auto sp = static_cast<std::size_t>(model.parent(l));
      const Vector6 S = jointMotion(model, data, j);
      data.v[sl] = data.v[sp] + S * v[j];
      data.a[sl] = data.a[sp] + S * a[j] + crossMotion(data.v[sl], S) * v[j];
    }
    const Inertia& I = model.inertia(l);
    if (I.mass > 0.0) {
      const Vec3 c = data.link_pose[sl].act(I.com);
      const Mat3 Ic = worldInertia(model, data, l);
      data.f[sl] = inertiaTimes(I.mass, c, Ic, data.a[sl]) +
                   crossForce(data.v[sl], inertiaTimes(I.mass, c, Ic, data.v[sl]));
    } else {
      data.f[sl].setZero();
    }
  }
  for (int l = nl - 1; l > 0; --l) {
    const auto sl = static_cast<std::size_t>(l);
    const int j = l - 1;
    data.tau[j] = jointMotion(model, data, j).dot(data.f[sl]);
    data.f[static_cast<std::size_t>(model.parent(l))] += data.f[sl];
  }
}

}  // namespace

void linkVelocities(const Model& model, Data& data, const Eigen::Ref<const VecX>& v) {
  data.v[0].setZero();
  for (int l = 1; l < model.nlinks(); ++l) {
    const int j = l - 1;
    data.v[static_cast<std::size_t>(l)] =
        data.v[static_cast<std::size_t>(model.parent(l))] + jointMotion(model, data, j) * v[j];
  }
}

Vector6 centroidalMomentum(const Model& model, Data& data, const Eigen::Ref<const VecX>& v) {
  const Vec3& com = centerOfMass(model, data);
  linkVelocities(model, data, v);
  Vec3 p = Vec3::Zero();
  Vec3 L = Vec3::Zero();
  for (int l = 0; l < model.nlinks(); ++l) {
    const auto sl = static_cast<std::size_t>(l);
    const double m = model.inertia(l).mass;
    if (m <= 0.0) continue;
    const Vec3 w = data.v[sl].head<3>();
    const Vec3& c = data.link_com[sl];
    const Vec3 vc = data.v[sl].tail<3>() + w.cross(c);  // velocity of the body's CoM
    p += m * vc;
    L += worldInertia(model, data, l) * w + m * (c - com).cross(vc);
  }
  Vector6 h;
  h.head<3>() = p;
  h.tail<3>() = L;
  return h;
}

void centroidalMomentumMatrix(const Model& model, Data& data, Eigen::Ref<MatX> A, bool com_current) {
  const Vec3& com = com_current ? data.com : centerOfMass(model, data);
  const int nl = model.nlinks();
  // Composite inertia of each subtree about the whole-body CoM, then about the subtree CoM.
  for (int l = 0; l < nl; ++l) {
    const auto sl = static_cast<std::size_t>(l);
    const double m = model.inertia(l).mass;
    if (m > 0.0)
      data.subtree_inertia[sl] = worldInertia(model, data, l) + parallelAxis(m, data.link_com[sl] - com);
    else
      data.subtree_inertia[sl].setZero();
  }
  for (int l = nl - 1; l > 0; --l)
    data.subtree_inertia[static_cast<std::size_t>(model.parent(l))] += data.subtree_inertia[static_cast<std::size_t>(l)];
  for (int l = 0; l < nl; ++l) {
    const auto sl = static_cast<std::size_t>(l);
    data.subtree_inertia[sl] -= parallelAxis(data.subtree_mass[sl], data.subtree_com[sl] - com);
  }
  A.setZero();
  for (int j = 0; j < model.nq(); ++j) {
    const auto sl = static_cast<std::size_t>(Model::linkOfJoint(j));
    const double ms = data.subtree_mass[sl];
    const Vec3& cs = data.subtree_com[sl];
    const Vec3& a = data.joint_axis[static_cast<std::size_t>(j)];
    if (model.jointType(j) == JointType::Revolute) {
      const Vec3 vcs = a.cross(cs - data.joint_origin[static_cast<std::size_t>(j)]);
      A.block<3, 1>(0, j) = ms * vcs;
      A.block<3, 1>(3, j) = data.subtree_inertia[sl] * a + ms * (cs - com).cross(vcs);
    } else {
      A.block<3, 1>(0, j) = ms * a;
      A.block<3, 1>(3, j) = ms * (cs - com).cross(a);
    }
  }
}

void centroidalMomentumDerivative(const Model& model, Data& data, const Eigen::Ref<const VecX>& v,
                                  Eigen::Ref<MatX> D) {
  const int nl = model.nlinks();
  linkVelocities(model, data, v);
  // Body momenta I_l V_l about the world origin, accumulated into subtree momenta (data.f).
  for (int l = 0; l < nl; ++l) {
    const auto sl = static_cast<std::size_t>(l);
    const double m = model.inertia(l).mass;
    if (m > 0.0)
      data.f[sl] = inertiaTimes(m, data.link_com[sl], worldInertia(model, data, l), data.v[sl]);
    else
      data.f[sl].setZero();
  }
  for (int l = nl - 1; l > 0; --l) data.f[static_cast<std::size_t>(model.parent(l))] += data.f[static_cast<std::size_t>(l)];
  const Vec3 p = data.f[0].tail<3>();
  const Vec3& com = data.com;
  const double M = data.subtree_mass[0];
  for (int j = 0; j < model.nq(); ++j) {
    const int l = Model::linkOfJoint(j);
    const auto sl = static_cast<std::size_t>(l);
    const Vector6 S = jointMotion(model, data, j);
    const double ms = data.subtree_mass[sl];
    const Vec3& cs = data.subtree_com[sl];
    const Vector6 dH = crossForce(S, data.f[sl]) -
                       inertiaTimes(ms, cs, data.subtree_inertia[sl],
                                    crossMotion(S, data.v[static_cast<std::size_t>(model.parent(l))]));
    const Vec3 dc = M > 0.0 ? Vec3((ms / M) * (S.tail<3>() + S.head<3>().cross(cs))) : Vec3::Zero();
    D.block<3, 1>(0, j) = dH.tail<3>();
    D.block<3, 1>(3, j) = dH.head<3>() - dc.cross(p) - com.cross(dH.tail<3>());
  }
}

const VecX& rnea(const Model& model, Data& data, const Eigen::Ref<const VecX>& q, const Eigen::Ref<const VecX>& v,
                 const Eigen::Ref<const VecX>& a, const Vec3& gravity) {
  forwardKinematics(model, data, q);
  newtonEuler(model, data, v, a, gravity);
  return data.tau;
}

const VecX& rnea(const Model& model, Data& data, const Eigen::Ref<const VecX>& q, const Eigen::Ref<const VecX>& v,
                 const Eigen::Ref<const VecX>& a) {
  return rnea(model, data, q, v, a, model.gravity());
}

Wrench contactWrench(const Model& model, Data& data, const Eigen::Ref<const VecX>& q, const Eigen::Ref<const VecX>& v,
                     const Eigen::Ref<const VecX>& a) {
  forwardKinematics(model, data, q);
  newtonEuler(model, data, v, a, model.gravity());
  // After the backward pass data.f[0] is the sum of all body forces (momentum rate minus gravity).
  Wrench w;
  w.moment = data.f[0].head<3>();
  w.force = data.f[0].tail<3>();
  return w;
}

bool zmpFromWrench(const Wrench& w, double ground_z, Vec3& zmp, double min_fz) {
  const double fz = w.force.z();
  if (!(fz > min_fz)) return false;
  // Moment about p = (x, y, h): M_p = M_O - p x F; require M_p.x = M_p.y = 0.
  zmp.x() = (ground_z * w.force.x() - w.moment.y()) / fz;
  zmp.y() = (w.moment.x() + ground_z * w.force.y()) / fz;
  zmp.z() = ground_z;
  return true;
}

}  // namespace overstep::model
