#include "overstep/planning/humanoid_optimizer.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "overstep/control/angular_momentum_cost.hpp"
#include "overstep/model/binder.hpp"
#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/planning/zmp.hpp"

namespace overstep::planning {

using model::TaskSpec;

const char* stepParamName(StepParam p) {
  switch (p) {
    case StepParam::DzStep: return "dz_step";
    case StepParam::Dy: return "dy";
    case StepParam::HCog: return "h_cog";
  }
  return "?";
}

StepParam parseStepParam(const std::string& s) {
  if (s == "dz_step") return StepParam::DzStep;
  if (s == "dy") return StepParam::Dy;
  if (s == "h_cog") return StepParam::HCog;
  throw std::invalid_argument("unknown step parameter '" + s + "' (expected dz_step, dy or h_cog)");
}

double& stepParamRef(StepParameters& s, StepParam p) {
  switch (p) {
    case StepParam::DzStep: return s.dz_step;
    case StepParam::Dy: return s.dy;
    case StepParam::HCog: return s.h_cog;
  }
  return s.dz_step;
}

namespace {
/// Task i of w moved by its rows dx[0 .. size) (see applyTaskRows).
void applyTaskRow(const model::TaskSpace& tasks, int i, const double* dx, model::TaskPoint& tp) {
  switch (tasks.spec(i).kind) {
    case TaskSpec::Kind::FramePose:
      tp.position += Eigen::Map<const Eigen::Vector3d>(dx);
      tp.rotation = model::exp3(Eigen::Map<const Eigen::Vector3d>(dx + 3)) * tp.rotation;
      break;
    case TaskSpec::Kind::FrameOrientation:
      tp.rotation = model::exp3(Eigen::Map<const Eigen::Vector3d>(dx)) * tp.rotation;
      break;
    case TaskSpec::Kind::FramePosition:
    case TaskSpec::Kind::CenterOfMass: {
      const auto& ax = tasks.axes(i);
      for (std::size_t a = 0; a < ax.size(); ++a) tp.position[ax[a]] += dx[a];
      break;
    }
    case TaskSpec::Kind::JointCoordinate:
      tp.coordinate += dx[0];
      break;
  }
}
}  // namespace

void applyTaskRows(const model::TaskSpace& tasks, const CVecRef& dx, model::TaskValue& w) {
  for (int i = 0; i < tasks.taskCount(); ++i)
    applyTaskRow(tasks, i, dx.data() + tasks.range(i).start, w[static_cast<std::size_t>(i)]);
}

// ---------------------------------------------------------------------------------------------
PatternTrajectory::PatternTrajectory(const WalkingPatternGenerator& generator, const PatternRequest& request,
                                     const WalkingPattern& pattern, int step, std::vector<StepParam> params,
                                     const model::TaskSpace& tasks, double h)
    : gen_(&generator),
      tasks_(&tasks),
      request_(request),
      step_(step),
      params_(std::move(params)),
      h_(h),
      map_(PatternTaskMap::resolve(tasks)),
      m_(tasks.rows()),
      base_(pattern) {
  if (step < 0 || step >= static_cast<int>(request.steps.size()))
    throw std::invalid_argument("pattern trajectory: step " + std::to_string(step) + " is not in the request");
  if (!(h > 0.0)) throw std::invalid_argument("pattern trajectory: derivative step must be > 0");
  const int np = static_cast<int>(params_.size());
  p0_.resize(np);
  StepParameters& s = request_.steps[static_cast<std::size_t>(step)];
  for (int i = 0; i < np; ++i) p0_[i] = stepParamRef(s, params_[static_cast<std::size_t>(i)]);
  for (int i = 0; i < np; ++i) {
    Eigen::VectorXd p = p0_;
    p[i] += h_;
    plus_.push_back(gen_->generate(requestAt(p)));
    p[i] = p0_[i] - h_;
    minus_.push_back(gen_->generate(requestAt(p)));
  }
  const auto n = static_cast<std::size_t>(tasks.taskCount());
  wp_.resize(n);
  wm_.resize(n);
  wdp_.resize(m_);
  wdm_.resize(m_);
  row_.resize(m_);
}

PatternRequest PatternTrajectory::requestAt(const Eigen::VectorXd& p) const {
  PatternRequest r = request_;
  StepParameters& s = r.steps[static_cast<std::size_t>(step_)];
  for (std::size_t i = 0; i < params_.size(); ++i) stepParamRef(s, params_[i]) = p[static_cast<Eigen::Index>(i)];
  return r;
}

void PatternTrajectory::tabulate(double t0, double dt, int nodes) {
  if (!(dt > 0.0) || nodes < 1) throw std::invalid_argument("pattern trajectory: tabulation needs dt > 0 and nodes >= 1");
  grid_.clear();  // evaluate() below computes, never looks up
  const int np = static_cast<int>(params_.size());
  std::vector<Node> table(static_cast<std::size_t>(nodes));
  for (int k = 0; k < nodes; ++k) {
    Node& n = table[static_cast<std::size_t>(k)];
    n.w.resize(static_cast<std::size_t>(tasks_->taskCount()));
    n.wdot.resize(m_);
    n.dw_dp.resize(m_, np);
    n.dwdot_dp.resize(m_, np);
    evaluate(p0_, t0 + dt * k, n.w, n.wdot, n.dw_dp, n.dwdot_dp);
  }
  grid_ = std::move(table);
  grid_t0_ = t0;
  grid_dt_ = dt;
}

const PatternTrajectory::Node* PatternTrajectory::node(double t) const noexcept {
  if (grid_.empty()) return nullptr;
  const double x = (t - grid_t0_) / grid_dt_;
  if (!(x > -0.5)) return nullptr;
  const auto k = static_cast<std::size_t>(std::lround(x));
  if (k >= grid_.size()) return nullptr;
  // The model's node times are t0 + dt·k, the very expression tabulate() used.
  if (std::abs(t - (grid_t0_ + grid_dt_ * static_cast<double>(k))) > 1e-12) return nullptr;
  return &grid_[k];
}

void PatternTrajectory::evaluate(const CVecRef& p, double t, model::TaskValue& w, VecRef wdot, MatRef dw_dp,
                                 MatRef dwdot_dp) const {
  const int np = static_cast<int>(params_.size());
  if (const Node* n = node(t)) {
    w = n->w;  // same sizes: element copies, no allocation
    wdot = n->wdot;
    dw_dp = n->dw_dp;
    dwdot_dp = n->dwdot_dp;
  } else {
    base_.taskReference(t, *tasks_, map_, w, wdot);
    for (int i = 0; i < np; ++i) {
      plus_[static_cast<std::size_t>(i)].taskReference(t, *tasks_, map_, wp_, wdp_);
      minus_[static_cast<std::size_t>(i)].taskReference(t, *tasks_, map_, wm_, wdm_);
      model::taskError(*tasks_, wp_, wm_, row_);  // w(p0 + h) − w(p0 − h) in task rows
      dw_dp.col(i) = row_ / (2.0 * h_);
      dwdot_dp.col(i) = (wdp_ - wdm_) / (2.0 * h_);
    }
  }
  if (np == 0) return;
  bool moved = false;
  for (int i = 0; i < np; ++i) moved = moved || p[i] != p0_[i];
  if (!moved) return;
  // w(p) = w(p0) ⊕ ∂w/∂p (p − p0), task by task with fixed-size scratch (no shared workspace).
  for (int ti = 0; ti < tasks_->taskCount(); ++ti) {
    const auto r = tasks_->range(ti);
    Eigen::Matrix<double, 6, 1> dx = Eigen::Matrix<double, 6, 1>::Zero();
    for (int i = 0; i < np; ++i) dx.head(r.size) += (p[i] - p0_[i]) * dw_dp.col(i).segment(r.start, r.size);
    applyTaskRow(*tasks_, ti, dx.data(), w[static_cast<std::size_t>(ti)]);
  }
  for (int i = 0; i < np; ++i) wdot.noalias() += (p[i] - p0_[i]) * dwdot_dp.col(i);
}

double PatternTrajectory::linearisationError(const Eigen::VectorXd& p, double t0, double t1, double dt,
                                             Eigen::VectorXd* per_task) const {
  const WalkingPattern regen = gen_->generate(requestAt(p));
  const int nt = tasks_->taskCount();
  Eigen::VectorXd worst = Eigen::VectorXd::Zero(nt);
  model::TaskValue wl(static_cast<std::size_t>(nt)), wr(static_cast<std::size_t>(nt));
  Eigen::VectorXd wdl(m_), wdr(m_), e(m_);
  Eigen::MatrixXd a(m_, np()), b(m_, np());
  for (double t = t0; t <= t1 + 1e-12; t += dt) {
    evaluate(p, t, wl, wdl, a, b);
    regen.taskReference(t, *tasks_, map_, wr, wdr);
    model::taskError(*tasks_, wl, wr, e);
    for (int i = 0; i < nt; ++i) {
      const auto r = tasks_->range(i);
      worst[i] = std::max(worst[i], e.segment(r.start, r.size).cwiseAbs().maxCoeff());
    }
  }
  if (per_task) *per_task = worst;
  return nt > 0 ? worst.maxCoeff() : 0.0;
}

// ---------------------------------------------------------------------------------------------
void describe(model::Binder& b, StepOptimizerConfig& c) {
  b.string("method", c.method)
      .describe("Predictive optimisation of every step (paper Algorithm 1): loc (evaluation only),\n"
                "par (step parameters), nul (nullspace input u(t)), com (both).");
  b.strings("parameters", c.parameters).describe("Step parameters p of a walking step (dz_step, dy, h_cog; paper §5.2.1).");
  b.strings("step_over_parameters", c.step_over_parameters)
      .describe("Step parameters p of a step over an obstacle (paper Table 3: h_cog, dz_step).");
  b.number("dz_min", c.dz_min).range(0, 1).inUnit("m").describe("Lower bound of dz_step.");
  b.number("dz_max", c.dz_max).range(0, 1).inUnit("m").describe("Upper bound of dz_step.");
  b.number("dy_min", c.dy_min).range(0, 1).inUnit("m").describe("Lower bound of dy.");
  b.number("dy_max", c.dy_max).range(0, 1).inUnit("m").describe("Upper bound of dy.");
  b.number("h_cog_min", c.h_cog_min).range(0.3, 1.5).inUnit("m").describe("Lower bound of h_cog.");
  b.number("h_cog_max", c.h_cog_max).range(0.3, 1.5).inUnit("m").describe("Upper bound of h_cog.");
  b.number("p_scale", c.p_scale).range(1e-12, 1e3).describe("Diagonal scaling of the parameter direction.");
  b.integer("max_iterations", c.max_iterations).range(0, 1000).describe("Cap of the iterations per step.");
  b.number("tol", c.tol).range(0, 1).describe("Convergence tolerance on |ΔJ/J|.");
  b.number("initial_step", c.initial_step).range(1e-9, 1e6).describe("α_0 of the first line search.");
  b.number("derivative_step", c.derivative_step)
      .range(1e-6, 0.05)
      .inUnit("m")
      .describe("Step of the central differences of the regenerated pattern (∂w/∂p).");
  b.number("rollouts_per_iteration", c.rollouts_per_iteration)
      .range(1, 100)
      .describe("Expected line-search rollouts per iteration (estimate of the iteration count).");
  b.number("min_improvement", c.min_improvement)
      .range(0, 1)
      .describe("Relative decrease of the controller's integrated cost a candidate must achieve.");
  b.number("zmp_tolerance", c.zmp_tolerance)
      .range(0, 0.1)
      .inUnit("m")
      .describe("A candidate's predicted multi-body ZMP may leave the support polygon by at most this\n"
                "much more than the evaluated step's (else the evaluated step runs).");
  b.number("input_ramp", c.input_ramp)
      .range(0, 1)
      .inUnit("s")
      .describe("The optimised input correction fades in after the step's begin and out before its end\n"
                "over this time (0 at the first and last node: no velocity step at the boundaries).");
  b.integer("threads", c.threads)
      .range(1, 64)
      .describe("Workers of the optimiser's thread pool, the planner thread included (line-search\n"
                "rollouts and numeric p-gradient columns in parallel); 1: sequential.");
  b.string("p_gradient", c.p_gradient)
      .describe("Gradient of the step parameters: adjoint (with the nullspace gradient) or numeric\n"
                "(central differences, 2·np rollouts spread over the thread pool).");
}

StepOptimizerConfig parseStepOptimizerConfig(const YAML::Node& node, const std::string& source) {
  StepOptimizerConfig c;
  model::readInto(node, source, c, describe);
  return c;
}

// ---------------------------------------------------------------------------------------------
HumanoidStepOptimizer::HumanoidStepOptimizer(const model::Model& model, const model::TaskSpace& tasks,
                                             const control::FeedbackConfig& feedback,
                                             const EvaluationConfig& evaluation,
                                             const WalkingPatternGenerator& generator,
                                             const StepOptimizerConfig& config)
    : model_(&model),
      tasks_(&tasks),
      fb_(feedback),
      ev_(evaluation),
      gen_(&generator),
      cfg_(config),
      method_(parseMethod(config.method)) {
  for (const auto& s : cfg_.parameters) walk_params_.push_back(parseStepParam(s));
  for (const auto& s : cfg_.step_over_parameters) over_params_.push_back(parseStepParam(s));
  if (!(cfg_.dz_min <= cfg_.dz_max && cfg_.dy_min <= cfg_.dy_max && cfg_.h_cog_min <= cfg_.h_cog_max))
    throw std::invalid_argument("step optimiser: a lower bound exceeds its upper bound");
  if (cfg_.p_gradient == "adjoint") p_gradient_ = ParamGradient::Adjoint;
  else if (cfg_.p_gradient == "numeric") p_gradient_ = ParamGradient::FiniteDifference;
  else
    throw std::invalid_argument("step optimiser: unknown p_gradient '" + cfg_.p_gradient +
                                "' (expected adjoint or numeric)");
  if (cfg_.threads < 1) throw std::invalid_argument("step optimiser: threads must be >= 1");
}

std::vector<StepParam> HumanoidStepOptimizer::parametersFor(const StepParameters& s) const {
  return s.kind == StepKind::StepOver ? over_params_ : walk_params_;
}

HumanoidStepOptimizer::Problem HumanoidStepOptimizer::makeProblem(const PatternRequest& request,
                                                                  const WalkingPattern& pattern, int k,
                                                                  const Eigen::VectorXd& q0,
                                                                  const control::CostSet& costs, InputMode mode,
                                                                  std::shared_ptr<PatternTrajectory> trajectory) const {
  if (k < 0 || k >= static_cast<int>(pattern.timing().size()))
    throw std::invalid_argument("step optimiser: step " + std::to_string(k) + " is not in the pattern");
  Problem pb;
  pb.costs = std::make_unique<control::CostSet>(costs);
  if (fb_.angular_momentum > 0.0 && pb.costs->find(std::string(control::kAngularMomentumCost)) < 0) {
    const Eigen::Vector3d w(fb_.angular_momentum_axes[0], fb_.angular_momentum_axes[1], fb_.angular_momentum_axes[2]);
    pb.costs->add(std::make_unique<control::AngularMomentumCost>(*model_, w, fb_.angular_momentum));
  }
  const std::vector<StepParam> params = parametersFor(request.steps[static_cast<std::size_t>(k)]);
  pb.trajectory = trajectory ? std::move(trajectory)
                             : std::make_shared<PatternTrajectory>(*gen_, request, pattern, k, params, *tasks_,
                                                                   cfg_.derivative_step);
  control::ControlLawOptions law;
  law.alpha = fb_.alpha;
  law.drift_gain = fb_.task_drift_gain;
  law.damping.threshold = fb_.damping_threshold;
  law.damping.lambda_max = fb_.damping_lambda_max;
  pb.model = std::make_unique<KinematicModel>(*model_, *tasks_, *pb.trajectory, *pb.costs, law, mode);
  Eigen::VectorXd mask = Eigen::VectorXd::Ones(model_->nq());
  mask.head(model_->nBaseJoints()).setZero();  // u acts on the actuated joints
  pb.model->setInputMask(mask);
  const StepTiming& st = pattern.timing()[static_cast<std::size_t>(k)];
  ShootingProblem sp;
  sp.model = pb.model.get();
  sp.q0 = q0;
  sp.t0 = st.t_begin;
  sp.dt = ev_.integration_multiple * ev_.control_dt;
  sp.nodes = std::max(1, static_cast<int>(std::lround((st.t_end - st.t_begin) / sp.dt)));
  const int np = static_cast<int>(params.size());
  sp.bounds.lower.resize(np);
  sp.bounds.upper.resize(np);
  for (int i = 0; i < np; ++i) {
    switch (params[static_cast<std::size_t>(i)]) {
      case StepParam::DzStep: sp.bounds.lower[i] = cfg_.dz_min, sp.bounds.upper[i] = cfg_.dz_max; break;
      case StepParam::Dy: sp.bounds.lower[i] = cfg_.dy_min, sp.bounds.upper[i] = cfg_.dy_max; break;
      case StepParam::HCog: sp.bounds.lower[i] = cfg_.h_cog_min, sp.bounds.upper[i] = cfg_.h_cog_max; break;
    }
  }
  // The model evaluates w(p) only at its nodes: tabulate the pattern there once per trajectory
  // (1 + 2·np pattern evaluations per node saved in every rollout and gradient).
  if (!pb.trajectory->tabulated(sp.t0, sp.dt, sp.nodes)) pb.trajectory->tabulate(sp.t0, sp.dt, sp.nodes);
  pb.shooting = std::make_unique<Shooting>(sp);
  return pb;
}

namespace {
using Clock = std::chrono::steady_clock;
double secondsBetween(SteadyTime a, SteadyTime b) { return std::chrono::duration<double>(b - a).count(); }
}  // namespace

Eigen::VectorXd inputWindow(int nodes, double dt, double ramp) {
  Eigen::VectorXd w = Eigen::VectorXd::Ones(std::max(nodes, 0));
  for (int j = 0; j < nodes; ++j) {
    // Time from the nearer end node: the first and the last node (held to the step's end) get 0.
    const double d = dt * static_cast<double>(std::min(j, nodes - 1 - j));
    const double x = ramp > 0.0 ? std::clamp(d / ramp, 0.0, 1.0) : (d > 0.0 ? 1.0 : 0.0);
    w[j] = x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
  }
  return w;
}

int estimateIterations(double left, double gradient_seconds, double batch_seconds, double rollouts_per_iteration,
                       int workers, int cap) {
  cap = std::max(cap, 0);
  if (!(left < INFINITY)) return cap;
  const double per_iteration =
      gradient_seconds + std::ceil(rollouts_per_iteration / std::max(workers, 1)) * batch_seconds;
  if (!(per_iteration > 0.0)) return cap;
  if (!(left > 0.0)) return 0;
  return static_cast<int>(std::min<double>(cap, std::floor(left / per_iteration)));
}

double predictedZmpMargin(const model::Model& model, const WalkingPattern& pattern, const Trajectory& tr, double t0,
                          double dt) {
  model::Data data(model);
  PatternSample s;
  double worst = INFINITY;
  const auto N = tr.qdot.cols();
  for (Eigen::Index k = 1; k + 1 < N; ++k) {
    // q̇ at the node is f(q_k); its central difference over the neighbouring nodes is q̈.
    const Eigen::VectorXd a = (tr.qdot.col(k + 1) - tr.qdot.col(k - 1)) / (2.0 * dt);
    const model::Wrench w = model::contactWrench(model, data, tr.q.col(k), tr.qdot.col(k), a);
    const double t = t0 + dt * static_cast<double>(k);
    pattern.evaluate(t, s);
    model::Vec3 zmp;
    if (!model::zmpFromWrench(w, s.ground_z, zmp)) return -INFINITY;
    worst = std::min(worst, polygonMargin(pattern.supportPolygon(s), zmp.head<2>()));
  }
  return worst;
}

StepOptimization HumanoidStepOptimizer::optimise(PatternRequest& request, WalkingPattern& pattern, int k,
                                                 const Eigen::VectorXd& q0, const control::CostSet& costs,
                                                 const StepVerifier& verify, EvaluationVerdict& verdict,
                                                 Eigen::VectorXd& q_end, SteadyTime deadline,
                                                 const std::atomic<bool>* abort, double generation_estimate) const {
  const auto t_start = Clock::now();
  StepOptimization out;
  out.method = methodName(method_);
  out.cost_evaluated = verdict.metrics.integrated_L;
  out.cost_executed = out.cost_evaluated;
  out.budget = deadline == SteadyTime::max() ? INFINITY : std::max(0.0, secondsBetween(t_start, deadline));
  auto finish = [&](std::string why) {
    out.stop = std::move(why);
    out.seconds = secondsBetween(t_start, Clock::now());
    return out;
  };
  if (method_ == Method::Local) return finish("loc: the evaluated step");
  if (!verdict.feasible) return finish("the evaluated step is infeasible");
  if (k < 0 || k >= static_cast<int>(request.steps.size()) || k >= static_cast<int>(pattern.timing().size()))
    return finish("no such step");
  if (Clock::now() >= deadline || cfg_.max_iterations == 0) return finish("no time left");
  if (abort != nullptr && abort->load()) return finish("aborted");
  const bool do_u = method_ == Method::Nullspace || method_ == Method::Combined;
  const bool do_p = method_ == Method::Parameter || method_ == Method::Combined;

  // One model for every method: local control (Algorithm 1's q^0; par's model) plus, for nul /
  // com, the optimised input as a correction on top of it, u = u_loc(q) + δu(t), from δu_0 = 0.
  // Local control keeps acting on the state the robot really has, so the correction — faded in
  // and out at the step's ends (input_ramp) — leaves the input, and q̇, continuous at both
  // boundaries, whatever the step before or after runs and however far the executed start state
  // lies from the predicted one.
  // ∂w/∂p costs 2·np generations of the pattern: started only when they fit (a step whose budget
  // the evaluation used up would otherwise overrun it by them before the first check).
  const double derivatives_seconds =
      2.0 * static_cast<double>(parametersFor(request.steps[static_cast<std::size_t>(k)]).size()) * generation_estimate;
  if (deadline != SteadyTime::max() && derivatives_seconds > 0.0 && secondsBetween(Clock::now(), deadline) < derivatives_seconds)
    return finish("no time for the pattern's derivatives");
  const auto tp = Clock::now();
  Problem fb = makeProblem(request, pattern, k, q0, costs, InputMode::LocalFeedback);
  // One pattern generation (of the 2·np the trajectory made): the candidate needs one more.
  const double generation_seconds =
      secondsBetween(tp, Clock::now()) / std::max<std::size_t>(1, 2 * fb.trajectory->params().size());
  if (Clock::now() >= deadline) return finish("no time left after the pattern's derivatives");
  Shooting& sfb = *fb.shooting;
  const int N = sfb.nodes(), nq = sfb.nq();
  const PatternTrajectory& traj = *fb.trajectory;
  for (StepParam s : traj.params()) out.param_names.emplace_back(stepParamName(s));
  out.p0 = traj.p0();
  Eigen::VectorXd p = traj.p0();
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(nq, N);
  Trajectory tr = sfb.makeTrajectory();
  sfb.rollout(U, p, tr);
  out.predicted_before = tr.J;
  Shooting* sh = &sfb;
  // The pool's workers integrate on replicas of the same problem (own model workspace; the
  // trajectory's node table is shared read-only).
  const int workers = pool_ != nullptr ? std::min(pool_->size(), cfg_.threads) : 1;
  out.threads = workers;
  std::vector<Problem> replicas;
  ParallelShooting parallel;
  if (workers > 1 && pool_->size() == workers) {
    parallel.pool = pool_;
    parallel.replicas.push_back(sh);
    for (int w = 1; w < workers; ++w) {
      replicas.push_back(makeProblem(request, pattern, k, q0, costs, InputMode::LocalFeedback, fb.trajectory));
      parallel.replicas.push_back(replicas.back().shooting.get());
    }
  } else {
    out.threads = 1;
  }
  // Time management (§4.3.3): one rollout, one batch of parallel rollouts and one gradient
  // measured (with this step's obstacles and this machine's load), then the iterations that fit.
  Trajectory t0 = sh->makeTrajectory();
  const auto r0 = Clock::now();
  sh->rollout(U, p, t0);
  out.rollout_seconds = secondsBetween(r0, Clock::now());
  out.batch_seconds = out.rollout_seconds;
  if (parallel.pool != nullptr) {
    const auto b0 = Clock::now();
    parallel.pool->run(workers, [&](int, int worker) { parallel.replicas[static_cast<std::size_t>(worker)]->rolloutCost(U, p); });
    out.batch_seconds = secondsBetween(b0, Clock::now());
  }
  Eigen::MatrixXd gU;
  Eigen::VectorXd gp;
  const auto g0 = Clock::now();
  const bool adj_p = do_p && p_gradient_ == ParamGradient::Adjoint;
  if (do_u || adj_p) sh->adjointGradient(t0, do_u ? &gU : nullptr, adj_p ? &gp : nullptr);
  if (do_p && !adj_p) {
    // The numeric p-gradient: 2·np rollouts, i.e. 2·np / workers batches.
    const double columns = std::ceil(2.0 * static_cast<double>(p.size()) / workers);
    out.gradient_seconds = columns * out.batch_seconds;
  }
  out.gradient_seconds += secondsBetween(g0, Clock::now());
  // Reserve for the candidate: a pattern generation (p_opt) and the controller's integration of
  // the step (≈ a rollout), with a factor for the load.
  const double reserve = 1.5 * (generation_seconds + 2.0 * out.rollout_seconds);
  const double left = deadline == SteadyTime::max() ? INFINITY : secondsBetween(Clock::now(), deadline) - reserve;
  out.estimated_iterations = estimateIterations(left, out.gradient_seconds, out.batch_seconds,
                                                cfg_.rollouts_per_iteration, workers, cfg_.max_iterations);
  if (out.estimated_iterations == 0) return finish("no time for one iteration");
  if (abort != nullptr && abort->load()) return finish("aborted");

  CgOptions o;
  o.optimise_u = do_u;
  o.optimise_p = do_p;
  o.max_iterations = out.estimated_iterations;
  o.deadline = deadline == SteadyTime::max()
                   ? deadline
                   : deadline - std::chrono::duration_cast<SteadyTime::duration>(std::chrono::duration<double>(reserve));
  o.tol = cfg_.tol;
  o.initial_step = cfg_.initial_step;
  o.p_scale = Eigen::VectorXd::Constant(p.size(), cfg_.p_scale);
  o.p_gradient = p_gradient_;
  o.fd_step = 1e-5;  // [m]: w(p) is the linearised pattern, smooth in p
  o.abort = abort;
  o.on_iteration = on_iteration_;
  o.parallel = parallel.pool != nullptr ? &parallel : nullptr;
  if (do_u) o.u_scale = inputWindow(N, sh->dt(), cfg_.input_ramp);
  Trajectory best = sh->makeTrajectory();
  out.attempted = true;
  const CgReport rep = conjugateGradient(*sh, U, p, o, best);
  out.iterations = rep.iterations;
  out.rollouts = rep.rollouts + 2 + (parallel.pool != nullptr ? workers : 0);
  out.gradients = rep.gradients + 1;
  out.batches = rep.batches;
  out.cost_history = rep.cost_history;
  out.term_names = sh->termNames();
  out.term_history = rep.term_history;
  out.predicted_after = best.J;
  if (rep.iterations == 0) return finish(std::string("no accepted iterate (") + toString(rep.reason) + ")");

  // The candidate: the pattern regenerated at p_opt, u_opt (on the model's nodes) fed forward.
  WalkingPattern cand = pattern;
  PatternRequest creq = request;
  if (do_p) {
    creq = traj.requestAt(p);
    try {
      cand = gen_->generate(creq);
    } catch (const std::exception& e) {
      return finish(std::string("pattern at p_opt: ") + e.what());
    }
  }
  const StepTiming& st = cand.timing()[static_cast<std::size_t>(k)];
  if (do_u) {
    control::InputTrajectory ff;
    // The correction on the actuated joints (the controller applies α N (u_loc + u_opt), as the model).
    Eigen::MatrixXd nodes = best.u;
    const Eigen::VectorXd& mask = fb.model->inputMask();
    for (int c = 0; c < N; ++c) nodes.col(c) = nodes.col(c).cwiseProduct(mask);
    out.max_input = nodes.cwiseAbs().maxCoeff();
    ff.setNodes(sh->time(0), sh->dt(), nodes);
    cand.setFeedForward(std::move(ff), st.t_end);
  }
  // Balance: the optimised motion (arms, torso, p) moves the multi-body ZMP, which the cost does
  // not see. The candidate's predicted ZMP may not leave the support polygon further than the
  // evaluated step's (model rollouts of both, inverse dynamics at the nodes).
  out.zmp_margin_evaluated = predictedZmpMargin(*model_, pattern, tr, sh->time(0), sh->dt());
  out.zmp_margin_candidate = predictedZmpMargin(*model_, cand, best, sh->time(0), sh->dt());
  const std::string tail = std::string(toString(rep.reason));
  if (out.zmp_margin_candidate < std::min(out.zmp_margin_evaluated, 0.0) - cfg_.zmp_tolerance)
    return finish(tail + "; candidate's multi-body ZMP leaves the support polygon (margin " +
                  std::to_string(out.zmp_margin_candidate) + " m, evaluated step " +
                  std::to_string(out.zmp_margin_evaluated) + " m)");
  Eigen::VectorXd qv = q0;
  EvaluationVerdict v = verify(cand, st.t_begin, st.t_end, qv);
  out.cost_candidate = v.metrics.integrated_L;
  if (!v.feasible) return finish(tail + "; candidate infeasible (" + reasonsToString(v.reasons) + ")");
  if (!(v.metrics.integrated_L < out.cost_evaluated * (1.0 - cfg_.min_improvement)))
    return finish(tail + "; candidate not better on the controller");
  v.step = verdict.step;
  v.attempt = verdict.attempt;
  v.params = creq.steps[static_cast<std::size_t>(k)];
  verdict = std::move(v);
  request = std::move(creq);
  pattern = std::move(cand);
  q_end = qv;
  out.improved = true;
  out.cost_executed = out.cost_candidate;
  out.p = p;
  return finish(tail);
}

}  // namespace overstep::planning
