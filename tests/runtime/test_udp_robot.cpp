// The control stage on the `udp` backend against a robot in another process: tests/support/
// udp_peer.cpp, written from control/UDP_PROTOCOL.md alone, on 127.0.0.1, with its fault
// injection (loss, delay, duplication, reordering, corruption, silence, its e-stop button). Real
// time, the loop on its own thread; bounded waits only, no timing assertions.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <regex>
#include <sstream>
#include <thread>

#include "daemon/daemon_process.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/sim/scene.hpp"
#include "support/wait.hpp"
#include "support/build_paths.hpp"

namespace rt = overstep::runtime;
namespace ctl = overstep::control;
namespace pl = overstep::planning;
using overstep::testing::Child;
using overstep::testing::TempDir;
using namespace std::chrono_literals;

namespace {

using overstep::test::waitUntil;

rt::WalkOptions udpWalk() {
  rt::WalkOptions o;
  o.scene = std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/flat_floor.yaml";
  o.robot = "lola";
  o.control_file = rt::defaultControlFile(o.robot);
  o.has_goal = true;
  o.goal_x = 0.6;
  o.evaluate = false;
  o.hardware = "udp";
  o.udp.local = {"127.0.0.1", 0};
  o.udp.activation_timeout_ns = 10'000'000'000;  // generous: the machine is loaded
  // Generous watchdogs for a loaded test machine; the faults injected below are far longer.
  o.udp.state_timeout_ns = 100'000'000;
  o.state_hold_timeout_ns = 100'000'000;
  o.state_estop_timeout_ns = 400'000'000;
  o.safety.watchdog_timeout_ns = 100'000'000;
  return o;
}

/// What the loop did, cycle by cycle (the first cycle's posture, the task error while tracking).
class Watch final : public ctl::CycleObserver {
 public:
  void onCycle(double, bool has_reference, const ctl::ControlDiagnostics& d, const Eigen::VectorXd& q,
               const Eigen::VectorXd&, const ctl::JointState& measured, const ctl::JointCommand& sent) noexcept override {
    if (cycles == 0) {
      first_q = q;
      first_measured = measured.q;
    }
    ++cycles;
    if (has_reference) {
      ++tracking;
      if (d.task_error_position > max_task_error) max_task_error = d.task_error_position;
    }
    if (sent.estop) ++estop_commands;
  }
  std::atomic<long> cycles{0}, tracking{0}, estop_commands{0};
  std::atomic<double> max_task_error{0.0};
  Eigen::VectorXd first_q, first_measured;
};

/// The stage's state and recovery counters, for a failure message.
std::string describe(const ctl::ControlStageStats& s) {
  std::ostringstream o;
  o << "reference_time " << s.reference_time << " estop_latched " << s.estop_latched << " robot_estop "
    << s.robot_estop << " state_hold " << s.state_hold << " state_holds " << s.state_holds << " state_estops "
    << s.state_estops << " robot_estops " << s.robot_estops << " approaches " << s.approaches << " approaching "
    << s.approaching << " state_age " << s.state_age << " missed_cycles " << s.missed_cycles << " stall_pauses "
    << s.stall_pauses << " watchdog_trips " << s.watchdog_trips;
  return o.str();
}

struct Robot {
  overstep::sim::Scene scene = overstep::sim::loadScene(udpWalk().scene);
  TempDir dir;
  std::unique_ptr<rt::WalkPipeline> w;
  rt::LegPlan leg;
  Eigen::VectorXd q0;      ///< model state consistent with the pattern's start
  Eigen::VectorXd q_peer;  ///< where the robot really stands (actuated)
  std::unique_ptr<Child> peer;
  std::uint16_t port = 0;

  explicit Robot(const std::vector<std::string>& faults, rt::WalkOptions o = udpWalk()) {
    // Plan on a sim-backed copy of the options (planning does not touch the hardware).
    w = std::make_unique<rt::WalkPipeline>(o, rt::sceneWorld(scene));
    const pl::Stance st =
        w->standingAt(scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
    leg = w->planLeg(st, pl::FootstepGoal::pose(0.6, 0.0, 0.0),
                     Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()), {});
    if (!leg.ok) return;
    q0 = w->initialPosture(*leg.pattern);
    const int na = w->model().nq() - w->model().nBaseJoints();
    // The robot stands a little off the planned start posture (0.04 rad on every other joint).
    const auto joints = ctl::actuatedJointSpecs(w->model());
    q_peer = q0.tail(na);
    for (int j = 0; j < na; j += 2) {
      const auto& js = joints[static_cast<std::size_t>(j)];
      const double d = q_peer[j] + 0.04 < js.q_max - 0.05 ? 0.04 : -0.04;
      q_peer[j] += d;
    }
    std::string qs;
    for (int j = 0; j < na; ++j) qs += (j ? "," : "") + std::to_string(q_peer[j]);
    std::vector<std::string> args{"--joints", std::to_string(na), "--port", "0", "--q0", qs, "--watchdog-ms", "200"};
    args.insert(args.end(), faults.begin(), faults.end());
    peer = std::make_unique<Child>(OVERSTEP_UDP_PEER, args, dir, std::map<std::string, std::string>{}, "peer");
    const std::regex re("listening 127\\.0\\.0\\.1:([0-9]+)");
    waitUntil(
        [&] {
          std::smatch m;
          const std::string out = peer->out();
          if (!std::regex_search(out, m, re)) return false;
          port = static_cast<std::uint16_t>(std::stoi(m[1]));
          return true;
        },
        10s);
    // q_peer is what the peer was told, to 6 digits: read it back the same way.
    for (int j = 0; j < na; ++j) q_peer[j] = std::stod(std::to_string(q_peer[j]));
  }

  std::unique_ptr<ctl::ControlStage> stage(const rt::WalkOptions& o_in = udpWalk()) {
    ctl::HardwareConfig h;
    h.backend = "udp";
    h.udp = o_in.udp;
    h.udp.remote = {"127.0.0.1", port};
    ctl::RtParams rtp;
    rtp.try_realtime = false;
    rtp.lock_memory = false;
    auto hw = ctl::makeHardware(h, ctl::actuatedJointSpecs(w->model()), q0.tail(q_peer.size()));
    return w->makeControlStage(q0, rtp, std::move(hw));
  }

  std::string peerOut() const { return peer ? peer->out() : ""; }
};

// Starts the loop on the leg's pattern; the robot starts where it stands.
struct Running {
  rt::PatternHandover handover;
  Watch watch;
  std::unique_ptr<ctl::ControlStage> stage;
  Running(Robot& r, const rt::WalkOptions& o = udpWalk()) : handover(r.w->tasks()) {
    stage = r.stage(o);
    stage->setObserver(&watch);
    handover.publish(r.leg.pattern);
    stage->setReferenceSource(&handover);
  }
  ctl::HardwareStatus activate() { return stage->activate(nullptr, true); }
};

}  // namespace

// Loss, delay, duplication, reordering and corruption of the robot's state packets: the robot
// walks the leg; the controller starts from the measured posture and approaches the planned one.
TEST(UdpRobot, WalksALegOverALossyLinkFromTheMeasuredPosture) {
  Robot r({"--drop", "0.05", "--duplicate", "0.05", "--reorder", "0.05", "--corrupt", "0.05", "--delay-ms", "1"});
  ASSERT_TRUE(r.leg.ok) << r.leg.message;
  ASSERT_NE(r.port, 0) << r.peerOut();
  Running run(r);
  ASSERT_EQ(run.activate(), ctl::HardwareStatus::Ok) << run.stage->hardware().lastError();
  ASSERT_TRUE(waitUntil([&] { return run.watch.cycles.load() > 0; }, 10s));
  const int na = static_cast<int>(r.q_peer.size());
  // The first cycle starts at the measured posture, not at zeros and not at the plan.
  ASSERT_EQ(run.watch.first_measured.size(), na);
  EXPECT_LT((run.watch.first_measured - r.q_peer).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((run.watch.first_q.tail(na) - r.q_peer).cwiseAbs().maxCoeff(), 0.01);  // one approach step at most
  EXPECT_EQ(run.stage->stats().approaches, 1u);
  const double duration = r.leg.pattern->duration();
  ASSERT_TRUE(waitUntil([&] { return run.handover.idle() || run.stage->stats().estop_latched; },
                        std::chrono::milliseconds(static_cast<long>(1000 * (duration + 60)))));
  const ctl::ControlStageStats st = run.stage->stats();
  EXPECT_FALSE(st.estop_latched);
  EXPECT_EQ(st.state_estops, 0u);
  EXPECT_TRUE(run.handover.idle());
  EXPECT_GT(run.watch.tracking.load(), 0);
  // Tracking after the approach: the reference starts where the approach ended.
  EXPECT_LT(run.watch.max_task_error.load(), 0.01) << "m";
  auto& hw = static_cast<ctl::UdpHardware&>(run.stage->hardware());
  EXPECT_GT(hw.rx().lost.load(), 0u);
  EXPECT_GT(hw.rx().stale.load(), 0u);  // duplicates and reordered packets
  EXPECT_GT(hw.rx().by_error[static_cast<int>(ctl::udp::DecodeError::BadCrc)].load(), 0u);
  EXPECT_EQ(run.watch.estop_commands.load(), 0);
  std::printf("udp walk: %llu states received, %llu accepted, %llu lost, %llu stale, %llu bad_crc; approach %.2f s; "
              "max task error while tracking %.3f mm; %ld cycles\n",
              static_cast<unsigned long long>(hw.rx().datagrams.load()),
              static_cast<unsigned long long>(hw.rx().accepted.load()), static_cast<unsigned long long>(hw.rx().lost.load()),
              static_cast<unsigned long long>(hw.rx().stale.load()),
              static_cast<unsigned long long>(hw.rx().by_error[static_cast<int>(ctl::udp::DecodeError::BadCrc)].load()),
              st.approach_duration, 1e3 * run.watch.max_task_error.load(), run.watch.cycles.load());
  EXPECT_EQ(run.stage->deactivate(), ctl::HardwareStatus::Ok);
  r.peer->signal(SIGTERM);
  r.peer->wait(10s);
  EXPECT_NE(r.peerOut().find("stats"), std::string::npos);
  EXPECT_EQ(r.peerOut().find("estop latched"), std::string::npos) << r.peerOut();
}

// A 1 s silence of the robot: hold, then the latching e-stop, whose flag rides on every command;
// recovery: our reset, then the robot's; the walk resumes where it stopped.
TEST(UdpRobot, StateLossHoldsThenLatchesTheEStopAndRecovers) {
  Robot r({"--silence-ms", "1000"});
  ASSERT_TRUE(r.leg.ok) << r.leg.message;
  ASSERT_NE(r.port, 0) << r.peerOut();
  Running run(r);
  ASSERT_EQ(run.activate(), ctl::HardwareStatus::Ok) << run.stage->hardware().lastError();
  ASSERT_TRUE(waitUntil([&] { return run.stage->stats().reference_time > 0.5; }, 60s));
  r.peer->signal(SIGUSR2);  // silent for 1 s
  ASSERT_TRUE(waitUntil([&] { return run.stage->stats().estop_latched; }, 20s)) << r.peerOut();
  ctl::ControlStageStats st = run.stage->stats();
  EXPECT_GE(st.state_holds, 1u);
  EXPECT_EQ(st.state_estops, 1u);
  ASSERT_TRUE(waitUntil([&] { return r.peerOut().find("estop latched by command") != std::string::npos; }, 20s))
      << r.peerOut();
  ASSERT_TRUE(waitUntil([&] { return r.peerOut().find("talking") != std::string::npos; }, 20s));
  // Frozen: the reference clock does not move while the e-stop is latched.
  const double t_stop = run.stage->stats().reference_time;
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(run.stage->stats().reference_time, t_stop);
  EXPECT_GT(run.watch.estop_commands.load(), 0);
  // Recovery: our reset first (fresh state, robot at rest), then the robot's.
  ASSERT_TRUE(waitUntil(
      [&] {
        run.stage->resetEStop();
        return !run.stage->stats().estop_latched;
      },
      20s));
  r.peer->signal(SIGHUP);
  ASSERT_TRUE(waitUntil([&] { return run.stage->stats().reference_time > t_stop + 0.2; }, 30s))
      << describe(run.stage->stats()) << "\n" << r.peerOut();
  st = run.stage->stats();
  EXPECT_FALSE(st.estop_latched);
  EXPECT_EQ(st.approaches, 2u);  // start-up, and back to where it stopped
  EXPECT_EQ(run.stage->deactivate(), ctl::HardwareStatus::Ok);
}

// The robot's e-stop button stops the controller; nothing moves until the robot releases it.
TEST(UdpRobot, TheRobotsEStopStopsTheController) {
  Robot r({});
  ASSERT_TRUE(r.leg.ok) << r.leg.message;
  ASSERT_NE(r.port, 0) << r.peerOut();
  Running run(r);
  ASSERT_EQ(run.activate(), ctl::HardwareStatus::Ok) << run.stage->hardware().lastError();
  ASSERT_TRUE(waitUntil([&] { return run.stage->stats().reference_time > 0.5; }, 60s));
  r.peer->signal(SIGUSR1);
  ASSERT_TRUE(waitUntil([&] { return run.stage->stats().estop_latched; }, 20s)) << r.peerOut();
  ctl::ControlStageStats st = run.stage->stats();
  EXPECT_EQ(st.robot_estops, 1u);
  EXPECT_TRUE(st.robot_estop);
  EXPECT_EQ(st.state_estops, 0u);
  // Our reset succeeds, but while the robot reports its e-stop the reference stays where it was.
  ASSERT_TRUE(waitUntil(
      [&] {
        run.stage->resetEStop();
        return !run.stage->stats().estop_latched;
      },
      20s));
  const double t_stop = run.stage->stats().reference_time;
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(run.stage->stats().reference_time, t_stop);
  r.peer->signal(SIGHUP);  // released on the robot
  ASSERT_TRUE(waitUntil([&] { return run.stage->stats().reference_time > t_stop + 0.2; }, 30s)) << r.peerOut();
  EXPECT_FALSE(run.stage->stats().robot_estop);
  EXPECT_EQ(run.stage->deactivate(), ctl::HardwareStatus::Ok);
}

// No robot: activation waits for it (bounded) and fails with the reason.
TEST(UdpRobot, ActivationWithoutARobotFailsClearly) {
  Robot r({});
  ASSERT_TRUE(r.leg.ok) << r.leg.message;
  r.peer->signal(SIGTERM);
  r.peer->wait(10s);
  rt::WalkOptions o = udpWalk();
  o.udp.activation_timeout_ns = 200'000'000;
  Running run(r, o);
  EXPECT_EQ(run.activate(), ctl::HardwareStatus::Error);
  const std::string err = run.stage->hardware().lastError();
  EXPECT_NE(err.find("no valid state from the robot at 127.0.0.1:" + std::to_string(r.port) + " within 200 ms"),
            std::string::npos)
      << err;
  EXPECT_FALSE(run.stage->stats().running);
}

// The start-up approach on its own, deterministic (sim robot standing off the plan, cycles
// stepped by hand): the controller starts at the measured posture, moves along a minimum-jerk
// path no faster than the approach's speed bound, ends exactly at the planned posture, and only
// then the pattern's clock starts.
TEST(StartApproach, FromTheMeasuredPostureToThePlannedOneWithinTheSpeedBound) {
  rt::WalkOptions o = udpWalk();
  o.hardware = "sim";
  const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
  rt::WalkPipeline w(o, rt::sceneWorld(scene));
  const pl::Stance st = w.standingAt(scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
  const auto standing = w.standing(st);
  const Eigen::VectorXd q0 = w.initialPosture(*standing);
  const int na = w.model().nq() - w.model().nBaseJoints();
  const auto joints = ctl::actuatedJointSpecs(w.model());
  Eigen::VectorXd q_robot = q0.tail(na);
  q_robot[3] += 0.2;  // one joint 0.2 rad off
  ctl::RtParams rtp;
  rtp.try_realtime = false;
  rtp.lock_memory = false;
  auto stage = w.makeControlStage(q0, rtp, std::make_unique<ctl::SimRobot>(joints, o.servo, q_robot));
  rt::PatternHandover handover(w.tasks());
  handover.publish(standing);
  Watch watch;
  stage->setObserver(&watch);
  stage->setReferenceSource(&handover);
  ASSERT_EQ(stage->activate(nullptr, false), ctl::HardwareStatus::Ok);
  const double T = stage->stats().approach_duration;
  EXPECT_EQ(stage->stats().approaches, 1u);
  // 1.875 * 0.2 / (0.2 * qd_max), or the 0.5 s minimum.
  EXPECT_NEAR(T, std::max(0.5, 1.875 * 0.2 / (0.2 * joints[3].qd_max)), 1e-9);
  Eigen::VectorXd prev = q_robot, at_end;
  double max_speed = 0.0;
  const auto cycles = static_cast<std::int64_t>(std::ceil(T / 1e-3)) + 5;
  for (std::int64_t k = 0; k < cycles; ++k) {
    stage->stepOnce(1'000'000'000 + k * 1'000'000);
    const Eigen::VectorXd q = stage->controller().q().tail(na);
    max_speed = std::max(max_speed, std::abs(q[3] - prev[3]) / 1e-3);
    prev = q;
    if (at_end.size() == 0 && !stage->stats().approaching) at_end = q;
  }
  ASSERT_EQ(at_end.size(), na);
  EXPECT_LT((at_end - q0.tail(na)).cwiseAbs().maxCoeff(), 1e-12);  // the approach ends exactly there
  EXPECT_LT((watch.first_q.tail(na) - q_robot).cwiseAbs().maxCoeff(), 1e-3);  // started where the robot stood
  EXPECT_LE(max_speed, 0.2 * joints[3].qd_max * 1.001);
  EXPECT_FALSE(stage->stats().approaching);
  EXPECT_GT(watch.tracking.load(), 0);  // the pattern runs after the approach
  EXPECT_LT(stage->stats().reference_time, 0.01);  // ... and its clock started at the approach's end
  EXPECT_EQ(stage->deactivate(), ctl::HardwareStatus::Ok);
}
