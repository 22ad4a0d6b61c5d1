#include "overstep/control/hardware.hpp"

#include <cmath>
#include <stdexcept>
#include <unordered_set>

namespace overstep::control {

const char* toString(LifecycleState s) {
  switch (s) {
    case LifecycleState::Unconfigured: return "unconfigured";
    case LifecycleState::Inactive: return "inactive";
    case LifecycleState::Active: return "active";
  }
  return "?";
}

void validateJoints(const std::vector<JointSpec>& joints) {
  if (joints.empty()) throw std::invalid_argument("hardware: joint list is empty");
  std::unordered_set<std::string> names;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointSpec& j = joints[i];
    const std::string who = "hardware: joint " + std::to_string(i) + " '" + j.name + "'";
    if (j.name.empty()) throw std::invalid_argument(who + ": empty name");
    if (!names.insert(j.name).second) throw std::invalid_argument(who + ": duplicate name");
    if (!std::isfinite(j.q_min) || !std::isfinite(j.q_max) || !(j.q_min < j.q_max))
      throw std::invalid_argument(who + ": needs finite q_min < q_max");
    if (!std::isfinite(j.qd_max) || !(j.qd_max > 0.0))
      throw std::invalid_argument(who + ": needs finite qd_max > 0");
  }
}

HardwareComponent::HardwareComponent(std::vector<JointSpec> joints) : joints_(std::move(joints)) {
  validateJoints(joints_);
}

HardwareStatus HardwareComponent::configure() {
  if (state_ != LifecycleState::Unconfigured) return fail("configure: not unconfigured");
  const HardwareStatus s = onConfigure();
  if (s == HardwareStatus::Ok) state_ = LifecycleState::Inactive;
  return s;
}

HardwareStatus HardwareComponent::activate() {
  if (state_ != LifecycleState::Inactive) return fail("activate: not inactive");
  const HardwareStatus s = onActivate();
  if (s == HardwareStatus::Ok) state_ = LifecycleState::Active;
  return s;
}

HardwareStatus HardwareComponent::deactivate() {
  if (state_ != LifecycleState::Active) return fail("deactivate: not active");
  const HardwareStatus s = onDeactivate();
  // Deactivation always leaves the active state: a component that failed to stop cleanly must
  // not keep accepting targets.
  state_ = LifecycleState::Inactive;
  return s;
}

HardwareStatus HardwareComponent::cleanup() {
  if (state_ != LifecycleState::Inactive) return fail("cleanup: not inactive");
  const HardwareStatus s = onCleanup();
  if (s == HardwareStatus::Ok) state_ = LifecycleState::Unconfigured;
  return s;
}

HardwareStatus HardwareComponent::read(std::int64_t now_ns, std::int64_t period_ns, JointState& out) noexcept {
  if (state_ != LifecycleState::Active) return fail("read: not active");
  if (out.size() != numJoints() || out.qd.size() != numJoints()) return fail("read: state size mismatch");
  return onRead(now_ns, period_ns, out);
}

HardwareStatus HardwareComponent::write(std::int64_t now_ns, const JointCommand& cmd) noexcept {
  if (state_ != LifecycleState::Active) return fail("write: not active");
  if (cmd.size() != numJoints() || cmd.qd_d.size() != numJoints()) return fail("write: command size mismatch");
  if (!cmd.q_d.allFinite() || !cmd.qd_d.allFinite()) return fail("write: non-finite target");
  return onWrite(now_ns, cmd);
}

}  // namespace overstep::control
