<?xml version="1.0"?>
<!-- SPDX-License-Identifier: BSD-3-Clause -->
<!-- The same five-bar with its loop cut by a revolute constraint at the effector (no idle
     freedom). -->
<robot name="five_bar_revolute_cut">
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
  <link name="effector"/>
  <joint name="effector_joint" type="fixed">
    <parent link="link1b"/>
    <child link="effector"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <constraint name="effector_cut" type="revolute">
    <parent link="link2b"/>
    <parent_origin xyz="0.2 0 0" rpy="0 0 0"/>
    <parent_axis xyz="0 0 1"/>
    <child link="link1b"/>
    <child_origin xyz="0.2 0 0" rpy="0 0 0"/>
    <child_axis xyz="0 0 1"/>
  </constraint>
  <transmission name="mot1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="mot1"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="mot1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="mot2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="mot2"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="mot2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <redres>
    <task frame="effector" coordinates="x y"/>
    <home>
      <joint name="mot1" value="2.274135"/>
      <joint name="elbow1" value="-1.529118"/>
      <joint name="mot2" value="0.867457"/>
      <joint name="elbow2" value="1.529118"/>
    </home>
  </redres>
</robot>
