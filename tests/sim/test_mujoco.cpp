// The `mujoco` physics backend (sim/mujoco_robot.hpp), its factory and judge
// (sim/physics_hardware.hpp), and the walking stabilisation closed through physics
// (control/stabilizer.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <mujoco/mujoco.h>

#include "../support/alloc_counter.hpp"
#include "overstep/control/control_stage.hpp"
#include "overstep/control/robot_costs.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/sim/mujoco_robot.hpp"
#include "overstep/sim/physics_hardware.hpp"

namespace os = overstep::sim;
namespace oc = overstep::control;
namespace om = overstep::model;

namespace {

const om::Model& lola() {
  static const om::Model m = om::loadRobot("lola");
  return m;
}
const om::CollisionModel& lolaCollision() {
  static const om::CollisionModel c = om::CollisionModel::load(lola());
  return c;
}
const os::Scene& flat() {
  static const os::Scene s = os::parseScene("name: flat\nfloor: {x: [-2, 4], y: [-2, 2]}\n", "flat.yaml");
  return s;
}

std::unique_ptr<os::MujocoRobot> standing(const os::MujocoParams& p = {}) {
  return std::make_unique<os::MujocoRobot>(lola(), lolaCollision(), flat(), oc::actuatedJointSpecs(lola()),
                                           lola().qComfort(), p);
}

/// Holds the comfort posture for `cycles` 1 ms cycles.
void hold(os::MujocoRobot& r, int cycles, oc::JointState& st) {
  oc::JointCommand cmd;
  cmd.resize(r.numJoints());
  const int nb = lola().nBaseJoints();
  cmd.q_d = lola().qComfort().tail(r.numJoints());
  for (int k = 0; k < cycles; ++k) {
    const std::int64_t t = static_cast<std::int64_t>(k) * 1'000'000;  // ns: past 2.1 s an int overflows
    ASSERT_EQ(r.write(t, cmd), oc::HardwareStatus::Ok);
    ASSERT_EQ(r.read(t, 1'000'000, st), oc::HardwareStatus::Ok) << r.lastError();
  }
  (void)nb;
}

double feetMass(const om::Model& m) {
  double s = 0.0;
  for (const char* l : {"l_foot", "r_foot", "l_toe_link", "r_toe_link"}) s += m.inertia(m.linkId(l)).mass;
  return s;
}

}  // namespace

TEST(Mujoco, StandingRobotStaysUpAndItsSensorsReadItsWeight) {
  auto r = standing();
  ASSERT_EQ(r->configure(), oc::HardwareStatus::Ok);
  ASSERT_EQ(r->activate(), oc::HardwareStatus::Ok);
  oc::JointState st;
  st.resize(r->numJoints());
  hold(*r, 2000, st);
  ASSERT_FALSE(r->samples().empty());
  const os::PhysicsSample& s0 = r->samples().front();
  const os::PhysicsSample& s1 = r->samples().back();
  EXPECT_NEAR(s1.base.z(), s0.base.z(), 0.01);
  EXPECT_LT(s1.inclination, 0.02);
  const os::PhysicsVerdict v = os::judgePhysics(*r);
  EXPECT_TRUE(v.ok) << v.message;
  EXPECT_FALSE(v.fell);
  EXPECT_LT(v.max_slip, 0.005);
  // Double stance: the two ankle sensors carry the weight above the feet, about half each.
  const double g = 9.81;
  const double above = (lola().totalMass() - feetMass(lola())) * g;
  ASSERT_TRUE(st.ft[0].valid && st.ft[1].valid && st.imu.valid);
  EXPECT_NEAR(st.ft[0].force.z() + st.ft[1].force.z(), above, 0.03 * above);
  EXPECT_NEAR(st.ft[0].force.z(), st.ft[1].force.z(), 0.15 * above);
  // The contact solver's normal forces carry the whole weight.
  EXPECT_NEAR(s1.normal_force[0] + s1.normal_force[1], lola().totalMass() * g, 0.03 * lola().totalMass() * g);
  // The IMU at rest: upright, specific force +g.
  EXPECT_NEAR(st.imu.linear_acceleration.norm(), g, 0.2);
  EXPECT_GT(st.imu.linear_acceleration.z(), 9.5);
  EXPECT_LT(st.imu.angular_velocity.norm(), 0.05);
  // The F/T CoP agrees with the contact solver's.
  EXPECT_LT((s1.sensor_total_cop - s1.cop).norm(), 0.01);
  // Joints held close to their targets.
  const Eigen::VectorXd q0 = lola().qComfort().tail(r->numJoints());
  EXPECT_LT((st.q - q0).cwiseAbs().maxCoeff(), 0.01);
}

TEST(Mujoco, WithoutServosTheRobotFalls) {
  os::MujocoParams p;
  p.stiffness = 1.0;  // a limp robot
  p.damping = 0.5;
  auto r = standing(p);
  ASSERT_EQ(r->configure(), oc::HardwareStatus::Ok);
  ASSERT_EQ(r->activate(), oc::HardwareStatus::Ok);
  oc::JointState st;
  st.resize(r->numJoints());
  hold(*r, 3000, st);
  const os::PhysicsVerdict v = os::judgePhysics(*r);
  EXPECT_FALSE(v.ok);
  EXPECT_TRUE(v.fell) << v.message;
}

TEST(Mujoco, ReadAndWriteAllocateNothing) {
  auto r = standing();
  ASSERT_EQ(r->configure(), oc::HardwareStatus::Ok);
  ASSERT_EQ(r->activate(), oc::HardwareStatus::Ok);
  oc::JointState st;
  st.resize(r->numJoints());
  oc::JointCommand cmd;
  cmd.resize(r->numJoints());
  cmd.q_d = lola().qComfort().tail(r->numJoints());
  ASSERT_EQ(r->write(0, cmd), oc::HardwareStatus::Ok);
  ASSERT_EQ(r->read(0, 1'000'000, st), oc::HardwareStatus::Ok);
  overstep::test::AllocationCounter counter;
  for (int k = 1; k < 200; ++k) {
    r->write(k * 1'000'000, cmd);
    r->read(k * 1'000'000, 1'000'000, st);
  }
  EXPECT_EQ(counter.count(), 0u);
}

TEST(Mujoco, BadParametersAndRobotsAreClearErrors) {
  auto error = [](auto f) {
    try {
      f();
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  os::MujocoParams p;
  p.timestep = -1e-3;
  EXPECT_NE(error([&] { standing(p); }).find("timestep must be positive"), std::string::npos);
  p = {};
  p.solref[0] = 1e-4;
  EXPECT_NE(error([&] { standing(p); }).find("solref"), std::string::npos);
  p = {};
  p.left_foot = "no_such_link";
  EXPECT_NE(error([&] { standing(p); }).find("left_foot: no link 'no_such_link'"), std::string::npos);
  const om::Model planar = om::loadRobot("planar5");
  const om::CollisionModel pc = om::CollisionModel::load(planar);
  EXPECT_NE(error([&] {
              os::MujocoRobot(planar, pc, flat(), oc::actuatedJointSpecs(planar), planar.qComfort());
            }).find("no floating base"),
            std::string::npos);
  // The factory: mujoco needs its context; unknown names list every backend.
  oc::HardwareConfig h;
  h.backend = "mujoco";
  EXPECT_NE(error([&] { os::makeHardware(h, oc::actuatedJointSpecs(lola()), lola().qComfort(), {}); }).find("needs the robot"),
            std::string::npos);
  h.backend = "bogus";
  EXPECT_NE(error([&] { os::makeHardware(h, oc::actuatedJointSpecs(lola()), lola().qComfort(), {}); })
                .find("not one of sim, udp, mujoco"),
            std::string::npos);
  h.backend = "sim";
  EXPECT_EQ(os::makeHardware(h, oc::actuatedJointSpecs(lola()), lola().qComfort(), {})->backendName(), std::string("sim"));
}

TEST(Mujoco, SceneObjectsAreStaticGeoms) {
  const os::Scene s = os::parseScene(R"(
name: objects
floor: {x: [-2, 4], y: [-2, 2]}
objects:
  - {type: box, name: board, centre: [1.0, 0.0], size: [0.4, 0.4, 0.03]}
  - {type: stairs, origin: [2.0, 0.0], count: 3, rise: 0.1, run: 0.3, width: 0.8}
  - {type: box, name: later, centre: [0.0, 1.0], size: [0.2, 0.2, 0.2], appears_at: 2.0}
)", "objects.yaml");
  os::MujocoRobot r(lola(), lolaCollision(), s, oc::actuatedJointSpecs(lola()), lola().qComfort());
  EXPECT_NE(r.xml().find("name=\"object0\" type=\"box\""), std::string::npos);
  for (int k = 0; k < 3; ++k) EXPECT_NE(r.xml().find("name=\"object1_" + std::to_string(k) + "\""), std::string::npos);
  EXPECT_NE(r.xml().find("<force site=\"ft0\"/>"), std::string::npos);
  // Sole footprint from the foot's collision geoms: lola's 0.26 m sole incl. the toe.
  EXPECT_NEAR(r.soleMax().x() - r.soleMin().x(), 0.26, 0.02);
  EXPECT_NEAR(r.totalMass(), lola().totalMass(), 0.01);
}

// The sole box of each foot ends at the toe joint's axis (the toe capsule carries the front of the
// sole). Grown from the triangle SSVs it reached 1 cm past the axis and 1.5 cm below it, so in
// toe-off that front edge dug into the floor as the heel rose: the toe carried nothing and the
// rear foot bounced on the edge (the contact force fell to 0 every 6-9 ms, BENCHMARKS.md).
TEST(Mujoco, TheSoleBoxEndsAtTheToeJointAndRisesWhenTheHeelLifts) {
  auto r = standing();
  const mjModel* m = r->mjModel();
  for (const char* side : {"l", "r"}) {
    const std::string foot = std::string(side) + "_foot", toe = std::string(side) + "_toe";
    const int body = mj_name2id(m, mjOBJ_BODY, foot.c_str());
    const int joint = mj_name2id(m, mjOBJ_JOINT, toe.c_str());
    ASSERT_GE(body, 0);
    ASSERT_GE(joint, 0);
    const om::Transform& T = lola().jointPlacement(lola().findJoint(toe));  // the axis in the foot frame
    int boxes = 0;
    for (int g = 0; g < m->ngeom; ++g) {
      if (m->geom_bodyid[g] != body || m->geom_type[g] != mjGEOM_BOX) continue;
      ++boxes;
      const double front = m->geom_pos[3 * g] + m->geom_size[3 * g];
      const double bottom = m->geom_pos[3 * g + 2] - m->geom_size[3 * g + 2];
      EXPECT_NEAR(front, T.p.x(), 1e-9) << foot;
      // The box's front-bottom edge relative to the axis, rotated as the heel lifts (the foot
      // pitches toe-down about the toe axis): it must rise, never dig into the floor.
      const om::Vec3 edge(front - T.p.x(), 0.0, bottom - T.p.z());
      for (double pitch : {0.05, 0.2, 0.4}) {
        const om::Vec3 e = Eigen::AngleAxisd(pitch, om::Vec3::UnitY()) * edge;
        EXPECT_GE(e.z(), edge.z() - 1e-12) << foot << " pitch " << pitch;
      }
    }
    EXPECT_EQ(boxes, 1) << foot;
  }
}

// The stabiliser closed through physics. The floor under the right foot lies 1 cm lower than the
// plan believes (the left foot stands on a 1 cm board): the stiff robot stands on its left foot
// alone, leaning right, its CoP on the left sole's inner edge. The force distribution lowers the
// right foot until it carries load, the inclination control keeps the upper body upright, and
// the measured CoP moves towards the reference between the feet.
namespace {

const os::Scene& board() {
  static const os::Scene s = os::parseScene(R"(
name: board
floor: {x: [-2, 4], y: [-2, 2], z: -0.01}
objects:
  - {type: box, name: board, centre: [0.0, 0.16], size: [0.5, 0.28, 0.01]}
)", "board.yaml");
  return s;
}

class StandingReference final : public oc::ReferenceSource {
 public:
  StandingReference(const om::Model& m, const om::TaskSpace& tasks) {
    om::Data d(m);
    om::forwardKinematics(m, d, m.qComfort());
    om::taskValue(m, d, tasks, w_);
    cop_ = w_[static_cast<std::size_t>(tasks.taskIndex("com"))].position.head<2>();  // standing: under the CoM
  }
  bool reference(double, oc::ControlReference& ref) noexcept override {
    for (std::size_t i = 0; i < w_.size(); ++i) ref.w[i] = w_[i];
    ref.wdot.setZero();
    ref.swing_task = -1;
    ref.has_u_opt = false;
    ref.has_cop = true;
    ref.cop = cop_;
    ref.contact = {true, true};
    return true;
  }
  Eigen::Vector2d cop_;

 private:
  om::TaskValue w_;
};

struct StandResult {
  oc::ControlStageStats stats;
  Eigen::Vector2d cop_ref;
  os::PhysicsVerdict verdict;
};

StandResult standOnTheBoard(bool stabilize) {
  static const om::TaskSpace tasks(lola());
  oc::ControlStageConfig cfg;
  cfg.stabilizer.enabled = stabilize;
  cfg.stabilizer.foot_torque_gain = 0.001;
  cfg.stabilizer.foot_torque_relax = 0.5;
  cfg.stabilizer.force_gain = 1e-4;
  cfg.stabilizer.force_relax = 2.0;
  cfg.stabilizer.inclination_gain = 600.0;
  cfg.rt.try_realtime = false;
  const oc::CostSet costs = oc::makeRobotCosts(lola(), nullptr, nullptr, oc::CostConfig{});
  auto hw = std::make_unique<os::MujocoRobot>(lola(), lolaCollision(), board(), oc::actuatedJointSpecs(lola()),
                                              lola().qComfort());
  os::MujocoRobot* robot = hw.get();
  oc::ControlStage stage(lola(), tasks, costs, std::move(hw), cfg);
  EXPECT_EQ(stage.configure(), oc::HardwareStatus::Ok);
  stage.setInitialState(lola().qComfort());
  StandingReference ref(lola(), tasks);
  stage.setReferenceSource(&ref);
  EXPECT_EQ(stage.activate(nullptr, false), oc::HardwareStatus::Ok);
  for (int k = 0; k < 1500; ++k) stage.stepOnce(1'000'000'000 + k * 1'000'000LL);
  StandResult r{stage.stats(), ref.cop_, {}};
  stage.deactivate();
  r.verdict = os::judgePhysics(*robot);
  return r;
}

}  // namespace

TEST(Stabilizer, OnAnUnevenFloorItMovesLoadsAndCopTowardsTheReference) {
  const StandResult off = standOnTheBoard(false);
  const StandResult on = standOnTheBoard(true);
  EXPECT_FALSE(off.verdict.fell) << off.verdict.message;
  EXPECT_TRUE(on.verdict.ok) << on.verdict.message;
  // Off: the right foot hangs in the air, the robot leans right, the CoP lies under the left foot.
  EXPECT_LT(off.stats.force_right, 50.0);
  EXPECT_GT(off.stats.inclination_roll, 0.015);
  // On: both feet carry load, the upper body is upright, the CoP is near the reference.
  EXPECT_GT(on.stats.force_right, 100.0);
  EXPECT_LT(std::abs(on.stats.inclination_roll), 0.5 * off.stats.inclination_roll);
  const double err_off = (Eigen::Vector2d(off.stats.cop_x, off.stats.cop_y) - off.cop_ref).norm();
  const double err_on = (Eigen::Vector2d(on.stats.cop_x, on.stats.cop_y) - on.cop_ref).norm();
  EXPECT_LT(err_on, 0.5 * err_off) << "off " << err_off << " on " << err_on;
  EXPECT_GT(on.stats.height_offset, 0.003);  // the right foot went down
}

// The mechanism of the falls in the first step (BENCHMARKS.md "Physics in the loop"): the servo
// clamped only kp e + kd q̇_d to the effort limit while the joint's damping −kd q̇ braked unlimited,
// so any joint faster than τ_max / kd (the arms at 0.27 rad/s, the swing hip at 1.3 rad/s) lagged
// its target by tenths of a radian. The limit bounds the whole PD torque: an arm commanded at
// 1 rad/s follows at 1 rad/s, its torque far below the limit.
TEST(Mujoco, AServoFollowsAFastTargetWithinItsEffortLimit) {
  auto r = standing();
  ASSERT_EQ(r->configure(), oc::HardwareStatus::Ok);
  ASSERT_EQ(r->activate(), oc::HardwareStatus::Ok);
  oc::JointState st;
  st.resize(r->numJoints());
  oc::JointCommand cmd;
  cmd.resize(r->numJoints());
  const Eigen::VectorXd q0 = lola().qComfort().tail(r->numJoints());
  int arm = -1;
  for (int i = 0; i < r->numJoints(); ++i)
    if (r->joints()[static_cast<std::size_t>(i)].name == "l_shoulder_pitch") arm = i;
  ASSERT_GE(arm, 0);
  ASSERT_LT(lola().effortMax()[lola().findJoint("l_shoulder_pitch")], 41.0);  // 40 N m: τ_max / kd = 0.27 rad/s
  const double speed = -1.0;  // rad/s, forward swing (towards the lower limit)
  double max_err = 0.0;
  for (int k = 0; k < 300; ++k) {
    const double t = k * 1e-3;
    cmd.q_d = q0;
    cmd.qd_d.setZero();
    cmd.q_d[arm] = q0[arm] + speed * t;
    cmd.qd_d[arm] = speed;
    const std::int64_t ns = static_cast<std::int64_t>(k) * 1'000'000;
    ASSERT_EQ(r->write(ns, cmd), oc::HardwareStatus::Ok);
    ASSERT_EQ(r->read(ns, 1'000'000, st), oc::HardwareStatus::Ok);
    if (k > 50) max_err = std::max(max_err, std::abs(st.q[arm] - cmd.q_d[arm]));
  }
  EXPECT_LT(max_err, 0.02);  // lagged 0.2 rad after 0.3 s with the unlimited brake
  EXPECT_NEAR(st.qd[arm], speed, 0.1);
  EXPECT_EQ(r->samples().back().saturated, 0);
}

namespace {
/// The standing robot on servos with integral time `integral_time` (0: PD), configured and active.
std::unique_ptr<os::MujocoRobot> activeStanding(double integral_time) {
  os::MujocoParams p;
  p.integral_time = integral_time;
  auto r = standing(p);
  EXPECT_EQ(r->configure(), oc::HardwareStatus::Ok);
  EXPECT_EQ(r->activate(), oc::HardwareStatus::Ok);
  return r;
}
}  // namespace

// Integral action (MujocoParams::integral_time): a PD servo holding the standing robot sags by
// τ_load / kp; with the integral the tracking error under the same load vanishes. A negative
// integral time is a clear error.
TEST(Mujoco, IntegralActionRemovesTheServosSagUnderLoad) {
  auto hold_error = [](double integral_time) {
    auto r = activeStanding(integral_time);
    oc::JointState st;
    st.resize(r->numJoints());
    hold(*r, 1500, st);
    return r->samples().back().max_tracking_error;
  };
  const double pd = hold_error(0.0), pid = hold_error(0.05);
  EXPECT_GT(pd, 5e-4);  // rad: the loaded joints sag
  EXPECT_LT(pid, 0.2 * pd) << "PD " << pd << " rad, PID " << pid << " rad";
  os::MujocoParams bad;
  bad.integral_time = -0.1;
  try {
    standing(bad);
    ADD_FAILURE() << "a negative integral time was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("integral_time must be >= 0"), std::string::npos) << e.what();
  }
}

// Why the servos' integral action is not on by default at T_i = 0.05 s (last session: "the standing
// robot turns at 0.067 rad/s"): not a turn — the IMU's pitch rate. Standing still on PI servos
// with a short integral time, the whole robot rocks heel to toe in a growing limit cycle (the PI's
// phase lag destabilises the body's pitch mode on its feet; period 0.56-0.67 s, pitch rate peaks
// 0.25-0.32 rad/s at T_i 0.05-0.1 s, 0.066 and growing at 0.2 s). At T_i = 0.5 s the start-up
// transient decays and the sag under load is removed (BENCHMARKS.md).
TEST(Mujoco, IntegralActionOfHalfASecondHoldsTheStandingRobotWithoutRocking) {
  auto rocking = [](double integral_time, double& late_error) {
    auto r = activeStanding(integral_time);
    oc::JointState st;
    st.resize(r->numJoints());
    double peak = 0.0;
    for (int k = 0; k < 5000; ++k) {
      hold(*r, 1, st);
      if (k >= 3000) peak = std::max(peak, std::abs(st.imu.angular_velocity.y()));
    }
    late_error = r->samples().back().max_tracking_error;
    return peak;
  };
  double pd_error = 0.0, pi_error = 0.0, fast_error = 0.0;
  const double pd = rocking(0.0, pd_error), pi = rocking(0.5, pi_error), fast = rocking(0.05, fast_error);
  EXPECT_LT(pi, 0.01) << "rad/s pitch rate 3-5 s, T_i 0.5 s (PD: " << pd << ", T_i 0.05 s: " << fast << ")";
  EXPECT_LT(pi_error, 0.2 * pd_error) << "rad: the sag under load is removed";
}
