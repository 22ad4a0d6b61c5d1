#include "overstep/planning/zmp.hpp"

#include "overstep/model/polygon.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "overstep/control/control_law.hpp"
#include "overstep/model/dynamics.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"

namespace overstep::planning {

double polygonMargin(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  return model::polygonMargin(poly, p);
}

ZmpReport checkZmp(const WalkingPattern& pattern, const model::Model& model, const model::TaskSpace& tasks,
                   const ZmpCheckOptions& opt, const Eigen::VectorXd& q0) {
  ZmpReport rep;
  const auto& cfg = pattern.config();
  const double dt = opt.dt > 0.0 ? opt.dt : pattern.controlDt();
  rep.required_margin = opt.margin >= 0.0 ? opt.margin : cfg.pattern.zmp_margin;
  const double kw = opt.drift_gain >= 0.0 ? opt.drift_gain : cfg.pattern.ik_drift_gain;
  if (tasks.nq() != model.nq()) throw std::invalid_argument("checkZmp: task space and model sizes differ");
  const PatternTaskMap map = PatternTaskMap::resolve(tasks, opt.task_names);
  const int nq = model.nq();
  Eigen::VectorXd q = q0.size() == nq ? q0 : model.qComfort();
  if (q.size() != nq) q = Eigen::VectorXd::Zero(nq);

  model::TaskValue w(static_cast<std::size_t>(tasks.taskCount()));
  Eigen::VectorXd wdot = Eigen::VectorXd::Zero(tasks.rows());
  Eigen::VectorXd zero_w = Eigen::VectorXd::Zero(tasks.rows());
  Eigen::VectorXd u = Eigen::VectorXd::Zero(nq), qdot(nq), qdot_prev(nq), qdot_prev2(nq), q_prev(nq), a(nq);

  // Place the robot on w_id(0): Newton iterations q += J# e.
  {
    control::ControlLawOptions lo;
    lo.alpha = 0.0;
    lo.drift_gain = 1.0;
    control::ControlLaw newton(model, tasks, lo);
    pattern.taskReference(0.0, tasks, map, w, wdot);
    for (int it = 0; it < opt.initial_iterations; ++it) {
      newton.update(q);
      newton.setTaskReference(w, zero_w);
      if (newton.taskError().lpNorm<Eigen::Infinity>() < 1e-10) break;
      newton.velocity(u, qdot);
      q += qdot;
    }
    newton.update(q);
    newton.setTaskReference(w, zero_w);
    rep.initial_task_error = newton.taskError().lpNorm<Eigen::Infinity>();
  }

  control::ControlLawOptions lo;
  lo.alpha = 0.0;
  lo.drift_gain = kw;
  control::ControlLaw law(model, tasks, lo);
  control::FeedbackController* fc = opt.controller;
  control::ControlReference ref;
  if (fc) {
    ref = fc->makeReference();
    fc->reset(q);
  }
  model::Data dyn(model);
  const int n = static_cast<int>(std::floor(pattern.duration() / dt + 1e-9)) + 1;
  if (opt.record_stride > 0) rep.trace.reserve(static_cast<std::size_t>(n / opt.record_stride + 2));
  if (opt.record_error) {
    rep.error.reserve(static_cast<std::size_t>(n));
    rep.error_dt = dt;
  }
  PatternSample s, s_prev;
  double err_sum = 0.0;
  rep.min_margin = std::numeric_limits<double>::infinity();
  // Rows of position tasks (for the tracking error).
  std::vector<int> pos_rows;
  for (int i = 0; i < tasks.taskCount(); ++i) {
    const auto r = tasks.range(i);
    const auto k = tasks.spec(i).kind;
    if (k == model::TaskSpec::Kind::FramePose) for (int j = 0; j < 3; ++j) pos_rows.push_back(r.start + j);
    if (k == model::TaskSpec::Kind::FramePosition || k == model::TaskSpec::Kind::CenterOfMass)
      for (int j = 0; j < r.size; ++j) pos_rows.push_back(r.start + j);
  }
  for (int k = 0; k < n; ++k) {
    const double t = k * dt;
    pattern.evaluate(t, s);
    if (fc) {
      // The controller's cycle from q: q̇ and the next q are its own.
      patternReference(pattern, t, tasks, map, ref);
      fc->step(ref, nullptr, dt);
      qdot = fc->qdot();
      const auto& d = fc->diagnostics();
      if (d.pinv.damped) rep.ik_damped = true;
      rep.max_task_error = std::max(rep.max_task_error, d.task_error_position);
    } else {
      WalkingPattern::taskReference(s, tasks, map, w, wdot);
      const auto& info = law.update(q);
      if (info.damped) rep.ik_damped = true;
      law.setTaskReference(w, wdot);
      for (int r : pos_rows) rep.max_task_error = std::max(rep.max_task_error, std::abs(law.taskError()[r]));
      law.velocity(u, qdot);
    }
    if (!qdot.allFinite()) {
      rep.message = "IK diverged at t = " + std::to_string(t);
      rep.feasible = false;
      return rep;
    }
    // ZMP of the previous sample with a central-difference acceleration.
    if (k >= 2) {
      a = (qdot - qdot_prev2) / (2.0 * dt);
      const model::Wrench wr = model::contactWrench(model, dyn, q_prev, qdot_prev, a);
      Eigen::Vector3d zmp;
      ++rep.samples;
      if (!model::zmpFromWrench(wr, s_prev.ground_z, zmp)) {
        if (opt.record_error) rep.error.emplace_back(0.0, 0.0);
        ++rep.outside;
        rep.min_margin = -std::numeric_limits<double>::infinity();
        rep.t_min_margin = s_prev.t;
      } else {
        const auto poly = pattern.supportPolygon(s_prev);
        const double m = polygonMargin(poly, zmp.head<2>());
        if (m < rep.min_margin) {
          rep.min_margin = m;
          rep.t_min_margin = s_prev.t;
        }
        if (m < rep.required_margin) ++rep.outside;
        const double e = (zmp.head<2>() - s_prev.cop_ref).norm();
        if (opt.record_error) rep.error.push_back(zmp.head<2>() - s_prev.cop_ref);
        rep.max_error = std::max(rep.max_error, e);
        err_sum += e * e;
        rep.max_error_model = std::max(rep.max_error_model, (zmp.head<2>() - s_prev.zmp_model).norm());
        if (opt.record_stride > 0 && rep.samples % opt.record_stride == 0) {
          ZmpSample zs;
          zs.t = s_prev.t;
          zs.zmp = zmp.head<2>();
          zs.cop_ref = s_prev.cop_ref;
          zs.zmp_model = s_prev.zmp_model;
          zs.margin = m;
          zs.phase = s_prev.phase;
          zs.com = model::centerOfMass(model, dyn);
          rep.trace.push_back(zs);
        }
      }
    }
    qdot_prev2 = qdot_prev;
    qdot_prev = qdot;
    q_prev = q;
    s_prev = s;
    if (fc) q = fc->q();
    else q += qdot * dt;
  }
  rep.rms_error = rep.samples > 0 ? std::sqrt(err_sum / rep.samples) : 0.0;
  rep.q_final = q;
  rep.feasible = rep.samples > 0 && rep.outside == 0;
  rep.message = rep.feasible ? "multi-body ZMP inside the support polygon" :
                               std::to_string(rep.outside) + " of " + std::to_string(rep.samples) +
                                   " samples with the ZMP closer than the margin to the support polygon edge";
  return rep;
}

ZmpFeedbackResult generateWithZmpFeedback(const WalkingPatternGenerator& gen, const PatternRequest& request,
                                          const model::Model& model, const model::TaskSpace& tasks,
                                          const ZmpFeedbackOptions& opt, const Eigen::VectorXd& q0) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const auto& pc = gen.config().pattern;
  const int passes = opt.iterations >= 0 ? opt.iterations : pc.zmp_feedback_iterations;
  const double gain = opt.gain >= 0.0 ? opt.gain : pc.zmp_feedback_gain;
  const double pass_dt = opt.dt >= 0.0 ? opt.dt : pc.zmp_feedback_dt;
  ZmpFeedbackResult res;
  PatternRequest req = request;
  res.pattern = gen.generate(req);
  ZmpCheckOptions po = opt.check;
  po.record_error = true;
  po.record_stride = 0;
  if (pass_dt > 0.0) po.dt = pass_dt;
  const double h = gen.modelDt();
  for (int pass = 0; pass < passes; ++pass) {
    const ZmpReport r = checkZmp(res.pattern, model, tasks, po, q0);
    res.pass_rms.push_back(r.rms_error);
    res.pass_max.push_back(r.max_error);
    res.pass_margin.push_back(r.min_margin);
    if (r.error.empty() || r.max_error < 1e-3) break;
    // Error at the model nodes t_i = i h: mean of the IK samples within h/2 of t_i.
    const std::size_t nodes = static_cast<std::size_t>(std::ceil(res.pattern.duration() / h)) + 1;
    if (req.zmp_offset.size() < nodes) req.zmp_offset.resize(nodes, Eigen::Vector2d::Zero());
    std::vector<Eigen::Vector2d> sum(nodes, Eigen::Vector2d::Zero());
    std::vector<int> cnt(nodes, 0);
    for (std::size_t j = 0; j < r.error.size(); ++j) {
      const double t = static_cast<double>(j + 1) * r.error_dt;
      const auto i = static_cast<std::size_t>(std::lround(t / h));
      if (i >= nodes) continue;
      sum[i] += r.error[j];
      ++cnt[i];
    }
    Eigen::Vector2d last = Eigen::Vector2d::Zero();
    for (std::size_t i = 0; i < nodes; ++i) {
      const Eigen::Vector2d e = cnt[i] > 0 ? Eigen::Vector2d(sum[i] / cnt[i]) : last;
      last = e;
      req.zmp_offset[i] += gain * e;
    }
    res.pattern = gen.generate(req);
    ++res.iterations;
  }
  res.report = checkZmp(res.pattern, model, tasks, opt.check, q0);
  res.zmp_offset = std::move(req.zmp_offset);
  res.time = std::chrono::duration<double>(Clock::now() - t0).count();
  return res;
}

}  // namespace overstep::planning
