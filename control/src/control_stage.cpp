#include "overstep/control/control_stage.hpp"

#include "overstep/control/collision_costs.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace overstep::control {

ControlStage::ControlStage(const model::Model& model, const model::TaskSpace& tasks, const CostSet& costs,
                           std::unique_ptr<HardwareComponent> hardware, const ControlStageConfig& config)
    : model_(&model),
      tasks_(&tasks),
      cfg_(config),
      hw_(std::move(hardware)),
      fc_(model, tasks, costs, config.feedback),
      safety_(hw_ ? hw_->joints() : std::vector<JointSpec>{}, config.safety),
      loop_(config.rt) {
  if (!hw_) throw std::invalid_argument("control stage: no hardware");
  if (hw_->numJoints() != fc_.numActuated())
    throw std::invalid_argument("control stage: hardware has " + std::to_string(hw_->numJoints()) +
                                " joints, the model " + std::to_string(fc_.numActuated()) + " actuated joints");
  if (config.state_hold_timeout_ns <= 0 || config.state_estop_timeout_ns < config.state_hold_timeout_ns)
    throw std::invalid_argument("control stage: needs 0 < state_hold_timeout <= state_estop_timeout");
  if (!(config.approach_speed_fraction > 0.0 && config.approach_speed_fraction <= 1.0) ||
      !(config.approach_min_duration >= 0.0) || !(config.approach_tolerance >= 0.0))
    throw std::invalid_argument("control stage: approach speed fraction in (0, 1], duration and tolerance >= 0");
  {
    const StabilizerConfig& sc = config.stabilizer;
    const bool have = tasks.findTask(sc.left_foot_task) >= 0 && tasks.findTask(sc.right_foot_task) >= 0 &&
                      tasks.findTask(sc.torso_task) >= 0;
    if (have) stab_ = std::make_unique<Stabilizer>(model, tasks, sc);
    else if (sc.enabled)
      throw std::invalid_argument("control stage: the stabilizer needs the tasks " + sc.left_foot_task + ", " +
                                  sc.right_foot_task + " and " + sc.torso_task);
  }
  for (auto& a : stab_pub_) a.store(NAN, std::memory_order_relaxed);
  ref_ = fc_.makeReference();
  const int na = hw_->numJoints();
  meas_.resize(na);
  cmd_.resize(na);
  out_.resize(na);
  q_init_ = fc_.q();
  approach_from_.setZero(na);
  approach_to_.setZero(na);
  approach_q_.setZero(na);
  approach_qd_.setZero(na);
}

ControlStage::~ControlStage() {
  loop_.requestStop();
  loop_.join();
  if (hw_ && hw_->state() == LifecycleState::Active) hw_->deactivate();
}

HardwareStatus ControlStage::configure() { return hw_->configure(); }

bool ControlStage::setWorldHandover(WorldHandover* handover) noexcept {
  if (loop_.running()) return false;
  obstacle_set_ = obstacleDistances(fc_.costs());
  world_handover_ = obstacle_set_ ? handover : nullptr;
  if (world_handover_) {
    if (const model::CollisionWorld* w = world_handover_->adopt()) obstacle_set_->setWorld(w);
  }
  return world_handover_ != nullptr;
}

void ControlStage::setInitialState(const Eigen::VectorXd& q) {
  if (loop_.running()) return;
  fc_.reset(q);
  q_init_ = fc_.q();
  have_initial_ = true;
}

HardwareStatus ControlStage::activate(RtSetupReport* report, bool start_thread) {
  if (loop_.running()) return HardwareStatus::Error;
  if (hw_->activate() != HardwareStatus::Ok) return HardwareStatus::Error;
  const std::int64_t now = monotonicNowNs();
  if (hw_->read(now, cfg_.rt.period_ns, meas_) != HardwareStatus::Ok) {
    hw_->deactivate();
    return HardwareStatus::Error;
  }
  // Start from the measured posture; approach the initial state when it lies elsewhere.
  fc_.reset(q_init_);
  if (stab_) stab_->reset();
  fc_.setActuatedFromMeasurement(meas_);
  const int na = hw_->numJoints();
  approach_to_ = q_init_.tail(na);
  approaching_ = false;
  // Without an initial state the controller simply starts where the robot stands.
  if (have_initial_ && (approach_to_ - fc_.q().tail(na)).cwiseAbs().maxCoeff() > cfg_.approach_tolerance)
    beginApproach();
  link_hold_ = link_estop_ = robot_estop_ = false;
  safety_.start(meas_.q, now);
  first_cycle_ = true;
  loop_.join();
  if (start_thread) {
    const RtSetupReport r = loop_.start(*this);
    if (report) *report = r;
  }
  return HardwareStatus::Ok;
}

HardwareStatus ControlStage::deactivate() {
  loop_.requestStop();
  loop_.join();
  if (hw_->state() != LifecycleState::Active) return HardwareStatus::Error;
  return hw_->deactivate();
}

void ControlStage::setReferenceSource(ReferenceSource* source) noexcept {
  pending_source_.store(source, std::memory_order_release);
  source_changed_.store(true, std::memory_order_release);
}

EStopResetResult ControlStage::resetEStop() noexcept {
  reset_request_.store(true, std::memory_order_release);
  return static_cast<EStopResetResult>(reset_result_.load(std::memory_order_acquire));
}

bool ControlStage::stepOnce(std::int64_t now_ns) noexcept { return cycle(now_ns, now_ns); }

bool ControlStage::update(std::int64_t now_ns, std::int64_t deadline_ns, std::int64_t) noexcept {
  return cycle(now_ns, deadline_ns);
}

void ControlStage::beginApproach() noexcept {
  const int na = hw_->numJoints();
  approach_from_ = fc_.q().tail(na);
  // Minimum-jerk path: peak speed 1.875 * |d| / T <= fraction * qd_max for every joint.
  double T = cfg_.approach_min_duration;
  const auto& js = hw_->joints();
  for (int j = 0; j < na; ++j) {
    const double d = std::abs(approach_to_[j] - approach_from_[j]);
    T = std::max(T, 1.875 * d / (cfg_.approach_speed_fraction * js[static_cast<std::size_t>(j)].qd_max));
  }
  approach_ns_ = std::max<std::int64_t>(static_cast<std::int64_t>(T * 1e9), 1);
  approach_t0_ = -1;  // set by the first cycle
  approaching_ = true;
  approaches_.fetch_add(1, std::memory_order_relaxed);
  approach_s_.store(T, std::memory_order_relaxed);
}

bool ControlStage::cycle(std::int64_t now_ns, std::int64_t deadline_ns) noexcept {
  const std::int64_t period = cfg_.rt.period_ns;
  const double dt = static_cast<double>(period) * 1e-9;
  if (first_cycle_) {
    model_time_ = deadline_ns;
    last_deadline_ = deadline_ns - period;
    first_cycle_ = false;
  }
  if (source_changed_.exchange(false, std::memory_order_acq_rel)) {
    source_ = pending_source_.load(std::memory_order_acquire);
    source_t0_ = deadline_ns;
  }
  // The newest collision world of the planner (a pointer swap; the planner frees old ones).
  if (world_handover_ != nullptr) {
    if (const model::CollisionWorld* w = world_handover_->adopt(); w != nullptr && w != obstacle_set_->world())
      obstacle_set_->setWorld(w);
  }
  // The state corresponds to model_time_ (= the previous deadline + one period): the wall time
  // since the previous cycle's deadline is what the hardware lived through and how far the
  // previous target lies behind the one this cycle sends.
  const std::int64_t elapsed = std::max<std::int64_t>(deadline_ns - (model_time_ - period), period);
  // 1. read
  bool ok = true;
  if (hw_->read(now_ns, elapsed, meas_) != HardwareStatus::Ok) {
    read_errors_.fetch_add(1, std::memory_order_relaxed);
    ok = false;
  } else if (!safety_.checkMeasurement(meas_)) {
    ok = false;  // NaN or out-of-range joint reading: e-stop latched, the filter holds below
  }
  // The robot's own e-stop: its rising edge latches ours; while the robot reports it, nothing is
  // tracked (the robot moves no joint); when it is released the controller re-seeds from the
  // measured posture and approaches the posture where it stopped (once our e-stop is reset too).
  if (meas_.estop != robot_estop_) {
    robot_estop_ = meas_.estop;
    if (robot_estop_) {
      robot_estops_.fetch_add(1, std::memory_order_relaxed);
      safety_.triggerEStop();
    } else if (!safety_.estopLatched()) {
      const int na = hw_->numJoints();
      approach_to_ = fc_.q().tail(na);
      fc_.setActuatedFromMeasurement(meas_);
      beginApproach();
    }
  }
  // State watchdog: the measurement's age on this clock (a failed read keeps the old stamp).
  const std::int64_t age = now_ns - meas_.stamp_ns;
  const bool stale = age > cfg_.state_hold_timeout_ns;
  if (stale && !link_hold_) state_holds_.fetch_add(1, std::memory_order_relaxed);
  link_hold_ = stale;
  if (age > cfg_.state_estop_timeout_ns) {
    if (!link_estop_) {
      safety_.triggerEStop();
      state_estops_.fetch_add(1, std::memory_order_relaxed);
      link_estop_ = true;
    }
  } else {
    link_estop_ = false;
  }
  if (reset_request_.exchange(false, std::memory_order_acq_rel)) {
    EStopResetResult r = EStopResetResult::NotLatched;
    if (safety_.estopLatched() && stale) r = EStopResetResult::NoFreshState;
    else r = safety_.resetEStop(meas_);
    reset_result_.store(static_cast<int>(r), std::memory_order_release);
    if (r == EStopResetResult::Ok && !robot_estop_) {
      // Recovery: from the measured posture back to where the controller stopped, then resume
      // (while the robot still reports its e-stop, its release does this).
      const int na = hw_->numJoints();
      approach_to_ = fc_.q().tail(na);
      fc_.setActuatedFromMeasurement(meas_);
      beginApproach();
    }
  }
  const bool latched = safety_.estopLatched();

  // 2. update. The reference follows the wall-clock deadline grid; the controller integrates the
  // real elapsed time: first over the deadlines an overrun skipped (catch-up, see the header),
  // then the step that produces the target for the next deadline. While the state watchdog
  // holds, the e-stop is latched or an approach runs, the controller and the reference clock
  // stand still (the source's time 0 moves with the wall clock).
  const bool frozen = link_hold_ || latched || approaching_ || robot_estop_;
  if (frozen) {
    source_t0_ += deadline_ns - last_deadline_;
    have_reference_ = false;
    model_time_ = deadline_ns + period;
    if (approaching_ && !link_hold_ && !latched && !robot_estop_) {
      if (approach_t0_ < 0) approach_t0_ = deadline_ns;
      const double T = static_cast<double>(approach_ns_) * 1e-9;
      const double x = std::clamp(static_cast<double>(deadline_ns + period - approach_t0_) / static_cast<double>(approach_ns_), 0.0, 1.0);
      const double s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
      const double ds = 30.0 * x * x * (1.0 - x) * (1.0 - x) / T;
      approach_q_ = approach_from_ + s * (approach_to_ - approach_from_);
      approach_qd_ = ds * (approach_to_ - approach_from_);
      fc_.setActuated(approach_q_, approach_qd_);
      if (x >= 1.0) {
        approach_qd_.setZero();
        fc_.setActuated(approach_to_, approach_qd_);
        approaching_ = false;
      }
      fc_.actuatedTargets(cmd_, now_ns);
    } else {
      fc_.actuatedTargets(cmd_, now_ns);
      cmd_.stamp_ns = 0;  // stale on purpose: the safety filter holds the last posture
    }
  } else {
    const JointState* measured = (meas_.fresh || meas_.stamp_ns != 0) ? &meas_ : nullptr;
    auto run = [&](std::int64_t t_ns, double step_dt) {
      const double t = static_cast<double>(t_ns - source_t0_) * 1e-9;
      bool have = source_ != nullptr && source_->reference(t, ref_);
      have_reference_ = have;
      if (!have) {
        // Hold: track the current task value at rest.
        fc_.law().update(fc_.q());
        ref_.w = fc_.law().taskValue();
        ref_.wdot.setZero();
        ref_.swing_task = -1;
        ref_.has_u_opt = false;
      } else {
        ref_cycles_.fetch_add(1, std::memory_order_relaxed);
        ref_time_.store(t, std::memory_order_relaxed);
        // Walking stabilisation: the measured wrenches and inclination modify w_id before the IK.
        if (stab_ && measured != nullptr) stab_->apply(*measured, ref_, step_dt);
      }
      return fc_.step(ref_, measured, step_dt);
    };
    std::int64_t gap = deadline_ns - model_time_;
    const auto max_gap = static_cast<std::int64_t>(std::max(0.0, cfg_.max_catch_up_time) * 1e9);
    if (gap > max_gap) {
      // A stall: the reference clock stands still over what is beyond max_catch_up_time.
      source_t0_ += gap - max_gap;
      model_time_ = deadline_ns - max_gap;
      gap = max_gap;
      stall_pauses_.fetch_add(1, std::memory_order_relaxed);
    }
    if (gap > 0) {
      // Skipped deadlines: n steps over [model_time_, deadline_ns), one period each when the gap
      // allows (exactly what the missed cycles would have computed), equal longer ones beyond
      // max_catch_up_steps, none longer than max_catch_up_step (stability of the drift
      // feedback). No hardware I/O, no safety filter: they only advance the state.
      const std::int64_t want = (gap + period - 1) / period;
      const auto h_max = std::max<std::int64_t>(period, static_cast<std::int64_t>(cfg_.max_catch_up_step * 1e9));
      const std::int64_t n = std::max(std::clamp<std::int64_t>(want, 1, std::max(1, cfg_.max_catch_up_steps)),
                                      (gap + h_max - 1) / h_max);
      catch_up_events_.fetch_add(1, std::memory_order_relaxed);
      const std::int64_t t_begin = model_time_;
      for (std::int64_t i = 0; i < n; ++i) {
        const std::int64_t t_end = i + 1 == n ? deadline_ns : t_begin + gap / n * (i + 1);
        const std::int64_t h = t_end - model_time_;
        const double t_ref = static_cast<double>(model_time_ - source_t0_) * 1e-9;
        if (!run(model_time_, static_cast<double>(h) * 1e-9)) ctrl_failures_.fetch_add(1, std::memory_order_relaxed);
        catch_up_steps_.fetch_add(1, std::memory_order_relaxed);
        if (observer_ != nullptr)
          observer_->onCycle(t_ref, have_reference_, fc_.diagnostics(), fc_.q(), fc_.qdot(), meas_, out_);
        model_time_ = t_end;
      }
    }
    if (!run(deadline_ns, dt)) {
      ctrl_failures_.fetch_add(1, std::memory_order_relaxed);
      ok = false;
    }
    model_time_ = deadline_ns + period;
    fc_.actuatedTargets(cmd_, now_ns);
    if (!fc_.diagnostics().ok) cmd_.stamp_ns = 0;  // a failed step is stale: the watchdog holds
  }
  last_deadline_ = deadline_ns;

  // 3. safety + write. The filter's rate limit spans the time between the previous target and
  // this one (elapsed): after an overrun the target has legitimately moved that far.
  const SafetyMode mode = safety_.filter(now_ns, static_cast<double>(elapsed) * 1e-9, cmd_, out_);
  out_.estop = mode == SafetyMode::EStop;
  out_.hold = mode == SafetyMode::Hold;
  if (hw_->write(now_ns, out_) != HardwareStatus::Ok) {
    write_errors_.fetch_add(1, std::memory_order_relaxed);
    ok = false;
  }

  // publish
  const ControlDiagnostics& d = fc_.diagnostics();
  if (observer_ != nullptr)
    observer_->onCycle(static_cast<double>(deadline_ns - source_t0_) * 1e-9, have_reference_, d, fc_.q(), fc_.qdot(),
                       meas_, out_);
  L_y_.store(d.L_y, std::memory_order_relaxed);
  const int nt = std::min<int>(static_cast<int>(d.terms.size()), kMaxReportedTerms);
  for (int i = 0; i < nt; ++i) terms_[static_cast<std::size_t>(i)].store(d.terms[i], std::memory_order_relaxed);
  min_self_.store(d.min_self_distance, std::memory_order_relaxed);
  min_obs_.store(d.min_obstacle_distance, std::memory_order_relaxed);
  task_err_.store(d.task_error_position, std::memory_order_relaxed);
  if (d.task_error_position > task_err_max_.load(std::memory_order_relaxed))
    task_err_max_.store(d.task_error_position, std::memory_order_relaxed);
  joint_margin_.store(d.joint_margin, std::memory_order_relaxed);
  rca_.store(d.x_rca.norm(), std::memory_order_relaxed);
  safety_mode_.store(static_cast<int>(mode), std::memory_order_relaxed);
  const SafetyCounters& sc = safety_.counters();
  sc_watchdog_.store(sc.watchdog_trips, std::memory_order_relaxed);
  sc_pos_.store(sc.position_clamps, std::memory_order_relaxed);
  sc_vel_.store(sc.velocity_clamps, std::memory_order_relaxed);
  sc_rate_.store(sc.rate_limits, std::memory_order_relaxed);
  pub_hold_.store(link_hold_, std::memory_order_relaxed);
  pub_robot_estop_.store(robot_estop_, std::memory_order_relaxed);
  pub_approaching_.store(approaching_, std::memory_order_relaxed);
  state_age_.store(static_cast<double>(age) * 1e-9, std::memory_order_relaxed);
  if (stab_ && stab_->state().sensors) {
    const StabilizerState& st = stab_->state();
    const double v[9] = {st.cop.x(),         st.cop.y(),          st.cop_ref.x(),        st.cop_ref.y(), st.inclination.x(),
                         st.inclination.y(), st.normal_force[0], st.normal_force[1], st.height_offset};
    for (std::size_t i = 0; i < stab_pub_.size(); ++i) stab_pub_[i].store(v[i], std::memory_order_relaxed);
  }
  last_cycle_ns_.store(now_ns, std::memory_order_release);
  return ok;
}

ControlStageStats ControlStage::stats() const noexcept {
  ControlStageStats s;
  s.hardware = hw_->state();
  s.safety_mode = static_cast<SafetyMode>(safety_mode_.load(std::memory_order_relaxed));
  s.estop_latched = safety_.estopLatched();
  s.running = loop_.running();
  const LoopStats& l = loop_.stats();
  s.cycles = l.cycles.load(std::memory_order_relaxed);
  s.missed_cycles = l.missed_cycles.load(std::memory_order_relaxed);
  s.overruns = l.overruns.load(std::memory_order_relaxed);
  s.task_errors = l.task_errors.load(std::memory_order_relaxed);
  s.hardware_read_errors = read_errors_.load(std::memory_order_relaxed);
  s.hardware_write_errors = write_errors_.load(std::memory_order_relaxed);
  s.controller_failures = ctrl_failures_.load(std::memory_order_relaxed);
  s.catch_up_events = catch_up_events_.load(std::memory_order_relaxed);
  s.catch_up_steps = catch_up_steps_.load(std::memory_order_relaxed);
  s.stall_pauses = stall_pauses_.load(std::memory_order_relaxed);
  s.watchdog_trips = sc_watchdog_.load(std::memory_order_relaxed);
  s.position_clamps = sc_pos_.load(std::memory_order_relaxed);
  s.velocity_clamps = sc_vel_.load(std::memory_order_relaxed);
  s.rate_limits = sc_rate_.load(std::memory_order_relaxed);
  s.reference_cycles = ref_cycles_.load(std::memory_order_relaxed);
  s.reference_time = ref_time_.load(std::memory_order_relaxed);
  s.last_cycle_ns = last_cycle_ns_.load(std::memory_order_acquire);
  s.L_y = L_y_.load(std::memory_order_relaxed);
  s.term_count = std::min<int>(static_cast<int>(fc_.termNames().size()), kMaxReportedTerms);
  for (int i = 0; i < s.term_count; ++i) s.terms[static_cast<std::size_t>(i)] = terms_[static_cast<std::size_t>(i)].load(std::memory_order_relaxed);
  s.min_self_distance = min_self_.load(std::memory_order_relaxed);
  s.min_obstacle_distance = min_obs_.load(std::memory_order_relaxed);
  s.task_error = task_err_.load(std::memory_order_relaxed);
  s.task_error_max = task_err_max_.load(std::memory_order_relaxed);
  s.joint_margin = joint_margin_.load(std::memory_order_relaxed);
  s.rca_offset = rca_.load(std::memory_order_relaxed);
  s.state_holds = state_holds_.load(std::memory_order_relaxed);
  s.state_estops = state_estops_.load(std::memory_order_relaxed);
  s.robot_estops = robot_estops_.load(std::memory_order_relaxed);
  s.approaches = approaches_.load(std::memory_order_relaxed);
  s.state_hold = pub_hold_.load(std::memory_order_relaxed);
  s.robot_estop = pub_robot_estop_.load(std::memory_order_relaxed);
  s.approaching = pub_approaching_.load(std::memory_order_relaxed);
  s.state_age = state_age_.load(std::memory_order_relaxed);
  s.approach_duration = approach_s_.load(std::memory_order_relaxed);
  s.stabilizer_enabled = stab_ && stab_->config().enabled;
  double* dst[9] = {&s.cop_x, &s.cop_y, &s.cop_ref_x, &s.cop_ref_y, &s.inclination_roll, &s.inclination_pitch,
                    &s.force_left, &s.force_right, &s.height_offset};
  for (std::size_t i = 0; i < stab_pub_.size(); ++i) *dst[i] = stab_pub_[i].load(std::memory_order_relaxed);
  return s;
}

}  // namespace overstep::control
