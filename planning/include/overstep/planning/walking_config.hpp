#pragma once
// Walking configuration of a robot: foot geometry, step limits, the footstep lattice, timing and
// the parameters of the walking-pattern generator. Loaded from config/robots/<name>/walking.yaml;
// every key has a documented default (the defaults below are Lola's, see that file).
#include <string>
#include <vector>

namespace overstep::model {
class Binder;
}

namespace overstep::planning {

/// The sole of one foot, in the sole frame (origin at the sole centre on the ground, x forward,
/// z up). The sole is the rectangle [-heel_length, toe_length] x [-width/2, width/2].
struct FootGeometry {
  double toe_length = 0.18;    ///< sole centre (ankle projection) to the front edge [m]
  double heel_length = 0.08;   ///< sole centre to the back edge [m]
  double width = 0.13;         ///< sole width [m]
  double height = 0.06;        ///< height of the foot's collision volume above the sole [m]
  double toe_joint = 0.12;     ///< sole centre to the toe joint axis (toe segment in front) [m]
  double toe_joint_height = 0.015;  ///< height of the toe joint axis above the sole [m]
  double length() const { return toe_length + heel_length; }
};

/// Kinematic reach of one step: the swing foot's target relative to the stance foot, in the
/// stance foot's frame, for a left swing foot (mirrored for the right one).
struct StepLimits {
  double max_forward = 0.42;     ///< max step length forward [m]
  double max_backward = 0.20;    ///< max step length backward [m]
  double nominal_width = 0.18;   ///< lateral distance of the two sole centres when standing [m]
  double min_width = 0.16;       ///< min lateral distance (no crossing, no foot-foot collision) [m]
  double max_width = 0.36;       ///< max lateral distance [m]
  double max_step_up = 0.20;     ///< max height gain of one step [m]
  double max_step_down = 0.20;   ///< max height loss of one step [m]
  /// Longest step down (target ahead of the stance foot): the stance leg on the higher surface
  /// bends while the body moves down and forward, and its ankle limits the step [m].
  double max_forward_down = 0.42;
  double max_yaw_in = 0.15;      ///< max yaw towards the stance foot [rad]
  double max_yaw_out = 0.40;     ///< max yaw away from the stance foot [rad]
};

/// How a foothold is judged valid and how obstacles may be stepped over.
struct FootholdConfig {
  double min_support_fraction = 0.95;  ///< part of the sole area that must lie on one surface
  double max_surface_tilt = 0.26;      ///< max tilt of a step surface from horizontal [rad]
  double height_tolerance = 0.02;      ///< surfaces closer than this in height count as one level [m]
  /// A perceived surface's height is uncertain by its height_sigma (model::StepSurface; 0 on
  /// ground truth): where the planner compares the level of such a surface — a higher surface
  /// over the sole, the top of a cover under a surface — the tolerance grows by this many σ of
  /// that surface (0: the uncertainty is ignored)
  double height_sigmas = 3.0;
  double collision_lift = 0.01;        ///< foot volume lifted by this above the sole for collision [m]
  double collision_margin = 0.02;      ///< required clearance of the foot volume to obstacles [m]
  double swing_clearance = 0.04;       ///< dz_step of a normal step: swing height above footholds [m]
  double step_over_margin = 0.05;      ///< clearance over a stepped-over obstacle [m]
  double step_over_max_height = 0.22;  ///< highest obstacle (above the footholds) stepped over [m]
  double step_over_max_depth = 0.30;   ///< deepest obstacle (along the step) stepped over [m]
  /// Room between the rear foot's toe (heel of the landing foot) and a stepped-over obstacle, so
  /// that the swing foot can rise on an arc instead of straight up behind the body [m].
  double step_over_approach = 0.10;
  double swing_corridor_margin = 0.02; ///< lateral growth of the swing corridor [m]
  double body_height = 1.85;           ///< obstacles whose bottom is higher than this above the
                                       ///< footholds never block a step [m]
};

/// The search: lattice of step primitives, costs, budgets.
struct PlannerConfig {
  std::vector<double> forward = {-0.15, 0.0, 0.10, 0.20, 0.30, 0.35, 0.40};  ///< step lengths [m]
  std::vector<double> lateral = {-0.02, 0.0, 0.05, 0.10};  ///< extra width over nominal [m]
  std::vector<double> yaw = {-0.30, -0.15, 0.0, 0.15, 0.30};  ///< yaw changes [rad]
  double grid_resolution = 0.05;  ///< closed-set cell size [m]
  int yaw_bins = 36;              ///< closed-set yaw bins
  double heuristic_weight = 1.5;  ///< initial weight of the anytime A* (IHMC: 1.5)
  double weight_decrement = 0.25; ///< each improving pass lowers the weight by this, down to 1
  double step_cost = 0.30;        ///< constant cost of one step [m-equivalent]
  double yaw_cost = 0.50;         ///< cost per radian of yaw change
  double height_cost = 1.0;       ///< cost per metre of height change
  double step_over_cost = 0.2;    ///< extra cost of stepping over an obstacle
  double backward_cost = 0.3;     ///< extra cost per metre of backward step
  double lateral_cost = 0.5;      ///< extra cost per metre of deviation from nominal width
  /// Cost of a foothold near an obstacle: clearance_cost · (1 − s)², s = (clearance − collision
  /// margin) / (clearance_distance − collision margin) clamped to [0, 1]. A plan that keeps its
  /// footholds off the covers does not dead-end when a later world grows a cover by a few cm.
  double clearance_cost = 0.30;
  double clearance_distance = 0.10;  ///< [m] footholds at least this far from every obstacle pay nothing
  /// Extra cost of a first step with the foot that has just landed (the other foot stays the
  /// stance foot once more): a corrective step, searched for only where the scheduled foot finds
  /// no plan. < 0: never.
  double repeat_step_cost = 0.60;
  double time_budget = 0.05;      ///< wall-clock budget of one plan [s]
  int max_expansions = 200000;    ///< expansion cap of one plan
  double goal_tolerance = 0.12;   ///< position tolerance of the last stance foot [m]
  double goal_yaw_tolerance = 0.20;  ///< yaw tolerance of the last stance foot [rad]
  int max_steps = 60;             ///< a plan never has more steps than this
};

/// Step timing.
struct TimingConfig {
  double t_step_min = 0.7;        ///< shortest step [s]
  double t_step_max = 1.2;        ///< longest step [s]
  double desired_speed = 0.40;    ///< walking speed the step time is chosen from [m/s]
  double double_support = 0.2;    ///< double-support fraction of each step
  double difficulty_time = 1.5;   ///< extra step time per metre of dz_step above the normal one [s/m]
  double step_over_time = 0.2;    ///< extra time for a step over an obstacle [s]
  double toe_off_angle = 0.0;     ///< toe rotation (heel lift) before a normal step's lift-off [rad]
  double toe_off_angle_height = 0.35;  ///< toe rotation of steps up or down [rad]
  double toe_off_angle_step_over = 0.55;  ///< toe rotation of a step over an obstacle [rad]
  double toe_off_distance = 0.35; ///< a rear foot this far behind the stance foot lifts its heel too [m]
  double toe_off_start = 0.3;     ///< fraction of double support after which the heel lifts
  double toe_off_return = 0.5;    ///< swing-path fraction by which the foot is flat again
  double initial_shift = 0.8;     ///< duration of the initial weight shift before the first step [s]
  double final_settle = 1.0;      ///< duration of the final settling after the last step [s]
};

/// Walking-pattern generator: CoM, three-mass model, preview control.
struct PatternConfig {
  double control_rate = 1000.0;   ///< rate of the sampled pattern [Hz]
  double com_height = 0.88;       ///< nominal H_cog above the footholds [m] (paper Table 3)
  double gravity = 9.81;          ///< [m/s^2]
  double model_dt = 0.005;        ///< step of the preview controller [s]
  int preview_steps = 3;          ///< preview horizon in steps (paper: three steps)
  double preview_q = 1.0;         ///< weight of the CoP tracking error in the preview cost
  double preview_r = 1e-6;        ///< weight of the CoM jerk in the preview cost
  double total_mass = 60.0;       ///< robot mass [kg]
  double leg_mass = 7.0;          ///< mass of one leg in the three-mass model (moves with the foot) [kg]
  double leg_mass_height = 0.25;  ///< height of a leg's mass above its sole [m]
  int three_mass_iterations = 2;  ///< dynamics-filter passes correcting for the leg masses
  double cop_forward = 0.02;      ///< CoP travel along the stance sole during single support [m]
  /// Before a step with toe rotation the CoP travels onto the stance sole's toe segment, this far
  /// ahead of the toe joint [m]
  double cop_toe_off = 0.02;
  double lateral_swing = 0.01;    ///< default lateral swing dy (outward) [m]
  double zmp_margin = 0.01;       ///< multi-body ZMP must stay this far inside the support polygon [m]
  double ik_drift_gain = 50.0;    ///< K_w of the IK run along the pattern for the ZMP check [1/s]
  /// Multi-body ZMP feedback passes (generateWithZmpFeedback): each runs the IK + RNEA along the
  /// pattern and shifts the three-mass model's target by the full robot's ZMP error; 0: none.
  int zmp_feedback_iterations = 2;
  double zmp_feedback_gain = 1.0;  ///< fraction of the measured ZMP error fed back per pass
  /// IK step of the feedback passes [s] (<= 0: the control period); the final check runs at the
  /// control period.
  double zmp_feedback_dt = 0.0;
  /// The motion the ZMP feedback and its final check measure: false, the control law's inverse
  /// kinematics alone; true, the kinematic evaluation's controller (the 1 kHz loop's own: nullspace
  /// input, reactive collision avoidance, arm compensation), so that the predicted multi-body ZMP
  /// is the executed motion's and its error is fed back (WalkPipeline::balance).
  bool zmp_feedback_controller = false;
};

/// Receding-horizon walking (runtime/step_runtime.hpp): while step k runs, step k+1 is planned,
/// generated and evaluated and spliced in at the boundary.
struct RecedingConfig {
  int horizon = 3;                ///< steps of each generated pattern (k+1 .. k+horizon; the preview needs ~3)
  double margin = 0.1;            ///< planning budget of step k+1 = T_step,k minus this [s]
  double replan_time_budget = 0.05;  ///< footstep planner budget of each replanning while walking [s]
  int max_exclusions = 3;         ///< footstep replans per step with an infeasible foothold excluded
  double exclusion_radius = 0.08; ///< an excluded foothold region: sole centres this close [m]
  double stop_time = 2.0;         ///< duration of a safe stop: the walking CoM comes to rest over the feet [s]
};

struct WalkingConfig {
  std::string source;  ///< file it was loaded from, empty for defaults
  FootGeometry foot;
  StepLimits limits;
  FootholdConfig foothold;
  PlannerConfig planner;
  TimingConfig timing;
  PatternConfig pattern;
  RecedingConfig receding;
};

/// The keys of walking.yaml bound to c's fields (binder.hpp); the member initialisers above are
/// the declared defaults.
void describe(model::Binder& b, WalkingConfig& c);

/// Loads a walking configuration. Throws std::runtime_error naming file:line:column and the key
/// path for a malformed file, a wrong type, an out-of-range value or an unknown key (with the
/// nearest valid key suggested). Missing keys keep their defaults.
WalkingConfig loadWalkingConfig(const std::string& path);
/// Same, from YAML text (`name` is used in messages in place of a file name).
WalkingConfig parseWalkingConfig(const std::string& yaml_text, const std::string& name);
/// Path of a robot's walking.yaml below OVERSTEP source config dir: config/robots/<robot>/walking.yaml.
std::string walkingConfigPath(const std::string& config_dir, const std::string& robot);

}  // namespace overstep::planning
