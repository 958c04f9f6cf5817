<?xml version="1.0"?>
<!-- SPDX-License-Identifier: BSD-3-Clause -->
<!-- A 3-leg spatial mechanism of our own: three base motors theta_i (axes tangential) swing
     arms of 0.2 m; rods of 0.45 m from the elbows meet at one point, carried by rod 1 (the task
     point) and closed there by spherical cuts to rods 2 and 3. U-S rods (each elbow a universal joint z, y: no spin). -->
<robot name="three_leg_us">
  <link name="world"/>
  <link name="leg1"/>
  <joint name="leg1_base" type="fixed">
    <parent link="world"/>
    <child link="leg1"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="arm1"/>
  <joint name="theta_1" type="revolute">
    <parent link="leg1"/>
    <child link="arm1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="elbow1_z"/>
  <joint name="e1_z" type="revolute">
    <parent link="arm1"/>
    <child link="elbow1_z"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="rod1"/>
  <joint name="e1_y" type="revolute">
    <parent link="elbow1_z"/>
    <child link="rod1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="leg2"/>
  <joint name="leg2_base" type="fixed">
    <parent link="world"/>
    <child link="leg2"/>
    <origin xyz="-0.1 0.173205080757 0" rpy="0 0 2.09439510239"/>
  </joint>
  <link name="arm2"/>
  <joint name="theta_2" type="revolute">
    <parent link="leg2"/>
    <child link="arm2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="elbow2_z"/>
  <joint name="e2_z" type="revolute">
    <parent link="arm2"/>
    <child link="elbow2_z"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="rod2"/>
  <joint name="e2_y" type="revolute">
    <parent link="elbow2_z"/>
    <child link="rod2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="leg3"/>
  <joint name="leg3_base" type="fixed">
    <parent link="world"/>
    <child link="leg3"/>
    <origin xyz="-0.1 -0.173205080757 0" rpy="0 0 4.18879020479"/>
  </joint>
  <link name="arm3"/>
  <joint name="theta_3" type="revolute">
    <parent link="leg3"/>
    <child link="arm3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="elbow3_z"/>
  <joint name="e3_z" type="revolute">
    <parent link="arm3"/>
    <child link="elbow3_z"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="rod3"/>
  <joint name="e3_y" type="revolute">
    <parent link="elbow3_z"/>
    <child link="rod3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="rod1"/>
    <child link="tip"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/>
  </joint>
  <constraint name="point_2" type="spherical">
    <parent link="rod1"/>
    <parent_origin xyz="0.45 0 0" rpy="0 0 0"/>
    <parent_axis xyz="0 0 1"/>
    <child link="rod2"/>
    <child_origin xyz="0.45 0 0" rpy="0 0 0"/>
    <child_axis xyz="0 0 1"/>
  </constraint>
  <constraint name="point_3" type="spherical">
    <parent link="rod1"/>
    <parent_origin xyz="0.45 0 0" rpy="0 0 0"/>
    <parent_axis xyz="0 0 1"/>
    <child link="rod3"/>
    <child_origin xyz="0.45 0 0" rpy="0 0 0"/>
    <child_axis xyz="0 0 1"/>
  </constraint>
  <transmission name="theta_1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="theta_1"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="theta_1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="theta_2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="theta_2"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="theta_2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="theta_3_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="theta_3"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="theta_3_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <redres>
    <task frame="tip" coordinates="x y z"/>
    <home>
      <joint name="theta_1" value="0.5"/>
      <joint name="e1_y" value="2.05798682979"/>
      <joint name="theta_2" value="0.5"/>
      <joint name="e2_y" value="2.05798682979"/>
      <joint name="theta_3" value="0.5"/>
      <joint name="e3_y" value="2.05798682979"/>
    </home>
  </redres>
</robot>
