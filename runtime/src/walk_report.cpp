#include "overstep/runtime/walk_report.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <thread>

#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/runtime/pattern_handover.hpp"

namespace overstep::runtime {

using planning::StepMetrics;
using planning::WalkingPattern;

WalkRecorder::WalkRecorder(const model::Model& model, double series_interval, double settle)
    : model_(&model), interval_(series_interval), settle_(settle) {}

void WalkRecorder::footstepsPlanned(const planning::FootstepPlan& plan) {
  plan_ = plan;
  step_reports_.assign(plan.steps.size(), {});
  for (std::size_t k = 0; k < plan.steps.size(); ++k) step_reports_[k].initial = plan.steps[k];
}

void WalkRecorder::stepEvaluated(std::size_t k, const planning::StepParameters& planned,
                                 const planning::StepEvaluation& e) {
  if (k >= step_reports_.size()) step_reports_.resize(k + 1);  // (planner thread; replanned steps)
  step_reports_[k].initial = planned;
  step_reports_[k].verdicts = e.verdicts;
  step_reports_[k].evaluation_feasible = e.feasible;
}

namespace {
/// Segment bounds of a pattern: the first step's begin, each next step's begin, the last touch-down.
std::vector<double> segmentBounds(const WalkingPattern& p) {
  const auto& tm = p.timing();
  std::vector<double> b;
  b.push_back(tm.empty() ? 0.0 : tm.front().t_begin);
  for (std::size_t k = 0; k + 1 < tm.size(); ++k) b.push_back(tm[k + 1].t_begin);
  b.push_back(tm.empty() ? 0.0 : tm.back().t_end);
  return b;
}
}  // namespace

void WalkRecorder::allocate(double duration, std::size_t segments, int terms) {
  metrics_.resize(segments);
  for (auto& s : metrics_) s.reset(terms);
  tracking_.assign(metrics_.size(), 0.0);
  seg_ = 0;
  const int cycles = static_cast<int>(std::ceil(duration / 1e-3)) + 10;
  Q_.setZero(model_->nq(), cycles);
  V_.setZero(model_->nq(), cycles);
  times_.assign(static_cast<std::size_t>(cycles), 0.0);
  n_ = 0;
  next_sample_ = 0.0;
  const auto samples = static_cast<std::size_t>(duration / interval_) + 10;
  for (auto* v : {&t_, &L_, &self_, &obs_, &err_}) {
    v->clear();
    v->reserve(samples);
  }
  terms_.assign(static_cast<std::size_t>(terms), {});
  for (auto& v : terms_) v.reserve(samples);
}

void WalkRecorder::prepare(const PatternHandover& handover, double duration, int steps, int terms) {
  handover_ = &handover;
  begun0_ = handover.stepsBegun();
  done0_ = handover.stepsCompleted();
  bounds_.clear();  // set from the as-executed pattern by finish()
  allocate(duration, static_cast<std::size_t>(std::max(steps, 0)) + 2, terms);
}

void WalkRecorder::prepare(const WalkingPattern& p, int terms) {
  handover_ = nullptr;
  bounds_ = segmentBounds(p);
  allocate(p.duration() + settle_ + 0.1, bounds_.size() + 1, terms);
}

void WalkRecorder::onCycle(double t, bool has_ref, const control::ControlDiagnostics& d, const Eigen::VectorXd& q,
                           const Eigen::VectorXd& qd, const control::JointState& meas,
                           const control::JointCommand& sent) noexcept {
  if (!has_ref || metrics_.empty()) return;
  last_t_.store(t, std::memory_order_relaxed);
  if (handover_ != nullptr) {
    // Initial shift until the first step begins, then step k until its touch-down, then settling.
    const std::uint64_t begun = handover_->stepsBegun() - begun0_, done = handover_->stepsCompleted() - done0_;
    seg_ = std::min<std::size_t>(begun == 0 ? 0 : 1 + done, metrics_.size() - 1);
  } else {
    while (seg_ < bounds_.size() && t >= bounds_[seg_]) ++seg_;
  }
  metrics_[seg_].add(d, 1e-3);
  if (meas.q.size() == sent.q_d.size())
    tracking_[seg_] = std::max(tracking_[seg_], (meas.q - sent.q_d).cwiseAbs().maxCoeff());
  if (n_ < Q_.cols()) {
    Q_.col(n_) = q;
    V_.col(n_) = qd;
    times_[static_cast<std::size_t>(n_)] = t;
    ++n_;
  }
  if (t + 1e-9 >= next_sample_ && t_.size() < t_.capacity()) {
    next_sample_ = t + interval_;
    t_.push_back(t);
    L_.push_back(d.L_y);
    self_.push_back(std::isfinite(d.min_self_distance) ? d.min_self_distance : NAN);
    obs_.push_back(std::isfinite(d.min_obstacle_distance) ? d.min_obstacle_distance : NAN);
    err_.push_back(d.task_error_position);
    for (std::size_t i = 0; i < terms_.size() && static_cast<Eigen::Index>(i) < d.terms.size(); ++i)
      terms_[i].push_back(d.terms[static_cast<Eigen::Index>(i)]);
  }
}

WalkReport WalkRecorder::base(const LegPlan& leg) const {
  WalkReport rep;
  rep.plan_status = toString(plan_.status);
  rep.planner = plan_.stats;
  rep.planning_time = plan_.stats.time;
  rep.evaluation_time = leg.evaluation_time;
  rep.zmp_feedback_time = leg.balance_time;
  if (leg.balanced) rep.pattern_min_zmp_margin = leg.balance.report.min_margin;
  rep.reinitialised_steps = leg.reinitialised_steps;
  rep.infeasible_steps = leg.infeasible_steps;
  return rep;
}

WalkReport WalkRecorder::notExecuted(const LegPlan& leg) const {
  WalkReport rep = base(leg);
  rep.message = plan_.steps.empty() ? "no steps planned: " + plan_.message : leg.message;
  return rep;
}

// Multi-body ZMP of the executed model motion (RNEA on q, q̇, q̈ by central differences), per segment,
// at every control cycle: a velocity step of one cycle is an acceleration impulse whose ZMP
// excursion lasts two samples, so a sparser judge would catch or miss it by its phase.
void WalkRecorder::executedZmp(const WalkingPattern& pattern, std::vector<double>& margin) const {
  const model::Model& m = *model_;
  model::Data data(m);
  margin.assign(metrics_.size(), INFINITY);
  for (Eigen::Index i = 1; i + 1 < n_; ++i) {
    const double t = times_[static_cast<std::size_t>(i)];
    // (the samples' own times: after an overrun's catch-up a step may be longer than 1 ms)
    const double span = times_[static_cast<std::size_t>(i + 1)] - times_[static_cast<std::size_t>(i - 1)];
    if (!(span > 0.0)) continue;
    const Eigen::VectorXd a = (V_.col(i + 1) - V_.col(i - 1)) / span;
    const model::Wrench w = model::contactWrench(m, data, Q_.col(i), V_.col(i), a);
    planning::PatternSample s;
    pattern.evaluate(t, s);
    model::Vec3 zmp;
    if (!model::zmpFromWrench(w, s.ground_z, zmp)) continue;
    const double mg = planning::polygonMargin(pattern.supportPolygon(s), zmp.head<2>());
    std::size_t seg = 0;
    while (seg < bounds_.size() && t >= bounds_[seg]) ++seg;
    if (seg < margin.size()) margin[seg] = std::min(margin[seg], mg);
  }
}

// The largest one-cycle velocity step of an actuated joint, per segment: the change of q̇ from one
// cycle to the next beyond the change of the cycle before, |q̇ᵢ − 2q̇ᵢ₋₁ + q̇ᵢ₋₂|. A smooth motion,
// however fast it accelerates, changes its q̇ by about as much in consecutive cycles (a heel lift's
// toe joint: 0.14 rad/s per cycle, 0.01 rad/s more or less from one cycle to the next); a term that
// switches on or off in one cycle steps it once — an acceleration impulse the multi-body ZMP
// follows. (After an overrun's catch-up a "cycle" spans the deadlines it skipped.)
void WalkRecorder::velocitySteps(std::vector<VelocityStep>& steps) const {
  const int nb = model_->nBaseJoints(), na = model_->nq() - nb;
  steps.assign(metrics_.size(), {});
  for (Eigen::Index i = 2; i < n_; ++i) {
    const double t = times_[static_cast<std::size_t>(i)];
    Eigen::Index j = 0;
    const double d =
        (V_.col(i).tail(na) - 2.0 * V_.col(i - 1).tail(na) + V_.col(i - 2).tail(na)).cwiseAbs().maxCoeff(&j);
    std::size_t seg = 0;
    while (seg < bounds_.size() && t >= bounds_[seg]) ++seg;
    if (seg < steps.size() && d > steps[seg].size) steps[seg] = {d, t, static_cast<int>(j) + nb};
  }
}

void WalkRecorder::postures(double interval, std::vector<double>& t, std::vector<Eigen::VectorXd>& q) const {
  if (interval <= 0.0) return;
  for (Eigen::Index i = 0, next = 0; i < n_; ++i) {
    const double ti = times_[static_cast<std::size_t>(i)];
    if (ti + 1e-9 < static_cast<double>(next) * interval) continue;
    ++next;
    t.push_back(ti);
    q.emplace_back(Q_.col(i));
  }
}

WalkReport WalkRecorder::finish(const LegPlan& leg, const control::ControlStage& stage, double execution_wall_time,
                                bool realtime) {
  WalkReport rep = base(leg);
  const WalkingPattern& pattern = *leg.pattern;
  const model::Model& m = *model_;
  rep.realtime = realtime;
  rep.duration = pattern.duration();
  rep.execution_wall_time = execution_wall_time;
  rep.term_names = stage.termNames();
  for (int j = 0; j < m.nq(); ++j) rep.joint_names.push_back(m.jointName(j));
  rep.safety = stage.safety().counters();
  const control::LoopStats& ls = stage.loopStats();
  rep.missed_cycles = ls.missed_cycles.load();
  rep.cycle_p50_us = static_cast<double>(ls.cycle_time_ns.quantile(0.5)) * 1e-3;
  rep.cycle_p99_us = static_cast<double>(ls.cycle_time_ns.quantile(0.99)) * 1e-3;
  rep.jitter_p99_us = static_cast<double>(ls.period_jitter_ns.quantile(0.99)) * 1e-3;

  // Followed the hand-over: the steps run are those of the as-executed pattern, its timing the
  // segments' (the segment index of each cycle came from the hand-over's step counters).
  if (handover_ != nullptr) bounds_ = segmentBounds(pattern);
  std::vector<double> zmp_margin;
  executedZmp(pattern, zmp_margin);
  std::vector<VelocityStep> velocity_steps;
  velocitySteps(velocity_steps);

  // Per-segment reports.
  const auto& tm = pattern.timing();
  const auto& steps = leg.request.steps;
  const std::size_t segments = std::min(metrics_.size(), tm.size() + 2);
  zmp_margin.resize(std::max(zmp_margin.size(), segments), INFINITY);
  velocity_steps.resize(std::max(velocity_steps.size(), segments));
  for (std::size_t seg = 0; seg < segments; ++seg) {
    WalkStepReport r;
    if (seg == 0) {
      r.index = -1;
      r.kind = "initial_shift";
      r.t_begin = 0.0;
      r.t_end = bounds_.front();
    } else if (seg - 1 < tm.size()) {
      if (seg - 1 < step_reports_.size()) r = step_reports_[seg - 1];
      r.index = static_cast<int>(seg - 1);
      r.foot = toString(steps[seg - 1].target.foot);
      r.kind = toString(steps[seg - 1].kind);
      r.final_params = steps[seg - 1];
      r.t_begin = tm[seg - 1].t_begin;
      r.t_end = tm[seg - 1].t_end;
    } else {
      r.index = static_cast<int>(tm.size());
      r.kind = "settle";
      r.t_begin = bounds_.back();
      r.t_end = rep.duration + settle_;
    }
    r.exec = metrics_[seg];
    r.min_zmp_margin = zmp_margin[seg];
    r.max_velocity_step = velocity_steps[seg].size;
    r.velocity_step_joint = velocity_steps[seg].joint;
    r.velocity_step_t = velocity_steps[seg].t;
    if (r.max_velocity_step > rep.max_velocity_step) {
      rep.max_velocity_step = r.max_velocity_step;
      rep.velocity_step_joint = r.velocity_step_joint;
      rep.velocity_step_t = r.velocity_step_t;
    }
    r.max_joint_tracking_error = tracking_[seg];
    rep.min_self_distance = std::min(rep.min_self_distance, r.exec.min_self_distance);
    rep.min_obstacle_distance = std::min(rep.min_obstacle_distance, r.exec.min_obstacle_distance);
    rep.min_joint_margin = std::min(rep.min_joint_margin, r.exec.min_joint_margin);
    rep.max_velocity_ratio = std::max(rep.max_velocity_ratio, r.exec.max_velocity_ratio);
    if (seg > 0) rep.max_task_error = std::max(rep.max_task_error, r.exec.max_task_error);
    else rep.max_task_error = std::max(rep.max_task_error, r.exec.samples > 1 ? r.exec.max_task_error : 0.0);
    // Every segment counts: the initial shift, the steps and the settling (or safe stop).
    rep.min_zmp_margin = std::min(rep.min_zmp_margin, r.min_zmp_margin);
    rep.steps.push_back(std::move(r));
  }
  // Final feet against the last planned footholds.
  planning::Stance fin = leg.request.start;
  for (const auto& s : steps) fin.of(s.target.foot) = s.target;
  model::Data data(m);
  model::forwardKinematics(m, data, stage.controller().q());
  const model::TaskSpace& tasks = stage.controller().tasks();
  const planning::PatternTaskMap map = planning::PatternTaskMap::resolve(tasks);
  const Eigen::Vector3d pl = model::framePose(m, data, tasks.frameOf(map.left_foot)).p;
  const Eigen::Vector3d pr = model::framePose(m, data, tasks.frameOf(map.right_foot)).p;
  rep.goal_error = std::max((pl - fin.left.position).norm(), (pr - fin.right.position).norm());
  rep.collision = rep.min_self_distance <= 0.0 || rep.min_obstacle_distance <= 0.0;
  rep.limit_exceeded = rep.min_joint_margin < 0.0 || rep.max_velocity_ratio > 1.0 ||
                       rep.safety.position_clamps > 0 || rep.safety.velocity_clamps > 0;
  rep.tracking_ok = rep.max_task_error <= 1e-3;
  rep.zmp_inside = !(rep.min_zmp_margin < 0.0);
  rep.t = std::move(t_);
  rep.L_y = std::move(L_);
  rep.min_self = std::move(self_);
  rep.min_obstacle = std::move(obs_);
  rep.task_error = std::move(err_);
  rep.terms = std::move(terms_);
  const bool planned = plan_.ok();
  rep.ok = planned && !rep.collision && !rep.limit_exceeded && rep.tracking_ok && rep.zmp_inside &&
           rep.goal_error < 0.01;
  if (!planned) rep.message = "plan " + rep.plan_status + ": " + plan_.message;
  else if (rep.collision) rep.message = "collision (an SSV distance <= 0)";
  else if (rep.limit_exceeded) rep.message = "joint position or velocity limit exceeded";
  else if (!rep.tracking_ok) rep.message = "task tracking error above 1 mm";
  else if (!rep.zmp_inside)
    rep.message = "the executed multi-body ZMP left the support polygon (by " +
                  std::to_string(static_cast<int>(std::lround(-rep.min_zmp_margin * 1000.0))) + " mm)";
  else if (rep.goal_error >= 0.01) rep.message = "final feet off the planned footholds";
  else rep.message = "goal reached";
  return rep;
}

WalkReport runWalk(const WalkOptions& options, const WalkHooks& hooks) {
  if (options.hardware == "udp" && !options.realtime)
    throw std::invalid_argument("walk: the " + options.hardware + " hardware runs on the wall clock: use --realtime");
  if (options.realtime && (hooks.before_walk || hooks.after_cycle))
    throw std::invalid_argument("walk: this walk runs in simulated time only (no --realtime)");
  const sim::Scene scene = sim::loadScene(options.scene);
  WalkPipeline p(options, hooks.world ? *hooks.world : sceneWorld(scene));
  p.setPhysicsScene(&scene);  // the `mujoco` backend simulates the scene's objects
  const planning::Stance start =
      p.standingAt(scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
  const planning::FootstepGoal goal = options.has_goal
                                          ? planning::FootstepGoal::pose(options.goal_x, options.goal_y, options.goal_yaw)
                                          : planning::FootstepGoal::pose(scene.goal.x, scene.goal.y, scene.goal.yaw);
  const double settle = 0.3;
  const bool realtime = p.options().realtime;
  const planning::WalkingConfig& wc = p.walkingConfig();
  WalkRecorder rec(p.model(), p.options().series_interval, settle);
  PatternHandover handover(p.tasks());
  StepRuntimeOptions so;
  so.first_plan_budget = options.planner_time_budget;
  so.replan_budget = options.replan_time_budget;
  so.step_budget = options.step_budget;
  so.evaluate = p.options().evaluate;
  so.goal_within_world = hooks.goal_within_world;
  StepRuntime runtime(p, handover, so);
  runtime.observer = &rec;
  runtime.before_replan = hooks.before_replan;
  if (hooks.on_step) runtime.on_step = [&](const StepRecord& r) { hooks.on_step(p, r); };
  std::unique_ptr<control::ControlStage> stage;
  std::int64_t cycle = 0;
  auto step = [&] {
    stage->stepOnce(1'000'000'000 + cycle * 1'000'000);
    ++cycle;
    if (hooks.after_cycle) hooks.after_cycle(*stage, handover);
  };
  // The control stage starts at the first pattern's posture; the recorder's buffers hold the
  // first plan's walk with room for replanned and slower steps.
  runtime.prepare_loop = [&](const std::shared_ptr<const WalkingPattern>&, const Eigen::VectorXd& q0) {
    control::RtParams rt;
    rt.try_realtime = realtime;
    rt.lock_memory = realtime;
    stage = p.makeControlStage(q0, rt);
    double walk = 0.0;
    for (const auto& s : rec.plan().steps) walk += s.t_step;
    const int steps = 2 * static_cast<int>(rec.plan().steps.size()) + 10;
    const double duration =
        wc.timing.initial_shift + wc.timing.final_settle + settle + 1.5 * walk + steps * wc.timing.t_step_min + 5.0;
    rec.prepare(handover, duration, steps, static_cast<int>(stage->termNames().size()));
    stage->setObserver(&rec);
    stage->setReferenceSource(&handover);
    if (!realtime && stage->activate(nullptr, false) != control::HardwareStatus::Ok)
      throw std::runtime_error(std::string("walk: ") + stage->hardware().backendName() +
                               " hardware: activation failed: " + stage->hardware().lastError());
  };
  // A latched e-stop freezes the loop's reference clock (a fallen robot on the physics backend: a
  // joint beyond its range): the walk ends there instead of waiting for the next boundary.
  runtime.halted = [&] { return stage && stage->safety().estopLatched(); };
  if (realtime) {
    runtime.start_loop = [&] {
      if (stage->activate(nullptr, true) != control::HardwareStatus::Ok)
        throw std::runtime_error(std::string("walk: ") + stage->hardware().backendName() +
                                 " hardware: activation failed: " + stage->hardware().lastError());
    };
  } else {
    runtime.advance = step;
  }
  if (hooks.before_walk) hooks.before_walk(p, start);
  const auto tx0 = std::chrono::steady_clock::now();
  const StepRunResult res =
      runtime.walk(start, goal, Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()), {}, hooks.cancel);

  // The walk as it ran: the start and the steps handed over (the timing and footholds of the
  // spliced patterns; their CoM differs, the support polygons do not).
  LegPlan leg;
  leg.plan = res.first_plan;
  leg.plan_status = toString(res.first_plan.status);
  leg.request.start = res.start;
  leg.request.steps = res.steps;
  leg.evaluation_time = res.evaluation_time;
  leg.balance_time = res.balance_time;
  leg.balanced = std::isfinite(res.pattern_min_zmp_margin);
  leg.balance.report.min_margin = res.pattern_min_zmp_margin;
  leg.reinitialised_steps = res.reinitialised_steps;
  leg.infeasible_steps = 0;  // infeasible steps are never run (res.infeasible_steps were replanned or stopped)
  leg.message = res.message;
  WalkReport rep;
  if (!stage) {
    rep = rec.notExecuted(leg);
    if (!res.reached()) rep.message = res.message;
  } else {
    // Settle: the robot stands for `settle` s after its last pattern ended.
    if (realtime) {
      // An e-stop (the robot's, or the state watchdog's) freezes the reference clock: stop there.
      const double end = rec.lastTime() + settle;
      while (rec.lastTime() < end && !stage->stats().estop_latched)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      stage->deactivate();
    } else {
      for (int i = 0; i < static_cast<int>(std::ceil(settle / 1e-3)); ++i) step();
      stage->deactivate();
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - tx0).count();
    leg.pattern = std::make_shared<const WalkingPattern>(p.generatePattern(leg.request));
    rep = rec.finish(leg, *stage, wall, realtime);
    rep.pattern = leg.pattern;
    rec.postures(p.options().posture_interval, rep.posture_t, rep.posture_q);
    if (!res.reached()) {
      rep.ok = false;
      rep.message = "stopped: " + res.message;
    }
    // The physics judge: a walk in physics succeeds only if the robot stood, its feet held and
    // landed where planned, and the measured CoP and contact forces stayed in bounds.
    if (const auto* robot = dynamic_cast<const sim::MujocoRobot*>(&stage->hardware())) {
      std::vector<sim::PlannedFoothold> footholds{{control::kLeftFoot, res.start.left.position.head<2>()},
                                                  {control::kRightFoot, res.start.right.position.head<2>()}};
      for (const planning::StepParameters& s : res.steps)
        footholds.push_back({s.target.foot == planning::Foot::Left ? control::kLeftFoot : control::kRightFoot,
                             s.target.position.head<2>()});
      rep.physics = true;
      rep.stabilized = stage->stabilizer() != nullptr && stage->stabilizer()->config().enabled;
      rep.physics_verdict = sim::judgePhysics(*robot, options.physics_limits, footholds);
      if (options.physics_trace) rep.physics_samples = robot->samples();
      if (!rep.physics_verdict.ok) {
        rep.ok = false;
        rep.message = "physics: " + rep.physics_verdict.message;
      }
    }
    if (const control::ControlStageStats st = stage->stats(); st.estop_latched) {
      rep.ok = false;
      const std::string why = st.robot_estop    ? "e-stop: the robot reported its e-stop"
                              : st.state_estops ? "e-stop: the robot's state stream stopped (state watchdog)"
                                                : "e-stop latched";
      // The physics verdict says why (a fall) where there is one.
      rep.message = rep.physics && !rep.physics_verdict.ok ? rep.message + " (" + why + ")" : why;
    }
  }
  rep.planning_time = res.planning_time;
  rep.stopped = !res.reached();
  rep.stop_reason = res.reached() ? "" : res.message;
  rep.overruns = res.overruns;
  rep.stop_steps = res.stop_steps;
  rep.exclusions = res.exclusions;
  rep.infeasible_steps = res.infeasible_steps;
  rep.planned_steps = res.records;
  std::vector<double> times;
  for (const auto& r : res.records) {
    if (!std::isfinite(r.budget)) continue;
    times.push_back(r.planning_time);
    rep.step_budget_min = std::min(rep.step_budget_min, r.budget);
  }
  if (!times.empty()) {
    std::sort(times.begin(), times.end());
    rep.step_planning_p50 = times[times.size() / 2];
    rep.step_planning_max = times.back();
  }
  for (auto& s : rep.steps) {
    if (s.index < 0 || s.index >= static_cast<int>(res.records.size()) || s.kind == "settle") continue;
    const StepRecord& r = res.records[static_cast<std::size_t>(s.index)];
    s.planning_time = r.planning_time;
    s.budget = r.budget;
    s.exclusions = r.exclusions;
  }
  return rep;
}

}  // namespace overstep::runtime
