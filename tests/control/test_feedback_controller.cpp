// The feedback controller on the lola model: task tracked exactly, nullspace motion lowers L_y,
// RCA steers the swing foot around an obstacle, feed-forward + drift compensation (eq. 29), the
// angular-momentum term, and no allocation per cycle.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <random>

#include "overstep/control/angular_momentum_cost.hpp"
#include "overstep/control/feedback_controller.hpp"
#include "overstep/control/input_interpolation.hpp"
#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep;
using namespace overstep::control;

namespace {

const model::Model& lola() {
  static const model::Model m = model::loadRobot("lola");
  return m;
}
const model::TaskSpace& lolaTasks() {
  static const model::TaskSpace t(lola());
  return t;
}

/// Distance of a point on a link (a sphere of radius r around a frame origin) to a fixed sphere:
/// an independent little DistanceSet so these tests do not depend on the collision model.
class SphereDistance final : public DistanceSet {
 public:
  SphereDistance(const model::Model& m, int frame, double r, Eigen::Vector3d c, double R)
      : m_(&m), frame_(frame), r_(r), c_(c), R_(R), data_(m), J_(3, m.nq()) {}
  int nq() const noexcept override { return m_->nq(); }
  int capacity() const noexcept override { return 1; }
  int evaluate(const CVecRef& q, double, VecRef d, MatRef grad) override {
    model::forwardKinematics(*m_, data_, q);
    const model::Transform X = model::framePose(*m_, data_, frame_);
    const Eigen::Vector3d diff = X.p - c_;
    const double n = diff.norm();
    d[0] = n - r_ - R_;
    model::pointJacobian(*m_, data_, m_->frame(frame_).link, X.p, J_);
    grad.row(0).noalias() = (diff / n).transpose() * J_;
    return 1;
  }
  std::unique_ptr<DistanceSet> clone() const override {
    return std::make_unique<SphereDistance>(*m_, frame_, r_, c_, R_);
  }

 private:
  const model::Model* m_;
  int frame_;
  double r_;
  Eigen::Vector3d c_;
  double R_;
  model::Data data_;
  Eigen::MatrixXd J_;
};

CostSet basicCosts(double comfort = 1.0) {
  const model::Model& m = lola();
  CostSet set(m.nq());
  CostConfig cfg;
  cfg.comfort = comfort;
  cfg.velocity = 0.1;
  std::vector<double> w(static_cast<std::size_t>(m.nq()), 1.0);
  for (int j = 0; j < m.nBaseJoints(); ++j) w[static_cast<std::size_t>(j)] = 0.0;  // not the base pose
  cfg.comfort_joint_weights = w;
  Eigen::VectorXd lo = m.qLower(), hi = m.qUpper();
  for (int j = 0; j < m.nBaseJoints(); ++j) lo[j] = -1e6, hi[j] = 1e6;  // the base has no limits
  addBasicCosts(set, cfg, lo, hi, m.qComfort());
  return set;
}

/// Reference = the task value at q0, with sinusoidal CoM sway and a lifted left foot.
struct Motion {
  double com_amp = 0.03, foot_lift = 0.05, foot_fwd = 0.0, freq = 1.0;
};
void reference(FeedbackController& fc, const model::TaskValue& w0, const Motion& mo, double t, ControlReference& ref) {
  const model::TaskSpace& ts = fc.tasks();
  ref.w = w0;
  ref.wdot.setZero();
  const int com = ts.taskIndex("com"), lf = ts.taskIndex("left_foot");
  const double om = 2 * M_PI * mo.freq;
  ref.w[static_cast<std::size_t>(com)].position.y() += mo.com_amp * std::sin(om * t);
  ref.wdot[ts.range(com).start + 1] = mo.com_amp * om * std::cos(om * t);
  ref.w[static_cast<std::size_t>(lf)].position.z() += mo.foot_lift * 0.5 * (1 - std::cos(om * t));
  ref.wdot[ts.range(lf).start + 2] = mo.foot_lift * 0.5 * om * std::sin(om * t);
  ref.w[static_cast<std::size_t>(lf)].position.x() += mo.foot_fwd * 0.5 * (1 - std::cos(om * t));
  ref.wdot[ts.range(lf).start + 0] = mo.foot_fwd * 0.5 * om * std::sin(om * t);
}

model::TaskValue taskAt(FeedbackController& fc, const Eigen::VectorXd& q) {
  fc.law().update(q);
  return fc.law().taskValue();
}

}  // namespace

TEST(FeedbackController, TracksTheTaskExactly) {
  FeedbackConfig cfg;
  FeedbackController fc(lola(), lolaTasks(), basicCosts(), cfg);
  const Eigen::VectorXd q0 = lola().qComfort();
  fc.reset(q0);
  const model::TaskValue w0 = taskAt(fc, q0);
  ControlReference ref = fc.makeReference();
  double worst = 0.0, worst_rot = 0.0;
  for (int k = 0; k < 1000; ++k) {
    reference(fc, w0, {}, k * 1e-3, ref);
    ASSERT_TRUE(fc.step(ref, nullptr, 1e-3));
    if (k > 0) {
      worst = std::max(worst, fc.diagnostics().task_error_position);
      worst_rot = std::max(worst_rot, fc.diagnostics().task_error_orientation);
    }
  }
  EXPECT_LT(worst, 1e-4);  // ≤ 0.1 mm over a 5 cm motion
  EXPECT_LT(worst_rot, 1e-4);
  EXPECT_FALSE(fc.diagnostics().pinv.damped);
}

TEST(FeedbackController, NullspaceMotionLowersLyWithoutDisturbingTheTask) {
  FeedbackConfig cfg;
  FeedbackController fc(lola(), lolaTasks(), basicCosts(), cfg);
  Eigen::VectorXd q0 = lola().qComfort();
  const int ls = lola().jointIndex("l_shoulder_pitch"), re = lola().jointIndex("r_elbow");
  q0[ls] += 0.5;
  q0[re] -= 0.4;
  fc.reset(q0);
  const model::TaskValue w0 = taskAt(fc, q0);
  ControlReference ref = fc.makeReference();
  ref.w = w0;
  ref.wdot.setZero();
  double prev = INFINITY, first = 0.0;
  for (int k = 0; k < 2000; ++k) {
    ASSERT_TRUE(fc.step(ref, nullptr, 1e-3));
    const double Lpos = fc.diagnostics().L_y - fc.diagnostics().terms[fc.costs().find("velocity")];
    if (k == 0) first = Lpos;
    EXPECT_LE(Lpos, prev + 1e-12) << k;
    prev = Lpos;
    EXPECT_LT(fc.diagnostics().task_error_position, 1e-6);
  }
  EXPECT_LT(prev, 0.05 * first);
  EXPECT_NEAR(fc.q()[ls], lola().qComfort()[ls], 0.03);
}

TEST(FeedbackController, ReactiveCollisionAvoidanceSteersTheSwingFoot) {
  const model::Model& m = lola();
  const int sole = m.frameId("l_sole");
  Eigen::VectorXd q0 = m.qComfort();
  model::Data d(m);
  model::forwardKinematics(m, d, q0);
  const Eigen::Vector3d p0 = model::framePose(m, d, sole).p;
  // The swing foot lifts 5 cm and moves 20 cm forward; an obstacle sphere (2 cm, the foot's
  // sphere 3 cm) sits 2.5 cm below its path: the foot would cut 2.5 cm into it.
  const Eigen::Vector3d c = p0 + Eigen::Vector3d(0.10, 0.0, 0.0);
  auto run = [&](double gain, double& min_d, Eigen::Vector3d& max_off) {
    CostSet costs = basicCosts();
    costs.add(std::make_unique<CollisionCost>(std::string(kObstacleCollisionCost),
                                              std::make_unique<SphereDistance>(m, sole, 0.03, c, 0.02), 0.08, 1.0));
    FeedbackConfig cfg;
    cfg.rca_gain = gain;
    FeedbackController fc(m, lolaTasks(), costs, cfg);
    fc.reset(q0);
    const model::TaskValue w0 = taskAt(fc, q0);
    ControlReference ref = fc.makeReference();
    Motion mo;
    mo.com_amp = 0.0;
    mo.foot_fwd = 0.2;
    mo.freq = 1.0;
    SphereDistance probe(m, sole, 0.03, c, 0.02);
    Eigen::VectorXd dd(1);
    Eigen::MatrixXd g(1, m.nq());
    min_d = INFINITY;
    max_off.setZero();
    for (int k = 0; k < 500; ++k) {  // half a period: lift-off to the apex/forward end
      const double t = k * 1e-3;
      reference(fc, w0, mo, t, ref);
      ref.swing_task = lolaTasks().taskIndex("left_foot");
      ref.swing_phase = t / 0.5;
      EXPECT_TRUE(fc.step(ref, nullptr, 1e-3));
      probe.evaluate(fc.q(), 1.0, dd, g);
      min_d = std::min(min_d, dd[0]);
      if (fc.diagnostics().x_rca.norm() > max_off.norm()) max_off = fc.diagnostics().x_rca;
    }
    // After the swing (phase ≥ 1) the offset relaxes back to zero: the foot lands where planned.
    for (int k = 0; k < 300; ++k) {
      ref.swing_phase = 1.0;
      ref.wdot.setZero();
      fc.step(ref, nullptr, 1e-3);
    }
    EXPECT_LT(fc.diagnostics().x_rca.norm(), 1e-4);
  };
  double d_off, d_on;
  Eigen::Vector3d off_off, off_on;
  run(0.0, d_off, off_off);
  run(0.05, d_on, off_on);
  if (getenv("DBG")) printf("d_off %g d_on %g off_on %g %g %g\n", d_off, d_on, off_on.x(), off_on.y(), off_on.z());
  EXPECT_LT(d_off, 0.0);  // without RCA the foot runs into the sphere
  EXPECT_GT(d_on, 0.0);   // with RCA it passes
  EXPECT_GT(off_on.norm(), 0.005);
  EXPECT_EQ(off_off.norm(), 0.0);
}

// The RCA velocity follows collision gradients that step (here: the sphere enters the foot's
// activation distance): filtered (rca_velocity_time_constant), the applied velocity offset of the
// swing foot changes by a bounded amount per cycle — its acceleration is bounded, the executed
// multi-body ZMP does not spike — and the foot still clears the sphere.
TEST(FeedbackController, TheRcaVelocityChangesSmoothly) {
  const model::Model& m = lola();
  const int sole = m.frameId("l_sole");
  const Eigen::VectorXd q0 = m.qComfort();
  model::Data d(m);
  model::forwardKinematics(m, d, q0);
  const Eigen::Vector3d c = model::framePose(m, d, sole).p + Eigen::Vector3d(0.10, 0.0, 0.0);
  auto run = [&](double tau, double& min_d, double& max_jump) {
    CostSet costs = basicCosts();
    costs.add(std::make_unique<CollisionCost>(std::string(kObstacleCollisionCost),
                                              std::make_unique<SphereDistance>(m, sole, 0.03, c, 0.02), 0.08, 1.0));
    FeedbackConfig cfg;
    cfg.rca_gain = 0.05;
    cfg.rca_max_offset = 1.0;  // never saturated: a saturating offset stops (and so steps) by itself
    cfg.rca_velocity_time_constant = tau;
    FeedbackController fc(m, lolaTasks(), costs, cfg);
    fc.reset(q0);
    const model::TaskValue w0 = taskAt(fc, q0);
    ControlReference ref = fc.makeReference();
    Motion mo;
    mo.com_amp = 0.0;
    mo.foot_fwd = 0.2;
    mo.freq = 1.0;
    SphereDistance probe(m, sole, 0.03, c, 0.02);
    Eigen::VectorXd dd(1);
    Eigen::MatrixXd g(1, m.nq());
    min_d = INFINITY;
    max_jump = 0.0;
    Eigen::Vector3d last = Eigen::Vector3d::Zero();
    for (int k = 0; k < 500; ++k) {
      const double t = k * 1e-3;
      reference(fc, w0, mo, t, ref);
      ref.swing_task = lolaTasks().taskIndex("left_foot");
      ref.swing_phase = t / 0.5;
      EXPECT_TRUE(fc.step(ref, nullptr, 1e-3));
      probe.evaluate(fc.q(), 1.0, dd, g);
      min_d = std::min(min_d, dd[0]);
      max_jump = std::max(max_jump, (fc.diagnostics().xdot_rca - last).norm());
      last = fc.diagnostics().xdot_rca;
    }
  };
  double d_raw, d_smooth, jump_raw, jump_smooth;
  run(0.0, d_raw, jump_raw);
  run(0.05, d_smooth, jump_smooth);
  EXPECT_GT(d_raw, 0.0);
  EXPECT_GT(d_smooth, 0.0);  // still clear of the sphere
  EXPECT_GT(jump_raw, 0.0);
  // The largest per-cycle change of the foot's velocity offset (m/s per ms): a fraction of the
  // unfiltered one (first order over 50 ms: about dt / tau of each step of the command).
  EXPECT_LT(jump_smooth, 0.25 * jump_raw) << jump_smooth << " vs " << jump_raw;
}

// A new collision world arrives (here: an obstacle sphere switched into the obstacle term, as a
// perception snapshot at a step boundary does): the obstacle gradient enters the nullspace input
// through a first-order filter, so the joint velocities do not step in one cycle (unfiltered they
// do, and the joints' acceleration spikes the multi-body ZMP); they reach the same motion after a
// few time constants.
TEST(FeedbackController, ANewObstacleChangesTheNullspaceVelocityGradually) {
  const model::Model& m = lola();
  const int sole = m.frameId("l_hand");  // a point the tasks leave free: the nullspace moves it
  const Eigen::VectorXd q0 = m.qComfort();
  model::Data d(m);
  model::forwardKinematics(m, d, q0);
  const Eigen::Vector3d c = model::framePose(m, d, sole).p + Eigen::Vector3d(0.0, 0.07, 0.0);  // beside the left hand
  struct Switchable final : public DistanceSet {
    SphereDistance s;
    bool on = false;
    Switchable(const model::Model& mm, int f, const Eigen::Vector3d& cc) : s(mm, f, 0.03, cc, 0.02) {}
    int nq() const noexcept override { return s.nq(); }
    int capacity() const noexcept override { return 1; }
    int evaluate(const CVecRef& q, double cut, VecRef dd, MatRef g) override { return on ? s.evaluate(q, cut, dd, g) : 0; }
    std::unique_ptr<DistanceSet> clone() const override { return std::make_unique<Switchable>(*this); }
  };
  auto run = [&](double tau, std::vector<double>& dqdot) {
    CostSet costs = basicCosts();
    costs.add(std::make_unique<CollisionCost>(std::string(kObstacleCollisionCost), std::make_unique<Switchable>(m, sole, c),
                                              0.1, 1.0));
    FeedbackConfig cfg;
    cfg.obstacle_gradient_time_constant = tau;
    FeedbackController fc(m, lolaTasks(), costs, cfg);
    fc.reset(q0);
    ControlReference ref = fc.makeReference();
    ref.w = taskAt(fc, q0);
    auto* sw = dynamic_cast<Switchable*>(&dynamic_cast<CollisionCost&>(fc.costs().term(fc.costs().find(kObstacleCollisionCost))).distances());
    EXPECT_NE(sw, nullptr);
    if (!sw) return;
    for (int k = 0; k < 300; ++k) fc.step(ref, nullptr, 1e-3);  // settled
    Eigen::VectorXd prev = fc.qdot();
    sw->on = true;  // the new world
    dqdot.clear();
    for (int k = 0; k < 400; ++k) {
      EXPECT_TRUE(fc.step(ref, nullptr, 1e-3));
      dqdot.push_back((fc.qdot() - prev).norm());
      prev = fc.qdot();
    }
  };
  std::vector<double> raw, filtered;
  run(0.0, raw);
  run(0.05, filtered);
  ASSERT_GT(raw.front(), 1e-3) << "the obstacle is within the activation distance and pushes the leg";
  // Unfiltered the velocity steps at the switch; filtered the first cycle sees 1 - e^(-1 ms / 50 ms) of it.
  EXPECT_LT(filtered.front(), 0.05 * raw.front());
  EXPECT_LT(*std::max_element(filtered.begin(), filtered.end()), 0.2 * raw.front());
}

TEST(FeedbackController, FeedForwardInputWithDriftCompensation) {
  const model::Model& m = lola();
  FeedbackConfig cfg;
  cfg.input_drift_gain = 20.0;
  FeedbackController fc(m, lolaTasks(), basicCosts(0.0), cfg);
  const Eigen::VectorXd q0 = m.qComfort();
  fc.reset(q0);
  const model::TaskValue w0 = taskAt(fc, q0);
  ControlReference ref = fc.makeReference();
  ref.w = w0;
  ref.wdot.setZero();
  ref.has_u_opt = true;
  ref.u_opt.setZero();
  // The real robot's left elbow lags 0.05 rad behind the model: q_M is pulled towards q_R
  // through the nullspace (the elbow is free there), the task stays exact.
  const int el = m.jointIndex("l_elbow");
  const int na = fc.numActuated(), nb = m.nBaseJoints();
  JointState meas;
  meas.resize(na);
  meas.q = q0.tail(na);
  meas.q[el - nb] -= 0.05;
  for (int k = 0; k < 500; ++k) ASSERT_TRUE(fc.step(ref, &meas, 1e-3));
  EXPECT_NEAR(fc.q()[el], q0[el] - 0.05, 1e-3);
  EXPECT_LT(fc.diagnostics().task_error_position, 1e-6);
  // A feed-forward input alone moves the nullspace the way it points.
  cfg.input_drift_gain = 0.0;
  FeedbackController ff(m, lolaTasks(), basicCosts(0.0), cfg);
  ff.reset(q0);
  ref.u_opt.setZero();
  ref.u_opt[el] = 0.2;
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(ff.step(ref, nullptr, 1e-3));
  EXPECT_NEAR(ff.q()[el], q0[el] + 0.02, 1e-3);
}

TEST(FeedbackController, ArmsCompensateAngularMomentum) {
  const model::Model& m = lola();
  auto run = [&](double c_ang, double& L_ang_integral, double& err) {
    FeedbackConfig cfg;
    cfg.angular_momentum = c_ang;
    cfg.angular_momentum_axes = {0.0, 0.0, 1.0};
    FeedbackController fc(m, lolaTasks(), basicCosts(0.01), cfg);
    const Eigen::VectorXd q0 = m.qComfort();
    fc.reset(q0);
    const model::TaskValue w0 = taskAt(fc, q0);
    ControlReference ref = fc.makeReference();
    Motion mo;
    mo.foot_fwd = 0.3;
    mo.foot_lift = 0.05;
    mo.com_amp = 0.0;
    mo.freq = 1.5;
    AngularMomentumCost probe(m, Eigen::Vector3d(0, 0, 1), 1.0);
    L_ang_integral = 0.0;
    err = 0.0;
    for (int k = 0; k < 660; ++k) {
      reference(fc, w0, mo, k * 1e-3, ref);
      ASSERT_TRUE(fc.step(ref, nullptr, 1e-3));
      L_ang_integral += probe.value(fc.q() - 1e-3 * fc.qdot(), fc.qdot()) * 1e-3;
      if (getenv("DBG") && k % 60 == 0) printf("c=%g k=%d L=%g hn=%g qd_arm=%g\n", c_ang, k, probe.value(fc.q() - 1e-3 * fc.qdot(), fc.qdot()), fc.diagnostics().angular_momentum_norm, fc.qdot().tail(10).norm());
      if (k > 0) err = std::max(err, fc.diagnostics().task_error_position);
    }
  };
  double off, on, e_off, e_on;
  run(0.0, off, e_off);
  run(1.0, on, e_on);
  EXPECT_GT(off, 0.0);
  EXPECT_LT(on, 0.5 * off);  // the arms take out at least half of the yaw momentum
  EXPECT_LT(e_on, 5e-4);     // the task stays tracked (Euler error of the faster arm motion)
}

TEST(FeedbackController, StepAllocatesNothing) {
  const model::Model& m = lola();
  CostSet costs = basicCosts();
  const int sole = m.frameId("l_sole");
  costs.add(std::make_unique<CollisionCost>(std::string(kObstacleCollisionCost),
                                            std::make_unique<SphereDistance>(m, sole, 0.03, Eigen::Vector3d(0.2, 0.1, 0.03), 0.02),
                                            0.1, 1.0));
  FeedbackConfig cfg;
  cfg.rca_gain = 0.001;
  cfg.angular_momentum = 0.5;
  cfg.input_drift_gain = 5.0;
  FeedbackController fc(m, lolaTasks(), costs, cfg);
  const Eigen::VectorXd q0 = m.qComfort();
  fc.reset(q0);
  const model::TaskValue w0 = taskAt(fc, q0);
  ControlReference ref = fc.makeReference();
  JointState meas;
  meas.resize(fc.numActuated());
  meas.q = q0.tail(fc.numActuated());
  JointCommand out;
  out.resize(fc.numActuated());
  reference(fc, w0, {}, 0.0, ref);
  ref.swing_task = lolaTasks().taskIndex("left_foot");
  ref.swing_phase = 0.5;
  fc.step(ref, &meas, 1e-3);  // warm-up
  overstep::test::AllocationCounter counter;
  for (int k = 1; k < 50; ++k) {
    ref.w = w0;
    ref.has_u_opt = (k % 2) == 0;
    fc.step(ref, &meas, 1e-3);
    fc.actuatedTargets(out, k);
  }
  EXPECT_EQ(counter.count(), 0u);
}

TEST(FeedbackController, RejectsBadInputWithoutThrowing) {
  FeedbackController fc(lola(), lolaTasks(), basicCosts(), {});
  ControlReference ref = fc.makeReference();
  const Eigen::VectorXd q_before = fc.q();
  EXPECT_FALSE(fc.step(ref, nullptr, 0.0));
  ref.wdot.resize(3);
  EXPECT_FALSE(fc.step(ref, nullptr, 1e-3));
  EXPECT_EQ(fc.q(), q_before);
  EXPECT_THROW(fc.reset(Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

TEST(FeedbackConfig, ParsesAndRejectsUnknownKeys) {
  const FeedbackConfig c = parseFeedbackConfig(YAML::Load("{alpha: 0.5, rca_gain: 0.01, angular_momentum_axes: [0, 0, 2]}"), "x.yaml");
  EXPECT_EQ(c.alpha, 0.5);
  EXPECT_EQ(c.rca_gain, 0.01);
  EXPECT_EQ(c.angular_momentum_axes[2], 2.0);
  try {
    parseFeedbackConfig(YAML::Load("{alpah: 1}"), "x.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean 'alpha'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("x.yaml:1:"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseFeedbackConfig(YAML::Load("{rca_gain: -1}"), "x.yaml"), std::runtime_error);
}

TEST(ActuatedJointSpecs, LolaHas24LimitedJoints) {
  const auto j = actuatedJointSpecs(lola());
  ASSERT_EQ(j.size(), 24u);
  for (const auto& s : j) {
    EXPECT_LT(s.q_min, s.q_max);
    EXPECT_GT(s.qd_max, 0.0);
  }
}

// ---------------------------------------------------------------------------------------------
TEST(AngularMomentumCost, MatchesIndependentMomentumAndVelocityGradient) {
  const model::Model& m = lola();
  AngularMomentumCost cost(m, Eigen::Vector3d(0.3, 0.5, 1.0), 2.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-0.3, 0.3);
  Eigen::VectorXd q = m.qComfort(), v(m.nq());
  for (int i = 0; i < m.nq(); ++i) {
    q[i] += U(rng);
    v[i] = 3 * U(rng);
  }
  model::Data d(m);
  model::forwardKinematics(m, d, q);
  const model::Vector6 h = model::centroidalMomentum(m, d, v);
  const Eigen::Vector3d w(0.3, 0.5, 1.0);
  const double expect = (w.array() * h.tail<3>().array().square()).sum();
  EXPECT_NEAR(cost.value(q, v), expect, 1e-9 * std::max(1.0, expect));
  Eigen::VectorXd dq(m.nq()), dv(m.nq());
  cost.gradient(q, v, dq, dv);
  for (int i = 0; i < m.nq(); ++i) {
    Eigen::VectorXd vp = v, vm = v;
    vp[i] += 1e-6;
    vm[i] -= 1e-6;
    const double fd = (cost.value(q, vp) - cost.value(q, vm)) / 2e-6;
    EXPECT_NEAR(dv[i], fd, 1e-6 * std::max(1.0, std::abs(fd))) << i;
    Eigen::VectorXd qp = q, qm = q;
    qp[i] += 1e-5;
    qm[i] -= 1e-5;
    const double fq = (cost.value(qp, v) - cost.value(qm, v)) / 2e-5;
    EXPECT_NEAR(dq[i], fq, 1e-6 * std::max(1.0, std::abs(fq))) << i;  // analytic ∂h/∂q
  }
  // Kinematics offered at q are used (same results); offered at another q they are not.
  Eigen::VectorXd dq2(m.nq()), dv2(m.nq());
  for (const Eigen::VectorXd& at : {q, Eigen::VectorXd(m.qComfort())}) {
    model::Data shared(m);
    model::forwardKinematics(m, shared, at);
    model::centerOfMass(m, shared);  // as ControlLaw::update leaves it
    cost.shareKinematics(&shared);
    const double L2 = cost.gradient(q, v, dq2, dv2);
    cost.shareKinematics(nullptr);
    EXPECT_NEAR(L2, expect, 1e-9 * std::max(1.0, expect));
    EXPECT_LT((dq2 - dq).norm(), 1e-9 * std::max(1.0, dq.norm()));
    EXPECT_LT((dv2 - dv).norm(), 1e-9 * std::max(1.0, dv.norm()));
  }
}

// ---------------------------------------------------------------------------------------------
TEST(InputTrajectory, InterpolatesNodesC1AndReproducesQuadratics) {
  const double h = 0.006;
  const int K = 30;
  Eigen::MatrixXd nodes(2, K);
  auto f = [](double t) { return Eigen::Vector2d(1.0 + 2.0 * t - 30.0 * t * t, -0.5 * t); };
  for (int k = 0; k < K; ++k) nodes.col(k) = f(0.1 + k * h);
  InputTrajectory u;
  EXPECT_TRUE(u.empty());
  u.setNodes(0.1, h, nodes);
  Eigen::VectorXd out(2), dout(2);
  for (int k = 0; k < K; ++k) {
    ASSERT_TRUE(u.evaluate(0.1 + k * h, out));
    EXPECT_NEAR((out - nodes.col(k)).norm(), 0.0, 1e-12);
  }
  for (double t = 0.1; t <= u.endTime(); t += 0.00037) {
    u.evaluate(t, out);
    EXPECT_NEAR((out - f(t)).norm(), 0.0, 1e-10) << t;  // third-order segments: quadratics exact
    u.derivative(t, dout);
    EXPECT_NEAR(dout[0], 2.0 - 60.0 * t, 1e-8);
  }
  // C1 at an interior node: left and right derivative limits agree.
  Eigen::VectorXd a(2), b(2);
  const double tn = 0.1 + 7 * h;
  u.derivative(tn - 1e-9, a);
  u.derivative(tn + 1e-9, b);
  EXPECT_NEAR((a - b).norm(), 0.0, 1e-6);
  // Held outside.
  u.evaluate(-1.0, out);
  EXPECT_EQ(out, nodes.col(0));
  u.evaluate(10.0, out);
  EXPECT_EQ(out, nodes.col(K - 1));
  // Allocation-free evaluation.
  overstep::test::AllocationCounter c;
  for (int i = 0; i < 100; ++i) u.evaluate(0.1 + i * 0.001, out);
  EXPECT_EQ(c.count(), 0u);
  EXPECT_THROW(u.setNodes(0.0, 0.0, nodes), std::invalid_argument);
  nodes(0, 3) = NAN;
  EXPECT_THROW(u.setNodes(0.0, h, nodes), std::invalid_argument);
  Eigen::VectorXd wrong(3);
  EXPECT_FALSE(u.evaluate(0.2, wrong));
}
