<?xml version="1.0"?>
<!--
  SPDX-License-Identifier: BSD-3-Clause

  A small planar five-bar linkage of our own (redres), in the format of
  Gepetto's example-parallel-robots: a plain URDF *tree* (the loop is cut at
  the end-effector) plus robot.yaml naming the frame pair that closes it.

  Base motors mot1 at (-0.05, 0, 0), mot2 at (+0.05, 0, 0) (base distance
  0.1 m); proximal links 0.15 m, distal links 0.20 m; all axes world z; the
  mechanism lies in the world x-y plane (all frames at z = 0, visuals stacked
  in z for display).

    world -mot1-> link1 -elbow1-> link1b  =>  effector, closedloop_A  (at 0.2 0 0)
    world -mot2-> link2 -elbow2-> link2b  =>  closedloop_B           (at 0.2 0 0)

  Joint values are relative: mot_i from world x, elbow_i from link_i's x.
  Masses: aluminium bars 20 x 10 mm (2700 kg/m^3), 10 mm overhang past each
  axis; illustrative actuator limits (1 N m, 10 rad/s). Invented for tests and
  tutorials: not a real robot.
-->
<robot name="five_bar">
  <material name="aluminium"><color rgba="0.75 0.76 0.78 1"/></material>
  <material name="distal_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="base_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="marker_red"><color rgba="0.85 0.10 0.10 1"/></material>

  <link name="world">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.16 0.04 0.02"/></geometry>
      <material name="base_black"/>
    </visual>
  </link>

  <!-- ============================================================ leg 1 -->
  <joint name="mot1" type="revolute">
    <parent link="world"/>
    <child link="link1"/>
    <origin xyz="-0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1.0" velocity="10.0"/>
  </joint>
  <!-- bar 0.17 x 0.02 x 0.01 m, 0.0918 kg, centred at 0.075 m -->
  <link name="link1">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.0918"/>
      <inertia ixx="3.825e-06" ixy="0" ixz="0" iyy="0.00022185" iyz="0" izz="0.00022415"/>
    </inertial>
    <visual>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <geometry><box size="0.17 0.02 0.01"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <joint name="elbow1" type="revolute">
    <parent link="link1"/>
    <child link="link1b"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0" velocity="10.0"/>
  </joint>
  <!-- bar 0.22 x 0.02 x 0.01 m, 0.1188 kg, centred at 0.1 m -->
  <link name="link1b">
    <inertial>
      <origin xyz="0.1 0 0.012" rpy="0 0 0"/>
      <mass value="0.1188"/>
      <inertia ixx="4.95e-06" ixy="0" ixz="0" iyy="0.000480150" iyz="0" izz="0.000483120"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0.012" rpy="0 0 0"/>
      <geometry><box size="0.22 0.02 0.01"/></geometry>
      <material name="distal_grey"/>
    </visual>
  </link>
  <joint name="effector_joint" type="fixed">
    <parent link="link1b"/>
    <child link="effector"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="effector">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.02"/></geometry>
      <material name="marker_red"/>
    </visual>
  </link>
  <joint name="closedloop_A_joint" type="fixed">
    <parent link="link1b"/>
    <child link="closedloop_A"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="closedloop_A"/>

  <!-- ============================================================ leg 2 -->
  <joint name="mot2" type="revolute">
    <parent link="world"/>
    <child link="link2"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.0918"/>
      <inertia ixx="3.825e-06" ixy="0" ixz="0" iyy="0.00022185" iyz="0" izz="0.00022415"/>
    </inertial>
    <visual>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <geometry><box size="0.17 0.02 0.01"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <joint name="elbow2" type="revolute">
    <parent link="link2"/>
    <child link="link2b"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0" velocity="10.0"/>
  </joint>
  <link name="link2b">
    <inertial>
      <origin xyz="0.1 0 -0.012" rpy="0 0 0"/>
      <mass value="0.1188"/>
      <inertia ixx="4.95e-06" ixy="0" ixz="0" iyy="0.000480150" iyz="0" izz="0.000483120"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 -0.012" rpy="0 0 0"/>
      <geometry><box size="0.22 0.02 0.01"/></geometry>
      <material name="distal_grey"/>
    </visual>
  </link>
  <joint name="closedloop_B_joint" type="fixed">
    <parent link="link2b"/>
    <child link="closedloop_B"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="closedloop_B"/>
</robot>
