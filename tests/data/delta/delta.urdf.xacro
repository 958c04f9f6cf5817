<?xml version="1.0"?>
<!--
  SPDX-License-Identifier: BSD-3-Clause

  A Delta robot of our own (redres tests and benchmarks; not a real robot), written the way
  its users write it: a URDF tree of revolute joints whose loops are cut at the platform and
  declared with <constraint> elements. Each leg is an R-U-U chain, the kinematic equivalent of
  the Delta's parallelogram (tests/data/delta/README.md): the motor theta_i and the elbow's
  first joint e<i>_u turn about the tangential axis u_i, the elbow's second joint e<i>_w and
  the platform's first joint p<i>_w about an axis w_i normal to u_i and to the rod, the
  platform's second joint about u_i again, so that the platform only translates.

  Geometry [m, rad], world z up, legs at phi_i = 0, 2 pi/3, 4 pi/3 about the world z axis:
    motor axis at R_b u(phi_i), u(phi) = (cos phi, sin phi, 0); arm of length L_a,
    theta_i = 0 horizontal and outward, positive downward; rod of length L_b from the elbow
    E_i to the platform's joint P_i = X + r_p u(phi_i); |P_i - E_i| = L_b.

  Args:
    variant: 3RUU (three motors) | PRUU+2RUU (default: leg 1's motor rides on an actuated
      radial carriage zeta_1, the redundancy, after the 3PRRR's PRRR+2RRR).
    platform: leg (default: revolute joints only; the platform is the end of leg 1's chain and
      legs 2 and 3 are cut at their last joint p<i>_u, revolute cuts about u_i) | floating
      (the platform on a URDF floating joint, every leg cut at its last joint: all legs
      couple through the platform).
-->
<robot name="delta" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="variant" default="PRUU+2RUU"/>
  <xacro:arg name="platform" default="leg"/>
  <xacro:property name="variant" value="$(arg variant)"/>
  <xacro:property name="platform" value="$(arg platform)"/>
  <xacro:if value="${variant not in ['3RUU', 'PRUU+2RUU']}">
    ${xacro.fatal("delta.urdf.xacro: unknown variant '" + str(variant) + "'; use variant:=3RUU | PRUU+2RUU")}
  </xacro:if>
  <xacro:if value="${platform not in ['leg', 'floating']}">
    ${xacro.fatal("delta.urdf.xacro: unknown platform '" + str(platform) + "'; use platform:=leg | floating")}
  </xacro:if>
  <xacro:property name="carriage" value="${variant == 'PRUU+2RUU'}"/>
  <xacro:property name="floating" value="${platform == 'floating'}"/>

  <!-- ================================================== dimensions ===== -->
  <xacro:property name="R_b" value="0.20"/>     <!-- motor axes from the centre [m] -->
  <xacro:property name="r_p" value="0.05"/>     <!-- platform joints from its centre [m] -->
  <xacro:property name="L_a" value="0.20"/>     <!-- arm [m] -->
  <xacro:property name="L_b" value="0.45"/>     <!-- rod [m] -->
  <xacro:property name="z0" value="0.40"/>      <!-- platform centre below the base at home [m] -->
  <xacro:property name="zeta_max" value="0.06"/> <!-- carriage half-stroke [m] -->
  <xacro:property name="phis" value="${[0.0, 2.0*pi/3.0, 4.0*pi/3.0]}"/>

  <!-- ======================================= home (the closed form) ==== -->
  <!-- In a leg's frame (x radial, y = u_i, z up) at home P_i - A_i = (r_p - R_b, 0, -z0):
       theta = -delta - acos(K / rho), K = (|p|^2 + L_a^2 - L_b^2) / (2 L_a), rho = |p|,
       delta = atan2(p_z, p_x): the elbow outside (tests/reference/delta_closed_form.py). The
       rod's direction d = (cos alpha, 0, -sin alpha) gives e_u = alpha - theta, e_w = p_w = 0,
       p_u = -alpha. -->
  <xacro:property name="home_px" value="${r_p - R_b}"/>
  <xacro:property name="home_pz" value="${-z0}"/>
  <xacro:property name="home_rho" value="${sqrt(home_px**2 + home_pz**2)}"/>
  <xacro:property name="home_k" value="${(home_rho**2 + L_a**2 - L_b**2) / (2.0*L_a)}"/>
  <xacro:property name="home_theta" value="${-atan2(home_pz, home_px) - acos(home_k / home_rho)}"/>
  <xacro:property name="home_alpha"
      value="${atan2(-(home_pz + L_a*sin(home_theta)), home_px - L_a*cos(home_theta))}"/>

  <link name="world"/>

  <!-- one leg: [carriage zeta_i] motor theta_i, elbow e<i>_u, e<i>_w, rod, platform joint
       p<i>_w, and, on the leg that carries the platform, p<i>_u and the platform -->
  <xacro:macro name="leg" params="i carriage carries">
    <xacro:property name="phi" value="${phis[i - 1]}"/>
    <link name="leg_${i}"/>
    <joint name="leg_${i}_base" type="fixed">
      <parent link="world"/>
      <child link="leg_${i}"/>
      <origin xyz="${R_b*cos(phi)} ${R_b*sin(phi)} 0" rpy="0 0 ${phi}"/>
    </joint>
    <xacro:property name="motor_parent" value="${'carriage_%d' % i if carriage else 'leg_%d' % i}"/>
    <xacro:if value="${carriage}">
      <link name="carriage_${i}"/>
      <joint name="zeta_${i}" type="prismatic">
        <parent link="leg_${i}"/>
        <child link="carriage_${i}"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <axis xyz="1 0 0"/>
        <limit lower="${-zeta_max}" upper="${zeta_max}" effort="200.0" velocity="0.2"/>
      </joint>
    </xacro:if>
    <link name="arm_${i}"/>
    <joint name="theta_${i}" type="revolute">
      <parent link="${motor_parent}"/>
      <child link="arm_${i}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 1 0"/>
      <limit lower="-0.8" upper="1.6" effort="20.0" velocity="10.0"/>
    </joint>
    <link name="elbow_${i}"/>
    <joint name="e${i}_u" type="revolute">
      <parent link="arm_${i}"/>
      <child link="elbow_${i}"/>
      <origin xyz="${L_a} 0 0" rpy="0 0 0"/>
      <axis xyz="0 1 0"/>
      <limit lower="-3.14" upper="3.14" effort="0" velocity="20.0"/>
    </joint>
    <link name="rod_${i}"/>
    <joint name="e${i}_w" type="revolute">
      <parent link="elbow_${i}"/>
      <child link="rod_${i}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="-1.4" upper="1.4" effort="0" velocity="20.0"/>
    </joint>
    <link name="end_${i}"/>
    <joint name="p${i}_w" type="revolute">
      <parent link="rod_${i}"/>
      <child link="end_${i}"/>
      <origin xyz="${L_b} 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="-1.4" upper="1.4" effort="0" velocity="20.0"/>
    </joint>
    <xacro:if value="${carries}">
      <link name="hand_${i}"/>
      <joint name="p${i}_u" type="revolute">
        <parent link="end_${i}"/>
        <child link="hand_${i}"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <axis xyz="0 1 0"/>
        <limit lower="-3.14" upper="3.14" effort="0" velocity="20.0"/>
      </joint>
      <joint name="platform_joint" type="fixed">
        <parent link="hand_${i}"/>
        <child link="platform"/>
        <origin xyz="${-r_p} 0 0" rpy="0 0 ${-phi}"/>
      </joint>
    </xacro:if>
    <xacro:unless value="${carries}">
      <!-- the cut at p<i>_u: its axis u_i on both sides -->
      <constraint name="cut_${i}" type="revolute">
        <parent link="platform"/>
        <parent_origin xyz="${r_p*cos(phi)} ${r_p*sin(phi)} 0" rpy="0 0 ${phi}"/>
        <parent_axis xyz="0 1 0"/>
        <child link="end_${i}"/>
        <child_origin xyz="0 0 0" rpy="0 0 0"/>
        <child_axis xyz="0 1 0"/>
      </constraint>
    </xacro:unless>
    <transmission name="theta_${i}_transmission">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="theta_${i}"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
      <actuator name="theta_${i}_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
    </transmission>
  </xacro:macro>

  <link name="platform"/>
  <xacro:if value="${floating}">
    <joint name="platform_free" type="floating">
      <parent link="world"/>
      <child link="platform"/>
      <origin xyz="0 0 ${-z0}" rpy="0 0 0"/>
    </joint>
  </xacro:if>
  <xacro:leg i="1" carriage="${carriage}" carries="${not floating}"/>
  <xacro:leg i="2" carriage="False" carries="False"/>
  <xacro:leg i="3" carriage="False" carries="False"/>
  <xacro:if value="${carriage}">
    <transmission name="zeta_1_transmission">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="zeta_1"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
      <actuator name="zeta_1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
    </transmission>
  </xacro:if>

  <!-- =============================================== redres metadata == -->
  <redres>
    <task frame="platform" coordinates="x y z"/>
    <variants names="3RUU PRUU+2RUU"/>
    <xacro:if value="${carriage}">
      <redundant joints="zeta_1"/>
    </xacro:if>
    <home>
      <xacro:macro name="home_leg" params="i">
        <joint name="theta_${i}" value="${home_theta}"/>
        <joint name="e${i}_u" value="${home_alpha - home_theta}"/>
      </xacro:macro>
      <xacro:home_leg i="1"/>
      <xacro:home_leg i="2"/>
      <xacro:home_leg i="3"/>
      <xacro:unless value="${floating}">
        <joint name="p1_u" value="${-home_alpha}"/>
      </xacro:unless>
    </home>
    <default_task file="tasks/pick_and_place.toml"/>
  </redres>
</robot>
