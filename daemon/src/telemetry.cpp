// PostureTap (control thread -> telemetry thread, lock-free) and TelemetryHub (walking stage ->
// telemetry thread). See telemetry.hpp.
#include "overstep/daemon/telemetry.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "overstep/runtime/pattern_handover.hpp"

namespace overstep::daemon {

PostureTap::PostureTap(int nq, int decimation, const runtime::PatternHandover* handover)
    : decimation_(decimation < 1 ? 1 : decimation), handover_(handover) {
  for (auto& s : slots_) s.q = Eigen::VectorXd::Zero(nq);
}

void PostureTap::onCycle(double t, bool has_reference, const control::ControlDiagnostics& d,
                         const Eigen::VectorXd& q_model, const Eigen::VectorXd&, const control::JointState&,
                         const control::JointCommand&) noexcept {
  if (handover_) {
    // The handover ran this cycle's reference() already (same thread): its counters are current.
    const std::uint64_t pattern = handover_->patternsStarted();
    const std::uint64_t done = handover_->stepsCompleted();
    if (pattern != acc_.pattern) {
      // A pattern spliced in at a touch-down (the step runtime): the step that ended there is
      // handed over first, under the pattern it ran in.
      if (done != acc_done_ && acc_.duration > 0.0) {
        acc_.step = static_cast<int>(acc_done_ - acc_base_);
        const std::uint64_t h = head_.load(std::memory_order_relaxed);
        ring_[h % kRing] = acc_;
        head_.store(h + 1, std::memory_order_release);
      }
      // Otherwise what ran after the previous pattern's last touch-down is no step's.
      acc_ = StepCostSample{};
      acc_.pattern = pattern;
      acc_base_ = acc_done_ = done;
    } else if (done != acc_done_) {
      // Touch-down: hand the step over (the reader skips entries it was too slow for).
      acc_.step = static_cast<int>(acc_done_ - acc_base_);
      const std::uint64_t h = head_.load(std::memory_order_relaxed);
      ring_[h % kRing] = acc_;
      head_.store(h + 1, std::memory_order_release);
      acc_ = StepCostSample{};
      acc_.pattern = pattern;
      acc_done_ = done;
    }
    const double dt = last_t_ >= 0.0 && t > last_t_ ? std::min(t - last_t_, 0.1) : 0.0;
    last_t_ = t;
    if (has_reference && std::isfinite(d.L_y)) {
      acc_.duration += dt;
      acc_.cost += d.L_y * dt;
      acc_.peak = std::max(acc_.peak, d.L_y);
      acc_.term_count = static_cast<int>(std::min<Eigen::Index>(d.terms.size(), control::kMaxReportedTerms));
      for (int i = 0; i < acc_.term_count; ++i) acc_.terms[static_cast<std::size_t>(i)] += d.terms[i] * dt;
    }
  }
  if (count_++ % static_cast<std::uint64_t>(decimation_) != 0) return;
  Slot& s = slots_[static_cast<std::size_t>(back_)];
  if (q_model.size() != s.q.size()) return;  // never resize on the control thread
  s.q = q_model;                              // same size: a copy, no allocation
  s.t = t;
  s.contact = d.contact;
  s.support_z = d.support_z;
  // Publish the back buffer; take the previous middle as the next back buffer.
  back_ = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) & ~kFresh;
}

bool PostureTap::read(Eigen::VectorXd& q, double& t) {
  std::array<bool, 2> contact;
  std::array<double, 2> support_z;
  return read(q, t, contact, support_z);
}

bool PostureTap::read(Eigen::VectorXd& q, double& t, std::array<bool, 2>& contact, std::array<double, 2>& support_z) {
  if (!(middle_.load(std::memory_order_acquire) & kFresh)) return false;
  front_ = middle_.exchange(front_, std::memory_order_acq_rel) & ~kFresh;
  const Slot& s = slots_[static_cast<std::size_t>(front_)];
  q = s.q;
  t = s.t;
  contact = s.contact;
  support_z = s.support_z;
  return true;
}

void PostureTap::readSteps(std::vector<StepCostSample>& out) {
  std::uint64_t h = head_.load(std::memory_order_acquire);
  if (h - tail_ > kRing) tail_ = h - kRing;  // too slow: the oldest were overwritten
  for (; tail_ < h; ++tail_) {
    const StepCostSample s = ring_[tail_ % kRing];
    // Overwritten while copying (the writer lapped the ring): drop it.
    if (head_.load(std::memory_order_acquire) - tail_ > kRing) continue;
    out.push_back(s);
  }
}

// ---- depth preview ---------------------------------------------------------------------------------

DepthPreviewSlot::DepthPreviewSlot(int max_points, double rate)
    : max_points_(std::max(1, max_points)),
      period_ns_(static_cast<std::int64_t>(1e9 / std::clamp(rate, 0.1, 100.0))) {}

void DepthPreviewSlot::offer(const model::RgbdFrame& f) {
  if (!f.has_pose) return;
  const auto now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                       std::chrono::steady_clock::now().time_since_epoch()).count();
  if (now < next_ns_) return;
  next_ns_ = now + period_ns_;
  const auto& in = f.intrinsics;
  if (in.width <= 0 || in.height <= 0 || f.depth.size() != static_cast<std::size_t>(in.width) * in.height ||
      in.fx <= 0 || in.fy <= 0)
    return;
  auto p = std::make_shared<DepthPreview>();
  p->stamp_ns = f.stamp_ns;
  p->sequence = f.sequence;
  p->intrinsics = in;
  p->world_T_camera = f.world_T_camera;
  if (!wanted_.load(std::memory_order_relaxed)) {  // the camera only
    slot_.store(std::move(p), std::memory_order_release);
    return;
  }
  // A regular grid whose valid pixels number about max_points: the stride from the valid share.
  std::size_t valid = 0;
  for (std::size_t i = 0; i < f.depth.size(); i += 7) valid += f.depth[i] != 0;
  const double share = static_cast<double>(valid) / static_cast<double>((f.depth.size() + 6) / 7);
  const int stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(share * static_cast<double>(f.depth.size()) /
                                                                       static_cast<double>(max_points_)))));
  p->xyz.reserve(static_cast<std::size_t>(max_points_) * 3 + 3);
  const Eigen::Matrix3d R = f.world_T_camera.linear();
  const Eigen::Vector3d o = f.world_T_camera.translation();
  for (int v = stride / 2; v < in.height; v += stride) {
    for (int u = stride / 2; u < in.width; u += stride) {
      const double z = f.depthMetres(u, v);
      if (z <= 0.0 || !std::isfinite(z)) continue;
      if (p->xyz.size() >= static_cast<std::size_t>(max_points_) * 3) break;
      const Eigen::Vector3d w = o + R * Eigen::Vector3d((u - in.cx) * z / in.fx, (v - in.cy) * z / in.fy, z);
      p->xyz.insert(p->xyz.end(), {static_cast<float>(w.x()), static_cast<float>(w.y()), static_cast<float>(w.z())});
    }
  }
  slot_.store(std::move(p), std::memory_order_release);
}

// ---- hub -------------------------------------------------------------------------------------------

void TelemetryHub::attachWalk(const WalkTelemetry& w) {
  std::lock_guard lk(mu_);
  v_ = View{};
  v_.attached = true;
  v_.walk = w;
}

void TelemetryHub::detachWalk() {
  std::lock_guard lk(mu_);
  v_ = View{};
  plans_.clear();
  pending_evaluations_.clear();
}

void TelemetryHub::planPublished(std::shared_ptr<const planning::WalkingPattern> pattern, long leg,
                                 double planning_time, std::uint64_t ordinal, std::size_t first_step) {
  std::lock_guard lk(mu_);
  if (!v_.attached) return;
  PlanRecord r;
  r.pattern = pattern;
  r.leg = leg;
  r.planning_time = planning_time;
  r.ordinal = ordinal ? ordinal : v_.walk.handover ? v_.walk.handover->patternsStarted() + 1 : 0;
  // The evaluations arrive indexed by the walk's step; the pattern's steps begin at first_step.
  if (first_step > 0 && pending_evaluations_.size() > first_step)
    pending_evaluations_.erase(pending_evaluations_.begin(),
                               pending_evaluations_.begin() + static_cast<std::ptrdiff_t>(first_step));
  else if (first_step > 0)
    pending_evaluations_.clear();
  r.evaluations = std::move(pending_evaluations_);
  pending_evaluations_.clear();
  plans_.push_back(std::move(r));
  if (plans_.size() > 6) plans_.erase(plans_.begin());
  v_.pattern = std::move(pattern);
  v_.pattern_leg = leg;
  v_.planning_time = planning_time;
  ++v_.plan_version;
}

void TelemetryHub::footstepsPlanned(const planning::FootstepPlan&) {
  std::lock_guard lk(mu_);
  pending_evaluations_.clear();
}

void TelemetryHub::stepEvaluated(std::size_t k, const planning::StepParameters& planned,
                                 const planning::StepEvaluation& e) {
  std::lock_guard lk(mu_);
  if (k > 10000) return;
  if (pending_evaluations_.size() <= k) pending_evaluations_.resize(k + 1);
  StepEvaluationInfo& s = pending_evaluations_[k];
  s.attempts = static_cast<int>(e.verdicts.size());
  s.feasible = e.feasible;
  s.wall_time = e.wall_time;
  s.budget = v_.walk.evaluation_budget > 0.0 ? v_.walk.evaluation_budget : planned.t_step;
  if (!e.verdicts.empty()) {
    s.cost_planned = e.verdicts.front().metrics.integrated_L;
    s.cost_run = e.verdicts.back().metrics.integrated_L;
    for (const auto& v : e.verdicts)
      if (!v.reinit.empty()) s.reinit += (s.reinit.empty() ? "" : "; ") + v.reinit;
  }
}

bool TelemetryHub::plan(std::uint64_t ordinal, PlanRecord& out) const {
  std::lock_guard lk(mu_);
  for (const auto& p : plans_) {
    if (p.ordinal == ordinal) {
      out = p;
      return true;
    }
  }
  return false;
}

void TelemetryHub::attachPerception(const PerceptionTelemetry& p) {
  std::lock_guard lk(mu_);
  perception_ = p;
}

void TelemetryHub::detachPerception() {
  std::lock_guard lk(mu_);
  perception_ = PerceptionTelemetry{};
}

bool TelemetryHub::withPerception(const std::function<void(const PerceptionTelemetry&)>& fn) const {
  std::lock_guard lk(mu_);
  if (!perception_.snapshots) return false;
  fn(perception_);
  return true;
}

TelemetryHub::View TelemetryHub::view() const {
  std::lock_guard lk(mu_);
  return v_;
}

bool TelemetryHub::withWalk(const std::function<void(const WalkTelemetry&)>& fn) const {
  std::lock_guard lk(mu_);
  if (!v_.attached) return false;
  fn(v_.walk);
  return true;
}

}  // namespace overstep::daemon
