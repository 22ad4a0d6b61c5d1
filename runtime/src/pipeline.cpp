#include "overstep/runtime/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "overstep/control/collision_costs.hpp"
#include "overstep/control/robot_costs.hpp"
#include "overstep/model/geometry.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/sim/physics_hardware.hpp"

namespace overstep::runtime {

using planning::FootstepGoal;
using planning::FootstepPlan;
using planning::Foothold;
using planning::PatternRequest;
using planning::Stance;
using planning::StepEvaluation;
using planning::StepParameters;
using planning::WalkingPattern;

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

WalkOptions withControlFile(const WalkOptions& o) {
  WalkOptions r = o;
  if (!r.control_file.empty()) loadControlFile(r.control_file, r);
  if (r.evaluation_time_budget > 0.0) r.evaluation.time_budget = r.evaluation_time_budget;
  if (!r.method.empty()) r.optimization.method = r.method;
  planning::parseMethod(r.optimization.method);  // a bad method is a configuration error
  return r;
}

planning::WalkingConfig walkingConfigOf(const model::Model& m, const WalkOptions& o) {
  planning::WalkingConfig c =
      planning::loadWalkingConfig(o.walking_file.empty() ? m.robotDirectory() + "/walking.yaml" : o.walking_file);
  if (o.planner_time_budget > 0.0) c.planner.time_budget = o.planner_time_budget;
  return c;
}

// The evaluation's costs reference this world; setWorld refills it on the planner thread.
bool fillControlWorld(model::CollisionWorld& cw, const World& world) {
  cw.clearObstacles();
  for (const auto& o : world.control_obstacles) cw.setObstacle(o);
  return true;
}

// The support contact of the obstacle costs: the feet (each sole's link and the links below it).
void setSupport(control::CostSet& costs, const model::Model& model, const model::TaskSpace& tasks) {
  control::ObstacleDistances* od = control::obstacleDistances(costs);
  if (!od) return;
  const planning::PatternTaskMap map = planning::PatternTaskMap::resolve(tasks);
  od->setSupportLinks(control::supportLinks(model, {tasks.frameOf(map.left_foot)}),
                      control::supportLinks(model, {tasks.frameOf(map.right_foot)}));
}
}  // namespace

World sceneWorld(const sim::Scene& scene, bool every_solid_thing) {
  World w;
  w.surfaces = scene.stepSurfaces();
  w.obstacles = scene.obstacles();
  if (every_solid_thing) {
    // Every solid thing (issue 12 point 7), covered tightly (at most 1 cm beyond each face): the
    // controller meets a riser or an edge where it is, not where a loose cover puts it.
    sim::Scene tight = scene;
    tight.options.max_inflation = 0.01;
    tight.options.max_slabs = 32;
    w.control_obstacles = tight.obstacles();
  } else {
    for (std::size_t i = 0; i < w.obstacles.size() && i < scene.objects.size(); ++i)
      if (!scene.objects[i].steppable) w.control_obstacles.push_back(w.obstacles[i]);
  }
  return w;
}

World worldFromSnapshot(const model::WorldSnapshot& snapshot) {
  World w;
  w.surfaces = snapshot.surfaces;
  w.obstacles = snapshot.obstacles;
  w.control_obstacles = snapshot.obstacles;
  return w;
}

World worldFromSnapshot(const model::WorldSnapshot& snapshot, const Stance& stance, const planning::FootGeometry& foot) {
  World w = worldFromSnapshot(snapshot);
  std::vector<model::Vec2> soles;
  for (const Foothold* f : {&stance.left, &stance.right})
    for (const Eigen::Vector2d& c : planning::solePolygon(foot, *f)) soles.emplace_back(c.x(), c.y());
  auto onPlane = [](const model::StepSurface& s, const Foothold& f) {
    return std::abs(s.normal.z()) > 0.9 && std::abs(s.normal.dot(f.position) - s.offset) < 0.02;
  };
  model::StepSurface* best = nullptr;
  double best_area = 0.0;
  for (auto& s : w.surfaces) {
    if (s.polygon.size() < 3 || !onPlane(s, stance.left) || !onPlane(s, stance.right)) continue;
    std::vector<model::Vec2> p;
    for (const auto& v : s.polygon) p.emplace_back(v.x(), v.y());
    const double a = std::abs(model::polygonArea(p));
    if (a > best_area) best_area = a, best = &s;
  }
  std::vector<model::Vec2> hull = soles;
  model::StepSurface grown;
  if (best) {
    for (const auto& v : best->polygon) hull.emplace_back(v.x(), v.y());
    grown = *best;
  } else {
    grown.id = kStanceSurfaceId;
    grown.normal = model::Vec3::UnitZ();
    grown.offset = 0.5 * (stance.left.position.z() + stance.right.position.z());
  }
  hull = model::convexHull2D(std::move(hull));
  if (hull.size() >= 3) {
    grown.polygon.clear();
    for (const auto& p : hull)  // on the surface's plane
      grown.polygon.emplace_back(p.x(), p.y(), (grown.offset - grown.normal.x() * p.x() - grown.normal.y() * p.y()) / grown.normal.z());
    if (best) *best = std::move(grown);
    else w.surfaces.push_back(std::move(grown));
  }
  clearStandingSoles(w, stance, foot);
  return w;
}

int clearStandingSoles(World& w, const Stance& stance, const planning::FootGeometry& foot) {
  // Each sole as a slab: its rectangle lifted by kSlab and swept by kSlab (from the sole plane up
  // to 2 kSlab above it, kSlab beyond its outline).
  constexpr double kSlab = 0.02;
  std::vector<model::Ssv> slabs;
  for (const Foothold* f : {&stance.left, &stance.right}) {
    const std::vector<Eigen::Vector2d> c = planning::solePolygon(foot, *f);
    if (c.size() != 4) continue;
    const double z = f->position.z() + kSlab;
    auto at = [&](int i) { return model::Vec3(c[static_cast<std::size_t>(i)].x(), c[static_cast<std::size_t>(i)].y(), z); };
    for (const model::Ssv& s : model::rectangleSsvs(at(0), at(1), at(2), at(3), kSlab)) slabs.push_back(s);
  }
  int changed = 0;
  auto clear = [&](std::vector<model::Obstacle>& obstacles) {
    for (model::Obstacle& o : obstacles) {
      for (model::Ssv& part : o.parts)
        for (const model::Ssv& slab : slabs) {
          const double d = model::distance(part, slab).distance;
          if (d >= 0.0) continue;
          part.radius += d - 1e-4;  // its surface now just clears the slab (-1: the skeleton itself is inside)
          ++changed;
          if (part.radius < 0.0) break;
        }
      std::erase_if(o.parts, [](const model::Ssv& p) { return p.radius < 0.0; });
    }
    std::erase_if(obstacles, [](const model::Obstacle& o) { return o.parts.empty(); });
  };
  clear(w.obstacles);
  clear(w.control_obstacles);
  return changed;
}

std::vector<model::Ssv> footCollisionModel(const model::Model& model, const model::TaskSpace& tasks,
                                           const model::CollisionModel& cmodel, const planning::WalkingConfig& config) {
  const planning::PatternTaskMap map = planning::PatternTaskMap::resolve(tasks);
  const int sole = tasks.frameOf(map.left_foot);
  if (sole < 0) throw std::runtime_error("foot collision model: the left-foot task has no frame");
  std::vector<model::Ssv> foot = planning::footSsvsFromCollisionModel(model, cmodel, sole, model.qComfort());
  return foot.empty() ? planning::defaultFootSsvs(config.foot) : foot;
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

WalkPipeline::WalkPipeline(const WalkOptions& options, World world)
    : opt_(withControlFile(options)),
      model_(model::loadRobot(opt_.robot)),
      tasks_(model_),
      cmodel_(model::CollisionModel::load(model_)),
      wcfg_(walkingConfigOf(model_, opt_)),
      world_(std::move(world)),
      world_filled_(fillControlWorld(control_world_, world_)),
      costs_(control::makeRobotCosts(model_, &cmodel_, &control_world_, opt_.costs, 128)),
      planner_(wcfg_, footCollisionModel(model_, tasks_, cmodel_, wcfg_)),
      generator_(wcfg_),
      evaluator_(model_, tasks_, costs_, opt_.feedback, generator_, opt_.evaluation) {
  planner_.setWorld(world_.surfaces, world_.obstacles);
  setSupport(costs_, model_, tasks_);
  publishControlWorld();
}

void WalkPipeline::publishControlWorld() {
  unpublished_ = std::make_shared<const model::CollisionWorld>(control_world_);
  flushWorld();
}

bool WalkPipeline::flushWorld() const {
  if (unpublished_ && world_handover_.publish(unpublished_)) unpublished_.reset();
  return !unpublished_;
}

bool WalkPipeline::setWorld(World world) {
  world_ = std::move(world);
  fillControlWorld(control_world_, world_);
  planner_.setWorld(world_.surfaces, world_.obstacles);
  ++worlds_set_;
  publishControlWorld();
  return !unpublished_;
}

Stance WalkPipeline::standingAt(double x, double y, double yaw, double z) const {
  return planning::standingStance(wcfg_, x, y, yaw, z);
}

std::shared_ptr<const WalkingPattern> WalkPipeline::standing(const Stance& stance) const {
  PatternRequest r;
  r.start = stance;
  return std::make_shared<const WalkingPattern>(generator_.generate(r));
}

Eigen::VectorXd WalkPipeline::initialPosture(const WalkingPattern& pattern, const Eigen::VectorXd& q_guess) {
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

planning::FootstepGoal WalkPipeline::goalWithinWorld(const Stance& from, const FootstepGoal& goal, bool* moved,
                                                     bool short_of_goal) const {
  if (moved) *moved = false;
  if (goal.type != FootstepGoal::Type::Pose) return goal;
  const double z = 0.5 * (from.left.position.z() + from.right.position.z());
  auto valid = [&](double x, double y, double yaw) {
    const Stance st = standingAt(x, y, yaw, z);
    return planner_.checkFoothold(planning::Foot::Left, st.left.position.x(), st.left.position.y(), yaw, z).valid() &&
           planner_.checkFoothold(planning::Foot::Right, st.right.position.x(), st.right.position.y(), yaw, z).valid();
  };
  if (!short_of_goal && valid(goal.x, goal.y, goal.yaw)) return goal;
  const Eigen::Vector2d a = 0.5 * (from.left.position + from.right.position).head<2>();
  const Eigen::Vector2d b(goal.x, goal.y);
  const double len = (b - a).norm();
  if (len < 1e-6) return goal;
  const double along = std::atan2(b.y() - a.y(), b.x() - a.x());
  for (double s = len - 0.05; s > 0.1; s -= 0.05) {
    const Eigen::Vector2d p = a + (s / len) * (b - a);
    const double yaw = len - s < 0.5 ? goal.yaw : along;
    if (!valid(p.x(), p.y(), yaw)) continue;
    if (moved) *moved = true;
    return FootstepGoal::pose(p.x(), p.y(), yaw);
  }
  return goal;
}

FootstepPlan WalkPipeline::planFootsteps(const Stance& from, const FootstepGoal& goal, double time_budget,
                                         const std::vector<planning::ExcludedRegion>& excluded, bool start_in_contact,
                                         bool best_effort, planning::FootstepRequest::FirstStep first_step) {
  planning::FootstepRequest req;
  req.start_in_contact = start_in_contact;
  req.best_effort = best_effort;
  req.first_step = first_step;
  req.start = from;
  req.goal = goal;
  req.time_budget = time_budget;
  req.excluded = excluded;
  return planner_.plan(req);
}

std::optional<planning::Foot> WalkPipeline::legOf(int link) const {
  if (link < 0 || link >= model_.nlinks()) return std::nullopt;
  const planning::PatternTaskMap map = planning::PatternTaskMap::resolve(tasks_);
  auto above = [&](int task) {  // is `link` the sole's link or one of its ancestors?
    const int frame = tasks_.frameOf(task);
    if (frame < 0) return false;
    for (int a = model_.frame(frame).link; a >= 0; a = model_.parent(a))
      if (a == link) return true;
    return false;
  };
  const bool left = above(map.left_foot), right = above(map.right_foot);
  // A link below a sole's link (a toe) is that foot's too.
  if (!left && !right) {
    for (planning::Foot f : {planning::Foot::Left, planning::Foot::Right}) {
      const int frame = tasks_.frameOf(f == planning::Foot::Left ? map.left_foot : map.right_foot);
      if (frame < 0) continue;
      for (int a = link; a >= 0; a = model_.parent(a))
        if (a == model_.frame(frame).link) return f;
    }
    return std::nullopt;
  }
  if (left == right) return std::nullopt;
  return left ? planning::Foot::Left : planning::Foot::Right;
}

bool WalkPipeline::stepsValid(const Stance& from, const std::vector<StepParameters>& steps,
                              const std::vector<planning::ExcludedRegion>& excluded) const {
  Stance s = from;
  for (const StepParameters& st : steps) {
    const Foothold& t = st.target;
    for (const auto& r : excluded)
      if (r.contains(t)) return false;
    const Foothold& stance = s.of(other(t.foot));
    const planning::FootholdCheck c = planner_.checkFoothold(t.foot, t.position.x(), t.position.y(), t.yaw, stance.position.z());
    if (!c.valid() || std::abs(c.foothold.position.z() - t.position.z()) > 0.01) return false;
    if (!planner_.withinReach(stance, c.foothold)) return false;
    if (!planner_.checkSwing(s.of(t.foot), c.foothold).feasible) return false;
    s.of(t.foot) = t;
  }
  return true;
}

WalkingPattern WalkPipeline::generatePattern(const PatternRequest& request) const { return generator_.generate(request); }

StepEvaluation WalkPipeline::evaluateStep(PatternRequest& request, WalkingPattern& pattern, int k,
                                          const Eigen::VectorXd& q) {
  return evaluator_.evaluateStep(request, pattern, k, q);
}

void WalkPipeline::integrateInitialShift(const WalkingPattern& pattern, Eigen::VectorXd& q) {
  if (!pattern.timing().empty()) evaluator_.integrate(pattern, 0.0, pattern.timing().front().t_begin, q);
}

planning::EvaluationVerdict WalkPipeline::evaluateSpan(const WalkingPattern& pattern, double t0, double t1,
                                                       Eigen::VectorXd& q) {
  planning::EvaluationVerdict v;
  v.step = -1;
  v.metrics = evaluator_.integrate(pattern, t0, t1, q);
  v.reasons = evaluator_.judge(v.metrics);
  v.feasible = v.reasons == 0;
  return v;
}

planning::ZmpFeedbackResult WalkPipeline::balance(const PatternRequest& request, const Eigen::VectorXd& q0,
                                                  const planning::ZmpFeedbackOptions& options) {
  planning::ZmpFeedbackOptions o = options;
  // The motion that will run (walking.yaml pattern.zmp_feedback_controller): the evaluation's
  // controller, so that the predicted ZMP tells before executing what the executed one will be.
  if (!o.check.controller && wcfg_.pattern.zmp_feedback_controller) o.check.controller = &evaluator_.controller();
  return planning::generateWithZmpFeedback(generator_, request, model_, tasks_, o, q0);
}

LegPlan WalkPipeline::planLeg(const Stance& from, const FootstepGoal& goal, const Eigen::Vector3d& initial_com,
                              const Eigen::VectorXd& q_guess, const std::function<bool()>& cancel) {
  LegOptions leg;
  leg.evaluate = opt_.evaluate;
  return planLeg(from, goal, initial_com, q_guess, leg, nullptr, cancel);
}

LegPlan WalkPipeline::planLeg(const Stance& from, const FootstepGoal& goal, const Eigen::Vector3d& initial_com,
                              const Eigen::VectorXd& q_guess, const LegOptions& leg, PipelineObserver* observer,
                              const std::function<bool()>& cancel) {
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
    // 1. Footstep plan (to the goal, or towards it as far as the world is known).
    bool moved = false;
    const FootstepGoal target = leg.goal_within_world ? goalWithinWorld(from, goal, &moved) : goal;
    out.plan = planFootsteps(from, target, leg.time_budget);
    const FootstepPlan& plan = out.plan;
    const bool truncated = leg.max_steps > 0 && static_cast<int>(out.plan.steps.size()) > leg.max_steps;
    if (truncated) out.plan.steps.resize(static_cast<std::size_t>(leg.max_steps));
    if (observer) observer->footstepsPlanned(plan);
    out.plan_status = toString(plan.status);
    out.planning_time = plan.stats.time;
    out.partial = (plan.status == planning::PlanStatus::Partial && !plan.steps.empty()) || truncated ||
                  (moved && !plan.steps.empty());
    if ((!plan.ok() && !out.partial) || plan.steps.empty()) {
      out.failed_stage = "plan";
      out.message = plan.steps.empty() && plan.ok() ? "already at the goal (no steps planned)"
                                                    : "plan " + out.plan_status + ": " + plan.message;
      return out;
    }
    if (cancelled()) return out;
    // 2. Walking pattern.
    const auto tg = Clock::now();
    PatternRequest& preq = out.request;
    preq.start = plan.start;
    preq.steps = plan.steps;
    preq.initial_com = initial_com;
    WalkingPattern pattern = generatePattern(preq);
    out.generation_time = since(tg);
    // 3. Kinematic evaluation with re-initialisation.
    const auto te = Clock::now();
    Eigen::VectorXd q;
    if (leg.evaluate) {
      q = initialPosture(pattern, q_guess);
      integrateInitialShift(pattern, q);
      for (std::size_t k = 0; k < preq.steps.size(); ++k) {
        if (cancelled()) return out;
        const StepParameters planned = preq.steps[k];
        StepEvaluation e = evaluateStep(preq, pattern, static_cast<int>(k), q);
        if (e.verdicts.size() > 1) ++out.reinitialised_steps;
        if (!e.feasible) ++out.infeasible_steps;
        q = e.q_end;
        if (observer) observer->stepEvaluated(k, planned, e);
      }
    }
    out.evaluation_time = since(te);
    // 4. The evaluated parameters' pattern with the multi-body ZMP fed back into the simplified
    //    model, so that the full robot's ZMP follows the CoP reference.
    if (cancelled()) return out;
    if (leg.balance) {
      const auto tz = Clock::now();
      out.q_start = initialPosture(pattern, q_guess);
      out.balance = balance(preq, out.q_start);
      pattern = std::move(out.balance.pattern);
      out.balance.pattern = WalkingPattern();
      out.balanced = true;
      out.balance_time = since(tz);
    }
    if (!leg.evaluate) q = out.q_start;
    out.steps = static_cast<int>(preq.steps.size());
    out.final_stance = stanceAfter(preq.start, preq.steps);
    planning::PatternSample s;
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
  if (observer) observer->legPlanned(out);
  return out;
}

control::HardwareConfig WalkPipeline::hardwareConfig() const {
  control::HardwareConfig h;
  h.backend = opt_.hardware;
  h.servo = opt_.servo;
  h.udp = opt_.udp;
  return h;
}

std::unique_ptr<control::ControlStage> WalkPipeline::makeControlStage(
    const Eigen::VectorXd& q0, const control::RtParams& rt, std::unique_ptr<control::HardwareComponent> hardware) const {
  const auto joints = control::actuatedJointSpecs(model_);
  const int na = model_.nq() - model_.nBaseJoints();
  control::ControlStageConfig scfg;
  scfg.feedback = opt_.feedback;
  scfg.safety = opt_.safety;
  scfg.rt = rt;
  scfg.state_hold_timeout_ns = opt_.state_hold_timeout_ns;
  scfg.state_estop_timeout_ns = opt_.state_estop_timeout_ns;
  scfg.stabilizer = opt_.stabilizer;
  scfg.stabilizer.enabled = opt_.stabilizer.enabled && opt_.allow_stabilizer;
  scfg.stabilizer.sole_front = wcfg_.foot.toe_length;
  scfg.stabilizer.sole_back = wcfg_.foot.heel_length;
  scfg.stabilizer.sole_half_width = wcfg_.foot.width / 2;
  if (!hardware) {
    sim::PhysicsContext physics{&model_, &cmodel_, physics_scene_, opt_.physics};
    hardware = sim::makeHardware(hardwareConfig(), joints, q0, physics);
  }
  (void)na;
  auto stage = std::make_unique<control::ControlStage>(model_, tasks_, costs_, std::move(hardware), scfg);
  if (stage->configure() != control::HardwareStatus::Ok)
    throw std::runtime_error(std::string("walk: ") + stage->hardware().backendName() +
                             " hardware: configure failed: " + stage->hardware().lastError());
  stage->setWorldHandover(&world_handover_);  // adopts the world in use (or the first)
  flushWorld();                               // and a newer one waits for its first cycle
  stage->setInitialState(q0);
  return stage;
}

}  // namespace overstep::runtime
