// `overstep walk --perceive`: the simulated head camera, perception on its own thread, the world
// feed before each plan, the walking pipeline and the 1 kHz control stage on a simulated clock;
// judged on the true scene. See perceived_walk.hpp.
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
  // The planner starts knowing nothing: the world is what the camera sees.
  runtime::WalkPipeline p(opt.walk, runtime::World{});
  const model::Model& model = p.model();

  sim::HeadCameraOptions copt = sim::headCameraOptions(model, opt.camera_scale);
  copt.rate = opt.camera_rate;
  copt.seed = opt.seed;
  sim::HeadCamera camera(scene, model, {}, copt);
  camera.open();

  perception::PipelineParams pp;
  if (!opt.perception_params.empty()) pp = perception::loadPipelineParams(opt.perception_params);
  if (opt.synchronous) pp.fusion.threaded = false;  // the OctoMap integrates in the perception thread
  perception::Pipeline perception(pp);
  model::SnapshotChannel channel;
  perception::PerceptionRunner runner(perception, channel);
  runner.start();
  runtime::WorldFeed feed(channel);

  // The robot stands at the start.
  const auto& st = scene.start;
  planning::Stance stance = p.standingAt(st.x, st.y, st.yaw, scene.heightAt(st.x, st.y));
  const auto standing = p.standing(stance);
  Eigen::VectorXd q = p.initialPosture(*standing);
  Eigen::Vector3d com = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  control::RtParams rtp;
  rtp.try_realtime = false;
  rtp.lock_memory = false;
  auto stage = p.makeControlStage(q, rtp);
  runtime::PatternHandover handover(p.tasks());
  handover.publish(standing);
  stage->setReferenceSource(&handover);
  if (stage->activate(nullptr, false) != control::HardwareStatus::Ok) throw std::runtime_error("walk --perceive: sim hardware activate failed");
  TruthJudge judge(p, scene);

  // --- the simulated clock ------------------------------------------------------------------
  std::int64_t cycle = 0;  // ms of walk time
  const std::int64_t t0_ns = 1'000'000'000;
  const auto camera_period = static_cast<std::int64_t>(std::llround(1000.0 / opt.camera_rate));
  std::int64_t next_frame = 0;
  std::uint64_t seen_version = 0;
  double perception_ms_sum = 0.0, render_ms_sum = 0.0;
  model::RgbdFrame frame;
  // Steps being walked: judge samples go to the step whose interval holds the time.
  std::size_t step_cursor = 0;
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
  auto shoot = [&] {
    const auto tr = Clock::now();
    camera.render(stage->controller().q(), now(), frame);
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
  auto tick = [&] {
    if (cycle >= next_frame) {
      shoot();
      next_frame += camera_period;
    }
    stage->stepOnce(t0_ns + cycle * 1'000'000);
    const double t = now();
    rep.max_task_error = std::max(rep.max_task_error, stage->diagnostics().task_error_position);
    // The step being walked (if any): perceived (controller) and true distances.
    while (step_cursor < rep.steps.size() && t > rep.steps[step_cursor].t_end) {
      PerceivedStep& s = rep.steps[step_cursor];
      s.support_ok = judge.supported(stage->controller().q(), s.target.foot, t, s.support_error);
      ++step_cursor;
    }
    const double dp = stage->diagnostics().min_obstacle_distance;
    rep.perceived_min_distance = std::min(rep.perceived_min_distance, dp);
    if (cycle % 10 == 0) {
      const double dt = judge.distance(stage->controller().q(), t);
      rep.truth_min_distance = std::min(rep.truth_min_distance, dt);
      if (step_cursor < rep.steps.size() && t >= rep.steps[step_cursor].t_begin)
        rep.steps[step_cursor].truth_min_distance = std::min(rep.steps[step_cursor].truth_min_distance, dt);
    }
    if (step_cursor < rep.steps.size() && t >= rep.steps[step_cursor].t_begin)
      rep.steps[step_cursor].perceived_min_distance = std::min(rep.steps[step_cursor].perceived_min_distance, dp);
    ++cycle;
  };
  auto advance = [&](double seconds) {
    const auto n = static_cast<std::int64_t>(std::llround(seconds * 1000.0));
    for (std::int64_t k = 0; k < n; ++k) tick();
  };

  // --- the course ---------------------------------------------------------------------------
  std::vector<planning::FootstepGoal> goals;
  goals.push_back(opt.walk.has_goal ? planning::FootstepGoal::pose(opt.walk.goal_x, opt.walk.goal_y, opt.walk.goal_yaw)
                                    : planning::FootstepGoal::pose(scene.goal.x, scene.goal.y, scene.goal.yaw));
  if (opt.out_and_back)
    goals.push_back(planning::FootstepGoal::pose(st.x, st.y, std::remainder(st.yaw + std::numbers::pi, 2.0 * std::numbers::pi)));
  std::size_t leg = 0;
  int failures = 0;
  advance(opt.look_time);
  while (leg < goals.size() && now() < opt.max_time) {
    if (feed.update(p, stance)) ++rep.world_updates;
    runtime::LegOptions lo;
    lo.evaluate = p.options().evaluate;
    lo.max_steps = opt.steps_per_plan;
    lo.goal_within_world = true;
    const runtime::LegPlan lp = p.planLeg(stance, goals[leg], com, stage->controller().q(), lo);
    ++rep.plans;
    if (!lp.ok || !lp.pattern) {
      ++rep.plan_failures;
      if (++failures > opt.max_plan_failures) {
        rep.message = "leg " + std::to_string(leg) + ": no plan after " + std::to_string(failures) + " tries: " + lp.message;
        break;
      }
      advance(opt.retry_look_time);  // stand and look, then try again
      continue;
    }
    failures = 0;
    // The steps as they will be walked: the pattern starts at the next cycle.
    const double t_start = now();
    const auto& timing = lp.pattern->timing();
    for (std::size_t k = 0; k < lp.request.steps.size() && k < timing.size(); ++k) {
      PerceivedStep s;
      s.index = static_cast<int>(rep.steps.size());
      s.leg = static_cast<int>(leg);
      s.plan = rep.plans - 1;
      s.target = lp.request.steps[k].target;
      s.foot = planning::toString(s.target.foot);
      s.t_begin = t_start + timing[k].t_begin;
      s.t_end = t_start + timing[k].t_end;
      s.observed = feed.observed(p.walkingConfig().foot, s.target);
      rep.steps.push_back(s);
    }
    if (!handover.publish(lp.pattern)) {
      rep.message = "internal: the control loop did not take the previous pattern";
      break;
    }
    // Walk it (the camera keeps looking), then plan on from where it ends.
    const double until = now() + lp.pattern->duration() + 1.0;
    do {
      tick();
    } while ((!handover.taken() || !handover.idle()) && now() < until);
    stance = lp.final_stance;
    com = lp.final_com;
    if (!lp.partial) {
      ++leg;
      rep.legs_done = static_cast<int>(leg);
    }
  }
  advance(0.3);  // settle; the last touch-downs are judged
  runner.stop();
  stage->deactivate();

  // --- verdict ------------------------------------------------------------------------------
  rep.walk_time = now();
  rep.wall_time = std::chrono::duration<double>(Clock::now() - wall0).count();
  if (rep.snapshots) rep.perception_ms_mean = perception_ms_sum / static_cast<double>(rep.snapshots);
  if (rep.frames) rep.render_ms_mean = render_ms_sum / static_cast<double>(rep.frames);
  if (const auto s = channel.latest()) {
    rep.final_obstacles = s->obstacles.size();
    rep.final_surfaces = s->surfaces.size();
  }
  rep.safety = stage->safety().counters();
  for (const auto& s : rep.steps) {
    if (!s.observed) ++rep.unobserved_steps;
    if (!s.support_ok) ++rep.unsupported_steps;
  }
  {
    const planning::FootstepGoal& g = goals[std::min(leg, goals.size() - 1)];
    const Eigen::Vector3d mid = 0.5 * (stance.left.position + stance.right.position);
    rep.goal_error = std::hypot(mid.x() - g.x, mid.y() - g.y);
  }
  rep.goal_reached = leg == goals.size();
  rep.truth_collision = rep.truth_min_distance <= 0.0;
  const bool limits = rep.safety.position_clamps > 0 || rep.safety.velocity_clamps > 0;
  rep.ok = rep.goal_reached && !rep.truth_collision && rep.unsupported_steps == 0 && !limits;
  if (rep.message.empty()) {
    if (!rep.goal_reached) rep.message = "goal not reached within " + std::to_string(opt.max_time) + " s of walk time";
    else if (rep.truth_collision) rep.message = "collision with the true scene";
    else if (rep.unsupported_steps) rep.message = std::to_string(rep.unsupported_steps) + " step(s) not on a true surface";
    else if (limits) rep.message = "joint position or velocity limit clamped by the safety filter";
    else rep.message = "goal reached";
  }
  return rep;
}

}  // namespace overstep::daemon
#endif  // OVERSTEP_HAVE_PERCEPTION
