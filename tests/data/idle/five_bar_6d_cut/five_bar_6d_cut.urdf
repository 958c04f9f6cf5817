<?xml version="1.0"?>
<!-- SPDX-License-Identifier: BSD-3-Clause -->
<!-- The five-bar of redres/robots/five_bar as Gepetto writes such loops: a revolute joint at
     the tip of each distal link and a 6D cut between the two tip bodies (one idle freedom:
     the welded tip bodies turn about their common axis). Loops in robot.yaml. -->
<robot name="five_bar_6d_cut">
  <link name="world"/>
  <link name="link1"/>
  <link name="link1b"/>
  <joint name="mot1" type="revolute">
    <parent link="world"/>
    <child link="link1"/>
    <origin xyz="-0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="1.0" velocity="10.0"/>
  </joint>
  <joint name="elbow1" type="revolute">
    <parent link="link1"/>
    <child link="link1b"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="tip1_body"/>
  <joint name="tip1" type="revolute">
    <parent link="link1b"/>
    <child link="tip1_body"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="link2"/>
  <link name="link2b"/>
  <joint name="mot2" type="revolute">
    <parent link="world"/>
    <child link="link2"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="1.0" velocity="10.0"/>
  </joint>
  <joint name="elbow2" type="revolute">
    <parent link="link2"/>
    <child link="link2b"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="tip2_body"/>
  <joint name="tip2" type="revolute">
    <parent link="link2b"/>
    <child link="tip2_body"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="effector"/>
  <joint name="effector_joint" type="fixed">
    <parent link="tip1_body"/>
    <child link="effector"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="closedloop_A"/>
  <joint name="closedloop_A_joint" type="fixed">
    <parent link="tip1_body"/>
    <child link="closedloop_A"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="closedloop_B"/>
  <joint name="closedloop_B_joint" type="fixed">
    <parent link="tip2_body"/>
    <child link="closedloop_B"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
