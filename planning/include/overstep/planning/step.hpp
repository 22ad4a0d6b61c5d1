#pragma once
// One walking step and its parameter set p_wp (paper §4.1.2, §4.2.2): the foothold, the step time,
// the swing height dz_step, the lateral swing dy, the CoM height H_cog and the swing-foot
// supporting points p_SF. The footstep planner sets them heuristically, the predictive
// optimisation improves them, the walking-pattern generator turns them into w_id(t).
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace overstep::planning {

enum class Foot : std::uint8_t { Left = 0, Right = 1 };
inline Foot other(Foot f) { return f == Foot::Left ? Foot::Right : Foot::Left; }
inline const char* toString(Foot f) { return f == Foot::Left ? "left" : "right"; }
/// +1 for the left foot, -1 for the right one: the side a foot lies on, seen from the other.
inline double side(Foot f) { return f == Foot::Left ? 1.0 : -1.0; }

/// Pose of one sole: centre of the sole on the ground (x, y, z) and heading yaw. Step surfaces are
/// near horizontal; the sole's roll and pitch follow the supporting surface's normal.
struct Foothold {
  Foot foot = Foot::Left;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< normal of the supporting surface
  std::uint32_t surface_id = 0;                       ///< id of the supporting step surface
};

/// A supporting point of the swing-foot trajectory (one entry of p_SF), in the step's own frame:
/// `progress` along the straight line from lift-off to touch-down (0..1), a lateral offset as a
/// multiple of dy (outward positive), and a height as a multiple of dz_step above a base height.
/// The base is the lower foothold's height plus `rise` times the height difference of the two
/// footholds (rise 1: the higher foothold; stepping up, early points have rise < 1 so that the
/// foot does not climb to the final height while it is still behind the body). `phase` (0..1) is the swing-path parameter sigma at which it is passed;
/// sigma(t) runs from 0 to 1 over single support as a quintic with zero velocity and acceleration
/// at both ends, so lift-off and touch-down are smooth to acceleration level (paper §4.2.2).
struct SwingPoint {
  double phase = 0.5;
  double progress = 0.5;
  double lateral = 1.0;
  double height = 1.0;
  double rise = 1.0;
};

/// Why a step is what it is (for reports, drawings and the kinematic evaluation).
enum class StepKind : std::uint8_t { Normal = 0, StepUp, StepDown, StepOver, Closing };
const char* toString(StepKind k);

/// The parameter set p_wp of one step: the swing foot moves from its previous foothold to
/// `target` while the other foot stands.
struct StepParameters {
  Foothold target;                ///< where the swing foot lands
  double t_step = 0.8;            ///< step time T_step (double support + single support) [s]
  double dz_step = 0.04;          ///< swing height above the higher foothold [m]
  double dy = 0.01;               ///< lateral swing amplitude, outward [m]
  double h_cog = 0.88;            ///< CoM height above the footholds at the end of the step [m]
  std::vector<SwingPoint> p_sf;   ///< swing-foot supporting points (at least one)
  /// Toe rotation: the swing foot rolls over its toe joint by this angle (heel up) at the end of
  /// double support and pitches back flat during the first part of the swing [rad]; 0: flat.
  double toe_angle = 0.0;
  StepKind kind = StepKind::Normal;
  std::int64_t obstacle_id = -1;  ///< obstacle stepped over, -1 when none
};

/// Both feet standing: the start of a plan.
struct Stance {
  Foothold left;
  Foothold right;
  Foot next_swing = Foot::Left;  ///< the foot that moves first
  const Foothold& of(Foot f) const { return f == Foot::Left ? left : right; }
  Foothold& of(Foot f) { return f == Foot::Left ? left : right; }
};

/// Default swing-foot supporting points of a normal step: lift, apex, approach.
std::vector<SwingPoint> defaultSwingPoints();

/// Wraps an angle to (-pi, pi].
double wrapAngle(double a);

}  // namespace overstep::planning
