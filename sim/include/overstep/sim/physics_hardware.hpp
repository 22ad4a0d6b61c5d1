#pragma once
// The hardware factory with the physics backend, and the physics judge of a run.
//
// The seam: control/ may use only model/, so control::makeHardware knows the backends that need
// nothing but joints (`sim`, `udp`). The `mujoco` backend needs the robot's model, its collision
// model and the scene (sim/), so sim::makeHardware — the factory every caller above sim uses (the
// walking pipeline) — builds `mujoco` itself and hands every other name to control::makeHardware.
// No arrow points upwards.
#include <Eigen/Core>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "overstep/control/hardware_factory.hpp"
#include "overstep/sim/mujoco_robot.hpp"

namespace overstep::sim {

/// What the `mujoco` backend is built from (ignored by the other backends).
struct PhysicsContext {
  const model::Model* model = nullptr;
  const model::CollisionModel* collision = nullptr;
  const Scene* scene = nullptr;
  MujocoParams params;
};

/// control::hardwareBackends() and "mujoco".
const std::vector<std::string>& hardwareBackends();

/// A new, unconfigured backend. `q_full`: the model state (floating base included) the robot
/// starts in; the kinematic backends take its actuated part. Throws std::invalid_argument on an
/// unknown backend, or `mujoco` without a model, collision model or scene in `physics`.
std::unique_ptr<control::HardwareComponent> makeHardware(const control::HardwareConfig& config,
                                                         std::vector<control::JointSpec> joints,
                                                         const Eigen::VectorXd& q_full, const PhysicsContext& physics);

/// Thresholds of the physics judge (walk report `physics`).
struct PhysicsLimits {
  double min_base_height = 0.55;    ///< m: root link above the lower sole; below it the robot fell
  double max_inclination = 0.35;    ///< rad: upper body tilt; beyond it the robot fell
  double max_other_contact = 50.0;  ///< N on robot parts other than the feet (knee, hand, torso): fell
  double max_slip = 0.02;           ///< m: a loaded foot's sole moved this far from where it was loaded
  double max_landing_error = 0.05;  ///< m: touch-down this far from the planned foothold
  double max_force_ratio = 3.0;     ///< peak normal force of one foot / body weight
  double cop_tolerance = 0.01;      ///< m: the measured CoP may lie this far outside the support polygon
  /// The contact state of each foot, as a robot estimates it from its ankle F/T sensor: a Schmitt
  /// trigger on the sensor's normal force — in contact as soon as it exceeds load_fraction of the
  /// body weight (a touch-down is unambiguous), out of contact once it has stayed below half of
  /// that for contact_debounce (a shorter drop is contact chatter, e.g. 1 ms losses in double
  /// support, not a lift-off). Support polygon, measured CoP, touch-downs, slip and landing all use
  /// this one state.
  double load_fraction = 0.1;       ///< of body weight
  double contact_debounce = 0.005;  ///< s
  /// m: a foot loaded again farther than this from where it was last loaded has touched down on a
  /// new foothold; nearer (and turned less than new_foothold_yaw), it is a re-contact of the same foothold (a bounce), not a step.
  double new_foothold_distance = 0.05;
  double new_foothold_yaw = 0.1;    ///< rad: ... or turned farther than this
};

/// A planned foothold (sole centre) of one foot, for the landing check.
struct PlannedFoothold {
  int foot = control::kLeftFoot;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
};

struct PhysicsVerdict {
  bool ok = false;
  std::string message;
  double duration = 0.0;            ///< s simulated
  bool fell = false;
  double fall_time = NAN;           ///< s since activation
  double min_base_height = INFINITY;
  double max_inclination = 0.0;
  double max_slip = 0.0;
  double max_landing_error = 0.0;   ///< NaN without planned footholds
  int touchdowns = 0;                ///< a foot loaded on a new foothold (a step)
  int recontacts = 0;                ///< a foot unloaded and loaded again on the same foothold (bounces)
  double max_force_ratio = 0.0;
  double min_cop_margin = INFINITY;  ///< measured (F/T) total CoP inside the support polygon [m]
  /// The contact solver's CoP inside the polygon of the feet it loads (more than half the contact
  /// threshold) [m]: the physical truth beside the measurement (diagnosis, not judged).
  double min_solver_cop_margin = INFINITY;
  int cop_outside = 0;               ///< samples beyond cop_tolerance
  double cop_error_median = NAN;     ///< m, |measured CoP − contact-solver CoP| (sensor check)
};

/// Judges the samples `robot` recorded. Samples after a fall are not judged further.
PhysicsVerdict judgePhysics(const MujocoRobot& robot, const PhysicsLimits& limits = {},
                            const std::vector<PlannedFoothold>& footholds = {});
/// The same on recorded samples of a robot of `total_mass` whose sole footprint spans
/// [sole_min, sole_max] in the sole frame.
PhysicsVerdict judgePhysics(const std::vector<PhysicsSample>& samples, double total_mass, const Eigen::Vector2d& sole_min,
                            const Eigen::Vector2d& sole_max, const PhysicsLimits& limits = {},
                            const std::vector<PlannedFoothold>& footholds = {});

}  // namespace overstep::sim
