// PostureTap (control thread -> telemetry thread, lock-free) and TelemetryHub (walking stage ->
// telemetry thread). See telemetry.hpp.
#include "overstep/daemon/telemetry.hpp"

namespace overstep::daemon {

PostureTap::PostureTap(int nq, int decimation) : decimation_(decimation < 1 ? 1 : decimation) {
  for (auto& s : slots_) s.q = Eigen::VectorXd::Zero(nq);
}

void PostureTap::onCycle(double t, bool, const control::ControlDiagnostics&, const Eigen::VectorXd& q_model,
                         const Eigen::VectorXd&, const control::JointState&, const control::JointCommand&) noexcept {
  if (count_++ % static_cast<std::uint64_t>(decimation_) != 0) return;
  Slot& s = slots_[static_cast<std::size_t>(back_)];
  if (q_model.size() != s.q.size()) return;  // never resize on the control thread
  s.q = q_model;                              // same size: a copy, no allocation
  s.t = t;
  // Publish the back buffer; take the previous middle as the next back buffer.
  back_ = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) & ~kFresh;
}

bool PostureTap::read(Eigen::VectorXd& q, double& t) {
  if (!(middle_.load(std::memory_order_acquire) & kFresh)) return false;
  front_ = middle_.exchange(front_, std::memory_order_acq_rel) & ~kFresh;
  const Slot& s = slots_[static_cast<std::size_t>(front_)];
  q = s.q;
  t = s.t;
  return true;
}

void TelemetryHub::attachWalk(const WalkTelemetry& w) {
  std::lock_guard lk(mu_);
  v_ = View{};
  v_.attached = true;
  v_.walk = w;
}

void TelemetryHub::detachWalk() {
  std::lock_guard lk(mu_);
  v_ = View{};
}

void TelemetryHub::planPublished(std::shared_ptr<const planning::WalkingPattern> pattern, long leg,
                                 double planning_time) {
  std::lock_guard lk(mu_);
  if (!v_.attached) return;
  v_.pattern = std::move(pattern);
  v_.pattern_leg = leg;
  v_.planning_time = planning_time;
  ++v_.plan_version;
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
