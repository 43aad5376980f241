<?xml version="1.0"?>
<!--
  spatial6: a 3-joint arm (yaw, pitch, pitch) with a roll-pitch-roll
  spherical wrist on a free-floating spacecraft base.
  Same system as dsguard::robots::spatial6() (src/robots.rs); SI units.
  Arm links are slender rods of radius 0.05 m: transverse inertia
  m (3 r^2 + L^2) / 12, axial m r^2 / 2.
-->
<robot name="spatial6">
  <!-- Base: 500 kg, CM slightly off the base frame origin, small products. -->
  <link name="base">
    <inertial>
      <origin xyz="0.02 -0.01 0" rpy="0 0 0"/>
      <mass value="500"/>
      <inertia ixx="80" ixy="2" ixz="-1.5" iyy="95" iyz="0" izz="70"/>
    </inertial>
  </link>

  <!-- Joint 1, yaw: on the top face of the base. -->
  <joint name="j1_yaw" type="continuous">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0.3 0.2 0.7" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Turret: 0.3 m rod along z, 15 kg. -->
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="15"/>
      <inertia ixx="0.12187500000000001" ixy="0" ixz="0" iyy="0.12187500000000001" iyz="0" izz="0.01875"/>
    </inertial>
  </link>

  <!-- Joint 2, shoulder pitch: 0.3 m above joint 1. -->
  <joint name="j2_pitch" type="continuous">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- Upper arm: 1.4 m rod along x, 30 kg. -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.7 0 0" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="0.0375" ixy="0" ixz="0" iyy="4.918749999999999" iyz="0" izz="4.918749999999999"/>
    </inertial>
  </link>

  <!-- Joint 3, elbow pitch: at the end of the upper arm. -->
  <joint name="j3_pitch" type="continuous">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="1.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- Forearm: 1.2 m rod along x, 22 kg, CM 2 cm off the rod axis. -->
  <link name="forearm">
    <inertial>
      <origin xyz="0.6 0 0.02" rpy="0 0 0"/>
      <mass value="22"/>
      <inertia ixx="0.0275" ixy="0" ixz="0" iyy="2.65375" iyz="0" izz="2.65375"/>
    </inertial>
  </link>

  <!-- Spherical wrist: roll (x), pitch (y), roll (x) axes meet at the
       wrist centre, 1.2 m along the forearm. -->
  <joint name="j4_roll" type="continuous">
    <parent link="forearm"/>
    <child link="wrist_roll"/>
    <origin xyz="1.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>

  <link name="wrist_roll">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>
    </inertial>
  </link>

  <joint name="j5_pitch" type="continuous">
    <parent link="wrist_roll"/>
    <child link="wrist_pitch"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="wrist_pitch">
    <inertial>
      <origin xyz="0.08 0.01 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.018"/>
    </inertial>
  </link>

  <joint name="j6_roll" type="continuous">
    <parent link="wrist_pitch"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>

  <link name="flange">
    <inertial>
      <origin xyz="0.12 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/>
    </inertial>
  </link>

  <!-- End-effector: massless tool point 0.25 m beyond the wrist centre. -->
  <joint name="tool_mount" type="fixed">
    <parent link="flange"/>
    <child link="tool"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
