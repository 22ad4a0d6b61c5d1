# 5-DoF planar manipulator of paper §3.2 (Fig. 2). Keys: see overstep/model/robot.hpp (loadRobot).
name: planar5
urdf: planar5.urdf
floating_base: false
gravity: [0.0, 0.0, -9.81]
# A bent, non-singular pose (q = 0 is the stretched, singular one). [rad]
comfort_pose:
  joint1: 0.4
  joint2: 0.4
  joint3: 0.4
  joint4: 0.4
  joint5: 0.4
# Task: end-effector position in the x-z plane: m = 2, nq = 5 -> 3 redundant DoF.
tasks:
  - {name: ee, type: frame_position, frame: ee, mask: [x, z]}
