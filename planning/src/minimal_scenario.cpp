#include "overstep/model/text.hpp"
#include "overstep/planning/minimal_scenario.hpp"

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

using overstep::model::editDistance;

struct Reader {
  std::string source;
  [[noreturn]] void fail(const YAML::Node& n, const std::string& key, const std::string& what) const {
    std::ostringstream os;
    os << source;
    if (n.Mark().line >= 0) os << ':' << n.Mark().line + 1 << ':' << n.Mark().column + 1;
    os << ": " << key << ": " << what;
    throw std::runtime_error(os.str());
  }
  double number(const YAML::Node& n, const std::string& key, double lo = -std::numeric_limits<double>::max(),
                double hi = std::numeric_limits<double>::max()) const {
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, key, "expected a number");
    }
    if (!std::isfinite(v) || v < lo || v > hi) {
      std::ostringstream os;
      os << "value " << v << " out of range [" << lo << ", " << hi << "]";
      fail(n, key, os.str());
    }
    return v;
  }
  std::vector<double> list(const YAML::Node& n, const std::string& key, std::size_t min_size,
                           std::size_t max_size) const {
    if (!n.IsSequence() || n.size() < min_size || n.size() > max_size) {
      fail(n, key, "expected a list of " + std::to_string(min_size) +
                       (max_size != min_size ? " to " + std::to_string(max_size) : std::string()) + " numbers");
    }
    std::vector<double> v;
    for (std::size_t i = 0; i < n.size(); ++i) v.push_back(number(n[i], key + "[" + std::to_string(i) + "]"));
    return v;
  }
  std::string string(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(n, key, "expected a string");
    return n.as<std::string>();
  }
  void unknown(const YAML::Node& keynode, const std::string& key, std::initializer_list<const char*> keys) const {
    std::string best;
    std::size_t bd = std::numeric_limits<std::size_t>::max();
    for (const char* k : keys) {
      const std::size_t d = editDistance(key, k);
      if (d < bd) bd = d, best = k;
    }
    fail(keynode, key, "unknown key (did you mean '" + best + "'?)");
  }
};

model::Vec3 xz(const std::vector<double>& v) {
  return v.size() == 2 ? model::Vec3(v[0], 0.0, v[1]) : model::Vec3(v[0], v[1], v[2]);
}

}  // namespace

MinimalScenarioConfig loadMinimalScenario(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot read the file");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ":" + std::to_string(e.mark.line + 1) + ":" +
                             std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
  Reader r{path};
  MinimalScenarioConfig c;
  c.source = path;
  if (!root.IsMap()) r.fail(root, "<root>", "expected a mapping");
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    const YAML::Node& v = kv.second;
    if (key == "robot") c.robot = r.string(v, key);
    else if (key == "task") c.task = r.string(v, key);
    else if (key == "w1") { auto l = r.list(v, key, 2, 2); c.w1 = {l[0], l[1]}; }
    else if (key == "w3") { auto l = r.list(v, key, 2, 2); c.w3 = {l[0], l[1]}; }
    else if (key == "w2_z") c.w2_z = r.number(v, key);
    else if (key == "p_reference") c.p_reference = r.number(v, key);
    else if (key == "p_unit") c.p_unit = r.number(v, key, 1e-9);
    else if (key == "p_bounds") { auto l = r.list(v, key, 2, 2); c.p_lower = l[0]; c.p_upper = l[1];
      if (!(c.p_lower < c.p_upper)) r.fail(v, key, "lower bound must be below the upper bound"); }
    else if (key == "times") { c.times = r.list(v, key, 3, 3);
      if (!(c.times[0] < c.times[1] && c.times[1] < c.times[2])) r.fail(v, key, "times must increase"); }
    else if (key == "dt") c.dt = r.number(v, key, 1e-5, 1.0);
    else if (key == "alpha") c.alpha = r.number(v, key, 0.0);
    else if (key == "drift_gain") c.drift_gain = r.number(v, key, 0.0);
    else if (key == "costs") c.costs = control::parseCostConfig(v, path);
    else if (key == "obstacles") {
      if (!v.IsSequence()) r.fail(v, key, "expected a list of SSVs");
      for (std::size_t i = 0; i < v.size(); ++i) {
        const std::string k = key + "[" + std::to_string(i) + "]";
        const YAML::Node& o = v[i];
        if (!o.IsMap()) r.fail(o, k, "expected {type, points, radius}");
        std::string type = "point";
        std::vector<model::Vec3> pts;
        double radius = -1.0;
        for (const auto& ov : o) {
          const std::string ok = ov.first.as<std::string>();
          if (ok == "type") type = r.string(ov.second, k + ".type");
          else if (ok == "points") {
            if (!ov.second.IsSequence()) r.fail(ov.second, k + ".points", "expected a list of points");
            for (std::size_t j = 0; j < ov.second.size(); ++j)
              pts.push_back(xz(r.list(ov.second[j], k + ".points[" + std::to_string(j) + "]", 2, 3)));
          } else if (ok == "radius") radius = r.number(ov.second, k + ".radius", 0.0);
          else r.unknown(ov.first, k + "." + ok, {"type", "points", "radius"});
        }
        if (radius < 0.0) r.fail(o, k + ".radius", "missing");
        if (type == "point" && pts.size() == 1) c.obstacles.push_back(model::Ssv::point(pts[0], radius));
        else if (type == "line" && pts.size() == 2) c.obstacles.push_back(model::Ssv::line(pts[0], pts[1], radius));
        else if (type == "triangle" && pts.size() == 3) c.obstacles.push_back(model::Ssv::triangle(pts[0], pts[1], pts[2], radius));
        else r.fail(o, k, "type '" + type + "' with " + std::to_string(pts.size()) + " points (point: 1, line: 2, triangle: 3)");
      }
    } else if (key == "optimizer") {
      if (!v.IsMap()) r.fail(v, key, "expected a mapping");
      for (const auto& ov : v) {
        const std::string ok = ov.first.as<std::string>();
        const std::string k = key + "." + ok;
        if (ok == "max_iterations") c.max_iterations = static_cast<int>(r.number(ov.second, k, 0, 1e7));
        else if (ok == "time_budget") c.time_budget = r.number(ov.second, k, 0.0);
        else if (ok == "tol") c.tol = r.number(ov.second, k, 0.0, 1.0);
        else if (ok == "initial_step") c.initial_step = r.number(ov.second, k, 1e-12);
        else if (ok == "p_step_scale") c.p_step_scale = r.number(ov.second, k, 1e-12);
        else r.unknown(ov.first, k, {"max_iterations", "time_budget", "tol", "initial_step", "p_step_scale"});
      }
    } else {
      r.unknown(kv.first, key, {"robot", "task", "w1", "w3", "w2_z", "p_reference", "p_unit", "p_bounds", "times",
                                "dt", "alpha", "drift_gain", "costs", "obstacles", "optimizer"});
    }
  }
  if (!(c.p_reference >= c.p_lower && c.p_reference <= c.p_upper)) {
    r.fail(root, "p_reference", "outside p_bounds");
  }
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
