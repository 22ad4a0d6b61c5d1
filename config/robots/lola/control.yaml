# Feedback control of the Lola-like humanoid (paper §4.1.2, eqs. 23–26, 28, 29), its cost weights
# and the kinematic evaluation (§4.3.1). Read by `overstep walk`, `overstep plan` and overstepd's
# walking stage (runtime::loadControlFile). Every key is optional; the values here are Lola's, the
# declared defaults (RCA and angular momentum off) and every key's doc, type and unit are printed by
# `overstep config --print-defaults control`.
feedback:
  alpha: 1.0                 # nullspace gain
  task_drift_gain: 50.0      # K_w [1/s]
  # K_u [1/s] of eq. 29, u = u_opt + K_u (q_R − q_M): pulls the model state towards the measured
  # joints through the nullspace. The servo (40 Hz, ω_s = 251 rad/s) lags q_M by q̇/ω_s, so the
  # term feeds back K_u/ω_s ≈ 2 % of the nullspace velocity — negligible against tracking — while
  # a drift of model and robot decays with 1/K_u = 0.2 s, well inside one step (0.7–1.2 s).
  input_drift_gain: 5.0
  angular_momentum: 0.2      # c_ang
  angular_momentum_axes: [0.1, 0.1, 1.0]
  angular_momentum_leak: 1.0 # [1/s]
  # Paper §4.2.4 (Schwienbacher et al. 2011): the arms compensate the legs' angular momentum.
  angular_momentum_joints: [l_shoulder_pitch, l_shoulder_roll, l_elbow, r_shoulder_pitch, r_shoulder_roll, r_elbow]
  rca_gain: 0.002            # k_RCA of eq. 24 [m²/s per unit gradient]: ẋ_RCA = k ∇_x L_RCA through the swing leg
  rca_decay: 2.0             # [1/s]
  rca_landing_decay: 40.0    # [1/s]
  rca_max_offset: 0.10       # [m]
  rca_max_speed: 1.0         # [m/s]
  rca_velocity_time_constant: 0.05  # [s] first-order filter of ẋ_RCA: an unfiltered step of the swing foot's velocity spiked the executed ZMP by 0.3-0.4 m
  rca_fade_start: 0.8        # swing phase after which x_RCA fades out (0 at touch-down)
  rca_terms: [joint_limits, self_collision, obstacle_collision]
  # The obstacle cost changes at once where the collision world does (a new snapshot, an object
  # leaving the camera's view): its gradient enters the nullspace input through a first-order
  # filter, so the joints' velocities change within ~3 time constants instead of one cycle.
  obstacle_gradient_time_constant: 0.05  # [s]
costs:
  joint_limits: 1.0
  joint_limit_activation: 0.1
  comfort: 1.0
  velocity: 0.1
  self_collision: 1.0
  self_activation_distance: 0.05
  obstacle_collision: 1.0
  obstacle_activation_distance: 0.10
evaluation:
  integration_multiple: 6    # paper: 6x the control cycle
  min_joint_margin: 0.005
  max_velocity_ratio: 0.97   # margin: the 1 kHz execution differs slightly from the 6 ms evaluation
  max_task_error: 0.005
  max_rca_offset: 0.02
  max_attempts: 6
  t_step_increment: 0.1      # [s] re-initialisation after velocity problems: a slower step
  t_step_max: 1.8            # [s] (the planner chooses 0.7–1.2 s; re-initialisation may slow a hard step further)
# Walking stabilisation (paper §4.1.2, Fig. 8): the ankle F/T sensors and the upper-body IMU modify
# the foot trajectories before the IK. Only hardware with these sensors (`mujoco`) feeds it; the
# kinematic `sim` servo has none, and the reference stays the ideal one. Loop bandwidths with the
# mujoco servos (20000 N m/rad): foot torque k_τ·kp ≈ 20 rad/s, height k_f·k_leg ≈ 12 rad/s.
stabilizer:
  enabled: true
  contact_threshold: 30.0    # [N]
  foot_torque_gain: 0.001    # k_τ [rad/(N m s)]
  foot_torque_relax: 1.0     # [1/s]
  max_foot_angle: 0.1        # [rad]
  force_gain: 1.0e-4         # k_f [m/(N s)]
  force_relax: 0.5           # [1/s]
  max_height_offset: 0.02    # [m]
  inclination_gain: 600.0    # K_φ [N m/rad]
  inclination_damping: 100.0 # D_φ [N m s/rad]
  cop_margin: 0.02           # [m]
optimization:
  # Predictive optimisation of every step inside the step before's time (paper §4.3, Algorithm 1):
  # loc (evaluation only), par (step parameters), nul (nullspace input), com (both). overstepd's
  # walking.method and `overstep walk --method` override it.
  method: loc
  parameters: [dz_step, dy]               # paper §5.2.1
  step_over_parameters: [h_cog, dz_step]  # paper Table 3
  max_iterations: 10
  # The line search's trial rollouts in batches of 2 and the numeric p-gradient's columns over a
  # pool of 2 workers (the planner thread and one more); the iterates are those of one thread.
  threads: 2
