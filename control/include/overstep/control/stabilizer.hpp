#pragma once
// Walking stabilisation of the 1 kHz loop (paper §4.1.2, Fig. 8; after Buschmann et al. 2011):
// the measured contact wrenches (ankle F/T sensors) and the upper-body inclination (IMU) modify
// the ideal workspace trajectories w_id before the inverse kinematics.
//
// Estimation (every cycle, from JointState::ft and ::imu):
//   * the CoP of each foot in its sole frame from its F/T wrench moved to the sole,
//     p = (−τ_y / f_z, τ_x / f_z) (a foot is loaded above `contact_threshold`);
//   * the total CoP in the world, each foot's CoP placed on the foot's reference pose;
//   * the upper body's inclination: roll and pitch of R_imu · R_torso,refᵀ (world axes), and its
//     rate from the gyro.
// Control (when enabled), allocation-free:
//   1. Force distribution: the desired normal forces split m·g between the feet by where the
//      reference CoP lies between them (all on the stance foot in single support).
//   2. Inclination control: a desired torque about the feet Δτ = −K_φ φ − D_φ φ̇ (roll, pitch),
//      shared between the feet by their desired forces — the upper body is brought back by moving
//      the CoP, not by bending it.
//   3. Foot torque (CoP) control, per loaded foot: desired sole torque from the reference CoP
//      clamped into the sole (f_z,measured · (p_y, −p_x)) plus its share of Δτ; the foot's
//      orientation yields to the torque error (admittance): δθ̇ = k_τ (τ_measured − τ_desired)
//      − δθ / T_τ, |δθ| ≤ max_foot_angle, applied about the sole's x and y axes.
//   4. Height-difference control (double support and touch-down compliance): the force error
//      e = (F_l − F_r) − (F_l,d − F_r,d) moves the feet apart vertically, δż = k_f e − δz / T_f,
//      |δz| ≤ max_height_offset, +δz/2 on the left foot, −δz/2 on the right. In single support it
//      acts only once the swing foot carries load (an early touch-down yields), otherwise δz relaxes.
// The offsets are applied to w_id of the two foot tasks (they change slowly; the controller's task
// drift gain K_w tracks them).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <string>

#include "overstep/control/feedback_controller.hpp"
#include "overstep/control/hardware.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"

namespace overstep::model {
class Binder;
}

namespace overstep::control {

/// control.yaml `stabilizer:` (all optional; the member initialisers are the declared defaults).
struct StabilizerConfig {
  bool enabled = false;              ///< off: estimation only, the reference is not modified
  double contact_threshold = 30.0;   ///< N: a foot with more normal force is loaded
  double foot_torque_gain = 0.0;     ///< k_τ [rad/(N m s)]
  double foot_torque_relax = 2.0;    ///< 1/T_τ [1/s]
  double max_foot_angle = 0.1;       ///< rad
  double force_gain = 0.0;           ///< k_f [m/(N s)]
  double force_relax = 2.0;          ///< 1/T_f [1/s]
  double max_height_offset = 0.02;   ///< m
  double inclination_gain = 0.0;     ///< K_φ [N m/rad]
  double inclination_damping = 0.0;  ///< D_φ [N m s/rad]
  double cop_margin = 0.02;          ///< m: the desired foot CoP stays this far inside the sole
  std::string left_foot_task = "left_foot";
  std::string right_foot_task = "right_foot";
  std::string torso_task = "torso";
  // Sole rectangle in the sole frame (from walking.yaml `foot:`, set by the caller, not a key).
  double sole_front = 0.18, sole_back = 0.08, sole_half_width = 0.065;
};

/// The keys of the `stabilizer` section (binder.hpp).
void describe(model::Binder& b, StabilizerConfig& c);

/// What the stabiliser estimated and did in the last cycle (for telemetry).
struct StabilizerState {
  bool sensors = false;  ///< the measurement had F/T and IMU readings
  std::array<double, 2> normal_force{0.0, 0.0};      ///< N per foot
  std::array<double, 2> desired_force{0.0, 0.0};     ///< N per foot
  std::array<bool, 2> loaded{false, false};
  std::array<Eigen::Vector2d, 2> cop_sole{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};  ///< sole frames
  std::array<Eigen::Vector2d, 2> cop_world{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  Eigen::Vector2d cop = Eigen::Vector2d::Zero();      ///< total CoP, world xy
  Eigen::Vector2d cop_ref = Eigen::Vector2d::Zero();  ///< reference CoP, world xy
  Eigen::Vector2d inclination = Eigen::Vector2d::Zero();  ///< roll, pitch [rad]
  std::array<Eigen::Vector2d, 2> foot_angle{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};  ///< δθ (sole x, y)
  double height_offset = 0.0;  ///< δz [m]
};

class Stabilizer {
 public:
  /// Throws std::invalid_argument on unknown task names or a foot task that is not a frame pose.
  Stabilizer(const model::Model& model, const model::TaskSpace& tasks, const StabilizerConfig& config);

  /// Estimates from `measured` and (when enabled) modifies ref.w / ref.wdot of the foot tasks.
  /// Without sensor readings the offsets relax to zero. Allocation-free, never throws.
  void apply(const JointState& measured, ControlReference& ref, double dt) noexcept;
  void reset() noexcept;

  const StabilizerState& state() const noexcept { return st_; }
  const StabilizerConfig& config() const noexcept { return cfg_; }

 private:
  StabilizerConfig cfg_;
  std::array<int, 2> task_{-1, -1};
  int torso_task_ = -1;
  std::array<model::Transform, 2> sole_in_sensor_{};  ///< sole frame in the foot link (sensor) frame
  double weight_ = 0.0;
  std::array<Eigen::Vector2d, 2> angle_{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  double dz_ = 0.0;
  StabilizerState st_;
};

}  // namespace overstep::control
