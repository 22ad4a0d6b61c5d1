#pragma once
// The optimisation stage of the receding-horizon walk (issue 13, paper §4.3, Algorithm 1): after
// step k+1 was evaluated feasible, its parameters p and its nullspace input u(t) are optimised
// with the method of WalkOptions::optimization (loc / par / nul / com) inside the step's planning
// budget (planning/humanoid_optimizer.hpp). The optimised step replaces the evaluated one only
// when the controller (the kinematic evaluation) finds it feasible and cheaper; otherwise the
// evaluated step is handed over unchanged.
#include <atomic>
#include <chrono>

#include "overstep/planning/humanoid_optimizer.hpp"
#include "overstep/runtime/pipeline.hpp"

namespace overstep::runtime {

/// Optimises step 0 of `request` / `pattern` (evaluated: `ev`, from q0) on `pipeline`'s robot,
/// world and configuration until `deadline`, or until `abort` is raised (any thread; the best
/// accepted iterate is then verified and handed over when better). On improvement request,
/// pattern, ev.verdicts.back() and ev.q_end are replaced. Never throws for optimisation failures
/// (the result says why). `generation_seconds`: this step's measured pattern generation time
/// (HumanoidStepOptimizer::optimise: ∂w/∂p starts only when its 2·np generations fit).
planning::StepOptimization optimiseStep(WalkPipeline& pipeline, planning::PatternRequest& request,
                                        planning::WalkingPattern& pattern, const Eigen::VectorXd& q0,
                                        planning::StepEvaluation& ev, std::chrono::steady_clock::time_point deadline,
                                        const std::atomic<bool>* abort = nullptr, double generation_seconds = 0.0);

/// The optimisation's deadline for a step planned from `start` with `budget` seconds (inf: none,
/// the iteration cap bounds it): the budget minus `reserve` (the safe stop still to be generated
/// and evaluated, estimated from this step's generation and evaluation) and 10 % slack.
std::chrono::steady_clock::time_point optimisationDeadline(std::chrono::steady_clock::time_point start, double budget,
                                                          double reserve);

}  // namespace overstep::runtime
