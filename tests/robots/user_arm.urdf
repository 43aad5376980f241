<?xml version="1.0"?>
<!--
  A 4-joint test arm on a 300 kg spacecraft bus, for the HIL harness's
  user-case test (sim/tests/hil_anyarm.rs): a shoulder yaw (z), a shoulder
  pitch, an elbow pitch and a wrist pitch (y), links as uniform rods
  (I = m l^2 / 12 about the transverse axes). With the position task
  [vx vy vz] it is redundant by one joint (S = det D sqrt(det J J^T) >= 0).

  Bus: a uniform 1.0 x 1.0 x 1.0 m box of 300 kg (I = 50 kg m^2 per axis),
  the arm mounted on its top face at x = 0.25 m.
-->
<robot name="user_arm">
  <link name="bus">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="300"/>
      <inertia ixx="50" ixy="0" ixz="0" iyy="50" iyz="0" izz="50"/>
    </inertial>
  </link>

  <joint name="yaw" type="revolute">
    <parent link="bus"/>
    <child link="turret"/>
    <origin xyz="0.25 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="0"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="6"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.012"/>
    </inertial>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.45 0 0" rpy="0 0 0"/>
      <mass value="12"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.81" iyz="0" izz="0.81"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.9 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.3267" iyz="0" izz="0.3267"/>
    </inertial>
  </link>

  <joint name="wrist" type="revolute">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="0"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.0067" iyz="0" izz="0.0067"/>
    </inertial>
  </link>

  <joint name="tool" type="fixed">
    <parent link="hand"/>
    <child link="tool_frame"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool_frame"/>
</robot>
