<?xml version="1.0"?>
<!--
  SPDX-License-Identifier: BSD-3-Clause

  The Delta of ../delta.urdf.xacro (variant PRUU+2RUU, same dimensions) written as Gepetto's
  example-parallel-robots write theirs: a plain URDF tree plus robot.yaml. Each leg's
  parallelogram is two rods 2 d = 0.06 m apart, each with a ball joint at both ends: the elbow
  joints s<i>a, s<i>b are revolute joints here that robot.yaml substitutes SPHERICAL, and the
  platform ends are 3D (point) cuts. Each rod spins freely about its own axis: 6 idle
  freedoms, mechanism 10 DOF for 4 actuators (leg 1's motor rides on the
  radial carriage zeta_1, the redundancy). The platform is on a floating joint placed at its
  home (0, 0, -0.40) m; each ball joint's origin turns its rod to its home direction, so the
  neutral (identity) quaternions are the home rods. Ours, for tests (tests/data/delta/README.md).
-->
<robot name="delta_spherical_carriage">
  <link name="world"/>
  <link name="platform"/>
  <joint name="platform_free" type="floating">
    <parent link="world"/>
    <child link="platform"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <!-- leg 1 at phi = 0 rad -->
  <link name="leg_1"/>
  <joint name="leg_1_base" type="fixed">
    <parent link="world"/>
    <child link="leg_1"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="carriage_1"/>
  <joint name="zeta_1" type="prismatic">
    <parent link="leg_1"/>
    <child link="carriage_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.06" upper="0.06" effort="200.0" velocity="0.2"/>
  </joint>
  <link name="arm_1"/>
  <joint name="theta_1" type="revolute">
    <parent link="carriage_1"/>
    <child link="arm_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="1.6" effort="20.0" velocity="10.0"/>
  </joint>
  <link name="rod_1a"/>
  <joint name="s1a" type="revolute">
    <parent link="arm_1"/>
    <child link="rod_1a"/>
    <origin xyz="0.2 0.03 0" rpy="0 1.91063323625 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20.0"/>
  </joint>
  <link name="rod_1a_tip"/>
  <joint name="rod_1a_tip_joint" type="fixed">
    <parent link="rod_1a"/>
    <child link="rod_1a_tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="platform_1a"/>
  <joint name="platform_1a_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_1a"/>
    <origin xyz="0.05 0.03 0" rpy="0 0 0"/>
  </joint>
  <link name="rod_1b"/>
  <joint name="s1b" type="revolute">
    <parent link="arm_1"/>
    <child link="rod_1b"/>
    <origin xyz="0.2 -0.03 0" rpy="0 1.91063323625 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20.0"/>
  </joint>
  <link name="rod_1b_tip"/>
  <joint name="rod_1b_tip_joint" type="fixed">
    <parent link="rod_1b"/>
    <child link="rod_1b_tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="platform_1b"/>
  <joint name="platform_1b_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_1b"/>
    <origin xyz="0.05 -0.03 0" rpy="0 0 0"/>
  </joint>
  <!-- leg 2 at phi = 2.09439510239 rad -->
  <link name="leg_2"/>
  <joint name="leg_2_base" type="fixed">
    <parent link="world"/>
    <child link="leg_2"/>
    <origin xyz="-0.1 0.173205080757 0" rpy="0 0 2.09439510239"/>
  </joint>
  <link name="arm_2"/>
  <joint name="theta_2" type="revolute">
    <parent link="leg_2"/>
    <child link="arm_2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="1.6" effort="20.0" velocity="10.0"/>
  </joint>
  <link name="rod_2a"/>
  <joint name="s2a" type="revolute">
    <parent link="arm_2"/>
    <child link="rod_2a"/>
    <origin xyz="0.2 0.03 0" rpy="0 1.91063323625 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20.0"/>
  </joint>
  <link name="rod_2a_tip"/>
  <joint name="rod_2a_tip_joint" type="fixed">
    <parent link="rod_2a"/>
    <child link="rod_2a_tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="platform_2a"/>
  <joint name="platform_2a_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_2a"/>
    <origin xyz="-0.0509807621135 0.0283012701892 0" rpy="0 0 0"/>
  </joint>
  <link name="rod_2b"/>
  <joint name="s2b" type="revolute">
    <parent link="arm_2"/>
    <child link="rod_2b"/>
    <origin xyz="0.2 -0.03 0" rpy="0 1.91063323625 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20.0"/>
  </joint>
  <link name="rod_2b_tip"/>
  <joint name="rod_2b_tip_joint" type="fixed">
    <parent link="rod_2b"/>
    <child link="rod_2b_tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="platform_2b"/>
  <joint name="platform_2b_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_2b"/>
    <origin xyz="0.000980762113533 0.0583012701892 0" rpy="0 0 0"/>
  </joint>
  <!-- leg 3 at phi = 4.18879020479 rad -->
  <link name="leg_3"/>
  <joint name="leg_3_base" type="fixed">
    <parent link="world"/>
    <child link="leg_3"/>
    <origin xyz="-0.1 -0.173205080757 0" rpy="0 0 4.18879020479"/>
  </joint>
  <link name="arm_3"/>
  <joint name="theta_3" type="revolute">
    <parent link="leg_3"/>
    <child link="arm_3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="1.6" effort="20.0" velocity="10.0"/>
  </joint>
  <link name="rod_3a"/>
  <joint name="s3a" type="revolute">
    <parent link="arm_3"/>
    <child link="rod_3a"/>
    <origin xyz="0.2 0.03 0" rpy="0 1.91063323625 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20.0"/>
  </joint>
  <link name="rod_3a_tip"/>
  <joint name="rod_3a_tip_joint" type="fixed">
    <parent link="rod_3a"/>
    <child link="rod_3a_tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="platform_3a"/>
  <joint name="platform_3a_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_3a"/>
    <origin xyz="0.000980762113533 -0.0583012701892 0" rpy="0 0 0"/>
  </joint>
  <link name="rod_3b"/>
  <joint name="s3b" type="revolute">
    <parent link="arm_3"/>
    <child link="rod_3b"/>
    <origin xyz="0.2 -0.03 0" rpy="0 1.91063323625 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20.0"/>
  </joint>
  <link name="rod_3b_tip"/>
  <joint name="rod_3b_tip_joint" type="fixed">
    <parent link="rod_3b"/>
    <child link="rod_3b_tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="platform_3b"/>
  <joint name="platform_3b_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_3b"/>
    <origin xyz="-0.0509807621135 -0.0283012701892 0" rpy="0 0 0"/>
  </joint>
</robot>
