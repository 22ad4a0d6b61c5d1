#include "overstep/runtime/step_runtime.hpp"

#include "overstep/runtime/step_optimizer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <optional>
#include <sstream>
#include <stop_token>
#include <thread>

namespace overstep::runtime {

using planning::FootstepPlan;
using planning::PatternRequest;
using planning::Stance;
using planning::StepParameters;
using planning::WalkingPattern;

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string ms(double s) {
  std::ostringstream o;
  o.precision(1);
  o << std::fixed << s * 1e3 << " ms";
  return o.str();
}

/// ": l_shank against obstacle 12 at -0.004 m" for a verdict with an obstacle collision whose
/// nearest pair the evaluation named, "" otherwise.
std::string collisionOf(const WalkPipeline& p, const planning::EvaluationVerdict& v) {
  const planning::StepMetrics& m = v.metrics;
  if (!(v.reasons & planning::kObstacleCollision) || m.min_obstacle_link < 0 || m.min_obstacle_link >= p.model().nlinks())
    return "";
  std::ostringstream o;
  o.precision(3);
  o << std::fixed << ": " << p.model().linkName(m.min_obstacle_link) << " against obstacle " << m.min_obstacle_id << " at "
    << m.min_obstacle_distance << " m";
  return o.str();
}

/// Raises `flag` once `time_up()` holds, polled every millisecond on a thread of its own until
/// destroyed (time_up reads only atomics of the loop).
class TimeUpWatch {
 public:
  TimeUpWatch(std::atomic<bool>& flag, std::function<bool()> time_up)
      : thread_([&flag, f = std::move(time_up)](const std::stop_token& st) {
          while (!st.stop_requested()) {
            if (f()) {
              flag.store(true, std::memory_order_relaxed);
              return;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
          }
        }) {}

 private:
  std::jthread thread_;
};

/// The CoM of a pattern at its end.
Eigen::Vector3d finalCom(const WalkingPattern& p) {
  planning::PatternSample s;
  p.evaluate(p.duration(), s);
  return s.com;
}
}  // namespace

StepRuntime::StepRuntime(WalkPipeline& pipeline, PatternHandover& handover, StepRuntimeOptions options)
    : p_(&pipeline), h_(&handover), opt_(options) {}

bool StepRuntime::isHalted() {
  if (!halted_ && halted && halted()) halted_ = true;
  return halted_;
}

bool StepRuntime::waitRunningLast(const std::function<bool()>& cancel, bool& was_cancelled) {
  was_cancelled = false;
  // Simulated time: the loop runs when told to; at most the running pattern's length in cycles.
  for (long i = 0;; ++i) {
    if (h_->runningLast()) return true;
    if (h_->stoppedLast() || h_->droppedLast()) return false;
    if (isHalted()) return false;
    if (advance) {
      if (i > 10'000'000) return false;  // (a pattern never lasts hours)
      advance();
    } else {
      if (cancelled(cancel)) {
        was_cancelled = true;
        return false;
      }
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  }
}

bool StepRuntime::waitIdle(const std::function<bool()>& cancel) {
  for (long i = 0; !h_->idle(); ++i) {
    if (isHalted()) return false;
    if (advance) {
      if (i > 10'000'000) return false;
      advance();
    } else {
      if (cancelled(cancel)) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  return true;
}

StepRunResult StepRuntime::walk(const Stance& from, const planning::FootstepGoal& goal, const Eigen::Vector3d& com,
                                const Eigen::VectorXd& q_guess, const std::function<bool()>& cancel) {
  const planning::WalkingConfig& wc = p_->walkingConfig();
  const planning::RecedingConfig& rc = wc.receding;
  const double first_budget = opt_.first_plan_budget > 0.0 ? opt_.first_plan_budget : 0.0;  // 0: the planner's own
  const double replan_budget = opt_.replan_budget > 0.0 ? opt_.replan_budget : rc.replan_time_budget;
  planning::ZmpFeedbackOptions zo;
  if (wc.pattern.zmp_feedback_dt > 0.0) zo.check.dt = wc.pattern.zmp_feedback_dt;  // the final check too
  zo.check.record_stride = 0;

  abort_.store(false, std::memory_order_relaxed);  // an abort raised for an earlier walk is not this one's
  StepRunResult R;
  R.start = from;
  R.final_stance = from;
  R.final_com = com;
  R.q_end = q_guess;
  Stance stance = from;               // feet before the step being planned
  Eigen::VectorXd q;                  // evaluated model state at the next boundary
  std::shared_ptr<const WalkingPattern> running;  // the last pattern handed over
  double boundary = 0.0;              // its first step's touch-down (where the next step splices in)
  // Where the robot comes to stand after each publication's step (its safe stop or its own end).
  struct Stand {
    Stance stance;
    Eigen::VectorXd q;
    Eigen::Vector3d com;
  };
  std::vector<Stand> stands;
  std::vector<StepParameters> remainder;  // the last plan's steps after the one handed over
  std::vector<planning::ExcludedRegion> excluded;
  bool remainder_complete = false;  // the remainder reaches the goal (from a complete plan)

  // The robot comes to stand after the last step run (its stop, or the pattern's own end): wait,
  // report where.
  auto standAfterStop = [&](StepRunResult::End end, std::string why, bool forced) {
    R.end = end;
    R.message = std::move(why);
    if (running) {
      if (forced) ++R.stop_steps;
      waitIdle(cancel);
    }
    if (!stands.empty()) {
      R.final_stance = stands.back().stance;
      R.q_end = stands.back().q;
      R.final_com = stands.back().com;
    }
    return R;
  };
  // The last publication came after its boundary: the loop ran the stop of the one before.
  auto dropLast = [&](int k) {
    StepRecord& last = R.records.back();
    last.executed = false;
    last.overrun = true;
    last.message = "handed over after its boundary: the safe stop ran";
    ++R.overruns;
    R.steps.pop_back();
    stands.pop_back();
    R.stop = StepRunResult::Stop::Late;
    return standAfterStop(StepRunResult::End::Stopped, "step " + std::to_string(k) + " " + last.message, true);
  };

  // The loop halted (its e-stop latched): what was handed over is not run any further.
  auto haltedStop = [&] {
    R.stop = StepRunResult::Stop::Halted;
    return standAfterStop(StepRunResult::End::Stopped, "the control loop halted (e-stop latched)", false);
  };

  halted_ = false;
  for (int k = 0;; ++k) {
    const bool first = k == 0;
    if (!first) {
      bool was_cancelled = false;
      if (!waitRunningLast(cancel, was_cancelled)) {
        if (halted_) return haltedStop();
        if (was_cancelled) return standAfterStop(StepRunResult::End::Cancelled, "cancelled", false);
        return dropLast(k - 1);  // the splice came after the boundary: the loop took the stop
      }
      if (on_running) on_running(running, k - 1);
    }
    if (cancelled(cancel)) {
      return standAfterStop(StepRunResult::End::Cancelled, "cancelled", false);
    }
    const auto t0 = Clock::now();
    StepRecord rec;
    rec.index = k;
    if (!first) {
      const double t_step = R.records.back().params.t_step;
      const double left = boundary - h_->patternTime();
      rec.budget = opt_.step_budget >= 0.0 ? opt_.step_budget : std::min(t_step, left) - rc.margin;
    }
    if (before_replan) before_replan(*p_, stance);

    std::string failure;  // set: no step can be handed over (the robot stops)
    StepRunResult::Stop cause = StepRunResult::Stop::NoPlan;  // of a failure
    PatternRequest request;
    WalkingPattern pattern;
    planning::StepEvaluation ev;
    std::vector<StepParameters> steps;
    std::size_t horizon = 0;
    int exclusions_here = 0;
    // Which foot the replanned first step moves: after the stance leg collided in the evaluation,
    // the colliding leg (its foot has just landed) steps first, once per step.
    using FirstStep = planning::FootstepRequest::FirstStep;
    FirstStep first_step = FirstStep::Either;
    bool corrected = false;
    planning::ExcludedRegion corrected_region;  // excluded if the corrective step cannot be planned
    bool goal_reached = false;
    bool plan_complete = false;
    bool goal_moved = false;  // planned towards a stand-in for a goal not yet perceived
    try {
      for (;;) {
        // 1. Footsteps from the committed steps on: the last plan's rest while it is still valid
        //    in the (possibly updated) world — a plan that changes at every step for nothing
        //    walks worse — else a new plan.
        const auto tf = Clock::now();
        rec.kept_plan = false;
        if (!first && remainder_complete && !remainder.empty() && p_->stepsValid(stance, remainder, excluded)) {
          rec.footstep_time += since(tf);
          rec.plan_status = "kept";
          rec.kept_plan = true;
          steps = remainder;
          plan_complete = true;
        } else {
          // On a perceived world the goal may not be seen yet: plan towards the farthest valid
          // stance on the way to it, and plan again at the next step (the plan is not complete).
          bool moved = false;
          const planning::FootstepGoal target = opt_.goal_within_world ? p_->goalWithinWorld(stance, goal, &moved) : goal;
          goal_moved = moved;
          // The committed feet stand where they are (and on a perceived world, where the robot
          // stands): a cover reaching over a stance foot is planned away from, not refused.
          const double budget = first ? first_budget : replan_budget;
          const bool contact = !first || opt_.goal_within_world;
          FootstepPlan plan = p_->planFootsteps(stance, target, budget, excluded, contact, false, first_step);
          if (first_step != FirstStep::Either && !plan.ok() && !(plan.status == planning::PlanStatus::Partial && !plan.steps.empty())) {
            // No corrective step of that leg: plan around the infeasible foothold instead.
            first_step = FirstStep::Either;
            excluded.push_back(corrected_region);
            ++R.exclusions;
            plan = p_->planFootsteps(stance, target, budget, excluded, contact);
          }
          bool goal_refused = false;  // no stand-in and the planner refuses the goal's footholds
          if (opt_.goal_within_world && !moved &&
              (plan.status == planning::PlanStatus::GoalUnsupported || plan.status == planning::PlanStatus::GoalInCollision)) {
            // The goal looked valid but the planner refuses its footholds: take it as not seen
            // well enough yet and walk towards it, short of it.
            const planning::FootstepGoal nearer = p_->goalWithinWorld(stance, goal, &moved, true);
            goal_moved = moved;
            if (moved) plan = p_->planFootsteps(stance, nearer, budget, excluded, contact, false, first_step);
            else goal_refused = true;
          }
          if (opt_.goal_within_world && !plan.ok() && !(plan.status == planning::PlanStatus::Partial && !plan.steps.empty())) {
            // Neither the goal nor a stand-in on the straight line to it can be reached in what is
            // seen (a stand-in in clutter, a goal behind the robot, a goal foothold refused): walk
            // as near to the goal as the perceived world allows — around the clutter, or turning
            // round to look — and plan again from there.
            FootstepPlan nearest = p_->planFootsteps(stance, goal, budget, excluded, contact, true, first_step);
            if (nearest.ok() || (nearest.status == planning::PlanStatus::Partial && !nearest.steps.empty())) {
              moved = !nearest.ok();
              goal_moved = moved;
              goal_refused = false;
              plan = std::move(nearest);
            } else if (goal_refused) {
              plan.message += "; " + nearest.message;
            } else {
              plan.message += std::string(" (best effort towards the goal itself: ") + toString(nearest.status) + ")";
            }
          }
          if (goal_refused && remainder.empty()) {
            failure = "the goal is not in the perceived world yet and no step brings the robot closer (" +
                      plan.message + ")";
            break;
          }
          rec.footstep_time += since(tf);
          rec.plan_status = toString(plan.status);
          if (first && exclusions_here == 0) {
            R.first_plan = plan;
            if (observer) observer->footstepsPlanned(plan);
          }
          const bool partial = plan.status == planning::PlanStatus::Partial && !plan.steps.empty();
          if (plan.ok()) {
            steps = plan.steps;
            plan_complete = !moved;
          } else if (!remainder.empty() && exclusions_here == 0 && p_->stepsValid(stance, remainder, excluded)) {
            // The replanning failed in its budget: the previous plan goes on while it is still
            // valid in the current world (a foothold seen unsupported or in collision since is
            // never stepped on).
            steps = remainder;
            rec.kept_plan = true;
            plan_complete = remainder_complete;
          } else if (partial) {
            steps = plan.steps;  // towards the goal; planned again at the next step
            plan_complete = false;
          } else {
            failure = "footstep plan " + rec.plan_status + ": " + plan.message;
            break;
          }
        }
        rec.remaining = static_cast<int>(steps.size());
        if (steps.empty()) {
          if (goal_moved) {
            failure = "the goal is not in the perceived world yet and no step brings the robot closer";
            break;
          }
          goal_reached = true;
          break;
        }
        // 2. The pattern of the horizon: from standing, or continuing the running pattern.
        const auto tg = Clock::now();
        horizon = std::min<std::size_t>(steps.size(), static_cast<std::size_t>(std::max(1, rc.horizon)));
        std::vector<StepParameters> hsteps(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(horizon));
        if (first) {
          request = PatternRequest();
          request.start = stance;
          request.steps = std::move(hsteps);
          request.initial_com = com;
        } else {
          request = planning::continuationFrom(*running, boundary, stance, std::move(hsteps));
        }
        pattern = p_->generatePattern(request);
        Eigen::VectorXd q0 = first ? p_->initialPosture(pattern, q_guess) : q;
        if (first) R.q_start = q0;
        rec.generation_time += since(tg);
        // 3. Multi-body ZMP feedback; the evaluation regenerates with its offset, so the pattern
        //    evaluated is the one handed over.
        if (opt_.balance) {
          const auto tz = Clock::now();
          planning::ZmpFeedbackResult b = p_->balance(request, q0, zo);
          request.zmp_offset = std::move(b.zmp_offset);
          pattern = std::move(b.pattern);
          rec.pattern_min_zmp_margin = b.report.min_margin;
          rec.balance_time += since(tz);
        }
        // 4. Kinematic evaluation of the step with re-initialisation.
        const auto te = Clock::now();
        rec.planned = request.steps.front();
        Eigen::VectorXd qe = q0;
        if (first) p_->integrateInitialShift(pattern, qe);
        if (opt_.evaluate) {
          // A re-initialisation regenerates the pattern with the ZMP offset measured for the
          // parameters before it (e.g. a longer T_step shifts it in time): feed the multi-body ZMP
          // back again for the new parameters (continuing from that offset) and evaluate what
          // comes out, until an evaluation passes without changing anything.
          std::vector<planning::EvaluationVerdict> verdicts;
          for (int round = 0;; ++round) {
            ev = p_->evaluateStep(request, pattern, 0, qe);
            verdicts.insert(verdicts.end(), ev.verdicts.begin(), ev.verdicts.end());
            if (!ev.feasible || ev.verdicts.size() <= 1 || !opt_.balance) break;
            const auto tz = Clock::now();
            planning::ZmpFeedbackResult b = p_->balance(request, q0, zo);
            request.zmp_offset = std::move(b.zmp_offset);
            pattern = std::move(b.pattern);
            rec.pattern_min_zmp_margin = b.report.min_margin;
            rec.balance_time += since(tz);
            if (round >= 2) {
              // Judge the rebalanced pattern as it is (no further re-initialisation).
              Eigen::VectorXd qj = qe;
              const planning::StepTiming& st = pattern.timing().front();
              planning::EvaluationVerdict v = p_->evaluateSpan(pattern, st.t_begin, st.t_end, qj);
              v.step = 0;
              v.attempt = static_cast<int>(verdicts.size());
              v.params = request.steps.front();
              ev.feasible = v.feasible;
              ev.q_end = qj;
              verdicts.push_back(std::move(v));
              break;
            }
          }
          ev.verdicts = std::move(verdicts);
        } else {
          ev = planning::StepEvaluation();
          ev.feasible = true;
          ev.q_end = qe;
        }
        rec.evaluation_time += since(te);
        if (ev.feasible && opt_.optimize) {
          // 4b. Predictive optimisation (Algorithm 1) in what the budget leaves after the safe stop.
          //     Its deadline is the wall-clock budget; with the loop on its own thread the runtime
          //     also aborts it when the step's time is up on the loop's clock.
          const double reserve = rec.generation_time + ev.wall_time;
          std::optional<TimeUpWatch> watch;
          if (!first && !advance) {
            const double time_up_at = boundary - rc.margin - reserve;
            const std::uint64_t stops = h_->stopsTaken();
            const PatternHandover* h = h_;
            watch.emplace(abort_, [h, time_up_at, stops] {
              return h->patternTime() >= time_up_at || h->stopsTaken() != stops;
            });
          }
          rec.optimization =
              optimiseStep(*p_, request, pattern, qe, ev, optimisationDeadline(t0, rec.budget, reserve), &abort_,
                           rec.generation_time);
          watch.reset();
          abort_.store(false, std::memory_order_relaxed);
        }
        if (ev.feasible) break;
        // Infeasible after the last re-initialisation: never run it. Plan around its foothold.
        ++R.infeasible_steps;
        const planning::EvaluationVerdict last = ev.verdicts.empty() ? planning::EvaluationVerdict() : ev.verdicts.back();
        const std::string collision = collisionOf(*p_, last);
        if (exclusions_here >= rc.max_exclusions) {
          cause = StepRunResult::Stop::Infeasible;
          failure = "step " + std::to_string(k) + " infeasible (" + planning::reasonsToString(last.reasons) + collision +
                    ") after re-initialisation and " + std::to_string(exclusions_here) +
                    " replan(s) around excluded footholds" + (corrected ? " (one a corrective step of the stance leg)" : "");
          break;
        }
        planning::ExcludedRegion r;
        r.foot = rec.planned.target.foot;
        r.centre = rec.planned.target.position.head<2>();
        r.radius = rc.exclusion_radius;
        // The stance leg collided: another foothold of the swing foot does not move it. The leg
        // that collided steps first instead (its foot has just landed: a corrective step), once;
        // only when it cannot, the foothold is excluded.
        const std::optional<planning::Foot> leg =
            (last.reasons & planning::kObstacleCollision) ? p_->legOf(last.metrics.min_obstacle_link) : std::nullopt;
        if (!corrected && leg && *leg != rec.planned.target.foot) {
          corrected = true;
          first_step = *leg == stance.next_swing ? FirstStep::Scheduled : FirstStep::Other;
          corrected_region = r;
        } else {
          first_step = FirstStep::Either;
          excluded.push_back(r);
          ++R.exclusions;
        }
        ++exclusions_here;
        remainder.clear();  // it led to the infeasible step
        rec.kept_plan = false;
      }
    } catch (const std::exception& e) {
      cause = StepRunResult::Stop::Failed;
      failure = std::string("step ") + std::to_string(k) + " failed: " + e.what();
    }
    rec.exclusions = exclusions_here;

    if (goal_reached) {
      // Nothing more to do: the robot stands where the last step (or the stop after it) ends.
      return standAfterStop(StepRunResult::End::GoalReached, first ? "already at the goal" : "goal reached", false);
    }

    // 5. The safe stop after this step (unless the pattern itself ends after it).
    std::shared_ptr<const WalkingPattern> stop;
    // The last step of the walk only when its plan reaches the goal: the one step left of a
    // partial plan (or of one towards a stand-in for a goal not yet seen) is followed by its stop
    // and the next step is planned again.
    const bool last_step = failure.empty() && steps.size() == 1 && plan_complete;
    Eigen::VectorXd q_after = ev.q_end;
    Eigen::Vector3d com_after = Eigen::Vector3d::Zero();
    Stance stance_after = stance;
    if (failure.empty()) {
      try {
        const double t_end0 = pattern.timing().front().t_end;
        stance_after = stanceAfter(stance, {request.steps.front()});
        if (!last_step) {
          const auto ts = Clock::now();
          PatternRequest sr = planning::continuationFrom(pattern, t_end0, stance_after, {});
          stop = std::make_shared<const WalkingPattern>(p_->generatePattern(sr));
          Eigen::VectorXd qs = ev.q_end;
          rec.stop = p_->evaluateSpan(*stop, 0.0, stop->duration(), qs);
          q_after = qs;
          com_after = finalCom(*stop);
          rec.evaluation_time += since(ts);
        } else {
          Eigen::VectorXd qs = ev.q_end;
          rec.stop = p_->evaluateSpan(pattern, t_end0, pattern.duration(), qs);
          q_after = qs;
          com_after = finalCom(pattern);
        }
      } catch (const std::exception& e) {
        cause = StepRunResult::Stop::Failed;
        failure = std::string("step ") + std::to_string(k) + ": safe stop failed: " + e.what();
      }
    }
    rec.feasible = ev.feasible;
    rec.verdicts = ev.verdicts;
    if (!request.steps.empty()) rec.params = request.steps.front();
    if (ev.verdicts.size() > 1) ++R.reinitialised_steps;
    rec.planning_time = since(t0);
    if (planning_delay) rec.planning_time += planning_delay(k);
    R.planning_time += rec.footstep_time;
    R.evaluation_time += rec.evaluation_time;
    R.balance_time += rec.balance_time;

    if (failure.empty() && rec.planning_time > rec.budget) {
      rec.overrun = true;
      ++R.overruns;
      cause = StepRunResult::Stop::Late;
      failure = "step " + std::to_string(k) + " not ready in time: planned in " + ms(rec.planning_time) +
                ", budget " + ms(rec.budget);
    }
    if (!failure.empty()) {
      rec.message = failure;
      R.records.push_back(rec);
      if (on_step) on_step(R.records.back());
      // Not handed over: the loop runs the stop prepared with the step before (first step: the
      // robot keeps standing).
      R.stop = cause;
      return standAfterStop(StepRunResult::End::Stopped, failure, !first);
    }

    // 6. Hand over: a start from standing, or a splice at the running step's touch-down.
    auto shared = std::make_shared<const WalkingPattern>(std::move(pattern));
    Handover ho;
    ho.pattern = shared;
    ho.splice_at = first ? -1.0 : boundary;
    ho.stop = stop;
    ho.stop_at = stop ? shared->timing().front().t_end : std::numeric_limits<double>::infinity();
    if (first) {
      R.first_pattern = shared;
      if (prepare_loop) prepare_loop(shared, R.q_start);
    }
    const bool published = h_->publish(ho);
    if (first && start_loop) start_loop();
    if (!published) {
      rec.overrun = true;
      rec.message = "the loop had passed the boundary: the safe stop ran";
      ++R.overruns;
      R.records.push_back(rec);
      if (on_step) on_step(R.records.back());
      R.stop = StepRunResult::Stop::Late;
      return standAfterStop(StepRunResult::End::Stopped, "step " + std::to_string(k) + " " + rec.message, true);
    }
    rec.executed = true;
    R.records.push_back(rec);
    if (on_step) on_step(R.records.back());
    if (observer) observer->stepEvaluated(static_cast<std::size_t>(k), rec.planned, ev);
    R.steps.push_back(request.steps.front());
    R.pattern_min_zmp_margin = std::min(R.pattern_min_zmp_margin, rec.pattern_min_zmp_margin);
    // The committed steps now include this one.
    running = shared;
    boundary = shared->timing().front().t_end;
    stands.push_back({stance_after, q_after, com_after});
    q = ev.q_end;
    stance = stance_after;
    remainder_complete = plan_complete;
    remainder.assign(request.steps.begin() + 1, request.steps.end());
    const Eigen::Vector2d moved = rec.params.target.position.head<2>() - rec.planned.target.position.head<2>();
    for (std::size_t j = horizon; j < steps.size(); ++j) {
      StepParameters s = steps[j];
      s.target.position.head<2>() += moved;  // as the re-initialisation moved the horizon's steps
      remainder.push_back(std::move(s));
    }
    if (last_step) {
      bool was_cancelled = false;
      if (!waitRunningLast(cancel, was_cancelled) && !was_cancelled) return halted_ ? haltedStop() : dropLast(k);
      if (!was_cancelled && on_running) on_running(running, k);
      if (was_cancelled) return standAfterStop(StepRunResult::End::Cancelled, "cancelled", false);
      return standAfterStop(StepRunResult::End::GoalReached, "goal reached", false);
    }
  }
}

}  // namespace overstep::runtime
