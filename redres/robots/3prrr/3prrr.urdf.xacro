<?xml version="1.0"?>
<!--
  SPDX-License-Identifier: BSD-3-Clause

  Planar 3PRRR kinematically redundant parallel manipulator (Sao Carlos School
  of Engineering, University of Sao Paulo), as a URDF tree with its three
  loops cut at the platform joints C_i and declared with <constraint> elements
  (the shape proposed in ros/urdfdom PR #264). SI units throughout.

  Geometry (redres docs/methods.md, "The 3PRRR's geometry"; dimensions: paper, Table 1):
    u(phi) = (cos phi, sin phi), gamma_i = 0, 2pi/3, 4pi/3,
    G_i = a u(gamma_i + pi/2)             guide centre        (link guide_i)
    A_i = G_i + zeta_i u(gamma_i)         carriage joint      (joint zeta_i)
    B_i = A_i + l2 u(theta_i)             elbow, theta_i from world x (joint theta_i)
    C_i = X + h u(alpha + gamma_i + pi/2) platform joint, |C_i - B_i| = l3
  The robot lies in the world x-y plane; every revolute axis is world z. All
  kinematic frames are at z = 0; visuals and centres of mass are stacked in z
  (guide, carriage, proximal, distal, platform) only for display.

  Tree (the redres loader relies on it):
    world -x-> x_link -y-> y_link -alpha-> platform        virtual task joints
    world =guide_i_joint=> guide_i -zeta_i-> carriage_i -theta_i-> proximal_i
          -beta_i-> distal_i        (beta_i's value is beta_i - theta_i)
    marker links (fixed joints): A_i on carriage_i, C_i on platform.

  Args:
    variant: 3RRR | PRRR+2RRR | 2PRRR+RRR | 3PRRR (default). Legs whose
      carriage is locked get a *fixed* joint named zeta_i at zeta_i = 0.

  Expand with xacrodoc:
    xacrodoc.XacroDoc.from_file(path, subargs={"variant": "3RRR"}).to_urdf_string()
  or with the xacro command:  xacro 3prrr.urdf.xacro variant:=3RRR

  Sources and estimates of every figure: README.md beside this file.
-->
<robot name="3prrr" xmlns:xacro="http://www.ros.org/wiki/xacro"
       xmlns:drake="http://drake.mit.edu">

  <!-- ===================================================== variant ===== -->
  <xacro:arg name="variant" default="3PRRR"/>
  <xacro:property name="variant" value="$(arg variant)"/>
  <xacro:property name="variant_names"
                  value="${['3RRR', 'PRRR+2RRR', '2PRRR+RRR', '3PRRR']}"/>
  <xacro:if value="${variant not in variant_names}">
    ${xacro.fatal("3prrr.urdf.xacro: unknown variant '" + str(variant)
                  + "'; use variant:=" + ' | '.join(variant_names))}
  </xacro:if>
  <!-- number of active carriages: legs 1..n_active are PRRR, the others RRR -->
  <xacro:property name="n_active" value="${variant_names.index(variant)}"/>

  <!-- ================================================== dimensions ===== -->
  <!-- paper, Table 1 [m] -->
  <xacro:property name="h" value="0.0597"/>
  <xacro:property name="a" value="0.2598"/>
  <xacro:property name="l2" value="0.191"/>
  <xacro:property name="l3" value="0.232"/>
  <!-- carriage stroke half-range, paper section 3.3.3 [m] -->
  <xacro:property name="zeta_max" value="0.2492"/>
  <!-- reference |A_iC_i| of cost H2 (eq. 21) [m] -->
  <xacro:property name="l_t" value="${sqrt(l2**2 + l3**2)}"/>
  <xacro:property name="gammas" value="${[0.0, 2.0*pi/3.0, 4.0*pi/3.0]}"/>

  <!-- ================================================== actuators ====== -->
  <!-- Maxon EC 60 flat + GP 52 C 3.5:1: 0.82 N m available nominal torque at
       1200 rpm at the gearhead output (paper, section 3.1; the motor's
       0.257 N m x 3.5 = 0.90 N m before gearhead losses: we use the paper's
       0.82). -->
  <xacro:property name="gear_ratio" value="3.5"/>
  <xacro:property name="theta_effort" value="0.82"/>                  <!-- [N m] -->
  <xacro:property name="theta_velocity" value="${1200.0*2.0*pi/60.0}"/> <!-- [rad/s] -->
  <!-- HIWIN KK60-10 ball screw, lead 10 mm (paper, section 3.1) [m/rev] -->
  <xacro:property name="lead" value="0.010"/>
  <!-- 1200 rpm x 10 mm = 0.2 m/s; F = 2 pi T / lead = 2 pi 0.82 / 0.010 = 515 N
       (ideal screw, efficiency not counted) -->
  <xacro:property name="zeta_velocity" value="${1200.0/60.0*lead}"/>     <!-- [m/s] -->
  <xacro:property name="zeta_effort" value="${2.0*pi*theta_effort/lead}"/> <!-- [N] -->
  <!-- ROS convention: joint position = actuator position / mechanicalReduction.
       Carriage: gearhead 3.5:1, lead 10 mm -> 3.5 * 2 pi / 0.010 = 2199.11 rad/m -->
  <xacro:property name="zeta_reduction" value="${gear_ratio*2.0*pi/lead}"/>
  <!-- EC 60 flat rotor inertia, 1210 g cm^2 (estimate, see README) [kg m^2] -->
  <xacro:property name="rotor_inertia" value="1.21e-4"/>

  <!-- ============================================ masses (estimates) === -->
  <xacro:property name="rho_al" value="2700.0"/>       <!-- aluminium [kg/m^3] -->
  <xacro:property name="bar_w" value="0.020"/>         <!-- link section, in plane [m] -->
  <xacro:property name="bar_t" value="0.010"/>         <!-- link section, thickness [m] -->
  <xacro:property name="bar_overhang" value="0.010"/>  <!-- past each joint axis [m] -->
  <xacro:property name="plate_t" value="0.010"/>       <!-- platform thickness [m] -->
  <!-- carriage_i = KK60 slider 0.35 + EC 60 flat 0.47 + GP 52 C 0.46
       + motor bracket 0.22 [kg], all estimates (README) -->
  <xacro:property name="carriage_mass" value="1.5"/>
  <xacro:property name="carriage_size" value="${[0.10, 0.08, 0.06]}"/>
  <!-- display layers (z of visuals and centres of mass) [m] -->
  <xacro:property name="z_guide" value="-0.070"/>
  <xacro:property name="z_carriage" value="-0.035"/>
  <xacro:property name="z_proximal" value="0.0"/>
  <xacro:property name="z_distal" value="0.012"/>
  <xacro:property name="z_platform" value="0.024"/>

  <!-- ========================================= home (loop-closure guess) -->
  <!-- Platform at the origin, alpha = 0, zeta = 0; working mode s_i = +1 in
       every leg (eq. 14's sign: theta_i = phi_i + psi_i, B_i to the LEFT of the
       directed line A_i -> C_i). With r = |A_iC_i| = a - h and
       phi_i = gamma_i - pi/2 the direction of A_i -> C_i:
         theta_i = phi_i + acos((r^2 + l2^2 - l3^2) / (2 l2 r))
         beta_i - theta_i = acos((l2^2 + l3^2 - r^2) / (2 l2 l3)) - pi   (joint beta_i)
       i.e. theta = (-17.2735, 102.7265, -137.2735) deg, beta_i joint = -124.5532 deg. -->
  <xacro:property name="home_mode" value="1"/>
  <xacro:property name="home_r" value="${a - h}"/>
  <xacro:property name="home_psi"
      value="${acos((home_r**2 + l2**2 - l3**2) / (2.0*l2*home_r))}"/>
  <xacro:property name="home_beta_rel"
      value="${home_mode*(acos((l2**2 + l3**2 - home_r**2) / (2.0*l2*l3)) - pi)}"/>

  <!-- ================================================== materials ====== -->
  <material name="guide_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="carriage_blue"><color rgba="0.20 0.35 0.70 1"/></material>
  <material name="aluminium"><color rgba="0.75 0.76 0.78 1"/></material>
  <material name="distal_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="platform_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="marker_red"><color rgba="0.85 0.10 0.10 1"/></material>

  <!-- ==================================================== macros ======= -->
  <!-- solid box of mass m, sides (sx, sy, sz), centred at (ox, oy, oz) -->
  <xacro:macro name="box_inertial" params="m sx sy sz ox oy oz">
    <inertial>
      <origin xyz="${ox} ${oy} ${oz}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${m*(sy**2 + sz**2)/12.0}" ixy="0" ixz="0"
               iyy="${m*(sx**2 + sz**2)/12.0}" iyz="0"
               izz="${m*(sx**2 + sy**2)/12.0}"/>
    </inertial>
  </xacro:macro>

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
  <xacro:macro name="marker" params="name parent x y">
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${x} ${y} 0" rpy="0 0 0"/>
    </joint>
    <link name="${name}"/>
  </xacro:macro>

  <!-- a bar of length L between joint axes, along local x from the origin -->
  <xacro:macro name="bar_link" params="name L z material">
    <xacro:property name="bar_len" value="${L + 2.0*bar_overhang}"/>
    <link name="${name}">
      <xacro:box_inertial m="${rho_al*bar_len*bar_w*bar_t}" sx="${bar_len}" sy="${bar_w}"
                          sz="${bar_t}" ox="${L/2.0}" oy="0" oz="${z}"/>
      <visual>
        <origin xyz="${L/2.0} 0 ${z}" rpy="0 0 0"/>
        <geometry><box size="${bar_len} ${bar_w} ${bar_t}"/></geometry>
        <material name="${material}"/>
      </visual>
      <visual>
        <origin xyz="0 0 ${z}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.6*bar_w}" length="${1.5*bar_t}"/></geometry>
        <material name="${material}"/>
      </visual>
    </link>
  </xacro:macro>

  <!-- one leg i (1-based); active: carriage actuated (1) or locked at 0 (0) -->
  <xacro:macro name="leg" params="i active">
    <xacro:property name="g" value="${gammas[i-1]}"/>
    <xacro:property name="gx" value="${a*cos(g + pi/2.0)}"/>
    <xacro:property name="gy" value="${a*sin(g + pi/2.0)}"/>

    <joint name="guide_${i}_joint" type="fixed">
      <parent link="world"/>
      <child link="guide_${i}"/>
      <origin xyz="${gx} ${gy} 0" rpy="0 0 ${g}"/>
    </joint>
    <!-- the fixed KK60 table: display only (fixed to the world) -->
    <link name="guide_${i}">
      <visual>
        <origin xyz="0 0 ${z_guide}" rpy="0 0 0"/>
        <geometry><box size="${2.0*zeta_max + carriage_size[0]} 0.06 0.04"/></geometry>
        <material name="guide_black"/>
      </visual>
    </link>

    <xacro:if value="${active}">
      <joint name="zeta_${i}" type="prismatic">
        <parent link="guide_${i}"/>
        <child link="carriage_${i}"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <axis xyz="1 0 0"/>
        <limit lower="${-zeta_max}" upper="${zeta_max}"
               effort="${zeta_effort}" velocity="${zeta_velocity}"/>
      </joint>
    </xacro:if>
    <xacro:unless value="${active}">
      <!-- locked actuator: the carriage is clamped at the guide centre -->
      <joint name="zeta_${i}" type="fixed">
        <parent link="guide_${i}"/>
        <child link="carriage_${i}"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
      </joint>
    </xacro:unless>
    <!-- carriage + theta motor and gearhead riding on it -->
    <link name="carriage_${i}">
      <xacro:box_inertial m="${carriage_mass}" sx="${carriage_size[0]}"
                          sy="${carriage_size[1]}" sz="${carriage_size[2]}"
                          ox="0" oy="0" oz="${z_carriage}"/>
      <visual>
        <origin xyz="0 0 ${z_carriage}" rpy="0 0 0"/>
        <geometry>
          <box size="${carriage_size[0]} ${carriage_size[1]} ${0.5*carriage_size[2]}"/>
        </geometry>
        <material name="carriage_blue"/>
      </visual>
      <visual>  <!-- EC 60 flat + GP 52 C, drawn as one cylinder -->
        <origin xyz="0 0 ${z_carriage - 0.01}" rpy="0 0 0"/>
        <geometry><cylinder radius="0.030" length="0.05"/></geometry>
        <material name="guide_black"/>
      </visual>
    </link>
    <xacro:marker name="A_${i}" parent="carriage_${i}" x="0" y="0"/>

    <!-- rpy -gamma_i: the joint value is theta_i measured from world x -->
    <joint name="theta_${i}" type="revolute">
      <parent link="carriage_${i}"/>
      <child link="proximal_${i}"/>
      <origin xyz="0 0 0" rpy="0 0 ${-g}"/>
      <axis xyz="0 0 1"/>
      <limit lower="${-2.0*pi}" upper="${2.0*pi}"
             effort="${theta_effort}" velocity="${theta_velocity}"/>
    </joint>
    <xacro:bar_link name="proximal_${i}" L="${l2}" z="${z_proximal}"
                    material="aluminium"/>

    <!-- passive elbow: the value is beta_i - theta_i (relative) -->
    <joint name="beta_${i}" type="revolute">
      <parent link="proximal_${i}"/>
      <child link="distal_${i}"/>
      <origin xyz="${l2} 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${-2.0*pi}" upper="${2.0*pi}" effort="0" velocity="${theta_velocity}"/>
    </joint>
    <xacro:bar_link name="distal_${i}" L="${l3}" z="${z_distal}"
                    material="distal_grey"/>

    <!-- platform joint C_i, in the platform frame -->
    <xacro:marker name="C_${i}" parent="platform"
                  x="${h*cos(g + pi/2.0)}" y="${h*sin(g + pi/2.0)}"/>

    <!-- loop cut at C_i (revolute about z); ros/urdfdom PR #264 shape -->
    <constraint name="loop_${i}" type="revolute">
      <parent link="distal_${i}"/>
      <parent_origin xyz="${l3} 0 0" rpy="0 0 0"/>
      <parent_axis xyz="0 0 1"/>
      <child link="platform"/>
      <child_origin xyz="${h*cos(g + pi/2.0)} ${h*sin(g + pi/2.0)} 0" rpy="0 0 0"/>
      <child_axis xyz="0 0 1"/>
    </constraint>
  </xacro:macro>

  <xacro:macro name="theta_transmission" params="i">
    <transmission name="theta_${i}_transmission">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="theta_${i}">
        <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
      </joint>
      <actuator name="theta_${i}_motor">
        <!-- GP 52 C gearhead 3.5:1 -->
        <mechanicalReduction>${gear_ratio}</mechanicalReduction>
        <!-- Drake's reflected inertia: rotor_inertia * gear_ratio^2 [kg m^2] -->
        <drake:rotor_inertia value="${rotor_inertia}"/>
        <drake:gear_ratio value="${gear_ratio}"/>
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
        <!-- gearhead 3.5:1, ball-screw lead 10 mm: 3.5 * 2 pi / 0.010 [rad/m] -->
        <mechanicalReduction>${zeta_reduction}</mechanicalReduction>
        <!-- reflected mass rotor_inertia * gear_ratio^2 ~ 585 kg [kg] -->
        <drake:rotor_inertia value="${rotor_inertia}"/>
        <drake:gear_ratio value="${zeta_reduction}"/>
      </actuator>
    </transmission>
  </xacro:macro>

  <!-- ====================================================== tree ======= -->
  <link name="world"/>

  <!-- virtual task joints: q starts with (x, y, alpha); not actuated -->
  <joint name="x" type="prismatic">
    <parent link="world"/>
    <child link="x_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="0" velocity="10"/>
  </joint>
  <xacro:virtual_link name="x_link"/>
  <joint name="y" type="prismatic">
    <parent link="x_link"/>
    <child link="y_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="0.4" effort="0" velocity="10"/>
  </joint>
  <xacro:virtual_link name="y_link"/>
  <joint name="alpha" type="revolute">
    <parent link="y_link"/>
    <child link="platform"/>
    <axis xyz="0 0 1"/>
    <limit lower="${-pi}" upper="${pi}" effort="0" velocity="100"/>
  </joint>

  <!-- equilateral aluminium plate with its vertices at C_i (circumradius h);
       drawn as a disc of radius h -->
  <xacro:property name="plate_mass" value="${rho_al*plate_t*3.0*sqrt(3.0)/4.0*h**2}"/>
  <link name="platform">
    <inertial>
      <origin xyz="0 0 ${z_platform}" rpy="0 0 0"/>
      <mass value="${plate_mass}"/>
      <!-- triangle of side s = h sqrt(3): Izz = m s^2/12, Ixx = Iyy = m s^2/24 + m t^2/12 -->
      <inertia ixx="${plate_mass*(h**2/8.0 + plate_t**2/12.0)}" ixy="0" ixz="0"
               iyy="${plate_mass*(h**2/8.0 + plate_t**2/12.0)}" iyz="0"
               izz="${plate_mass*h**2/4.0}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 ${z_platform}" rpy="0 0 0"/>
      <geometry><cylinder radius="${h}" length="${plate_t}"/></geometry>
      <material name="platform_orange"/>
    </visual>
    <visual>  <!-- x axis of the platform frame -->
      <origin xyz="${0.5*h} 0 ${z_platform + plate_t}" rpy="0 0 0"/>
      <geometry><box size="${h} 0.006 0.004"/></geometry>
      <material name="marker_red"/>
    </visual>
  </link>

  <xacro:leg i="1" active="${1 if n_active >= 1 else 0}"/>
  <xacro:leg i="2" active="${1 if n_active >= 2 else 0}"/>
  <xacro:leg i="3" active="${1 if n_active >= 3 else 0}"/>

  <!-- actuators: theta_1, theta_2, theta_3, then the active zeta_i -->
  <xacro:theta_transmission i="1"/>
  <xacro:theta_transmission i="2"/>
  <xacro:theta_transmission i="3"/>
  <xacro:if value="${n_active >= 1}"><xacro:zeta_transmission i="1"/></xacro:if>
  <xacro:if value="${n_active >= 2}"><xacro:zeta_transmission i="2"/></xacro:if>
  <xacro:if value="${n_active >= 3}"><xacro:zeta_transmission i="3"/></xacro:if>

  <!-- =============================================== redres metadata == -->
  <redres>
    <task frame="platform" coordinates="x y rz"/>
    <variants names="3RRR PRRR+2RRR 2PRRR+RRR 3PRRR"/>  <!-- values of the variant argument -->
    <xacro:if value="${n_active >= 1}">
      <redundant joints="${' '.join(['zeta_%d' % k for k in python.range(1, n_active + 1)])}"/>
    </xacro:if>
    <xacro:if value="${n_active &lt; 3}">
      <locked joints="${' '.join(['zeta_%d' % k for k in python.range(n_active + 1, 4)])}"/>
    </xacro:if>
    <home>
      <joint name="x" value="0"/>
      <joint name="y" value="0"/>
      <joint name="alpha" value="0"/>
      <xacro:if value="${n_active >= 1}"><joint name="zeta_1" value="0"/></xacro:if>
      <xacro:if value="${n_active >= 2}"><joint name="zeta_2" value="0"/></xacro:if>
      <xacro:if value="${n_active >= 3}"><joint name="zeta_3" value="0"/></xacro:if>
      <joint name="theta_1" value="${atan2(sin(gammas[0] - pi/2.0 + home_mode*home_psi), cos(gammas[0] - pi/2.0 + home_mode*home_psi))}"/>
      <joint name="theta_2" value="${atan2(sin(gammas[1] - pi/2.0 + home_mode*home_psi), cos(gammas[1] - pi/2.0 + home_mode*home_psi))}"/>
      <joint name="theta_3" value="${atan2(sin(gammas[2] - pi/2.0 + home_mode*home_psi), cos(gammas[2] - pi/2.0 + home_mode*home_psi))}"/>
      <joint name="beta_1" value="${home_beta_rel}"/>
      <joint name="beta_2" value="${home_beta_rel}"/>
      <joint name="beta_3" value="${home_beta_rel}"/>
    </home>
    <distance name="leg_1" frame_a="A_1" frame_b="C_1" reference="${l_t}"/>
    <distance name="leg_2" frame_a="A_2" frame_b="C_2" reference="${l_t}"/>
    <distance name="leg_3" frame_a="A_3" frame_b="C_3" reference="${l_t}"/>
    <default_task file="tasks/pick_and_place.toml"/>
  </redres>
</robot>
