#include "overstep/planning/walk_loop.hpp"

#include "overstep/planning/zmp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "overstep/control/robot_costs.hpp"
#include "overstep/control/sim_robot.hpp"

namespace overstep::planning {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

// ---------------------------------------------------------------------------------------------
PatternHandover::PatternHandover(const model::TaskSpace& tasks)
    : tasks_(&tasks), map_(PatternTaskMap::resolve(tasks)) {}

PatternHandover::~PatternHandover() = default;

bool PatternHandover::taken() const noexcept {
  return active_.load(std::memory_order_acquire) == last_published_;
}

bool PatternHandover::idle() const noexcept {
  return taken() && finished_.load(std::memory_order_acquire) == started_.load(std::memory_order_acquire);
}

bool PatternHandover::publish(std::shared_ptr<const WalkingPattern> pattern) {
  if (!pattern) return false;
  if (!taken()) return false;
  // The loop runs last_published_ (it stored active_ after switching, so it never touches an
  // older pattern again): everything else can go, on this thread.
  std::erase_if(owned_, [&](const auto& p) { return p.get() != last_published_; });
  owned_.push_back(std::move(pattern));
  last_published_ = owned_.back().get();
  pending_.store(last_published_, std::memory_order_release);
  return true;
}

void PatternHandover::release() {
  const WalkingPattern* keep = active_.load(std::memory_order_acquire);
  std::erase_if(owned_, [&](const auto& p) { return p.get() != keep; });
}

bool PatternHandover::reference(double t, control::ControlReference& ref) noexcept {
  const WalkingPattern* p = pending_.load(std::memory_order_acquire);
  if (p != current_) {
    // A pattern that was switched away from before its end counts as finished (and its steps so far).
    if (current_ != nullptr && !ended_) finished_.fetch_add(1, std::memory_order_acq_rel);
    current_ = p;
    t0_ = t;
    next_step_ = 0;
    ended_ = false;
    started_.fetch_add(1, std::memory_order_acq_rel);
    active_.store(p, std::memory_order_release);
  }
  if (current_ == nullptr) return false;
  const double tau = std::max(0.0, t - t0_);
  tau_.store(tau, std::memory_order_relaxed);
  const auto& timing = current_->timing();
  while (next_step_ < timing.size() && tau >= timing[next_step_].t_end) {
    ++next_step_;
    steps_done_.fetch_add(1, std::memory_order_relaxed);
  }
  patternReference(*current_, std::min(tau, current_->duration()), *tasks_, map_, ref);
  if (!ended_ && tau > current_->duration()) {
    ended_ = true;
    finished_.fetch_add(1, std::memory_order_acq_rel);
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
Stance stanceAfter(const Stance& start, const std::vector<StepParameters>& steps) {
  // Yaw kept continuous (the planner's footholds are wrapped to (-pi, pi]; a robot that turned
  // round must not see its feet 2 pi apart, the torso heading is their mean).
  auto wrap = [](double a) { return std::remainder(a, 2.0 * std::numbers::pi); };
  Stance s = start;
  for (const auto& st : steps) {
    Foothold f = st.target;
    const Foothold& prev = s.of(f.foot);
    f.yaw = prev.yaw + wrap(f.yaw - prev.yaw);
    s.of(f.foot) = f;
    s.next_swing = other(f.foot);
  }
  s.right.yaw = s.left.yaw + wrap(s.right.yaw - s.left.yaw);
  return s;
}

namespace {
WalkOptions withControlFile(const WalkOptions& o) {
  WalkOptions r = o;
  if (!r.control_file.empty()) loadControlFile(r.control_file, r);
  return r;
}

// As `overstep walk`: the planner sees everything, the controller's obstacle costs the objects that
// are not stepped on. The costs reference the world, which is never changed after this.
bool fillControlWorld(model::CollisionWorld& world, const sim::Scene& scene,
                      const std::vector<model::Obstacle>& obstacles) {
  for (std::size_t i = 0; i < obstacles.size() && i < scene.objects.size(); ++i)
    if (!scene.objects[i].steppable) world.setObstacle(obstacles[i]);
  return true;
}
}  // namespace

WalkWorld::WalkWorld(const WalkOptions& options)
    : opt_(withControlFile(options)),
      scene_(sim::loadScene(opt_.scene)),
      model_(model::loadRobot(opt_.robot)),
      tasks_(model_),
      cmodel_(model::CollisionModel::load(model_)),
      wcfg_(loadWalkingConfig(model_.robotDirectory() + "/walking.yaml")),
      obstacles_(scene_.obstacles()),
      surfaces_(scene_.stepSurfaces()),
      world_filled_(fillControlWorld(control_world_, scene_, obstacles_)),
      costs_(control::makeRobotCosts(model_, &cmodel_, &control_world_, opt_.costs, 128)),
      planner_(wcfg_, defaultFootSsvs(wcfg_.foot)),
      generator_(wcfg_),
      evaluator_(model_, tasks_, costs_, opt_.feedback, generator_, opt_.evaluation) {
  planner_.setWorld(surfaces_, obstacles_);
}

Stance WalkWorld::startStance() const {
  const auto& s = scene_.start;
  return standingStance(wcfg_, s.x, s.y, s.yaw, scene_.heightAt(s.x, s.y));
}

FootstepGoal WalkWorld::sceneGoal() const {
  if (opt_.has_goal) return FootstepGoal::pose(opt_.goal_x, opt_.goal_y, opt_.goal_yaw);
  return FootstepGoal::pose(scene_.goal.x, scene_.goal.y, scene_.goal.yaw);
}

std::shared_ptr<const WalkingPattern> WalkWorld::standing(const Stance& stance) const {
  PatternRequest r;
  r.start = stance;
  return std::make_shared<const WalkingPattern>(generator_.generate(r));
}

Eigen::VectorXd WalkWorld::initialPosture(const WalkingPattern& pattern, const Eigen::VectorXd& q_guess) {
  Eigen::VectorXd guess = q_guess;
  if (guess.size() != model_.nq()) {
    guess = model_.qComfort();
    if (model_.nBaseJoints() == 6) {
      const Stance& st = pattern.start();
      const Eigen::Vector3d mid = 0.5 * (st.left.position + st.right.position);
      guess[0] += mid.x();
      guess[1] += mid.y();
      guess[2] += std::min(st.left.position.z(), st.right.position.z());
      guess[3] += 0.5 * (st.left.yaw + st.right.yaw);
    }
  }
  return evaluator_.initialPosture(pattern, 0.0, guess);
}

LegPlan WalkWorld::planLeg(const Stance& from, const FootstepGoal& goal, const Eigen::Vector3d& initial_com,
                           const Eigen::VectorXd& q_start, const std::function<bool()>& cancel) {
  LegPlan out;
  auto cancelled = [&] {
    if (cancel && cancel()) {
      out.cancelled = true;
      out.message = "cancelled";
      return true;
    }
    return false;
  };
  try {
    // 1. Footstep plan.
    FootstepRequest req;
    req.start = from;
    req.goal = goal;
    const FootstepPlan plan = planner_.plan(req);
    out.plan_status = toString(plan.status);
    out.planning_time = plan.stats.time;
    out.partial = plan.status == PlanStatus::Partial && !plan.steps.empty();
    if ((!plan.ok() && !out.partial) || plan.steps.empty()) {
      out.failed_stage = "plan";
      out.message = plan.steps.empty() && plan.ok() ? "already at the goal (no steps planned)"
                                                    : "plan " + out.plan_status + ": " + plan.message;
      return out;
    }
    if (cancelled()) return out;
    // 2. Walking pattern.
    const auto tg = Clock::now();
    PatternRequest preq;
    preq.start = plan.start;
    preq.steps = plan.steps;
    preq.initial_com = initial_com;
    WalkingPattern pattern = generator_.generate(preq);
    out.generation_time = since(tg);
    // 3. Kinematic evaluation with re-initialisation.
    const auto te = Clock::now();
    Eigen::VectorXd q = initialPosture(pattern, q_start);
    if (opt_.evaluate) {
      evaluator_.integrate(pattern, 0.0, pattern.timing().front().t_begin, q);
      for (std::size_t k = 0; k < preq.steps.size(); ++k) {
        if (cancelled()) return out;
        StepEvaluation e = evaluator_.evaluateStep(preq, pattern, static_cast<int>(k), q);
        if (e.verdicts.size() > 1) ++out.reinitialised_steps;
        if (!e.feasible) ++out.infeasible_steps;
        q = e.q_end;
      }
    }
    out.evaluation_time = since(te);
    // 4. The evaluated parameters' pattern with the multi-body ZMP fed back into the simplified
    //    model, so that the full robot's ZMP follows the CoP reference.
    if (cancelled()) return out;
    {
      const Eigen::VectorXd q0 = initialPosture(pattern, q_start);
      pattern = generateWithZmpFeedback(generator_, preq, model_, tasks_, {}, q0).pattern;
    }
    out.steps = static_cast<int>(preq.steps.size());
    out.final_stance = stanceAfter(preq.start, preq.steps);
    PatternSample s;
    pattern.evaluate(pattern.duration(), s);
    out.final_com = s.com;
    out.q_end = q;
    out.pattern = std::make_shared<const WalkingPattern>(std::move(pattern));
    out.ok = true;
    out.message = out.infeasible_steps > 0 ? std::to_string(out.infeasible_steps) + " infeasible step(s)" : "ok";
  } catch (const std::exception& e) {
    out.ok = false;
    if (out.failed_stage.empty()) out.failed_stage = out.plan_status.empty() ? "plan" : "evaluation";
    out.message = std::string("leg failed: ") + e.what();
  }
  return out;
}

std::unique_ptr<control::ControlStage> WalkWorld::makeControlStage(const Eigen::VectorXd& q0,
                                                                   const control::RtParams& rt) const {
  const auto joints = control::actuatedJointSpecs(model_);
  const int na = model_.nq() - model_.nBaseJoints();
  control::ControlStageConfig scfg;
  scfg.feedback = opt_.feedback;
  scfg.safety = opt_.safety;
  scfg.rt = rt;
  auto stage = std::make_unique<control::ControlStage>(
      model_, tasks_, costs_, std::make_unique<control::SimRobot>(joints, opt_.servo, q0.tail(na)), scfg);
  if (stage->configure() != control::HardwareStatus::Ok) throw std::runtime_error("walk: sim hardware configure failed");
  stage->setInitialState(q0);
  return stage;
}

}  // namespace overstep::planning
