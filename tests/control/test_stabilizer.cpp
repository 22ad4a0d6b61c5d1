// The walking stabilisation (control/stabilizer.hpp) on synthetic sensor readings: the estimate
// (CoP per foot, total CoP, inclination), the direction of each control law, allocation-free
// cycles and configuration errors. The closed loop through physics is in tests/sim/test_mujoco.cpp.
#include <gtest/gtest.h>

#include <yaml-cpp/yaml.h>

#include <algorithm>

#include "overstep/control/contact_estimate.hpp"
#include "overstep/control/stabilizer.hpp"
#include "overstep/model/binder.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/schema.hpp"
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

ControlReference standingReference() {
  ControlReference ref;
  model::Data d(lola());
  model::forwardKinematics(lola(), d, lola().qComfort());
  model::taskValue(lola(), d, lolaTasks(), ref.w);
  ref.wdot.setZero(lolaTasks().rows());
  ref.has_cop = true;
  ref.cop = ref.w[static_cast<std::size_t>(lolaTasks().taskIndex("com"))].position.head<2>();
  ref.contact = {true, true};
  return ref;
}

/// Both feet loaded with fz, each foot's CoP at `cop` (sole frame); sensors at the foot link
/// origin (lola: 0.10 m above the sole), as the mujoco backend reports them.
JointState reading(double fz, const Eigen::Vector2d& cop_left, const Eigen::Vector2d& cop_right) {
  JointState s;
  s.resize(lola().nq() - lola().nBaseJoints());
  const Eigen::Vector2d cops[2] = {cop_left, cop_right};
  const char* soles[2] = {"l_sole", "r_sole"};
  for (int f = 0; f < 2; ++f) {
    const model::Frame& fr = lola().frame(lola().frameId(soles[f]));
    const Eigen::Vector3d F(0, 0, fz);
    // The ground force at the CoP, as a wrench at the sensor (link origin) in the link frame.
    const Eigen::Vector3d p = fr.placement.act(Eigen::Vector3d(cops[f].x(), cops[f].y(), 0.0));
    s.ft[static_cast<std::size_t>(f)] = {true, fr.placement.R * F, p.cross(fr.placement.R * F)};
  }
  s.imu.valid = true;
  return s;
}

StabilizerConfig gains() {
  StabilizerConfig c;
  c.enabled = true;
  c.foot_torque_gain = 0.001;
  c.foot_torque_relax = 0.0;
  c.force_gain = 5e-5;
  c.force_relax = 0.0;
  c.inclination_gain = 600.0;
  return c;
}

}  // namespace

TEST(Stabilizer, EstimatesTheCopOfEachFootAndTheInclination) {
  StabilizerConfig c;  // disabled: estimate only
  Stabilizer s(lola(), lolaTasks(), c);
  ControlReference ref = standingReference();
  const ControlReference ideal = ref;
  JointState m = reading(300.0, {0.03, 0.01}, {-0.02, 0.0});
  m.imu.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()));
  s.apply(m, ref, 1e-3);
  const StabilizerState& st = s.state();
  ASSERT_TRUE(st.sensors);
  EXPECT_NEAR(st.normal_force[0], 300.0, 1e-9);
  EXPECT_NEAR(st.cop_sole[0].x(), 0.03, 1e-9);
  EXPECT_NEAR(st.cop_sole[0].y(), 0.01, 1e-9);
  EXPECT_NEAR(st.cop_sole[1].x(), -0.02, 1e-9);
  EXPECT_TRUE(st.loaded[0] && st.loaded[1]);
  // Equal loads: the total CoP is the midpoint of the two.
  EXPECT_NEAR(st.cop.x(), 0.5 * (st.cop_world[0].x() + st.cop_world[1].x()), 1e-12);
  EXPECT_NEAR(st.inclination.y(), 0.05, 1e-9);  // pitched forward
  EXPECT_NEAR(st.inclination.x(), 0.0, 1e-9);
  // Disabled: the reference is untouched.
  for (std::size_t i = 0; i < ref.w.size(); ++i) {
    EXPECT_EQ(ref.w[i].position, ideal.w[i].position);
    EXPECT_EQ(ref.w[i].rotation, ideal.w[i].rotation);
  }
}

TEST(Stabilizer, FootTorqueControlTurnsTheFootTowardsTheReferenceCop) {
  Stabilizer s(lola(), lolaTasks(), gains());
  const int lf = lolaTasks().taskIndex("left_foot");
  // The measured CoP of both feet lies 3 cm ahead of the reference (under the CoM): the feet yield
  // toe up (negative rotation about the sole's y axis), which moves the CoP back.
  const ControlReference ideal = standingReference();
  const model::TaskPoint& foot = ideal.w[static_cast<std::size_t>(lf)];
  const Eigen::Vector3d c = foot.rotation.transpose() * (Eigen::Vector3d(ideal.cop.x(), ideal.cop.y(), 0) - foot.position);
  // Laterally the CoP sits where the controller wants it: the reference CoP clamped into the sole
  // (half width minus the margin).
  const StabilizerConfig g = gains();
  const double y = std::clamp(c.y(), -g.sole_half_width + g.cop_margin, g.sole_half_width - g.cop_margin);
  const Eigen::Vector2d ahead(c.x() + 0.03, y);
  for (int k = 0; k < 50; ++k) {
    ControlReference ref = ideal;
    s.apply(reading(300.0, ahead, ahead), ref, 1e-3);
  }
  EXPECT_LT(s.state().foot_angle[0].y(), -1e-4);
  EXPECT_LT(s.state().foot_angle[1].y(), -1e-4);
  EXPECT_NEAR(s.state().foot_angle[0].x(), 0.0, 1e-6);
  // The opposite error turns the other way.
  Stabilizer s2(lola(), lolaTasks(), gains());
  const Eigen::Vector2d behind(c.x() - 0.03, y);
  ControlReference ref = ideal;
  for (int k = 0; k < 50; ++k) {
    ref = ideal;
    s2.apply(reading(300.0, behind, behind), ref, 1e-3);
  }
  EXPECT_GT(s2.state().foot_angle[0].y(), 1e-4);
  // ... and the reference's foot orientation carries it.
  const Eigen::Matrix3d R = ideal.w[static_cast<std::size_t>(lf)].rotation.transpose() * ref.w[static_cast<std::size_t>(lf)].rotation;
  EXPECT_NEAR(R(0, 2), std::sin(s2.state().foot_angle[0].y()), 1e-9);
}

TEST(Stabilizer, ForceDistributionLiftsTheOverloadedFoot) {
  Stabilizer s(lola(), lolaTasks(), gains());
  const ControlReference ideal = standingReference();
  const int lf = lolaTasks().taskIndex("left_foot"), rf = lolaTasks().taskIndex("right_foot");
  ControlReference ref = ideal;
  // Reference CoP between the feet: equal shares; the left foot carries more.
  for (int k = 0; k < 50; ++k) {
    ref = ideal;
    JointState m = reading(300.0, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
    m.ft[0].force *= 1.5;
    m.ft[0].torque *= 1.5;
    m.ft[1].force *= 0.5;
    m.ft[1].torque *= 0.5;
    s.apply(m, ref, 1e-3);
  }
  EXPECT_GT(s.state().height_offset, 0.0);
  EXPECT_GT(ref.w[static_cast<std::size_t>(lf)].position.z(), ideal.w[static_cast<std::size_t>(lf)].position.z());
  EXPECT_LT(ref.w[static_cast<std::size_t>(rf)].position.z(), ideal.w[static_cast<std::size_t>(rf)].position.z());
  EXPECT_NEAR(s.state().desired_force[0], s.state().desired_force[1], 1.0);
}

TEST(Stabilizer, InclinationShiftsTheDesiredCopTheWayTheBodyLeans) {
  // Leaning forward: the desired sole torque moves the CoP forward (the feet push toe down:
  // positive rotation about y) even though the measured CoP sits at the reference.
  Stabilizer s(lola(), lolaTasks(), gains());
  const ControlReference ideal = standingReference();
  const int lf = lolaTasks().taskIndex("left_foot");
  const model::TaskPoint& foot = ideal.w[static_cast<std::size_t>(lf)];
  const Eigen::Vector3d c = foot.rotation.transpose() * (Eigen::Vector3d(ideal.cop.x(), ideal.cop.y(), 0) - foot.position);
  for (int k = 0; k < 50; ++k) {
    ControlReference ref = ideal;
    JointState m = reading(300.0, c.head<2>(), c.head<2>());
    m.imu.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()));
    s.apply(m, ref, 1e-3);
  }
  EXPECT_GT(s.state().foot_angle[0].y(), 1e-4);
}

// The contact state the stabiliser and the physics judge share (control/contact_estimate.hpp): a
// touch-down at once above `on`, a lift-off only after `debounce` below `off`, chatter in between
// no change; and the ground's force from an ankle sensor: the weight and inertia hanging below it.
TEST(ContactSwitch, TouchDownAtOnceLiftOffDebouncedAndTheGroundForceBelowTheSensor) {
  ContactSwitch c({100.0, 50.0, 0.005});
  c.start(0.0);
  EXPECT_FALSE(c.contact());
  EXPECT_EQ(c.update(0.001, 80.0), ContactSwitch::Event::None);  // between the thresholds: no touch-down
  EXPECT_EQ(c.update(0.002, 120.0), ContactSwitch::Event::TouchDown);
  EXPECT_EQ(c.update(0.003, 10.0), ContactSwitch::Event::None);  // one cycle lost: chatter
  EXPECT_EQ(c.update(0.004, 70.0), ContactSwitch::Event::None);  // above `off`: still in contact
  for (int k = 0; k < 5; ++k) EXPECT_EQ(c.update(0.005 + 0.001 * k, 10.0), ContactSwitch::Event::None) << k;
  EXPECT_EQ(c.update(0.010, 10.0), ContactSwitch::Event::LiftOff);  // 5 ms below `off`
  EXPECT_FALSE(c.contact());
  // A 1.7 kg foot hanging still below the sensor pulls it down by its weight: no ground force.
  Eigen::Vector3d F(0, 0, -1.7 * 9.81), M = Eigen::Vector3d(0.02, 0, -0.07).cross(F);
  addBodyLoad(F, M, Eigen::Vector3d::Zero(), 1.7, Eigen::Vector3d(0.02, 0, -0.07), Eigen::Vector3d(0, 0, 9.81));
  EXPECT_LT(F.norm(), 1e-12);
  EXPECT_LT(M.norm(), 1e-12);
}

TEST(Stabilizer, WithoutSensorsTheOffsetsRelax) {
  StabilizerConfig c = gains();
  c.foot_torque_relax = 5.0;
  c.force_relax = 5.0;
  Stabilizer s(lola(), lolaTasks(), c);
  const ControlReference ideal = standingReference();
  for (int k = 0; k < 50; ++k) {
    ControlReference ref = ideal;
    s.apply(reading(300.0, {0.05, 0.0}, {0.05, 0.0}), ref, 1e-3);
  }
  const double a0 = std::abs(s.state().foot_angle[0].y());
  ASSERT_GT(a0, 0.0);
  JointState none;
  none.resize(lola().nq() - lola().nBaseJoints());
  for (int k = 0; k < 1000; ++k) {
    ControlReference ref = ideal;
    s.apply(none, ref, 1e-3);
  }
  EXPECT_FALSE(s.state().sensors);
  EXPECT_LT(std::abs(s.state().foot_angle[0].y()), a0 * 0.01);
}

TEST(Stabilizer, ApplyAllocatesNothing) {
  Stabilizer s(lola(), lolaTasks(), gains());
  const ControlReference ideal = standingReference();
  ControlReference ref = ideal;
  const JointState m = reading(300.0, {0.01, 0.0}, {0.0, 0.01});
  s.apply(m, ref, 1e-3);
  overstep::test::AllocationCounter counter;
  for (int k = 0; k < 100; ++k) s.apply(m, ref, 1e-3);
  EXPECT_EQ(counter.count(), 0u);
}

TEST(Stabilizer, BadConfigurationIsAClearError) {
  StabilizerConfig c;
  c.left_foot_task = "left_hand";
  EXPECT_THROW(Stabilizer(lola(), lolaTasks(), c), std::invalid_argument);
  c = {};
  c.torso_task = "com";  // no orientation
  EXPECT_THROW(Stabilizer(lola(), lolaTasks(), c), std::invalid_argument);
  // The control file's section: unknown keys and out-of-range gains name file, line and key.
  auto error = [](const std::string& text) {
    StabilizerConfig cfg;
    try {
      model::readInto(model::loadYaml(text, "control.yaml"), "control.yaml", cfg, describe);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string e1 = error("enabled: true\nfoot_torque_gian: 0.1\n");
  EXPECT_NE(e1.find("control.yaml:2:"), std::string::npos) << e1;
  EXPECT_NE(e1.find("foot_torque_gain"), std::string::npos) << e1;  // the suggestion
  const std::string e2 = error("inclination_gain: -5\n");
  EXPECT_NE(e2.find("control.yaml:1:"), std::string::npos) << e2;
  EXPECT_NE(e2.find("inclination_gain"), std::string::npos) << e2;
  // Defaults: one each, from the struct.
  StabilizerConfig d;
  EXPECT_EQ(error(""), "no error");
  EXPECT_FALSE(d.enabled);
}
