#include "overstep/runtime/step_optimizer.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <memory>

namespace overstep::runtime {

namespace {
/// The optimiser's pool of the calling (planner) thread: started on its first optimised step and
/// kept for the thread's life (one pool per planner thread, so two walks never share one).
planning::ThreadPool* plannerPool(int workers) {
  thread_local std::unique_ptr<planning::ThreadPool> pool;
  if (workers <= 1) return nullptr;
  if (!pool || pool->size() != workers) pool = std::make_unique<planning::ThreadPool>(workers);
  return pool.get();
}
}  // namespace

planning::StepOptimization optimiseStep(WalkPipeline& p, planning::PatternRequest& request,
                                        planning::WalkingPattern& pattern, const Eigen::VectorXd& q0,
                                        planning::StepEvaluation& ev, std::chrono::steady_clock::time_point deadline,
                                        const std::atomic<bool>* abort, double generation_seconds) {
  planning::StepOptimization out;
  out.method = p.options().optimization.method;
  if (!ev.feasible || ev.verdicts.empty()) {
    out.stop = "the evaluated step is infeasible";
    return out;
  }
  try {
    planning::HumanoidStepOptimizer opt(p.model(), p.tasks(), p.options().feedback, p.options().evaluation,
                                        p.generator(), p.options().optimization);
    opt.setThreadPool(plannerPool(p.options().optimization.threads));
    const planning::StepVerifier verify = [&p](const planning::WalkingPattern& pat, double t0, double t1,
                                               Eigen::VectorXd& q) { return p.evaluateSpan(pat, t0, t1, q); };
    out = opt.optimise(request, pattern, 0, q0, p.costs(), verify, ev.verdicts.back(), ev.q_end, deadline, abort,
                       generation_seconds);
  } catch (const std::exception& e) {
    out.stop = std::string("optimisation failed: ") + e.what();
  }
  return out;
}

std::chrono::steady_clock::time_point optimisationDeadline(std::chrono::steady_clock::time_point start, double budget,
                                                          double reserve) {
  if (!std::isfinite(budget)) return std::chrono::steady_clock::time_point::max();
  const double s = std::max(0.0, 0.9 * budget - reserve);
  return start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace overstep::runtime
