#include "overstep/planning/minimal_scenario.hpp"

#include "overstep/model/binder.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "overstep/control/collision_costs.hpp"
#include "overstep/control/control_law.hpp"
#include "overstep/model/kinematics.hpp"

namespace overstep::planning {

const char* methodName(Method m) {
  switch (m) {
    case Method::Local: return "loc";
    case Method::Parameter: return "par";
    case Method::Nullspace: return "nul";
    case Method::Combined: return "com";
  }
  return "?";
}

Method parseMethod(const std::string& s) {
  if (s == "loc") return Method::Local;
  if (s == "par") return Method::Parameter;
  if (s == "nul") return Method::Nullspace;
  if (s == "com") return Method::Combined;
  throw std::invalid_argument("unknown method '" + s + "' (expected loc, par, nul or com)");
}

double MethodResult::termIntegral(const std::string& name) const {
  for (std::size_t i = 0; i < term_names.size(); ++i) {
    if (term_names[i] == name) return term_integrals(static_cast<Eigen::Index>(i));
  }
  return 0.0;
}

// ---------------------------------------------------------------------------------------------
namespace {

model::Vec3 xz(const std::vector<double>& v) {
  return v.size() == 2 ? model::Vec3(v[0], 0.0, v[1]) : model::Vec3(v[0], v[1], v[2]);
}

struct ObstacleEntry {
  std::string type = "point";
  std::vector<std::vector<double>> points;
  double radius = 0.0;
  model::SourceLocation where;
};

}  // namespace

void describe(model::Binder& b, MinimalScenarioConfig& c) {
  b.string("robot", c.robot).describe("Robot name or path (model::loadRobot).");
  b.string("task", c.task).describe("The robot's end-effector position task (rows x, z).");
  b.vector("w1", c.w1, 2).inUnit("m").describe("Start point (x, z), reached at times[0].");
  b.number("w2_z", c.w2_z).inUnit("m").describe("Height of the via point w2 = (p · p_unit, w2_z).");
  b.number("p_reference", c.p_reference).describe("Reference value of the parameter p.");
  b.number("p_unit", c.p_unit).atLeast(1e-9).inUnit("m per unit of p").describe("w2_x = p · p_unit.");
  std::vector<double> bounds{c.p_lower, c.p_upper};
  b.numbers("p_bounds", bounds).size(2, 2).describe("Box [lower, upper] on p.");
  b.vector("w3", c.w3, 2).inUnit("m").describe("End point (x, z), reached at times[2].");
  b.numbers("times", c.times).size(3, 3).inUnit("s").describe("Times at w1, w2, w3 (increasing).");
  b.number("dt", c.dt).range(1e-5, 1.0).inUnit("s").describe("Integration step.");
  b.number("alpha", c.alpha).atLeast(0).describe("Nullspace gain of q̇ = J# ẇ + α N u.");
  b.number("drift_gain", c.drift_gain).atLeast(0).inUnit("1/s").describe("Task drift compensation K_w.");
  b.apply();
  if (b.has("p_bounds")) {
    if (!(bounds[0] < bounds[1])) b.fail("p_bounds", "lower bound must be below the upper bound");
    c.p_lower = bounds[0];
    c.p_upper = bounds[1];
  }
  if (b.has("times") && !(c.times[0] < c.times[1] && c.times[1] < c.times[2])) b.fail("times", "times must increase");
  std::vector<ObstacleEntry> obstacles;
  b.list<ObstacleEntry>("obstacles", "Obstacle SSVs in the arm's plane.", obstacles, [](model::Binder& o, ObstacleEntry& e) {
    e.where = o.at();
    o.choice("type", e.type, {"point", "line", "triangle"}).describe("point, line or triangle.");
    o.rows("points", e.points).size(2, 3).inUnit("m").describe("1, 2 or 3 points (x, z) or (x, y, z).");
    o.number("radius", e.radius).required().atLeast(0).inUnit("m").describe("Sphere radius.");
  });
  if (b.has("obstacles")) {
    c.obstacles.clear();
    for (std::size_t i = 0; i < obstacles.size(); ++i) {
      const auto& e = obstacles[i];
      std::vector<model::Vec3> p;
      for (const auto& q : e.points) p.push_back(xz(q));
      if (e.type == "point" && p.size() == 1) c.obstacles.push_back(model::Ssv::point(p[0], e.radius));
      else if (e.type == "line" && p.size() == 2) c.obstacles.push_back(model::Ssv::line(p[0], p[1], e.radius));
      else if (e.type == "triangle" && p.size() == 3) c.obstacles.push_back(model::Ssv::triangle(p[0], p[1], p[2], e.radius));
      else
        throw model::ConfigError({{e.where, "obstacles[" + std::to_string(i) + "]",
                                   "type '" + e.type + "' with " + std::to_string(p.size()) +
                                       " points (point: 1, line: 2, triangle: 3)", ""}},
                                 model::ConfigError::Style::Brief);
    }
  }
  b.section("costs", "Weights c_i of eq. 6 and activation distances.", [&](model::Binder& s) { control::describe(s, c.costs); });
  b.section("optimizer", "Algorithm 1 (planning/optimizer.hpp).", [&](model::Binder& s) {
    s.integer("max_iterations", c.max_iterations).range(0, 10000000).describe("Per method.");
    s.number("time_budget", c.time_budget).atLeast(0).inUnit("s").describe("Per method (anytime: the best solution when it runs out).");
    s.number("tol", c.tol).range(0, 1).describe("Convergence on |ΔJ/J|.");
    s.number("initial_step", c.initial_step).atLeast(1e-12).describe("First line-search step α_0.");
    s.number("p_step_scale", c.p_step_scale).atLeast(1e-12).describe("Diagonal scaling of the parameter direction.");
  });
}

MinimalScenarioConfig loadMinimalScenario(const std::string& path) {
  const YAML::Node root = model::loadYaml(model::readTextFile(path, "scenario"), path);
  if (!root.IsMap())
    throw model::ConfigError({{model::locationOf(path, root), "(root)", "expected a mapping", ""}}, model::ConfigError::Style::Brief);
  MinimalScenarioConfig c;
  model::Binder b(root, path);
  describe(b, c);
  b.close();
  c.source = path;
  if (!(c.p_reference >= c.p_lower && c.p_reference <= c.p_upper)) b.fail("p_reference", "outside p_bounds");
  return c;
}

// ---------------------------------------------------------------------------------------------
MinimalScenario::MinimalScenario(MinimalScenarioConfig cfg)
    : cfg_(std::move(cfg)),
      robot_(model::loadRobot(cfg_.robot)),
      tasks_(robot_, {model::TaskSpec{cfg_.task, model::TaskSpec::Kind::FramePosition,
                                      [&] {
                                        for (const auto& s : robot_.taskSpecs())
                                          if (s.name == cfg_.task) return s.target;
                                        throw std::runtime_error(cfg_.source + ": task '" + cfg_.task +
                                                                 "' is not a task of robot " + robot_.name());
                                      }(),
                                      {true, false, true}}}),
      costs_(robot_.nq()),
      data_(robot_) {
  const int n = robot_.nq();
  ee_frame_ = tasks_.frameOf(0);
  cmodel_ = std::make_unique<model::CollisionModel>(model::CollisionModel::load(robot_));
  for (std::size_t i = 0; i < cfg_.obstacles.size(); ++i) {
    model::Obstacle o;
    o.id = static_cast<std::uint32_t>(i + 1);
    o.parts = {cfg_.obstacles[i]};
    if (world_.setObstacle(o) == model::WorldUpdate::Rejected) {
      throw std::runtime_error(cfg_.source + ": obstacles[" + std::to_string(i) + "] is invalid");
    }
  }
  control::addBasicCosts(costs_, cfg_.costs, robot_.qLower(), robot_.qUpper(), robot_.qComfort());
  control::addCollisionCosts(costs_, cfg_.costs, robot_, *cmodel_, &world_);

  // task trajectory: w1 → w2(p) → w3, p moving w2's x coordinate
  Eigen::MatrixXd base(2, 3);
  base << cfg_.w1.x(), 0.0, cfg_.w3.x(),  //
      cfg_.w1.y(), cfg_.w2_z, cfg_.w3.y();
  Eigen::MatrixXd B0 = Eigen::MatrixXd::Zero(2, 1), B1 = B0;
  B1(0, 0) = cfg_.p_unit;
  traj_ = std::make_unique<WaypointTrajectory>(tasks_, cfg_.times, base, std::vector<Eigen::MatrixXd>{B0, B1, B0});

  control::ControlLawOptions law;
  law.alpha = cfg_.alpha;
  law.drift_gain = cfg_.drift_gain;
  model_fb_ = std::make_unique<KinematicModel>(robot_, tasks_, *traj_, costs_, law, InputMode::LocalFeedback);
  model_ol_ = std::make_unique<KinematicModel>(robot_, tasks_, *traj_, costs_, law, InputMode::OpenLoop);

  // q0: the configuration at w1 closest to the comfort pose (IK with nullspace descent of L_pos)
  {
    control::ControlLaw ik(robot_, tasks_, law);
    control::CostSet c(costs_);
    Eigen::VectorXd q = robot_.qComfort(), u(n), qd(n);
    Eigen::VectorXd w1(2);
    w1 << cfg_.w1.x(), cfg_.w1.y();
    for (int it = 0; it < 2000; ++it) {
      ik.update(q);
      Eigen::Vector2d x(ik.taskValue()[0].position.x(), ik.taskValue()[0].position.z());
      ik.setTaskVelocity(w1 - x);
      ik.localInput(c, q, u);
      if (it >= 1900) u.setZero();  // final pure Newton steps: converge onto w1
      ik.velocity(0.05 * u, qd);
      q += qd;
    }
    if ((endEffector(q) - cfg_.w1).norm() > 1e-9) {
      throw std::runtime_error(cfg_.source + ": w1 is not reachable by robot " + robot_.name());
    }
    q0_ = q;
  }
  ShootingProblem pb;
  pb.q0 = q0_;
  pb.t0 = cfg_.times.front();
  pb.dt = cfg_.dt;
  pb.nodes = static_cast<int>(std::ceil((cfg_.times.back() - cfg_.times.front()) / cfg_.dt - 1e-9));
  pb.bounds.lower = Eigen::VectorXd::Constant(1, cfg_.p_lower);
  pb.bounds.upper = Eigen::VectorXd::Constant(1, cfg_.p_upper);
  pb.model = model_fb_.get();
  sh_fb_ = std::make_unique<Shooting>(pb);
  pb.model = model_ol_.get();
  sh_ol_ = std::make_unique<Shooting>(pb);
}

Shooting& MinimalScenario::shooting(InputMode mode) {
  return mode == InputMode::LocalFeedback ? *sh_fb_ : *sh_ol_;
}
KinematicModel& MinimalScenario::model(InputMode mode) {
  return mode == InputMode::LocalFeedback ? *model_fb_ : *model_ol_;
}

Eigen::Vector2d MinimalScenario::endEffector(const Eigen::VectorXd& q) {
  model::forwardKinematics(robot_, data_, q);
  const model::Transform T = model::framePose(robot_, data_, ee_frame_);
  return {T.p.x(), T.p.z()};
}

std::vector<Eigen::Vector2d> MinimalScenario::armPoints(const Eigen::VectorXd& q) {
  model::forwardKinematics(robot_, data_, q);
  std::vector<Eigen::Vector2d> pts;
  for (int l = 0; l < robot_.nlinks(); ++l) pts.emplace_back(data_.link_pose[static_cast<std::size_t>(l)].p.x(),
                                                            data_.link_pose[static_cast<std::size_t>(l)].p.z());
  const model::Transform T = model::framePose(robot_, data_, ee_frame_);
  pts.emplace_back(T.p.x(), T.p.z());
  return pts;
}

MethodResult MinimalScenario::run(Method m, SteadyTime deadline) {
  const auto t_start = std::chrono::steady_clock::now();
  if (deadline == SteadyTime::max() && cfg_.time_budget > 0.0) {
    deadline = t_start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                             std::chrono::duration<double>(cfg_.time_budget));
  }
  MethodResult res;
  res.method = m;
  Shooting& fb = *sh_fb_;
  const int N = fb.nodes();
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(robot_.nq(), N);
  Eigen::VectorXd p = Eigen::VectorXd::Constant(1, cfg_.p_reference);
  CgOptions o;
  o.max_iterations = cfg_.max_iterations;
  o.deadline = deadline;
  o.tol = cfg_.tol;
  o.initial_step = cfg_.initial_step;
  o.p_scale = Eigen::VectorXd::Constant(1, cfg_.p_step_scale);
  res.trajectory = fb.makeTrajectory();
  if (m == Method::Local) {
    fb.resetStats();
    res.report.start = std::chrono::steady_clock::now();
    fb.rollout(U, p, res.trajectory);
    res.report.finish = std::chrono::steady_clock::now();
    res.report.cost_history = {res.trajectory.J};
    res.report.reason = StopReason::Converged;
    res.report.rollouts = 1;
    res.report.mean_rollout_seconds = fb.stats().meanRollout();
  } else if (m == Method::Parameter) {
    o.optimise_u = false;
    o.optimise_p = true;
    res.report = conjugateGradient(fb, U, p, o, res.trajectory);
  } else {
    // u0 from local control (Algorithm 1)
    fb.rollout(U, p, res.trajectory);
    U = res.trajectory.u_applied;
    o.optimise_u = true;
    o.optimise_p = m == Method::Combined;
    res.report = conjugateGradient(*sh_ol_, U, p, o, res.trajectory);
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const Trajectory& tr = res.trajectory;
  res.p = tr.p(0);
  res.term_names = model_fb_->termNames();
  res.term_integrals = tr.termIntegrals(cfg_.dt);
  res.total = tr.J;
  auto errAt = [&](double t, const Eigen::Vector2d& w) {
    const int k = std::clamp(static_cast<int>(std::lround((t - cfg_.times.front()) / cfg_.dt)), 0, N);
    return (endEffector(tr.q.col(k)) - w).norm();
  };
  res.error_w1 = errAt(cfg_.times[0], cfg_.w1);
  res.error_w2 = errAt(cfg_.times[1], Eigen::Vector2d(res.p * cfg_.p_unit, cfg_.w2_z));
  res.error_w3 = (endEffector(tr.q.col(N)) - cfg_.w3).norm();
  // minimum obstacle distance over the motion
  model::CollisionData cd(*cmodel_, 64);
  res.min_obstacle_distance = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= N; ++k) {
    model::forwardKinematics(robot_, data_, tr.q.col(k));
    model::updateCollisionGeometry(*cmodel_, robot_, data_, cd);
    model::computeWorldDistances(*cmodel_, robot_, data_, world_, 10.0, cd, false);
    res.min_obstacle_distance = std::min(res.min_obstacle_distance, cd.world_min);
  }
  return res;
}

}  // namespace overstep::planning
