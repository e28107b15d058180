<?xml version="1.0"?>
<!-- LittleDog rigid-body description: the one description both the controller (Pinocchio)
     and the simulator (MuJoCo) load. Masses, centres of mass, inertias, joint offsets, axes
     and limits are the public facts of ../shared/reference/littledog.md (MIT Robot Locomotion
     Group description; the hind-right hip_ry offset is taken left/right symmetric, 0.0236 m).
     Frames: x forward, y left, z up; zero configuration = legs straight down.
     Joint effort/velocity are 0 here on purpose: torque limits are estimates and live in
     config/robot.yaml. Collision geometry, sensors and actuators are added by sim_robot. -->
<robot name="littledog">
  <!-- MuJoCo: keep the massless foot links as bodies (they carry the foot sites). -->
  <mujoco>
    <compiler fusestatic="false" discardvisual="false" balanceinertia="false"/>
  </mujoco>
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.001625" ixy="0" ixz="0" iyy="0.009178" iyz="0" izz="0.008794"/>
    </inertial>
  </link>
  <joint name="fl_hip_rx" type="revolute">
    <parent link="trunk"/>
    <child link="fl_hip"/>
    <origin xyz="0.101 0.03625 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="0" velocity="0"/>
  </joint>
  <link name="fl_hip">
    <inertial>
      <origin xyz="0 0.0029 0" rpy="0 0 0"/>
      <mass value="0.0623"/>
      <inertia ixx="4e-06" ixy="0" ixz="0" iyy="1.5e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="fl_hip_ry" type="revolute">
    <parent link="fl_hip"/>
    <child link="fl_upper_leg"/>
    <origin xyz="0 0.0236 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.5" upper="2.4" effort="0" velocity="0"/>
  </joint>
  <link name="fl_upper_leg">
    <inertial>
      <origin xyz="0 0 -0.0166" rpy="0 0 0"/>
      <mass value="0.1279"/>
      <inertia ixx="8.2e-05" ixy="0" ixz="0" iyy="8.9e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="fl_knee_ry" type="revolute">
    <parent link="fl_upper_leg"/>
    <child link="fl_lower_leg"/>
    <origin xyz="0 0 -0.0751" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="1.0" effort="0" velocity="0"/>
  </joint>
  <link name="fl_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.0202" rpy="0 0 0"/>
      <mass value="0.0464"/>
      <inertia ixx="3.8e-05" ixy="0" ixz="0" iyy="3.5e-05" iyz="0" izz="4e-06"/>
    </inertial>
  </link>
  <joint name="fl_foot_fixed" type="fixed">
    <parent link="fl_lower_leg"/>
    <child link="fl_foot"/>
    <origin xyz="-0.0265 0 -0.0985" rpy="0 0 0"/>
  </joint>
  <!-- foot centre: the sphere of radius 0.0103 m is centred here -->
  <link name="fl_foot"/>
  <joint name="fr_hip_rx" type="revolute">
    <parent link="trunk"/>
    <child link="fr_hip"/>
    <origin xyz="0.101 -0.03625 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="0" velocity="0"/>
  </joint>
  <link name="fr_hip">
    <inertial>
      <origin xyz="0 -0.0029 0" rpy="0 0 0"/>
      <mass value="0.0623"/>
      <inertia ixx="4e-06" ixy="0" ixz="0" iyy="1.5e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="fr_hip_ry" type="revolute">
    <parent link="fr_hip"/>
    <child link="fr_upper_leg"/>
    <origin xyz="0 -0.0236 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.5" upper="2.4" effort="0" velocity="0"/>
  </joint>
  <link name="fr_upper_leg">
    <inertial>
      <origin xyz="0 0 -0.0166" rpy="0 0 0"/>
      <mass value="0.1279"/>
      <inertia ixx="8.2e-05" ixy="0" ixz="0" iyy="8.9e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="fr_knee_ry" type="revolute">
    <parent link="fr_upper_leg"/>
    <child link="fr_lower_leg"/>
    <origin xyz="0 0 -0.0751" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="1.0" effort="0" velocity="0"/>
  </joint>
  <link name="fr_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.0202" rpy="0 0 0"/>
      <mass value="0.0464"/>
      <inertia ixx="3.8e-05" ixy="0" ixz="0" iyy="3.5e-05" iyz="0" izz="4e-06"/>
    </inertial>
  </link>
  <joint name="fr_foot_fixed" type="fixed">
    <parent link="fr_lower_leg"/>
    <child link="fr_foot"/>
    <origin xyz="-0.0265 0 -0.0985" rpy="0 0 0"/>
  </joint>
  <!-- foot centre: the sphere of radius 0.0103 m is centred here -->
  <link name="fr_foot"/>
  <joint name="hl_hip_rx" type="revolute">
    <parent link="trunk"/>
    <child link="hl_hip"/>
    <origin xyz="-0.101 0.03625 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="0" velocity="0"/>
  </joint>
  <link name="hl_hip">
    <inertial>
      <origin xyz="0 0.0029 0" rpy="0 0 0"/>
      <mass value="0.0623"/>
      <inertia ixx="4e-06" ixy="0" ixz="0" iyy="1.5e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="hl_hip_ry" type="revolute">
    <parent link="hl_hip"/>
    <child link="hl_upper_leg"/>
    <origin xyz="0 0.0236 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="3.5" effort="0" velocity="0"/>
  </joint>
  <link name="hl_upper_leg">
    <inertial>
      <origin xyz="0 0 -0.0166" rpy="0 0 0"/>
      <mass value="0.1279"/>
      <inertia ixx="8.2e-05" ixy="0" ixz="0" iyy="8.9e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="hl_knee_ry" type="revolute">
    <parent link="hl_upper_leg"/>
    <child link="hl_lower_leg"/>
    <origin xyz="0 0 -0.0751" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="3.1" effort="0" velocity="0"/>
  </joint>
  <link name="hl_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.0202" rpy="0 0 0"/>
      <mass value="0.0464"/>
      <inertia ixx="3.8e-05" ixy="0" ixz="0" iyy="3.5e-05" iyz="0" izz="4e-06"/>
    </inertial>
  </link>
  <joint name="hl_foot_fixed" type="fixed">
    <parent link="hl_lower_leg"/>
    <child link="hl_foot"/>
    <origin xyz="0.0265 0 -0.0985" rpy="0 0 0"/>
  </joint>
  <!-- foot centre: the sphere of radius 0.0103 m is centred here -->
  <link name="hl_foot"/>
  <joint name="hr_hip_rx" type="revolute">
    <parent link="trunk"/>
    <child link="hr_hip"/>
    <origin xyz="-0.101 -0.03625 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="0" velocity="0"/>
  </joint>
  <link name="hr_hip">
    <inertial>
      <origin xyz="0 -0.0029 0" rpy="0 0 0"/>
      <mass value="0.0623"/>
      <inertia ixx="4e-06" ixy="0" ixz="0" iyy="1.5e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="hr_hip_ry" type="revolute">
    <parent link="hr_hip"/>
    <child link="hr_upper_leg"/>
    <origin xyz="0 -0.0236 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="3.5" effort="0" velocity="0"/>
  </joint>
  <link name="hr_upper_leg">
    <inertial>
      <origin xyz="0 0 -0.0166" rpy="0 0 0"/>
      <mass value="0.1279"/>
      <inertia ixx="8.2e-05" ixy="0" ixz="0" iyy="8.9e-05" iyz="0" izz="1.5e-05"/>
    </inertial>
  </link>
  <joint name="hr_knee_ry" type="revolute">
    <parent link="hr_upper_leg"/>
    <child link="hr_lower_leg"/>
    <origin xyz="0 0 -0.0751" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="3.1" effort="0" velocity="0"/>
  </joint>
  <link name="hr_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.0202" rpy="0 0 0"/>
      <mass value="0.0464"/>
      <inertia ixx="3.8e-05" ixy="0" ixz="0" iyy="3.5e-05" iyz="0" izz="4e-06"/>
    </inertial>
  </link>
  <joint name="hr_foot_fixed" type="fixed">
    <parent link="hr_lower_leg"/>
    <child link="hr_foot"/>
    <origin xyz="0.0265 0 -0.0985" rpy="0 0 0"/>
  </joint>
  <!-- foot centre: the sphere of radius 0.0103 m is centred here -->
  <link name="hr_foot"/>
</robot>
