<?xml version="1.0"?>
<!--
  SPDX-License-Identifier: BSD-3-Clause

  Gough-Stewart hexapod 6-UPS and its kinematically redundant variant 6-PUPS
  (the base U joints ride on actuated carriages), as a URDF tree with its six
  loops cut at the platform's spherical joints and declared with <constraint>
  elements (the shape proposed in ros/urdfdom PR #264). SI units throughout.

  Geometry (README.md beside this file; the figures are ours):
    u(phi) = (cos phi, sin phi, 0), legs i = 1..6, pair k = (i - 1) // 2,
    s = -1 for odd i, +1 for even i;
    base angle  b_i = 2 pi k / 3 + s beta,   platform angle p_i = 2 pi k / 3 + s (pi/3 - alpha)
    B_i = r_b u(b_i) + zeta_i t_i,  t_i = u(b_i + pi/2)   U joint centre on carriage i
    P_i = X + R p_i,  p_i = r_p u(p_i)                    S joint centre on the platform
    leg length l_i = |P_i - B_i| (the actuated prismatic joint l_i)
  Home: X = (0, 0, h0), R = I, zeta = 0; the U joints' zero is the home leg
  direction.

  Tree (the redres loader relies on it):
    world -x-> x_link -y-> y_link -z-> z_link -yaw-> yaw_link -pitch-> pitch_link
          -roll-> platform                 virtual joints: R = Rz(yaw) Ry(pitch) Rx(roll)
    world =rail_i_joint=> rail_i -zeta_i-> carriage_i -u1_i-> cross_i -u2_i-> cylinder_i
          -l_i-> rod_i                     (zeta_i fixed at 0 in the 6-UPS)
    marker links (fixed joints): U_i on carriage_i, S_i on platform.
    loop cuts: spherical between rod_i (its origin) and platform (at p_i).

  Args:
    variant: 6-UPS | 6-PUPS (default). In the 6-UPS the carriages are
      fixed joints named zeta_i at zeta_i = 0.

  Sources and estimates of every figure: README.md beside this file.
-->
<robot name="hexapod" xmlns:xacro="http://www.ros.org/wiki/xacro">

  <!-- ===================================================== variant ===== -->
  <xacro:arg name="variant" default="6-PUPS"/>
  <xacro:property name="variant" value="$(arg variant)"/>
  <xacro:property name="variant_names" value="${['6-UPS', '6-PUPS']}"/>
  <xacro:if value="${variant not in variant_names}">
    ${xacro.fatal("hexapod.urdf.xacro: unknown variant '" + str(variant)
                  + "'; use variant:=" + ' | '.join(variant_names))}
  </xacro:if>
  <xacro:property name="redundant" value="${variant == '6-PUPS'}"/>

  <!-- ================================================== dimensions ===== -->
  <xacro:property name="r_b" value="0.25"/>              <!-- base joint circle radius [m] -->
  <xacro:property name="r_p" value="0.15"/>              <!-- platform joint circle radius [m] -->
  <xacro:property name="beta" value="${radians(10.0)}"/>  <!-- base pair half-angle [rad] -->
  <xacro:property name="alpha" value="${radians(10.0)}"/> <!-- platform pair half-angle [rad] -->
  <xacro:property name="h0" value="0.40"/>               <!-- home height of the platform [m] -->
  <xacro:property name="l_min" value="0.38"/>            <!-- leg length limits [m] -->
  <xacro:property name="l_max" value="0.62"/>
  <xacro:property name="u_max" value="${radians(50.0)}"/> <!-- U joint angle limit [rad] -->
  <xacro:property name="zeta_max" value="0.10"/>         <!-- carriage half-stroke [m] -->
  <xacro:property name="l_mid" value="${0.5*(l_min + l_max)}"/>  <!-- H2 reference [m] -->

  <!-- ================================================== actuators ====== -->
  <!-- legs: electric cylinders, ball-screw lead 5 mm, 3000 rpm at the screw
       (0.25 m/s), 2000 N; carriages: linear axes, lead 10 mm, 1200 rpm
       (0.2 m/s), 500 N. Orders of magnitude of catalogue parts (estimates). -->
  <xacro:property name="leg_lead" value="0.005"/>
  <xacro:property name="leg_velocity" value="0.25"/>
  <xacro:property name="leg_effort" value="2000.0"/>
  <xacro:property name="carriage_lead" value="0.010"/>
  <xacro:property name="carriage_velocity" value="0.20"/>
  <xacro:property name="carriage_effort" value="500.0"/>

  <!-- ============================================ masses (estimates) === -->
  <xacro:property name="platform_radius" value="0.18"/>
  <xacro:property name="platform_t" value="0.015"/>
  <xacro:property name="platform_mass" value="${2700.0*pi*platform_radius**2*platform_t}"/>
  <xacro:property name="carriage_mass" value="1.5"/>
  <xacro:property name="cylinder_mass" value="1.5"/>
  <xacro:property name="rod_mass" value="0.4"/>

  <!-- ================================================== materials ====== -->
  <material name="base_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="carriage_blue"><color rgba="0.20 0.35 0.70 1"/></material>
  <material name="aluminium"><color rgba="0.75 0.76 0.78 1"/></material>
  <material name="rod_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="platform_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="marker_red"><color rgba="0.85 0.10 0.10 1"/></material>

  <!-- ==================================================== macros ======= -->
  <!-- a virtual link: tiny inertia, no geometry -->
  <xacro:macro name="virtual_link" params="name">
    <link name="${name}">
      <inertial>
        <mass value="1e-9"/>
        <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
      </inertial>
    </link>
  </xacro:macro>

  <!-- a massless marker frame fixed on a parent link -->
  <xacro:macro name="marker" params="name parent x y z">
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${x} ${y} ${z}" rpy="0 0 0"/>
    </joint>
    <link name="${name}"/>
  </xacro:macro>

  <!-- solid cylinder of mass m, radius r, length L along z, centred at z = oz -->
  <xacro:macro name="cylinder_inertial" params="m r L oz">
    <inertial>
      <origin xyz="0 0 ${oz}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${m*(3.0*r**2 + L**2)/12.0}" ixy="0" ixz="0"
               iyy="${m*(3.0*r**2 + L**2)/12.0}" iyz="0" izz="${m*r**2/2.0}"/>
    </inertial>
  </xacro:macro>

  <!-- one leg i (1-based) -->
  <xacro:macro name="leg" params="i">
    <xacro:property name="k" value="${(i - 1)//2}"/>
    <xacro:property name="s" value="${-1.0 if i % 2 == 1 else 1.0}"/>
    <xacro:property name="b" value="${2.0*pi*k/3.0 + s*beta}"/>
    <xacro:property name="p" value="${2.0*pi*k/3.0 + s*(pi/3.0 - alpha)}"/>
    <!-- home leg direction u0 = (P_i - B_i) / |P_i - B_i| at the home pose -->
    <xacro:property name="dx" value="${r_p*cos(p) - r_b*cos(b)}"/>
    <xacro:property name="dy" value="${r_p*sin(p) - r_b*sin(b)}"/>
    <xacro:property name="l0" value="${sqrt(dx**2 + dy**2 + h0**2)}"/>
    <!-- U frame: Rz(psi) Rx(tilt) e_z = u0 -->
    <xacro:property name="tilt" value="${acos(h0/l0)}"/>
    <xacro:property name="psi" value="${atan2(dx, -dy)}"/>

    <joint name="rail_${i}_joint" type="fixed">
      <parent link="world"/>
      <child link="rail_${i}"/>
      <origin xyz="${r_b*cos(b)} ${r_b*sin(b)} 0" rpy="0 0 ${b + pi/2.0}"/>
    </joint>
    <!-- the rail of carriage i (along its local x, tangent to the base circle) -->
    <link name="rail_${i}">
      <visual>
        <origin xyz="0 0 -0.03" rpy="0 0 0"/>
        <geometry><box size="${2.0*zeta_max + 0.08} 0.05 0.03"/></geometry>
        <material name="base_black"/>
      </visual>
    </link>

    <xacro:if value="${redundant}">
      <joint name="zeta_${i}" type="prismatic">
        <parent link="rail_${i}"/>
        <child link="carriage_${i}"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <axis xyz="1 0 0"/>
        <limit lower="${-zeta_max}" upper="${zeta_max}"
               effort="${carriage_effort}" velocity="${carriage_velocity}"/>
      </joint>
    </xacro:if>
    <xacro:unless value="${redundant}">
      <!-- 6-UPS: the carriage is clamped at the rail centre -->
      <joint name="zeta_${i}" type="fixed">
        <parent link="rail_${i}"/>
        <child link="carriage_${i}"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
      </joint>
    </xacro:unless>
    <link name="carriage_${i}">
      <inertial>
        <origin xyz="0 0 -0.01" rpy="0 0 0"/>
        <mass value="${carriage_mass}"/>
        <inertia ixx="${carriage_mass*(0.06**2 + 0.04**2)/12.0}" ixy="0" ixz="0"
                 iyy="${carriage_mass*(0.08**2 + 0.04**2)/12.0}" iyz="0"
                 izz="${carriage_mass*(0.08**2 + 0.06**2)/12.0}"/>
      </inertial>
      <visual>
        <origin xyz="0 0 -0.01" rpy="0 0 0"/>
        <geometry><box size="0.08 0.06 0.02"/></geometry>
        <material name="carriage_blue"/>
      </visual>
    </link>
    <xacro:marker name="U_${i}" parent="carriage_${i}" x="0" y="0" z="0"/>

    <!-- universal joint: u1_i about a horizontal axis fixed on the carriage, u2_i about
         the cross's y axis; both zero along the home leg direction -->
    <joint name="u1_${i}" type="revolute">
      <parent link="carriage_${i}"/>
      <child link="cross_${i}"/>
      <origin xyz="0 0 0" rpy="${tilt} 0 ${psi - b - pi/2.0}"/>
      <axis xyz="1 0 0"/>
      <limit lower="${-u_max}" upper="${u_max}" effort="0" velocity="10"/>
    </joint>
    <xacro:virtual_link name="cross_${i}"/>
    <joint name="u2_${i}" type="revolute">
      <parent link="cross_${i}"/>
      <child link="cylinder_${i}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 1 0"/>
      <limit lower="${-u_max}" upper="${u_max}" effort="0" velocity="10"/>
    </joint>
    <link name="cylinder_${i}">
      <xacro:cylinder_inertial m="${cylinder_mass}" r="0.025" L="0.30" oz="0.15"/>
      <visual>
        <origin xyz="0 0 0.15" rpy="0 0 0"/>
        <geometry><cylinder radius="0.025" length="0.30"/></geometry>
        <material name="aluminium"/>
      </visual>
    </link>
    <!-- the actuated leg: its value is the length |P_i - B_i| from the U to the S centre -->
    <joint name="l_${i}" type="prismatic">
      <parent link="cylinder_${i}"/>
      <child link="rod_${i}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${l_min}" upper="${l_max}" effort="${leg_effort}" velocity="${leg_velocity}"/>
    </joint>
    <link name="rod_${i}">
      <xacro:cylinder_inertial m="${rod_mass}" r="0.012" L="0.30" oz="-0.15"/>
      <visual>
        <origin xyz="0 0 -0.15" rpy="0 0 0"/>
        <geometry><cylinder radius="0.012" length="0.30"/></geometry>
        <material name="rod_grey"/>
      </visual>
    </link>

    <!-- platform joint S_i, in the platform frame -->
    <xacro:marker name="S_${i}" parent="platform" x="${r_p*cos(p)}" y="${r_p*sin(p)}" z="0"/>

    <!-- loop cut at S_i (spherical: the two points coincide); ros/urdfdom PR #264 shape -->
    <constraint name="loop_${i}" type="spherical">
      <parent link="rod_${i}"/>
      <parent_origin xyz="0 0 0" rpy="0 0 0"/>
      <child link="platform"/>
      <child_origin xyz="${r_p*cos(p)} ${r_p*sin(p)} 0" rpy="0 0 0"/>
    </constraint>

    <transmission name="l_${i}_transmission">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="l_${i}">
        <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
      </joint>
      <actuator name="l_${i}_motor">
        <!-- ball screw, lead 5 mm, direct drive: 2 pi / 0.005 [rad/m] -->
        <mechanicalReduction>${2.0*pi/leg_lead}</mechanicalReduction>
      </actuator>
    </transmission>
  </xacro:macro>

  <xacro:macro name="zeta_transmission" params="i">
    <transmission name="zeta_${i}_transmission">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="zeta_${i}">
        <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
      </joint>
      <actuator name="zeta_${i}_motor">
        <!-- ball screw, lead 10 mm, direct drive: 2 pi / 0.010 [rad/m] -->
        <mechanicalReduction>${2.0*pi/carriage_lead}</mechanicalReduction>
      </actuator>
    </transmission>
  </xacro:macro>

  <!-- ====================================================== tree ======= -->
  <link name="world"/>
  <!-- the task's reference frame: the platform's home placement -->
  <joint name="home_frame_joint" type="fixed">
    <parent link="world"/>
    <child link="platform_home"/>
    <origin xyz="0 0 ${h0}" rpy="0 0 0"/>
  </joint>
  <link name="platform_home"/>

  <!-- virtual joints of the platform's pose (not actuated, generous limits) -->
  <joint name="x" type="prismatic">
    <parent link="world"/>
    <child link="x_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.3" effort="0" velocity="10"/>
  </joint>
  <xacro:virtual_link name="x_link"/>
  <joint name="y" type="prismatic">
    <parent link="x_link"/>
    <child link="y_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.3" effort="0" velocity="10"/>
  </joint>
  <xacro:virtual_link name="y_link"/>
  <joint name="z" type="prismatic">
    <parent link="y_link"/>
    <child link="z_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.1" upper="0.8" effort="0" velocity="10"/>
  </joint>
  <xacro:virtual_link name="z_link"/>
  <joint name="yaw" type="revolute">
    <parent link="z_link"/>
    <child link="yaw_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="${-2.0*pi}" upper="${2.0*pi}" effort="0" velocity="100"/>
  </joint>
  <xacro:virtual_link name="yaw_link"/>
  <joint name="pitch" type="revolute">
    <parent link="yaw_link"/>
    <child link="pitch_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="100"/>
  </joint>
  <xacro:virtual_link name="pitch_link"/>
  <joint name="roll" type="revolute">
    <parent link="pitch_link"/>
    <child link="platform"/>
    <axis xyz="1 0 0"/>
    <limit lower="${-pi}" upper="${pi}" effort="0" velocity="100"/>
  </joint>
  <link name="platform">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="${platform_mass}"/>
      <inertia ixx="${platform_mass*(3.0*platform_radius**2 + platform_t**2)/12.0}" ixy="0" ixz="0"
               iyy="${platform_mass*(3.0*platform_radius**2 + platform_t**2)/12.0}" iyz="0"
               izz="${platform_mass*platform_radius**2/2.0}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="${platform_radius}" length="${platform_t}"/></geometry>
      <material name="platform_orange"/>
    </visual>
    <visual>  <!-- x axis of the platform frame -->
      <origin xyz="${0.5*platform_radius} 0 ${0.02}" rpy="0 0 0"/>
      <geometry><box size="${platform_radius} 0.008 0.004"/></geometry>
      <material name="marker_red"/>
    </visual>
  </link>
  <link name="base">
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="${r_b + 0.06}" length="0.02"/></geometry>
      <material name="base_black"/>
    </visual>
  </link>
  <joint name="base_joint" type="fixed">
    <parent link="world"/>
    <child link="base"/>
  </joint>

  <xacro:leg i="1"/>
  <xacro:leg i="2"/>
  <xacro:leg i="3"/>
  <xacro:leg i="4"/>
  <xacro:leg i="5"/>
  <xacro:leg i="6"/>
  <xacro:if value="${redundant}">
    <xacro:zeta_transmission i="1"/>
    <xacro:zeta_transmission i="2"/>
    <xacro:zeta_transmission i="3"/>
    <xacro:zeta_transmission i="4"/>
    <xacro:zeta_transmission i="5"/>
    <xacro:zeta_transmission i="6"/>
  </xacro:if>

  <!-- =============================================== redres metadata == -->
  <redres>
    <task frame="platform" coordinates="x y z rx ry rz" reference="platform_home"
          characteristic_length="${r_b}"/>
    <variants names="6-UPS 6-PUPS"/>  <!-- values of the variant argument -->
    <xacro:if value="${redundant}">
      <redundant joints="zeta_1 zeta_2 zeta_3 zeta_4 zeta_5 zeta_6"/>
    </xacro:if>
    <xacro:unless value="${redundant}">
      <locked joints="zeta_1 zeta_2 zeta_3 zeta_4 zeta_5 zeta_6"/>
    </xacro:unless>
    <home>
      <joint name="x" value="0"/>
      <joint name="y" value="0"/>
      <joint name="z" value="${h0}"/>
      <joint name="yaw" value="0"/>
      <joint name="pitch" value="0"/>
      <joint name="roll" value="0"/>
      <xacro:macro name="home_leg" params="i">
        <xacro:property name="k" value="${(i - 1)//2}"/>
        <xacro:property name="s" value="${-1.0 if i % 2 == 1 else 1.0}"/>
        <xacro:property name="b" value="${2.0*pi*k/3.0 + s*beta}"/>
        <xacro:property name="p" value="${2.0*pi*k/3.0 + s*(pi/3.0 - alpha)}"/>
        <xacro:if value="${redundant}"><joint name="zeta_${i}" value="0"/></xacro:if>
        <joint name="u1_${i}" value="0"/>
        <joint name="u2_${i}" value="0"/>
        <joint name="l_${i}" value="${sqrt((r_p*cos(p) - r_b*cos(b))**2 + (r_p*sin(p) - r_b*sin(b))**2 + h0**2)}"/>
      </xacro:macro>
      <xacro:home_leg i="1"/>
      <xacro:home_leg i="2"/>
      <xacro:home_leg i="3"/>
      <xacro:home_leg i="4"/>
      <xacro:home_leg i="5"/>
      <xacro:home_leg i="6"/>
    </home>
    <distance name="leg_1" frame_a="U_1" frame_b="S_1" reference="${l_mid}"/>
    <distance name="leg_2" frame_a="U_2" frame_b="S_2" reference="${l_mid}"/>
    <distance name="leg_3" frame_a="U_3" frame_b="S_3" reference="${l_mid}"/>
    <distance name="leg_4" frame_a="U_4" frame_b="S_4" reference="${l_mid}"/>
    <distance name="leg_5" frame_a="U_5" frame_b="S_5" reference="${l_mid}"/>
    <distance name="leg_6" frame_a="U_6" frame_b="S_6" reference="${l_mid}"/>
    <default_task file="tasks/turn.toml"/>
  </redres>
</robot>
