<?xml version="1.0"?>
<!--
  planar4: the planar3 arm (robots/planar3.urdf) with a fourth rod link,
  0.4 m / 10 kg (radius 0.05 m: transverse inertia 10 (3 0.05^2 + 0.4^2) / 12,
  axial 10 0.05^2 / 2), after the wrist. Redundant for the planar pose task
  [vx vy wz]; a test arm for dsguard plan on 4 planar joints. SI units.
-->
<robot name="planar4">
  <!-- Base: 250 kg, CM at the base frame origin. -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="250"/>
      <inertia ixx="41.7" ixy="0" ixz="0" iyy="50.8" iyz="0" izz="40.0"/>
    </inertial>
  </link>

  <!-- Shoulder: 0.6 m along x and 0.3 m along y from the base CM. -->
  <joint name="shoulder" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.6 0.3 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Link 1: 1.2 m, 40 kg. -->
  <link name="link1">
    <inertial>
      <origin xyz="0.6 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="4.825" iyz="0" izz="4.825"/>
    </inertial>
  </link>

  <joint name="elbow" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Link 2: 1.0 m, 30 kg. -->
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="0.0375" ixy="0" ixz="0" iyy="2.5187500000000003" iyz="0" izz="2.5187500000000003"/>
    </inertial>
  </link>

  <joint name="wrist" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Link 3: 0.5 m, 20 kg. -->
  <link name="link3">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.4291666666666667" iyz="0" izz="0.4291666666666667"/>
    </inertial>
  </link>

  <joint name="hand" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Link 4: 0.4 m, 10 kg. -->
  <link name="link4">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.0125" ixy="0" ixz="0" iyy="0.13958333333333334" iyz="0" izz="0.13958333333333334"/>
    </inertial>
  </link>

  <!-- End-effector: massless tool frame at the tip of link 4. -->
  <joint name="tool_mount" type="fixed">
    <parent link="link4"/>
    <child link="tool"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
