#include "overstep/planning/kinematic_evaluation.hpp"

#include "overstep/control/collision_costs.hpp"
#include "overstep/model/binder.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace overstep::planning {

// ---------------------------------------------------------------------------------------------
void patternReference(const WalkingPattern& pattern, double t, const model::TaskSpace& tasks,
                      const PatternTaskMap& map, control::ControlReference& ref) noexcept {
  PatternSample s;
  pattern.evaluate(t, s);
  WalkingPattern::taskReference(s, tasks, map, ref.w, ref.wdot);
  ref.has_u_opt = pattern.feedForwardAt(t, ref.u_opt);  // u_opt of an optimised step (eq. 29)
  ref.swing_task = -1;
  ref.swing_phase = 0.0;
  ref.has_cop = true;
  ref.cop = s.cop_ref;
  ref.contact = {s.left.in_contact, s.right.in_contact};
  ref.support_z = {pattern.supportHeight(t, Foot::Left), pattern.supportHeight(t, Foot::Right)};
  if (s.phase == ContactPhase::LeftSupport) ref.swing_task = map.right_foot;
  else if (s.phase == ContactPhase::RightSupport) ref.swing_task = map.left_foot;
  const auto& timing = pattern.timing();
  if (ref.swing_task >= 0 && s.step >= 0 && s.step < static_cast<int>(timing.size())) {
    const StepTiming& st = timing[static_cast<std::size_t>(s.step)];
    const double span = st.t_end - st.t_liftoff;
    ref.swing_phase = span > 0.0 ? std::clamp((t - st.t_liftoff) / span, 0.0, 1.0) : 1.0;
  }
}

PatternReferenceSource::PatternReferenceSource(std::shared_ptr<const WalkingPattern> pattern,
                                               const model::TaskSpace& tasks)
    : pattern_(std::move(pattern)), tasks_(&tasks), map_(PatternTaskMap::resolve(tasks)) {
  if (!pattern_) throw std::invalid_argument("pattern reference: no pattern");
}

bool PatternReferenceSource::reference(double t, control::ControlReference& ref) noexcept {
  patternReference(*pattern_, std::min(t, pattern_->duration()), *tasks_, map_, ref);
  return true;
}

// ---------------------------------------------------------------------------------------------
void describe(model::Binder& b, EvaluationConfig& c) {
  b.integer("integration_multiple", c.integration_multiple)
      .range(1, 100)
      .describe("Integration step of the predictive model as a multiple of control_dt (paper: 6).");
  b.number("control_dt", c.control_dt).range(1e-5, 0.1).inUnit("s").describe("Control period.");
  b.number("min_joint_margin", c.min_joint_margin).range(0, 1).inUnit("rad").describe("Required distance to every joint limit.");
  b.number("max_velocity_ratio", c.max_velocity_ratio).range(0, 10).describe("Largest |q̇| / q̇_max.");
  b.number("min_self_distance", c.min_self_distance).range(-1, 1).inUnit("m").describe("Self-collision distances must exceed this.");
  b.number("min_obstacle_distance", c.min_obstacle_distance)
      .range(-1, 1)
      .inUnit("m")
      .describe("Obstacle distances must exceed this.");
  b.number("max_task_error", c.max_task_error)
      .range(0, 1)
      .inUnit("m")
      .describe("Largest task error of the position rows at the coarse integration step.");
  b.number("max_rca_offset", c.max_rca_offset)
      .range(0, 1)
      .inUnit("m")
      .describe("A step whose |x_RCA| exceeds this relies on RCA too much.");
  b.integer("max_attempts", c.max_attempts).range(1, 100).describe("Evaluations per step (the first one included).");
  b.number("time_budget", c.time_budget).range(-1, 100).inUnit("s").describe("Wall clock per step; <= 0: the step's T_step.");
  b.number("dz_increment", c.dz_increment).range(0, 1).inUnit("m").describe("Re-initialisation: raise the swing.");
  b.number("dz_max", c.dz_max).range(0, 1).inUnit("m").describe("Largest swing raise.");
  b.number("dy_increment", c.dy_increment).range(0, 1).inUnit("m").describe("Re-initialisation: wider lateral swing.");
  b.number("foothold_shift", c.foothold_shift).range(0, 1).inUnit("m").describe("Re-initialisation: move the foothold along the step.");
  b.number("shorten_factor", c.shorten_factor).range(0.1, 1).describe("Kept for configurations; footholds are not shortened.");
  b.number("h_cog_decrement", c.h_cog_decrement)
      .range(0, 0.2)
      .inUnit("m")
      .describe("Re-initialisation after limit or tracking problems: lower the CoM.");
  b.number("h_cog_min", c.h_cog_min).range(0.3, 1.5).inUnit("m").describe("Lowest CoM height.");
  b.number("h_cog_max", c.h_cog_max)
      .range(0.3, 1.5)
      .inUnit("m")
      .describe("Highest CoM height: re-initialisation raises the CoM instead of lowering it when the joint\n"
                "at its limit folds further with a lower CoM (a stance leg left on a higher surface).");
  b.number("t_step_increment", c.t_step_increment)
      .range(0, 2)
      .inUnit("s")
      .describe("Re-initialisation after velocity problems: a slower step.");
  b.number("t_step_max", c.t_step_max).range(0.1, 10).inUnit("s").describe("Slowest step re-initialisation may choose.");
}

EvaluationConfig parseEvaluationConfig(const YAML::Node& node, const std::string& source) {
  EvaluationConfig c;
  model::readInto(node, source, c, describe);
  return c;
}

std::string reasonsToString(std::uint32_t r) {
  if (r == 0) return "feasible";
  static const std::pair<std::uint32_t, const char*> names[] = {
      {kJointLimit, "joint_limit"},         {kVelocityLimit, "velocity_limit"},
      {kSelfCollision, "self_collision"},   {kObstacleCollision, "obstacle_collision"},
      {kTaskError, "task_error"},           {kRcaActivity, "rca_activity"},
      {kControllerFailure, "controller_failure"}, {kPatternError, "pattern_error"}};
  std::string s;
  for (const auto& [bit, name] : names)
    if (r & bit) s += (s.empty() ? "" : ",") + std::string(name);
  return s;
}

void StepMetrics::reset(int terms) {
  *this = StepMetrics{};
  integrated_terms.setZero(terms);
}

void StepMetrics::add(const control::ControlDiagnostics& d, double dt) {
  ++samples;
  if (!d.ok) controller_ok = false;
  if (d.joint_margin < min_joint_margin) {
    min_joint_margin = d.joint_margin;
    min_margin_joint = d.joint_margin_index;
  }
  if (d.max_velocity_ratio > max_velocity_ratio) {
    max_velocity_ratio = d.max_velocity_ratio;
    max_velocity_joint = d.max_velocity_index;
  }
  min_self_distance = std::min(min_self_distance, d.min_self_distance);
  min_obstacle_distance = std::min(min_obstacle_distance, d.min_obstacle_distance);
  max_task_error = std::max(max_task_error, d.task_error_position);
  const double r = d.x_rca.norm();
  if (r > max_rca_offset) {
    max_rca_offset = r;
    rca_at_max = d.x_rca;
  }
  integrated_L += d.L_y * dt;
  max_L = std::max(max_L, d.L_y);
  if (integrated_terms.size() == d.terms.size()) integrated_terms.noalias() += dt * d.terms;
}

// ---------------------------------------------------------------------------------------------
KinematicEvaluator::KinematicEvaluator(const model::Model& model, const model::TaskSpace& tasks,
                                       const control::CostSet& costs, const control::FeedbackConfig& feedback,
                                       const WalkingPatternGenerator& generator, const EvaluationConfig& config)
    : model_(&model),
      tasks_(&tasks),
      gen_(&generator),
      cfg_(config),
      fc_(model, tasks, costs, feedback),
      map_(PatternTaskMap::resolve(tasks)),
      ref_(fc_.makeReference()),
      obstacles_(control::obstacleDistances(fc_.costs())) {
  if (cfg_.integration_multiple < 1 || !(cfg_.control_dt > 0.0) || cfg_.max_attempts < 1)
    throw std::invalid_argument("kinematic evaluation: integration_multiple >= 1, control_dt > 0, max_attempts >= 1");
}

StepMetrics KinematicEvaluator::integrate(const WalkingPattern& pattern, double t0, double t1, Eigen::VectorXd& q) {
  const auto w0 = std::chrono::steady_clock::now();
  StepMetrics m;
  m.reset(static_cast<int>(fc_.termNames().size()));
  m.t_begin = t0;
  m.t_end = t1;
  fc_.reset(q);
  const double h = cfg_.integration_multiple * cfg_.control_dt;
  const double settle = t0 + 3.0 * h;  // a re-initialised pattern may start a few mm off: let K_w settle
  double t = t0;
  while (t < t1 - 1e-12) {
    const double dt = std::min(h, t1 - t);
    patternReference(pattern, t, *tasks_, map_, ref_);
    const bool ok = fc_.step(ref_, nullptr, dt);
    if (!ok) m.controller_ok = false;
    const double err_before = m.max_task_error;
    const double nearest_before = m.min_obstacle_distance;
    const double margin_before = m.min_joint_margin;
    m.add(fc_.diagnostics(), dt);
    if (m.min_joint_margin < margin_before && m.min_margin_joint >= 0) m.margin_com_rate = marginComRate(m.min_margin_joint);
    if (obstacles_ && m.min_obstacle_distance < nearest_before) {
      // The distances of the cycle's diagnostics are those of the obstacle term's last evaluation.
      const control::ObstacleDistances::Nearest& n = obstacles_->lastNearest();
      m.min_obstacle_link = n.link;
      m.min_obstacle_id = n.link >= 0 ? static_cast<std::int64_t>(n.obstacle_id) : -1;
    }
    if (t < settle) m.max_task_error = err_before;  // transient at the step's start
    t += dt;
  }
  q = fc_.q();
  m.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  return m;
}

double KinematicEvaluator::marginComRate(int j) {
  if (map_.com < 0 || j < 0 || j >= model_->nq()) return 0.0;
  const auto& axes = tasks_->axes(map_.com);
  int row = -1;
  for (std::size_t i = 0; i < axes.size(); ++i)
    if (axes[i] == 2) row = tasks_->range(map_.com).start + static_cast<int>(i);
  if (row < 0) return 0.0;
  // The joint's velocity per unit CoM-height velocity with every other task held (J_w#'s column;
  // update() ran at this cycle's start), towards its nearer limit's margin.
  const double dq = fc_.law().Jpinv()(j, row);
  const Eigen::VectorXd& q = fc_.q();
  const bool near_lower = q[j] - model_->qLower()[j] < model_->qUpper()[j] - q[j];
  return near_lower ? dq : -dq;
}

Eigen::VectorXd KinematicEvaluator::initialPosture(const WalkingPattern& pattern, double t,
                                                   const Eigen::VectorXd& q_guess, double duration) {
  fc_.reset(q_guess);
  patternReference(pattern, t, *tasks_, map_, ref_);
  ref_.wdot.setZero();
  ref_.swing_task = -1;
  const int n = static_cast<int>(std::ceil(duration / cfg_.control_dt));
  for (int i = 0; i < n; ++i) fc_.step(ref_, nullptr, cfg_.control_dt);
  return fc_.q();
}

std::uint32_t KinematicEvaluator::judge(const StepMetrics& m) const {
  std::uint32_t r = 0;
  if (!m.controller_ok) r |= kControllerFailure;
  if (m.min_joint_margin < cfg_.min_joint_margin) r |= kJointLimit;
  if (m.max_velocity_ratio > cfg_.max_velocity_ratio) r |= kVelocityLimit;
  if (m.min_self_distance <= cfg_.min_self_distance) r |= kSelfCollision;
  if (m.min_obstacle_distance <= cfg_.min_obstacle_distance) r |= kObstacleCollision;
  if (m.max_task_error > cfg_.max_task_error) r |= kTaskError;
  if (m.max_rca_offset > cfg_.max_rca_offset) r |= kRcaActivity;
  return r;
}

std::string KinematicEvaluator::reinitialise(StepParameters& p, const Foothold& from, std::uint32_t reasons,
                                             const StepMetrics& m) const {
  std::ostringstream os;
  os.precision(3);
  Eigen::Vector2d dir = (p.target.position - from.position).head<2>();
  if (dir.norm() < 1e-6) dir = Eigen::Vector2d(std::cos(p.target.yaw), std::sin(p.target.yaw));
  dir.normalize();
  const Eigen::Vector2d outward = side(p.target.foot) * Eigen::Vector2d(-dir.y(), dir.x());
  // A joint at its limit that a higher CoM moves away from it (a stance leg folded on a higher
  // surface: its ankle at the dorsiflexion limit) needs the CoM raised: a lower CoM folds it
  // further, and a slower step does not unfold it (the velocities it reaches come from the fold).
  const bool raise = (reasons & kJointLimit) && m.margin_com_rate > 0.0;
  if (raise && !(reasons & (kObstacleCollision | kSelfCollision | kRcaActivity)) &&
      p.h_cog + cfg_.h_cog_decrement <= cfg_.h_cog_max + 1e-9) {
    const double old = p.h_cog;
    p.h_cog += cfg_.h_cog_decrement;
    os << "h_cog " << old << " -> " << p.h_cog << " (" << reasonsToString(reasons) << ": the limiting joint unfolds upwards)";
    return os.str();
  }
  if ((reasons & kVelocityLimit) && !(reasons & (kObstacleCollision | kSelfCollision | kRcaActivity)) &&
      p.t_step + 1e-9 < cfg_.t_step_max) {
    // Too fast and nothing in the way: a slower step (a lower CoM would not reduce the speed).
    const double old = p.t_step;
    p.t_step = std::min(cfg_.t_step_max, p.t_step + cfg_.t_step_increment);
    os << "t_step " << old << " -> " << p.t_step << " (velocity_limit)";
    return os.str();
  }
  if (reasons & (kObstacleCollision | kSelfCollision | kRcaActivity)) {
    // The swing foot was displaced by -x_RCA from its ideal path: that direction says which
    // parameter limits the motion (paper §4.3.1).
    const Eigen::Vector3d disp = -m.rca_at_max;
    const double d_sag = disp.head<2>().dot(dir), d_lat = disp.head<2>().dot(outward), d_z = disp.z();
    const bool no_hint = disp.norm() < 1e-6;
    if ((no_hint || d_z >= std::max(std::abs(d_sag), std::abs(d_lat))) && !(reasons & kSelfCollision) &&
        p.dz_step + 1e-9 < cfg_.dz_max) {
      const double old = p.dz_step;
      p.dz_step = std::min(cfg_.dz_max, p.dz_step + cfg_.dz_increment);
      os << "dz_step " << old << " -> " << p.dz_step << (no_hint ? " (collision)" : " (x_RCA upwards)");
      return os.str();
    }
    if ((reasons & kSelfCollision) || std::abs(d_lat) >= std::abs(d_sag)) {
      const double old = p.dy;
      const double sign = (reasons & kSelfCollision) || d_lat > 0.0 ? 1.0 : -1.0;
      p.dy = std::max(0.0, p.dy + sign * cfg_.dy_increment);
      if (p.dy != old) {
        os << "dy " << old << " -> " << p.dy << " (x_RCA lateral)";
        return os.str();
      }
    }
    const double s = d_sag >= 0.0 ? 1.0 : -1.0;
    p.target.position.head<2>() += s * cfg_.foothold_shift * dir;
    os << "foothold moved " << s * cfg_.foothold_shift << " m along the step (x_RCA sagittal)";
    return os.str();
  }
  if (!raise && (reasons & (kJointLimit | kTaskError)) && p.h_cog - cfg_.h_cog_decrement >= cfg_.h_cog_min - 1e-9) {
    // Out of reach (a stretched knee, a limit): a lower CoM gives the legs room.
    const double old = p.h_cog;
    p.h_cog -= cfg_.h_cog_decrement;
    os << "h_cog " << old << " -> " << p.h_cog << " (" << reasonsToString(reasons) << ")";
    return os.str();
  }
  if ((reasons & (kVelocityLimit | kJointLimit | kTaskError)) && p.t_step + 1e-9 < cfg_.t_step_max) {
    const double old = p.t_step;
    p.t_step = std::min(cfg_.t_step_max, p.t_step + cfg_.t_step_increment);
    os << "t_step " << old << " -> " << p.t_step;
    return os.str();
  }
  return "";
}

// After a step down the stance foot is left on the higher surface, and its leg carries the body
// on through the next double support until that foot lifts off: how far it folds there depends on
// this step's CoM height (the next step starts from it), so its joint margins are judged with this
// step (the stance ankle of a 12 cm step down reached its dorsiflexion limit in the next step's
// double support, where no parameter of that step could help any more). (Tried, issue 12: judging
// the next step also at the slower step time its velocity re-initialisations reach. On platform
// the slower next step of the step down's horizon folds that ankle less, not more (5.4 → 9.8 mrad
// at 1.055 → 1.355 s), and the step that fails is the one replanned after the step down, from its
// continuation (0.7 s, r_knee 1.68× → slowed to 1.2 s, r_ankle_pitch 17.5 → 4.2 mrad), which this
// look-ahead never sees; the extra pattern and integration made the step down late under
// --realtime. Not kept.)
void KinematicEvaluator::lookAhead(const PatternRequest& request, const WalkingPattern& pattern, int k,
                                   const Eigen::VectorXd& q_end, StepMetrics& m) {
  const auto& timing = pattern.timing();
  if (k + 1 >= static_cast<int>(timing.size()) || k + 1 >= static_cast<int>(request.steps.size())) return;
  const StepParameters& step = request.steps[static_cast<std::size_t>(k)];
  const Foot stance = other(step.target.foot);
  Foothold held = request.start.of(stance);
  for (int j = 0; j < k; ++j)
    if (request.steps[static_cast<std::size_t>(j)].target.foot == stance) held = request.steps[static_cast<std::size_t>(j)].target;
  if (held.position.z() - step.target.position.z() <= gen_->config().foothold.height_tolerance) return;
  const StepTiming& next = timing[static_cast<std::size_t>(k + 1)];
  if (request.steps[static_cast<std::size_t>(k + 1)].target.foot != stance) return;  // (the stance foot steps next)
  Eigen::VectorXd q = q_end;
  const StepMetrics after = integrate(pattern, next.t_begin, next.t_liftoff, q);
  if (after.min_joint_margin < m.min_joint_margin) {
    m.min_joint_margin = after.min_joint_margin;
    m.min_margin_joint = after.min_margin_joint;
    m.margin_com_rate = after.margin_com_rate;
  }
}

void shiftLaterSteps(PatternRequest& request, std::size_t k, const Eigen::Vector2d& d) {
  if (d.squaredNorm() == 0.0) return;
  for (std::size_t j = k + 1; j < request.steps.size(); ++j) request.steps[j].target.position.head<2>() += d;
}

StepEvaluation KinematicEvaluator::evaluateStep(PatternRequest& request, WalkingPattern& pattern, int k,
                                                const Eigen::VectorXd& q0) {
  StepEvaluation out;
  const auto w0 = std::chrono::steady_clock::now();
  if (k < 0 || k >= static_cast<int>(request.steps.size()) || k >= static_cast<int>(pattern.timing().size())) {
    EvaluationVerdict v;
    v.step = k;
    v.reasons = kPatternError;
    out.verdicts.push_back(v);
    out.q_end = q0;
    return out;
  }
  const double budget = cfg_.time_budget > 0.0 ? cfg_.time_budget : request.steps[static_cast<std::size_t>(k)].t_step;
  for (int attempt = 0; attempt < cfg_.max_attempts; ++attempt) {
    const StepTiming& st = pattern.timing()[static_cast<std::size_t>(k)];
    Eigen::VectorXd q = q0;
    EvaluationVerdict v;
    v.step = k;
    v.attempt = attempt;
    v.params = request.steps[static_cast<std::size_t>(k)];
    v.metrics = integrate(pattern, st.t_begin, st.t_end, q);
    lookAhead(request, pattern, k, q, v.metrics);
    v.reasons = judge(v.metrics);
    v.feasible = v.reasons == 0;
    if (v.feasible) {
      out.feasible = true;
      out.q_end = q;
      out.verdicts.push_back(std::move(v));
      break;
    }
    out.q_end = q;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    if (attempt + 1 >= cfg_.max_attempts) {
      out.verdicts.push_back(std::move(v));
      break;
    }
    if (elapsed > budget) {
      out.budget_exceeded = true;
      out.verdicts.push_back(std::move(v));
      break;
    }
    // The swing foot's previous foothold.
    const Foot foot = request.steps[static_cast<std::size_t>(k)].target.foot;
    Foothold from = request.start.of(foot);
    for (int j = 0; j < k; ++j)
      if (request.steps[static_cast<std::size_t>(j)].target.foot == foot) from = request.steps[static_cast<std::size_t>(j)].target;
    StepParameters& p = request.steps[static_cast<std::size_t>(k)];
    const StepParameters before = p;
    v.reinit = reinitialise(p, from, v.reasons, v.metrics);
    const bool changed = !v.reinit.empty();
    out.verdicts.push_back(std::move(v));
    if (!changed) break;
    // A moved foothold moves the steps after it by the same amount: the plan's later footholds
    // were placed relative to it (step lengths and widths are kept).
    const Eigen::Vector2d moved = p.target.position.head<2>() - before.target.position.head<2>();
    shiftLaterSteps(request, static_cast<std::size_t>(k), moved);
    try {
      pattern = gen_->generate(request);
    } catch (const std::exception&) {
      shiftLaterSteps(request, static_cast<std::size_t>(k), -moved);
      p = before;
      pattern = gen_->generate(request);
      EvaluationVerdict e;
      e.step = k;
      e.attempt = attempt + 1;
      e.reasons = kPatternError;
      e.params = p;
      out.verdicts.push_back(e);
      break;
    }
  }
  out.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  return out;
}

}  // namespace overstep::planning
