#pragma once
// The contact state of a foot as a robot estimates it from its ankle force/torque sensor — one
// implementation for the walking stabilisation (control/stabilizer.hpp, in the 1 kHz loop) and the
// physics judge (sim/physics_hardware.hpp, after the walk).
//
// The sensor sits above the foot: it reads the force the foot exerts on the leg, which holds the
// foot's own weight and inertia, not only the ground's force. The ground's force on the foot is
//   C = F + Σ_b m_b (a_b − g),   and its moment about the sensor point p
//   M = τ + Σ_b (c_b − p) × m_b (a_b − g)   (+ I_b α_b, where the angular acceleration is known)
// over the bodies below the sensor (foot, toe) with masses m_b, centres of mass c_b and
// accelerations a_b (addBodyLoad). Uncorrected, a swinging foot's inertia read up to ±60 N (more
// than a 30 N contact threshold) and counted as a touch-down in mid-air.
//
// ContactSwitch: a Schmitt trigger on the corrected normal force with a debounced lift-off — in
// contact at once above `on` (a touch-down is unambiguous), out of contact once the force has
// stayed below `off` (< on) for `debounce` seconds (a shorter drop is contact chatter, e.g. the
// 1 ms losses of two stiff legs in double support, not a lift-off). Allocation-free.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>

namespace overstep::control {

/// Adds one body's weight and inertia below an F/T sensor at p to the sensor's wrench (F, τ),
/// turning it into the ground's wrench on the foot (see above). `acc_minus_g` is the body's CoM
/// acceleration less gravity (an accelerometer's reading: +9.81 up at rest), in the axes of F.
inline void addBodyLoad(Eigen::Vector3d& force, Eigen::Vector3d& moment, const Eigen::Vector3d& p, double mass,
                        const Eigen::Vector3d& com, const Eigen::Vector3d& acc_minus_g) noexcept {
  const Eigen::Vector3d f = mass * acc_minus_g;
  force += f;
  moment += (com - p).cross(f);
}

struct ContactSwitchConfig {
  double on = 0.0;        ///< N: in contact at once above this
  double off = 0.0;       ///< N: out of contact once below this for `debounce`
  double debounce = 0.0;  ///< s
};

class ContactSwitch {
 public:
  enum class Event { None, TouchDown, LiftOff };

  ContactSwitch() = default;
  explicit ContactSwitch(const ContactSwitchConfig& c, bool contact = false) : cfg_(c), contact_(contact) {}

  /// The state from the first reading alone (no history): in contact above `on`.
  void start(double force) noexcept {
    contact_ = force > cfg_.on;
    pending_ = NAN;
  }
  /// One reading at time t (s, increasing); returns the change of state it caused.
  Event update(double t, double force) noexcept {
    const bool crossed = contact_ ? force < cfg_.off : force > cfg_.on;
    if (!crossed) {
      pending_ = NAN;
      return Event::None;
    }
    if (std::isnan(pending_)) pending_ = t;
    if (contact_ && t - pending_ < cfg_.debounce - 1e-9) return Event::None;
    contact_ = !contact_;
    pending_ = NAN;
    return contact_ ? Event::TouchDown : Event::LiftOff;
  }
  bool contact() const noexcept { return contact_; }
  const ContactSwitchConfig& config() const noexcept { return cfg_; }

 private:
  ContactSwitchConfig cfg_;
  bool contact_ = false;
  double pending_ = NAN;  ///< since when the force has been past the threshold that changes the state
};

}  // namespace overstep::control
