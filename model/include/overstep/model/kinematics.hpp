#pragma once
// Kinematics as free functions over (Model, Data): forward kinematics, geometric Jacobians of
// points, links and frames, centre of mass and its Jacobian, and the derivative products of
// Jacobians with vectors (paper App. B, eqs. 31-33) without forming the nq x nq x m tensor.
//
// Conventions: all Jacobians are world-aligned; 6-row Jacobians have the linear rows first
// (velocity of the frame origin), then the angular rows (angular velocity in world axes).
// Every function taking Data needs forwardKinematics(model, data, q) to have run for the q of
// interest. No function here allocates; outputs are Eigen::Ref of the documented size and are
// overwritten (unless `accumulate` is true, then the result is added).
#include <Eigen/Core>

#include "overstep/model/robot.hpp"

namespace overstep::model {

/// World pose of every link, world axis and origin of every joint (data.link_pose,
/// data.joint_axis, data.joint_origin). q.size() == model.nq().
void forwardKinematics(const Model& model, Data& data, const Eigen::Ref<const VecX>& q);

/// data.J: the world-frame twist of every joint (see Data::J), one 6 x nq matrix from which the
/// Jacobian of every link, frame and point follows (Pinocchio's computeJointJacobians). Needs
/// forwardKinematics.
void computeJointJacobians(const Model& model, Data& data);

/// Jacobian (6 x nq, linear rows first) of the point p_world rigidly attached to `link`, assembled
/// from data.J (after computeJointJacobians): column j = (v_j + w_j x p, w_j) for j in the support.
void jacobianFromJoints(const Model& model, const Data& data, int link, const Vec3& p_world, Eigen::Ref<MatX> J);

/// data.frame_pose for every frame (after forwardKinematics).
void updateFramePlacements(const Model& model, Data& data);

/// World pose of one frame, from data.link_pose (after forwardKinematics).
Transform framePose(const Model& model, const Data& data, int frame);

/// Jacobian (3 x nq) of the velocity of a point rigidly attached to `link`, currently at world
/// position p_world. Columns of joints that do not move the link are zero.
void pointJacobian(const Model& model, const Data& data, int link, const Vec3& p_world,
                   Eigen::Ref<MatX> J);

/// Jacobian (6 x nq) of the origin of `link` (linear rows) and its angular velocity.
void linkJacobian(const Model& model, const Data& data, int link, Eigen::Ref<MatX> J);

/// Jacobian (6 x nq) of the origin of frame `frame` (linear rows) and its angular velocity.
void frameJacobian(const Model& model, const Data& data, int frame, Eigen::Ref<MatX> J);

/// Angular-velocity Jacobian (3 x nq) of a link (= rows 3..5 of linkJacobian).
void angularJacobian(const Model& model, const Data& data, int link, Eigen::Ref<MatX> J);

/// Whole-body centre of mass in world coordinates; also fills data.link_com, data.subtree_com,
/// data.subtree_mass and data.com.
const Vec3& centerOfMass(const Model& model, Data& data);

/// CoM Jacobian (3 x nq): d(com)/dq. Calls centerOfMass itself.
void comJacobian(const Model& model, Data& data, Eigen::Ref<MatX> J);

// ---------------------------------------------------------------------------------------------
// Derivative products. With J(q) the Jacobian of a point/frame/CoM and fixed vectors y in R^nq,
// z in R^m (m = 3 or 6):
//   *ProductDerivative:           out (m x nq)  = d(J(q) y)/dq,    out.col(k) = (dJ/dq_k) y
//   *TransposedProductDerivative: out (nq x nq) = d(J(q)^T z)/dq,  out.col(k) = (dJ/dq_k)^T z
// Points are rigidly attached to their link (they move with q). Cost O(depth) resp. O(depth^2).
// ---------------------------------------------------------------------------------------------

void pointJacobianProductDerivative(const Model& model, const Data& data, int link,
                                    const Vec3& p_world, const Eigen::Ref<const VecX>& y,
                                    Eigen::Ref<MatX> out, bool accumulate = false);
void pointJacobianTransposedProductDerivative(const Model& model, const Data& data, int link,
                                              const Vec3& p_world, const Vec3& z,
                                              Eigen::Ref<MatX> out, bool accumulate = false);

/// 6-row frame Jacobian (linear rows first): out is 6 x nq.
void frameJacobianProductDerivative(const Model& model, const Data& data, int frame,
                                    const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out,
                                    bool accumulate = false);
/// z = (z_linear, z_angular).
void frameJacobianTransposedProductDerivative(const Model& model, const Data& data, int frame,
                                              const Eigen::Matrix<double, 6, 1>& z,
                                              Eigen::Ref<MatX> out, bool accumulate = false);

/// Angular rows only (3 x nq resp. nq x nq), for orientation tasks.
void angularJacobianProductDerivative(const Model& model, const Data& data, int link,
                                      const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out,
                                      bool accumulate = false);
void angularJacobianTransposedProductDerivative(const Model& model, const Data& data, int link,
                                                const Vec3& z, Eigen::Ref<MatX> out,
                                                bool accumulate = false);

/// CoM Jacobian. Needs centerOfMass (or comJacobian) to have run after forwardKinematics.
/// d(J_com y)/dq in O(links) from the subtree masses and CoMs (uses data.tmp3, data.tmp3b).
void comJacobianProductDerivative(const Model& model, Data& data,
                                  const Eigen::Ref<const VecX>& y, Eigen::Ref<MatX> out,
                                  bool accumulate = false);
void comJacobianTransposedProductDerivative(const Model& model, const Data& data, const Vec3& z,
                                            Eigen::Ref<MatX> out, bool accumulate = false);

// ---------------------------------------------------------------------------------------------
// Rotation helpers (SO(3)).
// ---------------------------------------------------------------------------------------------

/// Rotation log map: the rotation vector w (axis * angle, |w| <= pi) with exp(w) == R.
Vec3 log3(const Mat3& R);
/// Rotation exp map (Rodrigues).
Mat3 exp3(const Vec3& w);
/// R = Rz(yaw) * Ry(pitch) * Rx(roll) (URDF rpy convention).
Mat3 rpyToMatrix(double roll, double pitch, double yaw);
/// Inverse of rpyToMatrix: (roll, pitch, yaw), pitch in [-pi/2, pi/2].
Vec3 matrixToRpy(const Mat3& R);

}  // namespace overstep::model
