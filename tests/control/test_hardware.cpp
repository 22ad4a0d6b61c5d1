// Hardware lifecycle, the sim servo, the safety filter (limits, watchdog, e-stop).
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "overstep/control/hardware.hpp"
#include "overstep/control/safety.hpp"
#include "overstep/control/sim_robot.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep::control;

namespace {
std::vector<JointSpec> threeJoints() {
  return {{"a", -1.0, 1.0, 2.0}, {"b", -0.5, 2.0, 1.0}, {"c", -3.0, 3.0, 5.0}};
}
constexpr std::int64_t kMs = 1'000'000;
}  // namespace

TEST(Hardware, RejectsBadJointLists) {
  EXPECT_THROW(validateJoints({}), std::invalid_argument);
  EXPECT_THROW(validateJoints({{"a", 1.0, -1.0, 1.0}}), std::invalid_argument);
  EXPECT_THROW(validateJoints({{"a", -1.0, 1.0, 0.0}}), std::invalid_argument);
  EXPECT_THROW(validateJoints({{"a", -1.0, 1.0, 1.0}, {"a", -1.0, 1.0, 1.0}}), std::invalid_argument);
  EXPECT_THROW(validateJoints({{"", -1.0, 1.0, 1.0}}), std::invalid_argument);
  EXPECT_THROW(validateJoints({{"a", -1.0, NAN, 1.0}}), std::invalid_argument);
  EXPECT_NO_THROW(validateJoints(threeJoints()));
}

TEST(Hardware, LifecycleIsEnforced) {
  SimRobot sim(threeJoints(), {}, Eigen::Vector3d(0.1, 0.2, 0.3));
  JointState st;
  st.resize(3);
  JointCommand cmd;
  cmd.resize(3);
  EXPECT_EQ(sim.state(), LifecycleState::Unconfigured);
  EXPECT_EQ(sim.read(0, kMs, st), HardwareStatus::Error);  // not active
  EXPECT_EQ(sim.write(0, cmd), HardwareStatus::Error);
  EXPECT_EQ(sim.activate(), HardwareStatus::Error);  // must configure first
  EXPECT_EQ(sim.configure(), HardwareStatus::Ok);
  EXPECT_EQ(sim.configure(), HardwareStatus::Error);
  EXPECT_EQ(sim.state(), LifecycleState::Inactive);
  EXPECT_EQ(sim.activate(), HardwareStatus::Ok);
  EXPECT_EQ(sim.state(), LifecycleState::Active);
  EXPECT_EQ(sim.setPosture(Eigen::Vector3d::Zero()), HardwareStatus::Error);  // not while active
  EXPECT_EQ(sim.read(0, kMs, st), HardwareStatus::Ok);
  EXPECT_NEAR(st.q[1], 0.2, 1e-12);  // holds where it was
  JointState wrong;
  wrong.resize(2);
  EXPECT_EQ(sim.read(0, kMs, wrong), HardwareStatus::Error);
  cmd.q_d[0] = NAN;
  EXPECT_EQ(sim.write(0, cmd), HardwareStatus::Error);
  EXPECT_STRNE(sim.lastError(), "");
  EXPECT_EQ(sim.deactivate(), HardwareStatus::Ok);
  EXPECT_EQ(sim.cleanup(), HardwareStatus::Ok);
  EXPECT_EQ(sim.state(), LifecycleState::Unconfigured);
}

TEST(SimServo, FirstOrderLagConvergesWithBandwidth) {
  ServoParams sp;
  sp.bandwidth_hz = 10.0;
  SimRobot sim(threeJoints(), sp, Eigen::Vector3d::Zero());
  ASSERT_EQ(sim.configure(), HardwareStatus::Ok);
  ASSERT_EQ(sim.activate(), HardwareStatus::Ok);
  JointCommand cmd;
  cmd.resize(3);
  cmd.q_d << 0.01, 0.01, 0.01;  // small step: 0.01 * 2 pi * 10 Hz < every qd_max
  JointState st;
  st.resize(3);
  const double tau = 1.0 / (2.0 * M_PI * sp.bandwidth_hz);
  const int steps = static_cast<int>(std::round(tau / 1e-3));
  for (int k = 0; k < steps; ++k) {
    ASSERT_EQ(sim.write(k * kMs, cmd), HardwareStatus::Ok);
    ASSERT_EQ(sim.read(k * kMs, kMs, st), HardwareStatus::Ok);
  }
  // After one time constant the error is e^-1 of the step (discretisation of tau to whole ms).
  const double expected = 0.01 * (1.0 - std::exp(-steps * 1e-3 / tau));
  EXPECT_NEAR(st.q[0], expected, 1e-9);
  for (int k = 0; k < 2000; ++k) {
    sim.write(0, cmd);
    sim.read(0, kMs, st);
  }
  EXPECT_NEAR(st.q[2], 0.01, 1e-9);
  EXPECT_NEAR(st.qd[2], 0.0, 1e-6);
}

TEST(SimServo, TracksARampWithFeedForwardExactly) {
  SimRobot sim(threeJoints(), {}, Eigen::Vector3d::Zero());
  sim.configure();
  sim.activate();
  JointCommand cmd;
  cmd.resize(3);
  JointState st;
  st.resize(3);
  for (int k = 0; k < 300; ++k) {
    const double t = k * 1e-3;
    cmd.q_d.setConstant(0.5 * t);
    cmd.qd_d.setConstant(0.5);
    sim.write(k * kMs, cmd);
    sim.read(k * kMs, kMs, st);
    // q(t+dt) = target(t+dt) exactly once the initial error has decayed (zero error here).
    EXPECT_NEAR(st.q[0], 0.5 * (t + 1e-3), 1e-12);
  }
}

TEST(SimServo, RespectsVelocityAndPositionLimits) {
  SimRobot sim(threeJoints(), {}, Eigen::Vector3d::Zero());
  sim.configure();
  sim.activate();
  JointCommand cmd;
  cmd.resize(3);
  cmd.q_d << 10.0, 10.0, -10.0;  // far outside (the sim is the mechanics: it has hard stops)
  JointState st;
  st.resize(3);
  double prev[3] = {0, 0, 0};
  for (int k = 0; k < 5000; ++k) {
    sim.write(0, cmd);
    sim.read(0, kMs, st);
    for (int j = 0; j < 3; ++j) {
      EXPECT_LE(std::abs(st.q[j] - prev[j]), threeJoints()[j].qd_max * 1e-3 + 1e-12);
      prev[j] = st.q[j];
    }
  }
  EXPECT_NEAR(st.q[0], 1.0, 1e-12);
  EXPECT_NEAR(st.q[1], 2.0, 1e-12);
  EXPECT_NEAR(st.q[2], -3.0, 1e-12);
  EXPECT_GT(sim.servo().velocityLimitHits(), 0u);
  EXPECT_GT(sim.servo().positionLimitHits(), 0u);
}

TEST(SimServo, NoiseIsDeterministicPerSeed) {
  ServoParams sp;
  sp.noise_stddev = 1e-3;
  sp.seed = 42;
  auto runOnce = [&](std::uint64_t seed) {
    sp.seed = seed;
    SimRobot sim(threeJoints(), sp, Eigen::Vector3d::Zero());
    sim.configure();
    sim.activate();
    JointState st;
    st.resize(3);
    Eigen::VectorXd trace(100);
    for (int k = 0; k < 100; ++k) {
      sim.read(0, kMs, st);
      trace[k] = st.q[0];
    }
    return trace;
  };
  const Eigen::VectorXd a = runOnce(42), b = runOnce(42), c = runOnce(43);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // Sample standard deviation close to the parameter (100 samples).
  const double mean = a.mean();
  const double sd = std::sqrt((a.array() - mean).square().sum() / 99.0);
  EXPECT_NEAR(sd, 1e-3, 3e-4);
}

TEST(SimServo, ReadWriteAllocateNothing) {
  ServoParams sp;
  sp.noise_stddev = 1e-4;
  SimRobot sim(threeJoints(), sp, Eigen::Vector3d::Zero());
  sim.configure();
  sim.activate();
  JointCommand cmd;
  cmd.resize(3);
  JointState st;
  st.resize(3);
  overstep::test::AllocationCounter counter;
  for (int k = 0; k < 100; ++k) {
    cmd.q_d.setConstant(0.001 * k);
    sim.write(k * kMs, cmd);
    sim.read(k * kMs, kMs, st);
  }
  EXPECT_EQ(counter.count(), 0u);
}

// ---------------------------------------------------------------------------------------------
class SafetyTest : public ::testing::Test {
 protected:
  SafetyParams params() {
    SafetyParams p;
    p.watchdog_timeout_ns = 5 * kMs;
    return p;
  }
  JointCommand cmd(double a, double b, double c, std::int64_t stamp) {
    JointCommand k;
    k.resize(3);
    k.q_d << a, b, c;
    k.stamp_ns = stamp;
    return k;
  }
  JointCommand out_ = [] {
    JointCommand k;
    k.resize(3);
    return k;
  }();
};

TEST_F(SafetyTest, ClampsPositionsVelocitiesAndRate) {
  SafetyFilter f(threeJoints(), params());
  f.start(Eigen::Vector3d::Zero(), 0);
  JointCommand in = cmd(5.0, -5.0, 0.001, 0);
  in.qd_d << 10.0, -10.0, 1.0;
  // A far target is rate-limited to qd_max * dt per cycle and finally clamped to the limit.
  for (int k = 1; k <= 2000; ++k) {
    in.stamp_ns = k * kMs;
    ASSERT_EQ(f.filter(k * kMs, 1e-3, in, out_), SafetyMode::Tracking);
    if (k == 1) {
      EXPECT_NEAR(out_.q_d[0], 2.0e-3, 1e-15);
      EXPECT_NEAR(out_.q_d[1], -1.0e-3, 1e-15);
      EXPECT_NEAR(out_.q_d[2], 0.001, 1e-15);
    }
    EXPECT_LE(out_.qd_d.cwiseAbs()[0], 2.0);
  }
  EXPECT_DOUBLE_EQ(out_.q_d[0], 1.0);
  EXPECT_DOUBLE_EQ(out_.q_d[1], -0.5);
  EXPECT_DOUBLE_EQ(out_.qd_d[0], 0.0);  // at the upper limit: no velocity outwards
  EXPECT_DOUBLE_EQ(out_.qd_d[1], 0.0);
  EXPECT_DOUBLE_EQ(out_.qd_d[2], 1.0);
  EXPECT_GT(f.counters().rate_limits, 0u);
  EXPECT_GT(f.counters().position_clamps, 0u);
  EXPECT_GT(f.counters().velocity_clamps, 0u);
}

TEST_F(SafetyTest, PositionMarginKeepsAwayFromLimits) {
  SafetyParams p = params();
  p.position_margin = 0.1;
  SafetyFilter f(threeJoints(), p);
  f.start(Eigen::Vector3d(0.85, 0, 0), 0);
  JointCommand in = cmd(1.0, 0, 0, 1 * kMs);
  for (int k = 1; k <= 100; ++k) {
    in.stamp_ns = k * kMs;
    f.filter(k * kMs, 1e-3, in, out_);
  }
  EXPECT_DOUBLE_EQ(out_.q_d[0], 0.9);
  SafetyParams bad = params();
  bad.position_margin = 0.8;  // joint a has range 2: margin 0.8*2 < 2 ok; joint b range 2.5 ok; c ok
  EXPECT_NO_THROW(SafetyFilter(threeJoints(), bad));
  bad.position_margin = 1.0;
  EXPECT_THROW(SafetyFilter(threeJoints(), bad), std::invalid_argument);
}

TEST_F(SafetyTest, WatchdogHoldsLastSafePostureAndResumes) {
  SafetyFilter f(threeJoints(), params());
  f.start(Eigen::Vector3d::Zero(), 0);
  JointCommand in = cmd(0.0005, 0, 0, 0);
  in.qd_d << 0.5, 0, 0;
  for (int k = 1; k <= 3; ++k) {
    in.stamp_ns = k * kMs;
    in.q_d[0] = 0.0005 * k;
    EXPECT_EQ(f.filter(k * kMs, 1e-3, in, out_), SafetyMode::Tracking);
  }
  const double held = out_.q_d[0];
  // The producer stops: the request gets older each cycle, then the watchdog holds.
  int holds = 0;
  for (int k = 4; k <= 20; ++k) {
    const SafetyMode m = f.filter(k * kMs, 1e-3, in, out_);
    if (m == SafetyMode::Hold) {
      ++holds;
      EXPECT_DOUBLE_EQ(out_.q_d[0], held);
      EXPECT_DOUBLE_EQ(out_.qd_d[0], 0.0);
    }
  }
  EXPECT_EQ(holds, 20 - 3 - 5);  // stale after more than 5 ms
  EXPECT_EQ(f.counters().watchdog_trips, 1u);
  // Invalid values hold too.
  JointCommand bad = cmd(NAN, 0, 0, 21 * kMs);
  EXPECT_EQ(f.filter(21 * kMs, 1e-3, bad, out_), SafetyMode::Hold);
  EXPECT_EQ(f.counters().invalid_commands, 1u);
  // Fresh targets resume, rate-limited from the held posture (no jump).
  JointCommand far = cmd(0.9, 0, 0, 22 * kMs);
  EXPECT_EQ(f.filter(22 * kMs, 1e-3, far, out_), SafetyMode::Tracking);
  EXPECT_NEAR(out_.q_d[0], held + 2.0e-3, 1e-15);
}

TEST_F(SafetyTest, EStopLatchesAndCannotBeBypassed) {
  SafetyFilter f(threeJoints(), params());
  f.start(Eigen::Vector3d::Zero(), 0);
  JointCommand in = cmd(0.0, 0, 0, 0);
  for (int k = 1; k <= 10; ++k) {
    in.q_d[0] = 0.001 * k;
    in.stamp_ns = k * kMs;
    f.filter(k * kMs, 1e-3, in, out_);
  }
  const double at_stop = out_.q_d[0];
  f.triggerEStop();
  for (int k = 11; k <= 200; ++k) {
    in.q_d[0] = 0.001 * k;  // fresh, valid, in-limit commands keep arriving ...
    in.stamp_ns = k * kMs;
    EXPECT_EQ(f.filter(k * kMs, 1e-3, in, out_), SafetyMode::EStop);  // ... and are ignored
    EXPECT_DOUBLE_EQ(out_.q_d[0], at_stop);
    EXPECT_DOUBLE_EQ(out_.qd_d[0], 0.0);
  }
  EXPECT_TRUE(f.estopLatched());
  EXPECT_EQ(f.counters().estops, 1u);
  EXPECT_EQ(f.counters().estop_rejected_cycles, 190u);

  JointState meas;
  meas.resize(3);
  meas.q << at_stop, 0, 0;
  // Not while the robot moves.
  meas.qd << 0.5, 0, 0;
  EXPECT_EQ(f.resetEStop(meas), EStopResetResult::RobotMoving);
  // Not while the input is asserted.
  meas.qd.setZero();
  f.setEStopInput(true);
  EXPECT_EQ(f.resetEStop(meas), EStopResetResult::InputAsserted);
  EXPECT_EQ(f.filter(201 * kMs, 1e-3, in, out_), SafetyMode::EStop);
  f.setEStopInput(false);
  // Not outside the limits.
  meas.q << 1.5, 0, 0;
  EXPECT_EQ(f.resetEStop(meas), EStopResetResult::OutsideLimits);
  EXPECT_TRUE(f.estopLatched());
  // Safe state: reset works; motion resumes rate-limited from the held posture.
  meas.q << at_stop, 0, 0;
  EXPECT_EQ(f.resetEStop(meas), EStopResetResult::Ok);
  EXPECT_FALSE(f.estopLatched());
  EXPECT_EQ(f.resetEStop(meas), EStopResetResult::NotLatched);
  in.stamp_ns = 202 * kMs;
  EXPECT_EQ(f.filter(202 * kMs, 1e-3, in, out_), SafetyMode::Tracking);
  EXPECT_NEAR(out_.q_d[0], at_stop + 2.0e-3, 1e-15);
}

TEST_F(SafetyTest, EStopFromAnotherThreadLatches) {
  SafetyFilter f(threeJoints(), params());
  f.start(Eigen::Vector3d::Zero(), 0);
  std::thread t([&] { f.triggerEStop(); });
  t.join();
  JointCommand in = cmd(0.001, 0, 0, 1 * kMs);
  EXPECT_EQ(f.filter(1 * kMs, 1e-3, in, out_), SafetyMode::EStop);
}

TEST_F(SafetyTest, FilterAllocatesNothing) {
  SafetyFilter f(threeJoints(), params());
  f.start(Eigen::Vector3d::Zero(), 0);
  JointCommand in = cmd(0.1, 0.1, 0.1, 0);
  overstep::test::AllocationCounter counter;
  for (int k = 1; k < 100; ++k) {
    in.stamp_ns = k * kMs;
    f.filter(k * kMs, 1e-3, in, out_);
  }
  f.triggerEStop();
  f.filter(100 * kMs, 1e-3, in, out_);
  EXPECT_EQ(counter.count(), 0u);
}
