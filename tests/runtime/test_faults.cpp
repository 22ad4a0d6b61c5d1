// Faults of the 1 kHz loop on a real walk (flat floor, lola, sim robot), injected
// deterministically; every one ends in a safe posture with no joint limit exceeded.
//
// Overruns:  the test drives ControlStage::update()
// itself with the deadlines a late loop would hand it (RtLoop skips the deadlines already past),
// so every run sees the same misses on any machine. The catch-up policy (control_stage.hpp) must
// keep the model state on the reference (no lag, bounded task error), keep the safety filter
// free of clamps and rate limits, and end where a run without misses ends.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace pl = overstep::planning;
namespace rt = overstep::runtime;
namespace ctl = overstep::control;

namespace {

rt::WalkOptions flatWalk() {
  rt::WalkOptions o;
  o.scene = std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/flat_floor.yaml";
  o.control_file = rt::defaultControlFile("lola");
  o.has_goal = true;
  o.goal_x = 0.9;
  o.evaluate = false;  // the overrun handling is what is judged, not the step parameters
  o.planner_time_budget = 600.0;
  return o;
}

struct RunResult {
  double max_task_error = 0.0;
  double final_reference_time = 0.0;
  Eigen::VectorXd q_end;
  ctl::SafetyCounters safety;
  ctl::ControlStageStats stats;
  double min_joint_margin = INFINITY;
  double max_velocity_ratio = 0.0;
};

/// Records what every controller step did (catch-up steps included).
class Watch final : public ctl::CycleObserver {
 public:
  double max_task_error = 0.0, min_margin = INFINITY, max_vratio = 0.0;
  std::size_t steps = 0;
  void onCycle(double, bool has_ref, const ctl::ControlDiagnostics& d, const Eigen::VectorXd&,
               const Eigen::VectorXd&, const ctl::JointState&, const ctl::JointCommand&) noexcept override {
    if (!has_ref) return;
    ++steps;
    max_task_error = std::max(max_task_error, d.task_error_position);
    min_margin = std::min(min_margin, d.joint_margin);
    max_vratio = std::max(max_vratio, d.max_velocity_ratio);
  }
};

/// Runs the pattern for `cycles` grid periods; skip(k) = deadlines skipped after cycle k.
template <class Skip>
RunResult drive(rt::WalkPipeline& w, const std::shared_ptr<const pl::WalkingPattern>& pattern, const Eigen::VectorXd& q0,
          std::int64_t cycles, Skip skip) {
  ctl::RtParams rt;
  rt.try_realtime = false;
  rt.lock_memory = false;
  auto stage = w.makeControlStage(q0, rt);
  pl::PatternReferenceSource source(pattern, w.tasks());
  Watch watch;
  stage->setObserver(&watch);
  stage->setReferenceSource(&source);
  EXPECT_EQ(stage->activate(nullptr, /*start_thread=*/false), ctl::HardwareStatus::Ok);
  const std::int64_t period = rt.period_ns, t0 = 1'000'000'000;
  std::int64_t k = 0;
  for (std::int64_t c = 0; k <= cycles; ++c) {
    const std::int64_t deadline = t0 + k * period;
    stage->update(deadline + 20'000, deadline, period);  // woken 20 us late, as a loaded OS does
    k += 1 + skip(c);
  }
  RunResult r;
  r.max_task_error = watch.max_task_error;
  r.min_joint_margin = watch.min_margin;
  r.max_velocity_ratio = watch.max_vratio;
  r.stats = stage->stats();
  r.final_reference_time = r.stats.reference_time;
  r.q_end = stage->controller().q();
  r.safety = stage->safety().counters();
  EXPECT_EQ(stage->deactivate(), ctl::HardwareStatus::Ok);
  return r;
}

class Faults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const rt::WalkOptions o = flatWalk();
    const overstep::sim::Scene scene = overstep::sim::loadScene(o.scene);
    world_ = new rt::WalkPipeline(o, rt::sceneWorld(scene));
    const pl::Stance start =
        world_->standingAt(scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
    const auto standing = world_->standing(start);
    q0_ = new Eigen::VectorXd(world_->initialPosture(*standing));
    const Eigen::Vector3d nan = Eigen::Vector3d::Constant(NAN);
    leg_ = new rt::LegPlan(world_->planLeg(start, pl::FootstepGoal::pose(o.goal_x, o.goal_y, o.goal_yaw), nan, *q0_));
    if (leg_->ok) *q0_ = world_->initialPosture(*leg_->pattern, *q0_);
  }
  static void TearDownTestSuite() {
    delete leg_;
    delete q0_;
    delete world_;
  }
  static std::int64_t cycles() { return static_cast<std::int64_t>(std::ceil((leg_->pattern->duration() + 0.3) / 1e-3)); }

  static rt::WalkPipeline* world_;
  static Eigen::VectorXd* q0_;
  static rt::LegPlan* leg_;
};
rt::WalkPipeline* Faults::world_ = nullptr;
Eigen::VectorXd* Faults::q0_ = nullptr;
rt::LegPlan* Faults::leg_ = nullptr;

}  // namespace

// Every 23rd cycle overruns by 1, 2 or 3 periods (a 10 % miss rate, far worse than a loaded
// machine): the walk ends where the undisturbed walk ends, the task error stays within 1 mm and
// within a few micrometres of the undisturbed run's, and the safety filter never intervenes.
TEST_F(Faults, ShortMissesAreCaughtUpExactly) {
  ASSERT_TRUE(leg_->ok) << leg_->message;
  ASSERT_GE(leg_->steps, 2);
  const RunResult ref = drive(*world_, leg_->pattern, *q0_, cycles(), [](std::int64_t) { return 0; });
  const RunResult late = drive(*world_, leg_->pattern, *q0_, cycles(),
                         [](std::int64_t c) { return c % 23 == 22 ? 1 + (c / 23) % 3 : 0; });
  EXPECT_EQ(ref.stats.missed_cycles, 0u);
  EXPECT_GT(late.stats.catch_up_events, 40u);
  EXPECT_GE(late.stats.catch_up_steps, 2 * late.stats.catch_up_events - late.stats.catch_up_events / 2);
  // The reference advanced with wall time: both runs end at the same reference time.
  EXPECT_NEAR(late.final_reference_time, ref.final_reference_time, 1e-9);
  EXPECT_LE(ref.max_task_error, 1e-3);
  EXPECT_LE(late.max_task_error, 1e-3);
  EXPECT_LE(late.max_task_error, ref.max_task_error + 20e-6);
  // Catch-up steps are the missed cycles' own steps: the state ends where the reference run ends
  // up to the input drift term of eq. 29, K_u (q_R − q_M), through which the servo's measurement
  // (taken at the late cycles' real times) enters: lola's K_u = 5/s leaves 0.2 mrad.
  EXPECT_LT((late.q_end - ref.q_end).cwiseAbs().maxCoeff(), 5e-4);
  for (const RunResult* r : {&ref, &late}) {
    EXPECT_EQ(r->safety.velocity_clamps, 0u);
    EXPECT_EQ(r->safety.position_clamps, 0u);
    EXPECT_EQ(r->safety.rate_limits, 0u);
    EXPECT_EQ(r->safety.watchdog_trips, 0u);
    EXPECT_GT(r->min_joint_margin, 0.0);
    EXPECT_LE(r->max_velocity_ratio, 1.0);
    EXPECT_EQ(r->stats.controller_failures, 0u);
  }
}

// Long stalls (25 and 60 periods, beyond max_catch_up_steps = 16) are integrated in a few longer steps:
// still no clamp and no lag, the task error bounded by a millimetre (the redundant joints may take
// another path through the nullspace than the undisturbed run's).
TEST_F(Faults, LongStallsStayBoundedAndUnclamped) {
  ASSERT_TRUE(leg_->ok) << leg_->message;
  const RunResult ref = drive(*world_, leg_->pattern, *q0_, cycles(), [](std::int64_t) { return 0; });
  const RunResult late = drive(*world_, leg_->pattern, *q0_, cycles(),
                         [](std::int64_t c) { return c % 250 == 150 ? (c % 500 == 150 ? 25 : 60) : 0; });
  EXPECT_GE(late.stats.catch_up_events, 3u);
  EXPECT_NEAR(late.final_reference_time, ref.final_reference_time, 1e-9);
  EXPECT_LE(late.max_task_error, 1e-3);
  EXPECT_EQ(late.safety.velocity_clamps, 0u);
  EXPECT_EQ(late.safety.position_clamps, 0u);
  EXPECT_EQ(late.safety.rate_limits, 0u);
  EXPECT_GT(late.min_joint_margin, 0.0);
  EXPECT_LE(late.max_velocity_ratio, 1.0);
}

// Stalls of the whole loop (a stopped thread, a suspended process): a 1 s gap is integrated in
// steps of at most max_catch_up_step (2 ms; a 2 s gap in 16 equal steps of 125 ms made the drift
// feedback diverge: 1958 position clamps, joint margins of -3e5 rad); a 2.5 s gap is caught up
// over max_catch_up_time (2 s) and the reference pauses for the rest, so that the walk ends
// 0.5 s of grid later at the same reference time. Nothing is clamped, no limit is reached.
TEST_F(Faults, StallsOfSecondsStayStableAndTheReferencePausesBeyondTheCatchUp) {
  ASSERT_TRUE(leg_->ok) << leg_->message;
  const RunResult ref = drive(*world_, leg_->pattern, *q0_, cycles(), [](std::int64_t) { return 0; });
  for (const std::int64_t stall_ms : {1000, 2500}) {
    SCOPED_TRACE(stall_ms);
    const std::int64_t paused_ms = std::max<std::int64_t>(0, stall_ms - 2000);
    const RunResult late = drive(*world_, leg_->pattern, *q0_, cycles() + paused_ms,
                                 [stall_ms](std::int64_t c) { return c == 1200 ? stall_ms : 0; });
    EXPECT_EQ(late.stats.catch_up_events, 1u);
    EXPECT_GE(late.stats.catch_up_steps, static_cast<std::uint64_t>(std::min<std::int64_t>(stall_ms, 2000) / 2));
    EXPECT_EQ(late.stats.stall_pauses, paused_ms > 0 ? 1u : 0u);
    EXPECT_NEAR(late.final_reference_time, ref.final_reference_time, 1e-9);
    EXPECT_LE(late.max_task_error, 1e-3);
    EXPECT_EQ(late.safety.velocity_clamps, 0u);
    EXPECT_EQ(late.safety.position_clamps, 0u);
    EXPECT_GT(late.min_joint_margin, 0.0);
    EXPECT_LE(late.max_velocity_ratio, 1.0);
  }
}

// ---- faulty joint readings --------------------------------------------------------------------

namespace {

/// The sim robot, with one reading corrupted from cycle `at` on (a broken encoder or link).
class FaultyRobot final : public ctl::HardwareComponent {
 public:
  enum class Fault { NaN, OutOfRange };
  FaultyRobot(std::vector<ctl::JointSpec> joints, const Eigen::VectorXd& q0, Fault f, int at)
      : HardwareComponent(joints), inner_(joints, ctl::ServoParams{}, q0), joints_(std::move(joints)), fault_(f), at_(at) {}
  const char* backendName() const override { return "faulty-sim"; }
  const ctl::SimRobot& inner() const { return inner_; }

 protected:
  ctl::HardwareStatus onConfigure() override { return inner_.configure(); }
  ctl::HardwareStatus onActivate() override { return inner_.activate(); }
  ctl::HardwareStatus onDeactivate() override { return inner_.deactivate(); }
  ctl::HardwareStatus onRead(std::int64_t now, std::int64_t period, ctl::JointState& out) noexcept override {
    const ctl::HardwareStatus s = inner_.read(now, period, out);
    if (++reads_ >= at_) {
      if (fault_ == Fault::NaN) out.q[3] = NAN;
      else out.q[5] = joints_[5].q_max + 0.3;
    }
    return s;
  }
  ctl::HardwareStatus onWrite(std::int64_t now, const ctl::JointCommand& cmd) noexcept override {
    return inner_.write(now, cmd);
  }

 private:
  ctl::SimRobot inner_;
  std::vector<ctl::JointSpec> joints_;
  Fault fault_;
  int at_, reads_ = 0;
};

/// Every command sent and where it stops changing.
class SentWatch final : public ctl::CycleObserver {
 public:
  explicit SentWatch(std::vector<ctl::JointSpec> j) : joints(std::move(j)) {}
  std::vector<ctl::JointSpec> joints;
  bool within_limits = true;
  int cycles = 0;
  Eigen::VectorXd last;
  int changes_after_estop = 0;
  const ctl::ControlStage* stage = nullptr;
  void onCycle(double, bool, const ctl::ControlDiagnostics&, const Eigen::VectorXd&, const Eigen::VectorXd&,
               const ctl::JointState&, const ctl::JointCommand& sent) noexcept override {
    ++cycles;
    if (sent.q_d.size() != static_cast<Eigen::Index>(joints.size())) return;
    for (std::size_t i = 0; i < joints.size(); ++i) {
      const double q = sent.q_d[static_cast<Eigen::Index>(i)];
      if (!(q >= joints[i].q_min && q <= joints[i].q_max)) within_limits = false;
    }
    if (stage != nullptr && stage->safety().estopLatched()) {
      if (last.size() == sent.q_d.size() && (sent.q_d - last).cwiseAbs().maxCoeff() > 0.0) ++changes_after_estop;
      if (sent.qd_d.size() > 0 && sent.qd_d.cwiseAbs().maxCoeff() > 0.0) ++changes_after_estop;
    }
    last = sent.q_d;
  }
};

void walkWithFault(rt::WalkPipeline& w, const rt::LegPlan& leg, const Eigen::VectorXd& q0, FaultyRobot::Fault f) {
  const auto joints = ctl::actuatedJointSpecs(w.model());
  const int na = w.model().nq() - w.model().nBaseJoints();
  const int at = 1500;  // mid-walk: after the weight shift, in the first steps
  auto hw = std::make_unique<FaultyRobot>(joints, q0.tail(na), f, at);
  const FaultyRobot* robot = hw.get();
  ctl::ControlStageConfig cfg;
  cfg.feedback = w.options().feedback;
  cfg.safety = w.options().safety;
  cfg.rt.try_realtime = false;
  cfg.rt.lock_memory = false;
  ctl::ControlStage stage(w.model(), w.tasks(), w.costs(), std::move(hw), cfg);
  ASSERT_EQ(stage.configure(), ctl::HardwareStatus::Ok);
  stage.setInitialState(q0);
  pl::PatternReferenceSource source(leg.pattern, w.tasks());
  SentWatch watch(joints);
  watch.stage = &stage;
  stage.setObserver(&watch);
  stage.setReferenceSource(&source);
  ASSERT_EQ(stage.activate(nullptr, false), ctl::HardwareStatus::Ok);
  const auto cycles = static_cast<std::int64_t>(std::ceil(leg.pattern->duration() / 1e-3));
  Eigen::VectorXd held;
  for (std::int64_t k = 0; k < cycles; ++k) {
    stage.stepOnce(1'000'000'000 + k * 1'000'000);
    if (k == at + 1) held = stage.safety().lastOutput().q_d;
  }
  EXPECT_TRUE(stage.safety().estopLatched());
  EXPECT_GE(stage.safety().counters().invalid_measurements, 1u);
  EXPECT_GE(stage.safety().counters().estops, 1u);
  // From the fault on, the posture held at the stop is sent, at rest, to the end.
  EXPECT_EQ(watch.changes_after_estop, 0);
  ASSERT_EQ(held.size(), na);
  EXPECT_EQ((stage.safety().lastOutput().q_d - held).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(watch.within_limits);
  // The robot itself never left its joint range.
  for (int i = 0; i < na; ++i) {
    EXPECT_GE(robot->inner().servo().q()[i], joints[static_cast<std::size_t>(i)].q_min) << joints[static_cast<std::size_t>(i)].name;
    EXPECT_LE(robot->inner().servo().q()[i], joints[static_cast<std::size_t>(i)].q_max) << joints[static_cast<std::size_t>(i)].name;
  }
  // The e-stop stays latched: a reset is refused while the readings are faulty.
  EXPECT_EQ(stage.safety().mode(), ctl::SafetyMode::EStop);
  EXPECT_EQ(stage.deactivate(), ctl::HardwareStatus::Ok);
}

}  // namespace

// A NaN joint reading mid-walk latches the e-stop: the last safe posture is held, at rest.
TEST_F(Faults, NaNJointReadingEStops) {
  ASSERT_TRUE(leg_->ok) << leg_->message;
  walkWithFault(*world_, *leg_, *q0_, FaultyRobot::Fault::NaN);
}

// A reading beyond a joint's limit (a broken encoder) does the same.
TEST_F(Faults, OutOfRangeJointReadingEStops) {
  ASSERT_TRUE(leg_->ok) << leg_->message;
  walkWithFault(*world_, *leg_, *q0_, FaultyRobot::Fault::OutOfRange);
}
