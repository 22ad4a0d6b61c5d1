// The walking stage of overstepd: one persistent control::ControlStage on the `sim` robot runs the
// 1 kHz loop on its own (real-time when permitted) thread for as long as the stage is active, and a
// planner thread walks a course on a scene leg after leg:
//
//   leg 0: start -> goal, leg 1: goal -> start, leg 2: start -> goal, ...
//
// With `course: out_and_back` the robot turns round at each end (the return leg's goal faces the
// start's heading + pi); with `back_and_forth` it keeps the start's heading and walks backwards on
// the return legs. Each leg is planned from the footholds the previous leg ended on: footstep plan,
// walking pattern (starting at the previous pattern's final CoM), kinematic evaluation of every
// step with re-initialisation, then the pattern is handed to the running loop
// (runtime::PatternHandover: atomics only on the control thread). Between legs the robot stands
// (the reference holds the final posture) for `pause` seconds. When the footstep planner runs out
// of budget before the goal (a partial plan, e.g. turning round), the partial plan is walked and
// the rest of the leg planned from where it ends. A leg that cannot be planned is
// counted, logged and tried again after `retry_delay`; the loop keeps holding the posture.
//
// Metrics: the loop's figures are read lock-free from ControlStage at every GET /metrics (a
// collector), the planner's are written by the planner thread; the control thread only writes its
// own atomics.
#include "overstep/daemon/walk_stage.hpp"

#include "overstep/daemon/telemetry.hpp"

#include <spdlog/spdlog.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>
#include <numbers>
#include <optional>
#include <thread>

#include "overstep/model/data_path.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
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
                      "see: perception (the perception stage's latest snapshot before each plan; the\n"
                      "scene's ground truth only judges), scene (the scene's ground truth), or auto\n"
                      "(perception when the perception stage runs, else the scene)."));
  s.add(Key::integer("walking.steps_per_plan", 4)
            .range(0, 1000)
            .describe("With perception's world: walk at most this many steps of a plan, then update\n"
                      "the world and plan on from where they end (0: whole legs)."));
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
            .describe("Kinematic evaluation (with re-initialisation) of every step before a leg runs."));
  s.add(Key::boolean("walking.reject_infeasible", false)
            .describe("Do not run a leg that still has an infeasible step after the evaluation\n"
                      "(counted as an evaluation failure and planned again after retry_delay)."));
  s.add(Key::boolean("walking.realtime", true)
            .describe("Run the 1 kHz control thread SCHED_FIFO at realtime.control_priority (pinned to\n"
                      "realtime.control_cpu) when the system permits it; false: SCHED_OTHER."));
  s.add(Key::number("walking.pause", 1.0)
            .range(0.0, 600.0)
            .inUnit("s")
            .describe("Standing time between two legs."));
  s.add(Key::number("walking.retry_delay", 2.0)
            .range(0.05, 600.0)
            .inUnit("s")
            .describe("Wait after a leg failed to plan before trying it again."));
  s.add(Key::number("walking.stop_timeout", 20.0)
            .range(0.0, 600.0)
            .inUnit("s")
            .describe("On stop (SIGTERM) no new leg starts and the robot finishes the leg it walks\n"
                      "and stands before the control loop stops; at most this long (then the loop\n"
                      "stops where the robot is and the hardware holds). Keep the unit's\n"
                      "TimeoutStopSec= above it."));
  s.add(Key::number("walking.stall_timeout", 0.5)
            .range(0.01, 60.0)
            .inUnit("s")
            .describe("The control loop counts as stalled (not live: systemd's watchdog is no longer\n"
                      "fed, /healthz answers 503) when it has not run a cycle for this long."));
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
    reject_infeasible_ = c.getBool("walking.reject_infeasible");
    turn_round_ = c.getString("walking.course") == "out_and_back";
    pause_ = c.getDouble("walking.pause");
    retry_delay_ = c.getDouble("walking.retry_delay");
    stop_timeout_ = c.getDouble("walking.stop_timeout");
    stall_timeout_ns_ = static_cast<std::int64_t>(c.getDouble("walking.stall_timeout") * 1e9);
    scene_ = sim::loadScene(o.scene);  // throws naming the file
    const sim::Scene& scene = scene_;
    // The world: perception's snapshots (the scene only judges) or the scene's ground truth.
    const std::string world = c.getString("walking.world");
    const model::SnapshotChannel* snapshots = ctx.links ? ctx.links->snapshots : nullptr;
    if (world == "perception" && !snapshots)
      throw std::runtime_error("walking.world: perception needs the perception stage (perception.enabled: true)");
    if (world != "scene" && snapshots) feed_ = std::make_unique<runtime::WorldFeed>(*snapshots);
    steps_per_plan_ = feed_ ? static_cast<int>(c.getInt("walking.steps_per_plan")) : 0;
    pipeline_ = std::make_unique<runtime::WalkPipeline>(o, feed_ ? runtime::World{} : runtime::sceneWorld(scene));
    if (feed_) judge_ = std::make_unique<TruthJudge>(*pipeline_, scene_);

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
    control_->setReferenceSource(handover_.get());
    control_->setObserver(&observers_);
    // The simulated head camera renders from this loop's posture; the judge reads it too.
    if (ctx.links && ctx.links->posture) observers_.add(ctx.links->posture.get());
    if (judge_) {
      judge_tap_ = std::make_unique<PostureTap>(pipeline_->model().nq(), 10);
      observers_.add(judge_tap_.get());
    }
    spdlog::info("walking: robot {} on {}, course ({:.2f}, {:.2f}) <-> ({:.2f}, {:.2f}) {}, control file {}",
                 pipeline_->model().name(), o.scene, st.x, st.y, far_goal_.x, far_goal_.y,
                 turn_round_ ? "turning round at each end" : "walking back backwards",
                 o.control_file.empty() ? "(none)" : o.control_file);
    if (feed_)
      spdlog::info("walking: planning on perception's world ({} steps per plan); the scene only judges", steps_per_plan_);
    else
      spdlog::warn("walking: planning on the scene's ground truth (walking.world: {}{})", world,
                   world == "auto" ? ", no perception stage" : "");
    registerMetrics(ctx.metrics);
    attachTelemetry(ctx.telemetry);
  }

  void activate() override {
    control::RtSetupReport report;
    if (control_->activate(&report, true) != control::HardwareStatus::Ok) {
      throw std::runtime_error("sim robot: activation failed");
    }
    for (const auto& w : report.warnings) spdlog::warn("walking: control loop: {}", w);
    spdlog::info("walking: control loop running at 1 kHz ({}{})", report.sched_fifo ? "SCHED_FIFO" : "SCHED_OTHER",
                 report.pinned ? ", pinned" : "");
    stop_ = false;
    active_ = true;
    thread_ = std::thread([this] { plannerLoop(); });
  }

  void deactivate() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (control_ && active_) {
      // The planner starts no new leg now; the robot finishes the one it walks and stands before
      // the loop stops (bounded by walking.stop_timeout).
      if (!handover_->idle()) {
        spdlog::info("walking: stopping: finishing leg {} before the control loop stops (at most {:.1f} s)",
                     leg_.load(), stop_timeout_);
        const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(stop_timeout_);
        while (!handover_->idle() && control_->stats().running && std::chrono::steady_clock::now() < end)
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (handover_->idle())
          spdlog::info("walking: stopping: leg finished, the robot stands ({} steps)", handover_->stepsCompleted());
        else
          spdlog::warn("walking: stopping: the leg did not finish within {:.1f} s; stopping mid-leg", stop_timeout_);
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
    if (!active_.load() || !control_) return true;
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
    return active_.load() && control_ && control_->stats().running && handover_->patternsStarted() > 0;
  }

  std::string status() const override {
    if (!control_ || !handover_) return {};
    const auto s = control_->stats();
    std::string r = "leg " + std::to_string(leg_.load()) + " (" + phase_name(phase_.load()) + "), " +
                    std::to_string(handover_->stepsCompleted()) + " steps, " + std::to_string(s.cycles) +
                    " cycles, " + std::to_string(s.missed_cycles) + " missed";
    if (s.estop_latched) r += ", E-STOP";
    return r;
  }

 private:
  enum Phase : int { kStanding = 0, kPlanning, kWalking, kWaiting };
  static const char* phase_name(int p) {
    switch (p) {
      case kPlanning:
        return "planning";
      case kWalking:
        return "walking";
      case kWaiting:
        return "waiting to retry";
      default:
        return "standing";
    }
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

  bool waitIdle() {
    while (!stop_.load(std::memory_order_acquire)) {
      judge();
      if (handover_->idle()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }

  // Planned on perception, judged on truth: the executed posture against the true scene.
  void judge() {
    if (!judge_ || !judge_tap_->read(judge_q_, judge_t_)) return;
    const double d = judge_->distance(judge_q_, judge_t_);
    truth_min_->set(d);
    if (d <= 0.0) truth_collisions_->inc();
    const std::uint64_t steps = handover_->stepsCompleted();
    if (steps > judged_steps_) {
      judged_steps_ = steps;
      double err = 0.0;
      const bool left = judge_->supported(judge_q_, planning::Foot::Left, judge_t_, err);
      const bool right = judge_->supported(judge_q_, planning::Foot::Right, judge_t_, err);
      if (!left && !right) unsupported_->inc();  // neither foot on a true surface after a touch-down
    }
  }

  void plannerLoop() {
    bool walking = false, partial = false;
    long started_leg_ = -1;
    while (!stop_.load(std::memory_order_acquire)) {
      if (!waitIdle()) break;
      if (walking) {
        walking = false;
        if (partial) {
          spdlog::info("walking: leg {}: partial plan walked, planning the rest", leg_.load());
        } else {
          legs_done_.fetch_add(1);
          legs_completed_->inc();
          spdlog::info("walking: leg {} done ({} steps so far)", leg_.load(), handover_->stepsCompleted());
          leg_.fetch_add(1);
        }
      }
      phase_ = kStanding;
      walking_g_->set(0);
      if (!sleepFor(pause_)) break;
      // dashboard: walking stopped from the page: stand until it is started again.
      if (!walk_enabled_.load()) continue;
      phase_ = kPlanning;
      takeDashboardGoal();
      const long leg = leg_.load();
      const bool outbound = leg % 2 == 0;
      const planning::FootstepGoal& goal = outbound ? far_goal_ : start_goal_;
      const auto t0 = std::chrono::steady_clock::now();
      if (feed_ && feed_->update(*pipeline_, stance_)) world_updates_->inc();  // perception's world before each plan
      runtime::LegOptions lo;
      lo.evaluate = pipeline_->options().evaluate;
      lo.max_steps = steps_per_plan_;
      lo.goal_within_world = feed_ != nullptr;
      runtime::LegPlan lp =
          pipeline_->planLeg(stance_, goal, com_, q_, lo, nullptr, [this] { return stop_.load(std::memory_order_acquire); });
      if (lp.cancelled) break;
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (lp.planning_time > 0) planning_s_->observe(lp.planning_time);
      if (lp.evaluation_time > 0) evaluation_s_->observe(lp.evaluation_time);
      reinit_->inc(static_cast<std::uint64_t>(lp.reinitialised_steps));
      infeasible_->inc(static_cast<std::uint64_t>(lp.infeasible_steps));
      const bool rejected = lp.ok && reject_infeasible_ && lp.infeasible_steps > 0;
      if (!lp.ok || rejected) {
        (rejected || lp.failed_stage == "evaluation" ? eval_failures_ : plan_failures_)->inc();
        spdlog::error("walking: leg {} to ({:.2f}, {:.2f}, {:.2f}) failed ({}{}), retrying in {:.1f} s", leg, goal.x,
                      goal.y, goal.yaw, rejected ? "rejected: " : "", lp.message, retry_delay_);
        phase_ = kWaiting;
        if (!sleepFor(retry_delay_)) break;
        continue;
      }
      if (lp.infeasible_steps > 0) {
        spdlog::warn("walking: leg {}: {} step(s) still infeasible after re-initialisation; running it", leg,
                     lp.infeasible_steps);
      }
      // Hand over; the loop picked up the previous pattern (it is idle), so this is accepted.
      while (!handover_->publish(lp.pattern)) {
        if (!sleepFor(0.001)) return;
      }
      if (hub_) hub_->planPublished(lp.pattern, leg, lp.planning_time);  // dashboard
      walking = true;
      partial = lp.partial;
      if (partial) partial_plans_->inc();
      phase_ = kWalking;
      walking_g_->set(1);
      patterns_->inc();
      if (leg != started_leg_) {
        legs_started_->inc();
        started_leg_ = leg;
      }
      planned_steps_->set(lp.steps);
      leg_gauge_->set(static_cast<double>(leg));
      spdlog::info("walking: leg {} ({}{}) {} steps, {:.1f} s: plan {:.0f} ms, evaluation {:.0f} ms ({} re-initialised), "
                   "{:.0f} ms in all",
                   leg, outbound ? "outbound" : "return", partial ? ", partial plan" : "", lp.steps, lp.pattern->duration(), lp.planning_time * 1e3,
                   lp.evaluation_time * 1e3, lp.reinitialised_steps, wall * 1e3);
      stance_ = lp.final_stance;
      q_ = lp.q_end;
      com_ = lp.final_com;
    }
  }

  // ---- dashboard hooks (telemetry.hpp): the posture tap on the control thread, commands --------
  void attachTelemetry(TelemetryHub* hub) {
    if (!hub) return;
    hub_ = hub;
    tap_ = std::make_unique<PostureTap>(pipeline_->model().nq(), 10);  // 100 Hz samples of q_M
    observers_.add(tap_.get());
    WalkTelemetry w;
    w.model = &pipeline_->model();
    w.scene = &scene_;
    w.control = control_.get();
    w.handover = handover_.get();
    w.posture = tap_.get();
    w.walking_config = &pipeline_->walkingConfig();
    w.planning_budget = pipeline_->walkingConfig().planner.time_budget;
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
                           "Walking patterns handed over to the running control loop (partial plans included)");
    legs_completed_ = &m.counter("overstep_walk_legs_completed_total", "Course legs walked to their end");
    plan_failures_ = &m.counter("overstep_walk_failures_total", "Legs that could not be run, by stage",
                                {{"stage", "plan"}});
    eval_failures_ = &m.counter("overstep_walk_failures_total", "Legs that could not be run, by stage",
                                {{"stage", "evaluation"}});
    partial_plans_ = &m.counter("overstep_walk_partial_plans_total",
                                "Plans that ran out of budget before the goal (walked, then planned on)");
    reinit_ = &m.counter("overstep_walk_reinitialised_steps_total",
                         "Steps whose parameters the kinematic evaluation re-initialised");
    infeasible_ = &m.counter("overstep_walk_infeasible_steps_total",
                             "Steps still infeasible after the kinematic evaluation");
    steps_ = &m.counter("overstep_walk_steps_completed_total", "Steps executed to their touch-down");
    planning_s_ = &m.histogram("overstep_walk_planning_seconds", "Footstep planning time per leg",
                               web::exponentialBuckets(0.001, 2.0, 12));
    evaluation_s_ = &m.histogram("overstep_walk_evaluation_seconds",
                                 "Kinematic evaluation time per leg (all steps, re-initialisation included)",
                                 web::exponentialBuckets(0.01, 2.0, 12));
    walking_g_ = &m.gauge("overstep_walk_walking", "1 while a leg is being walked, 0 while standing");
    leg_gauge_ = &m.gauge("overstep_walk_leg", "Index of the current (or last) leg of the course");
    planned_steps_ = &m.gauge("overstep_walk_leg_steps", "Steps of the current leg");
    world_updates_ = &m.counter("overstep_walk_world_updates_total",
                                "Perception snapshots taken as the planning world (before a plan)");
    truth_min_ = &m.gauge("overstep_walk_truth_min_obstacle_distance_meters",
                          "Judge: executed posture to the scene's true obstacles (+Inf: none within 0.5 m)");
    truth_collisions_ = &m.counter("overstep_walk_truth_collisions_total",
                                   "Judge: posture samples (about 100 Hz) touching a true obstacle");
    unsupported_ = &m.counter("overstep_walk_truth_unsupported_steps_total",
                              "Judge: touch-downs after which neither foot was on a true surface");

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

    collector_ = m.addCollector([this] { collect(); });
  }

  // On the rendering thread, under the registry mutex: lock-free reads of the loop's atomics.
  void collect() {
    if (!control_ || !handover_) return;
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
  }

  void removeCollector() {
    if (metrics_ && collector_ >= 0) metrics_->removeCollector(collector_);
    collector_ = -1;
  }

  sim::Scene scene_;  ///< the course's scene (the judge's truth; the planner's only with walking.world: scene)
  std::unique_ptr<runtime::WalkPipeline> pipeline_;
  std::unique_ptr<runtime::WorldFeed> feed_;  ///< perception's world (null: the scene's)
  int steps_per_plan_ = 0;
  std::unique_ptr<TruthJudge> judge_;
  std::unique_ptr<PostureTap> judge_tap_;
  Eigen::VectorXd judge_q_;
  double judge_t_ = 0.0;
  std::uint64_t judged_steps_ = 0;
  ObserverFanout observers_;
  std::unique_ptr<runtime::PatternHandover> handover_;
  std::unique_ptr<control::ControlStage> control_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, active_{false};
  std::atomic<long> leg_{0};
  std::atomic<std::uint64_t> legs_done_{0};
  std::atomic<int> phase_{kStanding};
  bool reject_infeasible_ = false, turn_round_ = true;
  double pause_ = 1.0, retry_delay_ = 2.0, stop_timeout_ = 20.0;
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
  web::Histogram *planning_s_ = nullptr, *evaluation_s_ = nullptr;
  web::Gauge *walking_g_ = nullptr, *leg_gauge_ = nullptr, *planned_steps_ = nullptr, *truth_min_ = nullptr;
  web::Counter *world_updates_ = nullptr, *truth_collisions_ = nullptr, *unsupported_ = nullptr;
  web::Counter *cycles_ = nullptr, *missed_ = nullptr, *overruns_ = nullptr, *ctrl_fail_ = nullptr,
               *hw_errors_ = nullptr;
  web::Counter* clamps_[4] = {};
  web::Gauge *estop_ = nullptr, *running_ = nullptr;
  web::Gauge *cycle_q_[kNq] = {}, *jitter_q_[kNq] = {}, *latency_q_[kNq] = {};
  web::Gauge *L_y_ = nullptr, *min_self_ = nullptr, *min_obs_ = nullptr, *margin_ = nullptr, *task_err_ = nullptr,
             *task_err_max_ = nullptr;
  std::vector<web::Gauge*> terms_;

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
