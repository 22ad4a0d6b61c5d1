# Lola-like humanoid (paper §4.1, Fig. 1): 1.80 m, 60 kg, 24 position-controlled joints.
# Keys read by overstep::model::loadRobot (model/include/overstep/model/robot.hpp).
name: lola
urdf: lola.urdf
# 6 virtual joints base_x, base_y, base_z, base_yaw, base_pitch, base_roll are prepended: nq = 30.
floating_base: true
gravity: [0.0, 0.0, -9.81]
# In the comfort pose base_z is chosen so that the lowest of these frames is at z = 0.
ground_frames: [l_sole, r_sole]
# Walking posture with bent knees (CoM about 0.88 m above the ground). Unlisted joints are 0. [rad]
comfort_pose:
  l_hip_pitch: -0.40
  l_knee: 0.80
  l_ankle_pitch: -0.40
  r_hip_pitch: -0.40
  r_knee: 0.80
  r_ankle_pitch: -0.40
  l_shoulder_pitch: 0.0
  l_shoulder_roll: 0.12
  l_elbow: -0.40
  r_shoulder_pitch: 0.0
  r_shoulder_roll: -0.12
  r_elbow: -0.40
  head_tilt: 0.85     # the head camera looks at the ground 0.6-3.2 m ahead (the tilt joint's
                      # limit is 1.0; its limit cost starts 0.15 rad before)
# Asus Xtion PRO LIVE-like RGB-D camera on the pan/tilt head (optical frame: z fwd, x right, y down).
camera:
  frame: head_camera
  width: 640
  height: 480
  hfov_deg: 58.0
  vfov_deg: 45.0
  min_range: 0.8
  max_range: 3.5
# Task space of paper §4.2: both feet 6D, both toe joints, CoM 3D, upright torso: m = 20.
tasks:
  - {name: left_foot, type: frame_pose, frame: l_sole}
  - {name: right_foot, type: frame_pose, frame: r_sole}
  - {name: left_toe, type: joint, joint: l_toe}
  - {name: right_toe, type: joint, joint: r_toe}
  - {name: com, type: com}
  - {name: torso, type: frame_orientation, frame: torso}
