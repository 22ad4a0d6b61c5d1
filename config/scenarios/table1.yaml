# Table 1 of paper §3.7 with an interior optimum: `overstep reproduce` (and `overstep minimal
# --config scenarios/table1.yaml`). The minimal scenario (minimal.yaml) with a third obstacle to
# the right of the via point w2 and a lighter comfort cost: moving w2 (p) left approaches the
# lower obstacle, moving it right the new one, so the parameter optimum is inside p's range and
# the obstacle cost stays; the nullspace input moves the links off them. Measured (README,
# tests/planning/test_minimal.cpp): obstacle cost com < nul < par < loc, p_par and p_com inside
# (20, 100). Loaded by overstep::planning::loadMinimalScenario; unknown keys are errors.
# Units SI (m, s, rad) except p. Coordinates are (x, z) in the arm's plane, base at the origin.
robot: planar5             # robot name or path (config/robots/planar5)
task: ee                   # the robot's end-effector position task (rows x, z)
w1: [0.9, 0.9]             # [m] start point, reached at times[0]; q0 is solved from it (IK, closest to comfort)
w2_z: 0.3                  # [m] height of the via point w2 = (p * p_unit, w2_z), reached at times[1]
p_reference: 60            # reference value of p (Table 1: 60)
p_unit: 0.01               # [m per unit of p]: p is w2's horizontal coordinate in centimetres
p_bounds: [20, 100]        # box on p, enforced by projection in par / com
w3: [0.9, -0.3]            # [m] end point, reached at times[2]
times: [0.0, 1.2, 2.4]     # [s] fixed times at w1, w2, w3 (quintic time scaling on each straight segment)
dt: 0.006                  # [s] integration step (explicit Euler; paper §4.3.3: 6 control cycles)
alpha: 1.0                 # nullspace gain of q̇ = J# ẇ + α N u
drift_gain: 20.0           # [1/s] task drift compensation K_w of ẇ_cmd = ẇ_d + K_w (w_d − w(q))
# Two obstacles near the links, off the end-effector path (≥ 0.1 m from it): local control passes
# within 9 cm of the lower one in the second half of the motion.
obstacles:
  - {type: point, points: [[0.50, 0.12]], radius: 0.06}
  - {type: point, points: [[0.05, 0.75]], radius: 0.06}
# The third: 0.22 m right of w2 at p_ref (inside the activation distance of the link to w2).
  - {type: point, points: [[0.82, 0.30]], radius: 0.06}
costs:                     # weights c_i of eq. 6 and activation distances (control/costs.hpp CostConfig)
  joint_limits: 1.0
  joint_limit_activation: 0.1      # fraction of each joint's range
  comfort: 0.3                     # comfort pose: the robot's (config/robots/planar5/robot.yaml)
  velocity: 0.02                   # [s²/rad²]
  self_collision: 1.0
  self_activation_distance: 0.05   # [m]
  obstacle_collision: 30.0
  obstacle_activation_distance: 0.15  # [m]
optimizer:                 # Algorithm 1 (planning/optimizer.hpp)
  max_iterations: 200      # per method
  time_budget: 10.0        # [s] per method (anytime: best solution when it runs out)
  tol: 1.0e-6              # convergence on |ΔJ/J|
  initial_step: 1.0        # first line-search step α_0
  p_step_scale: 20.0       # diagonal scaling of the parameter direction (p in cm vs u in rad/s)
