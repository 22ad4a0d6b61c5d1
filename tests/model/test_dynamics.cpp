// Dynamics: RNEA against a hand-solved two-link arm (planar Newton-Euler written out in the test),
// mass-matrix and power identities, centroidal momentum (matrix) against finite differences of
// link poses, and the ground wrench against the rate of change of momentum.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;

namespace {

double relErr(const om::MatX& a, const om::MatX& b) { return (a - b).norm() / std::max(1.0, b.norm()); }

om::VecX randomQ(const om::Model& m, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  om::VecX q(m.nq());
  for (int j = 0; j < m.nq(); ++j) {
    double lo = m.qLower()[j], hi = m.qUpper()[j];
    if (!std::isfinite(lo)) lo = -1.0;
    if (!std::isfinite(hi)) hi = 1.0;
    q[j] = lo + (hi - lo) * u(rng);
  }
  return q;
}

om::VecX randn(int n, std::mt19937& rng) {
  std::normal_distribution<double> g;
  om::VecX v(n);
  for (int i = 0; i < n; ++i) v[i] = g(rng);
  return v;
}

// Two-link arm in the x-y plane, joints about z. Link i: mass m_i, CoM at lc_i along the link,
// inertia I_i about its CoM (z), length L1 of link 1.
constexpr double m1 = 1.3, m2 = 0.7, L1 = 0.8, lc1 = 0.35, lc2 = 0.45, I1 = 0.09, I2 = 0.04;

std::string twoLinkUrdf() {
  auto inertial = [](double m, double lc, double I) {
    return "<inertial><origin xyz=\"" + std::to_string(lc) + " 0 0\"/><mass value=\"" + std::to_string(m) +
           "\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"" + std::to_string(I) +
           "\"/></inertial>";
  };
  return "<robot name=\"arm\"><link name=\"base\"/>"
         "<link name=\"l1\">" + inertial(m1, lc1, I1) + "</link>"
         "<link name=\"l2\">" + inertial(m2, lc2, I2) + "</link>"
         "<joint name=\"j1\" type=\"continuous\"><parent link=\"base\"/><child link=\"l1\"/><axis xyz=\"0 0 1\"/></joint>"
         "<joint name=\"j2\" type=\"continuous\"><parent link=\"l1\"/><child link=\"l2\"/>"
         "<origin xyz=\"" + std::to_string(L1) + " 0 0\"/><axis xyz=\"0 0 1\"/></joint></robot>";
}

}  // namespace

TEST(Dynamics, RneaMatchesHandSolvedTwoLinkArm) {
  const om::Model m = om::Model::fromUrdfString(twoLinkUrdf());
  om::Data d(m);
  std::mt19937 rng(21);
  const double g = 9.81;
  const om::Vec3 gravity(0, -g, 0);  // in the plane of motion
  auto cross2 = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); };
  auto perp = [](const Eigen::Vector2d& a) { return Eigen::Vector2d(-a.y(), a.x()); };
  for (int trial = 0; trial < 10; ++trial) {
    const om::VecX q = randn(2, rng), v = randn(2, rng), a = randn(2, rng);
    // Newton-Euler by hand, in 2D.
    const double t1 = q[0], t12 = q[0] + q[1];
    const double w1 = v[0], w2 = v[0] + v[1], al1 = a[0], al2 = a[0] + a[1];
    const Eigen::Vector2d e1(std::cos(t1), std::sin(t1)), e12(std::cos(t12), std::sin(t12));
    const Eigen::Vector2d rc1 = lc1 * e1, rj2 = L1 * e1, rc2 = rj2 + lc2 * e12;
    const Eigen::Vector2d ac1 = al1 * perp(rc1) - w1 * w1 * rc1;
    const Eigen::Vector2d aj2 = al1 * perp(rj2) - w1 * w1 * rj2;
    const Eigen::Vector2d ac2 = aj2 + al2 * perp(lc2 * e12) - w2 * w2 * lc2 * e12;
    const Eigen::Vector2d gv(0, -g);
    const Eigen::Vector2d F2 = m2 * (ac2 - gv);  // force of link 1 on link 2 at joint 2
    const double tau2 = I2 * al2 + cross2(rc2 - rj2, F2);
    const double tau1 = I1 * al1 + cross2(rc1, m1 * (ac1 - gv)) + tau2 + cross2(rj2, F2);
    // Closed form (Lagrange) as a second, independent reference.
    const double c2 = std::cos(q[1]), s2 = std::sin(q[1]);
    const double M11 = I1 + I2 + m1 * lc1 * lc1 + m2 * (L1 * L1 + lc2 * lc2 + 2 * L1 * lc2 * c2);
    const double M12 = I2 + m2 * (lc2 * lc2 + L1 * lc2 * c2), M22 = I2 + m2 * lc2 * lc2;
    const double hh = m2 * L1 * lc2 * s2;
    const double lag1 = M11 * a[0] + M12 * a[1] - hh * (2 * v[0] * v[1] + v[1] * v[1]) +
                        (m1 * lc1 + m2 * L1) * g * std::cos(t1) + m2 * lc2 * g * std::cos(t12);
    const double lag2 = M12 * a[0] + M22 * a[1] + hh * v[0] * v[0] + m2 * lc2 * g * std::cos(t12);
    EXPECT_NEAR(tau1, lag1, 1e-12);
    EXPECT_NEAR(tau2, lag2, 1e-12);
    const om::VecX& tau = om::rnea(m, d, q, v, a, gravity);
    EXPECT_NEAR(tau[0], tau1, 1e-12);
    EXPECT_NEAR(tau[1], tau2, 1e-12);
  }
}

TEST(Dynamics, MassMatrixSymmetricPositiveAndPowerBalance) {
  for (const char* name : {"lola", "planar5"}) {
    const om::Model m = om::loadRobot(name);
    om::Data d(m);
    std::mt19937 rng(22);
    const int nq = m.nq();
    const om::Vec3 g0 = om::Vec3::Zero();
    for (int trial = 0; trial < 3; ++trial) {
      const om::VecX q = randomQ(m, rng), v = randn(nq, rng), a = randn(nq, rng);
      om::MatX M(nq, nq);
      const om::VecX zero = om::VecX::Zero(nq);
      for (int i = 0; i < nq; ++i) M.col(i) = om::rnea(m, d, q, zero, om::VecX::Unit(nq, i), g0);
      EXPECT_LT((M - M.transpose()).norm(), 1e-10 * M.norm()) << name;
      EXPECT_EQ(Eigen::LLT<om::MatX>(M).info(), Eigen::Success) << name;
      // Power: v . tau(q, v, a, 0) == d/dt (1/2 v^T M v), kinetic energy from finite differences.
      const double tv = v.dot(om::rnea(m, d, q, v, a, g0));
      auto kinetic = [&](double t) {
        const om::VecX qt = q + t * v + 0.5 * t * t * a, vt = v + t * a;
        om::MatX Mt(nq, nq);
        for (int i = 0; i < nq; ++i) Mt.col(i) = om::rnea(m, d, qt, zero, om::VecX::Unit(nq, i), g0);
        return 0.5 * vt.dot(Mt * vt);
      };
      const double h = 1e-5;
      const double dkdt = (kinetic(h) - kinetic(-h)) / (2 * h);
      EXPECT_NEAR(tv, dkdt, 1e-6 * std::max(1.0, std::abs(tv))) << name;
      // Gravity: generalized gravity force equals -J_com^T (M_total g).
      const om::VecX& tg = om::rnea(m, d, q, zero, zero);
      om::MatX Jc(3, nq);
      om::comJacobian(m, d, Jc);
      EXPECT_LT(relErr(tg, -Jc.transpose() * (m.totalMass() * m.gravity())), 1e-10) << name;
    }
  }
}

TEST(Dynamics, CentroidalMomentumMatchesFiniteDifferencesOfLinkPoses) {
  for (const char* name : {"lola", "planar5"}) {
    const om::Model m = om::loadRobot(name);
    om::Data d(m), dp(m), dm(m);
    std::mt19937 rng(23);
    const int nq = m.nq();
    for (int trial = 0; trial < 4; ++trial) {
      const om::VecX q = randomQ(m, rng), v = randn(nq, rng);
      om::forwardKinematics(m, d, q);
      om::MatX A(6, nq), Jc(3, nq);
      om::centroidalMomentumMatrix(m, d, A);
      const om::Vec3 com = d.com;
      // Momentum from link velocities obtained by finite differences of the link poses.
      const double h = 1e-6;
      om::forwardKinematics(m, dp, q + h * v);
      om::forwardKinematics(m, dm, q - h * v);
      om::Vec3 p = om::Vec3::Zero(), L = om::Vec3::Zero();
      for (int l = 0; l < m.nlinks(); ++l) {
        const auto sl = static_cast<std::size_t>(l);
        const om::Inertia& I = m.inertia(l);
        if (I.mass <= 0) continue;
        const om::Vec3 vc = (dp.link_pose[sl].act(I.com) - dm.link_pose[sl].act(I.com)) / (2 * h);
        const om::Vec3 w = om::log3(dp.link_pose[sl].R * dm.link_pose[sl].R.transpose()) / (2 * h);
        const om::Mat3& R = d.link_pose[sl].R;
        const om::Vec3 c = d.link_pose[sl].act(I.com);
        p += I.mass * vc;
        L += R * I.rotational * R.transpose() * w + I.mass * (c - com).cross(vc);
      }
      Eigen::Matrix<double, 6, 1> hfd;
      hfd << p, L;
      const Eigen::Matrix<double, 6, 1> hA = A * v;
      EXPECT_LT(relErr(hA, hfd), 1e-6) << name;
      // The body-by-body sum from analytic link velocities agrees too.
      const om::Vector6 hs = om::centroidalMomentum(m, d, v);
      EXPECT_LT(relErr(hs, hA), 1e-10) << name;
      // Linear rows = total mass * CoM Jacobian.
      om::forwardKinematics(m, d, q);
      om::comJacobian(m, d, Jc);
      EXPECT_LT(relErr(A.topRows(3), m.totalMass() * Jc), 1e-12) << name;
    }
  }
}

TEST(Dynamics, ContactWrenchIsMomentumRateMinusGravity) {
  const om::Model m = om::loadRobot("lola");
  om::Data d(m);
  std::mt19937 rng(24);
  const int nq = m.nq();
  const double M = m.totalMass();
  const om::Vec3 g = m.gravity();
  // Static comfort pose: the ground carries the weight, ZMP = CoM ground projection.
  {
    const om::VecX zero = om::VecX::Zero(nq);
    const om::Wrench w = om::contactWrench(m, d, m.qComfort(), zero, zero);
    EXPECT_LT((w.force - om::Vec3(0, 0, M * 9.81)).norm(), 1e-9);
    om::forwardKinematics(m, d, m.qComfort());
    const om::Vec3 com = om::centerOfMass(m, d);
    om::Vec3 zmp;
    ASSERT_TRUE(om::zmpFromWrench(w, 0.0, zmp));
    EXPECT_NEAR(zmp.x(), com.x(), 1e-9);
    EXPECT_NEAR(zmp.y(), com.y(), 1e-9);
    EXPECT_FALSE(om::zmpFromWrench(om::Wrench{}, 0.0, zmp));
  }
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int trial = 0; trial < 4; ++trial) {
    om::VecX q = m.qComfort();
    for (int j = 0; j < nq; ++j) q[j] += u(rng);
    const om::VecX v = randn(nq, rng), a = randn(nq, rng);
    const om::Wrench w = om::contactWrench(m, d, q, v, a);
    // Momentum about the world origin along q(t) = q + v t + a t^2 / 2.
    auto momentum = [&](double t) {
      const om::VecX qt = q + t * v + 0.5 * t * t * a, vt = v + t * a;
      om::forwardKinematics(m, d, qt);
      const om::Vector6 h = om::centroidalMomentum(m, d, vt);
      Eigen::Matrix<double, 6, 1> out;
      out << h.head<3>(), h.tail<3>() + d.com.cross(h.head<3>());  // (p, L_O)
      return std::make_pair(out, om::Vec3(d.com));
    };
    const double h = 1e-5;
    const auto [hp, cp] = momentum(h);
    const auto [hm, cm] = momentum(-h);
    const auto [h0, c0] = momentum(0.0);
    const Eigen::Matrix<double, 6, 1> rate = (hp - hm) / (2 * h);
    const om::Vec3 f_ref = rate.head<3>() - M * g;
    const om::Vec3 n_ref = rate.tail<3>() - c0.cross(M * g);
    EXPECT_LT((w.force - f_ref).norm() / std::max(1.0, f_ref.norm()), 1e-6);
    EXPECT_LT((w.moment - n_ref).norm() / std::max(1.0, n_ref.norm()), 1e-6);
    // The virtual base joints carry exactly the net force / moments: tau[0..2] = force.
    const om::VecX tau = om::rnea(m, d, q, v, a);
    EXPECT_LT((tau.head<3>() - w.force).norm(), 1e-9 * std::max(1.0, w.force.norm()));
    (void)cp;
    (void)cm;
  }
}

TEST(Dynamics, CentroidalMomentumDerivativeMatchesCentralDifferences) {
  // ∂(A(q) v)/∂q at fixed v, analytic (subtree twists), against central differences of A(q) v
  // column by column, on lola's floating base and tree and on the planar arm.
  for (const char* name : {"lola", "planar5"}) {
    const om::Model m = om::loadRobot(name);
    om::Data d(m), dh(m);
    std::mt19937 rng(41);
    const int nq = m.nq();
    for (int trial = 0; trial < 4; ++trial) {
      const om::VecX q = randomQ(m, rng), v = randn(nq, rng);
      om::MatX A(6, nq), D(6, nq), Dfd(6, nq), Ah(6, nq);
      om::forwardKinematics(m, d, q);
      om::centroidalMomentumMatrix(m, d, A);
      om::centroidalMomentumDerivative(m, d, v, D);
      for (int k = 0; k < nq; ++k) {
        const double h = 1e-6;
        om::VecX qh = q;
        qh[k] = q[k] + h;
        om::forwardKinematics(m, dh, qh);
        om::centroidalMomentumMatrix(m, dh, Ah);
        const Eigen::Matrix<double, 6, 1> hp = Ah * v;
        qh[k] = q[k] - h;
        om::forwardKinematics(m, dh, qh);
        om::centroidalMomentumMatrix(m, dh, Ah);
        Dfd.col(k) = (hp - Ah * v) / (2 * h);
      }
      EXPECT_LT(relErr(D, Dfd), 1e-7) << name << " trial " << trial << "\nanalytic\n"
                                      << D.leftCols(8) << "\nfd\n" << Dfd.leftCols(8);
      // The linear rows are the derivative of M·J_com v.
      EXPECT_GT(D.norm(), 1e-3) << name;
    }
  }
}

TEST(Dynamics, NoAllocationAfterSetup) {
  const om::Model m = om::loadRobot("lola");
  om::Data d(m);
  const int nq = m.nq();
  const om::VecX q = m.qComfort(), v = om::VecX::Ones(nq), a = om::VecX::Ones(nq);
  om::MatX A(6, nq), D(6, nq);
  overstep::test::AllocationCounter counter;
  om::rnea(m, d, q, v, a);
  const om::Wrench w = om::contactWrench(m, d, q, v, a);
  om::centroidalMomentumMatrix(m, d, A);
  om::centroidalMomentumDerivative(m, d, v, D);
  const om::Vector6 h = om::centroidalMomentum(m, d, v);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_TRUE(h.allFinite() && w.force.allFinite());
}
