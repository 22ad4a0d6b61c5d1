// `overstep walk --perceive`: the simulated head camera, perception on its own thread, the world
// feed before each step is planned, runtime::runWalk (StepRuntime, WalkRecorder) on a simulated
// clock; judged on the true scene. See perceived_walk.hpp.
#include "overstep/daemon/perceived_walk.hpp"

#ifdef OVERSTEP_HAVE_PERCEPTION
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <thread>

#include "overstep/daemon/truth_judge.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/runtime/walk_report.hpp"
#include "overstep/runtime/world_feed.hpp"
#include "overstep/sim/head_camera.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::daemon {

namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

PerceivedWalkReport runPerceivedWalk(const PerceivedWalkOptions& opt) {
  const auto wall0 = Clock::now();
  PerceivedWalkReport rep;
  const sim::Scene scene = sim::loadScene(opt.walk.scene);
  if (opt.walk.realtime) throw std::invalid_argument("walk --perceive runs on the simulated clock (no --realtime)");

  perception::PipelineParams pp;
  if (!opt.perception_params.empty()) pp = perception::loadPipelineParams(opt.perception_params);
  if (opt.synchronous) pp.fusion.threaded = false;  // the OctoMap integrates in the perception thread
  perception::Pipeline perception(pp);
  model::SnapshotChannel channel;
  perception::PerceptionRunner runner(perception, channel);
  runtime::WorldFeed feed(channel);
  // Made when the pipeline exists (runWalk owns it): the camera and the judge need its robot.
  std::unique_ptr<sim::HeadCamera> camera;
  std::unique_ptr<TruthJudge> judge;
  const planning::FootGeometry* foot = nullptr;
  double goal_tolerance = 0.0;
  planning::Stance start_stance;

  // --- the simulated clock: walk time is the scene's (look time included) ----------------------
  std::int64_t cycle = 0;  // ms of walk time
  const auto camera_period = static_cast<std::int64_t>(std::llround(1000.0 / opt.camera_rate));
  std::int64_t next_frame = 0;
  std::uint64_t seen_version = 0;
  double perception_ms_sum = 0.0, render_ms_sum = 0.0;
  model::RgbdFrame frame;
  auto now = [&] { return static_cast<double>(cycle) * 1e-3; };
  auto takeSnapshotFigures = [&] {
    if (auto s = channel.latest(); s && s->version != seen_version) {
      seen_version = s->version;
      ++rep.snapshots;
      perception_ms_sum += s->timing.total;
      rep.perception_ms_max = std::max(rep.perception_ms_max, s->timing.total);
      rep.max_obstacles = std::max(rep.max_obstacles, s->obstacles.size());
    }
  };
  auto shootIfDue = [&](const Eigen::VectorXd& q) {
    if (cycle < next_frame) return;
    next_frame += camera_period;
    const auto tr = Clock::now();
    camera->render(q, now(), frame);
    render_ms_sum += std::chrono::duration<double, std::milli>(Clock::now() - tr).count();
    ++rep.frames;
    const std::uint64_t before = runner.processed() + runner.skipped();
    runner.input().push(frame);
    if (opt.synchronous) {
      const auto end = Clock::now() + std::chrono::seconds(30);
      while (runner.processed() + runner.skipped() == before && Clock::now() < end)
        std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    takeSnapshotFigures();
  };

  // The steps as handed over (on_step), in order; `executed` maps the loop's step counters to them.
  std::vector<std::size_t> executed;
  std::unique_ptr<WalkJudge> walk_judge;  // the judging as the walk runs (WalkJudge, also overstepd's)

  runtime::WalkHooks hooks;
  hooks.world = runtime::World{};  // the planner starts knowing nothing: the world is what the camera sees
  hooks.goal_within_world = true;
  hooks.before_walk = [&](runtime::WalkPipeline& p, const planning::Stance& start) {
    sim::HeadCameraOptions copt = sim::headCameraOptions(p.model(), opt.camera_scale);
    copt.rate = opt.camera_rate;
    copt.seed = opt.seed;
    camera = std::make_unique<sim::HeadCamera>(scene, p.model(), sim::PostureReader{}, copt);
    camera->open();
    judge = std::make_unique<TruthJudge>(p, scene);
    walk_judge = std::make_unique<WalkJudge>(*judge);
    foot = &p.walkingConfig().foot;
    goal_tolerance = p.walkingConfig().planner.goal_tolerance;
    start_stance = start;
    runner.start();
    // The robot stands at the start and looks.
    const Eigen::VectorXd q = p.initialPosture(*p.standing(start));
    const auto n = static_cast<std::int64_t>(std::llround(opt.look_time * 1000.0));
    for (std::int64_t k = 0; k < n; ++k, ++cycle) shootIfDue(q);
  };
  hooks.before_replan = [&](runtime::WalkPipeline& p, const planning::Stance& feet) {
    if (feed.update(p, feet)) ++rep.world_updates;
  };
  hooks.on_step = [&](runtime::WalkPipeline&, const runtime::StepRecord& r) {
    ++rep.plans;
    PerceivedStep s;
    s.index = r.index;
    s.target = r.params.target;
    s.foot = planning::toString(s.target.foot);
    s.plan_status = r.plan_status;
    s.executed = r.executed;
    s.observed = feed.observed(*foot, s.target);  // on the world it was planned on
    if (r.executed) executed.push_back(rep.steps.size());
    rep.steps.push_back(s);
  };
  hooks.after_cycle = [&](const control::ControlStage& stage, const runtime::PatternHandover& h) {
    ++cycle;
    const Eigen::VectorXd& q = stage.controller().q();
    const control::ControlDiagnostics& d = stage.diagnostics();
    // Every cycle for the touch-downs, every 10th for the true distance (about 100 Hz, as overstepd).
    walk_judge->sample(q, now(), d.contact, d.support_z, h.stepsBegun(), h.stepsCompleted(), cycle % 10 == 0);
    const double dp = d.min_obstacle_distance;
    rep.perceived_min_distance = std::min(rep.perceived_min_distance, dp);
    const int current = walk_judge->current();
    if (current >= 0 && static_cast<std::size_t>(current) < executed.size())
      rep.steps[executed[static_cast<std::size_t>(current)]].perceived_min_distance =
          std::min(rep.steps[executed[static_cast<std::size_t>(current)]].perceived_min_distance, dp);
    shootIfDue(q);
  };
  hooks.cancel = [&] { return now() >= opt.max_time; };

  rep.walk = runtime::runWalk(opt.walk, hooks);
  runner.stop();

  // --- verdict: every criterion, the walk's and the truth's --------------------------------------
  const runtime::WalkReport& w = rep.walk;
  rep.walk_time = now();
  rep.wall_time = std::chrono::duration<double>(Clock::now() - wall0).count();
  if (rep.snapshots) rep.perception_ms_mean = perception_ms_sum / static_cast<double>(rep.snapshots);
  if (rep.frames) rep.render_ms_mean = render_ms_sum / static_cast<double>(rep.frames);
  if (const auto s = channel.latest()) {
    rep.final_obstacles = s->obstacles.size();
    rep.final_surfaces = s->surfaces.size();
  }
  // The judge's steps, in the loop's order, onto the steps handed over.
  if (walk_judge) {
    rep.truth_min_distance = walk_judge->minDistance();
    const auto& judged = walk_judge->steps();
    for (std::size_t k = 0; k < judged.size() && k < executed.size(); ++k) {
      PerceivedStep& s = rep.steps[executed[k]];
      s.t_begin = std::isfinite(judged[k].t_begin) ? judged[k].t_begin : 0.0;
      s.t_end = std::isfinite(judged[k].t_end) ? judged[k].t_end : 0.0;
      s.support_ok = judged[k].landed && judged[k].support_ok;
      s.support_error = judged[k].support_error;
      s.truth_min_distance = judged[k].truth_min_distance;
    }
  }
  rep.safety = w.safety;
  rep.max_task_error = w.max_task_error;
  // The executed ZMP of each step (the report's segments: initial shift, steps, settling).
  for (const auto& seg : w.steps)
    if (seg.index >= 0 && seg.kind != "settle" && static_cast<std::size_t>(seg.index) < executed.size())
      rep.steps[executed[static_cast<std::size_t>(seg.index)]].min_zmp_margin = seg.min_zmp_margin;
  for (const auto& s : rep.steps) {
    if (!s.executed) continue;
    if (!s.observed) ++rep.unobserved_steps;
    if (!s.support_ok) ++rep.unsupported_steps;
  }
  {
    const planning::FootstepGoal g = opt.walk.has_goal ? planning::FootstepGoal::pose(opt.walk.goal_x, opt.walk.goal_y, opt.walk.goal_yaw)
                                                       : planning::FootstepGoal::pose(scene.goal.x, scene.goal.y, scene.goal.yaw);
    planning::Stance fin = start_stance;
    for (const auto& s : rep.steps)
      if (s.executed) fin.of(s.target.foot) = s.target;
    const Eigen::Vector2d mid = 0.5 * (fin.left.position + fin.right.position).head<2>();
    rep.goal_error = std::hypot(mid.x() - g.x, mid.y() - g.y);
  }
  // The runtime's word, checked on the feet: their midpoint within twice the planner's goal
  // tolerance (of the stance foot) of the goal.
  rep.goal_reached = !w.stopped && !w.planned_steps.empty() && rep.goal_error <= 2.0 * goal_tolerance;
  rep.truth_collision = rep.truth_min_distance <= 0.0;
  // Judged on truth: a contact in perception's world (whose SSVs over-approximate what was seen) is
  // reported, not a failure; the true scene decides.
  const bool estop = !w.stopped && !w.ok && w.message.rfind("e-stop", 0) == 0;
  rep.ok = rep.goal_reached && !rep.truth_collision && rep.unsupported_steps == 0 && !w.limit_exceeded &&
           w.zmp_inside && w.tracking_ok && w.goal_error < 0.01 && !estop;
  auto fail = [&](const char* key, std::string why) {
    rep.failure = key;
    rep.message = std::move(why);
  };
  if (!rep.goal_reached)
    fail("stopped", w.stopped || w.planned_steps.empty() ? w.message
                                                         : "the walk ended " + std::to_string(rep.goal_error) + " m from the goal");
  else if (rep.truth_collision) fail("truth_collision", "collision with the true scene");
  else if (rep.unsupported_steps) fail("unsupported", std::to_string(rep.unsupported_steps) + " step(s) not on a true surface");
  else if (w.limit_exceeded)
    fail("limits", "joint limit exceeded (min margin " + std::to_string(w.min_joint_margin) + " rad, max v/vmax " +
                       std::to_string(w.max_velocity_ratio) + ", " +
                       std::to_string(w.safety.position_clamps + w.safety.velocity_clamps) + " clamp(s))");
  else if (!w.zmp_inside)
    fail("zmp", "the executed multi-body ZMP left the support polygon by " +
                    std::to_string(static_cast<int>(std::lround(-w.min_zmp_margin * 1000.0))) + " mm");
  else if (!w.tracking_ok) fail("tracking", "task tracking error " + std::to_string(w.max_task_error * 1e3) + " mm");
  else if (estop) fail("estop", w.message);
  else if (w.goal_error >= 0.01) fail("off_plan", w.message);
  else rep.message = w.collision ? "goal reached (a contact in perception's world, none with the truth)" : "goal reached";
  return rep;
}

}  // namespace overstep::daemon
#endif  // OVERSTEP_HAVE_PERCEPTION
