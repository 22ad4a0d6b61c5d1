// The walking stage of overstepd: one persistent control::ControlStage on the `sim` robot runs the
// 1 kHz loop on its own (real-time when permitted) thread for as long as the stage is active, and a
// planner thread walks a course on a scene leg after leg:
//
//   leg 0: start -> goal, leg 1: goal -> start, leg 2: start -> goal, ...
//
// With `course: out_and_back` the robot turns round at each end (the return leg's goal faces the
// start's heading + pi); with `back_and_forth` it keeps the start's heading and walks backwards on
// the return legs. Each leg is walked step by step by the receding-horizon runtime
// (runtime::StepRuntime, the same as `overstep walk`'s): while step k runs, the footsteps are
// replanned from the committed steps, step k+1 is generated, evaluated and spliced in at the
// touch-down of step k (runtime::PatternHandover: atomics only on the control thread). A step
// not ready within T_step,k - receding.margin, or still infeasible after re-initialisation and
// the replans around its foothold, is never run: the robot takes the safe stop and stands; the
// leg is then planned again from there after `retry_delay`. Between legs the robot stands for
// `pause` seconds. A leg that cannot be planned at all is counted, logged and tried again after
// `retry_delay`; the loop keeps holding the posture.
//
// Log levels (logging.hpp): a leg that stops because the planner gave no step, a step was late or
// infeasible is a warning — the robot stands and plans again by itself — rate-limited per kind
// (the first one of a kind, then at most one a minute saying how many were left out; a completed
// leg resets it); an exception while planning is an error, as is a perception that stalled.
//
// Metrics: the loop's figures are read lock-free from ControlStage at every GET /metrics (a
// collector), the planner's are written by the planner thread; the control thread only writes its
// own atomics.
#include "overstep/daemon/walk_stage.hpp"

#include "overstep/daemon/logging.hpp"
#include "overstep/daemon/telemetry.hpp"

#include <arpa/inet.h>
#include <spdlog/spdlog.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <mutex>
#include <numbers>
#include <optional>
#include <thread>

#include "overstep/control/udp_hardware.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/model/world_snapshot.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/runtime/step_runtime.hpp"
#include "overstep/runtime/world_feed.hpp"
#include "overstep/daemon/truth_judge.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/web/metrics.hpp"

namespace overstep::daemon {

namespace fs = std::filesystem;

void addWalkingSchema(Schema& s) {
  s.section("walking",
            "Walking: footstep planner, walking pattern and kinematic evaluation (planner thread),\n"
            "feedback control at 1 kHz (control thread) and the simulated robot, walking a course\n"
            "on a scene: start -> goal -> start -> ... for as long as the daemon runs.");
  s.add(Key::boolean("walking.enabled", true).describe("Run the walking stage."));
  s.add(Key::string("walking.scene", "scenes/cluttered_course.yaml")
            .describe("Scene file (start, goal, obstacles, step surfaces). A relative path is looked\n"
                      "up next to this file, in $OVERSTEP_DATA_DIR, then in <prefix>/share/overstep."));
  s.add(Key::numbers("walking.goal", {})
            .describe("Goal pose [x, y, yaw] (m, m, rad) of the outbound legs; [] (empty): the\n"
                      "scene's goal.")
            .check([](const Value& v) -> std::optional<std::string> {
              const auto& g = std::get<std::vector<double>>(v);
              if (!g.empty() && g.size() != 3) return "expected [] or [x, y, yaw]";
              return std::nullopt;
            }));
  s.add(Key::choice("walking.world", "auto", {"auto", "perception", "scene"})
            .describe("What the planner, the kinematic evaluation and the controller's collision costs\n"
                      "see: perception (the perception stage's latest snapshot before each step; the\n"
                      "scene's ground truth only judges), scene (the scene's ground truth), or auto\n"
                      "(perception when perception.enabled, else the scene; on the udp robot, which\n"
                      "has no ground truth, auto needs perception). On perception the robot never\n"
                      "falls back to the scene: while the perception stage has failed, or has\n"
                      "published nothing new for walking.perception_timeout, no step is planned and\n"
                      "the robot stands (it finishes the steps already handed to the control loop);\n"
                      "/readyz says why."));
  s.add(Key::number("walking.perception_timeout", 2.0)
            .range(0.05, 600.0)
            .inUnit("s")
            .describe("Planning on perception: no new snapshot for this long counts as a stalled\n"
                      "perception stage (the robot stops after the step it is in and stands until\n"
                      "snapshots come again)."));
  s.add(Key::choice("walking.course", "out_and_back", {"out_and_back", "back_and_forth"})
            .describe("out_and_back: turn round at each end of the course; back_and_forth: keep the\n"
                      "start's heading and walk backwards on the return legs."));
  s.add(Key::string("walking.robot", "lola")
            .describe("Robot name (robots/NAME/robot.yaml, looked up like walking.scene) or a\n"
                      "robot.yaml path."));
  s.add(Key::string("walking.control_file", "")
            .describe("Control file with the feedback gains, cost weights and evaluation bounds;\n"
                      "empty: the robot's own control.yaml."));
  s.add(Key::boolean("walking.evaluate", true)
            .describe("Kinematic evaluation (with re-initialisation) of every step before it runs. A step\n"
                      "still infeasible afterwards is never run: the footsteps are replanned around its\n"
                      "foothold (walking.yaml receding.max_exclusions times), else the robot stops."));
  s.add(Key::choice("walking.method", "", {"", "loc", "par", "nul", "com"})
            .describe("Predictive optimisation of every step inside the step before's time (paper\n"
                      "Algorithm 1): loc (evaluation only), par (step parameters), nul (nullspace input\n"
                      "u(t), fed forward with the drift compensation of eq. 29), com (both); empty: the\n"
                      "control file's optimization.method."));
  s.add(Key::boolean("walking.realtime", true)
            .describe("Run the 1 kHz control thread SCHED_FIFO at realtime.control_priority (pinned to\n"
                      "realtime.control_cpu) when the system permits it; false: SCHED_OTHER."));
  s.add(Key::number("walking.pause", 1.0)
            .range(0.0, 600.0)
            .inUnit("s")
            .describe("Standing time between two legs (none between the steps of a leg)."));
  s.add(Key::number("walking.retry_delay", 2.0)
            .range(0.05, 600.0)
            .inUnit("s")
            .describe("Wait after a leg failed to plan, or stopped safely, before planning it again."));
  s.add(Key::number("walking.stop_timeout", 20.0)
            .range(0.0, 600.0)
            .inUnit("s")
            .describe("On stop (SIGTERM) no new leg starts and the robot finishes the leg it walks\n"
                      "and stands before the control loop stops; at most this long (then no further\n"
                      "step is planned: the robot takes the safe stop after the step it is in, and\n"
                      "the loop stops once it stands, within 5 x timing.t_step_max more). Keep the\n"
                      "unit's TimeoutStopSec= above both."));
  s.section("walking.hardware",
            "The robot the 1 kHz loop drives: `sim` (the simulated servo), `udp` (the robot's joint\n"
            "controllers over the joint stream of control/UDP_PROTOCOL.md) or `mujoco` (the robot in a\n"
            "multibody simulation of walking.scene with contacts, F/T sensors and IMU; the walking\n"
            "stabilisation of control.yaml runs on its sensors). Every backend has the state\n"
            "watchdog: state older than watchdog_timeout holds the last posture, older than\n"
            "estop_timeout latches the e-stop (reset: POST /api/reset, then reset the robot).");
  s.add(Key::choice("walking.hardware.backend", "sim", {"sim", "udp", "mujoco"}).describe("sim, udp or mujoco."));
  auto ipv4 = [](const Value& v) -> std::optional<std::string> {
    in_addr a{};
    if (inet_pton(AF_INET, std::get<std::string>(v).c_str(), &a) != 1)
      return "'" + std::get<std::string>(v) + "' is not a numeric IPv4 address";
    return std::nullopt;
  };
  s.add(Key::string("walking.hardware.robot_address", "127.0.0.1")
            .describe("udp: the robot's IPv4 address (where commands go).")
            .check(ipv4));
  s.add(Key::integer("walking.hardware.robot_port", control::kDefaultRobotPort)
            .range(1, 65535)
            .describe("udp: the robot's UDP port."));
  s.add(Key::string("walking.hardware.local_address", "0.0.0.0")
            .describe("udp: the local IPv4 address the state packets arrive on (0.0.0.0: any).")
            .check(ipv4));
  s.add(Key::integer("walking.hardware.local_port", control::kDefaultControllerPort)
            .range(0, 65535)
            .describe("udp: the local UDP port (0: any free port; the robot answers to the source\n"
                      "address of the commands)."));
  s.add(Key::number("walking.hardware.watchdog_timeout", 0.02)
            .range(0.002, 10.0)
            .inUnit("s")
            .describe("State older than this: the controller holds the last posture (the udp link\n"
                      "counts a timeout)."));
  s.add(Key::number("walking.hardware.estop_timeout", 0.1)
            .range(0.002, 60.0)
            .inUnit("s")
            .describe("State older than this: the e-stop latches (>= watchdog_timeout)."));
  s.add(Key::number("walking.hardware.activation_timeout", 1.0)
            .range(0.01, 600.0)
            .inUnit("s")
            .describe("udp: activation waits this long for the robot's first valid state, then the\n"
                      "stage fails."));
  s.add(Key::number("walking.stall_timeout", 0.5)
            .range(0.01, 60.0)
            .inUnit("s")
            .describe("The control loop counts as stalled (not live: systemd's watchdog is no longer\n"
                      "fed, /healthz answers 503) when it has not run a cycle for this long."));
}

WalkWorld chooseWalkWorld(std::string_view world, bool perception_configured, std::string_view backend) {
  if (world == "scene") return WalkWorld::Scene;
  if (world == "perception") {
    if (!perception_configured)
      throw std::runtime_error("walking.world: perception needs the perception stage (perception.enabled: true)");
    return WalkWorld::Perception;
  }
  if (world != "auto") throw std::runtime_error("walking.world: '" + std::string(world) + "' is not auto, perception or scene");
  if (perception_configured) return WalkWorld::Perception;
  if (backend == "udp")
    throw std::runtime_error(
        "walking.world: auto on the udp robot needs perception (perception.enabled: true): a real robot has no "
        "ground truth; walking.world: scene plans on the scene file as if it were the world");
  return WalkWorld::Scene;
}

PerceptionWatch::PerceptionWatch(const model::SnapshotChannel* channel, std::chrono::nanoseconds timeout,
                                 Clock::time_point now)
    : channel_(channel), timeout_(timeout), since_(now) {}

std::string PerceptionWatch::check(Clock::time_point now) {
  if (!channel_) return "the perception stage is not running (see /readyz): no world to plan on";
  const std::uint64_t n = channel_->published();
  if (n != seen_) {
    seen_ = n;
    since_ = now;
    return {};
  }
  if (n == 0) return "waiting for perception's first world snapshot";
  if (now - since_ <= timeout_) return {};
  char buf[160];
  std::snprintf(buf, sizeof buf, "perception stalled: no new world snapshot for %.1f s (walking.perception_timeout %.1f s)",
                std::chrono::duration<double>(now - since_).count(), std::chrono::duration<double>(timeout_).count());
  return buf;
}

namespace {

// Files named in the configuration: the data lookup of model/data_path.hpp from the configuration
// file's directory; the error says where it looked.
fs::path resolveFile(const Config& cfg, const std::string& given, const char* key) {
  return model::findData(given, std::string(key) + ":", cfg.file().parent_path());
}

// Several observers of the control loop (posture taps of the dashboard, the head camera and the
// judge): added at configuration time, called on the control thread (no allocation).
class ObserverFanout final : public control::CycleObserver {
 public:
  void add(control::CycleObserver* o) {
    if (o && n_ < observers_.size()) observers_[n_++] = o;
  }
  void onCycle(double t, bool has_reference, const control::ControlDiagnostics& d, const Eigen::VectorXd& q,
               const Eigen::VectorXd& qd, const control::JointState& measured,
               const control::JointCommand& sent) noexcept override {
    for (std::size_t i = 0; i < n_; ++i) observers_[i]->onCycle(t, has_reference, d, q, qd, measured, sent);
  }

 private:
  std::array<control::CycleObserver*, 4> observers_{};
  std::size_t n_ = 0;
};

const double kQuantiles[] = {0.5, 0.9, 0.99, 0.999, 1.0};
constexpr int kNq = static_cast<int>(std::size(kQuantiles));

std::string quantileLabel(double q) {
  if (q == 1.0) return "1";
  std::string s = std::to_string(q);
  while (!s.empty() && s.back() == '0') s.pop_back();
  return s;
}

class WalkingStage final : public Stage {
 public:
  ~WalkingStage() override {
    detachTelemetry();
    deactivate();
    removeCollector();
  }

  std::string_view name() const override { return "walking"; }

  void configure(const StageContext& ctx) override {
    const Config& c = ctx.config;
    runtime::WalkOptions o;
    o.scene = resolveFile(c, c.getString("walking.scene"), "walking.scene").string();
    o.robot = model::findRobotYaml(c.getString("walking.robot"), c.file().parent_path());
    if (const auto& cf = c.getString("walking.control_file"); !cf.empty()) {
      o.control_file = resolveFile(c, cf, "walking.control_file").string();
    } else {
      o.control_file = runtime::defaultControlFile(o.robot);
    }
    if (const auto& g = c.getDoubles("walking.goal"); g.size() == 3) {
      o.has_goal = true;
      o.goal_x = g[0];
      o.goal_y = g[1];
      o.goal_yaw = g[2];
    }
    o.evaluate = c.getBool("walking.evaluate");
    o.method = c.getString("walking.method");
    turn_round_ = c.getString("walking.course") == "out_and_back";
    pause_ = c.getDouble("walking.pause");
    retry_delay_ = c.getDouble("walking.retry_delay");
    stop_timeout_ = c.getDouble("walking.stop_timeout");
    stall_timeout_ns_ = static_cast<std::int64_t>(c.getDouble("walking.stall_timeout") * 1e9);
    hardwareOptions(c, o);
    scene_ = sim::loadScene(o.scene);  // throws naming the file
    const sim::Scene& scene = scene_;
    // The world: perception's snapshots (the scene only judges) or the scene's ground truth
    // (chooseWalkWorld). On perception there is no fallback: without fresh snapshots (a failed or
    // stalled perception stage) the robot stands (watch_, checked before every step).
#ifdef OVERSTEP_HAVE_PERCEPTION
    const bool perception_configured = c.getBool("perception.enabled");
#else
    const bool perception_configured = false;  // this overstepd has no perception stage
#endif
    const std::string world = c.getString("walking.world");
    world_ = chooseWalkWorld(world, perception_configured, o.hardware);
    const model::SnapshotChannel* snapshots = ctx.links ? ctx.links->snapshots : nullptr;
    if (world_ == WalkWorld::Perception) {
      if (snapshots) feed_ = std::make_unique<runtime::WorldFeed>(*snapshots);
      watch_ = std::make_unique<PerceptionWatch>(
          snapshots,
          std::chrono::duration_cast<std::chrono::nanoseconds>(
              std::chrono::duration<double>(c.getDouble("walking.perception_timeout"))),
          PerceptionWatch::Clock::now());
    }
    pipeline_ = std::make_unique<runtime::WalkPipeline>(
        o, world_ == WalkWorld::Perception ? runtime::World{} : runtime::sceneWorld(scene));
    pipeline_->setPhysicsScene(&scene_);  // walking.hardware.backend mujoco simulates the scene
    if (world_ == WalkWorld::Perception) {
      judge_ = std::make_unique<TruthJudge>(*pipeline_, scene_);
      walk_judge_ = std::make_unique<WalkJudge>(*judge_);
    }

    // Course points.
    const auto& st = scene.start;
    start_goal_ = planning::FootstepGoal::pose(st.x, st.y, st.yaw + (turn_round_ ? std::numbers::pi : 0.0));
    if (turn_round_) start_goal_.yaw = std::remainder(start_goal_.yaw, 2.0 * std::numbers::pi);
    far_goal_ = o.has_goal ? planning::FootstepGoal::pose(o.goal_x, o.goal_y, o.goal_yaw)
                           : planning::FootstepGoal::pose(scene.goal.x, scene.goal.y, scene.goal.yaw);

    // The robot stands at the start: a pattern without steps, the model posture consistent with it.
    stance_ = pipeline_->standingAt(st.x, st.y, st.yaw, scene.heightAt(st.x, st.y));
    auto standing = pipeline_->standing(stance_);
    q_ = pipeline_->initialPosture(*standing);
    com_ = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    handover_ = std::make_unique<runtime::PatternHandover>(pipeline_->tasks());
    handover_->publish(standing);

    control::RtParams rt;
    rt.try_realtime = c.getBool("walking.realtime");
    rt.fifo_priority = ctx.realtime.control_priority;
    rt.cpu = ctx.realtime.control_cpu;
    rt.lock_memory = false;  // the daemon locks its memory itself (realtime.mlockall)
    control_ = pipeline_->makeControlStage(q_, rt);
    udp_ = dynamic_cast<control::UdpHardware*>(&control_->hardware());
    control_->setReferenceSource(handover_.get());
    control_->setObserver(&observers_);
    // The simulated head camera renders from this loop's posture; the judge reads it too.
    if (ctx.links && ctx.links->posture) observers_.add(ctx.links->posture.get());
    if (judge_) {
      judge_tap_ = std::make_unique<PostureTap>(pipeline_->model().nq(), 10);
      observers_.add(judge_tap_.get());
    }
    runtime::StepRuntimeOptions so;
    so.evaluate = o.evaluate;
    so.goal_within_world = world_ == WalkWorld::Perception;
    steps_runtime_ = std::make_unique<runtime::StepRuntime>(*pipeline_, *handover_, so);
    // Perception's latest world before each plan (walking.world: perception/auto with the
    // perception stage); the scene's ground truth otherwise, set once.
    steps_runtime_->before_replan = [this](runtime::WalkPipeline& p, const planning::Stance& feet) {
      if (feed_ && feed_->update(p, feet)) world_updates_->inc();
    };
    steps_runtime_->on_step = [this](const runtime::StepRecord& r) { stepPlanned(r); };
    steps_runtime_->on_running = [this](const std::shared_ptr<const planning::WalkingPattern>& p, int k) {
      // dashboard: the pattern the loop has just started (its ordinal is the current count; its
      // first step is the walk's step k)
      if (hub_)
        hub_->planPublished(p, leg_.load(), last_footstep_time_, handover_->patternsStarted(),
                            static_cast<std::size_t>(std::max(0, k)));
    };
    spdlog::info("walking: robot {} on {}, course ({:.2f}, {:.2f}) <-> ({:.2f}, {:.2f}) {}, control file {}",
                 pipeline_->model().name(), o.scene, st.x, st.y, far_goal_.x, far_goal_.y,
                 turn_round_ ? "turning round at each end" : "walking back backwards",
                 o.control_file.empty() ? "(none)" : o.control_file);
    if (world_ == WalkWorld::Perception && !snapshots)
      spdlog::error("walking: walking.world {} plans on perception, but the perception stage did not come up (see "
                    "/readyz): the robot stands; it never falls back to the scene's ground truth",
                    world);
    else if (world_ == WalkWorld::Perception)
      spdlog::info("walking: planning on perception's world (taken before each step is planned; no step while it is "
                   "older than {:.1f} s); the scene only judges",
                   c.getDouble("walking.perception_timeout"));
    else if (udp_)
      spdlog::warn("walking: planning the udp robot's steps on the scene file {} (walking.world: scene): the robot "
                   "walks blind on what the file says",
                   o.scene);
    else
      spdlog::warn("walking: planning on the scene's ground truth (walking.world: {}{})", world,
                   world == "auto" ? ", no perception stage" : "");
    registerMetrics(ctx.metrics);
    attachTelemetry(ctx.telemetry);
    // From here on the HTTP and telemetry threads may read control_ and handover_ (status(),
    // ready(), live(), the metrics collector): they are never reassigned after this.
    built_.store(true, std::memory_order_release);
  }

  void activate() override {
    control::RtSetupReport report;
    if (control_->activate(&report, true) != control::HardwareStatus::Ok) {
      throw std::runtime_error(std::string(control_->hardware().backendName()) +
                               " robot: activation failed: " + control_->hardware().lastError());
    }
    spdlog::info("walking: {} robot active{}", control_->hardware().backendName(),
                 udp_ ? " (" + udp_->params().remote.host + ":" + std::to_string(udp_->params().remote.port) +
                            " from local port " + std::to_string(udp_->localPort()) + ")"
                      : std::string());
    for (const auto& w : report.warnings) spdlog::warn("walking: control loop: {}", w);
    spdlog::info("walking: control loop running at 1 kHz ({}{})", report.sched_fifo ? "SCHED_FIFO" : "SCHED_OTHER",
                 report.pinned ? ", pinned" : "");
    stop_ = false;
    active_ = true;
    thread_ = std::thread([this] { plannerLoop(); });
    monitor_ = std::thread([this] { linkMonitor(); });
  }

  void deactivate() override {
    // The planner starts no new leg now; the robot finishes the one it walks and stands before
    // the loop stops (bounded by walking.stop_timeout: then it takes the safe stop after its
    // current step).
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(stop_timeout_);
    stop_deadline_ns_.store(std::chrono::duration_cast<std::chrono::nanoseconds>(end.time_since_epoch()).count());
    const bool walking = control_ && active_ && (phase_.load() == kWalking || !handover_->idle());
    if (walking)
      spdlog::info("walking: stopping: finishing leg {} before the control loop stops (at most {:.1f} s)", leg_.load(),
                   stop_timeout_);
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (monitor_.joinable()) monitor_.join();
    if (control_ && active_) {
      if (walking || !handover_->idle()) {
        // Past walking.stop_timeout the planner hands over no further step: the robot ends the
        // step it is in and the one already handed over (a re-initialised step takes up to twice
        // t_step_max), then the safe stop, and stands — the loop keeps running until it does,
        // never stopping the robot mid-step (measured: 3.9 s after a 0.3 s timeout on the flat
        // floor). (An e-stop freezes the pattern's clock: the leg cannot finish, so do not wait.)
        const double grace = 5.0 * pipeline_->walkingConfig().timing.t_step_max;
        const auto hard_end = end + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                        std::chrono::duration<double>(grace));
        while (!handover_->idle() && control_->stats().running && !control_->stats().estop_latched &&
               std::chrono::steady_clock::now() < hard_end)
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (handover_->idle() && std::chrono::steady_clock::now() < end)
          spdlog::info("walking: stopping: leg finished, the robot stands ({} steps)", handover_->stepsCompleted());
        else if (handover_->idle())
          spdlog::info("walking: stopping: the leg did not finish within {:.1f} s; the robot took the safe stop "
                       "after its step and stands ({} steps)",
                       stop_timeout_, handover_->stepsCompleted());
        else
          spdlog::warn("walking: stopping: the robot did not come to a stand within {:.1f} s of walking.stop_timeout; "
                       "stopping mid-step",
                       grace);
      } else {
        spdlog::info("walking: stopping: the robot stands");
      }
      control_->deactivate();
      const auto s = control_->stats();
      spdlog::info("walking: control loop stopped after {} cycles ({} missed), {} steps, {} legs",
                   s.cycles, s.missed_cycles, handover_->stepsCompleted(), legs_done_.load());
    }
    active_ = false;
  }

  // The loop is stopped; the objects themselves stay until destruction, because status() and
  // ready() may still be called from the HTTP thread until the server stops.
  void shutdown() override {
    detachTelemetry();
    removeCollector();
  }

  bool live(std::string* why) const override {
    if (!active_.load() || !built()) return true;
    const control::ControlStageStats st = control_->stats();
    const std::int64_t age = control::monotonicNowNs() - st.last_cycle_ns;
    if (st.running && st.last_cycle_ns != 0 && age <= stall_timeout_ns_) return true;
    if (st.last_cycle_ns == 0 && st.running) return true;  // starting: the first cycle is due
    if (why)
      *why = st.running ? "control loop stalled: no cycle for " + std::to_string(age / 1'000'000) + " ms"
                        : "control loop not running";
    return false;
  }

  bool ready() const override {
    return active_.load() && built() && control_->stats().running && handover_->patternsStarted() > 0 &&
           !blocked_.load();
  }

  std::string status() const override {
    if (!built()) return {};
    const auto s = control_->stats();
    std::string r = "leg " + std::to_string(leg_.load()) + " (" + phase_name(phase_.load()) + "), " +
                    std::to_string(handover_->stepsCompleted()) + " steps, " + std::to_string(s.cycles) +
                    " cycles, " + std::to_string(s.missed_cycles) + " missed";
    if (s.estop_latched) r += ", E-STOP";
    if (blocked_.load()) r += ", standing: " + standingWhy();
    return r;
  }

 private:
  enum Phase : int { kStanding = 0, kPlanning, kWalking, kWaiting, kBlocked };
  static const char* phase_name(int p) {
    switch (p) {
      case kPlanning:
        return "planning";
      case kWalking:
        return "walking";
      case kWaiting:
        return "waiting to retry";
      case kBlocked:
        return "standing: no fresh perception world";
      default:
        return "standing";
    }
  }

  // walking.hardware: the backend and its settings (one place; the pipeline builds it with
  // control::makeHardware).
  static void hardwareOptions(const Config& c, runtime::WalkOptions& o) {
    o.hardware = c.getString("walking.hardware.backend");
    o.udp.remote = {c.getString("walking.hardware.robot_address"),
                    static_cast<std::uint16_t>(c.getInt("walking.hardware.robot_port"))};
    o.udp.local = {c.getString("walking.hardware.local_address"),
                   static_cast<std::uint16_t>(c.getInt("walking.hardware.local_port"))};
    const double wd = c.getDouble("walking.hardware.watchdog_timeout");
    const double es = c.getDouble("walking.hardware.estop_timeout");
    if (es < wd)
      throw std::runtime_error(c.file().string() + ": walking.hardware.estop_timeout (" + std::to_string(es) +
                               " s) must not be shorter than walking.hardware.watchdog_timeout (" +
                               std::to_string(wd) + " s)");
    o.udp.state_timeout_ns = static_cast<std::int64_t>(wd * 1e9);
    o.udp.activation_timeout_ns = static_cast<std::int64_t>(c.getDouble("walking.hardware.activation_timeout") * 1e9);
    o.state_hold_timeout_ns = static_cast<std::int64_t>(wd * 1e9);
    o.state_estop_timeout_ns = static_cast<std::int64_t>(es * 1e9);
  }

  // Sleeps up to `seconds` in short slices; false when the stage is being stopped.
  bool sleepFor(double seconds) {
    using Clock = std::chrono::steady_clock;
    const Clock::time_point end =
        Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    while (!stop_.load(std::memory_order_acquire)) {
      const Clock::time_point now = Clock::now();
      if (now >= end) return true;
      std::this_thread::sleep_for(std::min<Clock::duration>(end - now, std::chrono::milliseconds(10)));
    }
    return false;
  }

  // The hardware link in the log: state watchdog and e-stop transitions at once, counter changes
  // at most once a second (the counters themselves are on /metrics).
  struct LinkSnapshot {
    std::uint64_t datagrams = 0, accepted = 0, rejected = 0, lost = 0, stale = 0, timeouts = 0, restarts = 0;
    std::array<std::uint64_t, control::udp::kDecodeErrorCount> by_error{};
    std::uint64_t wrong_type = 0;
  };
  LinkSnapshot linkSnapshot() const {
    LinkSnapshot l;
    if (!udp_) return l;
    const control::UdpRxCounters& rx = udp_->rx();
    l.datagrams = rx.datagrams.load();
    l.accepted = rx.accepted.load();
    l.wrong_type = rx.wrong_type.load();
    l.rejected = rx.malformed.load() + l.wrong_type;
    l.lost = rx.lost.load();
    l.stale = rx.stale.load();
    l.timeouts = rx.timeouts.load();
    l.restarts = rx.restarts.load();
    for (int i = 0; i < control::udp::kDecodeErrorCount; ++i) l.by_error[static_cast<std::size_t>(i)] = rx.by_error[static_cast<std::size_t>(i)].load();
    return l;
  }
  void linkMonitor() {
    using Clock = std::chrono::steady_clock;
    control::ControlStageStats prev = control_->stats();
    prev.approaches = 0;  // the start-up approach (begun by activate()) is logged too
    LinkSnapshot logged = linkSnapshot();
    Clock::time_point last_log = Clock::now();
    while (!stop_.load(std::memory_order_acquire)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      const control::ControlStageStats s = control_->stats();
      const char* hw = control_->hardware().backendName();
      if (s.state_hold != prev.state_hold) {
        if (s.state_hold)
          spdlog::warn("walking: {} robot: no fresh state for {:.0f} ms: holding the last posture", hw, s.state_age * 1e3);
        else
          spdlog::info("walking: {} robot: state stream back, tracking again", hw);
      }
      if (s.state_estops != prev.state_estops)
        spdlog::error("walking: {} robot: state lost for longer than the e-stop timeout: E-STOP latched (reset: POST "
                      "/api/reset, then reset the robot)", hw);
      if (s.robot_estop != prev.robot_estop) {
        if (s.robot_estop) spdlog::error("walking: {} robot reports its E-STOP: the controller stopped", hw);
        else spdlog::info("walking: {} robot released its e-stop", hw);
      }
      if (s.estop_latched != prev.estop_latched)
        spdlog::log(s.estop_latched ? spdlog::level::err : spdlog::level::info, "walking: e-stop {}",
                    s.estop_latched ? "LATCHED" : "reset");
      if (s.approaches != prev.approaches)
        spdlog::info("walking: moving from the measured posture to the planned one ({:.2f} s)", s.approach_duration);
      prev = s;
      if (udp_ && Clock::now() - last_log >= std::chrono::seconds(1)) {
        const LinkSnapshot l = linkSnapshot();
        if (l.rejected != logged.rejected || l.lost != logged.lost || l.stale != logged.stale ||
            l.timeouts != logged.timeouts || l.restarts != logged.restarts) {
          std::string why;
          for (int i = 1; i < control::udp::kDecodeErrorCount; ++i) {
            const std::uint64_t d = l.by_error[static_cast<std::size_t>(i)] - logged.by_error[static_cast<std::size_t>(i)];
            if (d > 0)
              why += (why.empty() ? "" : ", ") + std::string(control::udp::toString(static_cast<control::udp::DecodeError>(i))) +
                     " " + std::to_string(d);
          }
          if (l.wrong_type != logged.wrong_type)
            why += (why.empty() ? "" : ", ") + std::string("wrong_type ") + std::to_string(l.wrong_type - logged.wrong_type);
          spdlog::warn("walking: udp link: +{} received, +{} accepted, +{} rejected{}, +{} lost, +{} stale, +{} timeouts, "
                       "+{} restarts (totals: {} received, {} lost)",
                       l.datagrams - logged.datagrams, l.accepted - logged.accepted, l.rejected - logged.rejected,
                       why.empty() ? "" : " (" + why + ")", l.lost - logged.lost, l.stale - logged.stale,
                       l.timeouts - logged.timeouts, l.restarts - logged.restarts, l.datagrams, l.lost);
          logged = l;
        }
        last_log = Clock::now();
      }
    }
  }

  bool waitIdle() {
    while (!stop_.load(std::memory_order_acquire)) {
      judge();
      if (handover_->idle()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }

  // The leg in progress is abandoned (the robot takes the safe stop after its current step) once
  // the stage is stopping and walking.stop_timeout has passed.
  bool abandonLeg() const {
    if (!stop_.load(std::memory_order_acquire)) return false;
    const auto now = std::chrono::steady_clock::now().time_since_epoch();
    return std::chrono::duration_cast<std::chrono::nanoseconds>(now).count() >= stop_deadline_ns_.load();
  }

  // Planner thread. Walking on perception: whether its world is fresh (PerceptionWatch); the
  // reason it is not goes to status() (/readyz), the log (when the robot starts or stops waiting)
  // and overstep_walk_perception_blocked. Always true on the scene's world.
  bool perceptionFresh() {
    if (!watch_) return true;
    std::string why = watch_->check(PerceptionWatch::Clock::now());
    const bool blocked = !why.empty();
    if (blocked) {
      std::lock_guard lk(why_mu_);
      standing_why_ = std::move(why);
    }
    if (blocked != blocked_.load()) {
      blocked_ = blocked;
      perception_blocked_->set(blocked ? 1 : 0);
      if (blocked && watch_->waitingForFirst())
        spdlog::info("walking: no step is planned yet: {}", standingWhy());
      else if (blocked)
        spdlog::error("walking: no step is planned: {}", standingWhy());
      else
        spdlog::info("walking: perception's world is fresh again: walking resumes");
    }
    return !blocked;
  }
  std::string standingWhy() const {
    std::lock_guard lk(why_mu_);
    return standing_why_;
  }

  // Planner thread: a step was planned (metrics, log).
  void stepPlanned(const runtime::StepRecord& r) {
    steps_planned_->inc();
    planned_steps_->set(static_cast<double>(r.index + r.remaining));
    step_planning_s_->observe(r.planning_time);
    last_footstep_time_ = r.footstep_time;
    planning_s_->observe(r.footstep_time);
    evaluation_s_->observe(r.evaluation_time);
    if (std::isfinite(r.budget)) {
      step_budget_g_->set(r.budget);
      step_planning_g_->set(r.planning_time);
      if (r.budget > 0.0) step_budget_use_->observe(r.planning_time / r.budget);
    }
    if (r.overrun) overruns_step_->inc();
    if (r.optimization.attempted) {
      opt_steps_->inc();
      if (r.optimization.improved) opt_improved_->inc();
      opt_iterations_->observe(static_cast<double>(r.optimization.iterations));
      opt_iterations_g_->set(static_cast<double>(r.optimization.iterations));
      opt_estimated_g_->set(static_cast<double>(r.optimization.estimated_iterations));
      opt_cost_before_->set(r.optimization.cost_evaluated);
      opt_cost_after_->set(r.optimization.cost_executed);
      opt_seconds_g_->set(r.optimization.seconds);
      opt_budget_g_->set(std::isfinite(r.optimization.budget) ? r.optimization.budget : 0.0);
      if (r.optimization.budget > 0.0 && std::isfinite(r.optimization.budget))
        opt_budget_use_->observe(r.optimization.seconds / r.optimization.budget);
    }
    // Stopped by its abort flag (the step's time was up on the loop's clock, or a stop request).
    if (r.optimization.stop.find("aborted") != std::string::npos) opt_aborted_->inc();
    if (r.verdicts.size() > 1) reinit_->inc();
    if (r.exclusions > 0) exclusions_->inc(static_cast<std::uint64_t>(r.exclusions));
    if (r.plan_status == "partial") partial_plans_->inc();
    // A step not run ends its leg: the planner loop logs why (once, at the level of its kind).
    if (!r.message.empty()) spdlog::debug("walking: leg {} step {}: {}", leg_.load(), r.index, r.message);
    else
      spdlog::debug("walking: leg {} step {}: planned in {:.0f} ms (budget {:.0f} ms), {} attempt(s), {} exclusion(s)",
                    leg_.load(), r.index, r.planning_time * 1e3, r.budget * 1e3, r.verdicts.size(), r.exclusions);
  }

  // Planned on perception, judged on truth: the executed posture against the true scene, by the
  // judge `overstep walk --perceive` uses (WalkJudge: per-foot support heights, the landed foot).
  void judge() {
    if (!walk_judge_ || !judge_tap_->read(judge_q_, judge_t_, judge_contact_, judge_support_z_)) return;
    const int unsupported = walk_judge_->unsupportedSteps();
    walk_judge_->sample(judge_q_, judge_t_, judge_contact_, judge_support_z_, handover_->stepsBegun(),
                        handover_->stepsCompleted());
    const double d = walk_judge_->lastDistance();
    truth_min_->set(d);
    if (d <= 0.0) truth_collisions_->inc();
    if (walk_judge_->unsupportedSteps() > unsupported)
      unsupported_->inc(static_cast<std::uint64_t>(walk_judge_->unsupportedSteps() - unsupported));
  }

  void plannerLoop() {
    long started_leg_ = -1;
    while (!stop_.load(std::memory_order_acquire)) {
      if (!waitIdle()) break;
      phase_ = kStanding;
      walking_g_->set(0);
      if (!sleepFor(pause_)) break;
      // dashboard: walking stopped from the page: stand until it is started again.
      if (!walk_enabled_.load()) continue;
      // Walking on perception: no leg starts without a fresh world (never the scene instead).
      if (!perceptionFresh()) {
        phase_ = kBlocked;
        continue;
      }
      phase_ = kPlanning;
      takeDashboardGoal();
      const long leg = leg_.load();
      const bool outbound = leg % 2 == 0;
      const planning::FootstepGoal& goal = outbound ? far_goal_ : start_goal_;
      const auto t0 = std::chrono::steady_clock::now();
      if (leg != started_leg_) {
        legs_started_->inc();
        started_leg_ = leg;
      }
      leg_gauge_->set(static_cast<double>(leg));
      phase_ = kWalking;
      walking_g_->set(1);
      const runtime::StepRunResult res =
          steps_runtime_->walk(stance_, goal, com_, q_, [this] {
            judge();  // polled on this thread while the step runs: the executed posture against the truth
            // A stalled perception: no further step is planned; the loop takes the safe stop
            // after the step it runs (and the one already handed over) and the robot stands.
            return abandonLeg() || !perceptionFresh();
          });
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      walking_g_->set(0);
      // Where the robot stands now: the next leg (or the retry) starts there.
      stance_ = res.final_stance;
      q_ = res.q_end;
      com_ = res.final_com;
      infeasible_->inc(static_cast<std::uint64_t>(res.infeasible_steps));
      if (res.stop_steps > 0) stop_steps_->inc(static_cast<std::uint64_t>(res.stop_steps));
      if (!res.steps.empty()) patterns_->inc(res.steps.size());
      if (res.end == runtime::StepRunResult::End::Cancelled) {
        if (stop_.load(std::memory_order_acquire)) break;
        perception_stops_->inc();
        spdlog::error("walking: leg {} stopped after {} step(s): {}; the robot stands until perception's world is fresh",
                      leg, res.steps.size(), standingWhy());
        continue;  // the same leg again from where the robot stands, once perception is back
      }
      if (res.reached()) {
        stop_log_.reset();  // a new stop after a completed leg is news again
        legs_done_.fetch_add(1);
        legs_completed_->inc();
        spdlog::info("walking: leg {} ({}) done: {} steps step by step in {:.1f} s, {} re-initialised, {} overrun(s)",
                     leg, outbound ? "outbound" : "return", res.steps.size(), wall, res.reinitialised_steps,
                     res.overruns);
        leg_.fetch_add(1);
        continue;
      }
      // Stopped: planned again from where the robot stands.
      (res.steps.empty() && res.infeasible_steps == 0 ? plan_failures_ : eval_failures_)->inc();
      logStop(leg, goal, res);
      phase_ = kWaiting;
      if (!sleepFor(retry_delay_)) break;
    }
  }

  // Planner thread: why a leg stopped short of its goal. What the robot handles by standing and
  // planning again (no step from the planner, a late or an infeasible step) is a warning, at most
  // one a minute of each kind; an exception while planning is an error, every time.
  void logStop(long leg, const planning::FootstepGoal& goal, const runtime::StepRunResult& res) {
    using Stop = runtime::StepRunResult::Stop;
    if (res.stop == Stop::Failed || res.stop == Stop::None) {
      spdlog::error("walking: leg {} to ({:.2f}, {:.2f}, {:.2f}) stopped after {} step(s): {}; planning again in {:.1f} s",
                    leg, goal.x, goal.y, goal.yaw, res.steps.size(), res.message, retry_delay_);
      return;
    }
    const char* kind = res.stop == Stop::NoPlan ? "no step planned" : res.stop == Stop::Late ? "step late" : "step infeasible";
    std::uint64_t left_out = 0;
    if (!stop_log_.allow(kind, LogRateLimit::Clock::now(), left_out)) return;
    spdlog::warn("walking: leg {} to ({:.2f}, {:.2f}, {:.2f}) stopped after {} step(s) ({}): {}; the robot stands, "
                 "planning again in {:.1f} s{}",
                 leg, goal.x, goal.y, goal.yaw, res.steps.size(), kind, res.message, retry_delay_,
                 stop_log_.suffix(left_out));
  }

  // ---- dashboard hooks (telemetry.hpp): the posture tap on the control thread, commands --------
  void attachTelemetry(TelemetryHub* hub) {
    if (!hub) return;
    hub_ = hub;
    tap_ = std::make_unique<PostureTap>(pipeline_->model().nq(), 10, handover_.get());  // q_M at 100 Hz, step costs
    observers_.add(tap_.get());
    steps_runtime_->observer = hub_;  // each step's evaluation, for the per-step view
    WalkTelemetry w;
    w.model = &pipeline_->model();
    w.scene = &scene_;
    w.control = control_.get();
    w.handover = handover_.get();
    w.posture = tap_.get();
    w.walking_config = &pipeline_->walkingConfig();
    w.planning_budget = pipeline_->walkingConfig().planner.time_budget;
    w.evaluation_budget = pipeline_->options().evaluation.time_budget;
    w.estop = [this] { control_->estop(); };
    w.reset_estop = [this] { return static_cast<int>(control_->resetEStop()); };
    w.set_walking = [this](bool on) { walk_enabled_ = on; };
    w.walking = [this] { return walk_enabled_.load(); };
    w.set_goal = [this](double x, double y, double yaw) {
      std::lock_guard lk(goal_mu_);
      goal_request_ = planning::FootstepGoal::pose(x, y, yaw);
    };
    w.leg = [this] { return leg_.load(); };
    w.phase = [this] { return std::string(phase_name(phase_.load())); };
    hub_->attachWalk(w);
  }
  void detachTelemetry() {
    if (hub_) hub_->detachWalk();
    hub_ = nullptr;
  }
  // A goal clicked on the page replaces the far end of the course from the next outbound leg on.
  void takeDashboardGoal() {
    std::lock_guard lk(goal_mu_);
    if (!goal_request_) return;
    far_goal_ = *goal_request_;
    goal_request_.reset();
    if (leg_.load() % 2 != 0) leg_.fetch_add(1);  // go there now rather than back to the start
  }

  void registerMetrics(web::MetricsRegistry& m) {
    metrics_ = &m;
    legs_started_ = &m.counter("overstep_walk_legs_started_total", "Course legs handed to the control loop");
    patterns_ = &m.counter("overstep_walk_patterns_total",
                           "Walking patterns handed over to the running control loop (one per step)");
    legs_completed_ = &m.counter("overstep_walk_legs_completed_total", "Course legs walked to their end");
    plan_failures_ = &m.counter("overstep_walk_failures_total", "Legs that could not be run, by stage",
                                {{"stage", "plan"}});
    eval_failures_ = &m.counter("overstep_walk_failures_total", "Legs that could not be run, by stage",
                                {{"stage", "evaluation"}});
    partial_plans_ = &m.counter("overstep_walk_partial_plans_total",
                                "Replannings that ran out of budget before the goal (their next step walked)");
    reinit_ = &m.counter("overstep_walk_reinitialised_steps_total",
                         "Steps whose parameters the kinematic evaluation re-initialised");
    infeasible_ = &m.counter("overstep_walk_infeasible_steps_total",
                             "Steps still infeasible after re-initialisation (never run: replanned or stopped)");
    steps_ = &m.counter("overstep_walk_steps_completed_total", "Steps executed to their touch-down");
    planning_s_ = &m.histogram("overstep_walk_planning_seconds", "Footstep planning time per step (replanning)",
                               web::exponentialBuckets(0.001, 2.0, 12));
    evaluation_s_ = &m.histogram("overstep_walk_evaluation_seconds",
                                 "Kinematic evaluation time per step (re-initialisation and the safe stop included)",
                                 web::exponentialBuckets(0.001, 2.0, 14));
    steps_planned_ = &m.counter("overstep_walk_steps_planned_total", "Steps planned while walking (receding horizon)");
    step_planning_s_ = &m.histogram("overstep_walk_step_planning_seconds",
                                    "Planning time per step: footsteps, pattern, ZMP feedback, evaluation, safe stop",
                                    web::exponentialBuckets(0.005, 2.0, 12));
    step_budget_use_ = &m.histogram("overstep_walk_step_budget_use_ratio",
                                    "Planning time per step over its budget (T_step,k - receding.margin); > 1: overrun",
                                    {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.5, 2.0});
    step_budget_g_ = &m.gauge("overstep_walk_step_budget_seconds", "Planning budget of the last step planned while walking");
    step_planning_g_ = &m.gauge("overstep_walk_step_planning_last_seconds", "Planning time of the last step planned while walking");
    overruns_step_ = &m.counter("overstep_walk_step_budget_overruns_total",
                                "Steps not ready within their budget (not run: the safe stop ran)");
    stop_steps_ = &m.counter("overstep_walk_stop_steps_total",
                             "Safe stops taken instead of a step (late or infeasible step, planning failure)");
    exclusions_ = &m.counter("overstep_walk_excluded_footholds_total",
                             "Foothold regions excluded from replanning after an infeasible verdict");
    opt_steps_ = &m.counter("overstep_walk_optimized_steps_total",
                            "Steps whose predictive optimisation ran (walking.method par, nul or com)");
    opt_improved_ = &m.counter("overstep_walk_optimized_steps_improved_total",
                               "Optimised steps handed over (feasible and cheaper on the controller)");
    opt_iterations_ = &m.histogram("overstep_walk_optimization_iterations", "Accepted iterations of Algorithm 1 per step",
                                   {0, 1, 2, 3, 4, 5, 6, 8, 10, 15, 20});
    opt_iterations_g_ = &m.gauge("overstep_walk_optimization_last_iterations", "Accepted iterations of the last optimised step");
    opt_estimated_g_ = &m.gauge("overstep_walk_optimization_last_estimated_iterations",
                                "Iterations the last optimised step's time allowed (measured rollout and gradient, time left)");
    opt_aborted_ = &m.counter("overstep_walk_optimization_aborted_total",
                              "Step optimisations stopped by their abort flag (the step's time up on the loop's clock)");
    opt_cost_before_ = &m.gauge("overstep_walk_optimization_last_cost_before",
                                "Controller-integrated cost of the last optimised step as evaluated (loc)");
    opt_cost_after_ = &m.gauge("overstep_walk_optimization_last_cost_after",
                               "Controller-integrated cost of the last optimised step as handed over");
    opt_seconds_g_ = &m.gauge("overstep_walk_optimization_last_seconds", "Time the last step's optimisation used");
    opt_budget_g_ = &m.gauge("overstep_walk_optimization_last_budget_seconds",
                             "Time the last step's optimisation was given (0: unbounded, the iteration cap)");
    opt_budget_use_ = &m.histogram("overstep_walk_optimization_budget_use_ratio", "Optimisation time per step over its budget",
                                   {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.5});
    walking_g_ = &m.gauge("overstep_walk_walking", "1 while a leg is being walked, 0 while standing");
    leg_gauge_ = &m.gauge("overstep_walk_leg", "Index of the current (or last) leg of the course");
    planned_steps_ = &m.gauge("overstep_walk_leg_steps", "Steps of the current leg (as planned at its last step)");
    perception_blocked_ = &m.gauge("overstep_walk_perception_blocked",
                                   "1 while walking on perception is held: the perception stage failed or stalled "
                                   "(no step is planned; /readyz says why)");
    perception_stops_ = &m.counter("overstep_walk_perception_stops_total",
                                   "Legs stopped after their current step because perception stalled");
    world_updates_ = &m.counter("overstep_walk_world_updates_total",
                                "Perception snapshots taken as the planning world (before a plan)");
    truth_min_ = &m.gauge("overstep_walk_truth_min_obstacle_distance_meters",
                          "Judge: executed posture to the scene's true obstacles (+Inf: none within 0.5 m)");
    truth_collisions_ = &m.counter("overstep_walk_truth_collisions_total",
                                   "Judge: posture samples (about 100 Hz) touching a true obstacle");
    unsupported_ = &m.counter("overstep_walk_truth_unsupported_steps_total",
                              "Judge: touch-downs after which the foot that landed was not on a true surface");

    cycles_ = &m.counter("overstep_control_cycles_total", "Control cycles run (1 kHz loop)");
    missed_ = &m.counter("overstep_control_missed_cycles_total", "Deadlines skipped because a cycle overran");
    overruns_ = &m.counter("overstep_control_overruns_total", "Cycles that ended after the next deadline");
    ctrl_fail_ = &m.counter("overstep_control_controller_failures_total", "Cycles whose controller step failed");
    hw_errors_ = &m.counter("overstep_control_hardware_errors_total", "Hardware read/write errors");
    const char* help_clamps = "Safety filter interventions, by kind";
    clamps_[0] = &m.counter("overstep_control_safety_clamps_total", help_clamps, {{"kind", "position"}});
    clamps_[1] = &m.counter("overstep_control_safety_clamps_total", help_clamps, {{"kind", "velocity"}});
    clamps_[2] = &m.counter("overstep_control_safety_clamps_total", help_clamps, {{"kind", "rate"}});
    clamps_[3] = &m.counter("overstep_control_safety_clamps_total", help_clamps, {{"kind", "watchdog"}});
    estop_ = &m.gauge("overstep_control_estop", "1 while the e-stop is latched");
    running_ = &m.gauge("overstep_control_running", "1 while the control loop thread runs");
    for (int i = 0; i < kNq; ++i) {
      const web::Labels l{{"quantile", quantileLabel(kQuantiles[i])}};
      cycle_q_[i] = &m.gauge("overstep_control_cycle_time_seconds", "Control cycle time (task run time), quantiles", l);
      jitter_q_[i] = &m.gauge("overstep_control_period_jitter_seconds",
                              "|wake-to-wake interval - period| of the control loop, quantiles", l);
      latency_q_[i] = &m.gauge("overstep_control_wake_latency_seconds", "Control thread wake-up latency, quantiles", l);
    }
    L_y_ = &m.gauge("overstep_control_cost", "Current L_y = sum of c_i L_i of the feedback controller");
    const auto& names = control_->termNames();
    terms_.clear();
    for (std::size_t i = 0; i < names.size() && i < static_cast<std::size_t>(control::kMaxReportedTerms); ++i)
      terms_.push_back(&m.gauge("overstep_control_cost_term", "Current weighted cost term c_i L_i", {{"term", names[i]}}));
    min_self_ = &m.gauge("overstep_control_min_self_distance_meters",
                         "Smallest self-collision SSV distance (+Inf: no pair within the activation distance)");
    min_obs_ = &m.gauge("overstep_control_min_obstacle_distance_meters",
                        "Smallest obstacle SSV distance (+Inf: none within the activation distance)");
    margin_ = &m.gauge("overstep_control_joint_limit_margin_radians", "Smallest distance of a joint to its limit");
    task_err_ = &m.gauge("overstep_control_task_error_meters", "Task-space position tracking error");
    task_err_max_ = &m.gauge("overstep_control_task_error_max_meters", "Largest task tracking error since activation");
    // The walking stabilisation's estimate (NaN without F/T and IMU readings: sim and udp backends).
    const char* axes[2] = {"x", "y"};
    const char* tilt[2] = {"roll", "pitch"};
    const char* feet[2] = {"left", "right"};
    for (int i = 0; i < 2; ++i) {
      stab_cop_[i] = &m.gauge("overstep_stabilizer_cop_meters", "Measured total CoP (F/T sensors), world", {{"axis", axes[i]}});
      stab_cop_ref_[i] = &m.gauge("overstep_stabilizer_cop_reference_meters", "The pattern's CoP reference, world", {{"axis", axes[i]}});
      stab_incl_[i] = &m.gauge("overstep_stabilizer_inclination_radians", "Upper-body inclination against its reference (IMU)",
                               {{"axis", tilt[i]}});
      stab_force_[i] = &m.gauge("overstep_stabilizer_foot_force_newtons", "Normal force of each foot (F/T sensor)", {{"foot", feet[i]}});
    }

    state_holds_ = &m.counter("overstep_hardware_state_holds_total",
                              "Times the state watchdog stopped tracking (state older than watchdog_timeout)");
    state_estops_ = &m.counter("overstep_hardware_state_estops_total",
                               "Times the state watchdog latched the e-stop (state older than estop_timeout)");
    robot_estops_ = &m.counter("overstep_hardware_robot_estops_total", "Times the robot reported its e-stop");
    approaches_ = &m.counter("overstep_hardware_approaches_total",
                             "Moves from the measured posture to the planned one (start-up, recovery)");
    state_age_ = &m.gauge("overstep_hardware_state_age_seconds", "Age of the robot's state at the last control cycle");
    state_hold_g_ = &m.gauge("overstep_hardware_state_hold", "1 while the state watchdog holds");
    robot_estop_g_ = &m.gauge("overstep_hardware_robot_estop", "1 while the robot reports its e-stop");
    if (udp_) {
      udp_c_[0] = &m.counter("overstep_udp_received_total", "State datagrams received");
      udp_c_[1] = &m.counter("overstep_udp_accepted_total", "State packets accepted (valid, newest)");
      udp_c_[2] = &m.counter("overstep_udp_lost_total", "State packets inferred lost from sequence gaps");
      udp_c_[3] = &m.counter("overstep_udp_stale_total", "State packets dropped as duplicate or reordered");
      udp_c_[4] = &m.counter("overstep_udp_timeouts_total", "Silences longer than the watchdog timeout");
      udp_c_[5] = &m.counter("overstep_udp_restarts_total", "New state sequences accepted after a timeout");
      udp_c_[6] = &m.counter("overstep_udp_sent_total", "Command packets sent");
      udp_c_[7] = &m.counter("overstep_udp_send_errors_total", "Command packets that could not be sent");
      for (int i = 1; i < control::udp::kDecodeErrorCount; ++i)
        udp_rej_[static_cast<std::size_t>(i)] = &m.counter("overstep_udp_rejected_total", "State datagrams rejected, by reason",
                                                           {{"reason", control::udp::toString(static_cast<control::udp::DecodeError>(i))}});
      udp_rej_[0] = &m.counter("overstep_udp_rejected_total", "State datagrams rejected, by reason", {{"reason", "wrong_type"}});
      udp_ack_lag_ = &m.gauge("overstep_udp_ack_lag", "Commands sent that the robot has not acknowledged yet");
    }

    collector_ = m.addCollector([this] { collect(); });
  }

  // On the rendering thread, under the registry mutex: lock-free reads of the loop's atomics.
  void collect() {
    if (!built()) return;
    const control::ControlStageStats s = control_->stats();
    auto bump = [](web::Counter* c, std::uint64_t now) {
      const std::uint64_t v = c->value();
      if (now > v) c->inc(now - v);
    };
    bump(cycles_, s.cycles);
    bump(missed_, s.missed_cycles);
    bump(overruns_, s.overruns);
    bump(ctrl_fail_, s.controller_failures);
    bump(hw_errors_, s.hardware_read_errors + s.hardware_write_errors);
    bump(clamps_[0], s.position_clamps);
    bump(clamps_[1], s.velocity_clamps);
    bump(clamps_[2], s.rate_limits);
    bump(clamps_[3], s.watchdog_trips);
    bump(steps_, handover_->stepsCompleted());
    estop_->set(s.estop_latched ? 1 : 0);
    running_->set(s.running ? 1 : 0);
    const control::LoopStats& ls = control_->loopStats();
    for (int i = 0; i < kNq; ++i) {
      const double q = kQuantiles[i];
      const bool any = ls.cycle_time_ns.count() > 0;
      cycle_q_[i]->set(any ? static_cast<double>(ls.cycle_time_ns.quantile(q)) * 1e-9 : 0.0);
      jitter_q_[i]->set(ls.period_jitter_ns.count() > 0 ? static_cast<double>(ls.period_jitter_ns.quantile(q)) * 1e-9 : 0.0);
      latency_q_[i]->set(ls.wake_latency_ns.count() > 0 ? static_cast<double>(ls.wake_latency_ns.quantile(q)) * 1e-9 : 0.0);
    }
    L_y_->set(s.L_y);
    for (std::size_t i = 0; i < terms_.size() && static_cast<int>(i) < s.term_count; ++i) terms_[i]->set(s.terms[i]);
    min_self_->set(s.min_self_distance);
    min_obs_->set(s.min_obstacle_distance);
    margin_->set(s.joint_margin);
    task_err_->set(s.task_error);
    task_err_max_->set(s.task_error_max);
    stab_cop_[0]->set(s.cop_x);
    stab_cop_[1]->set(s.cop_y);
    stab_cop_ref_[0]->set(s.cop_ref_x);
    stab_cop_ref_[1]->set(s.cop_ref_y);
    stab_incl_[0]->set(s.inclination_roll);
    stab_incl_[1]->set(s.inclination_pitch);
    stab_force_[0]->set(s.force_left);
    stab_force_[1]->set(s.force_right);
    bump(state_holds_, s.state_holds);
    bump(state_estops_, s.state_estops);
    bump(robot_estops_, s.robot_estops);
    bump(approaches_, s.approaches);
    state_age_->set(s.state_age);
    state_hold_g_->set(s.state_hold ? 1 : 0);
    robot_estop_g_->set(s.robot_estop ? 1 : 0);
    if (udp_) {
      const control::UdpRxCounters& rx = udp_->rx();
      bump(udp_c_[0], rx.datagrams.load());
      bump(udp_c_[1], rx.accepted.load());
      bump(udp_c_[2], rx.lost.load());
      bump(udp_c_[3], rx.stale.load());
      bump(udp_c_[4], rx.timeouts.load());
      bump(udp_c_[5], rx.restarts.load());
      bump(udp_c_[6], udp_->sent());
      bump(udp_c_[7], udp_->sendErrors());
      for (int i = 1; i < control::udp::kDecodeErrorCount; ++i)
        bump(udp_rej_[static_cast<std::size_t>(i)], rx.by_error[static_cast<std::size_t>(i)].load());
      bump(udp_rej_[0], rx.wrong_type.load());
      udp_ack_lag_->set(udp_->ackLag());
    }
  }

  void removeCollector() {
    if (metrics_ && collector_ >= 0) metrics_->removeCollector(collector_);
    collector_ = -1;
  }

  sim::Scene scene_;  ///< the course's scene (the judge's truth; the planner's only with walking.world: scene)
  std::unique_ptr<runtime::WalkPipeline> pipeline_;
  WalkWorld world_ = WalkWorld::Scene;
  std::unique_ptr<runtime::WorldFeed> feed_;  ///< perception's world (null: the scene's, or no perception stage)
  std::unique_ptr<PerceptionWatch> watch_;    ///< walking on perception: is its world fresh (planner thread)
  mutable std::mutex why_mu_;
  std::string standing_why_;                  ///< why the robot stands instead of walking (empty: it may walk)
  std::atomic<bool> blocked_{false};          ///< standing_why_ is not empty
  std::unique_ptr<TruthJudge> judge_;
  std::unique_ptr<WalkJudge> walk_judge_;
  std::unique_ptr<PostureTap> judge_tap_;
  Eigen::VectorXd judge_q_;
  double judge_t_ = 0.0;
  std::array<bool, 2> judge_contact_{true, true};
  std::array<double, 2> judge_support_z_{NAN, NAN};
  ObserverFanout observers_;
  std::unique_ptr<runtime::PatternHandover> handover_;
  std::unique_ptr<control::ControlStage> control_;
  std::unique_ptr<runtime::StepRuntime> steps_runtime_;
  /// Called on the planner thread before each replanning (a world update; empty: none).
  std::function<void(runtime::WalkPipeline&)> before_replan_;
  std::atomic<std::int64_t> stop_deadline_ns_{std::numeric_limits<std::int64_t>::max()};
  double last_footstep_time_ = 0.0;
  std::thread thread_;
  std::atomic<bool> stop_{false}, active_{false};
  /// configure() has built control_ and handover_ (other threads read them only after this).
  std::atomic<bool> built_{false};
  bool built() const { return built_.load(std::memory_order_acquire); }
  std::atomic<long> leg_{0};
  std::atomic<std::uint64_t> legs_done_{0};
  std::atomic<int> phase_{kStanding};
  bool turn_round_ = true;
  double pause_ = 1.0, retry_delay_ = 2.0, stop_timeout_ = 20.0;
  LogRateLimit stop_log_{std::chrono::seconds(60)};  // planner thread: the leg stops it handles itself
  std::int64_t stall_timeout_ns_ = 500'000'000;
  planning::FootstepGoal start_goal_, far_goal_;
  // Planner thread state: where the robot stands after the last handed-over leg.
  planning::Stance stance_;
  Eigen::VectorXd q_;
  Eigen::Vector3d com_ = Eigen::Vector3d::Zero();

  web::MetricsRegistry* metrics_ = nullptr;
  int collector_ = -1;
  web::Counter *patterns_ = nullptr, *legs_started_ = nullptr, *legs_completed_ = nullptr, *plan_failures_ = nullptr,
               *eval_failures_ = nullptr, *partial_plans_ = nullptr, *reinit_ = nullptr, *infeasible_ = nullptr, *steps_ = nullptr;
  web::Histogram *planning_s_ = nullptr, *evaluation_s_ = nullptr, *step_planning_s_ = nullptr,
                 *step_budget_use_ = nullptr;
  web::Counter *steps_planned_ = nullptr, *overruns_step_ = nullptr, *stop_steps_ = nullptr, *exclusions_ = nullptr;
  web::Gauge *step_budget_g_ = nullptr, *step_planning_g_ = nullptr;
  web::Counter *opt_steps_ = nullptr, *opt_improved_ = nullptr, *opt_aborted_ = nullptr;
  web::Histogram *opt_iterations_ = nullptr, *opt_budget_use_ = nullptr;
  web::Gauge *opt_iterations_g_ = nullptr, *opt_cost_before_ = nullptr, *opt_cost_after_ = nullptr,
             *opt_seconds_g_ = nullptr, *opt_budget_g_ = nullptr, *opt_estimated_g_ = nullptr;
  web::Gauge *walking_g_ = nullptr, *leg_gauge_ = nullptr, *planned_steps_ = nullptr, *truth_min_ = nullptr;
  web::Gauge* perception_blocked_ = nullptr;
  web::Counter* perception_stops_ = nullptr;
  web::Counter *world_updates_ = nullptr, *truth_collisions_ = nullptr, *unsupported_ = nullptr;
  web::Counter *cycles_ = nullptr, *missed_ = nullptr, *overruns_ = nullptr, *ctrl_fail_ = nullptr,
               *hw_errors_ = nullptr;
  web::Counter* clamps_[4] = {};
  web::Gauge *estop_ = nullptr, *running_ = nullptr;
  web::Gauge *stab_cop_[2] = {}, *stab_cop_ref_[2] = {}, *stab_incl_[2] = {}, *stab_force_[2] = {};
  web::Gauge *cycle_q_[kNq] = {}, *jitter_q_[kNq] = {}, *latency_q_[kNq] = {};
  web::Gauge *L_y_ = nullptr, *min_self_ = nullptr, *min_obs_ = nullptr, *margin_ = nullptr, *task_err_ = nullptr,
             *task_err_max_ = nullptr;
  std::vector<web::Gauge*> terms_;
  web::Counter *state_holds_ = nullptr, *state_estops_ = nullptr, *robot_estops_ = nullptr, *approaches_ = nullptr;
  web::Gauge *state_age_ = nullptr, *state_hold_g_ = nullptr, *robot_estop_g_ = nullptr, *udp_ack_lag_ = nullptr;
  std::array<web::Counter*, 8> udp_c_{};
  std::array<web::Counter*, control::udp::kDecodeErrorCount> udp_rej_{};
  control::UdpHardware* udp_ = nullptr;  ///< the backend when it is `udp`
  std::thread monitor_;

  // dashboard
  TelemetryHub* hub_ = nullptr;
  std::unique_ptr<PostureTap> tap_;
  std::atomic<bool> walk_enabled_{true};
  std::mutex goal_mu_;
  std::optional<planning::FootstepGoal> goal_request_;
};

}  // namespace

StageFactory walkingStageFactory() {
  return {"walking", addWalkingSchema, [](const Config& c) { return c.getBool("walking.enabled"); },
          [](const Config&) -> std::unique_ptr<Stage> { return std::make_unique<WalkingStage>(); }};
}

}  // namespace overstep::daemon
