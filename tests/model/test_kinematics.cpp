// Forward kinematics, Jacobians, CoM Jacobian and the Jacobian derivative products, all checked
// against central finite differences on random configurations (relative error <= 1e-6).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;

namespace {

constexpr double kH = 1e-6;
constexpr double kTol = 1e-6;

/// Random configuration inside the limits (unlimited base joints: position +-1 m, angles +-pi).
om::VecX randomQ(const om::Model& m, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  om::VecX q(m.nq());
  for (int j = 0; j < m.nq(); ++j) {
    double lo = m.qLower()[j], hi = m.qUpper()[j];
    if (!std::isfinite(lo) || !std::isfinite(hi)) {
      const double r = m.jointType(j) == om::JointType::Prismatic ? 1.0 : 3.0;
      lo = -r;
      hi = r;
    }
    q[j] = lo + (hi - lo) * u(rng);
  }
  return q;
}

double relErr(const om::MatX& a, const om::MatX& b) { return (a - b).norm() / std::max(1.0, b.norm()); }

struct Robots : ::testing::TestWithParam<const char*> {};

om::Vec3 pointOn(const om::Model& m, om::Data& d, const om::VecX& q, int link, const om::Vec3& local) {
  om::forwardKinematics(m, d, q);
  return d.link_pose[static_cast<std::size_t>(link)].act(local);
}

om::Mat3 rotOf(const om::Model& m, om::Data& d, const om::VecX& q, int link) {
  om::forwardKinematics(m, d, q);
  return d.link_pose[static_cast<std::size_t>(link)].R;
}

}  // namespace

TEST_P(Robots, FramePoseMatchesChainProduct) {
  // Independent FK: compose placement * joint motion with Eigen's AngleAxis along the support chain.
  const om::Model m = om::loadRobot(GetParam());
  om::Data d(m);
  std::mt19937 rng(1);
  for (int trial = 0; trial < 5; ++trial) {
    const om::VecX q = randomQ(m, rng);
    om::forwardKinematics(m, d, q);
    for (int l = 1; l < m.nlinks(); ++l) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      for (int j : m.supportJoints(l)) {
        Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
        X.linear() = m.jointPlacement(j).R;
        X.translation() = m.jointPlacement(j).p;
        Eigen::Isometry3d Mj = Eigen::Isometry3d::Identity();
        if (m.jointType(j) == om::JointType::Revolute)
          Mj.linear() = Eigen::AngleAxisd(q[j], m.jointAxis(j)).toRotationMatrix();
        else
          Mj.translation() = q[j] * m.jointAxis(j);
        T = T * X * Mj;
      }
      const auto& P = d.link_pose[static_cast<std::size_t>(l)];
      EXPECT_LT((P.R - T.linear()).norm(), 1e-12) << m.linkName(l);
      EXPECT_LT((P.p - T.translation()).norm(), 1e-12) << m.linkName(l);
    }
  }
}

TEST_P(Robots, PointAndFrameJacobiansMatchFiniteDifferences) {
  const om::Model m = om::loadRobot(GetParam());
  om::Data d(m), dfd(m);
  std::mt19937 rng(2);
  const int nq = m.nq();
  om::MatX J6(6, nq), J3(3, nq), Jfd(6, nq);
  for (int trial = 0; trial < 4; ++trial) {
    const om::VecX q = randomQ(m, rng);
    om::forwardKinematics(m, d, q);
    for (int f = 0; f < m.nframes(); ++f) {
      const om::Frame& fr = m.frame(f);
      const om::Vec3 local = fr.placement.p + om::Vec3(0.03, -0.02, 0.05);  // a point off the frame
      om::frameJacobian(m, d, f, J6);
      const om::Vec3 pw = d.link_pose[static_cast<std::size_t>(fr.link)].act(local);
      om::pointJacobian(m, d, fr.link, pw, J3);
      om::MatX J3fd(3, nq);
      for (int k = 0; k < nq; ++k) {
        om::VecX qp = q, qm = q;
        qp[k] += kH;
        qm[k] -= kH;
        J3fd.col(k) = (pointOn(m, dfd, qp, fr.link, local) - pointOn(m, dfd, qm, fr.link, local)) / (2 * kH);
        Jfd.block<3, 1>(0, k) =
            (pointOn(m, dfd, qp, fr.link, fr.placement.p) - pointOn(m, dfd, qm, fr.link, fr.placement.p)) / (2 * kH);
        Jfd.block<3, 1>(3, k) = om::log3(rotOf(m, dfd, qp, fr.link) * rotOf(m, dfd, qm, fr.link).transpose()) / (2 * kH);
      }
      EXPECT_LT(relErr(J3, J3fd), kTol) << fr.name;
      EXPECT_LT(relErr(J6, Jfd), kTol) << fr.name;
      // linkJacobian == frameJacobian of the link's own frame; angularJacobian == angular rows.
      om::MatX JL(6, nq), JA(3, nq);
      om::linkJacobian(m, d, fr.link, JL);
      om::angularJacobian(m, d, fr.link, JA);
      EXPECT_LT((JL.bottomRows(3) - J6.bottomRows(3)).norm(), 1e-14);
      EXPECT_LT((JA - J6.bottomRows(3)).norm(), 1e-14);
      // The same from the joint Jacobians (computeJointJacobians + jacobianFromJoints).
      om::computeJointJacobians(m, d);
      om::MatX JJ(6, nq);
      om::jacobianFromJoints(m, d, fr.link, pw, JJ);
      EXPECT_LT((JJ.topRows(3) - J3).norm(), 1e-12) << fr.name;
      EXPECT_LT((JJ.bottomRows(3) - J6.bottomRows(3)).norm(), 1e-14) << fr.name;
    }
  }
}

TEST_P(Robots, ComJacobianMatchesFiniteDifferences) {
  const om::Model m = om::loadRobot(GetParam());
  om::Data d(m), dfd(m);
  std::mt19937 rng(3);
  const int nq = m.nq();
  om::MatX Jc(3, nq), Jfd(3, nq);
  for (int trial = 0; trial < 5; ++trial) {
    const om::VecX q = randomQ(m, rng);
    om::forwardKinematics(m, d, q);
    om::comJacobian(m, d, Jc);
    // CoM computed independently: sum of link CoMs.
    om::Vec3 c = om::Vec3::Zero();
    for (int l = 0; l < m.nlinks(); ++l) c += m.inertia(l).mass * d.link_pose[static_cast<std::size_t>(l)].act(m.inertia(l).com);
    EXPECT_LT((c / m.totalMass() - d.com).norm(), 1e-12);
    for (int k = 0; k < nq; ++k) {
      om::VecX qp = q, qm = q;
      qp[k] += kH;
      qm[k] -= kH;
      om::forwardKinematics(m, dfd, qp);
      const om::Vec3 cp = om::centerOfMass(m, dfd);
      om::forwardKinematics(m, dfd, qm);
      const om::Vec3 cm = om::centerOfMass(m, dfd);
      Jfd.col(k) = (cp - cm) / (2 * kH);
    }
    EXPECT_LT(relErr(Jc, Jfd), kTol);
  }
}

TEST_P(Robots, JacobianProductDerivativesMatchFiniteDifferences) {
  const om::Model m = om::loadRobot(GetParam());
  om::Data d(m), dfd(m);
  std::mt19937 rng(4);
  std::normal_distribution<double> n01;
  const int nq = m.nq();
  om::MatX out6(6, nq), out3(3, nq), outN(nq, nq), J6(6, nq), J3(3, nq);
  for (int trial = 0; trial < 3; ++trial) {
    const om::VecX q = randomQ(m, rng);
    om::VecX y(nq);
    for (int i = 0; i < nq; ++i) y[i] = n01(rng);
    Eigen::Matrix<double, 6, 1> z;
    for (int i = 0; i < 6; ++i) z[i] = n01(rng);
    om::forwardKinematics(m, d, q);
    om::centerOfMass(m, d);
    // frames (6 rows), points (3 rows), angular (3 rows)
    for (int f = 0; f < m.nframes(); ++f) {
      const om::Frame& fr = m.frame(f);
      const om::Vec3 local = fr.placement.p + om::Vec3(-0.04, 0.01, 0.02);
      const om::Vec3 pw = d.link_pose[static_cast<std::size_t>(fr.link)].act(local);
      om::MatX fd6(6, nq), fd3(3, nq), fdA(3, nq), fdN6(nq, nq), fdN3(nq, nq), fdNA(nq, nq);
      for (int k = 0; k < nq; ++k) {
        om::VecX qp = q, qm = q;
        qp[k] += kH;
        qm[k] -= kH;
        om::Matrix6X Jp6(6, nq), Jm6(6, nq);
        om::MatX Jp3(3, nq), Jm3(3, nq);
        om::forwardKinematics(m, dfd, qp);
        om::frameJacobian(m, dfd, f, Jp6);
        om::pointJacobian(m, dfd, fr.link, dfd.link_pose[static_cast<std::size_t>(fr.link)].act(local), Jp3);
        om::forwardKinematics(m, dfd, qm);
        om::frameJacobian(m, dfd, f, Jm6);
        om::pointJacobian(m, dfd, fr.link, dfd.link_pose[static_cast<std::size_t>(fr.link)].act(local), Jm3);
        const om::MatX dJ6 = (Jp6 - Jm6) / (2 * kH);
        const om::MatX dJ3 = (Jp3 - Jm3) / (2 * kH);
        fd6.col(k) = dJ6 * y;
        fd3.col(k) = dJ3 * y;
        fdA.col(k) = dJ6.bottomRows(3) * y;
        fdN6.col(k) = dJ6.transpose() * z;
        fdN3.col(k) = dJ3.transpose() * z.head<3>();
        fdNA.col(k) = dJ6.bottomRows(3).transpose() * z.tail<3>();
      }
      om::frameJacobianProductDerivative(m, d, f, y, out6);
      EXPECT_LT(relErr(out6, fd6), kTol) << fr.name;
      om::pointJacobianProductDerivative(m, d, fr.link, pw, y, out3);
      EXPECT_LT(relErr(out3, fd3), kTol) << fr.name;
      om::angularJacobianProductDerivative(m, d, fr.link, y, out3);
      EXPECT_LT(relErr(out3, fdA), kTol) << fr.name;
      om::frameJacobianTransposedProductDerivative(m, d, f, z, outN);
      EXPECT_LT(relErr(outN, fdN6), kTol) << fr.name;
      om::pointJacobianTransposedProductDerivative(m, d, fr.link, pw, z.head<3>(), outN);
      EXPECT_LT(relErr(outN, fdN3), kTol) << fr.name;
      om::angularJacobianTransposedProductDerivative(m, d, fr.link, z.tail<3>(), outN);
      EXPECT_LT(relErr(outN, fdNA), kTol) << fr.name;
    }
    // CoM
    om::MatX fdc(3, nq), fdcN(nq, nq);
    for (int k = 0; k < nq; ++k) {
      om::VecX qp = q, qm = q;
      qp[k] += kH;
      qm[k] -= kH;
      om::MatX Jp(3, nq), Jm(3, nq);
      om::forwardKinematics(m, dfd, qp);
      om::comJacobian(m, dfd, Jp);
      om::forwardKinematics(m, dfd, qm);
      om::comJacobian(m, dfd, Jm);
      fdc.col(k) = (Jp - Jm) * y / (2 * kH);
      fdcN.col(k) = (Jp - Jm).transpose() * z.head<3>() / (2 * kH);
    }
    om::comJacobianProductDerivative(m, d, y, out3);
    EXPECT_LT(relErr(out3, fdc), kTol);
    om::comJacobianTransposedProductDerivative(m, d, z.head<3>(), outN);
    EXPECT_LT(relErr(outN, fdcN), kTol);
    // accumulate adds
    om::MatX acc = outN;
    om::comJacobianTransposedProductDerivative(m, d, z.head<3>(), acc, true);
    EXPECT_LT((acc - 2 * outN).norm(), 1e-12);
  }
}

INSTANTIATE_TEST_SUITE_P(Model, Robots, ::testing::Values("lola", "planar5"));

TEST(Kinematics, Planar5ClosedForm) {
  const om::Model m = om::loadRobot("planar5");
  om::Data d(m);
  const om::VecX q = (om::VecX(5) << 0.3, -0.2, 0.5, 0.1, -0.4).finished();
  om::forwardKinematics(m, d, q);
  // x = sum L sin(theta_i), z = sum L cos(theta_i), theta_i = q_1 + ... + q_i
  double th = 0, x = 0, z = 0;
  om::MatX Jref = om::MatX::Zero(3, 5);
  double cum[5];
  for (int i = 0; i < 5; ++i) {
    th += q[i];
    cum[i] = th;
    x += 0.3 * std::sin(th);
    z += 0.3 * std::cos(th);
  }
  for (int k = 0; k < 5; ++k)
    for (int i = k; i < 5; ++i) {
      Jref(0, k) += 0.3 * std::cos(cum[i]);
      Jref(2, k) -= 0.3 * std::sin(cum[i]);
    }
  const om::Transform ee = om::framePose(m, d, m.frameId("ee"));
  EXPECT_NEAR(ee.p.x(), x, 1e-12);
  EXPECT_NEAR(ee.p.z(), z, 1e-12);
  EXPECT_NEAR(ee.p.y(), 0.0, 1e-15);
  om::MatX J(6, 5);
  om::frameJacobian(m, d, m.frameId("ee"), J);
  EXPECT_LT((J.topRows(3) - Jref).norm(), 1e-12);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(J(4, k), 1.0, 1e-15);  // angular velocity about y
}

TEST(Kinematics, So3Helpers) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 50; ++i) {
    om::Vec3 w(u(rng), u(rng), u(rng));
    w *= (i == 0 ? 1e-9 : 3.0 * std::abs(u(rng)));
    if (w.norm() >= M_PI) w *= 3.0 / w.norm();
    const om::Mat3 R = om::exp3(w);
    EXPECT_LT((R * R.transpose() - om::Mat3::Identity()).norm(), 1e-12);
    EXPECT_LT((om::log3(R) - w).norm(), 1e-9 * std::max(1.0, w.norm()));
    const om::Vec3 rpy(u(rng), 0.5 * u(rng), 2.0 * u(rng));
    EXPECT_LT((om::matrixToRpy(om::rpyToMatrix(rpy[0], rpy[1], rpy[2])) - rpy).norm(), 1e-12);
  }
  // angle pi: |log| == pi
  const om::Mat3 Rpi = om::exp3(om::Vec3(0, 0, M_PI));
  EXPECT_NEAR(om::log3(Rpi).norm(), M_PI, 1e-9);
}

TEST(Kinematics, FloatingBaseJointsAreRootPose) {
  const om::Model m = om::loadRobot("lola");
  om::Data d(m);
  om::VecX q = m.neutral();
  q.head<6>() << 0.3, -0.2, 0.9, 0.4, -0.1, 0.2;
  om::forwardKinematics(m, d, q);
  const om::Transform& pelvis = d.link_pose[static_cast<std::size_t>(m.linkId("pelvis"))];
  EXPECT_LT((pelvis.p - om::Vec3(0.3, -0.2, 0.9)).norm(), 1e-14);
  EXPECT_LT((pelvis.R - om::rpyToMatrix(0.2, -0.1, 0.4)).norm(), 1e-14);
}

TEST(Kinematics, NoAllocationAfterSetup) {
  const om::Model m = om::loadRobot("lola");
  om::Data d(m);
  const int nq = m.nq();
  om::MatX J6(6, nq), J3(3, nq), outN(nq, nq);
  const om::VecX q = m.qComfort();
  const om::VecX y = om::VecX::Ones(nq);
  Eigen::Matrix<double, 6, 1> z = Eigen::Matrix<double, 6, 1>::Ones();
  const int sole = m.frameId("l_sole");
  const int hand = m.linkId("l_forearm");
  overstep::test::AllocationCounter counter;
  om::forwardKinematics(m, d, q);
  om::updateFramePlacements(m, d);
  for (int l = 0; l < m.nlinks(); ++l) om::linkJacobian(m, d, l, J6);
  om::computeJointJacobians(m, d);
  om::jacobianFromJoints(m, d, hand, om::Vec3(0.1, 0.2, 0.3), J6);
  om::frameJacobian(m, d, sole, J6);
  om::pointJacobian(m, d, hand, om::Vec3(0.1, 0.2, 0.3), J3);
  om::comJacobian(m, d, J3);
  om::frameJacobianProductDerivative(m, d, sole, y, J6);
  om::frameJacobianTransposedProductDerivative(m, d, sole, z, outN);
  om::comJacobianProductDerivative(m, d, y, J3);
  om::comJacobianTransposedProductDerivative(m, d, z.head<3>(), outN);
  EXPECT_EQ(counter.count(), 0u);
}
