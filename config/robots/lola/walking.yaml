# Walking configuration of the Lola-like humanoid: footstep planner, step timing and the
# walking-pattern generator (planning/include/overstep/planning/walking_config.hpp documents every
# key; a key left out keeps the default written there, which is also the value below).
# Sources: paper §4.3.3 / §5 (T_step 0.7–1.2 s, steps 0.3–0.4 m, H_cog 0.88 m, dz_clear 0.04 m),
# IHMC's footstep planner (weight 1.5, reach 0.45 m, 90 % foothold), lola.urdf / collision.yaml
# (sole 0.26 m long incl. the toe: 0.18 m in front of the ankle, 0.08 m behind; 0.13 m wide;
# hips at y = ±0.09).
foot:
  toe_length: 0.18       # sole centre (below the ankle) to the toe tip [m]
  heel_length: 0.08      # sole centre to the heel [m]
  width: 0.13            # [m]
  height: 0.06           # height of the default foot volume (used only without a collision model) [m]
  toe_joint: 0.12        # sole centre to the toe joint axis [m]
  toe_joint_height: 0.015  # toe joint axis above the sole [m] (lola.urdf)
step_limits:
  max_forward: 0.42      # [m] swing-foot target ahead of the stance foot (Lola: 0.3-0.4 m steps)
  max_backward: 0.20     # [m]
  nominal_width: 0.18    # [m] lateral distance of the soles when standing (hip width)
  min_width: 0.16        # [m]
  max_width: 0.36        # [m]
  max_step_up: 0.20      # [m]
  max_step_down: 0.20    # [m]
  max_forward_down: 0.35 # [m] longest step down (the stance ankle on the higher surface limits it)
  max_yaw_in: 0.15       # [rad] towards the stance foot
  max_yaw_out: 0.40      # [rad] away from the stance foot
foothold:
  min_support_fraction: 0.95   # of the sole area on one step surface
  max_surface_tilt: 0.26       # [rad] (15 deg)
  height_tolerance: 0.02       # [m]
  collision_lift: 0.01         # [m] foot volume lifted above the sole for the obstacle check
  collision_margin: 0.02       # [m] clearance of the foot volume to every obstacle
  swing_clearance: 0.04        # [m] dz_step of a normal step (paper: dz_clear = 0.04 m)
  step_over_margin: 0.05       # [m] clearance over a stepped-over obstacle
  step_over_max_height: 0.22   # [m] highest obstacle stepped over
  step_over_max_depth: 0.30    # [m] deepest obstacle (along the step) stepped over
  step_over_approach: 0.0      # [m] room from the rear toe / the landing heel to a stepped-over obstacle (0.1 helps the swing but the cluttered plan no longer fits 50 ms)
  swing_corridor_margin: 0.02  # [m]
  body_height: 1.85            # [m] obstacles starting higher than this never block a step
planner:
  forward: [-0.15, 0.0, 0.10, 0.20, 0.30, 0.35, 0.40]  # step lengths of the lattice [m]
  lateral: [-0.02, 0.0, 0.05, 0.10]                    # extra width over nominal_width [m]
  yaw: [-0.30, -0.15, 0.0, 0.15, 0.30]                 # yaw changes [rad]
  grid_resolution: 0.05   # [m] (IHMC: 5 cm)
  yaw_bins: 36            # (IHMC: 36)
  heuristic_weight: 1.5   # first pass of the anytime A* (IHMC: 1.5)
  weight_decrement: 0.25  # later passes lower the weight down to 1
  step_cost: 0.30
  yaw_cost: 0.50
  height_cost: 1.0
  step_over_cost: 0.2
  backward_cost: 0.3
  lateral_cost: 0.5
  clearance_cost: 0.30    # a foothold at the collision margin of an obstacle costs one step more (falls to 0 at clearance_distance)
  clearance_distance: 0.10  # [m]
  repeat_step_cost: 0.60  # a first step with the foot that has just landed (corrective step, only where the scheduled foot finds no plan); < 0: never
  time_budget: 0.05       # [s] per plan
  max_expansions: 200000
  goal_tolerance: 0.12    # [m]
  goal_yaw_tolerance: 0.20  # [rad]
  max_steps: 60
timing:
  t_step_min: 0.7         # [s]
  t_step_max: 1.2         # [s]
  desired_speed: 0.40     # [m/s]
  double_support: 0.2     # fraction of each step
  difficulty_time: 1.5    # [s/m] extra time per metre of extra swing height or height change
  step_over_time: 0.2     # [s]
  toe_off_angle: 0.0      # [rad] toe rotation (heel lift) before lift-off of a normal step
  toe_off_angle_height: 0.35  # [rad] ... of a step up or down (the rear ankle would reach its limit)
  toe_off_angle_step_over: 0.55  # [rad] ... of a step over an obstacle (the highest swings)
  toe_off_distance: 0.35  # [m] a rear foot this far behind the stance foot lifts its heel as well
  toe_off_start: 0.4      # fraction of double support after which the heel lifts
  toe_off_return: 0.8     # swing-path fraction by which the swing foot is flat again
  initial_shift: 0.8      # [s]
  final_settle: 1.0       # [s]
pattern:
  control_rate: 1000.0    # [Hz]
  com_height: 0.85        # [m] H_cog above the lower foothold (paper Table 3: 0.88 m on Lola; our URDF legs stretch at 0.4 m steps above 0.86 m)
  gravity: 9.81
  model_dt: 0.005         # [s] preview-control step
  preview_steps: 3        # preview horizon in steps (paper: three)
  preview_q: 1.0
  preview_r: 1.0e-6
  total_mass: 60.0        # [kg]
  leg_mass: 7.0           # [kg] shank + foot + half thigh (lola.urdf)
  leg_mass_height: 0.25   # [m]
  three_mass_iterations: 3
  cop_forward: 0.02       # [m]
  cop_toe_off: 0.02       # [m] before a step with toe rotation the CoP travels this far past the stance foot's toe joint
  lateral_swing: 0.01     # [m] dy
  zmp_margin: 0.01        # [m]
  ik_drift_gain: 50.0     # [1/s]
  zmp_feedback_iterations: 2  # multi-body ZMP feedback passes (IK + RNEA along the pattern, error fed back into the three-mass target)
  zmp_feedback_gain: 1.0
  zmp_feedback_dt: 0.005  # [s] IK step of the feedback passes (the final check runs at the control rate); 0: the control period
  zmp_feedback_controller: false  # measure the controller's motion (nullspace, RCA, arms) instead of the bare IK: the predicted ZMP then tells the executed one (complex_obstacle, RCA unfiltered: IK +52 mm, controller +30/-10 mm (1/5 ms), executed -41 mm)

# Receding-horizon walking (runtime/step_runtime.hpp): while step k runs, the footsteps are
# replanned from the committed steps on, the pattern of steps k+1 .. k+horizon is generated from
# the running pattern's state at the boundary, step k+1 is evaluated and spliced in at the touch-down
# of step k. A step not ready in time (or infeasible after every replan) is never run: the robot
# takes the safe stop prepared with the step before and stands.
receding:
  horizon: 3              # steps per generated pattern (the CoM preview looks three steps ahead)
  margin: 0.1             # [s] planning budget of step k+1 = T_step,k - margin
  replan_time_budget: 0.05  # [s] footstep planner budget of each replanning while walking
  max_exclusions: 3       # replans per step with an infeasible foothold region excluded
  exclusion_radius: 0.08  # [m] sole centres this close to an infeasible foothold are excluded
  stop_time: 2.0          # [s] duration of a safe stop (the walking CoM comes to rest over the feet)
