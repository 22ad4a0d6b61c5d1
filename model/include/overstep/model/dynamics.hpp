#pragma once
// Dynamics as free functions over (Model, Data): link velocities, centroidal momentum and its
// matrix, recursive Newton-Euler inverse dynamics and the net ground wrench of a motion (for the
// multi-body ZMP). No function allocates after Data construction.
//
// Spatial vectors inside Data are world-aligned and taken at the world origin, angular part
// first: motion [omega; v_O], force [n_O; f]. The public results below use the conventions of
// each function's comment.
#include <Eigen/Core>

#include "overstep/model/robot.hpp"

namespace overstep::model {

using Vector6 = Eigen::Matrix<double, 6, 1>;

/// A force and a moment. `moment` is taken about the world origin unless stated otherwise.
struct Wrench {
  Vec3 force = Vec3::Zero();
  Vec3 moment = Vec3::Zero();
};

/// Link spatial velocities data.v ([omega; velocity of the point at the world origin]) for joint
/// velocities v. Needs forwardKinematics.
void linkVelocities(const Model& model, Data& data, const Eigen::Ref<const VecX>& v);

/// Centroidal momentum h = (linear momentum; angular momentum about the CoM), summed body by
/// body from the link velocities (independent of centroidalMomentumMatrix; used to check it).
/// Needs forwardKinematics; computes the CoM and link velocities itself.
Vector6 centroidalMomentum(const Model& model, Data& data, const Eigen::Ref<const VecX>& v);

/// Centroidal momentum matrix A (6 x nq): h = A(q) v, rows linear momentum then angular momentum
/// about the CoM (world axes). The linear rows equal totalMass * comJacobian. Needs
/// forwardKinematics; computes CoM and composite inertias itself (data.subtree_*).
/// `com_current`: centerOfMass has already run after the last forwardKinematics (e.g. through
/// taskJacobian), so data.com / link_com / subtree_* are reused instead of recomputed.
void centroidalMomentumMatrix(const Model& model, Data& data, Eigen::Ref<MatX> A, bool com_current = false);

/// ∂(A(q) v)/∂q at fixed v (6 x nq, rows as centroidalMomentumMatrix: linear momentum, then
/// angular momentum about the CoM): the derivative of the centroidal momentum with respect to the
/// configuration, analytic and O(nlinks). Needs forwardKinematics and centroidalMomentumMatrix at
/// the same q (reads data.link_com, com and the subtree_* fields); overwrites data.v and data.f
/// (scratch). Moving joint k by δ moves its subtree rigidly along the joint twist S_k, so with H_O
/// the momentum about the world origin, H_k that of joint k's subtree, I_k its composite spatial
/// inertia and V_λ the velocity of joint k's parent link:
///   ∂H_O/∂q_k = S_k ×* H_k − I_k (S_k × V_λ),   h_G = L_O − c × p,   ∂c/∂q_k = comJacobian col k.
void centroidalMomentumDerivative(const Model& model, Data& data, const Eigen::Ref<const VecX>& v,
                                  Eigen::Ref<MatX> dh_dq);

/// Inverse dynamics by recursive Newton-Euler: tau = M(q) a + C(q, v) v + g(q) for gravity
/// `gravity` (world). With a floating base the first six entries are the generalized forces of
/// the virtual joints (forces along world x, y, z and torques about the yaw/pitch/roll axes) that
/// an external agent would have to apply at the root. Runs forwardKinematics(q) itself. The
/// returned reference is data.tau.
const VecX& rnea(const Model& model, Data& data, const Eigen::Ref<const VecX>& q,
                 const Eigen::Ref<const VecX>& v, const Eigen::Ref<const VecX>& a,
                 const Vec3& gravity);
/// rnea with model.gravity().
const VecX& rnea(const Model& model, Data& data, const Eigen::Ref<const VecX>& q,
                 const Eigen::Ref<const VecX>& v, const Eigen::Ref<const VecX>& a);

/// The net external wrench (force, moment about the world origin) the environment (the ground)
/// must apply to the robot so that it moves with (q, v, a) under model.gravity(): the rate of
/// change of the total momentum minus the gravity wrench. Runs forwardKinematics(q) itself.
Wrench contactWrench(const Model& model, Data& data, const Eigen::Ref<const VecX>& q,
                     const Eigen::Ref<const VecX>& v, const Eigen::Ref<const VecX>& a);

/// Zero-moment point of a ground wrench on the horizontal plane z = ground_z: the point where the
/// horizontal moment components vanish. Returns false (zmp untouched) when force.z() <= min_fz.
bool zmpFromWrench(const Wrench& w, double ground_z, Vec3& zmp, double min_fz = 1e-6);

}  // namespace overstep::model
