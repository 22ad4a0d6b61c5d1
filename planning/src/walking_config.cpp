#include "overstep/planning/walking_config.hpp"

#include <yaml-cpp/yaml.h>

#include "overstep/model/binder.hpp"

namespace overstep::planning {
void describe(model::Binder& b, WalkingConfig& c) {
  b.section("foot", "The sole and the foot's collision volume.", [&](model::Binder& s) {
    s.number("toe_length", c.foot.toe_length).range(0.01, 1.0).inUnit("m").describe("Sole centre (ankle projection) to the front edge.");
    s.number("heel_length", c.foot.heel_length).range(0.01, 1.0).inUnit("m").describe("Sole centre to the back edge.");
    s.number("width", c.foot.width).range(0.01, 1.0).inUnit("m").describe("Sole width.");
    s.number("height", c.foot.height).range(0.0, 1.0).inUnit("m").describe("Height of the foot's collision volume above the sole.");
    s.number("toe_joint", c.foot.toe_joint).range(0.0, 1.0).inUnit("m").describe("Sole centre to the toe joint axis (toe segment in front).");
    s.number("toe_joint_height", c.foot.toe_joint_height).range(0.0, 0.2).inUnit("m").describe("Height of the toe joint axis above the sole.");
  });
  b.section("step_limits", "Kinematic limits of one step.", [&](model::Binder& s) {
    s.number("max_forward", c.limits.max_forward).range(0.0, 2.0).inUnit("m").describe("Max step length forward.");
    s.number("max_backward", c.limits.max_backward).range(0.0, 2.0).inUnit("m").describe("Max step length backward.");
    s.number("nominal_width", c.limits.nominal_width).range(0.0, 2.0).inUnit("m").describe("Lateral distance of the two sole centres when standing.");
    s.number("min_width", c.limits.min_width).range(0.0, 2.0).inUnit("m").describe("Min lateral distance (no crossing, no foot-foot collision).");
    s.number("max_width", c.limits.max_width).range(0.0, 2.0).inUnit("m").describe("Max lateral distance.");
    s.number("max_step_up", c.limits.max_step_up).range(0.0, 1.0).inUnit("m").describe("Max height gain of one step.");
    s.number("max_step_down", c.limits.max_step_down).range(0.0, 1.0).inUnit("m").describe("Max height loss of one step.");
    s.number("max_forward_down", c.limits.max_forward_down).range(0.0, 2.0).describe("Longest step down (target ahead of the stance foot): the stance leg on the higher surface bends while the body moves down and forward, and its ankle limits the step [m].");
    s.number("max_yaw_in", c.limits.max_yaw_in).range(0.0, 1.6).inUnit("rad").describe("Max yaw towards the stance foot.");
    s.number("max_yaw_out", c.limits.max_yaw_out).range(0.0, 1.6).inUnit("rad").describe("Max yaw away from the stance foot.");
  });
  b.section("foothold", "Where a foot may stand, and its swing clearance.", [&](model::Binder& s) {
    s.number("min_support_fraction", c.foothold.min_support_fraction).range(0.05, 1.0).describe("Part of the sole area that must lie on one surface.");
    s.number("max_surface_tilt", c.foothold.max_surface_tilt).range(0.0, 1.0).inUnit("rad").describe("Max tilt of a step surface from horizontal.");
    s.number("height_tolerance", c.foothold.height_tolerance).range(0.0, 0.5).inUnit("m").describe("Surfaces closer than this in height count as one level.");
    s.number("height_sigmas", c.foothold.height_sigmas).range(0.0, 10.0).describe("A perceived surface's height is uncertain by its height_sigma (0 on ground truth): where the level of such a surface is compared (a higher surface over the sole, a cover's top under a surface) the height tolerance grows by this many sigma of that surface; 0 ignores the uncertainty.");
    s.number("collision_lift", c.foothold.collision_lift).range(0.0, 0.2).inUnit("m").describe("Foot volume lifted by this above the sole for collision.");
    s.number("collision_margin", c.foothold.collision_margin).range(0.0, 0.5).inUnit("m").describe("Required clearance of the foot volume to obstacles.");
    s.number("swing_clearance", c.foothold.swing_clearance).range(0.0, 0.5).inUnit("m").describe("Dz_step of a normal step: swing height above footholds.");
    s.number("step_over_margin", c.foothold.step_over_margin).range(0.0, 0.5).inUnit("m").describe("Clearance over a stepped-over obstacle.");
    s.number("step_over_max_height", c.foothold.step_over_max_height).range(0.0, 1.0).inUnit("m").describe("Highest obstacle (above the footholds) stepped over.");
    s.number("step_over_max_depth", c.foothold.step_over_max_depth).range(0.0, 1.0).inUnit("m").describe("Deepest obstacle (along the step) stepped over.");
    s.number("step_over_approach", c.foothold.step_over_approach).range(0.0, 1.0).describe("Room between the rear foot's toe (heel of the landing foot) and a stepped-over obstacle, so that the swing foot can rise on an arc instead of straight up behind the body [m].");
    s.number("swing_corridor_margin", c.foothold.swing_corridor_margin).range(0.0, 0.5).inUnit("m").describe("Lateral growth of the swing corridor.");
    s.number("body_height", c.foothold.body_height).range(0.1, 10.0).describe("Obstacles whose bottom is higher than this above the.");
  });
  b.section("planner", "The anytime A* footstep planner.", [&](model::Binder& s) {
    s.numbers("forward", c.planner.forward).range(-2.0, 2.0).size(1, 1000).inUnit("m").describe("Step lengths.");
    s.numbers("lateral", c.planner.lateral).range(-1.0, 1.0).size(1, 1000).inUnit("m").describe("Extra width over nominal.");
    s.numbers("yaw", c.planner.yaw).range(-1.6, 1.6).size(1, 1000).inUnit("rad").describe("Yaw changes.");
    s.number("grid_resolution", c.planner.grid_resolution).range(0.005, 1.0).inUnit("m").describe("Closed-set cell size.");
    s.integer("yaw_bins", c.planner.yaw_bins).range(4, 1024).describe("Closed-set yaw bins.");
    s.number("heuristic_weight", c.planner.heuristic_weight).range(1.0, 100.0).describe("Initial weight of the anytime A* (IHMC: 1.5).");
    s.number("weight_decrement", c.planner.weight_decrement).range(0.0, 100.0).describe("Each improving pass lowers the weight by this, down to 1.");
    s.number("step_cost", c.planner.step_cost).atLeast(0.0).describe("Constant cost of one step [m-equivalent].");
    s.number("yaw_cost", c.planner.yaw_cost).atLeast(0.0).describe("Cost per radian of yaw change.");
    s.number("height_cost", c.planner.height_cost).atLeast(0.0).describe("Cost per metre of height change.");
    s.number("step_over_cost", c.planner.step_over_cost).atLeast(0.0).describe("Extra cost of stepping over an obstacle.");
    s.number("backward_cost", c.planner.backward_cost).atLeast(0.0).describe("Extra cost per metre of backward step.");
    s.number("lateral_cost", c.planner.lateral_cost).atLeast(0.0).describe("Extra cost per metre of deviation from nominal width.");
    s.number("clearance_cost", c.planner.clearance_cost).atLeast(0.0).describe("Cost of a foothold at the collision margin of an obstacle, falling quadratically to 0 at clearance_distance (keeps plans off the covers).");
    s.number("clearance_distance", c.planner.clearance_distance).range(0.0, 1.0).inUnit("m").describe("Footholds at least this far from every obstacle pay no clearance cost.");
    s.number("repeat_step_cost", c.planner.repeat_step_cost).range(-1.0, 100.0).describe("Extra cost of a first step with the foot that has just landed (a corrective step, searched for only where the scheduled foot finds no plan); < 0: never.");
    s.number("time_budget", c.planner.time_budget).range(1e-4, 600.0).inUnit("s").describe("Wall-clock budget of one plan.");
    s.integer("max_expansions", c.planner.max_expansions).range(1, 100000000).describe("Expansion cap of one plan.");
    s.number("goal_tolerance", c.planner.goal_tolerance).range(0.0, 5.0).inUnit("m").describe("Position tolerance of the last stance foot.");
    s.number("goal_yaw_tolerance", c.planner.goal_yaw_tolerance).range(0.0, 3.2).inUnit("rad").describe("Yaw tolerance of the last stance foot.");
    s.integer("max_steps", c.planner.max_steps).range(1, 100000).describe("A plan never has more steps than this.");
  });
  b.section("timing", "Step timing and toe-off.", [&](model::Binder& s) {
    s.number("t_step_min", c.timing.t_step_min).range(0.1, 10.0).inUnit("s").describe("Shortest step.");
    s.number("t_step_max", c.timing.t_step_max).range(0.1, 10.0).inUnit("s").describe("Longest step.");
    s.number("desired_speed", c.timing.desired_speed).range(0.01, 5.0).inUnit("m/s").describe("Walking speed the step time is chosen from.");
    s.number("double_support", c.timing.double_support).range(0.01, 0.9).describe("Double-support fraction of each step.");
    s.number("difficulty_time", c.timing.difficulty_time).range(0.0, 100.0).inUnit("s/m").describe("Extra step time per metre of dz_step above the normal one.");
    s.number("step_over_time", c.timing.step_over_time).range(0.0, 10.0).inUnit("s").describe("Extra time for a step over an obstacle.");
    s.number("toe_off_angle", c.timing.toe_off_angle).range(0.0, 1.0).inUnit("rad").describe("Toe rotation (heel lift) before a normal step's lift-off.");
    s.number("toe_off_angle_height", c.timing.toe_off_angle_height).range(0.0, 1.0).inUnit("rad").describe("Toe rotation of steps up or down.");
    s.number("toe_off_angle_step_over", c.timing.toe_off_angle_step_over).range(0.0, 1.0).inUnit("rad").describe("Toe rotation of a step over an obstacle.");
    s.number("toe_off_distance", c.timing.toe_off_distance).range(0.0, 5.0).inUnit("m").describe("A rear foot this far behind the stance foot lifts its heel too.");
    s.number("toe_off_start", c.timing.toe_off_start).range(0.0, 0.95).describe("Fraction of double support after which the heel lifts.");
    s.number("toe_off_return", c.timing.toe_off_return).range(0.05, 1.0).describe("Swing-path fraction by which the foot is flat again.");
    s.number("initial_shift", c.timing.initial_shift).range(0.1, 10.0).inUnit("s").describe("Duration of the initial weight shift before the first step.");
    s.number("final_settle", c.timing.final_settle).range(0.1, 10.0).inUnit("s").describe("Duration of the final settling after the last step.");
  });
  b.section("pattern", "The walking-pattern generator (three-mass model, preview control, ZMP feedback).", [&](model::Binder& s) {
    s.number("control_rate", c.pattern.control_rate).range(10.0, 100000.0).inUnit("Hz").describe("Rate of the sampled pattern.");
    s.number("com_height", c.pattern.com_height).range(0.1, 5.0).describe("Nominal H_cog above the footholds [m] (paper Table 3).");
    s.number("gravity", c.pattern.gravity).range(0.1, 100.0).describe("Gravitational acceleration.").inUnit("m/s^2");
    s.number("model_dt", c.pattern.model_dt).range(1e-4, 0.1).inUnit("s").describe("Step of the preview controller.");
    s.integer("preview_steps", c.pattern.preview_steps).range(1, 10).describe("Preview horizon in steps (paper: three steps).");
    s.number("preview_q", c.pattern.preview_q).range(1e-12, 1e12).describe("Weight of the CoP tracking error in the preview cost.");
    s.number("preview_r", c.pattern.preview_r).range(1e-15, 1e12).describe("Weight of the CoM jerk in the preview cost.");
    s.number("total_mass", c.pattern.total_mass).range(0.1, 10000.0).inUnit("kg").describe("Robot mass.");
    s.number("leg_mass", c.pattern.leg_mass).range(0.0, 5000.0).inUnit("kg").describe("Mass of one leg in the three-mass model (moves with the foot).");
    s.number("leg_mass_height", c.pattern.leg_mass_height).range(0.0, 5.0).inUnit("m").describe("Height of a leg's mass above its sole.");
    s.integer("three_mass_iterations", c.pattern.three_mass_iterations).range(0, 20).describe("Dynamics-filter passes correcting for the leg masses.");
    s.number("cop_forward", c.pattern.cop_forward).range(-0.5, 0.5).inUnit("m").describe("CoP travel along the stance sole during single support.");
    s.number("cop_toe_off", c.pattern.cop_toe_off).range(-0.5, 0.5).inUnit("m").describe("Before a step with toe rotation the CoP travels onto the stance sole's toe segment, this far ahead of the toe joint.");
    s.number("lateral_swing", c.pattern.lateral_swing).range(-0.5, 0.5).inUnit("m").describe("Default lateral swing dy (outward).");
    s.number("zmp_margin", c.pattern.zmp_margin).range(-1.0, 1.0).inUnit("m").describe("Multi-body ZMP must stay this far inside the support polygon.");
    s.number("ik_drift_gain", c.pattern.ik_drift_gain).range(0.0, 1e5).inUnit("1/s").describe("K_w of the IK run along the pattern for the ZMP check.");
    s.integer("zmp_feedback_iterations", c.pattern.zmp_feedback_iterations).range(0, 20).describe("Multi-body ZMP feedback passes (generateWithZmpFeedback): each runs the IK + RNEA along the pattern and shifts the three-mass model's target by the full robot's ZMP error; 0: none.");
    s.number("zmp_feedback_gain", c.pattern.zmp_feedback_gain).range(0.0, 2.0).describe("Fraction of the measured ZMP error fed back per pass.");
    s.boolean("zmp_feedback_controller", c.pattern.zmp_feedback_controller).describe("The ZMP feedback and its final check measure the controller's motion (nullspace input, reactive collision avoidance, arm compensation) instead of the bare inverse kinematics.");
    s.number("zmp_feedback_dt", c.pattern.zmp_feedback_dt).range(0.0, 0.1).describe("IK step of the feedback passes [s] (<= 0: the control period); the final check runs at the control period.");
  });
  b.section("receding", "Receding-horizon walking: the next step is planned while one runs.", [&](model::Binder& s) {
    s.integer("horizon", c.receding.horizon).range(1, 20).describe("Steps of each generated pattern (k+1 .. k+horizon; the preview needs about 3).");
    s.number("margin", c.receding.margin).range(0.0, 10.0).inUnit("s").describe("Planning budget of step k+1 = T_step,k minus this.");
    s.number("replan_time_budget", c.receding.replan_time_budget).range(1e-4, 600.0).inUnit("s").describe("Footstep planner budget of each replanning while walking.");
    s.integer("max_exclusions", c.receding.max_exclusions).range(0, 100).describe("Footstep replans per step with an infeasible foothold excluded.");
    s.number("exclusion_radius", c.receding.exclusion_radius).range(0.0, 1.0).inUnit("m").describe("An excluded foothold region: sole centres this close.");
    s.number("stop_time", c.receding.stop_time).range(0.1, 30.0).inUnit("s").describe("Duration of a safe stop: the walking CoM comes to rest over the feet.");
  });
}

WalkingConfig parseWalkingConfig(const std::string& text, const std::string& name) {
  const YAML::Node root = model::loadYaml(text, name);
  WalkingConfig c;
  model::Binder b(root, name);
  describe(b, c);
  b.close();
  c.source = name;
  // Cross-field checks, at the section they concern.
  const auto check = [&](bool ok, const char* section, const char* key, const char* what) {
    if (ok) return;
    const YAML::Node& croot = root;
    const YAML::Node n = croot.IsMap() ? croot[section] : YAML::Node();
    throw model::ConfigError({{model::locationOf(name, n.IsDefined() ? n : croot), key, what, ""}},
                             model::ConfigError::Style::Brief);
  };
  const StepLimits& l = c.limits;
  const TimingConfig& t = c.timing;
  const PatternConfig& pt = c.pattern;
  check(l.min_width <= l.nominal_width && l.nominal_width <= l.max_width, "step_limits", "step_limits",
        "need min_width <= nominal_width <= max_width");
  check(t.t_step_min <= t.t_step_max, "timing", "timing", "need t_step_min <= t_step_max");
  check(2.0 * pt.leg_mass < pt.total_mass, "pattern", "pattern.leg_mass", "two legs must weigh less than the robot");
  check(pt.model_dt * pt.control_rate >= 1.0 - 1e-9, "pattern", "pattern.model_dt", "must be at least one control period");
  return c;
}

WalkingConfig loadWalkingConfig(const std::string& path) {
  return parseWalkingConfig(model::readTextFile(path, "walking configuration"), path);
}

std::string walkingConfigPath(const std::string& config_dir, const std::string& robot) {
  return config_dir + "/robots/" + robot + "/walking.yaml";
}

}  // namespace overstep::planning
