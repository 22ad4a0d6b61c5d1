#include "overstep/planning/walk_session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <filesystem>
#include <thread>

#include <yaml-cpp/yaml.h>

#include "overstep/control/robot_costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/planning/zmp.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::planning {

namespace {

/// Records the executed motion per segment (initial shift, steps, settling) on the control
/// thread: everything preallocated.
class Recorder final : public control::CycleObserver {
 public:
  Recorder(const model::Model& m, const WalkingPattern& p, int terms, double interval, double duration)
      : pattern_(p), interval_(interval) {
    const auto& tm = p.timing();
    bounds_.push_back(tm.empty() ? 0.0 : tm.front().t_begin);
    for (std::size_t k = 0; k + 1 < tm.size(); ++k) bounds_.push_back(tm[k + 1].t_begin);
    bounds_.push_back(tm.empty() ? 0.0 : tm.back().t_end);
    metrics_.resize(bounds_.size() + 1);
    for (auto& s : metrics_) s.reset(terms);
    tracking_.assign(metrics_.size(), 0.0);
    const int cycles = static_cast<int>(std::ceil(duration / 1e-3)) + 10;
    Q_.setZero(m.nq(), cycles);
    V_.setZero(m.nq(), cycles);
    times_.assign(static_cast<std::size_t>(cycles), 0.0);
    const auto samples = static_cast<std::size_t>(duration / interval) + 10;
    t_.reserve(samples);
    L_.reserve(samples);
    self_.reserve(samples);
    obs_.reserve(samples);
    err_.reserve(samples);
    terms_.assign(static_cast<std::size_t>(terms), {});
    for (auto& v : terms_) v.reserve(samples);
  }

  void onCycle(double t, bool has_ref, const control::ControlDiagnostics& d, const Eigen::VectorXd& q,
               const Eigen::VectorXd& qd, const control::JointState& meas, const control::JointCommand& sent) noexcept override {
    if (!has_ref) return;
    last_t_.store(t, std::memory_order_relaxed);
    while (seg_ < bounds_.size() && t >= bounds_[seg_]) ++seg_;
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
  double lastTime() const { return last_t_.load(std::memory_order_relaxed); }

  const WalkingPattern& pattern_;
  double interval_;
  std::vector<double> bounds_;
  std::vector<StepMetrics> metrics_;
  std::vector<double> tracking_;
  std::size_t seg_ = 0;
  Eigen::MatrixXd Q_, V_;
  std::vector<double> times_;
  Eigen::Index n_ = 0;
  double next_sample_ = 0.0;
  std::atomic<double> last_t_{-1.0};
  std::vector<double> t_, L_, self_, obs_, err_;
  std::vector<std::vector<double>> terms_;
};

}  // namespace

void loadControlFile(const std::string& path, WalkOptions& o) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot read the control file");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                             ": " + e.msg);
  }
  if (!root || root.IsNull()) return;
  if (!root.IsMap()) throw std::runtime_error(path + ": expected a mapping with feedback, costs, evaluation");
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key == "feedback") o.feedback = control::parseFeedbackConfig(kv.second, path);
    else if (key == "costs") o.costs = control::parseCostConfig(kv.second, path);
    else if (key == "evaluation") o.evaluation = parseEvaluationConfig(kv.second, path);
    else {
      const auto m = kv.first.Mark();
      throw std::runtime_error(path + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1) +
                               ": unknown section '" + key + "' (expected feedback, costs or evaluation)");
    }
  }
}

std::string defaultControlFile(const std::string& robot) {
  const std::filesystem::path dir = std::filesystem::path(model::findRobotYaml(robot)).parent_path();
  const std::filesystem::path f = dir / "control.yaml";
  return std::filesystem::exists(f) ? f.string() : std::string();
}

WalkReport runWalk(const WalkOptions& options) {
  WalkOptions o = options;
  if (!o.control_file.empty()) loadControlFile(o.control_file, o);
  WalkReport rep;
  rep.realtime = o.realtime;
  const sim::Scene scene = sim::loadScene(o.scene);
  const model::Model m = model::loadRobot(o.robot);
  const model::TaskSpace tasks(m);
  const model::CollisionModel cm = model::CollisionModel::load(m);
  WalkingConfig wcfg = loadWalkingConfig(m.robotDirectory() + "/walking.yaml");
  if (o.planner_time_budget > 0.0) wcfg.planner.time_budget = o.planner_time_budget;

  // Worlds: the planner sees everything; the controller's obstacle costs see the objects that are
  // not stepped on (a steppable object's SSV cover is in contact with the foot standing on it).
  const std::vector<model::Obstacle> obstacles = scene.obstacles();
  const std::vector<model::StepSurface> surfaces = scene.stepSurfaces();
  model::CollisionWorld control_world;
  for (std::size_t i = 0; i < obstacles.size() && i < scene.objects.size(); ++i)
    if (!scene.objects[i].steppable) control_world.setObstacle(obstacles[i]);

  // 1. Plan.
  FootstepPlanner planner(wcfg, defaultFootSsvs(wcfg.foot));
  planner.setWorld(surfaces, obstacles);
  FootstepRequest req;
  req.start = standingStance(wcfg, scene.start.x, scene.start.y, scene.start.yaw, scene.heightAt(scene.start.x, scene.start.y));
  req.goal = o.has_goal ? FootstepGoal::pose(o.goal_x, o.goal_y, o.goal_yaw)
                        : FootstepGoal::pose(scene.goal.x, scene.goal.y, scene.goal.yaw);
  const FootstepPlan plan = planner.plan(req);
  rep.plan_status = toString(plan.status);
  rep.planner = plan.stats;
  rep.planning_time = plan.stats.time;
  if (plan.steps.empty()) {
    rep.message = "no steps planned: " + plan.message;
    return rep;
  }
  WalkingPatternGenerator gen(wcfg);
  PatternRequest preq;
  preq.start = plan.start;
  preq.steps = plan.steps;
  WalkingPattern pattern = gen.generate(preq);

  // 2. Kinematic evaluation of every step, with re-initialisation.
  control::CostSet costs = control::makeRobotCosts(m, &cm, &control_world, o.costs, 128);
  KinematicEvaluator ev(m, tasks, costs, o.feedback, gen, o.evaluation);
  Eigen::VectorXd guess = m.qComfort();
  if (m.nBaseJoints() == 6) {
    guess[0] += scene.start.x;
    guess[1] += scene.start.y;
    guess[2] += req.start.left.position.z();
    guess[3] += scene.start.yaw;
  }
  std::vector<WalkStepReport> step_reports(preq.steps.size());
  const auto te0 = std::chrono::steady_clock::now();
  if (o.evaluate) {
    Eigen::VectorXd q = ev.initialPosture(pattern, 0.0, guess);
    ev.integrate(pattern, 0.0, pattern.timing().front().t_begin, q);
    for (std::size_t k = 0; k < preq.steps.size(); ++k) {
      step_reports[k].initial = preq.steps[k];
      StepEvaluation e = ev.evaluateStep(preq, pattern, static_cast<int>(k), q);
      step_reports[k].verdicts = std::move(e.verdicts);
      step_reports[k].evaluation_feasible = e.feasible;
      if (step_reports[k].verdicts.size() > 1) ++rep.reinitialised_steps;
      if (!e.feasible) ++rep.infeasible_steps;
      q = e.q_end;
    }
  } else {
    for (std::size_t k = 0; k < preq.steps.size(); ++k) step_reports[k].initial = preq.steps[k];
  }
  rep.evaluation_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - te0).count();
  // The evaluated parameters' pattern with the multi-body ZMP fed back into the simplified model.
  {
    const auto tz = std::chrono::steady_clock::now();
    ZmpFeedbackResult zf = generateWithZmpFeedback(gen, preq, m, tasks, {}, ev.initialPosture(pattern, 0.0, guess));
    pattern = std::move(zf.pattern);
    rep.zmp_feedback_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - tz).count();
    rep.pattern_min_zmp_margin = zf.report.min_margin;
  }

  // 3. Execute at 1 kHz on the sim robot.
  auto shared = std::make_shared<const WalkingPattern>(pattern);
  rep.duration = shared->duration();
  const Eigen::VectorXd q0 = ev.initialPosture(*shared, 0.0, guess);
  const auto joints = control::actuatedJointSpecs(m);
  const int na = m.nq() - m.nBaseJoints();
  control::ControlStageConfig scfg;
  scfg.feedback = o.feedback;
  scfg.safety = o.safety;
  scfg.rt.try_realtime = o.realtime;
  scfg.rt.lock_memory = o.realtime;
  control::ControlStage stage(m, tasks, costs, std::make_unique<control::SimRobot>(joints, o.servo, q0.tail(na)), scfg);
  rep.term_names = stage.termNames();
  for (int j = 0; j < m.nq(); ++j) rep.joint_names.push_back(m.jointName(j));
  const double settle = 0.3;
  Recorder rec(m, *shared, static_cast<int>(rep.term_names.size()), o.series_interval, rep.duration + settle + 0.1);
  PatternReferenceSource source(shared, tasks);
  if (stage.configure() != control::HardwareStatus::Ok) throw std::runtime_error("walk: sim hardware configure failed");
  stage.setInitialState(q0);
  stage.setObserver(&rec);
  stage.setReferenceSource(&source);
  const auto tx0 = std::chrono::steady_clock::now();
  if (stage.activate(nullptr, o.realtime) != control::HardwareStatus::Ok)
    throw std::runtime_error("walk: sim hardware activate failed");
  if (o.realtime) {
    while (rec.lastTime() < rep.duration + settle) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  } else {
    const auto cycles = static_cast<std::int64_t>(std::ceil((rep.duration + settle) / 1e-3));
    for (std::int64_t k = 0; k <= cycles; ++k) stage.stepOnce(1'000'000'000 + k * 1'000'000);
  }
  stage.deactivate();
  rep.execution_wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - tx0).count();
  rep.safety = stage.safety().counters();
  const control::LoopStats& ls = stage.loopStats();
  rep.missed_cycles = ls.missed_cycles.load();
  rep.cycle_p50_us = static_cast<double>(ls.cycle_time_ns.quantile(0.5)) * 1e-3;
  rep.cycle_p99_us = static_cast<double>(ls.cycle_time_ns.quantile(0.99)) * 1e-3;
  rep.jitter_p99_us = static_cast<double>(ls.period_jitter_ns.quantile(0.99)) * 1e-3;

  // 4. Multi-body ZMP of the executed model motion (RNEA on q, q̇, q̈ by central differences).
  model::Data data(m);
  std::vector<double> zmp_margin(rec.metrics_.size(), INFINITY);
  for (Eigen::Index i = 1; i + 1 < rec.n_; i += 5) {
    const double t = rec.times_[static_cast<std::size_t>(i)];
    // (the samples' own times: after an overrun's catch-up a step may be longer than 1 ms)
    const double span = rec.times_[static_cast<std::size_t>(i + 1)] - rec.times_[static_cast<std::size_t>(i - 1)];
    if (!(span > 0.0)) continue;
    const Eigen::VectorXd a = (rec.V_.col(i + 1) - rec.V_.col(i - 1)) / span;
    const model::Wrench w = model::contactWrench(m, data, rec.Q_.col(i), rec.V_.col(i), a);
    PatternSample s;
    shared->evaluate(t, s);
    model::Vec3 zmp;
    if (!model::zmpFromWrench(w, s.ground_z, zmp)) continue;
    const double mg = polygonMargin(shared->supportPolygon(s), zmp.head<2>());
    std::size_t seg = 0;
    while (seg < rec.bounds_.size() && t >= rec.bounds_[seg]) ++seg;
    zmp_margin[seg] = std::min(zmp_margin[seg], mg);
  }

  // 5. Per-segment reports and the overall verdict.
  const auto& tm = shared->timing();
  for (std::size_t seg = 0; seg < rec.metrics_.size(); ++seg) {
    WalkStepReport r;
    if (seg == 0) {
      r.index = -1;
      r.kind = "initial_shift";
      r.t_begin = 0.0;
      r.t_end = rec.bounds_.front();
    } else if (seg - 1 < tm.size()) {
      r = std::move(step_reports[seg - 1]);
      r.index = static_cast<int>(seg - 1);
      r.foot = toString(preq.steps[seg - 1].target.foot);
      r.kind = toString(preq.steps[seg - 1].kind);
      r.final_params = preq.steps[seg - 1];
      r.t_begin = tm[seg - 1].t_begin;
      r.t_end = tm[seg - 1].t_end;
    } else {
      r.index = static_cast<int>(tm.size());
      r.kind = "settle";
      r.t_begin = rec.bounds_.back();
      r.t_end = rep.duration + settle;
    }
    r.exec = rec.metrics_[seg];
    r.min_zmp_margin = zmp_margin[seg];
    r.max_joint_tracking_error = rec.tracking_[seg];
    rep.min_self_distance = std::min(rep.min_self_distance, r.exec.min_self_distance);
    rep.min_obstacle_distance = std::min(rep.min_obstacle_distance, r.exec.min_obstacle_distance);
    rep.min_joint_margin = std::min(rep.min_joint_margin, r.exec.min_joint_margin);
    rep.max_velocity_ratio = std::max(rep.max_velocity_ratio, r.exec.max_velocity_ratio);
    if (seg > 0) rep.max_task_error = std::max(rep.max_task_error, r.exec.max_task_error);
    else rep.max_task_error = std::max(rep.max_task_error, r.exec.samples > 1 ? r.exec.max_task_error : 0.0);
    if (r.index >= 0 && r.index < static_cast<int>(tm.size()))
      rep.min_zmp_margin = std::min(rep.min_zmp_margin, r.min_zmp_margin);
    rep.steps.push_back(std::move(r));
  }
  // Final feet against the last planned footholds.
  Stance fin = preq.start;
  for (const auto& s : preq.steps) fin.of(s.target.foot) = s.target;
  model::forwardKinematics(m, data, stage.controller().q());
  const Eigen::Vector3d pl = model::framePose(m, data, m.frameId("l_sole")).p;
  const Eigen::Vector3d pr = model::framePose(m, data, m.frameId("r_sole")).p;
  rep.goal_error = std::max((pl - fin.left.position).norm(), (pr - fin.right.position).norm());
  rep.collision = rep.min_self_distance <= 0.0 || rep.min_obstacle_distance <= 0.0;
  rep.limit_exceeded = rep.min_joint_margin < 0.0 || rep.max_velocity_ratio > 1.0 ||
                       rep.safety.position_clamps > 0 || rep.safety.velocity_clamps > 0;
  rep.tracking_ok = rep.max_task_error <= 1e-3;
  rep.t = std::move(rec.t_);
  rep.L_y = std::move(rec.L_);
  rep.min_self = std::move(rec.self_);
  rep.min_obstacle = std::move(rec.obs_);
  rep.task_error = std::move(rec.err_);
  rep.terms = std::move(rec.terms_);
  const bool planned = plan.ok();
  rep.ok = planned && !rep.collision && !rep.limit_exceeded && rep.tracking_ok && rep.goal_error < 0.01;
  if (!planned) rep.message = "plan " + rep.plan_status + ": " + plan.message;
  else if (rep.collision) rep.message = "collision (an SSV distance <= 0)";
  else if (rep.limit_exceeded) rep.message = "joint position or velocity limit exceeded";
  else if (!rep.tracking_ok) rep.message = "task tracking error above 1 mm";
  else if (rep.goal_error >= 0.01) rep.message = "final feet off the planned footholds";
  else rep.message = "goal reached";
  return rep;
}

}  // namespace overstep::planning
