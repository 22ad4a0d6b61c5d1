<?xml version="1.0"?>
<!-- Lola-like humanoid for overstep: 1.80 m, 60 kg, 24 joints. Figures and sources: README.md -->
<robot name="lola">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.0963333" ixy="0" ixz="0" iyy="0.0546667" iyz="0" izz="0.108333"/>
    </inertial>
  </link>
  <link name="l_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00106667" ixy="0" ixz="0" iyy="0.00136667" iyz="0" izz="0.00136667"/>
    </inertial>
  </link>
  <link name="l_hip_roll_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.00508333" ixy="0" ixz="0" iyy="0.00616667" iyz="0" izz="0.00708333"/>
    </inertial>
  </link>
  <link name="l_thigh">
    <inertial>
      <origin xyz="0 0.01 -0.16" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0760417" ixy="0" ixz="0" iyy="0.0760417" iyz="0" izz="0.012"/>
    </inertial>
  </link>
  <link name="l_shank">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0371042" ixy="0" ixz="0" iyy="0.0371042" iyz="0" izz="0.00416667"/>
    </inertial>
  </link>
  <link name="l_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00024" ixy="0" ixz="0" iyy="0.00024" iyz="0" izz="0.00024"/>
    </inertial>
  </link>
  <link name="l_foot">
    <inertial>
      <origin xyz="0.02 0 -0.07" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00225" ixy="0" ixz="0" iyy="0.00545" iyz="0" izz="0.0068"/>
    </inertial>
  </link>
  <link name="l_toe_link">
    <inertial>
      <origin xyz="0.03 0 -0.005" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000208333" ixy="0" ixz="0" iyy="6.66667e-05" iyz="0" izz="0.000261667"/>
    </inertial>
  </link>
  <link name="l_sole"/>
  <link name="l_toe_tip"/>
  <link name="r_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00106667" ixy="0" ixz="0" iyy="0.00136667" iyz="0" izz="0.00136667"/>
    </inertial>
  </link>
  <link name="r_hip_roll_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.00508333" ixy="0" ixz="0" iyy="0.00616667" iyz="0" izz="0.00708333"/>
    </inertial>
  </link>
  <link name="r_thigh">
    <inertial>
      <origin xyz="0 -0.01 -0.16" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0760417" ixy="0" ixz="0" iyy="0.0760417" iyz="0" izz="0.012"/>
    </inertial>
  </link>
  <link name="r_shank">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0371042" ixy="0" ixz="0" iyy="0.0371042" iyz="0" izz="0.00416667"/>
    </inertial>
  </link>
  <link name="r_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00024" ixy="0" ixz="0" iyy="0.00024" iyz="0" izz="0.00024"/>
    </inertial>
  </link>
  <link name="r_foot">
    <inertial>
      <origin xyz="0.02 0 -0.07" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00225" ixy="0" ixz="0" iyy="0.00545" iyz="0" izz="0.0068"/>
    </inertial>
  </link>
  <link name="r_toe_link">
    <inertial>
      <origin xyz="0.03 0 -0.005" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000208333" ixy="0" ixz="0" iyy="6.66667e-05" iyz="0" izz="0.000261667"/>
    </inertial>
  </link>
  <link name="r_sole"/>
  <link name="r_toe_tip"/>
  <link name="pelvis_yaw_link">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0024"/>
    </inertial>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="-0.02 0 0.2" rpy="0 0 0"/>
      <mass value="14.6"/>
      <inertia ixx="0.352347" ixy="0" ixz="0" iyy="0.264747" iyz="0" izz="0.22776"/>
    </inertial>
  </link>
  <link name="l_shoulder_link">
    <inertial>
      <origin xyz="0 0.02 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000533333" ixy="0" ixz="0" iyy="0.000533333" iyz="0" izz="0.000533333"/>
    </inertial>
  </link>
  <link name="l_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0118625" ixy="0" ixz="0" iyy="0.0118625" iyz="0" izz="0.001225"/>
    </inertial>
  </link>
  <link name="l_forearm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00683333" ixy="0" ixz="0" iyy="0.00683333" iyz="0" izz="0.0006"/>
    </inertial>
  </link>
  <link name="l_hand"/>
  <link name="r_shoulder_link">
    <inertial>
      <origin xyz="0 -0.02 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000533333" ixy="0" ixz="0" iyy="0.000533333" iyz="0" izz="0.000533333"/>
    </inertial>
  </link>
  <link name="r_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0118625" ixy="0" ixz="0" iyy="0.0118625" iyz="0" izz="0.001225"/>
    </inertial>
  </link>
  <link name="r_forearm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00683333" ixy="0" ixz="0" iyy="0.00683333" iyz="0" izz="0.0006"/>
    </inertial>
  </link>
  <link name="r_hand"/>
  <link name="head_pan_link">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00024" ixy="0" ixz="0" iyy="0.00024" iyz="0" izz="0.00024"/>
    </inertial>
  </link>
  <link name="head">
    <inertial>
      <origin xyz="0.02 0 0.06" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.00894" ixy="0" ixz="0" iyy="0.00678" iyz="0" izz="0.00984"/>
    </inertial>
  </link>
  <link name="head_camera"/>
  <joint name="l_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="l_hip_yaw_link"/>
    <origin xyz="0 0.09 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" velocity="5" effort="60"/>
  </joint>
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_yaw_link"/>
    <child link="l_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.6" velocity="5" effort="150"/>
  </joint>
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_roll_link"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="0.6" velocity="6" effort="200"/>
  </joint>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <origin xyz="0 0 -0.41" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="2.3" velocity="7" effort="250"/>
  </joint>
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_shank"/>
    <child link="l_ankle_link"/>
    <origin xyz="0 0 -0.41" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.8" velocity="6" effort="150"/>
  </joint>
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_link"/>
    <child link="l_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" velocity="6" effort="100"/>
  </joint>
  <joint name="l_toe" type="revolute">
    <parent link="l_foot"/>
    <child link="l_toe_link"/>
    <origin xyz="0.12 0 -0.085" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.2" velocity="8" effort="30"/>
  </joint>
  <joint name="l_sole_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
  </joint>
  <joint name="l_toe_tip_fixed" type="fixed">
    <parent link="l_toe_link"/>
    <child link="l_toe_tip"/>
    <origin xyz="0.06 0 -0.015" rpy="0 0 0"/>
  </joint>
  <joint name="r_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="r_hip_yaw_link"/>
    <origin xyz="0 -0.09 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" velocity="5" effort="60"/>
  </joint>
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_yaw_link"/>
    <child link="r_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.35" velocity="5" effort="150"/>
  </joint>
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_roll_link"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="0.6" velocity="6" effort="200"/>
  </joint>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <origin xyz="0 0 -0.41" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="2.3" velocity="7" effort="250"/>
  </joint>
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_shank"/>
    <child link="r_ankle_link"/>
    <origin xyz="0 0 -0.41" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.8" velocity="6" effort="150"/>
  </joint>
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_link"/>
    <child link="r_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" velocity="6" effort="100"/>
  </joint>
  <joint name="r_toe" type="revolute">
    <parent link="r_foot"/>
    <child link="r_toe_link"/>
    <origin xyz="0.12 0 -0.085" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.2" velocity="8" effort="30"/>
  </joint>
  <joint name="r_sole_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
  </joint>
  <joint name="r_toe_tip_fixed" type="fixed">
    <parent link="r_toe_link"/>
    <child link="r_toe_tip"/>
    <origin xyz="0.06 0 -0.015" rpy="0 0 0"/>
  </joint>
  <joint name="pelvis_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="pelvis_yaw_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" velocity="3" effort="100"/>
  </joint>
  <joint name="pelvis_roll" type="revolute">
    <parent link="pelvis_yaw_link"/>
    <child link="torso"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.3" velocity="3" effort="150"/>
  </joint>
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="l_shoulder_link"/>
    <origin xyz="0 0.2 0.36" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="1.5" velocity="5" effort="40"/>
  </joint>
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_link"/>
    <child link="l_upper_arm"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="1.5" velocity="5" effort="40"/>
  </joint>
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm"/>
    <child link="l_forearm"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3" upper="0" velocity="5" effort="30"/>
  </joint>
  <joint name="l_hand_fixed" type="fixed">
    <parent link="l_forearm"/>
    <child link="l_hand"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
  </joint>
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="r_shoulder_link"/>
    <origin xyz="0 -0.2 0.36" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="1.5" velocity="5" effort="40"/>
  </joint>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_link"/>
    <child link="r_upper_arm"/>
    <origin xyz="0 -0.04 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="0.1" velocity="5" effort="40"/>
  </joint>
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm"/>
    <child link="r_forearm"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3" upper="0" velocity="5" effort="30"/>
  </joint>
  <joint name="r_hand_fixed" type="fixed">
    <parent link="r_forearm"/>
    <child link="r_hand"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
  </joint>
  <joint name="head_pan" type="revolute">
    <parent link="torso"/>
    <child link="head_pan_link"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" velocity="4" effort="10"/>
  </joint>
  <joint name="head_tilt" type="revolute">
    <parent link="head_pan_link"/>
    <child link="head"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="1" velocity="4" effort="10"/>
  </joint>
  <joint name="head_camera_fixed" type="fixed">
    <parent link="head"/>
    <child link="head_camera"/>
    <origin xyz="0.09 0 0.05" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
</robot>
